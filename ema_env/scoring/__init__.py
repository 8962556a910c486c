"""The scoring protocol of fault detection and isolation: event-level, delay-aware, with the false alarms
counted and the constants published and versioned (`Protocol`, `PROFILES`)."""

from ema_env.scoring.events import EpisodeResult, evaluate_episode
from ema_env.scoring.metrics import aggregate, average_precision
from ema_env.scoring.policy import DetectorPolicy, run_episode
from ema_env.scoring.protocol import PROFILES, PROTOCOL_VERSION, Protocol
from ema_env.scoring.run import check_causality, detector_outputs, fit_detector, score

__all__ = ["Protocol", "PROFILES", "PROTOCOL_VERSION", "EpisodeResult", "evaluate_episode", "aggregate", "score",
           "fit_detector", "check_causality", "detector_outputs", "average_precision",
           "DetectorPolicy", "run_episode"]
