#!/usr/bin/env python3
"""Collects the metrics of every evaluated run under EXPERIMENTS_ROOT (runs/protocol) into one
JSON: {experiment: {run: {metric: value, ..., "pc_sweep": [...], "train_seconds": s}}}.

Usage: summary.py EXPERIMENTS_ROOT OUTPUT_JSON
"""
import glob
import json
import os
import sys

root, output = sys.argv[1], sys.argv[2]
summary = {}
for path in sorted(glob.glob(os.path.join(root, "*", "eval", "*.json"))):
    experiment = path.split(os.sep)[-3]
    name = os.path.basename(path)[:-len(".json")]
    with open(path) as f:
        run = json.load(f)["runs"][0]
    entry = {k: m["value"] for k, m in run["metrics"].items() if m["available"]}
    entry["pc_sweep"] = run.get("pc_sweep", [])
    log = os.path.join(root, experiment, "runs", name, "log.jsonl")
    if os.path.exists(log):
        with open(log) as f:
            rows = [json.loads(line) for line in f if line.strip()]
        done = [r["seconds"] for r in rows if r.get("event") == "done" and "decoder_seconds" in r]
        entry["train_seconds"] = sum(done)
    summary.setdefault(experiment, {})[name] = entry
with open(output, "w") as f:
    json.dump(summary, f, indent=1, sort_keys=True)
    f.write("\n")
