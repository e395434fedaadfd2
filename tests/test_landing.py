"""Landing on a parameter value along a branch (:func:`flycas.periodic.orbit_continuation._land_value`): the stop
value and the user values are reached exactly, by the direct landing (one Newton solve on the hyperplane z_k =
value) and, when that fails, by its fallback -- Brent's method on z_k - value and the snap onto z_k = value -- which
must land on the same orbit.  Van der Pol from mu = 1, collocation 20 x 3 (a few seconds in all)."""

import inspect

import casadi as ca
import numpy as np
import pytest

import flycas.periodic.orbit_continuation as oc
from flycas.periodic import Collocation, Newton, PeriodicODE, continuation, solve_periodic

from .test_solve_rules import _circle, _vdp

STOP, USER = 1.37, (1.11, 1.23)


@pytest.fixture(scope="module")
def start():
    sol = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66,
                         transcription=Collocation(20, 3, adapt=False), solver=Newton(), backend="vm")
    assert sol.success, sol.message
    return sol


def _branch(sol):
    return continuation(sol.ode, sol, "mu", stop=STOP, max_steps=40, user_values=USER)


def _failing_direct_landings(monkeypatch):
    """Make every direct landing's Newton solve fail (``_land_value`` calls ``Track.correct`` with ``polish=True``
    from its own frame; the snap of the fallback keeps working), counting them."""
    real, failed = oc.Track.correct, []

    def correct(self, y_pred, inputs, previous_at=None, polish=False):
        # (a substring: a mutation scan runs the function under another name, e.g. x__land_value__mutmut_orig)
        if polish and "_land_value" in inspect.currentframe().f_back.f_code.co_name:
            failed.append(1)
            return None
        return real(self, y_pred, inputs, previous_at, polish)

    monkeypatch.setattr(oc.Track, "correct", correct)
    return failed


def test_the_stop_and_the_user_values_are_landed_on_exactly(start, monkeypatch):
    """Each by the direct landing alone: the Brent search of the fallback is never entered for a value."""
    real, searches = oc._land, []

    def land(track, a, b, psi, tol, value=None):
        if value is not None:
            searches.append(value)
        return real(track, a, b, psi, tol, value)

    monkeypatch.setattr(oc, "_land", land)
    br = _branch(start)
    assert searches == []
    assert br.success and br.status == "stop", (br.status, br.message)
    assert br.points[-1].params["mu"] == pytest.approx(STOP, rel=0, abs=1e-12)
    assert [u["solution"].params["mu"] for u in br.user_points] == pytest.approx(list(USER), rel=0, abs=1e-12)


def test_the_fallback_lands_on_the_same_orbits_when_the_direct_landing_fails(start, monkeypatch):
    """Brent's method and the snap give the points of the direct landing: the same parameter values to round-off,
    and the same periods to the corrector's tolerance (both are the orbit of one system at one value)."""
    direct = _branch(start)
    failed = _failing_direct_landings(monkeypatch)
    br = _branch(start)
    assert len(failed) == 1 + len(USER)  # every landing went through the fallback
    assert br.success and br.status == "stop", (br.status, br.message)
    ends = [[*(u["solution"] for u in b.user_points), b.points[-1]] for b in (direct, br)]
    assert len(ends[0]) == len(ends[1]) == 1 + len(USER)
    for a, b in zip(*ends):
        assert b.params["mu"] == pytest.approx(a.params["mu"], rel=0, abs=1e-12)
        assert b.period == pytest.approx(a.period, rel=1e-10)


@pytest.mark.parametrize("kwargs, message", [
    (dict(stop=float("nan")), "stop = nan: expected a finite value of mu"),
    (dict(user_values=[float("inf")]), "user_values = inf: expected a finite value of mu"),
])
def test_a_value_to_land_on_must_be_finite(start, kwargs, message):
    from flycas.errors import FlycasError

    with pytest.raises(FlycasError) as err:
        continuation(start.ode, start, "mu", max_steps=3, **kwargs)
    assert str(err.value) == message


def test_a_branch_with_a_free_parameter_holds_its_condition_and_says_so():
    """Continued in a (x' = y, y' = mu (1 - x^2) y - a x) with mu free to hold the mean of x^2 at 2.19 (mu = 2 at
    a = 1, rising with a): every point
    meets the condition to the corrector's tolerance (its averages computed from its own orbit), and every point's
    solution records the free parameter, the condition and its status 'continuation'."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    f = ca.Function("vdp_a", [x, p], [ca.vertcat(x[1], p[0] * (1 - x[0] ** 2) * x[1] - p[1] * x[0])])
    g = ca.Function("avg", [x, p], [x[0] ** 2])
    ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu", "a"], averages=g, average_names=["x2"])
    fixed = solve_periodic(ode, {"mu": 2.0, "a": 1.0}, guess=_circle(), period=7.6,
                           transcription=Collocation(20, 3, adapt=False), solver=Newton(), backend="vm")
    sol = solve_periodic(ode, {"mu": 2.0, "a": 1.0}, guess=fixed, solver=Newton(), free=["mu"],
                         conditions={"x2": 2.19}, backend="vm")
    assert sol.success and 1.9 < sol.params["mu"] < 2.0, (sol.message, sol.params)
    br = continuation(ode, sol, "a", stop=1.3, max_steps=30, free=["mu"], conditions={"x2": 2.19})
    assert br.success and br.status == "stop", br.message
    mus = [p.params["mu"] for p in br.points]
    assert np.ptp(mus) > 0.1  # mu does move to hold the condition
    for p in br.points:
        assert p.free == ("mu",) and p.conditions == {"x2": 2.19} and p.status == "continuation", (p.free, p.status)
        assert abs(p.averages["x2"] - 2.19) <= 1e-9, p.averages
        # the same mean from the orbit's samples (the trapezoidal rule on 2000 uniform phases of the collocation
        # polynomials, whose derivatives jump at the 20 interval ends: measured 3e-6 from the Gauss quadrature)
        assert abs(np.mean(p.sample(2000)[:, 0] ** 2) - 2.19) <= 1e-5


def test_a_branch_that_cannot_land_on_its_stop_fails_saying_so(start, monkeypatch):
    """Every landing failing (direct and fallback, as when the corrector fails near the value): the branch ends as
    a failure naming the value it could not land on -- not as a branch that reached it."""
    monkeypatch.setattr(oc, "_land_value", lambda *args: None)
    br = continuation(start.ode, start, "mu", stop=STOP, max_steps=40)
    assert not br.success and br.status == "failed", (br.status, br.message)
    assert br.message.startswith(f"could not land on mu = {STOP:.10g}"), br.message
    assert all(p.params["mu"] < STOP for p in br.points)
