"""shes: MuJoCo-free, deterministic Ant tasks and SHES / S-ES training, in Rust.

Importing the package registers the Gymnasium environments::

    import gymnasium, shes
    env = gymnasium.make("shes/AntGather-v0", render_mode="rgb_array")
    envs = gymnasium.make_vec("shes/AntMaze-v0", num_envs=64, vectorization_mode="vector_entry_point")

- ``shes/AntMaze-v0``, ``shes/AntGather-v0``, ``shes/AntFlagrun-v0``: the
  paper's tasks and the authors' pre-training task (the Rust envs).
- ``shes/Ant-v0``: the bare Ant on an open floor (see ``shes.envs.ShesEnv``).

``load_policy`` runs a trained checkpoint, ``train`` and ``eval`` the Rust
trainer and evaluation protocol.
"""

from . import _core
from .envs import ShesEnv, ShesVectorEnv, register_envs
from .policy import Agent, load_policy
from .training import eval, train

__all__ = ["ShesEnv", "ShesVectorEnv", "Agent", "load_policy", "train", "eval", "register_envs", "_core"]

register_envs()
