#!/usr/bin/env python3
"""MuJoCo reference trace: the same arguments and CSV as `shes trace`.

    python3 tools/mujoco_trace.py --controls C.csv --out T.csv \
        [--fixed-base] [--init-qpos Q] [--integrator euler|rk4]

Controls: one row per env step (0.1 s = 5 steps of 0.02 s), one column per
actuator in actuator order, header optional. Output: header
`t,qpos0..qpos14,qvel0..qvel13`, the start state at t = 0 first. With
--fixed-base the root is welded at its start pose (its 7 qpos stay at their
start values, its 6 qvel are 0), as in shes.

Tested with mujoco==4.0.1 (pip install mujoco==4.0.1).
"""
import argparse
import csv
import sys

import mujoco
import numpy as np

from mujoco_model import DEFAULT_PARAMS, DEFAULT_URDF, build_spec, env_step


def read_controls(path, width):
    rows = []
    with open(path) as f:
        for line_no, line in enumerate(f, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            fields = [x.strip() for x in line.split(",")]
            try:
                row = [float(x) for x in fields]
            except ValueError:
                if not rows:
                    continue  # header
                sys.exit(f"{path}:{line_no}: not a row of numbers")
            if len(row) != width:
                sys.exit(f"{path}:{line_no}: expected {width} controls, found {len(row)}")
            rows.append(row)
    return rows


def fmt(x):
    return repr(float(x))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controls", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--fixed-base", action="store_true")
    ap.add_argument("--init-qpos")
    ap.add_argument("--integrator", choices=["euler", "rk4", "implicitfast"], default="euler")
    ap.add_argument("--urdf", default=DEFAULT_URDF)
    ap.add_argument("--params", default=DEFAULT_PARAMS)
    args = ap.parse_args()

    spec, p, hinges = build_spec(args.urdf, args.params, args.integrator, args.fixed_base)
    model = spec.compile()
    data = mujoco.MjData(model)
    nh = len(hinges)
    qpos0 = np.zeros(7 + nh)
    qpos0[:3] = p["start_position"]
    qpos0[3] = 1.0
    if args.init_qpos:
        values = [float(x) for x in args.init_qpos.split(",")]
        if len(values) != 7 + nh:
            sys.exit(f"--init-qpos: expected {7 + nh} values, got {len(values)}")
        qpos0[:] = values
        qpos0[3:7] /= np.linalg.norm(qpos0[3:7])
    if args.fixed_base:
        root = model.body(p["root_link"]).id
        model.body_pos[root] = qpos0[:3]
        model.body_quat[root] = qpos0[3:7]
        data.qpos[:] = qpos0[7:]
    else:
        data.qpos[:] = qpos0
    mujoco.mj_forward(model, data)
    controls = read_controls(args.controls, model.nu)

    def state():
        if args.fixed_base:
            return np.concatenate([qpos0[:7], data.qpos, np.zeros(6), data.qvel])
        return np.concatenate([data.qpos, data.qvel])

    env_dt = model.opt.timestep * 5
    with open(args.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t"] + [f"qpos{i}" for i in range(7 + nh)] + [f"qvel{i}" for i in range(6 + nh)])
        w.writerow([fmt(0.0)] + [fmt(x) for x in state()])
        for k, c in enumerate(controls):
            env_step(model, data, c)
            w.writerow([fmt(round((k + 1) * env_dt, 9))] + [fmt(x) for x in state()])
    print(f"wrote {len(controls) + 1} rows to {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
