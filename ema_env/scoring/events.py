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
- **Score**: 100 × (Σ credits − false-alarm weight × Σ false alarms) / number of faulty episodes, so that a
  detector that never alarms scores 0 and one that alarms at every onset with the right class and never
  before scores 100; alarming all the time scores far below 0.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from .protocol import Protocol

__all__ = ["EpisodeResult", "evaluate_episode", "aggregate"]


@dataclass(frozen=True)
class EpisodeResult:
    """The evaluation of one episode (times in s; NaN where there is none)."""

    episode_id: int
    true_class: int
    onset_s: float
    detectable_from_s: float
    first_alarm_s: float
    delay_s: float
    class_at_first_alarm: int
    credit: float
    false_alarms: int
    healthy_time_s: float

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
                     detectable_from_s: float = math.nan) -> EpisodeResult:
    """Evaluate one episode: ``time_s`` (n,) increasing [s], ``alarm`` (n,) bool, ``predicted_class`` (n,) int,
    its ``true_class`` (0: healthy) and fault ``onset_s`` (inf or NaN for a healthy episode)."""
    time_s = np.asarray(time_s, dtype=float)
    alarm = np.asarray(alarm, dtype=bool)
    predicted_class = np.asarray(predicted_class)
    if not (time_s.ndim == 1 and alarm.shape == time_s.shape and predicted_class.shape == time_s.shape):
        raise ValueError(f"time_s, alarm and predicted_class must be 1-D of the same length, got shapes "
                         f"{time_s.shape}, {alarm.shape}, {predicted_class.shape}")
    faulty = int(true_class) != 0
    onset = float(onset_s) if faulty else math.inf
    if faulty and not math.isfinite(onset):
        raise ValueError(f"a faulty episode (true_class {true_class}) needs a finite onset_s, got {onset_s!r}")
    dt = float(np.median(np.diff(time_s))) if time_s.size > 1 else 0.0
    end_s = time_s[-1] + dt if time_s.size else 0.0
    starts, ends = _runs(alarm)
    false_alarms = 0
    for a, b in zip(starts, ends, strict=True):
        t0, t1 = time_s[a], (time_s[b] if b < time_s.size else end_s)
        outside = min(t1, onset) - t0
        if outside > 0.0:
            false_alarms += 1 + int(outside // protocol.cooldown_s)
    first_alarm = delay = math.nan
    cls_first, credit = 0, 0.0
    if faulty:
        after = starts[time_s[starts] >= onset]
        if after.size:
            k = int(after[0])
            first_alarm = float(time_s[k])
            delay = first_alarm - onset
            cls_first = int(predicted_class[k])
            credit = protocol.credit(delay, cls_first == int(true_class))
    healthy_time = (min(onset, end_s) - time_s[0]) if time_s.size else 0.0
    return EpisodeResult(int(episode_id), int(true_class), onset if faulty else math.nan, float(detectable_from_s),
                         first_alarm, delay, cls_first, credit, false_alarms, max(healthy_time, 0.0))


def _score(results: Sequence[EpisodeResult], protocol: Protocol) -> float:
    n_faulty = sum(r.faulty for r in results)
    if n_faulty == 0:
        return math.nan
    credits = sum(r.credit for r in results)
    false_alarms = sum(r.false_alarms for r in results)
    return 100.0 * (credits - protocol.false_alarm_weight * false_alarms) / n_faulty


def aggregate(results: Sequence[EpisodeResult], protocol: Protocol, n_classes: int, bootstrap: int = 1000,
              seed: int = 0) -> dict:
    """The score and the metrics always reported with it, for a set of episodes, with percentile bootstrap
    confidence intervals (95 %, over episodes, seeded) of the score.

    Delays are over detected faults (median, p90) and censored (a miss counts as ``latest_s``); false alarms
    per hour of healthy operation (healthy episodes and the time before each onset); isolation accuracy at
    first alarm over detected faults; the confusion matrix (true class × class at first alarm, 0 = missed).
    """
    faulty = [r for r in results if r.faulty]
    in_time = [r.detected and r.delay_s <= protocol.latest_s for r in faulty]
    detected = [r for r, ok in zip(faulty, in_time, strict=True) if ok]
    delays = np.array([r.delay_s for r in detected])
    censored = np.array([min(r.delay_s, protocol.latest_s) if r.detected else protocol.latest_s for r in faulty])
    healthy_h = sum(r.healthy_time_s for r in results) / 3600.0
    confusion = np.zeros((n_classes, n_classes), dtype=int)
    for r, ok in zip(faulty, in_time, strict=True):
        confusion[r.true_class, r.class_at_first_alarm if ok else 0] += 1
    healthy = [r for r in results if not r.faulty]
    report = {
        "protocol": asdict(protocol),
        "episodes": len(results), "faulty_episodes": len(faulty), "healthy_episodes": len(healthy),
        "score": _score(results, protocol),
        "event_recall": len(detected) / len(faulty) if faulty else math.nan,
        "false_alarms": int(sum(r.false_alarms for r in results)),
        "false_alarms_per_hour": sum(r.false_alarms for r in results) / healthy_h if healthy_h > 0 else math.nan,
        "healthy_episodes_with_alarm": (sum(r.false_alarms > 0 for r in healthy) / len(healthy)) if healthy
        else math.nan,
        "delay_median_s": float(np.median(delays)) if delays.size else math.nan,
        "delay_p90_s": float(np.percentile(delays, 90)) if delays.size else math.nan,
        "delay_censored_mean_s": float(censored.mean()) if censored.size else math.nan,
        "isolation_accuracy_at_first_alarm": (sum(r.class_at_first_alarm == r.true_class for r in detected)
                                              / len(detected)) if detected else math.nan,
        "confusion_at_first_alarm": confusion.tolist(),
    }
    if bootstrap and faulty:
        rng = np.random.default_rng(seed)
        n = len(results)
        samples = [_score([results[i] for i in rng.integers(0, n, n)], protocol) for _ in range(bootstrap)]
        samples = [s for s in samples if not math.isnan(s)]
        report["score_ci95"] = [float(np.percentile(samples, 2.5)), float(np.percentile(samples, 97.5))]
    return report
