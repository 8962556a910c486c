"""The batch kernel: exactness of its helpers, independence of scenarios, blow-up detection, resets."""

import math

import numpy as np
import pytest

import ema_env
from ema_env.kernel.layout import CHANNELS
from ema_env.physics.numerics import exp_neg
from ema_env.simulator import BatchPlant

STEP = lambda t: 0.010 * (t >= 0.1)  # noqa: E731
LOAD = lambda t: 10e3 * (t >= 0.5)  # noqa: E731


def test_exp_neg_matches_math_exp():
    """The branch-free exp of the Stribeck term is within 4e-16 relative of math.exp on [0, 64]."""
    u = np.concatenate([np.linspace(0.0, 64.0, 20001), np.array([1e-300, 1 / 32, 31.999999999, 63.9999])])
    worst = max(abs(exp_neg(x) - math.exp(-x)) / math.exp(-x) for x in u)
    assert worst < 4e-16
    assert exp_neg(1e6) == pytest.approx(math.exp(-64.0), rel=1e-15)


def _varied_batch():
    paper = ema_env.EMAParams.paper()
    params = [paper, paper.replace(**{"mpt.backlash_m": 5e-5}), paper.replace(**{"mpt.backlash_m": -3e-5}),
              paper.replace(**{"mpt.coulomb_friction_n": 9000.0}), paper,
              paper.replace(**{"load.surface_mass_kg": 400.0}), paper]
    faults = [[], [ema_env.Wear(0.3, 2e-5, ramp_s=0.2)], [ema_env.Jam(0.25, 50e3)], [ema_env.CoolingLoss(0.1, 0.0)],
              [ema_env.Jam(0.2, 8e3, ramp_s=0.1)], [ema_env.FreeRun(0.6)], []]
    ambient = [20.0, -30.0, 60.0, 20.0, 0.0, 35.0, 70.0]
    return params, faults, ambient


def test_scenario_result_is_bit_identical_whatever_its_batch():
    """A scenario gives the same bits alone, in a batch, and at another position of a shuffled batch; the
    21 scenarios fill one interleaved pair of 8-lane SIMD groups and leave 5 to the scalar remainder loop,
    so vector lanes, remainder and a run alone (scalar only) are compared."""
    params, faults, ambient = _varied_batch()
    params, faults, ambient = params * 3, faults * 3, ambient * 3
    kwargs = dict(level="full", duration_s=0.8, position_command_m=STEP, external_force_n=LOAD, output_rate_hz=500.0)
    batch = ema_env.simulate_batch(params=params, faults=faults, ambient_temperature_degc=ambient, **kwargs)
    order = [3, 6, 0, 5, 1, 4, 2] + [7 + k for k in (5, 2, 13, 0, 9, 11, 1, 4, 7, 10, 3, 12, 8, 6)]
    shuffled = ema_env.simulate_batch(params=[params[i] for i in order], faults=[faults[i] for i in order],
                                      ambient_temperature_degc=[ambient[i] for i in order], **kwargs)
    alone = [ema_env.simulate(params=params[i], faults=faults[i], ambient_temperature_degc=ambient[i], **kwargs)
             for i in range(len(params) // 3)]
    for i in range(len(params)):              # SIMD lanes and the remainder loop of both batches
        assert np.array_equal(batch.channels[i], alone[i % 7].channels)
        assert np.array_equal(shuffled.channels[order.index(i)], alone[i % 7].channels)


def test_blow_up_is_detected_and_reported():
    """An unstable step (RK4 far beyond its stability limit) raises, or is flagged with finite outputs."""
    stiff = ema_env.EMAParams.paper().replace(**{"mpt.stiffness_n_per_m": 3e12})
    kwargs = dict(level="basic", duration_s=0.2, position_command_m=STEP, params=stiff, output_rate_hz=1000.0,
                  dt_s=1e-3)
    with pytest.raises(ema_env.SimulationDiverged, match="blew up"):
        ema_env.simulate(**kwargs)
    flagged = ema_env.simulate_batch(on_blowup="flag", **kwargs)
    assert flagged.diverged.all()
    assert np.all(np.isfinite(flagged.channels))
    assert 0.0 <= flagged.diverged_at_s[0] <= 0.2


def test_healthy_run_is_not_flagged():
    """The paper's scenario at the default step raises nothing and flags nothing."""
    b = ema_env.simulate_batch(level="full", duration_s=0.5, position_command_m=STEP, n_scenarios=2)
    assert not b.diverged.any()


def test_reset_scenarios_restarts_only_the_chosen_ones():
    """Resetting scenario 1 puts it back at rest at t = 0 and leaves scenario 0 where it was."""
    plant = BatchPlant("full", ema_env.EMAParams.paper(), [[], []], 20.0, 1e-4)
    n_int = 50
    cmd = np.full((n_int + 1, 2), 0.005)
    zeros = np.zeros_like(cmd)
    plant.advance_t(cmd, zeros, zeros, 10)
    before = plant.state.copy()
    plant.reset_scenarios([1], faults=[[ema_env.Jam(0.01, 5e4)]], ambient_temperature_degc=[50.0])
    assert np.array_equal(plant.state[:, 0], before[:, 0])
    assert plant.time_s[1] == 0.0 and plant.time_s[0] == pytest.approx(0.05)
    out = np.empty((2, len(CHANNELS), 1))
    plant.record(cmd[0], zeros[0], zeros[0], out, 0)
    assert out[1, CHANNELS.index("x_surface_m"), 0] == 0.0
    assert out[1, CHANNELS.index("temperature_housing_degc"), 0] == 50.0
    with pytest.raises(ValueError, match="indices"):
        plant.reset_scenarios([2])


def test_settled_rotor_is_held_or_creeps_but_never_chatters():
    """Settled in the friction dead band the rotor is held with speed exactly 0 (Karnopp stick).

    The lightly damped surface mode (≈ 112 Hz, ζ ≈ 0.01) keeps modulating the transmitted force, so the
    rotor, which sits at the dead band's edge, slips by sub-micrometre creeps between holds; its speed never
    reverses (no chattering) and the surface stays inside the dead band.
    """
    tr = ema_env.simulate(level="advanced", duration_s=1.0, position_command_m=STEP)
    settled = tr.t_s > 0.6
    omega = tr["omega_motor_rad_s"][settled]
    stuck = tr["rotor_stuck"][settled] == 1.0
    assert stuck.any()
    assert np.all(omega[stuck] == 0.0)
    assert np.all(omega >= 0.0) and np.all(omega < 0.1)
    assert np.ptp(tr["x_surface_m"][settled]) < 2e-6
    p = ema_env.EMAParams.paper()
    band_m = (p.mpt.coulomb_friction_n + p.mpt.stribeck_friction_n) * p.mpt.screw_ratio_m_per_rad / (
        p.controller.speed_gain_nm_s_per_rad * p.controller.position_gain_rad_s_per_m)
    err = np.abs(tr["position_command_m"] - tr["x_surface_m"])[settled]
    assert err.max() <= err[0] + 1e-9                       # the creep closes in on the command
    assert err[-1] <= band_m * 1.005                        # and ends at the dead band's edge
