"""Equilibria, their continuation and bifurcations, and the cycles born at Hopf points, against exact values and
independent SciPy computations.

Lorenz (subcritical Hopf at rho_H = sigma (sigma + beta + 3) / (sigma - beta - 1); unstable cycles whose periods a
SciPy shooting method reproduces), the Brusselator (supercritical Hopf at b = 1 + a^2; the stable cycle's period
from a simulation), AUTO's 16-state finite-difference Brusselator (the Hopf point from the compact scheme's exact
eigenvalues), folds, a branch point and a neutral saddle with exact locations, the first Lyapunov coefficient
against the Hopf normal form, the planar formula of Guckenheimer & Holmes and the amplitudes of computed cycles.
"""

import math
import pickle

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import root

from flycas.errors import FlycasError
from flycas.periodic import (Collocation, ContinuationOptions, Equilibrium, EquilibriumBranch, HopfPoint,
                             PeriodicODE, continue_equilibria, cycle_from_hopf, cycles_from_hopf, locate_fold,
                             locate_hopf, locate_hopf_from_orbit, solve_equilibrium, solve_periodic)
from flycas.periodic.examples import brusselator, brusselator_fd, brusselator_fd_hopf, lorenz
from flycas.periodic.hopf import bialternate, bialternate_test

BACKEND = "vm"
SIGMA, BETA = 10.0, 8.0 / 3.0
RHO_H = SIGMA * (SIGMA + BETA + 3) / (SIGMA - BETA - 1)


def _ode(name, fn, n_x, names, params, **kw):
    x, p = ca.SX.sym("x", n_x), ca.SX.sym("p", len(params))
    return PeriodicODE.autonomous(ca.Function(name, [x, p], [fn(x, p)]), names, params, **kw)


# --- test functions and the normal form ---------------------------------------------------------------------
def test_bialternate_determinant_is_the_product_of_eigenvalue_sums():
    A = np.random.default_rng(7).normal(size=(5, 5))
    lam = np.linalg.eigvals(A)
    sign, log = bialternate_test(lam)
    det = np.linalg.det(bialternate(A))
    assert bialternate(A).shape == (10, 10)
    assert sign * math.exp(log) == pytest.approx(det, rel=1e-11)
    i, j = np.triu_indices(5, 1)
    got = np.linalg.eigvals(bialternate(A))
    assert max(np.min(np.abs(got - want)) for want in lam[i] + lam[j]) <= 1e-10


def _hopf_normal_form():
    """x' = mu x - w y + s x r^2, y' = w x + mu y + s y r^2: in z with x = 2 Re(z q), q = (1, -i)/sqrt 2 (so
    <q, q> = 1), z' = (mu + i w) z + 2 s |z|^2 z: c1 = 2 s, l1 = 2 s / w, d mu/d mu = 1."""
    def f(x, p):
        r2 = x[0] ** 2 + x[1] ** 2
        return ca.vertcat(p[0] * x[0] - p[1] * x[1] + p[2] * x[0] * r2, p[1] * x[0] + p[0] * x[1] + p[2] * x[1] * r2)
    return _ode("hopf_nf", f, 2, ["x", "y"], ["mu", "w", "s"])


@pytest.mark.parametrize("s, w", [(-1.0, 1.0), (0.7, 2.5)])
def test_first_lyapunov_coefficient_of_the_hopf_normal_form(s, w):
    ode = _hopf_normal_form()
    hp = locate_hopf(ode, {"mu": 0.1, "w": w, "s": s}, "mu", [0.01, -0.02])
    assert hp.success, hp.message
    assert abs(hp.value) <= 1e-12
    assert hp.omega == pytest.approx(w, rel=1e-12)
    assert hp.l1 == pytest.approx(2 * s / w, rel=1e-10)
    assert hp.alpha_prime == pytest.approx(1.0, rel=1e-10)
    assert hp.criticality == ("supercritical" if s < 0 else "subcritical")
    assert abs(np.vdot(hp.p, hp.q) - 1) <= 1e-12 and abs(np.vdot(hp.q, hp.q) - 1) <= 1e-12


def _planar_lyapunov(ode, x, p, omega, q, H, T3):
    """Guckenheimer & Holmes (3.4.11) in the coordinates (u, v) = T^-1 (x - x*), T = 2 [Re q, -Im q], where the
    Jacobian is [[0, -w], [w, 0]] and x - x* = 2 Re((u + i v) q): z = u + i v, so l1 = a_GH / w.  H, T3: the second
    and third derivative tensors of f, written out by hand (no CasADi)."""
    T = 2 * np.column_stack([q.real, -q.imag])
    Ti = np.linalg.inv(T)
    F2, G2 = np.einsum("km,mab,ai,bj->kij", Ti, H, T, T)
    F3, G3 = np.einsum("km,mabc,ai,bj,cl->kijl", Ti, T3, T, T, T)
    a = ((F3[0, 0, 0] + F3[0, 1, 1] + G3[0, 0, 1] + G3[1, 1, 1]) / 16
         + (F2[0, 1] * (F2[0, 0] + F2[1, 1]) - G2[0, 1] * (G2[0, 0] + G2[1, 1]) - F2[0, 0] * G2[0, 0]
            + F2[1, 1] * G2[1, 1]) / (16 * omega))
    return a / omega


@pytest.mark.parametrize("a", [1.0, 2.0])
def test_brusselator_first_lyapunov_coefficient_against_the_planar_formula(a):
    ode = brusselator()
    hp = locate_hopf(ode, {"a": a, "b": 1.0 + a * a + 0.05}, "b", [a, (1 + a * a) / a])
    assert hp.success, hp.message
    assert abs(hp.value - (1 + a * a)) <= 1e-10
    assert hp.omega == pytest.approx(a, rel=1e-12)
    u, v = hp.x
    H = np.zeros((2, 2, 2))
    H[0] = [[2 * v, 2 * u], [2 * u, 0.0]]      # f1 = a - (b + 1) u + u^2 v
    H[1] = -H[0]                               # f2 = b u - u^2 v
    T3 = np.zeros((2, 2, 2, 2))
    for idx in [(0, 0, 1), (0, 1, 0), (1, 0, 0)]:
        T3[(0,) + idx] = 2.0
    T3[1] = -T3[0]
    want = _planar_lyapunov(ode, hp.x, hp.param_vector, hp.omega, hp.q, H, T3)
    assert hp.l1 == pytest.approx(want, rel=1e-10)
    assert hp.l1 < 0 and hp.criticality == "supercritical"


# --- equilibria ---------------------------------------------------------------------------------------------
def test_equilibrium_of_the_brusselator_with_its_spectrum_and_result_discipline():
    ode = brusselator()
    eq = solve_equilibrium(ode, {"a": 1.0, "b": 2.5}, guess=[0.7, 2.0])
    assert eq.success and eq.status == "converged"
    assert eq.x == pytest.approx([1.0, 2.5], abs=1e-13)
    assert eq.residual <= eq.tol
    tr, det = 2.5 - 1 - 1.0, 1.0  # J = [[b - 1, a^2], [-b, -a^2]]
    want = np.roots([1, -tr, det])
    assert np.sort_complex(eq.eigenvalues) == pytest.approx(np.sort_complex(want), abs=1e-13)
    assert not eq.stable and (eq.n_unstable_real, eq.n_unstable_complex) == (0, 2)
    back = Equilibrium.from_dict(eq.to_dict())
    assert back.eigenvalues == pytest.approx(eq.eigenvalues) and back.x == pytest.approx(eq.x)
    assert pickle.loads(pickle.dumps(eq)).n_unstable == 2
    # the measured residual, not the solver's word, decides: one Newton iteration is not enough from far away
    few = solve_equilibrium(ode, {"a": 1.0, "b": 2.5}, guess=[3.0, 0.1], max_iter=1)
    assert not few.success and few.status == "residual_above_tol" and few.residual > few.tol
    none = solve_equilibrium(_ode("no_root", lambda x, p: x[0] ** 2 + p[0], 1, ["x"], ["c"]), {"c": 1.0}, [0.3])
    assert not none.success and "residual" in none.message


# --- Lorenz: a subcritical Hopf point and its unstable cycles --------------------------------------------------
def _lorenz_period_scipy(rho, x0, T0):
    """An independent period: single shooting on z = rho - 1 (the equilibrium's z) with DOP853 at 1e-13."""
    z0 = rho - 1.0

    def rhs(t, y):
        return [SIGMA * (y[1] - y[0]), y[0] * (rho - y[2]) - y[1], y[0] * y[1] - BETA * y[2]]

    def F(u):
        y0 = [u[0], u[1], z0]
        yT = solve_ivp(rhs, (0, u[2]), y0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
        return yT - y0

    sol = root(F, [x0[0], x0[1], T0], method="hybr", options={"xtol": 1e-13})
    assert np.max(np.abs(F(sol.x))) <= 1e-11, sol.message   # hybr may stop at round-off with success False
    return sol.x[2]


def _section_point(sol, z0):
    """A point of a flycas orbit on z = z0 (a starting guess for the SciPy root find only)."""
    X = sol.sample(400)
    k = int(np.argmin(np.abs(X[:, 2] - z0)))
    return X[k], sol.period


@pytest.fixture(scope="module")
def lorenz_study():
    ode = lorenz()
    r0 = 5.0
    c = math.sqrt(BETA * (r0 - 1))
    eq = solve_equilibrium(ode, {"sigma": SIGMA, "rho": r0, "beta": BETA}, [c, c, r0 - 1])
    branch = continue_equilibria(ode, eq, "rho", stop=30.0)
    return ode, branch


def test_lorenz_nontrivial_equilibria_lose_stability_at_the_subcritical_hopf_point(lorenz_study):
    ode, branch = lorenz_study
    assert branch.success and branch.status == "stop"
    (e,) = branch.events()
    assert e.kind == "hopf" and e.located and e.changes_stability
    hp = e.point
    assert abs(hp.value - RHO_H) <= 1e-10
    assert hp.l1 > 0 and hp.criticality == "subcritical"
    assert hp.alpha_prime > 0
    # omega from the characteristic polynomial at rho_H: l^3 + (s + b + 1) l^2 + b (s + rho) l + 2 s b (rho - 1)
    # has the pair +-i omega with omega^2 = b (s + rho_H)
    assert hp.omega == pytest.approx(math.sqrt(BETA * (SIGMA + RHO_H)), rel=1e-12)
    lam = branch.values("rho")
    assert np.all(branch.stable[lam < RHO_H - 1e-6]) and not np.any(branch.stable[lam > RHO_H + 1e-6])
    back = EquilibriumBranch.from_dict(branch.to_dict())
    assert back.hopf_points[0].l1 == pytest.approx(hp.l1) and len(back.points) == len(branch.points)
    assert pickle.loads(pickle.dumps(branch)).events()[0].value == hp.value


def test_lorenz_cycles_from_the_hopf_point_match_a_scipy_shooting_method(lorenz_study):
    ode, branch = lorenz_study
    hp = branch.hopf_points[0]
    values = [24.0, 22.0, 21.0]
    cycles = cycles_from_hopf(ode, hp, stop=20.5, max_steps=60, transcription=Collocation(40, 5), backend=BACKEND,
                              user_values=values)
    assert cycles.success, cycles.message
    assert cycles.points[0].params["rho"] < RHO_H          # subcritical: the cycles exist below rho_H
    assert not any(p.stable for p in cycles.points)         # and are unstable
    assert sorted(u["value"] for u in cycles.user_points) == sorted(values)
    for u in cycles.user_points:
        sol = u["solution"]
        x0, T0 = _section_point(sol, u["value"] - 1.0)
        T = _lorenz_period_scipy(u["value"], x0, T0)
        assert abs(sol.period - T) <= 1e-8 * T, (u["value"], sol.period, T)


def test_first_lyapunov_coefficient_from_the_amplitudes_of_computed_cycles(lorenz_study):
    """|z|^2 = -alpha' (rho - rho_H) / (omega l1) + O((rho - rho_H)^2), |z|^2 the cycle's mean of |<p, x - x*>|^2:
    l1 from two cycles near the Hopf point, extrapolated linearly to rho_H, against the invariant formula."""
    ode, branch = lorenz_study
    hp = branch.hopf_points[0]
    est = []
    for d in (0.02, 0.01):
        rho = hp.value - d
        eq = solve_equilibrium(ode, dict(hp.params, rho=rho), hp.x)
        sol = cycle_from_hopf(ode, hp, amplitude=0.5 * math.sqrt(d), backend=BACKEND)
        sol = solve_periodic(ode, dict(hp.params, rho=rho), guess=sol, transcription=Collocation(40, 5),
                             solver="newton", backend=BACKEND)
        assert sol.success, sol.message
        z2 = np.mean(np.abs((sol.sample(256) - eq.x) @ np.conj(hp.p)) ** 2)
        est.append(hp.alpha_prime * d / (hp.omega * z2))
    l1 = 2 * est[1] - est[0]
    assert l1 == pytest.approx(hp.l1, rel=1e-3)


# --- the Brusselator: a supercritical Hopf point and its stable cycle -----------------------------------------
def _brusselator_period_scipy(a, b):
    """The stable cycle by simulation (settling from near the equilibrium), then shooting on u = a with DOP853."""
    def rhs(t, y):
        return [a - (b + 1) * y[0] + y[0] ** 2 * y[1], b * y[0] - y[0] ** 2 * y[1]]

    sim = solve_ivp(rhs, (0, 300), [a + 0.1, b / a], method="DOP853", rtol=1e-10, atol=1e-10,
                    events=lambda t, y: y[0] - a, dense_output=True)
    t_cross = sim.t_events[0]
    up = [t for t, y in zip(t_cross, sim.y_events[0]) if rhs(0, y)[0] > 0]
    v0, T0 = sim.sol(up[-1])[1], up[-1] - up[-2]

    def F(u):
        yT = solve_ivp(rhs, (0, u[1]), [a, u[0]], method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
        return yT - [a, u[0]]

    sol = root(F, [v0, T0], method="hybr", options={"xtol": 1e-13})
    assert np.max(np.abs(F(sol.x))) <= 1e-11, sol.message
    return sol.x[1]


def test_brusselator_supercritical_hopf_and_the_cycle_branch_from_it():
    ode = brusselator()
    eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, [1.0, 1.0])
    branch = continue_equilibria(ode, eq, "b", stop=3.0)
    (hp,) = branch.hopf_points
    assert abs(hp.value - 2.0) <= 1e-10
    assert hp.l1 < 0 and hp.criticality == "supercritical"
    assert hp.error_estimate <= 1e-10
    cycles = cycles_from_hopf(ode, hp, stop=2.5, transcription=Collocation(40, 5), backend=BACKEND)
    assert cycles.success and cycles.status == "stop", cycles.message
    last = cycles.points[-1]
    assert last.params["b"] == 2.5 and last.stable
    T = _brusselator_period_scipy(1.0, 2.5)
    assert abs(last.period - T) <= 1e-8 * T, (last.period, T)
    with pytest.raises(FlycasError, match="exist above"):
        cycles_from_hopf(ode, hp, stop=1.5)
    # the orbit branch's zero-amplitude end: the Hopf point again, from the first (smallest) cycle alone
    again = locate_hopf_from_orbit(ode, cycles.points[0], "b")
    assert again.success and abs(again.value - hp.value) <= 1e-12 and again.omega == pytest.approx(1.0, rel=1e-12)


# --- a 16-state system: AUTO's finite-difference Brusselator -------------------------------------------------
def test_finite_difference_brusselator_hopf_point_and_branch_switching_without_a_guess():
    ode = brusselator_fd(8)
    assert ode.ns == 16
    eq = solve_equilibrium(ode, {"L": 0.4}, np.r_[np.full(8, 2.0), np.full(8, 5.45 / 2.0)] * 1.01)
    assert eq.success and eq.x == pytest.approx(np.r_[np.full(8, 2.0), np.full(8, 2.725)], abs=1e-12)
    branch = continue_equilibria(ode, eq, "L", stop=0.8)
    (hp,) = branch.hopf_points
    assert abs(hp.value - brusselator_fd_hopf(8)) <= 1e-10
    cycles = cycles_from_hopf(ode, hp, max_steps=2, transcription=Collocation(16, 4), backend=BACKEND)
    assert cycles.success, cycles.message
    first = cycles.points[0]
    assert first.params["L"] > hp.value and first.period == pytest.approx(hp.period, rel=1e-3)
    assert len(cycles.points) == 3


# --- folds, branch points, neutral saddles --------------------------------------------------------------------
def _two_variable_folds():
    """x' = mu + x - x^3 / 3 - y, y' = x - 2 y: equilibria y = x / 2, mu = x^3 / 3 - x / 2, folds at x = +-1/sqrt 2,
    mu = -+sqrt(2) / 6."""
    return _ode("folds", lambda x, p: ca.vertcat(p[0] + x[0] - x[0] ** 3 / 3 - x[1], x[0] - 2 * x[1]), 2,
                ["x", "y"], ["mu"])


def test_folds_of_equilibria_located_with_the_branch_passing_through_them():
    ode = _two_variable_folds()
    x0 = -2.0
    eq = solve_equilibrium(ode, {"mu": x0 ** 3 / 3 - x0 / 2}, [x0, x0 / 2])
    branch = continue_equilibria(ode, eq, "mu", bounds=(-2.0, 2.0), max_steps=300)
    assert branch.status == "bounds"
    folds = branch.folds
    assert [f.value for f in folds] == pytest.approx([math.sqrt(2) / 6, -math.sqrt(2) / 6], abs=1e-10)
    for f in folds:
        assert abs(abs(f.value) - math.sqrt(2) / 6) <= 1e-10
        assert abs(abs(f.x[0]) - 1 / math.sqrt(2)) <= 1e-8
        assert f.a != 0 and f.b != 0
    x = branch.states[:, 0]
    assert x[0] < -1 / math.sqrt(2) and x[-1] > 1 / math.sqrt(2)   # through both folds, onto the third sheet
    assert np.all(np.diff(x) > 0)
    assert all(e.changes_stability for e in branch.events("fold"))
    one = locate_fold(ode, {"mu": 0.2}, "mu", [-0.6, -0.3])
    assert one.success and abs(one.value - math.sqrt(2) / 6) <= 1e-12


def test_saddle_node_normal_form():
    ode = _ode("saddle_node", lambda x, p: p[0] - x[0] ** 2, 1, ["x"], ["mu"])
    eq = solve_equilibrium(ode, {"mu": 1.0}, [1.0])
    branch = continue_equilibria(ode, eq, "mu", bounds=(-1.0, 2.0), direction=-1)
    (f,) = branch.folds
    assert abs(f.value) <= 1e-12 and f.a == pytest.approx(-1.0) and f.b == pytest.approx(1.0)
    assert branch.states[-1, 0] < 0


def test_branch_point_of_a_transcritical_bifurcation():
    ode = _ode("transcritical", lambda x, p: ca.vertcat(p[0] * x[0] - x[0] ** 2, -x[1]), 2, ["x", "y"], ["mu"])
    eq = solve_equilibrium(ode, {"mu": -1.0}, [0.0, 0.0])
    branch = continue_equilibria(ode, eq, "mu", stop=1.0)
    (e,) = branch.events()
    assert e.kind == "branch_point" and abs(e.value) <= 1e-10
    assert not branch.folds


def _saddle_and_centres():
    """x' = y, y' = x - x^3 + mu y: the origin is a saddle with eigenvalues (mu +- sqrt(mu^2 + 4)) / 2, a neutral
    saddle (+-1) at mu = 0; the centres (+-1, 0) have a (degenerate, conservative) Hopf point there."""
    return _ode("duffing", lambda x, p: ca.vertcat(x[1], x[0] - x[0] ** 3 + p[0] * x[1]), 2, ["x", "y"], ["mu"])


def test_a_neutral_saddle_is_not_a_hopf_point():
    ode = _saddle_and_centres()
    eq = solve_equilibrium(ode, {"mu": -0.5}, [0.0, 0.0])
    branch = continue_equilibria(ode, eq, "mu", stop=0.5)
    assert branch.events(None, located=None) == []
    assert np.all(branch.n_unstable == 1)
    branch = continue_equilibria(ode, eq, "mu", stop=0.5, detect=("hopf", "neutral_saddle"))
    (e,) = branch.events()
    assert e.kind == "neutral_saddle" and abs(e.value) <= 1e-10 and e.omega == pytest.approx(1.0)
    assert "not a Hopf point" in e.message and not branch.hopf_points
    hp = locate_hopf(ode, {"mu": 0.0}, "mu", [0.0, 0.0])
    assert not hp.success and hp.status == "neutral_saddle"
    # the centre's Hopf point is found, and its degeneracy said
    centre = continue_equilibria(ode, solve_equilibrium(ode, {"mu": -0.5}, [1.0, 0.0]), "mu", stop=0.5)
    (hp,) = centre.hopf_points
    assert abs(hp.value) <= 1e-12 and hp.criticality == "degenerate"
    with pytest.raises(FlycasError, match="degenerate"):
        cycles_from_hopf(ode, hp)


# --- step control when counts and test functions disagree -----------------------------------------------------
def _two_events():
    """A pitchfork of x at mu = 1 (a branch point on x = 0) and a Hopf pair in (y, z) at mu = 1.01, decoupled."""
    def f(x, p):
        r2 = x[1] ** 2 + x[2] ** 2
        return ca.vertcat((p[0] - 1) * x[0] - x[0] ** 3, (p[0] - 1.01) * x[1] - x[2] - x[1] * r2,
                          x[1] + (p[0] - 1.01) * x[2] - x[2] * r2)
    return _ode("two_events", f, 3, ["x", "y", "z"], ["mu"])


def test_two_events_in_one_step_are_separated_or_kept_unlocated():
    ode = _two_events()
    eq = solve_equilibrium(ode, {"mu": 0.0}, [0.0, 0.0, 0.0])
    big = ContinuationOptions(step=0.45, min_step=0.45, max_step=0.45)
    branch = continue_equilibria(ode, eq, "mu", stop=2.0, options=big)
    (e,) = branch.events(None, located=None)
    assert e.status == "unlocated" and "more than one crossing" in e.reason
    assert e.bracket[0] < 1.0 and e.bracket[1] > 1.01
    assert "NOT located" in branch.message and "UNLOCATED" in branch.summary()
    fine = continue_equilibria(ode, eq, "mu", stop=2.0, options=ContinuationOptions(step=0.5, max_step=0.5))
    kinds = [(e.kind, e.status) for e in fine.events(None, located=None)]
    assert kinds == [("branch_point", "located"), ("hopf", "located")]
    assert abs(fine.events("branch_point")[0].value - 1.0) <= 1e-10
    assert abs(fine.hopf_points[0].value - 1.01) <= 1e-10
    assert fine.rejected > 0


# --- input --------------------------------------------------------------------------------------------------
def test_bad_input_raises_before_any_work():
    ode = brusselator()
    eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, [1.0, 1.5])
    with pytest.raises(FlycasError, match="did you mean 'b'"):
        continue_equilibria(ode, eq, "bb", stop=3.0)
    with pytest.raises(FlycasError, match="different ODE"):
        continue_equilibria(lorenz(), eq, "rho", stop=3.0)
    with pytest.raises(FlycasError, match="not one of"):
        continue_equilibria(ode, eq, "b", stop=3.0, detect=("hopff",))
    with pytest.raises(FlycasError, match="expected 2 values"):
        solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, [1.0])
    with pytest.raises(FlycasError, match="tol"):
        solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, [1.0, 1.0], tol=0.0)
    with pytest.raises(FlycasError, match="HopfPoint"):
        cycles_from_hopf(ode, eq)
    xs, ts, ps = ca.SX.sym("x"), ca.SX.sym("t"), ca.SX.sym("p")
    forced = PeriodicODE.forced(ca.Function("f", [xs, ts, ps], [-xs + ca.sin(ts)]), 1.0)
    with pytest.raises(FlycasError, match="autonomous"):
        solve_equilibrium(forced, [0.0], [0.0])
    assert isinstance(HopfPoint.from_dict(locate_hopf(ode, {"a": 1.0, "b": 2.1}, "b", [1.0, 2.0]).to_dict()),
                      HopfPoint)


def test_a_cycle_branch_ends_at_the_hopf_point_of_the_equilibria():
    """Issue 26 item 4: the cycles of the 16-state Brusselator continued back towards their Hopf point shrink onto
    the equilibrium; the branch ends with status 'hopf' at the Hopf point located on the equilibria (Newton on its
    defining system from the small orbit), not at the first orbit past it -- equal to the equilibrium branch's own
    Hopf point to 1e-8."""
    from flycas.periodic import ContinuationOptions, continuation

    ode = brusselator_fd(8)
    eq = solve_equilibrium(ode, {"L": 0.4}, np.r_[np.full(8, 2.0), np.full(8, 2.725)])
    (hp,) = continue_equilibria(ode, eq, "L", stop=0.8).hopf_points
    cycles = cycles_from_hopf(ode, hp, max_steps=3, transcription=Collocation(16, 4), backend=BACKEND)
    assert cycles.success, cycles.message
    back = continuation(ode, cycles.points[-1], "L", stop=0.3, max_steps=60,
                        options=ContinuationOptions(max_step=0.2))
    assert back.status == "hopf", back.message
    assert back.end.get("bracket") is None and abs(back.end["value"] - hp.value) <= 1e-8, back.end
    assert abs(back.end["value"] - brusselator_fd_hopf(8)) <= 1e-8
