"""The score of a set of evaluated episodes and the metrics always reported with it, overall and per bin
(fault class, severity, ambient temperature, detectability), with bootstrap confidence intervals.

Definitions (`docs/scoring.md`):

- **score** = 100 × (Σ credits − false-alarm weight × Σ false alarms) / number of faulty episodes: 0 for a
  detector that never alarms, 100 for one that alarms at every onset with the right class and never before.
- **event recall**: share of faulty episodes detected within the latest useful time.
- **false alarms per hour** of healthy operation (healthy episodes and the time before each onset), and the
  share of healthy episodes with any alarm.
- **delays** from the onset and from ``detectable_from_s``: median and 90th percentile over the faults
  detected in time; the censored mean from the onset counts a miss as the latest useful time.
- **isolation**: accuracy at first alarm (over detections) and at the latest useful time (over faults), the
  confusion matrix at first alarm, the mean probability given to the true class after the onset.
- **samples**: ``detection_rate`` (alarm's share of the samples after an onset), ``missed_detection_rate``
  (1 − it) and ``false_alarm_rate`` (alarm's share of the samples before an onset or of healthy
  episodes), as in the Tennessee Eastman literature; ``mean_sample_cost``, minus the mean reward of the
  fault-detection environment for the same diagnoses; and the threshold-free `average_precision` of the
  detector's score (AUC-PR, computed by `ema_env.scoring.score`).

Confidence intervals are 95 % percentile-bootstrap intervals over episodes, seeded.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Sequence

import numpy as np

from ema_env.faults import FAULT_CLASSES

from .events import EpisodeResult
from .protocol import Protocol

__all__ = ["aggregate", "average_precision", "BINS"]

#: Bins of the breakdowns: name -> (episode field, edges, labels); episodes outside every edge (NaN) go to
#: the last bin for ``detectability`` (never detectable) and are left out otherwise.
BINS: dict[str, tuple[str, tuple[float, ...], tuple[str, ...]]] = {
    "severity": ("severity", (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 + 1e-12), ("low (< 1/3)", "mid (1/3 to 2/3)",
                                                                       "high (>= 2/3)")),
    "ambient_temperature_degc": ("ambient_temperature_degc", (-math.inf, -10.0, 20.0, 50.0, math.inf),
                                 ("< -10 °C", "-10 to 20 °C", "20 to 50 °C", ">= 50 °C")),
    "detectability": ("detectability_lag_s", (0.0, 0.05, 0.5, 2.0, math.inf),
                      ("within 50 ms", "50 ms to 0.5 s", "0.5 to 2 s", "after 2 s or never")),
}


def average_precision(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the precision-recall curve of ``score`` (n,) for the labels ``positive`` (n,) bool, as the
    average precision Σ (R_k − R_{k−1}) P_k over the distinct thresholds (ties resolved together; NaN if
    there is no positive)."""
    score = np.asarray(score, dtype=float)
    positive = np.asarray(positive, dtype=bool)
    n_pos = int(positive.sum())
    if n_pos == 0:
        return math.nan
    order = np.argsort(-score, kind="stable")
    s, y = score[order], positive[order]
    last_of_tie = np.r_[np.flatnonzero(np.diff(s) != 0.0), s.size - 1]
    tp = np.cumsum(y)[last_of_tie]
    fp = (last_of_tie + 1) - tp
    recall = tp / n_pos
    precision = tp / (tp + fp)
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))


def _columns(results: Sequence[EpisodeResult], protocol: Protocol) -> dict[str, np.ndarray]:
    """The episodes' fields as arrays, plus whether each was detected in time and its detectability lag."""
    cols = {name: np.array([getattr(r, name) for r in results], dtype=float) for name in
            ("true_class", "onset_s", "detectable_from_s", "delay_s", "delay_from_detectable_s", "credit",
             "false_alarms", "healthy_time_s", "fault_samples", "fault_alarm_samples", "healthy_samples",
             "healthy_alarm_samples", "true_class_probability", "cost_sum", "cost_samples", "severity",
             "ambient_temperature_degc", "class_at_first_alarm", "class_at_latest")}
    cols["faulty"] = cols["true_class"] != 0
    with np.errstate(invalid="ignore"):
        cols["in_time"] = cols["faulty"] & (cols["delay_s"] <= protocol.latest_s)
    cols["detectability_lag_s"] = cols["detectable_from_s"] - cols["onset_s"]
    return cols


def _score(credit: np.ndarray, false_alarms: np.ndarray, faulty: np.ndarray, weight: float) -> np.ndarray:
    """The score along the last axis (NaN where there is no faulty episode)."""
    n_faulty = faulty.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n_faulty > 0, 100.0 * (credit.sum(axis=-1) - weight * false_alarms.sum(axis=-1))
                        / np.maximum(n_faulty, 1), np.nan)


def _ci(samples: np.ndarray) -> list[float]:
    samples = samples[np.isfinite(samples)]
    if samples.size == 0:
        return [math.nan, math.nan]
    return [float(np.percentile(samples, 2.5)), float(np.percentile(samples, 97.5))]


def _ratio(num: float, den: float) -> float:
    return float(num) / float(den) if den > 0 else math.nan


def _stat(values: np.ndarray, fn) -> float:
    values = values[np.isfinite(values)]
    return float(fn(values)) if values.size else math.nan


def _metrics(c: dict[str, np.ndarray], idx: np.ndarray, protocol: Protocol, bootstrap: int,
             rng: np.random.Generator, full: bool) -> dict:
    """The metrics of the episodes ``idx`` of the columns ``c``; ``full``: every metric, else the bins'."""
    faulty, in_time = c["faulty"][idx], c["in_time"][idx]
    healthy_h = c["healthy_time_s"][idx].sum() / 3600.0
    n_faulty = int(faulty.sum())
    delays = c["delay_s"][idx][in_time]
    out = {
        "episodes": int(idx.size), "faulty_episodes": n_faulty, "healthy_episodes": int(idx.size - n_faulty),
        "score": float(_score(c["credit"][idx], c["false_alarms"][idx], faulty, protocol.false_alarm_weight)),
        "event_recall": _ratio(in_time.sum(), n_faulty),
        "false_alarms": int(c["false_alarms"][idx].sum()),
        "false_alarms_per_hour": _ratio(c["false_alarms"][idx].sum(), healthy_h),
        "delay_median_s": _stat(delays, np.median),
    }
    if bootstrap and n_faulty:
        draw = idx[rng.integers(0, idx.size, (bootstrap, idx.size))]
        out["score_ci95"] = _ci(_score(c["credit"][draw], c["false_alarms"][draw], c["faulty"][draw],
                                       protocol.false_alarm_weight))
        with np.errstate(invalid="ignore", divide="ignore"):
            out["event_recall_ci95"] = _ci(c["in_time"][draw].sum(axis=1) / c["faulty"][draw].sum(axis=1))
    if not full:
        return out
    healthy = ~faulty
    censored = np.where(in_time, c["delay_s"][idx], protocol.latest_s)[faulty]
    detected_cls = c["class_at_first_alarm"][idx][in_time]
    true_detected = c["true_class"][idx][in_time]
    fault_samples = c["fault_samples"][idx][faulty].sum()
    detection_rate = _ratio(c["fault_alarm_samples"][idx][faulty].sum(), fault_samples)
    n_classes = len(FAULT_CLASSES)
    confusion = np.zeros((n_classes, n_classes), dtype=int)
    for true, got, ok in zip(c["true_class"][idx][faulty], c["class_at_first_alarm"][idx][faulty],
                             in_time[faulty], strict=True):
        confusion[int(true), int(got) if ok else 0] += 1
    out.update({
        "healthy_episodes_with_alarm": _ratio((c["false_alarms"][idx][healthy] > 0).sum(), healthy.sum()),
        "delay_p90_s": _stat(delays, lambda v: np.percentile(v, 90)),
        "delay_censored_mean_s": _stat(censored, np.mean),
        "delay_from_detectable_median_s": _stat(c["delay_from_detectable_s"][idx][in_time], np.median),
        "delay_from_detectable_p90_s": _stat(c["delay_from_detectable_s"][idx][in_time],
                                             lambda v: np.percentile(v, 90)),
        "isolation_accuracy_at_first_alarm": _ratio((detected_cls == true_detected).sum(), in_time.sum()),
        "isolation_accuracy_at_latest": _ratio((c["class_at_latest"][idx][faulty]
                                                == c["true_class"][idx][faulty]).sum(), n_faulty),
        "true_class_probability_mean": _stat(c["true_class_probability"][idx][faulty], np.mean),
        "confusion_at_first_alarm": confusion.tolist(),
        "detection_rate": detection_rate,
        "missed_detection_rate": 1.0 - detection_rate if math.isfinite(detection_rate) else math.nan,
        "false_alarm_rate": _ratio(c["healthy_alarm_samples"][idx].sum(), c["healthy_samples"][idx].sum()),
        "mean_sample_cost": _ratio(c["cost_sum"][idx].sum(), c["cost_samples"][idx].sum()),
    })
    return out


def _bin_indices(c: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """Episode indices of every bin of every breakdown (`BINS`, and one bin per class)."""
    faulty = c["faulty"]
    bins = {"fault_class": {name: np.flatnonzero(c["true_class"] == k) for k, name in enumerate(FAULT_CLASSES)}}
    for breakdown, (field, edges, labels) in BINS.items():
        values = c[field]
        keep = faulty if breakdown != "ambient_temperature_degc" else np.ones_like(faulty)
        where = np.digitize(values, edges[1:-1], right=False)
        unknown = ~np.isfinite(values)
        if breakdown == "detectability":
            where[unknown] = len(labels) - 1
            unknown[:] = False
        bins[breakdown] = {label: np.flatnonzero(keep & ~unknown & (where == j)) for j, label in enumerate(labels)}
    return bins


def aggregate(results: Sequence[EpisodeResult], protocol: Protocol, n_classes: int | None = None,
              bootstrap: int = 1000, seed: int = 0, breakdowns: bool = True) -> dict:
    """The score and every metric of `results` (module docstring), with ``score_ci95`` and
    ``event_recall_ci95`` from ``bootstrap`` resamples (0: none) seeded by ``seed``, and, with
    ``breakdowns``, ``bins``: breakdown → bin label → the score, recall and false alarms of its episodes
    with their intervals (faulty episodes only, except for the fault class ``healthy`` and the ambient
    temperature bins)."""
    if n_classes is not None and n_classes != len(FAULT_CLASSES):
        raise ValueError(f"n_classes must be {len(FAULT_CLASSES)} (ema_env.faults.FAULT_CLASSES), got {n_classes}")
    if not results:
        raise ValueError("aggregate needs at least one episode result")
    rng = np.random.default_rng(seed)
    c = _columns(results, protocol)
    report = {"protocol": asdict(protocol), **_metrics(c, np.arange(len(results)), protocol, bootstrap, rng, True)}
    if breakdowns:
        report["bins"] = {name: {label: _metrics(c, idx, protocol, bootstrap, rng, False)
                                 for label, idx in bins.items() if idx.size}
                          for name, bins in _bin_indices(c).items()}
    return report
