"""Fault detection and isolation on the full EMA model: ``ema_env/FaultDetection-v0``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ema_env.faults import FAULT_CLASSES

from .base import N_CLASSES, EMAEnv, discrete_action_error
from .config import FD, FD_CHANNELS, TaskConfig, build_config

__all__ = ["FaultDetectionEnv", "fault_detection_config"]


def fault_detection_config(*, duration_s: float = 10.0, sample_period_s: float = 1.0e-3,
                           decision_period_s: float | None = None, dt_s: float | None = None, level: str = "full",
                           params: Any = None, mission: Any = None, faults: Any = None, conditions: Any = None,
                           sensors: Any = None, channels: Any = FD_CHANNELS, window_length: int = 32,
                           window_stride: int = 4, obs_clip: float = 10.0, false_alarm_cost: float = 1.0,
                           missed_detection_cost: float = 1.0, wrong_isolation_cost: float = 0.5,
                           render_mode: str | None = None) -> TaskConfig:
    """The validated configuration of `FaultDetectionEnv` (same keywords)."""
    return build_config(FD, duration_s=duration_s, sample_period_s=sample_period_s, step_period_s=decision_period_s,
                        step_name="decision_period_s", sample_name="sample_period_s", dt_s=dt_s, level=level,
                        params=params, mission=mission, faults=faults, conditions=conditions, sensors=sensors,
                        channels=channels, window_length=window_length, window_stride=window_stride,
                        obs_clip=obs_clip, render_mode=render_mode, false_alarm_cost=false_alarm_cost,
                        missed_detection_cost=missed_detection_cost, wrong_isolation_cost=wrong_isolation_cost)


class FaultDetectionEnv(EMAEnv):
    """Detect and isolate a fault of a flight-control electromechanical actuator from its sensors.

    ## Description
    A direct-drive EMA (Fu, Maré & Fu 2016) positions a flight-control surface under an air load; its
    mechanical transmission is simulated at the ``full`` level (friction with stick-slip, backlash and
    compliance, thermal balance, faults) on the compiled kernel. Each episode draws a mission, operating
    conditions and at most one fault (jam, wear/free-play, cooling loss, free-run) with a random onset,
    severity and growth law. The agent watches a window of sensor samples and states, at every decision
    step, its diagnosis. The actuator is driven by its own cascade controller; the agent does not act on it.

    ## Action Space
    ``Discrete(5)``: the diagnosis held until the next decision, 0 ``healthy``, 1 ``jam``, 2 ``wear``,
    3 ``cooling_loss``, 4 ``free_run``.

    ## Observation Space
    ``Box(-obs_clip, obs_clip, (window_length * len(channels),), float32)``: the last ``window_length``
    samples, ``window_stride`` samples apart (oldest first, time-major: the ``len(channels)`` values of
    one sample are contiguous), of the measured channels only (`ema_env.sensors`), each normalised as
    (value − offset)/scale and clipped:

    ========================== ========== ============ ===========================================
    default channel            unit       offset/scale meaning
    ========================== ========== ============ ===========================================
    position_command_m         m          0 / 0.05     position order (0.05 = half-stroke)
    x_surface_m                m          0 / 0.05     rod position (LVDT)
    omega_motor_rad_s          rad/s      0 / 314      motor speed (resolver), over its limit
    torque_motor_nm            N·m        0 / 10       motor torque (phase current), over its limit
    transmission_deflection_m  m          0 / 0.001    motor-side minus rod position
    temperature_housing_degc   °C         50 / 100     housing temperature
    ambient_temperature_degc   °C         15 / 55      static air temperature (air data)
    ========================== ========== ============ ===========================================

    With the defaults (32 samples, 4 ms apart) the window covers 124 ms. Before the first sample of an
    episode the window is filled with that sample. `decode_observation` turns an observation back to SI.

    ## Rewards
    The scoring protocol, per sample: with ``y`` the true class at that sample (0 before the onset or in
    a healthy episode, the fault's class from the onset on) and ``a`` the diagnosis in force,
    ``cost = false_alarm_cost`` if y = 0 and a ≠ 0; ``missed_detection_cost`` if y ≠ 0 and a = 0;
    ``wrong_isolation_cost`` if y ≠ 0, a ≠ 0, a ≠ y; else 0. The step reward is minus the mean cost over
    the samples of the decision period, judged against the labels at the decision time and after (the
    sample the agent just saw and those until its next decision). Bounds: ``−max(costs) <= r <= 0``; the
    episode return lies in ``[−max(costs)·n_steps, 0]``, and 0 means perfect, instant detection and
    isolation. Never alarming scores ``−missed_detection_cost`` per faulty sample; always alarming scores
    ``−false_alarm_cost`` per healthy sample.

    ## Starting State
    The actuator at rest at mid-stroke (x = 0), housing 10-50 K above an ambient of −40…70 °C, parameters
    drawn within tolerances; the fault (if any) has its onset at 10-70 % of the episode.

    ## Episode End
    Truncation after ``duration_s``. Termination only if the simulation blows up numerically (``info
    ["diverged"]``), which the default configuration does not produce.

    ## Arguments
    ``gymnasium.make("ema_env/FaultDetection-v0", **kwargs)`` with keywords:

    * ``duration_s=10.0``: episode length [s], a multiple of the decision period.
    * ``sample_period_s=1e-3``: sensor sampling period [s] (also the controller's frame).
    * ``decision_period_s=None``: diagnosis period [s], a multiple of the sample period (None: equal).
    * ``dt_s=None``: integration step [s] dividing the sample period (None: the largest <= 1e-4 s).
    * ``level="full"``: model level; other levels cannot inject faults (ablations with ``faults=
      {"fault_probability": 0}``).
    * ``params=None``: nominal `ema_env.EMAParams` (default: the paper's).
    * ``mission``, ``faults``, ``conditions``: a `MissionDistribution`, `FaultDistribution`,
      `ConditionsDistribution`, or a dict overriding some of their fields.
    * ``sensors=None``: a `SensorModel` or a dict ``{"noise_std": {...}, "resolution": {...}}``.
    * ``channels``: observed channels, from `ema_env.sensors.OBSERVABLE_CHANNELS`.
    * ``window_length=32``, ``window_stride=4``: the observation window.
    * ``obs_clip=10.0``: bound of the normalised observations.
    * ``false_alarm_cost=1.0``, ``missed_detection_cost=1.0``, ``wrong_isolation_cost=0.5``.
    * ``render_mode=None`` or ``"rgb_array"``.

    ``info`` has the same keys at every step (see ``docs/environments.md``): ``time_s``, ``episode_seed``,
    ``fault_class_id``, ``fault_class_name``, ``fault_active``, ``target_class_id``, ``fault_severity``
    (0-1), ``fault_severity_si`` and ``fault_severity_unit``, ``fault_onset_s`` (inf when healthy),
    ``jam_kind`` (``"partial"``, ``"full"`` or ``"none"``), ``diverged``, ``ambient_temperature_degc``, and
    every true channel of `ema_env.CHANNELS` in SI.

    ## Version History
    * v0: initial version.
    """

    _title = "FaultDetection-v0"
    _action_label = "diagnosis"

    def __init__(self, *, duration_s: float = 10.0, sample_period_s: float = 1.0e-3,
                 decision_period_s: float | None = None, dt_s: float | None = None, level: str = "full",
                 params: Any = None, mission: Any = None, faults: Any = None, conditions: Any = None,
                 sensors: Any = None, channels: Any = FD_CHANNELS, window_length: int = 32, window_stride: int = 4,
                 obs_clip: float = 10.0, false_alarm_cost: float = 1.0, missed_detection_cost: float = 1.0,
                 wrong_isolation_cost: float = 0.5, render_mode: str | None = None) -> None:
        config = fault_detection_config(
            duration_s=duration_s, sample_period_s=sample_period_s, decision_period_s=decision_period_s, dt_s=dt_s,
            level=level, params=params, mission=mission, faults=faults, conditions=conditions, sensors=sensors,
            channels=channels, window_length=window_length, window_stride=window_stride, obs_clip=obs_clip,
            false_alarm_cost=false_alarm_cost, missed_detection_cost=missed_detection_cost,
            wrong_isolation_cost=wrong_isolation_cost, render_mode=render_mode)
        self._setup(config)
        self.action_space = spaces.Discrete(N_CLASSES)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if type(action) is int or isinstance(action, np.integer):
            a = int(action)
        else:
            a = _discrete_from_array(action)
        if not 0 <= a < N_CLASSES:
            raise discrete_action_error(action)
        if self._done:
            self._not_running()
        self._engine.act[0] = a
        if self.render_mode is not None:
            self._engine.last_action[0] = a
        return self._finish_step()

    def _status_text(self) -> str:
        return f"diagnosis: {FAULT_CLASSES[int(self._engine.act[0])]}"


def _discrete_from_array(action: Any) -> int:
    if isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer):
        return int(action)
    raise discrete_action_error(action)
