"""The one compiled integrator over a batch of scenarios, and the layout of its arrays.

Free of gymnasium and of everything above the physics: it imports only numpy, numba, `ema_env.physics`
and the parameter layout of `ema_env.params`.
"""

from pathlib import Path

from ema_env.numba_cache import drop_stale_cache, kernel_sources

drop_stale_cache(Path(__file__).resolve().parent / "integrator.py", kernel_sources())

from ema_env.kernel.integrator import advance, advance_full_with_work, advance_with_work, record_state  # noqa: E402
from ema_env.kernel.layout import CHANNELS, N_CHANNELS, N_FAULT_SLOTS, N_STATES  # noqa: E402

__all__ = ["advance", "advance_with_work", "advance_full_with_work", "record_state", "CHANNELS", "N_CHANNELS",
           "N_STATES", "N_FAULT_SLOTS"]
