"""Thermal port: the housing as one lumped body heated by the MPT losses and cooled to ambient, and the
dilation law of the backlash/preload parameter (eq. 16)."""

from ema_env.jit import compiled


@compiled
def housing_temperature_rate_k_s(heat_w: float, temperature_degc: float, ambient_degc: float,
                                 heat_capacity_j_per_k: float, conductance_w_per_k: float) -> float:
    """dΘ/dt = (P_losses − G·(Θ − Θ_amb)) / C [K/s]."""
    return (heat_w - conductance_w_per_k * (temperature_degc - ambient_degc)) * (1.0 / heat_capacity_j_per_k)


@compiled
def dilated_backlash_m(backlash_m: float, temperature_degc: float, reference_degc: float,
                       coefficient_per_k: float) -> float:
    """x̃0 = (1 − μ̃_x)·x0 with μ̃_x = α·(Θ − Θ_ref) [m] (eq. 16)."""
    return (1.0 - coefficient_per_k * (temperature_degc - reference_degc)) * backlash_m
