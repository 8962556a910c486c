"""The engine's arena: one buffer holding every array of an env step, viewed alike from Python and compiled code."""

import gymnasium as gym
import numpy as np
import pytest
from numba import njit

import ema_env  # noqa: F401
from ema_env.envs.arena import HEADER_FIELDS, Arena, view_1d, view_2d, view_3d, view_4d


def _arrays():
    rng = np.random.default_rng(0)
    return [rng.normal(size=(3, 5)), rng.normal(size=7), rng.normal(size=(2, 3, 4)), rng.normal(size=(2, 1, 3, 2)),
            rng.normal(size=(4, 3)).astype(np.float32), rng.normal(size=(2, 2, 3, 5)).astype(np.float32),
            rng.integers(-9, 9, size=6), rng.integers(-9, 9, size=(3, 2)), rng.random(5) > 0.5]


@njit
def _compiled_views(buffer):
    return (view_2d(buffer, 0, np.float64), view_1d(buffer, 1, np.float64), view_3d(buffer, 2, np.float64),
            view_4d(buffer, 3, np.float64), view_2d(buffer, 4, np.float32), view_4d(buffer, 5, np.float32),
            view_1d(buffer, 6, np.int64), view_2d(buffer, 7, np.int64), view_1d(buffer, 8, np.bool_))


@njit
def _write_through(buffer):
    view_2d(buffer, 0, np.float64)[2, 4] = 42.0
    view_4d(buffer, 5, np.float32)[1, 1, 2, 4] = -3.5
    view_2d(buffer, 7, np.int64)[2, 1] = 77
    view_1d(buffer, 8, np.bool_)[3] = True


def test_views_hold_the_arrays_aligned_in_one_buffer():
    arrays = _arrays()
    arena = Arena(arrays)
    for a, v in zip(arrays, arena.views, strict=True):
        assert v.dtype == a.dtype and v.shape == a.shape and v.flags.c_contiguous and v.flags.writeable
        np.testing.assert_array_equal(v, a)
        assert np.shares_memory(v, arena.buffer) and not np.shares_memory(v, a)
        assert v.ctypes.data % 64 == 0
    for v, w in zip(arena.views, arena.views[1:], strict=False):
        assert not np.shares_memory(v, w)


def test_compiled_views_are_the_same_arrays():
    arrays = _arrays()
    arena = Arena(arrays)
    for a, c in zip(arrays, _compiled_views(arena.buffer), strict=True):
        assert c.dtype == a.dtype and c.shape == a.shape
        np.testing.assert_array_equal(c, a)
    _write_through(arena.buffer)
    v = arena.views
    assert v[0][2, 4] == 42.0 and v[5][1, 1, 2, 4] == np.float32(-3.5) and v[7][2, 1] == 77 and v[8][3]


def test_arena_rejects_arrays_of_more_than_four_dimensions():
    with pytest.raises(ValueError, match="at most 4 dimensions"):
        Arena([np.zeros((1, 1, 1, 1, 1))])


def _grow_table(eng):
    shape = eng.tabs.shape
    grown = np.zeros(shape[:2] + (2 * shape[2], shape[3]))
    grown[:, :, :shape[2]] = eng.tabs
    eng.tabs = grown
    eng._pack()


@pytest.mark.parametrize("env_id", ["ema_env/FaultDetection-v0", "ema_env/FaultTolerantControl-v0"])
def test_engine_arrays_stay_in_the_arena_when_it_is_repacked(env_id):
    """Re-packing (as a growing profile table does) moves every array into a new arena, the plant's
    included, and the episode goes on exactly as without it."""
    envs = [gym.make(env_id, duration_s=0.05) for _ in range(2)]
    for env in envs:
        env.reset(seed=3)
    eng = envs[1].unwrapped._engine
    first = eng._arena
    _grow_table(eng)
    assert eng._arena is not first
    p = eng.plant
    for a in (p.params, p.faults, p.state, p._backup, p.status, p.replace_cascade, p.ambient_degc, eng.inp, eng.out,
              eng.tabs, eng.ep, eng.cnt, eng.cfg, eng.ring, eng.obs, eng.res, eng.act):
        assert np.shares_memory(a, eng._arena)
    action = envs[0].action_space.sample() * 0
    runs = [np.array([env.step(action)[0] for _ in range(40)]) for env in envs]
    np.testing.assert_array_equal(runs[0], runs[1])


def test_engine_slots_are_the_arrays_compiled_code_reads():
    """Slot A_x of an engine's arena is the array the engine calls x (the order `_step_batch` relies on)."""
    from ema_env.envs import engine
    env = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.05)
    env.reset(seed=0)
    eng = env.unwrapped._engine
    p = eng.plant
    e = engine
    slots = {e.A_PARAMS: p.params, e.A_FAULTS: p.faults, e.A_STATE: p.state, e.A_BACKUP: p._backup,
             e.A_STATUS: p.status, e.A_REPLACE: p.replace_cascade, e.A_AMBIENT: p.ambient_degc, e.A_INP: eng.inp,
             e.A_OUT: eng.out, e.A_TABS: eng.tabs, e.A_EP: eng.ep, e.A_CNT: eng.cnt, e.A_CFG: eng.cfg,
             e.A_RING: eng.ring, e.A_OBS: eng.obs, e.A_RES: eng.res, e.A_ACT: eng.act, e.A_WORK: eng._work,
             e.A_MEASURED: eng._measured, e.A_VALUES: eng._values, e.A_PLANT: eng._plant_scalars}
    assert sorted(slots) == list(range(len(slots)))
    header = eng._arena[:len(slots) * HEADER_FIELDS * 8].view(np.int64).reshape(len(slots), HEADER_FIELDS)
    for slot, array in slots.items():
        assert eng._arena.ctypes.data + header[slot, 0] == array.ctypes.data
        assert tuple(header[slot, 1:1 + array.ndim]) == array.shape
