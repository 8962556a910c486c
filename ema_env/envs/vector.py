"""Native batched vector environments: all sub-environments advance in one kernel call per step.

They follow Gymnasium's vector API and autoreset modes (``NextStep`` by default, ``SameStep``,
``Disabled``), seed sub-environment i with ``seed + i`` as `gymnasium.vector.SyncVectorEnv` does, and
return the same observations, rewards, flags and infos as a `SyncVectorEnv` of the single environments
with the same seeds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ema_env.faults import FAULT_CLASSES

from .base import N_CLASSES, check_options
from .config import FD, TaskConfig
from .engine import Engine, check_episode_seed, new_episode_seed
from .fault_detection import fault_detection_config
from .fault_tolerant_control import fault_tolerant_control_config
from .layout import CNT

__all__ = ["EMAVectorEnv", "FaultDetectionVectorEnv", "FaultTolerantControlVectorEnv", "RENDERED_ENVS"]

#: A rendering vector env draws its first sub-environments, at most this many.
RENDERED_ENVS = 8


def _masked(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """``info`` restricted to the sub-envs in ``mask``, as `VectorEnv._add_info` builds it: zeros (None for
    objects) elsewhere and ``_key`` masks equal to ``mask``."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        if value.dtype == object:
            arr = np.full(value.shape, None, dtype=object)
        else:
            arr = np.zeros_like(value)
        arr[mask] = value[mask]
        out[key] = arr
        out["_" + key] = mask.copy()
    return out


class EMAVectorEnv(VectorEnv):
    """A batch of one task's environments on one compiled plant (see the module docstring).

    ``num_envs`` sub-environments; ``autoreset_mode`` a `gymnasium.vector.AutoresetMode` or its value;
    every other keyword as for the single environment. ``render()`` returns frames of the first
    `RENDERED_ENVS` sub-environments.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, config: TaskConfig, num_envs: int, autoreset_mode: Any, title: str) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        try:
            mode = autoreset_mode if isinstance(autoreset_mode, AutoresetMode) else AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of {[m.value for m in AutoresetMode]}, got "
                             f"{autoreset_mode!r}") from None
        self._config = config
        self._title = title
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = config.render_mode
        n = self.num_envs
        self._engine = Engine(config, n, history=min(n, RENDERED_ENVS) if config.render_mode else 0)
        dim = config.window_length * len(config.channels)
        self.single_observation_space = spaces.Box(-config.obs_clip, config.obs_clip, (dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        if config.task == FD:
            self.single_action_space = spaces.Discrete(N_CLASSES)
        else:
            self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, n)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = False
        self._renderers: list[Any] = []

    @property
    def config(self) -> TaskConfig:
        return self._config

    @property
    def sub_env_np_random(self) -> tuple[np.random.Generator | None, ...]:
        """The random generators of the sub-environments (what each single env's ``np_random`` would be)."""
        return tuple(self._rngs)

    def decode_observation(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Observations back in SI: channel -> (num_envs, window_length) arrays, oldest sample first."""
        return self._engine.decode(obs)

    # ---- reset ----
    def _episode_seed(self, i: int) -> int:
        rng = self._rngs[i]
        if rng is None:
            rng, _ = seeding.np_random(None)
            self._rngs[i] = rng
        return new_episode_seed(rng)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        opts = dict(check_options(options, vector=True))
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple)) and len(seed) == n:
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be None, an int, or a list of {n} ints or None, got {seed!r}")
        mask = opts.pop("reset_mask", None)
        if mask is not None:
            if not isinstance(mask, np.ndarray) or mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},) with a True, "
                                 f"got {mask!r}")
        else:
            mask = np.ones(n, dtype=bool)
        idx = np.flatnonzero(mask)
        for i in idx.tolist():
            if seeds[i] is not None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        if "episode_seed" in opts:     # as SyncVectorEnv passes the same options to every sub-env
            episode_seeds = [check_episode_seed(opts["episode_seed"])] * idx.size
        else:
            episode_seeds = [self._episode_seed(i) for i in idx.tolist()]
        eng = self._engine
        eng.start(idx, episode_seeds)
        self._autoreset[mask] = False
        self._started = True
        info = eng.info_batch()
        if not mask.all():
            info = _masked(info, mask)
        return eng.obs.copy(), info

    # ---- step ----
    def _set_actions(self, actions: Any) -> None:
        n = self.num_envs
        eng = self._engine
        if self._config.task == FD:
            a = np.asarray(actions)
            if a.shape != (n,) or a.dtype.kind not in "iu" or a.min() < 0 or a.max() >= N_CLASSES:
                raise ValueError(f"actions must be an int array of shape ({n},) with values in [0, {N_CLASSES}) "
                                 f"({', '.join(FAULT_CLASSES)}), got {actions!r}")
            eng.act[:] = a
            eng.last_action[:] = a
        else:
            try:
                a = np.asarray(actions, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"actions must be a float array of shape ({n}, 1) within [-1, 1], got "
                                 f"{actions!r}") from None
            if a.shape != (n, 1) or not np.abs(a).max() <= 1.0:   # NaN fails too
                raise ValueError(f"actions must be a finite float array of shape ({n}, 1) within [-1, 1], got "
                                 f"{actions!r}")
            eng.act[:] = a[:, 0] * self._config.torque_scale_nm
            eng.last_action[:] = a[:, 0]

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        self._set_actions(actions)
        eng = self._engine
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._autoreset.any():
            raise RuntimeError(f"sub-environments {np.flatnonzero(self._autoreset).tolist()} are done and "
                               "autoreset is disabled: reset them with options={'reset_mask': mask}")
        restart = self._autoreset if mode == AutoresetMode.NEXT_STEP else None
        if restart is not None and restart.any():
            eng.skip(restart)
        else:
            restart = None
        eng.step()
        if restart is not None:
            idx = np.flatnonzero(restart)
            eng.start(idx, [self._episode_seed(i) for i in idx.tolist()])
            eng.cnt[:, CNT.skip] = 0
        rewards = eng.rewards.copy()
        terminated = eng.terminated
        truncated = eng.truncated
        done = terminated | truncated
        info = eng.info_batch()
        if mode == AutoresetMode.SAME_STEP and done.any():
            idx = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in idx.tolist():
                final_obs[i] = eng.obs[i].copy()
            final_info = _masked(info, done)
            eng.start(idx, [self._episode_seed(i) for i in idx.tolist()])
            info = eng.info_batch()
            info["final_obs"] = final_obs
            info["_final_obs"] = done.copy()
            info["final_info"] = final_info
            info["_final_info"] = done.copy()
        self._autoreset = done
        return eng.obs.copy(), rewards, terminated, truncated, info

    # ---- rendering ----
    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            from gymnasium import logger
            logger.warn("render() called without a render_mode; create the env with render_mode='rgb_array'")
            return None
        from .rendering import Renderer
        eng = self._engine
        while len(self._renderers) < eng.history:
            self._renderers.append(Renderer(self._title, "diagnosis" if self._config.task == FD else "action",
                                            self._config.task == FD))
        frames = []
        for i in range(eng.history):
            e = eng.episodes[i]
            onset = float("inf") if e is None else e.onset_s
            name = "healthy" if e is None else e.fault_class_name
            frames.append(self._renderers[i].draw(eng.traces[i], self._config.duration_s, onset, name,
                                                  f"sub-env {i}"))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        self._renderers = []

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderers"] = []
        return state


class FaultDetectionVectorEnv(EMAVectorEnv):
    """Native vector version of `FaultDetectionEnv` (``gymnasium.make_vec("ema_env/FaultDetection-v0",
    num_envs)``); keywords as the single environment, plus ``autoreset_mode``."""

    def __init__(self, num_envs: int = 1, *, autoreset_mode: Any = AutoresetMode.NEXT_STEP, **kwargs: Any) -> None:
        super().__init__(fault_detection_config(**kwargs), num_envs, autoreset_mode, "FaultDetection-v0")


class FaultTolerantControlVectorEnv(EMAVectorEnv):
    """Native vector version of `FaultTolerantControlEnv` (``gymnasium.make_vec(
    "ema_env/FaultTolerantControl-v0", num_envs)``); keywords as the single environment, plus
    ``autoreset_mode``."""

    def __init__(self, num_envs: int = 1, *, autoreset_mode: Any = AutoresetMode.NEXT_STEP, **kwargs: Any) -> None:
        super().__init__(fault_tolerant_control_config(**kwargs), num_envs, autoreset_mode, "FaultTolerantControl-v0")
