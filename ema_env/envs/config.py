"""Validated configuration of an environment, shared by the single and the vector environments.

Every constructor keyword is checked here, and a bad value raises ValueError naming the keyword.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ema_env.faults import FaultDistribution
from ema_env.levels import LEVELS
from ema_env.missions import MissionDistribution
from ema_env.params import EMAParams
from ema_env.sensors import DERIVED_CHANNELS, MEASURED_CHANNELS, OBSERVABLE_CHANNELS, SensorModel, normalisation
from ema_env.simulator import DEFAULT_DT_S

from .scenario import ConditionsDistribution, EpisodeDistribution, resolve_distribution

__all__ = ["TaskConfig", "build_config", "FD", "FTC", "FD_CHANNELS", "FTC_CHANNELS", "CODE_TRACKING",
           "CODE_DEFLECTION"]

FD, FTC = 0, 1

#: Default observation channels of fault detection: command, rod position, motor speed, motor torque
#: (current), transmission deflection (resolver vs rod LVDT), housing and ambient temperature.
FD_CHANNELS = ("position_command_m", "x_surface_m", "omega_motor_rad_s", "torque_motor_nm",
               "transmission_deflection_m", "temperature_housing_degc", "ambient_temperature_degc")

#: Default observation channels of fault-tolerant control.
FTC_CHANNELS = ("tracking_error_m", "position_command_m", "x_surface_m", "omega_motor_rad_s", "torque_motor_nm",
                "temperature_housing_degc")

#: Observation channel codes beyond the measured ones (which use their index in MEASURED_CHANNELS).
CODE_TRACKING = len(MEASURED_CHANNELS)
CODE_DEFLECTION = len(MEASURED_CHANNELS) + 1


def _real(name: str, value: Any, low: float | None = None, high: float | None = None,
          strict_low: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(value)):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    value = float(value)
    if low is not None and (value <= low if strict_low else value < low):
        raise ValueError(f"{name} must be {'>' if strict_low else '>='} {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value!r}")
    return value


def _int(name: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low \
            or (high is not None and value > high):
        raise ValueError(f"{name} must be an int in [{low}, {high if high is not None else 'inf'}], got {value!r}")
    return int(value)


def _ratio(name: str, big: float, small: float, small_name: str) -> int:
    k = round(big / small)
    if k < 1 or abs(k * small - big) > 1e-9 * big:
        raise ValueError(f"{name} must be a whole multiple (>= 1) of {small_name} = {small} s, got {big} s")
    return int(k)


@dataclass(frozen=True)
class TaskConfig:
    """Everything an environment needs, validated (internal; built by `build_config`)."""

    task: int
    duration_s: float
    sample_period_s: float
    step_samples: int            # samples per env step (decision or control period / sample period)
    n_steps: int                 # env steps per episode
    substeps: int                # integration steps per sample
    dt_s: float
    level: str
    params: EMAParams
    distribution: EpisodeDistribution
    sensors: SensorModel
    channels: tuple[str, ...]
    channel_codes: np.ndarray
    channel_offsets: np.ndarray
    channel_scales: np.ndarray
    window_length: int
    window_stride: int
    obs_clip: float
    false_alarm_cost: float = 1.0
    missed_detection_cost: float = 1.0
    wrong_isolation_cost: float = 0.5
    action_mode: str = "correction"
    torque_scale_nm: float = 0.0
    tracking_error_scale_m: float = 0.01
    tracking_weight: float = 1.0
    energy_weight: float = 0.1
    saturation_weight: float = 0.1
    overtemperature_degc: float = 150.0
    render_mode: str | None = None

    @property
    def n_samples(self) -> int:
        return self.n_steps * self.step_samples

    @property
    def step_period_s(self) -> float:
        return self.step_samples * self.sample_period_s

    @property
    def replace_cascade(self) -> bool:
        return self.task == FTC and self.action_mode == "full"

    @property
    def stroke_m(self) -> float:
        """Half-stroke of the actuator between its end-stops [m] (`ema_env.params.EndStopParams`)."""
        return self.params.stops.half_stroke_m


def build_config(task: int, *, duration_s: Any, sample_period_s: Any, step_period_s: Any, step_name: str,
                 sample_name: str, dt_s: Any, level: Any, params: Any, mission: Any, faults: Any,
                 conditions: Any, sensors: Any, channels: Any, window_length: Any, window_stride: Any,
                 obs_clip: Any, render_mode: Any, **task_kwargs: Any) -> TaskConfig:
    """Validate the constructor keywords of an environment (names as the user gave them)."""
    duration_s = _real("duration_s", duration_s, 0.0, strict_low=True)
    sample_period_s = _real(sample_name, sample_period_s, 0.0, 1.0, strict_low=True)
    step_period_s = sample_period_s if step_period_s is None else _real(step_name, step_period_s, 0.0,
                                                                       strict_low=True)
    step_samples = _ratio(step_name, step_period_s, sample_period_s, sample_name)
    n_steps = _ratio("duration_s", duration_s, step_samples * sample_period_s, step_name)
    if dt_s is None:
        substeps = max(1, math.ceil(sample_period_s / DEFAULT_DT_S - 1e-9))
    else:
        dt_s = _real("dt_s", dt_s, 0.0, strict_low=True)
        substeps = _ratio(sample_name, sample_period_s, dt_s, "dt_s")
    dt = sample_period_s / substeps
    if not isinstance(level, str) or level not in LEVELS:
        raise ValueError(f"level must be one of {sorted(LEVELS)}, got {level!r}")
    if params is None:
        params = EMAParams.paper()
    elif not isinstance(params, EMAParams):
        raise ValueError(f"params must be an EMAParams or None, got {params!r}")
    distribution = EpisodeDistribution(
        resolve_distribution("mission", mission, MissionDistribution),
        resolve_distribution("faults", faults, FaultDistribution),
        resolve_distribution("conditions", conditions, ConditionsDistribution))
    if level != "full" and distribution.faults.fault_probability > 0.0:
        raise ValueError(f"level {level!r} cannot inject faults (only 'full' can); use level='full' or "
                         "faults={'fault_probability': 0.0}")
    if sensors is None:
        sensors = SensorModel()
    elif isinstance(sensors, dict):
        unknown = sorted(set(sensors) - {"noise_std", "resolution"})
        if unknown:
            raise ValueError(f"sensors: unknown field(s) {unknown}; fields: ['noise_std', 'resolution']")
        try:
            sensors = SensorModel(**sensors)
        except ValueError as e:
            raise ValueError(f"sensors: {e}") from None
    elif not isinstance(sensors, SensorModel):
        raise ValueError(f"sensors must be a SensorModel, a dict of its fields, or None, got {sensors!r}")
    if isinstance(channels, str) or not isinstance(channels, (tuple, list)) or not channels:
        raise ValueError(f"channels must be a non-empty sequence of channel names, got {channels!r}")
    for c in channels:
        if c not in OBSERVABLE_CHANNELS:
            raise ValueError(f"channels: {c!r} is not observable; choose from {', '.join(OBSERVABLE_CHANNELS)}")
    if len(set(channels)) != len(channels):
        raise ValueError(f"channels must not repeat a channel, got {channels!r}")
    channels = tuple(channels)
    codes = np.array([MEASURED_CHANNELS.index(c) if c in MEASURED_CHANNELS else
                      (CODE_TRACKING if c == "tracking_error_m" else CODE_DEFLECTION) for c in channels],
                     dtype=np.int64)
    assert set(DERIVED_CHANNELS) == {"tracking_error_m", "transmission_deflection_m"}
    try:
        distribution.mission.command_limit_m(params.stops.half_stroke_m)     # the missions fit in the stroke
    except ValueError as e:
        raise ValueError(f"mission: {e}") from None
    norms = [normalisation(c, params, params.stops.half_stroke_m) for c in channels]
    window_length = _int("window_length", window_length, 1, 100_000)
    window_stride = _int("window_stride", window_stride, 1, 100_000)
    obs_clip = _real("obs_clip", obs_clip, 0.0, strict_low=True)
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    extra: dict[str, Any] = {}
    if task == FD:
        for name in ("false_alarm_cost", "missed_detection_cost", "wrong_isolation_cost"):
            extra[name] = _real(name, task_kwargs.pop(name), 0.0)
        if max(extra.values()) <= 0.0:
            raise ValueError("false_alarm_cost, missed_detection_cost and wrong_isolation_cost must not all be 0")
    else:
        mode = task_kwargs.pop("action_mode")
        if mode not in ("correction", "full"):
            raise ValueError(f"action_mode must be 'correction' or 'full', got {mode!r}")
        extra["action_mode"] = mode
        correction = _real("max_torque_correction_nm", task_kwargs.pop("max_torque_correction_nm"), 0.0,
                           strict_low=True)
        extra["torque_scale_nm"] = params.controller.torque_limit_nm if mode == "full" else correction
        extra["tracking_error_scale_m"] = _real("tracking_error_scale_m", task_kwargs.pop("tracking_error_scale_m"),
                                                0.0, strict_low=True)
        for name in ("tracking_weight", "energy_weight", "saturation_weight"):
            extra[name] = _real(name, task_kwargs.pop(name), 0.0)
        if extra["tracking_weight"] + extra["energy_weight"] + extra["saturation_weight"] <= 0.0:
            raise ValueError("tracking_weight, energy_weight and saturation_weight must not all be 0")
        extra["overtemperature_degc"] = _real("overtemperature_degc", task_kwargs.pop("overtemperature_degc"),
                                              -100.0, 1000.0)
    assert not task_kwargs, task_kwargs
    return TaskConfig(task, duration_s, sample_period_s, step_samples, n_steps, substeps, dt, level, params,
                      distribution, sensors, channels, codes, np.array([o for o, _ in norms]),
                      np.array([s for _, s in norms]), window_length, window_stride, obs_clip,
                      render_mode=render_mode, **extra)
