#!/usr/bin/env python3
"""Issue 17: the markdown tables of docs/benchmarks.md from scripts/experiments/kernels.sh's output.

  python3 scripts/experiments/kernels_table.py OUT    (OUT: kernels.sh's folder)

One row per kernel and size: arapd's median seconds on each ISA path at 1 and 2 threads, the
strongest peer of the same session (peers.json) and the ratio of the peer to arapd's best path.
"""
import json
import os
import sys

# (arapd kernel, arapd size, peer kernel, peer size, peers' rows to take the fastest of)
ROWS = [
    ("chamfer+hausdorff", "N=2048", "chamfer+hausdorff", "N=2048", ["open3d", "cKDTree build+query"]),
    ("chamfer+hausdorff", "N=6890", "chamfer+hausdorff", "N=6890", ["open3d", "cKDTree build+query"]),
    ("chamfer_costmatrix", "100x100 N=2048", "chamfer_costmatrix", "100x100 N=2048", ["cKDTree"]),
    ("chamfer_costmatrix", "2000x2000 N=2048 once", "chamfer_costmatrix", "2000x2000 N=2048", ["cKDTree"]),
    ("marching_cubes", "64^3", "marching_cubes", "64^3", ["vtk", "skimage"]),
    ("marching_cubes", "128^3", "marching_cubes", "128^3", ["vtk", "skimage"]),
    ("marching_cubes", "256^3", "marching_cubes", "256^3", ["vtk", "skimage"]),
    ("exact_ot", "1000x1000 cost=sqeuclid", "exact_ot", "1000x1000 cost=sqeuclid", ["pot", "ot.emd", "scipy"]),
    ("exact_ot", "2000x2000 cost=sqeuclid", "exact_ot", "2000x2000 cost=sqeuclid", ["pot", "ot.emd", "scipy"]),
    ("percentile", "2000x6890 p80", "kth_row", "2000x6890", ["numpy", "torch"]),
    ("rotation_fit_3x3", "B=1000000", "rotfit3x3", "B=1000000", ["torch", "numpy"]),
    ("rotation_fit_mesh", "6762v x 100 pairs", "arap_fit_100shapes", "V=6762", ["torch", "numpy"]),
]


def load_bench(out):
    runs = {}
    for isa in ("avx512", "avx2", "generic"):
        for t in (1, 2):
            path = os.path.join(out, f"bench-{isa}-t{t}.json")
            if os.path.exists(path):
                runs[(isa, t)] = {(r["kernel"], r["size"]): r for r in json.load(open(path))}
        # kernels.sh MATRIX=S: the one-call S x S cost matrix at 2 threads, a run of its own.
        path = os.path.join(out, f"bench-{isa}-matrix.json")
        if os.path.exists(path) and (isa, 2) in runs:
            for r in json.load(open(path)):
                if r["size"].endswith(" once"):
                    runs[(isa, 2)][(r["kernel"], r["size"])] = r
    return runs


def load_peers(out):
    path = os.path.join(out, "peers.json")
    if not os.path.exists(path):
        return []
    data = json.load(open(path))
    return data["results"] if isinstance(data, dict) else data


def fmt(s):
    return "" if s is None else (f"{s * 1e3:.3g} ms" if s < 1 else f"{s:.3g} s")


def main():
    out = sys.argv[1]
    runs, peers = load_bench(out), load_peers(out)
    keys = [k for k in [("avx512", 1), ("avx512", 2), ("avx2", 1), ("avx2", 2), ("generic", 1),
                        ("generic", 2)] if k in runs]
    head = "| kernel | size | " + " | ".join(f"{i} {t}t" for i, t in keys) + \
        " | strongest peer (same session) | peer / arapd avx512, avx2 |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for kernel, size, pk, psize, names in ROWS:
        cells = [runs[k].get((kernel, size), {}).get("median_s") for k in keys]
        cand = [p for p in peers if p.get("kernel") == pk and psize in str(p.get("size", ""))
                and any(n.lower() in str(p.get("peer", "")).lower() for n in names)
                and p.get("median_s")]
        best = min(cand, key=lambda p: p["median_s"]) if cand else None
        ratios = []
        for isa in ("avx512", "avx2"):
            ours = [runs[k].get((kernel, size), {}).get("median_s") for k in keys if k[0] == isa]
            ours = [x for x in ours if x]
            ratios.append(f"{best['median_s'] / min(ours):.1f}x" if best and ours else "")
        peer = (f"{best['peer']}: {fmt(best['median_s'])}"
            + (" (extrapolated)" if best.get("extrapolated") else "")) if best else "n/a"
        print(f"| {kernel} | {size} | " + " | ".join(fmt(c) for c in cells) + f" | {peer} | "
              + ", ".join(ratios) + " |")


if __name__ == "__main__":
    main()
