"""Episode sampling shared by every environment: one seed, one episode, independent streams per component.

An episode is a seeded draw of a mission (`ema_env.missions.MissionDistribution`), at most one fault
(`ema_env.faults.FaultDistribution`) and operating conditions (`ConditionsDistribution`: ambient and
initial housing temperature, parameter tolerances, sensor noise and resolution tolerances).

Seeding: an episode is identified by one integer, its ``episode_seed``. ``SeedSequence(episode_seed)``
spawns four child streams, one per component (mission, fault, conditions, sensor noise), so changing
one distribution never changes the draws of another, and any episode can be regenerated alone with
`EpisodeDistribution.sample`.

Jams: a jam's force is drawn as a fraction of one of the two ranges of its episode (`ema_env.faults.JamEnvelope`),
computed from the episode's drawn parameters, the largest air load of its mission (`largest_air_load_n`)
and the coldest its housing can be (the lower of the ambient and initial temperatures: the losses only
heat it and the cooling never takes it below ambient). The draws stay the same; the force they give
follows the drawn mission and conditions.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ema_env.faults import (
    FAULT_CLASSES,
    SEVERITY_UNITS,
    Fault,
    FaultDistribution,
    Jam,
    JamEnvelope,
    fault_class_id,
    fault_severity,
    jam_envelope,
)
from ema_env.missions import Mission, MissionDistribution
from ema_env.params import EMAParams

__all__ = ["ConditionsDistribution", "EpisodeDistribution", "Episode", "resolve_distribution", "largest_air_load_n",
           "LOAD_GRID_S", "POSITION_MARGIN_M"]

#: Spacing of the time grid on which `largest_air_load_n` evaluates a mission [s]: the environments' default
#: sample period, at which their plant's air load is updated.
LOAD_GRID_S = 1.0e-3
#: Allowance on the largest |command| for the surface position in the air load's spring term [m]: the
#: surface may overshoot the command a little (tested on the jam episodes in ``tests/test_jam_kinds.py``).
POSITION_MARGIN_M = 2.0e-3


def largest_air_load_n(mission: Mission, duration_s: float) -> float:
    """Bound of the air load's magnitude over an episode of ``duration_s`` [s] of ``mission`` [N]:
    k_aero·(max|command| + `POSITION_MARGIN_M`) + max|profile(t)|, the maxima taken on the grid of
    `LOAD_GRID_S` over [0, duration_s], the surface being taken within the command range (true under the
    nominal controller; a fault-tolerant controller that drives the surface outside it can exceed the bound).
    """
    if not isinstance(mission, Mission):
        raise ValueError(f"mission must be a Mission, got {mission!r}")
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s must be a finite time > 0 s, got {duration_s!r}")
    t = np.arange(int(math.floor(duration_s / LOAD_GRID_S + 1e-9)) + 1) * LOAD_GRID_S
    load = mission.air_load
    position = float(np.abs(mission.command_m(t)).max()) + POSITION_MARGIN_M
    return abs(load.stiffness_n_per_m) * position + float(np.abs(load.profile(t)).max())


def _pair(name: str, value: object, low: float = -math.inf, high: float = math.inf) -> tuple[float, float]:
    if not isinstance(value, (tuple, list)) or len(value) != 2 or any(
            isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v)
            for v in value) or value[0] > value[1] or value[0] < low or value[1] > high:
        raise ValueError(f"ConditionsDistribution.{name} must be a (low, high) pair of finite numbers with "
                         f"{low} <= low <= high <= {high}, got {value!r}")
    return float(value[0]), float(value[1])


def _fraction(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not 0.0 <= float(value) < 1.0:
        raise ValueError(f"ConditionsDistribution.{name} must be a relative tolerance in [0, 1), got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ConditionsDistribution:
    """Operating conditions of an episode. Tolerances are relative half-widths of a uniform draw around
    the nominal value; ranges are (low, high) pairs drawn uniformly."""

    ambient_temperature_degc: tuple[float, float] = (-40.0, 70.0)
    """Ambient (static air) temperature [°C]: the flight envelope of a civil transport."""
    initial_excess_temperature_k: tuple[float, float] = (10.0, 50.0)
    """Housing temperature above ambient at the start [K]: the actuator has been working before the
    episode. With the ~2000 s thermal time constant a cold start would make a cooling loss invisible
    within an episode; a warm housing sheds G·ΔT = 20-100 W, which a cooling loss suppresses."""
    friction_tolerance: float = 0.2
    """Coulomb and Stribeck friction, scaled together (so that friction at rest stays >= 0)."""
    stiffness_tolerance: float = 0.15
    """Nut-screw stiffness k_e."""
    inertia_tolerance: float = 0.05
    """Rotor inertia J."""
    surface_mass_tolerance: float = 0.1
    """Equivalent surface mass M_s."""
    sensor_noise_scale: tuple[float, float] = (0.5, 1.5)
    """Factor on every sensor's noise standard deviation."""
    sensor_resolution_scale: tuple[float, float] = (1.0, 2.0)
    """Factor on every sensor's quantisation step."""

    def __post_init__(self) -> None:
        _pair("ambient_temperature_degc", self.ambient_temperature_degc, -100.0, 150.0)
        _pair("initial_excess_temperature_k", self.initial_excess_temperature_k, -50.0, 100.0)
        for name in ("friction_tolerance", "stiffness_tolerance", "inertia_tolerance", "surface_mass_tolerance"):
            _fraction(name, getattr(self, name))
        _pair("sensor_noise_scale", self.sensor_noise_scale, 0.0)
        _pair("sensor_resolution_scale", self.sensor_resolution_scale, 0.0)

    def sample(self, rng: np.random.Generator, params: EMAParams) -> dict[str, Any]:
        """Draw conditions around the nominal ``params``: a dict with ``params``, ``ambient_temperature_degc``,
        ``initial_temperature_degc``, ``noise_scale`` and ``resolution_scale``. Always 8 draws."""
        u = rng.random(8)
        lerp = lambda r, x: float(r[0] + (r[1] - r[0]) * x)
        tol = lambda t, x: float(1.0 + t * (2.0 * x - 1.0))
        ambient = lerp(self.ambient_temperature_degc, u[0])
        initial = min(ambient + lerp(self.initial_excess_temperature_k, u[1]), 190.0)
        m = params.mpt
        friction = tol(self.friction_tolerance, u[2])
        drawn = params.replace(**{
            "mpt.coulomb_friction_n": m.coulomb_friction_n * friction,
            "mpt.stribeck_friction_n": m.stribeck_friction_n * friction,
            "mpt.stiffness_n_per_m": m.stiffness_n_per_m * tol(self.stiffness_tolerance, u[3]),
            "mpt.rotor_inertia_kg_m2": m.rotor_inertia_kg_m2 * tol(self.inertia_tolerance, u[4]),
            "load.surface_mass_kg": params.load.surface_mass_kg * tol(self.surface_mass_tolerance, u[5]),
        })
        return {"params": drawn, "ambient_temperature_degc": ambient, "initial_temperature_degc": initial,
                "noise_scale": lerp(self.sensor_noise_scale, u[6]),
                "resolution_scale": lerp(self.sensor_resolution_scale, u[7])}


@dataclass(frozen=True)
class Episode:
    """Everything drawn for one episode."""

    episode_seed: int
    mission: Mission
    fault: Fault | None
    params: EMAParams
    ambient_temperature_degc: float
    initial_temperature_degc: float
    noise_scale: float
    resolution_scale: float
    noise_seed: np.random.SeedSequence = field(repr=False)
    fault_class_id: int = 0
    severity: float = 0.0
    """Severity of the fully developed fault on the 0-1 scale of `ema_env.faults.fault_severity` [-]."""
    severity_si: float = 0.0
    """Severity of the fully developed fault in its unit (`severity_unit`): F_jam [N] for a jam."""
    jam_kind: str = "none"
    """``"partial"`` or ``"full"`` for a jam (`ema_env.faults.JAM_KINDS`), ``"none"`` otherwise."""
    jam_envelope: JamEnvelope | None = None
    """The episode's partial and full jam ranges, for a jam (``None`` otherwise)."""

    @property
    def fault_class_name(self) -> str:
        return FAULT_CLASSES[self.fault_class_id]

    @property
    def severity_unit(self) -> str:
        return SEVERITY_UNITS[self.fault_class_id]

    @property
    def onset_s(self) -> float:
        """Onset of the fault [s]; +inf for a healthy episode."""
        return math.inf if self.fault is None else float(self.fault.onset_s)

    @property
    def ramp_s(self) -> float:
        return 0.0 if self.fault is None else float(getattr(self.fault, "ramp_s", 0.0))


@dataclass(frozen=True)
class EpisodeDistribution:
    """The joint distribution of an episode: mission, fault and operating conditions."""

    mission: MissionDistribution = field(default_factory=MissionDistribution)
    faults: FaultDistribution = field(default_factory=FaultDistribution)
    conditions: ConditionsDistribution = field(default_factory=ConditionsDistribution)

    def sample(self, episode_seed: int, duration_s: float, params: EMAParams) -> Episode:
        """The episode identified by ``episode_seed`` (an int >= 0) for nominal ``params``."""
        if isinstance(episode_seed, bool) or not isinstance(episode_seed, (int, np.integer)) or episode_seed < 0:
            raise ValueError(f"episode_seed must be an int >= 0, got {episode_seed!r}")
        mission_ss, fault_ss, cond_ss, noise_ss = np.random.SeedSequence(int(episode_seed)).spawn(4)
        mission = self.mission.sample(np.random.default_rng(mission_ss), duration_s, params.max_speed_m_s,
                                      params.stops.half_stroke_m)
        cond = self.conditions.sample(np.random.default_rng(cond_ss), params)
        envelopes: list[JamEnvelope] = []

        def envelope() -> JamEnvelope:                  # only computed for a jam
            if not envelopes:
                lowest = min(cond["ambient_temperature_degc"], cond["initial_temperature_degc"])
                envelopes.append(jam_envelope(cond["params"], largest_air_load_n(mission, duration_s), lowest))
            return envelopes[0]

        fault = self.faults.sample(np.random.default_rng(fault_ss), duration_s, envelope)
        jam = envelope() if isinstance(fault, Jam) else None
        sev, sev_si = fault_severity(fault, None if jam is None else jam.lock_force_n)
        return Episode(int(episode_seed), mission, fault, cond["params"], cond["ambient_temperature_degc"],
                       cond["initial_temperature_degc"], cond["noise_scale"], cond["resolution_scale"], noise_ss,
                       fault_class_id(fault), sev, sev_si, "none" if jam is None else jam.kind(fault.force_n), jam)


def resolve_distribution(name: str, value: object, cls: type) -> Any:
    """A distribution from a constructor argument: ``None`` (defaults), an instance of ``cls``, or a dict
    of field overrides applied to the defaults. ValueError naming the argument otherwise."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        known = {f.name for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ValueError(f"{name}: unknown field(s) {unknown} of {cls.__name__}; fields: {sorted(known)}")
        try:
            return cls(**value)
        except ValueError as e:
            raise ValueError(f"{name}: {e}") from None
    raise ValueError(f"{name} must be a {cls.__name__}, a dict of its fields, or None, got {value!r}")
