"""The periodic-orbit engine on canonical problems with known answers, every transcription x every solver.

Van der Pol (periods to 1e-8 against published values), Stuart-Landau (analytic orbit and multipliers, from a
distorted start and on a random non-uniform mesh), a chaotic system's unstable orbit from a simulated trajectory
(Lorenz), the forced oscillator with its exact orbit, Liouville's identity on every autonomous orbit, the measured
convergence order of each transcription, and the content-keyed caches.
"""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from flycas.errors import FlycasError
from flycas.periodic import (Collocation, IntegralPhase, Ipopt, MultipleShooting, Newton, PeriodicODE,
                             PoincarePhase, discretisation, liouville_check, solve_periodic)

BACKEND = "vm"  # these small problems do not need the compiler; the fly's tests cover the compiled path


# --- Van der Pol ------------------------------------------------------------------------------------------------
def vdp(mu_const: float | None = None) -> PeriodicODE:
    """x'' - mu (1 - x^2) x' + x = 0; mu a parameter, or a constant baked into the graph."""
    x = ca.SX.sym("x", 2)
    if mu_const is None:
        mu = ca.SX.sym("mu")
        f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
        return PeriodicODE.autonomous(f, ["x", "y"], ["mu"])
    p = ca.SX.sym("p", 0)
    f = ca.Function("vdp", [x, p], [ca.vertcat(x[1], mu_const * (1 - x[0] ** 2) * x[1] - x[0])])
    return PeriodicODE.autonomous(f, ["x", "y"], [])


# Published periods (e.g. the Van der Pol oscillator's limit cycle: T(1) = 6.6632868593, T(2) = 7.6298744797)
VDP_PERIOD = {1.0: 6.6632868593, 2.0: 7.6298744797}

# Meshes for 1e-8 in the period and the multipliers at mu = 2, the stiffer case (orders 4, 8, 7; period errors
# measured 4.0e-9, 9.6e-10 and 3.3e-9).
MESHES = [MultipleShooting(40, 40), Collocation(80, 4), Collocation(100, 4, "radau")]
SOLVERS = [Newton(), Ipopt()]


def _id(obj):
    """A short test id: the transcription's kind and sizes, or the solver's name."""
    return "-".join(str(v) for v in obj.key[:4] if v is not None) if obj.key[0] != "ipopt" and obj.key[0] != "newton" \
        else obj.key[0]


@pytest.fixture(scope="module")
def vdp_ode():
    return vdp()


@pytest.mark.parametrize("mu", [1.0, 2.0])
@pytest.mark.parametrize("solver", SOLVERS, ids=_id)
@pytest.mark.parametrize("tr", MESHES, ids=_id)
def test_van_der_pol_every_transcription_and_solver(vdp_ode, tr, solver, mu):
    sol = solve_periodic(vdp_ode, {"mu": mu}, guess=[2.0, 0.0], period=6.5 + mu - 1, transcription=tr,
                         solver=solver, backend=BACKEND)
    assert sol.success, sol.message
    assert abs(sol.period - VDP_PERIOD[mu]) <= 1e-8, sol.period - VDP_PERIOD[mu]
    # the trivial multiplier is identified, and equals 1 to the transcription's accuracy
    assert sol.trivial_index is not None and abs(sol.multipliers[sol.trivial_index] - 1) <= 1e-8
    # the nontrivial one against Liouville's identity with the trace integrated by CVODES (independent)
    lc = liouville_check(sol)
    mu_nt = sol.nontrivial_multipliers[0]
    assert abs(mu_nt - lc.exp_trace_integral) <= 1e-8 * max(1.0, abs(mu_nt)) + 1e-10
    assert lc.relative_error <= 1e-6 and lc.return_error <= 1e-7
    if mu == 1.0:
        assert mu_nt.real == pytest.approx(8.597e-4, abs=5e-8)  # the published value, to its 4 digits
    assert sol.stable and sol.max_abs_multiplier == pytest.approx(abs(mu_nt))


def test_van_der_pol_result_api(vdp_ode):
    sol = solve_periodic(vdp_ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.5, transcription=Collocation(40, 4),
                         solver=Newton(), backend=BACKEND)
    X = sol.sample(50)
    assert X.shape == (50, 2) and np.allclose(X[0], sol.x0, atol=1e-12)
    assert sol.params == {"mu": 1.0} and sol.free == ()
    assert len(sol.multipliers) == 2 and abs(sol.multipliers[0]) >= abs(sol.multipliers[1])
    d = sol.to_dict()
    assert d["kind"] == "autonomous" and d["trivial_index"] == sol.trivial_index and d["success"] is True


@pytest.mark.parametrize("coarse,fine,order", [(MultipleShooting(20, 4), MultipleShooting(40, 4), 4),
                                                (Collocation(20, 4), Collocation(40, 4), 5)],
                         ids=["hermite", "collocation"])
def test_sample_is_the_orbit_to_the_interpolant_order(vdp_ode, coarse, fine, order):
    """sample() against an independent DOP853 integration from x0: the error between the transcription's points
    falls at the interpolant's order (cubic Hermite: 4; the degree-d collocation polynomial: d + 1)."""
    errs = []
    for tr in (coarse, fine):
        sol = solve_periodic(vdp_ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.5, transcription=tr, solver=Newton(),
                             backend=BACKEND)
        n = 997  # phases that fall between the transcription's points
        ref = solve_ivp(lambda t, y: [y[1], (1 - y[0] ** 2) * y[1] - y[0]], (0, sol.period), sol.x0,
                        t_eval=sol.times(n), method="DOP853", rtol=1e-12, atol=1e-12).y.T
        errs.append(np.max(np.abs(sol.sample(n) - ref)))
    assert errs[0] <= 1e-2 and np.log2(errs[0] / errs[1]) >= order - 0.5, errs


def test_collocation_coefficients_agree_with_casadi():
    """Ours (barycentric) against casadi.collocation_coeff where CasADi's monomial construction is accurate, and
    exact on polynomials at every degree (where CasADi's is not)."""
    from flycas.periodic.collocation import collocation_coefficients

    for d in range(1, 10):
        for scheme in ("legendre", "radau"):
            r = list(ca.collocation_points(d, scheme))
            C, D, B = collocation_coefficients(r)
            C2, D2, B2 = (np.asarray(v) for v in ca.collocation_coeff(r))
            tol = 1e-13 if d <= 4 else 1e-9  # CasADi's monomial construction loses ~10x per degree
            assert np.max(np.abs(C - C2)) <= tol and np.max(np.abs(D - D2.ravel())) <= tol
            if (scheme, d) != ("radau", 1):  # CasADi's B there is int l_1 on [0, 1] = 1/2: not a quadrature rule
                assert np.max(np.abs(B - B2.ravel())) <= tol
            x = np.concatenate([[0.0], r])
            for k in range(d + 1):  # exact for polynomials of degree <= d
                assert np.max(np.abs((x ** k) @ C - (k * np.array(r) ** (k - 1) if k else 0))) <= 1e-12
                assert abs((x ** k) @ D - 1.0) <= 1e-13
            for k in range(d):  # the quadrature integrates degree d - 1 exactly (more for Gauss and Radau points)
                assert abs(B @ (np.array(r) ** k) - 1.0 / (k + 1)) <= 1e-14


def test_guess_from_simulation_samples(vdp_ode):
    """A guess of samples of one period at uniform phase (from a simulation), here deliberately phase-shifted."""
    T = 6.66
    t = np.linspace(0, 20 * T, 20001)
    sim = solve_ivp(lambda t, y: [y[1], (1 - y[0] ** 2) * y[1] - y[0]], (0, t[-1]), [0.5, 0.0], t_eval=t,
                    rtol=1e-8, atol=1e-10)
    K = 64
    ts = 15 * T + 0.3 + np.arange(K) * T / K
    X = np.column_stack([np.interp(ts, sim.t, sim.y[i]) for i in range(2)])
    for phase in (IntegralPhase(), PoincarePhase()):
        sol = solve_periodic(vdp_ode, {"mu": 1.0}, guess=X, period=T, transcription=Collocation(40, 4),
                             solver=Newton(), phase=phase, backend=BACKEND)
        assert sol.success, sol.message
        assert abs(sol.period - VDP_PERIOD[1.0]) <= 1e-8


def test_free_parameter_with_a_period_condition(vdp_ode):
    """Find mu at which the limit cycle has period 7.6298744797: mu = 2."""
    sol = solve_periodic(vdp_ode, {"mu": 1.5}, guess=[2.0, 0.0], period=7.2, transcription=Collocation(60, 4),
                         solver=Newton(), free=["mu"], conditions={"period": VDP_PERIOD[2.0]}, backend=BACKEND)
    assert sol.success, sol.message
    assert sol.params["mu"] == pytest.approx(2.0, abs=1e-7)


# --- stale caches ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [(1.0, 2.0), (2.0, 1.0)])
def test_odes_that_differ_only_in_a_constant_get_their_own_orbits(order):
    """Regression: caches keyed by a user label returned the first ODE's orbit for the second."""
    for mu in order:
        ode = vdp(mu_const=mu)
        sol = solve_periodic(ode, {}, guess=[2.0, 0.0], period=7.0, transcription=Collocation(80, 4),
                             solver=Newton(), backend=BACKEND)
        assert sol.success and abs(sol.period - VDP_PERIOD[mu]) <= 1e-8, (mu, sol.period)
    assert vdp(1.0) == vdp(1.0) and vdp(1.0) != vdp(2.0) and hash(vdp(1.0)) == hash(vdp(1.0))


# --- Stuart-Landau ---------------------------------------------------------------------------------------------
SL_MU, SL_OMEGA, SL_BETA = 0.5, 1.0, 1.0


def stuart_landau():
    """z' = (mu + i omega) z - (1 + i beta) |z|^2 z: orbit |z|^2 = mu, angular frequency omega - beta mu,
    multipliers 1 and exp(-2 mu T)."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 3)
    mu, om, be = p[0], p[1], p[2]
    r2 = x[0] ** 2 + x[1] ** 2
    f = ca.Function("sl", [x, p], [ca.vertcat(mu * x[0] - om * x[1] - r2 * (x[0] - be * x[1]),
                                              om * x[0] + mu * x[1] - r2 * (be * x[0] + x[1]))])
    return PeriodicODE.autonomous(f, ["x", "y"], ["mu", "omega", "beta"])


def _distorted_start(K=40):
    """Samples of a wrong closed curve at a non-uniform angle: an offset ellipse, 30 % off the true radius."""
    tau = np.arange(K) / K
    th = 2 * np.pi * tau + 0.6 * np.sin(2 * np.pi * tau)
    return np.column_stack([1.3 * math.sqrt(SL_MU) * np.cos(th) + 0.1, 0.8 * math.sqrt(SL_MU) * np.sin(th)])


def _random_mesh(n, seed):
    rng = np.random.default_rng(seed)
    m = np.cumsum(rng.uniform(0.5, 1.5, n))
    return tuple(np.concatenate([[0.0], m / m[-1]]))


SL_MESHES = [MultipleShooting(40, 10), MultipleShooting(40, 20, mesh=_random_mesh(40, 1)), Collocation(30, 4),
             Collocation(30, 4, mesh=_random_mesh(30, 2)), Collocation(40, 4, "radau", mesh=_random_mesh(40, 3))]


@pytest.mark.parametrize("solver", SOLVERS, ids=_id)
@pytest.mark.parametrize("tr", SL_MESHES, ids=lambda t: _id(t) + ("-nonuniform" if t.mesh else ""))
def test_stuart_landau_analytic_orbit_and_multipliers(tr, solver):
    ode = stuart_landau()
    T_exact = 2 * math.pi / (SL_OMEGA - SL_BETA * SL_MU)
    sol = solve_periodic(ode, {"mu": SL_MU, "omega": SL_OMEGA, "beta": SL_BETA}, guess=_distorted_start(),
                         period=1.2 * T_exact, transcription=tr, solver=solver, backend=BACKEND)
    assert sol.success, sol.message
    assert abs(sol.period - T_exact) <= 1e-8
    r = np.linalg.norm(sol.sample(200), axis=1)
    assert np.max(np.abs(r - math.sqrt(SL_MU))) <= 1e-7
    assert abs(sol.multipliers[sol.trivial_index] - 1) <= 1e-8
    want = math.exp(-2 * SL_MU * T_exact)
    assert abs(sol.nontrivial_multipliers[0] - want) <= 1e-6 * want
    assert liouville_check(sol).relative_error <= 1e-6


def test_liouville_checks_flag_a_one_percent_corruption_of_a_strongly_contracting_orbit():
    """Stuart-Landau with mu = 10, omega = 2 pi, beta = 0: period 1, multipliers 1 and e^{-20} = 2.1e-9.  Both
    Liouville checks (the CVODES one of diagnostics.py and the transcription's own quadrature) measure the product
    of the multipliers *relatively*: multiplying the small multiplier by 1.01 -- an absolute change of 2e-11 --
    must show as a relative error of 1e-2 (log 1.01 in the log form), while the true multipliers pass at 1e-6."""
    import dataclasses

    ode = stuart_landau()
    sol = solve_periodic(ode, {"mu": 10.0, "omega": 2 * math.pi, "beta": 0.0}, guess=math.sqrt(10.0) * np.c_[
        np.cos(2 * np.pi * np.arange(40) / 40), np.sin(2 * np.pi * np.arange(40) / 40)], period=1.0,
        transcription=Collocation(40, 4), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    small = math.exp(-20.0)
    i = int(np.argmin(np.abs(sol.multipliers)))
    assert abs(sol.multipliers[i] - small) <= 1e-6 * small  # the analytic multiplier e^{-2 mu T}
    good = liouville_check(sol)
    assert good.relative_error <= 1e-6 and sol.liouville()["error"] <= 1e-6, (good, sol.liouville())
    # the record's parts: the integral is -2 mu T = -20 (tr f_x = 2 mu - 4 r^2 on r^2 = mu), the product the
    # multipliers' own
    assert good.log_trace_integral == pytest.approx(-20.0, abs=1e-8)
    assert good.exp_trace_integral == math.exp(good.log_trace_integral)
    assert good.product == complex(np.prod(sol.multipliers))
    mu = sol.multipliers.copy()
    mu[i] *= 1.01
    logs = None if sol.log_abs_multipliers is None else sol.log_abs_multipliers + np.where(
        np.arange(len(mu)) == i, math.log(1.01), 0.0)
    bad = dataclasses.replace(sol, multipliers=mu, log_abs_multipliers=logs)
    assert abs(abs(np.prod(bad.multipliers) - np.prod(sol.multipliers)) - 0.01 * small) <= 1e-3 * 0.01 * small
    # the corruption, relative: 1e-2 up to the true error of the product (<= 1e-6 above)
    assert abs(liouville_check(bad).relative_error - 0.01) <= 2e-6, liouville_check(bad)
    assert abs(bad.liouville()["error"] - math.log(1.01)) <= 2e-6, bad.liouville()


# --- an unstable orbit of a chaotic system, from a simulated trajectory ------------------------------------------
LORENZ = {"sigma": 10.0, "rho": 28.0, "beta": 8.0 / 3.0}


def lorenz():
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 3)
    f = ca.Function("lorenz", [x, p], [ca.vertcat(p[0] * (x[1] - x[0]), x[0] * (p[1] - x[2]) - x[1],
                                                  x[0] * x[1] - p[2] * x[2])])
    return PeriodicODE.autonomous(f, ["x", "y", "z"], ["sigma", "rho", "beta"], state_scale=[10, 10, 10])


def _lorenz_rhs(t, y, s=10.0, r=28.0, b=8.0 / 3.0):
    return [s * (y[1] - y[0]), y[0] * (r - y[2]) - y[1], y[0] * y[1] - b * y[2]]


def _close_return(t_end=100.0, K=100):
    """One period of the shortest Lorenz orbit, as a simulated trajectory passes near it: three successive maxima
    of z, on alternating lobes, nearly equal (a near fixed point of the Lorenz map); K samples between the first
    and the third, at uniform time."""
    from scipy.signal import argrelmax

    sim = solve_ivp(_lorenz_rhs, (0, t_end), [1.0, 1.0, 1.0], rtol=1e-10, atol=1e-10, dense_output=True)
    t = np.arange(10.0, t_end, 0.002)
    Y = sim.sol(t).T
    im = argrelmax(Y[:, 2])[0]
    z, lobe = Y[im, 2], np.sign(Y[im, 0])
    best, n = np.inf, 0
    for k in range(len(im) - 2):
        if lobe[k] != lobe[k + 1] != lobe[k + 2]:
            d = abs(z[k + 1] - z[k]) + abs(z[k + 2] - z[k + 1])
            if d < best:
                best, n = d, k
    t0, t1 = t[im[n]], t[im[n + 2]]
    return sim.sol(t0 + (t1 - t0) * np.arange(K) / K).T, t1 - t0


def test_unstable_orbit_of_a_chaotic_system_from_a_simulated_trajectory():
    samples, T_guess = _close_return()
    ode = lorenz()
    sol = solve_periodic(ode, LORENZ, guess=samples, period=T_guess, transcription=Collocation(80, 5),
                         solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    assert sol.period == pytest.approx(1.5586522, abs=1e-6)  # the shortest Lorenz orbit (AB), T = 1.5586522
    assert not sol.stable
    mu = sol.nontrivial_multipliers
    big, tiny = mu[0].real, mu[1].real
    # the large multiplier against finite differences of an independent (DOP853) flow map, projected off the flow
    def flow(y0):
        return solve_ivp(_lorenz_rhs, (0, sol.period), y0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    x0, h = sol.x0, 1e-6
    M = np.column_stack([(flow(x0 + h * e) - flow(x0 - h * e)) / (2 * h) for e in np.eye(3)])
    ev = np.sort(np.abs(np.linalg.eigvals(M)))
    assert big == pytest.approx(ev[-1], rel=1e-6)
    # the tiny one (~1e-10, far below eps * big in the explicit product) by Liouville: tr J = -(sigma + 1 + beta)
    prod_exact = math.exp(-(LORENZ["sigma"] + 1 + LORENZ["beta"]) * sol.period)
    triv = sol.multipliers[sol.trivial_index].real
    assert tiny == pytest.approx(prod_exact / (big * triv), rel=1e-6)
    assert tiny < 1e-9 and big > 1
    assert liouville_check(sol).relative_error <= 1e-6


# --- forced systems ----------------------------------------------------------------------------------------------
OMEGA0, ZETA, OMEGA = 3.0, 0.2, 2 * math.pi  # period 1 unless given


def oscillator(period_from_param: bool = True):
    """x'' + 2 zeta w0 x' + w0^2 x = F cos(2 pi t / T), s = (x, x'); average x^2 (its mean is |H|^2 / 2)."""
    s, t, p = ca.SX.sym("s", 2), ca.SX.sym("t"), ca.SX.sym("p", 2)  # p = (F, period)
    T = p[1] if period_from_param else 1.0
    ds = ca.vertcat(s[1], -2 * ZETA * OMEGA0 * s[1] - OMEGA0 ** 2 * s[0] + p[0] * ca.cos(2 * math.pi * t / T))
    f = ca.Function("osc", [s, t, p], [ds])
    g = ca.Function("osc_x2", [s, t, p], [s[0] ** 2])
    period = ca.Function("T", [p], [p[1]]) if period_from_param else 1.0
    return PeriodicODE.forced(f, period, ["x", "xdot"], ["F", "T"], averages=g, average_names=["mean_x2"])


def oscillator_exact(F, T=1.0):
    w = 2 * math.pi / T
    H = F / complex(OMEGA0 ** 2 - w ** 2, 2 * ZETA * OMEGA0 * w)  # x = Re(H e^{i w t})
    x0, v0 = H.real, (1j * w * H).real
    A = np.array([[0, 1], [-OMEGA0 ** 2, -2 * ZETA * OMEGA0]])
    return np.array([x0, v0]), abs(H) ** 2 / 2, np.linalg.eigvals(expm(A * T))


FORCED_MESHES = [MultipleShooting(20, 10), Collocation(20, 4), Collocation(20, 3, "radau")]
FORCED_TOL = {"shooting": 1e-7, "legendre": 1e-7, "radau": 1e-5}  # orders 4, 8, 5 on these meshes


@pytest.mark.parametrize("period", [1.0, 2.5])
@pytest.mark.parametrize("solver", SOLVERS, ids=_id)
@pytest.mark.parametrize("tr", FORCED_MESHES, ids=_id)
def test_forced_oscillator_every_transcription_and_solver(tr, solver, period):
    ode = oscillator()
    s_exact, mean_x2, mu_exact = oscillator_exact(1.5, period)
    sol = solve_periodic(ode, {"F": 1.5, "T": period}, guess=[0.3, -0.2], transcription=tr, solver=solver,
                         backend=BACKEND)
    assert sol.success, sol.message
    tol = FORCED_TOL[getattr(tr, "scheme", "shooting")] * period ** 4  # the error grows with the step h T
    assert np.allclose(sol.x0, s_exact, atol=tol), (sol.x0, s_exact)
    assert sol.averages["mean_x2"] == pytest.approx(mean_x2, rel=tol * 10)
    assert sol.trivial_index is None and sol.period == period
    key = lambda z: z.imag  # noqa: E731
    assert np.allclose(sorted(sol.multipliers, key=key), sorted(mu_exact, key=key), atol=tol)


@pytest.mark.parametrize("tr", FORCED_MESHES, ids=_id)
def test_discretisation_averages_are_the_solutions_and_exact(tr):
    """Two routes to the period means: the transcription's own ``averages`` Function (used by the design NLPs and
    the two-parameter curves) and the solution's (read off the system at the solution), against |H|^2 / 2."""
    ode = oscillator()
    _, mean_x2, _ = oscillator_exact(1.5, 2.5)
    sol = solve_periodic(ode, {"F": 1.5, "T": 2.5}, guess=[0.3, -0.2], transcription=tr, solver=Newton(),
                         backend=BACKEND)
    assert sol.success, sol.message
    q = float(np.asarray(discretisation(ode, tr, BACKEND).averages(sol.w, sol.param_vector, sol.period)).ravel()[0])
    assert q == pytest.approx(sol.averages["mean_x2"], rel=1e-12)
    assert q == pytest.approx(mean_x2, rel=FORCED_TOL[getattr(tr, "scheme", "shooting")] * 2.5 ** 4 * 10)


@pytest.mark.parametrize("solver", SOLVERS, ids=_id)
def test_trim_of_a_free_parameter_by_an_average(solver):
    """Find the forcing amplitude F for which the mean of x^2 is 0.01 (exact: |H(F)|^2 / 2 = 0.01)."""
    sol = solve_periodic(oscillator(), {"F": 1.0, "T": 1.0}, guess=[0.0, 0.0], transcription=MultipleShooting(20, 10),
                         solver=solver, free=["F"], conditions={"mean_x2": 0.01})
    assert sol.success, sol.message
    H1 = 1.0 / abs(complex(OMEGA0 ** 2 - OMEGA ** 2, 2 * ZETA * OMEGA0 * OMEGA))
    assert sol.params["F"] == pytest.approx(math.sqrt(0.02) / H1, rel=1e-7)


def test_constant_forcing_period():
    sol = solve_periodic(oscillator(period_from_param=False), {"F": 1.5, "T": 0.0}, transcription=Collocation(20, 4),
                         solver=Newton(), backend=BACKEND)
    assert sol.success and np.allclose(sol.x0, oscillator_exact(1.5)[0], atol=1e-7)


def linear_periodic_ode(lams, seed=0):
    """s' = A(t) s with A = Q L Q^T + Q' Q^T, Q(t) = Q0 R(t): the orbit s = 0 has multipliers exp(lambda_i)."""
    n = len(lams)
    Q0 = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))[0]
    s, t, p = ca.SX.sym("s", n), ca.SX.sym("t"), ca.SX.sym("p", 0)
    R = ca.SX.eye(n)
    for k, fr in enumerate([1, 2, 3][: n // 2]):
        c, sn = ca.cos(2 * math.pi * fr * t), ca.sin(2 * math.pi * fr * t)
        i, j = 2 * k, 2 * k + 1
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -sn, sn, c
    Q = ca.DM(Q0) @ R
    A = Q @ ca.diag(ca.DM(lams)) @ Q.T + ca.jacobian(ca.vec(Q), t).reshape((n, n)) @ Q.T
    return PeriodicODE.forced(ca.Function("linear", [s, t, p], [A @ s]), 1.0)


@pytest.mark.parametrize("solver", SOLVERS, ids=_id)
@pytest.mark.parametrize("tr", [MultipleShooting(40, 25), Collocation(40, 4)], ids=_id)
def test_linear_system_with_multipliers_spanning_e_pm_30(tr, solver):
    lams = np.array([30.0, 17.0, 3.0, -3.0, -17.0, -30.0])
    sol = solve_periodic(linear_periodic_ode(lams), {}, guess=np.full(6, 0.1), transcription=tr, solver=solver,
                         backend=BACKEND)
    assert sol.success, sol.message
    assert np.max(np.abs(sol.x0)) <= 1e-10
    got = np.sort(np.abs(sol.multipliers))[::-1]
    want = np.exp(np.sort(lams)[::-1])
    # every multiplier to the transcription's relative accuracy -- e^-30 ~ 1e-13 included (periodic Schur)
    assert np.all(np.abs(got / want - 1) <= 2e-6), got / want - 1


# --- Liouville and convergence orders ---------------------------------------------------------------------------
def _period_error(tr, mu=1.0):
    sol = solve_periodic(vdp(), {"mu": mu}, guess=[2.0, 0.0], period=6.6, transcription=tr, solver=Newton(),
                         backend=BACKEND)
    assert sol.success
    return abs(sol.period - 6.663286859323130)  # T(1) to 15 digits (collocation 400 x 8, converged)


@pytest.mark.parametrize("family,expected", [
    (lambda n: MultipleShooting(n, 4), 4),
    (lambda n: Collocation(n, 2, adapt=False), 4),
    (lambda n: Collocation(n, 3, adapt=False), 6),
    (lambda n: Collocation(n, 2, "radau", adapt=False), 3),
    (lambda n: Collocation(n, 3, "radau", adapt=False), 5),
], ids=["rk4", "legendre2", "legendre3", "radau2", "radau3"])
def test_measured_convergence_order(family, expected):
    """The period error against uniform mesh refinement falls at the order of the transcription (+-0.5)."""
    ns = [40, 80, 160]  # asymptotic range: the errors are well above round-off (>= 1e-10)
    errs = [_period_error(family(n)) for n in ns]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert family(10).order == expected
    assert np.all(np.abs(orders - expected) <= 0.5), orders


def test_reference_period_is_converged():
    """The 15-digit reference used above, from two much finer meshes of different kinds."""
    a = solve_periodic(vdp(), {"mu": 1.0}, guess=[2.0, 0.0], period=6.6, transcription=Collocation(100, 8),
                       solver=Newton(), backend=BACKEND)
    b = solve_periodic(vdp(), {"mu": 1.0}, guess=a, transcription=MultipleShooting(100, 40), solver=Newton(),
                       backend=BACKEND)
    assert abs(a.period - 6.663286859323130) <= 1e-13 and abs(b.period - 6.663286859323130) <= 2e-11


# --- input validation and failures -------------------------------------------------------------------------------
def test_bad_input_raises_naming_the_argument(vdp_ode):
    with pytest.raises(FlycasError, match="period"):
        solve_periodic(vdp_ode, {"mu": 1.0}, guess=[2.0, 0.0])
    with pytest.raises(FlycasError, match="guess"):
        solve_periodic(vdp_ode, {"mu": 1.0}, period=6.6)
    with pytest.raises(FlycasError, match="mux"):
        solve_periodic(vdp_ode, {"mux": 1.0}, guess=[2.0, 0.0], period=6.6)
    with pytest.raises(FlycasError, match="shape"):
        solve_periodic(vdp_ode, {"mu": 1.0}, guess=[2.0, 0.0, 1.0], period=6.6)
    with pytest.raises(FlycasError, match="conditions"):
        solve_periodic(vdp_ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.6, free=["mu"])
    with pytest.raises(FlycasError, match="not a condition"):
        solve_periodic(vdp_ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.6, free=["mu"], conditions={"amp": 1})
    with pytest.raises(FlycasError, match="period"):
        solve_periodic(oscillator(), {"F": 1, "T": 1}, period=2.0)
    with pytest.raises(FlycasError, match="phase"):
        solve_periodic(oscillator(), {"F": 1, "T": 1}, phase="poincare")
    x = ca.SX.sym("x", 2)
    with pytest.raises(FlycasError, match="inputs"):
        PeriodicODE.autonomous(ca.Function("g", [x], [2 * x]))  # no parameter input
    with pytest.raises(FlycasError, match="names"):
        PeriodicODE.autonomous(ca.Function("g", [x, ca.SX.sym("p")], [2 * x]), ["a", "b", "c"])


@pytest.mark.parametrize("guess,period,max_iter", [([40.0, 3.0], 0.3, 2), ([2.0, 0.0], 6.5, 1)],
                         ids=["diverging", "stopped-early"])
def test_failed_solve_is_a_result_not_an_exception(vdp_ode, guess, period, max_iter):
    """A diverging solve (non-finite iterates) and one stopped by its iteration limit while finite: both are
    results with success False, never an exception and never an answer."""
    sol = solve_periodic(vdp_ode, {"mu": 1.0}, guess=guess, period=period, transcription=Collocation(10, 2),
                         solver=Newton(max_iter=max_iter), backend=BACKEND)
    assert sol.success is False
    assert "did not converge" in sol.message and sol.status


# --- the system Jacobian by the chain rule through the intervals = CasADi's AD ------------------------------------
def _system_and_inputs(ode, free, conditions, phase, seed=3, tr=MultipleShooting(7, 3)):
    """A system and arbitrary inputs (the identity of the two Jacobians holds at every point)."""
    from flycas.periodic.conditions import check_free_conditions
    from flycas.periodic.system import periodic_system

    free_idx, cond_names, _ = check_free_conditions(ode, free, conditions)
    system = periodic_system(ode, tr, BACKEND, free_idx, cond_names, phase)
    rng = np.random.default_rng(seed)
    p = 1.0 + 0.3 * rng.standard_normal(ode.n_p)
    e = rng.standard_normal(ode.n_p)
    e[list(free_idx)] = 0.0  # as solve_periodic passes it: free entries are unknowns, not a direction
    mesh = np.r_[0.0, np.sort(rng.uniform(0.0, 1.0, system.N - 1)), 1.0]  # non-uniform: the mesh is an input too
    inputs = system.inputs(p, rng.standard_normal(len(cond_names)), rng.standard_normal(system.n_ref), (), 1.3,
                           (), (), mesh)
    return system, (0.5 * rng.standard_normal(system.nu), *inputs.args()), e


CHAIN_RULE_CASES = {
    "autonomous, integral phase": (vdp(), (), {}, IntegralPhase()),
    "autonomous, free mu, period condition, Poincare phase": (vdp(), ("mu",), {"period": 7.0}, PoincarePhase()),
    "forced, nothing free": (oscillator(), (), {}, None),
    "forced, free amplitude, average condition": (oscillator(), ("F",), {"mean_x2": 0.01}, None),
    "forced, free period, average condition": (oscillator(), ("T",), {"mean_x2": 0.01}, None),
}


@pytest.mark.parametrize("tr", [MultipleShooting(7, 3), Collocation(6, 3, adapt=False)], ids=["shooting", "collocation"])
@pytest.mark.parametrize("case", CHAIN_RULE_CASES)
def test_chain_rule_jacobian_is_casadis_ad_jacobian(case, tr):
    """FJ and the Newton Jacobian (assembled from the intervals' hand-differentiated RK4 steps and the block-sparse
    chain rule) against CasADi's AD of the whole residual, with one direction column: the same partial derivatives
    summed in another order, so equal to round-off (1e-12 relative; a wrong term, sign or column is O(1))."""
    ode, free, conditions, phase = CHAIN_RULE_CASES[case]
    system, args, e = _system_and_inputs(ode, free, conditions, phase, tr=tr)
    chain, ad = system.FJ(*args, e), system.FJ_ad(*args, e)
    for name, a, b in zip(("F", "J", "q"), chain, ad):
        a, b = np.asarray(ca.DM(a).full()), np.asarray(ca.DM(b).full())
        assert a.shape == b.shape
        assert np.max(np.abs(a - b), initial=0.0) <= 1e-12 * (1.0 + np.max(np.abs(b), initial=0.0)), name
    J_ad = ca.Function("J_ad", [system.u_sym, *system.param_syms], [ca.jacobian(system.G_sym, system.u_sym)])
    J_newton, F_newton = system.newton_jacobian()(*args)
    ref = np.asarray(J_ad(*args).full())
    assert np.max(np.abs(J_newton.full() - ref)) <= 1e-12 * (1.0 + np.max(np.abs(ref)))
    assert np.max(np.abs(F_newton.full() - chain[0].full())) <= 1e-12 * (1.0 + np.max(np.abs(chain[0].full())))
    if np.any(e):  # the direction column is not trivially zero (it is when every parameter is free)
        assert np.any(np.asarray(chain[1].full())[:, -1])
