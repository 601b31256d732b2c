#!/usr/bin/env python3
"""Pools the seeds of sweep settings across sweep output folders.

A setting run in two sweeps (say seeds 1-2 in one and 3-4 in a follow-up)
is one experiment with more seeds; `shes sweep report` sees one folder at a
time. This reads the evaluation caches that `shes sweep report` and
`tools/sweep_mujoco.py` leave in each run (`RUN/eval-gen-NNNNNN.json`,
`RUN/mujoco-gen-NNNNNN.json`) and prints, for each setting and generation,
the mean ± standard error over all seeds found (the report's statistic:
sample standard deviation over √n), each seed's value, and the difference
from a baseline setting at the same env steps ± the two standard errors
combined. It names the checkpoints' bits fingerprints, and warns when the
pooled runs were trained on different bits.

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
                entry = {
                    "score": v["score"],
                    "score_best": v.get("score_best"),
                    "env_steps": v["env_steps"],
                    "bits": v.get("checkpoint_bits_fingerprint"),
                }
                mujoco = run / f"mujoco-gen-{generation:06}.json"
                if mujoco.exists():
                    m = json.loads(mujoco.read_text())
                    # As the report: only a MuJoCo file of this checkpoint
                    # and these episodes counts.
                    same = all(m.get(k) == v.get(k) for k in ("checkpoint_hash", "eval_episodes", "eval_seed"))
                    if same and m.get("score_best") is not None:
                        entry["mujoco"] = m["score_best"]
                found.setdefault(generation, {})[seed] = entry
    return found


def same_mark(marks, env_steps):
    """The mark of `marks` ({generation: seeds}) at about `env_steps`."""
    for generation, seeds in marks.items():
        steps = min(e["env_steps"] for e in seeds.values())
        if abs(steps - env_steps) <= 0.02 * env_steps:
            return seeds
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="sweep output folders")
    ap.add_argument("--settings", nargs="+", required=True)
    ap.add_argument("--baseline", help="a setting to give differences from")
    args = ap.parse_args()
    for folder in args.folders:
        if not Path(folder).is_dir():
            sys.exit(f"{folder}: no such folder")
    pooled = {s: seed_results(args.folders, s) for s in args.settings}
    for setting, marks in pooled.items():
        if not marks:
            sys.exit(f"{setting}: no evaluated run in {', '.join(args.folders)} (run `shes sweep report` first)")
    bits = {e["bits"] for marks in pooled.values() for seeds in marks.values() for e in seeds.values()}
    print(f"bits fingerprints of the checkpoints: {', '.join(sorted(b or 'none' for b in bits))}")
    if len(bits) > 1:
        print("warning: the pooled runs were trained on different bits")
    for metric in METRICS:
        rows = []
        for setting in args.settings:
            for generation, seeds in sorted(pooled[setting].items()):
                values = {s: e[metric] for s, e in sorted(seeds.items()) if e.get(metric) is not None}
                if not values:
                    continue
                mean, se = mean_stderr(list(values.values()))
                env_steps = min(e["env_steps"] for e in seeds.values())
                diff = ""
                if args.baseline and setting != args.baseline:
                    # Settings with other generation sizes are compared at
                    # the same env steps.
                    base = same_mark(pooled[args.baseline], env_steps)
                    base = [e[metric] for e in (base or {}).values() if e.get(metric) is not None]
                    if base:
                        bm, bse = mean_stderr(base)
                        diff = f"{mean - bm:+.2f} ± {math.hypot(se, bse):.2f}"
                spread = f"± {se:.2f}" if len(values) > 1 else "(one seed)"
                seed_list = ", ".join(f"{s}: {v:.2f}" for s, v in values.items())
                rows.append(
                    f"| {setting} | {generation} ({env_steps / 1e6:.1f} M) | {len(values)} "
                    f"| {mean:.2f} {spread} | {seed_list} | {diff} |"
                )
        if rows:
            print(f"\n{metric}\n\n| setting | generation (env steps) | seeds | mean ± s.e. | each seed | difference |")
            print("|---|---|---|---|---|---|")
            print("\n".join(rows))


if __name__ == "__main__":
    main()
