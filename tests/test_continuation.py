"""Continuation and bifurcations of periodic orbits (flycas.periodic.continuation, .curves) against analytic values
and independent computations.

* The subcritical Hopf normal form r' = mu r + r^3 - r^5, theta' = omega, in Cartesian coordinates: its cycles
  r^2 = (1 +- sqrt(1 + 4 mu)) / 2 meet at the fold mu = -1/4, r^2 = 1/2.  On a cycle the angular motion does not
  feel r, and a radial perturbation obeys d(dr)/dt = d/dr (mu r + r^3 - r^5) dr = (mu + 3 r^2 - 5 r^4) dr, so the
  nontrivial multiplier is exp(T (mu + 3 r^2 - 5 r^4)) with T = 2 pi / omega (on the cycle mu = r^4 - r^2 makes it
  exp(2 T r^2 (1 - 2 r^2)): 1 exactly at the fold, < 1 on the outer branch, > 1 on the inner one).
* With a cubic coefficient nu, r' = mu r + nu r^3 - r^5, the fold is at mu = -nu^2 / 4, r^2 = nu / 2: a fold curve
  with an analytic answer.
* The Rossler system (a = b = 0.2) has a period-doubling cascade in c; its first period doubling is computed
  independently by single shooting with CVODES (variable order, error-controlled, no fixed mesh) and Brent's method
  on the multiplier + 1.
* The forced Duffing oscillator's frequency response has two folds (hysteresis); each is computed independently
  from {P(x0) = x0, det(DP - I) = 0} with the period map by CVODES.
* The model fly: the Neimark-Sacker point of the h-branch at 70 deg and the Neimark-Sacker curve in (h, stroke
  amplitude) against the stability-boundary crossings that the fig 2d sweep located by Brent's method on its grid
  rows (docs/data/fig2d.nc, same transcription).
"""

import json
import math
import pathlib

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.periodic import (Collocation, ContinuationOptions, MultipleShooting, Newton, PeriodicODE, continuation,
                             continue_bifurcation, solve_periodic, switch_period_doubling)

BACKEND = "vm"
ROOT = pathlib.Path(__file__).resolve().parents[1]


# --- the subcritical Hopf normal form -------------------------------------------------------------------------
def hopf_ode(omega: float = 2 * math.pi) -> PeriodicODE:
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    mu, nu = p[0], p[1]
    r2 = x[0] ** 2 + x[1] ** 2
    g = mu + nu * r2 - r2 ** 2
    f = ca.Function("hopf", [x, p], [ca.vertcat(g * x[0] - omega * x[1], omega * x[0] + g * x[1])])
    return PeriodicODE.autonomous(f, ["x", "y"], ["mu", "nu"])


def circle(r: float, n: int = 64) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    return np.c_[r * np.cos(t), r * np.sin(t)]


@pytest.fixture(scope="module")
def hopf_branch():
    ode = hopf_ode()
    mu0 = 0.5
    r0 = math.sqrt((1 + math.sqrt(1 + 4 * mu0)) / 2)
    sol = solve_periodic(ode, {"mu": mu0, "nu": 1.0}, guess=1.05 * circle(r0), period=1.1,
                         transcription=Collocation(20, 4), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    return ode, continuation(ode, sol, "mu", stop=-1.0, max_steps=200)


def _r2(sol) -> float:
    return float(np.sum(sol.x0 ** 2))  # x(0) is a mesh point, where collocation is superconvergent


def test_hopf_fold_located_at_minus_a_quarter(hopf_branch):
    ode, br = hopf_branch
    folds = [b for b in br.bifurcations if b.kind == "fold"]
    assert len(folds) == 1, [(b.kind, b.value) for b in br.bifurcations]
    # the exact list, unfiltered: a spurious second kind reported at the fold must fail
    assert [b.kind for b in br.bifurcations] == ["fold"], [(b.kind, b.value) for b in br.bifurcations]
    fold = folds[0]
    assert abs(fold.value - (-0.25)) <= 1e-8, fold.value + 0.25
    assert abs(_r2(fold.solution) - 0.5) <= 1e-8, _r2(fold.solution) - 0.5
    # the critical multiplier: the nontrivial one, 1 at the fold (to the square root of the location error)
    assert abs(fold.critical[0] - 1.0) <= 1e-5
    assert abs(fold.period - 1.0) <= 1e-9


def test_hopf_branch_passes_the_fold_without_stopping_or_jumping(hopf_branch):
    ode, br = hopf_branch
    mu = br.values("mu")
    r2 = np.array([_r2(p) for p in br.points])
    # down the outer branch, round the fold, up the inner branch until the cycle shrinks onto the equilibrium
    assert br.success and br.status == "hopf", br.message
    assert np.all(np.diff(r2) < 0), "r^2 must decrease monotonically along the branch (no jump back)"
    k = int(np.argmin(mu))
    assert np.all(np.diff(mu[: k + 1]) < 0) and np.all(np.diff(mu[k:]) > 0)
    assert np.sum(r2 > 0.5) >= 5 and np.sum(r2 < 0.5) >= 5
    assert abs(mu[-1]) < 1e-3 and r2[-1] < 1e-3  # the inner branch ends at the Hopf point mu = 0
    # consecutive points are no further apart than the largest step (scaled arclength)
    assert np.max(np.diff(br.arclength)) <= ContinuationOptions().max_step + 1e-12


def test_hopf_multipliers_on_both_branches_are_analytic(hopf_branch):
    ode, br = hopf_branch
    n_inner = 0
    for p in br.points[:-1]:  # the last point is the degenerate (zero-amplitude) Hopf point
        mu = p.params["mu"]
        d = math.sqrt(1 + 4 * mu)
        r2 = (1 + d) / 2 if _r2(p) > 0.5 else (1 - d) / 2
        n_inner += r2 < 0.5
        T = 1.0  # 2 pi / omega
        exact = math.exp(T * (mu + 3 * r2 - 5 * r2 ** 2))
        assert abs(p.period - T) <= 1e-9
        assert abs(p.multipliers[p.trivial_index] - 1.0) <= 1e-8
        nt = p.nontrivial_multipliers[0]
        assert abs(nt.imag) == 0 and abs(nt.real - exact) <= 1e-8 * exact, (mu, nt, exact)
        assert p.stable == (r2 > 0.5)
    assert n_inner >= 5


def test_fold_curve_of_the_hopf_normal_form_is_analytic(hopf_branch):
    """The fold continued in (mu, nu): mu = -nu^2 / 4 with r^2 = nu / 2 at every point (jordan extension)."""
    ode, br = hopf_branch
    fold = [b for b in br.bifurcations if b.kind == "fold"][0]
    curve = continue_bifurcation(ode, fold, "nu", stop=1.5, max_steps=50)
    assert curve.success and curve.status == "stop", curve.message
    assert len(curve.points) >= 4 and abs(curve.points[-1].params["nu"] - 1.5) <= 1e-12
    for p in curve.points:
        nu, mu = p.params["nu"], p.params["mu"]
        assert abs(mu + nu ** 2 / 4) <= 1e-8, (nu, mu + nu ** 2 / 4)
        assert abs(_r2(p) - nu / 2) <= 1e-8
    assert abs(curve.points[0].params["mu"] - fold.value) <= 1e-10  # the extended system re-solves the fold


@pytest.mark.parametrize("state_scale", [None, (3.0, 0.5)], ids=["unscaled", "scaled"])
def test_fold_curve_of_a_non_isochronous_normal_form_is_analytic(state_scale):
    """With omega = 2 pi (1 + r^2 / 2) the period changes along the branch, so the Jordan vector's kappa (dT / T
    along the fold's null vector) is not 0, as it is for the isochronous normal form: the fold curve is still
    mu = -nu^2 / 4, r^2 = nu / 2, and its period T = 1 / (1 + nu / 4) analytic.  The start is the located fold's
    tangent (kappa T = dT): the corrector accepts it in at most two iterations (a start off by a factor in kappa took
    five).  The same with unequal state scales (3 and 1/2)."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    r2 = x[0] ** 2 + x[1] ** 2
    g, om = p[0] + p[1] * r2 - r2 ** 2, 2 * math.pi * (1 + 0.5 * r2)
    f = ca.Function("hopf_b", [x, p], [ca.vertcat(g * x[0] - om * x[1], om * x[0] + g * x[1])])
    ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu", "nu"], state_scale=state_scale)
    r0 = math.sqrt(_outer_r2(0.5))
    sol = solve_periodic(ode, {"mu": 0.5, "nu": 1.0}, guess=1.05 * circle(r0), period=1 / (1 + 0.5 * r0 ** 2),
                         transcription=Collocation(20, 4), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    br = continuation(ode, sol, "mu", stop=-1.0, max_steps=200)
    fold = [b for b in br.bifurcations if b.kind == "fold"][0]
    assert abs(fold.value + 0.25) <= 1e-8 and abs(fold.period - 0.8) <= 1e-9
    curve = continue_bifurcation(ode, fold, "nu", stop=1.5, max_steps=50)
    assert curve.success and curve.status == "stop" and curve.kind == "fold", curve.message
    assert curve.points[0].iterations <= 2, curve.points[0].iterations
    assert np.array_equal(curve.theta, np.zeros(len(curve)))  # the critical multiplier +1: its argument is 0
    for q in curve.points:
        nu, mu = q.params["nu"], q.params["mu"]
        assert abs(mu + nu ** 2 / 4) <= 1e-8 and abs(_r2(q) - nu / 2) <= 1e-8, (nu, mu + nu ** 2 / 4)
        assert abs(q.period - 1 / (1 + nu / 4)) <= 1e-9, (nu, q.period - 1 / (1 + nu / 4))


def test_adaptive_collocation_keeps_every_point_equidistributed():
    """On adaptive collocation every accepted point whose mesh no longer equidistributes its orbit is carried to
    the equidistributing one (re-solved there): Van der Pol from mu = 0.5 to 4, whose orbit steepens, ends with
    every point's mesh within EQUIDISTRIBUTION (1.5) of its own orbit's monitor, on meshes that changed on the way."""
    from flycas.periodic import discretisation
    from flycas.periodic.mesh import EQUIDISTRIBUTION, adapted_mesh

    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
    ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu"])
    sol = solve_periodic(ode, {"mu": 0.5}, guess=[2.0, 0.0], period=6.4, transcription=Collocation(20, 4),
                         solver=Newton(), backend=BACKEND)
    br = continuation(ode, sol, "mu", stop=4.0, max_steps=60)
    assert br.success and br.status == "stop", br.message
    quality = [adapted_mesh(discretisation(ode, p.transcription, BACKEND).with_mesh(p.mesh), p.w)[1]
               for p in br.points]
    assert max(quality) <= EQUIDISTRIBUTION, np.round(quality, 2)
    assert len({tuple(np.round(p.mesh, 12)) for p in br.points}) >= 2


# --- the Rossler system: period doubling, branch switching, the period-doubling curve -------------------------
def rossler_ode() -> PeriodicODE:
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 3)
    a, b, c = p[0], p[1], p[2]
    f = ca.Function("rossler", [x, p], [ca.vertcat(-x[1] - x[2], x[0] + a * x[1], b + x[2] * (x[0] - c))])
    return PeriodicODE.autonomous(f, ["x", "y", "z"], ["a", "b", "c"])


def rossler_pd_by_cvodes() -> float:
    """The first period doubling of Rossler (a = b = 0.2) in c, independently of the transcriptions and of the
    continuation: single shooting from the section y = 0, the orbit and its variational equations (monodromy and
    d/dT) integrated together by CVODES (rtol 1e-13), Newton on (x0, z0, T), Brent's method on mu + 1."""
    from scipy.optimize import brentq

    x, c, T = ca.SX.sym("x", 3), ca.SX.sym("c"), ca.SX.sym("T")
    M, dT = ca.SX.sym("M", 3, 3), ca.SX.sym("dT", 3)
    rhs = ca.vertcat(-x[1] - x[2], x[0] + 0.2 * x[1], 0.2 + x[2] * (x[0] - c))
    J = ca.jacobian(rhs, x)
    F = ca.integrator("F", "cvodes", {"x": ca.vertcat(x, ca.vec(M), dT), "p": ca.vertcat(c, T),
                                      "ode": ca.vertcat(T * rhs, ca.vec(T * J @ M), T * J @ dT + rhs)},
                      0, 1, {"abstol": 1e-14, "reltol": 1e-13})
    v = np.array([-3.7073, 0.0339, 5.749])  # (x0, z0, T) near the orbit at c = 2.5

    def orbit(cv):
        nonlocal v
        for _ in range(10):
            s0 = np.array([v[0], 0.0, v[1]])
            out = np.asarray(F(x0=np.r_[s0, np.eye(3).ravel(order="F"), np.zeros(3)], p=[cv, v[2]])["xf"]).ravel()
            Mo = out[3:12].reshape(3, 3, order="F")
            Jr = np.column_stack([Mo[:, 0] - [1, 0, 0], Mo[:, 2] - [0, 0, 1], out[12:]])
            dv = np.linalg.solve(Jr, s0 - out[:3])
            v = v + dv
            if np.max(np.abs(dv)) < 1e-10:  # quadratic convergence: the error is now ~1e-20, below the noise
                break
        return np.linalg.eigvals(Mo)

    def g(cv):
        mu = orbit(cv)
        return float(mu[np.argmin(np.abs(mu + 1))].real + 1)

    for cv in (2.5, 2.65, 2.8):  # natural continuation to the bracket
        orbit(cv)
    return brentq(g, 2.8, 2.86, xtol=1e-13)


def rossler_samples():
    """Samples of the attracting period-1 orbit at c = 2.5 by SciPy (after the transient) and its period."""
    from scipy.integrate import solve_ivp

    sim = solve_ivp(lambda t, y: [-y[1] - y[2], y[0] + 0.2 * y[1], 0.2 + y[2] * (y[0] - 2.5)], (0, 300), [1, 1, 0],
                    rtol=1e-10, atol=1e-12, dense_output=True)
    T0 = 5.749
    return sim.sol(250 + np.arange(128) * T0 / 128).T, T0


@pytest.fixture(scope="module")
def rossler_branch():
    ode = rossler_ode()
    X, T0 = rossler_samples()
    sol = solve_periodic(ode, {"a": 0.2, "b": 0.2, "c": 2.5}, guess=X, period=T0,
                         transcription=Collocation(40, 4), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    return ode, continuation(ode, sol, "c", stop=3.0, max_steps=100)


def test_rossler_first_period_doubling(rossler_branch):
    ode, br = rossler_branch
    assert br.success and br.status == "stop" and abs(br.points[-1].params["c"] - 3.0) <= 1e-12
    pds = [b for b in br.bifurcations if b.kind == "period_doubling"]
    assert len(pds) == 1 and len(br.bifurcations) == 1, [(b.kind, b.value) for b in br.bifurcations]
    pd = pds[0]
    assert abs(pd.critical[0] + 1.0) <= 1e-8 and pd.critical[0].imag == 0, pd.critical
    c_ref = rossler_pd_by_cvodes()
    assert abs(pd.value - c_ref) <= 1e-8, (pd.value, c_ref, pd.value - c_ref)


def test_a_curve_refuses_bad_arguments_naming_them(hopf_branch):
    """continue_bifurcation checks its arguments before any work, each refusal naming the argument, its value and
    what is allowed: the second parameter (with a suggestion), free parameters that are continued ones, stop, the
    direction (+1 or -1, both allowed), bounds and user values of the two continued parameters only."""
    ode, br = hopf_branch
    fold = [b for b in br.bifurcations if b.kind == "fold"][0]
    cases = [
        ({"parameter": "nuu"}, r"^parameter: unknown parameter 'nuu'; did you mean 'nu'\? \(parameters: mu, nu\)$"),
        ({"free": ["nu"]}, r"^free: 'nu' is a continued parameter$"),
        ({"stop": float("nan")}, r"^stop = nan: expected a finite value of nu$"),
        ({"stop": 1.0}, r"^stop = 1: the curve starts there$"),
        ({"direction": 2}, r"^direction = 2: expected \+1 or -1$"),
        ({"bounds": {"x": (0, 1)}}, r"^bounds: 'x' is not a continued parameter \(mu, nu\)$"),
        ({"bounds": {"nu": (float("nan"), 2.0)}}, r"^bounds\['nu'\] = nan: expected a finite value of nu$"),
        ({"bounds": {"nu": (2.0, 3.0)}}, r"^bounds\['nu'\] = \(2, 3\): expected lo < hi around the start 1$"),
        ({"user_values": {"x": [1.0]}}, r"^user_values: 'x' is not a continued parameter \(mu, nu\)$"),
    ]
    for kwargs, message in cases:
        kw = {"parameter": "nu", **kwargs}
        with pytest.raises(FlycasError, match=message):
            continue_bifurcation(ode, fold, kw.pop("parameter"), **kw)
    for call in (continue_bifurcation, switch_period_doubling):  # not a record of branch.bifurcations
        with pytest.raises(FlycasError, match=r"^bifurcation: expected a Bifurcation \(from branch.bifurcations\), "
                                              r"got str$"):
            call(ode, "fold", "nu") if call is continue_bifurcation else call(ode, "fold")


def test_a_curve_goes_towards_its_stop_or_the_direction_asked(hopf_branch):
    """Without a direction the curve heads for stop: down from nu = 1 to 0.9 (mu = -nu^2 / 4 on the way); with
    direction=-1 and no stop it heads down too (the documented default is +1, up)."""
    ode, br = hopf_branch
    fold = [b for b in br.bifurcations if b.kind == "fold"][0]
    down = continue_bifurcation(ode, fold, "nu", stop=0.9, max_steps=20)
    assert down.success and down.status == "stop" and down.values("nu")[-1] == 0.9, down.message
    assert np.all(np.diff(down.values("nu")) < 0)
    neg = continue_bifurcation(ode, fold, "nu", direction=-1, max_steps=2)
    pos = continue_bifurcation(ode, fold, "nu", max_steps=2)
    assert np.all(np.diff(neg.values("nu")) < 0) and np.all(np.diff(pos.values("nu")) > 0)


def test_an_unlocated_bifurcation_is_neither_continued_nor_switched_from(rossler_branch, hopf_branch):
    """An unlocated record holds the bracket's nearer end, not the bifurcation: continue_bifurcation and
    switch_period_doubling refuse it, naming its kind, its bracket and why it was not located (before, the switch
    from an unlocated period doubling ran from the bracket's end as if it were the bifurcation)."""
    import dataclasses

    ode, br = rossler_branch
    pd = dataclasses.replace(br.bifurcations[0], status="unlocated", bracket=(2.81, 2.85), reason="test double",
                             tangent=None)
    for call in (lambda: switch_period_doubling(ode, pd), lambda: continue_bifurcation(ode, pd, "b")):
        with pytest.raises(FlycasError, match=r"the period_doubling between c = 2.81 and 2.85 was not located "
                                              r"\(test double\); only a located point"):
            call()
    hode, hbr = hopf_branch
    fold = [b for b in hbr.bifurcations if b.kind == "fold"][0]
    with pytest.raises(FlycasError, match=r"the fold between mu = .* was not located"):
        continue_bifurcation(hode, dataclasses.replace(fold, status="unlocated", bracket=(-0.3, -0.2), tangent=None),
                             "nu")


def test_branch_switching_refuses_bad_arguments_naming_them(rossler_branch):
    """switch_period_doubling checks its arguments before any work: the amplitude in (0, 1] (1 itself allowed),
    finite, bounds that bracket the bifurcation and a finite stop, each refusal naming the argument, its value and
    the parameter."""
    ode, br = rossler_branch
    pd = br.bifurcations[0]
    c = pd.params["c"]
    for amp in (0.0, -1e-3, 1.0 + 1e-12):
        with pytest.raises(FlycasError, match=rf"^amplitude = {amp!r}: expected a number in \(0, 1\]$"):
            switch_period_doubling(ode, pd, amplitude=amp)
    with pytest.raises(FlycasError, match=r"^amplitude = nan: expected a finite value of the orbit$"):
        switch_period_doubling(ode, pd, amplitude=float("nan"))
    with pytest.raises(FlycasError, match=rf"^bounds = \({c + 0.1:g}, {c + 1:g}\): expected lo < c = {c:.10g} < hi$"):
        switch_period_doubling(ode, pd, bounds=(c + 0.1, c + 1))
    with pytest.raises(FlycasError, match=r"^bounds = nan: expected a finite value of c$"):
        switch_period_doubling(ode, pd, bounds=(float("nan"), 4.0))
    with pytest.raises(FlycasError, match=r"^stop = inf: expected a finite value of c$"):
        switch_period_doubling(ode, pd, stop=float("inf"))
    one = switch_period_doubling(ode, pd, amplitude=1.0, stop=3.5, max_steps=1)  # the closed end of (0, 1]
    assert one.status in ("max_steps", "stop", "failed") and len(one) >= 1


def test_branch_switching_ends_at_its_bound(rossler_branch):
    """bounds=(lo, hi) for the period-2 branch: it ends on hi exactly, before stop, with status 'bounds'; the
    callback sees every point after the first, and the branch's ODE is the doubled one (for an autonomous ODE, the
    ODE itself)."""
    ode, br = rossler_branch
    pd = br.bifurcations[0]
    hi = pd.value + 0.05
    seen = []
    two = switch_period_doubling(ode, pd, stop=3.5, max_steps=30, bounds=(pd.value - 0.1, hi),
                                 callback=lambda pt: seen.append(pt.solution.params["c"]))
    assert two.success and two.status == "bounds", two.message
    assert seen == list(two.values("c")[1:]) and two.ode is ode
    assert two.values("c")[-1] == hi and two.end == {"parameter": "c", "value": hi, "status": "bounds"}
    assert np.all(two.values("c")[1:] <= hi)


def test_the_step_budgets_default_to_100_steps():
    """continuation, continue_bifurcation and switch_period_doubling document one default, max_steps = 100."""
    import inspect

    for fn in (continuation, continue_bifurcation, switch_period_doubling):
        assert inspect.signature(fn).parameters["max_steps"].default == 100, fn.__name__


def test_rossler_branch_switching_gives_the_period_two_branch(rossler_branch):
    ode, br = rossler_branch
    pd = br.bifurcations[0]
    two = switch_period_doubling(ode, pd, stop=3.5, max_steps=30)
    assert two.success and two.status == "stop", two.message
    assert [b.kind for b in two.bifurcations] == []  # the next period doubling is beyond c = 3.5
    c = two.values("c")
    T = two.periods
    assert np.all(c[1:] > pd.value)  # supercritical: the period-2 orbits exist beyond the bifurcation
    # period -> 2T at the bifurcation: the period-2 orbit's period, extrapolated to c*, is twice the period-1 one
    fit = np.polyfit(c[:4] - pd.value, T[:4], 2)
    assert abs(fit[-1] - 2 * pd.period) <= 1e-7, fit[-1] - 2 * pd.period
    assert abs(T[0] - 2 * pd.period) <= 1e-4 * 2 * pd.period
    for p in two.points[1:]:
        X = p.sample(200)
        gap = np.max(np.abs(X[:100] - X[100:]))  # a genuine period-2 orbit: its halves differ
        assert gap > 1e-3
        assert p.max_abs_multiplier < 1.0  # the period-2 orbit takes over the stability
    # at the bifurcation the doubled orbit's multiplier is (-1)^2 = +1
    assert abs(two.points[0].nontrivial_multipliers[0] - 1.0) <= 1e-3


def test_rossler_period_doubling_curve(rossler_branch):
    """The period-doubling point continued in (c, b): theta = pi and a multiplier -1 at every point (round-off:
    the eigen extension is the exact linearisation of the transcription), the first point the branch's value."""
    ode, br = rossler_branch
    pd = br.bifurcations[0]
    curve = continue_bifurcation(ode, pd, "b", stop=0.3, max_steps=30)
    assert curve.success and curve.status == "stop", curve.message
    assert abs(curve.points[0].params["c"] - pd.value) <= 1e-10
    assert np.max(np.abs(curve.theta - math.pi)) <= 1e-10
    for p in curve.points:
        mu = p.nontrivial_multipliers
        assert np.min(np.abs(mu + 1.0)) <= 1e-9
    c = curve.values("c")
    assert np.all(np.diff(c) > 0)  # the period doubling moves to larger c as b grows


def test_rossler_period_doubling_and_branch_switching_on_multiple_shooting():
    """The same period doubling and period-2 branch on multiple shooting (RK4): the located value converges to the
    CVODES one at the fourth order (20 and 40 intervals of 8 steps), and the switched branch of the doubled
    shooting problem (twice the intervals) obeys the laws of the collocation test: period 2T at the bifurcation,
    halves that differ, the doubled orbit's multiplier (-1)^2 = +1 there, stable period-2 orbits beyond."""
    from flycas.periodic import MultipleShooting, discretisation

    ode = rossler_ode()
    X, T0 = rossler_samples()
    pds = {}
    for n in (20, 40):
        sol = solve_periodic(ode, {"a": 0.2, "b": 0.2, "c": 2.5}, guess=X, period=T0,
                             transcription=MultipleShooting(n, 8), solver=Newton(), backend=BACKEND)
        assert sol.success, sol.message
        br = continuation(ode, sol, "c", stop=3.0, max_steps=100)
        assert br.success and br.status == "stop", br.message
        assert [b.kind for b in br.bifurcations] == ["period_doubling"], [(b.kind, b.value) for b in br.bifurcations]
        pds[n] = br.bifurcations[0]
        assert abs(pds[n].critical[0] + 1.0) <= 1e-8 and pds[n].critical[0].imag == 0
    c_ref = rossler_pd_by_cvodes()
    order = math.log2((pds[20].value - c_ref) / (pds[40].value - c_ref))
    assert abs(order - 4.0) <= 0.2, (order, pds[20].value - c_ref, pds[40].value - c_ref)
    pd = pds[40]
    two = switch_period_doubling(ode, pd, stop=3.5, max_steps=30)
    assert two.success and two.status == "stop", two.message
    assert [b.kind for b in two.bifurcations] == []
    # the premise of the switch: the period-1 orbit traversed twice solves the doubled shooting problem (each of
    # its intervals is one of the period-1 problem's) -- to the acceptance tolerance of the period-1 orbit
    tr2 = two.points[0].transcription
    r2 = np.asarray(discretisation(ode, tr2, BACKEND).residual(np.tile(pd.solution.w, 2), pd.solution.param_vector,
                                                                 2 * pd.period))
    assert isinstance(tr2, MultipleShooting) and np.max(np.abs(r2)) <= 1e-11, np.max(np.abs(r2))
    c, T = two.values("c"), two.periods
    assert np.all(c[1:] > pd.value)
    fit = np.polyfit(c[:4] - pd.value, T[:4], 2)
    assert abs(fit[-1] - 2 * pd.period) <= 1e-7, fit[-1] - 2 * pd.period
    for p in two.points[1:]:
        X2 = p.sample(200)
        assert np.max(np.abs(X2[:100] - X2[100:])) > 1e-3
        assert p.max_abs_multiplier < 1.0
    assert abs(two.points[0].nontrivial_multipliers[0] - 1.0) <= 1e-3


# --- a Neimark-Sacker curve on a small model ----------------------------------------------------------------------
def torus_ode(state_scale=None) -> PeriodicODE:
    """A Stuart-Landau cycle of period 1 with a decoupled focus (lambda - nu^2) +- i 2 pi (1.3 + 0.1 nu): the focus's
    multipliers e^{lambda - nu^2} e^{+-i 2 pi (1.3 + 0.1 nu)} cross the unit circle on the Neimark-Sacker curve
    lambda = nu^2, with theta = 2 pi (0.3 + 0.1 nu) (mod 2 pi, in (0, pi) for nu in [0, 1])."""
    x, p = ca.SX.sym("x", 4), ca.SX.sym("p", 2)
    lam, nu = p[0], p[1]
    r2 = x[0] ** 2 + x[1] ** 2
    w = 2 * math.pi
    om = (1.3 + 0.1 * nu) * w
    f = ca.vertcat((1 - r2) * x[0] - w * x[1], w * x[0] + (1 - r2) * x[1],
                   (lam - nu ** 2) * x[2] - om * x[3], om * x[2] + (lam - nu ** 2) * x[3])
    return PeriodicODE.autonomous(ca.Function("torus", [x, p], [f]), param_names=["lam", "nu"],
                                  state_scale=state_scale)


@pytest.mark.parametrize("state_scale", [None, (1.0, 1.0, 4.0, 0.25)], ids=["unscaled", "scaled"])
def test_neimark_sacker_point_and_curve_of_a_small_model_are_analytic(state_scale):
    """The Neimark-Sacker point at lambda = 0 (nu = 0) and its curve to nu = 1 on the eigen extension: lambda = nu^2
    and theta = 2 pi (0.3 + 0.1 nu) on every point -- theta's value and sign (the twist of the eigenfunction's
    boundary condition) against the analytic rotation.  Multiple shooting 20 x 8 (RK4, h = 1/160, h omega <= 0.055):
    RK4's factor per step for the focus errs by (h omega)^5 / 120 in phase and (h omega)^6 / 144 in log modulus,
    7e-7 in theta and 3e-8 in lambda over the 160 steps -- the tolerances below (2e-6, 1e-7).  The same with
    unequal state scales on the focus (4 and 1/4): the answer does not depend on the scaling of the unknowns."""
    from flycas.periodic import MultipleShooting

    ode = torus_ode(state_scale)
    t = 2 * np.pi * np.arange(64) / 64
    sol = solve_periodic(ode, {"lam": -0.3, "nu": 0.0}, guess=np.c_[np.cos(t), np.sin(t), np.zeros((64, 2))],
                         period=1.0, transcription=MultipleShooting(20, 8), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    br = continuation(ode, sol, "lam", stop=0.3, max_steps=50)
    assert br.success and br.status == "stop", br.message
    assert [b.kind for b in br.bifurcations] == ["neimark_sacker"], [(b.kind, b.value) for b in br.bifurcations]
    ns = br.bifurcations[0]
    assert abs(ns.value) <= 1e-7 and abs(ns.theta - 2 * math.pi * 0.3) <= 1e-6, (ns.value, ns.theta)
    curve = continue_bifurcation(ode, ns, "nu", stop=1.0, max_steps=40)
    assert curve.success and curve.status == "stop" and curve.kind == "neimark_sacker", curve.message
    # the start is the critical eigenfunction in its Floquet form at the located point: accepted at once (a start
    # whose Floquet exponential or imaginary part was off took five to seven iterations)
    assert curve.points[0].iterations <= 2, curve.points[0].iterations
    nu, lam = curve.values("nu"), curve.values("lam")
    assert len(curve) >= 5 and abs(nu[-1] - 1.0) <= 1e-12
    assert np.max(np.abs(lam - nu ** 2)) <= 1e-7, np.max(np.abs(lam - nu ** 2))
    assert np.max(np.abs(curve.theta - 2 * math.pi * (0.3 + 0.1 * nu))) <= 2e-6
    for p in curve.points:
        crit = p.nontrivial_multipliers[np.argmin(np.abs(np.abs(p.nontrivial_multipliers) - 1.0))]
        assert abs(abs(crit) - 1.0) <= 1e-8 and abs(abs(np.angle(crit)) - curve.theta[0]) < 1.0


# --- a forced ODE: the Duffing oscillator's hysteresis --------------------------------------------------------------
def duffing_ode() -> PeriodicODE:
    """x'' + 0.1 x' + x + x^3 = gamma cos(omega t): forced, with the forcing period 2 pi / omega a parameter."""
    x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p", 2)
    f = ca.Function("duffing", [x, t, p], [ca.vertcat(x[1], -0.1 * x[1] - x[0] - x[0] ** 3 + p[1] * ca.cos(p[0] * t))])
    return PeriodicODE.forced(f, ca.Function("T", [p], [2 * math.pi / p[0]]), ["x", "v"], ["omega", "gamma"])


def duffing_fold_by_cvodes(x0, omega) -> float:
    """A fold of the Duffing response at gamma = 0.3, independently: {P(x0) = x0, det(DP - I) = 0} in (x0, omega)
    with the period map P and DP by CVODES (rtol 1e-13), solved by scipy's fsolve from a perturbed start."""
    from scipy.optimize import fsolve

    xs, M, om, tau = ca.SX.sym("x", 2), ca.SX.sym("M", 2, 2), ca.SX.sym("om"), ca.SX.sym("tau")
    rhs = ca.vertcat(xs[1], -0.1 * xs[1] - xs[0] - xs[0] ** 3 + 0.3 * ca.cos(2 * math.pi * tau))
    J = ca.jacobian(rhs, xs)
    F = ca.integrator("F", "cvodes", {"x": ca.vertcat(xs, ca.vec(M)), "t": tau, "p": om,
                                      "ode": 2 * math.pi / om * ca.vertcat(rhs, ca.vec(J @ M))}, 0, 1,
                      {"abstol": 1e-14, "reltol": 1e-13})

    def eqs(v):
        out = np.asarray(F(x0=np.r_[v[:2], 1, 0, 0, 1], p=v[2])["xf"]).ravel()
        return np.r_[out[:2] - v[:2], np.linalg.det(out[2:].reshape(2, 2, order="F") - np.eye(2))]

    return float(fsolve(eqs, np.r_[x0, omega] + [1e-3, -1e-3, 1e-3], xtol=1e-12)[2])


def test_forced_duffing_folds_and_their_curve():
    """Two folds of the frequency response (hysteresis), located against CVODES, and a fold curve in (omega, gamma)
    on the eigen extension at theta = 0 with a multiplier 1 on every point."""
    ode = duffing_ode()
    sol = solve_periodic(ode, {"omega": 0.5, "gamma": 0.3}, transcription=Collocation(30, 4), solver=Newton(),
                         backend=BACKEND)
    br = continuation(ode, sol, "omega", stop=2.5, max_steps=300)
    assert br.success and br.status == "stop", br.message
    folds = [b for b in br.bifurcations if b.kind == "fold"]
    assert len(folds) == 2 and folds[0].value > folds[1].value, [(b.kind, b.value) for b in br.bifurcations]
    assert [b.kind for b in br.bifurcations] == ["fold", "fold"], [(b.kind, b.value) for b in br.bifurcations]
    for b in folds:
        assert abs(b.critical[0] - 1.0) <= 1e-8
        ref = duffing_fold_by_cvodes(b.solution.x0, b.value)
        assert abs(b.value - ref) <= 1e-8, (b.value, ref)
        assert abs(b.period - 2 * math.pi / b.value) <= 1e-12
    curve = continue_bifurcation(ode, folds[0], "gamma", stop=0.5, max_steps=40)
    assert curve.success and curve.status == "stop", curve.message
    assert abs(curve.points[0].params["omega"] - folds[0].value) <= 1e-10 and np.max(np.abs(curve.theta)) <= 1e-12
    for p in curve.points:
        assert np.min(np.abs(p.multipliers - 1.0)) <= 1e-8
    assert np.all(np.diff(curve.values("omega")) > 0)  # stronger forcing bends the resonance further


# --- input checking -----------------------------------------------------------------------------------------------
def test_bad_input_raises_before_any_work(hopf_branch):
    ode, br = hopf_branch
    sol = br.points[0]
    with pytest.raises(FlycasError, match="did you mean 'mu'"):
        continuation(ode, sol, "muu", stop=0.0)
    with pytest.raises(FlycasError, match="the branch starts there"):
        continuation(ode, sol, "mu", stop=0.5)
    with pytest.raises(FlycasError, match="max_steps"):
        continuation(ode, sol, "mu", stop=0.0, max_steps=0)
    with pytest.raises(FlycasError, match="direction"):
        continuation(ode, sol, "mu", stop=0.0, direction=+1)
    with pytest.raises(FlycasError, match="ContinuationOptions.step"):
        ContinuationOptions(step=-1.0)
    with pytest.raises(FlycasError, match="detect"):
        ContinuationOptions(detect=("hopf",))
    fold = [b for b in br.bifurcations if b.kind == "fold"][0]
    with pytest.raises(FlycasError, match="own parameter"):
        continue_bifurcation(ode, fold, "mu")
    with pytest.raises(FlycasError, match="period doubling"):
        switch_period_doubling(ode, fold)


# --- the options of continuation, each where it binds (issue 32) ----------------------------------------------------
def _outer_r2(mu: float) -> float:
    return (1 + math.sqrt(1 + 4 * mu)) / 2  # the stable cycle of the Hopf normal form (module docstring)


@pytest.fixture(scope="module")
def hopf_start():
    ode = hopf_ode()
    sol = solve_periodic(ode, {"mu": 0.5, "nu": 1.0}, guess=1.05 * circle(math.sqrt(_outer_r2(0.5))), period=1.1,
                         transcription=Collocation(20, 4), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    return ode, sol


@pytest.mark.parametrize("bounds,direction,end", [((-0.2, 0.8), None, 0.8), ((0.2, 0.8), -1, 0.2)],
                         ids=["upper", "lower"])
def test_bounds_end_the_branch_at_the_bound(hopf_start, bounds, direction, end):
    """Without ``stop`` the branch runs in ``direction`` until it reaches a bound, lands on it exactly (the orbit
    there the analytic one) and says so -- long before ``max_steps``."""
    ode, sol = hopf_start
    br = continuation(ode, sol, "mu", max_steps=40, bounds=bounds, direction=direction)
    assert br.success and br.status == "bounds", br.message
    assert f"reached the bound mu = {end:.10g}" in br.message
    assert br.end == {"parameter": "mu", "value": end, "status": "bounds"}
    mu = br.values("mu")
    assert len(br) < 41 and abs(mu[-1] - end) <= 1e-12, (len(br), mu[-1])
    assert np.all(np.diff(mu) * (end - 0.5) > 0)  # heading for the bound from the first step on
    assert abs(_r2(br.points[-1]) - _outer_r2(end)) <= 1e-8  # the landed point is an orbit, not a predictor
    assert [b.kind for b in br.bifurcations] == []


def test_steps_grow_by_grow_after_fast_steps_up_to_max_step(hopf_start):
    """Step control where it binds: with every converged step counted as fast (``fast_iter`` large) the steps are
    step * grow^k until they reach ``max_step``, then stay there (the last one lands on ``stop``); with the default
    fast_iter the cap 0.1 is reached and never exceeded."""
    ode, sol = hopf_start
    opts = ContinuationOptions(step=0.05, grow=1.3, fast_iter=1000, max_step=0.2)
    br = continuation(ode, sol, "mu", stop=3.0, max_steps=60, options=opts)
    assert br.success and br.status == "stop" and br.rejected == 0, br.message
    ds = np.diff(br.arclength)
    want = np.minimum(opts.step * opts.grow ** np.arange(len(ds) - 1), opts.max_step)
    assert np.all(np.abs(ds[:-1] - want) <= 1e-14 * want), (ds, want)
    # the cap binds on several steps (differences of the cumulative arclength: round-off 1e-14)
    assert np.sum(np.abs(ds - opts.max_step) <= 1e-14) >= 3 and ds[-1] <= want[-1]
    capped = continuation(ode, sol, "mu", stop=3.0, max_steps=60, options=ContinuationOptions(max_step=0.1))
    assert capped.success and capped.status == "stop", capped.message
    assert abs(np.max(np.diff(capped.arclength)) - 0.1) <= 1e-14
    assert [b.kind for b in br.bifurcations + capped.bifurcations] == []


def test_rejected_steps_shrink_by_shrink_down_to_min_step(hopf_start):
    """A tangent-angle limit no step of a curved branch can meet: every step is rejected, the step shrinks by
    ``shrink`` down to ``min_step`` and the branch fails there, after 1 + ceil(log(step / min_step) / log(1 /
    shrink)) rejections, with its one starting point."""
    ode, sol = hopf_start
    opts = ContinuationOptions(max_angle_deg=1e-5, shrink=0.25, min_step=1e-3)
    br = continuation(ode, sol, "mu", max_steps=20, options=opts)
    assert not br.success and br.status == "failed" and len(br) == 1
    assert "the corrector failed at the minimum step 0.001" in br.message, br.message
    assert br.rejected == 1 + math.ceil(math.log(opts.step / opts.min_step) / math.log(1 / opts.shrink)), br.rejected
    ok = continuation(ode, sol, "mu", max_steps=3)  # the same start steps with the default angle limit
    assert ok.success and len(ok) == 4


def test_max_newton_iter_limits_every_accepted_corrector(hopf_start):
    """With the default limit (8) some correctors of this branch need 3 or 4 iterations; with max_newton_iter = 2
    no accepted point needs more than 2, and steps are rejected for it (the limit binds)."""
    ode, sol = hopf_start
    free = continuation(ode, sol, "mu", max_steps=10, options=ContinuationOptions(fast_iter=1))
    assert free.success and max(p.iterations for p in free.points[1:]) > 2
    br = continuation(ode, sol, "mu", max_steps=10, options=ContinuationOptions(fast_iter=1, max_newton_iter=2))
    assert br.success and br.rejected > 0 and max(p.iterations for p in br.points[1:]) <= 2, br.rejected


def test_user_values_are_landed_on_exactly(hopf_start):
    ode, sol = hopf_start
    br = continuation(ode, sol, "mu", stop=0.9, max_steps=60, user_values=[0.6, 0.7])
    assert br.success and br.status == "stop", br.message
    assert [u["value"] for u in br.user_points] == [0.6, 0.7] and [b.kind for b in br.bifurcations] == []
    mu = br.values("mu")
    for u in br.user_points:
        v, p = u["value"], u["solution"]
        assert u["parameter"] == "mu" and u["theta"] is None
        assert abs(p.params["mu"] - v) <= 1e-12 and mu[u["index"]] < v < mu[u["index"] + 1]
        assert abs(_r2(p) - _outer_r2(v)) <= 1e-8 and p.residual <= 1e-11


def test_detect_restricts_the_reported_kinds(hopf_branch):
    """detect=('period_doubling',): the branch still turns at the fold and ends at the Hopf point, as without it,
    but reports no fold."""
    ode, full = hopf_branch
    sol = full.points[0]
    br = continuation(ode, sol, "mu", stop=-1.0, max_steps=200, options=ContinuationOptions(detect=("period_doubling",)))
    assert br.success and br.status == "hopf", br.message
    assert br.bifurcations == []
    assert abs(np.min(br.values("mu")) + 0.25) <= 1e-3 and abs(br.end["value"]) <= 1e-8


def test_a_hopf_end_is_located_on_the_equilibria_or_else_bracketed(hopf_branch, monkeypatch):
    """The inner branch ends at the Hopf point mu = 0 of the normal form, located on the equilibria with its
    frequency omega = 2 pi.  Without the locator (a test double that fails) the end is the turning point of mu on
    the last step, where the orbit is smallest: the step passes through the zero-amplitude orbit (mu from -1.7e-4
    down to -3.8e-3 on its mirror image), so mu's range over the step includes that turning point, not only its
    ends (the midpoint of the ends was 2e-3 off the Hopf point, outside their bracket).  Measured: 3e-8 off."""
    from flycas.periodic import hopf

    ode, full = hopf_branch
    assert full.end["status"] == "hopf" and abs(full.end["value"]) <= 1e-8 and "bracket" not in full.end
    assert abs(full.end["omega"] - 2 * math.pi) <= 1e-8 and "located on the equilibria" in full.message
    start = full.points[-4]
    assert start.params["mu"] < 0 and _r2(start) < 0.5  # on the inner branch, a few steps before its end

    def no_locator(*args, **kwargs):
        raise RuntimeError("no locator (test double)")

    monkeypatch.setattr(hopf, "locate_hopf_from_orbit", no_locator)
    br = continuation(ode, start, "mu", stop=1.0, max_steps=20)
    assert br.success and br.status == "hopf", br.message
    lo, hi = br.end["bracket"]
    value = br.end["value"]
    assert lo <= value <= hi and hi - lo <= 0.01 and abs(value) <= 1e-6, (lo, value, hi)
    assert value == br.points[-1].params["mu"] and "omega" not in br.end and br.end["parameter"] == "mu"
    assert f"a Hopf point near mu = {value:.8g}, not located on the equilibria" in br.message
    assert f"spans {lo:.8g} to {hi:.8g}" in br.message


@pytest.mark.parametrize("tr", [MultipleShooting(4, 5, (0.0, 0.1, 0.5, 0.7, 1.0)),
                                Collocation(4, 3, "radau", (0.0, 0.1, 0.5, 0.7, 1.0), adapt=False, tol=1e-7,
                                            max_intervals=6),
                                MultipleShooting(3, 5), Collocation(3, 4), Collocation(1200, 4)])
def test_the_doubled_transcription_repeats_the_mesh_at_half_scale(tr):
    """The period-2 orbit's transcription: twice the intervals with the same steps or degree and scheme, each
    interval the same fraction of one period as before (the mesh m twice: m / 2, then 1/2 + m / 2); a uniform mesh
    stays uniform (None).  A collocation keeps its adaptation choice and tolerance, and its interval cap doubles
    with its intervals (1200 intervals under the default cap of 2000 could not be doubled under it)."""
    from flycas.periodic.curves import doubled_transcription

    two = doubled_transcription(tr)
    assert type(two) is type(tr) and two.intervals == 2 * tr.intervals
    if isinstance(tr, MultipleShooting):
        assert two.steps == tr.steps
    else:
        assert (two.degree, two.scheme, two.adapt, two.tol) == (tr.degree, tr.scheme, tr.adapt, tr.tol)
        assert two.max_intervals == 2 * tr.max_intervals
    if tr.mesh is None:
        assert two.mesh is None
    else:
        m = np.asarray(tr.mesh)
        assert np.allclose(two.mesh, np.r_[m / 2, 0.5 + m[1:] / 2], rtol=0, atol=1e-15)
        assert np.allclose(np.diff(two.mesh), np.r_[np.diff(m), np.diff(m)] / 2, rtol=0, atol=1e-15)


def test_a_transcription_of_another_kind_cannot_be_doubled():
    """doubled_transcription refuses what is neither multiple shooting nor collocation, naming it."""
    from flycas.periodic.curves import doubled_transcription

    with pytest.raises(FlycasError, match=r"transcription 'rk4': cannot be doubled"):
        doubled_transcription("rk4")


# --- the model fly ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fig2d_crossings():
    xr = pytest.importorskip("xarray")
    ds = xr.load_dataset(ROOT / "docs" / "data" / "fig2d.nc")
    return dict(zip(ds["boundary_outer"].values.tolist(), ds["boundary_value"].values.tolist()))


@pytest.fixture(scope="module")
def fly_continue_h(tmp_path_factory, fig2d_crossings):
    """`flycas continue problems/continue_h.toml --json --out ...` (the CLI end to end)."""
    import contextlib
    import io

    from flycas.cli import main

    out = tmp_path_factory.mktemp("cont") / "continue_h.nc"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["continue", "problems/continue_h.toml", "--json", "--quiet", "--out", str(out)])
    return rc, json.loads(buf.getvalue()), out


def test_fly_neimark_sacker_at_70deg_agrees_with_the_sweep(fly_continue_h, fig2d_crossings):
    rc, d, _ = fly_continue_h
    assert rc == 0 and d["success"], d["message"]
    assert d["parameter"] == "hinge_height_mm" and abs(d["points"][-1]["params"]["hinge_height_mm"] - 8.0) <= 1e-12
    for key in ("params", "period", "max_abs_multiplier", "stable", "mean_vz"):
        assert key in d["points"][0]
    # the exact list, unfiltered (a spurious kind anywhere must fail): a branch point and a Neimark-Sacker point
    # 0.002 mm apart at h ~ -0.35 mm (not checked against the sweep here), then the stability boundary of fig 2d
    assert [b["kind"] for b in d["bifurcations"]] == ["branch_point", "neimark_sacker", "neimark_sacker"], \
        [(b["kind"], b["value"]) for b in d["bifurcations"]]
    ns = [b for b in d["bifurcations"] if b["kind"] == "neimark_sacker" and b["changes_stability"]]
    h = [b["value"] for b in ns]
    # the sweep's crossing at 70 deg (Brent on max|mu| - 1 along its grid row, xtol 1e-7 mm)
    boundary = [b for b in ns if abs(b["value"] - fig2d_crossings[70.0]) < 1e-3]
    assert len(boundary) == 1, h
    b = boundary[0]
    assert abs(b["value"] - fig2d_crossings[70.0]) <= 1e-6, b["value"] - fig2d_crossings[70.0]
    crit = [complex(*m) for m in b["critical"]]
    assert abs(abs(crit[0]) - 1.0) <= 1e-9 and abs(crit[0].imag) > 0.1
    # stability as the sweep has it on either side of the boundary
    stable = {round(p["params"]["hinge_height_mm"], 6): p["stable"] for p in d["points"]}
    assert all(v for k, v in stable.items() if k > b["value"] + 1e-6)
    assert not any(v for k, v in stable.items() if -0.3 < k < b["value"] - 1e-6)


def test_fly_continue_netcdf_is_cf(fly_continue_h):
    xr = pytest.importorskip("xarray")
    rc, d, out = fly_continue_h
    ds = xr.load_dataset(out)
    assert ds.attrs["Conventions"] == "CF-1.10"
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    assert ds.sizes["point"] == len(d["points"]) and ds.sizes["bifurcation"] == len(d["bifurcations"])
    assert np.allclose(ds["hinge_height_mm"].values, [p["params"]["hinge_height_mm"] for p in d["points"]])
    kinds = ds["bifurcation_kind"].attrs["flag_meanings"].split()
    assert [kinds[k] for k in ds["bifurcation_kind"].values] == [b["kind"] for b in d["bifurcations"]]


def test_fly_neimark_sacker_curve_through_sweep_crossings(fig2d_crossings):
    """The NS curve from 70 deg to 72.5 and 67.5 deg: |mu| = 1 on every point, the sweep's crossings on the curve."""
    from flycas.branches import ContinuationSpec, run_continuation
    from flycas.params import FlyParams
    from flycas.periodic import MultipleShooting

    spec = ContinuationSpec(
        parameter="hinge_height_mm", stop=2.8, params=FlyParams().with_values(hinge_height_mm=2.3,
                                                                              stroke_amplitude_deg=70.0),
        options=ContinuationOptions(detect=("neimark_sacker",)), curve="neimark_sacker",
        curve_parameter="stroke_amplitude_deg", curve_range=(67.5, 72.5), curve_values=(67.5, 70.0, 72.5),
        transcription=MultipleShooting(20, 8))  # the fig 2d sweep's mesh
    res = run_continuation(spec)
    assert res.success, res.message
    d = res.to_dict()
    assert len(d["curve"]) >= 5
    for c in d["curve_points"]:
        assert abs(c["critical_modulus"] - 1.0) <= 1e-8, c
        assert abs(c["max_abs_multiplier"] - 1.0) <= 1e-8  # the critical pair leads: the stability boundary
    at = {round(c["stroke_amplitude_deg"], 9): c["hinge_height_mm"] for c in d["curve_at"]}
    assert sorted(at) == [67.5, 70.0, 72.5]
    for a, h in at.items():
        assert abs(h - fig2d_crossings[a]) <= 1e-6, (a, h - fig2d_crossings[a])
    hs = [c["hinge_height_mm"] for c in d["curve"]]
    assert np.all(np.diff(hs) > 0)  # ordered from 67.5 to 72.5 deg, h increasing with the amplitude


# --- the CLI and the problem-file schema --------------------------------------------------------------------------
def _run_cli(argv):
    import contextlib
    import io

    from flycas.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _problem(tmp_path, text: str) -> str:
    path = tmp_path / "p.toml"
    path.write_text(text)
    return str(path)


BASE = """kind = "continue"
[params]
stroke_amplitude_deg = 70.0
hinge_height_mm = 3.0
[transcription]
method = "shooting"
intervals = 20
steps = 10
"""


@pytest.mark.parametrize("section,message", [
    ('[continue]\nparamter = "hinge_height_mm"\nstop = 4.0\n', "did you mean 'parameter'"),
    ('[continue]\nparameter = "hinge_hight_mm"\nstop = 4.0\n', "did you mean 'hinge_height_mm'"),
    ('[continue]\nparameter = "hinge_height_mm"\nstop = 60.0\n', "outside the allowed range"),
    ('[continue]\nparameter = "hinge_height_mm"\nstop = 3.0\n', "the branch starts there"),
    ('[continue]\nparameter = "hinge_height_mm"\nstop = 4.0\ncurve = "neimark_sacker"\n', "curve_parameter"),
    ('[continue]\nparameter = "hinge_height_mm"\nstop = 4.0\ncurve = "hopf"\n', "one of 'fold'"),
    ('[continue]\nparameter = "hinge_height_mm"\nstop = 4.0\ncurve = "neimark_sacker"\n'
     'curve_parameter = "stroke_amplitude_deg"\ncurve_range = [75.0, 100.0]\n', "must contain the start"),
    ('[continue]\nparameter = "hinge_height_mm"\nstop = 4.0\ndetect = ["fold", "flip"]\n', "'flip' is not one"),
    ("", "needs a [continue] section"),
])
def test_continue_problem_errors_are_one_line_exit_2(tmp_path, section, message):
    rc, out, err = _run_cli(["continue", _problem(tmp_path, BASE + section)])
    assert rc == 2 and out == "" and message in err and err.count("\n") == 1, (rc, err)


def test_continue_rejects_other_kinds_and_unwritable_output(tmp_path):
    rc, _, err = _run_cli(["continue", "hover"])
    assert rc == 2 and "needs kind = 'continue'" in err
    path = _problem(tmp_path, BASE + '[continue]\nparameter = "hinge_height_mm"\nstop = 4.0\n')
    rc, out, err = _run_cli(["continue", path, "--out", str(tmp_path / "missing" / "x.nc")])
    assert rc == 2 and "does not exist" in err and out == ""


def test_continue_failure_exits_1_with_an_explanation_and_no_answer(tmp_path):
    """A curve asked for where the branch has no such bifurcation (h from 3 to 3.5 mm at 70 deg is all stable)."""
    path = _problem(tmp_path, BASE + '[continue]\nparameter = "hinge_height_mm"\nstop = 3.5\n'
                    'curve = "neimark_sacker"\ncurve_parameter = "stroke_amplitude_deg"\ncurve_range = [60.0, 80.0]\n')
    rc, out, err = _run_cli(["continue", path, "--quiet"])
    assert rc == 1 and "FAILED" in out and "no neimark_sacker point was located" in out
    assert "h =" not in out and "curve in" not in out
    rc, out, _ = _run_cli(["continue", path, "--quiet", "--json"])
    d = json.loads(out)
    assert rc == 1 and d["success"] is False and d["curve"] == [] and "no neimark_sacker" in d["message"]


def test_fig2d_draws_the_committed_continued_boundary(tmp_path):
    """flycas plot docs/data/fig2d.nc --figure 2d --curve docs/data/stability_boundary.nc: the curve beside the dots."""
    pytest.importorskip("xarray")
    import matplotlib

    matplotlib.use("Agg")
    from flycas import plots
    from flycas.branches import load
    from flycas.sweep import load as load_sweep

    cont = load(ROOT / "docs" / "data" / "stability_boundary.nc")
    assert cont.attrs["Conventions"] == "CF-1.10" and cont.attrs["success"] == 1
    fig = plots.fig2d(load_sweep(ROOT / "docs" / "data" / "fig2d.nc"), curve=cont)
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert "|μ| = 1 (continued)" in labels and "|μ| = 1 (located)" in labels
    out = tmp_path / "f.png"
    rc, text, err = _run_cli(["plot", str(ROOT / "docs" / "data" / "fig2d.nc"), "--figure", "2d", "--curve",
                              str(ROOT / "docs" / "data" / "stability_boundary.nc"), "--out", str(out)])
    assert rc == 0 and out.stat().st_size > 10000, err
    rc, _, err = _run_cli(["plot", str(ROOT / "docs" / "data" / "fig2d.nc"), "--figure", "2e", "--curve",
                           str(ROOT / "docs" / "data" / "stability_boundary.nc"), "--out", str(out)])
    assert rc == 2 and "figure 2d" in err


@pytest.mark.parametrize("n", [1, 2, 7, 40])
def test_bordered_determinant_is_the_sign_and_geometric_mean_of_det(n):
    """The branch-point test function from SciPy's SuperLU factors (row and column permutations, U's diagonal) is
    sign(det J) times |det J|^(1/n), against NumPy's slogdet of the same matrix; random matrices make SuperLU pivot,
    so both permutations are non-trivial and an error in their parity flips the sign."""
    from scipy.sparse import csc_matrix
    from scipy.sparse.linalg import splu

    from flycas.periodic.events import bordered_determinant

    rng = np.random.default_rng(n)
    signs = set()
    for _ in range(12):
        A = rng.standard_normal((n, n)) * (rng.random((n, n)) < 0.4) + np.diag(rng.uniform(0.1, 1.0, n))
        A = A[rng.permutation(n)]
        lu = splu(csc_matrix(A))
        sign, logdet = np.linalg.slogdet(A)
        d = bordered_determinant(lu)
        assert np.sign(d) == sign
        assert math.log(abs(d)) == pytest.approx(logdet / n, rel=1e-12, abs=1e-12)
        signs.add(sign)
    assert n == 1 or signs == {-1.0, 1.0}  # both signs occur: a parity that always says +1 cannot pass
