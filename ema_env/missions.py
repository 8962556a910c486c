"""Mission profiles: position commands [m] and air loads [N] as functions of time [s], and their
seeded sampler.

Each constructor returns a vectorised callable ``f(t_s) -> values`` accepted by `ema_env.simulate`:
the deterministic shapes (step, ramp, trapezoid, sine, chirp), a band-limited random pilot input as a sum
of sinusoids (`band_limited`) and discrete "1 − cos" gusts (`gusts`). `Composite` holds a sum of them as
data (so that it pickles), `AirLoad` adds the aerodynamic spring, and `MissionDistribution` draws a
`Mission` inside the actuator's stroke, speed and force envelope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

__all__ = ["step", "ramp", "trapezoid", "sine", "chirp", "band_limited", "gusts", "Composite", "AirLoad",
           "Mission", "MissionDistribution", "MISSION_KINDS"]

Profile = Callable[[np.ndarray], np.ndarray]


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def step(amplitude: float, t_step_s: float = 0.0, initial: float = 0.0) -> Profile:
    """``initial`` before ``t_step_s``, ``initial + amplitude`` from it on (unit of the amplitude)."""
    amplitude, t_step_s, initial = (_finite(n, v) for n, v in
                                    (("amplitude", amplitude), ("t_step_s", t_step_s), ("initial", initial)))
    return lambda t: initial + amplitude * (np.asarray(t, dtype=float) >= t_step_s)


def ramp(final: float, t_start_s: float, t_end_s: float, initial: float = 0.0) -> Profile:
    """Linear ramp from ``initial`` at ``t_start_s`` to ``final`` at ``t_end_s``, constant outside."""
    final, t_start_s, t_end_s, initial = (_finite(n, v) for n, v in (("final", final), ("t_start_s", t_start_s),
                                                                    ("t_end_s", t_end_s), ("initial", initial)))
    if t_end_s <= t_start_s:
        raise ValueError(f"t_end_s must be > t_start_s, got {t_end_s} <= {t_start_s}")
    return lambda t: initial + (final - initial) * np.clip((np.asarray(t, dtype=float) - t_start_s)
                                                           / (t_end_s - t_start_s), 0.0, 1.0)


def trapezoid(amplitude_m: float, max_speed_m_s: float, t_start_s: float, hold_s: float,
              return_to_zero: bool = True) -> Profile:
    """Position trapezoid: ramp at ``max_speed_m_s`` to ``amplitude_m`` from ``t_start_s``, hold for
    ``hold_s``, then (optionally) ramp back to 0 at the same speed [m]."""
    amplitude_m, max_speed_m_s, t_start_s, hold_s = (_finite(n, v) for n, v in (
        ("amplitude_m", amplitude_m), ("max_speed_m_s", max_speed_m_s), ("t_start_s", t_start_s),
        ("hold_s", hold_s)))
    if max_speed_m_s <= 0.0 or hold_s < 0.0:
        raise ValueError(f"max_speed_m_s must be > 0 and hold_s >= 0, got {max_speed_m_s}, {hold_s}")
    t_ramp = abs(amplitude_m) / max_speed_m_s
    t_down = t_start_s + t_ramp + hold_s

    def profile(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        up = np.clip((t - t_start_s) / t_ramp, 0.0, 1.0) if t_ramp > 0 else (t >= t_start_s).astype(float)
        if not return_to_zero:
            return amplitude_m * up
        down = np.clip((t - t_down) / t_ramp, 0.0, 1.0) if t_ramp > 0 else (t >= t_down).astype(float)
        return amplitude_m * (up - down)
    return profile


def sine(amplitude: float, frequency_hz: float, offset: float = 0.0, phase_rad: float = 0.0) -> Profile:
    """``offset + amplitude·sin(2π f t + phase)``."""
    amplitude, frequency_hz, offset, phase_rad = (_finite(n, v) for n, v in (
        ("amplitude", amplitude), ("frequency_hz", frequency_hz), ("offset", offset), ("phase_rad", phase_rad)))
    return lambda t: offset + amplitude * np.sin(2.0 * np.pi * frequency_hz * np.asarray(t, dtype=float)
                                                 + phase_rad)


def chirp(amplitude: float, f0_hz: float, f1_hz: float, duration_s: float, offset: float = 0.0) -> Profile:
    """Linear chirp from ``f0_hz`` to ``f1_hz`` over ``duration_s`` (then held at ``f1_hz``)."""
    amplitude, f0_hz, f1_hz, duration_s, offset = (_finite(n, v) for n, v in (
        ("amplitude", amplitude), ("f0_hz", f0_hz), ("f1_hz", f1_hz), ("duration_s", duration_s),
        ("offset", offset)))
    if duration_s <= 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    k = (f1_hz - f0_hz) / duration_s

    def profile(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        tc = np.minimum(t, duration_s)
        phase = 2.0 * np.pi * (f0_hz * tc + 0.5 * k * tc * tc + f1_hz * (t - tc))
        return offset + amplitude * np.sin(phase)
    return profile


def band_limited(frequencies_hz: np.ndarray, amplitudes: np.ndarray, phases_rad: np.ndarray,
                 fade_in_s: float = 0.0) -> Profile:
    """Sum of sinusoids ``Σ a_k·sin(2π f_k t + φ_k)``, faded in over ``fade_in_s`` by a raised cosine so
    that it starts at 0 with zero slope. Its magnitude never exceeds ``Σ|a_k|`` and its rate never exceeds
    ``Σ|a_k|·2π f_k``: a band-limited random input when the arrays are drawn at random."""
    f = np.asarray(frequencies_hz, dtype=float).reshape(-1)
    a = np.asarray(amplitudes, dtype=float).reshape(-1)
    ph = np.asarray(phases_rad, dtype=float).reshape(-1)
    if not (f.shape == a.shape == ph.shape) or not np.all(np.isfinite(np.concatenate([f, a, ph]))):
        raise ValueError("band_limited: frequencies_hz, amplitudes and phases_rad must be finite arrays of one "
                         "common length")
    fade_in_s = _finite("fade_in_s", fade_in_s)
    if fade_in_s < 0:
        raise ValueError(f"fade_in_s must be >= 0, got {fade_in_s}")
    w = 2.0 * np.pi * f

    def profile(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        value = np.sin(np.multiply.outer(t, w) + ph) @ a
        if fade_in_s > 0.0:
            value = value * (0.5 - 0.5 * np.cos(np.pi * np.clip(t / fade_in_s, 0.0, 1.0)))
        return value
    return profile


def gusts(onsets_s: np.ndarray, amplitudes: np.ndarray, durations_s: np.ndarray) -> Profile:
    """Discrete "1 − cos" gusts: gust k rises from 0 at ``onsets_s[k]`` to ``amplitudes[k]`` at half its
    duration and falls back to 0 at ``onsets_s[k] + durations_s[k]`` (the certification gust shape)."""
    t0 = np.asarray(onsets_s, dtype=float).reshape(-1)
    a = np.asarray(amplitudes, dtype=float).reshape(-1)
    dur = np.asarray(durations_s, dtype=float).reshape(-1)
    if not (t0.shape == a.shape == dur.shape) or not np.all(np.isfinite(np.concatenate([t0, a, dur]))) \
            or np.any(dur <= 0):
        raise ValueError("gusts: onsets_s, amplitudes and durations_s must be finite arrays of one common "
                         "length, with durations > 0")

    def profile(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if t0.size == 0:
            return np.zeros(t.shape)
        phase = np.clip(np.subtract.outer(t, t0) / dur, 0.0, 1.0)
        return (0.5 - 0.5 * np.cos(2.0 * np.pi * phase)) @ a
    return profile


_PROFILES: dict[str, Callable[..., Profile]] = {
    "step": step, "ramp": ramp, "trapezoid": trapezoid, "sine": sine, "chirp": chirp,
    "band_limited": band_limited, "gusts": gusts,
}


@dataclass(frozen=True, eq=False)
class Composite:
    """A sum of this module's profiles held as data, e.g. ``Composite((("sine", {"amplitude": 0.01,
    "frequency_hz": 0.5}),))``: it evaluates like a profile, pickles and copies (closures do not), and
    optionally clips its value to ``±limit``."""

    terms: tuple[tuple[str, dict[str, Any]], ...] = ()
    limit: float | None = None
    _built: list = field(default_factory=list, init=False, repr=False)

    def __post_init__(self) -> None:
        for name, kwargs in self.terms:
            if name not in _PROFILES:
                raise ValueError(f"Composite: unknown profile {name!r}; choose from {sorted(_PROFILES)}")
            if not isinstance(kwargs, dict):
                raise ValueError(f"Composite: the arguments of {name!r} must be a dict, got {kwargs!r}")
        if self.limit is not None and not (_finite("limit", self.limit) > 0):
            raise ValueError(f"Composite.limit must be > 0, got {self.limit!r}")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        if not self._built and self.terms:
            self._built.extend(_PROFILES[name](**kwargs) for name, kwargs in self.terms)
        t = np.asarray(t, dtype=float)
        value = np.zeros(t.shape)
        for profile in self._built:
            value = value + profile(t)
        if self.limit is not None:
            value = np.clip(value, -self.limit, self.limit)
        return value

    def __getstate__(self) -> dict:
        return {"terms": self.terms, "limit": self.limit}

    def __setstate__(self, state: dict) -> None:
        object.__setattr__(self, "terms", state["terms"])
        object.__setattr__(self, "limit", state["limit"])
        object.__setattr__(self, "_built", [])


@dataclass(frozen=True)
class AirLoad:
    """Air load on the surface [N, opposing extension]: an aerodynamic spring plus a time profile,
    ``F = stiffness_n_per_m·x_surface + profile(t)``. The spring is the hinge moment's dependence on the
    deflection; the profile carries the trim bias, turbulence and gusts."""

    stiffness_n_per_m: float = 0.0
    profile: Composite = field(default_factory=Composite)

    def force_n(self, t_s: np.ndarray, x_surface_m: np.ndarray) -> np.ndarray:
        """Load at times ``t_s`` [s] with the surface at ``x_surface_m`` [m]."""
        return self.stiffness_n_per_m * np.asarray(x_surface_m, dtype=float) + self.profile(t_s)


@dataclass(frozen=True)
class Mission:
    """One episode's position command and air load."""

    kind: str
    command_m: Composite
    air_load: AirLoad


#: Kinds of position command a `MissionDistribution` can draw.
MISSION_KINDS = ("steps", "ramps", "trapezoid", "sine", "chirp", "pilot")


def _pair(owner: str, name: str, value: object, low: float, strict: bool = False) -> tuple[float, float]:
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(f"{owner}.{name} must be a (low, high) pair, got {value!r}")
    lo, hi = (_finite(f"{owner}.{name}", v) for v in value)
    if lo > hi or ((lo <= low) if strict else (lo < low)):
        raise ValueError(f"{owner}.{name} must satisfy {low} {'<' if strict else '<='} low <= high, got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class MissionDistribution:
    """Distribution of an episode's mission. Ranges are (low, high) pairs drawn uniformly. Defaults keep
    every command within ±40 mm, clipped to ±50 mm (10 mm inside the ±60 mm end-stops of
    `ema_env.params.EndStopParams`), below 80 % of the speed limit (except steps, which
    the position loop rate-limits itself) and the total air load below 2/3 of the motor's force capacity,
    so that a healthy actuator tracks every mission and a fault is what changes the behaviour."""

    kinds: tuple[str, ...] = MISSION_KINDS
    """Kinds of position command to draw from (see `MISSION_KINDS`)."""
    kind_weights: tuple[float, ...] | None = None
    """Relative weights of ``kinds`` (``None``: uniform)."""
    amplitude_m: tuple[float, float] = (0.005, 0.04)
    """Largest command excursion from neutral [m]."""
    stop_clearance_m: float = 0.01
    """Distance kept between the commands and the end-stops [m]: the command is clipped to ±(half-stroke −
    clearance), the half-stroke being the actuator's (`EndStopParams.half_stroke_m`)."""
    max_speed_fraction: float = 0.8
    """Largest command rate as a fraction of the actuator's speed limit ω_lim·r (≈ 0.127 m/s)."""
    frequency_hz: tuple[float, float] = (0.1, 2.0)
    """Frequency range of sines and chirps [Hz], reduced where the speed envelope requires."""
    hold_s: tuple[float, float] = (0.3, 2.0)
    """Time between successive steps, ramps or trapezoids [s]."""
    pilot_bandwidth_hz: tuple[float, float] = (0.5, 3.0)
    """Upper frequency of the random pilot input [Hz], reduced where the speed envelope requires."""
    pilot_components: int = 8
    """Number of sinusoids of the random pilot input."""
    aero_stiffness_n_per_m: tuple[float, float] = (0.0, 2.0e5)
    """Aerodynamic spring [N/m]: from ground/low dynamic pressure to 8 kN at 40 mm at high speed."""
    load_bias_n: tuple[float, float] = (-2000.0, 2000.0)
    """Constant trim load [N]."""
    gust_rate_per_s: float = 0.3
    """Mean number of discrete gusts per second (Poisson)."""
    gust_amplitude_n: tuple[float, float] = (0.0, 5000.0)
    """Peak force of a gust [N] (sign drawn at random)."""
    gust_duration_s: tuple[float, float] = (0.1, 1.0)
    """Duration of a gust [s]."""
    turbulence_n: tuple[float, float] = (0.0, 1000.0)
    """Bound of the continuous turbulence load [N], a sum of 4 sinusoids up to 5 Hz."""

    def __post_init__(self) -> None:
        owner = "MissionDistribution"
        if not isinstance(self.kinds, (tuple, list)) or not self.kinds or any(k not in MISSION_KINDS
                                                                          for k in self.kinds):
            raise ValueError(f"{owner}.kinds must be a non-empty sequence of {MISSION_KINDS}, got {self.kinds!r}")
        if self.kind_weights is not None:
            w = self.kind_weights
            if not isinstance(w, (tuple, list)) or len(w) != len(self.kinds) or any(
                    not math.isfinite(_finite(f"{owner}.kind_weights", v)) or v < 0 for v in w) or sum(w) <= 0:
                raise ValueError(f"{owner}.kind_weights must be one weight >= 0 per kind with a positive sum, "
                                 f"got {w!r}")
        clearance = _finite(f"{owner}.stop_clearance_m", self.stop_clearance_m)
        if clearance < 0:
            raise ValueError(f"{owner}.stop_clearance_m must be >= 0, got {self.stop_clearance_m!r}")
        _pair(owner, "amplitude_m", self.amplitude_m, 0.0, strict=True)
        f = _finite(f"{owner}.max_speed_fraction", self.max_speed_fraction)
        if not 0 < f <= 1:
            raise ValueError(f"{owner}.max_speed_fraction must be in (0, 1], got {self.max_speed_fraction!r}")
        _pair(owner, "frequency_hz", self.frequency_hz, 0.0, strict=True)
        _pair(owner, "hold_s", self.hold_s, 0.0, strict=True)
        _pair(owner, "pilot_bandwidth_hz", self.pilot_bandwidth_hz, 0.0, strict=True)
        if isinstance(self.pilot_components, bool) or not isinstance(self.pilot_components, (int, np.integer)) \
                or not 1 <= self.pilot_components <= 256:
            raise ValueError(f"{owner}.pilot_components must be an int in [1, 256], got {self.pilot_components!r}")
        _pair(owner, "aero_stiffness_n_per_m", self.aero_stiffness_n_per_m, 0.0)
        _pair(owner, "load_bias_n", self.load_bias_n, -math.inf)
        rate = _finite(f"{owner}.gust_rate_per_s", self.gust_rate_per_s)
        if rate < 0:
            raise ValueError(f"{owner}.gust_rate_per_s must be >= 0, got {self.gust_rate_per_s!r}")
        _pair(owner, "gust_amplitude_n", self.gust_amplitude_n, 0.0)
        _pair(owner, "gust_duration_s", self.gust_duration_s, 0.0, strict=True)
        _pair(owner, "turbulence_n", self.turbulence_n, 0.0)

    def command_limit_m(self, half_stroke_m: float) -> float:
        """Largest |command| [m] for an actuator of half-stroke ``half_stroke_m`` [m]; ValueError if the
        drawn amplitudes do not fit in it."""
        limit = float(half_stroke_m) - self.stop_clearance_m
        if not limit > 0.0 or self.amplitude_m[1] > limit:
            raise ValueError(f"MissionDistribution.amplitude_m must stay within the command stroke of ±{limit} m "
                             f"(half-stroke {half_stroke_m} m − stop_clearance_m {self.stop_clearance_m} m), got "
                             f"{self.amplitude_m!r}")
        return limit

    def sample(self, rng: np.random.Generator, duration_s: float, max_speed_m_s: float,
               half_stroke_m: float) -> Mission:
        """Draw one mission of ``duration_s`` [s] from ``rng`` for an actuator of speed limit
        ``max_speed_m_s`` [m/s] and half-stroke ``half_stroke_m`` [m] (`EndStopParams.half_stroke_m`)."""
        limit = self.command_limit_m(half_stroke_m)
        u = lambda r: float(r[0] + (r[1] - r[0]) * rng.random())
        w = np.ones(len(self.kinds)) if self.kind_weights is None else np.asarray(self.kind_weights, float)
        kind = self.kinds[min(int(np.searchsorted(np.cumsum(w) / w.sum(), rng.random(), side="right")),
                              len(self.kinds) - 1)]
        amp = u(self.amplitude_m)
        v_max = self.max_speed_fraction * max_speed_m_s
        f_cap = v_max / (2.0 * math.pi * amp)          # a sine of this amplitude reaches v_max at f_cap
        terms: list[tuple[str, dict[str, Any]]] = []
        if kind in ("steps", "ramps", "trapezoid"):
            t, level, sign = u((0.1, 0.5)), 0.0, 1.0 if rng.random() < 0.5 else -1.0
            while t < duration_s:
                if kind == "trapezoid":
                    a = sign * amp * u((0.3, 1.0))
                    speed = v_max * u((0.2, 1.0))
                    hold = u(self.hold_s)
                    terms.append(("trapezoid", {"amplitude_m": a, "max_speed_m_s": speed, "t_start_s": t,
                                                "hold_s": hold}))
                    t += 2.0 * abs(a) / speed + hold + u(self.hold_s)
                    sign = -sign
                    continue
                new = amp * (2.0 * rng.random() - 1.0)
                if kind == "steps":
                    terms.append(("step", {"amplitude": new - level, "t_step_s": t}))
                    t += u(self.hold_s)
                else:
                    t_end = t + max(abs(new - level) / (v_max * u((0.2, 1.0))), 1e-3)
                    terms.append(("ramp", {"final": new - level, "t_start_s": t, "t_end_s": t_end}))
                    t = t_end + u(self.hold_s)
                level = new
        elif kind == "sine":
            f = min(u(self.frequency_hz), f_cap)
            terms.append(("sine", {"amplitude": amp, "frequency_hz": f}))
        elif kind == "chirp":
            f0, f1 = sorted((u(self.frequency_hz), u(self.frequency_hz)))
            terms.append(("chirp", {"amplitude": amp, "f0_hz": min(f0, f_cap), "f1_hz": min(f1, f_cap),
                                    "duration_s": duration_s}))
        else:  # pilot: random sum of sinusoids, peak <= amp, rate <= amp·2π·bandwidth <= v_max
            n = int(self.pilot_components)
            bw = min(u(self.pilot_bandwidth_hz), f_cap)
            freqs = bw * rng.random(n)
            weights = rng.random(n) / np.maximum(freqs / bw, 0.1)   # more power at low frequency
            amps = amp * weights / weights.sum()
            phases = 2.0 * math.pi * rng.random(n)
            terms.append(("band_limited", {"frequencies_hz": freqs, "amplitudes": amps, "phases_rad": phases,
                                           "fade_in_s": 0.5}))
        command = Composite(tuple(terms), limit=limit)
        # air load: spring + bias + turbulence + gusts
        stiffness = u(self.aero_stiffness_n_per_m)
        load_terms: list[tuple[str, dict[str, Any]]] = [("step", {"amplitude": u(self.load_bias_n),
                                                                  "t_step_s": 0.0})]
        turb = u(self.turbulence_n)
        nt = 4
        tf = 5.0 * rng.random(nt)
        ta = rng.random(nt)
        load_terms.append(("band_limited", {"frequencies_hz": tf, "amplitudes": turb * ta / ta.sum(),
                                            "phases_rad": 2.0 * math.pi * rng.random(nt), "fade_in_s": 0.5}))
        n_gusts = int(rng.poisson(self.gust_rate_per_s * duration_s))
        load_terms.append(("gusts", {
            "onsets_s": duration_s * rng.random(n_gusts),
            "amplitudes": np.where(rng.random(n_gusts) < 0.5, -1.0, 1.0) * (
                self.gust_amplitude_n[0] + (self.gust_amplitude_n[1] - self.gust_amplitude_n[0])
                * rng.random(n_gusts)),
            "durations_s": self.gust_duration_s[0] + (self.gust_duration_s[1] - self.gust_duration_s[0])
            * rng.random(n_gusts)}))
        return Mission(kind, command, AirLoad(stiffness, Composite(tuple(load_terms))))
