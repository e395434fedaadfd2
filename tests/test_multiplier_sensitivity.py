"""Exact multiplier gradients (flycas.periodic.multiplier_sensitivity) against closed forms and central differences
of re-solved orbits; complex pairs and near-multiple multipliers."""

import math

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.periodic import Collocation, MultipleShooting, Newton, PeriodicODE, solve_periodic
from flycas.periodic.multiplier_sensitivity import multiplier_sensitivities

from .test_continuation import circle, hopf_ode


def _hopf(tr, mu=0.3, nu=1.0):
    R = (nu + math.sqrt(nu * nu + 4 * mu)) / 2
    sol = solve_periodic(hopf_ode(), {"mu": mu, "nu": nu}, guess=1.02 * circle(math.sqrt(R)), period=1.05,
                         transcription=tr, solver=Newton(), backend="vm")
    assert sol.success, sol.message
    return sol, R


def test_hopf_normal_form_gradients_are_the_closed_form():
    """r' = mu r + nu r^3 - r^5 (period 1): the outer cycle r^2 = R = (nu + sqrt(nu^2 + 4 mu))/2 has the nontrivial
    multiplier exp(mu + 3 nu R - 5 R^2); its derivatives follow from dR/dmu = 1/sqrt(nu^2 + 4 mu) and
    dR/dnu = (1 + nu/sqrt(nu^2 + 4 mu))/2.  Collocation (order 8) makes the discrete multiplier exact to 1e-11."""
    mu, nu = 0.3, 1.0
    sol, R = _hopf(Collocation(20, 4), mu, nu)
    s = multiplier_sensitivities(sol, ["mu", "nu"])
    q = math.sqrt(nu * nu + 4 * mu)
    m2 = math.exp(mu + 3 * nu * R - 5 * R * R)
    exact = np.array([m2 * (1 + (3 * nu - 10 * R) / q), m2 * (3 * R + (3 * nu - 10 * R) * (1 + nu / q) / 2)])
    i = 1 - sol.trivial_index
    assert np.max(np.abs(s.dmu[i] - exact) / np.abs(exact)) <= 1e-8
    assert np.all(s.dmu[i].imag == 0) and np.allclose(s.dabs[i], exact, rtol=1e-8)
    # the trivial multiplier stays at 1, the period at 2 pi / omega = 1
    assert np.max(np.abs(s.dmu[sol.trivial_index])) <= 1e-10 and np.max(np.abs(s.dperiod)) <= 1e-10
    assert not s.clusters and not s.messages


def _central(solve, d):
    """(f(+d) - f(-d)) / 2d and its Richardson partner from +-2d (truncation error estimate)."""
    f = {k: solve(k * d) for k in (-2, -1, 1, 2)}
    d1 = (f[1] - f[-1]) / (2 * d)
    d2 = (f[2] - f[-2]) / (4 * d)
    return (4 * d1 - d2) / 3, np.abs(d2 - d1)


def test_hopf_gradients_match_central_differences_on_shooting():
    tr = MultipleShooting(20, 10)
    sol, _ = _hopf(tr)
    s = multiplier_sensitivities(sol, ["mu", "nu"])
    i = 1 - sol.trivial_index
    for j, name in enumerate(("mu", "nu")):
        def solve(dv):
            p = dict(sol.params)
            p[name] += dv
            r = solve_periodic(hopf_ode(), p, guess=sol, transcription=tr, solver=Newton(), backend="vm")
            assert r.success
            return r.nontrivial_multipliers[0]
        fd, _ = _central(solve, 1e-3)
        assert abs(s.dmu[i, j] - fd) <= 1e-6 * abs(fd), (name, s.dmu[i, j], fd)


FLY_CASES = {
    "ascent": dict(stroke_amplitude_deg=75.0, free=(), params=("hinge_height", "stroke_amplitude", "wing_mass")),
    "hover": dict(stroke_amplitude_deg=70.0, free=("stroke_amplitude_deg",), params=("hinge_height", "wing_mass")),
    # hover trimmed by the wing-beat frequency: the stroke amplitude is then a parameter, and the period T = 1/f
    # moves with every parameter (the forced ODE's period derivative through a free parameter)
    "hover_frequency": dict(stroke_amplitude_deg=72.0, free=("frequency_hz",),
                            params=("hinge_height", "stroke_amplitude", "wing_mass")),
}


@pytest.fixture(scope="module", params=sorted(FLY_CASES))
def fly_case(request):
    from flycas.orbit import Condition, PeriodicProblem, solve_orbit
    from flycas.params import FlyParams

    c = FLY_CASES[request.param]
    prob = PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=c["stroke_amplitude_deg"]),
                           free=c["free"], conditions=tuple(Condition("mean_vz", 0.0) for _ in c["free"]))
    o = solve_orbit(prob, MultipleShooting(12, 6), Newton(), check=False)
    assert o.success, o.message
    return request.param, o, c["params"]


def test_fly_gradients_match_central_differences_of_re_solved_orbits(fly_case):
    """d mu_i / d p and d|mu_i| / d p for h, stroke amplitude and wing mass (hover: the trimmed amplitude moves with
    them) against central differences of orbits re-solved by Newton at p -+ d, -+ 2d (d = 2e-4 of the value;
    Richardson-extrapolated): within 1e-6 of the largest |d mu|."""
    name, o, params = fly_case
    sol = o.solution
    s = multiplier_sensitivities(sol, params)
    for j, par in enumerate(params):
        k = sol.ode.param_names.index(par)
        v = sol.param_vector[k]

        def solve(dv):
            pv = sol.param_vector.copy()
            pv[k] = v + dv
            r = solve_periodic(sol.ode, pv, guess=sol, transcription=sol.transcription, solver=Newton(),
                               free=sol.free, conditions=sol.conditions, backend=sol.backend)
            assert r.success, r.message
            return r.multipliers  # sorted by modulus; no crossing within the steps
        cache = {}

        def solve_once(dv):
            if dv not in cache:
                cache[dv] = solve(dv)
            return cache[dv]
        fd, trunc = _central(solve_once, 2e-4 * abs(v))
        fd_abs, _ = _central(lambda dv: np.abs(solve_once(dv)), 2e-4 * abs(v))
        scale = np.max(np.abs(s.dmu[:, j]))
        # the step: small, because the frequency-trimmed hover is strongly curved in the stroke amplitude (plain
        # central differences: 5.7e-5 relative at d = 1e-3, 1.4e-7 at 1e-4), and the re-solves (Newton to 1e-12)
        # agree far better than the difference needs; |D(d) - D(2d)| shows the O(d^2) term is small
        assert np.max(trunc) <= 1e-4 * scale
        assert np.max(np.abs(s.dmu[:, j] - fd)) <= 1e-6 * scale, (name, par, s.dmu[:, j], fd)
        assert np.max(np.abs(s.dabs[:, j] - fd_abs)) <= 1e-6 * scale, (name, par, s.dabs[:, j], fd_abs)
        # the complex pair: conjugate derivatives, one d|mu| for both
        pair = [i for i in range(4) if abs(sol.multipliers[i].imag) > 0]
        if pair:
            a, b = pair
            assert abs(s.dmu[a, j] - np.conj(s.dmu[b, j])) <= 1e-12 * scale
            assert s.dabs[a, j] == pytest.approx(s.dabs[b, j], rel=1e-12)
    # the spectral radius is the pair's modulus: its derivative is the pair's d|mu|
    lead = int(np.argmax(np.abs(sol.multipliers)))
    assert np.allclose(s.dmax_abs, s.dabs[lead])


def test_fly_gradients_in_user_units(fly_case):
    from flycas.stability_design import orbit_multiplier_sensitivities

    name, o, params = fly_case
    internal = multiplier_sensitivities(o.solution, ("hinge_height", "wing_mass"))
    user = orbit_multiplier_sensitivities(o, ("hinge_height_mm", "wing_mass_mg"))
    assert np.allclose(user.dmu, internal.dmu, rtol=1e-14)  # mm and mg are the internal units
    if name == "ascent":
        deg = orbit_multiplier_sensitivities(o, ("stroke_amplitude_deg",))
        rad = multiplier_sensitivities(o.solution, ("stroke_amplitude",))
        assert np.allclose(deg.dmu[:, 0], rad.dmu[:, 0] * math.pi / 180, rtol=1e-12)
    elif name == "hover":
        assert "stroke_amplitude_deg" in user.dfree  # the trim moves: deg per mm, deg per mg
        assert np.allclose(user.dfree["stroke_amplitude_deg"],
                           internal.dfree["stroke_amplitude"] * 180 / math.pi, rtol=1e-12)
    else:  # frequency [Hz] per mm: the internal unit is 1/ms = 1000 Hz
        assert np.allclose(user.dfree["frequency_hz"], internal.dfree["frequency"] * 1e3, rtol=1e-12)
        assert np.all(np.abs(user.dperiod) > 0)  # T = 1/f moves with the trim


def _double_decay(gap: float) -> PeriodicODE:
    """x1' = -a x1 + cos t, x2' = -(a + gap) x2 + sin t: multipliers exp(-2 pi a), exp(-2 pi (a + gap))."""
    x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("a")
    f = ca.Function("decay", [x, t, p], [ca.vertcat(-p * x[0] + ca.cos(t), -(p + gap) * x[1] + ca.sin(t))])
    return PeriodicODE.forced(f, 2 * math.pi, ["x1", "x2"], ["a"])


@pytest.mark.parametrize("gap", [0.0, 1e-9])
def test_near_multiple_multipliers_are_reported_not_differentiated(gap):
    ode = _double_decay(gap)
    sol = solve_periodic(ode, {"a": 0.1}, transcription=Collocation(10, 4), solver=Newton(), backend="vm")
    s = multiplier_sensitivities(sol, ["a"])
    assert s.clusters == ((0, 1),)
    assert np.all(np.isnan(s.dmu)) and np.all(np.isnan(s.dmax_abs))
    assert any("cluster" in m for m in s.messages)
    # the cluster's mean is differentiable: d/da of (e^{-2 pi a} + e^{-2 pi (a + gap)})/2
    exact = -2 * math.pi * (math.exp(-2 * math.pi * 0.1) + math.exp(-2 * math.pi * (0.1 + gap))) / 2
    assert abs(s.cluster_dmean[(0, 1)][0] - exact) <= 1e-9 * abs(exact)
    # well separated: individual derivatives again, -2 pi e^{-2 pi a} each
    s2 = multiplier_sensitivities(solve_periodic(_double_decay(0.05), {"a": 0.1}, transcription=Collocation(10, 4),
                                                 solver=Newton(), backend="vm"), ["a"])
    assert not s2.clusters and np.all(np.isfinite(s2.dmu))
    assert np.allclose(np.sort(s2.dmu[:, 0].real), np.sort([-2 * math.pi * math.exp(-2 * math.pi * 0.1),
                                                             -2 * math.pi * math.exp(-2 * math.pi * 0.15)]),
                       rtol=1e-9)


def test_bad_input_raises():
    sol, _ = _hopf(Collocation(10, 4))
    with pytest.raises(FlycasError, match="unknown parameter"):
        multiplier_sensitivities(sol, ["lambda"])
    with pytest.raises(FlycasError, match="at least one"):
        multiplier_sensitivities(sol, [])
