"""Bifurcations of periodic orbits: the record (:class:`Bifurcation`) and the test functions that locate them.

Along a branch, bifurcations are *detected* by counting multipliers outside the unit circle and by the singularities
of the continued system (:mod:`flycas.periodic.events`); the continuation (:mod:`flycas.periodic.orbit_continuation`)
then *locates* each one as the zero of its test function by Brent's method in the arclength, with the orbit
re-solved at every trial point.  The test functions, of the multipliers mu_i of the monodromy matrix with the
trivial multiplier of an autonomous orbit removed (it is exactly 1 and carries no information), and of the
continued system:

``fold`` (limit point of cycles; a real multiplier through +1)
    psi = t_lambda, the parameter's component of the unit tangent of the branch: it changes sign where the
    parameter turns back.  Its zero is a quadratic extremum of lambda(s), so an error ds in the located arclength
    moves lambda by O(ds^2) only.
``period_doubling`` (a real multiplier through -1)
    psi = det(M + I) / prod(1 + |mu_i|) = prod (mu_i + 1) / (1 + |mu_i|) over the nontrivial multipliers: complex
    pairs contribute |mu + 1|^2 / (1 + |mu|)^2 > 0, so only a real multiplier crossing -1 changes the sign; the
    normalisation keeps psi in [-1, 1] for multipliers of any size.
``branch_point`` (another branch of periodic orbits crosses)
    On a branch: the determinant of the bordered Jacobian of the continued system, whose sign changes at a branch
    point and not at a fold (:func:`flycas.periodic.events.bordered_determinant`); on a branch without trim this
    is where a real multiplier passes +1 while the parameter does not turn back.  For a single solution without
    its continued system, :func:`indicators` falls back to det(M - I) / prod(1 + |mu_i|).  Generic for ODEs with a symmetry: the model fly's forcing is invariant under a
    half-period shift combined with the fore-aft reflection, and a multiplier -1 of the symmetric orbit's
    half-period map is a multiplier +1 of the full period -- a symmetry-breaking pitchfork.  Located, not
    switched or continued.
``neimark_sacker`` (a complex pair through the unit circle)
    Located with psi = |mu_c|^2 - 1 of the crossing pair (the complex pair nearest the unit circle at every trial
    point); the product over complex pairs prod (|mu|^2 - 1) / (|mu|^2 + 1) -- the bialternate-product test
    det(M (.) M - I) without its real factors mu_i mu_j - 1, which vanish at neutral saddles (two real multipliers
    with product 1) -- is reported as the indicator.

Multipliers are classified as real when |Im mu| <= ``REAL_TOL`` (1 + |mu|): the periodic Schur decomposition
returns real eigenvalues of 1 x 1 blocks with a zero imaginary part, and complex pairs near the real axis are
not bifurcating there anyway.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Bifurcation", "KINDS", "FOLD", "PERIOD_DOUBLING", "NEIMARK_SACKER", "BRANCH_POINT", "indicators",
           "sign_changed", "ns_test", "critical_multipliers", "REAL_TOL"]

FOLD, PERIOD_DOUBLING, NEIMARK_SACKER, BRANCH_POINT = "fold", "period_doubling", "neimark_sacker", "branch_point"
KINDS = (FOLD, PERIOD_DOUBLING, NEIMARK_SACKER, BRANCH_POINT)
REAL_TOL = 1e-10


@dataclass
class Bifurcation:
    """A bifurcation of periodic orbits detected on a branch: located, or kept with its bracket if it could not be.

    Attributes
    ----------
    kind : 'fold', 'period_doubling', 'neimark_sacker' or 'branch_point'
    parameter : the name of the continued parameter;  value : its value at the bifurcation
    params : {name: value} every parameter at the bifurcation
    period : the period there
    multipliers : all multipliers there (sorted by decreasing modulus, the trivial one included)
    critical : the critical multipliers (+1 for a fold or a branch point, -1 for period doubling, the pair
        e^{+-i theta} for Neimark-Sacker)
    theta : arg of the critical multiplier in [0, pi] (0 fold, pi period doubling)
    test_value : the test function at the located point (module docstring; 0 to the location tolerance)
    index : the bifurcation lies between ``branch.points[index]`` and ``branch.points[index + 1]``
    solution : the orbit there (a PeriodicSolution; the bracket's nearer end if unlocated)
    status : 'located' or 'unlocated' (detected by the counts but not located: then ``value`` is the midpoint of
        ``bracket``, ``test_value`` nan, and ``reason`` says why)
    bracket : (value at points[index], value at points[index + 1]) of the parameter
    reason : why the location failed ('' if located)
    """

    kind: str
    parameter: str
    value: float
    params: dict[str, float]
    period: float
    multipliers: np.ndarray
    critical: np.ndarray
    theta: float
    test_value: float
    index: int
    solution: Any = field(repr=False)
    tangent: Any = field(default=None, repr=False)  # the branch tangent there (unit, in the y-space of the continued system)
    period_scale: float = 1.0  # the branch's period scale (the tangent's period entry is T / period_scale)
    status: str = "located"
    bracket: tuple[float, float] | None = None
    reason: str = ""

    @property
    def located(self) -> bool:
        return self.status == "located"

    def to_dict(self) -> dict:
        cplx = lambda z: [float(np.real(z)), float(np.imag(z))]  # noqa: E731
        return {"kind": self.kind, "parameter": self.parameter, "value": float(self.value),
                "params": dict(self.params), "period": float(self.period),
                "multipliers": [cplx(m) for m in self.multipliers], "critical": [cplx(m) for m in self.critical],
                "theta": float(self.theta), "test_value": float(self.test_value), "index": int(self.index),
                "status": self.status, "bracket": None if self.bracket is None else [float(v) for v in self.bracket],
                "reason": self.reason}


def _split(mu):
    mu = np.asarray(mu, dtype=complex)
    real = np.abs(mu.imag) <= REAL_TOL * (1.0 + np.abs(mu))
    return mu, real


def indicators(sol, t_param: float | None, bordered: float | None = None) -> dict[str, float]:
    """The test functions (module docstring) at a solution; ``t_param`` = the tangent's parameter component
    (None: no fold test), ``bordered`` = the bordered determinant of the continued system (None: det(M - I)
    instead).  Also the number of complex multipliers under the key 'n_complex'."""
    mu, real = _split(sol.nontrivial_multipliers)
    out = {"n_complex": float(np.sum(~real))}
    out[FOLD] = float("nan") if t_param is None else float(t_param)
    if not np.all(np.isfinite(mu)):
        out[PERIOD_DOUBLING] = out[NEIMARK_SACKER] = out[BRANCH_POINT] = float("nan")
        return out
    # the real part of the product, not a product of real parts: a pair contributes |mu + 1|^2 / (1 + |mu|)^2
    out[PERIOD_DOUBLING] = float(np.real(np.prod((mu + 1.0) / (1.0 + np.abs(mu)))) if len(mu) else 1.0)
    if bordered is not None:
        out[BRANCH_POINT] = float(bordered)
    else:
        out[BRANCH_POINT] = float(np.real(np.prod((mu - 1.0) / (1.0 + np.abs(mu))))) if len(mu) else 1.0
    upper = mu[(~real) & (mu.imag > 0)]
    a2 = np.abs(upper) ** 2
    out[NEIMARK_SACKER] = float(np.prod((a2 - 1.0) / (a2 + 1.0))) if len(upper) else 1.0
    return out


def sign_changed(kind: str, a: dict, b: dict) -> bool:
    """Whether the test function of ``kind`` changes sign between the test values a and b (the classic rule;
    detection along a branch is :func:`flycas.periodic.events.classify`)."""
    va, vb = a[kind], b[kind]
    if not (np.isfinite(va) and np.isfinite(vb)) or va * vb > 0 or (va == 0 and vb == 0):
        return False
    if kind == NEIMARK_SACKER and a["n_complex"] != b["n_complex"]:
        return False
    if kind == BRANCH_POINT and sign_changed(FOLD, a, b):
        return False  # the multiplier through +1 of a fold
    return True


def ns_test(sol) -> float:
    """|mu_c|^2 - 1 of the complex pair nearest the unit circle (nan without complex multipliers): what locates a
    Neimark-Sacker point."""
    mu, real = _split(sol.nontrivial_multipliers)
    upper = mu[(~real) & (mu.imag > 0)]
    if not len(upper) or not np.all(np.isfinite(upper)):
        return float("nan")
    m = upper[int(np.argmin(np.abs(np.abs(upper) - 1.0)))]
    return float(abs(m) ** 2 - 1.0)


def critical_multipliers(kind: str, sol) -> tuple[np.ndarray, float]:
    """The critical multipliers of a located bifurcation and theta = arg of the critical one in [0, pi]."""
    mu, real = _split(sol.nontrivial_multipliers)
    if kind in (FOLD, BRANCH_POINT):
        c = mu[np.argsort(np.abs(mu - 1.0))[:1]]
        return c, 0.0
    if kind == PERIOD_DOUBLING:
        cand = mu[real] if np.any(real) else mu
        c = cand[np.argsort(np.abs(cand + 1.0))[:1]]
        return c, float(np.pi)
    cand = mu[(~real) & (mu.imag > 0)]
    if not len(cand):
        return np.zeros(0, complex), float("nan")
    m = cand[int(np.argmin(np.abs(np.abs(cand) - 1.0)))]
    return np.array([m, np.conj(m)]), float(np.angle(m))
