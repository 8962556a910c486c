"""Sanity rows that bound every score: never alarm (0), always alarm (far below 0), alarm at random (at or
below 0), and the oracle that reads the labels (100; it tests the scorer and never competes)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .base import N_CLASSES, Detector, one_hot

__all__ = ["Never", "Always", "Oracle", "Random"]



class Never(Detector):
    """Never alarms: the score's zero."""

    name = "never"
    sanity = True

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = episode["time_s"].size
        return np.zeros(n), np.zeros(n, dtype=bool), one_hot(np.zeros(n, dtype=int))


class Always(Detector):
    """Alarms at every sample, reporting ``fault_class``: what alarming all the time scores."""

    name = "always"
    sanity = True

    def __init__(self, fault_class: int = 1) -> None:
        self.fault_class = fault_class

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = episode["time_s"].size
        return np.ones(n), np.ones(n, dtype=bool), one_hot(np.full(n, self.fault_class))


class Oracle(Detector):
    """Reads the labels: alarms from the onset on with the true class (the score's 100)."""

    name = "oracle"
    sanity = True
    uses_labels = True

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        active = np.asarray(episode["fault_active"], dtype=bool)
        return active.astype(float), active, one_hot(np.asarray(episode["class_id"], dtype=int))


class Random(Detector):
    """Alarms at random instants, at the rate faults occur in the train split: what chance scores.

    Each sample starts an alarm with probability ``rate × sample period``, where the rate is
    ``alarms_per_hour`` or, by default, the train split's fault onsets per hour of operation (fitted:
    ``alarms_per_hour_``); an alarm lasts ``hold_s`` [s] and reports a fault class drawn from the train
    split's fault classes (``class_probabilities_``). The score is uniform noise. Draws are seeded by
    ``seed`` and the episode's first sample, so that an episode's outputs are reproducible and causal.
    """

    name = "random"
    sanity = True

    def __init__(self, alarms_per_hour: float | None = None, hold_s: float = 0.1, seed: int = 0) -> None:
        self.alarms_per_hour = alarms_per_hour
        self.hold_s = hold_s
        self.seed = seed

    def fit(self, train: Any, val: Any | None = None) -> Random:
        if not (isinstance(self.hold_s, (int, float)) and self.hold_s > 0.0):
            raise ValueError(f"Random: hold_s must be > 0 s, got {self.hold_s!r}")
        table = train.episodes
        classes = table.column("fault_class_id").to_numpy().astype(int)
        counts = np.bincount(classes[classes > 0], minlength=N_CLASSES).astype(float)
        counts[0] = 0.0
        if counts.sum() == 0.0:
            counts[1:] = 1.0
        self.class_probabilities_ = counts / counts.sum()
        if self.alarms_per_hour is None:
            hours = float(table.column("n_samples").to_numpy().sum()) * train.sample_period_s / 3600.0
            self.alarms_per_hour_ = float((classes > 0).sum()) / hours
        elif isinstance(self.alarms_per_hour, (int, float)) and self.alarms_per_hour >= 0.0:
            self.alarms_per_hour_ = float(self.alarms_per_hour)
        else:
            raise ValueError(f"Random: alarms_per_hour must be None or >= 0, got {self.alarms_per_hour!r}")
        return self

    def _draws(self, first_sample: np.ndarray) -> np.random.Generator:
        words = np.frombuffer(np.ascontiguousarray(first_sample, dtype=np.float64).tobytes(), dtype=np.uint32)
        return np.random.default_rng(np.random.SeedSequence([int(self.seed), *words.tolist()]))

    def _fault_class(self, u: np.ndarray | float) -> np.ndarray:
        """The fault class an alarm reports for the uniform draw(s) ``u``, by the train classes' frequencies."""
        cls = 1 + np.searchsorted(np.cumsum(self.class_probabilities_[1:]), u, side="right")
        return np.minimum(cls, N_CLASSES - 1)

    def _start_probability(self, period_s: float) -> float:
        if not hasattr(self, "alarms_per_hour_"):
            raise RuntimeError("Random: call fit(train, val) before detect() or update()")
        return self.alarms_per_hour_ / 3600.0 * period_s

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        time_s, X = np.asarray(episode["time_s"], dtype=float), np.asarray(episode["X"], dtype=float)
        n = time_s.size
        period = float(time_s[1] - time_s[0]) if n > 1 else 1.0e-3
        u = self._draws(X[0]).random((n, 3)) if n else np.zeros((0, 3))
        starts = u[:, 0] < self._start_probability(period)
        last_start = np.maximum.accumulate(np.where(starts, np.arange(n), -1)) if n else np.zeros(0, dtype=int)
        start_class = self._fault_class(u[:, 1])
        alarm = (last_start >= 0) & ((np.arange(n) - last_start) * period < self.hold_s)
        return u[:, 2], alarm, one_hot(np.where(alarm, start_class[np.maximum(last_start, 0)], 0))

    def reset(self, channels: Sequence[str], sample_period_s: float) -> None:
        self._period, self._k, self._rng, self._last_start, self._last_class = sample_period_s, 0, None, -1, 0

    def update(self, sample: np.ndarray) -> tuple[float, bool, np.ndarray]:
        if self._rng is None:
            self._rng = self._draws(np.asarray(sample, dtype=float))
        u = self._rng.random(3)
        if u[0] < self._start_probability(self._period):
            self._last_start = self._k
            self._last_class = int(self._fault_class(u[1]))
        alarm = self._last_start >= 0 and (self._k - self._last_start) * self._period < self.hold_s
        self._k += 1
        proba = one_hot(np.array([self._last_class if alarm else 0]))[0]
        return float(u[2]), bool(alarm), proba
