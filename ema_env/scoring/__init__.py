"""The scoring protocol of fault detection and isolation: event-level, delay-aware, with the false alarms
counted and the constants published and versioned (`Protocol`, `PROFILES`)."""

from ema_env.scoring.events import EpisodeResult, aggregate, evaluate_episode
from ema_env.scoring.protocol import PROFILES, PROTOCOL_VERSION, Protocol
from ema_env.scoring.run import check_causality, detector_outputs, score

__all__ = ["Protocol", "PROFILES", "PROTOCOL_VERSION", "EpisodeResult", "evaluate_episode", "aggregate", "score",
           "check_causality", "detector_outputs"]
