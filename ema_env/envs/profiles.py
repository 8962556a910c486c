"""Mission profiles and sensor noise evaluated inside the compiled step, sample by sample.

A `ema_env.missions.Composite` is compiled once per episode into a table of terms (`compile_profile`), that
`profile_value` evaluates at the increasing samples k of the episode (t = k·dt): periodic terms (constants,
sines, chirps, faded sines of a band-limited input) at every sample; time-localised terms (steps, ramps,
trapezoids, gusts), sorted by start, only while they change: a term that has reached its final value
is added once to a settled sum. The cost per sample is therefore independent of the episode length.
A sinusoid evaluated at consecutive samples is advanced by a rotation (two products and a sum) instead of
a new sine, and recomputed exactly every `RESYNC_SAMPLES` samples, which bounds the rounding drift to
~1e-12 of its amplitude. The values agree with ``Composite.__call__`` to that accuracy.

Sensor noise is a counter-based stream: the standard normal of sample s, channel c of an episode is a
Box-Muller transform of two SplitMix64 outputs at positions fixed by (s, c), keyed by the episode's
noise seed (spawned from its ``SeedSequence``). It needs no state, so it is the same whatever the batch.
"""

from __future__ import annotations

import math

import numpy as np

from ema_env.jit import compiled, inlined
from ema_env.missions import Composite

__all__ = ["compile_profile", "profile_value", "standard_normal_pair", "N_COLUMNS", "RESYNC_SAMPLES"]

# ---- columns of a term ----
T_KIND, T_START, T_END, T_FINAL, T_P1, T_P2, T_P3, T_P4 = range(8)
T_SIN, T_COS, T_ROT_COS, T_ROT_SIN, T_LAST = range(8, 13)     # sinusoid state: sin, cos, rotation, last k
N_COLUMNS = 13

#: A rotated sinusoid is recomputed exactly at every multiple of this many samples.
RESYNC_SAMPLES = 1024
# ---- kinds: periodic (always evaluated) ----
K_CONST, K_SINE, K_CHIRP, K_FADED_SINE = 0, 1, 2, 3
# ---- kinds: localised (evaluated from their start until their end, then settled) ----
K_STEP, K_RAMP, K_TRAPEZOID, K_GUST = 4, 5, 6, 7

_TWO_PI = 2.0 * np.pi


def _row(kind: int, start: float = 0.0, end: float = 0.0, final: float = 0.0, p1: float = 0.0, p2: float = 0.0,
         p3: float = 0.0, p4: float = 0.0) -> list[float]:
    return [float(kind), float(start), float(end), float(final), float(p1), float(p2), float(p3), float(p4),
            0.0, 0.0, 1.0, 0.0, -2.0]


def _constant(rows: list[list[float]], value: float) -> None:
    if value != 0.0:
        rows.append(_row(K_CONST, p1=value))


def compile_profile(profile: Composite, dt_s: float = 1.0e-3) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The periodic terms, the localised terms sorted by start time, the clip limit (inf if none) and the
    end of the last fade-in [s] (0 if none), for evaluation at the samples t = k·``dt_s``."""
    periodic: list[list[float]] = []
    local: list[list[float]] = []
    for name, kw in profile.terms:
        if name == "step":
            a, t0 = float(kw["amplitude"]), float(kw.get("t_step_s", 0.0))
            _constant(periodic, float(kw.get("initial", 0.0)))
            local.append(_row(K_STEP, t0, t0, a, a, t0))
        elif name == "ramp":
            initial = float(kw.get("initial", 0.0))
            t0, t1, final = float(kw["t_start_s"]), float(kw["t_end_s"]), float(kw["final"])
            _constant(periodic, initial)
            local.append(_row(K_RAMP, t0, t1, final - initial, final - initial, t0, t1 - t0))
        elif name == "trapezoid":
            a, speed = float(kw["amplitude_m"]), float(kw["max_speed_m_s"])
            ts, hold = float(kw["t_start_s"]), float(kw["hold_s"])
            back = bool(kw.get("return_to_zero", True))
            t_ramp = abs(a) / speed
            t_down = ts + t_ramp + hold
            end = t_down + t_ramp if back else ts + t_ramp
            local.append(_row(K_TRAPEZOID, ts, end, 0.0 if back else a, a, t_ramp, t_down, 1.0 if back else 0.0))
        elif name == "sine":
            w = 2.0 * np.pi * float(kw["frequency_hz"])
            periodic.append(_row(K_SINE, p1=float(kw["amplitude"]), p2=w, p3=float(kw.get("phase_rad", 0.0)),
                                 p4=float(kw.get("offset", 0.0))))
        elif name == "chirp":
            f0, f1, dur = float(kw["f0_hz"]), float(kw["f1_hz"]), float(kw["duration_s"])
            periodic.append(_row(K_CHIRP, end=dur, final=float(kw.get("offset", 0.0)), p1=float(kw["amplitude"]),
                                 p2=f0, p3=f1, p4=(f1 - f0) / dur))
        elif name == "band_limited":
            fade = float(kw.get("fade_in_s", 0.0))
            for f, a, ph in zip(np.ravel(kw["frequencies_hz"]), np.ravel(kw["amplitudes"]), np.ravel(kw["phases_rad"]),
                                strict=True):
                periodic.append(_row(K_FADED_SINE, p1=float(a), p2=_TWO_PI * float(f), p3=float(ph), p4=fade))
        elif name == "gusts":
            for t0, a, dur in zip(np.ravel(kw["onsets_s"]), np.ravel(kw["amplitudes"]), np.ravel(kw["durations_s"]),
                                  strict=True):
                local.append(_row(K_GUST, float(t0), float(t0) + float(dur), 0.0, float(a), float(t0), float(dur)))
        else:  # pragma: no cover - Composite validates its names
            raise ValueError(f"cannot compile profile {name!r}")
    local.sort(key=lambda r: r[T_START])
    for row in periodic:
        if row[T_KIND] in (K_SINE, K_FADED_SINE):
            row[T_ROT_COS], row[T_ROT_SIN] = math.cos(row[T_P2] * dt_s), math.sin(row[T_P2] * dt_s)
    limit = math.inf if profile.limit is None else float(profile.limit)
    fade_end_s = max([row[T_P4] for row in periodic if row[T_KIND] == K_FADED_SINE], default=0.0)
    return (np.array(periodic, dtype=float).reshape(-1, N_COLUMNS), np.array(local, dtype=float).reshape(-1, N_COLUMNS),
            limit, fade_end_s)


@inlined
def _clip01(x):
    return min(max(x, 0.0), 1.0)


@inlined
def _sinusoid(tab, j, t, k):
    """sin(w·t + φ) of term j at sample k: a rotation of the previous sample's value when consecutive."""
    if tab[j, T_LAST] == k - 1 and k % RESYNC_SAMPLES != 0:
        s, c = tab[j, T_SIN], tab[j, T_COS]
        rc, rs = tab[j, T_ROT_COS], tab[j, T_ROT_SIN]
        s, c = s * rc + c * rs, c * rc - s * rs
    else:
        arg = tab[j, T_P2] * t + tab[j, T_P3]
        s, c = math.sin(arg), math.cos(arg)
    tab[j, T_SIN] = s
    tab[j, T_COS] = c
    tab[j, T_LAST] = k
    return s


@inlined
def _periodic(tab, j, t, k, fading):
    """Term j at sample k; ``fading`` (a constant): whether a faded sine may still be fading in."""
    kind = int(tab[j, T_KIND])
    if kind == K_CONST:
        return tab[j, T_P1]
    if kind == K_SINE:
        return tab[j, T_P4] + tab[j, T_P1] * _sinusoid(tab, j, t, k)
    if kind == K_CHIRP:
        tc = min(t, tab[j, T_END])
        phase = 2.0 * np.pi * (tab[j, T_P2] * tc + 0.5 * tab[j, T_P4] * tc * tc + tab[j, T_P3] * (t - tc))
        return tab[j, T_FINAL] + tab[j, T_P1] * math.sin(phase)
    value = tab[j, T_P1] * _sinusoid(tab, j, t, k)                      # faded sine
    if fading and t < tab[j, T_P4]:                                      # raised-cosine fade-in
        value *= 0.5 - 0.5 * math.cos(np.pi * (t / tab[j, T_P4]))
    return value


@inlined
def _local(tab, j, t):
    kind = int(tab[j, T_KIND])
    if kind == K_STEP:
        return tab[j, T_P1] if t >= tab[j, T_P2] else 0.0
    if kind == K_RAMP:
        return tab[j, T_P1] * _clip01((t - tab[j, T_P2]) / tab[j, T_P3])
    if kind == K_TRAPEZOID:
        a, t_ramp, t_down = tab[j, T_P1], tab[j, T_P2], tab[j, T_P3]
        ts = tab[j, T_START]
        if t_ramp > 0.0:
            up = _clip01((t - ts) / t_ramp)
            down = _clip01((t - t_down) / t_ramp)
        else:
            up = 1.0 if t >= ts else 0.0
            down = 1.0 if t >= t_down else 0.0
        return a * (up - down) if tab[j, T_P4] > 0.5 else a * up
    phase = _clip01((t - tab[j, T_P2]) / tab[j, T_P3])                   # gust
    return tab[j, T_P1] * (0.5 - 0.5 * math.cos(2.0 * np.pi * phase))


@compiled
def profile_value(table, n_periodic, n_local, cursor, settled, limit, fade_end_s, t, k):
    """Value of a compiled profile (``table``: its periodic then localised terms) at sample ``k``, time
    ``t`` = k·dt, not earlier than the previous call's, with the updated cursor and settled sum of its
    localised terms: returns (value, cursor, settled). Updates the sinusoid states in ``table``.

    Two loops over the periodic terms, before and after ``fade_end_s``: in one loop LLVM evaluates the
    fade's cosine of every faded sine at every sample (it may speculate the call), 8× the cost of the terms.
    """
    value = 0.0
    if t < fade_end_s:
        for j in range(n_periodic):
            value += _periodic(table, j, t, k, True)
    else:
        for j in range(n_periodic):
            value += _periodic(table, j, t, k, False)
    j = cursor
    while j < n_local:
        row = n_periodic + j
        if t < table[row, T_START]:
            break
        if j == cursor and t >= table[row, T_END]:
            settled += table[row, T_FINAL]
            cursor += 1
        else:
            value += _local(table, row, t)
        j += 1
    value += settled
    if value > limit:
        value = limit
    elif value < -limit:
        value = -limit
    return value, cursor, settled


_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_ONE, _TWO = np.uint64(1), np.uint64(2)


@inlined
def _splitmix(key, position):
    z = key + _GAMMA * (position + _ONE)
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@compiled
def standard_normal_pair(key, counter):
    """Two independent standard normals, number ``counter`` (>= 0) of the stream ``key`` (both ints)."""
    k = np.uint64(key)
    c = np.uint64(counter)
    a = _splitmix(k, _TWO * c)
    b = _splitmix(k, _TWO * c + _ONE)
    u1 = ((a >> _S11) + _ONE) * (1.0 / 9007199254740992.0)       # (0, 1]
    u2 = (b >> _S11) * (1.0 / 9007199254740992.0)                # [0, 1)
    r = math.sqrt(-2.0 * math.log(u1))
    theta = 2.0 * np.pi * u2
    return r * math.cos(theta), r * math.sin(theta)
