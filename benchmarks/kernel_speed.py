"""Speed of the compiled RK4 kernel, on one core, against a pure-Python loop and `scipy.integrate.solve_ivp`.

Four measurements, in one run, each the best of several repetitions after a warm-up (compilation):

1. one scenario at the ``full`` level with all effects on (0.02 mm backlash, a ramped wear fault, a
   cooling loss, 40 °C ambient) on the paper's mission (10 mm step at 0.1 s, 10 kN air load at 1 s):
   simulated seconds per wall-clock second and integration steps per second;
2. 1024 such scenarios with varied parameters, faults and missions: scenario-steps per second, without
   output channels (`BatchPlant.advance_t` over 10 ms intervals) and with `simulate_batch` at 1 kHz;
3. the same kernel code run by the Python interpreter (``NUMBA_DISABLE_JIT=1``, in a subprocess) on a
   short window of scenario 1: steps per second and the kernel's speed-up;
4. the basic level against `solve_ivp` (LSODA) at equal accuracy: both are compared with a tight Radau
   reference (`ema_env.reference`, rtol 1e-10), and LSODA's tolerance is swept until its largest position
   error is no larger than the kernel's at its default step. Three ways of feeding the held inputs to
   LSODA are timed; the fastest sets the ratio. The same comparison is repeated per accuracy level
   (`ACCURACY_TARGETS_M`: max position error 1e-6 m, 1e-7 m and the kernel's default-dt error): the largest
   kernel step of `KERNEL_DTS_S` within the target against the loosest LSODA rtol within it.

Timings are wall-clock (`time.perf_counter`); the CPU time of the same repetition is recorded next to
it: a CPU share well below 1 means the process was descheduled on a busy machine, and the wall-clock
numbers are then pessimistic. Writes ``benchmarks/results/kernel_speed.json`` and prints a Markdown
table (`render_table`). Run from the repository root:

    python benchmarks/kernel_speed.py           # 30 s to 1.5 min (plus compilation on a cold numba cache)
    python benchmarks/kernel_speed.py --quick   # smoke test, a few seconds once compiled
    python benchmarks/kernel_speed.py --table benchmarks/results/kernel_speed.json   # the table again
"""

from __future__ import annotations

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict, dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable, Sequence  # noqa: E402

import _machine  # (first: one thread for every numerical library)
import numba  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import ema_env  # noqa: E402
from ema_env.kernel.layout import N_INTEGRATED  # noqa: E402
from ema_env.reference import DEFAULT_ATOL, solve_basic_reference  # noqa: E402
from ema_env.reference import _Basic as BasicModel  # noqa: E402  (the reference's own right-hand side)
from ema_env.simulator import DEFAULT_DT_S, BatchPlant  # noqa: E402

DEFAULT_OUT = ROOT / "benchmarks" / "results" / "kernel_speed.json"

#: Targets: simulated seconds per wall second for one scenario, scenario-steps per second for the batch,
#: and the kernel's speed-up over LSODA at equal accuracy on the basic level.
TARGET_SINGLE_SIM_S_PER_WALL_S = 300.0
TARGET_BATCH_SCENARIO_STEPS_PER_S = 30.0e6
TARGET_SOLVE_IVP_RATIO = 100.0

OUTPUT_RATE_HZ = 1000.0
#: Interval of the no-output runs [s]: the kernel's inputs are held and its blow-up check made per interval.
LONG_INTERVAL_S = 0.01
#: Reference of the equal-accuracy comparison: Radau at this rtol (`ema_env.reference.DEFAULT_ATOL`).
REFERENCE_RTOL = 1.0e-10
#: LSODA tolerances tried, loosest first; atol = rtol × (each state's scale), see `_atol`.
LSODA_RTOLS = tuple(10.0 ** (-e) for e in np.arange(4.0, 11.01, 0.5))
#: Accuracy levels of the equal-accuracy comparison: target max position errors [m]; None is the kernel's
#: error at its default step.
ACCURACY_TARGETS_M: tuple[float | None, ...] = (1.0e-6, 1.0e-7, None)
#: Kernel steps tried per accuracy level [s], largest first; each divides the 1 ms output interval.
KERNEL_DTS_S = (1.0e-3, 5.0e-4, 2.5e-4, 2.0e-4, 1.0e-4, 5.0e-5)
#: Start of the window of the pure-Python run [s]: the 10 mm step, so that the actuator moves in it.
PYTHON_WINDOW_START_S = 0.1
#: Repetitions of the kernel on the pure-Python window (each is only a few hundred steps).
WINDOW_REPEATS = 20


@dataclass(frozen=True)
class Config:
    """Sizes of one run."""

    single_duration_s: float
    batch_n: int
    batch_duration_s: float
    python_window_s: float
    ivp_duration_s: float
    repeats: int
    """Repetitions of each measurement (the best counts)."""
    cheap_repeats: int
    """Repetitions of the measurements that take milliseconds (one scenario, the pure-Python window)."""
    quick: bool

    @classmethod
    def full(cls) -> Config:
        return cls(single_duration_s=2.0, batch_n=1024, batch_duration_s=1.0, python_window_s=0.03,
                   ivp_duration_s=2.0, repeats=7, cheap_repeats=15, quick=False)

    @classmethod
    def smoke(cls) -> Config:
        return cls(single_duration_s=0.3, batch_n=32, batch_duration_s=0.2, python_window_s=0.002,
                   ivp_duration_s=0.3, repeats=2, cheap_repeats=2, quick=True)


@dataclass(frozen=True)
class StepMission:
    """A position-command step and an air-load step, both on multiples of `LONG_INTERVAL_S`, so that
    holding the inputs over 1 ms or 10 ms intervals, or giving them as functions of time, is one mission."""

    command_m: float
    command_time_s: float
    load_n: float
    load_time_s: float

    def command(self, t_s: np.ndarray) -> np.ndarray:
        """Position command [m] at the times ``t_s`` [s]."""
        return self.command_m * (np.asarray(t_s, dtype=float) >= self.command_time_s)

    def load(self, t_s: np.ndarray) -> np.ndarray:
        """Air load [N, opposing extension] at the times ``t_s`` [s]."""
        return self.load_n * (np.asarray(t_s, dtype=float) >= self.load_time_s)

    def command_scalar(self, t_s: float) -> float:
        return self.command_m if t_s >= self.command_time_s else 0.0

    def load_scalar(self, t_s: float) -> float:
        return self.load_n if t_s >= self.load_time_s else 0.0


PAPER_MISSION = StepMission(command_m=0.010, command_time_s=0.1, load_n=10.0e3, load_time_s=1.0)


@dataclass(frozen=True)
class Scenario:
    """One scenario of the full level: parameters, faults, ambient temperature and mission."""

    params: ema_env.EMAParams
    faults: tuple
    ambient_temperature_degc: float
    mission: StepMission


def paper_scenario() -> Scenario:
    """Scenario 1: the paper's mission with every effect of the full level on."""
    params = ema_env.EMAParams.paper().replace(**{"mpt.backlash_m": 2.0e-5})
    faults = (ema_env.Wear(onset_s=0.5, backlash_m=1.0e-4, ramp_s=1.0),
              ema_env.CoolingLoss(onset_s=0.2, factor=0.3, ramp_s=0.5))
    return Scenario(params, faults, 40.0, PAPER_MISSION)


#: How the scenarios of the batch differ (`varied_scenarios`).
BATCH_VARIATION = ("backlash or preload x0 uniform in ±50 µm, Coulomb friction ±10 %, surface mass ±20 %, "
                   "wear (0.02-0.2 mm) and cooling loss (factor 0-0.8) with drawn onsets and ramps, ambient "
                   "20-60 °C, command step ±15 mm and load step ±15 kN at drawn times")


def varied_scenarios(n: int, duration_s: float, seed: int = 0) -> list[Scenario]:
    """``n`` scenarios with the same effects as `paper_scenario` and drawn parameters, faults and missions
    (`BATCH_VARIATION`), reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    paper = ema_env.EMAParams.paper()
    per_s = round(1.0 / LONG_INTERVAL_S)
    on_grid = lambda t: round(t * per_s) / per_s  # noqa: E731  (k / rate: the same doubles as the grids)
    out = []
    for _ in range(n):
        params = paper.replace(**{
            "mpt.backlash_m": float(rng.uniform(-5.0e-5, 5.0e-5)),
            "mpt.coulomb_friction_n": paper.mpt.coulomb_friction_n * float(rng.uniform(0.9, 1.1)),
            "load.surface_mass_kg": paper.load.surface_mass_kg * float(rng.uniform(0.8, 1.2)),
        })
        faults = (ema_env.Wear(onset_s=float(rng.uniform(0.0, 0.8)) * duration_s,
                               backlash_m=float(rng.uniform(2.0e-5, 2.0e-4)),
                               ramp_s=float(rng.uniform(0.05, 0.5)) * duration_s),
                  ema_env.CoolingLoss(onset_s=float(rng.uniform(0.0, 0.5)) * duration_s,
                                      factor=float(rng.uniform(0.0, 0.8)),
                                      ramp_s=float(rng.uniform(0.0, 0.5)) * duration_s))
        mission = StepMission(command_m=float(rng.uniform(-0.015, 0.015)),
                              command_time_s=on_grid(rng.uniform(0.05, 0.2) * duration_s),
                              load_n=float(rng.uniform(-15.0e3, 15.0e3)),
                              load_time_s=on_grid(rng.uniform(0.3, 0.8) * duration_s))
        out.append(Scenario(params, faults, float(rng.uniform(20.0, 60.0)), mission))
    return out


# ---------------------------------------------------------------------------------------------------------
# timing helpers


def best_of(run: Callable[[], object], repeats: int, setup: Callable[[], object] | None = None) -> dict:
    """Best wall time [s] of ``repeats`` calls of ``run`` (``setup`` untimed before each), with the CPU time
    of that call [s], its CPU share, and all wall times."""
    walls, cpus = [], []
    for _ in range(repeats):
        if setup is not None:
            setup()
        c0, t0 = time.process_time(), time.perf_counter()
        run()
        t1, c1 = time.perf_counter(), time.process_time()
        walls.append(t1 - t0)
        cpus.append(c1 - c0)
    k = int(np.argmin(walls))
    return {"wall_s": walls[k], "cpu_s": cpus[k], "cpu_share": cpus[k] / walls[k] if walls[k] > 0 else 0.0,
            "all_wall_s": walls, "repeats": repeats}


def _substeps(interval_s: float, dt_s: float) -> int:
    substeps = round(interval_s / dt_s)
    if substeps < 1 or abs(substeps * dt_s - interval_s) > 1e-9 * interval_s:
        raise ValueError(f"dt_s = {dt_s} s does not divide the interval {interval_s} s")
    return substeps


def _held_inputs(scenarios: Sequence[Scenario], duration_s: float, interval_s: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time-major (n_intervals + 1, n) command [m], air load [N] and extra torque [N·m] on a grid."""
    n_int = round(duration_s / interval_s)
    t_s = np.arange(n_int + 1) / round(1.0 / interval_s)           # as `simulate` builds its grid: k / rate
    command = np.ascontiguousarray(np.stack([s.mission.command(t_s) for s in scenarios], axis=1))
    load = np.ascontiguousarray(np.stack([s.mission.load(t_s) for s in scenarios], axis=1))
    return command, load, np.zeros_like(command)


def _plant(scenarios: Sequence[Scenario], dt_s: float) -> BatchPlant:
    return BatchPlant("full", [s.params for s in scenarios], [list(s.faults) for s in scenarios],
                      [s.ambient_temperature_degc for s in scenarios], dt_s)


def _kernel_no_output(scenarios: Sequence[Scenario], duration_s: float, interval_s: float, dt_s: float,
                      repeats: int) -> dict:
    """`BatchPlant.advance_t` from rest over ``duration_s``, inputs held per ``interval_s``, no channels."""
    command, load, extra = _held_inputs(scenarios, duration_s, interval_s)
    substeps = _substeps(interval_s, dt_s)
    holder: dict[str, BatchPlant] = {}
    setup = lambda: holder.__setitem__("plant", _plant(scenarios, dt_s))  # noqa: E731
    setup()
    holder["plant"].advance_t(command[:2], load[:2], extra[:2], substeps)          # warm-up (compilation)
    timing = best_of(lambda: holder["plant"].advance_t(command, load, extra, substeps), repeats, setup)
    timing["interval_s"] = interval_s
    timing["substeps_per_interval"] = substeps
    timing["n_diverged"] = int(np.sum(holder["plant"].status >= 0))
    return timing


def _rates(timing: dict, n_scenarios: int, duration_s: float, dt_s: float) -> dict:
    steps = n_scenarios * duration_s / dt_s
    timing = dict(timing)
    timing["scenario_steps"] = steps
    timing["scenario_steps_per_s"] = steps / timing["wall_s"]
    timing["scenario_steps_per_cpu_s"] = steps / timing["cpu_s"] if timing["cpu_s"] > 0 else float("nan")
    timing["simulated_s_per_wall_s"] = n_scenarios * duration_s / timing["wall_s"]
    return timing


# ---------------------------------------------------------------------------------------------------------
# 1. one scenario


def measure_single(cfg: Config, dt_s: float) -> dict:
    """Scenario 1 on the kernel: no output over 10 ms and 1 ms intervals, and `simulate` at 1 kHz."""
    scen = paper_scenario()
    duration = cfg.single_duration_s
    paths = {
        "kernel_no_output_10ms": _kernel_no_output([scen], duration, LONG_INTERVAL_S, dt_s, cfg.cheap_repeats),
        "kernel_no_output_1ms": _kernel_no_output([scen], duration, 1.0 / OUTPUT_RATE_HZ, dt_s,
                                                  cfg.cheap_repeats),
    }

    def run() -> ema_env.Trajectory:
        return ema_env.simulate(level="full", duration_s=duration, position_command_m=scen.mission.command,
                                external_force_n=scen.mission.load, faults=list(scen.faults),
                                params=scen.params, ambient_temperature_degc=scen.ambient_temperature_degc,
                                output_rate_hz=OUTPUT_RATE_HZ)

    traj = run()                                                                    # warm-up (compilation)
    paths["simulate_1khz"] = best_of(run, cfg.cheap_repeats)
    paths = {k: _rates(v, 1, duration, dt_s) for k, v in paths.items()}
    for v in paths.values():
        v["steps_per_s"] = v.pop("scenario_steps_per_s")
        v["steps"] = v.pop("scenario_steps")
        v["steps_per_cpu_s"] = v.pop("scenario_steps_per_cpu_s")
        v["target_met"] = v["simulated_s_per_wall_s"] >= TARGET_SINGLE_SIM_S_PER_WALL_S
    return {
        "level": "full", "duration_s": duration, "dt_s": dt_s,
        "mission": asdict(scen.mission),
        "backlash_m": scen.params.mpt.backlash_m, "faults": [repr(f) for f in scen.faults],
        "ambient_temperature_degc": scen.ambient_temperature_degc,
        "final_x_surface_m": float(traj["x_surface_m"][-1]),
        "final_temperature_housing_degc": float(traj["temperature_housing_degc"][-1]),
        "final_backlash_effective_m": float(traj["backlash_effective_m"][-1]),
        "paths": paths,
        "target_simulated_s_per_wall_s": TARGET_SINGLE_SIM_S_PER_WALL_S,
    }


# ---------------------------------------------------------------------------------------------------------
# 2. a batch


def measure_batch(cfg: Config, dt_s: float) -> dict:
    """``cfg.batch_n`` varied scenarios: kernel without output (10 ms and 1 ms intervals), `simulate_batch`."""
    scens = varied_scenarios(cfg.batch_n, cfg.batch_duration_s)
    n, duration = len(scens), cfg.batch_duration_s
    paths = {
        "kernel_no_output_10ms": _kernel_no_output(scens, duration, LONG_INTERVAL_S, dt_s, cfg.repeats),
        "kernel_no_output_1ms": _kernel_no_output(scens, duration, 1.0 / OUTPUT_RATE_HZ, dt_s, cfg.repeats),
    }
    t_s = np.arange(round(duration * OUTPUT_RATE_HZ) + 1) / OUTPUT_RATE_HZ
    command = np.stack([s.mission.command(t_s) for s in scens])
    load = np.stack([s.mission.load(t_s) for s in scens])
    kwargs = {"faults": [list(s.faults) for s in scens], "params": [s.params for s in scens],
              "ambient_temperature_degc": [s.ambient_temperature_degc for s in scens],
              "output_rate_hz": OUTPUT_RATE_HZ, "on_blowup": "flag"}
    holder: dict[str, ema_env.BatchTrajectory] = {}

    def run() -> None:
        holder["traj"] = ema_env.simulate_batch("full", duration, command, load, **kwargs)

    ema_env.simulate_batch("full", 2.0 / OUTPUT_RATE_HZ, command[:2, :3], load[:2, :3],
                           **{k: (v[:2] if isinstance(v, list) else v) for k, v in kwargs.items()})  # warm-up
    paths["simulate_batch_1khz"] = best_of(run, cfg.repeats, lambda: holder.pop("traj", None))  # free, untimed
    paths["simulate_batch_1khz"]["n_diverged"] = int(np.sum(holder["traj"].diverged))
    paths["simulate_batch_1khz"]["output_bytes"] = int(holder["traj"].channels.nbytes)
    x_final = holder["traj"]["x_surface_m"][:, -1]
    holder.clear()
    paths = {k: _rates(v, n, duration, dt_s) for k, v in paths.items()}
    for v in paths.values():
        v["target_met"] = v["scenario_steps_per_s"] >= TARGET_BATCH_SCENARIO_STEPS_PER_S
    return {
        "level": "full", "n_scenarios": n, "duration_s": duration, "dt_s": dt_s,
        "variation": BATCH_VARIATION,
        "final_x_surface_m_range": [float(np.min(x_final)), float(np.max(x_final))],
        "paths": paths,
        "target_scenario_steps_per_s": TARGET_BATCH_SCENARIO_STEPS_PER_S,
    }


# ---------------------------------------------------------------------------------------------------------
# 3. the same kernel code in the Python interpreter


def window_rate(window_s: float, dt_s: float, repeats: int) -> dict:
    """Scenario 1 advanced to `PYTHON_WINDOW_START_S` (untimed), then ``window_s`` of it timed, restarting
    from that state for each repetition. Runs compiled or interpreted, as numba is configured."""
    scen = paper_scenario()
    interval_s = min(LONG_INTERVAL_S, window_s)
    command, load, extra = _held_inputs([scen], PYTHON_WINDOW_START_S + window_s, interval_s)
    substeps = _substeps(interval_s, dt_s)
    k0 = round(PYTHON_WINDOW_START_S / interval_s)
    plant = _plant([scen], dt_s)
    plant.advance_t(command[:k0 + 1], load[:k0 + 1], extra[:k0 + 1], substeps)
    saved_state, saved_status = plant.state.copy(), plant.status.copy()

    def setup() -> None:
        plant.state[...] = saved_state
        plant.status[...] = saved_status

    win = slice(k0, None)
    cmd_w, load_w, extra_w = (np.ascontiguousarray(a[win]) for a in (command, load, extra))
    timing = best_of(lambda: plant.advance_t(cmd_w, load_w, extra_w, substeps), repeats, setup)
    steps = round(window_s / dt_s)
    timing.update({"window_start_s": PYTHON_WINDOW_START_S, "window_s": window_s, "steps": steps,
                   "steps_per_s": steps / timing["wall_s"],
                   "x_surface_end_m": float(plant.state[2, 0]),
                   "integrated_state_end": plant.state[:N_INTEGRATED, 0].tolist(),
                   "jit_disabled": bool(numba.config.DISABLE_JIT)})
    return timing


def measure_python_loop(cfg: Config, dt_s: float, kernel_steps_per_s: float) -> dict:
    """`window_rate` in a subprocess with ``NUMBA_DISABLE_JIT=1``, and compiled in this process."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--python-loop-worker",
           "--window", repr(cfg.python_window_s), "--dt", repr(dt_s), "--repeats", str(cfg.cheap_repeats)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"pure-Python worker failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
    python = json.loads(proc.stdout.strip().splitlines()[-1])
    if not python["jit_disabled"]:
        raise RuntimeError("the pure-Python worker ran with numba's JIT enabled")
    window_rate(cfg.python_window_s, dt_s, 1)                                      # warm-up (compilation)
    compiled = window_rate(cfg.python_window_s, dt_s, max(cfg.cheap_repeats, WINDOW_REPEATS))
    a, b = np.array(python["integrated_state_end"]), np.array(compiled["integrated_state_end"])
    rel_diff = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))
    return {
        "how": "the kernel's Python source run by the interpreter: subprocess with NUMBA_DISABLE_JIT=1, "
               "scenario 1 from its state at the window start, inputs held over 10 ms intervals",
        "python": python,
        "kernel_same_window": compiled,
        "max_relative_state_difference": rel_diff,
        "same_result": bool(rel_diff <= 1e-9),
        "speedup_same_window": compiled["steps_per_s"] / python["steps_per_s"],
        "speedup_vs_single_scenario_run": kernel_steps_per_s / python["steps_per_s"],
    }


# ---------------------------------------------------------------------------------------------------------
# 4. solve_ivp at equal accuracy


def _atol(rtol: float) -> np.ndarray:
    """Absolute tolerances for ``rtol``: rtol × each state's scale (`DEFAULT_ATOL` is 1e-12 × the scale)."""
    return DEFAULT_ATOL * (rtol / 1.0e-12)


def _lsoda_intervals(params: ema_env.EMAParams, mission: StepMission, duration_s: float, rtol: float
                     ) -> np.ndarray:
    """`solve_basic_reference` with LSODA: one `solve_ivp` call per 1 ms output interval."""
    return solve_basic_reference(params, duration_s, mission.command, mission.load, OUTPUT_RATE_HZ,
                                 method="LSODA", rtol=rtol, atol=_atol(rtol))["x_surface_m"]


def _lsoda_segments(params: ema_env.EMAParams, mission: StepMission, duration_s: float, rtol: float
                    ) -> np.ndarray:
    """Held inputs, one `solve_ivp` call per stretch of the output grid over which they do not change."""
    model = BasicModel(params)
    t_s = np.arange(round(duration_s * OUTPUT_RATE_HZ) + 1) / OUTPUT_RATE_HZ
    command, load = mission.command(t_s), mission.load(t_s)
    changes = np.flatnonzero((np.diff(command[:-1]) != 0.0) | (np.diff(load[:-1]) != 0.0)) + 1
    bounds = [0, *changes.tolist(), t_s.size - 1]
    x = np.zeros(t_s.size)
    y = np.zeros(6)
    atol = _atol(rtol)
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        xc, fex = float(command[a]), float(load[a])
        sol = solve_ivp(lambda t, yy, xc=xc, fex=fex: model.rhs(yy, xc, fex), (t_s[a], t_s[b]), y,
                        method="LSODA", rtol=rtol, atol=atol, jac=lambda t, yy, xc=xc: model.jac(yy, xc),
                        t_eval=t_s[a:b + 1])
        if not sol.success:
            raise RuntimeError(f"LSODA failed on [{t_s[a]}, {t_s[b]}] s: {sol.message}")
        x[a:b + 1] = sol.y[2]
        y = sol.y[:, -1].copy()
    return x


def _lsoda_whole(params: ema_env.EMAParams, mission: StepMission, duration_s: float, rtol: float
                 ) -> np.ndarray:
    """One `solve_ivp` call over the horizon, inputs as scalar functions of t, ``max_step`` half the
    shortest time between input changes so that no step jumps over one unseen."""
    model = BasicModel(params)
    t_s = np.arange(round(duration_s * OUTPUT_RATE_HZ) + 1) / OUTPUT_RATE_HZ
    events = sorted({0.0, duration_s, *(t for t in (mission.command_time_s, mission.load_time_s)
                                         if 0.0 < t < duration_s)})
    max_step = 0.5 * min(b - a for a, b in zip(events[:-1], events[1:], strict=True) if b > a)
    sol = solve_ivp(lambda t, y: model.rhs(y, mission.command_scalar(t), mission.load_scalar(t)),
                    (0.0, duration_s), np.zeros(6), method="LSODA", rtol=rtol, atol=_atol(rtol),
                    jac=lambda t, y: model.jac(y, mission.command_scalar(t)), t_eval=t_s, max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"LSODA failed: {sol.message}")
    return sol.y[2]


LSODA_VARIANTS: dict[str, tuple[str, Callable[..., np.ndarray]]] = {
    "interval_by_interval": ("held inputs, one solve_ivp call per 1 ms output interval "
                             "(ema_env.reference.solve_basic_reference, method LSODA)", _lsoda_intervals),
    "segments_between_input_changes": ("held inputs, one solve_ivp call per stretch of constant inputs",
                                       _lsoda_segments),
    "whole_horizon": ("one solve_ivp call, inputs as functions of t, max_step = half the shortest time "
                      "between input changes", _lsoda_whole),
}


def measure_solve_ivp(cfg: Config) -> dict:
    """Basic level, paper mission: kernel at its default step vs LSODA at the loosest tolerance that is as
    accurate, both against Radau at rtol `REFERENCE_RTOL`."""
    params = ema_env.EMAParams.paper()
    mission, duration = PAPER_MISSION, cfg.ivp_duration_s
    t0 = time.perf_counter()
    ref = solve_basic_reference(params, duration, mission.command, mission.load, OUTPUT_RATE_HZ,
                                method="Radau", rtol=REFERENCE_RTOL)
    ref_wall = time.perf_counter() - t0
    x_ref = ref["x_surface_m"]
    err = lambda x: float(np.max(np.abs(np.asarray(x) - x_ref)))  # noqa: E731

    def kernel(dt_s: float | None = None) -> ema_env.Trajectory:
        return ema_env.simulate(level="basic", duration_s=duration, position_command_m=mission.command,
                                external_force_n=mission.load, params=params, output_rate_hz=OUTPUT_RATE_HZ,
                                dt_s=dt_s)

    fine_dt = 1.0 / OUTPUT_RATE_HZ / 1024
    fine_err = err(kernel(fine_dt)["x_surface_m"])
    traj = kernel()
    kernel_err = err(traj["x_surface_m"])
    kernel_timing = best_of(kernel, cfg.repeats)
    kernel_timing["max_error_x_surface_m"] = kernel_err
    kernel_timing["dt_s"] = traj.dt_s
    kernel_timing["how"] = "ema_env.simulate at 1 kHz output (all channels), inputs evaluated on the grid"
    # the integration alone: same steps and 1 ms intervals, no channels, no Python set-up
    plant = BatchPlant("basic", params, [[]], 20.0, traj.dt_s)
    state0 = plant.state.copy()
    t_grid = traj.t_s
    held = [np.ascontiguousarray(a[:, None]) for a in (mission.command(t_grid), mission.load(t_grid),
                                                        np.zeros(t_grid.size))]
    substeps = _substeps(1.0 / OUTPUT_RATE_HZ, traj.dt_s)
    integration = best_of(lambda: plant.advance_t(*held, substeps), cfg.repeats,
                          lambda: plant.state.__setitem__(Ellipsis, state0))
    integration["how"] = "BatchPlant.advance_t over the same 1 ms intervals, no output channels"
    integration["max_error_x_surface_m_at_end"] = abs(float(plant.state[2, 0]) - float(x_ref[-1]))

    # kernel error at each candidate step (one run each; a blow-up counts as not accurate)
    kernel_dt_errors: dict[float, float] = {}
    for dt_s in KERNEL_DTS_S:
        try:
            e = err(kernel(dt_s)["x_surface_m"])
        except Exception:  # noqa: BLE001  (diverged or refused: not a candidate)
            e = float("inf")
        kernel_dt_errors[dt_s] = e if math.isfinite(e) else float("inf")
    targets = [kernel_err if t is None else t for t in ACCURACY_TARGETS_M]
    tightest = min(targets)

    # one tolerance sweep per LSODA variant, loosest first, down to the tightest target
    sweeps: dict[str, list[dict]] = {}
    for name, (_how, solve) in LSODA_VARIANTS.items():
        sweep = []
        for rtol in LSODA_RTOLS:
            t0 = time.perf_counter()
            e = err(solve(params, mission, duration, rtol))
            sweep.append({"rtol": rtol, "max_error_x_surface_m": e, "wall_s": time.perf_counter() - t0})
            if e <= tightest:
                break
        sweeps[name] = sweep
    lsoda_timings: dict[tuple[str, float], dict] = {}

    def lsoda_timing(name: str, rtol: float) -> dict:
        if (name, rtol) not in lsoda_timings:
            solve = LSODA_VARIANTS[name][1]
            lsoda_timings[name, rtol] = best_of(lambda: solve(params, mission, duration, rtol), cfg.repeats)
        return lsoda_timings[name, rtol]

    def lsoda_choice(name: str, target: float) -> tuple[dict, bool]:
        """First (loosest) sweep entry within ``target``, or the tightest tried."""
        for entry in sweeps[name]:
            if entry["max_error_x_surface_m"] <= target:
                return entry, True
        return sweeps[name][-1], False

    variants = {}
    for name, (how, _solve) in LSODA_VARIANTS.items():
        entry, ok = lsoda_choice(name, kernel_err)
        rtol = entry["rtol"]
        timing = dict(lsoda_timing(name, rtol))
        timing.update({"how": how, "rtol": rtol, "atol": _atol(rtol).tolist(), "equal_accuracy": ok,
                       "max_error_x_surface_m": entry["max_error_x_surface_m"], "sweep": sweeps[name],
                       "ratio_to_kernel": timing["wall_s"] / kernel_timing["wall_s"],
                       "ratio_to_kernel_integration_only": timing["wall_s"] / integration["wall_s"]})
        variants[name] = timing
    fastest = min(variants, key=lambda k: variants[k]["wall_s"])
    ratio = variants[fastest]["ratio_to_kernel"]

    # equal accuracy at several levels: largest kernel dt within the target vs loosest LSODA rtol within it
    kernel_timings: dict[float, dict] = {traj.dt_s: kernel_timing}
    levels = []
    for spec, target in zip(ACCURACY_TARGETS_M, targets, strict=True):
        fits = [dt for dt in KERNEL_DTS_S if kernel_dt_errors[dt] <= target]
        k_dt = max(fits) if fits else min(KERNEL_DTS_S)
        if k_dt not in kernel_timings:
            kernel_timings[k_dt] = best_of(lambda dt_s=k_dt: kernel(dt_s), cfg.repeats)
        kt = kernel_timings[k_dt]
        per_variant = {}
        for name in LSODA_VARIANTS:
            entry, ok = lsoda_choice(name, target)
            lt = lsoda_timing(name, entry["rtol"])
            per_variant[name] = {"rtol": entry["rtol"], "max_error_x_surface_m": entry["max_error_x_surface_m"],
                                 "meets_target": ok, "wall_s": lt["wall_s"], "cpu_s": lt["cpu_s"],
                                 "cpu_share": lt["cpu_share"], "all_wall_s": lt["all_wall_s"]}
        ok_names = [n for n, v in per_variant.items() if v["meets_target"]] or list(per_variant)
        best = min(ok_names, key=lambda n: per_variant[n]["wall_s"])
        lv = per_variant[best]
        lvl_ratio = lv["wall_s"] / kt["wall_s"]
        lvl_ratio_cpu = lv["cpu_s"] / kt["cpu_s"] if kt["cpu_s"] > 0 else float("nan")
        kernel_ok = bool(fits)
        levels.append({
            "name": "default_dt_error" if spec is None else f"{spec:.0e}_m",
            "target_max_error_x_surface_m": target,
            "target_is_default_dt_error": spec is None,
            "kernel": {"dt_s": k_dt, "max_error_x_surface_m": kernel_dt_errors[k_dt], "meets_target": kernel_ok,
                       "wall_s": kt["wall_s"], "cpu_s": kt["cpu_s"], "cpu_share": kt["cpu_share"],
                       "all_wall_s": kt["all_wall_s"]},
            "lsoda": per_variant,
            "fastest_lsoda": best,
            "ratio": lvl_ratio,
            "ratio_cpu_time": lvl_ratio_cpu,
            "target_ratio": TARGET_SOLVE_IVP_RATIO,
            "target_met": bool(lvl_ratio >= TARGET_SOLVE_IVP_RATIO and kernel_ok and lv["meets_target"]),
        })
    return {
        "level": "basic", "duration_s": duration, "mission": asdict(mission), "output_rate_hz": OUTPUT_RATE_HZ,
        "error_measure": "max over the 1 kHz output grid of |x_surface - x_surface of the reference|",
        "reference": {"method": "Radau", "rtol": REFERENCE_RTOL, "atol": DEFAULT_ATOL.tolist(),
                      "wall_s": ref_wall, "n_rhs": int(ref["n_rhs"]),
                      "kernel_at_dt_s": fine_dt, "kernel_fine_error_x_surface_m": fine_err},
        "note": "both input steps fall on the output grid, so held inputs and inputs as functions of t are "
                "the same mission",
        "kernel": kernel_timing,
        "kernel_integration_only": integration,
        "lsoda": variants,
        "fastest_lsoda": fastest,
        "ratio": ratio,
        "target_ratio": TARGET_SOLVE_IVP_RATIO,
        "target_met": bool(ratio >= TARGET_SOLVE_IVP_RATIO and variants[fastest]["equal_accuracy"]),
        "kernel_dts_s": list(KERNEL_DTS_S),
        "kernel_error_by_dt": [{"dt_s": dt, "max_error_x_surface_m": e} for dt, e in kernel_dt_errors.items()],
        "accuracy_levels_how": "per target max position error: the largest kernel dt of kernel_dts_s within it "
                               "(`simulate`, 1 kHz output) against the loosest LSODA rtol of the sweep within "
                               "it, fastest of the three variants; ratio = LSODA wall / kernel wall "
                               "(ratio_cpu_time: the same with CPU times)",
        "accuracy_levels": levels,
    }


# ---------------------------------------------------------------------------------------------------------
# report


def machine_info() -> dict:
    """Platform, CPU, library versions, load and the thread settings of this run."""
    return _machine.machine_info({"numpy": np.__version__, "scipy": scipy.__version__,
                                  "numba": numba.__version__, "ema_env": ema_env.__version__})


def _sources_hash() -> str:
    """`ema_env.numba_cache.SOURCES_HASH`: a hash of all the package's sources and the numba version."""
    from ema_env.numba_cache import SOURCES_HASH

    return SOURCES_HASH


def _si(value: float, unit: str = "") -> str:
    """A number with an SI prefix (k, M, G), 3 significant digits."""
    for factor, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(value) >= factor:
            return f"{value / factor:.3g} {prefix}{unit}".rstrip()
    return f"{value:.3g} {unit}".rstrip()


def _yes(flag: bool) -> str:
    return "yes" if flag else "**no**"


def render_table(result: dict) -> str:
    """The Markdown table of a result (as written to the JSON)."""
    meta, single, batch, py, ivp = (result[k] for k in ("meta", "single_scenario", "batch", "python_loop",
                                                        "solve_ivp"))
    dt_us = meta["dt_s"] * 1e6
    ver = meta.get("versions", meta)
    rows = []
    s_labels = {"kernel_no_output_10ms": "kernel, no output, 10 ms intervals",
                "kernel_no_output_1ms": "kernel, no output, 1 ms intervals",
                "simulate_1khz": "`simulate`, 1 kHz output"}
    for key, label in s_labels.items():
        p = single["paths"][key]
        rows.append((f"1 scenario, full level: {label}",
                     f"{p['simulated_s_per_wall_s']:.0f} simulated s/s ({_si(p['steps_per_s'])} steps/s; "
                     f"{p['simulated_s_per_wall_s'] / p['cpu_share']:.0f} per CPU-s)",
                     f"≥ {TARGET_SINGLE_SIM_S_PER_WALL_S:.0f} simulated s/s", _yes(p["target_met"]),
                     f"{p['cpu_share']:.2f}"))
    b_labels = {"kernel_no_output_10ms": "kernel, no output, 10 ms intervals",
                "kernel_no_output_1ms": "kernel, no output, 1 ms intervals",
                "simulate_batch_1khz": "`simulate_batch`, 1 kHz output"}
    for key, label in b_labels.items():
        p = batch["paths"][key]
        rows.append((f"{batch['n_scenarios']} scenarios, full level: {label}",
                     f"{_si(p['scenario_steps_per_s'])} scenario-steps/s ({_si(p['scenario_steps_per_cpu_s'])} "
                     "per CPU-s)",
                     f"≥ {_si(TARGET_BATCH_SCENARIO_STEPS_PER_S)}/s", _yes(p["target_met"]),
                     f"{p['cpu_share']:.2f}"))
    rows.append(("same kernel code, pure Python (`NUMBA_DISABLE_JIT=1`), 1 scenario",
                 f"{_si(py['python']['steps_per_s'])} steps/s; kernel {py['speedup_same_window']:.0f}× faster "
                 f"on the same window ({py['speedup_vs_single_scenario_run']:.0f}× at the 10 ms run's rate)",
                 "—", "—", f"{py['python']['cpu_share']:.2f}"))
    k = ivp["kernel"]
    rows.append((f"basic level, {ivp['duration_s']:g} s: kernel (`simulate`, dt {k['dt_s'] * 1e6:g} µs)",
                 f"{k['wall_s'] * 1e3:.3g} ms, max position error {k['max_error_x_surface_m']:.2g} m "
                 f"(integration alone: {ivp['kernel_integration_only']['wall_s'] * 1e3:.3g} ms)",
                 "—", "—", f"{k['cpu_share']:.2f}"))
    for name, v in ivp["lsoda"].items():
        met = "—" if name != ivp["fastest_lsoda"] else _yes(ivp["target_met"])
        rows.append((f"basic level: LSODA, {name.replace('_', ' ')} (rtol {v['rtol']:.1e})",
                     f"{v['wall_s'] * 1e3:.3g} ms, error {v['max_error_x_surface_m']:.2g} m: "
                     f"kernel {v['ratio_to_kernel']:.1f}× faster",
                     f"≥ {TARGET_SOLVE_IVP_RATIO:.0f}× (fastest LSODA)" if name == ivp["fastest_lsoda"] else "—",
                     met, f"{v['cpu_share']:.2f}"))
    for lv in ivp.get("accuracy_levels", []):
        kk, name = lv["kernel"], lv["fastest_lsoda"]
        lo = lv["lsoda"][name]
        what = ("the default-dt error" if lv["target_is_default_dt_error"] else "")
        rows.append((f"basic level, max position error ≤ {lv['target_max_error_x_surface_m']:.2g} m"
                     f"{' (' + what + ')' if what else ''}: kernel dt {kk['dt_s'] * 1e6:g} µs vs LSODA, "
                     f"{name.replace('_', ' ')} (rtol {lo['rtol']:.1e})",
                     f"kernel {kk['wall_s'] * 1e3:.3g} ms (error {kk['max_error_x_surface_m']:.2g} m), LSODA "
                     f"{lo['wall_s'] * 1e3:.3g} ms (error {lo['max_error_x_surface_m']:.2g} m): kernel "
                     f"{lv['ratio']:.1f}× faster ({lv['ratio_cpu_time']:.1f}× in CPU time)",
                     f"≥ {TARGET_SOLVE_IVP_RATIO:.0f}×", _yes(lv["target_met"]),
                     f"{kk['cpu_share']:.2f} / {lo['cpu_share']:.2f}"))
    header = ("| Measurement | Result | Target | Met | CPU share |\n"
              "|---|---|---|---|---|")
    body = "\n".join("| " + " | ".join(r) + " |" for r in rows)
    load = meta["load_average_1_5_15_min"]
    load_s = f", load average {load[0]:.2f} at start" if load else ""
    foot = (f"\n\n{meta['cpu_model']}, {meta['logical_cpus']} logical CPUs{load_s}; one thread; "
            f"numba {ver['numba']}, numpy {ver['numpy']}, scipy {ver['scipy']}; RK4 step dt = {dt_us:g} µs; "
            f"best of {meta['repeats']} repetitions (wall clock; {meta['cheap_repeats']} for one scenario); "
            f"{meta['date'][:10]}"
            f"{' (quick run)' if meta['quick'] else ''}. Fastest LSODA variant: {ivp['fastest_lsoda']}, "
            f"ratio {ivp['ratio']:.1f}×."
            + "".join(f" ≤ {lv['target_max_error_x_surface_m']:.2g} m: {lv['ratio']:.1f}× "
                      f"({'met' if lv['target_met'] else 'not met'})."
                      for lv in ivp.get("accuracy_levels", []))
            + (" CPU share of the accuracy-level rows: kernel / LSODA." if ivp.get("accuracy_levels") else ""))
    return header + "\n" + body + foot


# ---------------------------------------------------------------------------------------------------------


def run_all(cfg: Config) -> dict:
    """All four measurements; the JSON-ready result."""
    dt_s = DEFAULT_DT_S
    meta = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "dt_s": dt_s, "repeats": cfg.repeats, "cheap_repeats": cfg.cheap_repeats, "quick": cfg.quick,
            **machine_info(),
            "sources_hash": _sources_hash(),
            "timing": "time.perf_counter, best of the repetitions after a warm-up; cpu_s is time.process_time "
                      "of the same repetition, cpu_share = cpu_s / wall_s"}
    t0 = time.perf_counter()
    stage = lambda name: print(f"[{time.perf_counter() - t0:6.1f} s] {name}", flush=True)  # noqa: E731
    stage("1/4 one scenario")
    single = measure_single(cfg, dt_s)
    stage("2/4 batch")
    batch = measure_batch(cfg, dt_s)
    stage("3/4 pure Python")
    python = measure_python_loop(cfg, dt_s, single["paths"]["kernel_no_output_10ms"]["steps_per_s"])
    stage("4/4 solve_ivp")
    ivp = measure_solve_ivp(cfg)
    stage("done")
    try:
        meta["load_average_end_1_5_15_min"] = list(os.getloadavg())
    except OSError:
        pass
    meta["total_runtime_s"] = time.perf_counter() - t0
    targets = {
        "single_scenario_simulated_s_per_wall_s": {
            "target": TARGET_SINGLE_SIM_S_PER_WALL_S,
            **{k: {"value": v["simulated_s_per_wall_s"], "met": v["target_met"]}
               for k, v in single["paths"].items()}},
        "batch_scenario_steps_per_s": {
            "target": TARGET_BATCH_SCENARIO_STEPS_PER_S,
            **{k: {"value": v["scenario_steps_per_s"], "met": v["target_met"]} for k, v in batch["paths"].items()}},
        "solve_ivp_ratio": {"target": TARGET_SOLVE_IVP_RATIO, "value": ivp["ratio"],
                            "lsoda_variant": ivp["fastest_lsoda"], "met": ivp["target_met"],
                            "by_accuracy": {lv["name"]: {"target_max_error_x_surface_m":
                                                         lv["target_max_error_x_surface_m"],
                                                         "kernel_dt_s": lv["kernel"]["dt_s"],
                                                         "lsoda_variant": lv["fastest_lsoda"],
                                                         "lsoda_rtol": lv["lsoda"][lv["fastest_lsoda"]]["rtol"],
                                                         "value": lv["ratio"], "value_cpu_time": lv["ratio_cpu_time"],
                                                         "met": lv["target_met"]}
                                            for lv in ivp.get("accuracy_levels", [])}},
    }
    return {"meta": meta, "targets": targets, "single_scenario": single, "batch": batch, "python_loop": python,
            "solve_ivp": ivp}


def _json_default(value: object) -> object:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {value!r}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a smoke test")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"JSON output (default {DEFAULT_OUT})")
    parser.add_argument("--table", type=Path, metavar="JSON",
                        help="print the Markdown table of a JSON written earlier, and measure nothing")
    parser.add_argument("--python-loop-worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--window", type=float, default=0.03, help=argparse.SUPPRESS)
    parser.add_argument("--dt", type=float, default=DEFAULT_DT_S, help=argparse.SUPPRESS)
    parser.add_argument("--repeats", type=int, default=5, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.table is not None:
        print(render_table(json.loads(args.table.read_text())))
        return 0
    if args.python_loop_worker:
        print(json.dumps(window_rate(args.window, args.dt, args.repeats), default=_json_default))
        return 0
    cfg = Config.smoke() if args.quick else Config.full()
    result = run_all(cfg)
    _machine.write_result(result, args.out, render_table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
