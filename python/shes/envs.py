"""The Rust envs as Gymnasium environments, single and vectorised."""

from __future__ import annotations

import numpy as np
import gymnasium
from gymnasium import spaces
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core

#: Gymnasium id -> the built-in scene it runs (the Rust scene registry's).
SCENES = dict(_core.scenes())


def _spaces(core):
    low, high = core.action_bounds
    action = spaces.Box(np.asarray(low, np.float32), np.asarray(high, np.float32), dtype=np.float32)
    obs_low, obs_high = core.obs_bounds
    observation = spaces.Box(np.asarray(obs_low, np.float32), np.asarray(obs_high, np.float32), dtype=np.float32)
    return observation, action


def _draw_seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**63 - 1))


class ShesEnv(gymnasium.Env):
    """One shes env.

    ``scene``: ``maze``, ``gather``, ``flagrun``, ``ant`` or a scene file
    (TOML, as in the repository's ``scenes/``); ``robot_urdf`` and
    ``robot_params``: the robot's two files (default: the built-in Ant);
    ``episode_steps``: the episode limit (default: the scene's);
    ``evaluation``: the evaluation protocol's episodes (the maze's fixed
    target); ``render_mode``: ``None`` or ``"rgb_array"`` (a top-down frame
    of ``width`` x ``height``); ``solver``: the contact model, ``"rapier"``
    or ``"mujoco"`` (default: the default physics').

    ``state()`` and ``set_state(qpos, qvel)`` read and set the robot's
    state in MuJoCo's layout, as Gymnasium's MuJoCo envs do; ``set_state``
    keeps the episode's clock, objects and goals, and raises ``ValueError``
    for a wrong length, a non-finite value or a non-unit quaternion.

    ``reset(seed=S)`` starts the Rust env's episode from seed ``S``, so the
    same seed and actions give the numbers of the Rust env. A ``reset()``
    without a seed draws the episode's seed from the env's generator (seeded
    by the last ``seed``). The env ends its own episodes: ``truncated`` at the
    limit, ``terminated`` on a fall. Actions are torques, clipped to the
    actuators' ranges. The info dict holds ``t``, ``torso`` [x, y, z],
    ``yaw``, ``failed`` (the physics blew up), ``distance`` and ``success``
    (Maze), ``apples``, ``bombs``, ``best_total`` (Gather), ``goals_set``,
    ``goals_reached``, ``goal_distance``, ``goal_progress`` (Flagrun).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scene: str = "maze",
        robot_urdf: str | None = None,
        robot_params: str | None = None,
        episode_steps: int | None = None,
        evaluation: bool = False,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        solver: str | None = None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: shes renders only 'rgb_array'")
        self._core = _core.Env(scene, robot_urdf, robot_params, episode_steps, evaluation, solver)
        self.observation_space, self.action_space = _spaces(self._core)
        self.render_mode = render_mode
        self.width, self.height = width, height
        self.scene = scene

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else _draw_seed(self.np_random)
        obs, info = self._core.reset(int(episode_seed))
        return obs, info

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        return self._core.step(action)

    def render(self):
        if self.render_mode == "rgb_array":
            return self._core.render(self.width, self.height)
        return None

    def state(self):
        """The robot's ``(qpos, qvel)``, MuJoCo's layout."""
        return self._core.state()

    def set_state(self, qpos, qvel):
        """Puts the robot in ``qpos``, ``qvel`` (MuJoCo's layout)."""
        self._core.set_state(np.asarray(qpos, np.float64).ravel(), np.asarray(qvel, np.float64).ravel())

    def objects(self):
        """Gather's apples and bombs this episode: ``(x, y, is_apple,
        eaten_at)`` each, ``eaten_at`` the step it was eaten or ``None``;
        empty in the other scenes."""
        return self._core.objects()


class ShesVectorEnv(VectorEnv):
    """``num_envs`` shes envs stepped together on Rust threads.

    Arrays in, arrays out: observations (num_envs, obs), float32; rewards,
    terminated, truncated (num_envs,). Autoreset is Gymnasium's next-step
    mode: the step after an env's episode ends resets it and returns the new
    episode's first observation with reward 0. Env ``i``'s ``k``-th episode
    has seed ``derive_seed(derive_seed(seed, i), k)`` for the ``seed`` of the
    last ``reset``, so runs are the same for any ``threads``. The info dict
    is empty (the per-env infos would cost more than the step).
    """

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        scene: str = "maze",
        robot_urdf: str | None = None,
        robot_params: str | None = None,
        episode_steps: int | None = None,
        evaluation: bool = False,
        threads: int | None = None,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError("ShesVectorEnv does not render: make single envs to record videos")
        self._core = _core.VecEnv(num_envs, scene, robot_urdf, robot_params, episode_steps, evaluation, threads)
        probe = _core.Env(scene, robot_urdf, robot_params, episode_steps, evaluation)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(probe)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        base = seed if seed is not None else _draw_seed(self._rng)
        return self._core.reset(int(base)), {}

    def step(self, actions):
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        obs, rewards, terminated, truncated = self._core.step(actions)
        return obs, rewards, terminated, truncated, {}


def register_envs() -> None:
    """Registers every shes env with Gymnasium (done on ``import shes``)."""
    for env_id, scene in SCENES.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="shes.envs:ShesEnv",
            vector_entry_point="shes.envs:ShesVectorEnv",
            kwargs={"scene": scene},
            disable_env_checker=False,
        )
