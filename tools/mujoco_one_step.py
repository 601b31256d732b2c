#!/usr/bin/env python3
"""One-step reference data for the "mujoco" solver: states of MuJoCo Euler
rollouts of the Ant (feet on the floor, falls, hinges past their limits)
under random torques, each with its torques and MuJoCo's state one env step
(0.02 s x 5) later.

    python3 tools/mujoco_one_step.py --out tests/data/one_step.mujoco_euler.csv

Rows: qpos (15), qvel (14), controls (8), then the next qpos and qvel.
Each state is stepped from a fresh MjData (no warm start), as shes steps
from a set state. Needs mujoco==4.0.1.
"""
import argparse
import os
import sys

import mujoco
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mujoco_model import build_spec, env_step  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--rollouts", type=int, default=6)
    ap.add_argument("--fallen", type=int, default=2,
                    help="more rollouts from the torso on its side and upside down")
    ap.add_argument("--every", type=int, default=3, help="keep every n-th state")
    a = ap.parse_args()
    spec, _, _ = build_spec()
    m = spec.compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(20261223)
    rows = []
    for r in range(a.rollouts + a.fallen):
        mujoco.mj_resetData(m, d)
        # Start pose: ankles inside their limits; the last ones fallen
        # (rolled 90 degrees, then 180, about x), so that the torso touches.
        d.qpos[2] = 0.6 if r < a.rollouts else 0.3
        d.qpos[7:] = [0, 0.87, 0, -0.87, 0, -0.87, 0, 0.87]
        if r >= a.rollouts:
            roll = np.pi / 2 * (r - a.rollouts + 1)
            d.qpos[3:7] = [np.cos(roll / 2), np.sin(roll / 2), 0, 0]
        # Harder torques in later rollouts, so that some fall and roll.
        scale = 8 + 6 * min(r, a.rollouts)
        ctrl = np.zeros(m.nu)
        states = []
        for t in range(90):
            ctrl = np.clip(0.6 * ctrl + rng.normal(0, scale, m.nu), -30, 30)
            states.append((d.qpos.copy(), d.qvel.copy(), ctrl.copy()))
            env_step(m, d, ctrl)
        for q, v, c in states[:: a.every]:
            mujoco.mj_resetData(m, d)
            d.qpos[:], d.qvel[:] = q, v
            env_step(m, d, c)
            rows.append(np.concatenate([q, v, c, d.qpos, d.qvel]))
    header = ",".join([f"qpos{i}" for i in range(m.nq)] + [f"qvel{i}" for i in range(m.nv)]
                      + [f"ctrl{i}" for i in range(m.nu)] + [f"next_qpos{i}" for i in range(m.nq)]
                      + [f"next_qvel{i}" for i in range(m.nv)])
    np.savetxt(a.out, np.array(rows), delimiter=",", header=header, comments="", fmt="%.17g")
    print(f"{a.out}: {len(rows)} states")


if __name__ == "__main__":
    main()
