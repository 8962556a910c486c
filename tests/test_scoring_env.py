"""The fault-detection environment's reward and the scorer share one cost: a detector run as the env's
policy earns minus the scorer's mean sample cost of the same diagnoses, on the same episodes."""

import math

import gymnasium as gym
import numpy as np
import pytest

import ema_env  # noqa: F401  (registers the environments)
from detectors.base import N_CLASSES, Detector
from ema_env.envs.task_fd import DIAGNOSIS_COSTS, diagnosis_costs
from ema_env.scoring import DetectorPolicy, Protocol, evaluate_episode, run_episode
from ema_env.sensors import MEASURED_CHANNELS


class _TorqueThreshold(Detector):
    """Alarms when |motor torque| exceeds a level, reporting jam above a second one and wear below it."""

    name = "torque-threshold"

    def reset(self, channels, sample_period_s):
        self._column = list(channels).index("torque_motor_nm")

    def update(self, sample):
        torque = abs(float(sample[self._column]))
        proba = np.zeros(N_CLASSES)
        proba[1 if torque > 1.0 else 2] = 1.0
        return torque, torque > 0.3, proba


def _env(**costs):
    return gym.make("ema_env/FaultDetection-v0", duration_s=0.5, decision_period_s=1.0e-3, window_length=1,
                    window_stride=1, channels=MEASURED_CHANNELS, **costs)


@pytest.mark.parametrize("costs", [{}, {"false_alarm_cost": 0.7, "missed_detection_cost": 1.3,
                                        "wrong_isolation_cost": 0.4}])
def test_mean_env_reward_equals_minus_the_scorers_sample_cost(costs):
    env = _env(**costs)
    protocol = Protocol(**costs)
    mixed = 0
    for seed in range(6):
        out = run_episode(_TorqueThreshold(), env, seed=seed)
        info = out["info"]
        classes = out["classes"]
        assert classes.size == out["rewards"].size                       # one diagnosis per judged sample
        n = classes.size + 1
        time_s = np.arange(n) * 1.0e-3
        cls = np.append(classes, 0)                                      # the last sample is never judged
        true_class = int(info["fault_class_id"])
        onset = float(info["fault_onset_s"]) if true_class else math.inf
        result = evaluate_episode(time_s, cls > 0, cls, true_class, onset, protocol)
        assert result.cost_samples == out["rewards"].size
        assert -out["rewards"].mean() == pytest.approx(result.cost_sum / result.cost_samples, rel=1e-12, abs=1e-15)
        mixed += len(set(np.round(out["rewards"], 9))) > 1
    assert mixed >= 2                                                    # not all-zero or all-constant rewards
    env.close()


def test_one_cost_definition_with_the_same_defaults():
    import inspect

    from ema_env.envs.fault_detection import FaultDetectionEnv
    signature = inspect.signature(FaultDetectionEnv.__init__).parameters
    assert {k: signature[k].default for k in DIAGNOSIS_COSTS} == DIAGNOSIS_COSTS
    assert {k: getattr(Protocol(), k) for k in DIAGNOSIS_COSTS} == DIAGNOSIS_COSTS
    got = diagnosis_costs(np.array([0, 1, 0, 2, 1, 3]), np.array([0, 0, 1, 1, 1, 2]), 1.0, 2.0, 0.5)
    assert got.tolist() == [0.0, 1.0, 2.0, 0.5, 0.0, 0.5]


def test_the_policy_needs_every_sample_in_the_observation():
    env = gym.make("ema_env/FaultDetection-v0", duration_s=0.1, window_length=8, window_stride=4)
    with pytest.raises(ValueError, match="window_stride=1"):
        DetectorPolicy(_TorqueThreshold(), env)
    with pytest.raises(ValueError, match="FaultDetection-v0"):
        DetectorPolicy(_TorqueThreshold(), gym.make("ema_env/FaultTolerantControl-v0", duration_s=0.1))
