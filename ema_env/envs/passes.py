"""The compiled passes every task shares, sub-env by sub-env: measure the new samples, write them
normalised into the ring buffer, build the window observation, the labels, and the mission inputs of the
next step. A task's own pass (`ema_env.envs.task_fd`, `ema_env.envs.task_ftc`) calls them around its
reward.

Ring buffer: the window holds W samples ``stride`` apart. Sample k of an episode goes to sub-ring
``k mod stride`` at position ``q = (k div stride) mod W``, written twice (``q`` and ``q + W``), so that the
window of the latest sample is the contiguous slice ``q + 1 … q + W`` of one sub-ring, oldest first.

Every number a sub-environment produces depends only on its own episode and step count, never on the
batch it runs in, so the vector env reproduces `SyncVectorEnv` bit for bit.
"""

import numpy as np

from ema_env.jit import compiled, inlined
from ema_env.physics.fault_laws import fault_progress
from ema_env.sensors import measured_sample

from .layout import CFG, CNT, EP, NM, RES
from .profiles import profile_value, standard_normal_pair

__all__ = ["obs_codes_at", "profile", "fill_inputs", "labels", "measure_into", "log_sample", "write_window",
           "sample_pass", "finish", "start"]


@compiled
def obs_codes_at(cfg):
    """Offsets in ``cfg`` of the observation's channel codes, offsets and scales (``n_obs`` each)."""
    no = int(cfg[CFG.n_obs])
    return CFG.size, CFG.size + no, CFG.size + 2 * no


@compiled
def profile(i, which, k, dt, tabs, ep, cnt):
    """Profile ``which`` (0: command [m], 1: air load [N]) of sub-env ``i`` at its sample ``k``."""
    value, cursor, settled = profile_value(tabs[i, which], cnt[i, CNT.periodic + which], cnt[i, CNT.local + which],
                                           cnt[i, CNT.cursor + which], ep[i, EP.settled + which],
                                           ep[i, EP.limit + which], ep[i, EP.fade_end_s + which], k * dt, k)
    cnt[i, CNT.cursor + which] = cursor
    ep[i, EP.settled + which] = settled
    ep[i, EP.value + which] = value
    return value


@inlined
def fill_inputs(i, k1, d, inp, tabs, ep, cnt, res, cfg):
    """Command and air load of sub-env ``i`` for its next step (samples k1 … k1 + d); the values of
    sample k1 were evaluated by the previous call. The aerodynamic spring acts on the position at k1."""
    x_now = res[i, RES.channels + int(cfg[CFG.ch_x])]
    stiffness = ep[i, EP.aero_stiffness_n_per_m]
    dt = cfg[CFG.sample_period_s]
    inp[0, 0, i] = ep[i, EP.value]
    inp[1, 0, i] = stiffness * x_now + ep[i, EP.value + 1]
    for j in range(1, d + 1):
        inp[0, j, i] = profile(i, 0, k1 + j, dt, tabs, ep, cnt)
        inp[1, j, i] = stiffness * x_now + profile(i, 1, k1 + j, dt, tabs, ep, cnt)


@inlined
def labels(i, k1, ep, res, cfg):
    """Time, fault-active flag, target class and severity of sub-env ``i`` at its sample ``k1``: a sample
    is faulty from the onset on."""
    t1 = k1 * cfg[CFG.sample_period_s]
    res[i, RES.time_s] = t1
    onset = ep[i, EP.onset_s]
    active = t1 >= onset
    res[i, RES.fault_active] = 1.0 if active else 0.0
    res[i, RES.target_class_id] = ep[i, EP.class_id] if active else 0.0
    progress = fault_progress(t1, onset, ep[i, EP.ramp_s])
    res[i, RES.fault_severity] = ep[i, EP.severity] * progress
    res[i, RES.fault_severity_si] = ep[i, EP.severity_si] * progress


@inlined
def measure_into(i, values, sample, ep, cnt, cfg, m):
    """Measured samples of sub-env ``i`` from its true channel ``values`` into ``m`` (`ema_env.sensors`).
    Normal pair p of a sample feeds the measured channels ``noise_pairs[2p]`` and ``[2p + 1]``; a pair whose
    channels are both noise-free is not drawn."""
    key = cnt[i, CNT.noise_key]
    nm = m.shape[0]
    n_pairs = (nm + 1) // 2
    for p in range(n_pairs):
        c0 = int(cfg[CFG.noise_pairs + 2 * p])
        c1 = int(cfg[CFG.noise_pairs + 2 * p + 1])
        if ep[i, EP.noise_std + c0] > 0.0 or ep[i, EP.noise_std + c1] > 0.0:
            z0, z1 = standard_normal_pair(key, sample * n_pairs + p)
        else:
            z0, z1 = 0.0, 0.0
        m[c0] = z0
        m[c1] = z1
    for c in range(nm):
        src = int(cfg[CFG.measured_source + c])
        true_value = ep[i, EP.ambient_degc] if src < 0 else values[src]
        m[c] = measured_sample(true_value, ep[i, EP.noise_std + c], ep[i, EP.resolution + c], m[c])


@inlined
def _obs_value(code, m, nm):
    """Observation channel ``code``: a measured channel, or one of `ema_env.sensors.DERIVED_CHANNELS`."""
    if code < nm:
        return m[code]
    if code == nm:
        return m[0] - m[1]          # tracking error: command − rod position
    return m[2] - m[1]              # transmission deflection: motor-side − rod position


@inlined
def _normalised(cfg, c, m):
    """Observation channel ``c`` of the measured sample ``m``, normalised and clipped."""
    codes, offsets, scales = obs_codes_at(cfg)
    z = (_obs_value(int(cfg[codes + c]), m, m.shape[0]) - cfg[offsets + c]) / cfg[scales + c]
    clip = cfg[CFG.obs_clip]
    return min(max(z, -clip), clip)


@inlined
def _ring_slot(k, stride, W):
    return k % stride, (k // stride) % W


@inlined
def write_window(i, k, ring, obs, cfg):
    """The observation of sub-env ``i`` at its sample ``k``: one contiguous slice of a sub-ring."""
    no = int(cfg[CFG.n_obs])
    W = int(cfg[CFG.window_length])
    r, q = _ring_slot(k, int(cfg[CFG.window_stride]), W)
    for a in range(W):               # explicit loops: numba's slice assignment and reshape cost more here
        for c in range(no):
            obs[i, a * no + c] = ring[i, r, q + 1 + a, c]


@inlined
def log_sample(i, k, measured, values, log_measured, log_true):
    """Keep sample ``k`` of sub-env ``i``, measured and true, when the engine logs its episodes."""
    if log_measured.shape[1] > 0:
        for c in range(measured.shape[0]):
            log_measured[i, k, c] = measured[c]
        for ch in range(values.shape[0]):
            log_true[i, k, ch] = values[ch]


@inlined
def sample_pass(i, a, blown):
    """Measure sub-env ``i``'s samples k0 + 1 … k0 + d of this step into its ring buffer (held at the last
    one if its plant blew up) and keep its last true channels."""
    cfg = a.cfg
    ring = a.ring
    d = int(cfg[CFG.step_samples])
    W = int(cfg[CFG.window_length])
    stride = int(cfg[CFG.window_stride])
    no = int(cfg[CFG.n_obs])
    k0 = a.cnt[i, CNT.sample]
    for j in range(1, d + 1):
        r, q = _ring_slot(k0 + j, stride, W)
        if blown:                        # frozen plant: hold the last sample
            r0, q0 = _ring_slot(k0 + j - 1, stride, W)
            for c in range(no):
                z = ring[i, r0, q0, c]
                ring[i, r, q, c] = z
                ring[i, r, q + W, c] = z
            if a.log_measured.shape[1] > 0:
                log_sample(i, k0 + j, a.log_measured[i, k0 + j - 1], a.log_true[i, k0 + j - 1], a.log_measured,
                           a.log_true)
            continue
        for ch in range(a.values.shape[0]):
            a.values[ch] = a.out[i, ch, j]
        measure_into(i, a.values, k0 + j, a.ep, a.cnt, cfg, a.measured)
        log_sample(i, k0 + j, a.measured, a.values, a.log_measured, a.log_true)
        for c in range(no):
            z = _normalised(cfg, c, a.measured)
            ring[i, r, q, c] = z
            ring[i, r, q + W, c] = z
    if not blown:
        for ch in range(a.out.shape[1]):
            a.res[i, RES.channels + ch] = a.out[i, ch, d]


@inlined
def finish(i, a, reward, terminated, blown):
    """Close sub-env ``i``'s step: window, labels, reward and flags, then the next step's inputs."""
    cfg = a.cfg
    d = int(cfg[CFG.step_samples])
    k1 = a.cnt[i, CNT.sample] + d
    write_window(i, k1, a.ring, a.obs, cfg)
    labels(i, k1, a.ep, a.res, cfg)
    a.res[i, RES.reward] = reward
    a.res[i, RES.terminated] = 1.0 if terminated else 0.0
    a.res[i, RES.truncated] = 1.0 if (not terminated and k1 >= int(cfg[CFG.n_samples])) else 0.0
    a.res[i, RES.diverged] = 1.0 if blown else 0.0
    a.cnt[i, CNT.sample] = k1
    fill_inputs(i, k1, d, a.inp, a.tabs, a.ep, a.cnt, a.res, cfg)


@compiled
def start(idx, rec, inp, tabs, ep, cnt, cfg, ring, obs, res, log_measured, log_true):
    """First sample of new episodes of the sub-envs ``idx`` (plant at rest at t = 0, recorded in ``rec``):
    the window is filled with it (and logged), the labels are those of t = 0, and the first step's inputs
    prepared."""
    m = np.empty(NM)
    values = np.empty(rec.shape[1])
    for i in idx:
        for ch in range(rec.shape[1]):
            values[ch] = rec[i, ch, 0]
            res[i, RES.channels + ch] = rec[i, ch, 0]
        measure_into(i, values, 0, ep, cnt, cfg, m)
        log_sample(i, 0, m, values, log_measured, log_true)
        for c in range(int(cfg[CFG.n_obs])):
            ring[i, :, :, c] = _normalised(cfg, c, m)
        write_window(i, 0, ring, obs, cfg)
        for r in range(RES.time_s):
            res[i, r] = 0.0
        labels(i, 0, ep, res, cfg)
        cnt[i, CNT.sample] = 0
        cnt[i, CNT.skip] = 0
        fill_inputs(i, 0, int(cfg[CFG.step_samples]), inp, tabs, ep, cnt, res, cfg)
        for j in range(inp.shape[1]):
            inp[2, j, i] = 0.0
