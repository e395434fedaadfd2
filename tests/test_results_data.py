"""Results are data (issue 27): solutions and branches pickle and round-trip through dicts, travel from process pools
and Dask workers with the same numbers, and warm starts work for autonomous ODEs -- also after the in-memory caches
are gone (the predictor is plain data; only the factorisation lives in the solver session)."""

import concurrent.futures
import multiprocessing
import pickle

import casadi as ca
import numpy as np
import pytest

from flycas.periodic import (Branch, Collocation, MultipleShooting, Newton, PeriodicODE, PeriodicSolution,
                             continuation, solve_periodic)

BACKEND = "vm"


def vdp() -> PeriodicODE:
    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    return PeriodicODE.autonomous(ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])]),
                                  ["x", "y"], ["mu"])


def solve_at(mu: float) -> PeriodicSolution:
    """One solve in whatever process runs it (module level, so that a worker can import it)."""
    return solve_periodic(vdp(), {"mu": mu}, guess=[2.0, 0.0], period=6.6 + 0.9 * (mu - 1.0),
                          transcription=MultipleShooting(20, 8),
                          solver=Newton(), backend=BACKEND)


def _same(a: PeriodicSolution, b: PeriodicSolution) -> None:
    assert a.success == b.success and a.status == b.status
    assert a.period == b.period and np.array_equal(a.w, b.w) and np.array_equal(a.multipliers, b.multipliers)
    assert a.residual == b.residual and a.params == b.params


@pytest.mark.parametrize("tr", [MultipleShooting(20, 8), Collocation(30, 4)], ids=["shooting", "collocation"])
def test_solution_pickles_with_its_estimate_and_warm_record(tr):
    sol = solve_periodic(vdp(), {"mu": 1.0}, guess=[2.0, 0.0], period=6.6, transcription=tr, solver=Newton(),
                         backend=BACKEND)
    back = pickle.loads(pickle.dumps(sol))
    _same(sol, back)
    assert back.error_estimate == sol.error_estimate and back.error_estimate["max"] > 0
    assert np.array_equal(back.tangent.u, sol.tangent.u) and back.tangent.system_digest == sol.tangent.system_digest
    assert np.allclose(back.sample(16), sol.sample(16), rtol=0, atol=0)
    warm = solve_periodic(vdp(), {"mu": 1.05}, guess=back, solver=Newton(), backend=BACKEND)
    assert warm.success and warm.evaluations["start"] == "guess"


def test_branch_pickles_and_round_trips_through_a_dict():
    ode = vdp()
    sol = solve_at(1.0)
    br = continuation(ode, sol, "mu", stop=1.5, max_steps=20)
    back = pickle.loads(pickle.dumps(br))
    assert back.status == br.status and len(back) == len(br)
    for a, b in zip(br.points, back.points):
        _same(a, b)
    d = br.to_dict()
    again = Branch.from_dict(d, ode)
    assert again.status == br.status and np.allclose(again.values("mu"), br.values("mu"), rtol=0, atol=0)
    assert [p.period for p in again.points] == [p.period for p in br.points]


def test_solution_round_trips_through_a_dict():
    ode = vdp()
    sol = solve_at(1.0)
    again = PeriodicSolution.from_dict(sol.to_dict(), ode)
    assert again.success and again.period == sol.period and np.array_equal(again.multipliers, sol.multipliers)
    assert np.array_equal(again.w, sol.w) and again.error_estimate == sol.error_estimate


def test_process_pool_returns_the_in_process_numbers():
    mus = [1.0, 1.5]
    here = [solve_at(m) for m in mus]
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        there = list(pool.map(solve_at, mus))
    for a, b in zip(here, there):
        _same(a, b)


def test_dask_local_cluster_returns_the_in_process_numbers():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        there = client.submit(solve_at, 1.5).result(timeout=300)
    _same(solve_at(1.5), there)


def test_autonomous_chain_takes_the_warm_path_every_step_also_after_the_caches_are_gone():
    """20 solves along mu: after the first, every one starts warm (the guess, then its tangent predictor) and
    iterates with the previous Jacobian; with the in-memory caches and the solver session cleared, the predictor
    (plain data in the solution) still starts it, and the solve evaluates Jacobians of its own."""
    from flycas.periodic import session
    from flycas.periodic.system import _structural_discretisation, _system, discretisation

    ode = vdp()
    sol = solve_at(1.0)
    for k in range(1, 20):
        sol = solve_periodic(ode, {"mu": 1.0 + 0.05 * k}, guess=sol, solver=Newton(), backend=BACKEND)
        assert sol.success
        assert sol.evaluations["start"] == ("guess" if k == 1 else "predictor")
        assert sol.evaluations["solver_jacobian"] == "previous"
    session.forget()
    for cache in (_system, _structural_discretisation, discretisation):
        cache.cache_clear()
    nxt = solve_periodic(ode, {"mu": 2.0}, guess=sol, solver=Newton(), backend=BACKEND)
    assert nxt.success and nxt.evaluations["start"] == "predictor" and nxt.evaluations["solver_jacobian"] is None
    cold = solve_periodic(ode, {"mu": 2.0}, guess=[2.0, 0.0], period=7.6, transcription=MultipleShooting(20, 8),
                          solver=Newton(), backend=BACKEND)
    assert abs(nxt.period - cold.period) <= 1e-10


# --- the warm-start record itself (flycas.periodic.tangent), on plain arrays -----------------------------------------

def _record(**kw):
    from flycas.periodic.tangent import BranchTangent

    base = dict(system_digest="abc", u=np.array([1.0, 2.0, 3.0]), p=np.array([0.5, -1.0]), T_scale=1.0,
                mesh=np.linspace(0.0, 1.0, 4), direction=np.array([2.0, 1.0]), tangent=np.array([0.1, -0.2, 0.4]))
    return BranchTangent(**{**base, **kw})


def test_step_along_is_the_step_along_the_stored_direction_or_none():
    """p_new - p = ds e gives ds (e need not be a unit vector); any component off e beyond rtol (relative to the
    step's largest component) gives None; a record without a direction (e = 0) accepts only p itself, as step 0."""
    t = _record()
    assert t.step_along(t.p + 0.375 * t.direction) == 0.375
    assert t.step_along(t.p - 1.5 * t.direction) == -1.5
    off = t.p + 0.375 * t.direction + np.array([0.0, 1e-3])
    assert t.step_along(off) is None
    near = t.p + 0.375 * t.direction + np.array([0.0, 0.375 * 2.0 * 0.5e-9])  # half of rtol * max|dp|
    assert t.step_along(near) == pytest.approx(0.375, rel=1e-9)
    assert t.step_along(t.p + 0.375 * t.direction + np.array([0.0, 0.375 * 2.0 * 2e-9])) is None
    assert t.step_along(off, rtol=1e-2) == pytest.approx(0.375, abs=1e-3)
    still = _record(direction=np.zeros(2))
    assert still.step_along(still.p.copy()) == 0.0 and still.step_along(still.p + [0.0, 1e-12]) is None
    assert t.step_along([0.5, -1.0]) == 0.0  # a list is a parameter vector too
    # the tolerance is relative to the step: rtol = 0 accepts exact steps only, and a small step is held to its size
    assert t.step_along(t.p + 0.5 * t.direction, rtol=0.0) == 0.5
    small = t.p + 1e-3 * t.direction
    assert t.step_along(small + np.array([0.0, 4e-12])) is None  # 3.2e-12 off e against 1e-9 * 0.002
    assert t.step_along(small + np.array([0.0, 0.5e-12])) == pytest.approx(1e-3, rel=1e-9)


def test_predictor_is_the_taylor_step_along_the_branch():
    """predictor(p + ds e) = u + ds du/ds + ds^2 / 2 d2u/ds2 (first order without a curvature); off the direction,
    at ds = 0 or without a tangent it is a copy of u (the caller may modify it)."""
    t = _record()
    ds = 0.25
    assert np.allclose(t.predictor(t.p + ds * t.direction), t.u + ds * t.tangent, rtol=0, atol=1e-15)
    curved = _record(curvature=np.array([1.0, 0.0, -2.0]))
    assert np.allclose(curved.predictor(t.p + ds * t.direction),
                       t.u + ds * t.tangent + 0.5 * ds ** 2 * np.array([1.0, 0.0, -2.0]), rtol=0, atol=1e-15)
    off = t.p + ds * t.direction + np.array([0.0, 1e-4])
    assert np.allclose(t.predictor(off, rtol=1e-2), t.u + t.step_along(off, rtol=1e-2) * t.tangent, rtol=0, atol=1e-15)
    for rec, p_new in ((t, t.p + [0.0, 0.3]), (t, t.p), (_record(tangent=None), t.p + ds * t.direction), (t, off)):
        got = rec.predictor(p_new)
        assert np.array_equal(got, rec.u) and got is not rec.u
        got[0] = 99.0
        assert rec.u[0] == 1.0


def test_curvature_is_the_change_of_the_tangent_over_the_last_step():
    """with_curvature_from(previous) sets d2u/ds2 = (t - t_prev) / ds for the previous record one step ds back along
    the same direction, of the same system and mesh; otherwise (another system, mesh or direction, a missing tangent,
    no step) it leaves the predictor of first order."""
    prev = _record()
    ds = 0.2
    cur = _record(p=prev.p + ds * prev.direction, tangent=np.array([0.3, -0.2, 0.0]))
    cur.with_curvature_from(prev)
    assert np.allclose(cur.curvature, (cur.tangent - prev.tangent) / ds, rtol=1e-12, atol=0)
    cases = [None, _record(system_digest="other"), _record(mesh=np.linspace(0.0, 1.0, 5)),
             _record(mesh=np.array([0.0, 0.2, 0.6, 1.0])), _record(direction=np.array([1.0, 1.0])),
             _record(tangent=None), _record(p=cur.p)]
    for other in cases:
        c = _record(p=prev.p + ds * prev.direction, tangent=np.array([0.3, -0.2, 0.0]))
        c.with_curvature_from(other)
        assert c.curvature is None, other
    no_tangent = _record(p=prev.p + ds * prev.direction, tangent=None)
    no_tangent.with_curvature_from(prev)
    assert no_tangent.curvature is None


def test_record_belongs_to_its_system_and_mesh_and_names_no_lost_factorisation():
    """belongs_to compares the system's content digest and (if given) the mesh exactly; a record whose
    factorisation is not (or no longer) in the solver session has none (at, J and lu are None)."""
    from types import SimpleNamespace

    t = _record()
    assert t.belongs_to(SimpleNamespace(digest="abc")) and not t.belongs_to(SimpleNamespace(digest="abd"))
    assert t.belongs_to(SimpleNamespace(digest="abc"), np.linspace(0.0, 1.0, 4))
    assert not t.belongs_to(SimpleNamespace(digest="abc"), np.array([0.0, 0.3, 0.6, 1.0]))
    for rec in (t, _record(factor_key="no such key")):
        assert rec.at is None and rec.J is None and rec.lu is None
    from flycas.periodic import session

    kept = session.AtSolution(F=np.zeros(3), residual=0.0, J="the Jacobian", lu="its LU", col=np.zeros(3),
                              nz=np.zeros(0), means=np.zeros(0))
    session.remember("test_results_data: a kept factorisation", kept)
    rec = _record(factor_key="test_results_data: a kept factorisation")
    assert rec.at is kept and rec.J == "the Jacobian" and rec.lu == "its LU"
