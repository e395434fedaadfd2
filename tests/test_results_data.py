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
