"""The four model levels of the MPT (paper Table 1) as presets of effect choices, with the same ports.

A level is not a class of its own: it says which friction law, which compliance law, whether the thermal
port is on and whether faults may be injected. Every level takes the same inputs (position command, air
load, extra torque) and gives the same output channels.
"""

from __future__ import annotations

from dataclasses import dataclass

from ema_env.kernel.layout import (
    COMPLIANCE_BACKLASH,
    COMPLIANCE_LINEAR,
    COMPLIANCE_RIGID,
    FRICTION_KARAM,
    FRICTION_NONE,
    FRICTION_VISCOUS,
)

__all__ = ["Level", "LEVELS", "get_level"]


@dataclass(frozen=True)
class Level:
    """Effect choices of one model level."""

    name: str
    friction_law: int
    compliance_law: int
    thermal: bool
    faults: bool
    description: str

    @property
    def laws(self) -> tuple[int, int, bool, bool]:
        """The level's effect laws as the kernel takes them (indexed by `ema_env.kernel.layout.LAW_*`)."""
        return self.friction_law, self.compliance_law, self.thermal, self.faults


LEVELS: dict[str, Level] = {
    "functional": Level("functional", FRICTION_NONE, COMPLIANCE_RIGID, False, False,
                        "perfect nut-screw (eqs. 1-2), rigid, rotor and surface inertia reflected"),
    "basic": Level("basic", FRICTION_VISCOUS, COMPLIANCE_LINEAR, False, False,
                   "inertia, viscous friction (eq. 4), linear spring-damper (eqs. 5-6)"),
    "advanced": Level("advanced", FRICTION_KARAM, COMPLIANCE_BACKLASH, True, False,
                      "Coulomb+Stribeck+load friction with stick-slip (eq. 7), backlash/preload with "
                      "contact damping (eqs. 9-13), losses into a thermal port, temperature "
                      "sensitivity (eqs. 15-16)"),
    "full": Level("full", FRICTION_KARAM, COMPLIANCE_BACKLASH, True, True,
                  "advanced + jam (eq. 17), wear/free-play (eq. 18), cooling loss, free-run"),
}


def get_level(name: str) -> Level:
    """The level called ``name``; ValueError naming the allowed ones otherwise."""
    if not isinstance(name, str) or name not in LEVELS:
        raise ValueError(f"level must be one of {sorted(LEVELS)}, got {name!r}")
    return LEVELS[name]
