"""Each effect law of the paper (eqs. 1-18) on its own, calling the compiled functions of ema_env.physics.

Values are the paper's Tables 2-3 (EMAParams.paper()); expected numbers are worked out by hand from the
equations, and the general laws (dissipation, non-attractive contact, energy = integral of force) are
checked over random inputs with hypothesis.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from ema_env import EMAParams
from ema_env.physics.compliance import (
    contact_damping_force_n,
    damping_power_w,
    elastic_energy_j,
    elastic_force_n,
    flank_contact_load_n,
    linear_damping_force_n,
    linear_elastic_force_n,
)
from ema_env.physics.control import (
    clip,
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
    temperature_friction_factor,
    viscous_friction_n,
)
from ema_env.physics.nut_screw import screw_force_n, screw_velocity_m_s
from ema_env.physics.thermal import dilated_backlash_m, housing_temperature_rate_k_s

P = EMAParams.paper()
M = P.mpt
K = M.stiffness_n_per_m
D = M.damping_n_s_per_m
T_TAB = np.asarray(M.friction_temperature_degc, dtype=float)
F_TAB = np.asarray(M.friction_temperature_factor, dtype=float)
SETTINGS = settings(max_examples=60, deadline=None)


def karam(v, load, direction, contact=None):
    """Eq. 7 magnitude with the paper's coefficients; the contact load is |F_L| unless given."""
    contact = abs(load) if contact is None else contact
    return karam_friction_magnitude_n(v, load, contact, direction, M.coulomb_friction_n, M.stribeck_friction_n,
                                      M.stribeck_velocity_m_s, M.load_friction_mean, M.load_friction_quadrant)


def breakaway(load, direction, contact=None):
    contact = abs(load) if contact is None else contact
    return karam_breakaway_magnitude_n(load, contact, direction, M.coulomb_friction_n, M.stribeck_friction_n,
                                       M.stribeck_velocity_m_s, M.stick_velocity_m_s, M.load_friction_mean,
                                       M.load_friction_quadrant)


# ---------------------------------------------------------------- friction, eq. 7

def test_friction_at_rest_without_load_is_coulomb_plus_stribeck():
    """Eq. 7 at v = 0, F_L = 0: F_cl + F_st = 7590 − 4702 = 2888 N, whatever the impending direction."""
    assert karam(0.0, 0.0, 1.0) == pytest.approx(2888.0, rel=1e-12)
    assert karam(0.0, 0.0, -1.0) == pytest.approx(2888.0, rel=1e-12)


def test_friction_at_high_speed_tends_to_coulomb():
    """Eq. 7: the Stribeck term e^(−|v|/v_st) vanishes at speed, friction → F_cl = 7590 N from below."""
    assert karam(1.0, 0.0, 1.0) == pytest.approx(7590.0, abs=1e-6)     # e^(−28.6) ≈ 4e-13
    assert karam(-1.0, 0.0, -1.0) == pytest.approx(7590.0, abs=1e-6)
    assert karam(1.0, 0.0, 1.0) < 7590.0


def test_friction_at_stribeck_velocity():
    """Eq. 7 at |v| = v_st = 35 mm/s: F_cl + F_st/e = 7590 − 4702/e ≈ 5860.2 N."""
    expected = 7590.0 - 4702.0 / math.e
    assert karam(0.035, 0.0, 1.0) == pytest.approx(expected, rel=1e-12)
    assert karam(-0.035, 0.0, -1.0) == pytest.approx(expected, rel=1e-12)
    assert 5860.0 < expected < 5861.0


def test_friction_rises_monotonically_with_speed():
    """With F_st < 0 (Table 3) the no-load friction grows with |v| from 2888 N to 7590 N (no Stribeck dip)."""
    speeds = np.linspace(0.0, 0.3, 301)
    mags = np.array([karam(v, 0.0, 1.0) for v in speeds])
    assert np.all(np.diff(mags) > 0.0)
    assert 2888.0 - 1e-9 <= mags.min() and mags.max() < 7590.0


def test_load_dependent_friction_quadrants():
    """Eq. 7 quadrant term: motor driving (F_L·v > 0) adds |F_L|·(a+b) = 0.088·|F_L|, back-driving 0.348·|F_L|."""
    load = 10_000.0
    at_rest = 2888.0
    # motor drives the nut against a resisting load, both directions of motion
    assert karam(0.0, load, 1.0) == pytest.approx(at_rest + 0.088 * load, rel=1e-12)
    assert karam(0.0, -load, -1.0) == pytest.approx(at_rest + 0.088 * load, rel=1e-12)
    # the load back-drives the motor
    assert karam(0.0, load, -1.0) == pytest.approx(at_rest + 0.348 * load, rel=1e-12)
    assert karam(0.0, -load, 1.0) == pytest.approx(at_rest + 0.348 * load, rel=1e-12)
    # at speed the same increments ride on top of the Coulomb + Stribeck value
    base = karam(0.1, 0.0, 1.0)
    assert karam(0.1, load, 1.0) - base == pytest.approx(880.0, rel=1e-9)
    assert karam(-0.1, load, -1.0) - base == pytest.approx(3480.0, rel=1e-9)


@pytest.mark.parametrize("load", [0.0, 10_000.0, -10_000.0])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_breakaway_is_eq7_at_the_stick_band_edge(load, direction):
    """The static limit of the stuck nut-screw is eq. 7 at |v| = v_stick: with the negative Stribeck term that
    is F_cl + F_st·e^(−v_stick/v_st) + |F_L|·(a ± b), 1.3 N above eq. 7 at rest (see its docstring)."""
    v_stick = M.stick_velocity_m_s
    assert breakaway(load, direction) == pytest.approx(karam(direction * v_stick, load, direction), rel=1e-12)
    margin = M.stribeck_friction_n * (math.exp(-v_stick / M.stribeck_velocity_m_s) - 1.0)
    assert 1.0 < margin < 1.5
    expected = 2888.0 + margin + abs(load) * (0.088 if load * direction > 0 else 0.348 if load * direction < 0
                                              else 0.218)
    assert breakaway(load, direction) == pytest.approx(expected, rel=1e-12)


def test_breakaway_with_positive_stribeck_is_eq7_at_rest():
    """With a classic (positive) Stribeck term the static limit is the larger value at rest, F_cl + F_st."""
    f = karam_breakaway_magnitude_n(0.0, 0.0, 1.0, 1000.0, 500.0, 0.01, 1e-3, 0.2, 0.1)
    assert f == pytest.approx(1500.0, rel=1e-15)


def test_preload_loads_both_flanks():
    """Preload x0 < 0: inside the band both flanks carry k(|x0| ± x_r), the friction load is 2·k·|x0|."""
    x0 = -6e-5
    both = 2.0 * K * 6e-5                                   # 36 kN on the two flanks together
    for x in (-5e-5, 0.0, 2e-5, 6e-5):
        f = elastic_force_n(x, x0, K)
        flank_a, flank_b = K * (6e-5 + x), K * (6e-5 - x)   # each flank's contact force inside the band
        assert flank_a - flank_b == pytest.approx(f, rel=1e-9, abs=1e-6)
        assert flank_contact_load_n(f, x0, K) == pytest.approx(flank_a + flank_b, rel=1e-12)
        assert flank_contact_load_n(f, x0, K) == pytest.approx(both, rel=1e-12)
    # outside the band one flank is unloaded: the contact load is the transmitted force
    f_out = elastic_force_n(1e-4, x0, K)
    assert flank_contact_load_n(f_out, x0, K) == pytest.approx(abs(f_out), rel=1e-15)
    assert flank_contact_load_n(-f_out, x0, K) == pytest.approx(abs(f_out), rel=1e-15)
    # no preload: backlash and pure spring carry only |F_L|
    for x0_other in (0.0, 1e-4):
        assert flank_contact_load_n(-1234.0, x0_other, K) == 1234.0
    # so a preload raises the friction at rest (paper Fig. 18A: "the preload ... increases friction")
    at_rest = breakaway(0.0, 1.0, flank_contact_load_n(0.0, x0, K))
    assert at_rest == pytest.approx(breakaway(0.0, 1.0) + 0.218 * both, rel=1e-12)


@SETTINGS
@given(x=st.floats(-5e-4, 5e-4), x0=st.floats(-2e-4, 2e-4))
def test_flank_contact_load_bounds(x, x0):
    """The contact load is never below the transmitted force, and is continuous across the preload band edge."""
    f = elastic_force_n(x, x0, K)
    load = flank_contact_load_n(f, x0, K)
    assert load >= abs(f)
    if x0 < 0.0:
        assert load == pytest.approx(max(abs(f), 2.0 * K * -x0), rel=1e-12)


def test_friction_is_continuous_in_load_without_preload():
    """Eq. 7 without preload: |F_L|·(a + b·sgn(F_L·v)) → 0 at F_L = 0, so friction is Lipschitz (a + |b|) in F_L."""
    loads = np.linspace(-3000.0, 3000.0, 6001)
    for v in (0.05, -0.05):
        f = np.array([karam(v, fl, np.sign(v), flank_contact_load_n(fl, 0.0, K)) for fl in loads])
        slope = np.abs(np.diff(f) / np.diff(loads))
        assert slope.max() <= (M.load_friction_mean + abs(M.load_friction_quadrant)) * (1 + 1e-9)


def test_preload_friction_is_continuous_in_load():
    """Preload: eq. 7 per flank (loads k(|x0| ± x_r)) sums to a·2k|x0| + b·|F_L|·sgn(F_L·v), continuous in F_L."""
    x0 = -6e-5
    loads = np.linspace(-3000.0, 3000.0, 6001)              # well inside the band (|F_L| < 2k|x0| = 36 kN)
    for v in (0.05, -0.05):
        f = np.array([karam(v, fl, np.sign(v), flank_contact_load_n(fl, x0, K)) for fl in loads])
        slope = np.abs(np.diff(f) / np.diff(loads))
        assert slope.max() <= (M.load_friction_mean + abs(M.load_friction_quadrant)) * (1 + 1e-9)


def test_jam_adds_a_stiction_force():
    """Eq. 17: F_f* = F_jam + F_f."""
    assert jammed_friction_magnitude_n(2888.0, 50_000.0) == pytest.approx(52_888.0, rel=1e-15)
    assert jammed_friction_magnitude_n(2888.0, 0.0) == 2888.0


def test_viscous_friction_is_linear_and_matches_advanced_at_speed_limit():
    """Eq. 4 F_f = f_v·v; f_v is chosen (params docstring) so that f_v·v_max equals the no-load eq. 7 at v_max."""
    assert viscous_friction_n(0.1, 1000.0) == pytest.approx(100.0, rel=1e-15)
    assert viscous_friction_n(-0.1, 1000.0) == pytest.approx(-100.0, rel=1e-15)
    v_max = P.max_speed_m_s
    assert M.viscous_friction_n_s_per_m * v_max == pytest.approx(karam(v_max, 0.0, 1.0), rel=2e-3)


@st.composite
def valid_friction(draw):
    f_cl = draw(st.floats(0.0, 2e4))
    f_st = draw(st.floats(-f_cl, 2e4))
    a = draw(st.floats(0.0, 0.5))
    b = draw(st.floats(-a, a))
    v_st = draw(st.floats(1e-4, 1.0))
    return f_cl, f_st, v_st, a, b


@SETTINGS
@given(v=st.floats(-1.0, 1.0), load=st.floats(-6e4, 6e4), temperature=st.floats(-80.0, 180.0),
       jam=st.sampled_from([0.0, 1e4, 5e4]), coeffs=valid_friction(), contact_factor=st.floats(1.0, 10.0))
def test_friction_power_never_negative(v, load, temperature, jam, coeffs, contact_factor):
    """Eq. 8: friction built as direction·magnitude (eqs. 7, 15, 17) opposes v, so P_f = F_f·v ≥ 0."""
    assume(v != 0.0)
    f_cl, f_st, v_st, a, b = coeffs
    direction = sign(v)
    mag = karam_friction_magnitude_n(v, load, abs(load) * contact_factor, direction, f_cl, f_st, v_st, a, b)
    assert mag >= -1e-9 * (f_cl + abs(f_st) + abs(load) + 1.0)
    mu = temperature_friction_factor(temperature, T_TAB, F_TAB)
    force = direction * jammed_friction_magnitude_n(mu * max(mag, 0.0), jam)
    assert force * v >= 0.0
    assert friction_power_w(force, v) >= 0.0


# ---------------------------------------------------------------- compliance, eqs. 9-14

def test_backlash_dead_zone_is_exactly_two_x0():
    """Eq. 10: F_e = 0 for |x_r| ≤ x0 (closed band) and ≠ 0 one ulp outside, on both sides: dead zone 2·x0."""
    x0 = 1.0e-4
    for x in np.linspace(-x0, x0, 201):
        assert elastic_force_n(x, x0, K) == 0.0
    assert elastic_force_n(x0, x0, K) == 0.0 and elastic_force_n(-x0, x0, K) == 0.0
    above, below = np.nextafter(x0, 1.0), np.nextafter(-x0, -1.0)
    assert elastic_force_n(above, x0, K) > 0.0
    assert elastic_force_n(below, x0, K) < 0.0
    # outside the band it is a spring of stiffness k offset by x0 (continuous at the edges)
    assert elastic_force_n(x0 + 1e-5, x0, K) == pytest.approx(K * 1e-5, rel=1e-9)
    assert elastic_force_n(-x0 - 1e-5, x0, K) == pytest.approx(-K * 1e-5, rel=1e-9)


@SETTINGS
@given(x0=st.floats(1e-7, 1e-3), x=st.floats(-2e-3, 2e-3))
def test_backlash_force_zero_iff_inside_band(x0, x):
    """Eq. 10 over random x0 > 0: F_e = 0 exactly when |x_r| ≤ x0, and sgn(F_e) = sgn(x_r) outside."""
    f = elastic_force_n(x, x0, K)
    if abs(x) <= x0:
        assert f == 0.0
    else:
        assert f != 0.0 and np.sign(f) == np.sign(x)
        assert f == pytest.approx(K * (x - np.sign(x) * x0), rel=1e-12, abs=1e-9)


def test_pure_spring_is_linear():
    """Eq. 9: with x0 = 0 the elastic law is the pure spring k_e·x_r of eq. 5."""
    for x in (-3e-4, -1e-6, 0.0, 2e-6, 5e-4):
        assert elastic_force_n(x, 0.0, K) == pytest.approx(linear_elastic_force_n(x, K), rel=1e-15)
    assert linear_damping_force_n(0.01, D) == pytest.approx(100.0, rel=1e-15)


def test_preload_doubles_stiffness_inside_band():
    """Eq. 11 (x0 < 0): slope 2k inside |x_r| ≤ |x0|, k outside, continuous at ±|x0|, preload F0 = k·|x0|."""
    x0 = -6.0e-5
    a = -x0
    h = 1e-7

    def slope(x):
        return (elastic_force_n(x + h, x0, K) - elastic_force_n(x - h, x0, K)) / (2 * h)

    for x in (-0.9 * a, -0.3 * a, 0.0, 0.5 * a, 0.9 * a):
        assert slope(x) == pytest.approx(2 * K, rel=1e-6)
    for x in (-3 * a, -1.5 * a, 1.5 * a, 4 * a):
        assert slope(x) == pytest.approx(K, rel=1e-6)
    for edge in (a, -a):
        inside = elastic_force_n(edge, x0, K)
        outside = elastic_force_n(np.nextafter(edge, np.sign(edge)), x0, K)
        assert inside == pytest.approx(2 * K * edge, rel=1e-12)
        assert outside == pytest.approx(inside, rel=1e-9)
    # the outer branches extrapolate to ±k·|x0| at x_r = 0: the preload force |F0| = k_e·|x0| of eq. 11
    x1, x2 = 2 * a, 3 * a
    f1, f2 = elastic_force_n(x1, x0, K), elastic_force_n(x2, x0, K)
    intercept = f1 - (f2 - f1) / (x2 - x1) * x1
    assert intercept == pytest.approx(P.replace(**{"mpt.backlash_m": x0}).mpt.preload_force_n, rel=1e-6)
    assert intercept == pytest.approx(18_000.0, rel=1e-6)


@SETTINGS
@given(x=st.floats(-1e-3, 1e-3), v=st.floats(-2.0, 2.0), x0=st.floats(0.0, 5e-4),
       d=st.floats(0.0, 1e6))
def test_contact_force_never_attractive(x, v, x0, d):
    """Eq. 13 (non-attractive form): for backlash or pure spring F_e + F_d has the sign of x_r, or is 0."""
    fe = elastic_force_n(x, x0, K)
    fd = contact_damping_force_n(x, v, x0, d, fe)
    total = fe + fd
    assert total == 0.0 or np.sign(total) == np.sign(x)
    if abs(x) <= x0:
        assert fd == 0.0 and total == 0.0        # no contact: no force at all


def test_contact_damping_is_null_on_reaching_contact_and_releases_continuously():
    """Eq. 13: the damping force is null on reaching contact (|F_d| ≤ |F_e|, which is 0 there), so the
    contact force does not jump when a flank is hit fast, and drops to 0 when separating instead of
    pulling; deeper in contact it is the plain d·v_e."""
    x0 = 1e-4
    x = x0 + 1e-9                                   # contact just made: F_e = 0.3 N
    fe = elastic_force_n(x, x0, K)
    fd = contact_damping_force_n(x, -0.1, x0, D, fe)  # separating fast: d·v = −1000 N
    assert fd == pytest.approx(-fe, rel=1e-12)
    assert fe + fd == pytest.approx(0.0, abs=1e-12)
    fd_closing = contact_damping_force_n(x, 0.1, x0, D, fe)   # closing fast: d·v = +1000 N, bounded by F_e
    assert fd_closing == pytest.approx(fe, rel=1e-12) and fe + fd_closing < 1.0
    assert contact_damping_force_n(x0, 0.1, x0, D, 0.0) == 0.0             # at contact exactly: null
    deep = x0 + 1e-5                                                          # F_e = 3 kN > d·v
    assert contact_damping_force_n(deep, 0.1, x0, D, elastic_force_n(deep, x0, K)) == pytest.approx(D * 0.1)
    assert contact_damping_force_n(-deep, 0.1, x0, D, elastic_force_n(-deep, x0, K)) == pytest.approx(D * 0.1)


@SETTINGS
@given(x=st.floats(-1e-3, 1e-3), v=st.floats(-2.0, 2.0), x0=st.floats(-5e-4, 5e-4),
       d=st.floats(0.0, 1e6))
def test_damping_power_never_negative(x, v, x0, d):
    """Eq. 14: the compliance damping only dissipates, P_d = F_d·v_e ≥ 0, for backlash, spring and preload."""
    fe = elastic_force_n(x, x0, K)
    fd = contact_damping_force_n(x, v, x0, d, fe)
    assert damping_power_w(fd, v) >= 0.0


def _integral_of_force(x, x0):
    points = sorted({0.0, x, *(p for p in (abs(x0), -abs(x0)) if min(0.0, x) < p < max(0.0, x))})
    if x < 0:
        points = points[::-1]
    total = 0.0
    for lo, hi in zip(points[:-1], points[1:], strict=True):
        total += quad(lambda s: elastic_force_n(s, x0, K), lo, hi, epsabs=0.0, epsrel=1e-12)[0]
    return total


@SETTINGS
@given(x=st.floats(-6e-4, 6e-4), x0=st.floats(-2e-4, 2e-4))
def test_elastic_energy_is_integral_of_force(x, x0):
    """The stored energy of eqs. 9-12 is ∫₀^x F_e dx_r (numerical quadrature), ≥ 0 and even in x_r."""
    energy = elastic_energy_j(x, x0, K)
    assert energy == pytest.approx(_integral_of_force(x, x0), rel=1e-9, abs=1e-15)
    assert energy >= 0.0
    assert elastic_energy_j(-x, x0, K) == pytest.approx(energy, rel=1e-12, abs=1e-18)


# ---------------------------------------------------------------- temperature, eqs. 15-16

def test_friction_factor_is_one_at_reference_temperature():
    """Eq. 15: μ_f(20 °C) = 1, friction values of Table 3 are given at 20 °C."""
    assert temperature_friction_factor(20.0, T_TAB, F_TAB) == pytest.approx(1.0, abs=1e-12)
    assert M.friction_factor(20.0) == pytest.approx(1.0, abs=1e-12)


def test_friction_factor_holds_end_values_outside_table():
    """Eq. 15 table: constant 1.50 below −40 °C and 1.25 above 120 °C."""
    for t in (-40.0, -60.0, -1e4):
        assert temperature_friction_factor(t, T_TAB, F_TAB) == pytest.approx(1.50, rel=1e-12)
    for t in (120.0, 150.0, 1e4):
        assert temperature_friction_factor(t, T_TAB, F_TAB) == pytest.approx(1.25, rel=1e-12)


def test_friction_factor_midpoints_by_hand():
    """Eq. 15 table: linear between break-points, e.g. 30 °C → (1.00 + 1.03)/2, −30 °C → (1.50 + 1.25)/2."""
    assert temperature_friction_factor(30.0, T_TAB, F_TAB) == pytest.approx(1.015, rel=1e-12)
    assert temperature_friction_factor(-30.0, T_TAB, F_TAB) == pytest.approx(1.375, rel=1e-12)
    assert temperature_friction_factor(90.0, T_TAB, F_TAB) == pytest.approx(1.15, rel=1e-12)


@st.composite
def tables(draw):
    temps = draw(st.lists(st.floats(-100.0, 200.0), min_size=9, max_size=9, unique=True))
    temps = np.sort(np.asarray(temps))
    assume(np.all(np.diff(temps) > 1e-3))
    factors = np.asarray(draw(st.lists(st.floats(0.1, 3.0), min_size=9, max_size=9)))
    return temps, factors


@SETTINGS
@given(table=tables(), t=st.floats(-300.0, 300.0))
def test_friction_factor_interpolates_any_table(table, t):
    """Eq. 15: linear interpolation of any increasing table, end values held (same as numpy.interp)."""
    temps, factors = table
    got = temperature_friction_factor(t, temps, factors)
    assert got == pytest.approx(float(np.interp(t, temps, factors)), rel=1e-9, abs=1e-12)
    assert factors.min() - 1e-12 <= got <= factors.max() + 1e-12


def test_dilated_backlash_follows_eq16():
    """Eq. 16: x̃0 = (1 − α·(Θ − Θ_ref))·x0; α = 1.5e-3/K shrinks x0 by 7.5 % at 70 °C, unchanged at 20 °C."""
    alpha = M.backlash_temperature_coefficient_per_k
    assert dilated_backlash_m(1e-4, 20.0, 20.0, alpha) == 1e-4
    assert dilated_backlash_m(1e-4, 70.0, 20.0, alpha) == pytest.approx(0.925e-4, rel=1e-12)
    assert dilated_backlash_m(1e-4, -30.0, 20.0, alpha) == pytest.approx(1.075e-4, rel=1e-12)
    assert dilated_backlash_m(-6e-5, 70.0, 20.0, alpha) == pytest.approx(-0.925 * 6e-5, rel=1e-12)
    assert dilated_backlash_m(0.0, 100.0, 20.0, alpha) == 0.0


@SETTINGS
@given(x0=st.floats(-5e-4, 5e-4), t=st.floats(-60.0, 150.0), alpha=st.floats(0.0, 5e-3))
def test_dilated_backlash_is_linear_in_x0_and_temperature(x0, t, alpha):
    """Eq. 16 is the product of x0 and 1 − α·ΔΘ."""
    expected = (1.0 - alpha * (t - 20.0)) * x0
    assert dilated_backlash_m(x0, t, 20.0, alpha) == pytest.approx(expected, rel=1e-12, abs=1e-20)


def test_housing_temperature_rate():
    """Thermal port: dΘ/dt = (P − G·(Θ − Θ_amb))/C; no heat at ambient → 0; heat at ambient → P/C."""
    assert housing_temperature_rate_k_s(0.0, 20.0, 20.0, 4000.0, 2.0) == 0.0
    assert housing_temperature_rate_k_s(100.0, 20.0, 20.0, 4000.0, 2.0) == pytest.approx(0.025, rel=1e-15)
    assert housing_temperature_rate_k_s(100.0, 70.0, 20.0, 4000.0, 2.0) == pytest.approx(0.0, abs=1e-15)
    assert housing_temperature_rate_k_s(0.0, 30.0, 20.0, 4000.0, 2.0) < 0.0


# ---------------------------------------------------------------- faults, eqs. 17-18

def test_fault_progress_step_and_ramp():
    """Fault time law: 0 before onset, a linear ramp over ramp_s (a step when 0), then 1."""
    assert fault_progress(0.49, 0.5, 0.0) == 0.0
    assert fault_progress(0.5, 0.5, 0.0) == 1.0
    assert fault_progress(9.0, 0.5, 0.0) == 1.0
    assert fault_progress(0.49, 0.5, 0.2) == 0.0
    assert fault_progress(0.5, 0.5, 0.2) == 0.0
    assert fault_progress(0.55, 0.5, 0.2) == pytest.approx(0.25, rel=1e-12)
    assert fault_progress(0.6, 0.5, 0.2) == pytest.approx(0.5, rel=1e-12)
    assert fault_progress(0.7, 0.5, 0.2) == pytest.approx(1.0, rel=1e-12)
    assert fault_progress(3.0, 0.5, 0.2) == 1.0
    assert fault_progress(1e9, 0.5, 0.2) == 1.0
    assert fault_progress(1e9, math.inf, 0.0) == 0.0         # absent fault (onset +inf)


@SETTINGS
@given(t1=st.floats(0.0, 10.0), t2=st.floats(0.0, 10.0), onset=st.floats(0.0, 5.0), ramp=st.floats(0.0, 3.0))
def test_fault_progress_monotone_in_unit_interval(t1, t2, onset, ramp):
    """A fault never heals: its progress is non-decreasing in time and stays in [0, 1]."""
    lo, hi = min(t1, t2), max(t1, t2)
    p_lo, p_hi = fault_progress(lo, onset, ramp), fault_progress(hi, onset, ramp)
    assert 0.0 <= p_lo <= p_hi <= 1.0


def test_worn_backlash_eq18():
    """Eq. 18: x0* = x0 + x_w (backlash grows, preload shrinks)."""
    assert worn_backlash_m(1e-4, 5e-5) == pytest.approx(1.5e-4, rel=1e-15)
    assert worn_backlash_m(-6e-5, 5e-5) == pytest.approx(-1e-5, rel=1e-9)
    assert worn_backlash_m(0.0, 2e-5) == 2e-5


# ---------------------------------------------------------------- nut-screw and control, eqs. 1-2, Fig. 11

@SETTINGS
@given(torque=st.floats(-20.0, 20.0), omega=st.floats(-500.0, 500.0))
def test_perfect_nut_screw_conserves_power(torque, omega):
    """Eqs. 1-2: a perfect transformer of ratio 2π/p, F_s·v_s = C_m·ω_m."""
    r = M.screw_ratio_m_per_rad
    f, v = screw_force_n(torque, r), screw_velocity_m_s(omega, r)
    assert f * v == pytest.approx(torque * omega, rel=1e-12, abs=1e-12)
    assert f == pytest.approx(2 * math.pi / 2.54e-3 * torque, rel=1e-12, abs=1e-12)


def test_capacity_figures_of_the_paper():
    """Table 2-3 derived limits: C_lim·2π/p ≈ 24.74 kN of force, ω_lim·p/2π ≈ 0.1269 m/s of speed."""
    assert P.max_force_n == pytest.approx(10.0 * 2 * math.pi / 2.54e-3, rel=1e-12)
    assert 24_700 < P.max_force_n < 24_800
    assert P.max_speed_m_s == pytest.approx(314.0 * 2.54e-3 / (2 * math.pi), rel=1e-12)
    assert 0.1269 < P.max_speed_m_s < 0.1270


def test_control_laws_clip_at_their_limits():
    """Fig. 11: ω_ref = sat(K_p·e, ω_lim), C_ref = sat(K_v·(ω_ref − ω) + C_extra, C_lim)."""
    kp, kv = P.controller.position_gain_rad_s_per_m, P.controller.speed_gain_nm_s_per_rad
    assert clip(5.0, 3.0) == 3.0 and clip(-5.0, 3.0) == -3.0 and clip(1.0, 3.0) == 1.0
    assert speed_reference_rad_s(0.01, 0.0, kp, 314.0) == 314.0              # 450 rad/s wanted
    assert speed_reference_rad_s(-0.01, 0.0, kp, 314.0) == -314.0
    assert speed_reference_rad_s(0.001, 0.0, kp, 314.0) == pytest.approx(45.0, rel=1e-12)   # linear
    assert torque_reference_nm(314.0, 0.0, kv, 10.0, 0.0, False) == 10.0      # 147.6 N·m wanted
    assert torque_reference_nm(-314.0, 0.0, kv, 10.0, 0.0, False) == -10.0
    assert torque_reference_nm(10.0, 0.0, kv, 10.0, 0.0, False) == pytest.approx(4.7, rel=1e-12)
    assert torque_reference_nm(10.0, 0.0, kv, 10.0, 1.0, False) == pytest.approx(5.7, rel=1e-12)
    assert torque_reference_nm(0.0, 0.0, kv, 10.0, 30.0, True) == 10.0       # external torque, still limited
    assert torque_reference_nm(300.0, 0.0, kv, 10.0, 2.0, True) == 2.0       # cascade bypassed


def test_torque_loop_rests_at_its_reference():
    """2nd-order drive: C̈ = ω_i²·(C_ref − C) − 2ξω_i·Ċ is 0 at C = C_ref, Ċ = 0, and pulls C toward C_ref."""
    w = P.drive.current_loop_omega_rad_s
    assert torque_loop_acceleration_nm_s2(3.0, 0.0, 3.0, 0.7, w) == 0.0
    assert torque_loop_acceleration_nm_s2(0.0, 0.0, 3.0, 0.7, w) == pytest.approx(w * w * 3.0, rel=1e-12)
    assert torque_loop_acceleration_nm_s2(0.0, 10.0, 0.0, 0.7, w) == pytest.approx(-2 * 0.7 * w * 10.0,
                                                                                   rel=1e-12)


def test_stored_energies_and_stick_heating():
    """½·J·ω² + ½·M·v², the rigid transmission's ½·(J/r² + M)·v², ½·k_e·x_e² and E/C."""
    from ema_env.physics.compliance import linear_elastic_energy_j
    from ema_env.physics.energy import kinetic_energy_j, rigid_kinetic_energy_j, stick_heating_k
    assert kinetic_energy_j(0.0017, 100.0, 601.0, 0.05) == pytest.approx(0.5 * 0.0017 * 1e4 + 0.5 * 601.0 * 0.0025)
    r = M.screw_ratio_m_per_rad
    v = 0.1
    # the rigid form is the general one with ω = v/r
    assert rigid_kinetic_energy_j(0.0017, r, 601.0, v) == pytest.approx(kinetic_energy_j(0.0017, v / r, 601.0, v),
                                                                        rel=1e-12)
    assert linear_elastic_energy_j(2e-5, K) == pytest.approx(elastic_energy_j(2e-5, 0.0, K), rel=1e-12)
    assert stick_heating_k(400.0, 4000.0) == pytest.approx(0.1)


def test_rigid_transmission_accelerates_both_masses():
    """Functional level: F_m − F_L accelerates J/r² + M; the rod then transmits M·a + F_L."""
    from ema_env.physics.nut_screw import rigid_acceleration_m_s2
    mr = M.reflected_rotor_mass_kg
    a = rigid_acceleration_m_s2(20e3, 5e3, mr, 601.0)
    assert a == pytest.approx(15e3 / (mr + 601.0), rel=1e-12)
    assert rigid_acceleration_m_s2(5e3, 5e3, mr, 601.0) == 0.0


def test_friction_factor_takes_tuples_as_the_kernel_does():
    """The kernel calls eq. 15 with the table as slices of its parameter tuple: same bits as with arrays."""
    for t in (-60.0, -40.0, -13.3, 20.0, 37.5, 119.9, 150.0):
        as_tuples = temperature_friction_factor(t, tuple(T_TAB), tuple(F_TAB))
        assert as_tuples == temperature_friction_factor(t, T_TAB, F_TAB)
