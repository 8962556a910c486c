"""Rewards: the fault-detection scoring protocol and the fault-tolerant-control reward, with their bounds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ema_env
from ema_env.envs import true_channel
from ema_env.faults import FAULT_CLASSES

PARAMS = ema_env.EMAParams.paper()


class ResidualThresholdPolicy:
    """A simple model-residual detector on the observation window, latched once it fires.

    * free-run: the motor side runs away from the rod, |x_motor − x_surface| > 2 mm;
    * wear: the transmission deflection exceeds what the motor torque explains elastically,
      median(|x_motor − x_surface| − |C_m|/(r·k_e)) > 60 µm (healthy: < 40 µm even with cold, stiff grease);
    * jam: the torque sits at its limit (> 9 N·m) over the whole window while the motor barely turns;
    * cooling loss: not attempted (it needs a thermal model).
    """

    def __init__(self, decode, n_envs: int) -> None:
        self.decode = decode
        self.latched = np.zeros(n_envs, dtype=np.int64)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        s = self.decode(obs)
        deflection, torque, speed = s["transmission_deflection_m"], s["torque_motor_nm"], s["omega_motor_rad_s"]
        elastic = np.abs(torque) / PARAMS.mpt.screw_ratio_m_per_rad / PARAMS.mpt.stiffness_n_per_m
        excess = np.median(np.abs(deflection) - elastic, axis=1)
        diagnosis = np.zeros(obs.shape[0], dtype=np.int64)
        diagnosis[(np.abs(torque) > 9.0).all(axis=1) & (np.abs(speed).mean(axis=1) < 60.0)] = 1
        diagnosis[excess > 60e-6] = 2
        diagnosis[np.abs(deflection[:, -1]) > 2e-3] = 4
        self.latched = np.where(self.latched > 0, self.latched, diagnosis)
        return self.latched.copy()


def _score(make_policy, n_envs: int = 40, seed: int = 0) -> tuple[float, np.ndarray, np.ndarray]:
    """Mean reward per step over one episode of each of ``n_envs`` sub-envs (the same episodes for every
    policy: the diagnosis does not act on the plant)."""
    venv = gym.make_vec("ema_env/FaultDetection-v0", num_envs=n_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode="Disabled", duration_s=4.0, decision_period_s=0.01)
    obs, info = venv.reset(seed=seed)
    policy = make_policy(venv)
    total = np.zeros(n_envs)
    rewards = []
    done = np.zeros(n_envs, dtype=bool)
    while not done.all():
        obs, r, terminated, truncated, info = venv.step(policy(obs))
        rewards.append(r)
        total += r
        done |= terminated | truncated
    return total.mean() / len(rewards), np.array(rewards), info["fault_class_id"]


def test_residual_policy_beats_never_and_always_alarm():
    never, r_never, classes = _score(lambda v: (lambda obs: np.zeros(v.num_envs, dtype=np.int64)))
    always, r_always, _ = _score(lambda v: (lambda obs: np.ones(v.num_envs, dtype=np.int64)))
    residual, r_res, _ = _score(lambda v: ResidualThresholdPolicy(v.decode_observation, v.num_envs))
    for r in (r_never, r_always, r_res):
        assert np.all(r <= 0.0) and np.all(r >= -1.0)           # −max(costs) <= r <= 0
    assert set(classes) == set(range(len(FAULT_CLASSES)))
    assert residual > never + 0.1 and residual > always + 0.1, (residual, never, always)
    # never alarming is perfect on healthy episodes, always alarming loses there everything
    healthy = classes == 0
    assert np.all(r_never[:, healthy] == 0.0) and np.all(r_always[:, healthy] == -1.0)
    assert np.all(r_res[:, healthy] == 0.0)                      # no false alarm on these healthy episodes


def test_fd_reward_is_the_scoring_protocol():
    costs = {"false_alarm_cost": 0.7, "missed_detection_cost": 1.3, "wrong_isolation_cost": 0.4}
    env = gym.make("ema_env/FaultDetection-v0", duration_s=1.0, faults={"fault_probability": 1.0,
                                                                         "onset_fraction": (0.2, 0.5)}, **costs)
    rng = np.random.default_rng(1)
    for seed in range(4):
        _, info = env.reset(seed=seed)
        done = False
        while not done:
            a = int(rng.integers(0, 5))
            y = info["target_class_id"]                 # truth at the sample the decision is based on
            expected = 0.0 if a == y else (costs["false_alarm_cost"] if y == 0 else
                                           costs["missed_detection_cost"] if a == 0 else costs["wrong_isolation_cost"])
            _, r, terminated, truncated, info = env.step(a)
            assert r == -expected
            done = terminated or truncated


def test_fd_reward_with_a_decision_period_averages_its_samples():
    env = gym.make("ema_env/FaultDetection-v0", duration_s=1.0, decision_period_s=0.1,
                   faults={"fault_probability": 1.0, "class_weights": (0, 0, 0, 1), "onset_fraction": (0.25, 0.25)})
    _, info = env.reset(seed=0)
    rewards = [env.step(0)[1] for _ in range(10)]
    # onset 0.25 s: samples 250-299 of the third decision (200-299) are missed, and all later ones
    np.testing.assert_allclose(rewards, [0, 0, -0.5, -1, -1, -1, -1, -1, -1, -1])


def test_ftc_reward_bounds_and_formula():
    w = {"tracking_weight": 2.0, "energy_weight": 0.5, "saturation_weight": 0.25}
    env = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.5, **w)
    env.reset(seed=3)
    env.action_space.seed(0)
    lim = PARAMS.controller.torque_limit_nm
    for _ in range(500):
        _, r, terminated, truncated, info = env.step(env.action_space.sample())
        assert 0.0 <= r <= 1.0
        track = min(abs(true_channel(info, "position_command_m") - true_channel(info, "x_surface_m")) / 0.01, 1.0)
        energy = min((true_channel(info, "torque_motor_nm") / lim) ** 2, 1.0)
        sat = min(max((abs(true_channel(info, "torque_ref_nm")) / lim - 0.9) / 0.1, 0.0), 1.0)
        costs = (info["cost_tracking"], info["cost_energy"], info["cost_saturation"])
        assert costs == pytest.approx((track, energy, sat))
        expected = 1.0 - (2.0 * track + 0.5 * energy + 0.25 * sat) / 2.75
        assert r == pytest.approx(expected, abs=1e-12)
        if terminated or truncated:
            break
    assert truncated and not terminated


def test_ftc_overtemperature_terminates_with_zero_reward():
    env = gym.make("ema_env/FaultTolerantControl-v0", overtemperature_degc=-45.0)
    _, info = env.reset(seed=0)
    assert true_channel(info, "temperature_housing_degc") > -45.0
    _, r, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
    assert terminated and not truncated and r == 0.0


def test_ftc_zero_correction_is_the_nominal_controller():
    """With the zero action the FTC plant is the FD plant of the same episode, sample for sample."""
    ftc = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.5)
    fd = gym.make("ema_env/FaultDetection-v0", duration_s=0.5)
    a, b = ftc.reset(seed=12)[1], fd.reset(seed=12)[1]
    for _ in range(500):
        assert np.array_equal(a["true_channels"], b["true_channels"])
        a, b = ftc.step(np.zeros(1, np.float32))[-1], fd.step(0)[-1]


def test_ftc_action_modes_act_on_the_torque_reference():
    corr = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.1, max_torque_correction_nm=2.0)
    full = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.1, action_mode="full")
    base = gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.1)
    for env in (corr, full, base):
        env.reset(seed=5)
    for _ in range(20):
        i_base = base.step(np.zeros(1, np.float32))[-1]
        i_corr = corr.step(np.array([0.5], np.float32))[-1]
        i_full = full.step(np.array([0.3], np.float32))[-1]
    assert true_channel(i_full, "torque_ref_nm") == pytest.approx(3.0)            # the action is the whole reference
    assert true_channel(i_corr, "torque_ref_nm") != pytest.approx(true_channel(i_base, "torque_ref_nm"))
