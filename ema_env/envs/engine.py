"""The batch engine under every environment: n sub-environments of one task on one `BatchPlant`.

The single environments are an engine of one; the vector environments and the SB3 adapter are an engine
of n. One env step is one compiled call (`_step_batch`) for the whole batch: the kernel's ``advance``, then a pass
(`_post`) that measures the new samples (counter-based noise, quantisation), writes them normalised into a
ring buffer, builds the window observations, the labels and rewards, and evaluates the mission (command
and air load) for the next step. Python runs per sub-environment only when an episode starts. Every array the step
touches, the plant's included, lives in one buffer (`ema_env.envs.arena`), which is the call's only
argument: unboxing twenty arrays would cost more than the plant's ten RK4 steps of a single env.

Every number a sub-environment produces depends only on its own episode and step count, never on the
batch it runs in, so the vector env reproduces `SyncVectorEnv` bit for bit.

Ring buffer: the window holds W samples ``stride`` apart. Sample k of an episode goes to sub-ring
``k mod stride`` at position ``q = (k div stride) mod W``, written twice (``q`` and ``q + W``), so that the
window of the latest sample is the contiguous slice ``q + 1 … q + W`` of one sub-ring, oldest first.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numba import njit

from ema_env.numba_cache import drop_stale_cache, kernel_sources

# `_step_batch` links the compiled kernel, the profile and sensor laws and the arena views into this module's cache
_HERE = Path(__file__).resolve().parent
drop_stale_cache(__file__, [*kernel_sources(), _HERE / "profiles.py", _HERE / "config.py", _HERE / "arena.py"])

from ema_env.faults import FAULT_CLASSES, SEVERITY_UNITS  # noqa: E402
from ema_env.kernel import CHANNELS, N_CHANNELS, advance_full_with_work, advance_with_work  # noqa: E402
from ema_env.physics.fault_laws import fault_progress  # noqa: E402
from ema_env.sensors import MEASURED_CHANNELS  # noqa: E402
from ema_env.simulator import BatchPlant  # noqa: E402

from .arena import Arena, view_1d, view_2d, view_3d, view_4d  # noqa: E402
from .config import FD, FTC, TaskConfig  # noqa: E402
from .profiles import N_COLUMNS, compile_profile, profile_value, standard_normal_pair  # noqa: E402
from .scenario import Episode  # noqa: E402

__all__ = ["Engine", "INFO_KEYS", "FTC_INFO_KEYS", "true_channel"]

NM = len(MEASURED_CHANNELS)

# ---- per-episode values (ep) ----
EP_CLASS, EP_ONSET, EP_RAMP, EP_SEV01, EP_SEVSI, EP_AERO_K, EP_AMBIENT = range(7)
EP_STD = 7
EP_RES = EP_STD + NM
EP_SETTLED = EP_RES + NM          # settled sums of the command and load profiles
EP_VALUE = EP_SETTLED + 2         # profile values at the latest evaluated sample
EP_LIMIT = EP_VALUE + 2           # clip limits of the profiles
EP_FADE_END = EP_LIMIT + 2        # ends of their fade-ins [s]
N_EP = EP_FADE_END + 2

# ---- counters (cnt) ----
K_SAMPLE, K_SKIP, K_KEY = range(3)
K_PERIODIC = 3                    # number of periodic terms of the command and load profiles
K_LOCAL = K_PERIODIC + 2          # number of localised terms
K_CURSOR = K_LOCAL + 2            # first unsettled localised term
N_CNT = K_CURSOR + 2

# ---- results of the last step (res) ----
(R_REWARD, R_TERM, R_TRUNC, R_ACTIVE, R_TARGET, R_DIVERGED,
 R_COST_TRACK, R_COST_ENERGY, R_COST_SAT, R_TIME, R_SEV01, R_SEVSI) = range(12)
R_CH = 12                         # R_COST_TRACK … R_SEVSI: the float entries of info, in _FLOAT_INFO_KEYS order;
                                  # then the true channels
N_RES = R_CH + N_CHANNELS

# ---- configuration vector (cfg) ----
(G_TASK, G_D, G_NM, G_W, G_STRIDE, G_NOBS, G_NSAMPLES, G_DT, G_CLIP, G_C_FA, G_C_MISS, G_C_ISO,
 G_W_TRACK, G_W_ENERGY, G_W_SAT, G_E_SCALE, G_TAU_LIM, G_SAT_START, G_OVERTEMP, G_CH_CMD, G_CH_X, G_CH_TORQUE,
 G_CH_TORQUE_REF, G_CH_TEMP) = range(24)
G_MSRC = 24                       # NM source channels (−1: ambient temperature)
G_PAIRS = G_MSRC + NM             # NM channel indices, two per normal pair (NOISE_PAIRS)
G_CODES = G_PAIRS + NM            # then NOBS channel codes, NOBS offsets, NOBS scales

# ---- slots of the engine's arena (`ema_env.envs.arena`), in `Engine._pack` order ----
(A_PARAMS, A_FAULTS, A_STATE, A_BACKUP, A_STATUS, A_REPLACE, A_AMBIENT, A_INP, A_OUT, A_TABS, A_EP, A_CNT, A_CFG,
 A_RING, A_OBS, A_RES, A_ACT, A_WORK, A_MEASURED, A_VALUES, A_PLANT) = range(21)
# ---- the plant's scalars (slot A_PLANT) ----
PL_FRICTION, PL_COMPLIANCE, PL_THERMAL, PL_FAULTS, PL_DT, PL_SUBSTEPS = range(6)

#: Measured channels fed by each normal pair of a sample: the two noise-free data channels (command and
#: torque reference) share the last pair, which is then never drawn.
NOISE_PAIRS = (("x_surface_m", "x_motor_m"), ("omega_motor_rad_s", "torque_motor_nm"),
               ("temperature_housing_degc", "ambient_temperature_degc"), ("position_command_m", "torque_ref_nm"))

#: Saturation penalty starts at this fraction of the torque limit.
SATURATION_START = 0.9

#: Keys of ``info``, the same at every step of every environment (FTC adds `FTC_INFO_KEYS`).
#: ``true_channels`` is a float64 array of every channel of `ema_env.CHANNELS`, in SI, in that order.
INFO_KEYS = ("time_s", "episode_seed", "fault_class_id", "fault_class_name", "fault_active", "target_class_id",
             "fault_severity", "fault_severity_si", "fault_severity_unit", "fault_onset_s", "diverged",
             "ambient_temperature_degc", "true_channels")
FTC_INFO_KEYS = ("cost_tracking", "cost_energy", "cost_saturation")
_FLOAT_INFO_KEYS = FTC_INFO_KEYS + ("time_s", "fault_severity", "fault_severity_si")


@njit(cache=True)
def _profile(i, which, k, dt, tabs, ep, cnt):
    value, cursor, settled = profile_value(tabs[i, which], cnt[i, K_PERIODIC + which], cnt[i, K_LOCAL + which],
                                           cnt[i, K_CURSOR + which], ep[i, EP_SETTLED + which],
                                           ep[i, EP_LIMIT + which], ep[i, EP_FADE_END + which], k * dt, k)
    cnt[i, K_CURSOR + which] = cursor
    ep[i, EP_SETTLED + which] = settled
    ep[i, EP_VALUE + which] = value
    return value


@njit(cache=True)
def _fill_inputs(i, k1, d, inp, tabs, ep, cnt, res, cfg):
    """Command and air load of sub-env ``i`` for its next step (samples k1 … k1 + d); the values of
    sample k1 were evaluated by the previous call."""
    x_now = res[i, R_CH + int(cfg[G_CH_X])]
    stiffness = ep[i, EP_AERO_K]
    dt = cfg[G_DT]
    inp[0, 0, i] = ep[i, EP_VALUE]
    inp[1, 0, i] = stiffness * x_now + ep[i, EP_VALUE + 1]
    for j in range(1, d + 1):
        inp[0, j, i] = _profile(i, 0, k1 + j, dt, tabs, ep, cnt)
        inp[1, j, i] = stiffness * x_now + _profile(i, 1, k1 + j, dt, tabs, ep, cnt)


@njit(cache=True)
def _labels(i, k1, ep, res, cfg):
    t1 = k1 * cfg[G_DT]
    res[i, R_TIME] = t1
    onset = ep[i, EP_ONSET]
    active = t1 >= onset
    res[i, R_ACTIVE] = 1.0 if active else 0.0
    res[i, R_TARGET] = ep[i, EP_CLASS] if active else 0.0
    progress = fault_progress(t1, onset, ep[i, EP_RAMP])
    res[i, R_SEV01] = ep[i, EP_SEV01] * progress
    res[i, R_SEVSI] = ep[i, EP_SEVSI] * progress


@njit(cache=True)
def _measure_into(i, values, sample, ep, cnt, cfg, m):
    """Measured samples (noise, quantisation) of sub-env ``i`` from its true channel ``values``. Normal
    pair p of a sample feeds the channels NOISE_PAIRS[p]; a pair whose channels are both noise-free is not
    drawn."""
    key = cnt[i, K_KEY]
    nm = m.shape[0]
    n_pairs = (nm + 1) // 2
    for p in range(n_pairs):
        c0 = int(cfg[G_PAIRS + 2 * p])
        c1 = int(cfg[G_PAIRS + 2 * p + 1])
        if ep[i, EP_STD + c0] > 0.0 or ep[i, EP_STD + c1] > 0.0:
            z0, z1 = standard_normal_pair(key, sample * n_pairs + p)
        else:
            z0, z1 = 0.0, 0.0
        m[c0] = z0
        m[c1] = z1
    for c in range(nm):
        src = int(cfg[G_MSRC + c])
        v = ep[i, EP_AMBIENT] if src < 0 else values[src]
        v = v + ep[i, EP_STD + c] * m[c]
        q = ep[i, EP_RES + c]
        if q > 0.0:
            v = np.rint(v / q) * q
        m[c] = v


@njit(cache=True)
def _obs_value(code, m, nm):
    if code < nm:
        return m[code]
    if code == nm:
        return m[0] - m[1]          # tracking error: command − rod position
    return m[2] - m[1]              # transmission deflection: motor-side − rod position


@njit(cache=True)
def _slot(k, stride, W):
    return k % stride, (k // stride) % W


@njit(cache=True)
def _write_window(i, k, ring, obs, cfg):
    """The observation of sub-env ``i`` at its sample ``k``: one contiguous slice of a sub-ring."""
    no = int(cfg[G_NOBS])
    W = int(cfg[G_W])
    r, q = _slot(k, int(cfg[G_STRIDE]), W)
    for a in range(W):               # explicit loops: numba's slice assignment and reshape cost more here
        for c in range(no):
            obs[i, a * no + c] = ring[i, r, q + 1 + a, c]


@njit(cache=True)
def _post(out, status, inp, tabs, ep, cnt, cfg, ring, obs, res, act, m, values):
    """After ``plant.advance``: measure, observe, label, reward, and prepare the next step, for every
    sub-environment not marked to skip. ``m`` (NM,) and ``values`` (N_CHANNELS,) are work arrays."""
    n = out.shape[0]
    task = int(cfg[G_TASK])
    d = int(cfg[G_D])
    W = int(cfg[G_W])
    stride = int(cfg[G_STRIDE])
    no = int(cfg[G_NOBS])
    nm = int(cfg[G_NM])
    n_samples = int(cfg[G_NSAMPLES])
    dt = cfg[G_DT]
    clip = cfg[G_CLIP]
    for i in range(n):
        if cnt[i, K_SKIP] != 0:
            continue
        k0 = cnt[i, K_SAMPLE]
        blown = status[i] >= 0
        reward = 0.0
        if task == FD:                       # score the diagnosis held over samples k0 … k0 + d − 1
            a = int(act[i])
            cls = int(ep[i, EP_CLASS])
            onset = ep[i, EP_ONSET]
            total = 0.0
            for j in range(d):
                target = cls if (k0 + j) * dt >= onset else 0
                if target == 0:
                    total += 0.0 if a == 0 else cfg[G_C_FA]
                elif a != target:
                    total += cfg[G_C_MISS] if a == 0 else cfg[G_C_ISO]
            reward = -total / d
        for j in range(1, d + 1):
            r, q = _slot(k0 + j, stride, W)
            if blown:                        # frozen plant: hold the last sample
                r0, q0 = _slot(k0 + j - 1, stride, W)
                for c in range(no):
                    z = ring[i, r0, q0, c]
                    ring[i, r, q, c] = z
                    ring[i, r, q + W, c] = z
                continue
            for ch in range(values.shape[0]):
                values[ch] = out[i, ch, j]
            _measure_into(i, values, k0 + j, ep, cnt, cfg, m)
            for c in range(no):
                z = (_obs_value(int(cfg[G_CODES + c]), m, nm) - cfg[G_CODES + no + c]) / cfg[G_CODES + 2 * no + c]
                z = min(max(z, -clip), clip)
                ring[i, r, q, c] = z
                ring[i, r, q + W, c] = z
        if not blown:
            for ch in range(out.shape[1]):
                res[i, R_CH + ch] = out[i, ch, d]
        k1 = k0 + d
        _write_window(i, k1, ring, obs, cfg)
        _labels(i, k1, ep, res, cfg)
        term = blown
        if task == FTC:
            tau_lim = cfg[G_TAU_LIM]
            err = abs(res[i, R_CH + int(cfg[G_CH_CMD])] - res[i, R_CH + int(cfg[G_CH_X])])
            track = min(err / cfg[G_E_SCALE], 1.0)
            tq = res[i, R_CH + int(cfg[G_CH_TORQUE])] / tau_lim
            energy = min(tq * tq, 1.0)
            sat = (abs(res[i, R_CH + int(cfg[G_CH_TORQUE_REF])]) / tau_lim - cfg[G_SAT_START]) \
                / (1.0 - cfg[G_SAT_START])
            sat = min(max(sat, 0.0), 1.0)
            res[i, R_COST_TRACK] = track
            res[i, R_COST_ENERGY] = energy
            res[i, R_COST_SAT] = sat
            weights = cfg[G_W_TRACK] + cfg[G_W_ENERGY] + cfg[G_W_SAT]
            cost = (cfg[G_W_TRACK] * track + cfg[G_W_ENERGY] * energy + cfg[G_W_SAT] * sat) / weights
            term = term or res[i, R_CH + int(cfg[G_CH_TEMP])] >= cfg[G_OVERTEMP]
            reward = 0.0 if term else 1.0 - cost
        res[i, R_REWARD] = reward
        res[i, R_TERM] = 1.0 if term else 0.0
        res[i, R_TRUNC] = 1.0 if (not term and k1 >= n_samples) else 0.0
        res[i, R_DIVERGED] = 1.0 if blown else 0.0
        cnt[i, K_SAMPLE] = k1
        _fill_inputs(i, k1, d, inp, tabs, ep, cnt, res, cfg)


@njit(cache=True, inline="always")
def _arena_views(arena):
    """The arrays of an engine's arena, in slot order."""
    f8, i8, f4 = np.float64, np.int64, np.float32
    return (view_2d(arena, A_PARAMS, f8), view_2d(arena, A_FAULTS, f8), view_2d(arena, A_STATE, f8),
            view_2d(arena, A_BACKUP, f8), view_1d(arena, A_STATUS, i8), view_1d(arena, A_REPLACE, np.bool_),
            view_1d(arena, A_AMBIENT, f8), view_3d(arena, A_INP, f8), view_3d(arena, A_OUT, f8),
            view_4d(arena, A_TABS, f8), view_2d(arena, A_EP, f8), view_2d(arena, A_CNT, i8), view_1d(arena, A_CFG, f8),
            view_4d(arena, A_RING, f4), view_2d(arena, A_OBS, f4), view_2d(arena, A_RES, f8), view_1d(arena, A_ACT, f8),
            view_2d(arena, A_WORK, f8), view_1d(arena, A_MEASURED, f8), view_1d(arena, A_VALUES, f8),
            view_1d(arena, A_PLANT, f8))


@njit(cache=True, inline="always")
def _hold_action(inp, act, cfg):
    """FTC: the torque action of each sub-env as its extra torque, held over the step."""
    if int(cfg[G_TASK]) == FTC:
        for j in range(inp.shape[1]):
            for i in range(act.shape[0]):
                inp[2, j, i] = act[i]


@njit(cache=True)
def _step_batch(arena):
    """One env step of every sub-environment of the engine whose arena is ``arena``: the kernel over the
    step's samples, then `_post`. Any level."""
    (params, faults, state, backup, status, replace, ambient, inp, out, tabs, ep, cnt, cfg, ring, obs, res, act, work,
     measured, values, plant) = _arena_views(arena)
    _hold_action(inp, act, cfg)
    advance_with_work(int(plant[PL_FRICTION]), int(plant[PL_COMPLIANCE]), plant[PL_THERMAL] > 0.5,
                      plant[PL_FAULTS] > 0.5, params, faults, state, inp[0], inp[1], inp[2], replace, ambient,
                      plant[PL_DT], int(plant[PL_SUBSTEPS]), out, 0, status, backup, work[0], work[1])
    _post(out, status, inp, tabs, ep, cnt, cfg, ring, obs, res, act, measured, values)


@njit(cache=True)
def _step_batch_full(arena):
    """`_step_batch` of a full-level engine: it compiles the full level's kernel only."""
    (params, faults, state, backup, status, replace, ambient, inp, out, tabs, ep, cnt, cfg, ring, obs, res, act, work,
     measured, values, plant) = _arena_views(arena)
    _hold_action(inp, act, cfg)
    advance_full_with_work(params, faults, state, inp[0], inp[1], inp[2], replace, ambient, plant[PL_DT],
                           int(plant[PL_SUBSTEPS]), out, 0, status, backup, work[0], work[1])
    _post(out, status, inp, tabs, ep, cnt, cfg, ring, obs, res, act, measured, values)


@njit(cache=True)
def _start(idx, rec, inp, tabs, ep, cnt, cfg, ring, obs, res):
    """First sample of new episodes of the sub-envs ``idx`` (plant at rest at t = 0, recorded in ``rec``):
    the window is filled with it, the labels are those of t = 0, and the first step's inputs prepared."""
    no = int(cfg[G_NOBS])
    nm = int(cfg[G_NM])
    clip = cfg[G_CLIP]
    m = np.empty(nm)
    values = np.empty(rec.shape[1])
    for i in idx:
        for ch in range(rec.shape[1]):
            values[ch] = rec[i, ch, 0]
            res[i, R_CH + ch] = rec[i, ch, 0]
        _measure_into(i, values, 0, ep, cnt, cfg, m)
        for c in range(no):
            z = (_obs_value(int(cfg[G_CODES + c]), m, nm) - cfg[G_CODES + no + c]) / cfg[G_CODES + 2 * no + c]
            z = min(max(z, -clip), clip)
            ring[i, :, :, c] = z
        _write_window(i, 0, ring, obs, cfg)
        for r in range(R_TIME):
            res[i, r] = 0.0
        _labels(i, 0, ep, res, cfg)
        cnt[i, K_SAMPLE] = 0
        cnt[i, K_SKIP] = 0
        _fill_inputs(i, 0, int(cfg[G_D]), inp, tabs, ep, cnt, res, cfg)
        for j in range(inp.shape[1]):
            inp[2, j, i] = 0.0


class Engine:
    """n sub-environments of one task. ``history`` sub-environments (the first ones) keep their episode's
    traces for rendering."""

    def __init__(self, config: TaskConfig, n: int, history: int = 0) -> None:
        self.config = c = config
        self.n = n
        d = c.step_samples
        no = len(c.channels)
        # an explicit initial temperature keeps the plant's ambient and initial temperatures separate arrays
        self.plant = BatchPlant(c.level, c.params, [[] for _ in range(n)], 20.0, c.dt_s,
                                replace_cascade=c.replace_cascade, initial_temperature_degc=np.full(n, 20.0))
        self.inp = np.zeros((3, d + 1, n))      # command, air load, extra torque; time-major
        self.command, self.external, self.extra = self.inp[0], self.inp[1], self.inp[2]
        self.out = np.zeros((n, N_CHANNELS, d + 1))
        self.rec = np.zeros((n, N_CHANNELS, 1))
        self.tabs = np.zeros((n, 2, 8, N_COLUMNS))       # compiled command and load profiles (grows)
        self.ep = np.zeros((n, N_EP))
        self.cnt = np.zeros((n, N_CNT), dtype=np.int64)
        self.ring = np.zeros((n, c.window_stride, 2 * c.window_length, no), dtype=np.float32)
        self.obs = np.zeros((n, c.window_length * no), dtype=np.float32)
        self.res = np.zeros((n, N_RES))
        self.act = np.zeros(n)       # the agents' actions: FD a class id, FTC the torque [N·m] of `inp[2]`
        self.cfg = self._pack_config()
        self.episodes: list[Episode | None] = [None] * n
        # per episode: its info with the values that change at every step set to placeholders
        self._info_templates: list[dict[str, Any]] = [self._info_template(0, 0, FAULT_CLASSES[0], SEVERITY_UNITS[0],
                                                                          float("inf"), 20.0)] * n
        self.episode_seed = np.zeros(n, dtype=np.int64)
        self.class_id = np.zeros(n, dtype=np.int64)
        self.class_name = np.full(n, FAULT_CLASSES[0], dtype=object)
        self.severity_unit = np.full(n, SEVERITY_UNITS[0], dtype=object)
        self.history = min(int(history), n)
        self.traces = np.full((self.history, c.n_samples + 1, 6), np.nan, dtype=np.float32)  # t, cmd, x, τ, Θ, a
        self._trace_idx = np.array([CHANNELS.index(k) for k in ("position_command_m", "x_surface_m",
                                                                "torque_motor_nm", "temperature_housing_degc")])
        self.last_action = np.zeros(n)
        self._substeps = c.substeps
        self._info_start = R_COST_TRACK if c.task == FTC else R_TIME
        self._float_keys = _FLOAT_INFO_KEYS[self._info_start - R_COST_TRACK:]
        present = np.ones(n, dtype=bool)                 # every key is present in every sub-env, at every step:
        present.flags.writeable = False                  # one read-only array serves all masks of all steps
        self._masks = dict.fromkeys(["_" + k for k in (FTC_INFO_KEYS if c.task == FTC else ()) + INFO_KEYS], present)
        self._work = np.zeros((2, n))
        self._measured = np.zeros(NM)
        self._values = np.zeros(N_CHANNELS)
        self._plant_scalars = np.array([*self.plant._laws(), self.plant.dt_s, self._substeps], dtype=float)
        self._full_level = self.plant.level.name == "full"
        self._pack()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for view in ("command", "external", "extra", "_arena", "obs0", "res_head0", "res_channels0"):  # rebuilt
            del state[view]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._pack()

    def _pack(self) -> None:
        """Move every array `_step_batch` touches, the plant's included, into one arena (again whenever an
        array is replaced): the attributes become views on it, and the step passes it as one argument."""
        p = self.plant
        arena = Arena([p.params, p.faults, p.state, p._backup, p.status, p.replace_cascade, p.ambient_degc,
                       self.inp, self.out, self.tabs, self.ep, self.cnt, self.cfg, self.ring, self.obs, self.res,
                       self.act, self._work, self._measured, self._values, self._plant_scalars])
        (p.params, p.faults, p.state, p._backup, p.status, p.replace_cascade, p.ambient_degc, self.inp, self.out,
         self.tabs, self.ep, self.cnt, self.cfg, self.ring, self.obs, self.res, self.act, self._work, self._measured,
         self._values, self._plant_scalars) = arena.views
        self.command, self.external, self.extra = self.inp[0], self.inp[1], self.inp[2]
        self._arena = arena.buffer
        # sub-env 0's rows, read at every step of a single env
        self.obs0, self.res_head0, self.res_channels0 = self.obs[0], self.res[0, :R_CH], self.res[0, R_CH:]

    def _pack_config(self) -> np.ndarray:
        c = self.config
        no = len(c.channels)
        cfg = np.zeros(G_CODES + 3 * no)
        cfg[G_TASK] = c.task
        cfg[G_D] = c.step_samples
        cfg[G_NM] = NM
        cfg[G_W] = c.window_length
        cfg[G_STRIDE] = c.window_stride
        cfg[G_NOBS] = no
        cfg[G_NSAMPLES] = c.n_samples
        cfg[G_DT] = c.sample_period_s
        cfg[G_CLIP] = c.obs_clip
        cfg[G_C_FA], cfg[G_C_MISS], cfg[G_C_ISO] = c.false_alarm_cost, c.missed_detection_cost, c.wrong_isolation_cost
        cfg[G_W_TRACK], cfg[G_W_ENERGY], cfg[G_W_SAT] = c.tracking_weight, c.energy_weight, c.saturation_weight
        cfg[G_E_SCALE] = c.tracking_error_scale_m
        cfg[G_TAU_LIM] = c.params.controller.torque_limit_nm
        cfg[G_SAT_START] = SATURATION_START
        cfg[G_OVERTEMP] = c.overtemperature_degc
        for g, name in ((G_CH_CMD, "position_command_m"), (G_CH_X, "x_surface_m"), (G_CH_TORQUE, "torque_motor_nm"),
                        (G_CH_TORQUE_REF, "torque_ref_nm"), (G_CH_TEMP, "temperature_housing_degc")):
            cfg[g] = CHANNELS.index(name)
        for k, name in enumerate(MEASURED_CHANNELS):
            cfg[G_MSRC + k] = CHANNELS.index(name) if name in CHANNELS else -1
        pairs = [MEASURED_CHANNELS.index(name) for pair in NOISE_PAIRS for name in pair]
        assert sorted(pairs) == list(range(NM))
        cfg[G_PAIRS:G_PAIRS + NM] = pairs
        cfg[G_CODES:G_CODES + no] = c.channel_codes
        cfg[G_CODES + no:G_CODES + 2 * no] = c.channel_offsets
        cfg[G_CODES + 2 * no:G_CODES + 3 * no] = c.channel_scales
        return cfg

    # ---- episodes ----
    def start(self, idx: Sequence[int], episode_seeds: Sequence[int]) -> None:
        """Start new episodes ``episode_seeds`` in the sub-environments ``idx``."""
        c = self.config
        idx = np.asarray(idx, dtype=np.int64)
        episodes = [c.distribution.sample(int(s), c.duration_s, c.params) for s in episode_seeds]
        self.plant.reset_scenarios(
            idx, params=[e.params for e in episodes], faults=[[e.fault] if e.fault is not None else []
                                                              for e in episodes],
            ambient_temperature_degc=[e.ambient_temperature_degc for e in episodes],
            initial_temperature_degc=[e.initial_temperature_degc for e in episodes])
        std = c.sensors.std_array()
        res = c.sensors.resolution_array()
        for i, e in zip(idx.tolist(), episodes, strict=True):
            self.episodes[i] = e
            ep = self.ep[i]
            ep[EP_CLASS] = e.fault_class_id
            ep[EP_ONSET] = e.onset_s
            ep[EP_RAMP] = e.ramp_s
            ep[EP_SEV01] = e.severity
            ep[EP_SEVSI] = e.severity_si
            ep[EP_AERO_K] = e.mission.air_load.stiffness_n_per_m
            ep[EP_AMBIENT] = e.ambient_temperature_degc
            ep[EP_STD:EP_STD + NM] = std * e.noise_scale
            ep[EP_RES:EP_RES + NM] = res * e.resolution_scale
            self.cnt[i, K_KEY] = int(e.noise_seed.generate_state(1, np.uint64)[0] >> np.uint64(1))
            self._load_profiles(i, e)
            self.episode_seed[i] = e.episode_seed
            self.class_id[i] = e.fault_class_id
            self.class_name[i] = e.fault_class_name
            self.severity_unit[i] = e.severity_unit
            self._info_templates[i] = self._info_template(
                int(e.episode_seed), int(e.fault_class_id), str(e.fault_class_name), str(e.severity_unit),
                float(e.onset_s), float(e.ambient_temperature_degc))
            dt = c.sample_period_s
            self.command[0, i] = _profile(i, 0, 0, dt, self.tabs, self.ep, self.cnt)
            self.external[0, i] = _profile(i, 1, 0, dt, self.tabs, self.ep, self.cnt)   # at rest, x = 0
            self.extra[:, i] = 0.0
            self.last_action[i] = 0.0
        self.plant.record(self.command[0], self.external[0], self.extra[0], self.rec, 0)
        _start(idx, self.rec, self.inp, self.tabs, self.ep, self.cnt, self.cfg, self.ring, self.obs, self.res)
        for i in idx[idx < self.history].tolist():
            self.traces[i] = np.nan
            self._trace(i, 0, self.rec[i:i + 1, :, 0:1])

    def _load_profiles(self, i: int, e: Episode) -> None:
        """Compile the episode's command and load profiles into the tables of sub-env ``i``."""
        dt = self.config.sample_period_s
        compiled = [compile_profile(e.mission.command_m, dt), compile_profile(e.mission.air_load.profile, dt)]
        need = max(len(per) + len(loc) for per, loc, _, _ in compiled)
        if need > self.tabs.shape[2]:
            grown = np.zeros(self.tabs.shape[:2] + (max(need, 2 * self.tabs.shape[2]), N_COLUMNS))
            grown[:, :, :self.tabs.shape[2]] = self.tabs
            self.tabs = grown
            self._pack()
        for which, (periodic, local, limit, fade_end_s) in enumerate(compiled):
            self.tabs[i, which, :len(periodic)] = periodic
            self.tabs[i, which, len(periodic):len(periodic) + len(local)] = local
            self.cnt[i, K_PERIODIC + which] = len(periodic)
            self.cnt[i, K_LOCAL + which] = len(local)
            self.cnt[i, K_CURSOR + which] = 0
            self.ep[i, EP_SETTLED + which] = 0.0
            self.ep[i, EP_LIMIT + which] = limit
            self.ep[i, EP_FADE_END + which] = fade_end_s

    def skip(self, mask: np.ndarray) -> None:
        """Exclude the sub-envs in ``mask`` from the next step's bookkeeping (they are about to restart)."""
        self.cnt[:, K_SKIP] = mask

    # ---- stepping ----
    def step(self) -> None:
        """Advance every sub-environment by one env step (inputs already in place)."""
        (_step_batch_full if self._full_level else _step_batch)(self._arena)
        if self.history:
            d = self.config.step_samples
            for i in range(self.history):
                if not self.cnt[i, K_SKIP]:
                    self._trace(i, int(self.cnt[i, K_SAMPLE]) - d + 1, self.out[i:i + 1, :, 1:])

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
    def _info_template(self, seed: int, class_id: int, class_name: str, unit: str, onset_s: float,
                       ambient_degc: float) -> dict[str, Any]:
        """The ``info`` of an episode with its per-step entries (filled by `info`) as placeholders: a copy
        of it keeps the keys in `INFO_KEYS` order at every step."""
        info: dict[str, Any] = dict.fromkeys(FTC_INFO_KEYS, 0.0) if self.config.task == FTC else {}
        info.update({"time_s": 0.0, "episode_seed": seed, "fault_class_id": class_id,
                     "fault_class_name": class_name, "fault_active": False, "target_class_id": 0,
                     "fault_severity": 0.0, "fault_severity_si": 0.0, "fault_severity_unit": unit,
                     "fault_onset_s": onset_s, "diverged": False, "ambient_temperature_degc": ambient_degc,
                     "true_channels": None})
        return info

    def info(self, i: int, values: list[float] | None = None) -> dict[str, Any]:
        """The ``info`` dict of sub-env ``i`` (fresh objects, Python scalars and a fresh channel array);
        ``values`` is ``res[i, :R_CH].tolist()`` when the caller already has it."""
        v = self.res[i, :R_CH].tolist() if values is None else values
        info = self._info_templates[i].copy()
        info["time_s"] = v[R_TIME]
        if v[R_ACTIVE] > 0.5:
            info["fault_active"] = True
            info["target_class_id"] = info["fault_class_id"]
        info["fault_severity"] = v[R_SEV01]
        info["fault_severity_si"] = v[R_SEVSI]
        if v[R_DIVERGED] > 0.5:
            info["diverged"] = True
        info["true_channels"] = (self.res_channels0 if i == 0 else self.res[i, R_CH:]).copy()
        if self.config.task == FTC:
            info["cost_tracking"] = v[R_COST_TRACK]
            info["cost_energy"] = v[R_COST_ENERGY]
            info["cost_saturation"] = v[R_COST_SAT]
        return info

    def info_batch(self) -> dict[str, np.ndarray]:
        """``info`` of every sub-env as arrays, with the ``_key`` masks of Gymnasium's vector envs."""
        r = self.res
        start = self._info_start
        floats = r[:, start:R_CH].T.copy()                # one copy; each key gets a row of it
        info: dict[str, np.ndarray] = dict(zip(self._float_keys, list(floats), strict=True))
        active = r[:, R_ACTIVE] > 0.5
        info["episode_seed"] = self.episode_seed.copy()
        info["fault_class_id"] = self.class_id.copy()
        info["fault_class_name"] = self.class_name.copy()
        info["fault_active"] = active
        info["target_class_id"] = self.class_id * active
        info["fault_severity_unit"] = self.severity_unit.copy()
        info["fault_onset_s"] = self.ep[:, EP_ONSET].copy()
        info["diverged"] = r[:, R_DIVERGED] > 0.5
        info["ambient_temperature_degc"] = self.ep[:, EP_AMBIENT].copy()
        info["true_channels"] = r[:, R_CH:].copy()
        info.update(self._masks)
        return info

    @property
    def rewards(self) -> np.ndarray:
        return self.res[:, R_REWARD]

    @property
    def terminated(self) -> np.ndarray:
        return self.res[:, R_TERM] > 0.5

    @property
    def truncated(self) -> np.ndarray:
        return self.res[:, R_TRUNC] > 0.5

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
