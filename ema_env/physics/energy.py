"""Stored energies of the moving parts, for the energy balance of the actuator (paper Fig. 17B), and the
heating of the housing by the rotor's kinetic energy removed when the nut-screw sticks."""

from ema_env.jit import compiled


@compiled
def kinetic_energy_j(rotor_inertia_kg_m2: float, omega_rad_s: float, moving_mass_kg: float,
                     velocity_m_s: float) -> float:
    """Kinetic energy of the rotor and of the rod + surface, ½·J·ω² + ½·M·v² [J]."""
    return 0.5 * rotor_inertia_kg_m2 * omega_rad_s * omega_rad_s + 0.5 * moving_mass_kg * velocity_m_s * velocity_m_s


@compiled
def rigid_kinetic_energy_j(rotor_inertia_kg_m2: float, ratio_m_per_rad: float, moving_mass_kg: float,
                           velocity_m_s: float) -> float:
    """Kinetic energy of the rigid transmission, ½·(J/r² + M)·v² [J]."""
    return 0.5 * (rotor_inertia_kg_m2 / (ratio_m_per_rad * ratio_m_per_rad) + moving_mass_kg) \
        * velocity_m_s * velocity_m_s


@compiled
def stick_heating_k(energy_j: float, heat_capacity_j_per_k: float) -> float:
    """Temperature rise of the housing when ``energy_j`` is dissipated at once in it, E / C [K]."""
    return energy_j / heat_capacity_j_per_k
