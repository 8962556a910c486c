"""The detector contract: scikit-learn conventions, a causal batch ``detect`` and a streaming ``update``.

``__init__`` only stores its arguments; ``fit(train, val)`` learns from the train split (and sets any
operating threshold from train and val only), returns ``self``, and fitted attributes end in ``_``.
At every sample a detector gives a score (higher: more faulty), an alarm and class probabilities, each
using only the samples up to that one (the scorer checks it, `ema_env.scoring.check_causality`):

- in batch, ``detect(episode)`` over a whole episode;
- streaming, ``reset(channels, sample_period_s)`` at the start of an episode, then ``update(sample)`` for
  every new sample (how a detector runs as a policy of ``ema_env/FaultDetection-v0``,
  `ema_env.scoring.DetectorPolicy`).

A detector overrides at least one of the two: the base class gives ``detect`` from ``update`` (a loop over
the samples) and ``update`` from ``detect`` (rerun on the samples so far, slow but exact). Both must agree;
the baselines implement both and their tests check it.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ema_env.faults import FAULT_CLASSES

__all__ = ["Detector", "N_CLASSES", "one_hot"]

#: Classes a detector reports probabilities for, in `ema_env.faults.FAULT_CLASSES` order (0: healthy).
N_CLASSES = len(FAULT_CLASSES)


def one_hot(classes: np.ndarray) -> np.ndarray:
    """Probabilities (n, N_CLASSES) that give all the mass to ``classes`` (n,) int."""
    classes = np.asarray(classes, dtype=int)
    proba = np.zeros((classes.size, N_CLASSES))
    proba[np.arange(classes.size), classes] = 1.0
    return proba


class Detector:
    """Base of the detectors: override `detect` or `update` (and `fit` if the detector learns)."""

    #: Short name used in reports and on the command line.
    name = "detector"
    #: Whether the detector reads the labels (only the oracle, a sanity row): never on a leaderboard.
    uses_labels = False
    #: Whether the detector is a sanity row (bounds the scores, never competes on the leaderboard).
    sanity = False

    def fit(self, train: Any, val: Any | None = None) -> Detector:
        """Learn from ``train`` (an `ema_env.data.FaultDataset`); thresholds from ``train`` and ``val`` only."""
        return self

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Score (n,), alarm (n,) bool and class probabilities (n, N_CLASSES) of every sample of
        ``episode`` (``time_s`` (n,) [s], ``X`` (n, channels) in SI, ``channels``), causally."""
        if type(self).update is Detector.update:
            raise NotImplementedError(f"{type(self).__name__} must override detect() or update()")
        time_s = np.asarray(episode["time_s"], dtype=float)
        period = float(time_s[1] - time_s[0]) if time_s.size > 1 else 1.0e-3
        self.reset(episode["channels"], period)
        n = time_s.size
        score, alarm, proba = np.zeros(n), np.zeros(n, dtype=bool), np.zeros((n, N_CLASSES))
        for k, sample in enumerate(np.asarray(episode["X"], dtype=float)):
            score[k], alarm[k], proba[k] = self.update(sample)
        return score, alarm, proba

    def reset(self, channels: Sequence[str], sample_period_s: float) -> None:
        """Start a stream of samples of ``channels`` (names, in the order of ``update``'s samples), one every
        ``sample_period_s`` [s]."""
        self._stream = {"channels": tuple(channels), "period": float(sample_period_s), "samples": []}

    def update(self, sample: np.ndarray) -> tuple[float, bool, np.ndarray]:
        """Score, alarm and class probabilities (N_CLASSES,) after one more ``sample`` (len(channels),) in SI."""
        if type(self).detect is Detector.detect:
            raise NotImplementedError(f"{type(self).__name__} must override detect() or update()")
        stream = getattr(self, "_stream", None)
        if stream is None:
            raise RuntimeError(f"detector {self.name!r}: call reset(channels, sample_period_s) before update()")
        stream["samples"].append(np.asarray(sample, dtype=float))
        n = len(stream["samples"])
        episode = {"time_s": np.arange(n) * stream["period"], "X": np.vstack(stream["samples"]),
                   "channels": stream["channels"]}
        score, alarm, proba = self.detect(episode)
        return float(score[-1]), bool(alarm[-1]), np.asarray(proba[-1], dtype=float)

    def get_params(self) -> dict[str, Any]:
        """The constructor's arguments (scikit-learn convention)."""
        return {k: v for k, v in vars(self).items() if not k.endswith("_") and not k.startswith("_")}
