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
    """No factors, factors of two sizes, a non-square or a one-dimensional factor: a FlycasError that says what is
    expected; an unknown method is named with the known ones."""
    from flycas.errors import FlycasError

    for bad in ([], [np.eye(2), np.eye(3)], [np.ones((2, 3))], [np.ones((2, 3)), np.ones((2, 3))], [np.ones(3)],
                [np.eye(2), np.ones((2, 3))]):
        with pytest.raises(FlycasError, match="^factors must be a non-empty sequence of square matrices of one size$"):
            multipliers(bad, "schur")
    with pytest.raises(FlycasError, match=r"^Floquet method 'qr': expected one of \('schur', 'product'\)$"):
        multipliers([np.eye(2)], "qr")


def test_a_monodromy_that_overflows_is_an_error_not_a_result():
    """Finite factors whose product overflows (1e200 I twice) or a non-finite factor: FloatingPointError, not
    multipliers of inf; a finite result carries its monodromy matrix."""
    for factors in ([1e200 * np.eye(2)] * 2, [np.array([[np.inf, 0.0], [0.0, 1.0]])]):
        with pytest.raises(FloatingPointError, match="^the monodromy matrix has non-finite entries$"), \
                np.errstate(over="ignore", invalid="ignore"):
            multipliers(factors, "product")
    J = [np.array([[1.0, 2.0], [0.0, 0.5]]), np.array([[0.0, 1.0], [1.0, 0.0]])]
    assert np.array_equal(multipliers(J, "product").monodromy, J[1] @ J[0])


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


# --- autonomous_multipliers on factors built with exact multipliers ------------------------------------------------

def _basis(f, rng):
    """An orthogonal matrix whose first column is f / |f| (QR of [f, random columns], signs fixed)."""
    n = len(f)
    Q, R = np.linalg.qr(np.column_stack([f, rng.normal(size=(n, n - 1))]))
    Q[:, 0] *= np.sign(R[0, 0])
    return Q


def _deflatable_factors(flow, diag, c=None, seed=0, b=0.3, D=None):
    """J_k = Q_{k+1} [[a_k, b_k], [c_k, D_k]] Q_k^T, Q_k's first column f_k / |f_k|, a_k = |f_{k+1}| / |f_k|.

    With c = 0, J_k f_k = f_{k+1} exactly and the factors are block upper triangular in these bases: the monodromy's
    multipliers are prod_k a_k = 1 (eigenvector f_0) and the eigenvalues of prod_k D_k, here prod_k diag[k, i]
    exactly (D_k upper triangular with diagonal diag[k]; or the blocks ``D`` given).  Returns the factors and the
    (N, n-1) c_k used."""
    rng = np.random.default_rng(seed)
    flow = np.asarray(flow, dtype=float)
    N, n = flow.shape
    Q = [_basis(f, rng) for f in flow]
    c = np.zeros((N, n - 1)) if c is None else np.asarray(c, dtype=float)
    J = []
    for k in range(N):
        kn = (k + 1) % N
        Jt = np.zeros((n, n))
        Jt[0, 0] = np.linalg.norm(flow[kn]) / np.linalg.norm(flow[k])
        Jt[0, 1:] = b * rng.normal(size=n - 1)
        Jt[1:, 0] = c[k]
        Jt[1:, 1:] = D[k] if D is not None else np.diag(diag[k]) + np.triu(b * rng.normal(size=(n - 1, n - 1)), 1)
        J.append(Q[kn] @ Jt @ Q[k].T)
    return J, c


def _flow(N, n, seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(N, n)) * rng.uniform(0.1, 10.0, size=(N, 1))


def _per_factor(products, N):
    """(N, m) diagonals whose products over the N factors are ``products`` (signs carried by the first factor)."""
    products = np.asarray(products, dtype=float)
    d = np.tile(np.abs(products) ** (1.0 / N), (N, 1))
    d[0] *= np.sign(products)
    return d


def _exact_log_det(J):
    """log |det prod_k J_k| in exact rational arithmetic (3 x 3 factors): an independent reference."""
    from fractions import Fraction

    d = Fraction(1)
    for A in J:
        a = [[Fraction(x) for x in row] for row in A]
        d *= (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
              + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
    return math.log(abs(d.numerator)) - math.log(d.denominator)


@pytest.mark.parametrize("method", ["schur", "product"])
@pytest.mark.parametrize("seed, resolved", [(1, True), (2, False)])
def test_strongly_contracting_orbit_multipliers_and_their_determinant_miss(method, seed, resolved):
    """Block-triangular factors with nontrivial multipliers -0.4 and 1e-25 (and the trivial 1): the trivial and the
    -0.4 multipliers, their log |mu| and eigenvectors are exact to round-off, sorted by decreasing modulus, and the
    deflation error of factors that map the flow exactly onto itself is round-off.  The 1e-25 multiplier of these
    floating-point factors is 1e-25 to 1e-14 (their exact determinant); depending on the factors a backward-stable
    method resolves it (seed 1, periodic Schur: 8e-12) or not (seed 2: 1.02e-20, the undeflated and the deflated
    problem alike) -- and ``determinant_miss``, measured against the exact determinant, says which."""
    from flycas.periodic.floquet import autonomous_multipliers

    N = 20
    flow = _flow(N, 3, 1)
    J, _ = _deflatable_factors(flow, _per_factor([1e-25, -0.4], N), seed=seed)
    res = autonomous_multipliers(J, list(flow), method=method)
    assert res.method == method and res.trivial == 0
    assert abs(res.multipliers[0] - 1.0) <= 1e-12 and abs(res.multipliers[1] + 0.4) <= 1e-12
    assert np.allclose(res.multipliers.imag, 0.0) and np.allclose(res.log_abs[:2], np.log([1.0, 0.4]), atol=1e-12)
    assert res.log_abs[2] == pytest.approx(math.log(abs(res.multipliers[2])), abs=1e-12)
    assert res.deflation_error <= 1e-14
    exact_miss = abs(float(np.sum(res.log_abs)) - _exact_log_det(J))
    assert res.determinant_miss == pytest.approx(exact_miss, abs=1e-9)
    small = abs(res.multipliers[2].real / 1e-25 - 1)
    if resolved and method == "schur":
        assert small <= 1e-9 and res.determinant_miss <= 1e-9
    if not resolved:
        assert small > 1e3 and res.determinant_miss > math.log(1e3)
    M = monodromy(J)
    assert np.array_equal(res.monodromy, M)
    for i in (0, 1):  # the resolved modes' eigenvectors (the 1e-25 one is below M's round-off)
        v = res.eigenvectors[:, i]
        assert np.linalg.norm(M @ v - res.multipliers[i] * v) <= 1e-12 * np.linalg.norm(v)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_planar_nontrivial_multiplier_is_det_m_even_where_it_underflows(sign):
    """n = 2: the one nontrivial multiplier is det M / mu_trivial = prod_k det J_k, with its sign, exactly; its
    log |mu| is exact even for a multiplier of 1e-400, which underflows to 0 (relaxation orbits)."""
    from flycas.periodic.floquet import autonomous_multipliers

    for log10, N in ((-3.0, 16), (-400.0, 400)):  # per factor det J_k = 10^(log10 / N): 0.65 and 0.1
        diag = np.full((N, 1), 10.0 ** (log10 / N))
        diag[3] *= sign
        J, _ = _deflatable_factors(_flow(N, 2, 2), diag, seed=2)
        res = autonomous_multipliers(J, list(_flow(N, 2, 2)))
        assert res.trivial == 0 and abs(res.multipliers[0] - 1.0) <= 1e-12
        assert res.log_abs[1] == pytest.approx(log10 * math.log(10.0), abs=1e-9)
        want = sign * 10.0 ** log10
        assert res.multipliers[1] == pytest.approx(want, rel=1e-9, abs=0.0 if log10 > -300 else 1e-320)
        assert math.copysign(1.0, res.multipliers[1].real) == sign


def test_misaligned_flow_gives_the_exact_eigenvalues_and_its_size_as_deflation_error():
    """Factors that do not map the flow exactly onto itself (c_k != 0, a discretisation error): the reported
    multipliers are the eigenvalues of the discrete monodromy itself, the trivial one too (not prod a_k = 1, which the
    misalignment moves), and the deflation error is max_k |c_k|_2 / max|J_k| (the construction's c_k)."""
    from flycas.periodic.floquet import autonomous_multipliers

    rng = np.random.default_rng(4)
    N, n = 10, 4
    c = 1e-5 * rng.uniform(0.1, 1.0, size=(N, n - 1))
    c[6, 2] = 4e-5  # the largest c_k: interval 6, the complement's last direction
    flow = _flow(N, n, 4)
    J, c = _deflatable_factors(flow, _per_factor([0.5, -0.3, 0.2], N), c=c, seed=4)
    res = autonomous_multipliers(J, list(flow))
    w = np.linalg.eigvals(monodromy(J))
    assert all(np.min(np.abs(w - m)) <= 1e-12 for m in res.multipliers), (res.multipliers, w)
    mu_triv = res.multipliers[res.trivial]
    assert abs(mu_triv - 1.0) > 1e-9 and abs(mu_triv - 1.0) < 1e-3  # moved by the misalignment, and found
    want = np.max(np.linalg.norm(c, axis=1) / np.array([np.max(np.abs(Jk)) for Jk in J]))
    assert res.deflation_error == pytest.approx(want, rel=1e-9)
    # the deflation error is a relative size: the same for the factors scaled by 1e-3 (entries far below 1)
    small = autonomous_multipliers([1e-3 * Jk for Jk in J], list(flow))
    assert small.deflation_error == pytest.approx(want, rel=1e-9)


def test_trivial_multiplier_is_the_one_along_the_flow_whatever_its_value():
    """Factors that map f_k onto s f_{k+1}: the monodromy maps f_0 onto s^N f_0, and s^N = 1.5 is reported as the
    trivial multiplier (with the flow direction as eigenvector), the others unchanged."""
    from flycas.periodic.floquet import autonomous_multipliers

    N, n = 8, 3
    s = 1.5 ** (1.0 / N)
    flow = _flow(N, n, 5)
    J, _ = _deflatable_factors(flow, _per_factor([0.7, 0.2], N), seed=5)
    res = autonomous_multipliers([s * Jk for Jk in J], list(flow))
    assert res.multipliers[res.trivial] == pytest.approx(1.5, rel=1e-12) and res.trivial == 0
    assert np.allclose(np.delete(res.multipliers, res.trivial), 1.5 * np.array([0.7, 0.2]), rtol=1e-10)
    assert np.allclose(res.eigenvectors[:, res.trivial], flow[0] / np.linalg.norm(flow[0]), atol=1e-14)
    flow2 = _flow(N, 2, 5)  # planar: the nontrivial multiplier is det M / mu_trivial = 1.5^2 0.7 / 1.5
    J2, _ = _deflatable_factors(flow2, _per_factor([0.7], N), seed=5)
    res2 = autonomous_multipliers([s * Jk for Jk in J2], list(flow2))
    assert np.allclose(res2.multipliers, [1.5, 1.5 * 0.7], rtol=1e-12) and res2.trivial == 0
    assert np.allclose(res2.log_abs, np.log([1.5, 1.05]), rtol=0, atol=1e-12)


def test_complex_pair_of_an_autonomous_orbit_is_sorted_as_by_multipliers():
    """A complex nontrivial pair 0.8 e^{+-0.9 i} beside the trivial 1 and a real 0.3: the same order as
    :func:`multipliers` (decreasing modulus, then decreasing imaginary part), each an eigenvalue of the monodromy
    with its eigenvector."""
    from flycas.periodic.floquet import autonomous_multipliers

    N, n = 9, 4
    r, th = 0.8 ** (1.0 / N), 0.9 / N
    Dk = np.array([[r * math.cos(th), -r * math.sin(th), 0.2], [r * math.sin(th), r * math.cos(th), -0.1],
                   [0.0, 0.0, 0.3 ** (1.0 / N)]])
    flow = _flow(N, n, 6)
    J, _ = _deflatable_factors(flow, None, seed=6, D=[Dk] * N)
    res = autonomous_multipliers(J, list(flow))
    want = np.array([1.0, 0.8 * np.exp(0.9j), 0.8 * np.exp(-0.9j), 0.3])
    assert np.allclose(res.multipliers, want, rtol=1e-10, atol=0) and res.trivial == 0
    ref = multipliers(J).multipliers
    assert np.allclose(res.multipliers, ref, rtol=1e-10, atol=0)
    M = monodromy(J)
    for i in range(n):
        v = res.eigenvectors[:, i]
        assert np.linalg.norm(M @ v - res.multipliers[i] * v) <= 1e-10 * np.linalg.norm(v)


@pytest.mark.parametrize("method", ["schur", "product"])
def test_autonomous_multipliers_without_a_usable_flow_are_the_plain_multipliers(method):
    """A flow that cannot be deflated -- a zero flow vector (an equilibrium on the orbit), a flow list of another
    length than the factors, a scalar system -- gives :func:`multipliers`' result with the requested method and no
    trivial index."""
    from flycas.periodic.floquet import autonomous_multipliers

    N, n = 6, 3
    flow = _flow(N, n, 8)
    J, _ = _deflatable_factors(flow, _per_factor([0.5, 0.1], N), seed=8)
    plain = multipliers(J, method)
    zero = flow.copy()
    zero[2] = 0.0
    for fl, fac in ((zero, J), (flow[:-1], J), (np.ones((3, 1)), [np.array([[0.5]])] * 3)):
        res = autonomous_multipliers(fac, list(fl), method=method)
        want = plain if fac is J else multipliers(fac, method)
        assert res.trivial is None and res.log_abs is None and res.method == method
        assert np.array_equal(res.multipliers, want.multipliers)
    with pytest.raises(ValueError, match="'qr'.*expected one of"):
        autonomous_multipliers(J, list(flow), method="qr")


def test_autonomous_multipliers_of_a_single_interval():
    """One factor (single shooting): J maps f_0 onto itself; the multipliers are J's eigenvalues, the trivial one
    1."""
    from flycas.periodic.floquet import autonomous_multipliers

    flow = _flow(1, 3, 9)
    J, _ = _deflatable_factors(flow, np.array([[0.6, -0.25]]), seed=9)
    res = autonomous_multipliers(J, list(flow))
    assert np.allclose(res.multipliers, [1.0, 0.6, -0.25], rtol=1e-12) and res.trivial == 0


# --- trivial_index: closeness to 1 first, then alignment with the flow ----------------------------------------------

def _result(mu, V):
    from flycas.periodic.floquet import FloquetResult

    return FloquetResult(np.asarray(mu, dtype=complex), np.asarray(V, dtype=complex), "product", np.eye(len(mu)))


def test_trivial_index_prefers_a_multiplier_near_one_to_a_better_aligned_one():
    """A strongly contracting mode whose eigenvector is nearly the flow direction (0.25, direction (1, 0.01)) does
    not take the trivial index from the multiplier at 1 (direction (1, 0)), though the flow (1, 0.008) is better
    aligned with it: the multipliers within tol of 1 are the candidates (tol's default is 1e-3; a multiplier exactly
    tol away is within it)."""
    V = np.array([[1.0, 1.0], [0.0, 0.01]])
    d = np.array([1.0, 0.008])
    assert trivial_index(_result([1.0 + 1e-4, 0.25], V), d) == 0
    assert trivial_index(_result([1.0 - 2e-3, 0.25], V), d) == 1  # none within 1e-3: the best aligned of all
    assert trivial_index(_result([1.5, 0.25], V), d, tol=0.5) == 0  # exactly tol away (exact in binary)


def test_trivial_index_without_a_multiplier_near_one_is_the_best_aligned_whatever_the_scales():
    """No multiplier within tol of 1: the candidate whose eigenvector makes the smallest angle with the flow,
    independently of the eigenvectors' lengths (here 0.9 and 0.05, both below 1) and of the flow's."""
    V = np.array([[0.9, 0.05], [0.0, 0.0005]])  # directions (1, 0) and (1, 0.01)
    for d in (np.array([1.0, 0.008]), np.array([0.02, 0.00016])):
        assert trivial_index(_result([0.5, 0.25], V), d) == 1


@pytest.mark.parametrize("method", ["schur", "product"])
def test_a_state_reset_gives_an_exact_zero_multiplier_without_warnings(method):
    """A factor that resets a state (a zero column: J_0 = diag(1, 0.5, 0)) with the flow along e_1: the multipliers
    are exactly 1, (D^2)_00 / 2 = 0.415 and 0, log |0| = -inf, no RuntimeWarning from the logarithms (a flow already
    along e_1 needs no reflection), and no determinant miss can be measured (det M = 0)."""
    import warnings

    from flycas.periodic.floquet import autonomous_multipliers

    A = np.array([[1.0, 0.3, 0.1], [0.0, 0.9, 0.2], [0.0, 0.1, 0.7]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = autonomous_multipliers([np.diag([1.0, 0.5, 0.0]), A, A], [np.array([2.0, 0.0, 0.0])] * 3, method)
    assert np.allclose(res.multipliers, [1.0, 0.415, 0.0], rtol=1e-14, atol=0) and res.trivial == 0
    assert res.log_abs[2] == -np.inf and res.determinant_miss is None and res.deflation_error == 0.0


def test_a_planar_multiplier_that_overflows_is_refused_with_the_monodromy():
    """n = 2 with a nontrivial multiplier of 1e400 (an unstable relaxation orbit): log |mu| is finite, but the
    monodromy overflows, so the result is the FloatingPointError of a non-finite monodromy -- not an OverflowError
    of the exponential."""
    from flycas.periodic.floquet import autonomous_multipliers

    N = 400
    flow = _flow(N, 2, 12)
    J, _ = _deflatable_factors(flow, np.full((N, 1), 10.0), seed=12)
    with pytest.raises(FloatingPointError, match="^the monodromy matrix has non-finite entries$"), \
            np.errstate(over="ignore", invalid="ignore"):
        autonomous_multipliers(J, list(flow))


def test_a_flow_the_factors_do_not_follow_reports_prod_a_as_the_trivial_multiplier():
    """Flow vectors 3e-3 off the factors' invariant direction (c_k = 3e-3): no eigenvalue of the monodromy lies
    within 1e-3 of prod_k a_k = 1, so the trivial multiplier is reported as prod_k a_k itself (the deflated
    estimate), the others are n - 1 eigenvalues of M or of the deflated blocks, and the deflation error says how far
    the flow is from being followed."""
    from flycas.periodic.floquet import autonomous_multipliers

    N, n = 10, 4
    flow = _flow(N, n, 13)
    c = np.full((N, n - 1), 3e-3)
    J, c = _deflatable_factors(flow, _per_factor([0.5, -0.3, 0.2], N), c=c, seed=13)
    w = np.linalg.eigvals(monodromy(J))
    assert np.min(np.abs(w - 1.0)) > 1e-3  # the case: the eigenvalue near 1 moved by more than the window
    res = autonomous_multipliers(J, list(flow))
    assert len(res.multipliers) == n and res.trivial is not None
    assert res.multipliers[res.trivial] == pytest.approx(1.0, abs=1e-14)
    assert res.deflation_error == pytest.approx(np.max(np.linalg.norm(c, axis=1) / np.array(
        [np.max(np.abs(Jk)) for Jk in J])), rel=1e-9)
    nontriv = np.delete(res.multipliers, res.trivial)
    assert np.all(np.abs(np.abs(nontriv) - 1.0) > 0.4)  # none of them the moved eigenvalue near 1


@pytest.mark.parametrize("p", [1, 2, 3])
def test_periodic_schur_of_one_two_and_three_factors(p):
    """Few factors (single shooting, two intervals): the periodic Schur multipliers are the exact ones, e^{0.4},
    e^{-1.1}, e^{-2} (non-commuting factors), complex-typed like those of every size -- a 1 x 1 product too."""
    lams = np.array([0.4, -1.1, -2.0])
    factors = exact_linear_periodic_factors(lams, N=p, seed=p)
    res = multipliers(factors, "schur")
    assert res.multipliers.dtype == complex
    assert np.allclose(res.multipliers, np.exp(lams), rtol=1e-12, atol=0)
    one = multipliers([np.array([[0.5]])] * p, "schur")
    assert one.multipliers.dtype == complex and one.multipliers[0] == 0.5 ** p
