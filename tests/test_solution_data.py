"""A periodic solution as plain data (:class:`flycas.periodic.PeriodicSolution`): to_dict is JSON and from_dict
restores it field for field (autonomous and forced, free parameters with their conditions, either solver, an adapted
mesh); a dictionary written before a field existed reads with that field's documented default; a pickled solution
carries its error estimate; and start='simulate' refuses a start it cannot simulate from, naming what is missing."""

import json
import math
import pickle

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.periodic import Collocation, Ipopt, MultipleShooting, Newton, PeriodicODE, PeriodicSolution, solve_periodic
from flycas.periodic.solvers import RESIDUAL_TOL

from .test_periodic import VDP_PERIOD

BACKEND = "vm"


def _vdp() -> PeriodicODE:
    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
    g = ca.Function("avg", [x, mu], [x[0] ** 2])
    return PeriodicODE.autonomous(f, ["x", "y"], ["mu"], averages=g, average_names=["x2"])


def _forced() -> PeriodicODE:
    """x'' + 0.1 x' + x = F cos(2 pi t / T), T a parameter."""
    x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p", 2)
    f = ca.Function("osc", [x, t, p], [ca.vertcat(x[1], -0.1 * x[1] - x[0] + p[0] * ca.cos(2 * math.pi * t / p[1]))])
    return PeriodicODE.forced(f, ca.Function("T", [p], [p[1]]), ["x", "v"], ["F", "T"])


def _circle(n=48):
    t = 2 * np.pi * np.arange(n) / n
    return np.c_[2 * np.cos(t), -2 * np.sin(t)]


CASES = {
    "autonomous, Newton, shooting": lambda: solve_periodic(
        _vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6), solver=Newton(),
        backend=BACKEND),
    "autonomous, mu free for the mean of x^2, IPOPT, adapted collocation": lambda: solve_periodic(
        _vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=Collocation(12, 3), solver=Ipopt(),
        free=["mu"], conditions={"x2": 2.0}, backend=BACKEND),
    "forced, Newton, collocation": lambda: solve_periodic(
        _forced(), {"F": 0.5, "T": 5.0}, transcription=Collocation(10, 3, adapt=False), solver=Newton(),
        backend=BACKEND),
    "a failed solve (Newton stopped after one iteration)": lambda: solve_periodic(
        _vdp(), {"mu": 1.0}, guess=_circle(), period=6.0, transcription=MultipleShooting(12, 6),
        solver=Newton(max_iter=1), backend=BACKEND),
}

KEYS = {"success", "status", "message", "kind", "period", "state_names", "x0", "multipliers", "trivial_index",
        "max_abs_multiplier", "stable", "residual", "tol", "solver_success", "solver_status", "params", "averages",
        "free", "conditions", "iterations", "solve_time_s", "transcription", "solver", "backend", "floquet_method",
        "mesh", "w", "error_estimate", "evaluations"}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    sol = CASES[request.param]()
    assert sol.success == (not request.param.startswith("a failed")), sol.message
    return sol


def test_the_dictionary_has_the_documented_keys(case):
    """The keys a stored solution has (the JSON files of `flycas solve --json` and the branch files are read by
    other programs): exactly these."""
    assert set(case.to_dict()) == KEYS


def _json(d):
    return json.loads(json.dumps(d, allow_nan=False))


def test_a_solution_round_trips_through_json_field_for_field(case):
    """from_dict(to_dict) gives the same dictionary again, exactly, and the same orbit: period, unknowns, mesh,
    multipliers, parameters, averages, free parameters and conditions, solver and transcription."""
    d = _json(case.to_dict())
    back = PeriodicSolution.from_dict(d, case.ode)
    assert _json(back.to_dict()) == d
    assert back.success is case.success and back.status == case.status and back.message == case.message
    assert back.period == case.period and np.array_equal(back.w, case.w) and np.array_equal(back.x0, case.x0)
    assert back.multipliers.dtype == complex and np.array_equal(back.multipliers, case.multipliers)
    assert back.params == case.params and back.averages == case.averages
    assert tuple(back.free) == tuple(case.free) and back.conditions == case.conditions
    assert back.transcription == case.transcription and back.solver == case.solver and back.backend == BACKEND
    assert back.tol == case.tol and back.iterations == case.iterations and back.solve_time_s == case.solve_time_s
    assert back.solver_success == case.solver_success and back.solver_status == case.solver_status
    assert back.evaluations == _json(dict(case.evaluations)) and back.floquet_method == case.floquet_method
    assert (back.mesh is None) == (case.mesh is None)
    if case.mesh is not None:
        assert np.array_equal(back.mesh, case.mesh)
    assert back.residual == case.residual and back.error_estimate == _json(case.error_estimate)


def test_a_dictionary_from_before_the_optional_fields_reads_with_their_defaults(case):
    """Without tol, solver_success, solver_status, evaluations and error_estimate: the acceptance tolerance
    RESIDUAL_TOL, None, None, {} and no stored estimate."""
    d = _json(case.to_dict())
    for k in ("tol", "solver_success", "solver_status", "evaluations", "error_estimate"):
        d.pop(k)
    back = PeriodicSolution.from_dict(d, case.ode)
    assert back.tol == RESIDUAL_TOL and back.solver_success is None and back.solver_status is None
    assert back.evaluations == {} and back._estimate is None
    assert back.period == case.period and np.array_equal(back.multipliers, case.multipliers)


def test_a_solution_of_other_states_is_refused_naming_both():
    """from_dict for an ODE whose states differ names the stored states and the ODE's."""
    sol = CASES["autonomous, Newton, shooting"]()
    with pytest.raises(FlycasError, match=r"other states \(\['x', 'y'\] vs \['x', 'v'\]\)"):
        PeriodicSolution.from_dict(sol.to_dict(), _forced())


def test_a_pickled_solution_carries_its_estimate_not_a_recipe():
    """A solution whose error estimate is lazy and not yet read is pickled with the estimate computed (the copy
    needs neither the cache nor the refined solve); the refined solution itself stays behind."""
    sol = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6),
                         solver=Newton(), backend=BACKEND, error_estimate="lazy")
    assert sol._estimate is None and sol._estimate_wanted
    state = sol.__getstate__()
    assert state["_estimate"] is not None and state["_estimate"] == sol._estimate and "_refined" not in state
    back = pickle.loads(pickle.dumps(sol))
    assert back._estimate == sol.error_estimate and back.error_estimate["max"] > 0
    off = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6),
                         solver=Newton(), backend=BACKEND, error_estimate=False)
    assert off.__getstate__()["_estimate"] is None  # never asked for: nothing computed


@pytest.mark.parametrize("kwargs, message", [
    ({"guess": [2.0, 0.0]}, r"start='simulate': an autonomous orbit needs a period guess \(the simulation's length\)"),
    ({"guess": [2.0, 0.0], "period": -1.0}, r"an autonomous orbit needs a period guess"),
    ({"guess": [2.0, 0.0, 1.0], "period": 6.6}, r"start='simulate': the guess needs a finite initial state of "
                                                r"shape \(2,\)"),
    ({"guess": [2.0, float("nan")], "period": 6.6}, r"the guess needs a finite initial state of shape \(2,\)"),
])
def test_a_simulated_start_needs_a_finite_state_and_a_period(kwargs, message):
    """start='simulate' settles a trajectory from the guess's state for the guessed period: without a positive
    period, or with a state of the wrong shape or not finite, it refuses and says what it needs."""
    with pytest.raises(FlycasError, match=message):
        solve_periodic(_vdp(), {"mu": 1.0}, transcription=MultipleShooting(12, 6), solver=Newton(),
                       backend=BACKEND, start="simulate", **kwargs)


@pytest.mark.parametrize("which", ["autonomous", "forced"])
def test_a_simulated_start_finds_the_orbit_of_a_good_guess(which):
    """start='simulate' settles a trajectory from a state off the orbit (for the guessed period, or the forcing's)
    and solves from it on the trajectory's arclength mesh: the orbit of a good guess on the uniform mesh, to the
    transcription's error (multiple shooting 40 x 10, RK4: Van der Pol's period within 1e-6 of the published
    T(1) = 6.6632868593 on both meshes)."""
    if which == "autonomous":
        ode, p, kw = _vdp(), {"mu": 1.0}, {"period": 6.6}
        good = solve_periodic(ode, p, guess=_circle(), transcription=MultipleShooting(40, 10), solver=Newton(),
                              backend=BACKEND, **kw)
        sim = solve_periodic(ode, p, guess=[0.5, 0.0], transcription=MultipleShooting(40, 10), solver=Newton(),
                             backend=BACKEND, start="simulate", **kw)
        assert abs(good.period - VDP_PERIOD[1.0]) <= 1e-6 and abs(sim.period - VDP_PERIOD[1.0]) <= 1e-6
    else:
        ode, p = _forced(), {"F": 0.5, "T": 5.0}
        good = solve_periodic(ode, p, transcription=MultipleShooting(40, 10), solver=Newton(), backend=BACKEND)
        sim = solve_periodic(ode, p, guess=[3.0, -1.0], transcription=MultipleShooting(40, 10), solver=Newton(),
                             backend=BACKEND, start="simulate")
    assert good.success and sim.success, (good.message, sim.message)
    assert abs(sim.period - good.period) <= 2e-6 * good.period
    assert np.allclose(np.sort(np.abs(sim.multipliers)), np.sort(np.abs(good.multipliers)), rtol=1e-4, atol=1e-8)
