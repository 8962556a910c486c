"""Compliance of the nut-screw: linear spring-damper (eqs. 5-6), and the backlash/preload law of the
single parameter x0 (eqs. 9-12) with contact-aware damping (eq. 13) and its power (eq. 14).

Choices where the printed equations are ambiguous (documented in docs/model.md and tested):
- eqs. 10-11 write ``x`` where ``x0`` is meant; continuity at the band edges requires
  F_e = k·(x_r − sgn(x_r)·x0) outside the band for backlash and preload alike.
- eq. 13 says the damping force is null on reaching contact, and the printed form would let the total
  contact force F_e + F_d turn attractive. In contact we bound the damping by the elastic force,
  F_d = clip(d·v_e, −|F_e|, +|F_e|): it is null at contact (F_e = 0 there), grows with the penetration,
  equals d·v_e once |d·v_e| ≤ |F_e|, and F_e + F_d never pulls (it stays between 0 and 2·F_e).
- inside a preload band both flanks are loaded, so the damping there is the plain d·v_e.
- friction (eq. 7) depends on the load carried by the nut-screw contacts. Inside a preload band both
  flanks carry the preload, so the contact load is the sum of both flank forces, 2·k_e·|x0|, not the
  transmitted force; outside it (and without preload) it is |F_e|. This is how preload "increases
  friction" in the paper's Fig. 18A discussion (`flank_contact_load_n`).
- the paper's "preload of 3 kN for x0 = −0.06 mm" disagrees with its own |F0| = k_e·|x0| = 18 kN; we
  keep eq. 11 (the parameter is x0) and report k_e·|x0|.
"""

from ema_env.jit import compiled


@compiled
def linear_elastic_force_n(deformation_m: float, stiffness_n_per_m: float) -> float:
    """Pure spring F_e = k_e·x_e [N] (eqs. 5 and 9)."""
    return stiffness_n_per_m * deformation_m


@compiled
def linear_damping_force_n(deformation_rate_m_s: float, damping_n_s_per_m: float) -> float:
    """Linear damper F_d = d_e·v_e [N] (eq. 6)."""
    return damping_n_s_per_m * deformation_rate_m_s


@compiled
def elastic_force_n(deformation_m: float, backlash_m: float, stiffness_n_per_m: float) -> float:
    """Elastic force with backlash (x0 > 0), pure spring (x0 = 0) or preload (x0 < 0) [N] (eqs. 9-12)."""
    band = abs(backlash_m)
    if abs(deformation_m) <= band:
        if backlash_m < 0.0:
            return 2.0 * stiffness_n_per_m * deformation_m      # eq. 11: both halves loaded
        return 0.0                                               # eq. 10: dead zone of 2·x0
    if deformation_m > 0.0:
        return stiffness_n_per_m * (deformation_m - backlash_m)
    return stiffness_n_per_m * (deformation_m + backlash_m)


@compiled
def contact_damping_force_n(deformation_m: float, deformation_rate_m_s: float, backlash_m: float,
                            damping_n_s_per_m: float, elastic_n: float) -> float:
    """Contact-aware damping of eq. 13 [N]: d·v_e bounded by the elastic force in contact (null on reaching
    contact, never attractive; see the module docstring), d·v_e inside a preload band, 0 in a backlash gap."""
    band = abs(backlash_m)
    viscous = damping_n_s_per_m * deformation_rate_m_s
    if abs(deformation_m) <= band:
        if backlash_m < 0.0:
            return viscous
        return 0.0
    bound = abs(elastic_n)
    return min(max(viscous, -bound), bound)


@compiled
def elastic_energy_j(deformation_m: float, backlash_m: float, stiffness_n_per_m: float) -> float:
    """Energy stored by the elastic law of eqs. 9-12, the integral of F_e over x_r from 0 [J]."""
    ax = abs(deformation_m)
    if backlash_m >= 0.0:
        if ax <= backlash_m:
            return 0.0
        return 0.5 * stiffness_n_per_m * (ax - backlash_m) ** 2
    a = -backlash_m
    if ax <= a:
        return stiffness_n_per_m * deformation_m * deformation_m
    return stiffness_n_per_m * (a * a + 0.5 * (ax * ax - a * a) + a * (ax - a))


@compiled
def linear_elastic_energy_j(deformation_m: float, stiffness_n_per_m: float) -> float:
    """Energy stored in the pure spring of eq. 5, ½·k_e·x_e² [J]."""
    return 0.5 * stiffness_n_per_m * deformation_m * deformation_m


@compiled
def damping_power_w(damping_n: float, deformation_rate_m_s: float) -> float:
    """Power dissipated by the compliance damping P_d = F_d·v_e [W] (eq. 14)."""
    return damping_n * deformation_rate_m_s


@compiled
def flank_contact_load_n(transmitted_n: float, backlash_m: float, stiffness_n_per_m: float) -> float:
    """Sum of the magnitudes of the flank contact forces [N]: max(|F_L|, 2·k_e·|x0|) with preload
    (x0 < 0), |F_L| otherwise. With preload inside the band the flanks carry k_e·(|x0| ± x_r)."""
    if backlash_m < 0.0:
        return max(abs(transmitted_n), -2.0 * stiffness_n_per_m * backlash_m)
    return abs(transmitted_n)
