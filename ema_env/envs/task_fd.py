"""The fault-detection task's compiled pass: the reward of a diagnosis held over the step's samples.

The agent's action is a class id (0: healthy). Each sample costs ``false_alarm_cost`` when a fault is
reported before the onset (or in a healthy episode), ``missed_detection_cost`` when "healthy" is reported
after it and ``wrong_isolation_cost`` when another fault class is (`diagnosis_cost`, the one definition
that the scorer's sample cost also uses, `diagnosis_costs`); the reward is minus the mean cost over the
step's samples. The episode ends only by truncation (or a blow-up of the plant).
"""

from __future__ import annotations

import numpy as np

from ema_env.jit import compiled, inlined

from .layout import CFG, CNT, EP, arrays, packed
from .passes import finish, sample_pass

__all__ = ["TASK", "HOLDS_ACTION_TORQUE", "DIAGNOSIS_COSTS", "pack", "post", "diagnosis_cost", "diagnosis_costs"]

#: Default cost of one sample's diagnosis: a false alarm, a missed fault, a wrong fault class [-].
DIAGNOSIS_COSTS = {"false_alarm_cost": 1.0, "missed_detection_cost": 1.0, "wrong_isolation_cost": 0.5}

#: The action is a diagnosis, not a torque for the plant.
HOLDS_ACTION_TORQUE = False

#: The task's constants (slot ``task_constants`` of the engine's arena).
TASK = packed("FaultDetectionLayout", [("false_alarm_cost", 1), ("missed_detection_cost", 1),
                                       ("wrong_isolation_cost", 1)])


def pack(config) -> np.ndarray:
    """The task's constants of a `ema_env.envs.config.TaskConfig`, in `TASK` order."""
    task = np.zeros(TASK.size)
    task[TASK.false_alarm_cost] = config.false_alarm_cost
    task[TASK.missed_detection_cost] = config.missed_detection_cost
    task[TASK.wrong_isolation_cost] = config.wrong_isolation_cost
    return task


@inlined
def diagnosis_cost(diagnosis, target, false_alarm_cost, missed_detection_cost, wrong_isolation_cost):
    """Cost of reporting class ``diagnosis`` for a sample whose true class is ``target`` (0: healthy)."""
    if target == 0:
        return 0.0 if diagnosis == 0 else false_alarm_cost
    if diagnosis == target:
        return 0.0
    return missed_detection_cost if diagnosis == 0 else wrong_isolation_cost


@compiled
def diagnosis_costs(diagnosis, target, false_alarm_cost, missed_detection_cost, wrong_isolation_cost):
    """`diagnosis_cost` of every sample: ``diagnosis`` and ``target`` (n,) int arrays → (n,) costs."""
    out = np.empty(diagnosis.shape[0])
    for k in range(diagnosis.shape[0]):
        out[k] = diagnosis_cost(diagnosis[k], target[k], false_alarm_cost, missed_detection_cost,
                                wrong_isolation_cost)
    return out


@inlined
def diagnosis_reward(a, i):
    """Minus the mean cost of sub-env ``i``'s diagnosis over samples k0 … k0 + d − 1 of this step."""
    d = int(a.cfg[CFG.step_samples])
    dt = a.cfg[CFG.sample_period_s]
    k0 = a.cnt[i, CNT.sample]
    diagnosis = int(a.act[i])
    cls = int(a.ep[i, EP.class_id])
    onset = a.ep[i, EP.onset_s]
    t = a.task_constants
    total = 0.0
    for j in range(d):
        target = cls if (k0 + j) * dt >= onset else 0
        total += diagnosis_cost(diagnosis, target, t[TASK.false_alarm_cost], t[TASK.missed_detection_cost],
                                t[TASK.wrong_isolation_cost])
    return -total / d


@compiled
def post(arena):
    """After the plant's step: every sub-env not marked to skip is measured, observed, rewarded and
    prepared for its next step."""
    a = arrays(arena)
    for i in range(a.obs.shape[0]):
        if a.cnt[i, CNT.skip] != 0:
            continue
        blown = a.status[i] >= 0
        reward = diagnosis_reward(a, i)
        sample_pass(i, a, blown)
        finish(i, a, reward, blown, blown)
