"""Error estimates of a computed orbit: how far the discretised orbit is from the ODE's (Richardson).

Every successful :class:`~flycas.periodic.solve.PeriodicSolution` carries :func:`estimate` -- the same system solved
on a refined discretisation from the solution, and the differences scaled by the order of the transcription::

    err(q) ~ |q - q_fine| / (1 - 2^-p)

for every reported quantity q: the period, the nontrivial multipliers (matched by distance; for an autonomous
orbit the trivial one, exactly 1 for the ODE, is reported apart as 'trivial_deviation'), the averages, the free
parameters and the states.  The refined discretisation:

* multiple shooting (RK4, order p = 4): the same intervals with twice the steps.  Its unknowns are the same, so the
  refined solution is one Newton step from the solution with the solution's own factorisation (its error is
  O(h^8): the two Jacobians differ by O(h^4)).
* collocation: every interval split in two (the refined mesh contains the solution's).  The solution's
  polynomials give the refined unknowns exactly, and a few Newton iterations on the refined system converge.  The
  period, the multipliers, the averages and the states at the mesh points are superconvergent (p = 2d for
  Gauss-Legendre, 2d - 1 for Radau); the states between the mesh points converge with the stage order (d + 1, or
  d), and are reported apart ('states_between').

Refining rather than coarsening keeps the comparison in the asymptotic range (a coarser mesh can be far from it
and then under- or over-estimate).  The estimate is of the size of the actual error, not a bound: the tests
calibrate it against fine-mesh solves (within x1/3 ... x30).  'max' summarises it as the largest of the period's
relative error, the multipliers', the free parameters' (relative to their scales), the averages' (relative to
1 + |q|) and the states' at the mesh points (scaled) -- what :attr:`Collocation.tol` bounds.
"""

from __future__ import annotations

import numpy as np

from . import session
from .collocation import Collocation
from .shooting import MultipleShooting
from .solvers import Newton, captured, run_solver
from .system import discretisation, periodic_system

__all__ = ["estimate"]


def _system_of(sol, tr):
    ode = sol.ode
    free_idx = tuple(ode.param_names.index(n) for n in sol.free)
    return periodic_system(ode, tr, sol.backend, free_idx, tuple(sol.conditions), sol.phase)


def _system_data(sol) -> None:
    """Give a solution that came from another system (a point of a continuation, of a curve) the unknowns and
    inputs of its own square system at fixed parameters: the orbit, its period and the free parameters held by
    conditions, the phase referred to the orbit itself."""
    from .conditions import IntegralPhase

    ode = sol.ode
    if sol.phase is None and ode.autonomous_kind:
        sol.phase = IntegralPhase()
    system = sol.system
    mesh = sol.mesh
    T_scale = float(sol.period) if ode.autonomous_kind else 1.0
    ref = system.phase_reference(sol.w, sol.param_vector, sol.period, mesh)
    inputs = system.inputs(sol.param_vector, [sol.conditions[k] for k in sol.conditions], ref, (), T_scale, (), (),
                           mesh)
    sol.unknowns = system.unknowns(sol.w, 1.0 if ode.autonomous_kind else None, [sol.params[n] for n in sol.free],
                                   inputs)
    sol.inputs = inputs


def _multiplier_error(mu, mu_f) -> float:
    mu, mu_f = np.asarray(mu), np.asarray(mu_f)
    if not (len(mu) and np.all(np.isfinite(mu)) and np.all(np.isfinite(mu_f))):
        return float("nan")
    return max(float(np.min(np.abs(mu_f - m))) for m in mu)


def _log_error(sol, mu_f) -> float:
    """The largest relative error of a multiplier, |log|mu| - log|mu_fine||, matched by modulus rank (what decides
    Liouville's identity for multipliers far below 1)."""
    a = (sol.log_abs_multipliers if sol.log_abs_multipliers is not None else
         np.log(np.abs(np.asarray(sol.multipliers))))
    if sol.trivial_index is not None:
        a = np.delete(a, sol.trivial_index)
    with np.errstate(divide="ignore"):
        b = np.log(np.abs(np.asarray(mu_f)))
    if len(a) != len(b):
        return float("nan")
    d = np.abs(np.sort(a) - np.sort(b))
    d = d[np.isfinite(d)]
    return float(np.max(d)) if len(d) else float("nan")


def _summary(out: dict, sol) -> dict:
    parts = [out["multipliers"], out.get("states", 0.0)]
    if sol.ode.autonomous_kind:
        parts.append(out["period"] / abs(sol.period))
    for name, v in out["params"].items():
        parts.append(v / sol.ode.param_scale[sol.ode.param_names.index(name)])
    for name, v in out["averages"].items():
        parts.append(v / (1.0 + abs(sol.averages[name])))
    out["max"] = float(max(parts)) if all(np.isfinite(parts)) else float("nan")
    return out


def estimate(sol) -> dict:
    """The Richardson estimate of the discretisation errors of ``sol`` (module docstring): {'period',
    'multipliers', 'states', 'averages': {name: ...}, 'params': {name: ...}, 'max', 'refined', 'ratio', 'order',
    'method'} -- or {'method': 'richardson', 'failed': reason} when the refined solve fails (then the solution's
    accuracy is unknown, and says so)."""
    if not sol.success:
        return {"method": "richardson", "failed": "no accepted solution to refine"}
    if sol.unknowns is None:
        _system_data(sol)
    tr = sol.transcription
    try:
        with captured("error estimate"), np.errstate(all="ignore"):
            if isinstance(tr, MultipleShooting):
                return _summary(_shooting(sol, tr), sol)
            if isinstance(tr, Collocation):
                return _summary(_collocation(sol, tr), sol)
    except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError) as err:
        return {"method": "richardson", "failed": f"the refined solve failed: {str(err).splitlines()[0][:200]}"}
    return {"method": "richardson", "failed": f"no estimate for {type(tr).__name__}"}


def _quantities(sol, system_f, uf, inputs, mesh, factors=None):
    """(period, free parameter values, averages, nontrivial multipliers, w, p) of the refined solution uf."""
    ode = sol.ode
    w, Ts, z = system_f.split(uf)
    pv = sol.param_vector.copy()
    if system_f.free_idx:
        pv[list(system_f.free_idx)] = z
    T = sol.period if Ts is None else float(Ts * inputs.T_scale)
    ns = ode.ns
    Jm, qm = system_f.sensitivities_fn()(w, pv, T, mesh.reshape(-1, 1))
    J, q = np.asarray(Jm), np.asarray(qm).ravel()
    if factors is None:
        factors = [J[:, ns * k:ns * (k + 1)] for k in range(system_f.N)]
    fl = system_f.disc.with_mesh(mesh).multipliers(factors, w, pv, T, sol.floquet_method)
    mu = fl.multipliers if fl.trivial is None else np.delete(fl.multipliers, fl.trivial)
    return T, dict(zip(sol.free, z)), dict(zip(ode.average_names, q)), mu, w, pv


def _compare(sol, T_f, z_f, q_f, mu_f, order):
    denom = 1.0 - 2.0 ** (-order)
    out = {"method": "richardson", "ratio": 2, "order": order,
           "multipliers": _multiplier_error(sol.nontrivial_multipliers, mu_f) / denom,
           "multipliers_relative": _log_error(sol, mu_f) / denom,
           "averages": {k: abs(sol.averages[k] - float(v)) / denom for k, v in q_f.items()},
           "params": {k: abs(sol.params[k] - float(v)) / denom for k, v in z_f.items()}}
    out["period"] = abs(sol.period - T_f) / denom if sol.ode.autonomous_kind else 0.0
    if sol.trivial_index is not None:
        # exactly 1 for the ODE: its distance from 1 is the discretisation's consistency along the flow, a
        # diagnostic reported apart (not an error of a multiplier that matters)
        out["trivial_deviation"] = float(abs(sol.multipliers[sol.trivial_index] - 1.0))
    return out


def _shooting(sol, tr: MultipleShooting) -> dict:
    fine = MultipleShooting(tr.intervals, 2 * tr.steps)
    coarse_sys, fine_sys = _system_of(sol, tr), _system_of(sol, fine)
    u, inputs = sol.unknowns, sol.inputs
    at = session.recall(sol.tangent.factor_key if sol.tangent is not None else None)
    if at is None or at.lu is None:
        at = session.at_solution(coarse_sys, u, inputs, np.zeros(sol.ode.n_p))
        if at is None or at.lu is None:
            raise np.linalg.LinAlgError("the Jacobian at the solution is singular")
    uf = u - at.lu.solve(np.asarray(fine_sys.residual_fn()(u, *inputs.args())).ravel())
    T_f, z_f, q_f, mu_f, w_f, _ = _quantities(sol, fine_sys, uf, inputs, inputs.mesh)
    out = _compare(sol, T_f, z_f, q_f, mu_f, tr.order)
    ns = sol.ode.ns
    dw = np.abs(np.asarray(sol.w) - w_f).reshape(-1, ns)
    out["states"] = float(np.max(dw)) / (1.0 - 2.0 ** (-tr.order))
    out["refined"] = fine.describe()
    return out


def _collocation(sol, tr: Collocation) -> dict:
    ode = sol.ode
    m = np.asarray(sol.mesh, dtype=float)
    fine_mesh = np.r_[np.column_stack([m[:-1], 0.5 * (m[:-1] + m[1:])]).ravel(), [1.0]]
    fine = Collocation(2 * tr.intervals, tr.degree, tr.scheme, adapt=False, max_intervals=2 * tr.intervals)
    fsys = _system_of(sol, fine)
    fdisc = discretisation(ode, fine, sol.backend).with_mesh(fine_mesh)
    X = sol.evaluate(fdisc.point_tau)  # the solution's polynomials at the refined points (exact)
    wf0 = (X / ode.state_scale).ravel()
    inputs = sol.inputs
    ref = (fsys.phase_reference(wf0, sol.param_vector, sol.period, fine_mesh) if sol.phase is not None
           else np.zeros(0))
    finputs = fsys.inputs(inputs.p, inputs.target, ref, (), inputs.T_scale, (), (), fine_mesh)
    Ts = None if not ode.autonomous_kind else sol.period / inputs.T_scale
    uf0 = fsys.unknowns(wf0, Ts, [sol.params[n] for n in sol.free], finputs)
    run = run_solver(fsys, Newton(tol=min(1e-10, max(sol.tol, 1e-13)), max_iter=20), uf0, finputs)
    if not run.solver_success:
        raise RuntimeError(f"Newton on the refined mesh did not converge ({run.solver_status})")
    T_f, z_f, q_f, mu_f, w_f, pv_f = _quantities(sol, fsys, run.u, finputs, fine_mesh)
    # the refined solution: the mesh adaptation continues from it when the estimate is above its tolerance
    sol.__dict__["_refined"] = (fine.with_mesh(fine_mesh), w_f, pv_f, T_f if ode.autonomous_kind else None,
                                fine_mesh)
    out = _compare(sol, T_f, z_f, q_f, mu_f, tr.order)
    d = len(fdisc.r) - 1
    # the states at the solution's own mesh points (every other interval start of the refined mesh): superconvergent
    Wc = np.asarray(sol.w).reshape(tr.intervals, d + 1, ode.ns)[:, 0, :]
    Wf = np.asarray(w_f).reshape(fine.intervals, d + 1, ode.ns)[::2, 0, :]
    out["states"] = float(np.max(np.abs(Wc - Wf))) / (1.0 - 2.0 ** (-tr.order))
    # between the mesh points: both polynomials at the solution's collocation points
    disc = sol._disc
    tau_c = disc.point_tau
    Xc = sol.evaluate(tau_c) / ode.state_scale
    Xf = fdisc.evaluate(w_f, pv_f, T_f, tau_c) / ode.state_scale
    out["states_between"] = float(np.max(np.abs(Xc - Xf))) / (1.0 - 2.0 ** (-tr.stage_order))
    out["refined"] = {"type": "Collocation", "intervals": fine.intervals, "degree": fine.degree,
                      "scheme": fine.scheme, "split": "every interval in two"}
    return out
