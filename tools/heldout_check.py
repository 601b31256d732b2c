#!/usr/bin/env python3
"""A held-out check of shes's physics against MuJoCo, on control sequences
drawn fresh from a seed (none of them is in tests/data/).

For each seed it draws
- a fixed-base run of the validation kind: 2 s of sinusoidal torques, one
  per actuator, with random amplitudes (3-5 N m), frequencies (1-3 Hz) and
  phases; figure: joint-angle RMS;
- a settling run: 2 s of zero torque from the validation start pose with
  the hips turned by up to ±0.1 rad and the ankles moved by up to ±0.05 rad;
  figure: |torso height difference| at 2 s;
- an open-loop trot: the validation trot with each parameter drawn within
  ±10% of its value (hip and ankle amplitude 10, 1 Hz, ankle bias 5);
  figure: relative difference of the forward displacement at 10 s (a trot
  that falls over or does not walk in MuJoCo is redrawn),
then compares `shes trace` with MuJoCo (RK4 by default) and reports the
worst figure of each kind over the seeds against the tolerances:
0.005 rad, 0.01 m, 5%. Exit status 1 if one is exceeded. Each line also
gives MuJoCo's Euler against its RK4 on the same case: how far two
integrations of the same model drift apart on it (trots are chaotic).

    python3 tools/heldout_check.py [--shes target/release/shes] [--seeds 101 102 ...]
        [--integrator rk4|euler] [--physics FILE.toml] [--json]

--physics passes a physics file to `shes trace` (as `shes eval --physics`
reads it), to measure a calibration without a rebuild. The MuJoCo side
keeps its 0.1 s env step, so the file must not change `timestep` or
`frame_skip` (refused).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import mujoco  # noqa: E402

from make_test_controls import trot, write  # noqa: E402
from mujoco_model import build_spec, env_step  # noqa: E402

DATA = os.path.join(HERE, "..", "tests", "data")
OTHER = {"rk4": "euler", "euler": "rk4"}
TOLERANCE = {"fixed_rms_rad": 0.005, "settle_gap_m": 0.01, "trot_rel": 0.05}
DT = 0.1
PHYSICS = []  # extra `shes trace` arguments: ["--physics", FILE] when given


def read_qpos(name):
    with open(os.path.join(DATA, name)) as f:
        return [float(x) for x in f.read().replace(",", " ").split()]


def mujoco_trace(controls, qpos0, fixed_base, integrator):
    spec, params, _ = build_spec(integrator=integrator, fixed_base=fixed_base)
    model = spec.compile()
    if fixed_base:  # the root welded at qpos0's pose, as shes trace --fixed-base
        root = model.body(params["root_link"]).id
        model.body_pos[root] = qpos0[:3]
        model.body_quat[root] = qpos0[3:7]
    data = mujoco.MjData(model)
    if fixed_base:
        data.qpos[:] = qpos0[7:]
    else:
        data.qpos[:] = qpos0
    mujoco.mj_forward(model, data)
    rows = [np.array(data.qpos)]
    for c in controls:
        env_step(model, data, np.asarray(c))
        rows.append(np.array(data.qpos))
    return np.array(rows)


def shes_trace(binary, controls, qpos0, fixed_base, workdir):
    cpath = os.path.join(workdir, "c.csv")
    tpath = os.path.join(workdir, "t.csv")
    write(cpath, controls)
    cmd = [binary, "trace", "--controls", cpath, "--out", tpath,
           "--init-qpos", ",".join(repr(x) for x in qpos0)]
    if fixed_base:
        cmd.append("--fixed-base")
    cmd += PHYSICS
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"shes trace failed (exit {done.returncode}):\n{done.stderr}")
    rows = np.loadtxt(tpath, delimiter=",", skiprows=1)
    return rows[:, 1:16]  # qpos columns


def fixed_case(rng):
    amp = rng.uniform(3.0, 5.0, 8)
    freq = rng.uniform(1.0, 3.0, 8)
    phase = rng.uniform(0.0, 2 * math.pi, 8)
    return [list(amp * np.cos(2 * math.pi * freq * k * DT + phase)) for k in range(20)]


def settle_start(rng, qpos0):
    q = list(qpos0)
    for i in range(8):  # hinges in qpos order: hip_1, ankle_1, ..., hip_4, ankle_4
        q[7 + i] += rng.uniform(-0.1, 0.1) if i % 2 == 0 else rng.uniform(-0.05, 0.05)
    return q


def run_seed(seed, binary, integrator, workdir):
    rng = np.random.default_rng(seed)
    q_fixed = read_qpos("fixed_base_qpos.txt")
    q_free = read_qpos("start_qpos.txt")

    controls = fixed_case(rng)
    ours = shes_trace(binary, controls, q_fixed, True, workdir)[:, 7:]
    theirs = mujoco_trace(controls, q_fixed, True, integrator)
    other = mujoco_trace(controls, q_fixed, True, OTHER[integrator])
    fixed_rms = float(np.sqrt(np.mean((ours - theirs) ** 2)))
    fixed_rms_mj = float(np.sqrt(np.mean((other - theirs) ** 2)))

    q = settle_start(rng, q_free)
    zeros = [[0.0] * 8 for _ in range(20)]
    ours = shes_trace(binary, zeros, q, False, workdir)
    theirs = mujoco_trace(zeros, q, False, integrator)
    other = mujoco_trace(zeros, q, False, OTHER[integrator])
    settle_gap = float(abs(ours[-1, 2] - theirs[-1, 2]))
    settle_gap_mj = float(abs(other[-1, 2] - theirs[-1, 2]))

    while True:
        params = tuple(v * rng.uniform(0.9, 1.1) for v in (10.0, 10.0, 1.0, 5.0))
        controls = trot(100, *params)
        theirs = mujoco_trace(controls, q_free, False, integrator)
        upright = theirs[:, 3] ** 2 - theirs[:, 4] ** 2 - theirs[:, 5] ** 2 + theirs[:, 6] ** 2
        if upright.min() > 0.0 and theirs[-1, 0] > 1.0:  # stayed upright, walked
            break
    ours = shes_trace(binary, controls, q_free, False, workdir)
    other = mujoco_trace(controls, q_free, False, OTHER[integrator])
    trot_rel = float((ours[-1, 0] - theirs[-1, 0]) / theirs[-1, 0])
    trot_rel_mj = float((other[-1, 0] - theirs[-1, 0]) / theirs[-1, 0])
    return {"seed": seed, "fixed_rms_rad": fixed_rms, "settle_gap_m": settle_gap,
            "trot_rel": trot_rel, "trot_params": [round(p, 3) for p in params],
            "trot_x_ours": float(ours[-1, 0]), "trot_x_mujoco": float(theirs[-1, 0]),
            "mujoco_other_integrator": {"fixed_rms_rad": fixed_rms_mj,
                                        "settle_gap_m": settle_gap_mj, "trot_rel": trot_rel_mj}}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shes", default=os.path.join(HERE, "..", "target", "release", "shes"))
    ap.add_argument("--seeds", type=int, nargs="+", default=[101, 102, 103, 104, 105])
    ap.add_argument("--integrator", default="rk4")
    ap.add_argument("--physics", help="a physics TOML file for shes trace")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.physics:
        try:
            with open(a.physics, "rb") as f:
                keys = set(tomllib.load(f))
        except (OSError, tomllib.TOMLDecodeError) as e:
            sys.exit(f"{a.physics}: {e}")
        if keys & {"timestep", "frame_skip"}:
            sys.exit(f"{a.physics}: timestep and frame_skip must stay as they are: "
                     f"the MuJoCo traces step {DT} s an env step")
        PHYSICS.extend(["--physics", a.physics])
    with tempfile.TemporaryDirectory() as workdir:
        cases = [run_seed(s, a.shes, a.integrator, workdir) for s in a.seeds]
    worst = {k: max(abs(c[k]) for c in cases) for k in TOLERANCE}
    ok = all(worst[k] <= TOLERANCE[k] for k in TOLERANCE)
    if a.json:
        print(json.dumps({"integrator": a.integrator, "cases": cases, "worst": worst,
                          "tolerance": TOLERANCE, "pass": ok}))
    else:
        for c in cases:
            m = c["mujoco_other_integrator"]
            print(f"seed {c['seed']}: fixed RMS {c['fixed_rms_rad']:.2e} rad, settle gap "
                  f"{c['settle_gap_m']:.4f} m, trot {c['trot_x_ours']:.3f} vs "
                  f"{c['trot_x_mujoco']:.3f} m ({100 * c['trot_rel']:+.1f}%) | MuJoCo "
                  f"{OTHER[a.integrator]}: {m['fixed_rms_rad']:.2e} rad, {m['settle_gap_m']:.4f} m, "
                  f"{100 * m['trot_rel']:+.1f}%")
        print(f"worst vs MuJoCo {a.integrator}: fixed {worst['fixed_rms_rad']:.2e} rad "
              f"(<= {TOLERANCE['fixed_rms_rad']}), settle {worst['settle_gap_m']:.4f} m "
              f"(<= {TOLERANCE['settle_gap_m']}), trot {100 * worst['trot_rel']:.1f}% "
              f"(<= {100 * TOLERANCE['trot_rel']:.0f}%): {'pass' if ok else 'FAIL'}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
