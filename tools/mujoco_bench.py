#!/usr/bin/env python3
"""MuJoCo's env steps/s on the robot files shes uses (Euler, dt 0.02, frame
skip 5), random controls from a fixed seed, one thread, median of --runs,
after a warm-up of up to 500 steps (as `shes bench physics` does).

    python3 tools/mujoco_bench.py [--steps 5000] [--runs 5] [--json]
"""
import argparse
import json
import time

import mujoco
import numpy as np

from mujoco_model import build_spec, env_step


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--integrator", default="euler")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    spec, p, _ = build_spec(integrator=a.integrator)
    model = spec.compile()
    rng = np.random.default_rng(1)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    controls = rng.uniform(lo, hi, size=(a.steps, model.nu))
    # Warm up as `shes bench physics` does before each of its runs.
    data = mujoco.MjData(model)
    for k in range(min(a.steps, 500)):
        env_step(model, data, controls[k])
    rates = []
    for _ in range(a.runs):
        data = mujoco.MjData(model)
        start = time.perf_counter()
        for k in range(a.steps):
            if k and k % 500 == 0:
                mujoco.mj_resetData(model, data)
            env_step(model, data, controls[k])
        rates.append(a.steps / (time.perf_counter() - start))
    rates.sort()
    median = rates[len(rates) // 2]
    if a.json:
        print(json.dumps({"env_steps_per_s": median, "runs": rates, "mujoco": mujoco.__version__}))
    else:
        print(f"MuJoCo {mujoco.__version__}: {median:.0f} env steps/s (median of {a.runs})")


if __name__ == "__main__":
    main()
