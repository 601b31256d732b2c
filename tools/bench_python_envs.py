"""Env steps per second from Python, side by side in one run:
shes's VectorEnv (N envs on Rust threads), gymnasium's SyncVectorEnv over N
single shes envs, and SyncVectorEnv over N of Gymnasium's Ant-v5 (MuJoCo),
all under uniform random actions, rounds interleaved so that the machine's
drifting load weighs on all alike. Prints one JSON object.

    python tools/bench_python_envs.py [--envs 16] [--steps 500] [--rounds 3] [--scene maze]
"""

import argparse
import json
import time

import gymnasium
import numpy as np

import shes


def rate(envs, steps, rng):
    envs.reset(seed=0)
    shape = envs.action_space.shape
    low, high = envs.single_action_space.low, envs.single_action_space.high
    actions = rng.uniform(low, high, size=(steps,) + shape)
    start = time.perf_counter()
    for t in range(steps):
        envs.step(actions[t])
    return steps * envs.num_envs / (time.perf_counter() - start)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--scene", default="maze")
    p.add_argument("--threads", type=int, default=None)
    a = p.parse_args()
    ids = {"maze": "shes/AntMaze-v0", "gather": "shes/AntGather-v0", "flagrun": "shes/AntFlagrun-v0", "ant": "shes/Ant-v0"}
    makers = {
        "shes_vector_env": lambda: shes.ShesVectorEnv(a.envs, scene=a.scene, threads=a.threads),
        "sync_vector_env_of_shes": lambda: gymnasium.vector.SyncVectorEnv(
            [lambda: gymnasium.make(ids[a.scene]) for _ in range(a.envs)]
        ),
    }
    try:
        gymnasium.make("Ant-v5").close()
        makers["sync_vector_env_of_mujoco_ant_v5"] = lambda: gymnasium.vector.SyncVectorEnv(
            [lambda: gymnasium.make("Ant-v5") for _ in range(a.envs)]
        )
    except Exception as e:  # mujoco missing: say so
        print(f"# no MuJoCo Ant-v5: {e}")
    envs = {name: make() for name, make in makers.items()}
    rng = np.random.default_rng(0)
    rates = {name: [] for name in envs}
    for _ in range(a.rounds):
        for name, e in envs.items():
            rates[name].append(rate(e, a.steps, rng))
    out = {f"{k}_env_steps_per_s": float(np.median(v)) for k, v in rates.items()}
    out.update(envs=a.envs, steps=a.steps, rounds=a.rounds, scene=a.scene, threads=a.threads)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
