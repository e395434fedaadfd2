"""The longitudinal actuators (flycas.control.actuators) against the formulas of their docstring, written out here.

The closed-loop tests compare two routes through the same actuated family (the linearisation and the nonlinear
beat), so a wrong warp of the pause or a wrong actuation phase is consistent in both; here the family's angles are
compared with the base family evaluated by hand: at the shifted parameter (angle actuators) or at the warped time
t_w = t - u b(xi) with b written out in NumPy/SciPy (the pause).
"""

import math

import casadi as ca
import numpy as np
import pytest
from numpy.polynomial import Polynomial

from flycas.control.actuators import (ActuatedKinematics, check_pause_inside, input_values, pause_limits_ms,
                                      pause_profile)
from flycas.errors import FlycasError
from flycas.kinematics_families import PaperKinematics
from flycas.params import FlyParams, ParamView

BUMP_NORM = 256.0 / 315.0  # int_{-1}^{1} (1 - r^2)^4 dr


_ANTIDERIVATIVE = (Polynomial([1.0, 0.0, -1.0]) ** 4).integ(lbnd=-1.0)  # int_{-1}^{y} (1 - r^2)^4 dr, exactly


def _F(y):
    """F(y) = int_{-1}^{y} (1 - r^2)^4 dr / (256/315), clamped to [-1, 1] (NumPy's polynomial antiderivative)."""
    return float(_ANTIDERIVATIVE(min(max(y, -1.0), 1.0))) / BUMP_NORM


def _b(xi, xi_p, w):
    """b(xi) = F((xi - xi_p)/w) - (3 xi/2 - 2 sin xi + sin(2 xi)/4) / (3 pi) (the module docstring)."""
    return _F((xi - xi_p) / w) - (1.5 * xi - 2 * math.sin(xi) + 0.25 * math.sin(2 * xi)) / (3 * math.pi)


def _db(xi, xi_p, w):
    """b'(xi) = (1 - y^2)^4 / (w 256/315) [|y| < 1] - (1 - cos xi)^2 / (3 pi), y = (xi - xi_p)/w."""
    y = (xi - xi_p) / w
    bump = (1 - y * y) ** 4 / (w * BUMP_NORM) if abs(y) < 1 else 0.0
    return bump - (1 - math.cos(xi)) ** 2 / (3 * math.pi)


def test_pause_profile_is_the_documented_bump_minus_its_compensation():
    """pause_profile against b(xi) written out, on a grid through and around a bump (1e-14: both are exact to
    round-off); b vanishes at both ends of the beat, and across the bump it rises by 1 less the compensation."""
    xi_p, w = 2.0, 0.6
    f = ca.Function("b", [x := ca.SX.sym("x")], [pause_profile(x, xi_p, w)])
    across = xi_p + w * np.array([-1.0, -0.7, -0.2, 0.0, 0.3, 0.9, 1.0])
    grid = np.concatenate([np.linspace(0, 2 * math.pi, 41), across])
    got = np.array([float(f(x)) for x in grid])
    want = np.array([_b(x, xi_p, w) for x in grid])
    assert np.max(np.abs(got - want)) < 1e-14
    assert abs(float(f(0.0))) < 1e-15 and abs(float(f(2 * math.pi))) < 1e-15
    # b' and b'' vanish at both ends too (C^2 across beats), by AD
    d1 = ca.Function("d1", [x], [ca.jacobian(pause_profile(x, xi_p, w), x)])
    d2 = ca.Function("d2", [x], [ca.jacobian(ca.jacobian(pause_profile(x, xi_p, w), x), x)])
    for end in (0.0, 2 * math.pi):
        assert abs(float(d1(end))) < 1e-15 and abs(float(d2(end))) < 1e-14
    assert abs(float(d1(1.3)) - _db(1.3, xi_p, w)) < 1e-14


@pytest.mark.parametrize("actuator, field, unit", [("stroke_mean", "stroke_mean_deg", "deg"),
                                                    ("wing_pitch_mean", "wing_pitch_mean_deg", "deg"),
                                                    ("stroke_amplitude", "stroke_amplitude_deg", "deg")])
def test_angle_actuator_is_the_base_family_at_the_shifted_field(actuator, field, unit):
    """At beat progress s = f t - tau_a (tau_a = 0.3, so a wrong sign of tau_a shows) the actuated angles are the base
    family's at the field shifted by u(s) = u_prev + (u_cur - u_prev) s^3 (10 - 15 s + 6 s^2) (to round-off)."""
    base, fam = PaperKinematics(), ActuatedKinematics(actuator=actuator)
    params = FlyParams()
    f_per_ms = params.get("frequency_hz") * 1e-3
    u_prev, u_cur, tau_a = 0.05, -0.12, 0.3
    p = np.concatenate([params.to_vector(), input_values(u_prev, u_cur, tau_a)])
    for s in (0.0, 0.25, 0.5, 0.8, 1.0):
        t = (s + tau_a) / f_per_ms
        u = u_prev + (u_cur - u_prev) * s ** 3 * (10 - 15 * s + 6 * s ** 2)
        shifted = params.with_values(**{field: params.get(field) + math.degrees(u)})
        got = np.array([float(a) for a in fam.angles(t, ParamView(ca.DM(p)))])
        want = np.array([float(a) for a in base.angles(t, ParamView(ca.DM(shifted.to_vector())))])
        assert np.max(np.abs(got - want)) < 1e-12, (s, got, want)


@pytest.mark.parametrize("tau_a, x_p_deg", [(0.3, 200.0), (0.75, 90.0)])
def test_pause_is_the_base_family_at_the_warped_time(tau_a, x_p_deg):
    """The pause: the angles at t are the base family's at t_w = t - u(t) b(2 pi s), xi_p = x_p - 2 pi tau_a (mod 2 pi),
    b written out (1e-12 rad).  A positive u makes the wing lag: after the bump t_w < t.  The second case's pause
    centre (90 deg, beat starting at 270 deg) lies in the next wing cycle's phase: xi_p = 180 deg."""
    base, fam = PaperKinematics(), ActuatedKinematics(actuator="pause")
    params = FlyParams()
    f_per_ms = params.get("frequency_hz") * 1e-3
    u_prev, u_cur, x_p, w = 0.2, 0.35, math.radians(x_p_deg), math.radians(25.0)
    xi_p = (x_p - 2 * math.pi * tau_a) % (2 * math.pi)
    p = ParamView(ca.DM(np.concatenate([params.to_vector(), input_values(u_prev, u_cur, tau_a, x_p, w)])))
    pb = ParamView(ca.DM(params.to_vector()))
    lags = []
    for s in (0.05, 0.3, 0.5, (xi_p - 0.5 * w) / (2 * math.pi), xi_p / (2 * math.pi), (xi_p + w) / (2 * math.pi), 0.97):
        t = (s + tau_a) / f_per_ms
        u = u_prev + (u_cur - u_prev) * s ** 3 * (10 - 15 * s + 6 * s ** 2)
        tw = t - u * _b(2 * math.pi * s, xi_p, w)
        got = np.array([float(a) for a in fam.angles(t, p)])
        want = np.array([float(a) for a in base.angles(tw, pb)])
        assert np.max(np.abs(got - want)) < 1e-12, (s, got, want)
        lags.append(t - tw)
    # right after the bump the wing has lost time (the compensation gives it back later)
    assert lags[5] > 0


def test_pause_limits_are_where_the_warped_time_stops_being_monotonic():
    """dt_w/dt = 1 - u 2 pi f b'(xi) > 0 on the whole beat for u inside pause_limits_ms and not beyond: the lower end is
    exact (b' = -4/(3 pi) at xi = pi, outside a bump narrower than the half beat); the upper end is the bump's peak
    slope, exact up to the compensation's slope at xi_p, (1 - cos xi_p)^2/(3 pi) / (1/(w 256/315)) = 8e-4 at
    xi_p = w = 30 deg -- so 0.2 % beyond it the wing runs backwards.  Both checked on a fine grid of b' written out."""
    freq_hz, w = 250.0, math.radians(30.0)
    lo, hi = pause_limits_ms(freq_hz, w)
    two_pi_f = 2 * math.pi * freq_hz * 1e-3
    assert lo == pytest.approx(-3 * math.pi / (4 * two_pi_f), rel=1e-15)
    assert hi == pytest.approx(w * BUMP_NORM / two_pi_f, rel=1e-15)
    xi_p = w
    grid = np.concatenate([np.linspace(0, 2 * math.pi, 20001), [xi_p, math.pi]])
    slope = np.array([_db(x, xi_p, w) for x in grid])

    def min_rate(u):
        return float(np.min(1 - u * two_pi_f * slope))

    assert min_rate(0.999 * lo) > 0 and min_rate(1.001 * lo) < 0
    assert min_rate(0.999 * hi) > 0 and min_rate(1.002 * hi) < 0
    # the limits scale as 1/f; the upper one as the half-width
    lo2, hi2 = pause_limits_ms(2 * freq_hz, w / 2)
    assert (lo2, hi2) == pytest.approx((lo / 2, hi / 4), rel=1e-15)


def test_pause_inside_the_beat_boundaries_and_messages():
    """The half-width's range is (0, 90] deg; the bump must satisfy w <= xi_p <= 2 pi - w with xi_p = x_p - 2 pi tau_a
    (mod 2 pi): both ends accepted exactly, a hair beyond refused with the remedy named."""
    w = math.radians(30.0)
    for hw in (math.pi / 2, math.radians(80.0), 1e-6):
        check_pause_inside(math.pi, hw, 0.0)
    for hw, shown in ((0.0, "0 deg"), (-0.1, "-5.72958 deg"), (math.radians(91.0), "91 deg"), (math.pi, "180 deg")):
        with pytest.raises(FlycasError) as err:
            check_pause_inside(math.pi, hw, 0.0)
        assert str(err.value) == f"pause half-width {shown}: expected (0, 90] deg"
    check_pause_inside(w, w, 0.0)
    check_pause_inside(2 * math.pi - w, w, 0.0)
    check_pause_inside(math.radians(130.0), w, 0.25)  # xi_p = 130 - 90 = 40 deg
    # the last: xi_p = 100 - 90 = 10 deg
    for x_p, tau_a in ((w * (1 - 1e-12), 0.0), (2 * math.pi - w * (1 - 1e-12), 0.0), (math.radians(100.0), 0.25)):
        with pytest.raises(FlycasError) as err:
            check_pause_inside(x_p, w, tau_a)
        msg = str(err.value)
        assert f"centre {math.degrees(x_p):g} deg, half-width 30 deg" in msg
        assert f"straddles the actuation phase {360 * tau_a:g} deg" in msg
        assert msg.endswith("map start: move controller_pause_phase_deg, controller_sensing_phase_deg or the latency")


def test_actuated_family_refuses_a_second_actuator_and_unknown_names():
    """The base family is taken in any of kinematics_from's forms (a name, a dict) and stored as the family object;
    an actuated family cannot be actuated again; unknown actuators are refused with the list of known ones."""
    for spec in ("paper", {"family": "paper"}, None):
        assert ActuatedKinematics(base=spec).base == PaperKinematics()
    fam = ActuatedKinematics(actuator="pause")
    assert fam.coefficient_names() == tuple(PaperKinematics().coefficient_names()) + (
        "actuator_previous", "actuator_current", "actuation_phase", "pause_phase", "pause_half_width")
    assert fam.orders == PaperKinematics().orders
    with pytest.raises(FlycasError, match="^an actuated kinematics family cannot be actuated again$"):
        ActuatedKinematics(base=fam)
    with pytest.raises(FlycasError) as err:
        ActuatedKinematics(actuator="stroke_offset")
    assert str(err.value) == ("actuator 'stroke_offset': expected one of stroke_mean, wing_pitch_mean, "
                              "stroke_amplitude, pause")
