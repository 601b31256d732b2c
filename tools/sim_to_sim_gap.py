#!/usr/bin/env python3
"""The sim-to-sim gap of a Flagrun walker or a Gather hierarchy with its
uncertainty.

    python3 tools/sim_to_sim_gap.py shes.json mujoco.json [--resamples 10000]

Both files are `tools/mujoco_rollout.py` outputs on the same episodes (one
with `--engine shes`, one in MuJoCo): Flagrun on the same fixed flags,
Gather on the same evaluation seed, so episode e is the same episode in
both. Prints the mean progress per flag (Flagrun) or the mean score
(Gather) in each, their ratio − 1 (the gap), and a 95% interval of the gap
from a paired bootstrap over the episodes (standard library only).
"""
import argparse
import json
import math
import random


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reference")
    ap.add_argument("other")
    ap.add_argument("--resamples", type=int, default=10_000)
    a = ap.parse_args()
    def episodes(path):
        report = json.load(open(path))
        task = report.get("task")
        if task == "flagrun":  # (progress, flags) per episode
            return task, report["progress"]
        if task == "gather":  # a score per episode
            return task, [(score, 1.0) for score in report["scores"]]
        raise SystemExit(f"{path}: a Flagrun or Gather rollout is needed, not task {task!r}")

    (ref_task, ref), (other_task, other) = (episodes(p) for p in (a.reference, a.other))
    if ref_task != other_task:
        raise SystemExit(f"the two files are of different tasks: {ref_task}, {other_task}")
    if len(ref) != len(other):
        raise SystemExit("the two files hold different episode counts")
    pairs = list(zip(ref, other))

    def gap(sample):
        r = sum(p[0][0] for p in sample) / sum(p[0][1] for p in sample)
        o = sum(p[1][0] for p in sample) / sum(p[1][1] for p in sample)
        return r, o, (o / r - 1 if r > 0 else None)

    r, o, g = gap(pairs)
    if g is None:
        raise SystemExit(f"{a.reference}: its mean is not positive, so no ratio can be taken")
    rng = random.Random(0)
    draws = [gap([rng.choice(pairs) for _ in pairs])[2] for _ in range(a.resamples)]
    # A Gather resample whose reference mean is not positive has no ratio; it
    # counts as the lowest gap (the other engine cannot do worse than "none").
    draws = sorted(-math.inf if d is None else d for d in draws)
    lo, hi = draws[int(0.025 * a.resamples)], draws[int(0.975 * a.resamples) - 1]
    measure = {"flagrun": "mean progress per flag", "gather": "mean score"}[ref_task]
    print(json.dumps({"measure": measure, "reference": r, "other": o, "gap": g, "gap_95": [lo, hi]}))


if __name__ == "__main__":
    main()
