"""Time laws of the faults: how far a fault has developed at a time, and the wear law of eq. 18."""

from ema_env.jit import compiled


@compiled
def fault_progress(time_s: float, onset_s: float, ramp_s: float) -> float:
    """Fraction of a fault's full magnitude reached at ``time_s`` [-]: 0 before onset, then a linear
    growth over ``ramp_s`` (a step when ``ramp_s`` is 0), then 1."""
    if time_s < onset_s:
        return 0.0
    if ramp_s <= 0.0:
        return 1.0
    return min((time_s - onset_s) / ramp_s, 1.0)


@compiled
def worn_backlash_m(backlash_m: float, wear_m: float) -> float:
    """Free-play from wear, x0* = x0 + x_w [m] (eq. 18)."""
    return backlash_m + wear_m
