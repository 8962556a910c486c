"""Physical parameters of the EMA, in SI, as frozen and validated dataclasses.

`EMAParams.paper()` gives the values of Tables 2-3 of Fu, Maré & Fu (2016), converted to SI, plus the
values the paper does not give (viscous friction of the basic level, thermal model, temperature
sensitivities, stick band), each chosen and justified in its field's docstring and in ``docs/model.md``.

This module is also the single place that packs parameters into the compiled kernel's float array
(`pack_params`); the kernel reads them through the ``P_*`` index constants defined here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "ControllerParams",
    "DriveParams",
    "MPTParams",
    "ThermalParams",
    "LoadParams",
    "EndStopParams",
    "EMAParams",
    "pack_params",
    "N_PARAMS",
    "N_TEMPERATURE_POINTS",
]

#: Number of break-points of the friction-versus-temperature table (eq. 15).
N_TEMPERATURE_POINTS = 9


def _check_finite(owner: str, name: str, value: float) -> None:
    if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(value, bool):
        raise ValueError(f"{owner}.{name} must be a real number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"{owner}.{name} must be finite, got {value!r}")


def _check_positive(owner: str, name: str, value: float) -> None:
    _check_finite(owner, name, value)
    if value <= 0.0:
        raise ValueError(f"{owner}.{name} must be > 0, got {value!r}")


def _check_non_negative(owner: str, name: str, value: float) -> None:
    _check_finite(owner, name, value)
    if value < 0.0:
        raise ValueError(f"{owner}.{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class ControllerParams:
    """Cascade position/speed controller of the actuator control electronics (paper Fig. 11, Table 2)."""

    position_gain_rad_s_per_m: float = 45.0e3
    """P gain of the position loop: speed reference per position error [(rad/s)/m] (Table 2: 45 (rad/s)/mm)."""
    speed_gain_nm_s_per_rad: float = 0.47
    """P gain of the speed loop: torque reference per motor speed error [N·m·s/rad] (Table 2)."""
    speed_limit_rad_s: float = 314.0
    """Saturation of the motor speed reference [rad/s] (Table 2, ω_lim)."""
    torque_limit_nm: float = 10.0
    """Saturation of the motor torque reference [N·m] (Table 2, C_lim)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_positive("ControllerParams", f.name, getattr(self, f.name))


@dataclass(frozen=True)
class DriveParams:
    """Power drive electronics + motor as a 2nd-order torque loop feeding a torque source (Table 2)."""

    current_loop_damping: float = 0.7
    """Damping factor ξ_i of the current/torque loop [-]."""
    current_loop_frequency_hz: float = 600.0
    """Natural frequency f_i of the current/torque loop [Hz]."""

    def __post_init__(self) -> None:
        _check_positive("DriveParams", "current_loop_damping", self.current_loop_damping)
        _check_positive("DriveParams", "current_loop_frequency_hz", self.current_loop_frequency_hz)

    @property
    def current_loop_omega_rad_s(self) -> float:
        """Natural angular frequency ω_i = 2π f_i of the current loop [rad/s]."""
        return 2.0 * math.pi * self.current_loop_frequency_hz


@dataclass(frozen=True)
class MPTParams:
    """Mechanical power transmission: inertia, nut-screw, friction, compliance (Table 3, eqs. 1-18)."""

    rotor_inertia_kg_m2: float = 0.0017
    """Rotor + nut inertia J_n [kg·m²] (Table 3)."""
    rod_mass_kg: float = 1.0
    """Rod (screw) mass M_t [kg] (Table 3)."""
    lead_m: float = 2.54e-3
    """Screw lead p [m] (Table 3: 2.54 mm)."""
    viscous_friction_n_s_per_m: float = 58.85e3
    """Viscous coefficient f_v of the basic level, eq. 4 [N·s/m]. The paper gives none. Chosen so that the
    basic level dissipates at the speed limit (ω_lim·p/2π = 0.127 m/s) the same no-load friction power as
    the advanced level: f_v = (F_cl + F_st·exp(-v_max/v_st))/v_max = 7465 N / 0.1269 m/s."""
    coulomb_friction_n: float = 7590.0
    """Coulomb friction F_cl of eq. 7 [N] (Table 3)."""
    stribeck_friction_n: float = -4702.0
    """Stribeck friction F_st of eq. 7 [N] (Table 3; negative: friction rises with speed)."""
    stribeck_velocity_m_s: float = 0.035
    """Reference speed v_st of the Stribeck term [m/s] (Table 3)."""
    load_friction_mean: float = 0.218
    """Mean coefficient a of the load-dependent friction [-] (Table 3)."""
    load_friction_quadrant: float = -0.13
    """Quadrant coefficient b [-] (Table 3): a+b when the motor drives, a-b when the load back-drives."""
    stick_velocity_m_s: float = 1.0e-5
    """Karnopp band: a sliding nut-screw whose speed falls below this [m/s] (or changes sign) sticks if the
    static friction can hold the net force. 10 µm/s of screw speed is 0.025 rad/s of motor speed; the
    kinetic energy removed on sticking is < 1 µJ and is booked as friction loss."""
    stiffness_n_per_m: float = 3.0e8
    """Elastic stiffness k_e of the nut-screw [N/m] (Table 3)."""
    damping_n_s_per_m: float = 1.0e4
    """Structural damping d_e of the nut-screw [N·s/m] (Table 3)."""
    backlash_m: float = 0.0
    """Single compliance parameter x0 of eqs. 9-12 [m]: 0 pure spring, > 0 backlash (dead zone 2·x0),
    < 0 preload (stiffness 2·k_e inside |x_r| <= |x0|, preload force k_e·|x0|)."""
    friction_temperature_degc: tuple[float, ...] = (-40.0, -20.0, 0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0)
    """Break-points of the friction factor table μ_f(Θ) of eq. 15 [°C], strictly increasing."""
    friction_temperature_factor: tuple[float, ...] = (1.50, 1.25, 1.08, 1.00, 1.03, 1.07, 1.12, 1.18, 1.25)
    """Friction factor μ_f at those temperatures [-], 1 at 20 °C, held constant outside the table. The paper
    gives none: it states that friction rises when heat thins the grease; grease stiffening makes friction
    rise in the cold as well, which dominates at the −40 °C end of an aircraft envelope."""
    backlash_temperature_coefficient_per_k: float = 1.5e-3
    """Coefficient α of the dilation law μ_x = α·(Θ − reference) in eq. 16, x̃0 = (1 − μ_x)·x0 [1/K]. The
    paper gives none: 1.5e-3/K shrinks a backlash (or a preload) by 7.5 % at 70 °C, the order of the
    differential expansion between a steel screw and nut in an aluminium housing over such a span."""
    reference_temperature_degc: float = 20.0
    """Temperature at which x0, the friction values and the table's unit factor are given [°C]."""

    def __post_init__(self) -> None:
        owner = "MPTParams"
        for name in ("rotor_inertia_kg_m2", "rod_mass_kg", "lead_m", "stribeck_velocity_m_s",
                     "stick_velocity_m_s", "stiffness_n_per_m"):
            _check_positive(owner, name, getattr(self, name))
        for name in ("viscous_friction_n_s_per_m", "coulomb_friction_n", "damping_n_s_per_m",
                     "backlash_temperature_coefficient_per_k"):
            _check_non_negative(owner, name, getattr(self, name))
        for name in ("stribeck_friction_n", "load_friction_mean", "load_friction_quadrant", "backlash_m",
                     "reference_temperature_degc"):
            _check_finite(owner, name, getattr(self, name))
        if self.coulomb_friction_n + self.stribeck_friction_n < 0.0:
            raise ValueError(
                f"{owner}: coulomb_friction_n + stribeck_friction_n must be >= 0 (friction at rest), got "
                f"{self.coulomb_friction_n} + {self.stribeck_friction_n}")
        if self.load_friction_mean - abs(self.load_friction_quadrant) < 0.0:
            raise ValueError(
                f"{owner}: load_friction_mean - |load_friction_quadrant| must be >= 0 so that load-dependent "
                f"friction never aids motion, got a={self.load_friction_mean}, b={self.load_friction_quadrant}")
        temps, factors = self.friction_temperature_degc, self.friction_temperature_factor
        if len(temps) != N_TEMPERATURE_POINTS or len(factors) != N_TEMPERATURE_POINTS:
            raise ValueError(
                f"{owner}.friction_temperature_degc and friction_temperature_factor must each have "
                f"{N_TEMPERATURE_POINTS} points, got {len(temps)} and {len(factors)}")
        for k, (t, f) in enumerate(zip(temps, factors, strict=True)):
            _check_finite(owner, f"friction_temperature_degc[{k}]", t)
            _check_positive(owner, f"friction_temperature_factor[{k}]", f)
        if any(b <= a for a, b in zip(temps[:-1], temps[1:], strict=True)):
            raise ValueError(f"{owner}.friction_temperature_degc must be strictly increasing, got {temps}")

    @property
    def screw_ratio_m_per_rad(self) -> float:
        """Transformer ratio r = p/2π of the perfect nut-screw, eqs. 1-2 [m/rad]."""
        return self.lead_m / (2.0 * math.pi)

    @property
    def preload_force_n(self) -> float:
        """Preload force |F0| = k_e·|x0| of eq. 11 [N]; 0 unless x0 < 0."""
        return self.stiffness_n_per_m * -self.backlash_m if self.backlash_m < 0.0 else 0.0

    @property
    def reflected_rotor_mass_kg(self) -> float:
        """Rotor inertia reflected to the screw, J/r² [kg]."""
        return self.rotor_inertia_kg_m2 / self.screw_ratio_m_per_rad**2

    def friction_factor(self, temperature_degc: float) -> float:
        """Friction factor μ_f(Θ) of eq. 15 at a temperature [°C], from the table."""
        return float(np.interp(temperature_degc, self.friction_temperature_degc,
                               self.friction_temperature_factor))


@dataclass(frozen=True)
class ThermalParams:
    """Lumped thermal model of the housing, the single thermal body that takes the MPT losses (Fig. 3).

    The paper gives no values. A direct-drive EMA of this size (Exlar GSX-class, ≈ 10 N·m) has a housing of
    a few kilograms of aluminium and steel: C ≈ 4.5 kg × 900 J/(kg·K) ≈ 4 kJ/K. Natural convection on
    ≈ 0.15 m² (h ≈ 10 W/(m²·K)) plus conduction into the mounting gives G ≈ 2 W/K, a time constant of
    ≈ 2000 s, and a steady rise of 50 K for 100 W of mean losses.
    """

    heat_capacity_j_per_k: float = 4000.0
    """Heat capacity of the housing [J/K]."""
    conductance_w_per_k: float = 2.0
    """Thermal conductance from the housing to the ambient air [W/K]."""

    def __post_init__(self) -> None:
        _check_positive("ThermalParams", "heat_capacity_j_per_k", self.heat_capacity_j_per_k)
        _check_non_negative("ThermalParams", "conductance_w_per_k", self.conductance_w_per_k)


@dataclass(frozen=True)
class LoadParams:
    """The flight surface as an equivalent translating mass under the air load (Table 2)."""

    surface_mass_kg: float = 600.0
    """Equivalent flight-surface mass M_s [kg]."""

    def __post_init__(self) -> None:
        _check_positive("LoadParams", "surface_mass_kg", self.surface_mass_kg)


@dataclass(frozen=True)
class EndStopParams:
    """Mechanical end-stops of the rod: the stroke and the stops' contact law (`ema_env.physics.end_stops`).

    The paper models none (its missions stay inside the stroke). Without them a surface whose transmission
    has run free travels as far as the air load pushes it. The values are ours: the stroke leaves 10 mm
    beyond the ±50 mm of the commands (`ema_env.missions.MissionDistribution`) and the paper's 50 mm
    trapezoid of Fig. 17, so that no reproduced figure touches the stops.
    """

    half_stroke_m: float = 0.060
    """Travel of the rod from neutral to either stop [m]."""
    stiffness_n_per_m: float = 1.0e9
    """Contact stiffness of a stop [N/m]: the saturated motor (≈ 25 kN) presses it in by 25 µm, and the
    contact mode of the 601 kg rod + surface (with k_e in parallel, ≈ 1500 rad/s) stays 19× below RK4's
    stability limit at the default step of 1e-4 s."""
    damping_n_s_per_m: float = 7.8e5
    """Contact damping of a stop [N·s/m]: damping ratio ≈ 0.5 of that contact mode, so that a rod hitting
    a stop at full speed stops without rebound chatter."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_positive("EndStopParams", f.name, getattr(self, f.name))


@dataclass(frozen=True)
class EMAParams:
    """All physical parameters of the actuator. Frozen; change with `dataclasses.replace`."""

    controller: ControllerParams = field(default_factory=ControllerParams)
    drive: DriveParams = field(default_factory=DriveParams)
    mpt: MPTParams = field(default_factory=MPTParams)
    thermal: ThermalParams = field(default_factory=ThermalParams)
    load: LoadParams = field(default_factory=LoadParams)
    stops: EndStopParams = field(default_factory=EndStopParams)

    def __post_init__(self) -> None:
        for name, cls in (("controller", ControllerParams), ("drive", DriveParams), ("mpt", MPTParams),
                          ("thermal", ThermalParams), ("load", LoadParams), ("stops", EndStopParams)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"EMAParams.{name} must be a {cls.__name__}, got {getattr(self, name)!r}")

    @classmethod
    def paper(cls) -> EMAParams:
        """Tables 2-3 of the paper in SI, plus the documented choices for what the paper leaves open."""
        return cls()

    @property
    def moving_mass_kg(self) -> float:
        """Rod + surface mass driven by the screw [kg]."""
        return self.mpt.rod_mass_kg + self.load.surface_mass_kg

    @property
    def max_force_n(self) -> float:
        """Largest motor force at the screw, C_lim/r [N]."""
        return self.controller.torque_limit_nm / self.mpt.screw_ratio_m_per_rad

    @property
    def max_speed_m_s(self) -> float:
        """Largest rod speed allowed by the speed limit, ω_lim·r [m/s]."""
        return self.controller.speed_limit_rad_s * self.mpt.screw_ratio_m_per_rad

    def replace(self, **changes: object) -> EMAParams:
        """Copy with sub-parameters changed by dotted names, e.g. ``replace(**{"mpt.backlash_m": 1e-4})``."""
        groups: dict[str, dict[str, object]] = {}
        for key, value in changes.items():
            group, _, name = key.partition(".")
            if not name or group not in {f.name for f in dataclasses.fields(self)}:
                raise ValueError(f"EMAParams.replace: unknown parameter {key!r}; use 'group.name' such as "
                                 "'mpt.backlash_m'")
            groups.setdefault(group, {})[name] = value
        new = {}
        for group, fields_ in groups.items():
            sub = getattr(self, group)
            known = {f.name for f in dataclasses.fields(sub)}
            for name in fields_:
                if name not in known:
                    raise ValueError(f"EMAParams.replace: unknown parameter '{group}.{name}'")
            new[group] = dataclasses.replace(sub, **fields_)
        return dataclasses.replace(self, **new)


# ---- packing into the kernel's float array (the only place that knows the layout) ----
(P_KP, P_KV, P_OMEGA_LIM, P_TORQUE_LIM,
 P_CL_ZETA, P_CL_OMEGA,
 P_J, P_RATIO, P_MASS, P_FV, P_FCL, P_FST, P_VST, P_A, P_B, P_VSTICK, P_K, P_D, P_X0,
 P_ALPHA_X, P_TREF, P_HEATCAP, P_COND, P_STROKE, P_STOP_K, P_STOP_D) = range(26)
P_TTAB = 26                                   # N_TEMPERATURE_POINTS temperatures [°C]
P_FTAB = P_TTAB + N_TEMPERATURE_POINTS        # N_TEMPERATURE_POINTS friction factors [-]
N_PARAMS = P_FTAB + N_TEMPERATURE_POINTS


def pack_params(params: EMAParams) -> np.ndarray:
    """Pack one parameter set into the kernel's float64 vector (layout: the ``P_*`` constants)."""
    c, d, m, th, st = params.controller, params.drive, params.mpt, params.thermal, params.stops
    vec = np.empty(N_PARAMS, dtype=np.float64)
    vec[P_KP] = c.position_gain_rad_s_per_m
    vec[P_KV] = c.speed_gain_nm_s_per_rad
    vec[P_OMEGA_LIM] = c.speed_limit_rad_s
    vec[P_TORQUE_LIM] = c.torque_limit_nm
    vec[P_CL_ZETA] = d.current_loop_damping
    vec[P_CL_OMEGA] = d.current_loop_omega_rad_s
    vec[P_J] = m.rotor_inertia_kg_m2
    vec[P_RATIO] = m.screw_ratio_m_per_rad
    vec[P_MASS] = params.moving_mass_kg
    vec[P_FV] = m.viscous_friction_n_s_per_m
    vec[P_FCL] = m.coulomb_friction_n
    vec[P_FST] = m.stribeck_friction_n
    vec[P_VST] = m.stribeck_velocity_m_s
    vec[P_A] = m.load_friction_mean
    vec[P_B] = m.load_friction_quadrant
    vec[P_VSTICK] = m.stick_velocity_m_s
    vec[P_K] = m.stiffness_n_per_m
    vec[P_D] = m.damping_n_s_per_m
    vec[P_X0] = m.backlash_m
    vec[P_ALPHA_X] = m.backlash_temperature_coefficient_per_k
    vec[P_TREF] = m.reference_temperature_degc
    vec[P_HEATCAP] = th.heat_capacity_j_per_k
    vec[P_COND] = th.conductance_w_per_k
    vec[P_STROKE] = st.half_stroke_m
    vec[P_STOP_K] = st.stiffness_n_per_m
    vec[P_STOP_D] = st.damping_n_s_per_m
    vec[P_TTAB:P_TTAB + N_TEMPERATURE_POINTS] = m.friction_temperature_degc
    vec[P_FTAB:P_FTAB + N_TEMPERATURE_POINTS] = m.friction_temperature_factor
    return vec
