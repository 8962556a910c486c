"""Fixed-step RK4 integrator of the EMA over a batch of scenarios, with Karnopp stick-slip.

Arrays are laid out scenario-last (structure of arrays): ``state[j, i]`` is state j of scenario i, and
the innermost loop runs over scenarios with no data-dependent branch that LLVM cannot turn into a
select, so it compiles to SIMD code. Scenarios never interact: each one's result is bit-identical
whatever batch it runs in and wherever it sits in the batch (no fast-math, and the exp of the Stribeck
term is the branch-free `ema_env.physics.numerics.exp_neg`).

One call advances every scenario by ``n_intervals`` output intervals of ``substeps`` steps of ``dt_s``,
holding the inputs of interval k (position command, air load, extra torque) constant over it, as a
digital flight-control computer does at its frame rate; after each interval it checks for blow-up and
records the output channels.

Stick-slip (advanced and full levels): while the nut-screw slides, eq. 7 opposes the sliding velocity.
After each step, if the screw velocity changed sign or fell below the stick band and the static friction
can hold the net force on the rotor, the rotor is stopped exactly (its kinetic energy is booked as
friction loss and heat) and held: its acceleration is zero and friction equals the net force, until that
force exceeds the breakaway force F_cl + F_st + |F_L|·(a ± b) (+ F_jam), checked at the start of a step.

Slow modulations are evaluated once per step, at its start: the effective x0 (dilation eq. 16, wear
eq. 18), the friction factor μ̃_f(Θ) (eq. 15), the jam force, the cooling factor and the free-run
disconnection. Their time constants (≥ seconds) are 10⁴ steps or more.
"""

import math

import numpy as np
from numba import njit

from ema_env.kernel.layout import (
    ABSURD_OMEGA_RAD_S,
    ABSURD_POSITION_M,
    ABSURD_TEMPERATURE_DEGC,
    ABSURD_TORQUE_NM,
    ABSURD_VELOCITY_M_S,
    C_CMD,
    C_DEFORM,
    C_E_DAMP,
    C_E_FRIC,
    C_E_KIN,
    C_E_MOD,
    C_E_SPRING,
    C_F_EXT,
    C_F_FRIC,
    C_F_TRANS,
    C_JAM,
    C_OMEGA,
    C_P_DAMP,
    C_P_FRIC,
    C_P_MOTOR,
    C_SPEED_REF,
    C_STUCK,
    C_TEMP,
    C_TORQUE,
    C_TORQUE_REF,
    C_V,
    C_W_EXT,
    C_W_MOTOR,
    C_X,
    C_X0,
    C_XM,
    COMPLIANCE_BACKLASH,
    COMPLIANCE_LINEAR,
    COMPLIANCE_RIGID,
    F_COOL_FACTOR,
    F_COOL_ONSET,
    F_COOL_RAMP,
    F_FREE_ONSET,
    F_JAM_FORCE,
    F_JAM_ONSET,
    F_JAM_RAMP,
    F_WEAR_BACKLASH,
    F_WEAR_ONSET,
    F_WEAR_RAMP,
    FRICTION_KARAM,
    FRICTION_NONE,
    FRICTION_VISCOUS,
    N_FAULT_SLOTS,
    N_STATES,
    S_CONNECTED,
    S_E_DAMPING,
    S_E_FRICTION,
    S_E_MODULATION,
    S_OMEGA,
    S_STEPS,
    S_STUCK,
    S_TEMP,
    S_THETA,
    S_TORQUE,
    S_TORQUE_RATE,
    S_V,
    S_W_EXT,
    S_W_MOTOR,
    S_X,
    S_X0,
)
from ema_env.kernel.pipeline import KernelCompiler
from ema_env.kernel.views import unowned
from ema_env.params import (
    N_PARAMS,
    N_TEMPERATURE_POINTS,
    P_A,
    P_ALPHA_X,
    P_B,
    P_CL_OMEGA,
    P_CL_ZETA,
    P_COND,
    P_D,
    P_FCL,
    P_FSLOPE,
    P_FST,
    P_FTAB,
    P_FV,
    P_HEATCAP,
    P_J,
    P_K,
    P_KP,
    P_KV,
    P_MASS,
    P_OMEGA_LIM,
    P_RATIO,
    P_TORQUE_LIM,
    P_TREF,
    P_TTAB,
    P_VST,
    P_VSTICK,
    P_X0,
)
from ema_env.physics.compliance import (
    contact_damping_force_n,
    elastic_energy_j,
    elastic_force_n,
    flank_contact_load_n,
    linear_damping_force_n,
    linear_elastic_force_n,
)
from ema_env.physics.control import (
    speed_reference_rad_s,
    torque_loop_acceleration_nm_s2,
    torque_reference_nm,
)
from ema_env.physics.fault_laws import fault_progress, worn_backlash_m
from ema_env.physics.friction import (
    friction_power_w,
    jammed_friction_magnitude_n,
    karam_breakaway_magnitude_n,
    karam_friction_magnitude_n,
    sign,
    table_segment_increment,
    viscous_friction_n,
)
from ema_env.physics.nut_screw import screw_force_n, screw_velocity_m_s
from ema_env.physics.thermal import dilated_backlash_m, housing_temperature_rate_k_s

STATUS_OK = -1
# the _load_* tuples below are written out for these sizes
assert N_PARAMS == 49 and N_FAULT_SLOTS == 10 and N_STATES == 16 and N_TEMPERATURE_POINTS == 9


@njit(cache=True, error_model="numpy", inline="always")
def _spring_energy(compliance_law, k, deformation_m, backlash_m, connected):
    if compliance_law == COMPLIANCE_RIGID:
        return 0.0
    if compliance_law == COMPLIANCE_BACKLASH:
        energy = elastic_energy_j(deformation_m, backlash_m, k)
    else:
        energy = 0.5 * k * deformation_m * deformation_m
    return energy * connected


@njit(cache=True, error_model="numpy", inline="always")
def _compliance(compliance_law, k, d, deformation_m, deformation_rate_m_s, backlash_m, connected):
    """Elastic and damping forces of the compliance [N] (eqs. 5-6, or 9-13); zero after a free-run."""
    if compliance_law == COMPLIANCE_BACKLASH:
        fe = elastic_force_n(deformation_m, backlash_m, k)
        fd = contact_damping_force_n(deformation_m, deformation_rate_m_s, backlash_m, d, fe)
    else:
        fe = linear_elastic_force_n(deformation_m, k)
        fd = linear_damping_force_n(deformation_rate_m_s, d)
    return fe * connected, fd * connected


@njit(cache=True, error_model="numpy", inline="always")
def _derivatives(friction_law, compliance_law, thermal_on, p, theta, omega, x, v, torque, torque_rate,
                 temp, stuck, slide_direction, command_m, external_n, extra_torque_nm, replace_cascade,
                 ambient_degc, backlash_m, jam_n, cooling_factor, connected, mu):
    """Time derivatives of the integrated states and the algebraic signals of one scenario.

    Sliding friction opposes ``slide_direction``, the sign of the screw velocity at the start of the step
    (or of the net force if the rotor starts at rest): held over the step's RK4 stages, so that a stage
    overshooting zero speed does not reverse the friction; the end-of-step stick check catches the zero
    crossing.

    Returns (dθ, dω, dx, dv, dC, dĊ, dΘ, P_motor, P_ext, P_f, P_d, ω_ref, C_ref, F_trans, F_f).
    """
    r = p[P_RATIO]
    speed_ref = speed_reference_rad_s(command_m, x, p[P_KP], p[P_OMEGA_LIM])
    torque_ref = torque_reference_nm(speed_ref, omega, p[P_KV], p[P_TORQUE_LIM], extra_torque_nm,
                                     replace_cascade)
    d_torque_rate = torque_loop_acceleration_nm_s2(torque, torque_rate, torque_ref, p[P_CL_ZETA],
                                                   p[P_CL_OMEGA])
    reflected_mass = p[P_J] / (r * r)
    mass = p[P_MASS]
    force_motor = screw_force_n(torque, r)                                     # eq. 1
    if compliance_law == COMPLIANCE_RIGID:
        # functional level: perfect transformer, rotor and surface as one reflected mass (eqs. 1-2)
        accel = (force_motor - external_n) / (reflected_mass + mass)
        d_omega = accel / r
        d_v = accel
        f_trans = mass * accel + external_n
        f_fric = 0.0
        p_fric = 0.0
        p_damp = 0.0
    else:
        v_screw = screw_velocity_m_s(omega, r)                                 # eq. 2
        deform = r * theta - x
        deform_rate = v_screw - v
        f_el, f_damp = _compliance(compliance_law, p[P_K], p[P_D], deform, deform_rate, backlash_m,
                                   connected)
        f_trans = f_el + f_damp
        net = force_motor - f_trans
        if friction_law == FRICTION_KARAM:
            direction = slide_direction
            contact = flank_contact_load_n(f_trans, backlash_m, p[P_K]) if compliance_law == COMPLIANCE_BACKLASH \
                else abs(f_trans)
            mag = karam_friction_magnitude_n(v_screw, f_trans, contact, direction, p[P_FCL], p[P_FST],
                                             p[P_VST], p[P_A], p[P_B])      # eqs. 7, 15
            sliding = direction * jammed_friction_magnitude_n(mu * mag, jam_n)     # eq. 17
            f_fric = net if stuck else sliding
        elif friction_law == FRICTION_VISCOUS:
            f_fric = viscous_friction_n(v_screw, p[P_FV])                      # eq. 4
        else:
            f_fric = 0.0
        d_omega = 0.0 if stuck else (net - f_fric) * (1.0 / (reflected_mass * r))
        d_v = (f_trans - external_n) * (1.0 / mass)
        # eq. 8; friction never generates energy: a stage that overshoots zero speed inside the step where
        # the screw stops would give a small negative product, which is left to the balance residual
        p_fric = 0.0 if stuck else max(friction_power_w(f_fric, v_screw), 0.0)
        p_damp = f_damp * deform_rate                                              # eq. 14
    d_temp = 0.0
    if thermal_on:
        d_temp = housing_temperature_rate_k_s(p_fric + p_damp, temp, ambient_degc, p[P_HEATCAP],
                                              p[P_COND] * cooling_factor)
    return (omega, d_omega, v, d_v, torque_rate, d_torque_rate, d_temp, torque * omega, -external_n * v,
            p_fric, p_damp, speed_ref, torque_ref, f_trans, f_fric)


@njit(cache=True, error_model="numpy", inline="always")
def _thermal_modulation(thermal_on, compliance_law, p, temperature_degc):
    """Nominal x0 after dilation (eq. 16) and the friction factor (eq. 15) at a housing temperature."""
    x0 = p[P_X0] if compliance_law == COMPLIANCE_BACKLASH else 0.0
    mu = 1.0
    if thermal_on:
        x0 = dilated_backlash_m(x0, temperature_degc, p[P_TREF], p[P_ALPHA_X])
        # eq. 15 as temperature_friction_factor, written out over the table's segments so that it vectorises
        mu = p[P_FTAB]
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 0], p[P_TTAB + 1], p[P_FSLOPE + 0])
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 1], p[P_TTAB + 2], p[P_FSLOPE + 1])
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 2], p[P_TTAB + 3], p[P_FSLOPE + 2])
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 3], p[P_TTAB + 4], p[P_FSLOPE + 3])
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 4], p[P_TTAB + 5], p[P_FSLOPE + 4])
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 5], p[P_TTAB + 6], p[P_FSLOPE + 5])
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 6], p[P_TTAB + 7], p[P_FSLOPE + 6])
        mu += table_segment_increment(temperature_degc, p[P_TTAB + 7], p[P_TTAB + 8], p[P_FSLOPE + 7])
    return x0, mu


@njit(cache=True, error_model="numpy", inline="always")
def _fault_modulation(faults_on, fs, time_s):
    """Jam force [N], wear [m], cooling factor and connection (0 after a free-run) at a time."""
    jam = 0.0
    wear = 0.0
    cooling = 1.0
    connected = 1.0
    if faults_on:
        jam = fs[F_JAM_FORCE] * fault_progress(time_s, fs[F_JAM_ONSET], fs[F_JAM_RAMP])
        wear = fs[F_WEAR_BACKLASH] * fault_progress(time_s, fs[F_WEAR_ONSET], fs[F_WEAR_RAMP])
        cooling = 1.0 - (1.0 - fs[F_COOL_FACTOR]) * fault_progress(time_s, fs[F_COOL_ONSET], fs[F_COOL_RAMP])
        connected = 0.0 if time_s >= fs[F_FREE_ONSET] else 1.0
    return jam, wear, cooling, connected


@njit(cache=True, error_model="numpy", inline="always")
def _hold_check(compliance_law, thermal_on, p, theta, x, v, torque, backlash_m, connected, jam_n, mu):
    """Whether static friction can hold the rotor at rest in this state (Karnopp), and the net force on
    the rotor at rest [N] (motor force minus transmitted force, friction excluded)."""
    r = p[P_RATIO]
    fe, fd = _compliance(compliance_law, p[P_K], p[P_D], r * theta - x, -v, backlash_m, connected)
    load = fe + fd
    net = screw_force_n(torque, r) - load
    contact = flank_contact_load_n(load, backlash_m, p[P_K]) if compliance_law == COMPLIANCE_BACKLASH else abs(load)
    mag = karam_breakaway_magnitude_n(load, contact, sign(net), p[P_FCL], p[P_FST], p[P_VST], p[P_VSTICK], p[P_A],
                                      p[P_B])
    return abs(net) <= jammed_friction_magnitude_n(mu * mag, jam_n), net


@njit(cache=True, error_model="numpy", inline="always")
def _params_rows(a):
    """The rows of the 2-D params array as a tuple of 1-D arrays (the hot loop takes them as separate,
    non-aliasing pointers), as owner-less views (`ema_env.kernel.views`)."""
    a = unowned(a)
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13], a[14],
            a[15], a[16], a[17], a[18], a[19], a[20], a[21], a[22], a[23], a[24], a[25], a[26], a[27], a[28],
            a[29], a[30], a[31], a[32], a[33], a[34], a[35], a[36], a[37], a[38], a[39], a[40], a[41], a[42],
            a[43], a[44], a[45], a[46], a[47], a[48])


@njit(cache=True, error_model="numpy", inline="always")
def _params_at(rows, i):
    """Scenario i of the params rows as a tuple of floats (index it with the P_* constants)."""
    return (rows[0][i], rows[1][i], rows[2][i], rows[3][i], rows[4][i], rows[5][i], rows[6][i],
            rows[7][i], rows[8][i], rows[9][i], rows[10][i], rows[11][i], rows[12][i], rows[13][i],
            rows[14][i], rows[15][i], rows[16][i], rows[17][i], rows[18][i], rows[19][i], rows[20][i],
            rows[21][i], rows[22][i], rows[23][i], rows[24][i], rows[25][i], rows[26][i], rows[27][i],
            rows[28][i], rows[29][i], rows[30][i], rows[31][i], rows[32][i], rows[33][i], rows[34][i],
            rows[35][i], rows[36][i], rows[37][i], rows[38][i], rows[39][i], rows[40][i], rows[41][i],
            rows[42][i], rows[43][i], rows[44][i], rows[45][i], rows[46][i], rows[47][i], rows[48][i])


@njit(cache=True, error_model="numpy", inline="always")
def _faults_rows(a):
    """The rows of the 2-D faults array as a tuple of 1-D arrays (the hot loop takes them as separate,
    non-aliasing pointers), as owner-less views (`ema_env.kernel.views`)."""
    a = unowned(a)
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9])


@njit(cache=True, error_model="numpy", inline="always")
def _faults_at(rows, i):
    """Scenario i of the faults rows as a tuple of floats (index it with the F_* constants)."""
    return (rows[0][i], rows[1][i], rows[2][i], rows[3][i], rows[4][i], rows[5][i], rows[6][i],
            rows[7][i], rows[8][i], rows[9][i])


@njit(cache=True, error_model="numpy", inline="always")
def _state_rows(a):
    """The rows of the 2-D state array as a tuple of 1-D arrays (the hot loop takes them as separate,
    non-aliasing pointers), as owner-less views (`ema_env.kernel.views`)."""
    a = unowned(a)
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13], a[14],
            a[15])


@njit(cache=True, error_model="numpy", inline="always")
def _state_at(rows, i):
    """Scenario i of the state rows as a tuple of floats (index it with the S_* constants)."""
    return (rows[0][i], rows[1][i], rows[2][i], rows[3][i], rows[4][i], rows[5][i], rows[6][i],
            rows[7][i], rows[8][i], rows[9][i], rows[10][i], rows[11][i], rows[12][i], rows[13][i],
            rows[14][i], rows[15][i])


@njit(cache=True, error_model="numpy", inline="always")
def _step(friction_law, compliance_law, thermal_on, faults_on, p, fs, st, command_m, external_n,
          extra_torque_nm, replace_cascade, ambient_degc, x0_thermal, mu, dt):
    """One RK4 step of one scenario, with the discrete stick-slip and modulation updates: new state tuple."""
    th0 = st[S_THETA]
    om0 = st[S_OMEGA]
    x_0 = st[S_X]
    v_0 = st[S_V]
    tq0 = st[S_TORQUE]
    tr0 = st[S_TORQUE_RATE]
    te0 = st[S_TEMP]
    r = p[P_RATIO]
    # faults act from the step nearest to their onset: their laws are read at the step's midpoint
    jam, wear, cooling, connected = _fault_modulation(faults_on, fs, (st[S_STEPS] + 0.5) * dt)
    x0 = worn_backlash_m(x0_thermal, wear)                                          # eq. 18
    modulation = st[S_E_MODULATION]
    if compliance_law != COMPLIANCE_RIGID:
        deform = r * th0 - x_0
        modulation += (_spring_energy(compliance_law, p[P_K], deform, x0, connected)
                       - _spring_energy(compliance_law, p[P_K], deform, st[S_X0], st[S_CONNECTED]))
    karam = friction_law == FRICTION_KARAM
    stuck = False
    direction = sign(om0)
    if karam:
        holdable, net0 = _hold_check(compliance_law, thermal_on, p, th0, x_0, v_0, tq0, x0, connected, jam, mu)
        stuck = st[S_STUCK] > 0.5 and holdable
        if om0 == 0.0:
            direction = sign(net0)

    h = 0.5 * dt
    a1 = _derivatives(friction_law, compliance_law, thermal_on, p, th0, om0, x_0, v_0, tq0, tr0, te0, stuck,
                      direction, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc, x0, jam,
                      cooling, connected, mu)
    a2 = _derivatives(friction_law, compliance_law, thermal_on, p, th0 + h * a1[0], om0 + h * a1[1],
                      x_0 + h * a1[2], v_0 + h * a1[3], tq0 + h * a1[4], tr0 + h * a1[5], te0 + h * a1[6],
                      stuck, direction, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc, x0, jam,
                      cooling, connected, mu)
    a3 = _derivatives(friction_law, compliance_law, thermal_on, p, th0 + h * a2[0], om0 + h * a2[1],
                      x_0 + h * a2[2], v_0 + h * a2[3], tq0 + h * a2[4], tr0 + h * a2[5], te0 + h * a2[6],
                      stuck, direction, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc, x0, jam,
                      cooling, connected, mu)
    a4 = _derivatives(friction_law, compliance_law, thermal_on, p, th0 + dt * a3[0], om0 + dt * a3[1],
                      x_0 + dt * a3[2], v_0 + dt * a3[3], tq0 + dt * a3[4], tr0 + dt * a3[5], te0 + dt * a3[6],
                      stuck, direction, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc, x0, jam,
                      cooling, connected, mu)
    w = dt / 6.0
    th1 = th0 + w * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
    om1 = om0 + w * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
    x_1 = x_0 + w * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
    v_1 = v_0 + w * (a1[3] + 2.0 * a2[3] + 2.0 * a3[3] + a4[3])
    tq1 = tq0 + w * (a1[4] + 2.0 * a2[4] + 2.0 * a3[4] + a4[4])
    tr1 = tr0 + w * (a1[5] + 2.0 * a2[5] + 2.0 * a3[5] + a4[5])
    te1 = te0 + w * (a1[6] + 2.0 * a2[6] + 2.0 * a3[6] + a4[6])
    e_friction = st[S_E_FRICTION] + w * (a1[9] + 2.0 * a2[9] + 2.0 * a3[9] + a4[9])
    if karam and not stuck:
        v_old = om0 * r
        v_new = om1 * r
        if v_old * v_new < 0.0 or abs(v_new) < p[P_VSTICK]:
            if _hold_check(compliance_law, thermal_on, p, th1, x_1, v_1, tq1, x0, connected, jam, mu)[0]:
                kinetic = 0.5 * p[P_J] * om1 * om1
                e_friction += kinetic
                if thermal_on:
                    te1 += kinetic / p[P_HEATCAP]
                om1 = 0.0
                stuck = True
    return (th1, om1, x_1, v_1, tq1, tr1, te1,
            st[S_W_MOTOR] + w * (a1[7] + 2.0 * a2[7] + 2.0 * a3[7] + a4[7]),
            st[S_W_EXT] + w * (a1[8] + 2.0 * a2[8] + 2.0 * a3[8] + a4[8]),
            e_friction,
            st[S_E_DAMPING] + w * (a1[10] + 2.0 * a2[10] + 2.0 * a3[10] + a4[10]),
            modulation, st[S_STEPS] + 1.0, 1.0 if stuck else 0.0, x0, connected)


@njit(cache=True, error_model="numpy", inline="always")
def _is_absurd(st):
    finite = True
    for j in range(S_E_MODULATION + 1):
        finite = finite and math.isfinite(st[j])
    return not finite or (abs(st[S_X]) > ABSURD_POSITION_M or abs(st[S_V]) > ABSURD_VELOCITY_M_S
                          or abs(st[S_OMEGA]) > ABSURD_OMEGA_RAD_S or abs(st[S_TORQUE]) > ABSURD_TORQUE_NM
                          or abs(st[S_TEMP]) > ABSURD_TEMPERATURE_DEGC)


@njit(cache=True, error_model="numpy", inline="always")
def _record_rows(friction_law, compliance_law, thermal_on, faults_on, p_rows, f_rows, s_rows, i, command_m,
            external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s, out, k):
    """Write the output channels of scenario ``i``'s current state into ``out[i, :, k]``."""
    p = _params_at(p_rows, i)
    st = _state_at(s_rows, i)
    theta = st[S_THETA]
    omega = st[S_OMEGA]
    x = st[S_X]
    v = st[S_V]
    temp = st[S_TEMP]
    x0_thermal, mu = _thermal_modulation(thermal_on, compliance_law, p, temp)
    jam, wear, cooling, connected = _fault_modulation(faults_on, _faults_at(f_rows, i),
                                                      (st[S_STEPS] + 0.5) * dt_s)
    x0 = worn_backlash_m(x0_thermal, wear)
    stuck = friction_law == FRICTION_KARAM and st[S_STUCK] > 0.5
    net = _hold_check(compliance_law, thermal_on, p, theta, x, v, st[S_TORQUE], x0, connected, jam, mu)[1]
    direction = sign(omega) if omega != 0.0 else sign(net)
    a = _derivatives(friction_law, compliance_law, thermal_on, p, theta, omega, x, v, st[S_TORQUE],
                     st[S_TORQUE_RATE], temp, stuck, direction, command_m, external_n, extra_torque_nm, replace_cascade,
                     ambient_degc, x0, jam, cooling, connected, mu)
    r = p[P_RATIO]
    deform = 0.0 if compliance_law == COMPLIANCE_RIGID else r * theta - x
    out[i, C_CMD, k] = command_m
    out[i, C_X, k] = x
    out[i, C_V, k] = v
    out[i, C_XM, k] = r * theta
    out[i, C_OMEGA, k] = omega
    out[i, C_SPEED_REF, k] = a[11]
    out[i, C_TORQUE_REF, k] = a[12]
    out[i, C_TORQUE, k] = st[S_TORQUE]
    out[i, C_F_TRANS, k] = a[13]
    out[i, C_F_FRIC, k] = a[14]
    out[i, C_F_EXT, k] = external_n
    out[i, C_DEFORM, k] = deform
    out[i, C_TEMP, k] = temp
    out[i, C_P_MOTOR, k] = a[7]
    out[i, C_P_FRIC, k] = a[9]
    out[i, C_P_DAMP, k] = a[10]
    out[i, C_X0, k] = x0
    out[i, C_JAM, k] = jam
    out[i, C_STUCK, k] = 1.0 if stuck else 0.0
    out[i, C_W_MOTOR, k] = st[S_W_MOTOR]
    out[i, C_W_EXT, k] = st[S_W_EXT]
    out[i, C_E_FRIC, k] = st[S_E_FRICTION]
    out[i, C_E_DAMP, k] = st[S_E_DAMPING]
    out[i, C_E_MOD, k] = st[S_E_MODULATION]
    if compliance_law == COMPLIANCE_RIGID:
        out[i, C_E_KIN, k] = 0.5 * (p[P_J] / (r * r) + p[P_MASS]) * v * v
    else:
        out[i, C_E_KIN, k] = 0.5 * p[P_J] * omega * omega + 0.5 * p[P_MASS] * v * v
    out[i, C_E_SPRING, k] = _spring_energy(compliance_law, p[P_K], deform, x0, connected)


@njit(cache=True, error_model="numpy")
def record_state(friction_law, compliance_law, thermal_on, faults_on, params, faults, state, command_m,
                 external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s, out, k):
    """Record the channels of the current states into ``out[i, :, k]`` (inputs: one value per scenario)."""
    p_rows = _params_rows(params)
    f_rows = _faults_rows(faults)
    s_rows = _state_rows(state)
    for i in range(state.shape[1]):
        _record_rows(friction_law, compliance_law, thermal_on, faults_on, p_rows, f_rows, s_rows, i, command_m[i],
                     external_n[i], extra_torque_nm[i], replace_cascade[i], ambient_degc[i], dt_s, out, k)


@njit(cache=True, error_model="numpy", inline="always")
def _substeps(friction_law, compliance_law, thermal_on, faults_on, p_rows, f_rows, s_rows, command_m,
              external_n, extra_torque_nm, replace_cascade, ambient_degc, x0_thermal, mu, dt_s, substeps):
    """``substeps`` RK4 steps of every scenario with held inputs; the scenario loop is innermost (SIMD).

    The temperature-dependent x0 and friction factor are given per scenario for the whole interval: the
    housing's thermal time constant (~10³ s) is 10⁶ output intervals.
    """
    n = ambient_degc.shape[0]
    for _ in range(substeps):
        for i in range(n):
            st = _step(friction_law, compliance_law, thermal_on, faults_on, _params_at(p_rows, i),
                       _faults_at(f_rows, i), _state_at(s_rows, i), command_m[i], external_n[i],
                       extra_torque_nm[i], replace_cascade[i], ambient_degc[i], x0_thermal[i], mu[i], dt_s)
            s_rows[0][i] = st[0]
            s_rows[1][i] = st[1]
            s_rows[2][i] = st[2]
            s_rows[3][i] = st[3]
            s_rows[4][i] = st[4]
            s_rows[5][i] = st[5]
            s_rows[6][i] = st[6]
            s_rows[7][i] = st[7]
            s_rows[8][i] = st[8]
            s_rows[9][i] = st[9]
            s_rows[10][i] = st[10]
            s_rows[11][i] = st[11]
            s_rows[12][i] = st[12]
            s_rows[13][i] = st[13]
            s_rows[14][i] = st[14]
            s_rows[15][i] = st[15]


@njit(cache=True, error_model="numpy", inline="always")
def _copy_state(src, dst, i):
    """Copy scenario i's state from one tuple of state rows to another."""
    dst[0][i] = src[0][i]
    dst[1][i] = src[1][i]
    dst[2][i] = src[2][i]
    dst[3][i] = src[3][i]
    dst[4][i] = src[4][i]
    dst[5][i] = src[5][i]
    dst[6][i] = src[6][i]
    dst[7][i] = src[7][i]
    dst[8][i] = src[8][i]
    dst[9][i] = src[9][i]
    dst[10][i] = src[10][i]
    dst[11][i] = src[11][i]
    dst[12][i] = src[12][i]
    dst[13][i] = src[13][i]
    dst[14][i] = src[14][i]
    dst[15][i] = src[15][i]


@njit(cache=True, error_model="numpy", inline="always")
def _run(friction_law, compliance_law, thermal_on, faults_on, p_rows, f_rows, s_rows, b_rows, command_m,
         external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status,
         x0_thermal, mu):
    """The interval loop of `advance`: per interval, back up the states, evaluate the slow thermal
    modulation, take the RK4 steps, check for blow-up and record."""
    n = ambient_degc.shape[0]
    record = out.shape[2] > 0
    for k in range(command_m.shape[0] - 1):
        for i in range(n):
            _copy_state(s_rows, b_rows, i)
            x0_thermal[i], mu[i] = _thermal_modulation(thermal_on, compliance_law, _params_at(p_rows, i),
                                                       s_rows[S_TEMP][i])
        _substeps(friction_law, compliance_law, thermal_on, faults_on, p_rows, f_rows, s_rows, command_m[k],
                  external_n[k], extra_torque_nm[k], replace_cascade, ambient_degc, x0_thermal, mu, dt_s,
                  substeps)
        for i in range(n):
            if status[i] == STATUS_OK and _is_absurd(_state_at(s_rows, i)):
                status[i] = k
            if status[i] != STATUS_OK:
                _copy_state(b_rows, s_rows, i)
            if record:
                if status[i] != STATUS_OK and status[i] < k:
                    for c in range(out.shape[1]):
                        out[i, c, k_out + k + 1] = out[i, c, k_out + k]
                else:
                    _record_rows(friction_law, compliance_law, thermal_on, faults_on, p_rows, f_rows, s_rows, i,
                                 command_m[k + 1, i], external_n[k + 1, i], extra_torque_nm[k + 1, i],
                                 replace_cascade[i], ambient_degc[i], dt_s, out, k_out + k + 1)


@njit(cache=True, error_model="numpy", pipeline_class=KernelCompiler)
def _run_functional(p_rows, f_rows, s_rows, b_rows, command_m, external_n, extra_torque_nm, replace_cascade,
                   ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu):
    """`_run` of the functional level, its effect laws fixed at compile time."""
    _run(FRICTION_NONE, COMPLIANCE_RIGID, False, False, p_rows, f_rows, s_rows, b_rows, command_m, external_n,
         extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu)


@njit(cache=True, error_model="numpy", pipeline_class=KernelCompiler)
def _run_basic(p_rows, f_rows, s_rows, b_rows, command_m, external_n, extra_torque_nm, replace_cascade,
              ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu):
    """`_run` of the basic level, its effect laws fixed at compile time."""
    _run(FRICTION_VISCOUS, COMPLIANCE_LINEAR, False, False, p_rows, f_rows, s_rows, b_rows, command_m, external_n,
         extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu)


@njit(cache=True, error_model="numpy", pipeline_class=KernelCompiler)
def _run_advanced(p_rows, f_rows, s_rows, b_rows, command_m, external_n, extra_torque_nm, replace_cascade,
                 ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu):
    """`_run` of the advanced level, its effect laws fixed at compile time."""
    _run(FRICTION_KARAM, COMPLIANCE_BACKLASH, True, False, p_rows, f_rows, s_rows, b_rows, command_m, external_n,
         extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu)


@njit(cache=True, error_model="numpy", pipeline_class=KernelCompiler)
def _run_full(p_rows, f_rows, s_rows, b_rows, command_m, external_n, extra_torque_nm, replace_cascade,
             ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu):
    """`_run` of the full level, its effect laws fixed at compile time."""
    _run(FRICTION_KARAM, COMPLIANCE_BACKLASH, True, True, p_rows, f_rows, s_rows, b_rows, command_m, external_n,
         extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu)


@njit(cache=True, error_model="numpy")
def _run_full_narrow(p_rows, f_rows, s_rows, b_rows, command_m, external_n, extra_torque_nm, replace_cascade,
                     ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu):
    """`_run_full` compiled by numba's own pipeline, for batches narrower than one interleaved group of SIMD
    lanes: they run the scalar loop only, which the tuned pipeline makes ~15 % slower. Same arithmetic,
    same bits (tested)."""
    _run(FRICTION_KARAM, COMPLIANCE_BACKLASH, True, True, p_rows, f_rows, s_rows, b_rows, command_m, external_n,
         extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status, x0_thermal, mu)


#: Batches narrower than this many scenarios run the full level on `_run_full_narrow`.
NARROW_BATCH = 16


@njit(cache=True, error_model="numpy")
def advance(friction_law, compliance_law, thermal_on, faults_on, params, faults, state, command_m,
            external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out,
            status, backup):
    """Advance every scenario by ``command_m.shape[0] - 1`` output intervals, in place.

    Scenario-last arrays: ``params`` (N_PARAMS, n), ``faults`` (N_FAULT_SLOTS, n), ``state``
    (N_STATES, n), inputs ``command_m``, ``external_n``, ``extra_torque_nm`` (n_intervals + 1, n): the
    value of interval k is held over it and value k + 1 is the one recorded at its end;
    ``replace_cascade`` (n,) bool, ``ambient_degc`` (n,). Channels at the end of interval k go to
    ``out[i, :, k_out + k + 1]`` (``out`` may have a zero-length last axis to record nothing).
    ``status`` (n,) int64 stays −1 for a healthy scenario; on blow-up it receives the index of the
    interval where it happened and the scenario is frozen at its last finite state (``backup``, an
    (N_STATES, n) work array).
    """
    n = command_m.shape[1]
    advance_with_work(friction_law, compliance_law, thermal_on, faults_on, params, faults, state, command_m,
                      external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out,
                      status, backup, np.empty(n), np.empty(n))


@njit(cache=True, error_model="numpy", inline="always")
def _run_args(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s,
              substeps, out, k_out, status, backup, x0_thermal, mu):
    """The arguments of the `_run_*` loops: the 2-D arrays as tuples of owner-less rows, the rest as given."""
    return (_params_rows(params), _faults_rows(faults), _state_rows(state), _state_rows(backup), command_m,
            external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out, status,
            x0_thermal, mu)


@njit(cache=True, error_model="numpy")
def advance_full_with_work(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade,
                           ambient_degc, dt_s, substeps, out, k_out, status, backup, x0_thermal, mu):
    """`advance_with_work` at the full level only: it compiles the full level's loops and no other level's
    (a first call compiles two hot loops instead of five)."""
    rows = _run_args(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
                     dt_s, substeps, out, k_out, status, backup, x0_thermal, mu)
    if ambient_degc.shape[0] < NARROW_BATCH:
        _run_full_narrow(*rows)
    else:
        _run_full(*rows)


@njit(cache=True, error_model="numpy")
def advance_with_work(friction_law, compliance_law, thermal_on, faults_on, params, faults, state, command_m,
                      external_n, extra_torque_nm, replace_cascade, ambient_degc, dt_s, substeps, out, k_out,
                      status, backup, x0_thermal, mu):
    """`advance` with its two (n,) float64 work arrays given (for callers that step often)."""
    if compliance_law != COMPLIANCE_RIGID and friction_law != FRICTION_VISCOUS and faults_on:
        advance_full_with_work(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade,
                               ambient_degc, dt_s, substeps, out, k_out, status, backup, x0_thermal, mu)
        return
    rows = _run_args(params, faults, state, command_m, external_n, extra_torque_nm, replace_cascade, ambient_degc,
                     dt_s, substeps, out, k_out, status, backup, x0_thermal, mu)
    if compliance_law == COMPLIANCE_RIGID:
        _run_functional(*rows)
    elif friction_law == FRICTION_VISCOUS:
        _run_basic(*rows)
    else:
        _run_advanced(*rows)
