"""Actuator control electronics and drive (paper Fig. 11): P position loop with speed limit, P speed loop
with torque limit, and the power drive + motor as a 2nd-order torque loop."""

from ema_env.jit import compiled


@compiled
def clip(value: float, limit: float) -> float:
    """Saturate ``value`` to [−limit, limit]."""
    if value > limit:
        return limit
    if value < -limit:
        return -limit
    return value


@compiled
def speed_reference_rad_s(command_m: float, position_m: float, gain_rad_s_per_m: float,
                          speed_limit_rad_s: float) -> float:
    """Position loop G_p: ω_ref = sat(K_p·(x_c − x_s), ω_lim) [rad/s]."""
    return clip(gain_rad_s_per_m * (command_m - position_m), speed_limit_rad_s)


@compiled
def torque_reference_nm(speed_ref_rad_s: float, omega_rad_s: float, gain_nm_s_per_rad: float,
                        torque_limit_nm: float, extra_torque_nm: float, replace_cascade: bool) -> float:
    """Speed loop G_v: C_ref = sat(K_v·(ω_ref − ω_m) + C_extra, C_lim) [N·m].

    With ``replace_cascade`` the cascade is bypassed and C_ref = sat(C_extra, C_lim): the torque reference
    comes from outside (a fault-tolerant controller, say), still within the drive's limit.
    """
    if replace_cascade:
        return clip(extra_torque_nm, torque_limit_nm)
    return clip(gain_nm_s_per_rad * (speed_ref_rad_s - omega_rad_s) + extra_torque_nm, torque_limit_nm)


@compiled
def torque_loop_acceleration_nm_s2(torque_nm: float, torque_rate_nm_s: float, torque_ref_nm: float,
                                   damping: float, omega_rad_s: float) -> float:
    """2nd-order current/torque loop: C̈ = ω_i²·(C_ref − C) − 2·ξ_i·ω_i·Ċ [N·m/s²]."""
    return omega_rad_s * omega_rad_s * (torque_ref_nm - torque_nm) - 2.0 * damping * omega_rad_s * torque_rate_nm_s
