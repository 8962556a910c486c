"""Perfect nut-screw: a rotary-to-linear power transformer of ratio 2π/p (eqs. 1-2)."""

from ema_env.jit import compiled


@compiled
def screw_force_n(torque_nm: float, ratio_m_per_rad: float) -> float:
    """Axial force from a torque on the nut, F_s = (2π/p)·C_m [N] (eq. 1)."""
    return torque_nm * (1.0 / ratio_m_per_rad)


@compiled
def screw_velocity_m_s(omega_rad_s: float, ratio_m_per_rad: float) -> float:
    """Axial screw velocity from the nut speed, v_s = (p/2π)·ω_m [m/s] (eq. 2)."""
    return ratio_m_per_rad * omega_rad_s


@compiled
def rigid_acceleration_m_s2(motor_force_n: float, load_n: float, reflected_rotor_mass_kg: float,
                            moving_mass_kg: float) -> float:
    """Acceleration of the rigid transmission (functional level): rotor and surface as one mass J/r² + M
    driven by the motor force against the load, a = (F_m − F_L) / (J/r² + M) [m/s²] (eqs. 1-2)."""
    return (motor_force_n - load_n) / (reflected_rotor_mass_kg + moving_mass_kg)
