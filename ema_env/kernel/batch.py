"""The batch kernel: the one-scenario model (`ema_env.kernel.model`) run over a batch, interval by interval,
with one compiled entry point per model level.

Arrays are laid out scenario-last (structure of arrays): ``state[j, i]`` is state j of scenario i, and
the innermost loop runs over scenarios with no data-dependent branch that LLVM cannot turn into a
select, so it compiles to SIMD code. Scenarios never interact: each one's result is bit-identical
whatever batch it runs in and wherever it sits in the batch (no fast-math, and the exp of the Stribeck
term is the branch-free `ema_env.physics.numerics.exp_neg`).

One call advances every scenario by ``n_intervals`` output intervals of ``substeps`` steps of ``dt_s``,
holding the inputs of interval k (position command, air load, extra torque) constant over it, as a
digital flight-control computer does at its frame rate; after each interval it checks for blow-up and
records the output channels.

Compilation: each level's entry (`ADVANCE`) passes its laws as a tuple of constants, which numba types by
value, so the loops and the model compile once per level with that level's branches folded, and LLVM
inlines the whole step into the vectorised loop. A first call at one level compiles that level only.
"""

import numpy as np

from ema_env.jit import compiled, hot_loop, model
from ema_env.kernel.layout import N_FAULT_SLOTS, N_STATES, S_TEMP, Inputs
from ema_env.kernel.model import is_absurd, record_channels, rk4_step, thermal_modulation
from ema_env.kernel.views import unowned
from ema_env.levels import LEVELS
from ema_env.params import N_PARAMS

__all__ = ["ADVANCE", "STATUS_OK", "advance_functional", "advance_basic", "advance_advanced", "advance_full"]

STATUS_OK = -1
# the row tuples below are written out for these sizes
assert N_PARAMS == 44 and N_FAULT_SLOTS == 10 and N_STATES == 17


@model
def _params_at(a, i):
    """Scenario i of the (read-only) params array as a tuple of floats (index it with the P_* constants)."""
    return (a[0, i], a[1, i], a[2, i], a[3, i], a[4, i], a[5, i], a[6, i], a[7, i], a[8, i], a[9, i], a[10, i],
            a[11, i], a[12, i], a[13, i], a[14, i], a[15, i], a[16, i], a[17, i], a[18, i], a[19, i], a[20, i],
            a[21, i], a[22, i], a[23, i], a[24, i], a[25, i], a[26, i], a[27, i], a[28, i], a[29, i], a[30, i],
            a[31, i], a[32, i], a[33, i], a[34, i], a[35, i], a[36, i], a[37, i], a[38, i], a[39, i], a[40, i],
            a[41, i], a[42, i], a[43, i])


@model
def _faults_at(a, i):
    """Scenario i of the (read-only) faults array as a tuple of floats (index it with the F_* constants)."""
    return (a[0, i], a[1, i], a[2, i], a[3, i], a[4, i], a[5, i], a[6, i], a[7, i], a[8, i], a[9, i])


@model
def _state_rows(a):
    """The rows of the 2-D state array as a tuple of owner-less 1-D arrays."""
    a = unowned(a)
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13], a[14],
            a[15], a[16])


@model
def _state_at(rows, i):
    """Scenario i of the state rows as a tuple of floats (index it with the S_* constants)."""
    return (rows[0][i], rows[1][i], rows[2][i], rows[3][i], rows[4][i], rows[5][i], rows[6][i],
            rows[7][i], rows[8][i], rows[9][i], rows[10][i], rows[11][i], rows[12][i], rows[13][i],
            rows[14][i], rows[15][i], rows[16][i])


@model
def _set_state(rows, i, st):
    """Write the state tuple ``st`` as scenario i of the state rows."""
    rows[0][i] = st[0]
    rows[1][i] = st[1]
    rows[2][i] = st[2]
    rows[3][i] = st[3]
    rows[4][i] = st[4]
    rows[5][i] = st[5]
    rows[6][i] = st[6]
    rows[7][i] = st[7]
    rows[8][i] = st[8]
    rows[9][i] = st[9]
    rows[10][i] = st[10]
    rows[11][i] = st[11]
    rows[12][i] = st[12]
    rows[13][i] = st[13]
    rows[14][i] = st[14]
    rows[15][i] = st[15]
    rows[16][i] = st[16]


@model
def _record_row(laws, params, faults, s_rows, i, command_m, external_n, extra_torque_nm, replace_cascade,
                ambient_degc, dt_s, out, k):
    inputs = Inputs(command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc)
    record_channels(laws, _params_at(params, i), _faults_at(faults, i), _state_at(s_rows, i), inputs, dt_s, out,
                    i, k)


@hot_loop
def _substeps(laws, params, faults, s_rows, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
              x0_thermal, mu, dt_s, substeps):
    """``substeps`` RK4 steps of every scenario with held inputs; the scenario loop is innermost (SIMD).

    The temperature-dependent x0 and friction factor are given per scenario for the whole interval: the
    housing's thermal time constant (~10³ s) is 10⁶ output intervals.
    """
    n = ambient_degc.shape[0]
    for _ in range(substeps):
        for i in range(n):
            inputs = Inputs(command_m[i], external_n[i], extra_torque_nm[i], replace_cascade[i], ambient_degc[i])
            _set_state(s_rows, i, rk4_step(laws, _params_at(params, i), _faults_at(faults, i), _state_at(s_rows, i),
                                           inputs, x0_thermal[i], mu[i], dt_s))


@hot_loop
def _run(laws, params, faults, s_rows, b_rows, command_m, external_n, extra_torque_nm, replace_cascade,
         ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu):
    """The interval loop: per interval, back up the states, evaluate the slow thermal modulation, take the
    RK4 steps, check for blow-up and record."""
    n = ambient_degc.shape[0]
    record = out.shape[2] > 0
    for k in range(command_m.shape[0] - 1):
        for i in range(n):
            _set_state(b_rows, i, _state_at(s_rows, i))
            x0_thermal[i], mu[i] = thermal_modulation(laws, _params_at(params, i), s_rows[S_TEMP][i])
        _substeps(laws, params, faults, s_rows, command_m[k], external_n[k], extra_torque_nm[k], replace_cascade,
                  ambient_degc, x0_thermal, mu, dt_s, substeps)
        for i in range(n):
            if status[i] == STATUS_OK and is_absurd(_state_at(s_rows, i)):
                status[i] = k
            if status[i] != STATUS_OK:
                _set_state(s_rows, i, _state_at(b_rows, i))
            if record:
                if status[i] != STATUS_OK and status[i] < k:
                    for c in range(out.shape[1]):
                        out[i, c, k_out + k + 1] = out[i, c, k_out + k]
                else:
                    _record_row(laws, params, faults, s_rows, i, command_m[k + 1, i], external_n[k + 1, i],
                                extra_torque_nm[k + 1, i], replace_cascade[i], ambient_degc[i], dt_s, out,
                                k_out + k + 1)


@model
def _advance(laws, params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
             dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start):
    params = unowned(params)
    faults = unowned(faults)
    s_rows = _state_rows(state)
    if record_start:
        for i in range(ambient_degc.shape[0]):
            _record_row(laws, params, faults, s_rows, i, command_m[0, i], external_n[0, i], extra_torque_nm[0, i],
                        replace_cascade[i], ambient_degc[i], dt_s, out, k_out)
    _run(laws, params, faults, s_rows, _state_rows(backup), command_m, external_n, extra_torque_nm,
         replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu)


_FUNCTIONAL = LEVELS["functional"].laws
_BASIC = LEVELS["basic"].laws
_ADVANCED = LEVELS["advanced"].laws
_FULL = LEVELS["full"].laws

_ENTRY_DOC = """Advance every scenario at the {level} level by ``command_m.shape[0] - 1`` output intervals, in place.

    Scenario-last arrays: ``params`` (N_PARAMS, n), ``faults`` (N_FAULT_SLOTS, n), ``state`` (N_STATES, n),
    inputs ``command_m`` [m], ``external_n`` [N], ``extra_torque_nm`` [N·m] (n_intervals + 1, n): the value
    of interval k is held over it and value k + 1 is the one recorded at its end; ``replace_cascade`` (n,)
    bool, ``ambient_degc`` (n,) [°C]; ``dt_s`` the RK4 step [s], ``substeps`` steps per interval. Channels
    at the end of interval k go to ``out[i, :, k_out + k + 1]``, and with ``record_start`` those of the
    current state (inputs of row 0) to ``out[i, :, k_out]`` first (``out`` may have a zero-length last
    axis to record nothing; one input row and ``record_start`` only records). ``status`` (n,) int64 stays
    −1 for a healthy scenario; on blow-up it receives the index of the interval where it happened and the
    scenario is frozen at its last finite state. ``backup`` (N_STATES, n), ``x0_thermal`` and ``mu`` (n,)
    are work arrays.
    """


@compiled
def advance_functional(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
                       dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start):
    _advance(_FUNCTIONAL, params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade,
             ambient_degc, dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start)


@compiled
def advance_basic(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
                  dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start):
    _advance(_BASIC, params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade,
             ambient_degc, dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start)


@compiled
def advance_advanced(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
                     dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start):
    _advance(_ADVANCED, params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade,
             ambient_degc, dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start)


@compiled
def advance_full(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
                 dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start):
    _advance(_FULL, params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade,
             ambient_degc, dt_s, substeps, out, k_out, status, backup, x0_thermal, mu, record_start)


#: The entry point of each level, by level name.
ADVANCE = {"functional": advance_functional, "basic": advance_basic, "advanced": advance_advanced,
           "full": advance_full}
for _name, _entry in ADVANCE.items():
    _entry.__doc__ = _ENTRY_DOC.format(level=_name)


def work_arrays(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fresh ``backup``, ``x0_thermal`` and ``mu`` work arrays for a batch of ``n`` scenarios."""
    return np.zeros((N_STATES, n)), np.zeros(n), np.zeros(n)
