"""The scoring protocol's published constants, versioned with the scorer: a change of any constant is a
new protocol version, so that scores computed under one version stay comparable.

The primary score is event-level and delay-aware (`ema_env.scoring.events`): each faulty episode earns a
credit for its first correct alarm after the onset, 1 within ``grace_s``, decaying linearly to 0 at
``latest_s`` after the onset, times ``isolation_factor`` when the class at the first alarm is wrong; every
false alarm costs ``false_alarm_weight``. Two further profiles weight false alarms or misses more.

The sample-level cost (``false_alarm_cost``, ``missed_detection_cost``, ``wrong_isolation_cost``) is the
fault-detection environment's reward, with its defaults (`ema_env.envs.task_fd.DIAGNOSIS_COSTS`): one
definition, `ema_env.envs.task_fd.diagnosis_cost`, serves the environment and the scorer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ema_env.envs.task_fd import DIAGNOSIS_COSTS

__all__ = ["Protocol", "PROFILES", "PROTOCOL_VERSION"]

#: Version of the scoring protocol (its constants and definitions).
PROTOCOL_VERSION = "1.0"


@dataclass(frozen=True)
class Protocol:
    """Constants of the event-level score (times in s)."""

    name: str = "standard"
    grace_s: float = 0.05
    """A first correct alarm within this time after the onset earns the full credit: the fastest physical
    signatures (a jam, a free-run) show within tens of milliseconds."""
    latest_s: float = 2.0
    """After this time from the onset an alarm earns nothing: the fault counts as missed."""
    isolation_factor: float = 0.5
    """Factor on the credit when the class at the first alarm is wrong."""
    false_alarm_weight: float = 0.5
    """Cost of one false alarm, in units of one fault's full credit."""
    cooldown_s: float = 1.0
    """A continuous false alarm counts once per this much time."""
    false_alarm_cost: float = DIAGNOSIS_COSTS["false_alarm_cost"]
    """Sample cost of reporting a fault while there is none (as the environment's reward)."""
    missed_detection_cost: float = DIAGNOSIS_COSTS["missed_detection_cost"]
    """Sample cost of reporting healthy after the onset."""
    wrong_isolation_cost: float = DIAGNOSIS_COSTS["wrong_isolation_cost"]
    """Sample cost of reporting another fault class after the onset."""
    version: str = PROTOCOL_VERSION

    def __post_init__(self) -> None:
        for name in ("grace_s", "latest_s", "isolation_factor", "false_alarm_weight", "cooldown_s", *DIAGNOSIS_COSTS):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"Protocol.{name} must be a finite number, got {value!r}")
        if not 0.0 <= self.grace_s < self.latest_s:
            raise ValueError(f"Protocol needs 0 <= grace_s < latest_s, got {self.grace_s!r}, {self.latest_s!r}")
        if not 0.0 <= self.isolation_factor < 1.0:
            raise ValueError(f"Protocol.isolation_factor must be in [0, 1), got {self.isolation_factor!r}")
        if self.false_alarm_weight <= 0.0 or self.cooldown_s <= 0.0:
            raise ValueError("Protocol.false_alarm_weight and cooldown_s must be > 0, got "
                             f"{self.false_alarm_weight!r}, {self.cooldown_s!r}")
        for name in DIAGNOSIS_COSTS:
            if getattr(self, name) < 0.0:
                raise ValueError(f"Protocol.{name} must be >= 0, got {getattr(self, name)!r}")

    def credit(self, delay_s: float, correct_class: bool) -> float:
        """Credit of a first alarm ``delay_s`` after the onset [-]: 1 within the grace time, then linear to
        0 at the latest useful time, times the isolation factor when the class is wrong."""
        if not math.isfinite(delay_s) or delay_s < 0.0 or delay_s > self.latest_s:
            return 0.0
        credit = 1.0 if delay_s <= self.grace_s else (self.latest_s - delay_s) / (self.latest_s - self.grace_s)
        return credit if correct_class else credit * self.isolation_factor


#: The published profiles: the standard one, and two that weight false alarms or misses more.
PROFILES: dict[str, Protocol] = {
    "standard": Protocol(),
    "low_false_alarm": Protocol(name="low_false_alarm", false_alarm_weight=2.0),
    "low_miss": Protocol(name="low_miss", false_alarm_weight=0.2, latest_s=4.0),
}
