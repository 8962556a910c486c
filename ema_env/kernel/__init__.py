"""The one compiled integrator over a batch of scenarios, and the layout of its arrays.

`ema_env.kernel.model` is the model of one scenario, `ema_env.kernel.batch` runs it over a batch with one
entry point per level (`ADVANCE`). Free of gymnasium and of everything above the physics: it imports only
numpy, numba, `ema_env.physics`, the levels and the parameter layout of `ema_env.params`.
"""

from ema_env.kernel.batch import (
    ADVANCE,
    STATUS_OK,
    advance_advanced,
    advance_basic,
    advance_full,
    advance_functional,
    work_arrays,
)
from ema_env.kernel.layout import CHANNELS, N_CHANNELS, N_FAULT_SLOTS, N_STATES

__all__ = ["ADVANCE", "STATUS_OK", "advance_functional", "advance_basic", "advance_advanced", "advance_full",
           "work_arrays", "CHANNELS", "N_CHANNELS", "N_STATES", "N_FAULT_SLOTS"]
