"""Faults of the full level (paper eqs. 17-18, Fig. 18): jam as added stiction, wear as added free-play,
loss of cooling and free-run, checked against what physics says each one must do."""

import numpy as np
import pytest

import ema_env
from ema_env import CoolingLoss, EMAParams, FreeRun, Jam, Wear, missions
from ema_env.physics.friction import karam_friction_magnitude_n

P = EMAParams.paper()
R = P.mpt.screw_ratio_m_per_rad
K = P.mpt.stiffness_n_per_m
STEP = missions.step(0.01, 0.1)          # paper Fig. 18: 10 mm step at 0.1 s, 10 kN at 1 s
LOAD = missions.step(10_000.0, 1.0)
RATE = 10_000.0
JAM_HARD = 50_000.0                      # paper's jam, twice the motor's capacity


def mission(faults=(), duration_s=1.5, params=P, **kw):
    return ema_env.simulate(level="full", duration_s=duration_s, position_command_m=kw.pop("command", STEP),
                            external_force_n=kw.pop("load", LOAD), faults=list(faults), params=params,
                            output_rate_hz=kw.pop("rate", RATE), **kw)


def dead_band_m(static_force_n):
    """Position error at which the P-P cascade at rest (ω = 0) pushes with F: F·r/(K_v·K_p)."""
    c = P.controller
    return static_force_n * R / (c.speed_gain_nm_s_per_rad * c.position_gain_rad_s_per_m)


def first_stuck_index(traj, onset_s):
    after = np.flatnonzero((traj.t_s >= onset_s) & (traj["rotor_stuck"] > 0.5))
    assert after.size, "the rotor never stopped"
    return after[0]


def test_hard_jam_exceeds_motor_capacity():
    """Precondition of the paper's jam: 50 kN > C_lim·2π/p ≈ 24.7 kN, the largest force the motor can apply."""
    assert P.max_force_n == pytest.approx(24_737.0, rel=1e-3)
    assert JAM_HARD > 2.0 * P.max_force_n


@pytest.mark.parametrize("onset_s", [0.18, 0.27, 0.6, 1.1])
def test_hard_jam_locks_the_transmission(onset_s):
    """A 50 kN jam: once stopped the rotor never slips again, and the surface moves only by the compliance."""
    traj = mission([Jam(onset_s, JAM_HARD)])
    i = first_stuck_index(traj, onset_s)
    assert traj.t_s[i] < onset_s + 0.1
    assert np.all(traj["rotor_stuck"][i:] == 1.0)
    assert np.all(traj["omega_motor_rad_s"][i:] == 0.0)
    assert np.ptp(traj["x_motor_m"][i:]) == 0.0
    assert np.all(traj["jam_force_n"][traj.t_s > onset_s + 1e-9] == JAM_HARD)
    # rotor fixed: x_s = x_m − x_r and k·x_r = F_trans − F_d, with |F_d| ≤ d·|v_s| (x0 = 0, v_m = 0)
    x = traj["x_surface_m"][i:]
    f = traj["force_transmitted_n"][i:]
    damping_bound = P.mpt.damping_n_s_per_m * np.abs(traj["v_surface_m_s"][i:]).max()
    allowed = (np.ptp(f) + 2.0 * damping_bound) / K + 1e-9
    assert np.ptp(x) <= allowed
    assert np.ptp(x) < 1e-4                                  # tens of µm at most: ≈ 2·10 kN/k on the load step


def test_jam_at_full_speed_stops_after_physical_travel():
    """Jam at 0.18 s (rotor near full speed): the 10 t reflected rotor inertia stops in ≈ v²/(2a), 0.5-2 mm."""
    onset_s = 0.18
    traj = mission([Jam(onset_s, JAM_HARD)])
    i0 = np.searchsorted(traj.t_s, onset_s - 1e-9)
    i = first_stuck_index(traj, onset_s)
    v0 = R * traj["omega_motor_rad_s"][i0]
    assert v0 > 0.6 * P.max_speed_m_s
    m = P.mpt
    load = traj["force_transmitted_n"][i0]
    friction = karam_friction_magnitude_n(v0, load, abs(load), 1.0, m.coulomb_friction_n,
                                          m.stribeck_friction_n, m.stribeck_velocity_m_s, m.load_friction_mean,
                                          m.load_friction_quadrant)
    decel = (JAM_HARD + friction - P.max_force_n) / (m.reflected_rotor_mass_kg + P.moving_mass_kg)
    estimate = v0 * v0 / (2.0 * decel)
    travel = traj["x_motor_m"][i] - traj["x_motor_m"][i0]
    assert 0.5e-3 < travel < 2e-3
    assert 0.7 < travel / estimate < 1.3
    # the paper's "locked immediately" holds on the surface's time scale: stopped within ≈ v0/a ≈ 30 ms
    assert traj.t_s[i] - onset_s < 1.5 * v0 / decel


def test_jam_on_settled_actuator_holds_at_once():
    """Jam at 0.6 s (actuator at rest on the command): the surface moves < 2 µm until the load arrives."""
    onset_s = 0.6
    traj = mission([Jam(onset_s, JAM_HARD)])
    i = first_stuck_index(traj, onset_s)
    assert traj.t_s[i] - onset_s < 2e-3
    window = (traj.t_s >= onset_s) & (traj.t_s < 1.0)
    x = traj["x_surface_m"][window]
    assert np.max(np.abs(x - x[0])) < 2e-6


@pytest.mark.parametrize("onset_s", [0.1, 0.18])
def test_jam_below_capacity_slows_but_does_not_stop(onset_s):
    """A 10 kN jam (< 24.7 kN) slows the actuator, yet it reaches the 10 mm command within its larger dead band."""
    jam = 10_000.0
    kw = dict(duration_s=1.0, load=0.0)
    healthy = mission(**kw)
    traj = mission([Jam(onset_s, jam)], **kw)
    t = traj.t_s

    def settle_time(tr):
        far = np.flatnonzero(np.abs(tr["x_surface_m"] - 0.01) > 3e-4)
        return tr.t_s[far[-1] + 1]

    assert settle_time(traj) > settle_time(healthy)
    assert traj["v_surface_m_s"].max() <= healthy["v_surface_m_s"].max()
    if onset_s <= 0.1:
        assert traj["v_surface_m_s"].max() < 0.9 * healthy["v_surface_m_s"].max()
    # it keeps moving after onset: not locked where the jam caught it
    i0 = np.searchsorted(t, onset_s)
    assert traj["x_surface_m"][-1] - traj["x_surface_m"][i0] > 4e-3
    # at rest, static friction (F_cl + F_st + F_jam) holds it within that force's position error
    healthy_band = dead_band_m(P.mpt.coulomb_friction_n + P.mpt.stribeck_friction_n)
    jam_band = dead_band_m(P.mpt.coulomb_friction_n + P.mpt.stribeck_friction_n + jam)
    assert jam_band == pytest.approx(healthy_band + 1.911e-4, rel=1e-3)
    assert abs(0.01 - healthy["x_surface_m"][-1]) <= healthy_band * 1.01
    assert abs(0.01 - traj["x_surface_m"][-1]) <= jam_band * 1.01
    assert abs(0.01 - traj["x_surface_m"][-1]) > healthy_band * 1.01     # the extra friction is visible


def test_jam_ramp_follows_fault_law():
    """A ramped jam's force grows linearly from its onset to its full value over ramp_s."""
    onset, ramp = 0.2, 0.4
    traj = mission([Jam(onset, 30_000.0, ramp_s=ramp)], duration_s=1.0, rate=1000.0)
    t = traj.t_s
    expected = 30_000.0 * np.clip((t - onset) / ramp, 0.0, 1.0)
    lag = 30_000.0 * traj.dt_s / ramp * 1.001                  # evaluated once per step at most
    assert np.all(np.abs(traj["jam_force_n"] - expected) <= lag)


def test_wear_step_adds_backlash():
    """Wear (eq. 18): x0* = x0 + x_w, a step of x_w in backlash_effective_m at onset."""
    onset, wear = 0.3, 1e-4
    healthy = mission(duration_s=0.8, rate=1000.0)
    traj = mission([Wear(onset, wear)], duration_s=0.8, rate=1000.0)
    t = traj.t_s
    assert np.all(healthy["backlash_effective_m"] == 0.0)
    assert np.all(traj["backlash_effective_m"][t < onset - 1e-9] == 0.0)
    assert np.all(traj["backlash_effective_m"][t > onset + 1e-9] == pytest.approx(wear, rel=1e-12))


def test_wear_ramp_on_existing_backlash():
    """Ramped wear on top of a dilated backlash: x0* = (1 − α·(Θ − 20 °C))·x0 + x_w·progress (eqs. 16, 18)."""
    onset, ramp, wear, x0 = 0.2, 0.5, 1e-4, 5e-5
    params = P.replace(**{"mpt.backlash_m": x0})
    traj = mission([Wear(onset, wear, ramp_s=ramp)], duration_s=1.0, rate=1000.0, params=params)
    t = traj.t_s
    alpha = P.mpt.backlash_temperature_coefficient_per_k
    expected = ((1.0 - alpha * (traj["temperature_housing_degc"] - 20.0)) * x0
                + wear * np.clip((t - onset) / ramp, 0.0, 1.0))
    tol = wear * traj.dt_s / ramp * 1.001 + 1e-12
    assert np.all(np.abs(traj["backlash_effective_m"] - expected) <= tol)
    assert traj["backlash_effective_m"][-1] == pytest.approx(x0 + wear, rel=1e-3)


def test_wear_opens_a_dead_zone_that_transmits_nothing():
    """Worn transmission under an alternating load: no force inside |x_r| < x0*, and a lost motion ≥ 2·x0*."""
    wear = 1e-4
    traj = mission([Wear(0.0, wear)], duration_s=1.0, command=0.0, load=missions.sine(5_000.0, 2.0),
                   rate=1000.0)
    healthy = mission(duration_s=1.0, command=0.0, load=missions.sine(5_000.0, 2.0), rate=1000.0)
    deform = traj["compliance_deformation_m"]
    x0 = traj["backlash_effective_m"]
    inside = np.abs(deform) < x0 * (1 - 1e-9)
    assert inside.sum() > 10
    assert np.all(traj["force_transmitted_n"][inside] == 0.0)
    settled = traj.t_s > 0.1
    assert np.ptp(deform[settled]) >= 2.0 * wear
    assert np.ptp(healthy["compliance_deformation_m"][settled]) < 2.0 * wear


def test_cooling_loss_heats_more_than_healthy():
    """Cooling loss: same mission, same losses before onset, then the housing climbs higher the less it cools."""
    params = P.replace(**{"thermal.heat_capacity_j_per_k": 50.0, "thermal.conductance_w_per_k": 20.0})
    kw = dict(duration_s=1.5, command=missions.sine(0.005, 2.0), rate=1000.0, params=params)
    onset = 0.3
    healthy = mission(**kw)
    half = mission([CoolingLoss(onset, 0.5)], **kw)
    none = mission([CoolingLoss(onset, 0.0)], **kw)
    t = healthy.t_s
    before = t < onset - 1e-9
    assert np.array_equal(half["temperature_housing_degc"][before], healthy["temperature_housing_degc"][before])
    t_h, t_half, t_none = (tr["temperature_housing_degc"][-1] for tr in (healthy, half, none))
    assert t_h > 20.5                                          # the losses do heat the housing
    assert t_none > t_half > t_h
    assert t_none - t_h > 0.1


def test_free_run_disconnects_the_surface():
    """Free-run: after onset no force passes (exactly 0), the surface coasts, then decelerates as −F_ex/M
    until the air load has carried it onto the end-stop."""
    onset = 0.5
    traj = mission([FreeRun(onset)], rate=1000.0)
    t = traj.t_s
    after = t > onset + 1e-9
    inside = np.abs(traj["x_surface_m"]) <= P.stops.half_stroke_m
    assert np.all(traj["force_transmitted_n"][after] == 0.0)
    assert np.all(traj["spring_energy_j"][after & inside] == 0.0)
    assert not np.all(inside)                                      # the load took it to the stop
    assert np.abs(traj["force_transmitted_n"][t < onset - 1e-9]).max() > 100.0
    v = traj["v_surface_m_s"]
    coast = after & (t < 1.0 - 1e-9)
    assert abs(v[coast][0]) > 1e-6                              # it was moving when it let go
    assert np.ptp(v[coast]) <= 1e-12 * abs(v[coast][0]) + 1e-15   # no force: constant velocity
    t_stop = t[np.argmax(~inside)]                                 # when it reaches the stop
    loaded = (t > 1.0 + 1e-9) & (t < t_stop)
    assert loaded.sum() > 10
    accel = np.diff(v[loaded]) / np.diff(t[loaded])
    assert np.allclose(accel, -10_000.0 / P.moving_mass_kg, rtol=1e-9)


@pytest.mark.parametrize("onset", [0.5, 1.2, 1.3])
def test_free_run_acts_from_its_onset_sample(onset):
    """A fault whose onset lies on an output sample is in force at that sample (t ≥ onset), whatever the onset."""
    traj = mission([FreeRun(onset)], rate=1000.0)
    assert np.all(traj["force_transmitted_n"][traj.t_s >= onset] == 0.0)


@pytest.mark.parametrize("level", ["functional", "basic", "advanced"])
@pytest.mark.parametrize("fault", [Jam(0.1, 5e4), Wear(0.1, 1e-4), CoolingLoss(0.1, 0.0), FreeRun(0.1)],
                         ids=lambda f: type(f).__name__)
def test_faults_only_at_full_level(level, fault):
    """Faults are part of the full model only: other levels refuse them with a ValueError."""
    with pytest.raises(ValueError, match="full"):
        ema_env.simulate(level=level, duration_s=0.2, position_command_m=STEP, faults=[fault])
    with pytest.raises(ValueError, match="full"):
        ema_env.simulate_batch(level=level, duration_s=0.2, faults=[[], [fault]])


@pytest.mark.parametrize("jam_n, travel_m", [(50e3, 2.5e-3), (30e3, 6.6e-3)])
def test_jam_hit_at_speed_stops_within_its_energy_budget(jam_n, travel_m):
    """A jam above the motor's capacity hit at 124 mm/s: the rotor's reflected inertia carries the surface on
    by ½·(J/r² + M)·v² / (F_jam + F_f − C_lim/r) (the motor keeps pushing; F_f eq. 7 at that speed), the
    figures docs/model.md quotes, and then it is locked."""
    onset = 0.3
    traj = ema_env.simulate(level="full", duration_s=1.0, position_command_m=lambda t: 0.045 * (t >= 0.05),
                            faults=[Jam(onset, jam_n)], output_rate_hz=10_000.0)
    k = np.searchsorted(traj.t_s, onset)
    v0 = traj["v_surface_m_s"][k]
    travel = traj["x_surface_m"][k:].max() - traj["x_surface_m"][k]
    assert v0 > 0.95 * P.max_speed_m_s
    assert travel == pytest.approx(travel_m, rel=0.03)
    kinetic = 0.5 * (P.mpt.reflected_rotor_mass_kg + P.moving_mass_kg) * v0**2
    m = P.mpt
    sliding_friction = m.coulomb_friction_n + m.stribeck_friction_n * np.exp(-v0 / m.stribeck_velocity_m_s)
    budget = kinetic / (jam_n + sliding_friction - P.max_force_n)
    assert travel == pytest.approx(budget, rel=0.05)
    assert np.ptp(traj["x_surface_m"][traj.t_s > onset + 0.2]) < 1e-5                # locked
