// The arapd report page (docs/report.md): builds every section from window.ARAPD_DATA (data.js,
// written by arapd-report) with three.js (the 3-D views) and Chart.js (the curves), both copied
// from Debian's libjs-three / libjs-chart.js as classic scripts, so the page works from file://.
// index.html?render=png is the render mode arapd-report --png loads in headless Chromium: it
// draws every gallery item, a contact sheet and the curves to PNG data URLs listed in
// <pre id="arapd-png">.
(function () {
  'use strict';

  var D = window.ARAPD_DATA;
  var params = new URLSearchParams(window.location.search);
  var renderMode = params.get('render') === 'png';
  var status = { ready: false, galleries: 0, cells: 0, views: 0, charts: 0, missing: 0,
                 errors: window.ARAPD_ERRORS || [] };
  window.ARAPD_STATUS = status;
  if (!D) fail('data.js did not load (is it next to index.html?)');
  if (typeof THREE === 'undefined' || !THREE.OrbitControls) fail('vendor/three.min.js or vendor/OrbitControls.js did not load');
  if (typeof Chart === 'undefined') fail('vendor/chart.min.js did not load');

  var VIEW_BG = 0xffffff;
  var ROLE_COLOR = { sample: 0xd39a6c, interpolation: 0xd39a6c, nearest: 0x9fb0c8,
                     training: 0x9fb0c8, input: 0xb4b4b4, reconstruction: 0xffffff };
  var PALETTE = ['#2f6db5', '#d1495b', '#3a9d5d', '#e69b00', '#7b4fa8', '#555555', '#17a2b8'];

  // ---------------------------------------------------------------- small helpers
  function el(tag, attrs, children) {
    var node = document.createElement(tag);
    Object.keys(attrs || {}).forEach(function (k) {
      if (k === 'text') node.textContent = attrs[k];
      else if (k === 'class') node.className = attrs[k];
      else node.setAttribute(k, attrs[k]);
    });
    (children || []).forEach(function (c) {
      if (c !== null && c !== undefined) node.appendChild(typeof c === 'string' ? document.createTextNode(c) : c);
    });
    return node;
  }
  function num(v) { return typeof v === 'number' && isFinite(v); }
  function fmt(v, digits) {
    if (!num(v)) return 'n/a';
    var a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
    return v.toFixed(digits === undefined ? 3 : digits);
  }
  function seconds(v) {
    if (!num(v)) return 'n/a';
    if (v < 120) return v.toFixed(1) + ' s';
    return (v / 60).toFixed(1) + ' min';
  }
  function pad3(i) { return ('00' + i).slice(-3); }

  // ---------------------------------------------------------------- binary buffers
  var decoded = {};
  function buffer(index) {
    if (!(index in decoded)) {
      var b = D.buffers[index];
      var text = atob(b.data);
      var bytes = new Uint8Array(text.length);
      for (var i = 0; i < text.length; ++i) bytes[i] = text.charCodeAt(i);
      decoded[index] = b.type === 'u32' ? new Uint32Array(bytes.buffer) : new Float32Array(bytes.buffer);
    }
    return decoded[index];
  }

  // ---------------------------------------------------------------- error colour map
  // Blue (no error) to red (the gallery's maximum), as the paper's Fig. 5.
  var RAMP = [[0.0, [0.17, 0.29, 0.74]], [0.25, [0.20, 0.63, 0.86]], [0.5, [0.55, 0.81, 0.45]],
              [0.75, [0.98, 0.75, 0.22]], [1.0, [0.80, 0.12, 0.12]]];
  function ramp(t) {
    t = Math.min(1, Math.max(0, t));
    for (var i = 1; i < RAMP.length; ++i) {
      if (t <= RAMP[i][0]) {
        var a = RAMP[i - 1], b = RAMP[i], s = (t - a[0]) / (b[0] - a[0]);
        return [0, 1, 2].map(function (k) { return a[1][k] + s * (b[1][k] - a[1][k]); });
      }
    }
    return RAMP[RAMP.length - 1][1];
  }
  function rampCss() {
    return 'linear-gradient(to right, ' + RAMP.map(function (s) {
      return 'rgb(' + s[1].map(function (c) { return Math.round(255 * c); }).join(',') + ') ' + (100 * s[0]) + '%';
    }).join(', ') + ')';
  }

  // ---------------------------------------------------------------- 3-D scenes
  var wireframe = false;
  function makeView(spec, colorMax) {
    var geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(buffer(spec.vertices)), 3));
    geometry.setIndex(new THREE.BufferAttribute(buffer(spec.faces), 1));
    geometry.computeBoundingSphere();
    var c = geometry.boundingSphere.center;
    geometry.translate(-c.x, -c.y, -c.z);
    geometry.computeVertexNormals();
    geometry.computeBoundingSphere();
    var material;
    if (spec.error !== undefined) {
      var error = buffer(spec.error), colors = new Float32Array(3 * error.length);
      for (var i = 0; i < error.length; ++i) {
        var rgb = ramp(colorMax > 0 ? error[i] / colorMax : 0);
        colors[3 * i] = rgb[0]; colors[3 * i + 1] = rgb[1]; colors[3 * i + 2] = rgb[2];
      }
      geometry.setAttribute('color', new THREE.BufferAttribute(colors, 3));
      material = new THREE.MeshPhongMaterial({ vertexColors: THREE.VertexColors, shininess: 15,
                                               side: THREE.DoubleSide });
    } else {
      material = new THREE.MeshPhongMaterial({ color: ROLE_COLOR[spec.role] || 0xcccccc, shininess: 15,
                                               side: THREE.DoubleSide });
    }
    var scene = new THREE.Scene();
    scene.add(new THREE.Mesh(geometry, material));
    var wire = new THREE.Mesh(geometry, new THREE.MeshBasicMaterial({
      color: 0x1a1a1a, wireframe: true, transparent: true, opacity: 0.35 }));
    wire.visible = wireframe;
    scene.add(wire);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x606060, 0.55));
    var light = new THREE.DirectionalLight(0xffffff, 0.55);
    scene.add(light);
    return { spec: spec, scene: scene, wire: wire, light: light, radius: geometry.boundingSphere.radius, el: null };
  }

  var FOV = 30;
  function resetCamera(cell) {
    var r = cell.gallery.radius || 1;
    var distance = 1.08 * r / Math.sin(FOV * Math.PI / 360);
    var dir = new THREE.Vector3(0.35, 0.12, 1).normalize();
    cell.camera.position.copy(dir.multiplyScalar(distance));
    cell.camera.up.set(0, 1, 0);
    cell.camera.near = distance / 100;
    cell.camera.far = distance * 100;
    cell.camera.lookAt(0, 0, 0);
    cell.camera.updateProjectionMatrix();
    if (cell.controls) { cell.controls.target.set(0, 0, 0); cell.controls.update(); }
  }

  // Galleries as the page uses them: D.galleries with scenes and one camera per cell (the
  // views of a cell are side by side and always share it).
  var galleries = (D && D.galleries || []).map(function (g) {
    var gallery = { spec: g, id: g.id, cells: [], radius: 0 };
    var colorMax = g.colorbar ? g.colorbar.max : 0;
    g.cells.forEach(function (c) {
      var cell = { gallery: gallery, spec: c, label: c.label, camera: new THREE.PerspectiveCamera(FOV, 1, 0.01, 100),
                   controls: null, views: c.views.map(function (v) { return makeView(v, colorMax); }) };
      cell.views.forEach(function (v) { gallery.radius = Math.max(gallery.radius, v.radius); });
      gallery.cells.push(cell);
    });
    gallery.cells.forEach(resetCamera);
    return gallery;
  });
  var cells = [];
  galleries.forEach(function (g) { cells = cells.concat(g.cells); });

  function aimLight(view, camera) {
    view.light.position.copy(camera.position).add(new THREE.Vector3(0, 0.3 * camera.position.length(), 0));
  }

  // ---------------------------------------------------------------- training curves
  function maxEpoch(log, phase) {
    var m = 1;
    log.forEach(function (l) { if (l.phase === phase && num(l.epoch) && l.event === undefined) m = Math.max(m, l.epoch); });
    return m;
  }
  function epochLine(stage, phase) {
    return function (l) { return l.stage === stage && l.phase === phase && l.event === undefined && num(l.epoch); };
  }
  function inRound(log, stage, phase, key) {
    var E = maxEpoch(log, phase), is = epochLine(stage, phase);
    return log.filter(function (l) { return is(l) && num(l.round) && num(l[key]); })
              .map(function (l) { return { x: l.round - 1 + l.epoch / E, y: l[key] }; });
  }
  function perEpoch(log, stage, phase, key) {
    var is = epochLine(stage, phase);
    return log.filter(function (l) { return is(l) && num(l[key]); }).map(function (l) { return { x: l.epoch, y: l[key] }; });
  }
  function perRound(log, key) {
    return log.filter(function (l) { return l.event === 'round' && num(l.round) && num(l[key]); })
              .map(function (l) { return { x: l.round, y: l[key] }; });
  }
  var CHARTS = [
    { id: 'autoencoder', title: 'Stage I: autoencoder loss', x: 'epoch', y: 'loss', log: true,
      series: [{ label: 'loss', points: function (log) { return perEpoch(log, 'I', 'autoencoder', 'loss'); } }] },
    { id: 'diffusion', title: 'Stage I: latent diffusion (EDM) loss', x: 'epoch', y: 'loss', log: true,
      series: [{ label: 'loss', points: function (log) { return perEpoch(log, 'I', 'diffusion', 'loss'); } }] },
    { id: 'decoder', title: 'Stage II: decoder, every epoch of every round', x: 'round', y: 'reconstruction', y2: 'l_reg',
      series: [{ label: 'reconstruction', points: function (log) { return inRound(log, 'II', 'decoder', 'reconstruction'); } },
               { label: 'l_reg', axis: 'y2', points: function (log) { return inRound(log, 'II', 'decoder', 'l_reg'); } }] },
    { id: 'latent', title: 'Stage III: diffusion refinement, every epoch of every round', x: 'round', y: 'loss', y2: 'mean w',
      series: [{ label: 'loss (p_data)', points: function (log) { return inRound(log, 'III', 'latent', 'loss'); } },
               { label: 'synthetic loss', points: function (log) { return inRound(log, 'III', 'latent', 'synthetic_loss'); } },
               { label: 'mean w', axis: 'y2', points: function (log) { return inRound(log, 'III', 'latent', 'mean_w'); } }] },
    { id: 'rounds', title: 'Per round: l_reg and mean w', x: 'round', y: 'l_reg', y2: 'mean w / mean r_deform',
      series: [{ label: 'l_reg', points: function (log) { return perRound(log, 'l_reg'); } },
               { label: 'mean w', axis: 'y2', points: function (log) { return perRound(log, 'mean_w'); } },
               { label: 'mean r_deform', axis: 'y2', points: function (log) { return perRound(log, 'mean_r_deform'); } }] },
    { id: 'estimates', title: 'Per round: d_W and e_t estimates', x: 'round', y: 'd_W', y2: 'e_t', lengths: true,
      series: [{ label: 'd_W estimate', points: function (log) { return perRound(log, 'd_W'); } },
               { label: 'e_t estimate', axis: 'y2', points: function (log) { return perRound(log, 'e_t'); } }] }
  ];

  // Chart.js configuration of one chart over every run (the --compare runs dashed).
  function chartConfig(spec, forPng) {
    var runs = D.runs || [];
    var datasets = [];
    spec.series.forEach(function (s, si) {
      runs.forEach(function (run, ri) {
        var points = s.points(run.log || []);
        if (spec.log) points = points.filter(function (p) { return p.y > 0; });
        // Lengths in the report's unit (mm for data in metres), as the galleries and the table.
        if (spec.lengths) points = points.map(function (p) { return { x: p.x, y: p.y * (D.length_scale || 1) }; });
        if (!points.length) return;
        var color = PALETTE[(si + ri * spec.series.length) % PALETTE.length];
        datasets.push({ label: runs.length > 1 ? run.name + ': ' + s.label : s.label, data: points,
                        yAxisID: s.axis || 'y', borderColor: color, backgroundColor: color,
                        borderDash: ri > 0 ? [6, 4] : [], borderWidth: 1.6,
                        pointRadius: points.length > 40 ? 0 : 2, tension: 0 });
      });
    });
    if (!datasets.length) return null;
    var unit = spec.lengths ? ' (' + D.length_unit + ')' : '';
    var scales = {
      x: { type: 'linear', title: { display: true, text: spec.x } },
      y: { type: spec.log ? 'logarithmic' : 'linear', title: { display: true, text: spec.y + unit } }
    };
    if (datasets.some(function (d) { return d.yAxisID === 'y2'; }))
      scales.y2 = { type: 'linear', position: 'right', title: { display: true, text: spec.y2 + unit },
                    grid: { drawOnChartArea: false } };
    return {
      type: 'line', data: { datasets: datasets },
      options: { animation: false, responsive: !forPng, maintainAspectRatio: false, parsing: true,
                 devicePixelRatio: forPng ? 1 : undefined, scales: scales,
                 plugins: { title: { display: true, text: spec.title }, legend: { position: 'bottom' } } },
      plugins: [{ id: 'white', beforeDraw: function (chart) {
        var ctx = chart.ctx; ctx.save(); ctx.fillStyle = '#ffffff';
        ctx.fillRect(0, 0, chart.width, chart.height); ctx.restore(); } }]
    };
  }

  // ---------------------------------------------------------------- render mode (--png)
  function renderPngs(size) {
    var renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(1);
    renderer.setClearColor(VIEW_BG, 1);
    var lines = [], thumbs = [];
    var font = Math.max(11, Math.round(size / 22));
    galleries.forEach(function (g) {
      g.cells.forEach(function (cell, i) {
        var n = cell.views.length;
        renderer.setSize(n * size, size, false);
        renderer.setScissorTest(true);
        cell.camera.aspect = 1;
        cell.camera.updateProjectionMatrix();
        cell.views.forEach(function (v, k) {
          renderer.setViewport(k * size, 0, size, size);
          renderer.setScissor(k * size, 0, size, size);
          aimLight(v, cell.camera);
          renderer.render(v.scene, cell.camera);
        });
        var band = Math.round(font * 2.8);
        var canvas = document.createElement('canvas');
        canvas.width = n * size;
        canvas.height = size + band;
        var ctx = canvas.getContext('2d');
        ctx.fillStyle = '#ffffff';
        ctx.fillRect(0, 0, canvas.width, canvas.height);
        ctx.drawImage(renderer.domElement, 0, 0);
        ctx.fillStyle = '#222222';
        ctx.font = font + 'px sans-serif';
        ctx.fillText(cell.label, 6, size + font * 1.2, canvas.width - 12);
        ctx.fillStyle = '#666666';
        cell.views.forEach(function (v, k) {
          ctx.fillText(v.spec.label, k * size + 6, size + font * 2.4, size - 12);
          if (v.spec.error === undefined || !g.spec.colorbar) return;
          // The colour bar of the error colours, inside the view's own square.
          var w = Math.round(size * 0.5), h = Math.max(6, Math.round(font * 0.7));
          var x0 = k * size + size - w - 8, y0 = size - h - 8;
          var gradient = ctx.createLinearGradient(x0, 0, x0 + w, 0);
          RAMP.forEach(function (stop) {
            gradient.addColorStop(stop[0], 'rgb(' + stop[1].map(function (c) { return Math.round(255 * c); }).join(',') + ')');
          });
          ctx.fillStyle = gradient;
          ctx.fillRect(x0, y0, w, h);
          ctx.fillStyle = '#444444';
          ctx.fillText('0', x0, y0 - 4);
          var top = fmt(g.spec.colorbar.max, 1) + ' ' + g.spec.colorbar.unit;
          ctx.fillText(top, x0 + w - ctx.measureText(top).width, y0 - 4);
          ctx.fillStyle = '#666666';
        });
        lines.push(g.id + '_' + pad3(i) + '.png ' + canvas.toDataURL('image/png'));
        thumbs.push({ gallery: g, canvas: canvas });
      });
    });
    // The contact sheet: one titled block of thumbnails per gallery.
    var width = 1600, thumbH = 240, gap = 8, titleH = 40, x = gap, y = 0, placed = [], last = null;
    thumbs.forEach(function (t) {
      var w = Math.round(t.canvas.width * thumbH / t.canvas.height);
      if (t.gallery !== last) { y += (last ? thumbH + gap : 0) + titleH; x = gap; last = t.gallery;
                                placed.push({ title: t.gallery.spec.title, y: y - 10 }); }
      else if (x + w > width - gap) { x = gap; y += thumbH + gap; }
      placed.push({ canvas: t.canvas, x: x, y: y, w: w });
      x += w + gap;
    });
    if (thumbs.length) {
      var sheet = document.createElement('canvas');
      sheet.width = width;
      sheet.height = y + thumbH + gap;
      var sctx = sheet.getContext('2d');
      sctx.fillStyle = '#ffffff';
      sctx.fillRect(0, 0, sheet.width, sheet.height);
      sctx.fillStyle = '#222222';
      sctx.font = 'bold 22px sans-serif';
      placed.forEach(function (p) {
        if (p.title !== undefined) sctx.fillText(p.title, gap, p.y);
        else sctx.drawImage(p.canvas, p.x, p.y, p.w, thumbH);
      });
      lines.push('contact_sheet.png ' + sheet.toDataURL('image/png'));
    }
    CHARTS.forEach(function (spec) {
      var config = chartConfig(spec, true);
      if (!config) return;
      var canvas = el('canvas', { width: '900', height: '420' });
      var holder = el('div', { style: 'width:900px;height:420px' }, [canvas]);
      document.body.appendChild(holder);
      var chart = new Chart(canvas.getContext('2d'), config);
      chart.draw();
      lines.push('curves_' + spec.id + '.png ' + canvas.toDataURL('image/png'));
      chart.destroy();
      holder.remove();
    });
    document.body.appendChild(el('pre', { id: 'arapd-png', text: lines.join('\n') }));
    status.ready = true;
  }

  // ---------------------------------------------------------------- the interactive page
  var dirty = true, syncing = false, renderer = null;
  var optSync = null;

  function propagate(from) {
    syncing = true;
    from.gallery.cells.forEach(function (c) {
      if (c === from || !c.controls) return;
      c.camera.position.copy(from.camera.position);
      c.camera.up.copy(from.camera.up);
      c.controls.target.copy(from.controls.target);
      c.controls.update();
    });
    syncing = false;
  }

  function attachControls(cell, element) {
    var controls = new THREE.OrbitControls(cell.camera, element);
    controls.enableKeys = false;  // one listener per cell on window would pan them all
    controls.screenSpacePanning = true;
    cell.controls = controls;
    resetCamera(cell);
    controls.addEventListener('change', function () {
      if (syncing) return;
      if (optSync && optSync.checked) propagate(cell);
      dirty = true;
    });
  }

  function renderAll() {
    var canvas = renderer.domElement;
    var w = canvas.clientWidth, h = canvas.clientHeight;
    var ratio = renderer.getPixelRatio();
    if (canvas.width !== Math.floor(w * ratio) || canvas.height !== Math.floor(h * ratio)) renderer.setSize(w, h, false);
    renderer.setScissorTest(false);
    renderer.setClearColor(0x000000, 0);
    renderer.clear();
    renderer.setScissorTest(true);
    renderer.setClearColor(VIEW_BG, 1);
    cells.forEach(function (cell) {
      cell.views.forEach(function (v) {
        var r = v.el.getBoundingClientRect();
        if (r.width === 0 || r.bottom < 0 || r.top > h || r.right < 0 || r.left > w) return;
        var bottom = h - r.bottom;
        renderer.setViewport(r.left, bottom, r.width, r.height);
        renderer.setScissor(r.left, bottom, r.width, r.height);
        cell.camera.aspect = r.width / r.height;
        cell.camera.updateProjectionMatrix();
        aimLight(v, cell.camera);
        renderer.render(v.scene, cell.camera);
      });
    });
  }

  function frame() {
    if (dirty) { dirty = false; renderAll(); }
    window.requestAnimationFrame(frame);
  }

  // The headless test's probe: renders every view alone into a small target and counts the
  // pixels that are not background (a view that draws nothing counts 0).
  window.arapdCheck = function () {
    var size = 64, target = new THREE.WebGLRenderTarget(size, size);
    var pixels = new Uint8Array(size * size * 4), views = [];
    renderer.setScissorTest(false);
    renderer.setClearColor(VIEW_BG, 1);
    cells.forEach(function (cell) {
      cell.views.forEach(function (v) {
        renderer.setRenderTarget(target);
        cell.camera.aspect = 1;
        cell.camera.updateProjectionMatrix();
        aimLight(v, cell.camera);
        renderer.render(v.scene, cell.camera);
        renderer.readRenderTargetPixels(target, 0, 0, size, size, pixels);
        var drawn = 0;
        for (var i = 0; i < pixels.length; i += 4)
          if (Math.abs(pixels[i] - 255) + Math.abs(pixels[i + 1] - 255) + Math.abs(pixels[i + 2] - 255) > 24) ++drawn;
        views.push({ gallery: cell.gallery.id, cell: cell.label, view: v.spec.label, pixels: drawn });
      });
    });
    renderer.setRenderTarget(null);
    target.dispose();
    dirty = true;
    var expected = {};
    (D.galleries || []).forEach(function (g) { expected[g.id] = g.cells.length; });
    var shown = {};
    Array.prototype.forEach.call(document.querySelectorAll('.cell[data-gallery]'), function (c) {
      shown[c.getAttribute('data-gallery')] = (shown[c.getAttribute('data-gallery')] || 0) + 1;
    });
    return { views: views, expected_cells: expected, shown_cells: shown, status: status,
             charts: status.charts, missing: (D.missing || []).map(function (m) { return m.section; }) };
  };

  function missingBox(section) {
    var boxes = [];
    (D.missing || []).forEach(function (m) {
      if (m.section !== section) return;
      status.missing++;
      boxes.push(el('div', { class: 'missing', 'data-missing': section },
                    ['Missing: ' + m.reason + '. Make it with:', el('code', { text: m.command })]));
    });
    return boxes;
  }

  function overviewSection() {
    var runs = D.runs || [];
    var rows = [
      ['run folder', function (r) { return r.path; }],
      ['data', function (r) { return r.run && r.run.data; }],
      ['stage', function (r) { return r.run && r.run.stage; }],
      ['config', function (r) { return r.run && r.run.config_source; }],
      ['overrides', function (r) { return r.run && r.run.overrides && r.run.overrides.join(' '); }],
      ['backend', function (r) { return r.run && r.run.gpu_backend; }],
      ['checkpoints', function (r) { return (r.checkpoints || []).join(', ') || 'none'; }],
      ['rounds done', function (r) { return String((r.log || []).filter(function (l) { return l.event === 'round'; }).length); }],
      ['log lines', function (r) { return String((r.log || []).length); }]
    ];
    function lastDone(r) {
      var done = null;
      (r.log || []).forEach(function (l) { if (l.event === 'done') done = l; });
      return done;
    }
    [['training time', 'seconds'], ['  autoencoder (Stage I)', 'autoencoder_seconds'],
     ['  diffusion (Stage I)', 'diffusion_seconds'], ['  decoder (Stage II)', 'decoder_seconds'],
     ['  latent (Stage III)', 'latent_seconds']].forEach(function (t) {
      rows.push([t[0], function (r) { var d = lastDone(r); return d && num(d[t[1]]) ? seconds(d[t[1]]) : 'n/a'; }]);
    });
    var table = el('table', {}, [el('tr', {}, [el('th', { text: '' })].concat(runs.map(function (r) {
      return el('th', { text: r.name });
    })))]);
    rows.forEach(function (row) {
      table.appendChild(el('tr', {}, [el('th', { text: row[0] })].concat(runs.map(function (r) {
        var v = row[1](r);
        return el('td', { text: v === undefined || v === null || v === '' ? '—' : String(v) });
      }))));
    });
    var data = runs.length && runs[0].data;
    var dataPart;
    if (data) {
      dataPart = el('table', {}, [
        ['dataset', data.name + ' (' + data.path + ')'], ['kind / family', data.kind + ' / ' + data.family],
        ['units', data.units], ['shapes', data.shapes + ' (' + data.train + ' train, ' + data.test + ' test)'],
        ['vertices / faces', data.points_per_shape + ' / ' + data.faces], ['shape parameters', String(data.parameters)],
        ['source', data.source || '—']].map(function (r) { return el('tr', {}, [el('th', { text: r[0] }), el('td', { text: r[1] })]); }));
    } else {
      dataPart = el('p', { class: 'note', text: 'The dataset could not be read; see the notes.' });
    }
    var notes = (D.notes || []).map(function (n) { return el('li', { class: 'note', text: n }); });
    return el('section', { id: 'overview' }, [el('h2', { text: 'Run' }), table, el('h3', { text: 'Data' }), dataPart,
      notes.length ? el('ul', {}, notes) : null]);
  }

  function gallerySection(kind, title, blurb) {
    var section = el('section', { id: 'gallery-' + kind }, [el('h2', { text: title }), el('p', { text: blurb })]);
    galleries.filter(function (g) { return g.spec.kind === kind; }).forEach(function (g) {
      status.galleries++;
      var s = g.spec.summary || {};
      var info = g.spec.folder + (kind === 'random' ? ' (seed ' + s.seed + ')' : '');
      section.appendChild(el('div', { class: 'note', text: info }));
      if (g.spec.colorbar) {
        var bar = el('div', { class: 'ramp' });
        bar.style.background = rampCss();
        section.appendChild(el('div', { class: 'colorbar' }, ['0', bar,
          fmt(g.spec.colorbar.max, 2) + ' ' + g.spec.colorbar.unit + ' (per-vertex error, the largest in this gallery)']));
      }
      var box = el('div', { class: 'gallery' + (kind === 'interpolate' ? ' strip' : ''), id: g.id });
      g.cells.forEach(function (cell) {
        status.cells++;
        var views = el('div', { class: 'views' });
        cell.views.forEach(function (v) {
          status.views++;
          v.el = el('div', { class: 'view', title: v.spec.label });
          views.appendChild(el('div', { class: 'view-wrap' }, [v.el, el('div', { class: 'view-label', text: v.spec.label })]));
        });
        box.appendChild(el('div', { class: 'cell' + (cell.spec.end ? ' end' : ''), 'data-gallery': g.id },
                           [views, el('div', { class: 'cell-label', text: cell.label })]));
        attachControls(cell, views);
      });
      section.appendChild(box);
    });
    missingBox(kind).forEach(function (b) { section.appendChild(b); });
    return section;
  }

  function curvesSection() {
    var section = el('section', { id: 'curves' }, [el('h2', { text: 'Training curves' }),
      el('p', { text: 'From log.jsonl: one point per epoch (Stage I), per epoch of each round (Stages II and III) and per round.' +
                      ((D.runs || []).length > 1 ? ' Compared runs are dashed.' : '') })]);
    (D.runs || []).forEach(function (r) {
      (r.log_notes || []).forEach(function (n) { section.appendChild(el('div', { class: 'note', text: r.name + ': ' + n })); });
    });
    var grid = el('div', { class: 'charts' });
    section.appendChild(grid);
    var made = 0;
    CHARTS.forEach(function (spec) {
      var config = chartConfig(spec, false);
      if (!config) return;
      var canvas = el('canvas', { id: 'chart-' + spec.id });
      grid.appendChild(el('div', { class: 'chart' }, [canvas]));
      new Chart(canvas.getContext('2d'), config);
      made++;
    });
    status.charts = made;
    if (!made)
      section.appendChild(el('div', { class: 'missing', 'data-missing': 'curves' },
        ['Missing: the run\'s log.jsonl has no epoch lines (training has not finished an epoch).']));
    else if (!(D.runs || []).some(function (r) { return (r.log || []).some(function (l) { return l.stage === 'II' || l.stage === 'III'; }); }))
      section.appendChild(el('div', { class: 'note', text: 'Stage I only: arapd-train --stage all adds the rounds of Stages II and III (their curves).' }));
    return section;
  }

  function evalSection() {
    var section = el('section', { id: 'eval' }, [el('h2', { text: 'Evaluation (arapd-eval)' })]);
    var cols = [['e_r', 'e_r'], ['e_r_opt', 'e_r opt'], ['e_t', 'e_t'], ['d_W', 'd_W'], ['d_n', 'd_n']];
    (D.evals || []).forEach(function (ev) {
      var runs = ev.runs || [];
      var first = runs.length ? runs[0].metrics || {} : {};
      var head = el('tr', {}, [el('th', { text: 'run [checkpoint]' })].concat(cols.map(function (c) {
        var unit = first[c[0]] && first[c[0]].unit;
        return el('th', { text: c[1] + (unit ? ' (' + unit + ')' : '') });
      })).concat([el('th', { text: 'corr P/S' }), el('th', { text: 'N / K' }), el('th', { text: 'train / test' }),
                  el('th', { text: 'time' })]));
      var table = el('table', { class: 'eval' }, [head]);
      var reasons = [];
      runs.forEach(function (r) {
        var m = r.metrics || {};
        var name = String(r.run || '').replace(/\/+$/, '').split('/').pop();
        var row = el('tr', {}, [el('td', { text: name + ' [' + r.checkpoint + ']' })]);
        cols.forEach(function (c) {
          var metric = m[c[0]] || {};
          if (metric.available) row.appendChild(el('td', { class: 'num', text: fmt(metric.value, 2) }));
          else { row.appendChild(el('td', { class: 'na', text: 'n/a', title: metric.reason || '' }));
                 if (metric.reason) reasons.push(name + ': ' + c[1] + ' n/a: ' + metric.reason); }
        });
        var p = m.pearson || {}, s = m.spearman || {};
        row.appendChild(el('td', { class: 'num', text: (p.available ? fmt(p.value, 2) : 'n/a') + ' / ' + (s.available ? fmt(s.value, 2) : 'n/a') }));
        row.appendChild(el('td', { class: 'num', text: r.samples + ' / ' + r.et_samples }));
        row.appendChild(el('td', { class: 'num', text: r.counts ? r.counts.train + ' / ' + r.counts.test : '—' }));
        row.appendChild(el('td', { class: 'num', text: seconds(r.seconds && r.seconds.total) }));
        table.appendChild(row);
      });
      section.appendChild(el('div', { class: 'note', text: ev.file }));
      section.appendChild(table);
      reasons.forEach(function (t) { section.appendChild(el('div', { class: 'note', text: t })); });
    });
    missingBox('eval').forEach(function (b) { section.appendChild(b); });
    return section;
  }

  function configSection() {
    var section = el('section', { id: 'config' }, [el('h2', { text: 'Config' })]);
    (D.runs || []).forEach(function (r, i) {
      var d = el('details', i === 0 ? { open: '' } : {}, [el('summary', { text: r.name + ': config.toml' }),
        el('pre', { class: 'config', text: r.config || '(no config.toml)' })]);
      section.appendChild(d);
    });
    return section;
  }

  function buildPage() {
    document.title = D.title;
    document.getElementById('title').textContent = D.title;
    document.getElementById('subtitle').textContent = 'written by arapd-report on ' + D.generated +
      ((D.runs || []).length > 1 ? ' · compared with ' + D.runs.slice(1).map(function (r) { return r.name; }).join(', ') : '');
    var main = document.getElementById('report');
    var unit = D.length_unit;
    var sections = [
      ['overview', 'Run', overviewSection()],
      ['gallery-random', 'Samples', gallerySection('random', 'Random samples',
        'Shapes drawn from the latent diffusion model and decoded (orange), each beside its nearest training shape (blue-grey; nearest by Chamfer distance, labelled with the Hausdorff distance in ' + unit + ': what d_n measures).')],
      ['gallery-interpolate', 'Interpolation', gallerySection('interpolate', 'Interpolation',
        'Decoded shapes on the segment between the codes of two shapes; the outlined ends are the shapes as the dataset holds them.')],
      ['gallery-reconstruct', 'Reconstructions', gallerySection('reconstruct', 'Reconstructions',
        'Input shape (grey) and its encode-decode reconstruction coloured by per-vertex Euclidean error.')],
      ['curves', 'Curves', curvesSection()],
      ['eval', 'Evaluation', evalSection()],
      ['config', 'Config', configSection()]
    ];
    var toc = document.getElementById('toc');
    sections.forEach(function (s) {
      main.appendChild(s[2]);
      toc.appendChild(el('a', { href: '#' + s[0], text: s[1] }));
    });
    document.getElementById('opt-wireframe').addEventListener('change', function (e) {
      wireframe = e.target.checked;
      cells.forEach(function (c) { c.views.forEach(function (v) { v.wire.visible = wireframe; }); });
      dirty = true;
    });
    optSync = document.getElementById('opt-sync');
    document.getElementById('opt-reset').addEventListener('click', function () { cells.forEach(resetCamera); dirty = true; });
    window.addEventListener('scroll', function () { dirty = true; }, { passive: true });
    window.addEventListener('resize', function () { dirty = true; });
    var foot = document.getElementById('status');
    foot.textContent = status.galleries + ' galleries, ' + status.views + ' shapes, ' + status.charts + ' charts, ' +
      status.missing + ' sections missing · three.js r' + THREE.REVISION + ', Chart.js ' + Chart.version;
    if (status.errors.length) {
      foot.textContent += ' · errors: ' + status.errors.join('; ');
      foot.className = 'bad';
    }
    status.ready = true;
    frame();
  }

  function fail(message) {
    status.errors.push(message);
    var foot = document.getElementById('status');
    if (foot) { foot.textContent = 'ARAPD-RENDER-ERROR: ' + message; foot.className = 'bad'; }
    if (renderMode) document.body.appendChild(el('pre', { id: 'arapd-png-error', text: 'ARAPD-RENDER-ERROR: ' + message }));
    throw new Error(message);
  }

  if (renderMode) {
    renderPngs(Math.max(64, Math.min(2048, parseInt(params.get('size'), 10) || 384)));
  } else {
    renderer = new THREE.WebGLRenderer({ canvas: document.getElementById('arapd-gl'), antialias: true, alpha: true });
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    buildPage();
  }
})();
