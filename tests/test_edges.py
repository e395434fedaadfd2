"""The engine at the edges where research happens (issue 25): degenerate solutions, relaxation oscillations, orbits
near homoclinic ones, canards, trimmed branches, coincident bifurcations -- right, or saying it is not.

Independent references: SciPy's Radau (rtol 1e-12) for the periods of relaxation oscillations and canards; analytic
periods and limits (the saddle-node on an invariant circle r' = r (1 - r^2), theta' = mu - sin theta: T =
2 pi / sqrt(mu^2 - 1), homoclinic at mu = 1; the Neimark-Sacker point of a decoupled linear focus at lambda = 0; the
pitchfork of a decoupled scalar z' = lambda z - z^3 at lambda = 0); fine-mesh solves for the error estimates.
"""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flycas.periodic import (Collocation, ContinuationOptions, Ipopt, MultipleShooting, Newton, PeriodicODE,
                             continuation, solve_periodic)
from flycas.periodic import bifurcation as bf
from flycas.periodic.events import NEAR_CIRCLE

BACKEND = "vm"


def circle(r: float, n: int = 64, extra: int = 0) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    return np.c_[r * np.cos(t), r * np.sin(t), np.zeros((n, extra))]


# --- degenerate solutions ---------------------------------------------------------------------------------------
def vdp() -> PeriodicODE:
    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    return PeriodicODE.autonomous(ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])]),
                                  ["x", "y"], ["mu"])


VDP_T1 = 6.6632868593  # the published period at mu = 1


@pytest.mark.parametrize("solver", [Newton(), Ipopt()], ids=["newton", "ipopt"])
@pytest.mark.parametrize("tr", [Collocation(40, 4), MultipleShooting(40, 40)], ids=["collocation", "shooting"])
@pytest.mark.parametrize("guess,period", [([2.0, 0.0], 3.0), ([2.0, 0.0], 4.0), ([2.0, 0.0], 13.0),
                                          ([2.0, 0.0], 20.0), ([0.0, 0.0], 6.5)],
                         ids=["T3", "T4", "T13-twofold", "T20-threefold", "at-the-equilibrium"])
def test_degenerate_van_der_pol_starts_are_the_orbit_or_a_named_failure(tr, solver, guess, period):
    """Never success with a wrong period: the true orbit (T to 1e-8), or success=False with a status naming the cause
    (the T -> 0 solution, the equilibrium); k-fold covers are re-solved on their minimal period."""
    sol = solve_periodic(vdp(), {"mu": 1.0}, guess=guess, period=period, transcription=tr, solver=solver,
                         backend=BACKEND)
    if sol.success:
        assert abs(sol.period - VDP_T1) <= 1e-8, (sol.period, sol.message)
        assert sol.trivial_index is not None and abs(sol.multipliers[sol.trivial_index] - 1) <= 1e-6
        if period > 10:
            assert sol.evaluations["minimal_period_fold"] == round(period / VDP_T1)
    else:
        assert sol.status in ("period_collapsed", "equilibrium", "evaluation_error", "Infeasible_Problem_Detected",
                              "Maximum_Iterations_Exceeded", "max_iteration_reached"), (sol.status, sol.message)
        assert sol.message
    if guess == [0.0, 0.0]:
        assert not sol.success and sol.status == "equilibrium" and "equilibrium" in sol.message
    if sol.status == "period_collapsed":
        assert "T -> 0" in sol.message
    if abs(sol.period) <= 1e-6 * period:  # the cause named is the collapse, not the equilibrium it resembles
        assert sol.status == "period_collapsed", (sol.status, sol.message)


def test_the_equilibrium_guard_has_an_absolute_floor():
    """An amplitude below EQUILIBRIUM_AMPLITUDE of the state scales is an equilibrium whatever the guess (a guess of
    no amplitude information, or a tiny one); above it, only a collapse relative to the guess is."""
    from flycas.periodic import guards

    tiny = 0.1 * guards.EQUILIBRIUM_AMPLITUDE
    assert guards.is_equilibrium(tiny, None) and guards.is_equilibrium(tiny, tiny)
    assert not guards.is_equilibrium(1e-3, None) and not guards.is_equilibrium(1e-3, 1.0)
    assert guards.is_equilibrium(0.5 * guards.COLLAPSE_RATIO, 1.0)


def test_a_solver_reporting_failure_is_not_accepted_however_small_the_residual(monkeypatch):
    """The acceptance rule has two parts: the solver's own verdict and the measured residual.  A test double whose
    solver reports failure at the true solution: success=False, the solver's status and flag recorded."""
    import importlib

    solve_mod = importlib.import_module("flycas.periodic.solve")
    real = solve_mod.run_solver

    def failing(*args, **kw):
        run = real(*args, **kw)
        run.solver_success, run.solver_status = False, "test_double_failure"
        return run

    monkeypatch.setattr(solve_mod, "run_solver", failing)
    sol = solve_periodic(vdp(), {"mu": 1.0}, guess=[2.0, 0.0], period=6.6, transcription=MultipleShooting(20, 8),
                         solver=Newton(), backend=BACKEND)
    assert not sol.success and sol.solver_success is False and sol.residual <= Newton().tol
    assert "test_double_failure" in sol.message


def test_a_multiple_cover_is_rejected_on_request():
    sol = solve_periodic(vdp(), {"mu": 1.0}, guess=[2.0, 0.0], period=13.0, transcription=Collocation(40, 4),
                         solver=Newton(), backend=BACKEND, minimal_period="reject")
    assert not sol.success and sol.status == "multiple_cover" and "traversed 2 times" in sol.message


# --- the acceptance rule ------------------------------------------------------------------------------------------
def test_every_accepted_solution_is_within_the_requested_tolerance():
    """Newton(tol): the measured residual of every accepted solution -- cold, warm along a chain, continuation
    points -- is at most tol; the solver's own flag is recorded beside it."""
    ode = vdp()
    for tol in (1e-9, 1e-12):
        sol = solve_periodic(ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.5, transcription=MultipleShooting(20, 8),
                             solver=Newton(tol=tol), backend=BACKEND)
        assert sol.success and sol.residual <= tol and sol.solver_success is True and sol.tol == tol
        for k, mu in enumerate((1.1, 1.2, 1.3)):
            sol = solve_periodic(ode, {"mu": mu}, guess=sol, solver=Newton(tol=tol), backend=BACKEND)
            assert sol.success and sol.residual <= tol
            # the first warm solve has no tangent along mu yet (the cold one had no direction): the guess itself
            assert sol.evaluations["start"] == ("guess" if k == 0 else "predictor")
            assert sol.evaluations["solver_jacobian"] == "previous"
    br = continuation(ode, sol, "mu", stop=2.0, max_steps=20, options=ContinuationOptions(newton_tol=1e-12))
    assert br.success and all(p.residual <= 1e-12 for p in br.points) and br.bifurcations == []


@pytest.mark.parametrize("offset,accepted", [(1e-7, True), (3e-2, False)], ids=["polished", "rejected"])
def test_a_solver_claiming_success_is_checked_by_the_measured_residual(monkeypatch, offset, accepted):
    """A solver that returns 'success' at a point off the solution (a test double: the converged unknowns moved by
    ``offset``): the measured residual decides.  A small miss is polished by one Newton step with the exact
    Jacobian and then within the tolerance; a large one is rejected, the solver's claim recorded beside it."""
    import importlib

    solve_mod = importlib.import_module("flycas.periodic.solve")
    real = solve_mod.run_solver

    def lying(*args, **kw):
        run = real(*args, **kw)
        run.u = run.u + offset * np.cos(np.arange(len(run.u)))
        return run

    monkeypatch.setattr(solve_mod, "run_solver", lying)
    sol = solve_periodic(vdp(), {"mu": 1.0}, guess=[2.0, 0.0], period=6.6, transcription=MultipleShooting(20, 8),
                         solver=Newton(), backend=BACKEND)
    assert sol.solver_success is True
    if accepted:
        assert sol.success and sol.evaluations["polished"] and sol.residual <= Newton().tol
    else:
        assert not sol.success and sol.status == "residual_above_tol" and "exceeds" in sol.message
        assert sol.residual > Newton().tol


@pytest.mark.parametrize("plugin", ["newton", "kinsol"])
def test_max_iter_limits_the_iterations_of_both_plugins(plugin):
    """From a guess that needs about 6 iterations: max_iter = 2 is a failure with the iteration count recorded
    (CasADi's KINSOL interface cannot set KINSOL's limit: its count is read and enforced)."""
    args = dict(guess=[2.4, 0.5], period=7.0, transcription=MultipleShooting(20, 8), backend=BACKEND)
    full = solve_periodic(vdp(), {"mu": 1.0}, solver=Newton(plugin=plugin), **args)
    assert full.success and full.iterations > 2, full.message
    short = solve_periodic(vdp(), {"mu": 1.0}, solver=Newton(max_iter=2, plugin=plugin), **args)
    assert not short.success and short.status in ("max_iter", "max_iteration_reached"), short.message
    assert "did not converge" in short.message


# --- relaxation oscillations: accuracy control and mesh adaptation -------------------------------------------------
def lienard(mu: float):
    """Van der Pol in Lienard form, x' = mu (x - x^3/3 - y), y' = x / mu: the cycle stays O(1) in both states."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp_lienard", [x, p], [ca.vertcat(p * (x[0] - x[0] ** 3 / 3 - x[1]), x[0] / p)])
    return PeriodicODE.autonomous(f, ["x", "y"], ["mu"])


def scipy_cycle(mu: float):
    """(T, x_max, y at x_max) of the Lienard cycle by SciPy's Radau (rtol 1e-12), from upward crossings of y = 0."""
    def rhs(t, z):
        return [mu * (z[0] - z[0] ** 3 / 3 - z[1]), z[0] / mu]

    def jac(t, z):
        return [[mu * (1 - z[0] ** 2), -mu], [1 / mu, 0.0]]

    def cross(t, z):
        return z[1]
    cross.direction = 1
    T0 = (3 - 2 * math.log(2)) * mu
    s = solve_ivp(rhs, (0, 12 * T0), [2.0, 0.0], method="Radau", jac=jac, rtol=1e-12, atol=1e-14, events=cross,
                  dense_output=True)
    tc = s.t_events[0]
    T = tc[-1] - tc[-2]
    tt = np.linspace(tc[-2], tc[-1], 200001)
    X = s.sol(tt)
    k = int(np.argmax(X[0]))
    from scipy.optimize import minimize_scalar

    r = minimize_scalar(lambda t: -s.sol(t)[0], bracket=(tt[k - 1], tt[k], tt[k + 1]), tol=1e-14)
    return T, float(s.sol(r.x)[0]), float(s.sol(r.x)[1])


def peak(sol):
    """(x_max, y there) of a solution from its own interpolant."""
    from scipy.optimize import minimize_scalar

    tau = np.linspace(0, 1, 20001)
    X = sol.evaluate(tau)
    k = int(np.argmax(X[:, 0]))
    r = minimize_scalar(lambda s: -sol.evaluate([s])[0, 0], bracket=(tau[k - 1], tau[k], tau[min(k + 1, 20000)]),
                        tol=1e-14)
    x = sol.evaluate([r.x])[0]
    return float(x[0]), float(x[1])


@pytest.fixture(scope="module")
def relaxation10():
    mu = 10.0
    sol = solve_periodic(lienard(mu), {"mu": mu}, guess=circle(2.0), period=(3 - 2 * math.log(2)) * mu,
                         transcription=Collocation(80, 4, tol=1e-8), solver=Newton(), backend=BACKEND)
    return mu, sol, scipy_cycle(mu)


def test_relaxation_mu10_from_a_circle_meets_its_tolerance(relaxation10):
    mu, sol, (T_ref, x_ref, y_ref) = relaxation10
    assert sol.success, sol.message
    assert abs(sol.period - T_ref) <= 1e-8 * T_ref, (sol.period, T_ref)
    assert abs(sol.period - 19.07836957) <= 1e-8 * 19.07836957
    x, y = peak(sol)
    assert abs(x - x_ref) <= 1e-6 and abs(y - y_ref) <= 1e-6, (x - x_ref, y - y_ref)
    assert sol.error_estimate["max"] <= 1e-8
    h = np.diff(sol.mesh)
    assert h.max() / h.min() > 10  # the mesh followed the orbit


def test_relaxation_error_estimate_is_the_size_of_the_actual_error(relaxation10):
    """The estimate against a solve on 4x the intervals (the reference), at a looser tolerance where the errors are
    well above the reference's: within x1/3 ... x30, for the period and the states at the mesh points."""
    mu = 10.0
    ode = lienard(mu)
    sol = solve_periodic(ode, {"mu": mu}, guess=circle(2.0), period=(3 - 2 * math.log(2)) * mu,
                         transcription=Collocation(40, 3), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    fine = solve_periodic(ode, {"mu": mu}, guess=sol, transcription=Collocation(160, 6, adapt=True), solver=Newton(),
                          backend=BACKEND)
    est = sol.error_estimate
    actual_T = abs(sol.period - fine.period)
    assert actual_T / 3 <= est["period"] <= 30 * actual_T, (est["period"], actual_T)
    Xc = sol.evaluate(sol.mesh[:-1])
    actual_x = float(np.max(np.abs(Xc - fine.evaluate(sol.mesh[:-1]))))
    assert actual_x / 3 <= est["states"] <= 30 * actual_x, (est["states"], actual_x)


def test_relaxation_uniform_mesh_of_the_same_size_is_less_accurate(relaxation10):
    mu, sol, (T_ref, x_ref, y_ref) = relaxation10
    N = sol.transcription.intervals
    uni = solve_periodic(lienard(mu), {"mu": mu}, guess=sol, transcription=Collocation(N, 4, adapt=False),
                         solver=Newton(), backend=BACKEND)
    err_adapted = abs(peak(sol)[0] - x_ref)
    if uni.success:
        assert abs(peak(uni)[0] - x_ref) > 10 * max(err_adapted, 1e-12)
        assert uni.error_estimate["states"] > 10 * sol.error_estimate["states"]


def test_relaxation_mu100_by_simulation_meets_its_tolerance():
    """mu = 100: no crude guess converges on any mesh (jumps of relative duration 1e-4); the engine settles onto
    the attracting cycle by simulation from the guess's first state (start='simulate') and adapts from there."""
    mu = 100.0
    T_ref, x_ref, y_ref = scipy_cycle(mu)
    cold = solve_periodic(lienard(mu), {"mu": mu}, guess=circle(2.0), period=(3 - 2 * math.log(2)) * mu,
                          transcription=Collocation(80, 4, tol=1e-8), solver=Newton(), backend=BACKEND)
    assert not cold.success  # said plainly: from the circle itself Newton fails
    sol = solve_periodic(lienard(mu), {"mu": mu}, guess=circle(2.0), period=(3 - 2 * math.log(2)) * mu,
                         transcription=Collocation(80, 4, tol=1e-8), solver=Newton(), backend=BACKEND,
                         start="simulate")
    assert sol.success, sol.message
    assert sol.evaluations["start"] == "simulation"
    assert abs(sol.period - T_ref) <= 1e-8 * T_ref, (sol.period, T_ref)
    x, y = peak(sol)
    assert abs(x - x_ref) <= 1e-6 and abs(y - y_ref) <= 1e-6
    h = np.diff(sol.mesh)
    print(f"mu = 100: N = {len(h)}, smallest interval {h.min():.3e}, largest {h.max():.3e}; estimate "
          f"{sol.error_estimate['max']:.2e}")
    assert sol.error_estimate["max"] <= 1e-8


# --- towards a homoclinic orbit: a saddle-node on an invariant circle ---------------------------------------------
def snic() -> PeriodicODE:
    x, p = ca.SX.sym("x", 2), ca.SX.sym("mu")
    r2 = x[0] ** 2 + x[1] ** 2
    om = p - x[1] / ca.sqrt(r2)
    f = ca.vertcat(x[0] * (1 - r2) - x[1] * om, x[1] * (1 - r2) + x[0] * om)
    return PeriodicODE.autonomous(ca.Function("snic", [x, p], [f]), ["x", "y"], ["mu"])


def test_branch_towards_a_homoclinic_orbit_ends_there_with_its_limit():
    ode = snic()
    mu0 = 1.5
    sol = solve_periodic(ode, {"mu": mu0}, guess=circle(1.0, 128), period=2 * math.pi / math.sqrt(mu0 ** 2 - 1),
                         transcription=Collocation(40, 4), solver=Newton(), backend=BACKEND)
    br = continuation(ode, sol, "mu", stop=0.5, max_steps=400, options=ContinuationOptions(max_step=1.0))
    assert br.status == "homoclinic" and br.success, br.message
    mu, T = br.values("mu"), br.periods
    assert np.all(np.diff(T) > 0) and np.all(np.diff(mu) < 0)
    assert br.bifurcations == []
    assert abs(br.end["value"] - 1.0) <= 1e-6 and abs(br.homoclinic["value"] - 1.0) <= 1e-6
    assert br.homoclinic["equilibrium"] is None  # the ghost of the saddle-node: no equilibrium yet
    T_exact = 2 * np.pi / np.sqrt(mu ** 2 - 1)
    assert np.max(np.abs(T - T_exact) / T_exact) <= 1e-5


def test_homoclinic_period_ratio_ends_the_branch_where_the_period_first_exceeds_it():
    """The same branch with homoclinic_period_ratio = 100: theta' = mu - sin(theta) slows to (mu - 1) / (mu + 1) of
    its fastest speed at theta = pi / 2, below 1e-3 once mu - 1 < 2e-3, where T = 2 pi / sqrt(mu^2 - 1) is still
    only ~18 T_min: the ratio binds -- the branch ends at its first point with T > 100 T_min (the default ratio
    1000 ends it later), with the analytic period there."""
    ode = snic()
    mu0 = 1.5
    sol = solve_periodic(ode, {"mu": mu0}, guess=circle(1.0, 128), period=2 * math.pi / math.sqrt(mu0 ** 2 - 1),
                         transcription=Collocation(40, 4), solver=Newton(), backend=BACKEND)
    opts = ContinuationOptions(max_step=1.0, homoclinic_period_ratio=100.0)
    br = continuation(ode, sol, "mu", stop=0.5, max_steps=400, options=opts)
    assert br.status == "homoclinic" and br.success, br.message
    T, mu = br.periods, br.values("mu")
    assert np.all(np.diff(T) > 0)
    T_min = T[0]
    assert T[-1] > 100.0 * T_min >= T[-2], (T[-2:], T_min)
    assert abs(br.homoclinic["period"] - T[-1]) <= 1e-12 * T[-1]
    assert abs(T[-1] - 2 * math.pi / math.sqrt(mu[-1] ** 2 - 1)) <= 1e-5 * T[-1]
    assert br.homoclinic["slowest_speed"] < 1e-3 and br.bifurcations == []


# --- towards a homoclinic orbit of a saddle: the equilibrium is found ---------------------------------------------
def saddle_loop() -> PeriodicODE:
    """x' = y, y' = x - x^2 + y (mu - H), H = y^2 / 2 - x^2 / 2 + x^3 / 3: dH/dt = y^2 (mu - H), so for mu in
    (-1/6, 0) the level curve H = mu is the attracting cycle, which tends to the homoclinic loop H = 0 of the saddle
    (0, 0) as mu -> 0-; near the saddle H ~ (y^2 - x^2) / 2, so the cycle passes it at the distance sqrt(2 |mu|)."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("mu")
    H = x[1] ** 2 / 2 - x[0] ** 2 / 2 + x[0] ** 3 / 3
    f = ca.vertcat(x[1], x[0] - x[0] ** 2 + x[1] * (p - H))
    return PeriodicODE.autonomous(ca.Function("saddle_loop", [x, p], [f]), ["x", "y"], ["mu"])


def test_branch_towards_the_homoclinic_loop_of_a_saddle_finds_the_saddle():
    """From mu = -0.1 towards 0 with homoclinic_period_ratio = 3: the branch ends where the period first exceeds
    three times the shortest, the orbit's slowest point near the saddle; Newton from there finds the saddle (0, 0)
    to 1e-12, and the reported distance of the orbit from it is the analytic sqrt(2 |mu|) (to 1 %: the 1024
    samples' spacing near the saddle and the cubic term)."""
    from scipy.optimize import brentq

    ode, mu0 = saddle_loop(), -0.1
    x0 = brentq(lambda s: -s * s / 2 + s ** 3 / 3 - mu0, 1.0, 1.6)  # on H = mu0 at y = 0
    sol = solve_periodic(ode, {"mu": mu0}, guess=[x0, 0.0], period=7.0, transcription=Collocation(40, 4),
                         solver=Newton(), backend=BACKEND, start="simulate")
    assert sol.success, sol.message
    opts = ContinuationOptions(max_step=1.0, homoclinic_period_ratio=3.0)
    br = continuation(ode, sol, "mu", stop=0.05, max_steps=300, options=opts)
    assert br.status == "homoclinic" and br.success, br.message
    T, mu = br.periods, br.values("mu")
    assert T[-1] > 3.0 * T.min() >= T[-2] and mu[-1] < 0 and np.all(np.diff(mu) > 0)
    hom = br.homoclinic
    assert hom["value"] == mu[-1] and br.end["status"] == "homoclinic"
    assert np.max(np.abs(hom["equilibrium"])) <= 1e-12, hom
    assert abs(hom["distance"] - math.sqrt(2 * abs(mu[-1]))) <= 1e-2 * math.sqrt(2 * abs(mu[-1])), hom
    assert hom["slowest_speed"] < 1e-3 and br.bifurcations == []
    assert br.message.startswith(f"the period grew to {T[-1]:.6g} ") and "approached the equilibrium" in br.message
    assert f"a homoclinic orbit near mu = {mu[-1]:.10g}" in br.message, br.message


# --- a canard explosion -----------------------------------------------------------------------------------------
def fitzhugh_nagumo(eps=0.08, a=0.7, b=0.8) -> PeriodicODE:
    x, p = ca.SX.sym("x", 2), ca.SX.sym("I")
    f = ca.Function("fhn", [x, p], [ca.vertcat(x[0] - x[0] ** 3 / 3 - x[1] + p, eps * (x[0] + a - b * x[1]))])
    return PeriodicODE.autonomous(f, ["v", "w"], ["I"])


def fhn_period_scipy(I, x0, T0, eps=0.08, a=0.7, b=0.8):
    """The period of the attracting cycle by SciPy's Radau (rtol 1e-12) from upward crossings of v = 0."""
    def rhs(t, z):
        return [z[0] - z[0] ** 3 / 3 - z[1] + I, eps * (z[0] + a - b * z[1])]

    def cross(t, z):
        return z[0]
    cross.direction = 1
    s = solve_ivp(rhs, (0, 30 * T0), x0, method="Radau", rtol=1e-12, atol=1e-14, events=cross)
    tc = s.t_events[0]
    return tc[-1] - tc[-2]


def fhn_relaxation_cycle(I0: float, n: int = 512):
    """(n samples of one period, the period) of FitzHugh-Nagumo's attracting cycle at I0 by SciPy (from the origin,
    the second half of 600 time units, periods from upward crossings of v = 0)."""
    sim = solve_ivp(lambda t, y: [y[0] - y[0] ** 3 / 3 - y[1] + I0, 0.08 * (y[0] + 0.7 - 0.8 * y[1])], (0, 600),
                    [0, 0], rtol=1e-10, atol=1e-12, dense_output=True)
    ts = np.linspace(300, 600, 300001)
    v = sim.sol(ts)[0]
    up = np.flatnonzero((v[:-1] < 0) & (v[1:] >= 0))
    T0 = ts[up[-1]] - ts[up[-2]]
    return sim.sol(ts[up[-2]] + np.arange(n) * T0 / n).T, T0


def test_canard_explosion_planar_counts_and_liouville():
    """FitzHugh-Nagumo (eps = 0.08) from its relaxation cycle at I = 0.34 through the canard explosion (the
    amplitude falls from 3.8 to below 2 within ~1e-10 in I): a planar system's one nontrivial multiplier is real and
    positive, so no period doubling and no Neimark-Sacker point; Liouville's identity at every point to 1e-6
    relative (multipliers down to 1e-17: the trivial one deflated); the stable cycles' periods against SciPy.
    Collocation 150 x 6: Liouville needs h T |f_x| small everywhere, not only where the states move fast."""
    ode = fitzhugh_nagumo()
    I0 = 0.34
    guess, T0 = fhn_relaxation_cycle(I0)
    sol = solve_periodic(ode, {"I": I0}, guess=guess, period=T0, transcription=Collocation(150, 6), solver=Newton(),
                         backend=BACKEND)
    assert sol.success, sol.message
    br = continuation(ode, sol, "I", stop=0.2, max_steps=40)
    assert br.success, br.message
    amp = [float(np.ptp(p.sample(64)[:, 0])) for p in br.points]
    assert amp[0] > 3.5 and min(amp) < 2.0  # through the explosion
    kinds = [b.kind for b in br.bifurcations]
    assert "period_doubling" not in kinds and "neimark_sacker" not in kinds, kinds
    # the exact list: one fold of cycles inside the explosion (I within 1e-11 of 0.3241785225), where the stable
    # cycles turn back into unstable ones: I is smallest there, and the one nontrivial multiplier passes +1
    # (its value at the fold is not checked: a double multiplier 1 is a Jordan block, resolved only to the square
    # root of the monodromy's error -- measured 1 + 1.1e-3 and 1 - 8.6e-4 on 150 and 300 intervals)
    assert kinds == ["fold"], [(b.kind, b.value) for b in br.bifurcations]
    fold = br.bifurcations[0]
    assert fold.value <= np.min(br.values("I")) + 1e-12, fold.value
    assert all(p.stable for p in br.points[: fold.index + 1]) and not br.points[fold.index + 1].stable
    for p in br.points:
        mu = p.nontrivial_multipliers
        assert len(mu) == 1 and mu[0].imag == 0 and mu[0].real > 0
        assert p.liouville()["error"] <= 1e-6, (p.params["I"], p.liouville())
    for p in (br.points[0], br.points[5]):
        assert p.stable
        assert abs(fhn_period_scipy(p.params["I"], list(p.x0), p.period) - p.period) <= 1e-8 * p.period


# --- a trimmed branch: no false branch points; a true one is still found ------------------------------------------
def forced_duffing(with_z: bool = False) -> PeriodicODE:
    n = 3 if with_z else 2
    x, t = ca.SX.sym("x", n), ca.SX.sym("t")
    p = ca.SX.sym("p", 3)  # omega, F, lambda
    om, F, lam = p[0], p[1], p[2]
    rhs = [x[1], -0.1 * x[1] - x[0] - x[0] ** 3 + F * ca.cos(om * t)]
    if with_z:
        rhs.append(lam * x[2] - x[2] ** 3)  # a pitchfork of cycles at lambda = 0, where z = 0 becomes unstable
    f = ca.Function("duffing", [x, t, p], [ca.vertcat(*rhs)])
    period = ca.Function("T", [p], [2 * math.pi / p[0]])
    return PeriodicODE.forced(f, period, param_names=["omega", "F", "lam"],
                              averages=ca.Function("ms", [x, t, p], [x[0] ** 2]), average_names=["mean_x2"])


def test_trimmed_branch_has_no_false_branch_points():
    """x'' + 0.1 x' + x + x^3 = F cos(omega t) in omega in [1.2, 2.8] with F free and the mean square held at 1.125:
    the fixed-parameter monodromy has a multiplier through +1 twice (the folds of the fixed-F family), the continued
    system is regular there -- no branch point, no fold, and the branch's notes say where the stability changed."""
    ode = forced_duffing()
    sol = solve_periodic(ode, {"omega": 1.2, "F": 1.0, "lam": 0.0}, transcription=Collocation(30, 4), solver=Newton(),
                         backend=BACKEND, free=("F",), conditions={"mean_x2": 1.125})
    assert sol.success, sol.message
    br = continuation(ode, sol, "omega", stop=2.8, max_steps=300, free=("F",), conditions={"mean_x2": 1.125})
    assert br.success and br.status == "stop", br.message
    assert [b.kind for b in br.bifurcations] == []
    assert sum("does not bifurcate" in n for n in br.notes) == 2


def test_trimmed_branch_still_finds_a_true_branch_point():
    """The same trimmed system with a decoupled z' = lambda z - z^3: continued in lambda through 0, the z = 0 orbit
    meets the branches z = +-sqrt(lambda) -- a branch point of the continued system, located at lambda = 0."""
    ode = forced_duffing(with_z=True)
    sol = solve_periodic(ode, {"omega": 1.4, "F": 1.0, "lam": -0.3}, transcription=Collocation(30, 4),
                         solver=Newton(), backend=BACKEND, free=("F",), conditions={"mean_x2": 1.125})
    assert sol.success, sol.message
    br = continuation(ode, sol, "lam", stop=0.3, max_steps=100, free=("F",), conditions={"mean_x2": 1.125})
    assert [b.kind for b in br.bifurcations] == ["branch_point"], br.bifurcations
    assert abs(br.bifurcations[0].value) <= 1e-9


# --- coincident events ------------------------------------------------------------------------------------------
def coincident() -> PeriodicODE:
    """A Stuart-Landau cycle (period 1) with two decoupled linear subsystems: a focus lambda +- 1.3 (2 pi) i, whose
    pair of multipliers e^{lambda} e^{+-1.3 (2 pi) i} leaves the unit circle at lambda = 0 (Neimark-Sacker), and a
    node -2 +- sqrt(lambda + 0.01) whose real pair turns complex at lambda = -0.01, inside the unit circle."""
    x, p = ca.SX.sym("x", 6), ca.SX.sym("lam")
    r2 = x[0] ** 2 + x[1] ** 2
    w = 2 * math.pi
    f = ca.vertcat((1 - r2) * x[0] - w * x[1], w * x[0] + (1 - r2) * x[1],
                   p * x[2] - 1.3 * w * x[3], 1.3 * w * x[2] + p * x[3],
                   -2 * x[4] + x[5], (p + 0.01) * x[4] - 2 * x[5])
    return PeriodicODE.autonomous(ca.Function("coincident", [x, p], [f]), param_names=["lam"])


@pytest.mark.parametrize("tr", [Collocation(20, 4), MultipleShooting(20, 8)], ids=["collocation", "shooting"])
def test_neimark_sacker_found_when_another_pair_turns_complex_in_the_same_step(tr):
    ode = coincident()
    sol = solve_periodic(ode, {"lam": -0.3}, guess=circle(1.0, extra=4), period=1.0, transcription=tr,
                         solver=Newton(), backend=BACKEND)
    assert sol.success
    br = continuation(ode, sol, "lam", stop=0.3, max_steps=50, options=ContinuationOptions(step=0.2, max_step=0.5))
    lam = br.values("lam")
    assert np.any((lam[:-1] < -0.01) & (lam[1:] > 0.0))  # one step holds both events (the node's pair is far inside)
    assert [b.kind for b in br.bifurcations] == ["neimark_sacker"]
    ns = br.bifurcations[0]
    # the multiplier's modulus e^{lambda T}: at the transcription's own period T = 1 + O(h^p)
    assert abs(ns.value) <= (1e-8 if isinstance(tr, Collocation) else 5e-8), ns.value
    assert abs(ns.theta - (1.3 * 2 * math.pi - 2 * math.pi)) <= 1e-6


def splitting_node() -> PeriodicODE:
    """A Stuart-Landau cycle (period 1) with a decoupled linear node/focus -2 +- sqrt(lambda): its multipliers
    e^{-2 +- sqrt(lambda)} are a complex pair for lambda < 0 that splits on the real axis at lambda = 0, at modulus
    e^{-2} = 0.135, far inside the unit circle."""
    x, p = ca.SX.sym("x", 4), ca.SX.sym("lam")
    r2 = x[0] ** 2 + x[1] ** 2
    w = 2 * math.pi
    f = ca.vertcat((1 - r2) * x[0] - w * x[1], w * x[0] + (1 - r2) * x[1], -2 * x[2] + x[3], p * x[2] - 2 * x[3])
    return PeriodicODE.autonomous(ca.Function("splitting", [x, p], [f]), param_names=["lam"])


def test_a_pair_splitting_inside_the_unit_circle_is_no_neimark_sacker_point():
    """The Neimark-Sacker product prod (|mu|^2 - 1) / (|mu|^2 + 1) over complex pairs loses its one (negative) factor
    where the pair turns real, so it changes sign at lambda = 0 without any multiplier crossing the unit circle:
    no bifurcation may be reported there, by the branch nor by the classic sign rule; the multipliers are the
    analytic ones on both sides."""
    ode = splitting_node()
    sol = solve_periodic(ode, {"lam": -0.3}, guess=circle(1.0, extra=2), period=1.0, transcription=Collocation(20, 4),
                         solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    br = continuation(ode, sol, "lam", stop=0.3, max_steps=50)
    assert br.success and br.status == "stop", br.message
    assert [b.kind for b in br.bifurcations] == [], [(b.kind, b.value) for b in br.bifurcations]
    tests = [bf.indicators(p, None) for p in br.points]
    ns = np.array([t["neimark_sacker"] for t in tests])
    assert ns[0] < 0 < ns[-1]  # the product did change sign along the branch: the case is exercised
    k = int(np.flatnonzero(ns > 0)[0])
    assert not bf.sign_changed("neimark_sacker", tests[k - 1], tests[k])
    for p in br.points:
        lam = p.params["lam"]
        mu = np.sort_complex(p.nontrivial_multipliers)
        want = np.sort_complex(np.r_[np.exp(-2 + np.array([-1, 1]) * np.sqrt(complex(lam))), math.exp(-2)])
        assert np.max(np.abs(mu - want)) <= 1e-8, (lam, mu, want)
        assert p.max_abs_multiplier < 1 / NEAR_CIRCLE  # far from the circle: no ambiguous step either


# --- events that cannot be located are kept -----------------------------------------------------------------------
def test_a_failed_location_leaves_an_unlocated_event(monkeypatch):
    import importlib

    cont = importlib.import_module("flycas.periodic.orbit_continuation")

    ode = coincident()
    sol = solve_periodic(ode, {"lam": -0.3}, guess=circle(1.0, extra=4), period=1.0, transcription=Collocation(20, 4),
                         solver=Newton(), backend=BACKEND)
    monkeypatch.setattr(cont, "_land", lambda *a, **k: (None, "the location failed (test double)"))
    br = continuation(ode, sol, "lam", stop=0.3, max_steps=50, options=ContinuationOptions(step=0.2, max_step=0.5))
    assert [(b.kind, b.status) for b in br.bifurcations] == [("neimark_sacker", "unlocated")]
    b = br.bifurcations[0]
    assert b.bracket[0] < 0 < b.bracket[1] and "test double" in b.reason
    assert br.unlocated == [b] and "NOT located" in br.message


# --- warnings under control ---------------------------------------------------------------------------------------
def test_casadi_warnings_do_not_flood_stderr_and_are_logged_once_each(capfd, caplog):
    """IPOPT from a guess whose trial steps overflow: CasADi warns per evaluation ("NaN detected"); the engine
    prints nothing and logs each distinct warning once, with its count, on the 'flycas.periodic' logger."""
    import logging

    with caplog.at_level(logging.DEBUG, logger="flycas.periodic"):
        sol = solve_periodic(vdp(), {"mu": 1.0}, guess=[5.0, 5.0], period=1.0, transcription=MultipleShooting(20, 8),
                             solver=Ipopt(), backend=BACKEND)
    out, err = capfd.readouterr()
    assert not sol.success
    assert "CasADi" not in err and "CasADi" not in out
    records = [r.getMessage() for r in caplog.records if "CasADi warned" in r.getMessage()]
    assert records and len(records) == len(set(records))
    assert any("2 times" in r for r in records)  # one line for a warning CasADi printed twice
