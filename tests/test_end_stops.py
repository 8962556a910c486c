"""Mechanical end-stops: the contact law, a free-running surface pressed on a stop, a full-speed command into
a stop at every level, and the paper's reproduced scenarios clear of the stops."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ema_env
from ema_env import reproduce
from ema_env.physics.end_stops import end_stop_energy_j, end_stop_force_n, end_stop_loss_power_w

STOPS = ema_env.EMAParams.paper().stops
S, K, D = STOPS.half_stroke_m, STOPS.stiffness_n_per_m, STOPS.damping_n_s_per_m


@settings(max_examples=300, deadline=None)
@given(x=st.floats(-0.07, 0.07), v=st.floats(-0.5, 0.5))
def test_the_stop_never_pulls_and_never_creates_energy(x, v):
    force = end_stop_force_n(x, v, S, K, D)
    assert force * np.sign(x) <= 0.0                       # pushes back in, or nothing
    if abs(x) <= S:
        assert force == 0.0 and end_stop_energy_j(x, S, K) == 0.0
    assert end_stop_loss_power_w(force, x, v, S, K) >= -1e-9 * (1.0 + abs(force * v))


def test_the_stop_is_a_spring_damper_beyond_the_stroke():
    assert end_stop_force_n(S + 1e-4, 0.0, S, K, D) == pytest.approx(-K * 1e-4, rel=1e-12)
    assert end_stop_force_n(-S - 1e-4, -0.01, S, K, D) == pytest.approx(K * 1e-4 + D * 0.01, rel=1e-12)
    assert end_stop_force_n(S + 1e-6, -1.0, S, K, D) == 0.0      # leaving fast: released, not pulled
    assert end_stop_energy_j(S + 1e-4, S, K) == pytest.approx(0.5 * K * 1e-8, rel=1e-12)
    assert end_stop_force_n(S + 1e-12, 0.0, S, K, D) == pytest.approx(0.0, abs=1e-2)   # continuous at contact


def test_a_free_running_surface_ends_pressed_on_the_stop():
    """After a free-run the air load drives the surface to the stop, which holds it; the energy balance,
    the stop's losses included, still closes."""
    load_n = 5e3
    tr = ema_env.simulate(level="full", duration_s=1.5, position_command_m=0.0, external_force_n=load_n,
                          faults=[ema_env.FreeRun(0.1)])
    x = tr["x_surface_m"]
    assert x[-1] == pytest.approx(-S - load_n / K, abs=1e-6)        # pressed in by F/k_s, at rest
    assert abs(tr["v_surface_m_s"][-1]) < 1e-6
    assert tr["force_end_stop_n"][-1] == pytest.approx(load_n, rel=1e-4)
    assert x.min() > -S - 1e-3                                      # it never went through
    e = tr.energy
    assert e["end_stop_loss_j"] > 0.5 * load_n * (S - 0.0)          # most of the load's work is dissipated
    assert abs(e["balance_residual_j"]) < 1e-4 * (abs(e["motor_work_j"]) + abs(e["external_work_j"]))


@pytest.mark.parametrize("level", ["functional", "basic", "advanced", "full"])
def test_a_full_speed_command_into_the_stop_is_stopped(level):
    """A command far beyond the stroke drives the rod at its speed limit into the stop: at the default step
    it is stopped within a millimetre, without blow-up, and stays pressed on it by the saturated motor (the
    lightly damped compliance of the basic level still rings at under 1 mm/s after a second)."""
    tr = ema_env.simulate(level=level, duration_s=1.5, position_command_m=lambda t: 0.2 * (t >= 0.1))
    x = tr["x_surface_m"]
    assert np.all(np.isfinite(tr.channels))
    hit = np.argmax(x > S)
    assert tr["v_surface_m_s"][hit - 1] > 0.9 * ema_env.EMAParams.paper().max_speed_m_s     # arrives at full speed
    assert S < x.max() < S + 1e-3
    assert np.all(x[-200:] > S) and x[-1] < S + 1e-4 and abs(tr["v_surface_m_s"][-1]) < 1e-3
    e = tr.energy
    assert e["end_stop_loss_j"] > 0.0
    assert abs(e["balance_residual_j"]) < 1e-3 * abs(e["motor_work_j"])


def test_the_reproduced_paper_scenarios_do_not_touch_the_stops():
    trajs = [*reproduce.run_fig15_16().values(), reproduce.run_fig17(), *reproduce.run_fig18a().values(),
             *reproduce.run_fig18b().values()]
    for tr in trajs:
        assert np.abs(tr["x_surface_m"]).max() < S - 5e-3
        assert not np.any(tr["force_end_stop_n"])
