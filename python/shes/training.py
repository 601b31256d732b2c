"""The Rust trainer and evaluation protocol, from Python."""

from __future__ import annotations

import json
import os
import pathlib

from . import _core


def _toml(value) -> str:
    """A config value as TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"{value!r}: a config value is a bool, number, string or list")


def train(
    config=None,
    out=None,
    *,
    generations: int | None = None,
    threads: int | None = None,
    resume=None,
    quiet: bool = True,
) -> pathlib.Path:
    """Trains as ``shes train`` does, with the GIL released, and returns the run folder.

    ``config``: a TOML file's path (as ``--config``) or a dict of config keys
    (``scene``, ``method``, ``policies``, ...; each set as ``--set`` sets it);
    ``out``: the run folder; ``resume``: a run folder to continue (then
    only ``generations``, ``threads`` and ``quiet`` may be given). Ctrl-C
    stops after the last completed generation is checkpointed and raises
    ``KeyboardInterrupt``.
    """
    if resume is not None:
        if config is not None or out is not None:
            raise ValueError("resume continues a run with its saved config: no config or out")
        run = _core.train(resume=os.fspath(resume), generations=generations, threads=threads, quiet=quiet)
        return pathlib.Path(run)
    table, config_file = None, None
    if isinstance(config, (str, os.PathLike)):
        config_file = os.fspath(config)
    elif isinstance(config, dict):
        # The keys as a TOML table: the config itself, not command-line text.
        table = "\n".join(f"{json.dumps(key)} = {_toml(value)}" for key, value in config.items())
    elif config is not None:
        raise TypeError("config is a path or a dict")
    run = _core.train(
        config=table,
        config_file=config_file,
        out=None if out is None else os.fspath(out),
        generations=generations,
        threads=threads,
        quiet=quiet,
    )
    return pathlib.Path(run)


def eval(checkpoint, episodes: int = 10, seed: int | None = None, threads: int | None = None) -> dict:
    """The evaluation protocol on a checkpoint: what ``shes eval --json`` prints, as a dict."""
    return json.loads(_core.eval(os.fspath(checkpoint), episodes, seed, threads))
