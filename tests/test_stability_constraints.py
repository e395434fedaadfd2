"""The smooth stability conditions (flycas.periodic.stability_constraints) are equivalent to max|mu| < rho, each
way out of the stability set has one condition that vanishes linearly, and a design NLP constrained by them lands on
an analytically known stability boundary."""

import math

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.periodic import Collocation, PeriodicODE
from flycas.periodic.design_nlp import optimize_periodic
from flycas.periodic.stability_constraints import (characteristic_coefficients, condition_names, inside_circle,
                                                   stability_margins)

BAND = 1e-9  # the acceptance band around rho: matrices within it are not classified


def _random_matrices(n, count, rng):
    """``count`` random n x n matrices with spectral radius rho (1 +- delta): half generic (delta up to 0.5), half
    near the circle (|delta| in [1.05e-9, 1e-6]), a third of them badly scaled (a diagonal similarity spanning
    three decades); rho random in [0.5, 1]."""
    out = []
    for k in range(count):
        A = rng.standard_normal((n, n))
        if k % 3 == 0:
            d = 10 ** rng.uniform(-1.5, 1.5, n)
            A = A * d / d[:, None]
        rho = rng.uniform(0.5, 1.0)
        delta = (rng.uniform(-0.5, 0.5) if k % 2 else 10 ** rng.uniform(math.log10(1.05 * BAND), -6)
                 * rng.choice([-1.0, 1.0]))
        A = A / np.max(np.abs(np.linalg.eigvals(A))) * rho * (1 + delta)
        out.append((A, rho))
    return out


@pytest.mark.parametrize("n", [4, 9])
def test_conditions_hold_exactly_inside_the_circle_on_random_matrices(n):
    rng = np.random.default_rng(n)
    checked = 0
    for A, rho in _random_matrices(n, 200, rng):
        sr = np.max(np.abs(np.linalg.eigvals(A)))
        if abs(sr - rho) <= BAND * rho:
            continue
        checked += 1
        assert inside_circle(A, rho) == (sr < rho), (sr / rho - 1, stability_margins(A, rho))
    assert checked >= 190
    # and the near-boundary half really was near: within 1e-6 of rho on both sides
    near = [(A, r) for A, r in _random_matrices(n, 200, np.random.default_rng(n))[::2]]
    gaps = np.array([np.max(np.abs(np.linalg.eigvals(A))) / r - 1 for A, r in near])
    assert np.max(np.abs(gaps)) <= 1.01e-6 and np.sum(gaps > 0) >= 30 and np.sum(gaps < 0) >= 30


def test_conditions_on_larger_matrices_of_the_3d_closed_loops():
    rng = np.random.default_rng(12)
    for A, rho in _random_matrices(12, 60, rng):
        sr = np.max(np.abs(np.linalg.eigvals(A)))
        if abs(sr - rho) > BAND * rho:
            assert inside_circle(A, rho) == (sr < rho)


def _blocks(*blocks):
    n = sum(b.shape[0] for b in blocks)
    M = np.zeros((n, n))
    k = 0
    for b in blocks:
        M[k:k + b.shape[0], k:k + b.shape[0]] = b
        k += b.shape[0]
    Q = np.linalg.qr(np.random.default_rng(3).standard_normal((n, n)))[0]
    return Q @ M @ Q.T


def _rot(r, theta):
    return r * np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


@pytest.mark.parametrize("way, index", [("+rho", 4), ("-rho", 0), ("pair", 6)])
def test_each_way_out_has_one_condition_vanishing_linearly(way, index):
    """A real multiplier through +rho zeroes the constant coefficient (n = 4: a_0 ... a_4, Delta_3: a_4), through
    -rho the leading one a_0, a complex pair through |mu| = rho the minor Delta_(n-1) (n = 5: a_0 ... a_5, Delta_4,
    Delta_2: Delta_4) -- each linearly (g(eps) / eps constant), the others staying positive:
    an active constraint with a non-zero gradient (IPOPT's constraint qualification)."""
    rho = 0.9

    def A(eps):
        crit = {"+rho": np.array([[rho * (1 + eps)]]), "-rho": np.array([[-rho * (1 + eps)]]),
                "pair": _rot(rho * (1 + eps), 0.7)}[way]
        return _blocks(crit, np.array([[0.3]]), _rot(0.5, 2.0))

    ratios = []
    for eps in (1e-4, 1e-5, 1e-6):
        gp, gm = stability_margins(A(eps), rho), stability_margins(A(-eps), rho)
        assert gp[index] < 0 < gm[index]
        others = [i for i in range(len(gp)) if i != index % len(gp)]
        assert np.all(gm[others] > 1e-3) and np.all(gp[others] > 1e-3)
        ratios.append(gm[index] / eps)
    assert abs(ratios[2] / ratios[0] - 1) < 1e-3  # linear: O(eps) relative curvature


def test_deflation_removes_the_trivial_multiplier():
    rng = np.random.default_rng(5)
    for _ in range(50):
        others = rng.uniform(-0.95, 0.95, 3) * rng.choice([0.5, 1.2], 3)
        A = _blocks(np.array([[1.0]]), np.diag(others))
        inside = bool(np.max(np.abs(others)) < 0.9)
        assert inside_circle(A, 0.9, deflate=1.0) == inside
        assert not inside_circle(A, 0.9)  # the trivial multiplier itself is outside 0.9
    assert len(stability_margins(A, 0.9, deflate=1.0)) == 5  # degree 3: a_0 ... a_3, Delta_2


def test_characteristic_coefficients_and_names():
    A = np.random.default_rng(1).standard_normal((5, 5))
    c = [float(v) for v in characteristic_coefficients(ca.DM(A))]
    assert np.allclose(c[::-1], np.poly(A), rtol=0, atol=1e-12)
    assert condition_names(5) == ["a_0 (z = -rho)", "a_1", "a_2", "a_3", "a_4", "a_5 (z = +rho)",
                                  "Delta_4 (pair on |z| = rho)", "Delta_2"]


def test_bad_input_raises():
    with pytest.raises(FlycasError, match="square"):
        stability_margins(np.zeros((2, 3)))
    with pytest.raises(FlycasError, match="rho"):
        stability_margins(np.eye(2), rho=-1.0)


def test_the_fly_monodromies_across_the_neimark_sacker_point():
    """On the fly's orbits at 70 deg, h = 1 ... 4 mm (the Neimark-Sacker point is at 2.5515 mm), the conditions
    decide max|mu| <= rho exactly as the periodic-Schur multipliers do, for rho = 1 and rho = max|mu| -+ 2e-9."""
    from flycas.orbit import MultipleShooting, Newton, PeriodicProblem, solve_orbit
    from flycas.params import FlyParams

    prev = None
    stable = []
    for h in (1.0, 2.0, 3.0, 4.0):
        o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(hinge_height_mm=h)), MultipleShooting(20, 8),
                        Newton(), guess=prev, check=False)
        assert o.success, o.message
        prev = o
        M, sr = o.solution.monodromy, o.max_abs_multiplier
        stable.append(inside_circle(M, 1.0))
        assert inside_circle(M, 1.0) == (sr < 1.0)
        assert inside_circle(M, sr * (1 + 2e-9)) and not inside_circle(M, sr * (1 - 2e-9))
    assert stable == [False, False, True, True]


def forced_oscillator() -> PeriodicODE:
    """x'' + 2 zeta w0 x' + w0^2 x = cos t: multipliers exp(2 pi (-zeta w0 +- i w0 sqrt(1 - zeta^2)))."""
    x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p", 2)
    zeta, w0 = p[0], p[1]
    f = ca.Function("oscillator", [x, t, p], [ca.vertcat(x[1], -2 * zeta * w0 * x[1] - w0 ** 2 * x[0] + ca.cos(t))])
    g = ca.Function("square", [x, t, p], [x[0] ** 2])
    return PeriodicODE.forced(f, 2 * math.pi, ["x", "v"], ["zeta", "omega0"], averages=g, average_names=["mean_x2"])


def test_stability_constrained_optimum_lies_on_the_analytic_boundary():
    """max mean x^2 (resonance wants little damping) s.t. max|mu| <= rho: the response 1/((w0^2 - 1)^2 +
    4 (zeta w0)^2) at fixed zeta w0 peaks at w0 = 1, and |mu| = exp(-2 pi zeta w0) <= rho bounds zeta w0 below by
    c* = -ln(rho)/(2 pi): the optimum is (zeta, w0) = (c*, 1) on the boundary."""
    rho = 0.5
    c_star = -math.log(rho) / (2 * math.pi)
    r = optimize_periodic(forced_oscillator(), {"zeta": 0.3, "omega0": 0.8}, ["zeta", "omega0"],
                          {"zeta": (0.01, 0.9), "omega0": (0.5, 2.0)}, "mean_x2", radius=rho,
                          transcription=Collocation(20, 4))
    assert r.success and r.active, r.message
    zeta, w0 = r.design["zeta"], r.design["omega0"]
    assert abs(zeta * w0 - c_star) <= 1e-8 * c_star
    assert abs(w0 - 1.0) <= 1e-8
    assert abs(r.spectral_radius - rho) <= 1e-8
    assert abs(r.objective_value - 1 / (8 * c_star ** 2)) <= 1e-8 * r.objective_value
    # the smallest radius reachable in the box is at its corner of most damping
    m = optimize_periodic(forced_oscillator(), {"zeta": 0.3, "omega0": 0.8}, ["zeta", "omega0"],
                          {"zeta": (0.01, 0.9), "omega0": (0.5, 2.0)}, minimize_radius=True,
                          transcription=Collocation(20, 4))
    assert m.success, m.message
    exact = math.exp(-2 * math.pi * 0.9 * 2.0)
    assert abs(m.spectral_radius - exact) <= 1e-6 * exact and abs(m.radius - m.spectral_radius) <= 1e-8


def test_autonomous_orbit_constrained_by_its_nontrivial_multiplier():
    """The Hopf normal form r' = mu r + r^3 - r^5 (period 1): on the outer cycle r^2 = R(mu) = (1 + sqrt(1 + 4 mu))/2
    the nontrivial multiplier exp(mu + 3 R - 5 R^2) grows as mu falls towards the fold at -1/4.  The smallest mean r^2
    with that multiplier <= rho is where it equals rho -- the trivial multiplier (1, outside rho) deflated by the
    NLP's extra unknown lambda with det(lambda I - M) = 0."""
    from scipy.optimize import brentq

    from flycas.periodic import Newton, solve_periodic

    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    r2 = x[0] ** 2 + x[1] ** 2
    g = p + r2 - r2 ** 2
    om = 2 * math.pi
    f = ca.Function("hopf", [x, p], [ca.vertcat(g * x[0] - om * x[1], om * x[0] + g * x[1])])
    ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu"], averages=ca.Function("r2", [x, p], [r2]),
                                 average_names=["mean_r2"])
    t = 2 * np.pi * np.arange(64) / 64
    R0 = (1 + math.sqrt(1 + 4 * 0.5)) / 2
    start = solve_periodic(ode, {"mu": 0.5}, guess=np.c_[math.sqrt(R0) * np.cos(t), math.sqrt(R0) * np.sin(t)],
                           period=1.0, transcription=Collocation(20, 4), solver=Newton(), backend="vm")
    rho = 0.2

    def log_mu2(mu):
        R = (1 + math.sqrt(1 + 4 * mu)) / 2
        return mu + 3 * R - 5 * R * R - math.log(rho)
    mu_star = brentq(log_mu2, -0.2, 0.5, xtol=1e-15)
    r = optimize_periodic(ode, {"mu": 0.5}, ["mu"], {"mu": (-0.2, 1.0)}, "mean_r2", sense="min", radius=rho,
                          guess=start, transcription=Collocation(20, 4))
    assert r.success and r.active, r.message
    assert abs(r.design["mu"] - mu_star) <= 1e-8
    assert abs(r.solution.nontrivial_multipliers[0] - rho) <= 1e-8
    assert abs(r.solution.multipliers[r.solution.trivial_index] - 1.0) <= 1e-8
