"""Floquet methods (periodic Schur vs the explicit product) on factors with exact multipliers."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from flycas.orbit import paper_alpha
from flycas.periodic.floquet import monodromy, multipliers, trivial_index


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


def test_monodromy_is_the_time_ordered_product():
    """M = J_{N-1} ... J_0 equals the exact flow map over the period, Q0 exp(L) Q0^T, for non-commuting factors."""
    lams = np.array([0.5, -0.2, 0.1, -1.0])
    factors = exact_linear_periodic_factors(lams, N=7, seed=3)
    Q0 = np.linalg.qr(np.random.default_rng(3).normal(size=(4, 4)))[0]
    assert np.allclose(monodromy(factors), Q0 @ np.diag(np.exp(lams)) @ Q0.T, atol=1e-12)
    assert not np.allclose(factors[0] @ factors[1], factors[1] @ factors[0])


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


def test_trivial_multiplier_identified_by_its_eigenvector():
    """Two multipliers near 1 (as at a fold): the trivial one is the one whose eigenvector is the flow direction."""
    V = np.array([[1.0, 1.0], [0.0, 1.0]])
    M = V @ np.diag([1.0 + 1e-5, 1.0 - 2e-5]) @ np.linalg.inv(V)
    res = multipliers([M], "schur")
    flow = V[:, 1]
    assert res.multipliers[trivial_index(res, flow)] == pytest.approx(1.0 - 2e-5, abs=1e-12)
    assert res.multipliers[trivial_index(res, V[:, 0])] == pytest.approx(1.0 + 1e-5, abs=1e-12)


def test_trivial_multiplier_identified_whatever_the_eigenvectors_phase_and_scale():
    """An eigenvector is defined up to a nonzero complex factor; LAPACK's choice (real, unit norm) is one of many.
    With the columns multiplied by arbitrary complex factors -- the flow direction's by a phase e^{2.5 i} (negative
    real part), the other one scaled up 100 times -- the trivial multiplier is still the one whose eigenvector is
    the flow direction, in both configurations of the fold test above."""
    import dataclasses

    V = np.array([[1.0, 1.0], [0.0, 1.0]])
    M = V @ np.diag([1.0 + 1e-5, 1.0 - 2e-5]) @ np.linalg.inv(V)
    res = multipliers([M], "schur")
    for k_triv, flow in ((1, V[:, 1]), (0, V[:, 0])):
        want = 1.0 + 1e-5 if k_triv == 0 else 1.0 - 2e-5
        i_triv = int(np.argmin(np.abs(res.multipliers - want)))
        factors = np.where(np.arange(2) == i_triv, np.exp(2.5j), 100.0 * np.exp(-0.7j))
        scrambled = dataclasses.replace(res, eigenvectors=res.eigenvectors * factors)
        # still eigenvectors of M: the factors changed nothing but the representation
        assert np.allclose(M @ scrambled.eigenvectors, scrambled.eigenvectors * res.multipliers, atol=1e-10)
        assert trivial_index(scrambled, flow) == trivial_index(res, flow) == i_triv
        assert trivial_index(scrambled, -3.0 * flow) == i_triv  # and whatever the flow direction's sign and size


def test_autonomous_multipliers_whatever_the_flow_vectors_scale():
    """Factors J_k that map flow vectors f_k exactly onto f_{k+1} (f_N = f_0): the monodromy maps f_0 onto itself,
    so 1 is a multiplier with eigenvector f_0.  The flow may be given at any positive multiples: with every f_k
    rescaled by an arbitrary factor in [0.01, 100] the multipliers, the trivial one's index and its (unit)
    eigenvector are unchanged; the trivial multiplier is 1 to round-off and the others are the remaining
    eigenvalues of the explicit product."""
    from flycas.periodic.floquet import autonomous_multipliers

    rng = np.random.default_rng(7)
    n, N = 4, 12
    f = rng.normal(size=(N, n))
    J = []
    for k in range(N):
        B = 1.3 * np.eye(n) + 0.3 * rng.normal(size=(n, n))  # a complex pair outside the circle, 1 not the largest
        fk, fn = f[k], f[(k + 1) % N]
        J.append(B + np.outer(fn - B @ fk, fk) / (fk @ fk))  # B corrected along f_k: J_k f_k = f_{k+1}
    ref = autonomous_multipliers(J, list(f))
    scaled = autonomous_multipliers(J, list(f * rng.uniform(0.01, 100.0, size=(N, 1))))
    assert abs(ref.multipliers[ref.trivial] - 1.0) <= 1e-10 and ref.trivial > 0, ref.multipliers
    assert scaled.trivial == ref.trivial
    assert np.max(np.abs(scaled.multipliers - ref.multipliers) / np.abs(ref.multipliers)) <= 1e-10
    full = np.linalg.eigvals(monodromy(J))
    for m in np.delete(ref.multipliers, ref.trivial):
        assert np.min(np.abs(full - m)) <= 1e-8 * max(1.0, abs(m)), (m, full)
    for r in (ref, scaled):
        v = r.eigenvectors[:, r.trivial]
        assert abs(np.linalg.norm(v) - 1.0) <= 1e-12 and abs(abs(v @ f[0]) / np.linalg.norm(f[0]) - 1.0) <= 1e-12
