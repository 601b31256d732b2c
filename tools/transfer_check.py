#!/usr/bin/env python3
"""Episode by episode: committed Gather checkpoints evaluated in shes on a
given solver and in MuJoCo 4.0.1 Euler, on the same evaluation episodes.

    python3 tools/transfer_check.py docs/runs/gather-lead-100m docs/runs/table1-100m ... \
        [--solver mujoco] [--episodes 50] [--seed 1000] [--all-marks] \
        [--json docs/measured/transfer_mujoco_solver.json] [--shes target/release/shes]

For each run's final checkpoint (every mark's with --all-marks): `shes eval
--physics` on the solver, and the MuJoCo column of the same episodes (the
run's mujoco-gen-NNNNNN.json when it was made from this checkpoint with
this protocol and lists its episodes' best running totals; otherwise
tools/mujoco_rollout.py runs, its report kept under --cache, not in the
run: a rerun of the harness can differ, episode by episode, from the
report the run's sweep committed, the numpy forward pass's float32 sums
moving a chaotic gait). Prints a table per
checkpoint: score_best mean ± standard error in each, whether they are
within two combined standard errors, falls in each; and the pooled ratio
shes / MuJoCo of score_best over all checkpoints. Needs the shes Python
package (`pip install ./python`) and `pip install mujoco`.
"""
import argparse
import glob
import json
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from sweep_mujoco import fnv1a  # noqa: E402


def mean_se(values):
    n = len(values)
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / (n - 1) if n > 1 else 0.0
    return mean, math.sqrt(var / n)


def checkpoints(run, all_marks):
    marks = sorted(glob.glob(os.path.join(run, "checkpoints", "gen-*.ckpt")))
    if not marks:
        return []
    return marks if all_marks else marks[-1:]


def runs_under(folder):
    """Run folders (those holding checkpoints/) under `folder`."""
    found = []
    for root, dirs, _ in os.walk(folder):
        if "checkpoints" in dirs and os.path.exists(os.path.join(root, "config.toml")):
            found.append(root)
            dirs.clear()
    return sorted(found)


def shes_eval(shes, ckpt, physics, episodes, seed):
    out = subprocess.run([shes, "eval", "--checkpoint", ckpt, "--episodes", str(episodes),
                          "--seed", str(seed), "--physics", physics, "--json"],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def mujoco_eval(shes, ckpt, episodes, seed, cache_dir):
    """The run's MuJoCo report for this checkpoint, or a cached or new one."""
    data = open(ckpt, "rb").read()
    gen = os.path.basename(ckpt)[len("gen-"):-len(".ckpt")]
    own = os.path.join(os.path.dirname(os.path.dirname(ckpt)), f"mujoco-gen-{gen}.json")
    cache = os.path.join(cache_dir, f"{fnv1a(data)}-{episodes}-{seed}.json")
    for path in (own, cache):
        if os.path.exists(path):
            with open(path) as f:
                v = json.load(f)
            if (v.get("checkpoint_hash") == fnv1a(data) and v.get("eval_episodes") == episodes
                    and v.get("eval_seed") == seed and "scores_best" in v):
                return v
    with tempfile.TemporaryDirectory() as tmp:
        policy = os.path.join(tmp, "policy.json")
        subprocess.run([shes, "export", "--checkpoint", ckpt, "--out", policy], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        out = subprocess.run([sys.executable, os.path.join(HERE, "mujoco_rollout.py"), policy,
                              "--seed", str(seed), "--episodes", str(episodes)],
                             check=True, capture_output=True, text=True).stdout
    v = json.loads(out)
    v.update(eval_episodes=episodes, eval_seed=seed, checkpoint_hash=fnv1a(data))
    os.makedirs(cache_dir, exist_ok=True)
    with open(cache, "w") as f:
        f.write(json.dumps(v, indent=1) + "\n")
    return v


def committed_mujoco(ckpt):
    """The run's own committed MuJoCo score_best for this checkpoint, if any."""
    gen = os.path.basename(ckpt)[len("gen-"):-len(".ckpt")]
    own = os.path.join(os.path.dirname(os.path.dirname(ckpt)), f"mujoco-gen-{gen}.json")
    if os.path.exists(own):
        with open(own) as f:
            return json.load(f).get("score_best")
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="sweep or run folders")
    ap.add_argument("--solver", choices=["mujoco", "rapier"], default="mujoco")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--all-marks", action="store_true")
    ap.add_argument("--json", help="also write the rows here")
    ap.add_argument("--cache", default="runs/transfer-cache",
                    help="where MuJoCo reports made here are kept")
    ap.add_argument("--shes", default=os.path.join(os.path.dirname(HERE), "target/release/shes"))
    a = ap.parse_args()
    rows = []
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(f'solver = "{a.solver}"\n')
        physics = f.name
    try:
        for folder in a.folders:
            for run in runs_under(folder):
                for ckpt in checkpoints(run, a.all_marks):
                    s = shes_eval(a.shes, ckpt, physics, a.episodes, a.seed)
                    m = mujoco_eval(a.shes, ckpt, a.episodes, a.seed, a.cache)
                    (sm, sse), (mm, mse) = mean_se(s["scores_best"]), mean_se(m["scores_best"])
                    row = {
                        "checkpoint": os.path.relpath(ckpt),
                        "shes": sm, "shes_se": sse, "shes_falls": s["terminated"],
                        "mujoco": mm, "mujoco_se": mse, "mujoco_falls": m["terminated"],
                        "mujoco_committed": committed_mujoco(ckpt),
                        "within_2se": abs(sm - mm) <= 2 * math.hypot(sse, mse),
                    }
                    rows.append(row)
                    print(f"{row['checkpoint']:72s} shes {sm:5.2f} ± {sse:4.2f} ({row['shes_falls']:2d} falls)"
                          f"  MuJoCo {mm:5.2f} ± {mse:4.2f} ({row['mujoco_falls']:2d} falls)"
                          f"  {'ok' if row['within_2se'] else 'APART'}", flush=True)
    finally:
        os.unlink(physics)
    within = sum(r["within_2se"] for r in rows)
    pooled = sum(r["shes"] for r in rows) / max(sum(r["mujoco"] for r in rows), 1e-12)
    falls = (sum(r["shes_falls"] for r in rows), sum(r["mujoco_falls"] for r in rows))
    summary = {"solver": a.solver, "checkpoints": len(rows), "within_2se": within,
               "pooled_ratio": pooled, "falls_shes": falls[0], "falls_mujoco": falls[1],
               "episodes": a.episodes, "eval_seed": a.seed}
    print(f"{within} of {len(rows)} within two combined standard errors; pooled shes/MuJoCo "
          f"score_best {pooled:.3f}; falls {falls[0]} in shes, {falls[1]} in MuJoCo")
    if a.json:
        with open(a.json, "w") as f:
            f.write(json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
