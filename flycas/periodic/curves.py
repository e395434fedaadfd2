"""Two-parameter curves of bifurcations and branch switching at a period doubling.

:func:`continue_bifurcation` continues a located fold, period-doubling or Neimark-Sacker point in two parameters.
The curve solves the variational extension of :mod:`flycas.periodic.variational` -- the orbit together with its
critical Floquet eigenfunction, with the normalisations of :mod:`flycas.periodic.system` -- with both parameters
free (and the multiplier's argument theta free for the eigen extension), closed by the pseudo-arclength equation, on the loop of
:mod:`flycas.periodic.orbit_continuation`.  This is the *fully extended* system of AUTO (Doedel, Govaerts & Kuznetsov,
SIAM J. Numer. Anal. 41, 2002), chosen over the minimally augmented scalar of MatCont and BifurcationKit.jl because
CasADi's Newton needs every condition as an expression with exact derivatives, and a bordered linear solve inside
the residual would put a dense row into the Jacobian and need second derivatives through the solve; for the small
state dimensions of flycas the extra unknowns (two or three times the orbit's) cost less.  On every point of the
curve the critical multiplier of the orbit's own interval Jacobians is e^{i theta} to round-off (the extension is
the exact linearisation of the transcription).

* Neimark-Sacker: the eigen extension, theta in (0, pi) free.
* Period doubling: the same extension, which stays regular at theta = pi (:mod:`flycas.periodic.variational`).
* Fold: of a forced orbit, the eigen extension at theta = 0; of an autonomous orbit, the jordan extension (the
  null vector (delta x, delta T) of the BVP at fixed parameters; the trivial multiplier 1 becomes double).

The first point of a curve re-solves the bifurcation with the extended system at the second parameter's start
value: an independent location of the bifurcation (Newton on the defining equations instead of Brent on a test
function), whose parameter value agrees with the branch's to the location tolerance.

:func:`switch_period_doubling` starts the period-2 branch at a period doubling: the period-1 orbit traversed twice
is a solution of the doubled problem (twice the period, twice the intervals), and at the bifurcation the doubled
problem's Jacobian has the extra null vector of the period-doubling eigenfunction phi (antiperiodic over T,
periodic over 2T).  The corrector on the hyperplane <phi, y - y*> = epsilon through y* + epsilon phi -- orthogonal
to phi, so it cannot return to the period-1 branch (whose tangent is orthogonal to phi) -- lands on the period-2
branch, which is then continued.  A forced ODE gets the doubled forcing period T(p) -> 2 T(p) (its right-hand side
is 2T-periodic too).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Mapping, Sequence

import numpy as np

from ..errors import FlycasError
from . import bifurcation as bf
from .collocation import Collocation
from .conditions import check_free_conditions
from .orbit_continuation import (ContinuationOptions, Point, Track, check_steps, check_value, make_branch, oriented,
                           run_track, start_point)
from .ode import PeriodicODE
from .shooting import MultipleShooting
from .conditions import IntegralPhase
from .system import discretisation, periodic_system
from .transcription import periodic_interpolant
from .variational import EIGEN, EIGEN_NORM, KAPPA, THETA, eigen_ode, jordan_ode

__all__ = ["continue_bifurcation", "switch_period_doubling", "doubled_ode", "doubled_transcription"]


def _param_index(ode, name: str, what: str) -> int:
    if name not in ode.param_names:
        import difflib

        close = difflib.get_close_matches(str(name), ode.param_names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FlycasError(f"{what}: unknown parameter {name!r}{hint} (parameters: {', '.join(ode.param_names)})")
    return ode.param_names.index(name)


def _check_bifurcation(ode, bif) -> None:
    if not isinstance(bif, bf.Bifurcation):
        raise FlycasError(f"bifurcation: expected a Bifurcation (from branch.bifurcations), got {type(bif).__name__}")
    if bif.solution.ode != ode:
        raise FlycasError("bifurcation: located on a branch of a different ODE")
    if not bif.located:
        # its solution is the bracket's nearer end, not the bifurcation: a curve or a switch from there would start
        # off the bifurcation as if it were on it
        lo, hi = bif.bracket if bif.bracket is not None else (float("nan"), float("nan"))
        raise FlycasError(f"bifurcation: the {bif.kind} between {bif.parameter} = {lo:.8g} and {hi:.8g} was not "
                          f"located ({bif.reason or 'no reason recorded'}); only a located point can be continued or "
                          "switched from")


def _propagate(sol, v0: np.ndarray, n_periods: int) -> np.ndarray:
    """v at the interval boundaries of ``n_periods`` periods: v_{k+1} = J_k v_k (the exact interval Jacobians)."""
    out, v = [], np.asarray(v0, dtype=complex)
    for _ in range(n_periods):
        for J in sol.factors:
            out.append(v)
            v = J @ v
    return np.array(out)


def _eigen_start(ext, sol, kind: str, backend: str):
    """(w_ext, theta) for the eigen extension at a located bifurcation: the critical eigenvector propagated by the
    interval Jacobians to the interval boundaries, interpolated onto the transcription's points in its periodic
    Floquet form p = e^{-i theta tau} v / |mu|^tau, and normalised."""
    disc = discretisation(ext, sol.transcription, backend)
    crit, theta = bf.critical_multipliers(kind, sol)
    if not len(crit) or not np.isfinite(theta):
        raise FlycasError(f"bifurcation: no critical multiplier of kind {kind!r} at the located point")
    mu_c = crit[0]
    j = int(np.argmin(np.abs(sol.multipliers - mu_c)))
    v0 = sol.eigenvectors[:, j]
    tau = disc.mesh[:-1]
    P = _propagate(sol, v0, 1) * (np.exp(-1j * theta * tau) * np.abs(mu_c) ** (-tau))[:, None]
    at = disc.point_tau
    Pp = periodic_interpolant(tau, np.hstack([P.real, P.imag]))(at)
    n = sol.ode.ns
    V = (Pp[:, :n] + 1j * Pp[:, n:]) * np.exp(1j * theta * at)[:, None]
    s = sol.ode.state_scale
    W = np.hstack([np.asarray(sol.w, dtype=float).reshape(-1, n), V.real / s, V.imag / s])
    w = W.ravel()
    p_ext = np.r_[sol.param_vector, theta]
    norm = float(np.asarray(disc.averages(w, p_ext, sol.period)).ravel()[ext.average_names.index(EIGEN_NORM)])
    W[:, n:] /= np.sqrt(norm)
    return W.ravel(), theta


def _jordan_start(ext, bif, backend: str):
    """(w_ext, kappa) for the jordan extension at a located autonomous fold: (q, kappa T) = (delta x, delta T),
    the branch's tangent there (its parameter component vanishes), normalised."""
    sol = bif.solution
    disc = discretisation(ext, sol.transcription, backend)
    t = np.asarray(bif.tangent, dtype=float)
    nw = len(sol.w)
    kappa = t[nw] * bif.period_scale / sol.period
    n = sol.ode.ns
    W = np.hstack([np.asarray(sol.w).reshape(-1, n), t[:nw].reshape(-1, n)])
    p_ext = np.r_[sol.param_vector, kappa]
    norm = float(np.asarray(disc.averages(W.ravel(), p_ext, sol.period)).ravel()[ext.average_names.index(EIGEN_NORM)])
    W[:, n:] /= np.sqrt(norm)
    return W.ravel(), kappa / np.sqrt(norm)


def continue_bifurcation(ode: PeriodicODE, bifurcation, parameter: str, stop: float | None = None,
                         max_steps: int = 100, *, bounds: Mapping[str, tuple[float, float]] | None = None,
                         direction: int | None = None, free: Sequence[str] = (),
                         conditions: Mapping[str, float] | None = None, options: ContinuationOptions | None = None,
                         user_values: Mapping[str, Sequence[float]] | None = None, callback=None):
    """Continue a located bifurcation as a curve in its own parameter and ``parameter`` (module docstring).

    Parameters
    ----------
    ode : the PeriodicODE of the branch the bifurcation was located on
    bifurcation : a Bifurcation from ``branch.bifurcations`` (fold, period_doubling or neimark_sacker)
    parameter : the second parameter (the first is ``bifurcation.parameter``)
    stop : the curve ends where ``parameter`` reaches this value; the first step heads towards it
    max_steps : the largest number of steps
    bounds : {name: (lo, hi)} for either parameter: the curve ends where it leaves them
    direction : +1 / -1, the sign of the second parameter's first change (default: towards ``stop``, else +1)
    free, conditions : further free parameters with as many extra conditions (as in continuation)
    options : ContinuationOptions (``detect`` is not used on curves)
    user_values : {name: [values]} of either parameter at which points are landed on exactly

    Returns
    -------
    Branch with ``kind`` the bifurcation kind, ``parameters`` = (bifurcation.parameter, parameter), ``theta`` the
    critical multiplier's argument along the curve, ``curve`` the parameter values; its first point is the
    bifurcation re-solved with the extended system.
    """
    t0 = time.perf_counter()
    _check_bifurcation(ode, bifurcation)
    if bifurcation.kind == bf.BRANCH_POINT:
        raise FlycasError("bifurcation: a branch point is not continued as a curve (it is not of codimension one "
                          "without the symmetry that creates it); continue a fold, period doubling or Neimark-Sacker")
    opts = options or ContinuationOptions()
    max_steps = check_steps(max_steps)
    sol = bifurcation.solution
    p1, p2 = bifurcation.parameter, parameter
    i1, i2 = _param_index(ode, p1, "bifurcation.parameter"), _param_index(ode, p2, "parameter")
    if i1 == i2:
        raise FlycasError(f"parameter: {p2!r} is the bifurcation's own parameter; choose a second one")
    free = tuple(free or ())
    if {p1, p2} & set(free):
        raise FlycasError(f"free: {sorted({p1, p2} & set(free))[0]!r} is a continued parameter")
    free_idx, cond_names, targets = check_free_conditions(ode, free, conditions)
    start2 = float(sol.params[p2])
    stop = None if stop is None else check_value(p2, stop, "stop")
    if stop is not None and stop == start2:
        raise FlycasError(f"stop = {stop:g}: the curve starts there")
    if direction is not None and direction not in (1, -1):
        raise FlycasError(f"direction = {direction!r}: expected +1 or -1")
    if direction is None:
        direction = 1 if stop is None or stop > start2 else -1
    bnds = {}
    for name, b in (bounds or {}).items():
        if name not in (p1, p2):
            raise FlycasError(f"bounds: {name!r} is not a continued parameter ({p1}, {p2})")
        lo, hi = (check_value(name, v, f"bounds[{name!r}]") for v in b)
        if not (lo < hi and lo <= float(sol.params[name]) <= hi):
            raise FlycasError(f"bounds[{name!r}] = ({lo:g}, {hi:g}): expected lo < hi around the start "
                              f"{float(sol.params[name]):.10g}")
        bnds[(p1, p2).index(name)] = (lo, hi)
    uv = {}
    for name, vals in (user_values or {}).items():
        if name not in (p1, p2):
            raise FlycasError(f"user_values: {name!r} is not a continued parameter ({p1}, {p2})")
        uv[(p1, p2).index(name)] = [check_value(name, v, "user_values") for v in vals]
    backend, tr = sol.backend, sol.transcription
    kind = bifurcation.kind
    T_scale = float(sol.period) if ode.autonomous_kind else 1.0
    if kind == bf.FOLD and ode.autonomous_kind:
        ext = jordan_ode(ode)
        w_ext, kappa = _jordan_start(ext, bifurcation, backend)
        p_ext = np.r_[sol.param_vector, kappa]
        idx = (i1, i2, ode.n_p) + tuple(free_idx)
        names = (p1, p2, KAPPA) + free
    else:
        ext = eigen_ode(ode)
        w_ext, theta0 = _eigen_start(ext, sol, kind, backend)
        p_ext = np.r_[sol.param_vector, theta0]
        idx = (i1, i2, ode.n_p) + tuple(free_idx)
        names = (p1, p2, THETA) + free
    system = periodic_system(ext, tr, backend, idx, cond_names, IntegralPhase() if ode.autonomous_kind else None,
                             ext.extension, ode.ns, arclength=True)
    track = Track(ode, system, tr, backend, p_ext, targets, T_scale, opts, names, dict(zip(cond_names, targets)),
                  mesh=sol.mesh)
    border = np.zeros(system.ny)
    border[system.nw + system.nT + 1] = 1.0  # the second parameter fixed at its start: the bifurcation re-solved
    z0 = p_ext[list(idx)]
    pt = start_point(track, w_ext, 1.0 if ode.autonomous_kind else None, z0, border, sol.param_vector, sol.period,
                     "bifurcation")
    pt = oriented(pt, direction * np.sign(pt.t[system.nw + system.nT + 1]))
    res = run_track(track, pt, names, max_steps, stop=None if stop is None else (1, stop), bounds=bnds,
                    user_values=uv, detect=(), callback=callback)
    if system.extension == EIGEN:
        def theta(q: Point) -> float:
            return float(track.free_values(q.u)[2])
    else:
        def theta(q: Point) -> float:
            return 0.0
    return make_branch(res, track, (p1, p2), ode, time.perf_counter() - t0, kind=kind, theta_fn=theta)


# --- branch switching at a period doubling -------------------------------------------------------------------------
@functools.lru_cache(maxsize=16)
def doubled_ode(ode: PeriodicODE) -> PeriodicODE:
    """The ODE whose periodic orbits are the period-2 orbits of ``ode``: ``ode`` itself if autonomous; for a
    forced ODE the same right-hand side with the forcing period 2 T(p)."""
    if ode.autonomous_kind:
        return ode
    import casadi as ca

    p = ca.SX.sym("p", ode.n_p)
    period = ca.Function("period_doubled", [p], [2 * ode.period_function(p)])
    return PeriodicODE.forced(ode.f, period, ode.state_names, ode.param_names, averages=ode.averages,
                              average_names=ode.average_names if ode.nq else None, state_scale=ode.state_scale,
                              param_scale=ode.param_scale, param_defaults=ode.param_defaults,
                              name=f"{ode.name}_doubled")


def doubled_transcription(tr):
    """The transcription of the doubled period: twice the intervals, each the same fraction of one period, and every
    other setting kept (a collocation's adaptation, tolerance, and its interval cap doubled with the intervals)."""
    if not isinstance(tr, (MultipleShooting, Collocation)):
        raise FlycasError(f"transcription {tr!r}: cannot be doubled")
    m = None if tr.mesh is None else np.asarray(tr.mesh)
    mesh = None if m is None else tuple(np.r_[m / 2, 0.5 + m[1:] / 2])
    if isinstance(tr, Collocation):
        return dataclasses.replace(tr, intervals=2 * tr.intervals, mesh=mesh, max_intervals=2 * tr.max_intervals)
    return dataclasses.replace(tr, intervals=2 * tr.intervals, mesh=mesh)


def switch_period_doubling(ode: PeriodicODE, bifurcation, stop: float | None = None, max_steps: int = 100, *,
                           bounds: tuple[float, float] | None = None, amplitude: float = 1e-2,
                           free: Sequence[str] = (), conditions: Mapping[str, float] | None = None,
                           options: ContinuationOptions | None = None, callback=None):
    """Switch onto the period-2 branch at a located period doubling and continue it (module docstring).

    Parameters
    ----------
    ode : the PeriodicODE of the branch
    bifurcation : a Bifurcation of kind 'period_doubling' from ``branch.bifurcations``
    stop, max_steps, bounds, free, conditions, options, callback : as for :func:`continuation`; ``stop`` also picks
        the side of the bifurcation to follow only through the branch's own direction (a supercritical period-2
        branch exists on one side only)
    amplitude : epsilon, the distance of the first point from the bifurcation along phi (metric of
        :mod:`flycas.periodic.system`: the RMS of the scaled orbit's change)

    Returns
    -------
    Branch of period-2 orbits (``branch.ode`` is :func:`doubled_ode` of ``ode``; periods are twice the
    period-1 orbit's near the bifurcation).
    """
    t0 = time.perf_counter()
    _check_bifurcation(ode, bifurcation)
    if bifurcation.kind != bf.PERIOD_DOUBLING:
        raise FlycasError(f"bifurcation: a {bifurcation.kind} point; branch switching needs a period doubling")
    opts = options or ContinuationOptions()
    max_steps = check_steps(max_steps)
    amplitude = check_value("the orbit", amplitude, "amplitude")
    if not 0 < amplitude <= 1:
        raise FlycasError(f"amplitude = {amplitude!r}: expected a number in (0, 1]")
    sol = bifurcation.solution
    name = bifurcation.parameter
    ip = _param_index(ode, name, "bifurcation.parameter")
    free = tuple(free or ())
    free_idx, cond_names, targets = check_free_conditions(ode, free, conditions)
    lam = float(sol.params[name])
    if bounds is not None:
        lo, hi = (check_value(name, v, "bounds") for v in bounds)
        if not lo < lam < hi:
            raise FlycasError(f"bounds = ({lo:g}, {hi:g}): expected lo < {name} = {lam:.10g} < hi")
        bounds = (lo, hi)
    stop = None if stop is None else check_value(name, stop, "stop")
    ode2, tr2 = doubled_ode(ode), doubled_transcription(sol.transcription)
    backend = sol.backend
    idx = (ip,) + tuple(free_idx)
    names = (name,) + free
    system = periodic_system(ode2, tr2, backend, idx, cond_names, IntegralPhase() if ode.autonomous_kind else None,
                             arclength=True)
    T_scale = 2 * float(sol.period) if ode.autonomous_kind else 1.0
    p = sol.param_vector
    track = Track(ode2, system, tr2, backend, p, targets, T_scale, opts, names, dict(zip(cond_names, targets)))
    disc2 = discretisation(ode2, tr2, backend)
    w2 = np.tile(np.asarray(sol.w, dtype=float), 2)
    # the period-doubling eigenfunction over two periods (real: the critical multiplier is -1)
    crit, _ = bf.critical_multipliers(bf.PERIOD_DOUBLING, sol)
    j = int(np.argmin(np.abs(sol.multipliers - crit[0])))
    v0 = np.real(sol.eigenvectors[:, j])
    V = np.real(_propagate(sol, v0, 2))
    tau2 = disc2.mesh[:-1]
    phi_w = disc2.guess_from_samples(tau2, V)
    phi = np.r_[phi_w, np.zeros(system.ng)]
    phi /= np.sqrt(np.sum(system.weights * phi * phi))
    Ts = 1.0 if ode.autonomous_kind else None
    z = p[list(idx)]
    T2 = 2 * float(sol.period)
    ref = system.phase_reference(w2, p, T2, track.mesh)
    y_star = np.r_[w2, [Ts] if ode.autonomous_kind else [], z / system.zscale]
    border = system.weights * phi
    y1p = y_star + amplitude * phi
    inputs = system.inputs(p, targets, ref, (), T_scale, border, y1p, track.mesh)
    got = track.correct(y1p, inputs)
    if got is None:
        raise FlycasError(f"branch switching: the corrector did not converge to the tolerance "
                          f"{opts.newton_tol:g} at amplitude {amplitude:g}; try a smaller amplitude")
    u1, at1, it = got
    w1 = system.split(u1)[0]
    halves = w1.reshape(2, -1)
    if np.sqrt(np.mean((halves[0] - halves[1]) ** 2)) < 0.1 * amplitude:
        raise FlycasError("branch switching: the corrector returned to the period-1 orbit; try another amplitude")
    y1 = system.y_of(u1)
    secant = y1 - y_star
    orient = secant / np.sqrt(np.sum(system.weights * secant ** 2))
    pt = track.point(u1, at1, track.inputs_at(u1, track.mesh, border, y1p), it, float(amplitude),
                     orient=orient)
    res_ = run_track(track, pt, names, max_steps, stop=None if stop is None else (0, stop),
                     bounds=None if bounds is None else {0: bounds}, detect=opts.detect, callback=callback)
    return make_branch(res_, track, (name,), ode2, time.perf_counter() - t0)
