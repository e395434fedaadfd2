"""How accurate a fly orbit's numbers are: error estimates that cover every discretisation.

A periodic orbit of the fly (:func:`flycas.orbit.solve_orbit`) rests on three approximations besides the model
itself, and each leaves its own error in every reported number:

``time_mesh``
    the transcription of the ODE in time (multiple shooting with RK4 steps, or collocation);
``span_quadrature``
    the quadrature of the blade-element loads over the span (:mod:`flycas.aero`, the split rule with ``n_span``
    points per wing);
``sign_smoothing``
    the smoothing of the sign changes of the tabulated coefficient models (:mod:`flycas.coefficients`:
    ``DickinsonCoefficients`` and ``ExpressionCoefficients`` replace |u_c|, |u_n| and sign(u_c u_n) by tanh forms
    of width ``delta``; Wang's closed form needs none).

Each is estimated by refining it alone, at the solution, and recomputing every reported quantity q (the free
parameters in user units, the mean speeds, A_b, Delta Phi, the mean pitch, the energetics, each Floquet
multiplier): the estimate of the error of q is ``factor * |q - q_refined|``, with

* ``time_mesh``: the transcription refined, ``transcription.refined(2)`` (shooting: twice the RK4 steps per
  interval, the engine's Richardson refinement); factor 1 / (1 - 2^-order), Richardson's (order 4 for RK4);
* ``span_quadrature``: twice the span points, 2 ``n_span``; factor 1 for the split rule (it converges fast: the
  refined rule is taken as exact), 1 / (1 - 2^-3) for the midpoint rule (of order 3);
* ``sign_smoothing``: ``delta / 2`` at the refined span rule, compared with ``delta`` there; factor 1.

The refined orbit is reached from the solution by chord-Newton steps with the solution's own factorised Jacobian
(kept in the solver session, :mod:`flycas.periodic.session`), as the engine's Richardson estimate does for the
time mesh (:func:`flycas.periodic.accuracy.estimate`, which reports the period, the multipliers, the averages, the
free parameters and the states; this module adds every number of the fly and the other discretisations): the
refined system has the same unknowns and differs from the solved one by the discretisation error e, so one step
lands within O(e^2) and a few more reach round-off (the scaled residual reached is reported as ``residual``).  A
refinement that changes the unknowns (collocation's finer mesh) is a warm Newton solve instead.  The refined span
and smoothing models and a refined collocation mesh are evaluated in CasADi's virtual machine (no compile: they are
built for the estimate only); the finer shooting mesh uses the orbit's backend (its compiled right-hand side, and
the engine's compiled refined system).

What the estimate means: the totals (``quantities``, ``multiplier_errors``, ``multipliers``, ``averages``) are the
sum of the ``time_mesh`` and ``span_quadrature`` contributions -- the discretisation error, what refining the solve's
numerical settings would change.  The fly with Dickinson's coefficients at the shipped ``hover_dickinson``
settings, against a solve with 4 x the span points and 2 x the mesh: the estimate of the hover amplitude and of each
multiplier is within a factor 0.9 ... 1.8 of the actual difference (``tests/test_error_estimate.py``).
``sign_smoothing`` is reported beside it and is not part of the totals: it is not a discretisation error (refining the
mesh and the span rule does not remove it) but the distance of the smoothed model from the published fits, and it
indicates its order of magnitude, not a bound.  For Dickinson's hover amplitude it is 1.4e-3 deg (delta 0.05 ->
0.025), while delta -> 0.00625 moves the amplitude by 3.2e-3 deg (96 span points, 24 x 48 steps): the limit is
approached slowly, and sharper smoothing needs finer time steps too (the time-mesh error of the amplitude at
24 x 12 grows from 3.6e-6 deg at delta = 0.05 to 3.3e-5 deg at 0.025 and 3.8e-4 deg at 0.00625).

The estimate is computed when ``orbit.error_estimate`` is first read (sweeps that do not ask do not pay): about two
model builds (one more with sign smoothing) and a few residual and Jacobian evaluations, a few seconds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .phase import fly_ode
from .periodic import MultipleShooting, Newton, periodic_system, session, solution_from_unknowns, solve_periodic

__all__ = ["orbit_error_estimate", "refined_orbit", "orbit_quantities", "CONTRIBUTIONS", "TOTAL_OF",
           "REFINED_RESIDUAL_TOL"]

CONTRIBUTIONS = ("time_mesh", "span_quadrature", "sign_smoothing")
"""The estimated contributions (module docstring), in the order they are reported."""

TOTAL_OF = ("time_mesh", "span_quadrature")
"""The contributions summed in the totals: the discretisation error."""

REFINED_RESIDUAL_TOL = 1e-11
"""Chord-Newton steps to a refined discretisation stop at this scaled residual (infinity norm); a refinement that
does not reach 1e-8 within ``_MAX_CHORD_STEPS`` steps is reported as failed (its contribution then has no
numbers and is not in the totals)."""

_MAX_CHORD_STEPS = 6
_ACCEPT_RESIDUAL = 1e-8
_SPAN_ORDER = {"split": None, "midpoint": 3}  # None: the refined rule taken as exact (module docstring)

_SKIPPED_ENERGETICS = ("energy_balance_residual_mW",)  # a check of the power split, not a result


def orbit_quantities(orbit) -> dict[str, float]:
    """The reported scalar quantities of an orbit whose errors are estimated: the free parameters (user-facing
    names and units), the mean speeds [m/s], A_b, Delta Phi, the mean pitch [deg] and the energetics
    (:data:`flycas.energetics.ENERGETICS_KEYS` with a value, without the energy-balance check)."""
    q = {name: float(orbit.params.get(name)) for name in orbit.free}
    q.update(mean_vx=float(orbit.mean_vx), mean_vz=float(orbit.mean_vz), A_b_deg=float(orbit.A_b_deg),
             delta_phi_deg=float(orbit.delta_phi_deg), mean_pitch_deg=float(orbit.mean_pitch_deg))
    for k, v in orbit.energetics.items():
        if v is not None and k not in _SKIPPED_ENERGETICS:
            q[k] = float(v)
    return q


def _difference(name: str, a: float, b: float) -> float:
    d = a - b
    if name == "delta_phi_deg":  # a phase: the difference modulo 360 deg
        d = (d + 180.0) % 360.0 - 180.0
    return abs(d)


def refined_orbit(problem, orbit, orbit_of, model=None, transcription=None, backend: str | None = None):
    """The orbit of ``problem`` on a refined discretisation, from the solved ``orbit`` (module docstring).

    Parameters
    ----------
    problem : the :class:`~flycas.orbit.PeriodicProblem` that ``orbit`` solves
    orbit : a successful :class:`~flycas.orbit.PeriodicOrbit` with its solution
    orbit_of : (problem, PeriodicSolution) -> PeriodicOrbit, the fly's wrapper of an engine solution (what
        :mod:`flycas.orbit` passes: its ``orbit_from_solution`` without the periodicity check and estimate; given
        as an argument because this module sits below :mod:`flycas.orbit`)
    model : refined :class:`~flycas.model.ModelOptions` (default: the problem's)
    transcription : refined transcription (default: the orbit's)
    backend : backend of the refined system (default: the orbit's)

    Returns
    -------
    (PeriodicOrbit or None, dict): the refined orbit (not checked by CVODES; no error estimate of its own) and how
    it was reached: ``{"method": "chord_newton", "steps": k, "residual": r}`` or ``{"method": "newton_solve", ...}``,
    with ``"failed"`` (a reason) when it could not be.
    """
    sol = orbit.solution
    model = problem.model if model is None else model
    tr = sol.transcription if transcription is None else transcription
    backend = sol.backend if backend is None else backend
    fine_problem = dataclasses.replace(problem, model=model)
    ode = fly_ode(model)
    fsys, at = None, None
    if sol.unknowns is not None and sol.inputs is not None:
        coarse = sol.system
        fsys = periodic_system(ode, tr, backend, coarse.free_idx, coarse.cond_names, sol.phase)
        if fsys.nu == coarse.nu:  # the same unknowns: chord-Newton steps with the solution's factorisation
            at = session.recall(sol.tangent.factor_key if sol.tangent is not None else None)
            if at is None or at.lu is None:  # evicted from the session: factorised again, once
                at = session.at_solution(coarse, sol.unknowns, sol.inputs, np.zeros(sol.ode.n_p))
        if at is None or at.lu is None:
            fsys = None
    if fsys is None:  # other unknowns: a warm Newton solve from the orbit's samples
        try:
            fine_sol = solve_periodic(ode, sol.param_vector, guess=sol, transcription=tr, solver=Newton(),
                                      free=sol.free, conditions=sol.conditions, backend=backend,
                                      floquet_method=sol.floquet_method, error_estimate=False)
        except (RuntimeError, ValueError) as err:
            return None, {"method": "newton_solve", "failed": str(err)}
        info = {"method": "newton_solve", "residual": float(fine_sol.residual)}
        if not fine_sol.success:
            info["failed"] = fine_sol.message
            return None, info
        return orbit_of(fine_problem, fine_sol), info
    args = sol.inputs.args()
    F = fsys.residual_fn()
    u = np.array(sol.unknowns, dtype=float)
    steps, res = 0, float("inf")
    try:
        r = np.asarray(F(u, *args)).ravel()
        for steps in range(1, _MAX_CHORD_STEPS + 1):
            u = u - at.lu.solve(r)
            r = np.asarray(F(u, *args)).ravel()
            res = float(np.max(np.abs(r)))
            if not math.isfinite(res) or res <= REFINED_RESIDUAL_TOL:
                break
    except (RuntimeError, ValueError, FloatingPointError) as err:
        return None, {"method": "chord_newton", "steps": steps, "failed": f"evaluation failed: {err}"}
    info = {"method": "chord_newton", "steps": steps, "residual": res}
    if not res <= _ACCEPT_RESIDUAL:
        info["failed"] = f"chord-Newton steps reached a residual {res:.1e} only (needs {_ACCEPT_RESIDUAL:g})"
        return None, info
    w, _, z = fsys.split(u)
    pv = sol.param_vector.copy()
    if fsys.free_idx:
        pv[list(fsys.free_idx)] = z
    mesh = np.asarray(sol.inputs.mesh, dtype=float)
    Jm, qm = fsys.sensitivities_fn()(w, pv, float(ode.period_of(pv)), mesh.reshape(-1, 1))
    J, ns = np.asarray(Jm), ode.ns
    fine_sol = solution_from_unknowns(
        ode, tr, w, pv, backend=backend, solver=sol.solver, status="refined", residual=res, free=sol.free,
        conditions=sol.conditions, floquet_method=sol.floquet_method,
        factors=[J[:, ns * k:ns * (k + 1)] for k in range(fsys.N)],
        averages=dict(zip(ode.average_names, np.asarray(qm).ravel())), mesh=mesh, tol=_ACCEPT_RESIDUAL)
    if not fine_sol.success:
        info["failed"] = fine_sol.message
        return None, info
    return orbit_of(fine_problem, fine_sol), info


def _contribution(orbit, base_q, fine, info, factor: float, refined: dict, reference=None) -> dict:
    """One contribution: factor * |q - q_fine| per quantity and per multiplier (matched by distance)."""
    out = {"refined": refined, "factor": float(factor), **info}
    if fine is None:
        return out
    ref_q = base_q if reference is None else reference[0]
    ref_mu = orbit.multipliers if reference is None else reference[1]
    fq = orbit_quantities(fine)
    out["quantities"] = {k: factor * _difference(k, v, fq[k]) for k, v in ref_q.items() if k in fq}
    mu_f = np.asarray(fine.multipliers)
    out["multiplier_errors"] = [factor * float(np.min(np.abs(mu_f - m))) for m in ref_mu]
    return out


def orbit_error_estimate(problem, orbit, orbit_of) -> dict | None:
    """The error estimate of every reported quantity of ``orbit`` (module docstring), or None if the orbit has no
    solution to refine (a failed solve, an orbit loaded from a file).  ``orbit_of`` as for :func:`refined_orbit`
    (``orbit.error_estimate`` calls this with the fly's wrapper).

    Returns
    -------
    dict (JSON-ready):
        ``multipliers`` : the largest estimated multiplier error (time mesh + span quadrature);
        ``multiplier_errors`` : per multiplier, in the order of ``multiplier_values`` (the orbit's multipliers,
        [re, im]);
        ``averages`` : {mean_vx, mean_vz} [m/s];  ``quantities`` : {name: error} for :func:`orbit_quantities`
        (units as in the names; powers in mW);
        ``covers`` : the contributions in these totals (:data:`TOTAL_OF`, less any that failed);
        ``time_mesh``, ``span_quadrature``, ``sign_smoothing`` : each contribution's ``quantities`` and
        ``multiplier_errors``, its ``refined`` settings, ``factor``, how the refined orbit was reached
        (``method``, ``steps``, ``residual``) and ``failed`` (a reason) if it could not be; ``sign_smoothing`` is
        None for models without smoothing.
    """
    sol = orbit.solution
    if sol is None or not sol.success:
        return None
    model = problem.model
    tr = sol.transcription
    base_q = orbit_quantities(orbit)
    out = {}
    # time mesh: the transcription refined (the engine's Richardson refinement)
    fine_tr = tr.refined(2)
    # shooting keeps its unknowns and reuses the compiled right-hand side; a finer collocation mesh is a new
    # system, solved in the virtual machine rather than compiled for the estimate
    fine, info = refined_orbit(problem, orbit, orbit_of, transcription=fine_tr,
                               backend=sol.backend if isinstance(tr, MultipleShooting) else "vm")
    out["time_mesh"] = _contribution(orbit, base_q, fine, info, 1.0 / (1.0 - 2.0 ** (-tr.order)),
                                     {"transcription": fine_tr.describe()})
    # span quadrature: twice the points
    span_model = dataclasses.replace(model, n_span=2 * model.n_span)
    span_fine, info = refined_orbit(problem, orbit, orbit_of, model=span_model, backend="vm")
    order = _SPAN_ORDER.get(model.span_rule)
    out["span_quadrature"] = _contribution(orbit, base_q, span_fine, info,
                                           1.0 if order is None else 1.0 / (1.0 - 2.0 ** (-order)),
                                           {"n_span": span_model.n_span, "span_rule": model.span_rule})
    # sign smoothing: delta halved, at the refined span rule, against delta there
    coef = model.coefficients
    delta = getattr(coef, "delta", None)
    if delta is None:
        out["sign_smoothing"] = None
    else:
        sharp_model = dataclasses.replace(span_model, coefficients=dataclasses.replace(coef, delta=0.5 * delta))
        refined = {"delta": 0.5 * delta, "n_span": sharp_model.n_span}
        if span_fine is None:
            out["sign_smoothing"] = {"refined": refined, "factor": 1.0,
                                     "failed": "no span-refined orbit to compare with"}
        else:  # against the span-refined orbit, its multipliers each matched to the orbit's own
            sharp, info = refined_orbit(problem, orbit, orbit_of, model=sharp_model, backend="vm")
            mu_s = np.asarray(span_fine.multipliers)
            ref = (orbit_quantities(span_fine), [mu_s[np.argmin(np.abs(mu_s - m))] for m in orbit.multipliers])
            out["sign_smoothing"] = _contribution(orbit, base_q, sharp, info, 1.0, refined, reference=ref)
    covered = [c for c in TOTAL_OF if "quantities" in out[c]]
    if covered:
        quantities = {k: float(sum(out[c]["quantities"].get(k, 0.0) for c in covered)) for k in base_q}
        mu_err = [float(sum(out[c]["multiplier_errors"][i] for c in covered))
                  for i in range(len(orbit.multipliers))]
    else:  # every refinement failed: no numbers, and the contributions say why
        quantities = {k: None for k in base_q}
        mu_err = [None] * len(orbit.multipliers)
    return {
        "multipliers": max(mu_err, default=0.0) if covered else None,
        "multiplier_errors": mu_err,
        "multiplier_values": [[float(m.real), float(m.imag)] for m in orbit.multipliers],
        "averages": {k: quantities[k] for k in ("mean_vx", "mean_vz")},
        "quantities": quantities,
        "covers": covered,
        **out,
    }
