#!/usr/bin/python3
"""Prints the rows of interleaved arapd-bench / peers.py runs as markdown tables.

Usage: table.py OUT_DIR ROUNDS   (reads OUT_DIR/arapd-R.json and OUT_DIR/peers-R.json)
Each cell lists the median seconds of every round, so the drift between rounds stays visible.
"""
import json
import os
import sys


def load(path):
    with open(path) as f:
        return json.load(f)


def fmt(s):
    if s >= 1:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.3g} ms"
    return f"{s * 1e6:.3g} us"


def main():
    out, rounds = sys.argv[1], int(sys.argv[2])
    ours, peers = {}, {}
    for r in range(1, rounds + 1):
        for row in load(os.path.join(out, f"arapd-{r}.json")):
            key = (row["kernel"], row["size"])
            ours.setdefault(key, {"row": row, "t": []})["t"].append(row["median_s"])
        p = os.path.join(out, f"peers-{r}.json")
        if os.path.exists(p):
            for row in load(p)["results"]:
                if row.get("extrapolated"):
                    continue
                key = (row["kernel"], row["peer"], row["size"])
                peers.setdefault(key, {"row": row, "t": []})["t"].append(row["median_s"])
    print("| kernel | size | median per round | throughput (last) | max abs err | note |")
    print("|---|---|---|---|---|---|")
    for (kernel, size), v in ours.items():
        row = v["row"]
        print(f"| {kernel} | {size} | {' / '.join(fmt(t) for t in v['t'])} | "
              f"{row['throughput']:.4g} {row['unit']} | {row['max_abs_err']:.2g} | {row.get('note', '')} |")
    print()
    print("| peer kernel | peer | size | median per round |")
    print("|---|---|---|---|")
    for (kernel, peer, size), v in peers.items():
        print(f"| {kernel} | {peer} | {size} | {' / '.join(fmt(t) for t in v['t'])} |")


if __name__ == "__main__":
    main()
