"""Any detector as a policy of ``ema_env/FaultDetection-v0``: the environment's observations decoded back to
SI and fed, sample by sample, to the detector's streaming ``update``; the action is the class the detector
reports at the newest sample (0 when its alarm is off).

The environment must show every new sample to the policy: ``window_stride=1`` and a ``window_length`` of
at least one decision period's samples. Observations are float32 and clipped at ``obs_clip``, so the
detector sees the samples to float32 precision. At one decision per sample, the environment judges the
diagnosis made after sample k against the label of sample k, which is how the scorer's sample cost
(`ema_env.scoring.metrics`, ``mean_sample_cost``) is defined: the detector's mean reward is minus it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ema_env.envs.config import FD

__all__ = ["DetectorPolicy", "run_episode"]


class DetectorPolicy:
    """``detector`` (fitted) acting in the fault-detection environment ``env`` (its ``config`` gives the
    channels, sample period and window); ``reset(obs)`` at every new episode, then ``act(obs)`` per step."""

    def __init__(self, detector: Any, env: gym.Env) -> None:
        config = getattr(env.unwrapped, "config", None)
        if getattr(config, "task", None) != FD:
            raise ValueError(f"env must be an ema_env/FaultDetection-v0 environment, got {env!r}")
        if config.window_stride != 1 or config.window_length < config.step_samples:
            raise ValueError(f"DetectorPolicy needs every sample in the observation: window_stride=1 and "
                             f"window_length >= {config.step_samples} (samples per decision), got window_stride="
                             f"{config.window_stride}, window_length={config.window_length}")
        self.detector = detector
        self.env = env
        self.channels = tuple(config.channels)
        self.sample_period_s = float(config.sample_period_s)
        self.step_samples = int(config.step_samples)
        self.classes: list[int] = []
        """Class reported at every sample fed so far (0: alarm off)."""

    def _samples(self, obs: np.ndarray, count: int) -> np.ndarray:
        decoded = self.env.unwrapped.decode_observation(obs)
        return np.stack([decoded[c][-count:] for c in self.channels], axis=1)

    def _feed(self, samples: np.ndarray) -> int:
        cls = 0
        for sample in samples:
            _, alarm, proba = self.detector.update(sample)
            cls = 1 + int(np.argmax(np.asarray(proba)[1:])) if alarm else 0
            self.classes.append(cls)
        return cls

    def reset(self, obs: np.ndarray) -> int:
        """Start an episode from its first observation (whose newest sample is the episode's first); the
        action for the first step."""
        self.detector.reset(self.channels, self.sample_period_s)
        self.classes = []
        return self._feed(self._samples(obs, 1))

    def act(self, obs: np.ndarray) -> int:
        """The action after a step's observation: the class reported at its newest sample."""
        return self._feed(self._samples(obs, self.step_samples))


def run_episode(detector: Any, env: gym.Env, seed: int | None = None,
                options: dict | None = None) -> dict[str, Any]:
    """One episode of ``env`` with ``detector`` as its policy: ``rewards`` (steps,), ``actions`` (steps,),
    ``classes`` (the class reported at every sample), ``info`` (the last step's) and ``reset_info``."""
    policy = DetectorPolicy(detector, env)
    obs, reset_info = env.reset(seed=seed, options=options)
    action = policy.reset(obs)
    rewards, actions, info = [], [], reset_info
    done = False
    while not done:
        actions.append(action)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        done = terminated or truncated
        if not done:
            action = policy.act(obs)
    return {"rewards": np.array(rewards), "actions": np.array(actions), "classes": np.array(policy.classes),
            "info": info, "reset_info": reset_info}
