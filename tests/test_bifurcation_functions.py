"""The bifurcation test functions of :mod:`flycas.periodic.bifurcation` and the detection by counting of
:mod:`flycas.periodic.events`, on given multipliers (no orbit solved): each test function against an independent
computation from a matrix with those eigenvalues, the crossings and their classification against the rules of the
module docstrings."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from flycas.periodic.bifurcation import (BRANCH_POINT, FOLD, NEIMARK_SACKER, PERIOD_DOUBLING, REAL_TOL, Bifurcation,
                                         critical_multipliers, indicators, ns_test, sign_changed)
from flycas.periodic.events import NEAR_CIRCLE, Crossing, bordered_determinant, classify, crossings


def _sol(mu):
    return SimpleNamespace(nontrivial_multipliers=np.asarray(mu, dtype=complex))


def _matrix(mu):
    """A real matrix with eigenvalues mu (complex ones in conjugate pairs, given once with Im > 0)."""
    blocks = []
    for m in mu:
        m = complex(m)
        if m.imag == 0:
            blocks.append(np.array([[m.real]]))
        else:
            blocks.append(np.array([[m.real, -m.imag], [m.imag, m.real]]))
    n = sum(len(b) for b in blocks)
    A, i = np.zeros((n, n)), 0
    for b in blocks:
        A[i:i + len(b), i:i + len(b)] = b
        i += len(b)
    Q = np.linalg.qr(np.random.default_rng(n).normal(size=(n, n)))[0]
    return Q @ A @ Q.T


@pytest.mark.parametrize("given", [[-2.5, 0.3], [1.7 + 0.4j, -0.2], [-0.9, 0.5 + 0.95j, 3.0], [0.6j + 0.1, -1.2 + 0.1j]])
def test_indicators_are_the_normalised_determinants_of_the_monodromy(given):
    """psi_PD = det(M + I) / prod(1 + |mu|), the fallback psi_BP = det(M - I) / prod(1 + |mu|) and psi_NS =
    prod over complex pairs (|mu|^2 - 1) / (|mu|^2 + 1), against determinants of a matrix with these eigenvalues;
    n_complex counts both members of each pair; the fold test is the tangent's parameter component as given."""
    M = _matrix(given)
    mu = np.linalg.eigvals(M)
    norm = np.prod(1.0 + np.abs(mu))
    out = indicators(_sol(mu), 0.25)
    assert out[PERIOD_DOUBLING] == pytest.approx(np.linalg.det(M + np.eye(len(M))) / norm, rel=1e-12)
    assert out[BRANCH_POINT] == pytest.approx(np.linalg.det(M - np.eye(len(M))) / norm, rel=1e-12)
    pairs = [complex(g) for g in given if complex(g).imag > 0]
    want = np.prod([(abs(p) ** 2 - 1) / (abs(p) ** 2 + 1) for p in pairs]) if pairs else 1.0
    assert out[NEIMARK_SACKER] == pytest.approx(want, rel=1e-12)
    assert out["n_complex"] == 2 * len(pairs) and out[FOLD] == 0.25
    assert abs(out[PERIOD_DOUBLING]) <= 1 and abs(out[BRANCH_POINT]) <= 1 and abs(out[NEIMARK_SACKER]) <= 1


def test_indicators_edge_cases():
    """No fold test without a tangent; the bordered determinant replaces det(M - I) when given; no nontrivial
    multiplier gives 1 (no sign to change); non-finite multipliers give nan for every multiplier test."""
    out = indicators(_sol([0.5, -0.3]), None, bordered=-4.5)
    assert math.isnan(out[FOLD]) and out[BRANCH_POINT] == -4.5
    empty = indicators(_sol([]), -0.1)
    assert empty[PERIOD_DOUBLING] == empty[BRANCH_POINT] == empty[NEIMARK_SACKER] == 1.0 and empty[FOLD] == -0.1
    assert empty["n_complex"] == 0
    bad = indicators(_sol([np.nan, 0.5]), 0.3)
    assert all(math.isnan(bad[k]) for k in (PERIOD_DOUBLING, BRANCH_POINT, NEIMARK_SACKER)) and bad[FOLD] == 0.3
    assert math.isnan(indicators(_sol([np.inf + 0j]), 0.3)[PERIOD_DOUBLING])


def test_a_multiplier_is_real_within_real_tol_times_one_plus_its_modulus():
    """|Im mu| <= REAL_TOL (1 + |mu|) is real (a 1 x 1 Schur block); a pair beyond it is complex."""
    r = 3.0
    inside = r + 1j * 0.9 * REAL_TOL * (1 + r)
    outside = r + 1j * 1.1 * REAL_TOL * (1 + r)  # within REAL_TOL (2 + r): the 1 matters
    assert indicators(_sol([inside, np.conj(inside)]), None)["n_complex"] == 0
    assert indicators(_sol([outside, np.conj(outside)]), None)["n_complex"] == 2
    assert indicators(_sol([r + 1j * REAL_TOL * (1 + r)]), None)["n_complex"] == 0  # the bound itself is real


def _t(**kw):
    base = {FOLD: 1.0, PERIOD_DOUBLING: 1.0, NEIMARK_SACKER: 1.0, BRANCH_POINT: 1.0, "n_complex": 2.0}
    return {**base, **kw}


def test_sign_changed_rules():
    """A sign change is opposite signs or one exact zero (not two zeros, not a nan); a Neimark-Sacker product
    whose number of complex multipliers changes has not crossed (a pair split on the real axis); a branch-point
    determinant that changes sign with the fold test is the fold's multiplier through +1."""
    for kind in (FOLD, PERIOD_DOUBLING, BRANCH_POINT, NEIMARK_SACKER):
        assert sign_changed(kind, _t(**{kind: 0.5}), _t(**{kind: -0.5}))
        assert sign_changed(kind, _t(**{kind: 0.0}), _t(**{kind: -0.5}))
        assert sign_changed(kind, _t(**{kind: 0.5}), _t(**{kind: 0.0}))
        assert not sign_changed(kind, _t(**{kind: 0.5}), _t(**{kind: 0.25}))
        assert not sign_changed(kind, _t(**{kind: -0.5}), _t(**{kind: -0.25}))
        assert not sign_changed(kind, _t(**{kind: 0.0}), _t(**{kind: 0.0}))
        assert not sign_changed(kind, _t(**{kind: np.nan}), _t(**{kind: -0.5}))
        assert not sign_changed(kind, _t(**{kind: 0.5}), _t(**{kind: np.nan}))
    assert not sign_changed(NEIMARK_SACKER, _t(**{NEIMARK_SACKER: 0.5}),
                            _t(**{NEIMARK_SACKER: -0.5, "n_complex": 4.0}))
    assert not sign_changed(BRANCH_POINT, _t(**{BRANCH_POINT: 0.5, FOLD: 0.2}), _t(**{BRANCH_POINT: -0.5, FOLD: -0.1}))
    assert sign_changed(BRANCH_POINT, _t(**{BRANCH_POINT: 0.5, FOLD: 0.2}), _t(**{BRANCH_POINT: -0.5, FOLD: 0.1}))
    assert sign_changed(PERIOD_DOUBLING, _t(**{PERIOD_DOUBLING: 0.5, FOLD: 0.2}),
                        _t(**{PERIOD_DOUBLING: -0.5, FOLD: -0.1}))  # only the branch point defers to the fold


def test_ns_test_is_the_modulus_squared_minus_one_of_the_pair_nearest_the_circle():
    """Of two complex pairs the one nearest the unit circle (here 1.1 e^{0.5i}, not 0.5 e^{2i}); nan without a
    complex pair or with a non-finite one."""
    a, b = 1.1 * np.exp(0.5j), 0.5 * np.exp(2.0j)
    assert ns_test(_sol([a, np.conj(a), b, np.conj(b), -0.95])) == pytest.approx(1.1 ** 2 - 1, rel=1e-12)
    c = 0.97 * np.exp(1.2j)
    assert ns_test(_sol([a, np.conj(a), c, np.conj(c)])) == pytest.approx(0.97 ** 2 - 1, rel=1e-12)
    assert math.isnan(ns_test(_sol([0.5, -0.9]))) and math.isnan(ns_test(_sol([])))
    # a real multiplier with a round-off imaginary part (within REAL_TOL) is no pair, however near the circle
    assert ns_test(_sol([1.01 + 1e-13j, b, np.conj(b)])) == pytest.approx(0.5 ** 2 - 1, rel=1e-12)
    assert math.isnan(ns_test(_sol([complex(np.nan, 1.0), complex(np.nan, -1.0)])))


def test_critical_multipliers_of_each_kind():
    """Fold and branch point: the multiplier nearest +1, theta 0; period doubling: the real multiplier nearest -1
    (the complex pair nearer -1 is not it), theta pi, and the nearest of all without a real one; Neimark-Sacker: the
    pair nearest the unit circle, its upper member first whatever the order given, theta its argument in (0, pi);
    none without a pair."""
    mu = [1.5, -1.6, -0.97, -0.995 + 0.01j, -0.995 - 0.01j, 0.98, 0.3]
    for kind in (FOLD, BRANCH_POINT):
        c, th = critical_multipliers(kind, _sol(mu))
        assert np.array_equal(c, [0.98]) and th == 0.0
    c, th = critical_multipliers(PERIOD_DOUBLING, _sol(mu))
    assert np.array_equal(c, [-0.97]) and th == math.pi
    c, th = critical_multipliers(PERIOD_DOUBLING, _sol([-0.99 + 0.05j, -0.99 - 0.05j, 0.3 + 0.2j, 0.3 - 0.2j]))
    assert len(c) == 1 and abs(c[0] - (-0.99 + 0.05j)) < 0.11 and th == math.pi
    a, b = 1.01 * np.exp(0.7j), 0.4 * np.exp(2.5j)
    far = 1.8 * np.exp(1.5j)  # farther from the circle than a, nearer to |mu| = 2
    for order in ([b, np.conj(b), a, np.conj(a), 0.2, far, np.conj(far)],
                  [np.conj(b), b, np.conj(far), far, np.conj(a), a, 0.2]):
        c, th = critical_multipliers(NEIMARK_SACKER, _sol(order))
        assert np.allclose(c, [a, np.conj(a)], rtol=1e-15) and th == pytest.approx(0.7, rel=1e-14)
    c, th = critical_multipliers(NEIMARK_SACKER, _sol([0.5, -0.2]))
    assert len(c) == 0 and c.dtype == complex and math.isnan(th)


def test_bifurcation_record_to_dict_is_plain_data():
    """to_dict: every field as plain floats, lists and strings (complex numbers as [re, im]); an unlocated record
    keeps its bracket and reason."""
    import json

    b = Bifurcation(kind=PERIOD_DOUBLING, parameter="mu", value=1.5, params={"mu": 1.5, "a": 2.0}, period=6.25,
                    multipliers=np.array([1.0 + 0j, -1.0 + 0j, 0.25 + 0.5j]), critical=np.array([-1.0 + 0j]),
                    theta=math.pi, test_value=1e-12, index=3, solution=None, status="unlocated", bracket=(1.25, 1.75),
                    reason="the trial solve failed")
    d = json.loads(json.dumps(b.to_dict()))
    assert d == {"kind": "period_doubling", "parameter": "mu", "value": 1.5, "params": {"mu": 1.5, "a": 2.0},
                 "period": 6.25, "multipliers": [[1.0, 0.0], [-1.0, 0.0], [0.25, 0.5]], "critical": [[-1.0, 0.0]],
                 "theta": math.pi, "test_value": 1e-12, "index": 3, "status": "unlocated", "bracket": [1.25, 1.75],
                 "reason": "the trial solve failed"}
    assert not b.located and Bifurcation(**{**b.__dict__, "status": "located", "bracket": None}).located
    assert Bifurcation(**{**b.__dict__, "bracket": None}).to_dict()["bracket"] is None


# --- detection by counting (flycas.periodic.events) ------------------------------------------------------------------


def test_crossings_of_real_multipliers_and_their_direction():
    """A real multiplier through +1 or -1, outward or inward; a real one that changes sign while crossing is
    ambiguous; one that touches the circle (|mu| = 1 at an end) or stays inside does not cross; lists of unequal
    length or empty ones have no crossings."""
    assert crossings([0.9], [1.1]) == [Crossing("+1", True, 0, 0)]
    assert crossings([1.1], [0.9]) == [Crossing("+1", False, 0, 0)]
    assert crossings([-0.9, 0.2], [-1.1, 0.2]) == [Crossing("-1", True, 0, 0)]
    assert crossings([0.2, -1.2], [0.21, -0.8]) == [Crossing("-1", False, 1, 1)]
    assert crossings([0.9], [-1.1]) == [Crossing("ambiguous", True, 0, 0)]
    assert crossings([1.0], [1.1]) == [] and crossings([0.5], [0.9]) == []
    # real within REAL_TOL (1 + |mu|), the bound included: a round-off imaginary part of a large real multiplier
    # keeps it real; 1.1 times the bound is complex (a real one turning complex while crossing: ambiguous)
    assert crossings([0.9], [3.0 + 2e-10j]) == [Crossing("+1", True, 0, 0)]
    assert crossings([0.9], [3.0 + 1j * REAL_TOL * 4.0]) == [Crossing("+1", True, 0, 0)]
    assert crossings([0.9], [3.0 + 1.1j * REAL_TOL * 4.0]) == [Crossing("ambiguous", True, 0, 0)]
    assert crossings([0.9], [1.0]) == [] and crossings([0.9, 0.5], [1.1]) == []  # a touch; lists of two lengths
    assert crossings([0.5, 0.9], [0.5]) == [] and crossings([], []) == []


def test_crossings_match_multipliers_by_continuity():
    """Multipliers listed in another order at the second point are matched to their nearest continuation (the
    assignment of least total distance): swapped lists show one crossing with the right indices, not two."""
    assert crossings([0.5, 1.2], [1.21, 0.49]) == []
    assert crossings([0.5, 0.95], [1.05, 0.5]) == [Crossing("+1", True, 1, 0)]
    assert crossings([0.3, -0.95, 0.6], [0.61, 0.31, -1.05]) == [Crossing("-1", True, 1, 2)]


def test_crossings_of_complex_pairs_count_once():
    """A complex pair through the circle is one 'complex' crossing (its member in the upper half plane at the first
    point); a pair that turns real while crossing is ambiguous (both members: one crosses, one turns real near the
    circle)."""
    a, b = 0.9 * np.exp(1j), 1.1 * np.exp(1.05j)
    assert crossings([a, np.conj(a), 0.1], [np.conj(b), b, 0.1]) == [Crossing("complex", True, 0, 1)]
    assert crossings([np.conj(b), b], [np.conj(a), a]) == [Crossing("complex", False, 1, 1)]
    c = 0.95 * np.exp(0.05j)
    assert crossings([c, np.conj(c)], [1.05, 0.9]) == [Crossing("ambiguous", False, 0, 1),
                                                       Crossing("ambiguous", True, 1, 0)]


def test_a_pair_turning_real_near_the_circle_is_ambiguous_far_from_it_not():
    """Two real multipliers that become a complex pair (or back) without a crossing: ambiguous if a modulus is
    within NEAR_CIRCLE of 1 at either end (the bound included; each real multiplier, a pair once), nothing far
    inside."""
    near = 0.93 + 0.02j
    assert crossings([0.95, 0.91], [near, np.conj(near)]) == [Crossing("ambiguous", False, 0, 0),
                                                              Crossing("ambiguous", False, 1, 1)]
    assert crossings([near, np.conj(near)], [0.95, 0.91]) == [Crossing("ambiguous", False, 0, 0)]
    z = 0.97 + 0.01j  # turning real onto the circle (|mu| = 1 is not outside)
    assert crossings([z, np.conj(z)], [1.0, 0.9]) == [Crossing("ambiguous", False, 0, 0)]
    w = 1.05 + 0.02j  # outside the circle: the ambiguity is outward
    assert crossings([w, np.conj(w)], [1.1, 1.03]) == [Crossing("ambiguous", True, 0, 1)]
    far = 0.25 + 0.02j
    assert crossings([0.26, 0.24], [far, np.conj(far)]) == []
    edge = 1.0 / NEAR_CIRCLE
    z = edge * np.exp(0.01j)
    assert len(crossings([edge, 0.6], [z, np.conj(z)])) == 2  # |mu| = 1 / NEAR_CIRCLE exactly
    z = 0.6 * np.exp(0.01j)
    assert crossings([0.6, 0.55], [z, np.conj(z)]) == []
    out = NEAR_CIRCLE * np.exp(0.01j)
    assert len(crossings([NEAR_CIRCLE, 1.6], [out, np.conj(out)])) == 2


def test_bordered_determinant_is_the_signed_geometric_mean_of_the_lu_diagonal():
    """sign(det J) |det J|^(1/n) from SciPy's SuperLU, against numpy's slogdet of the same matrix, for matrices whose
    factorisation pivots rows and columns (both signs of the determinant); 1 for an empty factorisation, 0 for a
    singular or non-finite one."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    rng = np.random.default_rng(11)
    signs = set()
    for trial in range(12):
        n = 9
        A = rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.5) + np.diag(rng.normal(size=n)) * 0.1
        A = A[rng.permutation(n)]
        sign, logdet = np.linalg.slogdet(A)
        if sign == 0:
            continue
        lu = splu(sp.csc_matrix(A))
        assert bordered_determinant(lu) == pytest.approx(sign * math.exp(logdet / n), rel=1e-10)
        signs.add(sign)
    assert signs == {-1.0, 1.0}

    def fake(d):
        return SimpleNamespace(U=SimpleNamespace(diagonal=lambda: np.asarray(d, dtype=float)), perm_r=np.arange(len(d)),
                               perm_c=np.arange(len(d)))

    assert bordered_determinant(fake([])) == 1.0
    assert bordered_determinant(fake([2.0, 0.0, 3.0])) == 0.0
    assert bordered_determinant(fake([2.0, np.nan])) == 0.0 and bordered_determinant(fake([np.inf, 1.0])) == 0.0
    assert bordered_determinant(fake([-2.0, 8.0])) == pytest.approx(-4.0, rel=1e-15)
    assert bordered_determinant(fake([1.0, 4.0])) == pytest.approx(2.0, rel=1e-15)  # an exact 1 is no zero
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a zero pivot is caught before its logarithm
        assert bordered_determinant(fake([2.0, 0.0, 3.0])) == 0.0


def test_permutation_parity_is_the_sign_of_its_determinant():
    from flycas.periodic.events import _parity

    rng = np.random.default_rng(3)
    for n in (1, 2, 5, 8):
        for _ in range(10):
            p = rng.permutation(n)
            assert _parity(p) == round(np.linalg.det(np.eye(n)[p])), p


def _tests(fold=1.0, bp=1.0, pd=1.0):
    return {"fold": fold, "branch_point": bp, "period_doubling": pd, "neimark_sacker": 1.0}


def test_classify_reports_each_event_its_counts_and_test_functions_agree_on():
    """+1 crossings are folds (the parameter's tangent component changes sign) or branch points (the bordered
    determinant does), in that order; -1 with a period-doubling sign change is a period doubling; a complex
    crossing a Neimark-Sacker point; a zero or nan test value is no sign change."""
    fold = classify(_tests(), _tests(fold=-1.0), [0.9], [1.1], False)
    assert fold.events == ["fold"] and fold.notes == [] and fold.consistent is True
    assert classify(_tests(), _tests(bp=-1.0), [0.9], [1.1], False).events == ["branch_point"]
    assert classify(_tests(), _tests(fold=-1.0, bp=-1.0), [0.9], [1.1], False).events == ["fold", "branch_point"]
    assert classify(_tests(), _tests(pd=-1.0), [-0.9], [-1.1], False).events == ["period_doubling"]
    a, b = 0.9 * np.exp(1j), 1.1 * np.exp(1j)
    c = classify(_tests(), _tests(), [a, np.conj(a)], [b, np.conj(b)], False)
    assert c.events == ["neimark_sacker"] and c.consistent and c.notes == [] and len(c.crossings) == 1
    quiet = classify(_tests(), _tests(fold=0.0, bp=np.nan), [0.5], [0.6], False)
    assert quiet.events == [] and quiet.consistent and quiet.reason == "" and quiet.crossings == []
    # a test value missing from either point (a forced orbit has no fold test) is no sign change
    for a, b in (({"period_doubling": 1.0}, _tests(fold=-1.0, bp=-1.0)), (_tests(), {"period_doubling": 1.0})):
        none = classify(a, b, [0.9], [1.1], True)
        assert none.events == [] and none.consistent is True


def test_classify_says_why_counts_and_test_functions_disagree():
    """Inconsistent steps (the continuation shrinks them) with a reason: a period-doubling sign change without a
    crossing of -1, a crossing of -1 without one, two crossings of -1 or of complex pairs in one step, an
    ambiguous crossing."""
    c = classify(_tests(), _tests(pd=-1.0), [0.5], [0.6], False)
    assert c.consistent is False and c.events == []
    assert c.reason == "the period-doubling test function changed its sign with 0 multiplier(s) crossing -1"
    c = classify(_tests(), _tests(), [-0.9], [-1.1], False)
    assert not c.consistent and c.reason == "the period-doubling test function kept its sign with 1 multiplier(s) crossing -1"
    c = classify(_tests(), _tests(), [-0.9, -0.95], [-1.1, -1.05], False)
    assert not c.consistent and c.reason == "more than one crossing of one kind within the step"
    c = classify(_tests(), _tests(pd=-1.0), [-0.9, -0.95, -0.97], [-1.1, -1.05, -1.02], False)  # three: odd
    assert c.consistent is False and c.reason == "more than one crossing of one kind within the step"
    a, b = 0.9 * np.exp(1j), 1.1 * np.exp(1j)
    a2, b2 = 0.95 * np.exp(2j), 1.05 * np.exp(2j)
    c = classify(_tests(), _tests(), [a, np.conj(a), a2, np.conj(a2)], [b, np.conj(b), b2, np.conj(b2)], False)
    assert not c.consistent and c.reason == "more than one crossing of one kind within the step"
    c = classify(_tests(), _tests(fold=-1.0), [0.9], [-1.1], False)
    assert not c.consistent and c.events == [] and c.crossings == [Crossing("ambiguous", True, 0, 0)]
    assert c.reason == "a multiplier crossed the unit circle while turning real or complex"


def test_a_plus_one_crossing_without_fold_or_branch_point_is_a_note_not_an_event():
    """On a branch without trim such a crossing is degenerate (or within the discretisation error of 1); on a
    trimmed branch it is the fixed-parameter monodromy crossing +1 while the branch stays regular: a stability change,
    noted, no bifurcation."""
    free = classify(_tests(), _tests(), [0.9], [1.1], False)
    assert free.events == [] and free.consistent and free.notes == [
        "a multiplier crossed +1 while the continued system shows neither a fold nor a branch point (a degenerate "
        "crossing, or one within the discretisation error of 1)"]
    trim = classify(_tests(), _tests(), [0.9], [1.1], True)
    assert trim.events == [] and trim.consistent and trim.notes == [
        "a multiplier of the fixed-parameter monodromy crossed +1 while the continued system stayed regular (the "
        "trimmed branch crosses a fold of the orbits at fixed free parameters): the orbit's stability changes there, "
        "the branch does not bifurcate"]
    assert classify(_tests(), _tests(fold=-1.0), [0.9], [1.1], True).notes == []
