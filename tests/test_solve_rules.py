"""The rules of a periodic solve that its results report (:mod:`flycas.periodic.solve`), each checked against an
independent route: the branch tangent by the order of the residual along it, the adaptive collocation's
refinement rule against its documented formula, its re-mesh count and meshes against the solves it made, the bounds
check's relative slack on either side, a phase reference from another transcription against a cold start, the
accepted forms of a transcription, and the messages of the failures and refusals a user acts on (the tolerance
missed after the polishing Newton step, a refinement that failed, an autonomous orbit without its period or guess,
an unknown Floquet method, a phase condition for a forced orbit)."""

import math

import casadi as ca
import numpy as np
import pytest

import flycas.periodic.solve as solve_module
from flycas.errors import FlycasError
from flycas.periodic import Collocation, IntegralPhase, Ipopt, MultipleShooting, Newton, PeriodicODE, solve_periodic
from flycas.periodic.solve import solution_from_unknowns, transcription_from

from .test_periodic import VDP_PERIOD
from .test_solution_data import _forced

BACKEND = "vm"


def _vdp() -> PeriodicODE:
    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
    return PeriodicODE.autonomous(f, ["x", "y"], ["mu"])


def _circle(n=48):
    t = 2 * np.pi * np.arange(n) / n
    return np.c_[2 * np.cos(t), -2 * np.sin(t)]


@pytest.mark.parametrize("tr", [MultipleShooting(12, 6), Collocation(10, 3, adapt=False)], ids=str)
def test_the_tangent_is_the_derivative_of_the_unknowns_along_the_direction(tr):
    """sol.tangent.tangent = du/ds along ``direction`` for the solve's square system F(u; p + s e) = 0 with its other
    inputs (the phase reference) held fixed: then F(u + h t; p + h e) = O(h^2) (Taylor: F_u t + F_s = 0), and only
    O(h) for another t -- measured as second-order convergence between h = 1e-3 and 1e-4 (ratio 100 +- 20 %),
    with the step along t removing all but 1 % of F(u; p + h e)'s residual."""
    sol = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=tr, solver=Newton(),
                         direction={"mu": 1.0}, backend=BACKEND, error_estimate=False)
    assert sol.success, sol.message
    t, u, e = sol.tangent.tangent, sol.unknowns, sol.tangent.direction
    assert t is not None and t.shape == u.shape and np.array_equal(e, [1.0])
    F = sol.system.residual_fn()

    def residual(h, along):
        moved = sol.inputs.replace(p=sol.inputs.p + h * e)
        return float(np.max(np.abs(np.asarray(F(u + h * along, *moved.args())).ravel())))

    r3, r4 = residual(1e-3, t), residual(1e-4, t)
    assert 80 <= r3 / r4 <= 120, (r3, r4)
    assert r3 <= 1e-2 * residual(1e-3, 0 * t), (r3, residual(1e-3, 0 * t))


def _counting(monkeypatch, fail_on=None, meshes=None):
    """Record every solve_on_mesh call of the module (its transcription's intervals, and in ``meshes`` its mesh);
    ``fail_on``: the call number (0-based) whose result is turned into a failure, as a solver failure would return
    it."""
    calls = []
    real = solve_module.solve_on_mesh

    def wrapped(prob, tr, *args, **kwargs):
        sol = real(prob, tr, *args, **kwargs)
        calls.append(tr.intervals)
        if meshes is not None:
            meshes.append(tr.mesh)
        if fail_on is not None and len(calls) - 1 == fail_on:
            sol.success, sol.status, sol.message = False, "stub_failure", "stopped by the test"
        return sol

    monkeypatch.setattr(solve_module, "solve_on_mesh", wrapped)
    return calls


TOL = 1e-8
"""The adaptive tests' error tolerance on Van der Pol (mu = 3) from 16 intervals of degree 3 (order 6): the
estimates 1.5e-2, 8.8e-5, 2.6e-6 and 4.8e-8 on 16 to 128 intervals ask for doubling three times, then for a factor
1.2 (4.8)^(1/6) ~ 1.56: both branches of the refinement rule are taken."""


@pytest.fixture(scope="module")
def adapted():
    return solve_periodic(_vdp(), {"mu": 3.0}, guess=_circle(), period=8.86,
                          transcription=Collocation(16, 3, tol=TOL), solver=Newton(), backend=BACKEND)


def test_the_adaptive_refinement_follows_its_documented_rule(adapted):
    """Each step of ``accuracy_history`` [(N, estimate)] goes to N' = ceil(g N), g = min(2, max(1.25, 1.2 (err /
    tol)^(1 / order))) -- or to 2 N (the estimate's refined solution as the start) when N' >= int(1.9 N) -- and the
    last estimate is within the tolerance."""
    sol = adapted
    assert sol.success, sol.message
    hist = sol.evaluations["accuracy_history"]
    order = sol.transcription.order
    assert len(hist) >= 3
    steps = []
    for (n, err), (n_next, _) in zip(hist, hist[1:]):
        g = min(2.0, max(1.25, 1.2 * (err / TOL) ** (1.0 / order)))
        want = math.ceil(g * n)
        want = 2 * n if want >= int(1.9 * n) else want
        assert n_next == want, (n, err, n_next, want)
        steps.append(n_next / n)
    assert any(s == 2 for s in steps) and any(s < 1.9 for s in steps), steps  # both branches taken
    assert hist[-1][1] <= TOL and sol.evaluations["intervals"] == hist[-1][0] == sol.transcription.intervals


def test_the_remesh_count_is_the_number_of_re_solves(monkeypatch):
    """evaluations['remeshes'] counts the re-solves of the equidistribution (tol=None: no refinement), measured by
    counting the solves the adaptation made: every solve after the first is one re-mesh."""
    calls = _counting(monkeypatch)
    sol = solve_periodic(_vdp(), {"mu": 3.0}, guess=_circle(), period=8.86, transcription=Collocation(24, 3),
                         solver=Newton(), backend=BACKEND, error_estimate=False)
    assert sol.success, sol.message
    assert sol.evaluations["remeshes"] == len(calls) - 1 >= 1, (sol.evaluations["remeshes"], calls)


def test_every_solve_after_the_first_is_on_a_mesh_of_the_adaptation(monkeypatch):
    """The adaptation's re-solves -- the equidistribution's, and each refinement's on the estimate's refined mesh
    (at twice the intervals) or on the mesh adapted to the last solution -- are all on non-uniform meshes: none
    falls back to the uniform mesh it would then have to re-mesh again (2 re-meshes in all here, at 16 and 32
    intervals)."""
    meshes = []
    calls = _counting(monkeypatch, meshes=meshes)
    sol = solve_periodic(_vdp(), {"mu": 3.0}, guess=_circle(), period=8.86, transcription=Collocation(16, 3, tol=TOL),
                         solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    assert meshes[0] is None and len(calls) >= 5
    for n, mesh in zip(calls[1:], meshes[1:]):
        assert mesh is not None and len(mesh) == n + 1 and np.ptp(np.diff(mesh)) > 0.1 / n, (n, mesh)
    assert sol.evaluations["remeshes"] == len(calls) - len(sol.evaluations["accuracy_history"])


def test_a_failed_refinement_is_reported_as_accuracy_not_reached(monkeypatch):
    """A refinement solve that fails (here the first one after the equidistribution: the call that changes the number
    of intervals) turns the result into a failure: status 'accuracy_not_reached', the message naming the number of
    intervals, the tolerance and the estimate it started from."""
    calls = _counting(monkeypatch)
    sol = solve_periodic(_vdp(), {"mu": 3.0}, guess=_circle(), period=8.86, transcription=Collocation(16, 3, tol=TOL),
                         solver=Newton(), backend=BACKEND)
    first_refinement = next(i for i, n in enumerate(calls) if n != calls[0])
    monkeypatch.undo()
    calls = _counting(monkeypatch, fail_on=first_refinement)
    failed = solve_periodic(_vdp(), {"mu": 3.0}, guess=_circle(), period=8.86,
                            transcription=Collocation(16, 3, tol=TOL), solver=Newton(), backend=BACKEND)
    assert sol.success and not failed.success
    assert failed.status == "accuracy_not_reached", failed.status
    n = calls[first_refinement]
    assert f"the solve on {n} intervals (to reach the tolerance {TOL:g}" in failed.message, failed.message
    assert "stopped by the test" in failed.message


def test_a_residual_above_the_tolerance_after_the_polishing_step_says_so():
    """IPOPT stopped at its own 1e-8 while the acceptance tolerance is 1e-20 (below round-off): the polishing Newton
    step improves the residual but cannot reach it, and the message says the step was taken."""
    sol = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6),
                         solver=Ipopt(tol=1e-20, options={"tol": 1e-8, "constr_viol_tol": 1e-8}), backend=BACKEND)
    assert not sol.success and sol.status == "residual_above_tol", (sol.status, sol.message)
    assert sol.evaluations["polished"] is True
    assert "exceeds 1e-20 after a Newton step with the exact Jacobian" in sol.message, sol.message


def test_an_autonomous_solution_from_unknowns_needs_the_period():
    """solution_from_unknowns cannot take an autonomous orbit's period from its parameters: it refuses, naming it."""
    sol = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6),
                         solver=Newton(), backend=BACKEND, error_estimate=False)
    with pytest.raises(FlycasError, match="solution_from_unknowns: an autonomous ODE needs the period"):
        solution_from_unknowns(sol.ode, sol.transcription, sol.w, sol.param_vector)
    again = solution_from_unknowns(sol.ode, sol.transcription, sol.w, sol.param_vector, sol.period)
    assert again.success and abs(again.period - sol.period) == 0


def _solved(**kw):
    return solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6),
                          solver=Newton(), backend=BACKEND, error_estimate=False, **kw)


def test_the_bounds_check_accepts_a_value_within_1e_9_relative_of_its_bound():
    """solution_from_unknowns checks each bound with a relative slack of 1e-9 max(1, |bound|) (what a solver that
    stops on a bound leaves): the period 0.5e-9 T outside a bound on either side is accepted, 3e-9 T outside is
    reported as having left its bounds (T = 6.66: the slack scales with |bound|, not 1)."""
    sol = _solved()
    T = sol.period

    def left(lo, hi):
        """The bound problems reported (in the message of a solution that is then not a success)."""
        s = solution_from_unknowns(sol.ode, sol.transcription, sol.w, sol.param_vector, T, bounds=[("period", lo, hi)])
        found = [part for part in s.message.split("; ") if "left its bounds" in part]
        assert s.success == (not found), s.message
        return found

    assert left(T * (1 + 0.5e-9), 2 * T) == [] and left(0.5 * T, T * (1 - 0.5e-9)) == []
    assert left(T, 2 * T) == [] and left(0.5 * T, T) == []  # on the bound itself
    for lo, hi in ((T * (1 + 3e-9), 2 * T), (0.5 * T, T * (1 - 3e-9))):
        found = left(lo, hi)
        assert len(found) == 1 and found[0].startswith(f"period = {T:.10g} left its bounds"), found


def test_a_reference_from_another_transcription_is_interpolated_onto_the_mesh():
    """The phase reference of a solve on Collocation(10, 4) may be a solution on Collocation(10, 3) -- the same mesh,
    other unknowns: it is interpolated (not read as this transcription's w), and the period is the one degree 4 gives
    from a cold start, to its discretisation error (against the published period)."""
    three = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66,
                           transcription=Collocation(10, 3, adapt=False), solver=Newton(), backend=BACKEND)
    four = solve_periodic(_vdp(), {"mu": 1.0}, guess=three, reference=three,
                          transcription=Collocation(10, 4, adapt=False), solver=Newton(), backend=BACKEND)
    alone = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66,
                           transcription=Collocation(10, 4, adapt=False), solver=Newton(), backend=BACKEND)
    assert three.success and four.success and alone.success, four.message
    # the period on a fixed mesh moves with the phase by less than its discretisation error (2.5e-5 here)
    assert abs(four.period - alone.period) <= abs(alone.period - VDP_PERIOD[1.0]), (four.period, alone.period)


@pytest.mark.parametrize("kwargs, message", [
    (dict(guess=None), "an autonomous orbit needs a guess: a state near the cycle (ns,) or samples of one period "
                       "(K, ns), e.g. from a simulation"),
    (dict(floquet_method="qr"), "floquet_method = 'qr': expected one of"),
])
def test_a_bad_request_is_refused_naming_what_is_wrong(kwargs, message):
    args = dict(guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6), solver=Newton(), backend=BACKEND)
    args.update(kwargs)
    with pytest.raises(FlycasError) as err:
        solve_periodic(_vdp(), {"mu": 1.0}, **args)
    assert message in str(err.value), str(err.value)


def test_a_forced_orbit_refuses_a_phase_condition():
    with pytest.raises(FlycasError, match=r"phase: a forced ODE has no phase condition \(its phase is fixed by the "
                                          r"forcing\)"):
        solve_periodic(_forced(), {"F": 0.5, "T": 5.0}, phase=IntegralPhase(), backend=BACKEND)


@pytest.mark.parametrize("solver, plugin", [(Newton(), "newton"), (Ipopt(), "ipopt")])
def test_the_evaluations_name_the_solver_that_ran(solver, plugin):
    sol = solve_periodic(_vdp(), {"mu": 1.0}, guess=_circle(), period=6.66, transcription=MultipleShooting(12, 6),
                         solver=solver, backend=BACKEND, error_estimate=False)
    assert sol.success and sol.evaluations["solver"] == plugin, sol.evaluations


def test_a_transcription_is_read_from_its_name_an_instance_or_its_description():
    """transcription_from: None / 'shooting' / 'collocation', an instance, or the dict of describe() (as result files
    store it); anything else -- another type in the dict, another name -- is refused with the accepted forms."""
    assert transcription_from(None) == MultipleShooting() == transcription_from("shooting")
    assert transcription_from("collocation") == Collocation()
    tr = Collocation(12, 4, mesh=tuple(np.linspace(0, 1, 13) ** 1.5), adapt=False)
    assert transcription_from(tr) is tr and transcription_from(tr.describe()) == tr
    assert transcription_from(MultipleShooting(7, 3).describe()) == MultipleShooting(7, 3)
    for bad in ({"type": "Spectral", "intervals": 10}, "spline", 3.0):
        with pytest.raises(FlycasError) as err:
            transcription_from(bad)
        assert str(err.value) == f"transcription {bad!r}: expected MultipleShooting(...) or Collocation(...)"
    with pytest.raises(FlycasError, match=r"transcription \{'type': 'Collocation', 'nodes': 3\}: .*nodes"):
        transcription_from({"type": "Collocation", "nodes": 3})
