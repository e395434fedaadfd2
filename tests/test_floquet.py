"""Floquet methods and the BVP machinery on canonical problems with exact answers."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from flycas.floquet import monodromy, multipliers, paper_alpha
from flycas.orbit import Collocation, Ipopt, MultipleShooting, Newton, PeriodicODE, solve_periodic


def _rotation_planes(n, t, freqs):
    R = np.eye(n)
    for k, f in enumerate(freqs):
        c, s = math.cos(2 * math.pi * f * t), math.sin(2 * math.pi * f * t)
        i, j = 2 * k, 2 * k + 1
        R[np.ix_([i, j], [i, j])] = [[c, -s], [s, c]]
    return R


def exact_linear_periodic_factors(lams, N=40, seed=0):
    """Exact interval transition matrices of s' = A(t) s, A = Q L Q^T + Q' Q^T, Q(t) = Q0 R(t) (period 1).

    With s = Q y, y' = L y, so Phi(t1, t0) = Q(t1) exp(L (t1 - t0)) Q(t0)^T and the monodromy is
    Q0 exp(L) Q0^T: multipliers exp(lambda_i) exactly.
    """
    n = len(lams)
    rng = np.random.default_rng(seed)
    Q0 = np.linalg.qr(rng.normal(size=(n, n)))[0]
    freqs = [1, 2, 3][: n // 2]
    Q = lambda t: Q0 @ _rotation_planes(n, t, freqs)  # noqa: E731
    L = np.diag(lams)
    ts = np.linspace(0, 1, N + 1)
    return [Q(ts[k + 1]) @ expm(L * (ts[k + 1] - ts[k])) @ Q(ts[k]).T for k in range(N)]


def test_periodic_schur_resolves_multipliers_spanning_e_pm_30():
    lams = np.array([30.0, 17.0, 3.0, -3.0, -17.0, -30.0])
    factors = exact_linear_periodic_factors(lams)
    res = multipliers(factors, "schur")
    want = np.sort(np.exp(lams))[::-1]
    got = np.sort(np.abs(res.multipliers))[::-1]
    assert np.all(np.abs(got / want - 1) <= 1e-10), got / want - 1
    assert np.allclose(res.multipliers.imag, 0, atol=1e-10 * np.abs(res.multipliers))
    # the explicit product cannot: its small multipliers drown in eps * exp(30)
    prod = np.sort(np.abs(multipliers(factors, "product").multipliers))[::-1]
    assert np.max(np.abs(prod / want - 1)) > 1e-3


def test_complex_pairs_and_eigenvectors():
    # a rotation-dilation with a known complex pair
    th, r = 0.7, 1.3
    J = r ** 0.25 * np.array([[math.cos(th / 4), -math.sin(th / 4)], [math.sin(th / 4), math.cos(th / 4)]])
    res = multipliers([J] * 4, "schur")
    assert np.allclose(sorted(res.multipliers, key=lambda z: z.imag), [r * np.exp(-1j * th), r * np.exp(1j * th)],
                       rtol=1e-13)
    M = monodromy([J] * 4)
    for k in range(2):
        v = res.eigenvectors[:, k]
        assert np.allclose(M @ v, res.multipliers[k] * v, atol=1e-12)
    assert res.max_abs == pytest.approx(r) and not res.stable


def test_paper_alpha():
    assert np.allclose(paper_alpha(np.array([1.0, 1.06])), [1.0, math.exp(0.06)])


def test_bad_factors_rejected():
    with pytest.raises(ValueError):
        multipliers([], "schur")
    with pytest.raises(ValueError):
        multipliers([np.eye(2), np.eye(3)])
    with pytest.raises(ValueError, match="method"):
        multipliers([np.eye(2)], "qr")


# --- a forced oscillator with a known periodic orbit ------------------------------------------------------------
OMEGA0, ZETA, OMEGA = 3.0, 0.2, 2 * math.pi  # period 1


def oscillator_ode():
    """x'' + 2 zeta w0 x' + w0^2 x = F cos(w t), s = (x, x'); q' = x^2 (its mean is A^2 / 2)."""
    s, t, p = ca.SX.sym("s", 2), ca.SX.sym("t"), ca.SX.sym("p", 2)  # p = (F, period)
    ds = ca.vertcat(s[1], -2 * ZETA * OMEGA0 * s[1] - OMEGA0 ** 2 * s[0] + p[0] * ca.cos(OMEGA * t))
    rhs = ca.Function("osc", [s, t, p], [ds, s[0] ** 2])
    period = ca.Function("T", [p], [p[1]])
    return PeriodicODE(rhs, period, [1.0, 1.0], ("x", "xdot"), ("mean_x2",), key=("test-oscillator",))


def oscillator_exact(F):
    H = F / complex(OMEGA0 ** 2 - OMEGA ** 2, 2 * ZETA * OMEGA0 * OMEGA)  # x = Re(H e^{i w t})
    x0, v0 = H.real, (1j * OMEGA * H).real
    A = np.array([[0, 1], [-OMEGA0 ** 2, -2 * ZETA * OMEGA0]])
    mu = np.linalg.eigvals(expm(A * 1.0))
    return np.array([x0, v0]), abs(H) ** 2 / 2, mu


TRANSCRIPTIONS = [MultipleShooting(20, 10), Collocation(20, 4), Collocation(20, 3, "radau")]
SOLVERS = [Ipopt(), Newton()]


@pytest.mark.parametrize("tr", TRANSCRIPTIONS, ids=lambda t: t.key[0] + str(t.key[1:]))
@pytest.mark.parametrize("solver", SOLVERS, ids=lambda s: s.key[0])
def test_forced_oscillator_every_transcription_and_solver(tr, solver):
    ode = oscillator_ode()
    s_exact, mean_x2, mu_exact = oscillator_exact(1.5)
    sol = solve_periodic(ode, [1.5, 1.0], tr, solver, guess=[0.3, -0.2])
    assert sol.converged, sol.status
    tol = 1e-7 if tr.key[-1] != "radau" else 1e-5  # Radau IIA degree 3 is order 5, Legendre 4 order 8, RK4 4
    assert np.allclose(sol.s0, s_exact, atol=tol), (sol.s0, s_exact)
    assert sol.means[0] == pytest.approx(mean_x2, rel=tol * 10)
    mu = multipliers(sol.factors).multipliers
    assert np.allclose(sorted(mu, key=lambda z: z.imag), sorted(mu_exact, key=lambda z: z.imag), atol=tol)


@pytest.mark.parametrize("solver", SOLVERS, ids=lambda s: s.key[0])
def test_trim_of_a_free_parameter(solver):
    """Find the forcing amplitude F for which the mean of x^2 is 0.01 (exact: |H(F)|^2 / 2 = 0.01)."""
    ode = oscillator_ode()
    sol = solve_periodic(ode, [1.0, 1.0], MultipleShooting(20, 10), solver, free=[0], free_scale=[1.0],
                         conditions=[(0, 0.01)], guess=[0.0, 0.0])
    assert sol.converged
    H1 = 1.0 / abs(complex(OMEGA0 ** 2 - OMEGA ** 2, 2 * ZETA * OMEGA0 * OMEGA))
    F_exact = math.sqrt(0.02) / H1
    assert sol.p[0] == pytest.approx(F_exact, rel=1e-7)


def test_rk4_shooting_converges_at_fourth_order():
    ode = oscillator_ode()
    s_exact, _, _ = oscillator_exact(1.5)
    errs = []
    for steps in (2, 4, 8):
        sol = solve_periodic(ode, [1.5, 1.0], MultipleShooting(10, steps), Newton())
        errs.append(np.max(np.abs(sol.s0 - s_exact)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.7), orders
