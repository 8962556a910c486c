"""The detector contract: scikit-learn conventions and a causal batch ``detect``.

``__init__`` only stores its arguments; ``fit(train, val)`` learns from the train split (and sets any
operating threshold from train and val only), returns ``self``, and fitted attributes end in ``_``;
``detect(episode)`` returns, for every sample of the episode, a score, an alarm and class probabilities,
each using only the samples up to that one (the scorer checks it, `ema_env.scoring.check_causality`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ema_env.faults import FAULT_CLASSES

__all__ = ["Detector", "N_CLASSES"]

#: Classes a detector reports probabilities for, in `ema_env.faults.FAULT_CLASSES` order (0: healthy).
N_CLASSES = len(FAULT_CLASSES)


class Detector:
    """Base of the detectors: override `detect` (and `fit` if the detector learns)."""

    #: Short name used in reports and on the command line.
    name = "detector"
    #: Whether the detector reads the labels (only the oracle, a sanity row): never on a leaderboard.
    uses_labels = False

    def fit(self, train: Any, val: Any | None = None) -> Detector:
        """Learn from ``train`` (an `ema_env.data.FaultDataset`); thresholds from ``train`` and ``val`` only."""
        return self

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Score (n,), alarm (n,) bool and class probabilities (n, N_CLASSES) of every sample of
        ``episode`` (``time_s`` (n,) [s], ``X`` (n, channels) in SI, ``channels``), causally."""
        raise NotImplementedError

    def get_params(self) -> dict[str, Any]:
        """The constructor's arguments (scikit-learn convention)."""
        return {k: v for k, v in vars(self).items() if not k.endswith("_")}
