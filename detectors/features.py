"""Window-statistics baseline: causal statistics of the measured channels fed to a scikit-learn classifier.

Every ``hop`` samples (at the absolute sample indices k with k % hop == hop - 1) the detector summarises the
samples up to k: statistics of the last ``window_length`` samples of the mechanical and electrical channels
and of three derived ones (tracking error, transmission deflection, torque error), a few physical ratios
(the motor torque while the rotor is stalled, the transmission's apparent compliance), and the housing
temperature's level and slope over the last ``thermal_window_length`` samples. Before a window is full its
available samples are used. A classifier (default `HistGradientBoostingClassifier`) maps the features to
class probabilities; the score is P(fault) = 1 - P(healthy), held between two evaluations. The alarm is on
when P(fault) has exceeded the threshold fitted on the val split's healthy samples for ``debounce``
evaluations in a row; its class is the most probable fault class.

Every output at sample k depends only on samples <= k, and `update` (a buffer of the last
``thermal_window_length`` samples) gives exactly the outputs of `detect`: both compute each evaluated
window's statistics from its own samples with the same reductions.
"""

from __future__ import annotations

import contextlib
import math
from typing import Any, ContextManager, Sequence

import numpy as np

from .base import N_CLASSES, Detector

__all__ = ["Features", "REQUIRED_CHANNELS", "FEATURE_NAMES"]

#: Measured channels the detector reads (any order, extra channels ignored).
REQUIRED_CHANNELS = ("position_command_m", "x_surface_m", "x_motor_m", "omega_motor_rad_s", "torque_ref_nm",
                     "torque_motor_nm", "temperature_housing_degc", "ambient_temperature_degc")

#: Channels summarised over the short window: measured, then derived (minuend - subtrahend).
_SHORT_CHANNELS = ("position_command_m", "x_surface_m", "x_motor_m", "omega_motor_rad_s", "torque_ref_nm",
                   "torque_motor_nm", "tracking_error_m", "transmission_deflection_m", "torque_error_nm")
_DERIVED = {"tracking_error_m": ("position_command_m", "x_surface_m"),
            "transmission_deflection_m": ("x_motor_m", "x_surface_m"),
            "torque_error_nm": ("torque_ref_nm", "torque_motor_nm")}
#: Statistics of each short-window channel: mean, standard deviation, min, max [channel unit], end-to-end
#: slope and mean absolute rate [channel unit/s].
_SHORT_STATS = ("mean", "std", "min", "max", "slope_per_s", "mean_abs_rate_per_s")
#: Physical features of the short window.
_PHYSICAL = ("stall_fraction", "stall_torque_nm", "deflection_per_torque_m_per_nm",
             "tracking_error_per_speed_m_s_per_rad")
#: Features of the thermal window.
_THERMAL = ("temperature_housing_mean_degc", "ambient_temperature_mean_degc", "housing_over_ambient_mean_degc",
            "temperature_housing_slope_degc_s", "torque_motor_squared_mean_nm2", "shaft_power_abs_mean_w")

#: Names of the features, in the column order of `Features.features`.
FEATURE_NAMES = tuple(f"{c}__{s}" for c in _SHORT_CHANNELS for s in _SHORT_STATS) + _PHYSICAL + _THERMAL

# Rows of the per-sample signal matrix that `_signals` builds: the short-window channels, then the 4 thermal-window
# signals (housing temperature, ambient temperature, squared motor torque, |shaft power|).
_OMEGA = _SHORT_CHANNELS.index("omega_motor_rad_s")
_TORQUE = _SHORT_CHANNELS.index("torque_motor_nm")
_TRACKING = _SHORT_CHANNELS.index("tracking_error_m")
_DEFLECTION = _SHORT_CHANNELS.index("transmission_deflection_m")
_N_SIGNALS = len(_SHORT_CHANNELS) + 4

#: Floors of the ratios' denominators: a few noise standard deviations of the torque [N·m] and speed [rad/s].
_TORQUE_FLOOR_NM = 0.05
_SPEED_FLOOR_RAD_S = 1.0


_THREADPOOLS: list[Any] = []


def _openmp_threads(n_threads: int | None) -> ContextManager:
    """A context in which OpenMP runs at most ``n_threads`` threads (None: no limit). Predicting a few hundred
    rows gains nothing from more than one, and spinning OpenMP workers slow the classifier up to fortyfold
    when other processes load the cores; its outputs do not depend on the thread count."""
    if n_threads is None:
        return contextlib.nullcontext()
    if not _THREADPOOLS:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:
            return contextlib.nullcontext()
        _THREADPOOLS.append(ThreadpoolController())
    return _THREADPOOLS[0].limit(limits=int(n_threads), user_api="openmp")


def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _check_float(name: str, value: Any, low: float, high: float) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) \
        and math.isfinite(value) and low < value < high
    if not ok:
        raise ValueError(f"{name} must be a number in ({low}, {high}), got {value!r}")
    return float(value)


def _column_index(channels: Sequence[str], where: str) -> np.ndarray:
    """Positions of `REQUIRED_CHANNELS` in ``channels``; a ValueError naming ``where`` lists the missing ones."""
    if isinstance(channels, str):
        raise ValueError(f"{where} must be a sequence of channel names, got the string {channels!r}")
    channels = tuple(channels)
    missing = [c for c in REQUIRED_CHANNELS if c not in channels]
    if missing:
        raise ValueError(f"{where} lacks channel(s) {missing}; the features detector needs "
                         f"{list(REQUIRED_CHANNELS)}, got {list(channels)}")
    return np.array([channels.index(c) for c in REQUIRED_CHANNELS])


def _signals(X: np.ndarray) -> np.ndarray:
    """Per-sample signals (n, _N_SIGNALS) from ``X`` (n, REQUIRED_CHANNELS): the short-window channels in SI,
    then housing temperature [°C], ambient temperature [°C], squared motor torque [N²·m²] and |torque × speed|
    [W]."""
    col = {c: X[:, j] for j, c in enumerate(REQUIRED_CHANNELS)}
    for name, (a, b) in _DERIVED.items():
        col[name] = col[a] - col[b]
    torque, omega = col["torque_motor_nm"], col["omega_motor_rad_s"]
    rows = [col[c] for c in _SHORT_CHANNELS] + [col["temperature_housing_degc"], col["ambient_temperature_degc"],
                                                 torque * torque, np.abs(torque * omega)]
    return np.stack(rows, axis=1)


def _features(short: np.ndarray, short_valid: np.ndarray, thermal: np.ndarray, thermal_valid: np.ndarray,
              sample_period_s: float, stall_speed_rad_s: float) -> np.ndarray:
    """Features (m, len(FEATURE_NAMES)) of ``m`` evaluated samples from the windows that end at them.

    ``short`` (m, len(_SHORT_CHANNELS), window_length) and ``thermal`` (m, 4, thermal_window_length) float64,
    C-contiguous: the signals of `_signals` over the last samples up to each evaluated one, oldest first, 0 where
    ``short_valid`` / ``thermal_valid`` (m, length) bool is false (before the episode's first sample: valid
    samples are always the most recent ones). Every reduction runs along the last axis of a contiguous array,
    so that a window's features do not depend on the other windows of the batch.
    """
    m, _, window_length = short.shape
    w_short = short_valid.astype(np.float64)
    n_short = np.maximum(w_short.sum(axis=-1), 1.0)                              # (m,)
    first = window_length - n_short.astype(np.int64)                            # first valid column
    w3 = w_short[:, None, :]
    mean = (short * w3).sum(axis=-1) / n_short[:, None]
    centred = (short - mean[:, :, None]) * w3
    std = np.sqrt((centred * centred).sum(axis=-1) / n_short[:, None])
    low = np.where(w3 > 0, short, np.inf).min(axis=-1)
    high = np.where(w3 > 0, short, -np.inf).max(axis=-1)
    first_value = short[np.arange(m), :, first]
    last_value = short[:, :, -1]
    span_s = np.maximum(n_short - 1.0, 1.0)[:, None] * sample_period_s
    slope = (last_value - first_value) / span_s
    steps = np.abs(np.diff(short, axis=-1)) * (w3[:, :, 1:] * w3[:, :, :-1])
    mean_abs_rate = steps.sum(axis=-1) / span_s
    stats = np.stack([mean, std, low, high, slope, mean_abs_rate], axis=-1).reshape(m, -1)

    stalled = w_short * (np.abs(short[:, _OMEGA]) < stall_speed_rad_s)
    n_stalled = stalled.sum(axis=-1)
    stall_fraction = n_stalled / n_short
    stall_torque = (np.abs(short[:, _TORQUE]) * stalled).sum(axis=-1) / np.maximum(n_stalled, 1.0)
    deflection_per_torque = std[:, _DEFLECTION] / (std[:, _TORQUE] + _TORQUE_FLOOR_NM)
    tracking_per_speed = (np.abs(short[:, _TRACKING]) * w_short).sum(axis=-1) / n_short \
        / ((np.abs(short[:, _OMEGA]) * w_short).sum(axis=-1) / n_short + _SPEED_FLOOR_RAD_S)
    physical = np.stack([stall_fraction, stall_torque, deflection_per_torque, tracking_per_speed], axis=-1)

    L = thermal.shape[-1]
    w_long = thermal_valid.astype(np.float64)
    n_long = np.maximum(w_long.sum(axis=-1), 1.0)
    long_mean = (thermal * w_long[:, None, :]).sum(axis=-1) / n_long[:, None]
    t = np.arange(L, dtype=np.float64)
    t_mean = (t * w_long).sum(axis=-1) / n_long
    t_centred = (t[None, :] - t_mean[:, None]) * w_long
    temperature_centred = (thermal[:, 0] - long_mean[:, 0:1]) * w_long
    sxx = (t_centred * t_centred).sum(axis=-1)
    slope_per_sample = (t_centred * temperature_centred).sum(axis=-1) / np.where(sxx > 0, sxx, 1.0)
    slope_temp = np.where(sxx > 0, slope_per_sample, 0.0) / sample_period_s
    thermal_features = np.stack([long_mean[:, 0], long_mean[:, 1], long_mean[:, 0] - long_mean[:, 1], slope_temp,
                                 long_mean[:, 2], long_mean[:, 3]], axis=-1)
    return np.concatenate([stats, physical, thermal_features], axis=1)


class Features(Detector):
    """Causal window statistics of the measured channels classified by a scikit-learn estimator.

    Parameters
    ----------
    window_length: samples of the short window of the mechanical and electrical statistics.
    thermal_window_length: samples of the window of the temperature level and slope (>= ``window_length``).
    hop: samples between two evaluations; the outputs are held in between.
    target_false_alarm_rate: fraction of the val split's healthy samples (class_id 0) allowed to alarm; sets
        ``threshold_``.
    debounce: evaluations in a row with P(fault) above the threshold that raise the alarm.
    stall_speed_rad_s: motor speed [rad/s] below which the rotor counts as stalled.
    max_train_windows: evaluated windows drawn at random from the train split to fit the classifier.
    max_iter, max_leaf_nodes, learning_rate: size of the default `HistGradientBoostingClassifier`.
    estimator: a scikit-learn classifier with ``predict_proba`` used instead of the default (cloned in `fit`).
    random_state: seed of the window draw and of the classifier.
    n_threads: OpenMP threads of the classifier's fit (None: the library's default, every core); predictions
        use one. The outputs do not depend on it.

    Fitted attributes: ``estimator_``, ``classes_``, ``threshold_`` (P(fault) threshold),
    ``val_false_alarm_rate_`` (alarmed fraction of the val healthy samples at that threshold),
    ``sample_period_s_`` [s], ``n_train_windows_``.
    """

    name = "features"

    def __init__(self, window_length: int = 200, thermal_window_length: int = 2000, hop: int = 20,
                 target_false_alarm_rate: float = 1.0e-3, debounce: int = 3, stall_speed_rad_s: float = 1.0,
                 max_train_windows: int = 60000, max_iter: int = 150, max_leaf_nodes: int = 31,
                 learning_rate: float = 0.1, estimator: Any = None, random_state: int = 0,
                 n_threads: int | None = 1) -> None:
        self.window_length = window_length
        self.thermal_window_length = thermal_window_length
        self.hop = hop
        self.target_false_alarm_rate = target_false_alarm_rate
        self.debounce = debounce
        self.stall_speed_rad_s = stall_speed_rad_s
        self.max_train_windows = max_train_windows
        self.max_iter = max_iter
        self.max_leaf_nodes = max_leaf_nodes
        self.learning_rate = learning_rate
        self.estimator = estimator
        self.random_state = random_state
        self.n_threads = n_threads

    # --- parameters and inputs -----------------------------------------------------------------

    def _check_params(self) -> None:
        length = _check_int("window_length", self.window_length, 2)
        thermal = _check_int("thermal_window_length", self.thermal_window_length, 2)
        if thermal < length:
            raise ValueError(f"thermal_window_length must be >= window_length ({length}), got {thermal}")
        _check_int("hop", self.hop, 1)
        _check_int("debounce", self.debounce, 1)
        _check_int("max_train_windows", self.max_train_windows, 1)
        if self.n_threads is not None:
            _check_int("n_threads", self.n_threads, 1)
        _check_float("target_false_alarm_rate", self.target_false_alarm_rate, 0.0, 1.0)
        _check_float("stall_speed_rad_s", self.stall_speed_rad_s, 0.0, math.inf)
        _check_float("learning_rate", self.learning_rate, 0.0, math.inf)

    def _check_fitted(self) -> None:
        if not hasattr(self, "estimator_"):
            raise RuntimeError(f"detector {self.name!r} is not fitted: call fit(train, val) first")

    def _episode_inputs(self, episode: dict) -> tuple[np.ndarray, float]:
        """``X`` (n, REQUIRED_CHANNELS) of ``episode`` and its sample period [s], validated."""
        for key in ("time_s", "X", "channels"):
            if key not in episode:
                raise ValueError(f"episode lacks key {key!r}; it needs 'time_s', 'X' and 'channels'")
        time_s = np.asarray(episode["time_s"], dtype=float)
        X = np.asarray(episode["X"], dtype=float)
        if time_s.ndim != 1:
            raise ValueError(f"episode['time_s'] must be 1-D (n,), got shape {time_s.shape}")
        channels = episode["channels"]
        index = _column_index(channels, "episode['channels']")
        if X.ndim != 2 or X.shape != (time_s.size, len(channels)):
            raise ValueError(f"episode['X'] must have shape (n, len(channels)) = ({time_s.size}, {len(channels)}), "
                             f"got {X.shape}")
        period = float(time_s[1] - time_s[0]) if time_s.size > 1 else self.sample_period_s_
        self._check_period("episode['time_s'] step", period)
        return X[:, index], period

    def _check_period(self, where: str, period_s: float) -> None:
        if not (math.isfinite(period_s) and abs(period_s - self.sample_period_s_) <= 1.0e-6 * self.sample_period_s_):
            raise ValueError(f"{where} must be the training sample period {self.sample_period_s_} s, got {period_s}")

    # --- features ------------------------------------------------------------------------------

    def eval_indices(self, n_samples: int) -> np.ndarray:
        """Sample indices (int64) at which an episode of ``n_samples`` samples is evaluated: k % hop == hop - 1."""
        return np.arange(self.hop - 1, n_samples, self.hop, dtype=np.int64)

    def features(self, X: np.ndarray, sample_period_s: float, at: np.ndarray | None = None) -> np.ndarray:
        """Features (len(at), len(FEATURE_NAMES)) at the sample indices ``at`` (default `eval_indices`) of one
        episode's ``X`` (n, REQUIRED_CHANNELS) in SI sampled every ``sample_period_s`` [s], each from samples
        <= its index only. Units in `FEATURE_NAMES`."""
        signals = _signals(np.asarray(X, dtype=float))
        at = self.eval_indices(signals.shape[0]) if at is None else np.asarray(at, dtype=np.int64)
        L = int(self.thermal_window_length)
        padded = np.concatenate([np.zeros((L - 1, _N_SIGNALS)), signals]).T.copy()      # (signals, L-1+n)
        is_valid = np.concatenate([np.zeros(L - 1, dtype=bool), np.ones(signals.shape[0], dtype=bool)])
        out = np.empty((at.size, len(FEATURE_NAMES)))
        for start in range(0, at.size, 256):                                            # bounds the memory
            chunk = at[start:start + 256]
            out[start:start + chunk.size] = self._window_features(padded, is_valid, chunk + L - 1, sample_period_s)
        return out

    def _window_features(self, padded: np.ndarray, is_valid: np.ndarray, ends: np.ndarray,
                         sample_period_s: float) -> np.ndarray:
        """Features of the windows that end at the columns ``ends`` of ``padded`` (_N_SIGNALS, P), whose columns
        are valid samples where ``is_valid`` (P,) is true; shared by `features` and `update`."""
        view = np.lib.stride_tricks.sliding_window_view
        n_short, length = len(_SHORT_CHANNELS), int(self.window_length)
        L = int(self.thermal_window_length)
        short = np.ascontiguousarray(view(padded[:n_short], length, axis=1)[:, ends - length + 1].transpose(1, 0, 2))
        thermal = np.ascontiguousarray(view(padded[n_short:], L, axis=1)[:, ends - L + 1].transpose(1, 0, 2))
        return _features(short, np.ascontiguousarray(view(is_valid, length)[ends - length + 1]), thermal,
                         np.ascontiguousarray(view(is_valid, L)[ends - L + 1]), sample_period_s,
                         float(self.stall_speed_rad_s))

    def _proba(self, features: np.ndarray) -> np.ndarray:
        """Class probabilities (m, N_CLASSES) of feature rows (m, n_features)."""
        proba = np.zeros((features.shape[0], N_CLASSES))
        if features.shape[0]:
            with _openmp_threads(1):
                proba[:, self.classes_] = self.estimator_.predict_proba(features)
        return proba

    def _debounced(self, p_fault: np.ndarray, threshold: float) -> np.ndarray:
        """Alarm (m,) bool at each evaluation of one episode: P(fault) above ``threshold`` at this evaluation and
        the ``debounce - 1`` before it."""
        above = p_fault > threshold
        d = int(self.debounce)
        if d == 1:
            return above
        run = np.zeros(above.size, dtype=np.int64)
        count = 0
        for i, a in enumerate(above):
            count = count + 1 if a else 0
            run[i] = count
        return run >= d

    # --- fit -----------------------------------------------------------------------------------

    def _make_estimator(self) -> Any:
        try:
            from sklearn.base import clone
            from sklearn.ensemble import HistGradientBoostingClassifier
        except ImportError as exc:
            raise ImportError("the features detector needs scikit-learn: pip install \"ema-env[ml]\" "
                              "(or pip install scikit-learn)") from exc
        if self.estimator is not None:
            return clone(self.estimator)
        return HistGradientBoostingClassifier(max_iter=int(self.max_iter), max_leaf_nodes=int(self.max_leaf_nodes),
                                              learning_rate=float(self.learning_rate), early_stopping=False,
                                              random_state=self.random_state)

    def _split_windows(self, dataset: Any, per_episode: int | None, rng: np.random.Generator | None
                       ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Features and labels (class_id at the window's last sample) of each episode of ``dataset``: at every
        evaluation instant (``per_episode`` None), or at ``per_episode`` of them drawn with ``rng``."""
        index = _column_index(dataset.channels, f"dataset {dataset.split!r} channels")
        self._check_period(f"dataset {dataset.split!r} sample_period_s", float(dataset.sample_period_s))
        feats, labels = [], []
        for episode_id in dataset.episode_ids:
            e = dataset.episode(int(episode_id))
            at = self.eval_indices(e["time_s"].size)
            if per_episode is not None and at.size > per_episode:
                at = np.sort(rng.choice(at, size=per_episode, replace=False))
            feats.append(self.features(e["X"][:, index], self.sample_period_s_, at))
            labels.append(np.asarray(e["class_id"], dtype=np.int64)[at])
        return feats, labels

    def fit(self, train: Any, val: Any | None = None) -> Features:
        """Fit the classifier on windows of ``train`` and the P(fault) threshold on the healthy samples of
        ``val`` (of ``train`` when no val is given); both `ema_env.data.FaultDataset` splits. Returns self."""
        self._check_params()
        estimator = self._make_estimator()
        self.sample_period_s_ = float(train.sample_period_s)
        rng = np.random.default_rng(self.random_state)
        n_episodes = max(len(train), 1)
        per_episode = max(1, int(self.max_train_windows) // n_episodes)
        feats, labels = self._split_windows(train, per_episode, rng)
        X_train, y_train = np.concatenate(feats), np.concatenate(labels)
        if X_train.shape[0] == 0:
            raise ValueError(f"train split has no episode of at least hop = {self.hop} samples to fit on")
        if np.unique(y_train).size < 2:
            raise ValueError(f"train split must hold healthy and faulty windows, got only class(es) "
                             f"{np.unique(y_train).tolist()}")
        with _openmp_threads(self.n_threads):
            estimator.fit(X_train, y_train)
        self.estimator_ = estimator
        self.classes_ = np.asarray(estimator.classes_, dtype=np.int64)
        self.n_train_windows_ = int(X_train.shape[0])

        feats, labels = self._split_windows(val if val is not None else train, None, None)
        p_fault = [1.0 - self._proba(f)[:, 0] for f in feats]
        # The alarm at an evaluation is on iff the smallest P(fault) of the last `debounce` evaluations exceeds
        # the threshold: the threshold is a quantile of that smallest value over the healthy evaluations.
        d = int(self.debounce)
        lowest = []
        for p in p_fault:
            m = np.zeros_like(p)
            if p.size >= d:
                m[d - 1:] = np.lib.stride_tricks.sliding_window_view(p, d).min(axis=-1)
            lowest.append(m)
        healthy = np.concatenate([m[y == 0] for m, y in zip(lowest, labels, strict=True)])
        if healthy.size == 0:
            raise ValueError("the val split has no healthy samples (class_id 0) to fit the threshold on")
        allowed = int(math.floor(float(self.target_false_alarm_rate) * healthy.size))
        ordered = np.sort(healthy)[::-1]
        self.threshold_ = float(ordered[allowed]) if allowed < ordered.size else 0.0
        self.val_false_alarm_rate_ = float(np.mean(healthy > self.threshold_))
        return self

    # --- detect --------------------------------------------------------------------------------

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Score (n,) = P(fault), alarm (n,) bool and class probabilities (n, N_CLASSES) of every sample of
        ``episode`` (``time_s`` [s], ``X`` (n, channels) in SI, ``channels``), each from samples <= it."""
        self._check_fitted()
        X, period = self._episode_inputs(episode)
        n = X.shape[0]
        at = self.eval_indices(n)
        proba_eval = self._proba(self.features(X, period, at))
        score_eval = 1.0 - proba_eval[:, 0]
        alarm_eval = self._debounced(score_eval, self.threshold_)
        # Sample k holds the outputs of the last evaluation <= k; before the first one it reports healthy.
        which = (np.arange(n) + 1) // int(self.hop) - 1
        before = which < 0
        which = np.maximum(which, 0)
        healthy = np.zeros(N_CLASSES)
        healthy[0] = 1.0
        if at.size == 0:
            return np.zeros(n), np.zeros(n, dtype=bool), np.tile(healthy, (n, 1))
        score = np.where(before, 0.0, score_eval[which])
        alarm = np.where(before, False, alarm_eval[which])
        proba = np.where(before[:, None], healthy[None, :], proba_eval[which])
        return score, alarm, proba

    # --- streaming -----------------------------------------------------------------------------

    def reset(self, channels: Sequence[str], sample_period_s: float) -> None:
        """Start a stream of samples of ``channels`` (names, in the order of `update`'s samples), one every
        ``sample_period_s`` [s]."""
        self._check_fitted()
        index = _column_index(channels, "channels")
        self._check_period("sample_period_s", float(sample_period_s))
        L = int(self.thermal_window_length)
        self._stream = {"index": index, "n_channels": len(tuple(channels)), "period": float(sample_period_s),
                        "buffer": np.zeros((_N_SIGNALS, L)), "valid": np.zeros(L, dtype=bool), "count": 0,
                        "run": 0, "score": 0.0, "alarm": False,
                        "proba": np.eye(N_CLASSES)[0]}

    def update(self, sample: np.ndarray) -> tuple[float, bool, np.ndarray]:
        """Score, alarm and class probabilities (N_CLASSES,) after one more ``sample`` (len(channels),) in SI;
        the same as `detect` at that sample."""
        stream = getattr(self, "_stream", None)
        if stream is None or "buffer" not in stream:
            raise RuntimeError(f"detector {self.name!r}: call reset(channels, sample_period_s) before update()")
        sample = np.asarray(sample, dtype=float)
        if sample.shape != (stream["n_channels"],):
            raise ValueError(f"sample must have shape ({stream['n_channels']},) (one value per channel of reset), "
                             f"got {sample.shape}")
        buffer, valid = stream["buffer"], stream["valid"]
        buffer[:, :-1] = buffer[:, 1:].copy()
        buffer[:, -1] = _signals(sample[stream["index"]][None, :])[0]
        valid[:-1] = valid[1:].copy()
        valid[-1] = True
        k = stream["count"]
        stream["count"] = k + 1
        if k % int(self.hop) == int(self.hop) - 1:
            feats = self._window_features(buffer, valid, np.array([buffer.shape[1] - 1]), stream["period"])
            proba = self._proba(feats)[0]
            score = 1.0 - proba[0]
            stream["run"] = stream["run"] + 1 if score > self.threshold_ else 0
            stream.update(score=float(score), alarm=bool(stream["run"] >= int(self.debounce)), proba=proba)
        return stream["score"], stream["alarm"], stream["proba"].copy()
