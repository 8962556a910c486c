"""The EMA model of one scenario: its derivatives, one RK4 step with Karnopp stick-slip, the slow
modulations, the blow-up check and the recorded channels. It calls only the laws of `ema_env.physics`.

A scenario is given as tuples: its parameters ``p`` (index with the ``P_*`` constants of
`ema_env.params`), fault slots ``fs`` (``F_*``) and state ``st`` (``S_*``) of `ema_env.kernel.layout`,
whose named tuples (`Stage`, `Inputs`, `Modulation`, `Rates`) carry everything else. ``laws`` is a
level's tuple of effect laws (``LAW_*``), compile-time constants: each level compiles its own copy. The batch
code (`ema_env.kernel.batch`) feeds it scenario by scenario; every function here is inlined by LLVM into
the batch loops (`ema_env.jit.model`), where the laws of a level are constants and their branches fold.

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

from ema_env.jit import model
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
    C_E_STOP,
    C_F_EXT,
    C_F_FRIC,
    C_F_STOP,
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
    FRICTION_VISCOUS,
    LAW_COMPLIANCE,
    LAW_FAULTS,
    LAW_FRICTION,
    LAW_THERMAL,
    S_CONNECTED,
    S_E_DAMPING,
    S_E_FRICTION,
    S_E_MODULATION,
    S_E_STOP,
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
    Modulation,
    Rates,
    Stage,
)
from ema_env.params import (
    N_TEMPERATURE_POINTS,
    P_A,
    P_ALPHA_X,
    P_B,
    P_CL_OMEGA,
    P_CL_ZETA,
    P_COND,
    P_D,
    P_FCL,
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
    P_STOP_D,
    P_STOP_K,
    P_STROKE,
    P_TORQUE_LIM,
    P_TREF,
    P_TTAB,
    P_VST,
    P_VSTICK,
    P_X0,
)
from ema_env.physics.compliance import (
    contact_damping_force_n,
    damping_power_w,
    elastic_energy_j,
    elastic_force_n,
    flank_contact_load_n,
    linear_damping_force_n,
    linear_elastic_energy_j,
    linear_elastic_force_n,
)
from ema_env.physics.control import (
    speed_reference_rad_s,
    torque_loop_acceleration_nm_s2,
    torque_reference_nm,
)
from ema_env.physics.end_stops import end_stop_energy_j, end_stop_force_n, end_stop_loss_power_w
from ema_env.physics.energy import kinetic_energy_j, rigid_kinetic_energy_j, stick_heating_k
from ema_env.physics.fault_laws import fault_progress, worn_backlash_m
from ema_env.physics.friction import (
    friction_power_w,
    jammed_friction_magnitude_n,
    karam_breakaway_magnitude_n,
    karam_friction_magnitude_n,
    sign,
    temperature_friction_factor,
    viscous_friction_n,
)
from ema_env.physics.nut_screw import rigid_acceleration_m_s2, screw_force_n, screw_velocity_m_s
from ema_env.physics.thermal import dilated_backlash_m, housing_temperature_rate_k_s

#: The friction-versus-temperature table of eq. 15 in a scenario's parameter tuple (constant slices, so
#: that numba slices the tuple at compile time).
_TABLE_DEGC = slice(P_TTAB, P_TTAB + N_TEMPERATURE_POINTS)
_TABLE_FACTOR = slice(P_FTAB, P_FTAB + N_TEMPERATURE_POINTS)


@model
def spring_energy_j(laws, k, deformation_m, backlash_m, connected):
    """Energy stored in the compliance [J] (eq. 5 or the backlash spring of eqs. 9-12)."""
    if laws[LAW_COMPLIANCE] == COMPLIANCE_RIGID:
        return 0.0
    if laws[LAW_COMPLIANCE] == COMPLIANCE_BACKLASH:
        energy = elastic_energy_j(deformation_m, backlash_m, k)
    else:
        energy = linear_elastic_energy_j(deformation_m, k)
    return energy * connected


@model
def compliance_forces_n(laws, k, d, deformation_m, deformation_rate_m_s, backlash_m, connected):
    """Elastic and damping forces of the compliance [N] (eqs. 5-6, or 9-13); zero after a free-run."""
    if laws[LAW_COMPLIANCE] == COMPLIANCE_BACKLASH:
        fe = elastic_force_n(deformation_m, backlash_m, k)
        fd = contact_damping_force_n(deformation_m, deformation_rate_m_s, backlash_m, d, fe)
    else:
        fe = linear_elastic_force_n(deformation_m, k)
        fd = linear_damping_force_n(deformation_rate_m_s, d)
    return fe * connected, fd * connected


@model
def derivatives(laws, p, y, stuck, slide_direction, inputs, mod):
    """Time derivatives of the `Stage` ``y`` and the algebraic signals of one scenario, as `Rates`.

    Sliding friction opposes ``slide_direction``, the sign of the screw velocity at the start of the step
    (or of the net force if the rotor starts at rest): held over the step's RK4 stages, so that a stage
    overshooting zero speed does not reverse the friction; the end-of-step stick check catches the zero
    crossing.
    """
    r = p[P_RATIO]
    omega = y.omega
    x = y.x
    v = y.v
    torque = y.torque
    external_n = inputs.external_n
    speed_ref = speed_reference_rad_s(inputs.command_m, x, p[P_KP], p[P_OMEGA_LIM])
    torque_ref = torque_reference_nm(speed_ref, omega, p[P_KV], p[P_TORQUE_LIM], inputs.extra_torque_nm,
                                     inputs.replace_cascade)
    d_torque_rate = torque_loop_acceleration_nm_s2(torque, y.torque_rate, torque_ref, p[P_CL_ZETA],
                                                   p[P_CL_OMEGA])
    reflected_mass = p[P_J] / (r * r)
    mass = p[P_MASS]
    force_motor = screw_force_n(torque, r)                                     # eq. 1
    f_stop = end_stop_force_n(x, v, p[P_STROKE], p[P_STOP_K], p[P_STOP_D])
    p_stop = end_stop_loss_power_w(f_stop, x, v, p[P_STROKE], p[P_STOP_K])
    if laws[LAW_COMPLIANCE] == COMPLIANCE_RIGID:
        # functional level: perfect transformer, rotor and surface as one reflected mass (eqs. 1-2)
        accel = rigid_acceleration_m_s2(force_motor, external_n - f_stop, reflected_mass, mass)
        d_omega = accel / r
        d_v = accel
        f_trans = mass * accel + external_n - f_stop
        f_fric = 0.0
        p_fric = 0.0
        p_damp = 0.0
    else:
        v_screw = screw_velocity_m_s(omega, r)                                 # eq. 2
        deform = r * y.theta - x
        deform_rate = v_screw - v
        f_el, f_damp = compliance_forces_n(laws, p[P_K], p[P_D], deform, deform_rate, mod.backlash_m,
                                           mod.connected)
        f_trans = f_el + f_damp
        net = force_motor - f_trans
        if laws[LAW_FRICTION] == FRICTION_KARAM:
            direction = slide_direction
            contact = flank_contact_load_n(f_trans, mod.backlash_m, p[P_K]) \
                if laws[LAW_COMPLIANCE] == COMPLIANCE_BACKLASH else abs(f_trans)
            mag = karam_friction_magnitude_n(v_screw, f_trans, contact, direction, p[P_FCL], p[P_FST],
                                             p[P_VST], p[P_A], p[P_B])      # eqs. 7, 15
            sliding = direction * jammed_friction_magnitude_n(mod.friction_factor * mag, mod.jam_n)  # eq. 17
            f_fric = net if stuck else sliding
        elif laws[LAW_FRICTION] == FRICTION_VISCOUS:
            f_fric = viscous_friction_n(v_screw, p[P_FV])                      # eq. 4
        else:
            f_fric = 0.0
        d_omega = 0.0 if stuck else (net - f_fric) * (1.0 / (reflected_mass * r))
        d_v = (f_trans - external_n + f_stop) * (1.0 / mass)
        # eq. 8; friction never generates energy: a stage that overshoots zero speed inside the step where
        # the screw stops would give a small negative product, which is left to the balance residual
        p_fric = 0.0 if stuck else max(friction_power_w(f_fric, v_screw), 0.0)
        p_damp = damping_power_w(f_damp, deform_rate)                              # eq. 14
    d_temp = 0.0
    if laws[LAW_THERMAL]:
        # the losses of the MPT and of the stops heat the housing
        d_temp = housing_temperature_rate_k_s(p_fric + p_damp + p_stop, y.temp_degc, inputs.ambient_degc,
                                              p[P_HEATCAP], p[P_COND] * mod.cooling_factor)
    return Rates(omega, d_omega, v, d_v, y.torque_rate, d_torque_rate, d_temp, torque * omega, -external_n * v,
                 p_fric, p_damp, p_stop, speed_ref, torque_ref, f_trans, f_fric, f_stop)


@model
def thermal_modulation(laws, p, temperature_degc):
    """Nominal x0 after dilation (eq. 16) and the friction factor (eq. 15) at a housing temperature."""
    x0 = p[P_X0] if laws[LAW_COMPLIANCE] == COMPLIANCE_BACKLASH else 0.0
    mu = 1.0
    if laws[LAW_THERMAL]:
        x0 = dilated_backlash_m(x0, temperature_degc, p[P_TREF], p[P_ALPHA_X])           # eq. 16
        mu = temperature_friction_factor(temperature_degc, p[_TABLE_DEGC], p[_TABLE_FACTOR])  # eq. 15
    return x0, mu


@model
def fault_modulation(laws, fs, time_s):
    """Jam force [N], wear [m], cooling factor and connection (0 after a free-run) at a time."""
    jam = 0.0
    wear = 0.0
    cooling = 1.0
    connected = 1.0
    if laws[LAW_FAULTS]:
        jam = fs[F_JAM_FORCE] * fault_progress(time_s, fs[F_JAM_ONSET], fs[F_JAM_RAMP])
        wear = fs[F_WEAR_BACKLASH] * fault_progress(time_s, fs[F_WEAR_ONSET], fs[F_WEAR_RAMP])
        cooling = 1.0 - (1.0 - fs[F_COOL_FACTOR]) * fault_progress(time_s, fs[F_COOL_ONSET], fs[F_COOL_RAMP])
        connected = 0.0 if time_s >= fs[F_FREE_ONSET] else 1.0
    return jam, wear, cooling, connected


@model
def modulation_at(laws, p, fs, st, x0_thermal, mu, dt_s):
    """The `Modulation` of a scenario over its next step: faults act from the step nearest to their onset,
    their laws being read at the step's midpoint."""
    jam, wear, cooling, connected = fault_modulation(laws, fs, (st[S_STEPS] + 0.5) * dt_s)
    return Modulation(worn_backlash_m(x0_thermal, wear), jam, cooling, connected, mu)      # eq. 18


@model
def hold_check(laws, p, theta, x, v, torque, mod):
    """Whether static friction can hold the rotor at rest in this state (Karnopp), and the net force on
    the rotor at rest [N] (motor force minus transmitted force, friction excluded)."""
    r = p[P_RATIO]
    fe, fd = compliance_forces_n(laws, p[P_K], p[P_D], r * theta - x, -v, mod.backlash_m, mod.connected)
    load = fe + fd
    net = screw_force_n(torque, r) - load
    contact = flank_contact_load_n(load, mod.backlash_m, p[P_K]) if laws[LAW_COMPLIANCE] == COMPLIANCE_BACKLASH \
        else abs(load)
    mag = karam_breakaway_magnitude_n(load, contact, sign(net), p[P_FCL], p[P_FST], p[P_VST], p[P_VSTICK], p[P_A],
                                      p[P_B])
    return abs(net) <= jammed_friction_magnitude_n(mod.friction_factor * mag, mod.jam_n), net


@model
def _stage(y, h, a):
    """The RK4 stage ``y + h·a``."""
    return Stage(y.theta + h * a.d_theta, y.omega + h * a.d_omega, y.x + h * a.d_x, y.v + h * a.d_v,
                 y.torque + h * a.d_torque, y.torque_rate + h * a.d_torque_rate, y.temp_degc + h * a.d_temp)


@model
def rk4_step(laws, p, fs, st, inputs, x0_thermal, mu, dt):
    """One RK4 step of one scenario, with the discrete stick-slip and modulation updates: new state tuple."""
    y0 = Stage(st[S_THETA], st[S_OMEGA], st[S_X], st[S_V], st[S_TORQUE], st[S_TORQUE_RATE], st[S_TEMP])
    r = p[P_RATIO]
    mod = modulation_at(laws, p, fs, st, x0_thermal, mu, dt)
    modulation = st[S_E_MODULATION]
    if laws[LAW_COMPLIANCE] != COMPLIANCE_RIGID:
        deform = r * y0.theta - y0.x
        modulation += (spring_energy_j(laws, p[P_K], deform, mod.backlash_m, mod.connected)
                       - spring_energy_j(laws, p[P_K], deform, st[S_X0], st[S_CONNECTED]))
    karam = laws[LAW_FRICTION] == FRICTION_KARAM
    stuck = False
    direction = sign(y0.omega)
    if karam:
        holdable, net0 = hold_check(laws, p, y0.theta, y0.x, y0.v, y0.torque, mod)
        stuck = st[S_STUCK] > 0.5 and holdable
        if y0.omega == 0.0:
            direction = sign(net0)

    h = 0.5 * dt
    a1 = derivatives(laws, p, y0, stuck, direction, inputs, mod)
    a2 = derivatives(laws, p, _stage(y0, h, a1), stuck, direction, inputs, mod)
    a3 = derivatives(laws, p, _stage(y0, h, a2), stuck, direction, inputs, mod)
    a4 = derivatives(laws, p, _stage(y0, dt, a3), stuck, direction, inputs, mod)
    w = dt / 6.0
    th1 = y0.theta + w * (a1.d_theta + 2.0 * a2.d_theta + 2.0 * a3.d_theta + a4.d_theta)
    om1 = y0.omega + w * (a1.d_omega + 2.0 * a2.d_omega + 2.0 * a3.d_omega + a4.d_omega)
    x_1 = y0.x + w * (a1.d_x + 2.0 * a2.d_x + 2.0 * a3.d_x + a4.d_x)
    v_1 = y0.v + w * (a1.d_v + 2.0 * a2.d_v + 2.0 * a3.d_v + a4.d_v)
    tq1 = y0.torque + w * (a1.d_torque + 2.0 * a2.d_torque + 2.0 * a3.d_torque + a4.d_torque)
    tr1 = y0.torque_rate + w * (a1.d_torque_rate + 2.0 * a2.d_torque_rate + 2.0 * a3.d_torque_rate
                                + a4.d_torque_rate)
    te1 = y0.temp_degc + w * (a1.d_temp + 2.0 * a2.d_temp + 2.0 * a3.d_temp + a4.d_temp)
    e_friction = st[S_E_FRICTION] + w * (a1.power_friction_w + 2.0 * a2.power_friction_w
                                         + 2.0 * a3.power_friction_w + a4.power_friction_w)
    if karam and not stuck:
        v_old = y0.omega * r
        v_new = om1 * r
        if v_old * v_new < 0.0 or abs(v_new) < p[P_VSTICK]:
            if hold_check(laws, p, th1, x_1, v_1, tq1, mod)[0]:
                kinetic = kinetic_energy_j(p[P_J], om1, 0.0, 0.0)      # the rotor's, removed on sticking
                e_friction += kinetic
                if laws[LAW_THERMAL]:
                    te1 += stick_heating_k(kinetic, p[P_HEATCAP])
                om1 = 0.0
                stuck = True
    return (th1, om1, x_1, v_1, tq1, tr1, te1,
            st[S_W_MOTOR] + w * (a1.power_motor_w + 2.0 * a2.power_motor_w + 2.0 * a3.power_motor_w
                                 + a4.power_motor_w),
            st[S_W_EXT] + w * (a1.power_external_w + 2.0 * a2.power_external_w + 2.0 * a3.power_external_w
                               + a4.power_external_w),
            e_friction,
            st[S_E_DAMPING] + w * (a1.power_damping_w + 2.0 * a2.power_damping_w + 2.0 * a3.power_damping_w
                                   + a4.power_damping_w),
            st[S_E_STOP] + w * (a1.power_end_stop_w + 2.0 * a2.power_end_stop_w + 2.0 * a3.power_end_stop_w
                                + a4.power_end_stop_w),
            modulation, st[S_STEPS] + 1.0, 1.0 if stuck else 0.0, mod.backlash_m, mod.connected)


@model
def is_absurd(st):
    """Whether a state is non-finite or beyond the magnitudes of `ema_env.kernel.layout` (a blow-up)."""
    finite = True
    for j in range(S_E_MODULATION + 1):
        finite = finite and math.isfinite(st[j])
    return not finite or (abs(st[S_X]) > ABSURD_POSITION_M or abs(st[S_V]) > ABSURD_VELOCITY_M_S
                          or abs(st[S_OMEGA]) > ABSURD_OMEGA_RAD_S or abs(st[S_TORQUE]) > ABSURD_TORQUE_NM
                          or abs(st[S_TEMP]) > ABSURD_TEMPERATURE_DEGC)


@model
def record_channels(laws, p, fs, st, inputs, dt_s, out, i, k):
    """Write the output channels of one scenario's state ``st`` into ``out[i, :, k]``."""
    y = Stage(st[S_THETA], st[S_OMEGA], st[S_X], st[S_V], st[S_TORQUE], st[S_TORQUE_RATE], st[S_TEMP])
    x0_thermal, mu = thermal_modulation(laws, p, y.temp_degc)
    mod = modulation_at(laws, p, fs, st, x0_thermal, mu, dt_s)
    stuck = laws[LAW_FRICTION] == FRICTION_KARAM and st[S_STUCK] > 0.5
    net = hold_check(laws, p, y.theta, y.x, y.v, y.torque, mod)[1]
    direction = sign(y.omega) if y.omega != 0.0 else sign(net)
    a = derivatives(laws, p, y, stuck, direction, inputs, mod)
    r = p[P_RATIO]
    deform = 0.0 if laws[LAW_COMPLIANCE] == COMPLIANCE_RIGID else r * y.theta - y.x
    out[i, C_CMD, k] = inputs.command_m
    out[i, C_X, k] = y.x
    out[i, C_V, k] = y.v
    out[i, C_XM, k] = r * y.theta
    out[i, C_OMEGA, k] = y.omega
    out[i, C_SPEED_REF, k] = a.speed_ref_rad_s
    out[i, C_TORQUE_REF, k] = a.torque_ref_nm
    out[i, C_TORQUE, k] = y.torque
    out[i, C_F_TRANS, k] = a.force_transmitted_n
    out[i, C_F_FRIC, k] = a.force_friction_n
    out[i, C_F_EXT, k] = inputs.external_n
    out[i, C_F_STOP, k] = a.force_end_stop_n
    out[i, C_DEFORM, k] = deform
    out[i, C_TEMP, k] = y.temp_degc
    out[i, C_P_MOTOR, k] = a.power_motor_w
    out[i, C_P_FRIC, k] = a.power_friction_w
    out[i, C_P_DAMP, k] = a.power_damping_w
    out[i, C_X0, k] = mod.backlash_m
    out[i, C_JAM, k] = mod.jam_n
    out[i, C_STUCK, k] = 1.0 if stuck else 0.0
    out[i, C_W_MOTOR, k] = st[S_W_MOTOR]
    out[i, C_W_EXT, k] = st[S_W_EXT]
    out[i, C_E_FRIC, k] = st[S_E_FRICTION]
    out[i, C_E_DAMP, k] = st[S_E_DAMPING]
    out[i, C_E_STOP, k] = st[S_E_STOP]
    out[i, C_E_MOD, k] = st[S_E_MODULATION]
    if laws[LAW_COMPLIANCE] == COMPLIANCE_RIGID:
        out[i, C_E_KIN, k] = rigid_kinetic_energy_j(p[P_J], r, p[P_MASS], y.v)
    else:
        out[i, C_E_KIN, k] = kinetic_energy_j(p[P_J], y.omega, p[P_MASS], y.v)
    # elastic energy of the compliance and of the stops
    out[i, C_E_SPRING, k] = (spring_energy_j(laws, p[P_K], deform, mod.backlash_m, mod.connected)
                             + end_stop_energy_j(y.x, p[P_STROKE], p[P_STOP_K]))
