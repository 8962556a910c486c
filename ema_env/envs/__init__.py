"""Gymnasium environments over the compiled EMA model, registered on ``import ema_env``:

* ``ema_env/FaultDetection-v0`` (`FaultDetectionEnv`, native vector env `FaultDetectionVectorEnv`);
* ``ema_env/FaultTolerantControl-v0`` (`FaultTolerantControlEnv`, `FaultTolerantControlVectorEnv`).

``gymnasium.make(id, **kwargs)`` builds the single environment, ``gymnasium.make_vec(id, num_envs,
**kwargs)`` the native vector environment (one kernel call per step for all sub-environments), and
`ema_env.sb3.make_vec_env` an SB3 ``VecEnv`` over the same batch.
"""

from gymnasium.envs.registration import register, registry

from .engine import true_channel
from .fault_detection import FaultDetectionEnv
from .fault_tolerant_control import FaultTolerantControlEnv
from .scenario import ConditionsDistribution, Episode, EpisodeDistribution
from .vector import EMAVectorEnv, FaultDetectionVectorEnv, FaultTolerantControlVectorEnv

__all__ = ["FaultDetectionEnv", "FaultTolerantControlEnv", "EMAVectorEnv", "FaultDetectionVectorEnv",
           "FaultTolerantControlVectorEnv", "ConditionsDistribution", "EpisodeDistribution", "Episode", "ENV_IDS",
           "true_channel"]

#: The registered environment ids.
ENV_IDS = ("ema_env/FaultDetection-v0", "ema_env/FaultTolerantControl-v0")

_ENTRY_POINTS = {
    "ema_env/FaultDetection-v0": ("ema_env.envs.fault_detection:FaultDetectionEnv",
                                  "ema_env.envs.vector:FaultDetectionVectorEnv"),
    "ema_env/FaultTolerantControl-v0": ("ema_env.envs.fault_tolerant_control:FaultTolerantControlEnv",
                                        "ema_env.envs.vector:FaultTolerantControlVectorEnv"),
}

for _id, (_entry, _vector_entry) in _ENTRY_POINTS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, vector_entry_point=_vector_entry, nondeterministic=False)
