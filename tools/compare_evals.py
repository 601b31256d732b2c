#!/usr/bin/env python3
"""Print a Markdown table of several runs' evaluations side by side.

    python3 tools/compare_evals.py KEY RUN [RUN ...]

KEY is a metrics.jsonl evaluation key (eval_score, eval_score_best,
eval_goal_reach_rate, eval_mean_progress). The rows are the first run's
evaluation points; each other run is shown at its evaluation nearest in env
steps (with its env steps), so runs of different generation sizes line up.
"""
import json
import os
import sys


def evals(run, key):
    lines = [json.loads(l) for l in open(os.path.join(run, "metrics.jsonl"))]
    return [(l["env_steps"], l[key]) for l in lines if l.get(key) is not None]


def main():
    key, runs = sys.argv[1], sys.argv[2:]
    series = [evals(r, key) for r in runs]
    names = [os.path.basename(os.path.normpath(r)) for r in runs]
    print("| " + " | ".join(f"{n}: M env steps | {key}" for n in names) + " |")
    print("|" + "---|" * (2 * len(runs)))
    for steps, value in series[0]:
        cells = [f"{steps / 1e6:.1f} | {value:.3f}"]
        for other in series[1:]:
            if not other:
                cells.append(" | ")
                continue
            s, v = min(other, key=lambda p: abs(p[0] - steps))
            cells.append(f"{s / 1e6:.1f} | {v:.3f}")
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
