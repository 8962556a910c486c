"""Branch-free numerical helpers that vectorise inside the batch kernel and give the same bits in every
SIMD lane and in scalar code (a library exp may differ by an ulp between its vector and scalar forms,
which would make a scenario's result depend on its position in the batch)."""

import numpy as np

from ema_env.jit import compiled

_EXP_STEPS_PER_UNIT = 256.0
_EXP_U_MAX = 64.0
#: e^(−j/256) for j = 0 … 64·256, the table of `exp_neg` (128 KiB; the Stribeck term reads its first few
#: thousand entries).
EXP_NEG_TABLE = np.exp(-np.arange(int(_EXP_U_MAX * _EXP_STEPS_PER_UNIT) + 1) / _EXP_STEPS_PER_UNIT)


@compiled
def exp_neg(u: float) -> float:
    """e^(−u) for u ≥ 0, within 4e-16 relative of math.exp; u > 64 returns e^(−64) (< 2e-28).

    Table of e^(−j/256) times a degree-5 polynomial of e^(−ρ) for the remainder ρ < 1/256 (truncation
    below 5e-18), evaluated in Estrin's form, whose dependency chain is five operations long instead of
    Horner's ten: the exp sits on the critical path of every RK4 stage.
    """
    u = min(u, _EXP_U_MAX)
    j = int(u * _EXP_STEPS_PER_UNIT)
    rho = u - j * (1.0 / _EXP_STEPS_PER_UNIT)
    rho2 = rho * rho
    poly = (1.0 - rho) + rho2 * ((1.0 / 2.0 - rho * (1.0 / 6.0)) + rho2 * (1.0 / 24.0 - rho * (1.0 / 120.0)))
    return EXP_NEG_TABLE[j] * poly
