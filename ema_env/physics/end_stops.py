"""Mechanical end-stops of the rod (not in the paper; `ema_env.params.EndStopParams`).

Beyond the half-stroke s the stop is a stiff spring-damper on the rod + surface, penetration p = |x| − s:
F_s = −sgn(x)·max(k_s·p + d_s·v_in, 0), v_in = sgn(x)·v the velocity into the stop. The max keeps the stop
from ever pulling the rod back in (a separating rod is released as soon as the damping would exceed the
spring), and F_s is continuous in x and v. The spring stores ½·k_s·p²; the rest of the stop's work is
dissipated (`end_stop_loss_power_w`, never negative).
"""

from ema_env.jit import compiled
from ema_env.physics.friction import sign


@compiled
def end_stop_force_n(position_m: float, velocity_m_s: float, half_stroke_m: float, stiffness_n_per_m: float,
                     damping_n_s_per_m: float) -> float:
    """Force of the stops on the rod, along x [N]: 0 inside the stroke, pushing back in beyond it."""
    penetration = abs(position_m) - half_stroke_m
    if penetration <= 0.0:
        return 0.0
    outward = sign(position_m)
    return -outward * max(stiffness_n_per_m * penetration + damping_n_s_per_m * outward * velocity_m_s, 0.0)


@compiled
def end_stop_energy_j(position_m: float, half_stroke_m: float, stiffness_n_per_m: float) -> float:
    """Elastic energy stored in a stop, ½·k_s·p² [J]."""
    penetration = max(abs(position_m) - half_stroke_m, 0.0)
    return 0.5 * stiffness_n_per_m * penetration * penetration


@compiled
def end_stop_loss_power_w(force_n: float, position_m: float, velocity_m_s: float, half_stroke_m: float,
                          stiffness_n_per_m: float) -> float:
    """Power dissipated in the stops [W]: −F_s·v minus the rate of the stored energy, k_s·p·v_in (≥ 0)."""
    penetration = max(abs(position_m) - half_stroke_m, 0.0)
    return -force_n * velocity_m_s - stiffness_n_per_m * penetration * sign(position_m) * velocity_m_s
