"""Fault-tolerant position control of the full EMA model: ``ema_env/FaultTolerantControl-v0``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from .base import EMAEnv, box_action_error
from .config import FTC, FTC_CHANNELS, TaskConfig, build_config

__all__ = ["FaultTolerantControlEnv", "fault_tolerant_control_config"]


def fault_tolerant_control_config(*, duration_s: float = 10.0, control_period_s: float = 1.0e-3,
                                  dt_s: float | None = None, level: str = "full", params: Any = None,
                                  mission: Any = None, faults: Any = None, conditions: Any = None,
                                  sensors: Any = None, channels: Any = FTC_CHANNELS, window_length: int = 4,
                                  window_stride: int = 1, obs_clip: float = 10.0, action_mode: str = "correction",
                                  max_torque_correction_nm: float = 5.0, tracking_error_scale_m: float = 0.01,
                                  tracking_weight: float = 1.0, energy_weight: float = 0.1,
                                  saturation_weight: float = 0.1, overtemperature_degc: float = 150.0,
                                  render_mode: str | None = None) -> TaskConfig:
    """The validated configuration of `FaultTolerantControlEnv` (same keywords)."""
    return build_config(FTC, duration_s=duration_s, sample_period_s=control_period_s, step_period_s=None,
                        step_name="control_period_s", sample_name="control_period_s", dt_s=dt_s, level=level,
                        params=params, mission=mission, faults=faults, conditions=conditions, sensors=sensors,
                        channels=channels, window_length=window_length, window_stride=window_stride,
                        obs_clip=obs_clip, render_mode=render_mode, action_mode=action_mode,
                        max_torque_correction_nm=max_torque_correction_nm,
                        tracking_error_scale_m=tracking_error_scale_m, tracking_weight=tracking_weight,
                        energy_weight=energy_weight, saturation_weight=saturation_weight,
                        overtemperature_degc=overtemperature_degc)


class FaultTolerantControlEnv(EMAEnv):
    """Keep a faulty flight-control electromechanical actuator tracking its position command.

    ## Description
    The EMA of `FaultDetectionEnv` (same model, missions, faults and conditions), but the agent acts on
    it: every control period it sets a torque added to the nominal cascade controller's torque reference
    (``action_mode="correction"``, the default) or the whole torque reference (``action_mode="full"``, the
    cascade bypassed). Either way the drive clips the reference at its limit C_lim = 10 N·m. The zero
    action reproduces the nominal controller (correction mode), the baseline to beat.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: ``a·max_torque_correction_nm`` [N·m] added to the cascade output
    (correction) or ``a·C_lim`` [N·m] as the torque reference (full).

    ## Observation Space
    ``Box(-obs_clip, obs_clip, (window_length * len(channels),), float32)``, the last ``window_length``
    measured samples (oldest first, time-major), normalised as (value − offset)/scale:

    ========================= ======= ============ ==========================================
    default channel           unit    offset/scale meaning
    ========================= ======= ============ ==========================================
    tracking_error_m          m       0 / 0.01     command − measured rod position
    position_command_m        m       0 / 0.05     position order
    x_surface_m               m       0 / 0.05     rod position (LVDT)
    omega_motor_rad_s         rad/s   0 / 314      motor speed
    torque_motor_nm           N·m     0 / 10       motor torque (phase current)
    temperature_housing_degc  °C      50 / 100     housing temperature
    ========================= ======= ============ ==========================================

    ## Rewards
    With the true tracking error e = x_command − x_surface, the motor torque C_m, the torque reference
    C_ref and C_lim at the end of the control period:
    ``cost_tracking = min(|e| / tracking_error_scale_m, 1)``, ``cost_energy = min((C_m/C_lim)², 1)`` (the
    copper losses scale with the current squared), ``cost_saturation = clip((|C_ref|/C_lim − 0.9)/0.1,
    0, 1)``, and ``r = 1 − (w_t·cost_tracking + w_e·cost_energy + w_s·cost_saturation)/(w_t + w_e + w_s)``.
    Bounds: ``0 <= r <= 1``; the episode return is at most ``n_steps``. A terminating step rewards 0, so
    ending an episode early never pays.

    ## Starting State
    As `FaultDetectionEnv`: at rest at x = 0, a warm housing, parameters within tolerances, at most one
    fault with onset at 10-70 % of the episode.

    ## Episode End
    Termination when the true housing temperature reaches ``overtemperature_degc`` or the simulation blows
    up numerically (``info["diverged"]``); truncation after ``duration_s``.

    ## Arguments
    ``gymnasium.make("ema_env/FaultTolerantControl-v0", **kwargs)`` with keywords:

    * ``duration_s=10.0``: episode length [s], a multiple of the control period.
    * ``control_period_s=1e-3``: control and sensor sampling period [s].
    * ``dt_s=None``: integration step [s] dividing the control period (None: the largest <= 1e-4 s).
    * ``level="full"``, ``params``, ``mission``, ``faults``, ``conditions``, ``sensors``, ``channels``,
      ``window_length=4``, ``window_stride=1``, ``obs_clip=10.0``: as `FaultDetectionEnv`.
    * ``action_mode="correction"`` or ``"full"``; ``max_torque_correction_nm=5.0`` (correction mode).
    * ``tracking_error_scale_m=0.01``, ``tracking_weight=1.0``, ``energy_weight=0.1``,
      ``saturation_weight=0.1``: the reward.
    * ``overtemperature_degc=150.0``: housing temperature that ends the episode.
    * ``render_mode=None`` or ``"rgb_array"``.

    ``info`` has the keys of `FaultDetectionEnv` plus ``cost_tracking``, ``cost_energy`` and
    ``cost_saturation``.

    ## Version History
    * v0: initial version.
    """

    _title = "FaultTolerantControl-v0"
    _action_label = "action"

    def __init__(self, *, duration_s: float = 10.0, control_period_s: float = 1.0e-3, dt_s: float | None = None,
                 level: str = "full", params: Any = None, mission: Any = None, faults: Any = None,
                 conditions: Any = None, sensors: Any = None, channels: Any = FTC_CHANNELS, window_length: int = 4,
                 window_stride: int = 1, obs_clip: float = 10.0, action_mode: str = "correction",
                 max_torque_correction_nm: float = 5.0, tracking_error_scale_m: float = 0.01,
                 tracking_weight: float = 1.0, energy_weight: float = 0.1, saturation_weight: float = 0.1,
                 overtemperature_degc: float = 150.0, render_mode: str | None = None) -> None:
        config = fault_tolerant_control_config(
            duration_s=duration_s, control_period_s=control_period_s, dt_s=dt_s, level=level, params=params,
            mission=mission, faults=faults, conditions=conditions, sensors=sensors, channels=channels,
            window_length=window_length, window_stride=window_stride, obs_clip=obs_clip, action_mode=action_mode,
            max_torque_correction_nm=max_torque_correction_nm, tracking_error_scale_m=tracking_error_scale_m,
            tracking_weight=tracking_weight, energy_weight=energy_weight, saturation_weight=saturation_weight,
            overtemperature_degc=overtemperature_degc, render_mode=render_mode)
        self._setup(config)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._scale = config.torque_scale_nm

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        values = action.tolist() if type(action) is np.ndarray else None
        if type(values) is list and len(values) == 1 and type(values[0]) is float:   # a float array of shape (1,)
            a = values[0]
        else:
            a = _box_from_any(action)
        if not -1.0 <= a <= 1.0:          # also rejects NaN
            raise box_action_error(action, (1,))
        if self._done:
            self._not_running()
        eng = self._engine
        eng.act[0] = a * self._scale
        if self.render_mode is not None:
            eng.last_action[0] = a
        return self._finish_step()

    def _status_text(self) -> str:
        return f"action: {self._engine.last_action[0]:+.2f}"


def _box_from_any(action: Any) -> float:
    if isinstance(action, (list, tuple, np.ndarray)):
        try:
            arr = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise box_action_error(action, (1,)) from None
        if arr.shape == (1,) and np.issubdtype(np.asarray(action).dtype, np.number) \
                and not np.issubdtype(np.asarray(action).dtype, np.bool_):
            value = float(arr[0])
            if math.isfinite(value):
                return value
    raise box_action_error(action, (1,))
