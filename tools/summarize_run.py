#!/usr/bin/env python3
"""Print a Markdown summary of a shes run folder's metrics.jsonl.

    python3 tools/summarize_run.py RUN [RUN ...]

Per run: generations and env steps reached, wall time, env steps/s, the
first and last controller/primitive fitness means, the goal-reach rate, and
every evaluation score.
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
    evals = [(l["generation"], l["env_steps"], l["eval_score"], l.get("eval_goal_reach_rate"))
             for l in lines if l.get("eval_score") is not None]
    if evals:
        out.append("")
        out.append("| generation | M env steps | eval score | eval goal-reach rate |")
        out.append("|---|---|---|---|")
        for g, s, e, r in evals:
            out.append(f"| {g} | {s / 1e6:.2f} | {e:.2f} | {'' if r is None else f'{r:.3f}'} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    for run in sys.argv[1:]:
        print(summarize(run))
