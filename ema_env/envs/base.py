"""What the two single environments share: the engine of one sub-environment, seeding, reset, rendering."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ema_env.faults import FAULT_CLASSES

from .config import FD, TaskConfig
from .engine import Engine, check_episode_seed, new_episode_seed
from .layout import RES

__all__ = ["EMAEnv", "check_options", "discrete_action_error", "box_action_error"]

N_CLASSES = len(FAULT_CLASSES)


def check_options(options: Any, vector: bool = False) -> dict[str, Any]:
    """The reset options as a dict; ValueError on anything unknown."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict or None, got {options!r}")
    allowed = {"episode_seed", "reset_mask"} if vector else {"episode_seed"}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"options: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return options


def discrete_action_error(action: Any) -> ValueError:
    return ValueError(f"action must be an int in [0, {N_CLASSES}) (a diagnosis: "
                      f"{', '.join(f'{k} {c}' for k, c in enumerate(FAULT_CLASSES))}), got {action!r}")


def box_action_error(action: Any, shape: tuple[int, ...]) -> ValueError:
    return ValueError(f"action must be a finite float array of shape {shape} within [-1, 1], got {action!r}")


class EMAEnv(gym.Env):
    """Base of the single environments (an `Engine` of one sub-environment)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}
    _title = "EMA"
    _action_label = "action"

    def _setup(self, config: TaskConfig) -> None:
        self._config = config
        self.render_mode = config.render_mode
        self._engine = Engine(config, 1, history=1 if config.render_mode else 0)
        dim = config.window_length * len(config.channels)
        self.observation_space = spaces.Box(-config.obs_clip, config.obs_clip, (dim,), dtype=np.float32)
        self._done = True
        self._started = False
        self._renderer = None

    @property
    def config(self) -> TaskConfig:
        """The validated configuration (periods, distributions, channels, reward weights)."""
        return self._config

    @property
    def episode(self):
        """Everything drawn for the current episode (`ema_env.envs.scenario.Episode`)."""
        return self._engine.episodes[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        opts = check_options(options)
        episode_seed = check_episode_seed(opts["episode_seed"]) if "episode_seed" in opts else \
            new_episode_seed(self.np_random)
        self._engine.start([0], [episode_seed])
        self._done = False
        self._started = True
        return self._engine.obs0.copy(), self._engine.info(0)

    def _finish_step(self) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        eng = self._engine
        eng.step()
        v = eng.res_head0.tolist()
        terminated = v[RES.terminated] > 0.5
        truncated = v[RES.truncated] > 0.5
        self._done = terminated or truncated
        return eng.obs0.copy(), v[RES.reward], terminated, truncated, eng.info(0, v)

    def _not_running(self) -> None:
        raise RuntimeError("the episode is over: call reset() before step()" if self._started else
                           "call reset() before step()")

    def decode_observation(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """An observation back in SI units: channel name -> (window_length,) array, oldest sample first."""
        return self._engine.decode(obs)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; create the env with render_mode='rgb_array'")
            return None
        if self._renderer is None:
            from .rendering import Renderer
            self._renderer = Renderer(self._title, self._action_label, self._config.task == FD)
        eng = self._engine
        e = eng.episodes[0]
        onset = float("inf") if e is None else e.onset_s
        name = "healthy" if e is None else e.fault_class_name
        return self._renderer.draw(eng.traces[0], self._config.duration_s, onset, name, self._status_text())

    def _status_text(self) -> str:
        return ""

    def close(self) -> None:
        self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
