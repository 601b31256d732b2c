#!/usr/bin/env python3
"""Pools the seeds of sweep settings across sweep output folders.

A setting run in two sweeps (say seeds 1-2 in one and 3-4 in a follow-up)
is one experiment with more seeds; `shes sweep report` sees one folder at a
time. This reads the evaluation caches that `shes sweep report` and
`tools/sweep_mujoco.py` leave in each run (`RUN/eval-gen-NNNNNN.json`,
`RUN/mujoco-gen-NNNNNN.json`) and prints, for each setting and generation,
the mean ± standard error over all seeds found (the report's statistic:
sample standard deviation over √n), each seed's value, and the difference
from a baseline setting ± the two standard errors combined.

    python3 tools/sweep_pool.py docs/runs/gather-efficiency docs/runs/gather-efficiency-seeds \\
        --settings shes-gather episodes-1-robot --baseline shes-gather
"""

import argparse
import json
import math
import re
import sys
from pathlib import Path

METRICS = ("score_best", "score", "mujoco")


def mean_stderr(values):
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, 0.0
    var = sum((v - mean) ** 2 for v in values) / (n - 1)
    return mean, math.sqrt(var / n)


def seed_results(folders, setting):
    """{generation: {seed: {metric: value}}} of `setting` over `folders`."""
    found, folder_of = {}, {}
    for folder in folders:
        for run in sorted((Path(folder) / setting).glob("seed-*")):
            seed = int(run.name.removeprefix("seed-"))
            if folder_of.setdefault(seed, run) != run:
                sys.exit(f"{setting} seed {seed} is in two folders: {folder_of[seed]} and {run}")
            for path in run.glob("eval-gen-*.json"):
                generation = int(re.search(r"(\d+)", path.stem).group(1))
                v = json.loads(path.read_text())
                entry = {"score": v["score"], "score_best": v.get("score_best"), "env_steps": v["env_steps"]}
                mujoco = run / f"mujoco-gen-{generation:06}.json"
                if mujoco.exists():
                    m = json.loads(mujoco.read_text())
                    entry["mujoco"] = m.get("score_best", m.get("score"))
                found.setdefault(generation, {})[seed] = entry
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="sweep output folders")
    ap.add_argument("--settings", nargs="+", required=True)
    ap.add_argument("--baseline", help="a setting to give differences from")
    args = ap.parse_args()
    pooled = {s: seed_results(args.folders, s) for s in args.settings}
    for metric in METRICS:
        rows = []
        for setting in args.settings:
            # Settings with other generation sizes are compared mark by
            # mark: the k-th generation evaluated against the baseline's k-th.
            for k, (generation, seeds) in enumerate(sorted(pooled[setting].items())):
                values = {s: e[metric] for s, e in sorted(seeds.items()) if e.get(metric) is not None}
                if not values:
                    continue
                mean, se = mean_stderr(list(values.values()))
                env_steps = max(e["env_steps"] for e in seeds.values()) / 1e6
                diff = ""
                if args.baseline and setting != args.baseline:
                    marks = sorted(pooled[args.baseline].items())
                    if k < len(marks):
                        base = [e[metric] for e in marks[k][1].values() if e.get(metric) is not None]
                        if base:
                            bm, bse = mean_stderr(base)
                            diff = f"{mean - bm:+.2f} ± {math.hypot(se, bse):.2f}"
                seed_list = ", ".join(f"{s}: {v:.2f}" for s, v in values.items())
                rows.append(
                    f"| {setting} | {generation} ({env_steps:.1f} M) | {len(values)} "
                    f"| {mean:.2f} ± {se:.2f} | {seed_list} | {diff} |"
                )
        if rows:
            print(f"\n{metric}\n\n| setting | generation (env steps) | seeds | mean ± s.e. | each seed | difference |")
            print("|---|---|---|---|---|---|")
            print("\n".join(rows))


if __name__ == "__main__":
    main()
