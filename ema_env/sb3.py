"""Stable-Baselines3 ``VecEnv`` over the native batch (SB3 does not take Gymnasium vector envs).

    >>> from stable_baselines3 import PPO                                     # doctest: +SKIP
    >>> import ema_env.sb3
    >>> venv = ema_env.sb3.make_vec_env("ema_env/FaultDetection-v0", n_envs=64, seed=0)  # doctest: +SKIP
    >>> PPO("MlpPolicy", venv).learn(10_000)                                   # doctest: +SKIP

This module imports stable_baselines3; nothing else in ``ema_env`` imports this module, so the core does
not depend on SB3. The adapter behaves as SB3's ``DummyVecEnv`` over the single environments with the
same seeds: a finished sub-environment is reset at once, its last observation is in
``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]`` tells truncation from
termination, the info of the step that ended an episode is kept in ``infos[i]`` and the new episode's
first info goes to ``reset_infos[i]``.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn
except ImportError as e:  # pragma: no cover - exercised only without the rl extra
    raise ImportError('ema_env.sb3 needs stable-baselines3: pip install "ema-env[rl]"') from e

from gymnasium.vector import AutoresetMode

import ema_env.envs  # noqa: F401  (registers the ids)
from ema_env.envs.vector import EMAVectorEnv

__all__ = ["EMAVecEnv", "make_vec_env"]


def _rows(info: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Per-sub-env dicts (Python scalars, or a row array for an array per sub-env such as
    ``true_channels``) from a vector info dict, without its masks."""
    keys = [k for k in info if not k.startswith("_") and k not in ("final_obs", "final_info")]
    columns = [list(info[k]) if info[k].ndim > 1 else info[k].tolist() for k in keys]
    return [dict(zip(keys, values, strict=True)) for values in zip(*columns, strict=True)] if keys \
        else [{} for _ in range(n)]


class EMAVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over an `EMAVectorEnv` running in ``SameStep`` autoreset mode."""

    def __init__(self, venv: EMAVectorEnv) -> None:
        if not isinstance(venv, EMAVectorEnv):
            raise ValueError(f"venv must be an EMAVectorEnv (from gymnasium.make_vec(..., vectorization_mode="
                             f"'vector_entry_point')), got {venv!r}")
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"venv must use autoreset_mode=AutoresetMode.SAME_STEP, got {venv.autoreset_mode}")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    # ---- VecEnv API ----
    def reset(self) -> np.ndarray:
        seeds = list(self._seeds) if any(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = _rows(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        actions = self._actions
        if isinstance(self.action_space, gym.spaces.Discrete):
            actions = np.asarray(actions).reshape(self.num_envs)
        self._actions = None
        obs, rewards, terminated, truncated, info = self.venv.step(actions)
        dones = terminated | truncated
        if "final_info" in info:
            done_idx = np.flatnonzero(dones).tolist()
            final_rows = _rows(info["final_info"], self.num_envs)
            reset_rows = _rows(info, self.num_envs)
            infos = reset_rows
            for i in done_idx:
                self.reset_infos[i] = reset_rows[i]
                infos[i] = final_rows[i]
                infos[i]["terminal_observation"] = info["final_obs"][i]
        else:
            infos = _rows(info, self.num_envs)
        trunc_only = (truncated & ~terminated).tolist()
        for i, row in enumerate(infos):
            row["TimeLimit.truncated"] = trunc_only[i]
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the vector env (shared by all sub-envs), once per index."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector env (shared by all sub-envs)."""
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call a method of the vector env once; its result is repeated for each index."""
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_vec_env(env_id: str, n_envs: int = 1, seed: int | None = None, **kwargs: Any) -> EMAVecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` sub-environments of a registered ema_env id, stepped in one kernel
    call per step. ``seed`` seeds sub-env i with ``seed + i`` at the first reset (SB3's convention);
    ``kwargs`` are the environment's keywords."""
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be an int >= 1, got {n_envs!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
        raise ValueError(f"seed must be an int or None, got {seed!r}")
    if "autoreset_mode" in kwargs:
        raise ValueError("autoreset_mode cannot be chosen: an SB3 VecEnv resets a finished sub-environment in the "
                         "same step (AutoresetMode.SAME_STEP)")
    venv = gym.make_vec(env_id, num_envs=int(n_envs), vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
    unwrapped = venv.unwrapped if hasattr(venv, "unwrapped") else venv
    vec = EMAVecEnv(unwrapped)
    if seed is not None:
        vec.seed(int(seed))
    return vec
