"""Public simulation API: `simulate` for one scenario, `simulate_batch` for many, `BatchPlant` to step.

All three drive the one compiled kernel (`ema_env.kernel.ADVANCE`, one entry per level). Inputs are given
on the output grid t_k = k / output_rate_hz (callables are evaluated there) and held over each output
interval, which the kernel splits into fixed RK4 steps of at most `DEFAULT_DT_S`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence, Union

import numpy as np

from ema_env.faults import Fault, pack_faults
from ema_env.kernel import ADVANCE, CHANNELS, N_CHANNELS, N_STATES, work_arrays
from ema_env.kernel.layout import S_CONNECTED, S_STEPS, S_TEMP, S_X0
from ema_env.levels import Level, get_level
from ema_env.params import N_PARAMS, P_X0, EMAParams, pack_params

__all__ = ["simulate", "simulate_batch", "Trajectory", "BatchTrajectory", "BatchPlant", "SimulationDiverged",
           "DEFAULT_DT_S", "ENERGY_KEYS"]

#: Largest integration step [s], from the convergence study in ``benchmarks/convergence.py``.
DEFAULT_DT_S = 1.0e-4

#: Keys of the energy balance, all in joules over the whole run.
ENERGY_KEYS = ("motor_work_j", "external_work_j", "compliance_modulation_j", "friction_loss_j",
               "damping_loss_j", "end_stop_loss_j", "kinetic_change_j", "spring_change_j", "balance_residual_j")

Signal = Union[float, Callable[[np.ndarray], np.ndarray], Sequence[float], np.ndarray]


class SimulationDiverged(FloatingPointError):
    """The integration produced a non-finite or absurd state (see `ema_env.kernel.layout`)."""


def _check_real(name: str, value: object, low: float | None = None, high: float | None = None,
                strict_low: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if low is not None and (value <= low if strict_low else value < low):
        raise ValueError(f"{name} must be {'>' if strict_low else '>='} {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value!r}")
    return value


def _grid(duration_s: float, output_rate_hz: float, dt_s: float | None) -> tuple[np.ndarray, int, float]:
    duration_s = _check_real("duration_s", duration_s, 0.0, strict_low=True)
    output_rate_hz = _check_real("output_rate_hz", output_rate_hz, 0.0, strict_low=True)
    n_intervals = round(duration_s * output_rate_hz)
    if n_intervals < 1 or abs(n_intervals - duration_s * output_rate_hz) > 1e-6 * max(1, n_intervals):
        raise ValueError(f"duration_s * output_rate_hz must be a whole number >= 1, got "
                         f"{duration_s} s * {output_rate_hz} Hz")
    interval_s = 1.0 / output_rate_hz
    if dt_s is None:
        substeps = max(1, math.ceil(interval_s / DEFAULT_DT_S - 1e-9))
    else:
        dt_s = _check_real("dt_s", dt_s, 0.0, strict_low=True)
        substeps = round(interval_s / dt_s)
        if substeps < 1 or abs(substeps * dt_s - interval_s) > 1e-9 * interval_s:
            raise ValueError(f"dt_s must divide the output interval 1/output_rate_hz = {interval_s} s, "
                             f"got {dt_s}")
    t_s = np.arange(n_intervals + 1) / output_rate_hz
    return t_s, substeps, interval_s / substeps


def _signal_on_grid(name: str, value: Signal, t_s: np.ndarray) -> np.ndarray:
    """Evaluate a scalar, callable or array signal on the output grid; finite values only."""
    if callable(value):
        try:
            arr = np.asarray(value(t_s), dtype=float)
        except Exception:  # a callable written for scalar times: evaluate it sample by sample
            try:
                arr = np.array([float(value(float(t))) for t in t_s])
            except Exception as err:
                raise ValueError(f"{name}: the callable failed on the time grid: {err!r}") from err
        if arr.ndim == 0:
            arr = np.full(t_s.shape, float(arr))
        elif arr.shape != t_s.shape:
            raise ValueError(f"{name}: the callable returned shape {arr.shape} for times of shape {t_s.shape}")
    elif np.ndim(value) == 0:
        arr = np.full(t_s.shape, _check_real(name, value))
    else:
        arr = np.asarray(value, dtype=float)
        if arr.shape != t_s.shape:
            raise ValueError(f"{name}: an array must have one value per output sample, shape {t_s.shape}, "
                             f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmin(np.isfinite(arr)))
        raise ValueError(f"{name} must be finite, got {arr[bad]!r} at t = {t_s[bad]} s")
    return arr


def _batch_signal(name: str, value: Signal | Sequence[Signal], t_s: np.ndarray, n: int | None) -> list:
    """A per-scenario list of signals from a batch argument (2-D array, sequence, or one shared signal)."""
    if isinstance(value, np.ndarray) and value.ndim == 2:
        return [_signal_on_grid(f"{name}[{i}]", row, t_s) for i, row in enumerate(value)]
    if isinstance(value, (list, tuple)) and len(value) > 0 and (
            callable(value[0]) or np.ndim(value[0]) > 0 or len(value) != len(t_s)):
        return [_signal_on_grid(f"{name}[{i}]", v, t_s) for i, v in enumerate(value)]
    return [_signal_on_grid(name, value, t_s)] * (n or 1)


def _broadcast(name: str, items: list, n: int) -> list:
    if len(items) == n:
        return items
    if len(items) == 1:
        return items * n
    raise ValueError(f"{name} has {len(items)} scenarios where the batch has {n}")


class BatchPlant:
    """The EMA at one level over a batch of scenarios, advanced interval by interval on the kernel.

    Used by `simulate_batch` and by the environments. Scenario i has its own parameters, faults,
    ambient temperature and torque mode (``replace_cascade``: the external torque replaces the cascade's
    reference instead of adding to it).
    """

    def __init__(self, level: str | Level, params: EMAParams | Sequence[EMAParams],
                 faults: Sequence[Sequence[Fault]], ambient_temperature_degc: float | Sequence[float],
                 dt_s: float, replace_cascade: bool | Sequence[bool] = False,
                 initial_temperature_degc: float | Sequence[float] | None = None) -> None:
        self.level = level if isinstance(level, Level) else get_level(level)
        n = len(faults)
        if n < 1:
            raise ValueError("faults: one (possibly empty) list of faults per scenario is needed")
        if not self.level.faults and any(len(f) for f in faults):
            raise ValueError(f"faults are injected only at level 'full', got faults at level "
                             f"{self.level.name!r}")
        plist = [params] * n if isinstance(params, EMAParams) else list(params)
        if len(plist) != n or not all(isinstance(p, EMAParams) for p in plist):
            raise ValueError(f"params must be one EMAParams or one per scenario ({n}), got {params!r}")
        self.n = n
        self.dt_s = _check_real("dt_s", dt_s, 0.0, strict_low=True)
        # scenario-last (structure of arrays) layout of the kernel
        self.params = np.ascontiguousarray(np.stack([pack_params(p) for p in plist], axis=1))
        assert self.params.shape == (N_PARAMS, n)
        self.faults = np.ascontiguousarray(np.stack([pack_faults(f) for f in faults], axis=1))
        amb = np.broadcast_to(np.asarray(ambient_temperature_degc, dtype=float), (n,)).copy()
        for i, a in enumerate(amb):
            _check_real(f"ambient_temperature_degc[{i}]", a, -100.0, 200.0)
        self.ambient_degc = amb
        self.replace_cascade = np.broadcast_to(np.asarray(replace_cascade, dtype=bool), (n,)).copy()
        init = amb.copy() if initial_temperature_degc is None else np.broadcast_to(
            np.asarray(initial_temperature_degc, dtype=float), (n,)).copy()
        for i, a in enumerate(init):
            _check_real(f"initial_temperature_degc[{i}]", a, -100.0, 200.0)
        self.state = np.zeros((N_STATES, n))
        self._backup, self._x0_thermal, self._mu = work_arrays(n)
        self.status = np.full(n, -1, dtype=np.int64)
        self._initial_temperature_degc = init
        self._no_out = np.empty((n, N_CHANNELS, 0))
        self._rest(np.arange(n))

    def _rest(self, idx: np.ndarray) -> None:
        self.state[:, idx] = 0.0
        self.state[S_TEMP, idx] = self._initial_temperature_degc[idx]
        self.state[S_X0, idx] = self.params[P_X0, idx]
        self.state[S_CONNECTED, idx] = 1.0
        self.status[idx] = -1

    @property
    def time_s(self) -> np.ndarray:
        """Simulated time of each scenario [s]."""
        return self.state[S_STEPS] * self.dt_s

    def reset_scenarios(self, indices: Sequence[int] | np.ndarray, params: Sequence[EMAParams] | None = None,
                        faults: Sequence[Sequence[Fault]] | None = None,
                        ambient_temperature_degc: Sequence[float] | None = None,
                        initial_temperature_degc: Sequence[float] | None = None,
                        replace_cascade: Sequence[bool] | None = None) -> None:
        """Put the scenarios ``indices`` back at rest at t = 0, optionally with new conditions (one entry
        per index); the others are untouched. Used for the autoreset of vector environments."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n):
            raise ValueError(f"indices must be in [0, {self.n}), got {idx.tolist()}")
        for name, seq in (("params", params), ("faults", faults), ("ambient_temperature_degc",
                          ambient_temperature_degc), ("initial_temperature_degc", initial_temperature_degc),
                          ("replace_cascade", replace_cascade)):
            if seq is not None and len(seq) != idx.size:
                raise ValueError(f"{name} must have one entry per reset index ({idx.size}), got {len(seq)}")
        if faults is not None and not self.level.faults and any(len(f) for f in faults):
            raise ValueError(f"faults are injected only at level 'full', got faults at level {self.level.name!r}")
        for j, i in enumerate(idx):
            if params is not None:
                if not isinstance(params[j], EMAParams):
                    raise ValueError(f"params[{j}] must be an EMAParams, got {params[j]!r}")
                self.params[:, i] = pack_params(params[j])
            if faults is not None:
                self.faults[:, i] = pack_faults(faults[j])
            if ambient_temperature_degc is not None:
                self.ambient_degc[i] = _check_real(f"ambient_temperature_degc[{j}]", ambient_temperature_degc[j],
                                                   -100.0, 200.0)
                self._initial_temperature_degc[i] = self.ambient_degc[i]
            if initial_temperature_degc is not None:
                self._initial_temperature_degc[i] = _check_real(f"initial_temperature_degc[{j}]",
                                                                initial_temperature_degc[j], -100.0, 200.0)
            if replace_cascade is not None:
                self.replace_cascade[i] = bool(replace_cascade[j])
        self._rest(idx)

    @property
    def entry(self):
        """The compiled kernel entry of the plant's level (`ema_env.kernel.ADVANCE`)."""
        return ADVANCE[self.level.name]

    def record(self, command_m: np.ndarray, external_n: np.ndarray, extra_torque_nm: np.ndarray,
               out: np.ndarray, k: int) -> None:
        """Write the channels of the current states into ``out[:, :, k]`` (inputs: one value per scenario)."""
        row = lambda a: np.ascontiguousarray(a, dtype=float).reshape(1, self.n)  # noqa: E731
        self.entry(self.params, self.faults, self.state, row(command_m), row(external_n), row(extra_torque_nm),
                   self.replace_cascade, self.ambient_degc, self.dt_s, 1, out, k, self.status, self._backup,
                   self._x0_thermal, self._mu, True)

    def advance(self, command_m: np.ndarray, external_n: np.ndarray, extra_torque_nm: np.ndarray,
                substeps: int, out: np.ndarray | None = None, k_out: int = 0) -> None:
        """Advance all scenarios over ``command_m.shape[1] - 1`` intervals of ``substeps`` steps each.

        Inputs have shape (n, n_intervals + 1); channels at the end of interval k go to
        ``out[:, :, k_out + k + 1]`` when ``out`` (n, N_CHANNELS, n_samples) is given.
        """
        self.advance_t(np.ascontiguousarray(np.asarray(command_m, dtype=float).T),
                       np.ascontiguousarray(np.asarray(external_n, dtype=float).T),
                       np.ascontiguousarray(np.asarray(extra_torque_nm, dtype=float).T), substeps, out, k_out)

    def advance_t(self, command_m: np.ndarray, external_n: np.ndarray, extra_torque_nm: np.ndarray,
                  substeps: int, out: np.ndarray | None = None, k_out: int = 0) -> None:
        """`advance` with time-major, C-contiguous float64 inputs of shape (n_intervals + 1, n): no copy."""
        self.entry(self.params, self.faults, self.state, command_m, external_n, extra_torque_nm, self.replace_cascade,
                   self.ambient_degc, self.dt_s, substeps, self._no_out if out is None else out, k_out, self.status,
                   self._backup, self._x0_thermal, self._mu, False)


@dataclass
class BatchTrajectory:
    """Trajectories of a batch: ``traj[name]`` is an (n_scenarios, n_samples) array in SI units."""

    t_s: np.ndarray
    channels: np.ndarray                     # (n, N_CHANNELS, n_samples)
    level: str
    dt_s: float
    diverged_at_s: np.ndarray                # (n,): time of blow-up, NaN where none happened
    energy: Mapping[str, np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        ch = self.channels
        get = lambda name: ch[:, CHANNELS.index(name), :]  # noqa: E731
        e: dict[str, np.ndarray] = {
            "motor_work_j": get("motor_work_j")[:, -1] - get("motor_work_j")[:, 0],
            "external_work_j": get("external_work_j")[:, -1] - get("external_work_j")[:, 0],
            "compliance_modulation_j": get("compliance_modulation_j")[:, -1] - get("compliance_modulation_j")[:, 0],
            "friction_loss_j": get("friction_loss_j")[:, -1] - get("friction_loss_j")[:, 0],
            "damping_loss_j": get("damping_loss_j")[:, -1] - get("damping_loss_j")[:, 0],
            "end_stop_loss_j": get("end_stop_loss_j")[:, -1] - get("end_stop_loss_j")[:, 0],
            "kinetic_change_j": get("kinetic_energy_j")[:, -1] - get("kinetic_energy_j")[:, 0],
            "spring_change_j": get("spring_energy_j")[:, -1] - get("spring_energy_j")[:, 0],
        }
        e["balance_residual_j"] = (e["motor_work_j"] + e["external_work_j"] + e["compliance_modulation_j"]
                                   - e["friction_loss_j"] - e["damping_loss_j"] - e["end_stop_loss_j"]
                                   - e["kinetic_change_j"] - e["spring_change_j"])
        self.energy = e

    @property
    def n_scenarios(self) -> int:
        return self.channels.shape[0]

    @property
    def diverged(self) -> np.ndarray:
        """Mask of the scenarios that blew up."""
        return ~np.isnan(self.diverged_at_s)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t_s":
            return np.broadcast_to(self.t_s, (self.n_scenarios, self.t_s.size))
        try:
            return self.channels[:, CHANNELS.index(name), :]
        except ValueError:
            raise KeyError(f"unknown channel {name!r}; channels: {', '.join(CHANNELS)}") from None

    def scenario(self, i: int) -> Trajectory:
        """The trajectory of scenario ``i``."""
        return Trajectory(self.t_s, self.channels[i], self.level, self.dt_s,
                          {k: float(v[i]) for k, v in self.energy.items()})


@dataclass
class Trajectory:
    """One scenario's trajectory: ``traj.t_s``, ``traj[name]`` (SI arrays) and ``traj.energy`` [J]."""

    t_s: np.ndarray
    channels: np.ndarray                     # (N_CHANNELS, n_samples)
    level: str
    dt_s: float
    energy: Mapping[str, float]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t_s":
            return self.t_s
        try:
            return self.channels[CHANNELS.index(name)]
        except ValueError:
            raise KeyError(f"unknown channel {name!r}; channels: {', '.join(CHANNELS)}") from None

    @property
    def channel_names(self) -> tuple[str, ...]:
        return CHANNELS

    def as_dict(self) -> dict[str, np.ndarray]:
        """All channels, with ``t_s``, as a dict of 1-D arrays."""
        return {"t_s": self.t_s, **{name: self.channels[c] for c, name in enumerate(CHANNELS)}}


def simulate_batch(level: str = "advanced", duration_s: float = 2.0,
                   position_command_m: Signal | Sequence[Signal] = 0.0,
                   external_force_n: Signal | Sequence[Signal] = 0.0,
                   faults: Sequence[Sequence[Fault]] | None = None,
                   params: EMAParams | Sequence[EMAParams] | None = None,
                   ambient_temperature_degc: float | Sequence[float] = 20.0,
                   output_rate_hz: float = 1000.0, dt_s: float | None = None,
                   n_scenarios: int | None = None, on_blowup: str = "raise") -> BatchTrajectory:
    """Simulate many scenarios at once on the compiled kernel.

    Each of ``position_command_m`` [m], ``external_force_n`` [N, opposing extension], ``faults``,
    ``params`` and ``ambient_temperature_degc`` [°C] is either shared by all scenarios or given per
    scenario (a sequence, or a 2-D array of shape (n, n_samples) for signals). ``on_blowup`` is
    ``"raise"`` (`SimulationDiverged`) or ``"flag"`` (see `BatchTrajectory.diverged_at_s`).
    """
    lv = get_level(level)
    if on_blowup not in ("raise", "flag"):
        raise ValueError(f"on_blowup must be 'raise' or 'flag', got {on_blowup!r}")
    t_s, substeps, dt = _grid(duration_s, output_rate_hz, dt_s)
    params = EMAParams.paper() if params is None else params
    if not isinstance(params, (EMAParams, list, tuple)):
        raise ValueError(f"params must be an EMAParams or a list of them (one per scenario), got {params!r}")
    if n_scenarios is not None and (isinstance(n_scenarios, bool) or not isinstance(n_scenarios, int)
                                    or n_scenarios < 1):
        raise ValueError(f"n_scenarios must be an int >= 1, got {n_scenarios!r}")
    cmd = _batch_signal("position_command_m", position_command_m, t_s, n_scenarios)
    ext = _batch_signal("external_force_n", external_force_n, t_s, n_scenarios)
    fl = [[]] if faults is None else list(faults)
    if fl and not all(isinstance(f, (list, tuple)) for f in fl):
        raise ValueError("faults of simulate_batch must be one list of faults per scenario")
    pl = [params] if isinstance(params, EMAParams) else list(params)
    amb = np.atleast_1d(np.asarray(ambient_temperature_degc, dtype=float))
    n = n_scenarios or max(len(cmd), len(ext), len(fl), len(pl), amb.size)
    cmd, ext, fl, pl = (_broadcast(name, x, n) for name, x in
                        (("position_command_m", cmd), ("external_force_n", ext), ("faults", fl),
                         ("params", pl)))
    amb = _broadcast("ambient_temperature_degc", list(amb), n)
    plant = BatchPlant(lv, pl, fl, amb, dt)
    command = np.stack(cmd)
    external = np.stack(ext)
    extra = np.zeros_like(command)
    out = np.empty((n, N_CHANNELS, t_s.size))
    plant.record(command[:, 0], external[:, 0], extra[:, 0], out, 0)
    plant.advance_t(np.ascontiguousarray(command.T), np.ascontiguousarray(external.T),
                    np.ascontiguousarray(extra.T), substeps, out, 0)
    diverged_at = np.where(plant.status >= 0, t_s[np.clip(plant.status, 0, None)], np.nan)
    if on_blowup == "raise" and np.any(plant.status >= 0):
        bad = np.flatnonzero(plant.status >= 0)
        raise SimulationDiverged(
            f"simulation blew up (non-finite or absurd state) in scenario(s) {bad[:10].tolist()} at "
            f"t = {diverged_at[bad[:10]].tolist()} s (level {lv.name!r}, dt_s = {dt}); reduce dt_s or "
            "check the parameters")
    return BatchTrajectory(t_s, out, lv.name, dt, diverged_at)


def simulate(level: str = "advanced", duration_s: float = 2.0, position_command_m: Signal = 0.0,
             external_force_n: Signal = 0.0, faults: Sequence[Fault] = (), params: EMAParams | None = None,
             ambient_temperature_degc: float = 20.0, output_rate_hz: float = 1000.0,
             dt_s: float | None = None) -> Trajectory:
    """Simulate one scenario: the EMA at ``level`` follows ``position_command_m`` [m] under the air load
    ``external_force_n`` [N, opposing extension], with ``faults`` (level "full" only).

    Signals are scalars, callables of the time array [s], or arrays on the output grid
    ``t_k = k / output_rate_hz``, k = 0 … duration_s·output_rate_hz. Raises `SimulationDiverged` on a
    numerical blow-up and ValueError, naming the parameter, on bad input.
    """
    if not isinstance(faults, (list, tuple)):
        raise ValueError(f"faults must be a list of faults, got {faults!r}")
    batch = simulate_batch(level, duration_s, [position_command_m], [external_force_n], [list(faults)],
                           params, ambient_temperature_degc, output_rate_hz, dt_s, n_scenarios=1)
    return batch.scenario(0)
