"""Energy balance of the whole actuator (the paper's Bond-graph claim that the advanced model is "exactly
balanced with respect to energy", eq. 14): motor work + air-load work + compliance modulation
= friction loss + damping loss + Δ kinetic + Δ spring energy, at every level and under every fault.

The residual allowed is 0.5 % of the motor work: the RK4 truncation error of a run with stick-slip
and jumps of the jam force is well below that, an error in the books (a missing or double-counted
term) is not.
"""

import numpy as np
import pytest

import ema_env
from ema_env import CoolingLoss, EMAParams, FreeRun, Jam, Wear, missions

P = EMAParams.paper()
STEP = missions.step(0.01, 0.1)          # paper Fig. 15: 10 mm step at 0.1 s ...
LOAD = missions.step(10_000.0, 1.0)      # ... then a 10 kN air-load step at 1 s
DURATION = 1.5
TOL = 5e-3


def assert_balanced(traj):
    e = traj.energy
    assert e["motor_work_j"] > 1.0                        # a real mission was flown
    assert abs(e["balance_residual_j"]) < TOL * abs(e["motor_work_j"]), e
    losses = e["friction_loss_j"] + e["damping_loss_j"]
    assert losses >= 0.0


def assert_dissipative(traj):
    """Friction and damping only take energy out: their powers ≥ 0, their running integrals never decrease."""
    assert np.all(traj["power_friction_w"] >= 0.0)
    assert np.all(traj["power_damping_w"] >= 0.0)
    assert np.all(np.diff(traj["friction_loss_j"]) >= 0.0)
    assert np.all(np.diff(traj["damping_loss_j"]) >= 0.0)


@pytest.mark.parametrize("level", ["functional", "basic", "advanced", "full"])
def test_balance_step_and_load(level):
    """Paper step + load mission: the energy books close at every level (< 0.5 % of the motor work)."""
    traj = ema_env.simulate(level=level, duration_s=DURATION, position_command_m=STEP, external_force_n=LOAD)
    e = traj.energy
    if level == "functional":
        # lossless: the motor's work is what the load took, the rest is kinetic energy
        assert e["friction_loss_j"] == 0.0 and e["damping_loss_j"] == 0.0
        assert abs(e["balance_residual_j"]) < TOL * abs(e["motor_work_j"])
    else:
        assert_balanced(traj)
        assert_dissipative(traj)
        assert e["friction_loss_j"] > 0.5 * e["motor_work_j"]   # friction is the main loss (paper Fig. 17)


@pytest.mark.parametrize("fault", [
    Jam(0.18, 50_000.0),
    Jam(0.6, 50_000.0),
    Jam(0.15, 10_000.0, ramp_s=0.05),
    Wear(0.5, 1e-4),
    Wear(0.3, 1e-4, ramp_s=0.5),
    CoolingLoss(0.2, 0.0),
    FreeRun(0.5),
    FreeRun(1.2),
], ids=repr)
def test_balance_full_with_fault(fault):
    """Full level with each fault alone, paper mission: still balanced, faults only redistribute energy."""
    traj = ema_env.simulate(level="full", duration_s=DURATION, position_command_m=STEP, external_force_n=LOAD,
                            faults=[fault])
    assert_balanced(traj)
    assert_dissipative(traj)


def test_free_run_books_released_spring_energy_as_modulation():
    """Free-run under load: the spring energy stored at disconnection leaves through the modulation term."""
    onset = 1.2
    kw = dict(level="full", duration_s=DURATION, position_command_m=STEP, external_force_n=LOAD,
              output_rate_hz=10_000.0)
    healthy = ema_env.simulate(**kw)
    traj = ema_env.simulate(**kw, faults=[FreeRun(onset)])
    t = traj.t_s
    free = (t > onset + 1e-9) & (np.abs(traj["x_surface_m"]) <= ema_env.EMAParams.paper().stops.half_stroke_m)
    assert np.all(traj["spring_energy_j"][free] == 0.0)   # the sample at onset may precede it; then the stop
    # what was stored around the disconnection (≈ (10 kN)²/(2k) = 0.17 J, plus the surface's oscillation)
    near = healthy["spring_energy_j"][np.abs(t - onset) <= 2.5e-4]
    assert near.min() > 0.1
    released = -traj["compliance_modulation_j"][-1]
    assert near.min() * (1 - 1e-9) <= released <= near.max() * (1 + 1e-9)


SINE = missions.sine(0.002, 2.0)
SINE_LOAD = missions.sine(3_000.0, 1.0)


@pytest.mark.parametrize("level", ["advanced", "full"])
@pytest.mark.parametrize("x0", [1e-4, 0.0, -6e-5], ids=["backlash", "spring", "preload"])
def test_balance_sine_tracking(level, x0):
    """Sine tracking under an alternating load, with backlash (impacts), pure spring and preload: balanced."""
    traj = ema_env.simulate(level=level, duration_s=1.0, position_command_m=SINE, external_force_n=SINE_LOAD,
                            params=P.replace(**{"mpt.backlash_m": x0}))
    assert_balanced(traj)
    assert_dissipative(traj)


def test_balance_sine_tracking_with_wear_on_preload():
    """Full level: wear that turns a preload into backlash during sine tracking keeps the books closed."""
    traj = ema_env.simulate(level="full", duration_s=1.0, position_command_m=SINE, external_force_n=SINE_LOAD,
                            params=P.replace(**{"mpt.backlash_m": -2e-5}), faults=[Wear(0.2, 8e-5, ramp_s=0.4)])
    assert traj["backlash_effective_m"][0] < 0.0 < traj["backlash_effective_m"][-1]
    assert_balanced(traj)


@pytest.mark.parametrize("ambient", [-40.0, 80.0])
def test_balance_at_extreme_ambient(ambient):
    """Advanced level at −40 °C and 80 °C (friction ×1.5 and ×1.12, eq. 15, with dilated backlash): balanced."""
    traj = ema_env.simulate(level="advanced", duration_s=1.0, position_command_m=SINE, external_force_n=SINE_LOAD,
                            params=P.replace(**{"mpt.backlash_m": 5e-5}), ambient_temperature_degc=ambient)
    assert_balanced(traj)


def test_losses_heat_an_adiabatic_housing_exactly():
    """Thermal port: with no cooling the housing warms by exactly (friction + damping losses)/C."""
    heat_capacity = 50.0
    params = P.replace(**{"thermal.heat_capacity_j_per_k": heat_capacity})
    traj = ema_env.simulate(level="full", duration_s=1.5, position_command_m=missions.sine(0.005, 2.0),
                            external_force_n=missions.step(10_000.0, 0.5), params=params,
                            faults=[CoolingLoss(0.0, 0.0)])
    e = traj.energy
    rise = traj["temperature_housing_degc"][-1] - 20.0
    assert rise > 0.5
    assert rise == pytest.approx((e["friction_loss_j"] + e["damping_loss_j"]) / heat_capacity, rel=1e-3)
