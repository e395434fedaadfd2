"""Smooth stability constraints: "every eigenvalue of A has modulus < rho" as inequalities g(A, rho) > 0.

A periodic orbit is stable with margin rho when all its (nontrivial) Floquet multipliers -- the eigenvalues of the
monodromy matrix, or of a closed-loop map -- lie inside the circle |z| < rho.  The spectral radius max |mu| is not a
smooth function of the matrix (it has kinks where two multipliers exchange the lead or collide), so a
gradient-based NLP (IPOPT) cannot use it as a constraint.  Here the same set is written as finitely many smooth
inequalities in the entries of A: the Schur-Cohn/Jury conditions, in the form obtained through the bilinear map
to the left half plane (Jury 1964; Ogata, *Discrete-time control systems*, section 4-3):

1. the characteristic polynomial of N = A / rho, p(z) = det(z I - N) = sum_k c_k z^k (c_n = 1), by the
   Faddeev-LeVerrier recursion (division-free except by integers; smooth, polynomial in the entries of A);
2. the bilinear (Moebius) map z = (1 + s)/(1 - s), which sends |z| < 1 to Re s < 0:
   q(s) = (1 - s)^n p((1 + s)/(1 - s)) = sum_k c_k (1 + s)^k (1 - s)^(n - k), normalised to unit 2-norm;
3. the Lienard-Chipart form of the Routh-Hurwitz conditions on q, written a_0 s^n + a_1 s^(n-1) + ... + a_n
   (a_i = q_(n-i)): every coefficient ``a_i > 0`` and the Hurwitz minors ``Delta_(n-1), Delta_(n-3), ...`` (down
   to Delta_2) of the Hurwitz matrix ``H_ij = a_(2j-i)`` positive.

These n + 1 + floor((n - 1)/2) conditions (n + 1 coefficients, the minors) are all positive exactly
when every root of q is in the open left half plane (Lienard & Chipart 1914: with all coefficients positive,
the minors of one parity suffice), i.e. exactly when every eigenvalue of A is inside |z| < rho.  They are
polynomials in the entries of A / rho (after the positive normalisation), finite and smooth everywhere, and each
way out of the set has its own condition, which vanishes *linearly* (a non-zero gradient, so that an active
constraint satisfies IPOPT's constraint qualification):

* a real multiplier through z = +rho: a_n = q(0) = p(1) / ||q|| = prod (1 - z_i) / ||q|| -> 0;
* a real multiplier through z = -rho: a_0 = (-1)^n p(-1) / ||q|| = prod (1 + z_i) / ||q|| -> 0;
* a complex pair through |z| = rho: Delta_(n-1) -> 0, because by Orlando's formula
  Delta_(n-1) = (-1)^(n(n-1)/2) a_0^(n-1) prod_(i<j) (s_i + s_j) has the simple factor s + conj(s) = 2 Re s.

The minors are computed by Gaussian elimination with partial pivoting (written with ``if_else``, so the graph is
fixed and AD differentiates the branch taken): the pivots of an elimination *without* pivoting -- Routh's first
column -- would be the simpler constraints, but they divide by lower minors, which vanish in parts of the
unstable region and make the constraints and their gradients blow up while IPOPT crosses it (measured: dual
infeasibility 1e23 on the fly).  A trivial multiplier (autonomous orbits) is removed first by dividing p by
(z - lambda / rho) (``deflate=lambda``; exact when lambda is an eigenvalue, e.g. an NLP unknown constrained by
p(lambda) = 0).

Why not a Lyapunov certificate (P = L L^T > 0 with rho^2 P - A^T P A = R R^T, L and R as NLP unknowns)?  It scales
well (n(n+1)/2 unknowns each, O(n^3) per evaluation) but its active constraint is degenerate: on the boundary
rho^2 P - A^T P A is singular -- of rank n - 2 when a complex pair is on the circle -- so R has two vanishing
pivots at once and the certificate (P, R) is not unique there; IPOPT's constraint qualification fails exactly where
the optimum lies.  The Schur-Cohn matrix (positive definite iff stable) has the same defect.  The conditions here
have one active, non-degenerate constraint per generic boundary point and no extra unknowns.

Cost: Faddeev-LeVerrier takes n matrix products (n^4 flops), the minors' eliminations sum_k k^3 / 3: 0.5 k SX
operations for n = 4 (the longitudinal fly), 13 k for n = 9 and 41 k for n = 12 (3-D; closed loops with delays) --
per evaluation, negligible beside the monodromy matrix they are applied to.  Accuracy: the coefficients of p are
computed from powers of A / rho, so their rounding error is eps ||A / rho||^k; the classification is correct for
spectral radii within 1.05e-9 of rho on thousands of random matrices of order 4, 9 and 12, including badly scaled
ones (``tests/test_stability_constraints.py``).  A matrix with a very large norm compared with its spectral radius
should be balanced first (any similarity leaves p unchanged).
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from ..errors import FlycasError

__all__ = ["characteristic_coefficients", "bilinear_coefficients", "schur_conditions", "condition_names",
           "condition_count", "conditions_function", "stability_margins", "inside_circle", "deflated_coefficients",
           "minor_orders"]


def characteristic_coefficients(A):
    """Coefficients [c_0, ..., c_n] of det(z I - A) (c_n = 1), by the Faddeev-LeVerrier recursion.

    ``A`` is an (n, n) CasADi matrix (SX, MX or DM); the coefficients are CasADi scalars (polynomial in A's
    entries)::

        M_0 = 0,   M_k = A M_(k-1) + c_(n-k+1) I,   c_(n-k) = -tr(A M_k) / k      (k = 1 ... n)
    """
    n = A.size1()
    c = [None] * (n + 1)
    c[n] = 1.0
    Mk = None
    eye = ca.DM.eye(n)
    for k in range(1, n + 1):
        Mk = c[n - k + 1] * eye if Mk is None else ca.mtimes(A, Mk) + c[n - k + 1] * eye
        c[n - k] = -ca.trace(ca.mtimes(A, Mk)) / k
    return c


def deflated_coefficients(c, lam):
    """The coefficients of p(z) / (z - lam) by synthetic division (degree n - 1; the remainder p(lam) dropped)."""
    n = len(c) - 1
    b = [None] * n
    b[n - 1] = c[n]
    for k in range(n - 1, 0, -1):
        b[k - 1] = c[k] + lam * b[k]
    return b


@functools.lru_cache(maxsize=32)
def _bilinear_matrix(n: int) -> np.ndarray:
    """T with q_j = sum_k T[j, k] c_k: the coefficients of (1 + s)^k (1 - s)^(n - k) (integers)."""
    from numpy.polynomial import polynomial as P

    T = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        poly = P.polymul(P.polypow([1.0, 1.0], k), P.polypow([1.0, -1.0], n - k))
        T[: len(poly), k] = poly
    return T


def bilinear_coefficients(c):
    """[q_0, ..., q_n] of q(s) = (1 - s)^n p((1 + s)/(1 - s)) for p(z) = sum c_k z^k (module docstring)."""
    n = len(c) - 1
    T = _bilinear_matrix(n)
    return [sum(T[j, k] * c[k] for k in range(n + 1) if T[j, k] != 0.0) for j in range(n + 1)]


def _determinant(H):
    """det H of a small symbolic matrix (list of rows of CasADi scalars and structural 0.0), by Gaussian
    elimination with partial pivoting written with ``if_else`` (a fixed graph that picks the largest pivot at every
    step).  The value is the determinant -- a polynomial, finite everywhere, unlike the pivots of an elimination
    without pivoting, whose divisions by leading minors blow up where a lower minor vanishes -- and it is as
    accurate as LU with partial pivoting (the characteristic polynomial's constant term, Faddeev-LeVerrier, is
    not: 1 % of random order-9 matrices misclassified near the circle, measured)."""
    m = len(H)
    R = [[ca.SX(v) if not isinstance(v, ca.SX) else v for v in row] for row in H]
    det = ca.SX(1.0)
    for k in range(m):
        for i in range(k + 1, m):
            swap = ca.fabs(R[i][k]) > ca.fabs(R[k][k])
            for j in range(k, m):
                a, b = R[k][j], R[i][j]
                R[k][j], R[i][j] = ca.if_else(swap, b, a), ca.if_else(swap, a, b)
            det = ca.if_else(swap, -det, det)
        piv = R[k][k]
        det = det * piv
        safe = ca.if_else(piv == 0, 1.0, piv)  # a zero column below the diagonal: nothing to eliminate
        for i in range(k + 1, m):
            f = R[i][k] / safe
            for j in range(k + 1, m):
                R[i][j] = R[i][j] - f * R[k][j]
    return det


def _hurwitz_minors(a, orders):
    """Delta_k (k in ``orders``) of the Hurwitz matrix H_ij = a_(2j-i) of a_0 s^n + ... + a_n."""
    n = len(a) - 1

    def coef(i):
        return a[i] if 0 <= i <= n else 0.0

    return [_determinant([[coef(2 * (j + 1) - (i + 1)) for j in range(k)] for i in range(k)]) for k in orders]


def minor_orders(n: int) -> list[int]:
    """The Hurwitz minors the conditions use for degree n: Delta_(n-1), Delta_(n-3), ... down to 2 (Delta_1 = a_1
    is already a coefficient condition)."""
    return list(range(n - 1, 1, -2))


def condition_names(n: int) -> list[str]:
    """Names of the entries of :func:`schur_conditions` for degree n (the matrix's order, less one if deflated)."""
    return (["a_0 (z = -rho)"] + [f"a_{i}" for i in range(1, n)] + [f"a_{n} (z = +rho)"]
            + [f"Delta_{k}" + (" (pair on |z| = rho)" if k == n - 1 else "") for k in minor_orders(n)])


def schur_conditions(A, rho=1.0, deflate=None):
    """The n + 1 smooth conditions g (module docstring): all g > 0 iff every eigenvalue of A has |z| < rho.

    Parameters
    ----------
    A : (n, n) CasADi matrix (SX, MX or DM) -- e.g. the monodromy matrix as an expression of the NLP's unknowns
    rho : the radius (> 0; a number or a CasADi scalar, e.g. an NLP unknown)
    deflate : None, or an eigenvalue lambda of A to remove first (the trivial multiplier of an autonomous orbit);
        then the n conditions are on the other n - 1 eigenvalues

    Returns
    -------
    CasADi column, ordered as :func:`condition_names` (of n, or n - 1 when deflated).
    """
    n = A.size1()
    if A.size2() != n or n < 1:
        raise FlycasError(f"schur_conditions: expected a square matrix, got {A.size1()} x {A.size2()}")
    if not isinstance(A, ca.SX):  # the graph is built in SX (its if_else pivoting); MX and DM call it
        return conditions_function(n, deflate is not None)(A, rho, 0.0 if deflate is None else deflate)
    if deflate is not None and n < 2:
        raise FlycasError("schur_conditions: nothing is left after deflating a 1 x 1 matrix")
    c = characteristic_coefficients(A / rho)
    if deflate is not None:
        c = deflated_coefficients(c, deflate / rho)
    q = bilinear_coefficients(c)
    norm = ca.sqrt(sum(v * v for v in q))
    m = len(q) - 1
    a = [q[m - i] / norm for i in range(m + 1)]
    return ca.vertcat(*a, *_hurwitz_minors(a, minor_orders(m)))


@functools.lru_cache(maxsize=32)
def _conditions_function(n: int, deflated: bool) -> ca.Function:
    A, rho, lam = ca.SX.sym("A", n, n), ca.SX.sym("rho"), ca.SX.sym("lam")
    g = schur_conditions(A, rho, lam if deflated else None)
    return ca.Function(f"schur_conditions_{n}{'_deflated' if deflated else ''}", [A, rho, lam], [g],
                       ["A", "rho", "deflate"], ["g"])


def condition_count(n: int, deflated: bool = False) -> int:
    """The number of conditions for an n x n matrix."""
    m = n - 1 if deflated else n
    return m + 1 + len(minor_orders(m))


def conditions_function(n: int, deflated: bool = False) -> ca.Function:
    """:func:`schur_conditions` as a cached SX Function (A[n, n], rho, deflate) -> g, for numeric evaluation or to
    call on MX expressions (one node in an NLP's graph)."""
    return _conditions_function(int(n), bool(deflated))


def stability_margins(A, rho: float = 1.0, deflate: float | None = None) -> np.ndarray:
    """The conditions g of :func:`schur_conditions` for a numeric matrix (all > 0 iff inside |z| < rho)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise FlycasError(f"stability_margins: expected a square matrix, got shape {A.shape}")
    if not (math.isfinite(rho) and rho > 0):
        raise FlycasError(f"rho = {rho!r}: expected a positive radius")
    f = conditions_function(A.shape[0], deflate is not None)
    with np.errstate(all="ignore"):
        return np.asarray(f(A, float(rho), 0.0 if deflate is None else float(deflate))).ravel()


def inside_circle(A, rho: float = 1.0, deflate: float | None = None) -> bool:
    """Whether every (non-deflated) eigenvalue of A has modulus < rho, decided by the smooth conditions
    (a non-finite condition -- a vanishing lower Hurwitz minor, possible only outside -- counts as violated)."""
    g = stability_margins(A, rho, deflate)
    return bool(np.all(np.isfinite(g)) and np.all(g > 0))
