#!/usr/bin/env python3
"""Print a Markdown summary of a shes run folder's metrics.jsonl.

    python3 tools/summarize_run.py RUN [RUN ...]

Per run: generations and env steps reached, wall time, env steps/s, the
first and last controller/primitive fitness means, the goal-reach rate, and
every evaluation (score ± std, the authors' best running total where it
differs, goal-reach rate, mean progress per goal), and RUN/eval.json when
there is one.
"""
import json
import os
import sys


def summarize(run):
    lines = [json.loads(l) for l in open(os.path.join(run, "metrics.jsonl"))]
    if not lines:
        return f"## {run}\n\nno generations yet\n"
    first, last = lines[0], lines[-1]
    wall = sum(l["wall_s"] for l in lines)
    out = [f"## {os.path.basename(os.path.normpath(run))}", ""]
    out.append(f"- generations: {last['generation']}, env steps: {last['env_steps'] / 1e6:.2f} M, "
               f"wall: {wall / 60:.1f} min, {last['env_steps'] / wall:.0f} env steps/s")
    out.append(f"- controller fitness (mean env return): gen 1 {first['controller_fitness_mean']:.4f}, "
               f"gen {last['generation']} {last['controller_fitness_mean']:.4f} (max {last['controller_fitness_max']:.2f})")
    if last.get("primitive_fitness_mean") is not None:
        out.append(f"- primitive fitness (mean): gen 1 {first['primitive_fitness_mean']:.1f}, "
                   f"gen {last['generation']} {last['primitive_fitness_mean']:.1f}")
        out.append(f"- goal-reach rate in training rollouts: gen 1 {first['goal_reach_rate']:.3f}, "
                   f"gen {last['generation']} {last['goal_reach_rate']:.3f}")
    out.append(f"- failed rollouts: {sum(l['failed_rollouts'] for l in lines)}")
    evals = [l for l in lines if l.get("eval_score") is not None]
    if evals:
        fmt = lambda v, p=3: "" if v is None else f"{v:.{p}f}"
        out.append("")
        out.append("| generation | M env steps | eval score ± std | best running total | goal-reach rate | mean progress |")
        out.append("|---|---|---|---|---|---|")
        for l in evals:
            out.append(f"| {l['generation']} | {l['env_steps'] / 1e6:.2f} | {l['eval_score']:.3f} ± {l.get('eval_score_std', 0):.3f} "
                       f"| {fmt(l.get('eval_score_best'))} | {fmt(l.get('eval_goal_reach_rate'))} | {fmt(l.get('eval_mean_progress'))} |")
    path = os.path.join(run, "eval.json")
    if os.path.exists(path):
        e = json.load(open(path))
        parts = [f"score {e['score']:.3f} ± {e.get('score_std', 0):.3f} over {len(e['scores'])} episodes"]
        for key, name in [("score_best", "best running total"), ("goal_reach_rate", "goal-reach rate"),
                          ("mean_progress", "mean progress per goal")]:
            if e.get(key) is not None:
                parts.append(f"{name} {e[key]:.3f}")
        out.append("")
        out.append(f"eval.json (generation {e['generation']}): " + ", ".join(parts))
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    for run in sys.argv[1:]:
        print(summarize(run))
