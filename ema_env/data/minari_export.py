"""Export of environment episodes to a Minari dataset, with the fault labels of every step in its infos.

`export_minari` runs ``n_episodes`` episodes of ``ema_env/FaultDetection-v0`` or
``ema_env/FaultTolerantControl-v0`` under a policy and writes them with Minari (``minari.load_dataset``
reads them back). Episode k is reset with ``seed=seed + k``: Minari records that seed in the episode's
metadata, and ``env.reset(seed=seed + k)`` on the recovered environment replays the same episode (same
mission, conditions, fault and sensor noise). The ``"random"`` policy samples the action space, seeded
with the same ``seed + k`` at the start of episode k, so a whole export is reproducible.

Every step's ``info`` is recorded (the reset's info first, as Minari does, so the infos have one entry
more than the actions, like the observations): the fault labels ``fault_class_id``, ``target_class_id``,
``fault_active``, ``fault_severity``, ``fault_severity_si``, ``fault_onset_s``, the strings
``fault_class_name``, ``fault_severity_unit`` and ``jam_kind``, ``time_s``, ``episode_seed``, ``diverged``,
``ambient_temperature_degc``, the ``true_channels`` array (order of `ema_env.CHANNELS`, SI) and, for the
fault-tolerant control task, the three reward costs. The dataset is written in Minari's ``"arrow"`` format,
which stores all of these, strings included (`storable_info` turns NumPy scalars into Python ones and
drops any value Arrow could not hold). The class names, severity units, jam kinds, channel names and the
meaning of each info key go into the dataset's description and into its metadata under ``"ema_env"``
(``dataset.storage.metadata["ema_env"]``).

The episodes are written through ``minari.create_dataset_from_buffers`` one at a time, so memory holds one
episode, not the dataset; ``minari.DataCollector`` is not used because it needs jax (``minari[create]``).
The environment's spec, keywords included, is recorded when Gymnasium can write its keywords as JSON
(numbers, strings, sequences, dicts; dataclasses become dicts), so that ``dataset.recover_environment()``
rebuilds the same environment from keywords such as ``duration_s`` or ``faults`` as a dict; otherwise
Minari warns and the dataset has no spec. The keywords are also kept in the ``"ema_env"`` metadata (by their
repr where JSON cannot hold them).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import ema_env
from ema_env.envs import ENV_IDS
from ema_env.faults import FAULT_CLASSES, JAM_KINDS, SEVERITY_UNITS
from ema_env.kernel import CHANNELS

if TYPE_CHECKING:
    import minari

__all__ = ["export_minari", "storable_info", "POLICIES", "INFO_KEYS", "DATA_FORMAT"]

#: The policies known by name: ``"zero"`` (the healthy diagnosis 0, or no torque correction) and
#: ``"random"`` (the action space's seeded sample).
POLICIES = ("zero", "random")

#: Minari storage format of the exported datasets (stores string infos; needs pyarrow).
DATA_FORMAT = "arrow"

#: What each recorded info key holds, with its unit.
INFO_KEYS = {
    "time_s": "simulated time of the observation [s]",
    "episode_seed": "the episode's seed (regenerates it) [-]",
    "fault_class_id": "the episode's fault class, an index into fault_classes [-]",
    "fault_class_name": "the episode's fault class by name (fault_classes[fault_class_id])",
    "fault_active": "whether the fault has started at this sample [bool]",
    "target_class_id": "the perfect diagnosis now: fault_class_id if fault_active, else 0 [-]",
    "fault_severity": "current severity on the 0-1 scale [-]",
    "fault_severity_si": "current severity in the unit fault_severity_unit (severity_units[fault_class_id])",
    "fault_severity_unit": "unit of fault_severity_si: N (jam force), m (added free-play) or - (none)",
    "fault_onset_s": "fault onset time [s], inf when healthy",
    "jam_kind": "one of jam_kinds: 'partial' or 'full' for a jam episode, 'none' otherwise",
    "diverged": "the simulation blew up (the episode then terminates) [bool]",
    "ambient_temperature_degc": "the episode's ambient temperature [degC]",
    "true_channels": "true channels at this sample, in the order of true_channel_names, SI units from the "
                     "suffix of each name [float64 array]",
    "cost_tracking": "fault-tolerant control only: tracking cost of the step, 0-1 [-]",
    "cost_energy": "fault-tolerant control only: energy cost of the step, 0-1 [-]",
    "cost_saturation": "fault-tolerant control only: torque saturation cost of the step, 0-1 [-]",
}

# Minari warns for every optional piece of metadata left out; these are the ones it asks for by name.
_NONE_WARNING = r"`(code_permalink|author|author_email|algorithm_name|description|eval_env)` is set to None"


def storable_info(info: dict[str, Any]) -> dict[str, Any]:
    """``info`` with what Minari's Arrow storage can hold at every step: Python ``bool``/``int``/``float``/
    ``str`` values (NumPy scalars become Python ones), numeric or boolean NumPy arrays (copied) and nested
    dicts of these; anything else (None, lists, object arrays) is dropped. The values keep their units."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = storable_info(value)
        elif isinstance(value, (bool, np.bool_)):
            out[key] = bool(value)
        elif isinstance(value, (int, np.integer)):
            out[key] = int(value)
        elif isinstance(value, (float, np.floating)):
            out[key] = float(value)
        elif isinstance(value, str):
            out[key] = value
        elif isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            out[key] = value.copy()
    return out


def export_minari(dataset_id: str, env_id: str = "ema_env/FaultDetection-v0", n_episodes: int = 10,
                  policy: Callable[[np.ndarray, dict[str, Any]], Any] | str = "zero", seed: int = 0,
                  env_kwargs: dict[str, Any] | None = None, data_path: str | Path | None = None,
                  author: str | None = None, description: str | None = None) -> minari.MinariDataset:
    """Record ``n_episodes`` episodes of ``env_id`` under ``policy`` as the Minari dataset ``dataset_id``.

    Args:
        dataset_id: Minari id ``(namespace/)name-vN``, e.g. ``"ema/fd-zero-v0"``; it must not exist yet.
        env_id: one of `ema_env.envs.ENV_IDS`.
        n_episodes: number of episodes (>= 1).
        policy: ``"zero"`` (diagnosis 0 = healthy for fault detection, zero torque correction for
            fault-tolerant control), ``"random"`` (the action space's sample, seeded with ``seed + k`` in
            episode k), or a callable ``policy(observation, info) -> action`` given each observation and
            the environment's full info before the step.
        seed: episode k is reset with ``seed=seed + k`` (an int >= 0).
        env_kwargs: keywords of ``gymnasium.make(env_id, **env_kwargs)``, e.g. ``{"duration_s": 1.0}``
            (episode length [s]) or ``{"faults": {"fault_probability": 1.0}}``.
        data_path: Minari's datasets folder to write into (default: ``$MINARI_DATASETS_PATH``, else
            ``~/.minari/datasets``); ``MINARI_DATASETS_PATH`` is set to it during the call only, so load the
            dataset later with that variable pointing at the same folder.
        author: author recorded in the dataset's metadata.
        description: text of the dataset's description, to which the label legend (class names, units,
            info keys) is appended (default: a summary of the export).

    Returns:
        The written ``minari.MinariDataset``.

    Raises:
        ValueError: a bad argument (named in the message), or ``dataset_id`` already exists.
        ImportError: minari or pyarrow is missing (``pip install 'ema-env[minari]'``).
    """
    minari = _import_minari()
    policy_name = _check_arguments(dataset_id, env_id, n_episodes, policy, seed, env_kwargs, data_path, author,
                                   description)
    kwargs = dict(env_kwargs or {})
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.storage.datasets_root_dir import get_dataset_path

    with _datasets_root(data_path):
        root = get_dataset_path(dataset_id)
        if root.exists():
            raise ValueError(f"dataset_id {dataset_id!r} already exists at {root}; choose another name or version")
        try:
            env = gym.make(env_id, **kwargs)
        except TypeError as exc:
            raise ValueError(f"env_kwargs: {exc}") from None
        act = _policy(policy, env)
        text = _description(description, env_id, kwargs, policy_name, n_episodes, seed)
        meta = _metadata(env_id, kwargs, policy_name, n_episodes, seed)
        dataset = None
        try:
            for k in range(n_episodes):
                buffer = _run_episode(env, act, policy == "random", seed + k, k, EpisodeBuffer)
                if dataset is None:
                    with warnings.catch_warnings():
                        warnings.filterwarnings("ignore", message=_NONE_WARNING, category=UserWarning)
                        dataset = minari.create_dataset_from_buffers(
                            dataset_id, [buffer], env=env, algorithm_name=f"ema_env policy {policy_name}",
                            author=author, description=text, data_format=DATA_FORMAT,
                            requirements=[f"ema-env=={ema_env.__version__}"])
                    dataset.storage.update_metadata({"ema_env": meta})
                else:
                    dataset.update_dataset_from_buffer([buffer])
        except BaseException:
            shutil.rmtree(root, ignore_errors=True)         # no half-written dataset left behind
            raise
        finally:
            env.close()
    return dataset


# ---------------------------------------------------------------------------------------------------

def _check_arguments(dataset_id: Any, env_id: Any, n_episodes: Any, policy: Any, seed: Any, env_kwargs: Any,
                     data_path: Any, author: Any, description: Any) -> str:
    """Validate the arguments of `export_minari` (ValueError naming the first bad one); the policy's name."""
    from minari.dataset.minari_dataset import parse_dataset_id

    if not isinstance(dataset_id, str):
        raise ValueError(f"dataset_id must be a str, got {dataset_id!r}")
    try:
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError):
        raise ValueError(f"dataset_id must be of the form (namespace/)name-vN with a version, e.g. "
                         f"'ema/fd-zero-v0', got {dataset_id!r}") from None
    if env_id not in ENV_IDS:
        raise ValueError(f"env_id must be one of {', '.join(ENV_IDS)}, got {env_id!r}")
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an int >= 1, got {n_episodes!r}")
    if isinstance(policy, str):
        if policy not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)} or a callable (obs, info) -> action, "
                             f"got {policy!r}")
        name = policy
    elif callable(policy):
        name = getattr(policy, "__qualname__", type(policy).__qualname__)
    else:
        raise ValueError(f"policy must be one of {', '.join(POLICIES)} or a callable (obs, info) -> action, "
                         f"got {policy!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    if env_kwargs is not None and (not isinstance(env_kwargs, dict) or not all(isinstance(k, str) for k in env_kwargs)):
        raise ValueError(f"env_kwargs must be a dict of keywords or None, got {env_kwargs!r}")
    if data_path is not None and not isinstance(data_path, (str, os.PathLike)):
        raise ValueError(f"data_path must be a str, a Path or None, got {data_path!r}")
    if author is not None and not isinstance(author, str):
        raise ValueError(f"author must be a str or None, got {author!r}")
    if description is not None and not isinstance(description, str):
        raise ValueError(f"description must be a str or None, got {description!r}")
    return name


def _import_minari() -> Any:
    """minari, checked to write the Arrow format; ImportError naming the extra to install otherwise."""
    try:
        import minari
    except ImportError as exc:
        raise ImportError(f"exporting to Minari needs minari: pip install 'ema-env[minari]' ({exc})") from exc
    try:
        import pyarrow  # noqa: F401  (Minari's Arrow storage)
    except ImportError as exc:
        raise ImportError(f"exporting to Minari needs pyarrow: pip install 'ema-env[minari,data]' ({exc})") from exc
    return minari


@contextlib.contextmanager
def _datasets_root(data_path: str | Path | None) -> Iterator[None]:
    """Point ``MINARI_DATASETS_PATH`` at ``data_path`` (absolute) for the duration, then restore it."""
    if data_path is None:
        yield
        return
    name = "MINARI_DATASETS_PATH"
    previous = os.environ.get(name)
    os.environ[name] = str(Path(data_path).expanduser().resolve())
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = previous


def _policy(policy: Callable[[np.ndarray, dict[str, Any]], Any] | str,
            env: gym.Env) -> Callable[[np.ndarray, dict[str, Any]], Any]:
    """The policy as a callable ``(obs, info) -> action``."""
    space = env.action_space
    if policy == "zero":
        if isinstance(space, spaces.Discrete):
            zero = int(space.start)
            return lambda obs, info: zero
        zeros = np.zeros(space.shape, dtype=space.dtype)
        return lambda obs, info: zeros.copy()
    if policy == "random":
        return lambda obs, info: space.sample()
    return policy  # type: ignore[return-value]


def _stored_action(action: Any, space: gym.Space) -> Any:
    """The action in the form the env takes and Minari stores: an int for Discrete, an array of the
    space's shape and dtype for Box."""
    if isinstance(space, spaces.Box):
        try:
            return np.asarray(action, dtype=space.dtype).reshape(space.shape)
        except (TypeError, ValueError):
            raise ValueError(f"policy returned {action!r}, not an action of {space}") from None
    return action


def _run_episode(env: gym.Env, act: Callable[[np.ndarray, dict[str, Any]], Any], reseed_actions: bool,
                 episode_seed: int, episode_id: int, buffer_type: type) -> Any:
    """Run one episode from ``reset(seed=episode_seed)`` to its end; its Minari ``EpisodeBuffer``."""
    if reseed_actions:
        env.action_space.seed(episode_seed)
    obs, info = env.reset(seed=episode_seed)
    first = storable_info(info)
    infos: dict[str, list[Any]] = {key: [value] for key, value in first.items()}
    observations, actions, rewards, terminations, truncations = [obs], [], [], [], []
    done = False
    while not done:
        action = _stored_action(act(obs, info), env.action_space)
        obs, reward, terminated, truncated, info = env.step(action)
        step_info = storable_info(info)
        if step_info.keys() != infos.keys():
            raise RuntimeError(f"{env.spec.id if env.spec else env}: the info keys changed within an episode "
                               f"({sorted(step_info)} after {sorted(infos)}); Minari needs the same keys "
                               f"at every step")
        for key, value in step_info.items():
            infos[key].append(value)
        observations.append(obs)
        actions.append(int(action) if isinstance(env.action_space, spaces.Discrete) else action)
        rewards.append(float(reward))
        terminations.append(bool(terminated))
        truncations.append(bool(truncated))
        done = terminated or truncated
    return buffer_type(id=episode_id, seed=episode_seed, observations=observations, actions=actions,
                       rewards=rewards, terminations=terminations, truncations=truncations, infos=infos)


def _json_safe(value: Any) -> Any:
    """``value`` as JSON can hold it (anything else by its repr)."""
    return json.loads(json.dumps(value, default=repr))


def _metadata(env_id: str, env_kwargs: dict[str, Any], policy_name: str, n_episodes: int,
              seed: int) -> dict[str, Any]:
    """The ``"ema_env"`` entry of the dataset's metadata: the export and the label legend."""
    return {
        "version": ema_env.__version__,
        "env_id": env_id,
        "env_kwargs": _json_safe(env_kwargs),
        "policy": policy_name,
        "n_episodes": int(n_episodes),
        "episode_seeds": [int(seed) + k for k in range(int(n_episodes))],
        "fault_classes": list(FAULT_CLASSES),
        "severity_units": list(SEVERITY_UNITS),
        "jam_kinds": list(JAM_KINDS),
        "true_channel_names": list(CHANNELS),
        "info_keys": dict(INFO_KEYS),
    }


def _description(text: str | None, env_id: str, env_kwargs: dict[str, Any], policy_name: str, n_episodes: int,
                 seed: int) -> str:
    """The dataset's description: ``text`` (or a summary of the export), then the label legend."""
    if text is None:
        kw = ", ".join(f"{k}={v!r}" for k, v in env_kwargs.items())
        text = (f"{n_episodes} episode(s) of {env_id}({kw}) under the {policy_name!r} policy, recorded by "
                f"ema-env {ema_env.__version__}; episode k is reset with seed={seed} + k.")
    classes = ", ".join(f"{k} {name} [{unit}]" for k, (name, unit) in enumerate(zip(FAULT_CLASSES, SEVERITY_UNITS,
                                                                                   strict=True)))
    return (f"{text}\n\nFault labels of every step in the infos: fault_class_id and target_class_id index the "
            f"classes (with the unit of fault_severity_si): {classes}; fault_active, fault_severity (0-1), "
            f"fault_severity_si, fault_onset_s [s] (inf when healthy), jam_kind ({', '.join(JAM_KINDS)}); "
            f"time_s [s], ambient_temperature_degc [degC], true_channels (SI, in the order of "
            f"metadata['ema_env']['true_channel_names']). Details in metadata['ema_env']['info_keys'].")

