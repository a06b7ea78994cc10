#!/usr/bin/env python3
"""Loads an arapd-report folder in headless Chromium and checks what a user would see.

  report_browser_check.py REPORT_DIR --screenshot OUT.png [--serve] [--expect KIND:N ...]
                          [--expect-missing SECTION ...] [--min-charts N]

Fails (exit 1) on any JavaScript exception, console.error/assert, failed resource load or error
log entry; on a gallery whose cells are not all on the page or a view that draws nothing
(window.arapdCheck() renders every view alone and counts non-background pixels); on a canvas
region that is background only in the screenshot; on fewer charts or other missing sections than
expected. Loads the page from disk (file://) and, with --serve, also from a static server on
127.0.0.1. Exit 77 (skipped) when no Chromium is installed.

The browser is driven by the DevTools protocol over --remote-debugging-pipe (file descriptors 3
and 4, NUL-separated JSON), so only the standard library is needed and no port is opened.
"""
import argparse
import base64
import functools
import http.server
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zlib

SKIP = 77


class Browser:
    def __init__(self, program):
        self.profile = tempfile.mkdtemp(prefix="arapd-report-check-")
        to_child, self._write = os.pipe()
        self._read, from_child = os.pipe()

        def wire():  # in the child: the pipe ends become fds 3 (commands) and 4 (replies)
            a, b = os.dup(to_child), os.dup(from_child)
            os.dup2(a, 3)
            os.dup2(b, 4)

        args = [program, "--headless", "--disable-gpu", "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader", "--remote-debugging-pipe", "--no-first-run",
                "--no-default-browser-check", "--disable-extensions", "--mute-audio",
                "--hide-scrollbars", "--user-data-dir=" + self.profile, "about:blank"]
        # Chromium refuses its sandbox as root, and containers often lack the user namespaces it
        # needs; the page loaded is the test's own report.
        args.insert(1, "--no-sandbox")
        self.proc = subprocess.Popen(args, preexec_fn=wire, close_fds=False,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child)
        os.close(from_child)
        self.next_id = 0
        self.results = {}
        self.events = []
        self.cond = threading.Condition()
        threading.Thread(target=self._reader, daemon=True).start()

    def _reader(self):
        pending = b""
        while True:
            chunk = os.read(self._read, 1 << 16)
            if not chunk:
                with self.cond:
                    self.results["closed"] = True
                    self.cond.notify_all()
                return
            pending += chunk
            while b"\0" in pending:
                raw, pending = pending.split(b"\0", 1)
                message = json.loads(raw)
                with self.cond:
                    if "id" in message:
                        self.results[message["id"]] = message
                    else:
                        self.events.append(message)
                    self.cond.notify_all()

    def send(self, method, params=None, session=None, timeout=60):
        self.next_id += 1
        ident = self.next_id
        message = {"id": ident, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._write, json.dumps(message).encode() + b"\0")
        deadline = time.time() + timeout
        with self.cond:
            while ident not in self.results:
                if "closed" in self.results:
                    raise RuntimeError("the browser closed its pipe during " + method)
                left = deadline - time.time()
                if left <= 0:
                    raise RuntimeError(method + " got no reply in %d s" % timeout)
                self.cond.wait(left)
            reply = self.results.pop(ident)
        if "error" in reply:
            raise RuntimeError(method + ": " + json.dumps(reply["error"]))
        return reply.get("result", {})

    def wait_event(self, method, timeout=60):
        deadline = time.time() + timeout
        with self.cond:
            while not any(e.get("method") == method for e in self.events):
                left = deadline - time.time()
                if left <= 0:
                    raise RuntimeError("no " + method + " in %d s" % timeout)
                self.cond.wait(left)

    def close(self):
        try:
            self.send("Browser.close", timeout=10)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        shutil.rmtree(self.profile, ignore_errors=True)


def page_errors(events):
    """JavaScript exceptions, console errors and error log entries (failed loads)."""
    errors = []
    for e in events:
        method, p = e.get("method"), e.get("params", {})
        if method == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            errors.append("exception: " + (d.get("exception", {}).get("description") or d.get("text", "")))
        elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            errors.append("console.%s: %s" % (p["type"], " ".join(
                str(a.get("value", a.get("description", ""))) for a in p.get("args", []))))
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            entry = p["entry"]
            errors.append("log (%s): %s %s" % (entry.get("source"), entry.get("text"), entry.get("url", "")))
    return errors


def png_pixels(data):
    """Decodes an 8-bit RGB/RGBA non-interlaced PNG (what Chromium writes): (width, height,
    channels, rows of bytes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, width = 8, b"", 0
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and color in (2, 6) and interlace == 0, "unexpected PNG format"
            channels = 3 if color == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, prev = [], bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = prev[i]
            c = prev[i - channels] if i >= channels else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, channels, rows


def evaluate(browser, session, expression, await_promise=False):
    result = browser.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                               "awaitPromise": await_promise}, session)
    if "exceptionDetails" in result:
        raise RuntimeError("evaluating %s: %s" % (expression, result["exceptionDetails"].get("text")))
    return result.get("result", {}).get("value")


def check_page(browser, url, args, screenshot):
    problems = []
    target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = browser.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
    for domain in ("Runtime.enable", "Log.enable", "Page.enable"):
        browser.send(domain, session=session)
    browser.send("Emulation.setDeviceMetricsOverride",
                 {"width": 1280, "height": 900, "deviceScaleFactor": 1, "mobile": False}, session)
    browser.events.clear()
    browser.send("Page.navigate", {"url": url}, session)
    browser.wait_event("Page.loadEventFired")
    deadline = time.time() + 30
    while not evaluate(browser, session, "!!(window.ARAPD_STATUS && window.ARAPD_STATUS.ready)"):
        if time.time() > deadline or (page_errors(browser.events) and time.time() > deadline - 25):
            problems.append("the page never became ready (window.ARAPD_STATUS.ready)")
            break
        time.sleep(0.2)
    next_frame = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))"
    # A viewport as tall as the page, so the screenshot shows every section with its 3-D views.
    height = min(int(evaluate(browser, session, "document.documentElement.scrollHeight") or 900), 8000)
    browser.send("Emulation.setDeviceMetricsOverride",
                 {"width": 1280, "height": height, "deviceScaleFactor": 1, "mobile": False}, session)
    evaluate(browser, session, next_frame, await_promise=True)
    evaluate(browser, session, next_frame, await_promise=True)
    check = evaluate(browser, session, "JSON.stringify(window.arapdCheck ? window.arapdCheck() : null)")
    check = json.loads(check) if check else None
    evaluate(browser, session, next_frame, await_promise=True)
    shot = base64.b64decode(browser.send("Page.captureScreenshot", {"format": "png"}, session)["data"])
    if screenshot:
        with open(screenshot, "wb") as f:
            f.write(shot)
    # Pixels of the screenshot inside the first view of every gallery: not background only.
    rects = evaluate(browser, session, """JSON.stringify(Array.from(document.querySelectorAll('.gallery'))
        .map(g => { const v = g.querySelector('.view'); if (!v) return null;
                    const r = v.getBoundingClientRect();
                    return {gallery: g.id, x: r.left, y: r.top, w: r.width, h: r.height}; }))""")
    rects = [r for r in json.loads(rects) if r]
    for r in rects:
        # The region as the browser composited it (canvas over the page), one small PNG each.
        clip = {"x": r["x"], "y": r["y"], "width": r["w"], "height": r["h"], "scale": 1}
        part = base64.b64decode(browser.send("Page.captureScreenshot", {"format": "png", "clip": clip},
                                             session)["data"])
        width, height, channels, rows = png_pixels(part)
        colors, drawn, total = set(), 0, 0
        for y in range(2, height - 2, 2):
            for x in range(2, width - 2, 2):
                px = rows[y][x * channels:x * channels + 3]
                colors.add(px)
                total += 1
                if sum(abs(c - 255) for c in px) > 24:
                    drawn += 1
        if len(colors) < 16 or drawn < 0.02 * total:
            problems.append("screenshot: the first view of %s is background only (%d colours, %d of %d "
                            "pixels drawn)" % (r["gallery"], len(colors), drawn, total))
    errors = page_errors(browser.events)
    errors += ["page: " + e for e in (check or {}).get("status", {}).get("errors", [])]
    problems += errors
    if check is None:
        problems.append("window.arapdCheck is missing (report.js did not run)")
        return problems, None
    for v in check["views"]:
        if v["pixels"] < 40:
            problems.append("view '%s' of %s (%s) draws %d pixels" % (v["view"], v["gallery"], v["cell"], v["pixels"]))
    for gallery, n in check["expected_cells"].items():
        if check["shown_cells"].get(gallery, 0) != n:
            problems.append("%s: %d of its %d cells are on the page" % (gallery, check["shown_cells"].get(gallery, 0), n))
    kinds = {}
    for gallery, n in check["expected_cells"].items():
        kind = gallery.rsplit("_", 1)[0]
        kinds[kind] = kinds.get(kind, 0) + n
    for want in args.expect:
        kind, n = want.split(":")
        if kinds.get(kind, 0) != int(n):
            problems.append("expected %s %s cells, the report has %d" % (n, kind, kinds.get(kind, 0)))
    if sorted(check["missing"]) != sorted(args.expect_missing):
        problems.append("sections marked missing: %s, expected %s" % (check["missing"], args.expect_missing))
    shown_missing = evaluate(browser, session, "document.querySelectorAll('.missing').length")
    if shown_missing < len(args.expect_missing):
        problems.append("%d missing-section boxes on the page, expected %d" % (shown_missing, len(args.expect_missing)))
    if check["charts"] < args.min_charts:
        problems.append("%d charts, expected at least %d" % (check["charts"], args.min_charts))
    browser.send("Target.closeTarget", {"targetId": target})
    return problems, check


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("report")
    parser.add_argument("--screenshot", default="")
    parser.add_argument("--serve", action="store_true", help="also load it from a static server")
    parser.add_argument("--expect", action="append", default=[], metavar="KIND:N")
    parser.add_argument("--expect-missing", nargs="*", default=[])
    parser.add_argument("--min-charts", type=int, default=1)
    parser.add_argument("--chromium", default=os.environ.get("ARAPD_CHROMIUM", ""))
    args = parser.parse_args()
    program = args.chromium or next((p for p in ("chromium", "chromium-browser", "google-chrome")
                                     if shutil.which(p)), None)
    if not program:
        print("skipped: no Chromium installed (Debian: apt-get install chromium, or scripts/install-deps.sh)")
        return SKIP
    index = os.path.join(os.path.abspath(args.report), "index.html")
    if not os.path.isfile(index):
        print("FAIL: %s does not exist" % index)
        return 1
    started = time.time()
    browser = Browser(program)
    failures = []
    server = None
    try:
        problems, check = check_page(browser, "file://" + index, args, args.screenshot)
        failures += ["file://: " + p for p in problems]
        if check:
            print("file://: %d views drawn, cells %s, %d charts, missing %s" % (
                len(check["views"]), check["shown_cells"], check["charts"], check["missing"]))
        if args.serve:
            class Quiet(http.server.SimpleHTTPRequestHandler):
                def log_message(self, *a):
                    pass
            handler = functools.partial(Quiet, directory=args.report)
            server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
            threading.Thread(target=server.serve_forever, daemon=True).start()
            url = "http://127.0.0.1:%d/index.html" % server.server_address[1]
            problems, check = check_page(browser, url, args, "")
            failures += ["http://: " + p for p in problems]
            if check:
                print("http://: %d views drawn" % len(check["views"]))
    finally:
        browser.close()
        if server:
            server.shutdown()
    if args.screenshot:
        print("screenshot: " + args.screenshot)
    for f in failures:
        print("FAIL: " + f)
    print("%s in %.1f s" % ("FAILED" if failures else "passed", time.time() - started))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
