#!/usr/bin/env python3
"""How deep MuJoCo's Ant sinks into the floor under random torques: the
reference for `robot_stays_on_the_floor_under_random_controls` in
tests/physics.rs.

Each run starts from tests/data/start_qpos.txt and applies 500 env steps of
controls uniform in their ranges (seed 1, 2, ...); its figure is the lowest
point of any robot geom over the run. Prints the worst and the median.

    python3 tools/mujoco_penetration.py [--runs 20] [--integrator euler]
"""
import argparse
import os
import sys

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from mujoco_model import build_spec, env_step  # noqa: E402


def lowest_point(model, data, geoms):
    low = np.inf
    for g in geoms:
        z = data.geom_xpos[g][2] - model.geom_size[g][0]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
            z -= abs(axis[2]) * model.geom_size[g][1]
        low = min(low, z)
    return low


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--integrator", default="euler")
    a = ap.parse_args()
    spec, _, _ = build_spec(integrator=a.integrator)
    model = spec.compile()
    with open(os.path.join(HERE, "..", "tests", "data", "start_qpos.txt")) as f:
        qpos0 = [float(x) for x in f.read().replace(",", " ").split()]
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]
    lows = []
    for seed in range(1, a.runs + 1):
        data = mujoco.MjData(model)
        data.qpos[:] = qpos0
        mujoco.mj_forward(model, data)
        rng = np.random.default_rng(seed)
        low = np.inf
        for _ in range(a.steps):
            env_step(model, data, rng.uniform(lo, hi))
            low = min(low, lowest_point(model, data, geoms))
        lows.append(low)
    print(f"MuJoCo {mujoco.__version__} {a.integrator}, {a.runs} runs of {a.steps} steps: "
          f"lowest robot point worst {min(lows):.4f} m, median {np.median(lows):.4f} m")


if __name__ == "__main__":
    main()
