#!/usr/bin/env python3
"""An exported Flagrun walker (`shes export`) in MuJoCo: the sim-to-sim check.

    python3 tools/mujoco_rollout.py policy.json --flags tests/data/flagrun_flags.csv \
        [--episodes 20] [--integrator euler|rk4] [--urdf robots/ant.urdf --params robots/ant.toml]

Runs the policy on the MuJoCo model tools/mujoco_model.py builds from the
same robot files, in the Flagrun task as src/env/flagrun.rs defines it
(observation [sin θ, cos θ, d/1000, qpos, qvel clamped ±10], a flag every
25 steps at the torso + the file's next offset, 500 steps, a fall out of
z ∈ [0.2, 1.0] ends the episode), and prints what `shes eval --json
--flags FILE` prints of the same episodes: goal_reach_rate, mean_progress,
the per-episode scores (flags reached / flags set) and the falls.

Tested with mujoco==4.0.1.
"""
import argparse
import json
import math
import os
import sys

import mujoco
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mujoco_model import DEFAULT_PARAMS, DEFAULT_URDF, build_spec, env_step  # noqa: E402
from run_exported import ExportedPolicy  # noqa: E402

INTERVAL, STEPS, MIN_Z, MAX_Z, REACH, QVEL_CLAMP = 25, 500, 0.2, 1.0, 1.0, 10.0


def read_flags(path):
    episodes = []
    for line in open(path):
        line = line.strip()
        if not line or line.startswith("#") or line.startswith("episode"):
            continue
        e, dx, dy = line.split(",")
        if int(e) == len(episodes):
            episodes.append([])
        episodes[int(e)].append((float(dx), float(dy)))
    return episodes


def yaw_of(q):
    w, x, y, z = q
    return math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))


class MujocoBody:
    """The robot in MuJoCo: reset to the start pose, step 0.1 s, read out."""

    def __init__(self, urdf, params, integrator):
        spec, _, _ = build_spec(urdf, params, integrator=integrator)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.name = f"mujoco {mujoco.__version__} {integrator}"

    def reset(self):
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def step(self, action):
        r = self.model.actuator_ctrlrange
        env_step(self.model, self.data, np.clip(action, r[:, 0], r[:, 1]))

    def state(self):
        """(torso x, y, z, yaw, the robot part of the observation)."""
        q, v = self.data.qpos, self.data.qvel
        robot = np.concatenate([q, np.clip(v, -QVEL_CLAMP, QVEL_CLAMP)]).astype(np.float32)
        return q[0], q[1], q[2], yaw_of(q[3:7]), robot


class ShesBody:
    """The same robot on shes's physics (the Python package's bare Ant): the
    harness's own check, which must reproduce `shes eval --flags`."""

    def __init__(self, *_):
        import shes

        self.env = shes.ShesEnv(scene="ant", episode_steps=10_000)
        self.name = "shes (through this harness)"

    def reset(self):
        self.obs, self.info = self.env.reset(seed=0)

    def step(self, action):
        self.obs, _, _, _, self.info = self.env.step(action)

    def state(self):
        t = self.info["torso"]
        return t[0], t[1], t[2], self.info["yaw"], self.obs


def episode(body, policy, offsets):
    body.reset()
    policy.reset()
    placed = 0

    def place(torso):
        nonlocal placed
        dx, dy = offsets[placed % len(offsets)]
        placed += 1
        return [torso[0] + dx, torso[1] + dy], math.hypot(dx, dy)

    x, y, z, yaw, robot = body.state()
    torso = [x, y]
    flag, d_c = place(torso)
    d, steps_with, reached = d_c, 0, False
    goals_set = goals_reached = 0
    finished = 0.0
    fell = False
    for t in range(1, STEPS + 1):
        theta = math.atan2(flag[1] - torso[1], flag[0] - torso[0]) - yaw
        goal = np.asarray([math.sin(theta), math.cos(theta), d / 1000.0], dtype=np.float32)
        action = policy.act(np.concatenate([goal, robot]), torso, yaw)
        body.step(action)
        x, y, z, yaw, robot = body.state()
        torso = [x, y]
        if steps_with == 0:
            goals_set += 1
        steps_with += 1
        d = math.hypot(torso[0] - flag[0], torso[1] - flag[1])
        if d < REACH and not reached:
            reached, goals_reached = True, goals_reached + 1
        if not np.isfinite(robot).all() or not (MIN_Z <= z <= MAX_Z):
            fell = True
            break
        if t % INTERVAL == 0:
            finished += 1 - d / d_c
            flag, d_c = place(torso)
            d, steps_with, reached = d_c, 0, False
    progress = finished + (1 - d / d_c if steps_with > 0 else 0.0)
    return goals_set, goals_reached, progress, fell


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("policy")
    ap.add_argument("--flags", required=True)
    ap.add_argument("--episodes", type=int, default=None)
    ap.add_argument("--integrator", choices=["euler", "rk4"], default="euler")
    ap.add_argument("--engine", choices=["mujoco", "shes"], default="mujoco",
                    help="shes: the same harness on shes's physics (needs the shes package), its own check")
    ap.add_argument("--urdf", default=DEFAULT_URDF)
    ap.add_argument("--params", default=DEFAULT_PARAMS)
    a = ap.parse_args()
    policy = ExportedPolicy(a.policy)
    if policy.method != "es" or policy.doc["observation_size"] != 32:
        sys.exit(f"{a.policy}: needs a flat Flagrun walker (method es, 32 observations)")
    body = (MujocoBody if a.engine == "mujoco" else ShesBody)(a.urdf, a.params, a.integrator)
    flags = read_flags(a.flags)
    n = a.episodes or len(flags)
    totals = np.zeros(3)
    scores, falls = [], 0
    for e in range(n):
        s, r, p, fell = episode(body, policy, flags[e % len(flags)])
        totals += (s, r, p)
        scores.append(r / max(s, 1))
        falls += fell
    print(json.dumps({
        "engine": body.name,
        "episodes": n,
        "goal_reach_rate": totals[1] / totals[0],
        "mean_progress": totals[2] / totals[0],
        "score": float(np.mean(scores)),
        "scores": scores,
        "terminated": falls,
    }))


if __name__ == "__main__":
    main()
