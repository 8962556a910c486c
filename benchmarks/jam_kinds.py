"""Partial and full jams of the default episode distribution, measured: the ranges they are drawn from,
what partial jams do to the motion, and how far a full jam lets the surface travel.

Three measurements, all seeded:

1. *Ranges*: `N_RANGES` jam episodes of `DURATION_S` drawn (not simulated) from the default distribution
   with a jam forced: percentiles of the episode's largest air load, of the partial and full limits of
   its `ema_env.faults.JamEnvelope`, and of the drawn forces and severities of each kind.
2. *Sweep*: `N_SWEEP` such episodes simulated on the native vector env, never alarming. For each partial
   jam, after its full development: the longest time the rotor stays stuck while the position error
   exceeds 1 mm, the largest error and the share of samples stuck. For each full jam: the delay from full
   development to sticking, the surface's travel from then to the end (the back-driving bound), and the
   travel from the onset to sticking, split into step jams (with the surface speed at the onset) and
   ramped ones (which move while their force crosses the partial range).
3. *Hits at speed*: ``ema_env.simulate`` at the full level, 20 °C, the command a ramp from 0 at
   `HIT_SPEEDS_M_S` (the last one is the speed limit ω_lim·r), a full jam stepped on once the surface
   moves steadily, of 1.1 and 2 times the lock force of the load (the ends of the default
   ``full_jam_force_fraction``), under no load and 10 kN opposing or aiding the motion: the surface's
   travel from the onset until the rotor sticks, and after.

Writes ``benchmarks/results/jam_kinds.json`` and prints Markdown tables. Run from the repository root:

    python benchmarks/jam_kinds.py             # about a minute once compiled
    python benchmarks/jam_kinds.py --quick     # smoke test, a few seconds once compiled
    python benchmarks/jam_kinds.py --table benchmarks/results/jam_kinds.json   # the tables again
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import _machine  # (first of the numerical imports: one thread for every numerical library)
import gymnasium as gym
import numpy as np

import ema_env
from ema_env.envs import EpisodeDistribution, true_channel
from ema_env.faults import FaultDistribution, jam_envelope

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "jam_kinds.json"

DURATION_S = 10.0
N_RANGES = 2000
N_SWEEP = 256
SEED = 7
SAMPLE_S = 1.0e-3
#: Error above which a stuck rotor counts as held against the command [m].
STUCK_ERROR_M = 1.0e-3
HIT_SPEEDS_M_S = (0.05, 0.10, 0.127)
HIT_LOADS_N = (0.0, 10.0e3, -10.0e3)         # positive opposes the motion (extension)
HIT_FRACTIONS = (1.1, 2.0)
HIT_START_S = 0.05
HIT_ONSET_S = 0.3
HIT_DURATION_S = 0.8
JAMS_ONLY = FaultDistribution(fault_probability=1.0, class_weights=(1, 0, 0, 0))
PERCENTILES = (0, 5, 50, 95, 100)


def _percentiles(values: Any) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES} if v.size else {}


def ranges(n: int, duration_s: float) -> dict[str, Any]:
    """Percentiles of the envelope and of the drawn forces over ``n`` drawn jam episodes."""
    params = ema_env.EMAParams.paper()
    dist = EpisodeDistribution(faults=JAMS_ONLY)
    episodes = [dist.sample(seed, duration_s, params) for seed in range(n)]
    env = [e.jam_envelope for e in episodes]
    kinds = np.array([e.jam_kind for e in episodes])
    force = np.array([e.fault.force_n for e in episodes])
    severity = np.array([e.severity for e in episodes])
    return {"episodes": n, "duration_s": duration_s,
            "largest_load_n": _percentiles([x.largest_load_n for x in env]),
            "partial_max_force_n": _percentiles([x.partial_max_force_n for x in env]),
            "lock_force_n": _percentiles([x.lock_force_n for x in env]),
            "friction_factor_max": _percentiles([x.friction_factor_range[1] for x in env]),
            "friction_factor_min": _percentiles([x.friction_factor_range[0] for x in env]),
            "kinds": {k: int(np.sum(kinds == k)) for k in ("partial", "full")},
            "partial_force_n": _percentiles(force[kinds == "partial"]),
            "full_force_n": _percentiles(force[kinds == "full"]),
            "partial_severity": _percentiles(severity[kinds == "partial"])}


def _longest_run(mask: np.ndarray) -> int:
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int((ends - starts).max()) if starts.size else 0


def sweep(n: int, duration_s: float, seed: int) -> dict[str, Any]:
    """Simulate ``n`` jam episodes on the vector env and measure what each kind does after its full
    development (see the module docstring)."""
    names = ("x_surface_m", "v_surface_m_s", "position_command_m", "rotor_stuck")
    venv = gym.make_vec("ema_env/FaultDetection-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        duration_s=duration_s, faults=JAMS_ONLY)
    _, info = venv.reset(seed=seed)
    episodes = list(venv.unwrapped._engine.episodes)
    steps = round(duration_s / SAMPLE_S)
    rec = {k: np.empty((n, steps + 1)) for k in names}
    action = np.zeros(n, dtype=np.int64)
    t0 = time.perf_counter()
    for k in range(steps + 1):
        if k:
            info = venv.step(action)[-1]
        for name in names:
            rec[name][:, k] = true_channel(info, name)
    wall = time.perf_counter() - t0
    venv.close()
    partial: dict[str, list[float]] = {"stuck_against_error_s": [], "largest_error_m": [], "stuck_share": []}
    full: dict[str, list[float]] = {"lock_delay_s": [], "travel_after_lock_m": [], "step_travel_to_lock_m": [],
                                    "step_speed_at_onset_m_s": [], "ramp_travel_to_lock_m": []}
    never_locked = 0
    for i, e in enumerate(episodes):
        k_onset = math.ceil(e.onset_s / SAMPLE_S - 1e-9)
        k0 = math.ceil((e.onset_s + e.ramp_s) / SAMPLE_S - 1e-9)
        x, stuck = rec["x_surface_m"][i], rec["rotor_stuck"][i] > 0.5
        err = rec["position_command_m"][i] - x
        if k0 > steps:
            continue
        if e.jam_kind == "partial":
            partial["stuck_against_error_s"].append(_longest_run(stuck[k0:] & (np.abs(err[k0:]) > STUCK_ERROR_M))
                                                    * SAMPLE_S)
            partial["largest_error_m"].append(float(np.abs(err[k0:]).max()))
            partial["stuck_share"].append(float(stuck[k0:].mean()))
            continue
        if not stuck[k0:].any():
            never_locked += 1
            continue
        k_lock = k0 + int(np.argmax(stuck[k0:]))
        full["lock_delay_s"].append((k_lock - k0) * SAMPLE_S)
        full["travel_after_lock_m"].append(float(np.ptp(x[k_lock:])))
        travel = float(abs(x[k_lock] - x[k_onset]))
        if e.ramp_s == 0.0:
            full["step_travel_to_lock_m"].append(travel)
            full["step_speed_at_onset_m_s"].append(float(abs(rec["v_surface_m_s"][i, k_onset])))
        else:
            full["ramp_travel_to_lock_m"].append(travel)
    speed = np.array(full["step_speed_at_onset_m_s"])
    travel = np.array(full["step_travel_to_lock_m"])
    fast = speed >= 0.05
    return {"episodes": n, "duration_s": duration_s, "seed": seed, "wall_s": wall,
            "partial": {"count": len(partial["stuck_share"]),
                        "longest_stuck_against_error_s": max(partial["stuck_against_error_s"], default=0.0),
                        "largest_error_m": _percentiles(partial["largest_error_m"]),
                        "stuck_share": _percentiles(partial["stuck_share"])},
            "full": {"count": len(full["lock_delay_s"]), "never_locked": never_locked,
                     "longest_lock_delay_s": max(full["lock_delay_s"], default=0.0),
                     "largest_travel_after_lock_m": max(full["travel_after_lock_m"], default=0.0),
                     "step_jams": int(speed.size), "step_jams_at_50_mm_s_or_more": int(fast.sum()),
                     "step_travel_to_lock_m": _percentiles(travel),
                     "step_travel_to_lock_at_50_mm_s_or_more_m": _percentiles(travel[fast]),
                     "step_fastest_onset_m_s": float(speed.max()) if speed.size else 0.0,
                     "ramp_travel_to_lock_m": _percentiles(full["ramp_travel_to_lock_m"])}}


def hits(speeds: tuple[float, ...], loads: tuple[float, ...], fractions: tuple[float, ...]) -> list[dict[str, Any]]:
    """Full jams stepped onto the moving actuator (see the module docstring): one row per case. The command
    ramps from 0 at `HIT_START_S` at the speed of the case, clipped at 45 mm; the jam steps on at
    `HIT_ONSET_S`, once the surface moves steadily."""
    params = ema_env.EMAParams.paper()
    rows = []
    for v in speeds:
        for load in loads:
            lock = jam_envelope(params, abs(load), 20.0).lock_force_n
            for fraction in fractions:
                jam = ema_env.Jam(HIT_ONSET_S, fraction * lock)
                traj = ema_env.simulate(
                    level="full", duration_s=HIT_DURATION_S, external_force_n=load, faults=[jam], params=params,
                    position_command_m=lambda t, v=v: np.clip(v * (np.asarray(t) - HIT_START_S), 0.0, 0.045),
                    ambient_temperature_degc=20.0, output_rate_hz=10e3)
                t, x, stuck = traj.t_s, traj["x_surface_m"], traj["rotor_stuck"] > 0.5
                k_onset = int(np.searchsorted(t, HIT_ONSET_S))
                after = np.flatnonzero(stuck & (t >= HIT_ONSET_S))
                k_lock = int(after[0]) if after.size else len(t) - 1
                rows.append({"speed_m_s": v, "load_n": load, "fraction_of_lock": fraction, "jam_n": jam.force_n,
                             "surface_speed_at_onset_m_s": float(abs(traj["v_surface_m_s"][k_onset])),
                             "travel_to_lock_m": float(abs(x[k_lock] - x[k_onset])),
                             "time_to_lock_s": float(t[k_lock] - t[k_onset]), "locked": bool(after.size),
                             "travel_after_lock_m": float(np.ptp(x[k_lock:]))})
    return rows


def run(quick: bool) -> dict[str, Any]:
    t0 = time.perf_counter()
    meta = _machine.machine_info({name: _version(name) for name in ("ema_env", "gymnasium", "numpy", "numba")})
    meta.update({"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"), "quick": quick})
    result = {"meta": meta,
              "ranges": ranges(200 if quick else N_RANGES, DURATION_S),
              "sweep": sweep(16 if quick else N_SWEEP, 3.0 if quick else DURATION_S, SEED),
              "hits": hits(HIT_SPEEDS_M_S[1:2] if quick else HIT_SPEEDS_M_S, HIT_LOADS_N[:1] if quick else HIT_LOADS_N,
                           HIT_FRACTIONS)}
    result["meta"]["total_runtime_s"] = time.perf_counter() - t0
    return result


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def _kn(p: dict[str, float]) -> str:
    return " / ".join(f"{p[f'p{q}'] / 1e3:.1f}" for q in PERCENTILES) if p else "—"


def _mm(p: dict[str, float]) -> str:
    return " / ".join(f"{p[f'p{q}'] * 1e3:.2f}" for q in PERCENTILES) if p else "—"


def render_table(result: dict[str, Any]) -> str:
    """The Markdown tables of a result."""
    r, s, lines = result["ranges"], result["sweep"], []
    lines += [f"Ranges over {r['episodes']} drawn jam episodes of {r['duration_s']:g} s (percentiles "
              f"{'/'.join(map(str, PERCENTILES))}), {r['kinds']['partial']} partial, {r['kinds']['full']} full:", "",
              "| quantity | kN |", "|---|---|",
              f"| largest air load | {_kn(r['largest_load_n'])} |",
              f"| partial limit `partial_max_force_n` | {_kn(r['partial_max_force_n'])} |",
              f"| lock force `lock_force_n` | {_kn(r['lock_force_n'])} |",
              f"| drawn partial jams | {_kn(r['partial_force_n'])} |",
              f"| drawn full jams | {_kn(r['full_force_n'])} |", ""]
    p, f = s["partial"], s["full"]
    lock_ms, after_mm = f["longest_lock_delay_s"] * 1e3, f["largest_travel_after_lock_m"] * 1e3
    fast = f"{f['step_jams_at_50_mm_s_or_more']}; fastest {f['step_fastest_onset_m_s'] * 1e3:.0f} mm/s"
    lines += [f"Sweep: {s['episodes']} simulated jam episodes of {s['duration_s']:g} s (seed {s['seed']}), "
              f"after full development; {p['count']} partial, {f['count']} full ({f['never_locked']} never stuck):", "",
              "| quantity | value |", "|---|---|",
              f"| partial: longest time stuck against an error > {STUCK_ERROR_M * 1e3:g} mm | "
              f"{p['longest_stuck_against_error_s'] * 1e3:.0f} ms |",
              f"| partial: largest position error (command steps included), mm | {_mm(p['largest_error_m'])} |",
              f"| full: longest delay from full development to stuck | {lock_ms:.0f} ms |",
              f"| full: largest travel once stuck (back-driving bound) | {after_mm:.3f} mm |",
              f"| full, step jams ({f['step_jams']}): travel from onset to stuck, mm | "
              f"{_mm(f['step_travel_to_lock_m'])} |",
              f"| … of them hit at ≥ 50 mm/s ({fast}), mm | {_mm(f['step_travel_to_lock_at_50_mm_s_or_more_m'])} |",
              f"| full, ramped jams: travel from onset to stuck, mm | {_mm(f['ramp_travel_to_lock_m'])} |", ""]
    lines += ["Full jams stepped onto the moving actuator (20 °C; load > 0 opposes the motion):", "",
              "| command speed | load | jam | surface speed at onset | travel to stuck | time to stuck | "
              "travel once stuck |",
              "|---|---|---|---|---|---|---|"]
    for h in result["hits"]:
        lines.append(f"| {h['speed_m_s'] * 1e3:.0f} mm/s | {h['load_n'] / 1e3:+.0f} kN | {h['jam_n'] / 1e3:.1f} kN "
                     f"({h['fraction_of_lock']:g} × lock) | {h['surface_speed_at_onset_m_s'] * 1e3:.0f} mm/s | "
                     f"{h['travel_to_lock_m'] * 1e3:.2f} mm | {h['time_to_lock_s'] * 1e3:.0f} ms | "
                     f"{h['travel_after_lock_m'] * 1e3:.3f} mm |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, a smoke test")
    parser.add_argument("--out", type=Path, default=None, help=f"result file (default {DEFAULT_OUT})")
    parser.add_argument("--table", type=Path, default=None, help="print the tables of an existing result and exit")
    args = parser.parse_args(argv)
    if args.table is not None:
        print(render_table(json.loads(args.table.read_text())))
        return 0
    result = run(args.quick)
    out = args.out or DEFAULT_OUT
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(render_table(result))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
