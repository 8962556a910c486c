"""Sensor model of the actuator: what a real EMA can measure, with noise, quantisation and normalisation.

Only these signals leave the plant towards a detector or a controller (`MEASURED_CHANNELS`):

========================== ======================================================= ========== ============
channel                    sensor                                                  noise std  resolution
========================== ======================================================= ========== ============
position_command_m         position order from the flight-control computer (data)  0          0
x_surface_m                rod LVDT                                                5 µm       1 µm
x_motor_m                  motor resolver × screw ratio (nut-side position)        0.2 µm     0.04 µm
omega_motor_rad_s          resolver speed                                          0.2 rad/s  0.01 rad/s
torque_ref_nm              torque reference of the control electronics (data)      0          0
torque_motor_nm            phase current × torque constant                         0.05 N·m   0.005 N·m
temperature_housing_degc   housing temperature probe                               0.02 K     0.01 K
ambient_temperature_degc   static air temperature from the air-data computer       0.25 K     0.1 K
========================== ======================================================= ========== ============

A sample is ``measured = q·rint((true + σ·n) / q)`` with ``n`` standard normal (white, one draw per
sample and channel), ``σ`` the noise standard deviation and ``q`` the resolution (no rounding when
``q = 0``), both scaled per episode by the operating-condition tolerances. Two derived channels are
computed from measured ones: ``tracking_error_m = position_command_m − x_surface_m`` and
``transmission_deflection_m = x_motor_m − x_surface_m``. Nothing else (forces, friction, jam force,
backlash, rotor stuck flag) is observable.

Observations are normalised channel by channel, ``(value − offset) / scale`` (`normalisation`), so
that the actuator's normal operating range maps to about ±1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ema_env.jit import compiled
from ema_env.params import EMAParams

__all__ = ["measured_sample", "MEASURED_CHANNELS", "DERIVED_CHANNELS", "OBSERVABLE_CHANNELS", "DEFAULT_NOISE_STD",
           "DEFAULT_RESOLUTION", "SensorModel", "normalisation"]

#: Channels a real actuator measures, in the order of the sensor arrays.
MEASURED_CHANNELS = ("position_command_m", "x_surface_m", "x_motor_m", "omega_motor_rad_s", "torque_ref_nm",
                     "torque_motor_nm", "temperature_housing_degc", "ambient_temperature_degc")

#: Channels computed from measured ones: name -> (minuend, subtrahend).
DERIVED_CHANNELS = {
    "tracking_error_m": ("position_command_m", "x_surface_m"),
    "transmission_deflection_m": ("x_motor_m", "x_surface_m"),
}

#: Every channel an observation may contain.
OBSERVABLE_CHANNELS = MEASURED_CHANNELS + tuple(DERIVED_CHANNELS)

#: Noise standard deviation of each measured channel, in its SI unit.
DEFAULT_NOISE_STD: Mapping[str, float] = {
    "position_command_m": 0.0,
    "x_surface_m": 5.0e-6,
    "x_motor_m": 2.0e-7,
    "omega_motor_rad_s": 0.2,
    "torque_ref_nm": 0.0,
    "torque_motor_nm": 0.05,
    "temperature_housing_degc": 0.02,
    "ambient_temperature_degc": 0.25,
}

#: Quantisation step of each measured channel, in its SI unit (0: not quantised).
DEFAULT_RESOLUTION: Mapping[str, float] = {
    "position_command_m": 0.0,
    "x_surface_m": 1.0e-6,
    "x_motor_m": 4.0e-8,
    "omega_motor_rad_s": 0.01,
    "torque_ref_nm": 0.0,
    "torque_motor_nm": 0.005,
    "temperature_housing_degc": 0.01,
    "ambient_temperature_degc": 0.1,
}


@compiled
def measured_sample(true_value: float, noise_std: float, resolution: float, standard_normal: float) -> float:
    """One measured sample, ``q·rint((true + σ·n) / q)`` (no rounding when ``q = 0``), in the channel's unit.
    The one formula of the sensor model: `SensorModel.measure` and the environments' compiled step call it."""
    value = true_value + noise_std * standard_normal
    if resolution > 0.0:
        value = np.rint(value / resolution) * resolution
    return value


@compiled
def _measure_samples(true_values, standard_normal, noise_std, resolution, out):
    for k in range(true_values.shape[0]):
        for c in range(true_values.shape[1]):
            out[k, c] = measured_sample(true_values[k, c], noise_std[c], resolution[c], standard_normal[k, c])


def _resolved(name: str, given: Mapping[str, float] | None, default: Mapping[str, float]) -> dict[str, float]:
    if given is None:
        return dict(default)
    if not isinstance(given, Mapping):
        raise ValueError(f"SensorModel.{name} must be a mapping channel -> value, got {given!r}")
    out = dict(default)
    for key, value in given.items():
        if key not in MEASURED_CHANNELS:
            raise ValueError(f"SensorModel.{name}: unknown channel {key!r}; measured channels: "
                             f"{', '.join(MEASURED_CHANNELS)}")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(value) or value < 0.0:
            raise ValueError(f"SensorModel.{name}[{key!r}] must be a finite number >= 0, got {value!r}")
        out[key] = float(value)
    return out


@dataclass(frozen=True)
class SensorModel:
    """Noise and quantisation of the measured channels (SI units; see the module docstring).

    Give only the channels to change, e.g. ``SensorModel(noise_std={"x_surface_m": 1e-5})``; the
    others keep their defaults. ``SensorModel.ideal()`` measures the true values exactly.
    """

    noise_std: Mapping[str, float] | None = None
    resolution: Mapping[str, float] | None = None
    _std: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _res: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        std = _resolved("noise_std", self.noise_std, DEFAULT_NOISE_STD)
        res = _resolved("resolution", self.resolution, DEFAULT_RESOLUTION)
        object.__setattr__(self, "noise_std", std)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "_std", tuple(std[c] for c in MEASURED_CHANNELS))
        object.__setattr__(self, "_res", tuple(res[c] for c in MEASURED_CHANNELS))

    @classmethod
    def ideal(cls) -> SensorModel:
        """No noise, no quantisation."""
        zero = {c: 0.0 for c in MEASURED_CHANNELS}
        return cls(noise_std=zero, resolution=dict(zero))

    def std_array(self, scale: float = 1.0) -> np.ndarray:
        """Noise standard deviations in `MEASURED_CHANNELS` order, times ``scale``."""
        return np.asarray(self._std) * scale

    def resolution_array(self, scale: float = 1.0) -> np.ndarray:
        """Resolutions in `MEASURED_CHANNELS` order, times ``scale``."""
        return np.asarray(self._res) * scale

    def measure(self, true_values: np.ndarray, standard_normal: np.ndarray, noise_scale: float = 1.0,
                resolution_scale: float = 1.0) -> np.ndarray:
        """Measured samples from true ones (last axis: `MEASURED_CHANNELS`) and standard-normal draws of
        the same shape, through `measured_sample`, the formula the environments' compiled step applies."""
        true_values = np.asarray(true_values, dtype=float)
        z = np.broadcast_to(np.asarray(standard_normal, dtype=float), true_values.shape)
        if true_values.shape[-1:] != (len(MEASURED_CHANNELS),):
            raise ValueError(f"true_values must have {len(MEASURED_CHANNELS)} channels on its last axis "
                             f"(MEASURED_CHANNELS), got shape {true_values.shape}")
        flat_true = np.ascontiguousarray(true_values.reshape(-1, len(MEASURED_CHANNELS)))
        out = np.empty_like(flat_true)
        _measure_samples(flat_true, np.ascontiguousarray(z.reshape(flat_true.shape)),
                         self.std_array(noise_scale), self.resolution_array(resolution_scale), out)
        return out.reshape(true_values.shape)


def normalisation(channel: str, params: EMAParams, stroke_m: float) -> tuple[float, float]:
    """Offset and scale of an observable channel: observation = (value − offset) / scale.

    Positions over the half-stroke ``stroke_m`` (the end-stops at ±1), motor speed over its limit, torques
    over the torque limit, temperatures over the aircraft envelope (housing −50…150 °C and ambient −40…70 °C
    to ±1), tracking error over 10 mm (about the lag of the position loop at full speed) and transmission
    deflection over 1 mm (the largest free-play of the default wear distribution).
    """
    if channel in ("position_command_m", "x_surface_m", "x_motor_m"):
        return 0.0, stroke_m
    if channel == "omega_motor_rad_s":
        return 0.0, params.controller.speed_limit_rad_s
    if channel in ("torque_ref_nm", "torque_motor_nm"):
        return 0.0, params.controller.torque_limit_nm
    if channel == "temperature_housing_degc":
        return 50.0, 100.0
    if channel == "ambient_temperature_degc":
        return 15.0, 55.0
    if channel == "tracking_error_m":
        return 0.0, 0.01
    if channel == "transmission_deflection_m":
        return 0.0, 1.0e-3
    raise ValueError(f"unknown observable channel {channel!r}; choose from {', '.join(OBSERVABLE_CHANNELS)}")
