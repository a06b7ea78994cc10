#!/usr/bin/env python3
"""Writes docs/results.md from the evaluations of scripts/experiments/paper_table.sh.

Usage: results.py EXPERIMENTS_DIR OUTPUT_MD

Reads EXPERIMENTS_DIR/eval/<data>-<variant>-seed<s>.json (arapd-eval --json) and the runs'
log.jsonl (wall times, per-round convergence), and lays them out as the paper's Table 1
(e_r, e_t in mm; d_W, d_n in cm; mean over seeds, with the seed count), the data-efficiency
table and the convergence of ARAPDiffusion's rounds. Standard library only.
"""
import glob
import json
import os
import platform
import subprocess
import sys
from collections import defaultdict

VARIANTS = ["ARAPDiffusion", "NoReg", "NoDeReg", "NoLaReg", "AlterDiff", "ARAPReg"]
METRICS = [("e_r", "e_r"), ("e_r opt", "e_r_opt"), ("e_t", "e_t"), ("d_W", "d_W"),
           ("d_W train", "d_W_train"), ("d_n", "d_n"), ("corr (S)", "spearman")]


def load(experiments):
    results = defaultdict(list)  # (data, variant) -> [run json]
    for path in sorted(glob.glob(os.path.join(experiments, "eval", "*.json"))):
        name = os.path.basename(path)[:-len(".json")]
        data, variant, seed = name.rsplit("-", 2)
        with open(path) as f:
            doc = json.load(f)
        run = doc["runs"][0]
        run["_seed"] = seed
        run["_name"] = name
        run["_log"] = read_log(os.path.join(experiments, "runs", name, "log.jsonl"))
        results[(data, variant)].append(run)
    return results


def read_log(path):
    rows = []
    if os.path.exists(path):
        with open(path) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    return rows


def train_seconds(log):
    """Wall time of the training: the arapd-train calls' own totals (resumes add up)."""
    calls = [r["seconds"] for r in log if r.get("event") == "done" and "decoder_seconds" in r]
    if calls:
        return sum(calls)
    return sum(r.get("seconds", 0.0) for r in log if "epoch" in r and "event" not in r)


def metric_values(runs, key):
    return [r["metrics"][key]["value"] for r in runs
            if key in r["metrics"] and r["metrics"][key]["available"]]


def mean_metric(runs, key):
    values = metric_values(runs, key)
    if not values:
        return None
    return sum(values) / len(values)


def std_metric(runs, key):
    """Sample standard deviation over the seeds (None below two)."""
    values = metric_values(runs, key)
    if len(values) < 2:
        return None
    m = sum(values) / len(values)
    return (sum((v - m) ** 2 for v in values) / (len(values) - 1)) ** 0.5


def cell(runs, key, digits):
    m, s = mean_metric(runs, key), std_metric(runs, key)
    if m is None:
        return "n/a"
    return fmt(m, digits) if s is None else f"{fmt(m, digits)} ± {fmt(s, digits)}"


def claims(results, families):
    """The paper's claims, each tested beyond two seed standard deviations (the larger of the
    two runs' spreads); needs two seeds or more of every variant involved."""
    lines = []

    def compare(d, better, worse, key):
        a, b = results.get((d, better), []), results.get((d, worse), [])
        ma, mb = mean_metric(a, key), mean_metric(b, key)
        sa, sb = std_metric(a, key), std_metric(b, key)
        if ma is None or mb is None:
            return None, "not measured"
        if sa is None or sb is None:
            return None, f"{fmt(ma)} vs {fmt(mb)}, fewer than 2 seeds"
        margin = 2 * max(sa, sb)
        state = "holds" if mb - ma > margin else ("reversed" if ma - mb > margin else "within")
        return state, f"{fmt(ma)} vs {fmt(mb)} (2 std = {fmt(margin)})"

    def verdict(parts):
        # holds: every asserted difference beyond 2 std; reversed: one goes the other way beyond
        # 2 std; within: otherwise (the seeds cannot tell); undecided: not measured enough.
        states = [h for h, _ in parts]
        if any(h is None for h in states):
            return "undecided"
        if all(h == "holds" for h in states):
            return "holds"
        return "reversed" if "reversed" in states else "within the seed spread"

    order = ["ARAPDiffusion", "NoLaReg", "NoDeReg", "NoReg"]
    for d in families:
        for key, label in (("e_t", "e_t (mm)"), ("d_W", "d_W (cm)")):
            parts = [compare(d, order[i], order[i + 1], key) for i in range(3)]
            lines.append(f"| {d} | ARAPDiff < NoLaReg < NoDeReg < NoReg on {label} | "
                         f"{verdict(parts)} | " + "; ".join(t for _, t in parts) + " |")
        for key, label, _ in (("e_r", "e_r", 0), ("e_t", "e_t", 0), ("d_W", "d_W", 0),
                              ("d_n", "d_n", 0)):
            part = compare(d, "ARAPDiffusion", "ARAPReg", key)
            lines.append(f"| {d} | ARAPDiff beats ARAPReg on {label} | {verdict([part])} | "
                         f"{part[1]} |")
        runs = results.get((d, "ARAPDiffusion"), [])
        m, sd = mean_metric(runs, "spearman"), std_metric(runs, "spearman")
        if m is None:
            lines.append(f"| {d} | corr(r_deform, e_t) > 0.8 | undecided | not measured |")
        elif sd is None:
            lines.append(f"| {d} | corr(r_deform, e_t) > 0.8 | undecided | "
                         f"{m:.3f}, fewer than 2 seeds |")
        else:
            v = "holds" if m - 2 * sd > 0.8 else ("fails" if m + 2 * sd < 0.8 else
                                                  "within the seed spread")
            lines.append(f"| {d} | corr(r_deform, e_t) > 0.8 (Spearman) | {v} | "
                         f"{m:.3f} ± {sd:.3f} |")
    if not lines:
        return ""
    return "\n".join(["| data | claim | verdict | means (2 std) |", "|---|---|---|---|"] + lines)


def efficiency_claims(results):
    """The paper's data-efficiency claim (ARAPDiffusion on 50% of the shapes is about NoReg on
    100%) and ARAPDiffusion against NoReg at each size, beyond two seed standard deviations."""
    def side(a, b, key):
        ma, mb = mean_metric(a, key), mean_metric(b, key)
        sa, sb = std_metric(a, key), std_metric(b, key)
        if ma is None or mb is None:
            return "not measured", ""
        if sa is None or sb is None:
            return "undecided", f"{fmt(ma)} vs {fmt(mb)}, fewer than 2 seeds"
        margin = 2 * max(sa, sb)
        text = f"{fmt(ma)} vs {fmt(mb)} (2 std = {fmt(margin)})"
        if ma - mb > margin:
            return "worse", text
        if mb - ma > margin:
            return "better", text
        return "within", text

    lines = ["| claim | metric | verdict | means (2 std) |", "|---|---|---|---|"]
    for key, label in (("e_t", "e_t (mm)"), ("d_W", "d_W (cm)")):
        state, text = side(results.get(("human-50", "ARAPDiffusion"), []),
                           results.get(("human", "NoReg"), []), key)
        verdict = {"within": "not rejected (equal within the seed spread)",
                   "better": "holds (better)", "worse": "fails"}.get(state, state)
        lines.append(f"| ARAPDiff at 50% ~ NoReg at 100% | {label} | {verdict} | {text} |")
        for d in ("human-50", "human", "human-200"):
            state, text = side(results.get((d, "ARAPDiffusion"), []),
                               results.get((d, "NoReg"), []), key)
            verdict = {"within": "within the seed spread", "better": "holds",
                       "worse": "reversed"}.get(state, state)
            lines.append(f"| ARAPDiff < NoReg on {d} | {label} | {verdict} | {text} |")
    return lines + [""]


def fmt(x, digits=2):
    return "n/a" if x is None else f"{x:.{digits}f}"


def table(results, datasets, title_units):
    lines = []
    header = "| variant | " + " | ".join(
        f"{d} {label}" for d in datasets for label, _ in METRICS) + " | seeds (" + "/".join(
            datasets) + ") |"
    lines.append(header)
    lines.append("|" + "---|" * (2 + len(datasets) * len(METRICS)))
    for variant in VARIANTS:
        cells = []
        seeds = []
        for d in datasets:
            runs = results.get((d, variant), [])
            seeds.append(str(len(runs)))
            for _, key in METRICS:
                cells.append(cell(runs, key, 3 if key == "spearman" else 2))
        if any(n != "0" for n in seeds):
            lines.append(f"| {variant} | " + " | ".join(cells) + " | " + "/".join(seeds) + " |")
    return "\n".join(lines)


def pc_sweep_table(results, datasets):
    """Fig. 4(b): mean Spearman correlation against r_deform's p_c, per variant."""
    levels = sorted({c["p_c"] for runs in results.values() for r in runs
                     for c in r.get("pc_sweep", [])})
    if not levels:
        return ""
    lines = ["| data | variant | runs | " + " | ".join(f"p_c {p:g}" for p in levels) + " |",
             "|" + "---|" * (3 + len(levels))]
    for d in datasets:
        for variant in VARIANTS:
            runs = [r for r in results.get((d, variant), []) if r.get("pc_sweep")]
            if not runs:
                continue
            cells = []
            for p in levels:
                vals = [c["spearman"] for r in runs for c in r["pc_sweep"]
                        if c["p_c"] == p and c["spearman"] is not None]
                cells.append(fmt(sum(vals) / len(vals), 3) if vals else "n/a")
            lines.append(f"| {d} | {variant} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def settings(results):
    """The evaluation sizes the runs were measured with (from their eval JSONs)."""
    seen = set()
    for runs in results.values():
        for r in runs:
            ref = r.get("reference", {}).get("shapes", 0)
            seen.add((r["samples"], r["et_samples"], ref))
    parts = []
    for n, k, ref in sorted(seen):
        parts.append(f"N = {n} generated shapes for d_W and d_n, e_t and corr over the first "
                     f"{k}, d_W against " + (f"R = {ref} fresh shapes of the family's generator"
                                             if ref else "the training shapes only"))
    return "; ".join(parts)


def machine():
    try:
        cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        model = next((l.split(":", 1)[1].strip() for l in cpu.splitlines()
                      if l.startswith("Model name")), platform.processor())
    except OSError:
        model = platform.processor()
    return f"{model}, {os.cpu_count()} vCPUs, {platform.system()} {platform.release()}"


def main():
    experiments, output = sys.argv[1], sys.argv[2]
    # Optional third argument: the config and command that produced the runs, for the header.
    about = sys.argv[3] if len(sys.argv) > 3 else (
        "configs/small.toml, `scripts/experiments/paper_table.sh`")
    # Further arguments LABEL=DIR: experiment folders of ARAPDiffusion under other settings,
    # laid out against this folder's ARAPDiffusion and NoReg rows (the diagnosis table).
    extra = [a.rsplit("=", 1) for a in sys.argv[4:]]
    results = load(experiments)
    out = ["# Results: the paper's Table 1 on our data", "",
           "Written by `scripts/experiments/results.py` from the evaluations of "
           f"`scripts/experiments/paper_table.sh` ({about}; built-in families of "
           "1500 vertices, 220 shapes, 198 train / 22 test, dataset seed 1; every variant is "
           "`arapd-train --variant NAME` with equal training epochs). Units as the "
           "paper's Table 1: e_r and e_t in mm, d_W and d_n in cm; corr is Spearman's "
           "correlation of r_deform with the per-shape e_t. Metric definitions and protocol: "
           "docs/evaluation.md. Evaluation: " + settings(results) + ". Machine: " + machine() +
           ".", ""]
    families = [d for d in ("human", "animal") if any(k[0] == d for k in results)]
    if families:
        out += ["## Table 1 layout", "", "Cells are mean ± sample standard deviation over the "
                "training seeds (the last column counts them; a single seed shows its value).",
                "", table(results, families, True), ""]
        tested = claims(results, families)
        if tested:
            out += ["## The paper's claims, against the seed spread", "",
                    "A claim holds here when every difference it asserts exceeds two standard "
                    "deviations of the seed spread (the larger of the two variants'); reversed "
                    "when one goes the other way by as much; within the seed spread otherwise.",
                    "",
                    tested, ""]
    sweep = pc_sweep_table(results, families)
    if sweep:
        out += ["## Correlation against the percentile p_c (paper Fig. 4b)", "",
                "Spearman correlation of r_deform with e_t, recomputing r_deform at each p_c on "
                "the same samples and fits (`arapd-eval --pc-sweep`), mean over the runs.", "",
                sweep, ""]
    if extra and families:
        keys = [("e_r", "e_r"), ("e_t", "e_t"), ("d_W", "d_W"), ("d_W train", "d_W_train"),
                ("d_n", "d_n"), ("corr (S)", "spearman")]
        out += ["## Diagnosis: ARAPDiffusion under other settings", "",
                "Each row: the same training seeds and evaluation, one setting changed "
                "(`SET=...` of paper_table.sh); NoReg and ARAPDiffusion as above for reference.",
                "", "| data | setting | seeds | " + " | ".join(l for l, _ in keys) + " |",
                "|" + "---|" * (3 + len(keys))]
        for d in families:
            rows = [("NoReg (reference)", results.get((d, "NoReg"), [])),
                    ("ARAPDiffusion (shipped)", results.get((d, "ARAPDiffusion"), []))]
            for label, folder in extra:
                rows.append((label, load(folder).get((d, "ARAPDiffusion"), [])))
            for label, runs in rows:
                if runs:
                    out.append(f"| {d} | {label} | {len(runs)} | " + " | ".join(
                        cell(runs, k, 3 if k == "spearman" else 2) for _, k in keys) + " |")
        out.append("")
    efficiency = [d for d in ("human-50", "human", "human-200") if any(k[0] == d for k in results)]
    if len(efficiency) > 1:
        out += ["## Data efficiency (human; 50% / 100% / 200% of the training shapes)", "",
                "Mean ± sample standard deviation over the seeds (their count in brackets); "
                "e_t in mm, d_W in cm (against fresh family shapes).", "",
                "| variant | " + " | ".join(f"{d} e_t | {d} d_W" for d in efficiency) + " |",
                "|" + "---|" * (1 + 2 * len(efficiency))]
        for variant in ("ARAPDiffusion", "NoReg"):
            cells = []
            for d in efficiency:
                runs = results.get((d, variant), [])
                cells += [f"{cell(runs, 'e_t', 2)} ({len(runs)})", cell(runs, "d_W", 2)]
            out.append(f"| {variant} | " + " | ".join(cells) + " |")
        out.append("")
        out += efficiency_claims(results)
    out += ["## Runs", "", "e_t (test) is the same body-model fit on the dataset's real test "
            "shapes: the floor of e_t.", "",
            "| run | train shapes | samples | e_t samples | e_t (test) mm | train (s) | eval (s) |",
            "|---|---|---|---|---|---|---|"]
    for key in sorted(results):
        for r in results[key]:
            floor = r["metrics"].get("e_t_test", {}).get("value")
            out.append(f"| {r['_name']} | {r['counts']['train']} | {r['samples']} | "
                       f"{r['et_samples']} | {fmt(floor)} | {train_seconds(r['_log']):.0f} | "
                       f"{r['seconds']['total']:.0f} |")
    out.append("")
    conv = [(k, r) for k, runs in results.items() for r in runs if k[1] == "ARAPDiffusion"]
    if conv:
        out += ["## Convergence of the rounds (ARAPDiffusion; estimates from the training log)",
                "", "d_W and e_t here are the per-round estimates of `stages.eval_samples` / "
                "`eval_fits` (data units converted to cm / mm), not the final evaluation.", "",
                "| run | round | l_reg | mean w | d_W (cm) | e_t (mm) |", "|---|---|---|---|---|---|"]
        for (d, _), r in sorted(conv, key=lambda x: x[1]["_name"]):
            for row in r["_log"]:
                if row.get("event") == "round":
                    dw = row.get("d_W")
                    et = row.get("e_t")
                    out.append(f"| {r['_name']} | {row['round']} | {fmt(row.get('l_reg'), 3)} | "
                               f"{fmt(row.get('mean_w'), 3)} | "
                               f"{fmt(None if dw is None else 100 * dw)} | "
                               f"{fmt(None if et is None else 1000 * et)} |")
        out.append("")
    notes = os.path.join(os.path.dirname(os.path.abspath(__file__)), "notes.md")
    if os.path.exists(notes):
        with open(notes) as f:
            out += [f.read().rstrip(), ""]
    tmp = output + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(tmp, output)


if __name__ == "__main__":
    main()
