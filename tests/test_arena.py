"""The engine's arena: one buffer holding every array of an env step, viewed alike from Python and compiled code."""

import gymnasium as gym
import numpy as np
import pytest
from numba import literal_unroll, njit

import ema_env  # noqa: F401
from ema_env.envs.arena import Arena, view_1d, view_2d, view_3d, view_4d
from ema_env.envs.layout import SLOTS, arrays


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
    for slot in SLOTS:
        owner, attr = eng._slot_owner(slot.name)
        array = getattr(owner, attr)
        assert array.size == 0 or np.shares_memory(array, eng._arena), slot.name     # (empty: the sample logs)
    action = envs[0].action_space.sample() * 0
    runs = [np.array([env.step(action)[0] for _ in range(40)]) for env in envs]
    np.testing.assert_array_equal(runs[0], runs[1])


@njit
def _slot_pointers(arena):
    pointers = []
    for array in literal_unroll(arrays(arena)):
        pointers.append(array.ctypes.data)
    return pointers


def test_engine_slots_are_the_arrays_compiled_code_reads():
    """Each slot of `SLOTS` is, in compiled code (`arrays`), the array the engine (or its plant) holds under
    that name, with the declared dtype and rank."""
    env = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.05)
    env.reset(seed=0)
    eng = env.unwrapped._engine
    pointers = _slot_pointers(eng._arena)
    for slot, pointer in zip(SLOTS, pointers, strict=True):
        owner, attr = eng._slot_owner(slot.name)
        array = getattr(owner, attr)
        assert array.size == 0 or array.ctypes.data == pointer, slot.name   # an empty view's address is arbitrary
        assert array.dtype == slot.dtype and array.ndim == slot.ndim, slot.name
    sizes = [getattr(*eng._slot_owner(slot.name)).size for slot in SLOTS]
    assert len({p for p, size in zip(pointers, sizes, strict=True) if size}) == sum(1 for size in sizes if size)
