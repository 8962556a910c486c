"""The fault-tolerant-control task's compiled pass: the reward of the tracking achieved.

Reward per step, in [0, 1]: ``1 − cost``, the cost a weighted mean of three terms at the step's last
sample, each clipped to [0, 1]: tracking error over ``tracking_error_scale_m``, (motor torque over its
limit)² and the saturation of the torque reference beyond `SATURATION_START` of the limit. The episode
terminates (reward 0) on a blow-up or when the housing reaches ``overtemperature_degc``.
"""

from __future__ import annotations

import numpy as np

from ema_env.jit import compiled, inlined

from .layout import CFG, CNT, RES, arrays, packed
from .passes import finish, sample_pass

__all__ = ["TASK", "SATURATION_START", "HOLDS_ACTION_TORQUE", "pack", "post"]

#: The action is the extra torque [N·m] of the plant, held over the step.
HOLDS_ACTION_TORQUE = True

#: Saturation penalty starts at this fraction of the torque limit.
SATURATION_START = 0.9

#: The task's constants (slot ``task_constants`` of the engine's arena).
TASK = packed("FaultTolerantControlLayout", [("tracking_weight", 1), ("energy_weight", 1), ("saturation_weight", 1),
                                             ("tracking_error_scale_m", 1), ("torque_limit_nm", 1),
                                             ("saturation_start", 1), ("overtemperature_degc", 1)])


def pack(config) -> np.ndarray:
    """The task's constants of a `ema_env.envs.config.TaskConfig`, in `TASK` order."""
    task = np.zeros(TASK.size)
    task[TASK.tracking_weight] = config.tracking_weight
    task[TASK.energy_weight] = config.energy_weight
    task[TASK.saturation_weight] = config.saturation_weight
    task[TASK.tracking_error_scale_m] = config.tracking_error_scale_m
    task[TASK.torque_limit_nm] = config.params.controller.torque_limit_nm
    task[TASK.saturation_start] = SATURATION_START
    task[TASK.overtemperature_degc] = config.overtemperature_degc
    return task


@inlined
def tracking_reward(a, i):
    """Reward and termination of sub-env ``i`` from its true channels at the step's last sample; the three
    cost terms go to its results."""
    t = a.task_constants
    ch = RES.channels
    res = a.res
    tau_lim = t[TASK.torque_limit_nm]
    err = abs(res[i, ch + int(a.cfg[CFG.ch_command])] - res[i, ch + int(a.cfg[CFG.ch_x])])
    track = min(err / t[TASK.tracking_error_scale_m], 1.0)
    tq = res[i, ch + int(a.cfg[CFG.ch_torque])] / tau_lim
    energy = min(tq * tq, 1.0)
    sat = (abs(res[i, ch + int(a.cfg[CFG.ch_torque_ref])]) / tau_lim - t[TASK.saturation_start]) \
        / (1.0 - t[TASK.saturation_start])
    sat = min(max(sat, 0.0), 1.0)
    res[i, RES.cost_tracking] = track
    res[i, RES.cost_energy] = energy
    res[i, RES.cost_saturation] = sat
    weights = t[TASK.tracking_weight] + t[TASK.energy_weight] + t[TASK.saturation_weight]
    cost = (t[TASK.tracking_weight] * track + t[TASK.energy_weight] * energy + t[TASK.saturation_weight] * sat) \
        / weights
    overheated = res[i, ch + int(a.cfg[CFG.ch_temp])] >= t[TASK.overtemperature_degc]
    return 1.0 - cost, overheated


@compiled
def post(arena):
    """After the plant's step: every sub-env not marked to skip is measured, observed, rewarded and
    prepared for its next step."""
    a = arrays(arena)
    for i in range(a.obs.shape[0]):
        if a.cnt[i, CNT.skip] != 0:
            continue
        blown = a.status[i] >= 0
        sample_pass(i, a, blown)
        reward, overheated = tracking_reward(a, i)
        terminated = blown or overheated
        finish(i, a, 0.0 if terminated else reward, terminated, blown)
