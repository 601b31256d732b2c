"""Trained policies from checkpoints."""

from __future__ import annotations

import numpy as np

from . import _core


class Agent:
    """A checkpoint's trained policies (flat S-ES or the SHES hierarchy).

    ``reset()`` at every env reset; ``act(obs, info)`` gives the torques for
    an observation and the env's info of the same step (the torso and yaw,
    which the hierarchy's goals are relative to). A SHES agent keeps the
    hierarchy's state between calls: a controller step every ``c`` steps,
    the goal, the observation statistics. With no action noise its actions
    equal those of ``shes eval`` for the same episode.
    """

    def __init__(self, path, robot_urdf: str | None = None, robot_params: str | None = None):
        self._core = _core.Policy(str(path), robot_urdf, robot_params)

    @property
    def scene(self) -> str:
        return self._core.scene

    @property
    def method(self) -> str:
        return self._core.method

    @property
    def generation(self) -> int:
        return self._core.generation

    @property
    def solver(self) -> str:
        """The physics it was trained on, ``"mujoco"`` or ``"rapier"``: make
        its env with ``ShesEnv(..., solver=agent.solver)`` to replay it."""
        return self._core.solver

    def reset(self) -> None:
        self._core.reset()

    def act(self, obs, info) -> np.ndarray:
        torso = [float(v) for v in info["torso"]]
        action = self._core.act(np.ascontiguousarray(obs, dtype=np.float32), torso, float(info["yaw"]))
        return action.astype(np.float64)


def load_policy(path, robot_urdf: str | None = None, robot_params: str | None = None) -> Agent:
    """The trained policies of a checkpoint (``RUN/checkpoints/latest.ckpt``)."""
    return Agent(path, robot_urdf, robot_params)
