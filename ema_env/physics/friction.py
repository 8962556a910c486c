"""Friction of the nut-screw: viscous (eq. 4), Coulomb + Stribeck + load/quadrant (eq. 7), temperature
sensitivity (eq. 15), jam as added stiction (eq. 17) and the friction power (eq. 8).

Sign convention: ``load_n`` is the force transmitted by the compliance, positive when it resists the
nut's extension; the quadrant term uses sgn(F_L·v_r), so a motor driving against the load (F_L·v_r > 0)
sees ``a + b`` and a load back-driving the motor sees ``a - b``.

The printed eq. 7 places sgn(v_r) on the load term only. We apply the whole bracket as a magnitude that
opposes the sliding velocity, which is what a dissipative friction requires (eq. 8 power ≥ 0).
"""

from ema_env.jit import compiled
from ema_env.physics.numerics import exp_neg


@compiled
def sign(x: float) -> float:
    """sgn(x) with sgn(0) = 0."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@compiled
def viscous_friction_n(velocity_m_s: float, viscous_n_s_per_m: float) -> float:
    """Linear viscous friction F_f = f_v·v_r [N] (eq. 4)."""
    return viscous_n_s_per_m * velocity_m_s


@compiled
def karam_friction_magnitude_n(velocity_m_s: float, load_n: float, contact_load_n: float, direction: float,
                               coulomb_n: float, stribeck_n: float, stribeck_velocity_m_s: float,
                               mean_coeff: float, quadrant_coeff: float) -> float:
    """Magnitude of eq. 7, F_cl + F_st·e^(−|v|/v_st) + |F_L|·(a + b·sgn(F_L·d)) [N].

    ``direction`` d is the sign of the sliding velocity. The mean term a acts on ``contact_load_n``, the
    load carried by the contacts, equal to |F_L| unless a preload loads both flanks
    (`ema_env.physics.compliance.flank_contact_load_n`); the quadrant term b, which expresses the
    direction of the transmitted power, acts on the transmitted load F_L alone, so the friction stays
    continuous when F_L changes sign inside a preload band:
    F_cl + F_st·e^(−|v|/v_st) + a·F_contact + b·|F_L|·sgn(F_L·d). Non-negative for validated parameters.
    """
    return (coulomb_n + stribeck_n * exp_neg(abs(velocity_m_s) * (1.0 / stribeck_velocity_m_s))
            + mean_coeff * contact_load_n + quadrant_coeff * abs(load_n) * sign(load_n * direction))


@compiled
def karam_breakaway_magnitude_n(load_n: float, contact_load_n: float, direction: float, coulomb_n: float,
                                stribeck_n: float, stribeck_velocity_m_s: float, stick_velocity_m_s: float,
                                mean_coeff: float, quadrant_coeff: float) -> float:
    """Static limit of the stuck nut-screw for an impending motion in ``direction`` [N]: eq. 7 at the edge
    of the Karnopp band |v| = v_stick, or at rest if that is larger.

    With the paper's negative Stribeck term the kinetic friction at any speed exceeds its value at rest,
    so a rotor decelerating towards the dead-band edge slides on with a net force just above eq. 7 at
    rest and would creep towards the edge forever; taking the limit at the band's edge lets it stick as
    soon as its speed enters the band (the margin is F_st·(e^(−v_stick/v_st) − 1), 1.3 N here).
    """
    stribeck_static = max(stribeck_n, stribeck_n * exp_neg(stick_velocity_m_s * (1.0 / stribeck_velocity_m_s)))
    return (coulomb_n + stribeck_static
            + mean_coeff * contact_load_n + quadrant_coeff * abs(load_n) * sign(load_n * direction))


@compiled
def table_segment_increment(temperature_degc: float, t_low_degc: float, t_high_degc: float,
                            slope_per_k: float) -> float:
    """Share of one table segment [t_low, t_high] of slope ``slope_per_k`` in the factor at a temperature."""
    return slope_per_k * min(max(temperature_degc - t_low_degc, 0.0), t_high_degc - t_low_degc)


@compiled
def temperature_friction_factor(temperature_degc: float, table_degc, table_factor) -> float:
    """Friction factor μ̃_f(Θ) of eq. 15: linear interpolation in a table, constant outside it [-].

    ``table_degc`` (strictly increasing) and ``table_factor`` are arrays or tuples of the same length. A sum
    of clipped segment ramps with no early exit, so that the kernel's batch loop vectorises it.
    """
    factor = table_factor[0]
    for j in range(len(table_degc) - 1):
        slope = (table_factor[j + 1] - table_factor[j]) / (table_degc[j + 1] - table_degc[j])
        factor += table_segment_increment(temperature_degc, table_degc[j], table_degc[j + 1], slope)
    return factor


@compiled
def jammed_friction_magnitude_n(friction_magnitude_n: float, jam_force_n: float) -> float:
    """Friction with a jam as an added stiction force, F_f* = F_jam + F_f [N] (eq. 17)."""
    return jam_force_n + friction_magnitude_n


@compiled
def friction_power_w(friction_force_n: float, velocity_m_s: float) -> float:
    """Power dissipated by friction P_f = F_f·v_r [W] (eq. 8); ≥ 0 when F_f opposes v_r."""
    return friction_force_n * velocity_m_s
