"""Scoring a detector on a dataset split: every episode's causal outputs checked, evaluated and aggregated.

A detector is any object with ``name`` and ``detect(episode) -> (score, alarm, proba)`` (the contract of
`detectors.base.Detector`; `ema_env` never imports `detectors`). ``episode`` is a dict with ``time_s`` (n,)
[s], ``X`` (n, channels) in SI and ``channels``; a detector whose ``uses_labels`` is true (the oracle, a
sanity row only) also gets ``class_id`` and ``fault_active``. ``proba`` (n, n_classes) gives the class at
each sample: healthy (0) unless the alarm is on, then the most probable fault class.

Causality is enforced: the scorer reruns random truncated prefixes of episodes and refuses, by name, a
detector whose outputs on a prefix differ from those of the whole episode.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import ema_env
from ema_env.faults import FAULT_CLASSES

from .events import aggregate, evaluate_episode
from .protocol import PROFILES, Protocol

__all__ = ["score", "detector_outputs", "check_causality"]


def detector_outputs(detector: Any, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The detector's score (n,), alarm (n,) bool and reported class (n,) on ``episode``, validated: a wrong
    length, a non-finite value or an unknown class is a ValueError naming the detector."""
    name = getattr(detector, "name", type(detector).__name__)
    n = episode["time_s"].size
    try:
        score, alarm, proba = detector.detect(episode)
    except (TypeError, ValueError) as e:
        raise ValueError(f"detector {name!r}: detect() must return (score, alarm, proba): {e}") from e
    score, alarm, proba = np.asarray(score, dtype=float), np.asarray(alarm), np.asarray(proba, dtype=float)
    n_classes = len(FAULT_CLASSES)
    if score.shape != (n,) or alarm.shape != (n,) or proba.shape != (n, n_classes):
        raise ValueError(f"detector {name!r}: outputs must have shapes ({n},), ({n},) and ({n}, {n_classes}) for "
                         f"an episode of {n} samples, got {score.shape}, {alarm.shape}, {proba.shape}")
    if alarm.dtype != bool:
        raise ValueError(f"detector {name!r}: alarm must be boolean, got dtype {alarm.dtype}")
    if not (np.all(np.isfinite(score)) and np.all(np.isfinite(proba))):
        raise ValueError(f"detector {name!r}: score and proba must be finite (no NaN or inf)")
    cls = np.where(alarm, 1 + np.argmax(proba[:, 1:], axis=1), 0)
    return score, alarm, cls


def _inputs(dataset: Any, episode_id: int, detector: Any) -> dict:
    e = dataset.episode(int(episode_id))
    inputs = {"time_s": e["time_s"], "X": e["X"], "channels": tuple(dataset.channels)}
    if getattr(detector, "uses_labels", False):
        inputs.update(class_id=e["class_id"], fault_active=e["fault_active"])
    return inputs


def check_causality(detector: Any, dataset: Any, checks: int = 3, seed: int = 0) -> None:
    """Refuse (ValueError naming it) a detector whose outputs on random truncated prefixes of random episodes
    differ from its outputs on the whole episodes."""
    rng = np.random.default_rng(seed)
    ids = dataset.episode_ids
    for episode_id in rng.choice(ids, size=min(checks, ids.size), replace=False):
        full = _inputs(dataset, episode_id, detector)
        n = full["time_s"].size
        cut = int(rng.integers(max(2, n // 10), n))
        prefix = {k: (v[:cut] if isinstance(v, np.ndarray) else v) for k, v in full.items()}
        whole, part = detector_outputs(detector, full), detector_outputs(detector, prefix)
        if not all(np.array_equal(w[:cut], p) for w, p in zip(whole, part, strict=True)):
            name = getattr(detector, "name", type(detector).__name__)
            raise ValueError(f"detector {name!r} is not causal: its outputs on the first {cut} samples of episode "
                             f"{int(episode_id)} change when the later samples are present")


def score(detector: Any, dataset: Any, protocol: Protocol | str = "standard", causality_checks: int = 3,
          bootstrap: int = 1000, seed: int = 0) -> dict:
    """The report of ``detector`` on ``dataset`` (an `ema_env.data.FaultDataset` split): the score and its
    metrics (`aggregate`), the per-episode results, the protocol, and the versions and dataset hash."""
    if isinstance(protocol, str):
        if protocol not in PROFILES:
            raise ValueError(f"protocol must be one of {sorted(PROFILES)} or a Protocol, got {protocol!r}")
        protocol = PROFILES[protocol]
    check_causality(detector, dataset, causality_checks, seed)
    table = dataset.episodes
    cols = {name: table.column(name).to_numpy(zero_copy_only=False) for name in
            ("episode_id", "fault_class_id", "fault_onset_s", "detectable_from_s")}
    results = []
    for k, episode_id in enumerate(cols["episode_id"]):
        inputs = _inputs(dataset, episode_id, detector)
        _, alarm, cls = detector_outputs(detector, inputs)
        true_class = int(cols["fault_class_id"][k])
        onset = float(cols["fault_onset_s"][k]) if true_class else math.inf
        results.append(evaluate_episode(inputs["time_s"], alarm, cls, true_class, onset, protocol,
                                        episode_id=int(episode_id),
                                        detectable_from_s=float(cols["detectable_from_s"][k])))
    report = aggregate(results, protocol, len(FAULT_CLASSES), bootstrap=bootstrap, seed=seed)
    report.update(detector=getattr(detector, "name", type(detector).__name__), split=dataset.split,
                  dataset=dataset.manifest["name"], recipe_hash=dataset.manifest["recipe_hash"],
                  ema_env_version=ema_env.__version__, episodes_results=[r.to_dict() for r in results])
    return report
