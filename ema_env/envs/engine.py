"""The batch engine under every environment: n sub-environments of one task on one `BatchPlant`.

The single environments are an engine of one; the vector environments and the SB3 adapter are an engine
of n. One env step is two compiled calls for the whole batch: the plant's kernel entry at the engine's
level (`PLANT_STEPS`), then the task's pass (`TASKS`: `ema_env.envs.task_fd`, `ema_env.envs.task_ftc`),
which measures the new samples, builds the observations, labels and rewards, and evaluates the mission
(command and air load) for the next step with the shared passes of `ema_env.envs.passes`. Both are
chosen when the engine is built, so a first step compiles one level and one task. Python runs per
sub-environment only when an episode starts. Every array the step touches, the plant's included, lives
in one buffer (`ema_env.envs.arena`) laid out by the table `ema_env.envs.layout.SLOTS`, which is each
call's only argument: unboxing twenty arrays would cost more than the plant's ten RK4 steps of a single env.

Every number a sub-environment produces depends only on its own episode and step count, never on the
batch it runs in, so the vector env reproduces `SyncVectorEnv` bit for bit.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ema_env.faults import FAULT_CLASSES, JAM_KINDS, SEVERITY_UNITS
from ema_env.jit import compiled, inlined
from ema_env.kernel import CHANNELS, N_CHANNELS, advance_advanced, advance_basic, advance_full, advance_functional
from ema_env.sensors import MEASURED_CHANNELS
from ema_env.simulator import BatchPlant

from . import task_fd, task_ftc
from .arena import Arena
from .config import FD, FTC, TaskConfig
from .layout import CFG, CNT, EP, INFO_FLOATS, NM, PLANT, RES, SLOTS, arrays
from .passes import obs_codes_at, profile, start
from .profiles import N_COLUMNS, compile_profile
from .scenario import Episode

__all__ = ["Engine", "INFO_KEYS", "FTC_INFO_KEYS", "PLANT_STEPS", "TASKS", "true_channel"]

#: Measured channels fed by each normal pair of a sample: the two noise-free data channels (command and
#: torque reference) share the last pair, which is then never drawn.
NOISE_PAIRS = (("x_surface_m", "x_motor_m"), ("omega_motor_rad_s", "torque_motor_nm"),
               ("temperature_housing_degc", "ambient_temperature_degc"), ("position_command_m", "torque_ref_nm"))

#: Keys of ``info``, the same at every step of every environment (FTC adds `FTC_INFO_KEYS`).
#: ``true_channels`` is a float64 array of every channel of `ema_env.CHANNELS`, in SI, in that order.
#: ``jam_kind`` is one of `ema_env.faults.JAM_KINDS` (``"none"`` unless the episode has a jam).
INFO_KEYS = ("time_s", "episode_seed", "fault_class_id", "fault_class_name", "fault_active", "target_class_id",
             "fault_severity", "fault_severity_si", "fault_severity_unit", "fault_onset_s", "jam_kind", "diverged",
             "ambient_temperature_degc", "true_channels")
FTC_INFO_KEYS = ("cost_tracking", "cost_energy", "cost_saturation")

#: The compiled pass of each task, with its constants' packing (`pack`) and whether its action is the
#: plant's extra torque (`HOLDS_ACTION_TORQUE`).
TASKS = {FD: task_fd, FTC: task_ftc}


@inlined
def _plant_arguments(a):
    """The arguments of a kernel entry (`ema_env.kernel.ADVANCE`) over the arena's plant arrays; with the
    task's torque action held over the step as the extra torque."""
    if a.cfg[CFG.hold_action_torque] > 0.5:
        for j in range(a.inp.shape[1]):
            for i in range(a.act.shape[0]):
                a.inp[2, j, i] = a.act[i]
    # np.int64 and np.bool_: typed values, not literals, so that the entry compiled for `simulate` is reused
    return (a.params, a.faults, a.state, a.inp[0], a.inp[1], a.inp[2], a.replace_cascade, a.ambient_degc,
            a.plant_scalars[PLANT.dt_s], int(a.plant_scalars[PLANT.substeps]), a.out, np.int64(0), a.status,
            a.backup, a.x0_thermal, a.mu, np.bool_(False))


@compiled
def _plant_step_functional(arena):
    advance_functional(*_plant_arguments(arrays(arena)))


@compiled
def _plant_step_basic(arena):
    advance_basic(*_plant_arguments(arrays(arena)))


@compiled
def _plant_step_advanced(arena):
    advance_advanced(*_plant_arguments(arrays(arena)))


@compiled
def _plant_step_full(arena):
    advance_full(*_plant_arguments(arrays(arena)))


#: The plant's part of an env step at each level: one compiled call on the engine's arena.
PLANT_STEPS = {"functional": _plant_step_functional, "basic": _plant_step_basic, "advanced": _plant_step_advanced,
               "full": _plant_step_full}

#: The plant's arrays in the arena: slot name -> attribute of `BatchPlant`.
_PLANT_SLOTS = {"params": "params", "faults": "faults", "state": "state", "backup": "_backup", "status": "status",
                "replace_cascade": "replace_cascade", "ambient_degc": "ambient_degc", "x0_thermal": "_x0_thermal",
                "mu": "_mu"}
#: Attributes rebuilt by `Engine._pack` (views on the arena, the step functions), not pickled.
_REBUILT = ("_arena", "command", "external", "extra", "obs0", "res_head0", "res_channels0", "_plant_step",
            "_task_post")


class Engine:
    """n sub-environments of one task. ``history`` sub-environments (the first ones) keep their episode's
    traces for rendering. With ``log_samples`` every sample of the episodes is kept, measured
    (`log_measured`, (n, n_samples + 1, len(MEASURED_CHANNELS))) and true (`log_true`, (n, n_samples + 1,
    N_CHANNELS)), for the dataset engine."""

    def __init__(self, config: TaskConfig, n: int, history: int = 0, log_samples: bool = False) -> None:
        self.config = c = config
        self.n = n
        d = c.step_samples
        no = len(c.channels)
        # an explicit initial temperature keeps the plant's ambient and initial temperatures separate arrays
        self.plant = BatchPlant(c.level, c.params, [[] for _ in range(n)], 20.0, c.dt_s,
                                replace_cascade=c.replace_cascade, initial_temperature_degc=np.full(n, 20.0))
        self.plant_scalars = np.zeros(PLANT.size)
        self.plant_scalars[PLANT.dt_s] = self.plant.dt_s
        self.plant_scalars[PLANT.substeps] = c.substeps
        self.inp = np.zeros((3, d + 1, n))      # command, air load, extra torque; time-major
        self.out = np.zeros((n, N_CHANNELS, d + 1))
        self.rec = np.zeros((n, N_CHANNELS, 1))
        self.tabs = np.zeros((n, 2, 8, N_COLUMNS))       # compiled command and load profiles (grows)
        self.ep = np.zeros((n, EP.size))
        self.cnt = np.zeros((n, CNT.size), dtype=np.int64)
        self.ring = np.zeros((n, c.window_stride, 2 * c.window_length, no), dtype=np.float32)
        self.obs = np.zeros((n, c.window_length * no), dtype=np.float32)
        self.res = np.zeros((n, RES.size))
        self.act = np.zeros(n)       # the agents' actions: FD a class id, FTC the torque [N·m] of `inp[2]`
        self.cfg = self._pack_config()
        self.task_constants = TASKS[c.task].pack(c)
        self.measured = np.zeros(NM)
        self.values = np.zeros(N_CHANNELS)
        n_log = c.n_samples + 1 if log_samples else 0
        self.log_measured = np.zeros((n, n_log, NM))
        self.log_true = np.zeros((n, n_log, N_CHANNELS))
        self.episodes: list[Episode | None] = [None] * n
        # per episode: its info with the values that change at every step set to placeholders
        self._info_templates: list[dict[str, Any]] = [self._info_template(0, 0, FAULT_CLASSES[0], SEVERITY_UNITS[0],
                                                                          float("inf"), JAM_KINDS[0], 20.0)] * n
        self.episode_seed = np.zeros(n, dtype=np.int64)
        self.class_id = np.zeros(n, dtype=np.int64)
        self.class_name = np.full(n, FAULT_CLASSES[0], dtype=object)
        self.severity_unit = np.full(n, SEVERITY_UNITS[0], dtype=object)
        self.jam_kind = np.full(n, JAM_KINDS[0], dtype=object)
        self.history = min(int(history), n)
        self.traces = np.full((self.history, c.n_samples + 1, 6), np.nan, dtype=np.float32)  # t, cmd, x, τ, Θ, a
        self._trace_idx = np.array([CHANNELS.index(k) for k in ("position_command_m", "x_surface_m",
                                                                "torque_motor_nm", "temperature_housing_degc")])
        self.last_action = np.zeros(n)
        self._info_start = RES.cost_tracking if c.task == FTC else RES.time_s
        self._float_keys = INFO_FLOATS[self._info_start - RES.cost_tracking:]
        present = np.ones(n, dtype=bool)                 # every key is present in every sub-env, at every step:
        present.flags.writeable = False                  # one read-only array serves all masks of all steps
        self._masks = dict.fromkeys(["_" + k for k in (FTC_INFO_KEYS if c.task == FTC else ()) + INFO_KEYS], present)
        self._pack()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in _REBUILT:
            del state[name]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._pack()

    def _slot_owner(self, name: str) -> tuple[Any, str]:
        """The object and attribute that hold the array of arena slot ``name``."""
        return (self.plant, _PLANT_SLOTS[name]) if name in _PLANT_SLOTS else (self, name)

    def _pack(self) -> None:
        """Move every array of `SLOTS`, the plant's included, into one arena (again whenever an array is
        replaced): the attributes become views on it, and the step passes it as one argument."""
        owners = [self._slot_owner(slot.name) for slot in SLOTS]
        current = [getattr(owner, attr) for owner, attr in owners]
        for slot, array in zip(SLOTS, current, strict=True):
            if array.dtype != slot.dtype or array.ndim != slot.ndim:
                raise TypeError(f"arena slot {slot.name!r} must be a {slot.ndim}-D {np.dtype(slot.dtype)} array, "
                                f"got {array.ndim}-D {array.dtype}")
        arena = Arena(current)
        for (owner, attr), view in zip(owners, arena.views, strict=True):
            setattr(owner, attr, view)
        self._arena = arena.buffer
        self.command, self.external, self.extra = self.inp[0], self.inp[1], self.inp[2]
        # sub-env 0's rows, read at every step of a single env
        self.obs0 = self.obs[0]
        self.res_head0, self.res_channels0 = self.res[0, :RES.channels], self.res[0, RES.channels:]
        self._plant_step = PLANT_STEPS[self.plant.level.name]
        self._task_post = TASKS[self.config.task].post

    def _pack_config(self) -> np.ndarray:
        c = self.config
        no = len(c.channels)
        cfg = np.zeros(CFG.size + 3 * no)
        cfg[CFG.step_samples] = c.step_samples
        cfg[CFG.window_length] = c.window_length
        cfg[CFG.window_stride] = c.window_stride
        cfg[CFG.n_obs] = no
        cfg[CFG.n_samples] = c.n_samples
        cfg[CFG.sample_period_s] = c.sample_period_s
        cfg[CFG.obs_clip] = c.obs_clip
        cfg[CFG.hold_action_torque] = float(TASKS[c.task].HOLDS_ACTION_TORQUE)
        for field, name in (("ch_command", "position_command_m"), ("ch_x", "x_surface_m"),
                            ("ch_torque", "torque_motor_nm"), ("ch_torque_ref", "torque_ref_nm"),
                            ("ch_temp", "temperature_housing_degc")):
            cfg[getattr(CFG, field)] = CHANNELS.index(name)
        for k, name in enumerate(MEASURED_CHANNELS):
            cfg[CFG.measured_source + k] = CHANNELS.index(name) if name in CHANNELS else -1
        pairs = [MEASURED_CHANNELS.index(name) for pair in NOISE_PAIRS for name in pair]
        assert sorted(pairs) == list(range(NM))
        cfg[CFG.noise_pairs:CFG.noise_pairs + NM] = pairs
        codes, offsets, scales = obs_codes_at(cfg)
        cfg[codes:codes + no] = c.channel_codes
        cfg[offsets:offsets + no] = c.channel_offsets
        cfg[scales:scales + no] = c.channel_scales
        return cfg

    # ---- episodes ----
    def start(self, idx: Sequence[int], episode_seeds: Sequence[int]) -> None:
        """Start new episodes ``episode_seeds`` in the sub-environments ``idx``."""
        c = self.config
        self.start_episodes(idx, [c.distribution.sample(int(s), c.duration_s, c.params) for s in episode_seeds])

    def start_episodes(self, idx: Sequence[int], episodes: Sequence[Episode]) -> None:
        """Start the drawn ``episodes`` in the sub-environments ``idx`` (one each)."""
        c = self.config
        idx = np.asarray(idx, dtype=np.int64)
        self.plant.reset_scenarios(
            idx, params=[e.params for e in episodes], faults=[[e.fault] if e.fault is not None else []
                                                              for e in episodes],
            ambient_temperature_degc=[e.ambient_temperature_degc for e in episodes],
            initial_temperature_degc=[e.initial_temperature_degc for e in episodes])
        profiles = [self._compile_profiles(e) for e in episodes]
        self._grow_profile_tables(max(len(per) + len(loc) for pair in profiles for per, loc, _, _ in pair))
        std = c.sensors.std_array()
        res = c.sensors.resolution_array()
        for i, e, tables in zip(idx.tolist(), episodes, profiles, strict=True):
            self.episodes[i] = e
            ep = self.ep[i]
            ep[EP.class_id] = e.fault_class_id
            ep[EP.onset_s] = e.onset_s
            ep[EP.ramp_s] = e.ramp_s
            ep[EP.severity] = e.severity
            ep[EP.severity_si] = e.severity_si
            ep[EP.aero_stiffness_n_per_m] = e.mission.air_load.stiffness_n_per_m
            ep[EP.ambient_degc] = e.ambient_temperature_degc
            ep[EP.noise_std:EP.noise_std + NM] = std * e.noise_scale
            ep[EP.resolution:EP.resolution + NM] = res * e.resolution_scale
            self.cnt[i, CNT.noise_key] = int(e.noise_seed.generate_state(1, np.uint64)[0] >> np.uint64(1))
            self._load_profiles(i, tables)
            self.episode_seed[i] = e.episode_seed
            self.class_id[i] = e.fault_class_id
            self.class_name[i] = e.fault_class_name
            self.severity_unit[i] = e.severity_unit
            self.jam_kind[i] = e.jam_kind
            self._info_templates[i] = self._info_template(
                int(e.episode_seed), int(e.fault_class_id), str(e.fault_class_name), str(e.severity_unit),
                float(e.onset_s), str(e.jam_kind), float(e.ambient_temperature_degc))
            dt = c.sample_period_s
            self.command[0, i] = profile(i, 0, 0, dt, self.tabs, self.ep, self.cnt)
            self.external[0, i] = profile(i, 1, 0, dt, self.tabs, self.ep, self.cnt)   # at rest, x = 0
            self.extra[:, i] = 0.0
            self.last_action[i] = 0.0
        self.plant.record(self.command[0], self.external[0], self.extra[0], self.rec, 0)
        start(idx, self.rec, self.inp, self.tabs, self.ep, self.cnt, self.cfg, self.ring, self.obs, self.res,
              self.log_measured, self.log_true)
        for i in idx[idx < self.history].tolist():
            self.traces[i] = np.nan
            self._trace(i, 0, self.rec[i:i + 1, :, 0:1])

    def _compile_profiles(self, e: Episode) -> list:
        """The episode's command and load profiles as tables (`compile_profile`)."""
        dt = self.config.sample_period_s
        return [compile_profile(e.mission.command_m, dt), compile_profile(e.mission.air_load.profile, dt)]

    def _grow_profile_tables(self, terms: int) -> None:
        """Room for ``terms`` terms per profile (the arena is packed again, once, if it must grow)."""
        if terms > self.tabs.shape[2]:
            grown = np.zeros(self.tabs.shape[:2] + (max(terms, 2 * self.tabs.shape[2]), N_COLUMNS))
            grown[:, :, :self.tabs.shape[2]] = self.tabs
            self.tabs = grown
            self._pack()

    def _load_profiles(self, i: int, compiled: list) -> None:
        """Load compiled command and load profiles (`_compile_profiles`) into the tables of sub-env ``i``."""
        for which, (periodic, local, limit, fade_end_s) in enumerate(compiled):
            self.tabs[i, which, :len(periodic)] = periodic
            self.tabs[i, which, len(periodic):len(periodic) + len(local)] = local
            self.cnt[i, CNT.periodic + which] = len(periodic)
            self.cnt[i, CNT.local + which] = len(local)
            self.cnt[i, CNT.cursor + which] = 0
            self.ep[i, EP.settled + which] = 0.0
            self.ep[i, EP.limit + which] = limit
            self.ep[i, EP.fade_end_s + which] = fade_end_s

    def skip(self, mask: np.ndarray) -> None:
        """Exclude the sub-envs in ``mask`` from the next step's bookkeeping (they are about to restart)."""
        self.cnt[:, CNT.skip] = mask

    # ---- stepping ----
    def step(self) -> None:
        """Advance every sub-environment by one env step (inputs already in place)."""
        self._plant_step(self._arena)
        self._task_post(self._arena)
        if self.history:
            d = self.config.step_samples
            for i in range(self.history):
                if not self.cnt[i, CNT.skip]:
                    self._trace(i, int(self.cnt[i, CNT.sample]) - d + 1, self.out[i:i + 1, :, 1:])

    def _trace(self, i: int, k_first: int, values: np.ndarray) -> None:
        k_last = min(k_first + values.shape[2], self.traces.shape[1])
        if k_first >= k_last:
            return
        m = k_last - k_first
        tr = self.traces[i, k_first:k_last]
        tr[:, 0] = np.arange(k_first, k_last) * self.config.sample_period_s
        tr[:, 1:5] = values[0][self._trace_idx, :m].T
        tr[:, 5] = self.last_action[i]

    # ---- results ----
    def _info_template(self, seed: int, class_id: int, class_name: str, unit: str, onset_s: float, jam_kind: str,
                       ambient_degc: float) -> dict[str, Any]:
        """The ``info`` of an episode with its per-step entries (filled by `info`) as placeholders: a copy
        of it keeps the keys in `INFO_KEYS` order at every step."""
        info: dict[str, Any] = dict.fromkeys(FTC_INFO_KEYS, 0.0) if self.config.task == FTC else {}
        info.update({"time_s": 0.0, "episode_seed": seed, "fault_class_id": class_id,
                     "fault_class_name": class_name, "fault_active": False, "target_class_id": 0,
                     "fault_severity": 0.0, "fault_severity_si": 0.0, "fault_severity_unit": unit,
                     "fault_onset_s": onset_s, "jam_kind": jam_kind, "diverged": False,
                     "ambient_temperature_degc": ambient_degc,
                     "true_channels": None})
        return info

    def info(self, i: int, values: list[float] | None = None) -> dict[str, Any]:
        """The ``info`` dict of sub-env ``i`` (fresh objects, Python scalars and a fresh channel array);
        ``values`` is ``res[i, :RES.channels].tolist()`` when the caller already has it."""
        v = self.res[i, :RES.channels].tolist() if values is None else values
        info = self._info_templates[i].copy()
        info["time_s"] = v[RES.time_s]
        if v[RES.fault_active] > 0.5:
            info["fault_active"] = True
            info["target_class_id"] = info["fault_class_id"]
        info["fault_severity"] = v[RES.fault_severity]
        info["fault_severity_si"] = v[RES.fault_severity_si]
        if v[RES.diverged] > 0.5:
            info["diverged"] = True
        info["true_channels"] = (self.res_channels0 if i == 0 else self.res[i, RES.channels:]).copy()
        if self.config.task == FTC:
            info["cost_tracking"] = v[RES.cost_tracking]
            info["cost_energy"] = v[RES.cost_energy]
            info["cost_saturation"] = v[RES.cost_saturation]
        return info

    def info_batch(self) -> dict[str, np.ndarray]:
        """``info`` of every sub-env as arrays, with the ``_key`` masks of Gymnasium's vector envs."""
        r = self.res
        start = self._info_start
        floats = r[:, start:RES.channels].T.copy()                # one copy; each key gets a row of it
        info: dict[str, np.ndarray] = dict(zip(self._float_keys, list(floats), strict=True))
        active = r[:, RES.fault_active] > 0.5
        info["episode_seed"] = self.episode_seed.copy()
        info["fault_class_id"] = self.class_id.copy()
        info["fault_class_name"] = self.class_name.copy()
        info["fault_active"] = active
        info["target_class_id"] = self.class_id * active
        info["fault_severity_unit"] = self.severity_unit.copy()
        info["fault_onset_s"] = self.ep[:, EP.onset_s].copy()
        info["jam_kind"] = self.jam_kind.copy()
        info["diverged"] = r[:, RES.diverged] > 0.5
        info["ambient_temperature_degc"] = self.ep[:, EP.ambient_degc].copy()
        info["true_channels"] = r[:, RES.channels:].copy()
        info.update(self._masks)
        return info

    @property
    def rewards(self) -> np.ndarray:
        return self.res[:, RES.reward]

    @property
    def terminated(self) -> np.ndarray:
        return self.res[:, RES.terminated] > 0.5

    @property
    def truncated(self) -> np.ndarray:
        return self.res[:, RES.truncated] > 0.5

    def decode(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """Observation(s) back to SI, per channel: arrays of shape (..., window_length), oldest first
        (clipped values stay clipped)."""
        c = self.config
        obs = np.asarray(obs, dtype=float)
        no = len(c.channels)
        win = obs.reshape(obs.shape[:-1] + (c.window_length, no))
        return {name: win[..., k] * c.channel_scales[k] + c.channel_offsets[k] for k, name in enumerate(c.channels)}


def true_channel(info: dict[str, Any], name: str) -> Any:
    """The true SI value of channel ``name`` (one of `ema_env.CHANNELS`) in an env's ``info``: a float for a
    single env, an (num_envs,) array for a vector env's info."""
    try:
        column = CHANNELS.index(name)
    except ValueError:
        raise ValueError(f"unknown channel {name!r}; channels: {', '.join(CHANNELS)}") from None
    values = info["true_channels"]
    return float(values[column]) if values.ndim == 1 else values[:, column]


def new_episode_seed(rng: np.random.Generator) -> int:
    """The seed of the next episode, drawn from an environment's ``np_random``."""
    return int(rng.integers(0, 2**63 - 1))


def check_episode_seed(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < 2**63:
        raise ValueError(f"options['episode_seed'] must be an int in [0, 2**63), got {value!r}")
    return int(value)
