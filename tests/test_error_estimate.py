"""Issue 25, item 6: the fly's error estimate covers every discretisation (flycas.accuracy).

* Dickinson's coefficients at the shipped ``hover_dickinson`` settings: the estimate of the hover amplitude and of
  each Floquet multiplier is within x1/3 ... x30 of the difference to a solve with 4 x the span points and 2 x the
  mesh (the span rule's error of the amplitude, 9.3e-5 deg, is 26 times the time mesh's: an estimate of the mesh
  alone is 25 times too small).
* The paper's hover: the same for the mean positive joint power ("without elastic storage").
* The chord-Newton refinements land on the orbits a full Newton solve of the refined problem finds, the time-mesh
  contribution's largest multiplier error is the engine's Richardson estimate, and a refinement that fails is
  reported and left out of the totals.
"""

import dataclasses
import json

import numpy as np
import pytest

from flycas import accuracy
from flycas.coefficients import DickinsonCoefficients
from flycas.model import ModelOptions
from flycas.orbit import MultipleShooting, Newton, PeriodicOrbit, PeriodicProblem, solve_orbit
from flycas.problems import load_problem

LO, HI = 1.0 / 3.0, 30.0  # the acceptance window of the estimate against the actual difference


def _reference(problem, orbit, span_factor=4, mesh_factor=2):
    """The same problem with span_factor x the span points and mesh_factor x the RK4 steps (VM: nothing to compile)."""
    model = dataclasses.replace(problem.model, n_span=span_factor * problem.model.n_span)
    tr = orbit.solution.transcription
    ref = solve_orbit(dataclasses.replace(problem, model=model), MultipleShooting(tr.intervals, mesh_factor * tr.steps),
                      Newton(), guess=orbit.s0, check=False, backend="vm", error_estimate=False)
    assert ref.success, ref.message
    return ref


def _matched_errors(orbit, ref):
    return [float(np.min(np.abs(ref.multipliers - m))) for m in orbit.multipliers]


def _ratio(estimate, actual):
    return estimate / actual if actual > 0 else float("inf")


def _shipped(name):
    """A shipped problem at its settings (VM), its error estimate and its 4 x span, 2 x mesh reference."""
    problem = load_problem(name)
    pp = problem.periodic_problem()
    o = solve_orbit(pp, problem.transcription, problem.solver, backend="vm")
    assert o.success, o.message
    return pp, o, o.error_estimate, _reference(pp, o)


@pytest.fixture(scope="module")
def dickinson():
    return _shipped("hover_dickinson")


def test_dickinson_hover_amplitude_and_multipliers_estimated_with_the_span_rule(dickinson):
    pp, o, est, ref = dickinson
    assert est["covers"] == ["time_mesh", "span_quadrature"]
    name = "stroke_amplitude_deg"
    actual = abs(o.params.get(name) - ref.params.get(name))
    assert actual > 5e-5  # the span rule's error the estimate used to be silent about
    ratios = {name: _ratio(est["quantities"][name], actual)}
    for i, (e, a) in enumerate(zip(est["multiplier_errors"], _matched_errors(o, ref))):
        ratios[f"mu_{i}"] = _ratio(e, a)
    assert all(LO <= r <= HI for r in ratios.values()), ratios
    # the time mesh alone would not have said it
    assert est["time_mesh"]["quantities"][name] < LO * actual
    assert est["multipliers"] == max(est["multiplier_errors"])
    assert [complex(*v) for v in est["multiplier_values"]] == list(o.multipliers)


def test_refinements_land_on_full_solves_of_the_refined_problems(dickinson):
    """Chord-Newton steps with the solution's factorisation against Newton solves of the span-refined and the
    sharper-smoothed problem (their difference to the orbit is the contribution, to 1e-4 relative)."""
    pp, o, est, _ = dickinson
    name = "stroke_amplitude_deg"
    span_model = dataclasses.replace(pp.model, n_span=2 * pp.model.n_span)
    sharp_model = dataclasses.replace(span_model, coefficients=DickinsonCoefficients(delta=0.025))
    full = {}
    for key, model in (("span", span_model), ("sharp", sharp_model)):
        f = solve_orbit(dataclasses.replace(pp, model=model), o.solution.transcription, Newton(), guess=o.s0,
                        check=False, backend="vm", error_estimate=False)
        assert f.success, f.message
        full[key] = f
    span = est["span_quadrature"]
    assert span["method"] == "chord_newton" and span["residual"] <= accuracy.REFINED_RESIDUAL_TOL
    assert span["quantities"][name] == pytest.approx(abs(o.params.get(name) - full["span"].params.get(name)),
                                                     rel=1e-4)
    assert max(span["multiplier_errors"]) == pytest.approx(max(_matched_errors(o, full["span"])), rel=1e-4)
    smooth = est["sign_smoothing"]
    assert smooth["refined"] == {"delta": 0.025, "n_span": 48}
    assert smooth["quantities"][name] == pytest.approx(
        abs(full["span"].params.get(name) - full["sharp"].params.get(name)), rel=1e-4)
    assert "sign_smoothing" not in est["covers"]


@pytest.fixture(scope="module")
def paper_hover():
    return _shipped("hover")


def test_paper_hover_mean_positive_joint_power_estimate(paper_hover):
    pp, o, est, ref = paper_hover
    key = "mean_positive_joint_power_mW"
    actual = abs(o.energetics[key] - ref.energetics[key])
    assert LO <= _ratio(est["quantities"][key], actual) <= HI, (est["quantities"][key], actual)
    name = "stroke_amplitude_deg"
    actual = abs(o.params.get(name) - ref.params.get(name))
    assert LO <= _ratio(est["quantities"][name], actual) <= HI, (est["quantities"][name], actual)
    assert est["sign_smoothing"] is None  # Wang's closed form smooths nothing


def test_time_mesh_contribution_is_the_engines_richardson_estimate(paper_hover):
    """Two routes to the same refinement: the fly layer's per-multiplier errors and the engine's largest one."""
    _, o, est, _ = paper_hover
    engine = o.solution.error_estimate
    assert engine["refined"] == est["time_mesh"]["refined"]["transcription"]
    assert max(est["time_mesh"]["multiplier_errors"]) == pytest.approx(engine["multipliers"], rel=1e-6)
    assert est["time_mesh"]["quantities"]["mean_vx"] == pytest.approx(engine["averages"]["mean_vx"], rel=1e-6,
                                                                      abs=1e-15)


@pytest.fixture(scope="module")
def small():
    """A cheap orbit (12 span points, 16 x 8, VM) for the bookkeeping tests."""
    pp = PeriodicProblem(model=ModelOptions(n_span=12))
    o = solve_orbit(pp, MultipleShooting(16, 8), Newton(), backend="vm")
    assert o.success, o.message
    return pp, o


def test_estimate_in_json_round_trip_and_off_when_not_asked(small, tmp_path):
    pp, o = small
    d = json.loads(json.dumps(o.to_dict(), allow_nan=False))
    est = d["error_estimate"]
    assert est["covers"] == ["time_mesh", "span_quadrature"] and est["sign_smoothing"] is None
    assert set(est["quantities"]) >= {"A_b_deg", "mean_vz", "mean_positive_joint_power_mW"}
    o.save(tmp_path / "o.json")
    assert PeriodicOrbit.load(tmp_path / "o.json").error_estimate == est
    off = solve_orbit(pp, MultipleShooting(16, 8), Newton(), guess=o, backend="vm", error_estimate=False)
    assert off.success and off.error_estimate is None
    # a file written before issue 25 holds the engine's time-mesh estimate only: read, and said so
    from flycas.cli import _error_estimate_lines

    d["error_estimate"] = {"multipliers": 3.3e-8, "averages": {"mean_vx": 1e-9, "mean_vz": 1e-9}, "ratio": 2.0,
                           "order": 4, "refined": {"type": "MultipleShooting", "intervals": 16, "steps": 16}}
    old = PeriodicOrbit.from_dict(d)
    assert _error_estimate_lines(old) == ["  error estimate (time mesh only, as written by an older flycas): "
                                          "multipliers +-3.3e-08"]


def test_a_failed_refinement_is_reported_and_left_out(small, monkeypatch):
    """A test double makes the span refinement fail: the totals cover the time mesh only and say so."""
    pp, o0 = small
    real = accuracy.refined_orbit

    def failing(problem, orbit, orbit_of, model=None, **kw):
        if model is not None:
            return None, {"method": "chord_newton", "failed": "forced failure (test double)"}
        return real(problem, orbit, orbit_of, model=model, **kw)

    monkeypatch.setattr(accuracy, "refined_orbit", failing)
    o = solve_orbit(pp, MultipleShooting(16, 8), Newton(), guess=o0, backend="vm")
    est = o.error_estimate
    assert est["covers"] == ["time_mesh"]
    assert est["span_quadrature"]["failed"] == "forced failure (test double)"
    assert "quantities" not in est["span_quadrature"]
    assert est["quantities"] == pytest.approx(est["time_mesh"]["quantities"])


def test_collocation_time_mesh_by_a_warm_solve(small):
    """Collocation's finer mesh has other unknowns: the refinement is a Newton solve, and its multipliers' estimate
    is within the window of the actual error against a four times finer mesh."""
    from flycas.orbit import Collocation

    pp, o0 = small
    o = solve_orbit(pp, Collocation(16, 3), Newton(), guess=o0, check=False, backend="vm")
    assert o.success, o.message
    est = o.error_estimate
    assert est["time_mesh"]["method"] == "newton_solve"
    ref = solve_orbit(pp, Collocation(64, 3), Newton(), guess=o0, check=False, backend="vm", error_estimate=False)
    actual = max(_matched_errors(o, ref))
    assert LO <= _ratio(max(est["time_mesh"]["multiplier_errors"]), actual) <= HI, (est["time_mesh"], actual)


def test_cli_prints_the_estimate(tmp_path, capsys, dickinson):
    from flycas.cli import _error_estimate_lines, main

    path = tmp_path / "hover.toml"
    path.write_text('kind = "orbit"\n[trim]\nfree = ["stroke_amplitude_deg"]\nmean_vz = 0.0\n'
                    '[transcription]\nintervals = 16\nsteps = 8\n[solver]\nname = "newton"\n[model]\nn_span = 12\n')
    assert main(["orbit", str(path), "--backend", "vm"]) == 0
    out = capsys.readouterr()
    assert "error estimate (time mesh + span quadrature): stroke_amplitude_deg +-" in out.out
    assert "sign smoothing" not in out.out
    assert "flycas: estimating the errors (finer time mesh, twice the span points;" in out.err  # seconds: said
    assert main(["orbit", str(path), "--backend", "vm", "--json", "--no-error-estimate"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["error_estimate"] is None and "estimating" not in out.err
    lines = _error_estimate_lines(dickinson[1])
    assert lines[0].startswith("  error estimate (time mesh + span quadrature): stroke_amplitude_deg +-")
    assert lines[1].startswith("  sign smoothing (delta halved to 0.025; beside the estimate, not in it): ")
