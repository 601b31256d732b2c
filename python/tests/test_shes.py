"""The Python package against the Rust side: Gymnasium's checker, the
Rust envs' own numbers (tests/data/env_reference.json, written by the Rust
test `python_reference_rollouts_are_current`), `shes eval`'s scores for
committed checkpoints, the vectorised env, the trainer."""

import json
import math
import os
import pathlib
import signal
import threading

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import shes

ROOT = pathlib.Path(__file__).resolve().parents[2]
IDS = ["shes/AntMaze-v0", "shes/AntGather-v0", "shes/AntFlagrun-v0", "shes/Ant-v0"]
SCENE_OF = {"shes/AntMaze-v0": "maze", "shes/AntGather-v0": "gather", "shes/AntFlagrun-v0": "flagrun", "shes/Ant-v0": "ant"}


def test_the_rust_scene_registry_gives_every_env_id():
    assert shes.envs.SCENES == SCENE_OF


@pytest.mark.parametrize("env_id", IDS)
def test_make_check_and_1000_random_steps(env_id):
    env = gymnasium.make(env_id, render_mode="rgb_array", width=96, height=64)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert {"torso", "yaw", "t", "failed"} <= set(info)
    episodes = 0
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and math.isfinite(reward)
        if terminated or truncated:
            episodes += 1
            obs, info = env.reset()
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 0, "a frame shows something"
    env.close()


def test_action_space_is_the_actuators_range():
    env = gymnasium.make("shes/AntGather-v0")
    assert env.action_space.shape == (8,)
    assert np.all(env.action_space.low == -30) and np.all(env.action_space.high == 30)


@pytest.mark.parametrize("scene", ["maze", "gather", "flagrun", "ant"])
def test_the_rust_envs_numbers_bit_for_bit(scene):
    ref = json.loads((ROOT / "tests/data/env_reference.json").read_text())[scene]
    env = gymnasium.make([k for k, v in SCENE_OF.items() if v == scene][0]).unwrapped
    obs, _ = env.reset(seed=ref["seed"])
    seen = [obs]
    for t, (reward, end) in enumerate(zip(ref["rewards"], ref["ends"])):
        j = np.arange(env.action_space.shape[0])
        action = 30.0 * np.sin(0.37 * t + 1.3 * j)
        obs, r, terminated, truncated, info = env.step(action)
        assert r == reward, f"step {t}: reward {r} != {reward}"
        assert [terminated, truncated] == end
        x, y, yaw = ref["torso_xy_yaw"][t]
        assert (info["torso"][0], info["torso"][1], info["yaw"]) == (x, y, yaw)
        if t % 20 == 19 or terminated or truncated:
            seen.append(obs)
    assert len(seen) == len(ref["obs"])
    for got, want in zip(seen, ref["obs"]):
        np.testing.assert_array_equal(got, np.asarray(want, dtype=np.float32))


def test_gather_objects_are_listed_and_marked_when_eaten():
    env = shes.ShesEnv(scene="gather")
    env.reset(seed=3)
    objects = env.objects()
    assert len(objects) == 16 and sum(o[2] for o in objects) == 8
    assert all(o[3] is None and max(abs(o[0]), abs(o[1])) <= 10 for o in objects)
    # (Objects marked eaten: checked in _eval_in_python, on a trained policy.)
    assert shes.ShesEnv(scene="maze").objects() == []
    env.close()


def _eval_in_python(ckpt, scene, episodes, seed):
    """The evaluation protocol replayed step by step in Python."""
    agent = shes.load_policy(ckpt)
    # Trained before the mujoco solver: on rapier, which shes.eval keeps.
    assert agent.solver == "rapier"
    env = shes.ShesEnv(scene=scene, evaluation=True, solver=agent.solver)
    scores, progress, goals = [], 0.0, 0
    for e in range(episodes):
        obs, info = env.reset(seed=shes._core.evaluation_seed(seed, e))
        agent.reset()
        while True:
            obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
            if terminated or truncated:
                break
        if scene == "gather":
            scores.append(float(info["apples"] - info["bombs"]))
            eaten = [o for o in env.objects() if o[3] is not None]
            assert len(eaten) == info["apples"] + info["bombs"]
            assert all(1 <= o[3] <= info["t"] for o in eaten)
        else:
            scores.append(info["goals_reached"] / max(info["goals_set"], 1))
            progress += info["goal_progress"]
            goals += info["goals_set"]
    return scores, (progress / goals if goals else None)


@pytest.mark.parametrize(
    "run, scene",
    [("flagrun-es-1ep", "flagrun"), ("gather-shes-glorot", "gather")],
)
def test_a_loaded_policy_acts_as_shes_eval(run, scene):
    ckpt = ROOT / "docs/runs" / run / "checkpoints/latest.ckpt"
    report = shes.eval(ckpt, episodes=2, seed=1000, threads=2)
    assert report["scene"] == scene
    scores, progress = _eval_in_python(ckpt, scene, 2, 1000)
    assert scores == report["scores"]
    if scene == "flagrun":
        assert progress == report["mean_progress"], "the same floats, summed in the same order"
    agent = shes.load_policy(ckpt)
    assert agent.method == ("es" if scene == "flagrun" else "shes")


def test_the_vector_env_steps_each_env_as_alone_and_autoresets():
    n, steps = 4, 60
    vec = gymnasium.make_vec("shes/AntFlagrun-v0", num_envs=n, vectorization_mode="vector_entry_point", episode_steps=25)
    obs, _ = vec.reset(seed=11)
    assert obs.shape == (n, 32) and obs.dtype == np.float32
    rng = np.random.default_rng(0)
    actions = rng.uniform(-30, 30, size=(steps, n, 8))
    history = [obs]
    rewards, ends = [], []
    for t in range(steps):
        obs, r, term, trunc, _ = vec.step(actions[t])
        history.append(obs), rewards.append(r), ends.append(term | trunc)
    # Env i alone, its first two episodes (25 steps each, then one reset step).
    for i in range(n):
        alone = shes.ShesEnv(scene="flagrun", episode_steps=25)
        first = shes._core.derive_seed(shes._core.derive_seed(11, i), 0)
        o, _ = alone.reset(seed=first)
        np.testing.assert_array_equal(o, history[0][i])
        t = 0
        while True:
            o, r, te, tr, _ = alone.step(actions[t, i])
            np.testing.assert_array_equal(o, history[t + 1][i])
            assert r == rewards[t][i]
            t += 1
            if te or tr:
                break
        assert ends[t - 1][i]
        # Next step: the autoreset, reward 0, the second episode's start.
        second = shes._core.derive_seed(shes._core.derive_seed(11, i), 1)
        o, _ = alone.reset(seed=second)
        np.testing.assert_array_equal(o, history[t + 1][i])
        assert rewards[t][i] == 0.0 and not ends[t][i]
    # Any thread count: the same numbers.
    one = shes.ShesVectorEnv(n, scene="flagrun", episode_steps=25, threads=1)
    o, _ = one.reset(seed=11)
    for t in range(steps):
        o, r, _, _, _ = one.step(actions[t])
    np.testing.assert_array_equal(o, history[-1])


@pytest.mark.parametrize("solver", ["rapier", "mujoco"])
def test_set_state_then_step_is_the_step_from_that_state(solver):
    # Play a few steps, note the state; a second env set to it steps the same
    # on the mujoco solver, whose state is qpos and qvel alone. (Rapier's
    # also holds its contacts' impulses from the step before: its friction
    # creep and warm start read them, so there the next step differs.)
    env = shes.ShesEnv("gather", solver=solver)
    env.reset(seed=5)
    action = np.linspace(-20, 20, env.action_space.shape[0])
    for _ in range(6):
        env.step(action)
    qpos, qvel = env.state()
    assert qpos.shape == (15,) and qvel.shape == (14,)
    after, *_ = env.step(action)
    other = shes.ShesEnv("gather", solver=solver)
    other.reset(seed=5)
    other.set_state(qpos, qvel)
    # The physics holds its state in f32, its rotations normalised.
    np.testing.assert_allclose(other.state()[0], qpos, atol=1e-6)
    np.testing.assert_allclose(other.state()[1], qvel, atol=1e-5)
    if solver == "rapier":
        return
    again, *_ = other.step(action)
    # The robot's part of the observation (the clocks differ).
    start, end = env._core.robot_obs
    np.testing.assert_allclose(again[start:end], after[start:end], atol=1e-4)
    assert not np.allclose(after[start:end], other.step(-action)[0][start:end], atol=1e-2)


def test_set_state_rejects_bad_states():
    env = shes.ShesEnv("ant", solver="mujoco")
    env.reset(seed=1)
    qpos, qvel = env.state()
    with pytest.raises(ValueError, match="qpos has 14 values, not 15"):
        env.set_state(qpos[:14], qvel)
    bad = qvel.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"qvel\[3\] is not a finite number"):
        env.set_state(qpos, bad)
    tilted = qpos.copy()
    tilted[3] = 2.0
    with pytest.raises(ValueError, match="quaternion"):
        env.set_state(tilted, qvel)
    with pytest.raises(ValueError, match='"rapier" and "mujoco"'):
        shes.ShesEnv("ant", solver="bullet")


def test_bad_input_is_a_python_error_not_a_crash():
    env = shes.ShesEnv(scene="gather")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="8 values"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="cannot read"):
        shes.ShesEnv(scene="no/such/scene.toml")
    with pytest.raises(ValueError):
        shes.load_policy(ROOT / "README.md")
    with pytest.raises(ValueError, match="shape"):
        shes.ShesVectorEnv(2, scene="maze").step(np.zeros((3, 8)))


TINY = {
    "scene": "maze",
    "policies": 8,
    "episodes": 1,
    "episode_steps": 50,
    "noise_table_size": 2_000_000,
    "hidden": [16],
    "eval_every": 2,
    "eval_episodes": 2,
}


def test_train_and_eval_from_python(tmp_path):
    run = shes.train(TINY, out=tmp_path / "run", generations=2, threads=2)
    assert (run / "checkpoints/latest.ckpt").exists()
    lines = (run / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == 2
    again = shes.train(resume=run, generations=3)
    assert again == run and len((run / "metrics.jsonl").read_text().splitlines()) == 3
    report = shes.eval(run / "checkpoints/latest.ckpt", episodes=2)
    assert report["generation"] == 3 and len(report["scores"]) == 2
    with pytest.raises(ValueError, match="policies"):
        shes.train({**TINY, "policies": 7}, out=tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_tensorboard_reads_every_metric_as_metrics_jsonl_has_it(tmp_path):
    """TensorBoard's own reader, on a run trained, then resumed."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = shes.train(TINY, out=tmp_path / "run", generations=2, threads=1)
    shes.train(resume=run, generations=3)
    lines = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
    acc = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    expected = {}
    for line in lines:
        for key, value in line.items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                tag = "eval/" + key[5:] if key.startswith("eval_") else "train/" + key
                expected.setdefault(tag, []).append((line["env_steps"], float(np.float32(value))))
    assert "eval/score" in expected and "train/primitive_fitness_mean" in expected
    assert sorted(acc.Tags()["scalars"]) == sorted(expected)
    for tag, points in expected.items():
        assert [(e.step, e.value) for e in acc.Scalars(tag)] == points, tag


def test_a_policy_trained_on_other_bits_loads_with_a_warning(tmp_path, monkeypatch):
    run = shes.train(TINY, out=tmp_path / "run", generations=1, threads=1)
    ckpt = run / "checkpoints/latest.ckpt"
    monkeypatch.setenv("SHES_BITS_FINGERPRINT", "00000000000000bb")
    with pytest.warns(UserWarning, match="trained on bits"):
        agent = shes.load_policy(ckpt)
    assert agent.method == "shes"


def test_ctrl_c_checkpoints_and_raises_keyboard_interrupt(tmp_path):
    # Python's own Ctrl-C handler, even where SIGINT came ignored (a
    # background job of a script).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            shes.train({**TINY, "eval_every": 0, "checkpoint_every": 1000}, out=tmp_path / "run", generations=3000)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    lines = (tmp_path / "run/metrics.jsonl").read_text().splitlines()
    assert 0 < len(lines) < 3000, "stopped early"
    assert (tmp_path / "run/checkpoints/latest.ckpt").exists()


def test_record_video_writes_an_episode(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gymnasium.make("shes/AntMaze-v0", render_mode="rgb_array", width=120, height=120, episode_steps=30)
    env = RecordVideo(env, video_folder=str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=2)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def _run_exported():
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_exported", ROOT / "tools/run_exported.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "run, scene",
    [("flagrun-es-1ep", "flagrun"), ("gather-shes-glorot", "gather")],
)
def test_an_exported_policy_acts_as_the_rust_one(run, scene):
    """tools/run_exported.py (numpy alone) on the observations of an
    evaluation episode gives the Rust policy's actions within 1e-5 of the
    action range."""
    ckpt = ROOT / "docs/runs" / run / "checkpoints/latest.ckpt"
    doc = json.loads(shes._core.export(str(ckpt)))
    assert doc["format"] == "shes-policy" and doc["version"] == 1
    exported = _run_exported().ExportedPolicy(doc)
    agent = shes.load_policy(ckpt)
    env = shes.ShesEnv(scene=scene, evaluation=True, solver=agent.solver)
    obs, info = env.reset(seed=shes._core.evaluation_seed(1000, 0))
    agent.reset(), exported.reset()
    worst = 0.0
    for _ in range(300):
        rust = agent.act(obs, info)
        mine = exported.act(obs, info["torso"], info["yaw"])
        worst = max(worst, float(np.max(np.abs(rust - mine))) / 30.0)
        obs, _, terminated, truncated, info = env.step(rust)
        if terminated or truncated:
            break
    assert worst < 1e-5, f"largest difference {worst:.2e} of the action range"
