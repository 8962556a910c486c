"""Sanity rows that bound every score: never alarm (0), always alarm (far below 0), and the oracle that
reads the labels (100; it tests the scorer and never competes)."""

from __future__ import annotations

import numpy as np

from .base import N_CLASSES, Detector

__all__ = ["Never", "Always", "Oracle"]


def _one_hot(classes: np.ndarray) -> np.ndarray:
    proba = np.zeros((classes.size, N_CLASSES))
    proba[np.arange(classes.size), classes] = 1.0
    return proba


class Never(Detector):
    """Never alarms: the score's zero."""

    name = "never"

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = episode["time_s"].size
        return np.zeros(n), np.zeros(n, dtype=bool), _one_hot(np.zeros(n, dtype=int))


class Always(Detector):
    """Alarms at every sample, reporting ``fault_class``: what alarming all the time scores."""

    name = "always"

    def __init__(self, fault_class: int = 1) -> None:
        self.fault_class = fault_class

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = episode["time_s"].size
        return np.ones(n), np.ones(n, dtype=bool), _one_hot(np.full(n, self.fault_class))


class Oracle(Detector):
    """Reads the labels: alarms from the onset on with the true class (the score's 100)."""

    name = "oracle"
    uses_labels = True

    def detect(self, episode: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        active = np.asarray(episode["fault_active"], dtype=bool)
        return active.astype(float), active, _one_hot(np.asarray(episode["class_id"], dtype=int))
