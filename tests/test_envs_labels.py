"""Labels are true: what ``info`` says about the fault is what the physics does."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import ema_env
from ema_env.faults import FAULT_CLASSES, FaultDistribution

ONE_HOT = {1: (1, 0, 0, 0), 2: (0, 1, 0, 0), 3: (0, 0, 1, 0), 4: (0, 0, 0, 1)}


def _episode(env: gym.Env, seed: int | None = None, options: dict | None = None) -> dict[str, np.ndarray]:
    """Run one episode with the never-alarm diagnosis (FD) or the zero action (FTC); infos as arrays."""
    _, info = env.reset(seed=seed, options=options)
    infos = [info]
    action = 0 if isinstance(env.action_space, gym.spaces.Discrete) else np.zeros(1, np.float32)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        done = terminated or truncated
    tr = {k: np.array([i[k] for i in infos]) for k in infos[0]}
    tr.update({name: tr["true_channels"][:, c] for c, name in enumerate(ema_env.CHANNELS)})
    return tr


def _fault_env(kind: int, duration_s: float = 2.0, **faults) -> gym.Env:
    dist = {"fault_probability": 1.0, "class_weights": ONE_HOT[kind], "step_probability": 1.0, **faults}
    return gym.make("ema_env/FaultDetection-v0", duration_s=duration_s, faults=dist)


def test_healthy_episode_has_nothing_active():
    env = gym.make("ema_env/FaultDetection-v0", duration_s=1.0, faults={"fault_probability": 0.0})
    for seed in range(3):
        tr = _episode(env, seed)
        assert not tr["fault_active"].any() and np.all(tr["target_class_id"] == 0)
        assert np.all(tr["fault_class_name"] == "healthy") and np.all(np.isinf(tr["fault_onset_s"]))
        assert np.all(tr["fault_severity"] == 0.0) and np.all(tr["jam_force_n"] == 0.0)
        assert np.all(tr["backlash_effective_m"] < 1e-5)          # dilation of x0 = 0 only


@pytest.mark.parametrize("kind", [1, 2, 3, 4])
def test_label_switches_at_the_onset_sample(kind):
    env = _fault_env(kind)
    for seed in range(2):
        tr = _episode(env, seed)
        onset = tr["fault_onset_s"][0]
        assert tr["fault_class_name"][0] == FAULT_CLASSES[kind] and 0.2 <= onset <= 1.4
        k = math.ceil(onset / 1e-3 - 1e-9)                       # first sample at or after the onset
        assert np.all(tr["time_s"] == np.arange(tr["time_s"].size) * 1e-3)
        assert not tr["fault_active"][:k].any() and tr["fault_active"][k:].all()
        assert np.all(tr["target_class_id"][k:] == kind) and np.all(tr["target_class_id"][:k] == 0)
        assert np.all(tr["fault_severity"][:k] == 0.0) and np.all(tr["fault_severity"][k:] > 0.0)
        # the kernel agrees on the very same sample
        if kind == 1:
            assert np.all(tr["jam_force_n"][:k] == 0.0) and np.all(tr["jam_force_n"][k:] > 0.0)
            np.testing.assert_allclose(tr["jam_force_n"][k:], tr["fault_severity_si"][k:])
        elif kind == 2:
            x0 = tr["backlash_effective_m"]
            np.testing.assert_allclose(x0[k:] - x0[k - 1], tr["fault_severity_si"][k:], atol=2e-6)
            assert np.all(x0[:k] < 1e-5)
        elif kind == 4:
            assert np.any(tr["force_transmitted_n"][:k] != 0.0) and np.all(tr["force_transmitted_n"][k + 1:] == 0.0)


def test_full_jam_locks_the_surface_after_the_labelled_onset():
    env = gym.make("ema_env/FaultDetection-v0", duration_s=3.0, mission={"kinds": ("sine", "pilot", "chirp")},
                   faults={"fault_probability": 1.0, "class_weights": (1, 0, 0, 0), "step_probability": 1.0,
                           "full_jam_probability": 1.0})
    for seed in range(3):
        tr = _episode(env, seed)
        assert tr["fault_severity"][-1] == 1.0 and tr["fault_severity_si"][-1] > ema_env.EMAParams().max_force_n
        assert np.all(tr["jam_kind"] == "full")
        after = tr["time_s"] >= tr["fault_onset_s"][0] + 0.05
        x, cmd = tr["x_surface_m"], tr["position_command_m"]
        # locked: while the command moves on by millimetres, the rod moves less than the elastic give of
        # the transmission (0.2 mm) and the motor is held
        assert np.ptp(cmd[after]) > 5e-3
        assert np.ptp(x[after]) < 2e-4
        assert np.abs(tr["omega_motor_rad_s"][after]).max() < 5.0


def test_partial_jam_slows_but_does_not_lock():
    env = gym.make("ema_env/FaultDetection-v0", duration_s=3.0, mission={"kinds": ("sine",)},
                   faults={"fault_probability": 1.0, "class_weights": (1, 0, 0, 0), "step_probability": 1.0,
                           "full_jam_probability": 0.0, "partial_jam_force_fraction": (0.5, 0.6)})
    tr = _episode(env, 3)
    after = tr["time_s"] >= tr["fault_onset_s"][0] + 0.05
    episode = env.unwrapped.episode
    assert np.all(tr["jam_kind"] == "partial") and episode.jam_kind == "partial"
    assert 0.5 <= episode.fault.force_n / episode.jam_envelope.partial_max_force_n <= 0.6
    # severity: the jam force over the force that locks the actuator in this episode
    assert tr["fault_severity"][-1] == pytest.approx(episode.fault.force_n / episode.jam_envelope.lock_force_n)
    assert tr["fault_severity"][-1] < 1.0
    assert np.ptp(tr["x_surface_m"][after]) > 1e-3


def test_severity_grows_along_the_ramp():
    env = _fault_env(2, duration_s=2.0, step_probability=0.0, ramp_fraction=(0.2, 0.3))
    tr = _episode(env, 5)
    onset = tr["fault_onset_s"][0]
    ep_ramp = env.unwrapped.episode.ramp_s
    assert 0.4 <= ep_ramp <= 0.6
    s = tr["fault_severity_si"]
    assert np.all(np.diff(s) >= 0.0)
    t = tr["time_s"]
    full = env.unwrapped.episode.severity_si
    np.testing.assert_allclose(s, full * np.clip((t - onset) / ep_ramp, 0.0, 1.0) * (t >= onset), rtol=1e-12,
                               atol=1e-15)


def test_each_fault_class_leaves_a_physical_trace_within_an_episode():
    """The same episode (mission, conditions) with and without its fault: every class changes a measured
    signal by well over its sensor's noise within a default 10 s episode, the cooling loss included
    (thanks to the warm start, see docs/environments.md)."""
    assert gym.make("ema_env/FaultDetection-v0").unwrapped.config.duration_s == 10.0
    healthy = gym.make("ema_env/FaultDetection-v0", faults=FaultDistribution(fault_probability=0.0))
    # class, measured signal, threshold: 10x the noise std (jam, wear, free-run); for the slow cooling loss,
    # the resolution of the housing probe
    for kind, signal, threshold in ((1, "torque_motor_nm", 0.5), (2, "deflection", 5e-5),
                                    (3, "temperature_housing_degc", 0.01), (4, "x_surface_m", 1e-3)):
        faulty = gym.make("ema_env/FaultDetection-v0", faults={"fault_probability": 1.0, "class_weights": ONE_HOT[kind],
                                                               "step_probability": 1.0})
        for seed in range(2):
            a = _episode(faulty, seed)
            b = _episode(healthy, options={"episode_seed": int(a["episode_seed"][0])})
            assert a["ambient_temperature_degc"][0] == b["ambient_temperature_degc"][0]
            if signal == "deflection":
                diff = np.abs((a["x_motor_m"] - a["x_surface_m"]) - (b["x_motor_m"] - b["x_surface_m"]))
            else:
                diff = np.abs(a[signal] - b[signal])
            after = a["fault_active"]
            assert np.all(diff[~after] == 0.0)                     # identical until the onset
            assert diff[after].max() > threshold, (kind, seed, diff[after].max())
