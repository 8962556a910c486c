"""Fault specifications as data: jam, wear/free-play, cooling loss, free-run.

Each fault has an onset time [s] and a magnitude in its physical unit, and may grow linearly over
``ramp_s`` after its onset (a step when 0). Several faults of different kinds may be active at once; at
most one of each kind per scenario. Faults act only at the ``full`` level.

Whether a jam is partial (the actuator still moves) or full (it locks) is not a property of its force
alone: the motor has to overcome the jam plus the friction of eq. 7, which grows with the load and with the
temperature factor of eq. 15, and an aiding load can back-drive a jam that the motor alone cannot.
`jam_envelope` gives, for one parameter set, load bound and temperature range, the largest jam force that
the saturated motor always breaks away and the smallest one that nothing can move (`JamEnvelope`);
`FaultDistribution` draws each jam inside one of the two ranges of its episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence, Union

import numpy as np

from ema_env.kernel.layout import (
    F_COOL_FACTOR,
    F_COOL_ONSET,
    F_COOL_RAMP,
    F_FREE_ONSET,
    F_JAM_FORCE,
    F_JAM_ONSET,
    F_JAM_RAMP,
    F_WEAR_BACKLASH,
    F_WEAR_ONSET,
    F_WEAR_RAMP,
    N_FAULT_SLOTS,
)
from ema_env.params import EMAParams, MPTParams

__all__ = ["Jam", "Wear", "CoolingLoss", "FreeRun", "Fault", "pack_faults", "FAULT_CLASSES", "SEVERITY_UNITS",
           "WEAR_SEVERITY_REFERENCE_M", "JAM_KINDS", "JamEnvelope", "jam_envelope", "torque_peak_factor",
           "friction_factor_range", "fault_class_id", "fault_severity", "fault_progress_at", "FaultDistribution"]


def _check_time(owner: str, name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value) or value < 0.0:
        raise ValueError(f"{owner}.{name} must be a finite time >= 0 s, got {value!r}")


@dataclass(frozen=True)
class Jam:
    """Jam of the nut-screw as an added stiction force F_jam [N] (eq. 17), reached ``ramp_s`` after onset.

    The jam adds to the friction of eq. 7, so whether the actuator still moves depends on the load and the
    temperature as well as on F_jam: `jam_envelope` bounds the forces that always move (partial) and never
    move (full) for given parameters and loads.
    """

    onset_s: float
    force_n: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        _check_time("Jam", "onset_s", self.onset_s)
        _check_time("Jam", "ramp_s", self.ramp_s)
        if isinstance(self.force_n, bool) or not isinstance(self.force_n, (int, float, np.floating)) \
                or not math.isfinite(self.force_n) or self.force_n <= 0.0:
            raise ValueError(f"Jam.force_n must be a finite force > 0 N, got {self.force_n!r}")


@dataclass(frozen=True)
class Wear:
    """Wear of the nut-screw as added free-play x_w [m] (eq. 18: x0* = x0 + x_w), growing over ``ramp_s``."""

    onset_s: float
    backlash_m: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        _check_time("Wear", "onset_s", self.onset_s)
        _check_time("Wear", "ramp_s", self.ramp_s)
        if isinstance(self.backlash_m, bool) or not isinstance(self.backlash_m, (int, float, np.floating)) \
                or not math.isfinite(self.backlash_m) or not 0.0 < self.backlash_m <= 0.01:
            raise ValueError(f"Wear.backlash_m must be in (0, 0.01] m, got {self.backlash_m!r}")


@dataclass(frozen=True)
class CoolingLoss:
    """Loss of cooling: the housing-to-ambient conductance is multiplied by ``factor`` (1 healthy, 0 none)."""

    onset_s: float
    factor: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        _check_time("CoolingLoss", "onset_s", self.onset_s)
        _check_time("CoolingLoss", "ramp_s", self.ramp_s)
        if isinstance(self.factor, bool) or not isinstance(self.factor, (int, float, np.floating)) \
                or not 0.0 <= self.factor < 1.0:
            raise ValueError(f"CoolingLoss.factor must be in [0, 1) (remaining fraction of the "
                             f"conductance), got {self.factor!r}")


@dataclass(frozen=True)
class FreeRun:
    """Free-run: the transmission disconnects at onset; no force passes through the compliance."""

    onset_s: float

    def __post_init__(self) -> None:
        _check_time("FreeRun", "onset_s", self.onset_s)


Fault = Union[Jam, Wear, CoolingLoss, FreeRun]


def pack_faults(faults: Sequence[Fault]) -> np.ndarray:
    """Pack one scenario's faults into the kernel's fault slots (absent faults have onset +inf)."""
    slots = np.zeros(N_FAULT_SLOTS)
    slots[[F_JAM_ONSET, F_WEAR_ONSET, F_COOL_ONSET, F_FREE_ONSET]] = np.inf
    slots[F_COOL_FACTOR] = 1.0
    seen: set[type] = set()
    for fault in faults:
        if not isinstance(fault, (Jam, Wear, CoolingLoss, FreeRun)):
            raise ValueError(f"faults: unknown fault {fault!r}; allowed: Jam, Wear, CoolingLoss, FreeRun")
        if type(fault) in seen:
            raise ValueError(f"faults: at most one {type(fault).__name__} per scenario, got several")
        seen.add(type(fault))
        if isinstance(fault, Jam):
            slots[[F_JAM_ONSET, F_JAM_FORCE, F_JAM_RAMP]] = fault.onset_s, fault.force_n, fault.ramp_s
        elif isinstance(fault, Wear):
            slots[[F_WEAR_ONSET, F_WEAR_BACKLASH, F_WEAR_RAMP]] = fault.onset_s, fault.backlash_m, fault.ramp_s
        elif isinstance(fault, CoolingLoss):
            slots[[F_COOL_ONSET, F_COOL_FACTOR, F_COOL_RAMP]] = fault.onset_s, fault.factor, fault.ramp_s
        else:
            slots[F_FREE_ONSET] = fault.onset_s
    return slots


# ---- label taxonomy ----

#: Diagnosis classes, by id: 0 is healthy, then one class per fault kind.
FAULT_CLASSES = ("healthy", "jam", "wear", "cooling_loss", "free_run")

#: Unit of each class's severity in its physical unit: jam force [N], added free-play [m], lost fraction
#: of the housing-to-ambient conductance [-], free-run (all or nothing) [-].
SEVERITY_UNITS = ("-", "N", "m", "-", "-")

#: Free-play that counts as severity 1 on the 0-1 scale [m]: 1 mm at the rod, about 2 % of the stroke,
#: far beyond any flight-control free-play limit.
WEAR_SEVERITY_REFERENCE_M = 1.0e-3

_CLASS_OF = {Jam: 1, Wear: 2, CoolingLoss: 3, FreeRun: 4}

#: Kinds of jam an episode records (`ema_env.envs.Episode.jam_kind`, ``info["jam_kind"]``): ``"none"``
#: without a jam, ``"partial"`` below `JamEnvelope.partial_max_force_n`, ``"full"`` from
#: `JamEnvelope.lock_force_n` on. A force between the two (`JamEnvelope.kind` calls it ``"marginal"``) moves
#: or holds depending on the load and the temperature at the time; no episode draws one.
JAM_KINDS = ("none", "partial", "full")


# ---- partial and full jams ----

def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or math.isnan(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


def torque_peak_factor(damping: float) -> float:
    """Largest |C|/C_lim that the 2nd-order torque loop (`ema_env.params.DriveParams`) delivers from rest for
    any torque reference within ±C_lim [-]: the L1 norm of its impulse response, (1 + M)/(1 − M) with the
    step overshoot M = exp(−π·ζ/√(1 − ζ²)) for a damping ζ < 1, and 1 for ζ >= 1 (no overshoot).

    With the paper's ζ = 0.7: M = 4.6 % (a single step of the reference to C_lim peaks at 10.46 N·m) and
    the bound is 1.096 (10.96 N·m), reached by a reference that reverses at every half period of the loop.
    """
    zeta = _real("damping", damping)
    if zeta <= 0.0:
        raise ValueError(f"damping must be > 0, got {damping!r}")
    if zeta >= 1.0:
        return 1.0
    overshoot = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))
    return (1.0 + overshoot) / (1.0 - overshoot)


def friction_factor_range(mpt: MPTParams, lowest_temperature_degc: float = -math.inf) -> tuple[float, float]:
    """Smallest and largest friction factor μ̃_f(Θ) of eq. 15 over the housing temperatures Θ >=
    ``lowest_temperature_degc`` [°C] (the table, interpolated and held constant outside it) [-].

    With the default, the whole table: (1.0, 1.5) for the paper's parameters.
    """
    if not isinstance(mpt, MPTParams):
        raise ValueError(f"mpt must be an MPTParams, got {mpt!r}")
    lowest = _real("lowest_temperature_degc", lowest_temperature_degc)
    temps = np.asarray(mpt.friction_temperature_degc, dtype=float)
    factors = np.asarray(mpt.friction_temperature_factor, dtype=float)
    reachable = np.append(factors[temps > lowest], mpt.friction_factor(lowest))
    return float(reachable.min()), float(reachable.max())


@dataclass(frozen=True)
class JamEnvelope:
    """The jam forces that separate a partial jam from a full one for given parameters, loads and
    temperatures [N] (`jam_envelope`). Forces below `partial_max_force_n` always move, forces at or above
    `lock_force_n` never do, and `lock_force_n` >= `partial_max_force_n`."""

    partial_max_force_n: float
    """Largest jam force that the motor at its steady force C_lim/r breaks away from rest, in either
    direction, against any load up to `largest_load_n`, opposing or aiding, at the largest friction factor
    [N]: a jam below it is partial. <= 0 when the loads leave no such jam."""
    lock_force_n: float
    """Smallest jam force that holds the stuck actuator against the motor's peak force plus any load up
    to `largest_load_n` at the smallest friction factor [N]: a jam at or above it is full, and its position
    moves by no more than the elastic give of the transmission once it has stuck."""
    largest_load_n: float
    """Bound of the load transmitted by the nut-screw at rest, |F_L| [N] (for an episode: its largest air
    load, `ema_env.envs.scenario.largest_air_load_n`)."""
    friction_factor_range: tuple[float, float]
    """Smallest and largest friction factor μ̃_f(Θ) of eq. 15 the housing can reach (`friction_factor_range`) [-]."""

    def kind(self, force_n: float) -> str:
        """``"partial"``, ``"full"`` or, between the two, ``"marginal"``, for a jam force ``force_n`` [N]."""
        force = _real("force_n", force_n)
        if force >= self.lock_force_n:
            return "full"
        if force < self.partial_max_force_n:
            return "partial"
        return "marginal"


def jam_envelope(params: EMAParams, largest_load_n: float,
                 lowest_temperature_degc: float = -math.inf) -> JamEnvelope:
    """The partial and full jam ranges of an actuator with ``params`` whose nut-screw carries at most
    ``largest_load_n`` [N] at rest, its housing never colder than ``lowest_temperature_degc`` [°C] (default:
    anywhere in the friction table), from the stick condition of the kernel (`ema_env.kernel.model.hold_check`).

    The stuck nut-screw holds while |F_m − F_L| <= F_jam + μ·(F_0 + a·F_c + b·|F_L|·sgn(F_L·d)) (eqs. 7, 15,
    17), with F_m the motor force, F_L the transmitted load, d the sign of F_m − F_L, μ the friction factor,
    F_0 = F_cl + max(F_st, F_st·e^(−v_stick/v_st)) the friction at rest and F_c the contact load (|F_L|, or
    up to 2·k_e·|x0| dilated at ``lowest_temperature_degc`` with preload). A load of magnitude ℓ <= L
    either opposes the motion (|F_m − F_L| = |F_m| − ℓ, coefficient a + b) or aids it (|F_m| + ℓ, a − b);
    both expressions are linear in ℓ (or concave with preload), so their extremes lie at ℓ = 0 or L:

    * partial: F_jam < min over ℓ ∈ {0, L} of F_max ∓ ℓ − μ_max·(F_0 + a·F_c ± b·ℓ), with F_max = C_lim/r
      the steady saturated motor force;
    * full: F_jam >= max over ℓ ∈ {0, L} of F_peak ± ℓ − μ_min·(F_0 + (a ∓ b)·ℓ), with F_peak =
      `torque_peak_factor`·C_lim/r the largest force of the torque loop.

    With the paper's parameters and the whole table (μ = 1.0-1.5): partial below 20.4 kN and full from
    24.2 kN without load; partial below 3.4 kN and full from 34.0 kN for L = 15 kN.
    """
    if not isinstance(params, EMAParams):
        raise ValueError(f"params must be an EMAParams, got {params!r}")
    load = _real("largest_load_n", largest_load_n)
    if not (math.isfinite(load) and load >= 0.0):
        raise ValueError(f"largest_load_n must be a finite force >= 0 N, got {largest_load_n!r}")
    lowest = _real("lowest_temperature_degc", lowest_temperature_degc)
    m = params.mpt
    mu_min, mu_max = friction_factor_range(m, lowest)
    at_rest = m.coulomb_friction_n + max(m.stribeck_friction_n, m.stribeck_friction_n
                                         * math.exp(-m.stick_velocity_m_s / m.stribeck_velocity_m_s))
    a, b = m.load_friction_mean, m.load_friction_quadrant
    preload_contact = 0.0
    if m.backlash_m < 0.0:       # both flanks loaded inside the band: x0 grows as the housing cools (eq. 16)
        dilation = 1.0 + m.backlash_temperature_coefficient_per_k * max(m.reference_temperature_degc - lowest, 0.0)
        preload_contact = 2.0 * m.stiffness_n_per_m * -m.backlash_m * dilation
    steady = params.max_force_n
    peak = torque_peak_factor(params.drive.current_loop_damping) * steady
    moves = []
    holds = []
    for ell in (0.0, load):
        contact = max(ell, preload_contact)
        moves.append(steady - ell - mu_max * (at_rest + a * contact + b * ell))       # load opposes the motor
        moves.append(steady + ell - mu_max * (at_rest + a * contact - b * ell))       # load aids the motor
        holds.append(peak + ell - mu_min * (at_rest + (a - b) * ell))                 # net force along an aiding load
        holds.append(peak - ell - mu_min * (at_rest + (a + b) * ell))                 # net force against the load
    lock = max(holds)
    if not lock > 0.0:
        raise ValueError(f"params: the friction at rest {mu_min * at_rest:.0f} N exceeds the motor's peak force "
                         f"{peak:.0f} N, so the healthy actuator cannot move; no jam can be classified")
    return JamEnvelope(min(min(moves), lock), lock, load, (mu_min, mu_max))


def fault_class_id(fault: Fault | None) -> int:
    """Class id of a fault in `FAULT_CLASSES` (0 for ``None``, healthy)."""
    if fault is None:
        return 0
    try:
        return _CLASS_OF[type(fault)]
    except KeyError:
        raise ValueError(f"unknown fault {fault!r}; allowed: Jam, Wear, CoolingLoss, FreeRun") from None


def fault_severity(fault: Fault | None, jam_lock_force_n: float | None = None) -> tuple[float, float]:
    """Severity of a fully developed fault as (0-1, value in its physical unit, see `SEVERITY_UNITS`).

    Jam: F_jam over ``jam_lock_force_n`` [N], the smallest jam that nothing moves in its episode
    (`JamEnvelope.lock_force_n`; required for a jam), capped at 1: 1 for a full jam, below
    partial_max/lock for a partial one; wear: added free-play over `WEAR_SEVERITY_REFERENCE_M`, capped at
    1; cooling loss: 1 − remaining conductance fraction; free-run: 1. Healthy: (0, 0).
    """
    if fault is None:
        return 0.0, 0.0
    if isinstance(fault, Jam):
        if jam_lock_force_n is None:
            raise ValueError("jam_lock_force_n is required for a Jam (JamEnvelope.lock_force_n), got None")
        lock = _real("jam_lock_force_n", jam_lock_force_n)
        if not (math.isfinite(lock) and lock > 0.0):
            raise ValueError(f"jam_lock_force_n must be a finite force > 0 N, got {jam_lock_force_n!r}")
        return min(fault.force_n / lock, 1.0), float(fault.force_n)
    if isinstance(fault, Wear):
        return min(fault.backlash_m / WEAR_SEVERITY_REFERENCE_M, 1.0), float(fault.backlash_m)
    if isinstance(fault, CoolingLoss):
        return 1.0 - fault.factor, 1.0 - fault.factor
    if isinstance(fault, FreeRun):
        return 1.0, 1.0
    raise ValueError(f"unknown fault {fault!r}; allowed: Jam, Wear, CoolingLoss, FreeRun")


def fault_progress_at(fault: Fault | None, time_s: float) -> float:
    """Fraction of its full magnitude a fault has reached at ``time_s`` [-], the kernel's growth law:
    0 before onset, then linear over ``ramp_s`` (a step when 0), then 1."""
    if fault is None or time_s < fault.onset_s:
        return 0.0
    ramp_s = getattr(fault, "ramp_s", 0.0)
    if ramp_s <= 0.0:
        return 1.0
    return min((time_s - fault.onset_s) / ramp_s, 1.0)


# ---- seeded fault distribution ----

def _check_range(owner: str, name: str, value: object, low: float, high: float | None = None,
                 strict_low: bool = False) -> tuple[float, float]:
    if not isinstance(value, (tuple, list)) or len(value) != 2 or any(
            isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v)
            for v in value):
        raise ValueError(f"{owner}.{name} must be a (low, high) pair of finite numbers, got {value!r}")
    lo, hi = float(value[0]), float(value[1])
    if lo > hi:
        raise ValueError(f"{owner}.{name} must have low <= high, got {value!r}")
    if (lo <= low) if strict_low else (lo < low):
        raise ValueError(f"{owner}.{name} must lie in {'(' if strict_low else '['}{low}, "
                         f"{'inf' if high is None else high}], got {value!r}")
    if high is not None and hi > high:
        raise ValueError(f"{owner}.{name} must lie in [{low}, {high}], got {value!r}")
    return lo, hi


def _check_probability(owner: str, name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"{owner}.{name} must be a probability in [0, 1], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class FaultDistribution:
    """Distribution of the (at most one) fault of an episode. Every default is chosen so that a fault
    of each class leaves a physical trace within a default episode (see ``docs/environments.md``).

    Ranges are (low, high) pairs drawn uniformly. Times are fractions of the episode duration so the
    same distribution serves any episode length.
    """

    fault_probability: float = 0.8
    """Probability that the episode has a fault; otherwise it stays healthy throughout. 0.8 keeps one
    healthy episode in five, enough for false alarms to weigh in the score."""
    class_weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    """Relative weights of jam, wear, cooling loss and free-run (classes 1-4). Uniform by default."""
    onset_fraction: tuple[float, float] = (0.1, 0.7)
    """Onset time as a fraction of the episode duration: never at the very start (a detector first sees
    healthy behaviour) and at least 30 % of the episode left to detect it."""
    step_probability: float = 0.3
    """Growth law: probability of a step to the full magnitude at onset; otherwise a linear ramp."""
    ramp_fraction: tuple[float, float] = (0.02, 0.3)
    """Duration of a ramp as a fraction of the episode duration (0.2-3 s of a 10 s episode)."""
    full_jam_probability: float = 0.5
    """Probability that a jam is full (locks the transmission) rather than partial (slows it). An episode
    whose loads leave no partial jam (`JamEnvelope.partial_max_force_n` <= 0) draws a full one instead."""
    partial_jam_force_fraction: tuple[float, float] = (0.3, 0.9)
    """Partial jam force as a fraction of the episode's `JamEnvelope.partial_max_force_n`, the largest jam
    that the motor at its steady torque limit still breaks away against the episode's largest air load at
    the highest friction factor its housing can reach. Within (0, 1): the actuator always moves when
    commanded, slowed and saturating its torque earlier; 0.9 keeps 10 % of that force in reserve."""
    full_jam_force_fraction: tuple[float, float] = (1.1, 2.0)
    """Full jam force as a fraction of the episode's `JamEnvelope.lock_force_n`, the smallest jam that
    neither the motor's peak force nor that force plus the episode's largest aiding load can move at the
    lowest friction factor its housing can reach. At least 1: the surface locks and stays locked; 1.1
    keeps 10 % in reserve for the dynamic part of the transmitted load, and 2 reaches 49-68 kN with the
    default missions, the order of the paper's 50 kN jam (Fig. 18 B)."""
    wear_backlash_m: tuple[float, float] = (1.0e-4, 1.0e-3)
    """Added free-play x_w [m]: from the paper's 0.1 mm backlash (Fig. 18 A) to 1 mm."""
    cooling_factor: tuple[float, float] = (0.0, 0.3)
    """Remaining fraction of the housing-to-ambient conductance after a cooling loss: a severe loss, the
    only kind whose thermal signature is measurable within seconds."""

    def __post_init__(self) -> None:
        owner = "FaultDistribution"
        _check_probability(owner, "fault_probability", self.fault_probability)
        w = self.class_weights
        if not isinstance(w, (tuple, list)) or len(w) != 4 or any(
                isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
                or not math.isfinite(v) or v < 0 for v in w) or sum(w) <= 0:
            raise ValueError(f"{owner}.class_weights must be 4 finite weights >= 0 (jam, wear, cooling_loss, "
                             f"free_run) with a positive sum, got {w!r}")
        _check_range(owner, "onset_fraction", self.onset_fraction, 0.0, 1.0)
        _check_probability(owner, "step_probability", self.step_probability)
        _check_range(owner, "ramp_fraction", self.ramp_fraction, 0.0, None, strict_low=True)
        _check_probability(owner, "full_jam_probability", self.full_jam_probability)
        _, hi = _check_range(owner, "partial_jam_force_fraction", self.partial_jam_force_fraction, 0.0, None, True)
        if hi >= 1.0:
            raise ValueError(f"{owner}.partial_jam_force_fraction must lie in (0, 1): a fraction of the largest jam "
                             f"force the saturated motor breaks away, got {self.partial_jam_force_fraction!r}")
        _check_range(owner, "full_jam_force_fraction", self.full_jam_force_fraction, 1.0, None)
        _check_range(owner, "wear_backlash_m", self.wear_backlash_m, 0.0, 0.01, strict_low=True)
        lo, hi = _check_range(owner, "cooling_factor", self.cooling_factor, 0.0, 1.0)
        if hi >= 1.0:
            raise ValueError(f"{owner}.cooling_factor must stay below 1 (1 is no loss), got {self.cooling_factor!r}")

    def sample(self, rng: np.random.Generator, duration_s: float,
               jam: JamEnvelope | Callable[[], JamEnvelope]) -> Fault | None:
        """Draw the fault of one episode of ``duration_s`` [s] (``None``: healthy) from ``rng``; ``jam`` is
        the episode's `JamEnvelope`, or a function returning it, called only when the fault is a jam.

        The number of draws taken from ``rng`` does not depend on the outcome, so that changing one
        class's parameters leaves the other draws of the stream unchanged.
        """
        u = rng.random(8)
        if u[0] >= self.fault_probability:
            return None
        w = np.asarray(self.class_weights, dtype=float)
        kind = int(np.searchsorted(np.cumsum(w) / w.sum(), u[1], side="right")) + 1
        kind = min(kind, 4)
        lerp = lambda r, x: float(r[0] + (r[1] - r[0]) * x)
        onset_s = lerp(self.onset_fraction, u[2]) * duration_s
        ramp_s = 0.0 if u[3] < self.step_probability else lerp(self.ramp_fraction, u[4]) * duration_s
        if kind == 1:
            envelope = jam() if callable(jam) else jam
            if not isinstance(envelope, JamEnvelope):
                raise ValueError(f"jam must be a JamEnvelope or a function returning one, got {envelope!r}")
            if u[5] < self.full_jam_probability or envelope.partial_max_force_n <= 0.0:
                return Jam(onset_s, lerp(self.full_jam_force_fraction, u[6]) * envelope.lock_force_n, ramp_s)
            return Jam(onset_s, lerp(self.partial_jam_force_fraction, u[6]) * envelope.partial_max_force_n, ramp_s)
        if kind == 2:
            return Wear(onset_s, lerp(self.wear_backlash_m, u[6]), ramp_s)
        if kind == 3:
            return CoolingLoss(onset_s, lerp(self.cooling_factor, u[6]), ramp_s)
        return FreeRun(onset_s)
