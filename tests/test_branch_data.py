"""A branch as plain data (:class:`flycas.periodic.Branch`): to_dict is JSON, from_dict restores every field, and a
dictionary written before a field existed reads with that field's documented default.

The branch is the analytic torus model's (tests/test_continuation.py): a Neimark-Sacker point at lambda = 0 and a
user point at lambda = 0.1, so every kind of record a branch holds is in it; an unlocated record and a curve's fields
are added to its dictionary by hand.
"""

import json

import numpy as np
import pytest

from flycas.periodic import MultipleShooting, Newton, continuation, solve_periodic
from flycas.periodic.orbit_continuation import Branch

from .test_continuation import torus_ode


@pytest.fixture(scope="module")
def branch():
    ode = torus_ode()
    t = 2 * np.pi * np.arange(32) / 32
    sol = solve_periodic(ode, {"lam": -0.2, "nu": 0.0}, guess=np.c_[np.cos(t), np.sin(t), np.zeros((32, 2))],
                         period=1.0, transcription=MultipleShooting(10, 8), solver=Newton(), backend="vm")
    assert sol.success, sol.message
    br = continuation(ode, sol, "lam", stop=0.15, max_steps=30, user_values=[0.1])
    assert br.success and br.status == "stop", br.message
    assert [b.kind for b in br.bifurcations] == ["neimark_sacker"] and len(br.user_points) == 1
    return ode, br


def _json(d):
    return json.loads(json.dumps(d, allow_nan=False))


def test_a_branch_round_trips_through_json_field_for_field(branch):
    """from_dict(to_dict) restores every field: its dictionary again, exactly, and the fields' types."""
    ode, br = branch
    d = _json(br.to_dict())
    back = Branch.from_dict(d, ode)
    assert _json(back.to_dict()) == d
    assert isinstance(back.parameters, tuple) and back.parameters == ("lam",)
    assert back.success is True and back.status == "stop" and back.message == br.message
    assert back.end == br.end and back.end["status"] == "stop" and back.end["value"] == 0.15
    assert back.rejected == br.rejected and back.rejected_by_counts == br.rejected_by_counts
    assert back.wall_time_s == br.wall_time_s > 0 and back.notes == br.notes and back.kind is None
    assert back.theta is None and back.homoclinic is None and back.ode is ode
    assert isinstance(back.arclength, np.ndarray) and np.array_equal(back.arclength, br.arclength)
    assert np.array_equal(back.values("lam"), br.values("lam")) and np.array_equal(back.periods, br.periods)


def test_the_bifurcation_records_keep_their_values_and_solutions(branch):
    """A located record: its complex multipliers, theta, test value and index, and the solution of its own point
    (by index) -- not another point's."""
    ode, br = branch
    back = Branch.from_dict(_json(br.to_dict()), ode)
    (a,), (b,) = br.bifurcations, back.bifurcations
    assert b.kind == a.kind == "neimark_sacker" and b.status == "located" and b.located
    assert b.parameter == "lam" and b.value == a.value and b.params == a.params and b.period == a.period
    assert b.multipliers.dtype == complex and np.array_equal(b.multipliers, a.multipliers)
    assert np.array_equal(b.critical, a.critical) and np.all(np.abs(b.critical.imag) > 0.1)
    assert b.theta == a.theta and b.test_value == a.test_value and b.index == a.index
    assert b.bracket is None and b.reason == ""
    assert b.solution is back.points[b.index]
    assert b.solution.params["lam"] == br.points[a.index].params["lam"]


def test_the_user_points_keep_their_solutions(branch):
    """A user point's solution is a PeriodicSolution again (the others keys as written)."""
    ode, br = branch
    back = Branch.from_dict(_json(br.to_dict()), ode)
    (u,), (v,) = br.user_points, back.user_points
    assert set(v) == set(u) and v["parameter"] == "lam" and v["value"] == 0.1 and v["index"] == u["index"]
    assert v["solution"].params["lam"] == pytest.approx(0.1, abs=1e-12)
    assert v["solution"].period == u["solution"].period and np.array_equal(v["solution"].w, u["solution"].w)


def test_an_unlocated_record_and_a_curve_read_back(branch):
    """An unlocated record keeps its bracket (a tuple) and reason, and an index past the last point refers to the
    last one; a curve keeps its kind and theta (an array); rejected steps and notes are kept."""
    ode, br = branch
    d = _json(br.to_dict())
    rec = dict(d["bifurcations"][0], status="unlocated", bracket=[0.01, 0.02], reason="the location failed",
               index=len(d["points"]) + 3)
    n = len(d["points"])
    d.update(bifurcations=[d["bifurcations"][0], rec], kind="neimark_sacker", theta=list(np.linspace(1.0, 2.0, n)),
             rejected=3, rejected_by_counts=1, notes=["a note"])
    back = Branch.from_dict(d, ode)
    loc, unl = back.bifurcations
    assert loc.status == "located" and unl.status == "unlocated" and not unl.located
    assert unl.bracket == (0.01, 0.02) and isinstance(unl.bracket, tuple) and unl.reason == "the location failed"
    assert unl.solution is back.points[-1] and back.unlocated == [unl]
    assert back.kind == "neimark_sacker" and isinstance(back.theta, np.ndarray)
    assert np.array_equal(back.theta, np.linspace(1.0, 2.0, n))
    assert (back.rejected, back.rejected_by_counts, back.notes) == (3, 1, ["a note"])
    assert _json(back.to_dict()) == d


def test_a_dictionary_from_before_the_optional_fields_reads_with_their_defaults(branch):
    """Without kind, theta, rejected, rejected_by_counts, wall_time_s, end, homoclinic, notes and a record's
    status, bracket and reason: None, None, 0, 0, 0.0, None, None, [] and 'located', None, ''."""
    ode, br = branch
    d = _json(br.to_dict())
    for k in ("kind", "theta", "rejected", "rejected_by_counts", "wall_time_s", "end", "homoclinic", "notes"):
        d.pop(k)
    for b in d["bifurcations"]:
        for k in ("status", "bracket", "reason"):
            b.pop(k)
    back = Branch.from_dict(d, ode)
    assert back.kind is None and back.theta is None and back.end is None and back.homoclinic is None
    assert back.rejected == 0 and back.rejected_by_counts == 0 and back.wall_time_s == 0.0 and back.notes == []
    (b,) = back.bifurcations
    assert b.status == "located" and b.bracket is None and b.reason == ""
    assert back.success is True and len(back) == len(br)


def test_a_bifurcation_the_locator_cannot_land_on_is_recorded_unlocated(branch, monkeypatch):
    """The same branch with the locator failing without a reason (Brent's search returning nothing): the
    Neimark-Sacker point is kept as an unlocated record -- the default reason, the bracket of the step that crossed
    it around lambda = 0, the solution of that step's end -- with the branch's period scale, as the located one."""
    import flycas.periodic.orbit_continuation as oc

    ode, br = branch
    real = oc._land
    monkeypatch.setattr(oc, "_land", lambda track, a, b, psi, tol, value=None: (
        (None, None) if value is None else real(track, a, b, psi, tol, value)))
    again = continuation(ode, br.points[0], "lam", stop=0.15, max_steps=30, user_values=[0.1])
    (loc,), (unl,) = br.bifurcations, again.bifurcations
    assert unl.kind == "neimark_sacker" and unl.status == "unlocated" and not unl.located
    assert unl.reason == "the location failed"
    lo, hi = unl.bracket
    assert lo < loc.value < hi and unl.value == 0.5 * (lo + hi) and unl.solution.params["lam"] == hi
    assert unl.period_scale == loc.period_scale > 0
