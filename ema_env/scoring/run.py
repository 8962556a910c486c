"""Scoring a detector on a dataset split: every episode's causal outputs checked, evaluated and aggregated.

A detector is any object with ``name`` and ``detect(episode) -> (score, alarm, proba)`` (the contract of
`detectors.base.Detector`; `ema_env` never imports `detectors`). ``episode`` is a dict with ``time_s`` (n,)
[s], ``X`` (n, channels) in SI and ``channels``; a detector whose ``uses_labels`` is true (the oracle, a
sanity row only) also gets ``class_id`` and ``fault_active``. ``proba`` (n, n_classes) gives the class at
each sample: healthy (0) unless the alarm is on, then the most probable fault class.

Causality is enforced: the scorer reruns random truncated prefixes of episodes and refuses, by name, a
detector whose outputs on a prefix differ from those of the whole episode. Fitting (`fit_detector`) sees
the train and val splits only: a detector that opens any other split of the dataset while it fits (to set
a threshold or a normalisation on test data) is refused by name.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

import ema_env
import ema_env.data
from ema_env.data.dataset import FaultDataset, record_opened_splits
from ema_env.data.store import read_manifest
from ema_env.faults import FAULT_CLASSES

from .events import evaluate_episode
from .metrics import aggregate, average_precision
from .protocol import PROFILES, Protocol

__all__ = ["score", "fit_detector", "detector_outputs", "check_causality"]

#: The splits a detector may learn from.
FIT_SPLITS = ("train", "val")


def _name(detector: Any) -> str:
    return getattr(detector, "name", type(detector).__name__)


def fit_detector(detector: Any, root: str | Path, verify: bool = True) -> Any:
    """``detector.fit(train, val)`` on the dataset in ``root`` (checked first unless ``verify`` is false: the
    caller has checked it); the fitted detector. ValueError naming the
    detector if it opens any split other than train and val while fitting, or if ``fit`` does not return
    the detector (scikit-learn convention)."""
    if verify:
        train = ema_env.data.load(root, split="train")
    else:                                                             # the caller has verified the dataset
        train = FaultDataset(root, "train", read_manifest(Path(root)))
    val = FaultDataset(train.root, "val", train.manifest)
    with record_opened_splits() as opened:
        fitted = detector.fit(train, val)
    leaked = sorted({split for _, split in opened if split not in FIT_SPLITS})
    if leaked:
        raise ValueError(f"detector {_name(detector)!r} opened split(s) {', '.join(leaked)} while fitting: "
                         f"thresholds, statistics and normalisation may come from {' and '.join(FIT_SPLITS)} only")
    if fitted is not detector:
        raise ValueError(f"detector {_name(detector)!r}: fit() must return the detector itself, got {fitted!r}")
    return detector


def detector_outputs(detector: Any, episode: dict, with_proba: bool = False) -> tuple[np.ndarray, ...]:
    """The detector's score (n,), alarm (n,) bool and reported class (n,) on ``episode`` (and its
    probabilities (n, classes) with ``with_proba``), validated: a wrong length, a non-finite value or an
    unknown class is a ValueError naming the detector."""
    name = _name(detector)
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
    return (score, alarm, cls, proba) if with_proba else (score, alarm, cls)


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
            name = _name(detector)
            raise ValueError(f"detector {name!r} is not causal: its outputs on the first {cut} samples of episode "
                             f"{int(episode_id)} change when the later samples are present")


def score(detector: Any, dataset: Any, protocol: Protocol | str = "standard", causality_checks: int = 3,
          bootstrap: int = 1000, seed: int = 0) -> dict:
    """The report of the fitted ``detector`` on ``dataset`` (an `ema_env.data.FaultDataset` split): the score
    and its metrics (`ema_env.scoring.metrics.aggregate`), the AUC-PR of its score over the samples (a
    sample after an onset is positive), its compute time per sample, the per-episode results, the
    protocol, and the versions and dataset hash."""
    if isinstance(protocol, str):
        if protocol not in PROFILES:
            raise ValueError(f"protocol must be one of {sorted(PROFILES)} or a Protocol, got {protocol!r}")
        protocol = PROFILES[protocol]
    check_causality(detector, dataset, causality_checks, seed)
    table = dataset.episodes
    cols = {name: table.column(name).to_numpy(zero_copy_only=False) for name in
            ("episode_id", "fault_class_id", "fault_onset_s", "detectable_from_s", "severity",
             "ambient_temperature_degc")}
    results, scores, positives = [], [], []
    compute_s, n_samples = 0.0, 0
    for k, episode_id in enumerate(cols["episode_id"]):
        inputs = _inputs(dataset, episode_id, detector)
        start = time.perf_counter()
        sample_score, alarm, cls, proba = detector_outputs(detector, inputs, with_proba=True)
        compute_s += time.perf_counter() - start
        n_samples += alarm.size
        true_class = int(cols["fault_class_id"][k])
        onset = float(cols["fault_onset_s"][k]) if true_class else math.inf
        results.append(evaluate_episode(inputs["time_s"], alarm, cls, true_class, onset, protocol,
                                        episode_id=int(episode_id),
                                        detectable_from_s=float(cols["detectable_from_s"][k]), proba=proba,
                                        severity=float(cols["severity"][k]) if true_class else math.nan,
                                        ambient_temperature_degc=float(cols["ambient_temperature_degc"][k])))
        scores.append(sample_score)
        positives.append(inputs["time_s"] >= onset)
    report = aggregate(results, protocol, bootstrap=bootstrap, seed=seed)
    positive = np.concatenate(positives)
    report.update(auc_pr=average_precision(np.concatenate(scores), positive),
                  auc_pr_chance=float(positive.mean()), compute_time_per_sample_s=compute_s / max(n_samples, 1),
                  detector=_name(detector), sanity=bool(getattr(detector, "sanity", False)),
                  split=dataset.split, dataset=dataset.manifest["name"], recipe_hash=dataset.manifest["recipe_hash"],
                  manifest_sha256=dataset.manifest_sha256, ema_env_version=ema_env.__version__,
                  episodes_results=[r.to_dict() for r in results])
    return report
