"""CUSUM on the residual statistics of `detectors.residual`: it accumulates how far each statistic exceeds its
healthy reference level, so that a small but lasting excess (a partial jam, a slow free-play, a cooling loss)
raises an alarm that a threshold on the statistic itself would miss or raise late.

For each statistic s of `detectors.residual.STATISTICS` (the same healthy model, residuals and persistence as
`detectors.residual.Residual`), with its healthy reference level q (fitted):

    g_k = max(0, g_{k−1} + s_k / q − drift),  g_{−1} = 0       [-, in units of q times samples]

computed as g_k = C_k − min(0, min_{j<=k} C_j) with C_k = Σ_{j<=k} (s_j / q − drift) (the same recursion),
and an alarm when g_k exceeds its threshold h. Isolation is `detectors.residual.isolate` on g/h.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .residual import (
    STATISTICS,
    Residual,
    _real,
    fit_thresholds,
    noise_floor,
)

__all__ = ["Cusum", "cusum"]


def cusum(values: np.ndarray, drift: float | np.ndarray, state: dict) -> np.ndarray:
    """One-sided CUSUM of ``values`` (n, m, ...) along axis 1 with ``drift`` subtracted from every sample;
    ``state`` carries ``sum`` and ``low`` (n, ...) across blocks (zeros at the start)."""
    steps = values - drift
    c = np.cumsum(np.concatenate([state["sum"][:, None], steps], axis=1), axis=1)[:, 1:]
    low = np.minimum.accumulate(np.concatenate([state["low"][:, None], c], axis=1), axis=1)[:, 1:]
    state["sum"], state["low"] = c[:, -1].copy(), low[:, -1].copy()
    return c - low


class Cusum(Residual):
    """CUSUM of the residual statistics (module docstring).

    Parameters, besides those of `detectors.residual.Residual`:

    - ``reference_quantile``: quantile of each statistic over the healthy train/val samples taken as its
      reference level q [-];
    - ``drift``: amount subtracted per sample from s/q [-]: 1 accumulates only what exceeds the reference.

    Fitted: ``reference_`` (len(STATISTICS),) in the units of `STATISTICS`, ``thresholds_`` (len(STATISTICS),)
    the CUSUM thresholds h [-] for ``target_false_alarm_rate`` on the whole healthy episodes, ``sample_period_s_``,
    ``healthy_alarm_fraction_`` (share of those episodes whose CUSUM reaches a threshold).
    """

    name = "cusum"

    def __init__(self, target_false_alarm_rate: float = 0.02, threshold_margin: float = 1.1,
                 reference_quantile: float = 0.999, drift: float = 1.0, persistence_s: float = 0.005,
                 free_run_deflection_m: float = 1.25e-3, settle_m: float = 1.0e-3, jam_confirm_s: float = 0.01,
                 wear_confirm_s: float = 0.1, stall_torque_fraction: float = 0.9) -> None:
        super().__init__(target_false_alarm_rate, threshold_margin, persistence_s, free_run_deflection_m, settle_m,
                         jam_confirm_s, wear_confirm_s, stall_torque_fraction)
        self.reference_quantile = reference_quantile
        self.drift = drift

    def _check_params(self) -> None:
        super()._check_params()
        _real(type(self).__name__, "reference_quantile", self.reference_quantile, 0.0, 1.0)
        _real(type(self).__name__, "drift", self.drift, 0.0, strict=False)

    def _fitted(self) -> None:
        if not hasattr(self, "reference_"):
            raise RuntimeError(f"detector {self.name!r}: call fit(train, val) before detect() or reset()")

    def _start(self, first: np.ndarray, n: int) -> dict:
        state = super()._start(first, n)
        state["cusum"] = {"sum": np.zeros((n, len(STATISTICS))), "low": np.zeros((n, len(STATISTICS)))}
        return state

    def _cusum(self, state: dict, statistics: np.ndarray) -> np.ndarray:
        return cusum(statistics / self.reference_, self.drift, state["cusum"])

    def _ratios(self, state: dict, statistics: np.ndarray) -> np.ndarray:
        return self._cusum(state, statistics) / self.thresholds_

    def fit(self, train: Any, val: Any | None = None) -> Cusum:
        """Reference levels and CUSUM thresholds from the healthy segments of ``train`` and ``val``."""
        segments, whole = [], []
        for is_whole, stats in self._healthy_statistics(self._fit_datasets(train, val)):
            segments.append(stats[:, :len(STATISTICS)])
            whole.append(is_whole)
        if not segments:
            raise ValueError(f"{type(self).__name__}.fit: train and val hold no healthy samples to fit on")
        samples = np.concatenate(segments)
        self.reference_ = np.maximum(np.quantile(samples, self.reference_quantile, axis=0), noise_floor())
        maxima = []
        for seg in segments:
            state = {"sum": np.zeros((1, len(STATISTICS))), "low": np.zeros((1, len(STATISTICS)))}
            maxima.append(cusum(seg[None] / self.reference_, self.drift, state)[0].max(axis=0))
        maxima = np.array(maxima)
        # at least the excess of one reference level held over the persistence
        shape = np.maximum(fit_thresholds(maxima, self.target_false_alarm_rate, 1.0),
                           float(self._samples(self.persistence_s)))
        # a CUSUM grows with the time it runs: the segments before a fault's onset are shorter than a whole
        # episode and alarm less often, so the thresholds are scaled together until at most the target share
        # of the whole healthy episodes (all segments where there are none) reaches any of them
        whole = np.array(whole, dtype=bool)
        calibration = maxima[whole] if whole.any() else maxima
        excess = np.sort(np.max(calibration / shape, axis=1))[::-1]
        allowed = int(math.floor(self.target_false_alarm_rate * excess.size + 1e-9))
        scale = max(1.0, float(excess[allowed])) if allowed < excess.size else 1.0
        self.thresholds_ = shape * scale * self.threshold_margin
        self.healthy_alarm_fraction_ = float(np.mean(np.any(calibration >= self.thresholds_, axis=1)))
        return self
