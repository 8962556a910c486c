"""Partial and full jams as the physics defines them: a partial jam always moves when the saturated motor
pushes, a full one never moves once stuck, whatever the mission's air load and the housing temperature."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

import ema_env
from ema_env import EMAParams, Jam
from ema_env.envs import EpisodeDistribution, true_channel
from ema_env.envs.scenario import LOAD_GRID_S, POSITION_MARGIN_M, largest_air_load_n
from ema_env.faults import (
    JAM_KINDS,
    FaultDistribution,
    JamEnvelope,
    fault_severity,
    friction_factor_range,
    jam_envelope,
    torque_peak_factor,
)

P = EMAParams.paper()
M = P.mpt
AT_REST_N = M.coulomb_friction_n + M.stribeck_friction_n * math.exp(-M.stick_velocity_m_s / M.stribeck_velocity_m_s)
A_PLUS_B = M.load_friction_mean + M.load_friction_quadrant          # motor drives against the load
A_MINUS_B = M.load_friction_mean - M.load_friction_quadrant         # load back-drives
JAMS_ONLY = FaultDistribution(fault_probability=1.0, class_weights=(1, 0, 0, 0))

# ---- sweep over seeded jam episodes of the default distribution ----
SWEEP_ENVS = 96
SWEEP_DURATION_S = 10.0
SWEEP_SEED = 2024
SAMPLE_S = 1.0e-3
#: A partial jam is never held stuck against a position error above this for more than `STUCK_ERROR_S`:
#: the torque saturates from 0.47 mm of error at rest (K_p·K_v·e = C_lim), and the one-sample lag of a
#: command step is allowed for.
STUCK_ERROR_M = 1.0e-3
STUCK_ERROR_S = 5.0e-3
#: Whenever the error exceeds `FOLLOW_ERROR_M`, within `FOLLOW_WINDOW_S` the surface moves by
#: `FOLLOW_MOVE_M` towards the command, unless the command itself comes back within half the error.
FOLLOW_ERROR_M = 2.0e-3
FOLLOW_WINDOW_S = 0.5
FOLLOW_MOVE_M = 1.0e-3
#: Bound of the surface's travel once a full jam has stuck after its full development (measured by
#: ``benchmarks/jam_kinds.py``: at most 0.036 mm over 256 episodes, the elastic give of the nut-screw under
#: the varying air load, |ΔF_L|/k_e).
LOCKED_TRAVEL_M = 1.0e-4
#: A fully developed full jam sticks within this time (measured: at most 51 ms over 256 episodes).
LOCK_DELAY_S = 0.2

_CHANNELS = ("x_surface_m", "position_command_m", "x_motor_m", "rotor_stuck", "jam_force_n", "force_external_n")


@pytest.fixture(scope="module")
def sweep() -> dict:
    """`SWEEP_ENVS` jam episodes of the default distribution on the native vector env, never alarming;
    every true channel of `_CHANNELS` at every sample, and the episodes."""
    venv = gym.make_vec("ema_env/FaultDetection-v0", num_envs=SWEEP_ENVS, vectorization_mode="vector_entry_point",
                        duration_s=SWEEP_DURATION_S, faults=JAMS_ONLY)
    _, info = venv.reset(seed=SWEEP_SEED)
    episodes = list(venv.unwrapped._engine.episodes)
    n = round(SWEEP_DURATION_S / SAMPLE_S)
    out = {name: np.empty((SWEEP_ENVS, n + 1)) for name in _CHANNELS}
    kinds = info["jam_kind"].copy()
    action = np.zeros(SWEEP_ENVS, dtype=np.int64)
    for k in range(n + 1):
        if k:
            _, _, terminated, truncated, info = venv.step(action)
            assert not terminated.any() and (truncated.all() if k == n else not truncated.any())
            assert np.array_equal(info["jam_kind"], kinds)
        for name in _CHANNELS:
            out[name][:, k] = true_channel(info, name)
    venv.close()
    out["episodes"] = episodes
    out["jam_kind"] = kinds
    return out


def _developed(episode) -> int:
    """First sample at which the episode's jam has its full force."""
    return math.ceil((episode.onset_s + episode.ramp_s) / SAMPLE_S - 1e-9)


def _longest_run(mask: np.ndarray) -> int:
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int((ends - starts).max()) if starts.size else 0


def test_sweep_draws_both_kinds_within_their_ranges(sweep):
    kinds = sweep["jam_kind"]
    assert set(kinds) == {"partial", "full"} and min(np.sum(kinds == "partial"), np.sum(kinds == "full")) >= 30
    for e, kind in zip(sweep["episodes"], kinds, strict=True):
        env = e.jam_envelope
        assert e.jam_kind == kind == env.kind(e.fault.force_n)
        if kind == "partial":
            assert 0.3 * env.partial_max_force_n <= e.fault.force_n <= 0.9 * env.partial_max_force_n * (1 + 1e-12)
        else:
            assert 1.1 * env.lock_force_n <= e.fault.force_n * (1 + 1e-12) <= 2.0 * env.lock_force_n * (1 + 1e-12)


def test_sweep_loads_and_positions_stay_within_the_envelope_bound(sweep):
    """The bound the kinds are derived from holds: |air load| <= `largest_air_load_n` at every sample, and
    the surface stays within max|command| + `POSITION_MARGIN_M`."""
    for i, e in enumerate(sweep["episodes"]):
        assert np.abs(sweep["force_external_n"][i]).max() <= e.jam_envelope.largest_load_n
        assert np.abs(sweep["x_surface_m"][i]).max() <= np.abs(sweep["position_command_m"][i]).max() + POSITION_MARGIN_M


def test_every_partial_jam_moves_when_commanded(sweep):
    w = round(FOLLOW_WINDOW_S / SAMPLE_S)
    checked = 0
    for i in np.flatnonzero(sweep["jam_kind"] == "partial"):
        e = sweep["episodes"][i]
        k0 = _developed(e)
        x, cmd = sweep["x_surface_m"][i, k0:], sweep["position_command_m"][i, k0:]
        np.testing.assert_allclose(sweep["jam_force_n"][i, k0:], e.fault.force_n)
        err = cmd - x
        stuck = sweep["rotor_stuck"][i, k0:] > 0.5
        longest = _longest_run(stuck & (np.abs(err) > STUCK_ERROR_M)) * SAMPLE_S
        assert longest <= STUCK_ERROR_S, f"episode {e.episode_seed}: held stuck {longest} s against the command"
        if x.size <= w:
            continue
        xs, es = sliding_window_view(x, w + 1), sliding_window_view(err, w + 1)
        side = np.sign(es[:, 0])
        ahead = np.abs(es[:, 0]) > FOLLOW_ERROR_M
        moved = np.where(side > 0, xs.max(axis=1) - xs[:, 0], xs[:, 0] - xs.min(axis=1)) >= FOLLOW_MOVE_M
        came_back = np.where(side > 0, es.min(axis=1), -es.max(axis=1)) < 0.5 * FOLLOW_ERROR_M
        lagging = ahead & ~moved & ~came_back
        assert not lagging.any(), (f"episode {e.episode_seed}: the surface did not follow the command from "
                                   f"t = {e.onset_s + e.ramp_s + np.argmax(lagging) * SAMPLE_S:.3f} s")
        checked += int(ahead.sum())
    assert checked > 1000                     # the missions do take the surface away from its command


def test_every_full_jam_holds_once_locked(sweep):
    """Once stuck after its full development, a full jam stays stuck to the end of the episode: the
    rotor does not turn and the surface moves by the elastic give only, whichever way the load pushes."""
    n = sweep["x_surface_m"].shape[1]
    locked = 0
    for i in np.flatnonzero(sweep["jam_kind"] == "full"):
        e = sweep["episodes"][i]
        k0 = _developed(e)
        if k0 >= n - round(LOCK_DELAY_S / SAMPLE_S):
            continue                          # fully developed at the very end of the episode
        stuck = sweep["rotor_stuck"][i, k0:] > 0.5
        assert stuck.any(), f"episode {e.episode_seed}: never stuck"
        k_lock = k0 + int(np.argmax(stuck))
        assert (k_lock - k0) * SAMPLE_S <= LOCK_DELAY_S
        assert np.all(sweep["rotor_stuck"][i, k_lock:] > 0.5), f"episode {e.episode_seed}: broke away"
        assert np.ptp(sweep["x_motor_m"][i, k_lock:]) == 0.0
        assert np.ptp(sweep["x_surface_m"][i, k_lock:]) < LOCKED_TRAVEL_M
        locked += 1
    assert locked >= 25


# ---- the envelope against the kernel's stick condition ----

def _travel_after_command_m(jam_n: float, load_n: float, ambient_degc: float) -> float:
    """Largest surface travel after a +5 mm command step at 0.2 s, under a constant air load ``load_n``
    (positive opposes the step), with a jam of ``jam_n`` from the start [m]."""
    traj = ema_env.simulate(level="full", duration_s=1.2, position_command_m=lambda t: 5e-3 * (t >= 0.2),
                            external_force_n=load_n, faults=[Jam(0.0, jam_n)], params=P,
                            ambient_temperature_degc=ambient_degc)
    x = traj["x_surface_m"]
    return float(np.abs(x[traj.t_s >= 0.2] - x[traj.t_s >= 0.2][0]).max())


def test_partial_limit_is_the_breakaway_of_the_saturated_motor():
    """At −40 °C (μ̃_f = 1.5) against a 10 kN opposing load, the kernel breaks away 3 % below
    `partial_max_force_n` (and creeps on: the net force is small, the kinetic friction rises with speed) and
    stays stuck 3 % above it (the surface moves by the elastic give only)."""
    env = jam_envelope(P, 10e3, -40.0)
    assert env.friction_factor_range == (1.0, 1.5)
    expected = P.max_force_n - 10e3 - 1.5 * (AT_REST_N + A_PLUS_B * 10e3)
    assert env.partial_max_force_n == pytest.approx(expected, rel=1e-12)
    assert _travel_after_command_m(0.97 * env.partial_max_force_n, 10e3, -40.0) > 1e-3
    assert _travel_after_command_m(1.03 * env.partial_max_force_n, 10e3, -40.0) < 1e-4


def test_lock_force_holds_an_aiding_load_with_the_motor_pushing_the_same_way():
    """At 20 °C (μ̃_f = 1.0) a 10 kN load aiding the motor's push: the lock force holds; a jam below what
    the steady motor plus the load overcome, F_max + L − (F_0 + (a − b)·L), is back-driven."""
    env = jam_envelope(P, 10e3, 20.0)
    assert env.friction_factor_range[0] == 1.0
    peak = torque_peak_factor(P.drive.current_loop_damping) * P.max_force_n
    assert env.lock_force_n == pytest.approx(peak + 10e3 - (AT_REST_N + A_MINUS_B * 10e3), rel=1e-12)
    assert _travel_after_command_m(env.lock_force_n, -10e3, 20.0) < 1e-4
    back_driven = P.max_force_n + 10e3 - (AT_REST_N + A_MINUS_B * 10e3)
    assert _travel_after_command_m(0.95 * back_driven, -10e3, 20.0) > 3e-3


# ---- the classification itself ----

def test_torque_peak_factor_is_the_l1_norm_of_the_torque_loop():
    zeta = P.drive.current_loop_damping
    wd = math.sqrt(1.0 - zeta**2)
    t = np.linspace(0.0, 60.0, 600_001)
    h = np.exp(-zeta * t) * np.sin(wd * t) / wd                 # impulse response, ω_i = 1
    assert torque_peak_factor(zeta) == pytest.approx(np.trapezoid(np.abs(h), t), rel=1e-6)
    assert torque_peak_factor(zeta) == pytest.approx(1.0964, abs=1e-4)
    assert torque_peak_factor(1.0) == torque_peak_factor(2.0) == 1.0
    for bad in (0.0, -0.5, float("nan"), "0.7"):
        with pytest.raises(ValueError, match="damping"):
            torque_peak_factor(bad)


def test_friction_factor_range_over_the_reachable_temperatures():
    assert friction_factor_range(M) == (1.0, 1.5)
    assert friction_factor_range(M, -40.0) == (1.0, 1.5)
    assert friction_factor_range(M, 20.0) == (1.0, 1.25)
    assert friction_factor_range(M, 50.0) == pytest.approx((M.friction_factor(50.0), 1.25))
    assert friction_factor_range(M, 200.0) == (1.25, 1.25)
    with pytest.raises(ValueError, match="lowest_temperature_degc"):
        friction_factor_range(M, float("nan"))
    with pytest.raises(ValueError, match="mpt"):
        friction_factor_range(P, 0.0)


def test_envelope_without_load_is_the_friction_at_rest():
    env = jam_envelope(P, 0.0)
    assert env.partial_max_force_n == pytest.approx(P.max_force_n - 1.5 * AT_REST_N, rel=1e-12)
    peak = torque_peak_factor(P.drive.current_loop_damping) * P.max_force_n
    assert env.lock_force_n == pytest.approx(peak - 1.0 * AT_REST_N, rel=1e-12)
    assert env.largest_load_n == 0.0 and env.friction_factor_range == (1.0, 1.5)


def test_envelope_narrows_monotonically_with_the_load():
    loads = np.linspace(0.0, 30e3, 61)
    envs = [jam_envelope(P, float(load), -10.0) for load in loads]
    partial = np.array([e.partial_max_force_n for e in envs])
    lock = np.array([e.lock_force_n for e in envs])
    assert np.all(np.diff(partial) < 0.0) and np.all(np.diff(lock) > 0.0) and np.all(lock > partial)
    assert partial[-1] < 0.0                     # a load beyond the motor leaves no partial jam
    # and with the friction: more friction (a colder housing can reach more) leaves a smaller partial range
    cold, warm = jam_envelope(P, 5e3, -40.0), jam_envelope(P, 5e3, 30.0)
    assert cold.partial_max_force_n < warm.partial_max_force_n and cold.lock_force_n >= warm.lock_force_n
    rough = jam_envelope(P.replace(**{"mpt.coulomb_friction_n": 1.2 * M.coulomb_friction_n,
                                      "mpt.stribeck_friction_n": 1.2 * M.stribeck_friction_n}), 5e3, 30.0)
    assert rough.partial_max_force_n < warm.partial_max_force_n and rough.lock_force_n < warm.lock_force_n


def test_envelope_counts_the_preload_in_the_contact_load():
    preloaded = P.replace(**{"mpt.backlash_m": -2e-5})          # 2·k_e·|x0| = 12 kN on the flanks
    plain, loaded = jam_envelope(P, 5e3, 20.0), jam_envelope(preloaded, 5e3, 20.0)
    assert loaded.partial_max_force_n < plain.partial_max_force_n
    assert loaded.lock_force_n == plain.lock_force_n            # the lower bound of the contact load is |F_L|


def test_envelope_kinds():
    env = jam_envelope(P, 5e3, 0.0)
    assert env.kind(0.5 * env.partial_max_force_n) == "partial"
    assert env.kind(env.partial_max_force_n) == "marginal"
    assert env.kind(0.5 * (env.partial_max_force_n + env.lock_force_n)) == "marginal"
    assert env.kind(env.lock_force_n) == "full" and env.kind(3 * env.lock_force_n) == "full"
    assert JAM_KINDS == ("none", "partial", "full")


@pytest.mark.parametrize("kwargs, match", [
    ({"params": "paper", "largest_load_n": 0.0}, "params"),
    ({"params": P, "largest_load_n": -1.0}, "largest_load_n"),
    ({"params": P, "largest_load_n": float("inf")}, "largest_load_n"),
    ({"params": P, "largest_load_n": True}, "largest_load_n"),
    ({"params": P, "largest_load_n": 0.0, "lowest_temperature_degc": float("nan")}, "lowest_temperature_degc"),
    ({"params": P.replace(**{"controller.torque_limit_nm": 0.5}), "largest_load_n": 0.0}, "params"),
])
def test_envelope_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jam_envelope(**kwargs)


@pytest.mark.parametrize("field, value", [
    ("partial_jam_force_fraction", (0.3, 1.0)),
    ("partial_jam_force_fraction", (0.0, 0.5)),
    ("partial_jam_force_fraction", (0.6, 0.5)),
    ("partial_jam_force_fraction", (0.3, float("nan"))),
    ("full_jam_force_fraction", (0.9, 2.0)),
    ("full_jam_force_fraction", (2.0, 1.5)),
    ("full_jam_force_fraction", 1.5),
])
def test_fault_distribution_rejects_bad_jam_fractions(field, value):
    with pytest.raises(ValueError, match=f"FaultDistribution.{field}") as err:
        FaultDistribution(**{field: value})
    assert repr(value) in str(err.value) or str(value) in str(err.value)


def test_fault_distribution_draws_inside_the_episode_ranges():
    env = jam_envelope(P, 6e3, 0.0)
    dist = FaultDistribution(fault_probability=1.0, class_weights=(1, 0, 0, 0))
    kinds = set()
    for seed in range(200):
        jam = dist.sample(np.random.default_rng(seed), 10.0, env)
        kind = env.kind(jam.force_n)
        kinds.add(kind)
        if kind == "partial":
            assert 0.3 * env.partial_max_force_n <= jam.force_n <= 0.9 * env.partial_max_force_n
        else:
            assert kind == "full" and 1.1 * env.lock_force_n <= jam.force_n <= 2.0 * env.lock_force_n
    assert kinds == {"partial", "full"}
    # an episode whose loads leave no partial jam draws full ones only
    no_room = JamEnvelope(-100.0, env.lock_force_n, 30e3, (1.0, 1.5))
    assert all(no_room.kind(dist.sample(np.random.default_rng(s), 10.0, no_room).force_n) == "full"
               for s in range(50))


def test_fault_draws_do_not_depend_on_the_outcome():
    """Eight draws whatever the class, and the envelope is asked for only when the fault is a jam."""
    asked = []

    def envelope() -> JamEnvelope:
        asked.append(1)
        return jam_envelope(P, 1e3)

    for weights in ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)):
        rng = np.random.default_rng(5)
        FaultDistribution(fault_probability=1.0, class_weights=weights).sample(rng, 10.0, envelope)
        assert rng.random() == np.random.default_rng(5).random(9)[8]
    assert len(asked) == 1
    with pytest.raises(ValueError, match="jam"):
        FaultDistribution(fault_probability=1.0, class_weights=(1, 0, 0, 0)).sample(np.random.default_rng(0), 1.0,
                                                                                     lambda: 24e3)


def test_jam_severity_is_the_fraction_of_the_lock_force():
    jam = Jam(0.1, 20e3)
    assert fault_severity(jam, 40e3) == (0.5, 20e3)
    assert fault_severity(jam, 10e3) == (1.0, 20e3)
    for bad in (None, 0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="jam_lock_force_n"):
            fault_severity(jam, bad)
    assert fault_severity(None) == (0.0, 0.0) and fault_severity(ema_env.FreeRun(0.1)) == (1.0, 1.0)


def test_largest_air_load_bounds_the_mission_load():
    dist = EpisodeDistribution()
    t = np.arange(round(10.0 / LOAD_GRID_S) + 1) * LOAD_GRID_S
    for seed in range(20):
        m = dist.sample(seed, 10.0, P).mission
        bound = largest_air_load_n(m, 10.0)
        x = m.command_m(t)
        assert np.abs(m.air_load.force_n(t, x)).max() <= bound
        assert bound == pytest.approx(m.air_load.stiffness_n_per_m * (np.abs(x).max() + POSITION_MARGIN_M)
                                      + np.abs(m.air_load.profile(t)).max())
    with pytest.raises(ValueError, match="duration_s"):
        largest_air_load_n(m, 0.0)
    with pytest.raises(ValueError, match="mission"):
        largest_air_load_n("pilot", 1.0)


def test_episodes_record_their_jam_kind():
    jams = EpisodeDistribution(faults=JAMS_ONLY)
    seen = set()
    for seed in range(40):
        e = jams.sample(seed, 10.0, P)
        seen.add(e.jam_kind)
        assert e.jam_kind == e.jam_envelope.kind(e.fault.force_n)
        assert e.severity == min(e.fault.force_n / e.jam_envelope.lock_force_n, 1.0)
        assert (e.severity == 1.0) == (e.jam_kind == "full") and e.severity_si == e.fault.force_n
        assert e.jam_envelope.friction_factor_range == friction_factor_range(
            e.params.mpt, min(e.ambient_temperature_degc, e.initial_temperature_degc))
        assert e.jam_envelope.largest_load_n == largest_air_load_n(e.mission, 10.0)
    assert seen == {"partial", "full"}
    others = EpisodeDistribution(faults=FaultDistribution(fault_probability=1.0, class_weights=(0, 1, 1, 1)))
    for seed in range(10):
        e = others.sample(seed, 10.0, P)
        assert e.jam_kind == "none" and e.jam_envelope is None
    healthy = EpisodeDistribution(faults=FaultDistribution(fault_probability=0.0)).sample(3, 10.0, P)
    assert healthy.jam_kind == "none" and healthy.fault is None


@pytest.mark.parametrize("env_id", ["ema_env/FaultDetection-v0", "ema_env/FaultTolerantControl-v0"])
def test_jam_kind_is_in_info(env_id):
    env = gym.make(env_id, duration_s=0.05, faults=JAMS_ONLY)
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", duration_s=0.05,
                        faults=JAMS_ONLY)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert type(info["jam_kind"]) is str and info["jam_kind"] == env.unwrapped.episode.jam_kind
        assert info["jam_kind"] in ("partial", "full")
        step_info = env.step(env.action_space.sample())[-1]
        assert step_info["jam_kind"] == info["jam_kind"]
    _, vinfo = venv.reset(seed=0)
    kinds = vinfo["jam_kind"]
    assert kinds.dtype == object and kinds.shape == (3,) and vinfo["_jam_kind"].all()
    assert list(kinds) == [e.jam_kind for e in venv.unwrapped._engine.episodes]
    vinfo = venv.step(venv.action_space.sample())[-1]
    assert list(vinfo["jam_kind"]) == list(kinds)
    healthy = gym.make(env_id, duration_s=0.05, faults={"fault_probability": 0.0})
    assert healthy.reset(seed=0)[1]["jam_kind"] == "none"
