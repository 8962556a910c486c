"""Named layout of the kernel's arrays and tuples: state vector, fault slots, effect-law codes, output channels,
and the named tuples the one-scenario model passes between its functions."""

from collections import namedtuple

# ---- effect laws, chosen per batch by the model level ----
FRICTION_NONE, FRICTION_VISCOUS, FRICTION_KARAM = 0, 1, 2
COMPLIANCE_RIGID, COMPLIANCE_LINEAR, COMPLIANCE_BACKLASH = 0, 1, 2
#: A level's laws are the tuple (friction law, compliance law, thermal port on, faults on), indexed by these.
#: A plain tuple of constants, so that numba types it by value and compiles one copy of the model per level
#: with its branches folded (a named tuple would be typed by its fields' types only).
LAW_FRICTION, LAW_COMPLIANCE, LAW_THERMAL, LAW_FAULTS = range(4)

# ---- state vector of one scenario (all SI; energies are running integrals) ----
(S_THETA,          # rotor/nut angle [rad]
 S_OMEGA,          # rotor/nut speed [rad/s]
 S_X,              # rod + surface position [m]
 S_V,              # rod + surface velocity [m/s]
 S_TORQUE,         # motor torque [N·m]
 S_TORQUE_RATE,    # its rate [N·m/s]
 S_TEMP,           # housing temperature [°C]
 S_W_MOTOR,        # ∫ C_m·ω_m dt [J]
 S_W_EXT,          # ∫ −F_ex·v_s dt: work of the air load on the actuator [J]
 S_E_FRICTION,     # ∫ P_f dt, plus kinetic energy removed on sticking [J]
 S_E_DAMPING,      # ∫ P_d dt [J]
 S_E_STOP,         # ∫ P_stop dt: energy dissipated in the end-stops [J]
 ) = range(12)
N_INTEGRATED = 12
S_E_MODULATION = 12   # energy put into the spring by changes of x0 (dilation, wear) and free-run [J]
S_STEPS = 13          # number of integration steps taken (a whole number); time = S_STEPS · dt
S_STUCK = 14          # 1.0 while the nut-screw is stuck (stick-slip), else 0.0
S_X0 = 15             # effective x0 of the last step [m]
S_CONNECTED = 16      # 1.0 while the transmission carries force, 0.0 after a free-run
N_STATES = 17

# ---- fault slots of one scenario (onset = +inf: fault absent) ----
(F_JAM_ONSET, F_JAM_FORCE, F_JAM_RAMP,
 F_WEAR_ONSET, F_WEAR_BACKLASH, F_WEAR_RAMP,
 F_COOL_ONSET, F_COOL_FACTOR, F_COOL_RAMP,
 F_FREE_ONSET) = range(10)
N_FAULT_SLOTS = 10

# ---- output channels, in this order (the names are the schema used everywhere) ----
CHANNELS = (
    "position_command_m",
    "x_surface_m",
    "v_surface_m_s",
    "x_motor_m",
    "omega_motor_rad_s",
    "speed_ref_rad_s",
    "torque_ref_nm",
    "torque_motor_nm",
    "force_transmitted_n",
    "force_friction_n",
    "force_external_n",
    "force_end_stop_n",
    "compliance_deformation_m",
    "temperature_housing_degc",
    "power_motor_w",
    "power_friction_w",
    "power_damping_w",
    "backlash_effective_m",
    "jam_force_n",
    "rotor_stuck",
    "motor_work_j",
    "external_work_j",
    "friction_loss_j",
    "damping_loss_j",
    "end_stop_loss_j",
    "compliance_modulation_j",
    "kinetic_energy_j",
    "spring_energy_j",
)
N_CHANNELS = len(CHANNELS)
(C_CMD, C_X, C_V, C_XM, C_OMEGA, C_SPEED_REF, C_TORQUE_REF, C_TORQUE, C_F_TRANS, C_F_FRIC, C_F_EXT,
 C_F_STOP, C_DEFORM, C_TEMP, C_P_MOTOR, C_P_FRIC, C_P_DAMP, C_X0, C_JAM, C_STUCK, C_W_MOTOR, C_W_EXT,
 C_E_FRIC, C_E_DAMP, C_E_STOP, C_E_MOD, C_E_KIN, C_E_SPRING) = range(N_CHANNELS)

# ---- blow-up detection: any non-finite state or any of these magnitudes exceeded ----
ABSURD_POSITION_M = 1.0e3
ABSURD_VELOCITY_M_S = 1.0e3
ABSURD_OMEGA_RAD_S = 1.0e6
ABSURD_TORQUE_NM = 1.0e6
ABSURD_TEMPERATURE_DEGC = 1.0e4

# ---- named tuples of the one-scenario model (`ema_env.kernel.model`); compiled code reads them by name ----
#: The integrated states of one scenario at an RK4 stage [rad, rad/s, m, m/s, N·m, N·m/s, °C].
Stage = namedtuple("Stage", "theta omega x v torque torque_rate temp_degc")
#: The inputs of one scenario, held over an output interval.
Inputs = namedtuple("Inputs", "command_m external_n extra_torque_nm replace_cascade ambient_degc")
#: The slow modulations of one scenario, held over a step: effective x0 [m] (eqs. 16, 18), jam force [N]
#: (eq. 17), cooling factor [-], connection (0.0 after a free-run) and friction factor μ̃_f(Θ) (eq. 15).
Modulation = namedtuple("Modulation", "backlash_m jam_n cooling_factor connected friction_factor")
#: What `ema_env.kernel.model.derivatives` returns: the time derivatives of the `Stage` states, the
#: powers of the energy balance [W] and the algebraic signals recorded as channels.
Rates = namedtuple("Rates", "d_theta d_omega d_x d_v d_torque d_torque_rate d_temp power_motor_w power_external_w "
                            "power_friction_w power_damping_w power_end_stop_w speed_ref_rad_s torque_ref_nm "
                            "force_transmitted_n force_friction_n force_end_stop_n")
