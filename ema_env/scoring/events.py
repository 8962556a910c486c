"""Event-level evaluation of one episode's alarms, and the aggregate score of a set of episodes.

Per episode, a detector's output is sampled on the episode's time grid: ``alarm`` (bool) and the class it
reports (``predicted_class``, 0 for healthy). Definitions (`Protocol` holds the constants):

- **Detection**: the first rising edge of the alarm at or after the onset (a sample whose alarm is on and
  whose previous sample's is off, or the first sample). Credit windows never open before the onset: an
  alarm raised before it is a false alarm, and one that is still on at the onset detects nothing.
- **Delay**: detection time − onset [s]; the class at first alarm is ``predicted_class`` there.
- **False alarms**: the alarm's time outside the fault (the whole of a healthy episode, the time before the
  onset of a faulty one), counted per run of consecutive alarmed samples as 1 + floor(its duration outside
  the fault / cooldown): a continuous alarm counts once per cooldown.
- **Samples**: the alarm's share of the samples after the onset and of those before it (the sample-level
  rates of the Tennessee Eastman literature), and the sample cost of the reported classes, the fault-
  detection environment's (`ema_env.envs.task_fd.diagnosis_cost`) over every sample but the last, whose
  diagnosis the environment never judges.

The score of a set of episodes is in `ema_env.scoring.metrics`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ema_env.envs.task_fd import diagnosis_costs

from .protocol import Protocol

__all__ = ["EpisodeResult", "evaluate_episode"]


@dataclass(frozen=True)
class EpisodeResult:
    """The evaluation of one episode (times in s; NaN where there is none)."""

    episode_id: int
    true_class: int
    onset_s: float
    detectable_from_s: float
    first_alarm_s: float
    delay_s: float
    """First alarm − onset [s]."""
    delay_from_detectable_s: float
    """First alarm − the time the fault became detectable (`detectable_from_s`) [s]."""
    class_at_first_alarm: int
    class_at_latest: int
    """Class reported at the latest useful time after the onset (or at the last sample, if earlier)."""
    credit: float
    false_alarms: int
    healthy_time_s: float
    fault_samples: int
    """Samples at or after the onset."""
    fault_alarm_samples: int
    healthy_samples: int
    """Samples before the onset (all of a healthy episode's)."""
    healthy_alarm_samples: int
    true_class_probability: float
    """Mean probability given to the true class over the samples after the onset (NaN if healthy)."""
    cost_sum: float
    """Sum of the sample costs of the reported classes (`ema_env.envs.task_fd.diagnosis_cost`)."""
    cost_samples: int
    """Samples in ``cost_sum``: all but the last."""
    severity: float = math.nan
    ambient_temperature_degc: float = math.nan

    @property
    def faulty(self) -> bool:
        return self.true_class != 0

    @property
    def detected(self) -> bool:
        return not math.isnan(self.first_alarm_s)

    def to_dict(self) -> dict:
        return asdict(self)


def _runs(alarm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in ``alarm``."""
    edges = np.diff(np.concatenate([[0], alarm.astype(np.int8), [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def evaluate_episode(time_s: np.ndarray, alarm: np.ndarray, predicted_class: np.ndarray, true_class: int,
                     onset_s: float, protocol: Protocol, episode_id: int = 0,
                     detectable_from_s: float = math.nan, proba: np.ndarray | None = None,
                     severity: float = math.nan, ambient_temperature_degc: float = math.nan) -> EpisodeResult:
    """Evaluate one episode: ``time_s`` (n,) increasing [s], ``alarm`` (n,) bool, ``predicted_class`` (n,) int,
    its ``true_class`` (0: healthy) and fault ``onset_s`` (inf or NaN for a healthy episode); ``proba``
    (n, classes), if given, for the probability of the true class."""
    time_s = np.asarray(time_s, dtype=float)
    alarm = np.asarray(alarm, dtype=bool)
    predicted_class = np.asarray(predicted_class).astype(np.int64)
    if not (time_s.ndim == 1 and alarm.shape == time_s.shape and predicted_class.shape == time_s.shape):
        raise ValueError(f"time_s, alarm and predicted_class must be 1-D of the same length, got shapes "
                         f"{time_s.shape}, {alarm.shape}, {predicted_class.shape}")
    true_class = int(true_class)
    faulty = true_class != 0
    onset = float(onset_s) if faulty else math.inf
    if faulty and not math.isfinite(onset):
        raise ValueError(f"a faulty episode (true_class {true_class}) needs a finite onset_s, got {onset_s!r}")
    n = time_s.size
    dt = float(np.median(np.diff(time_s))) if n > 1 else 0.0
    end_s = time_s[-1] + dt if n else 0.0
    starts, ends = _runs(alarm)
    false_alarms = 0
    for a, b in zip(starts, ends, strict=True):
        t0, t1 = time_s[a], (time_s[b] if b < n else end_s)
        outside = min(t1, onset) - t0
        if outside > 0.0:
            false_alarms += 1 + int(outside // protocol.cooldown_s)
    after_onset = time_s >= onset
    first_alarm = delay = math.nan
    cls_first = cls_latest = 0
    credit, p_true = 0.0, math.nan
    if faulty:
        after = starts[time_s[starts] >= onset]
        if after.size:
            k = int(after[0])
            first_alarm = float(time_s[k])
            delay = first_alarm - onset
            cls_first = int(predicted_class[k])
            credit = protocol.credit(delay, cls_first == true_class)
        if n:
            cls_latest = int(predicted_class[min(int(np.searchsorted(time_s, onset + protocol.latest_s)), n - 1)])
        if proba is not None and after_onset.any():
            p_true = float(np.mean(np.asarray(proba)[after_onset, true_class]))
    target = np.where(after_onset, true_class, 0).astype(np.int64)
    costs = diagnosis_costs(predicted_class[:-1], target[:-1], protocol.false_alarm_cost,
                            protocol.missed_detection_cost, protocol.wrong_isolation_cost) if n > 1 else np.zeros(0)
    healthy_time = (min(onset, end_s) - time_s[0]) if n else 0.0
    return EpisodeResult(
        episode_id=int(episode_id), true_class=true_class, onset_s=onset if faulty else math.nan,
        detectable_from_s=float(detectable_from_s), first_alarm_s=first_alarm, delay_s=delay,
        delay_from_detectable_s=first_alarm - float(detectable_from_s), class_at_first_alarm=cls_first,
        class_at_latest=cls_latest, credit=credit, false_alarms=false_alarms, healthy_time_s=max(healthy_time, 0.0),
        fault_samples=int(after_onset.sum()), fault_alarm_samples=int((alarm & after_onset).sum()),
        healthy_samples=int((~after_onset).sum()), healthy_alarm_samples=int((alarm & ~after_onset).sum()),
        true_class_probability=p_true, cost_sum=float(costs.sum()), cost_samples=int(costs.size),
        severity=float(severity), ambient_temperature_degc=float(ambient_temperature_degc))
