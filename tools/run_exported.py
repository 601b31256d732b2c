"""Actions from a `shes export` file with numpy alone (schema shes-policy,
version 1; the schema is documented in src/train/export.rs).

    python tools/run_exported.py policy.json        # prints a summary

    from run_exported import ExportedPolicy
    policy = ExportedPolicy("policy.json")
    policy.reset()                                  # at every episode start
    action = policy.act(obs, torso_xy, yaw)         # the env's info: torso[:2], yaw

The arithmetic is float64 with shes's rational tanh, so the actions agree
with shes's float32 ones to about 1e-6 of the action range.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np


class Network:
    def __init__(self, spec: dict, tanh: dict):
        self.mean = np.asarray(spec["obs_mean"], dtype=np.float64)
        self.inv_std = np.asarray(spec["obs_inv_std"], dtype=np.float64)
        self.clip = float(spec["obs_clip"])
        self.layers = [
            (np.asarray(l["weights"], dtype=np.float64), np.asarray(l["bias"], dtype=np.float64))
            for l in spec["layers"]
        ]
        self.scale = float(spec["output_scale"])
        self.p = np.asarray(tanh["p"], dtype=np.float64)
        self.q = np.asarray(tanh["q"], dtype=np.float64)
        self.tanh_clamp = float(tanh["clamp"])

    def tanh(self, x):
        x = np.clip(x, -self.tanh_clamp, self.tanh_clamp)
        x2 = x * x
        p = np.polyval(self.p[::-1], x2)
        q = np.polyval(self.q[::-1], x2)
        return x * p / q

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32).astype(np.float64)
        x = np.clip((x - self.mean) * self.inv_std, -self.clip, self.clip)
        for weights, bias in self.layers:
            x = self.tanh(x @ weights + bias)
        return self.scale * x


class ExportedPolicy:
    """A flat policy (``method`` "es") or the SHES hierarchy ("shes")."""

    def __init__(self, source):
        doc = source if isinstance(source, dict) else json.load(open(source))
        if doc.get("format") != "shes-policy" or doc.get("version") != 1:
            raise ValueError("not a shes-policy version 1 file")
        self.doc = doc
        self.method = doc["method"]
        nets = {n["name"]: Network(n, doc["tanh"]) for n in doc["networks"]}
        self.nets = nets
        self.h = doc.get("hierarchy")
        self.reset()

    def reset(self):
        self.steps = 0
        self.target = None
        self.d_c = None

    def _goal(self, out, yaw):
        h = self.h
        if h["controller"] == "direct":
            floor = h["direct_floor"]
            return [math.copysign(floor, v if v != 0 else 1.0) if abs(v) < floor else float(v) for v in out]
        k = int(np.argmax(out))  # the first of equal maxima, as shes
        width = 2 * math.pi / len(out)
        angle = yaw - math.pi + (k + 0.5) * width
        r = max(float(out[k]) * h["distance"], h["onehot_min_distance"])
        return [r * math.cos(angle), r * math.sin(angle)]

    def _encode(self, torso, yaw):
        dx, dy = self.target[0] - torso[0], self.target[1] - torso[1]
        d_t = math.sqrt(dx * dx + dy * dy)
        enc = self.h["encoding"]
        if enc == "vector":
            ux, uy = (dx / d_t, dy / d_t) if d_t > 0 else (0.0, 0.0)
            return [ux, uy, d_t / 1000.0]
        theta = math.atan2(dy, dx) - yaw
        d = d_t if enc == "angle" else self.d_c
        return [math.sin(theta), math.cos(theta), d / 1000.0]

    def act(self, obs, torso, yaw) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if self.method == "es":
            return self.nets["policy"](obs)
        torso = [float(torso[0]), float(torso[1])]
        if self.steps % self.h["interval"] == 0:
            out = self.nets["controller"](obs)
            rel = self._goal(np.asarray(out, dtype=np.float32).astype(np.float64), float(yaw))
            self.target = [torso[0] + rel[0], torso[1] + rel[1]]
            self.d_c = math.sqrt(rel[0] ** 2 + rel[1] ** 2)
        self.steps += 1
        a, b = self.h["primitive_obs"]
        goal = np.asarray(self._encode(torso, float(yaw)), dtype=np.float32)
        return self.nets["primitive"](np.concatenate([goal, obs[a:b]]))


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    p = ExportedPolicy(sys.argv[1])
    d = p.doc
    print(f"{d['method']} policy of {d['scene']}, generation {d['generation']}: "
          f"{d['observation_size']} observations -> {d['action_size']} torques")
    for name, n in p.nets.items():
        sizes = [n.layers[0][0].shape[0]] + [w.shape[1] for w, _ in n.layers]
        print(f"  {name}: {' -> '.join(map(str, sizes))}, output x {n.scale}")
    if p.h:
        print(f"  hierarchy: {p.h}")


if __name__ == "__main__":
    main()
