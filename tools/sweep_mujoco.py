#!/usr/bin/env python3
"""The MuJoCo column of a sweep's report: each run's final checkpoint,
exported (`shes export`) and run in MuJoCo Euler on the sweep's evaluation
episodes (tools/mujoco_rollout.py).

    python3 tools/sweep_mujoco.py configs/sweeps/table1-100m.toml \
        --out docs/runs/table1-100m [--shes target/release/shes] [--all-marks]

Writes RUN/mujoco-gen-NNNNNN.json (mujoco_rollout.py's report, with the
protocol and the checkpoint's SHA-256 and FNV-1a hash, so a second call
skips what is done); `shes sweep report` shows its score_best (else score)
beside shes's when its protocol and FNV-1a hash are those of the
checkpoint it evaluated. Gather
needs the shes Python package (`pip install ./python`) for its apples and
bombs, and `pip install mujoco`.
"""
import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))


def fnv1a(data):
    """64-bit FNV-1a, as `shes` hashes a checkpoint (16 hex digits)."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return f"{h:016x}"


def runs(sweep, out):
    for setting in sorted(sweep["setting"]):
        for seed in sweep["seeds"]:
            yield setting, seed, os.path.join(out, setting, f"seed-{seed}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep")
    ap.add_argument("--out", help="where the runs are (default: runs/<name>)")
    ap.add_argument("--shes", default="target/release/shes")
    ap.add_argument("--all-marks", action="store_true",
                    help="every mark checkpoint, not only the final one")
    args = ap.parse_args()
    with open(args.sweep, "rb") as f:
        sweep = tomllib.load(f)
    out = args.out or os.path.join("runs", sweep["name"])
    episodes = sweep.get("eval_episodes", 50)
    seed = sweep.get("eval_seed", 1000)
    done = 0
    for setting, run_seed, run in runs(sweep, out):
        own = sweep["setting"][setting]
        last = own.get("generations", sweep["generations"])
        marks = own.get("marks", [] if "generations" in own else sweep.get("marks", []))
        marks = sorted(set(marks) | {last}) if args.all_marks else [last]
        for g in marks:
            ckpt = os.path.join(run, "checkpoints", f"gen-{g:06d}.ckpt")
            if not os.path.exists(ckpt):
                continue
            target = os.path.join(run, f"mujoco-gen-{g:06d}.json")
            data = open(ckpt, "rb").read()
            digest = hashlib.sha256(data).hexdigest()
            protocol = {"eval_episodes": episodes, "eval_seed": seed, "checkpoint_sha256": digest,
                        "checkpoint_hash": fnv1a(data)}
            if os.path.exists(target):
                old = json.load(open(target))
                if all(old.get(k) == v for k, v in protocol.items()):
                    continue
            with tempfile.TemporaryDirectory() as tmp:
                policy = os.path.join(tmp, "policy.json")
                subprocess.run([args.shes, "export", "--checkpoint", ckpt, "--out", policy],
                               check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                cmd = [sys.executable, os.path.join(HERE, "mujoco_rollout.py"), policy,
                       "--seed", str(seed), "--episodes", str(episodes), "--integrator", "euler",
                       "--urdf", os.path.join(run, "robot.urdf"),
                       "--params", os.path.join(run, "robot.toml")]
                report = json.loads(subprocess.run(cmd, check=True, capture_output=True,
                                                   text=True).stdout)
            report.update(protocol)
            report["generation"] = g
            with open(target + ".tmp", "w") as f:
                json.dump(report, f, indent=2, sort_keys=True)
                f.write("\n")
            os.replace(target + ".tmp", target)
            done += 1
            best = report.get("score_best", report.get("score"))
            print(f"{setting}/seed-{run_seed} gen {g}: MuJoCo {best:.3f} -> {target}", file=sys.stderr)
    print(f"{done} checkpoint(s) run in MuJoCo", file=sys.stderr)


if __name__ == "__main__":
    main()
