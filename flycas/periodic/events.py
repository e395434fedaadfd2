"""Detection of bifurcations between two points of a branch: by counting, told apart by the continued system.

Test functions locate bifurcations; they are poor detectors.  A product over complex pairs changes its number of
factors when a pair turns real, a determinant of the fixed-parameter monodromy minus the identity vanishes where a
trimmed branch is regular, and a sign change can hide two events.  So, as in AUTO, COCO and BifurcationKit.jl,
detection counts:

* the nontrivial multipliers of consecutive points a, b are matched by continuity (the assignment minimising the
  total distance, :func:`scipy.optimize.linear_sum_assignment`); a matched pair whose modulus crosses 1 is a
  *crossing*: of +1 or of -1 (real at both ends, of the same sign) or of a complex pair (complex at both ends).  A
  crossing whose type differs at the two ends (a pair that turned real or complex within the step) is *ambiguous*,
  and so is a pair that turns real or complex near the unit circle without crossing it (the matching may then have
  paired the wrong multipliers: a real multiplier leaving the circle where a pair enters it looks like neither);
* fold and branch point are singularities of the *continued* system, the square system with the arclength row
  that the corrector solves (:mod:`flycas.periodic.system`): a fold is a sign change of the continued parameter's
  component of the unit tangent (the parameter turns back, the bordered Jacobian stays regular); a branch point is a
  sign change of the determinant of the bordered Jacobian (:func:`bordered_determinant`).  On a branch with free
  parameters held by conditions (a trimmed branch) a multiplier of the fixed-parameter monodromy may cross +1
  without either: the orbit's stability changes, the branch does not bifurcate, and nothing is reported as a
  bifurcation (the branch's notes say where);
* consistency: the period-doubling test function (:mod:`flycas.periodic.bifurcation`) changes sign exactly when an
  odd number of real multipliers crosses -1; one event of each kind at most per step.  (Folds and branch points are
  not checked against the +1 crossings: their tests are those of the continued system, and at a fold of a nearly
  isochronous orbit, or at the zero-amplitude turn of a branch ending at a Hopf point, the multiplier stays within
  the discretisation error of 1 -- a note records a +1 crossing without either.)  Where the counts and the test functions
  disagree, or a crossing is ambiguous, :func:`classify` says so and the continuation shrinks the step until they
  agree, or records the events as unlocated at the smallest step.

A planar autonomous system has one nontrivial multiplier, real and positive (exp of the divergence's integral): it
can never report a period doubling or a Neimark-Sacker point -- not by a special case, but because its counts
cannot produce one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import bifurcation as bf

__all__ = ["Crossing", "Classification", "classify", "bordered_determinant", "crossings"]


@dataclass(frozen=True)
class Crossing:
    """A multiplier crossing the unit circle between two points: ``kind`` '+1', '-1' or 'complex' (or
    'ambiguous'), ``outward`` (the multiplier leaves the unit disc), the indices of the matched multipliers at the two
    ends in their points' nontrivial multipliers."""

    kind: str
    outward: bool
    index_a: int
    index_b: int


@dataclass
class Classification:
    """What happened between two points: ``events`` (bifurcation kinds to locate, each at most once),
    ``consistent`` (counts and test functions agree), ``reason`` (why not), ``crossings``, ``notes`` (stability
    changes that are no bifurcations of the continued branch)."""

    events: list[str] = field(default_factory=list)
    consistent: bool = True
    reason: str = ""
    crossings: list[Crossing] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _real(m: complex) -> bool:
    return bool(abs(m.imag) <= bf.REAL_TOL * (1.0 + abs(m)))


NEAR_CIRCLE = 1.5
"""A multiplier that turns real or complex within a step with its modulus within this factor of 1 at either end
makes the step ambiguous: the matching by continuity may then pair the wrong multipliers and hide a crossing."""


def crossings(mu_a, mu_b) -> list[Crossing]:
    """The matched multipliers that cross the unit circle between two points (module docstring); a complex pair
    counts once (its member in the upper half plane at a).  A pair that turns real or complex near the unit circle
    (:data:`NEAR_CIRCLE`) is reported as an 'ambiguous' crossing even if its modulus stays on one side."""
    mu_a, mu_b = np.asarray(mu_a, dtype=complex), np.asarray(mu_b, dtype=complex)
    if len(mu_a) != len(mu_b) or not len(mu_a):
        return []
    if len(mu_a) == 1:  # a planar orbit: nothing to match (and no 0.2 s import of scipy.optimize)
        i, j = [0], [0]
    else:
        from scipy.optimize import linear_sum_assignment

        i, j = linear_sum_assignment(np.abs(mu_a[:, None] - mu_b[None, :]))
    out = []
    for ia, jb in zip(i, j):
        ma, mb = mu_a[ia], mu_b[jb]
        if (abs(ma) - 1.0) * (abs(mb) - 1.0) >= 0:
            near = any(1.0 / NEAR_CIRCLE <= abs(m) <= NEAR_CIRCLE for m in (ma, mb))
            if near and _real(ma) != _real(mb) and (ma.imag >= 0 or _real(ma)):
                out.append(Crossing("ambiguous", bool(abs(mb) > 1.0), int(ia), int(jb)))
            continue
        ra, rb = _real(ma), _real(mb)
        if ra and rb:
            kind = ("+1" if ma.real > 0 else "-1") if np.sign(ma.real) == np.sign(mb.real) else "ambiguous"
        elif not ra and not rb:
            if ma.imag < 0:
                continue  # the conjugate of a pair already counted
            kind = "complex"
        else:
            kind = "ambiguous"
        out.append(Crossing(kind, bool(abs(mb) > 1.0), int(ia), int(jb)))
    return out


def bordered_determinant(lu) -> float:
    """A continuous, sign-exact measure of det J from SciPy's SuperLU factorisation of the bordered Jacobian J:
    sign(det J) times the geometric mean of |U_ii| (det J = det(P_r) det(P_c) prod U_ii; L has a unit diagonal).
    Its sign changes at a branch point of the continued system and not at a fold (module docstring)."""
    d = np.asarray(lu.U.diagonal(), dtype=float)
    if d.size == 0:
        return 1.0
    if np.any(d == 0) or not np.all(np.isfinite(d)):
        return 0.0
    sign = _parity(lu.perm_r) * _parity(lu.perm_c) * float(np.prod(np.sign(d)))
    return float(sign * np.exp(np.mean(np.log(np.abs(d)))))


def _parity(perm) -> float:
    perm = np.asarray(perm).tolist()  # a list: its items are read one by one, far faster than a NumPy array's
    seen = [False] * len(perm)
    cycles = 0
    for i in range(len(perm)):
        if not seen[i]:
            cycles += 1
            j = i
            while not seen[j]:
                seen[j] = True
                j = perm[j]
    return 1.0 if (len(perm) - cycles) % 2 == 0 else -1.0


def classify(a_tests: dict, b_tests: dict, mu_a, mu_b, trimmed: bool) -> Classification:
    """The events between two points (module docstring) from their test values (``bifurcation.indicators`` with
    the fold and branch-point entries of the continued system) and their nontrivial multipliers."""
    out = Classification()
    cr = crossings(mu_a, mu_b)
    out.crossings = cr
    if any(c.kind == "ambiguous" for c in cr):
        out.consistent, out.reason = False, "a multiplier crossed the unit circle while turning real or complex"
        return out

    def changed(kind):
        va, vb = a_tests.get(kind, np.nan), b_tests.get(kind, np.nan)
        return bool(np.isfinite(va) and np.isfinite(vb) and va * vb < 0)

    n_plus = sum(c.kind == "+1" for c in cr)
    n_minus = sum(c.kind == "-1" for c in cr)
    n_complex = sum(c.kind == "complex" for c in cr)
    fold, bp = changed(bf.FOLD), changed(bf.BRANCH_POINT)
    pd = changed(bf.PERIOD_DOUBLING)
    if pd != (n_minus % 2 == 1):
        out.consistent = False
        out.reason = (f"the period-doubling test function {'changed' if pd else 'kept'} its sign with {n_minus} "
                      f"multiplier(s) crossing -1")
        return out
    if n_minus > 1 or n_complex > 1:
        out.consistent, out.reason = False, "more than one crossing of one kind within the step"
        return out
    if n_plus and not (fold or bp) and not trimmed:
        out.notes.append("a multiplier crossed +1 while the continued system shows neither a fold nor a branch "
                         "point (a degenerate crossing, or one within the discretisation error of 1)")
    if trimmed and n_plus and not (fold or bp):
        out.notes.append("a multiplier of the fixed-parameter monodromy crossed +1 while the continued system stayed "
                         "regular (the trimmed branch crosses a fold of the orbits at fixed free parameters): the "
                         "orbit's stability changes there, the branch does not bifurcate")
    if fold:
        out.events.append(bf.FOLD)
    if bp:
        out.events.append(bf.BRANCH_POINT)
    if n_minus:
        out.events.append(bf.PERIOD_DOUBLING)
    if n_complex:
        out.events.append(bf.NEIMARK_SACKER)
    return out
