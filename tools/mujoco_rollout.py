#!/usr/bin/env python3
"""An exported policy (`shes export`) in MuJoCo: the sim-to-sim check.

    python3 tools/mujoco_rollout.py walker.json --flags tests/data/flagrun_flags.csv \
        [--episodes 20] [--integrator euler|rk4] [--urdf robots/ant.urdf --params robots/ant.toml]
    python3 tools/mujoco_rollout.py gather.json --seed S [--episodes 100] [--integrator ...]

Runs the policy on the MuJoCo model tools/mujoco_model.py builds from the
same robot files, in its task as src/env/ defines it, and prints what
`shes eval --json` prints of the same episodes.

- Flagrun (a flat walker, 32 observations): [sin θ, cos θ, d/1000, qpos,
  qvel clamped ±10], a flag every 25 steps at the torso + the file's next
  offset (`shes eval --flags FILE` runs the same ones), 500 steps, a fall out
  of z ∈ [0.2, 1.0] ends the episode. Prints goal_reach_rate,
  mean_progress, the per-episode scores (flags reached / flags set), falls.
- Gather (a SHES hierarchy or a flat policy, 50 observations): the
  evaluation episodes of `shes eval --seed S` (their apples and bombs come
  from the shes package's env for the same seeds, so `pip install
  ./python` first), the range sensors of scenes/ant_gather.toml (its walls
  ring the spawn square, so they hide nothing), 500 steps. Prints the
  score (apples − bombs), score_best (the best running total) and falls.
- Walk (a flat policy of the bare Ant, 29 observations): the fixed start of
  scenes/ant_open.toml, `--steps` steps (default the scene's 1000), the
  reward of src/env/walk.rs. Prints the score (the torso's x at the end, as
  `shes eval`), the return and whether it fell.

Tested with mujoco==4.0.1.
"""
import argparse
import json
import math
import os
import sys
import tomllib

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

    def __init__(self, urdf, params, integrator, scene, timestep=0.02):
        spec, _, _ = build_spec(urdf, params, integrator=integrator, timestep=timestep)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        # The env step stays 0.1 s.
        self.frame_skip = round(0.1 / timestep)
        self.name = f"mujoco {mujoco.__version__} {integrator}" + (
            "" if timestep == 0.02 else f" {timestep} s x {self.frame_skip}")

    def reset(self, seed=0):
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def step(self, action):
        r = self.model.actuator_ctrlrange
        env_step(self.model, self.data, np.clip(action, r[:, 0], r[:, 1]), self.frame_skip)

    def state(self):
        """(torso x, y, z, yaw, the robot part of the observation)."""
        q, v = self.data.qpos, self.data.qvel
        robot = np.concatenate([q, np.clip(v, -QVEL_CLAMP, QVEL_CLAMP)]).astype(np.float32)
        return q[0], q[1], q[2], yaw_of(q[3:7]), robot


class ShesBody:
    """The same robot on shes's physics, in the task's own scene (so with
    its walls, which Rapier's bits depend on): the harness's own check,
    which must reproduce `shes eval`."""

    def __init__(self, urdf, params, integrator, scene, solver=None):
        import shes

        self.env = shes.ShesEnv(scene=scene, episode_steps=10_000, solver=solver)
        self.robot = slice(*self.env._core.robot_obs)
        self.name = "shes (through this harness)" + (f", {solver} solver" if solver else "")
        self.obs_gap = 0.0

    def check(self, obs):
        """Compares the harness's observation with the shes env's own."""
        self.obs_gap = max(self.obs_gap, float(np.max(np.abs(obs - self.obs))))

    def reset(self, seed=0):
        """`seed` places the objects (Gather), so that the env's own
        observations can check the harness's."""
        self.obs, self.info = self.env.reset(seed=seed)

    def step(self, action):
        self.obs, _, _, _, self.info = self.env.step(action)

    def state(self):
        t = self.info["torso"]
        return t[0], t[1], t[2], self.info["yaw"], self.obs[self.robot]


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


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def wrap_angle(a):
    """To [−π, π), as src/sim/sensors.rs (rem_euclid is Python's %)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def sense(cfg, origin, yaw, points):
    """The range sensor bins of src/sim/sensors.rs for one kind of object."""
    bins, span, reach = cfg["bins"], cfg["span"], cfg["range"]
    out = np.zeros(bins, dtype=np.float32)
    width, half, reach2 = span / bins, span / 2, reach * reach
    for px, py in points:
        dx, dy = px - origin[0], py - origin[1]
        d2 = dx * dx + dy * dy
        if d2 > reach2:
            continue
        angle = wrap_angle(math.atan2(dy, dx) - yaw)
        if angle < -half or angle >= half:
            continue
        b = min(int((angle + half) / width), bins - 1)
        falloff = 1 - d2 / reach2 if cfg["falloff"] == "quadratic" else 1 - math.sqrt(d2) / reach
        out[b] = max(out[b], np.float32(falloff))
    return out


def gather_episode(body, policy, objects, scene, seed):
    """One Gather episode (objects from `seed`): (apples − bombs, best
    running total, fell)."""
    sensors, catch = scene["sensors"], scene["objects"]["catch_radius"]
    low, high = scene["termination"]["min_z"], scene["termination"]["max_z"]
    body.reset(seed)
    policy.reset()
    eaten = [False] * len(objects)
    apples = bombs = best = 0
    x, y, z, yaw, robot = body.state()
    for t in range(STEPS):
        seen = [[(o[0], o[1]) for o, gone in zip(objects, eaten) if o[2] == kind and not gone]
                for kind in (True, False)]
        obs = np.concatenate([robot, sense(sensors, (x, y), yaw, seen[0]),
                              sense(sensors, (x, y), yaw, seen[1]),
                              [np.float32(t) * np.float32(0.001)]]).astype(np.float32)
        if hasattr(body, "check"):
            body.check(obs)
        body.step(policy.act(obs, [x, y], yaw))
        x, y, z, yaw, robot = body.state()
        if not np.isfinite(robot).all():
            return apples - bombs, best, True
        for i, (ox, oy, apple, _) in enumerate(objects):
            if not eaten[i] and math.sqrt((ox - x) ** 2 + (oy - y) ** 2) < catch:
                eaten[i] = True
                apples, bombs = apples + apple, bombs + (not apple)
        best = max(best, apples - bombs)
        if not (low <= z <= high):
            return apples - bombs, best, True
    return apples - bombs, best, False


def walk_episode(body, policy, scene, steps, limits):
    """One episode of the bare Ant walking (src/env/walk.rs): (distance
    along +x, return, fell)."""
    w, term = scene["reward"], scene["termination"]
    body.reset()
    policy.reset()
    x, y, z, yaw, robot = body.state()
    total = 0.0
    for _ in range(steps):
        action = np.clip(np.asarray(policy.act(robot, [x, y], yaw), dtype=np.float64), -limits, limits)
        before = x
        body.step(action)
        x, y, z, yaw, robot = body.state()
        if not np.isfinite(robot).all():
            return x, total, True
        total += w["forward_weight"] * (x - before) / 0.1 - w["ctrl_cost_weight"] * float(np.sum((action / limits) ** 2))
        if not (term["min_z"] <= z <= term["max_z"]):
            return x, total + term["dying_penalty"], True
        total += w["healthy_reward"]
    return x, total, False


def run_walk(body, policy, a):
    if policy.doc["observation_size"] != 29:
        sys.exit(f"{a.policy}: the bare Ant needs a policy of its 29 observations")
    with open(os.path.join(ROOT, "scenes/ant_open.toml"), "rb") as f:
        scene = tomllib.load(f)
    steps = a.steps or scene["episode_steps"]
    with open(a.params, "rb") as f:
        params = tomllib.load(f)
    # Each actuator's torque limit (the control cost's scale), as walk.rs.
    ranges = [{**params["actuator_defaults"], **act}["ctrl_range"] for act in params["actuators"]]
    limits = np.asarray([max(abs(lo), abs(hi)) for lo, hi in ranges])
    # The start is fixed and there is no noise: every episode is the same.
    x, total, fell = walk_episode(body, policy, scene, steps, limits)
    return {"episodes": 1, "steps": steps, "score": float(x), "return": total, "terminated": int(fell)}


def run_flagrun(body, policy, a):
    if policy.method != "es" or policy.doc["observation_size"] != 32:
        sys.exit(f"{a.policy}: Flagrun needs a flat walker (method es, 32 observations)")
    if not a.flags:
        sys.exit("Flagrun needs --flags FILE (the episodes of shes eval --flags FILE)")
    flags = read_flags(a.flags)
    n = a.episodes or len(flags)
    totals = np.zeros(3)
    scores, progress, falls = [], [], 0
    for e in range(n):
        s, r, p, fell = episode(body, policy, flags[e % len(flags)])
        totals += (s, r, p)
        scores.append(r / max(s, 1))
        progress.append([p, s])
        falls += fell
    return {
        # Per episode: the sum of its flags' progress, and its flags set
        # (tools/sim_to_sim_gap.py pairs two engines' episodes with them).
        "progress": progress,
        "episodes": n,
        "goal_reach_rate": totals[1] / totals[0],
        "mean_progress": totals[2] / totals[0],
        "score": float(np.mean(scores)),
        "scores": scores,
        "terminated": falls,
    }


def run_gather(body, policy, a):
    if policy.doc["observation_size"] != 50:
        sys.exit(f"{a.policy}: Gather needs a policy of its 50 observations")
    if a.seed is None:
        sys.exit("Gather needs --seed S, the seed shes eval --seed S draws its episodes from")
    import shes

    with open(os.path.join(ROOT, "scenes/ant_gather.toml"), "rb") as f:
        scene = tomllib.load(f)
    if scene["sensors"]["occlusion"]:
        sys.exit("this harness has no wall occlusion; the scene asks for it")
    source = shes.ShesEnv(scene="gather", evaluation=True)
    n = a.episodes or 10
    scores, bests, falls = [], [], 0
    for e in range(n):
        seed = shes._core.evaluation_seed(a.seed, e)
        source.reset(seed=seed)
        score, best, fell = gather_episode(body, policy, source.objects(), scene, seed)
        scores.append(float(score))
        bests.append(float(best))
        falls += fell
    return {
        "episodes": n,
        "score": float(np.mean(scores)),
        "score_std": float(np.std(scores)),
        "score_best": float(np.mean(bests)),
        "scores": scores,
        "scores_best": bests,
        "terminated": falls,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("policy")
    ap.add_argument("--task", choices=["flagrun", "gather", "walk"],
                    help="default: the exported policy's scene")
    ap.add_argument("--flags", help="Flagrun: the fixed flags (as shes eval --flags)")
    ap.add_argument("--seed", type=int, help="Gather: the evaluation seed (as shes eval --seed)")
    ap.add_argument("--episodes", type=int, default=None)
    ap.add_argument("--steps", type=int, help="walk: the episode length (default: the scene's)")
    ap.add_argument("--integrator", choices=["euler", "rk4"], default="euler")
    ap.add_argument("--timestep", type=float, default=0.02,
                    help="MuJoCo's physics step (s); the env step stays 0.1 s (0.1 / timestep steps)")
    ap.add_argument("--engine", choices=["mujoco", "shes"], default="mujoco",
                    help="shes: the same harness on shes's physics (needs the shes package), its own check")
    ap.add_argument("--solver", choices=["mujoco", "rapier"],
                    help="with --engine shes: its solver (default: the default physics'; "
                         "a run trained before the mujoco solver was on rapier)")
    ap.add_argument("--urdf", default=DEFAULT_URDF)
    ap.add_argument("--params", default=DEFAULT_PARAMS)
    a = ap.parse_args()
    policy = ExportedPolicy(a.policy)
    task = a.task or os.path.splitext(os.path.basename(policy.doc["scene"]))[0].replace("ant_", "")
    task = {"open": "walk", "ant": "walk"}.get(task, task)
    runs = {"flagrun": run_flagrun, "gather": run_gather, "walk": run_walk}
    if task not in runs:
        sys.exit(f"{a.policy}: scene {policy.doc['scene']!r}; give --task flagrun, gather or walk")
    scene = {"walk": "ant"}.get(task, task)
    if a.engine == "mujoco":
        if abs(0.1 / a.timestep - round(0.1 / a.timestep)) > 1e-9:
            sys.exit(f"--timestep {a.timestep}: 0.1 s must be a whole number of steps")
        body = MujocoBody(a.urdf, a.params, a.integrator, scene, a.timestep)
    else:
        body = ShesBody(a.urdf, a.params, a.integrator, scene, a.solver)
    report = {"engine": body.name, "task": task, **runs[task](body, policy, a)}
    if hasattr(body, "check") and task == "gather":
        # The task logic's own check: its observations against the env's.
        report["observation_max_abs_gap"] = body.obs_gap
    print(json.dumps(report))


if __name__ == "__main__":
    main()
