#!/usr/bin/env python3
"""Table 2 (issue 19) from arapd-eval JSON files named FAMILY-VARIANT-seedN.json.

Every cell is the mean over the seeds found (with the spread, max - min, when there are
several) of the metric arapd-eval computed from the run: e_r (mm, test clouds to the
reconstructed surfaces), e_t (mm), d_W (cm, against fresh shapes of the family), d_n (cm), and
the share of random surfaces that are genus 0. The paper's Table 2 is printed beside it.

    implicit_table.py EVAL_DIR [EVAL_DIR ...] [--out FILE.md]
"""
import argparse
import json
import pathlib
import re
import statistics

PAPER = {  # paper Table 2: e_r (mm), e_t (mm), d_W (cm), d_n (cm)
    ("human", "SALD"): (7.21, 16.9, 21.8, 10.2),
    ("human", "GenCorres"): (6.31, 16.4, 22.1, 9.89),
    ("human", "ARAPDiffusion"): (6.18, 8.39, 14.8, 10.1),
    ("animal", "SALD"): (8.12, 18.9, 20.5, 11.2),
    ("animal", "GenCorres"): (7.56, 19.1, 21.2, 11.3),
    ("animal", "ARAPDiffusion"): (7.11, 8.91, 16.5, 11.1),
}
VARIANTS = ["SALD", "GenCorres", "ARAPDiffusion"]
METRICS = [("e_r", 2), ("e_t", 1), ("d_W", 2), ("d_n", 2)]
NAME = re.compile(r"^(?P<family>[a-z]+)-(?P<variant>\w+)-seed(?P<seed>\d+)\.json$")


def load(dirs):
    runs = {}
    for d in dirs:
        for path in sorted(pathlib.Path(d).glob("*.json")):
            m = NAME.match(path.name)
            if not m:
                continue
            run = json.loads(path.read_text())["runs"][0]
            key = (m["family"], m["variant"])
            runs.setdefault(key, []).append((int(m["seed"]), run))
    return runs


def cell(runs, metric, digits):
    values = [r["metrics"][metric]["value"] for _, r in runs if r["metrics"][metric]["available"]]
    if not values:
        return "n/a"
    mean = statistics.fmean(values)
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ({max(values) - min(values):.{digits}f})"


def genus_cell(runs):
    shares = []
    for _, r in runs:
        sampled = r["metrics"]["d_n"]["count"]
        if sampled:
            shares.append(r["implicit"]["genus0_surfaces"] / sampled)
    return f"{100 * statistics.fmean(shares):.0f}%" if shares else "n/a"


def table(runs):
    families = sorted({f for f, _ in runs}, key=lambda f: ["human", "animal"].index(f)
                      if f in ("human", "animal") else 9)
    lines = []
    for family in families:
        lines.append(f"\n**{family}** (ours: mean over seeds, spread max - min in brackets; "
                     "paper's Table 2 after the slash)\n")
        lines.append("| variant | seeds | e_r (mm) | e_t (mm) | d_W (cm) | d_n (cm) | genus 0 |")
        lines.append("|---|---|---|---|---|---|---|")
        for variant in VARIANTS + ["HY-LoRA"]:
            rs = runs.get((family, variant), [])
            paper = PAPER.get((family, variant))
            if variant == "HY-LoRA":
                lines.append("| HY-LoRA | - | not run: needs Hunyuan3D 2.5 weights, which cannot "
                             "be obtained here | | | | |")
                continue
            cells = []
            for i, (metric, digits) in enumerate(METRICS):
                ours = cell(rs, metric, digits) if rs else "not run"
                cells.append(f"{ours} / {paper[i]}" if paper else ours)
            seeds = ",".join(str(s) for s, _ in sorted(rs, key=lambda t: t[0])) or "-"
            lines.append(f"| {variant} | {seeds} | " + " | ".join(cells) +
                         f" | {genus_cell(rs) if rs else '-'} |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+")
    parser.add_argument("--out")
    args = parser.parse_args()
    text = table(load(args.dirs))
    if args.out:
        pathlib.Path(args.out).write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main()
