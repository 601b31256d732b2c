#!/usr/bin/env python3
"""Where two physics differ, one env step at a time: a Gather checkpoint's
evaluation episodes played in one engine; at every env step the other
engines are put in the same state, given the same torques for one env step
(0.1 s), and their next states compared with MuJoCo Euler's (the paper's
physics: 0.02 s x 5).

    python3 tools/one_step_gap.py RUN/checkpoints/gen-000785.ckpt \
        [--episodes 3] [--seed 1000] [--play shes|mujoco] [--solver mujoco] \
        [--json OUT.json] [--shes target/release/shes]

Needs the shes Python package (`pip install ./python`) and `pip install
mujoco`. `--play shes` plays the episodes in shes with `--solver` (the
states a shes-trained policy visits in shes), `--play mujoco` in MuJoCo
Euler (the states it visits there). Compared with MuJoCo Euler, from the
same states:

- shes, solver "mujoco" and solver "rapier";
- MuJoCo RK4 at 0.02 s x 5: the floor, what one engine's two integrators
  differ by;
- MuJoCo Euler at 0.002 s x 50: the continuous-time reference.

Per quantity, over the steps: the torso's xy displacement (mean error over
the mean displacement, and the bias along the reference's path), torso
height and orientation (RMS), joint angles and rates (RMS), the vertical
contact impulse of the step (total mass times the change of the centre of
mass's vertical velocity, plus gravity's impulse: error over its mean), and
foot slip (the horizontal motion of each lower leg's tip that started
within the contact margin of the floor: RMS difference). Split by regime at
the step's start (MuJoCo's contacts; a step can be in several): feet only
(every contact on a lower leg), torso touching (a torso geom in contact), a
joint at its limit (a hinge past its range); and all.
Joint-limit impulses are not measured (no engine-neutral readout).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import tomllib

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from mujoco_model import DEFAULT_PARAMS, DEFAULT_URDF, build_spec, env_step  # noqa: E402
from mujoco_rollout import ROOT, MujocoBody, ShesBody, gather_episode  # noqa: E402
from run_exported import ExportedPolicy  # noqa: E402

GRAVITY = 9.81
ENV_STEP = 0.1


class Recording:
    """A body that notes (qpos, qvel, action) before each step."""

    def __init__(self, body, read):
        self.body, self.read, self.steps = body, read, []
        self.name = body.name

    def reset(self, seed=0):
        self.body.reset(seed)

    def step(self, action):
        qpos, qvel = self.read()
        action = np.asarray(action, dtype=np.float64)
        self.steps.append((qpos.copy(), qvel.copy(), action.copy()))
        self.body.step(action)

    def state(self):
        return self.body.state()


class MujocoStepper:
    """One env step of MuJoCo from a given state."""

    def __init__(self, integrator, timestep, frame_skip):
        spec, _, _ = build_spec(integrator=integrator, timestep=timestep)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.frame_skip = frame_skip
        r = self.model.actuator_ctrlrange
        self.low, self.high = r[:, 0], r[:, 1]

    def __call__(self, qpos, qvel, action):
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = qpos, qvel
        env_step(self.model, self.data, np.clip(action, self.low, self.high), self.frame_skip)
        return self.data.qpos.copy(), self.data.qvel.copy()


class ShesStepper:
    """One env step of shes (solver `solver`) from a given state."""

    def __init__(self, solver):
        import shes

        self.env = shes.ShesEnv(scene="gather", episode_steps=10_000, solver=solver)
        self.env.reset(seed=0)

    def __call__(self, qpos, qvel, action):
        q = np.array(qpos, dtype=np.float64)
        q[3:7] /= np.linalg.norm(q[3:7])
        self.env.set_state(q, qvel)
        self.env.step(action)
        return self.env.state()


class Kinematics:
    """Readouts of a state through MuJoCo's model: the centre of mass's
    velocity, the lower legs' tips, the regime."""

    def __init__(self):
        spec, _, self.hinges = build_spec()
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.mass = float(m.body_subtreemass[1])
        self.margin = 2 * float(m.geom_margin[0])
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(m.nbody)]
        # The torso and the bodies welded to it (no joint of their own).
        self.torso_bodies = {b for b in range(1, m.nbody) if m.body_jntnum[b] == 0 or b == 1}
        leaves = [b for b in range(1, m.nbody) if b not in m.body_parentid[1:]]
        self.tips = []  # (geom, sign of the tip's end along its axis)
        for b in leaves:
            for g in range(m.ngeom):
                if m.geom_bodyid[g] == b and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                    self.tips.append(g)
        self.names = names
        r = m.jnt_range[1:]
        self.low, self.high = r[:, 0], r[:, 1]

    def set(self, qpos, qvel):
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_subtreeVel(self.model, self.data)

    def com_vz(self, qpos, qvel):
        self.set(qpos, qvel)
        return float(self.data.subtree_linvel[1][2])

    def tip_points(self):
        """Each lower leg's outer end (the end farther from its body's origin)."""
        d, m = self.data, self.model
        out = []
        for g in self.tips:
            axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
            half = m.geom_size[g][1]
            ends = [d.geom_xpos[g] + s * half * axis for s in (1, -1)]
            origin = d.xpos[m.geom_bodyid[g]]
            out.append(max(ends, key=lambda e: np.linalg.norm(e - origin)))
        return np.array(out)

    def regime(self, qpos, qvel):
        self.set(qpos, qvel)
        d, m = self.data, self.model
        bodies = {int(m.geom_bodyid[g]) for c in d.contact[: d.ncon] for g in c.geom if c.dist < self.margin}
        bodies.discard(0)
        hinge = qpos[7:]
        at_limit = bool(np.any(hinge < self.low) or np.any(hinge > self.high))
        return {
            "feet only": bool(bodies) and bodies <= {int(m.geom_bodyid[g]) for g in self.tips},
            "torso touching": bool(bodies & self.torso_bodies),
            "a joint at its limit": at_limit,
            "all": True,
        }


def angle_between(q1, q2):
    dot = abs(float(np.dot(q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2))))
    return 2 * np.arccos(min(1.0, dot))


def quantities(kin, start, nxt, ref):
    """One step's readouts of `nxt` against `ref` (both from `start`)."""
    (q0, v0), (q, v), (qr, vr) = start, nxt, ref
    moved, moved_ref = q[:2] - q0[:2], qr[:2] - q0[:2]
    vz0 = kin.com_vz(q0, v0)
    kin.set(q0, v0)
    tips0 = kin.tip_points()
    touching = tips0[:, 2] < 0.08 + kin.margin
    vz = kin.com_vz(q, v)
    tips = kin.tip_points()
    vzr = kin.com_vz(qr, vr)
    tips_ref = kin.tip_points()
    impulse = kin.mass * (vz - vz0) + kin.mass * GRAVITY * ENV_STEP
    impulse_ref = kin.mass * (vzr - vz0) + kin.mass * GRAVITY * ENV_STEP
    slip = (tips - tips0)[touching, :2]
    slip_ref = (tips_ref - tips0)[touching, :2]
    return {
        "disp_err": float(np.linalg.norm(moved - moved_ref)),
        "disp_ref": float(np.linalg.norm(moved_ref)),
        "disp_along": float(np.dot(moved - moved_ref, moved_ref) / max(np.linalg.norm(moved_ref), 1e-12)),
        "height": float(q[2] - qr[2]),
        "orientation": angle_between(q[3:7], qr[3:7]),
        "joint_pos": q[7:] - qr[7:],
        "joint_vel": v[6:] - vr[6:],
        "impulse_err": abs(impulse - impulse_ref),
        "impulse_ref": abs(impulse_ref),
        "slip": (slip - slip_ref).ravel(),
    }


def summarise(rows):
    if not rows:
        return None
    cat = lambda k: np.concatenate([r[k] for r in rows])  # noqa: E731
    mean_disp = np.mean([r["disp_ref"] for r in rows])
    slip = cat("slip")
    return {
        "steps": len(rows),
        "torso_disp_error_rel": float(np.mean([r["disp_err"] for r in rows]) / mean_disp),
        "torso_disp_bias_rel": float(np.mean([r["disp_along"] for r in rows]) / mean_disp),
        "mean_disp_m": float(mean_disp),
        "torso_height_rms_m": float(np.sqrt(np.mean([r["height"] ** 2 for r in rows]))),
        "orientation_rms_rad": float(np.sqrt(np.mean([r["orientation"] ** 2 for r in rows]))),
        "joint_pos_rms_rad": float(np.sqrt(np.mean(cat("joint_pos") ** 2))),
        "joint_vel_rms_rad_s": float(np.sqrt(np.mean(cat("joint_vel") ** 2))),
        "contact_impulse_error_rel": float(np.mean([r["impulse_err"] for r in rows])
                                           / max(np.mean([r["impulse_ref"] for r in rows]), 1e-12)),
        "foot_slip_rms_m": float(np.sqrt(np.mean(slip ** 2))) if slip.size else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--play", choices=["shes", "mujoco"], default="shes")
    ap.add_argument("--solver", choices=["mujoco", "rapier"], default="mujoco",
                    help="with --play shes: the solver the episodes are played on")
    ap.add_argument("--json", help="also write the report here")
    ap.add_argument("--shes", default=os.path.join(ROOT, "target/release/shes"))
    a = ap.parse_args()
    import shes

    with tempfile.TemporaryDirectory() as tmp:
        exported = os.path.join(tmp, "policy.json")
        subprocess.run([a.shes, "export", "--checkpoint", a.checkpoint, "--out", exported],
                       check=True, stdout=subprocess.DEVNULL)
        policy = ExportedPolicy(exported)
    with open(os.path.join(ROOT, "scenes/ant_gather.toml"), "rb") as f:
        scene = tomllib.load(f)

    if a.play == "shes":
        player = ShesBody(DEFAULT_URDF, DEFAULT_PARAMS, "euler", "gather", a.solver)
        body = Recording(player, player.env.state)
    else:
        player = MujocoBody(DEFAULT_URDF, DEFAULT_PARAMS, "euler", "gather")
        d = player.data
        body = Recording(player, lambda: (d.qpos, d.qvel))
    source = shes.ShesEnv(scene="gather", evaluation=True)
    for e in range(a.episodes):
        seed = shes._core.evaluation_seed(a.seed, e)
        source.reset(seed=seed)
        gather_episode(body, policy, source.objects(), scene, seed)

    reference = MujocoStepper("euler", 0.02, 5)
    engines = {
        "shes mujoco solver": ShesStepper("mujoco"),
        "shes rapier solver": ShesStepper("rapier"),
        "MuJoCo RK4 0.02 s x 5": MujocoStepper("rk4", 0.02, 5),
        "MuJoCo Euler 0.002 s x 50": MujocoStepper("euler", 0.002, 50),
    }
    kin = Kinematics()
    rows = {name: {} for name in engines}
    for qpos, qvel, action in body.steps:
        ref = reference(qpos, qvel, action)
        regimes = [k for k, v in kin.regime(qpos, qvel).items() if v]
        for name, step in engines.items():
            q = quantities(kin, (qpos, qvel), step(qpos, qvel, action), ref)
            for r in regimes:
                rows[name].setdefault(r, []).append(q)
    report = {
        "checkpoint": a.checkpoint,
        "played_in": player.name,
        "episodes": a.episodes,
        "eval_seed": a.seed,
        "steps": len(body.steps),
        "against": "MuJoCo Euler 0.02 s x 5",
        "engines": {name: {r: summarise(v) for r, v in by.items()} for name, by in rows.items()},
    }
    text = json.dumps(report, indent=1)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
