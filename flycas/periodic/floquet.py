"""Floquet multipliers from a periodic product of interval Jacobians.

Over one period the linearised Poincare map is the monodromy matrix M = J_{N-1} ... J_1 J_0, where J_k is the
exact Jacobian (from AD) of the discretised flow over interval k.  Its eigenvalues are the Floquet multipliers mu;
the orbit is stable iff all |mu| < 1 (docs/MODEL.md; the paper's eq 2.20 reports exp(mu - 1) instead).

Two methods, selected by name:

``"product"``
    Form M explicitly and take ``numpy.linalg.eig``.  Cost O(N n^3), simple.  Accuracy: backward stable for M, so
    each multiplier has an absolute error of about eps * ||M|| -- multipliers much smaller than the largest one
    lose their relative accuracy (a multiplier 1e-13 beside one of 1e13 is pure noise).
``"schur"`` (default)
    Periodic Schur decomposition of the factors without forming the product: SLICOT MB03VD (periodic Hessenberg
    reduction), MB03VY (the orthogonal factors) and MB03WD (periodic QR iteration), through ``slycot``.  Cost
    O(N n^3) as well, with a larger constant.  Accuracy: backward stable in every factor, so each multiplier is
    computed to a relative accuracy of about N eps times its condition number; multipliers spanning e^{+-30} are
    all obtained to round-off (Bojanczyk, Golub & Van Dooren 1992; Hench & Laub 1994).

Eigenvectors are those of the explicit product (they are needed for the leading, unstable modes, which the
product resolves well).

Autonomous orbits (:func:`autonomous_multipliers`): the trivial multiplier is deflated before the nontrivial ones
are computed.  The interval Jacobian J_k maps the flow direction f(x_k) to f(x_{k+1}) (up to the discretisation
error), so in the orthonormal bases Q_k = [f(x_k) / |f(x_k)|, V_k] the factors are block upper triangular,
Q_{k+1}^T J_k Q_k = [[a_k, b_k], [c_k, D_k]] with c_k of the order of the discretisation error: the nontrivial
multipliers are those of the periodic product of the (n-1) x (n-1) blocks D_k (dropping c_k changes them at second
order), and the trivial one is the eigenvalue of the undeflated product nearest prod a_k.  Of the two sets of
nontrivial multipliers -- the undeflated periodic Schur decomposition's (exact eigenvalues of the discrete
monodromy, where resolved) and the deflated ones -- the one whose product is closer to the exact determinant
det M = prod_k det J_k is reported; a planar orbit's one nontrivial multiplier is det M / mu_trivial exactly.  This matters for strongly contracting or relaxation orbits, whose
nontrivial multipliers are many orders of magnitude below 1 and whose periodic eigenvalue problem, undeflated, is so
ill-conditioned that even the periodic Schur decomposition loses them (measured: FitzHugh-Nagumo, eps = 0.08, a
multiplier 1.8e-17 returned as 0; deflated: 1.80677e-17, the exact eigenvalue of the product of the same factors
to 4e-9; the shortest Lorenz orbit: the undeflated one is right to 1e-12, the deflated one to 5e-6).  Products
are accumulated in logarithms (``log_abs``), so that a multiplier neither underflows nor loses digits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import FlycasError

__all__ = ["FloquetResult", "monodromy", "multipliers", "METHODS", "trivial_index", "autonomous_multipliers"]

METHODS = ("schur", "product")


@dataclass(frozen=True)
class FloquetResult:
    """Multipliers mu (sorted by decreasing modulus), right eigenvectors of M (columns), the method used, and M.

    From ``autonomous_multipliers`` also: ``trivial`` (the trivial multiplier's index), ``log_abs`` (log |mu|),
    ``deflation_error`` and ``determinant_miss`` = |sum_i log |mu_i| - log |det M||, with log |det M| = sum_k
    log |det J_k| factor by factor (no product formed): round-off when every multiplier is resolved.  Where it is
    not, the multipliers far below the largest are not to be trusted beyond their product: a strongly contracting
    orbit's periodic eigenvalue problem can be so ill-conditioned that no backward-stable method resolves them
    (measured on exactly built factors: a multiplier 1e-25 returned as 1.02e-20, a miss of 11.5)."""

    multipliers: np.ndarray
    eigenvectors: np.ndarray
    method: str
    monodromy: np.ndarray
    trivial: int | None = None
    log_abs: np.ndarray | None = None
    deflation_error: float | None = None
    determinant_miss: float | None = None

    @property
    def max_abs(self) -> float:
        return float(np.max(np.abs(self.multipliers)))

    @property
    def stable(self) -> bool:
        return self.max_abs < 1.0


def monodromy(factors: Sequence[np.ndarray]) -> np.ndarray:
    """M = J_{N-1} ... J_0 for factors given in time order [J_0, ..., J_{N-1}]."""
    n = factors[0].shape[0]
    M = np.eye(n)
    for J in factors:
        M = J @ M
    return M


def _sorted(mu: np.ndarray) -> np.ndarray:
    order = np.lexsort((-mu.imag, -np.abs(mu)))
    return mu[order]


def _schur_eigenvalues(factors: Sequence[np.ndarray]) -> np.ndarray:
    import slycot

    n = factors[0].shape[0]
    p = len(factors)
    # SLICOT's product is A_1 A_2 ... A_p with A_1 leftmost: A_j = J_{p-j}.
    A = np.empty((n, n, p), order="F")
    for j in range(p):
        A[:, :, j] = factors[p - 1 - j]
    if n == 1:
        return np.array([np.prod([f[0, 0] for f in factors])], dtype=complex)
    HQ, tau = slycot.mb03vd(n, 1, n, A)
    Q = slycot.mb03vy(n, 1, n, HQ, tau)
    H = np.array(HQ, order="F")
    # keep the Hessenberg (first factor) and triangular (the others) parts only
    H[:, :, 0] = np.triu(H[:, :, 0], -1)
    if p > 1:
        H[:, :, 1:] = np.where(np.triu(np.ones((n, n), dtype=bool))[:, :, None], H[:, :, 1:], 0.0)
    _, _, w = slycot.mb03wd("E", "N", n, 1, n, 1, n, H, Q)
    return np.asarray(w, dtype=complex)


def multipliers(factors: Sequence[np.ndarray], method: str = "schur") -> FloquetResult:
    """Floquet multipliers of the periodic product of ``factors`` = [J_0, ..., J_{N-1}] (time order).

    Parameters
    ----------
    factors : sequence of (n, n) arrays, the interval Jacobians in time order
    method : ``"schur"`` (periodic Schur, accurate to round-off for every multiplier) or ``"product"``
        (eigenvalues of the explicit product; loses multipliers far below the largest)

    Returns
    -------
    FloquetResult
    """
    if method not in METHODS:
        raise FlycasError(f"Floquet method {method!r}: expected one of {METHODS}")
    factors = [np.asarray(J, dtype=float) for J in factors]
    if not factors or any(J.ndim != 2 or J.shape[0] != J.shape[1] or J.shape != factors[0].shape for J in factors):
        raise FlycasError("factors must be a non-empty sequence of square matrices of one size")
    M = monodromy(factors)
    if not np.all(np.isfinite(M)):
        raise FloatingPointError("the monodromy matrix has non-finite entries")
    w, V = np.linalg.eig(M)
    if method == "schur":
        mu = _sorted(_schur_eigenvalues(factors))
    else:
        mu = _sorted(w)
    # eigenvectors matched to the reported multipliers (nearest eigenvalue of the product)
    order = [int(np.argmin(np.abs(w - m))) for m in mu]
    return FloquetResult(mu, V[:, order], method, M)


def trivial_index(result: FloquetResult, direction: np.ndarray, tol: float = 1e-3) -> int:
    """Index of the trivial multiplier of an autonomous orbit: the one whose eigenvector is the flow direction.

    Time shifts of an autonomous orbit are orbits, so the monodromy matrix maps the tangent f(x(0)) to itself: one
    multiplier is exactly 1 (to the accuracy of the transcription), with eigenvector ``direction`` = f(x(0)).
    Among the multipliers within ``tol`` of 1 (all of them if none is) the one whose eigenvector is best aligned
    with ``direction`` is returned -- closeness to 1 alone would be ambiguous near a fold, where a second
    multiplier approaches 1.
    """
    mu = result.multipliers
    d = np.asarray(direction, dtype=float).ravel()
    near = np.flatnonzero(np.abs(mu - 1.0) <= tol)
    cand = near if len(near) else np.arange(len(mu))
    V = result.eigenvectors
    align = [abs(np.vdot(V[:, i], d)) / max(np.linalg.norm(V[:, i]) * np.linalg.norm(d), 1e-300) for i in cand]
    return int(cand[int(np.argmax(align))])


def _householders(V: np.ndarray) -> np.ndarray:
    """(N, n, n): for each row v of V (N, n) an orthogonal matrix whose first column is v / |v| (a Householder
    reflection; the identity where v is already along e_1)."""
    N, n = V.shape
    U = V / np.linalg.norm(V, axis=1, keepdims=True)
    U[:, 0] -= 1.0
    nu = np.einsum("ki,ki->k", U, U)
    ok = nu >= 1e-30
    Q = np.broadcast_to(np.eye(n), (N, n, n)).copy()
    Q[ok] -= 2.0 * U[ok, :, None] * U[ok, None, :] / nu[ok, None, None]
    return Q


def autonomous_multipliers(factors: Sequence[np.ndarray], flow: Sequence[np.ndarray],
                           method: str = "schur") -> FloquetResult:
    """Floquet multipliers of an autonomous orbit with the trivial one deflated (module docstring).

    Parameters
    ----------
    factors : the interval Jacobians [J_0, ..., J_{N-1}] (time order)
    flow : the flow direction f(x_k) at the start of every interval, [f_0, ..., f_{N-1}] (any positive multiples)
    method : the method for the nontrivial multipliers ('schur' or 'product')

    Returns
    -------
    FloquetResult with ``trivial`` the index of the trivial multiplier, ``log_abs`` log |mu| of every multiplier
    (exact for a planar orbit even where mu underflows) and ``deflation_error`` max_k |c_k|_2 / max|J_k| (how far
    the factors are from mapping the flow onto itself: the discretisation's consistency in the flow direction; c_k
    is the component of J_k f_k / |f_k| orthogonal to f_{k+1}, max|J_k| the largest entry of J_k).
    """
    if method not in METHODS:
        raise FlycasError(f"Floquet method {method!r}: expected one of {METHODS}")
    factors = [np.asarray(J, dtype=float) for J in factors]
    n = factors[0].shape[0]
    flow = [np.asarray(f, dtype=float).ravel() for f in flow]
    if len(flow) != len(factors) or any(not np.linalg.norm(f) > 0 for f in flow) or n < 2:
        return multipliers(factors, method)
    Q = _householders(np.array(flow))
    F = np.array(factors)
    # J~_k = Q_{k+1}^T J_k Q_k for every interval at once (one stacked product instead of a Python loop per block)
    Jt = np.matmul(np.matmul(np.swapaxes(np.roll(Q, -1, axis=0), 1, 2), F), Q)
    a = Jt[:, 0, 0]
    with np.errstate(divide="ignore"):
        log_a = float(np.sum(np.log(np.abs(a))))
    sign_a = float(np.prod(np.copysign(1.0, a)))
    D = list(Jt[:, 1:, 1:])
    # |c_k|: the part of J_k f_k / |f_k| off f_{k+1} (a 2-norm: independent of the basis V_k of the complement)
    c_rel = float(np.max(np.linalg.norm(Jt[:, 1:, 0], axis=1) / np.maximum(np.max(np.abs(F), axis=(1, 2)), 1e-300)))
    if n > 2:
        nontriv = multipliers(D, method).multipliers
        with np.errstate(divide="ignore"):
            log_nt = np.log(np.abs(nontriv))
    # the determinant of the discrete monodromy, exactly (in logarithms): det M = prod_k det J_k
    signs, logdets = np.linalg.slogdet(F)
    log_det, sign_det = float(np.sum(logdets)), float(np.prod(signs))
    # the trivial multiplier from the undeflated problem: its eigenvalue nearest prod a_k (well conditioned, and not
    # moved by the basis' misalignment with the discrete flow, which prod a_k is: Stuart-Landau, RK4 40 x 10,
    # 1 - 9.7e-8 against 1 - 4e-10)
    mu_d = complex(sign_a * math.exp(log_a))
    full = np.asarray(_schur_eigenvalues(factors) if method == "schur" else np.linalg.eigvals(monodromy(factors)))
    k = int(np.argmin(np.abs(full - mu_d)))
    mu_triv = complex(full[k]) if abs(full[k] - mu_d) <= 1e-3 * max(1.0, abs(mu_d)) else mu_d
    if abs(mu_triv.imag) <= 1e-12:
        mu_triv = complex(mu_triv.real, 0.0)
    log_a = math.log(abs(mu_triv))
    if n == 2:
        # one nontrivial multiplier: exactly det M / mu_trivial (the identity holds for the discrete monodromy)
        log_nt = np.array([log_det - log_a])
        with np.errstate(over="ignore"):  # inf (then refused with M below), not an OverflowError
            nontriv = np.array([sign_det * math.copysign(1.0, mu_triv.real) * np.exp(log_nt[0])], dtype=complex)
    else:
        # the undeflated periodic Schur multipliers are the exact eigenvalues of the discrete monodromy where they
        # are resolved, the deflated ones where not (far below the largest): the set whose product is closer to
        # the exact determinant is taken
        rest = np.delete(full, k) if mu_triv == complex(full[k]) else full[np.argsort(np.abs(full - mu_d))[1:]]
        with np.errstate(divide="ignore"):
            miss_u = abs(float(np.sum(np.log(np.abs(rest)))) + log_a - log_det)
            miss_d = abs(float(np.sum(log_nt)) + log_a - log_det)
        if miss_u <= miss_d:
            nontriv = np.asarray(rest, dtype=complex)
            with np.errstate(divide="ignore"):
                log_nt = np.log(np.abs(nontriv))
    mu = np.r_[[mu_triv], nontriv]
    logs = np.r_[[log_a], log_nt]
    miss = abs(float(np.sum(logs)) - log_det)  # nan (-inf - -inf) for an exactly singular factor: none to measure
    order = np.lexsort((-mu.imag, -logs))
    mu, logs = mu[order], logs[order]
    trivial = int(np.flatnonzero(order == 0)[0])
    M = monodromy(factors)
    if not np.all(np.isfinite(M)):
        raise FloatingPointError("the monodromy matrix has non-finite entries")
    w, V = np.linalg.eig(M)
    idx = [int(np.argmin(np.abs(w - m))) for m in mu]
    V = V[:, idx].copy()
    # the trivial multiplier's eigenvector is the flow direction itself
    V[:, trivial] = flow[0] / np.linalg.norm(flow[0])
    return FloquetResult(mu, V, method, M, trivial, logs, c_rel, None if math.isnan(miss) else miss)
