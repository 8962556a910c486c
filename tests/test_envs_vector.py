"""The native vector environments against Gymnasium's SyncVectorEnv, autoreset modes, two compiled calls a step."""

from __future__ import annotations

import copy
import pickle
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import ema_env  # noqa: F401
from ema_env.envs import EMAVectorEnv
from ema_env.envs import engine as engine_module
from ema_env.simulator import BatchPlant

REGISTERED = sorted(env_id for env_id in gym.registry if env_id.startswith("ema_env/"))
MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]


def _pair(env_id: str, n: int, mode: AutoresetMode, **kwargs):
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
                        **kwargs)
    return native, sync


def _assert_same(a, b, what: str) -> None:
    if data_equivalence(a, b, exact=True):
        return
    if isinstance(a, dict):
        bad = sorted(k for k in set(a) | set(b) if k not in a or k not in b or
                     not data_equivalence(a[k], b[k], exact=True))
        raise AssertionError(f"{what} differs in keys {bad[:5]}")
    raise AssertionError(f"{what} differs:\n{a}\n{b}")


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
@pytest.mark.parametrize("env_id", REGISTERED)
def test_native_vector_env_matches_sync_vector_env(env_id, mode):
    """Same seeds, same actions: bit-identical observations, rewards, flags and infos, across autoresets
    (episodes of 40 and 60 steps here)."""
    extra = {"decision_period_s": 2e-3} if "Detection" in env_id else {}
    native, sync = _pair(env_id, 3, mode, duration_s=0.08, **extra)
    assert isinstance(native.unwrapped, EMAVectorEnv) and native.metadata["autoreset_mode"] == mode
    assert native.single_observation_space == sync.single_observation_space
    assert native.action_space == sync.action_space
    _assert_same(native.reset(seed=21), sync.reset(seed=21), "reset")
    native.action_space.seed(4)
    for k in range(130):
        actions = native.action_space.sample()
        for name, a, b in zip(("obs", "reward", "terminated", "truncated", "info"), native.step(actions),
                              sync.step(actions), strict=True):
            _assert_same(a, b, f"step {k} {name}")
    _assert_same(native.reset(), sync.reset(), "second reset")


@pytest.mark.parametrize("env_id", REGISTERED)
def test_reset_mask_and_seed_list(env_id):
    native, sync = _pair(env_id, 4, AutoresetMode.NEXT_STEP, duration_s=0.05)
    seeds = [3, 4, 8, 1]
    _assert_same(native.reset(seed=seeds), sync.reset(seed=seeds), "reset(seed=list)")
    native.action_space.seed(0)
    for _ in range(7):
        a = native.action_space.sample()
        _assert_same(native.step(a), sync.step(a), "step")
    mask = np.array([True, False, False, True])
    _assert_same(native.reset(seed=[5, None, None, 6], options={"reset_mask": mask}),
                 sync.reset(seed=[5, None, None, 6], options={"reset_mask": mask}), "masked reset")
    for _ in range(60):
        a = native.action_space.sample()
        _assert_same(native.step(a), sync.step(a), "step after masked reset")


def test_disabled_autoreset():
    env_id = "ema_env/FaultDetection-v0"
    native, sync = _pair(env_id, 2, AutoresetMode.DISABLED, duration_s=0.01)
    _assert_same(native.reset(seed=0), sync.reset(seed=0), "reset")
    for _ in range(10):
        out = native.step(np.zeros(2, np.int64))
        sync.step(np.zeros(2, np.int64))
    assert out[3].all()
    with pytest.raises(RuntimeError, match="reset_mask"):
        native.step(np.zeros(2, np.int64))
    mask = np.array([True, False])
    _assert_same(native.reset(options={"reset_mask": mask}), sync.reset(options={"reset_mask": mask}), "masked")


def test_make_vec_defaults_to_the_native_vector_env():
    for env_id in REGISTERED:
        venv = gym.make_vec(env_id, num_envs=2, duration_s=0.01)
        assert isinstance(venv.unwrapped, EMAVectorEnv)
        assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        assert not isinstance(venv, SyncVectorEnv)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_two_compiled_calls_per_step(env_id, monkeypatch):
    """Every vector step is two compiled calls for the whole batch, the plant's kernel entry and the task's
    pass, each on the engine's arena, and nothing else advances the plant."""
    calls = []
    def counting(kind, original):
        def counted(*args):
            calls.append((kind, args))
            return original(*args)
        return counted
    monkeypatch.setattr(engine_module, "PLANT_STEPS", {level: counting("plant", step)
                                                       for level, step in engine_module.PLANT_STEPS.items()})
    monkeypatch.setattr(engine_module, "TASKS", {
        task: SimpleNamespace(pack=module.pack, post=counting("task", module.post),
                              HOLDS_ACTION_TORQUE=module.HOLDS_ACTION_TORQUE)
        for task, module in engine_module.TASKS.items()})
    for name in ("advance", "advance_t"):
        monkeypatch.setattr(BatchPlant, name, lambda *a, **k: pytest.fail("the env advanced the plant from Python"))
    venv = gym.make_vec(env_id, num_envs=16, duration_s=0.02)
    venv.reset(seed=0)
    for _ in range(30):                                  # through an autoreset at step 20
        venv.step(venv.action_space.sample())
    engine = venv.unwrapped._engine
    assert engine.n == 16 and [kind for kind, _ in calls] == ["plant", "task"] * 30
    assert all(len(args) == 1 and args[0] is engine._arena for _, args in calls)   # the whole batch's arena


@pytest.mark.parametrize("env_id", REGISTERED)
def test_vector_bad_actions(env_id):
    venv = gym.make_vec(env_id, num_envs=3, duration_s=0.01)
    venv.reset(seed=0)
    if "Detection" in env_id:
        bad = [np.array([0, 1]), np.array([0, 1, 5]), np.array([0, -1, 2]), np.array([0.0, 1.0, 2.0]),
               np.zeros((3, 1), np.int64)]
    else:
        bad = [np.zeros((3,), np.float32), np.zeros((2, 1)), np.full((3, 1), 1.5), np.full((3, 1), np.nan),
               [["a"], ["b"], ["c"]]]
    for actions in bad:
        with pytest.raises(ValueError, match="actions"):
            venv.step(actions)


def test_vector_bad_kwargs_and_seeds():
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("ema_env/FaultDetection-v0", num_envs=0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        gym.make_vec("ema_env/FaultDetection-v0", num_envs=2, autoreset_mode="Sometimes")
    with pytest.raises(ValueError, match="window_length"):
        gym.make_vec("ema_env/FaultTolerantControl-v0", num_envs=2, window_length=-1)
    venv = gym.make_vec("ema_env/FaultDetection-v0", num_envs=2)
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([1, 0])})
    with pytest.raises(ValueError, match="options"):
        venv.reset(options={"bogus": 1})
    with pytest.raises(RuntimeError, match="reset"):
        gym.make_vec("ema_env/FaultDetection-v0", num_envs=2).step(np.zeros(2, np.int64))


@pytest.mark.parametrize("env_id", REGISTERED)
def test_vector_pickle_and_copy(env_id):
    venv = gym.make_vec(env_id, num_envs=3, duration_s=0.05).unwrapped
    venv.reset(seed=2)
    venv.action_space.seed(0)
    for _ in range(20):
        venv.step(venv.action_space.sample())
    clones = [pickle.loads(pickle.dumps(venv)), copy.deepcopy(venv)]
    actions = [venv.action_space.sample() for _ in range(40)]
    ref = [venv.step(a) for a in actions]
    for clone in clones:
        _assert_same([clone.step(a) for a in actions], ref, "clone")


def test_vector_render():
    venv = gym.make_vec("ema_env/FaultTolerantControl-v0", num_envs=10, duration_s=0.05, render_mode="rgb_array")
    venv.reset(seed=0)
    for _ in range(30):
        venv.step(venv.action_space.sample())
    frames = venv.render()
    assert len(frames) == 8 and all(f.shape == (480, 640, 3) and f.dtype == np.uint8 for f in frames)
    venv.close()
