"""Declared layouts of the engine's packed arrays: each is written once, names in, offsets out.

`packed` turns a list of named fields (with their widths) into a named tuple of offsets plus ``size``;
compiled code reads it as a constant (``ep[i, EP.onset_s]``), Python code packs with the same names.
`SLOTS` is the table of the arrays an engine keeps in its arena (`ema_env.envs.arena`): the arena is
built, checked, viewed and pickled from it; `arrays` is the compiled side, returning the same arrays by
name (`Arrays`), its dtypes and ranks checked against `SLOTS` whenever an arena is packed.
"""

from __future__ import annotations

from collections import namedtuple
from typing import NamedTuple, Sequence

import numpy as np

from ema_env.jit import inlined
from ema_env.kernel import N_CHANNELS
from ema_env.sensors import MEASURED_CHANNELS

from .arena import view_1d, view_2d, view_3d, view_4d

__all__ = ["packed", "EP", "CNT", "RES", "CFG", "PLANT", "Slot", "SLOTS", "SLOT", "Arrays", "arrays", "NM",
           "INFO_FLOATS"]

NM = len(MEASURED_CHANNELS)


def packed(name: str, fields: Sequence[tuple[str, int]]) -> tuple:
    """A named tuple of the offsets of ``fields`` (name, width) laid end to end, plus ``size``."""
    offsets = []
    end = 0
    for _, width in fields:
        offsets.append(end)
        end += width
    return namedtuple(name, [f for f, _ in fields] + ["size"])(*offsets, end)


#: Per-episode values of a sub-env (``ep``), set when its episode starts; the profile fields are two wide
#: (command, air load) and updated as the profiles are evaluated.
EP = packed("EpisodeLayout", [
    ("class_id", 1), ("onset_s", 1), ("ramp_s", 1), ("severity", 1), ("severity_si", 1),
    ("aero_stiffness_n_per_m", 1), ("ambient_degc", 1),
    ("noise_std", NM), ("resolution", NM),           # per measured channel, in SI
    ("settled", 2),                                  # settled sums of the localised profile terms
    ("value", 2),                                    # profile values at the latest evaluated sample
    ("limit", 2),                                    # clip limits of the profiles
    ("fade_end_s", 2),                               # ends of their fade-ins [s]
])

#: Integer counters of a sub-env (``cnt``).
CNT = packed("CounterLayout", [
    ("sample", 1),                                   # samples of the episode so far
    ("skip", 1),                                     # 1: left out of the next step (about to restart)
    ("noise_key", 1),                                # key of its counter-based sensor noise
    ("periodic", 2), ("local", 2), ("cursor", 2),    # profile term counts and first unsettled term
])

#: Results of a sub-env's last step (``res``): the per-step entries of ``info`` (`INFO_FLOATS`, in this
#: order, are contiguous), then the true channels.
RES = packed("ResultLayout", [
    ("reward", 1), ("terminated", 1), ("truncated", 1), ("fault_active", 1), ("target_class_id", 1),
    ("diverged", 1),
    ("cost_tracking", 1), ("cost_energy", 1), ("cost_saturation", 1),
    ("time_s", 1), ("fault_severity", 1), ("fault_severity_si", 1),
    ("channels", N_CHANNELS),
])
#: The float entries of ``info`` held in ``res``, in `RES` order.
INFO_FLOATS = ("cost_tracking", "cost_energy", "cost_saturation", "time_s", "fault_severity", "fault_severity_si")

#: The engine's configuration (``cfg``), the same for all its sub-envs. The observation's channel codes,
#: offsets and scales follow it, ``n_obs`` each (`obs_codes_at` … in `ema_env.envs.passes`).
CFG = packed("ConfigLayout", [
    ("step_samples", 1), ("window_length", 1), ("window_stride", 1), ("n_obs", 1), ("n_samples", 1),
    ("sample_period_s", 1), ("obs_clip", 1), ("hold_action_torque", 1),
    ("ch_command", 1), ("ch_x", 1), ("ch_torque", 1), ("ch_torque_ref", 1), ("ch_temp", 1),
    ("measured_source", NM),                         # channel of each measured one (−1: ambient temperature)
    ("noise_pairs", NM),                             # measured channels fed by each normal pair, two a pair
])


class Slot(NamedTuple):
    """An array of the engine's arena: its name, dtype and number of dimensions."""

    name: str
    dtype: type
    ndim: int


_F8, _I8, _F4, _B1 = np.float64, np.int64, np.float32, np.bool_
#: The engine's arrays, in arena order (the plant's first).
SLOTS: tuple[Slot, ...] = (
    Slot("params", _F8, 2), Slot("faults", _F8, 2), Slot("state", _F8, 2), Slot("backup", _F8, 2),
    Slot("status", _I8, 1), Slot("replace_cascade", _B1, 1), Slot("ambient_degc", _F8, 1),
    Slot("x0_thermal", _F8, 1), Slot("mu", _F8, 1), Slot("plant_scalars", _F8, 1),
    Slot("inp", _F8, 3),            # command [m], air load [N], extra torque [N·m]; (3, d + 1, n), time-major
    Slot("out", _F8, 3),            # true channels of the step's samples (n, N_CHANNELS, d + 1)
    Slot("tabs", _F8, 4),           # compiled command and load profiles (n, 2, terms, columns)
    Slot("ep", _F8, 2), Slot("cnt", _I8, 2), Slot("cfg", _F8, 1), Slot("task_constants", _F8, 1),
    Slot("ring", _F4, 4), Slot("obs", _F4, 2), Slot("res", _F8, 2),
    Slot("act", _F8, 1),            # the agents' actions: FD a class id, FTC the torque [N·m]
    Slot("measured", _F8, 1), Slot("values", _F8, 1),   # work arrays of one sample
    # every sample of the episode, measured (n, n_log, NM) and true (n, n_log, N_CHANNELS), when the engine
    # logs (the dataset engine); n_log = 0 otherwise
    Slot("log_measured", _F8, 3), Slot("log_true", _F8, 3),
)
#: Index of each slot by name.
SLOT = namedtuple("SlotIndex", [s.name for s in SLOTS])(*range(len(SLOTS)))
#: The arrays of an arena by name, as compiled code sees them.
Arrays = namedtuple("Arrays", [s.name for s in SLOTS])

#: Plant scalars (slot ``plant_scalars``): RK4 step [s] and steps per sample.
PLANT = packed("PlantLayout", [("dt_s", 1), ("substeps", 1)])


@inlined
def arrays(arena):
    """The arrays of an engine's arena (`Arrays`), as views without an owner (valid during the call)."""
    s = SLOT
    f8, i8, f4, b1 = np.float64, np.int64, np.float32, np.bool_
    return Arrays(view_2d(arena, s.params, f8), view_2d(arena, s.faults, f8), view_2d(arena, s.state, f8),
                  view_2d(arena, s.backup, f8), view_1d(arena, s.status, i8), view_1d(arena, s.replace_cascade, b1),
                  view_1d(arena, s.ambient_degc, f8), view_1d(arena, s.x0_thermal, f8), view_1d(arena, s.mu, f8),
                  view_1d(arena, s.plant_scalars, f8), view_3d(arena, s.inp, f8), view_3d(arena, s.out, f8),
                  view_4d(arena, s.tabs, f8), view_2d(arena, s.ep, f8), view_2d(arena, s.cnt, i8),
                  view_1d(arena, s.cfg, f8), view_1d(arena, s.task_constants, f8), view_4d(arena, s.ring, f4),
                  view_2d(arena, s.obs, f4), view_2d(arena, s.res, f8), view_1d(arena, s.act, f8),
                  view_1d(arena, s.measured, f8), view_1d(arena, s.values, f8), view_3d(arena, s.log_measured, f8),
                  view_3d(arena, s.log_true, f8))
