"""Model-based residual detector: a healthy model of the actuator, run through the project's compiled kernel on
the measured position command, compared with the measured positions, motor speed, torque and housing temperature.

The air load is not measured. The healthy model is driven by an estimate of it made from the measured
transmission deflection and the motor's acceleration (`ResidualGenerator`), so that its positions and speeds
follow the real actuator's under load. Five residual statistics come out of it, one value per sample, causal:

========================= ======= ==========================================================================
statistic                 unit    what it measures
========================= ======= ==========================================================================
``lag_m``                 m       |x_surface of the healthy model − measured x_surface| (5 ms means)
``underspeed_rad_s``      rad/s   how much slower the motor turns than the healthy model's (5 ms means)
``stuck_torque_nm``       N·m     |motor torque| while the motor stands still and the model has moved away
``deflection_m``          m       |x_motor − x_surface| (10 ms means): the healthy nut-screw deflects by
                                  at most F/k_e, a worn one by its free-play on top
``thermal_k``             K       housing temperature minus what the measured losses (motor power less the
                                  power passed through the screw) and the nominal cooling explain (250 ms
                                  means, less the mean of the first 300 ms)
========================= ======= ==========================================================================

Beside them, the excess torque (`ResidualGenerator.excess_torque_nm`, N·m): in steady motion, the motor's
torque beyond the healthy model's in the direction of motion (10 ms means), less the torque of an estimated
load that aids the motion; the friction of a jam building up while the actuator still moves. `Residual` fits
it a threshold like the statistics' and counts it with the stuck torque.

`Residual` alarms when a statistic, sustained over ``persistence_s``, exceeds its threshold, fitted on the
healthy parts of the train and val splits for a target false-alarm rate; `ResidualRaw` uses fixed thresholds
from the sensors' published noise and the nominal parameters. Isolation follows the residual signature
(`isolate`): a deflection beyond any free-play is a free-run, a steady excess deflection is wear, a motor that
lags or stands still with the healthy deflection is a jam, and a thermal excess alone is a cooling loss.
"""

from __future__ import annotations

import math
from typing import Any, Iterator, Sequence

import numpy as np

from ema_env.faults import FAULT_CLASSES, torque_peak_factor
from ema_env.kernel import CHANNELS as KERNEL_CHANNELS
from ema_env.kernel import N_CHANNELS as N_KERNEL_CHANNELS
from ema_env.params import EMAParams
from ema_env.sensors import DEFAULT_NOISE_STD, MEASURED_CHANNELS
from ema_env.simulator import DEFAULT_DT_S, BatchPlant

from .base import N_CLASSES, Detector

__all__ = ["Residual", "ResidualRaw", "ResidualGenerator", "STATISTICS", "isolate", "decide", "healthy_segments",
           "fit_thresholds", "noise_floor", "raw_thresholds"]

#: The residual statistics of `ResidualGenerator`, in the order of its output's last axis.
STATISTICS = ("lag_m", "underspeed_rad_s", "stuck_torque_nm", "deflection_m", "thermal_k")
#: Fault class each statistic points to (`ema_env.faults.FAULT_CLASSES`; the deflection: wear or free-run).
STATISTIC_CLASS = (1, 1, 1, 2, 3)
_JAM, _WEAR, _COOLING, _FREE_RUN = (FAULT_CLASSES.index(c) for c in ("jam", "wear", "cooling_loss", "free_run"))

_POSITION_MEAN_SAMPLES = 5       # means of the fast residuals (5 ms at 1 kHz)
_DEFLECTION_MEAN_SAMPLES = 10    # mean of the deflection (10 ms)
_ACCELERATION_SPACING = 5        # spacing of the motor's second difference (5 ms)
_THERMAL_MEAN_SAMPLES = 250      # mean of the thermal residual (250 ms)
_THERMAL_BASELINE_SAMPLES = 300  # its offset: the mean of the first 300 ms
_SETTLE_SAMPLES = 10             # look-back of the deflection's change (10 ms)
_EXCESS_MEAN_SAMPLES = 10        # mean of the excess torque and spacing of the model's acceleration (10 ms)
_LOOKBACK = _THERMAL_MEAN_SAMPLES + 1


def _real(owner: str, name: str, value: Any, low: float, high: float = math.inf, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(value)) or (value <= low if strict else value < low) or value > high:
        bound = f"{'>' if strict else '>='} {low}" + (f" and <= {high}" if math.isfinite(high) else "")
        raise ValueError(f"{owner}: {name} must be a finite number {bound}, got {value!r}")
    return float(value)


def channel_indices(channels: Sequence[str]) -> np.ndarray:
    """Columns of the measured channels (`ema_env.sensors.MEASURED_CHANNELS` order) in a sample laid out as
    ``channels``; ValueError naming the missing ones."""
    channels = tuple(channels)
    missing = [c for c in MEASURED_CHANNELS if c not in channels]
    if missing:
        raise ValueError(f"channels: missing {', '.join(missing)}; the residual detectors need "
                         f"{', '.join(MEASURED_CHANNELS)}, got {', '.join(channels) or 'none'}")
    return np.array([channels.index(c) for c in MEASURED_CHANNELS])


(_CMD, _X, _XM, _OMEGA, _TREF, _TORQUE, _TEMP, _AMB) = range(len(MEASURED_CHANNELS))


class _History:
    """The last `_LOOKBACK` values of per-scenario series, to evaluate look-back formulas across blocks."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.tails: dict[str, np.ndarray] = {}

    def extend(self, name: str, block: np.ndarray) -> np.ndarray:
        """The series ``name`` over its tail (zeros before the start) then ``block`` (n, m); the tail becomes
        the newest values."""
        tail = self.tails.get(name)
        full = np.concatenate([np.zeros((self.n, _LOOKBACK)) if tail is None else tail, block], axis=1)
        self.tails[name] = full[:, -_LOOKBACK:]
        return full


def _running_mean(cumulative: np.ndarray, k: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` values (fewer at the start) at the global indices ``k`` (m,) of the block
    that ends ``cumulative`` (n, _LOOKBACK + m): a cumulative sum over the tail then the block."""
    m = k.size
    now = cumulative[:, -m:]
    before = cumulative[:, -m - window:cumulative.shape[1] - window]
    return np.where(k >= window, (now - before) / window, now / (k + 1.0))


class ResidualGenerator:
    """The healthy model and the residual statistics of `STATISTICS` for ``n`` scenarios, block by block.

    ``first_samples`` (n, 8): each scenario's first measured sample (`MEASURED_CHANNELS` order, SI), which
    sets the model's ambient and initial housing temperatures; ``sample_period_s`` [s] the time between
    samples; ``params`` the healthy model (nominal by default). `push` takes the next samples and returns
    their statistics; a block of any length gives the same values as one block of the whole episode, bit
    for bit (the kernel advances one output interval per sample either way, the sums run in sample order).
    """

    def __init__(self, first_samples: np.ndarray, sample_period_s: float, params: EMAParams | None = None,
                 stuck_speed_rad_s: float = 1.5, lag_gate_m: float = 2.0e-5, transient_fraction: float = 0.1,
                 steady_torque_fraction: float = 0.1) -> None:
        first = np.asarray(first_samples, dtype=float)
        if first.ndim != 2 or first.shape[1] != len(MEASURED_CHANNELS):
            raise ValueError(f"first_samples must have shape (n, {len(MEASURED_CHANNELS)}), got {first.shape}")
        self.period_s = _real("ResidualGenerator", "sample_period_s", sample_period_s, 0.0, 0.01)
        self.params = EMAParams.paper() if params is None else params
        self.stuck_speed_rad_s = stuck_speed_rad_s
        self.lag_gate_m = lag_gate_m
        self.transient_fraction = transient_fraction
        # steady motion: the model's acceleration needs less than this share of the torque limit for the rotor
        # and the reflected moving mass, J + M·r² (about 560 rad/s² at 0.1)
        p = self.params
        self.steady_acceleration_rad_s2 = steady_torque_fraction * p.controller.torque_limit_nm / (
            p.mpt.rotor_inertia_kg_m2 + p.moving_mass_kg * p.mpt.screw_ratio_m_per_rad ** 2)
        n = first.shape[0]
        self.n = n
        self.substeps = max(1, math.ceil(self.period_s / DEFAULT_DT_S - 1e-9))
        self.plant = BatchPlant("full", self.params, [[] for _ in range(n)], first[:, _AMB], self.period_s
                                / self.substeps, initial_temperature_degc=first[:, _TEMP])
        self.k = 0
        self._last_inputs: tuple[np.ndarray, np.ndarray] | None = None
        self._omega0 = first[:, _OMEGA].copy()
        self._temp0 = first[:, _TEMP].copy()
        self._sums = {name: np.zeros(n) for name in ("deflection", "lag", "underspeed", "omega", "torque",
                                                    "x", "power", "ambient", "cooling", "thermal",
                                                    "model_acceleration", "excess_torque")}
        self._baseline = np.zeros(n)
        self._history = _History(n)
        self.deflection_change_m = np.zeros((n, 0))
        self.harder = np.zeros((n, 0), dtype=bool)
        self.excess_torque_nm = np.zeros((n, 0))
        self._x_index = KERNEL_CHANNELS.index("x_surface_m")
        self._omega_index = KERNEL_CHANNELS.index("omega_motor_rad_s")
        self._torque_index = KERNEL_CHANNELS.index("torque_motor_nm")

    def _cumulative(self, name: str, block: np.ndarray) -> np.ndarray:
        """Cumulative sum of a series from the episode's start over this block, in sample order, with the tail
        of earlier cumulative values in front (n, _LOOKBACK + m)."""
        c = np.cumsum(np.concatenate([self._sums[name][:, None], block], axis=1), axis=1)[:, 1:]
        self._sums[name] = c[:, -1].copy()
        return self._history.extend(name, c)

    def _model(self, command_m: np.ndarray, load_n: np.ndarray) -> np.ndarray:
        """The healthy model's (x_surface [m], ω_motor [rad/s], torque [N·m]) at the block's samples, (3, n, m)."""
        m = command_m.shape[1]
        first = self._last_inputs is None
        cmd = command_m.T if first else np.concatenate([self._last_inputs[0][None, :], command_m.T])
        ext = load_n.T if first else np.concatenate([self._last_inputs[1][None, :], load_n.T])
        cmd, ext = np.ascontiguousarray(cmd), np.ascontiguousarray(ext)
        extra = np.zeros_like(cmd)
        out = np.empty((self.n, N_KERNEL_CHANNELS, cmd.shape[0]))
        if first:
            self.plant.record(cmd[0], ext[0], extra[0], out, 0)
        self.plant.advance_t(cmd, ext, extra, self.substeps, out, 0)
        self._last_inputs = (command_m[:, -1].copy(), load_n[:, -1].copy())
        out = out[:, :, -m:]
        return np.stack([out[:, self._x_index], out[:, self._omega_index], out[:, self._torque_index]])

    def push(self, X: np.ndarray) -> np.ndarray:
        """Statistics (n, m, len(STATISTICS)) of the next ``m`` samples ``X`` (n, m, 8) in
        `MEASURED_CHANNELS` order and SI units."""
        X = np.asarray(X, dtype=float)
        n, m = X.shape[:2]
        k = np.arange(self.k, self.k + m)
        self.k += m
        p = self.params
        stiffness = p.mpt.stiffness_n_per_m
        ratio = p.mpt.screw_ratio_m_per_rad
        dt = self.period_s

        # load estimate: transmitted force k_e·deflection less the inertia force of the moving mass
        deflection = X[:, :, _XM] - X[:, :, _X]
        defl_mean = _running_mean(self._cumulative("deflection", deflection), k, _DEFLECTION_MEAN_SAMPLES)
        d = self._history.extend("defl_mean", defl_mean)
        change = np.abs(defl_mean - d[:, d.shape[1] - m - _SETTLE_SAMPLES:d.shape[1] - _SETTLE_SAMPLES])
        self.deflection_change_m = np.where(k >= _SETTLE_SAMPLES, change, np.abs(defl_mean))
        xm = self._history.extend("x_motor", X[:, :, _XM])
        h = _ACCELERATION_SPACING
        width = xm.shape[1]
        accel = (xm[:, -m:] - 2.0 * xm[:, width - m - h:width - h] + xm[:, width - m - 2 * h:width - 2 * h]) \
            / (h * dt) ** 2
        accel = np.where(k >= 2 * h, accel, 0.0)
        limit = p.max_force_n
        load = np.clip(stiffness * defl_mean - p.moving_mass_kg * accel, -limit, limit)
        x_model, omega_model, torque_model = self._model(X[:, :, _CMD], load)

        # jam: the surface lags the healthy model, the motor turns slower, or stands still under torque
        x_mean = _running_mean(self._cumulative("x", X[:, :, _X]), k, _POSITION_MEAN_SAMPLES)
        # less an allowance for the model's own transients (a step of the command, say), in which the unknown
        # load and the parameter tolerances shift the real response in time
        lag = np.abs(_running_mean(self._cumulative("lag", x_model - X[:, :, _X]), k, _POSITION_MEAN_SAMPLES)) \
            - self.transient_fraction * np.abs(X[:, :, _CMD] - x_model)
        underspeed = _running_mean(self._cumulative("underspeed", np.abs(omega_model) - np.abs(X[:, :, _OMEGA])),
                                   k, _POSITION_MEAN_SAMPLES) - self.transient_fraction * np.abs(omega_model)
        omega_mean = _running_mean(self._cumulative("omega", X[:, :, _OMEGA]), k, _POSITION_MEAN_SAMPLES)
        torque_mean = _running_mean(self._cumulative("torque", X[:, :, _TORQUE]), k, _POSITION_MEAN_SAMPLES)
        stuck = np.where((np.abs(omega_mean) < self.stuck_speed_rad_s)
                         & (np.abs(x_model - x_mean) > self.lag_gate_m), np.abs(torque_mean), 0.0)
        # a jam makes the motor work harder than the healthy model; an overestimated load (a free-play taken
        # for elastic deflection) the other way round
        self.harder = np.abs(torque_mean) > np.abs(torque_model)
        # excess torque: in steady motion (the model's acceleration over 10 ms, and its 10 ms mean, below
        # `steady_acceleration_rad_s2`, so that a shift in time of the model's transients cannot pass for a
        # torque error), the motor's torque beyond the healthy model's in the direction both turn is friction
        # that the model lacks: a jam building up while the actuator still moves (10 ms mean). Less the torque
        # r·F of an estimated load that aids the motion: a free-play read as elastic deflection overstates the
        # load, and an aiding load overstated lowers the model's torque by up to that much (a false excess;
        # an opposing one overstated raises it)
        w = _EXCESS_MEAN_SAMPLES
        om = self._history.extend("omega_model", omega_model)
        width = om.shape[1]
        model_accel = np.where(k >= w, np.abs(om[:, -m:] - om[:, width - m - w:width - w]) / (w * dt), 0.0)
        accel_mean = _running_mean(self._cumulative("model_acceleration", model_accel), k, w)
        steady = np.maximum(model_accel, accel_mean) < self.steady_acceleration_rad_s2
        omega_meas = X[:, :, _OMEGA]
        moving = (np.abs(omega_meas) > self.stuck_speed_rad_s) & (np.abs(omega_model) > self.stuck_speed_rad_s) \
            & (np.sign(omega_meas) == np.sign(omega_model))
        direction = np.sign(omega_meas)
        excess = np.where(moving, direction * (X[:, :, _TORQUE] - torque_model)
                          - ratio * np.maximum(-direction * load, 0.0), 0.0)
        self.excess_torque_nm = np.where(steady, _running_mean(self._cumulative("excess_torque", excess), k, w), 0.0)

        # thermal balance: C·dΘ/dt = losses − G·(Θ − Θ_amb), losses = C_m·ω − F_trans·r·ω − d(½Jω²)/dt
        omega = X[:, :, _OMEGA]
        elastic = np.clip(stiffness * deflection, -limit, limit)
        power = X[:, :, _TORQUE] * omega - elastic * ratio * omega
        heat = self._cumulative("power", power)[:, -m:] * dt \
            - 0.5 * p.mpt.rotor_inertia_kg_m2 * (omega * omega - (self._omega0 * self._omega0)[:, None])
        ambient = self._cumulative("ambient", X[:, :, _AMB])[:, -m:] / (k + 1.0)
        cooling = self._cumulative("cooling", p.thermal.conductance_w_per_k
                                   * (X[:, :, _TEMP] - ambient))[:, -m:] * dt
        thermal = X[:, :, _TEMP] - self._temp0[:, None] - (heat - cooling) / p.thermal.heat_capacity_j_per_k
        c_thermal = self._cumulative("thermal", thermal)
        now = c_thermal[:, -m:]
        b = _THERMAL_BASELINE_SAMPLES
        baseline = np.where(k < b, now / (k + 1.0), self._baseline[:, None])
        at = np.flatnonzero(k == b - 1)
        if at.size:
            self._baseline = now[:, at[0]] / b
            baseline = np.where(k >= b, self._baseline[:, None], baseline)
        thermal_excess = _running_mean(c_thermal, k, _THERMAL_MEAN_SAMPLES) - baseline

        return np.stack([np.maximum(lag, 0.0), np.maximum(underspeed, 0.0), stuck, np.abs(defl_mean), thermal_excess],
                        axis=-1)


def sustained(values: np.ndarray, tail: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest value over the last ``tail.shape[1] + 1`` samples (a value held that long), along axis 1 of
    ``values`` (n, m, ...); ``tail`` (n, w − 1, ...) the values before (+inf at the start). Returns the held
    values and the new tail."""
    w = tail.shape[1] + 1
    full = np.concatenate([tail, values], axis=1)
    windows = np.lib.stride_tricks.sliding_window_view(full, w, axis=1)
    return windows[:, -values.shape[1]:].min(axis=-1), full[:, full.shape[1] - (w - 1):]


def isolate(ratios: np.ndarray, deflection_m: np.ndarray, deflection_change_m: np.ndarray, harder: np.ndarray,
            state: dict,
            free_run_deflection_m: float, settle_m: float, jam_samples: int, wear_samples: int,
            stalled: np.ndarray | None = None) -> np.ndarray:
    """Class (`FAULT_CLASSES` id, 0 none) signalled at each sample from the statistics over their thresholds
    ``ratios`` (n, m, len(STATISTICS)) and the mean deflection [m] and its 10 ms change [m] (n, m):

    - the deflection beyond ``free_run_deflection_m``: no free-play is that large, the transmission has let go
      (free_run);
    - ``wear_samples`` samples after the deflection first went over its threshold, the deflection still within
      the free-run bound and changing by less than ``settle_m`` in 10 ms: a free-play (wear). A free-run passes
      through the same deflections on its way out, so the first ``wear_samples`` signal nothing;
    - a jam statistic over its threshold, the deflection within its threshold and the motor's torque above the
      healthy model's (``harder``, (n, m) bool) for ``jam_samples`` samples in a row: the motor and the surface
      are held together and the motor pushes (jam); at once, without waiting ``jam_samples``, where
      ``stalled`` ((n, m) bool, optional): the motor stands still at its torque limit, which no load within
      the actuator's force capacity explains, and no free-play lets a motor stall;
    - otherwise the thermal statistic over its threshold: cooling_loss.

    ``state`` carries ``jam_tail`` (n, jam_samples − 1) and ``deflected_samples`` (n,) across blocks.
    """
    over = ratios >= 1.0
    deflected = over[..., 3]
    jam_now = (over[..., 0] | over[..., 1] | over[..., 2]) & ~deflected & harder
    jam, state["jam_tail"] = sustained(jam_now.astype(float), state["jam_tail"])
    # samples since the deflection first went over its threshold (a free-play keeps the surface within reach)
    count = np.cumsum(np.concatenate([state["deflected_samples"][:, None], np.where(
        np.logical_or.accumulate(np.concatenate([state["deflected_samples"][:, None] > 0, deflected], axis=1),
                                 axis=1)[:, 1:], 1, 0)], axis=1), axis=1)[:, 1:]
    state["deflected_samples"] = count[:, -1].copy()
    cls = np.where(over[..., 4] & ~deflected, _COOLING, 0)
    if stalled is not None:
        jam = np.where(stalled & ~deflected & harder, 1.0, jam)
    cls = np.where(jam > 0.5, _JAM, cls)
    cls = np.where((count >= wear_samples) & (deflection_change_m < settle_m), _WEAR, cls)
    return np.where(np.abs(deflection_m) > free_run_deflection_m, _FREE_RUN, cls)


def decide(ratios: np.ndarray, cls: np.ndarray, deflection_m: np.ndarray, free_run_deflection_m: float,
           state: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Score (n, m), latched alarm (n, m) bool and class probabilities (n, m, N_CLASSES) from the ratios
    (n, m, len(STATISTICS)) and the classes signalled (n, m) (`isolate`); ``state`` (``latched``, ``last``:
    (n,) each) carries the alarm and the last class signalled across blocks.

    The score is the largest ratio (the free-run's deflection over its bound among them). The alarm turns on
    at the first class signalled and stays on; the class reported is the last one signalled.
    """
    free_ratio = np.abs(deflection_m) / free_run_deflection_m
    score = np.maximum(ratios.max(axis=-1), free_ratio)
    signalled = cls > 0
    alarm = np.logical_or.accumulate(np.concatenate([state["latched"][:, None], signalled], axis=1), axis=1)[:, 1:]
    m = cls.shape[1]
    idx = np.where(signalled, np.arange(m)[None, :], -1)
    last_idx = np.maximum.accumulate(idx, axis=1)
    reported = np.where(last_idx >= 0, np.take_along_axis(cls, np.maximum(last_idx, 0), axis=1),
                        state["last"][:, None])
    state["latched"] = alarm[:, -1].copy()
    state["last"] = reported[:, -1].copy()
    family = np.stack([np.maximum(np.maximum(ratios[..., 0], ratios[..., 1]), ratios[..., 2]), ratios[..., 3],
                       ratios[..., 4], free_ratio], axis=-1)
    proba = np.concatenate([np.ones(family.shape[:2] + (1,)), np.clip(family, 0.0, None)], axis=-1)
    for c in range(1, N_CLASSES):
        proba[..., c] += np.where(reported == c, family.max(axis=-1) + 1.0, 0.0)
    proba /= proba.sum(axis=-1, keepdims=True)
    return score, alarm, proba


def healthy_segments(dataset: Any) -> list[tuple[int, int]]:
    """(episode id, number of healthy samples from the start) of every episode of ``dataset``: all samples of
    a healthy episode, those before the onset of a faulty one (the labels of a train or val split)."""
    table = dataset.episodes
    ids = table.column("episode_id").to_numpy()
    cls = table.column("fault_class_id").to_numpy()
    onset = table.column("fault_onset_s").to_numpy(zero_copy_only=False)
    n = table.column("n_samples").to_numpy()
    period = dataset.sample_period_s
    out = []
    for i, c, t, total in zip(ids, cls, onset, n, strict=True):
        out.append((int(i), int(total) if c == 0 else int(min(total, math.floor(t / period + 1e-9)))))
    return out


def fit_thresholds(maxima: np.ndarray, target_false_alarm_rate: float, margin: float) -> np.ndarray:
    """Per-column threshold from the maxima (segments, statistics) of the statistics over healthy segments: the
    quantile 1 − target/columns of each column (so that at most about ``target`` of the segments raise any
    alarm), times ``margin``."""
    level = 1.0 - target_false_alarm_rate / maxima.shape[1]
    return np.quantile(maxima, level, axis=0, method="higher") * margin


def noise_floor(params: EMAParams | None = None, noise_multiple: float = 5.0) -> np.ndarray:
    """Smallest thresholds of `STATISTICS` that the sensor noise alone justifies (``noise_multiple`` std of
    each statistic at the largest noise scale, 1.5), and a quarter of the torque limit for the stuck torque
    (a jammed motor pushes at the limit): the floor of fitted thresholds when few healthy samples are given."""
    p = EMAParams.paper() if params is None else params
    std = {c: 1.5 * s for c, s in DEFAULT_NOISE_STD.items()}
    return np.array([
        noise_multiple * std["x_surface_m"] / math.sqrt(_POSITION_MEAN_SAMPLES),
        noise_multiple * std["omega_motor_rad_s"] / math.sqrt(_POSITION_MEAN_SAMPLES),
        0.25 * p.controller.torque_limit_nm,
        noise_multiple * std["x_surface_m"] / math.sqrt(_DEFLECTION_MEAN_SAMPLES),
        noise_multiple * std["temperature_housing_degc"] * math.sqrt(1.0 / _THERMAL_MEAN_SAMPLES
                                                                    + 1.0 / _THERMAL_BASELINE_SAMPLES),
    ])


def load_episodes(dataset: Any, indices: np.ndarray) -> tuple[list[np.ndarray], float]:
    """Measured samples (n, 8) of the episodes ``indices`` of ``dataset`` in `MEASURED_CHANNELS` order."""
    cols = channel_indices(dataset.channels)
    return [dataset.episode(int(i))["X"][:, cols] for i in indices], float(dataset.sample_period_s)


class Residual(Detector):
    """Residuals of a healthy model run through the kernel on the measured command (module docstring).

    Parameters (set at construction, scikit-learn style):

    - ``target_false_alarm_rate``: share of healthy train/val segments (episodes, and faulty episodes before
      their onset) allowed to raise an alarm [-], split evenly over the statistics;
    - ``threshold_margin``: factor on the fitted thresholds [-];
    - ``persistence_s``: a statistic must stay over its threshold this long to count [s];
    - ``free_run_deflection_m``: a transmission deflection beyond this is a free-run [m], larger than any
      free-play (1 mm at the most) plus the elastic deflection at the motor's peak force (0.09 mm);
    - ``settle_m``: an excess deflection that changes by less than this over 10 ms is a free-play [m];
    - ``jam_confirm_s``, ``wear_confirm_s``: how long a jam's or a free-play's signature must hold before it is
      signalled [s]; the credit of a detection falls by only 2.5 % per 50 ms after the grace time, a wrong
      class halves it;
    - ``stall_torque_fraction``: a motor that stands still (the stuck-torque statistic) with at least this
      share of its torque limit is a jam at once, without ``jam_confirm_s`` [-]: a healthy motor at its
      limit accelerates, since no air load reaches the actuator's force capacity, and a free-play never
      stalls the motor (> 1: off);
    - ``steady_torque_fraction``: the excess torque (the motor's torque beyond the healthy model's in the
      direction of motion, `ResidualGenerator.excess_torque_nm`, held over ``persistence_s``) counts only in
      steady motion, where the model's acceleration needs less than this share of the torque limit [-]; over
      its fitted threshold it is a jam statistic, beside the stuck torque (0: off).

    Fitted: ``thresholds_`` (len(STATISTICS),) in the units of `STATISTICS`, ``excess_torque_threshold_``
    [N·m], ``sample_period_s_`` [s], ``healthy_alarm_fraction_`` (share of the fitting segments that alarm
    with these thresholds).
    """

    name = "residual"

    def __init__(self, target_false_alarm_rate: float = 0.02, threshold_margin: float = 1.1,
                 persistence_s: float = 0.005, free_run_deflection_m: float = 1.25e-3,
                 settle_m: float = 1.0e-3, jam_confirm_s: float = 0.01, wear_confirm_s: float = 0.1,
                 stall_torque_fraction: float = 0.9, steady_torque_fraction: float = 0.1) -> None:
        self.target_false_alarm_rate = target_false_alarm_rate
        self.threshold_margin = threshold_margin
        self.persistence_s = persistence_s
        self.free_run_deflection_m = free_run_deflection_m
        self.settle_m = settle_m
        self.jam_confirm_s = jam_confirm_s
        self.wear_confirm_s = wear_confirm_s
        self.stall_torque_fraction = stall_torque_fraction
        self.steady_torque_fraction = steady_torque_fraction

    # --- checks ---------------------------------------------------------------------------------------

    def _check_params(self) -> None:
        owner = type(self).__name__
        _real(owner, "target_false_alarm_rate", self.target_false_alarm_rate, 0.0, 1.0)
        _real(owner, "threshold_margin", self.threshold_margin, 0.0)
        self._check_isolation_params()
        _real(owner, "steady_torque_fraction", self.steady_torque_fraction, 0.0, 1.0, strict=False)

    def _check_isolation_params(self) -> None:
        """The persistence and isolation parameters, which every residual detector has."""
        owner = type(self).__name__
        _real(owner, "persistence_s", self.persistence_s, 0.0, 1.0, strict=False)
        _real(owner, "free_run_deflection_m", self.free_run_deflection_m, 0.0)
        _real(owner, "settle_m", self.settle_m, 0.0)
        _real(owner, "jam_confirm_s", self.jam_confirm_s, 0.0, 1.0, strict=False)
        _real(owner, "wear_confirm_s", self.wear_confirm_s, 0.0, 1.0, strict=False)
        _real(owner, "stall_torque_fraction", self.stall_torque_fraction, 0.0, math.inf)

    def _fitted(self) -> None:
        if not hasattr(self, "thresholds_"):
            raise RuntimeError(f"detector {self.name!r}: call fit(train, val) before detect() or reset()")

    def _check_period(self, sample_period_s: float) -> float:
        period = _real(type(self).__name__, "sample_period_s", sample_period_s, 0.0)
        expected = self.sample_period_s_
        if abs(period - expected) > 1e-6 * expected:
            raise ValueError(f"{type(self).__name__}: sample_period_s must be the {expected} s it was fitted at, "
                             f"got {sample_period_s!r}")
        return period

    def _samples(self, duration_s: float) -> int:
        return max(1, int(round(duration_s / self.sample_period_s_)))

    # --- the statistics -------------------------------------------------------------------------------

    def _start(self, first: np.ndarray, n: int) -> dict:
        """Per-stream state for ``n`` scenarios whose first samples are ``first`` (n, 8)."""
        w = self._samples(self.persistence_s)
        steady = getattr(self, "steady_torque_fraction", 0.0)
        return {"generator": ResidualGenerator(first, self.sample_period_s_, steady_torque_fraction=steady),
                "tail": np.full((n, w - 1, len(STATISTICS)), np.inf), "excess_tail": np.full((n, w - 1), np.inf),
                "latched": np.zeros(n, dtype=bool),
                "last": np.zeros(n, dtype=int), "jam_tail": np.zeros((n, self._samples(self.jam_confirm_s) - 1)),
                "deflected_samples": np.zeros(n, dtype=np.int64)}

    def _statistics(self, state: dict, X: np.ndarray) -> np.ndarray:
        """The detector's statistics (n, m, len(STATISTICS)) of the next samples X (n, m, 8): held over the
        persistence, except the thermal one (already a 250 ms mean)."""
        raw = state["generator"].push(X)
        held, state["tail"] = sustained(raw, state["tail"])
        held[..., 4] = raw[..., 4]
        state["excess"], state["excess_tail"] = sustained(state["generator"].excess_torque_nm, state["excess_tail"])
        return held

    def _ratios(self, state: dict, statistics: np.ndarray) -> np.ndarray:
        return statistics / self.thresholds_

    def _excess_threshold(self) -> float:
        """Threshold of the excess torque [N·m]: +inf (off) unless fitted, or with ``steady_torque_fraction`` 0."""
        if getattr(self, "steady_torque_fraction", 0.0) <= 0.0:
            return math.inf
        return float(getattr(self, "excess_torque_threshold_", math.inf))

    def _outputs(self, state: dict, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        stats = self._statistics(state, X)
        ratios = self._ratios(state, stats)
        # the torque ratio of the jam family: the larger of the stuck torque's and the excess torque's
        ratios[..., 2] = np.maximum(ratios[..., 2], state["excess"] / self._excess_threshold())
        gen = state["generator"]
        deflection = stats[..., 3]
        stalled = stats[..., 2] >= self.stall_torque_fraction * gen.params.controller.torque_limit_nm
        cls = isolate(ratios, deflection, gen.deflection_change_m, gen.harder, state, self.free_run_deflection_m,
                      self.settle_m, self._samples(self.jam_confirm_s), self._samples(self.wear_confirm_s), stalled)
        return decide(ratios, cls, deflection, self.free_run_deflection_m, state)

    # --- fit ------------------------------------------------------------------------------------------

    def _healthy_statistics(self, datasets: Sequence[Any]) -> Iterator[tuple[bool, np.ndarray]]:
        """For every healthy segment of ``datasets`` (`healthy_segments`): whether it is a whole healthy
        episode, and its statistics with the held excess torque as a last column (n, len(STATISTICS) + 1),
        with the thresholds still unknown (ratios are not needed). Episodes are simulated 64 at a time."""
        for ds in datasets:
            table = ds.episodes
            ids = table.column("episode_id").to_numpy()
            healthy = set(ids[table.column("fault_class_id").to_numpy() == 0].tolist())
            segments = [(i, n) for i, n in healthy_segments(ds) if n > 0]
            for start in range(0, len(segments), 64):
                chunk = segments[start:start + 64]
                episodes, _ = load_episodes(ds, np.array([i for i, _ in chunk]))
                for length in sorted({e.shape[0] for e in episodes}):
                    group = [j for j, e in enumerate(episodes) if e.shape[0] == length]
                    X = np.stack([episodes[j] for j in group])
                    state = self._start(X[:, 0], len(group))
                    stats = np.concatenate([self._statistics(state, X), state["excess"][..., None]], axis=-1)
                    for row, j in enumerate(group):
                        yield chunk[j][0] in healthy, stats[row, :chunk[j][1]]

    def _fit_datasets(self, train: Any, val: Any | None) -> list[Any]:
        """``train`` and ``val`` (if given), checked: the parameters, the sample period, the channels."""
        self._check_params()
        datasets = [train] + ([val] if val is not None else [])
        self.sample_period_s_ = _real(type(self).__name__, "train.sample_period_s", train.sample_period_s, 0.0)
        for ds in datasets:
            channel_indices(ds.channels)
        return datasets

    def fit(self, train: Any, val: Any | None = None) -> Residual:
        """Thresholds for ``target_false_alarm_rate`` on the healthy segments of ``train`` and ``val``."""
        maxima = np.array([stats.max(axis=0) for _, stats in self._healthy_statistics(self._fit_datasets(train, val))])
        if maxima.shape[0] == 0:
            raise ValueError(f"{type(self).__name__}.fit: train and val hold no healthy samples to fit on")
        if self.steady_torque_fraction <= 0.0:
            maxima = maxima[:, :len(STATISTICS)]
        thresholds = fit_thresholds(maxima, self.target_false_alarm_rate, self.threshold_margin)
        self.thresholds_ = np.maximum(thresholds[:len(STATISTICS)], noise_floor())
        # floor: 5 noise std of the 10 ms mean torque, at the largest noise scale
        floor = 5.0 * 1.5 * DEFAULT_NOISE_STD["torque_motor_nm"] / math.sqrt(_EXCESS_MEAN_SAMPLES)
        self.excess_torque_threshold_ = float(max(thresholds[-1], floor)) if maxima.shape[1] > len(STATISTICS) \
            else math.inf
        all_thresholds = np.append(self.thresholds_, self.excess_torque_threshold_)[:maxima.shape[1]]
        self.healthy_alarm_fraction_ = float(np.mean(np.any(maxima >= all_thresholds, axis=1)))
        return self

    # --- detect / stream ------------------------------------------------------------------------------

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Score (n,), alarm (n,) bool and class probabilities (n, N_CLASSES) of every sample, causally."""
        self._fitted()
        time_s = np.asarray(episode["time_s"], dtype=float)
        X = np.asarray(episode["X"], dtype=float)
        if X.ndim != 2 or X.shape[0] != time_s.size:
            raise ValueError(f"episode: X must have shape (len(time_s), channels) = ({time_s.size}, ...), "
                             f"got {X.shape}")
        cols = channel_indices(episode["channels"])
        n = time_s.size
        if n == 0:
            return np.zeros(0), np.zeros(0, dtype=bool), np.zeros((0, N_CLASSES))
        if n > 1:
            self._check_period(float(time_s[1] - time_s[0]))
        X = X[:, cols][None]
        state = self._start(X[:, 0], 1)
        score, alarm, proba = self._outputs(state, X)
        return score[0], alarm[0], proba[0]

    def reset(self, channels: Sequence[str], sample_period_s: float) -> None:
        """Start a stream of samples laid out as ``channels``, one every ``sample_period_s`` [s]."""
        self._fitted()
        self._check_period(sample_period_s)
        self._stream = {"cols": channel_indices(channels), "state": None}

    def update(self, sample: np.ndarray) -> tuple[float, bool, np.ndarray]:
        """Score, alarm and class probabilities (N_CLASSES,) after one more ``sample`` (len(channels),)."""
        stream = getattr(self, "_stream", None)
        if stream is None:
            raise RuntimeError(f"detector {self.name!r}: call reset(channels, sample_period_s) before update()")
        sample = np.asarray(sample, dtype=float)
        if sample.ndim != 1 or sample.size <= int(stream["cols"].max()):
            raise ValueError(f"sample must be one value per channel of reset(), got shape {sample.shape}")
        x = sample[stream["cols"]][None, None, :]
        if stream["state"] is None:
            stream["state"] = self._start(x[:, 0], 1)
        score, alarm, proba = self._outputs(stream["state"], x)
        return float(score[0, 0]), bool(alarm[0, 0]), proba[0, 0]


def raw_thresholds(params: EMAParams | None = None, noise_multiple: float = 5.0) -> np.ndarray:
    """Fixed thresholds of `STATISTICS` from the sensors' published noise (`DEFAULT_NOISE_STD` at the largest
    noise scale of the operating conditions, 1.5) and the nominal parameters, with no data:

    - lag and underspeed: what the saturated torque loop lets the load move the actuator away from a model
      that ignores it, C_lim/(K_v·K_p) [m] and C_lim/K_v [rad/s], plus ``noise_multiple`` noise std of their
      5 ms means;
    - stuck torque: half the torque limit, plus the noise;
    - deflection: the elastic deflection at the motor's peak force with the stiffness 15 % low, plus the noise;
    - thermal: ``noise_multiple`` std of the difference of a 250 ms and a 300 ms mean of the housing probe.
    """
    p = EMAParams.paper() if params is None else params
    std = {c: 1.5 * s for c, s in DEFAULT_NOISE_STD.items()}
    c_lim = p.controller.torque_limit_nm
    kv, kp = p.controller.speed_gain_nm_s_per_rad, p.controller.position_gain_rad_s_per_m
    fast = math.sqrt(_POSITION_MEAN_SAMPLES)
    peak_n = torque_peak_factor(p.drive.current_loop_damping) * p.max_force_n
    return np.array([
        c_lim / (kv * kp) + noise_multiple * std["x_surface_m"] / fast,
        c_lim / kv + noise_multiple * std["omega_motor_rad_s"] / fast,
        0.5 * c_lim + noise_multiple * std["torque_motor_nm"] / fast,
        peak_n / (0.85 * p.mpt.stiffness_n_per_m) + noise_multiple * std["x_surface_m"]
        / math.sqrt(_DEFLECTION_MEAN_SAMPLES),
        noise_multiple * std["temperature_housing_degc"] * math.sqrt(1.0 / _THERMAL_MEAN_SAMPLES
                                                                    + 1.0 / _THERMAL_BASELINE_SAMPLES),
    ])


class ResidualRaw(Residual):
    """`Residual` without tuning: fixed thresholds (`raw_thresholds`) from the sensors' published noise and the
    nominal parameters, no fit on data (``fit`` only records the sample period). ``noise_multiple``: noise
    standard deviations added to each physical bound [-]; the other parameters as in `Residual`."""

    name = "residual-raw"

    def __init__(self, noise_multiple: float = 5.0, persistence_s: float = 0.005,
                 free_run_deflection_m: float = 1.25e-3, settle_m: float = 1.0e-3, jam_confirm_s: float = 0.01,
                 wear_confirm_s: float = 0.1, sample_period_s: float = 1.0e-3,
                 stall_torque_fraction: float = 0.9) -> None:
        self.noise_multiple = noise_multiple
        self.persistence_s = persistence_s
        self.free_run_deflection_m = free_run_deflection_m
        self.settle_m = settle_m
        self.jam_confirm_s = jam_confirm_s
        self.wear_confirm_s = wear_confirm_s
        self.sample_period_s = sample_period_s
        self.stall_torque_fraction = stall_torque_fraction

    def _check_params(self) -> None:
        owner = type(self).__name__
        _real(owner, "noise_multiple", self.noise_multiple, 0.0, strict=False)
        self._check_isolation_params()
        _real(owner, "sample_period_s", self.sample_period_s, 0.0, 0.01)

    def _fitted(self) -> None:
        if not hasattr(self, "thresholds_"):
            self._check_params()
            self.sample_period_s_ = float(self.sample_period_s)
            self.thresholds_ = raw_thresholds(noise_multiple=self.noise_multiple)

    def fit(self, train: Any, val: Any | None = None) -> ResidualRaw:
        """No fit on data: takes the sample period of ``train`` and the fixed thresholds."""
        self._check_params()
        self.sample_period_s_ = _real(type(self).__name__, "train.sample_period_s", train.sample_period_s, 0.0)
        self.thresholds_ = raw_thresholds(noise_multiple=self.noise_multiple)
        return self
