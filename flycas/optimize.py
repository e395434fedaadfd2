"""Direct NLPs over design parameters: the hinge position of fastest ascent, and beyond.

One NLP whose unknowns are the periodic orbit (the transcription's unknowns w) and the design parameters z,
whose constraints are the discretised dynamics with periodicity, G(w, p(z)) = 0, and whose objective is a property
of the orbit -- by default the mean climb speed::

    max_{w, z}  mean v_z(w, p(z))    s.t.  G(w, p(z)) = 0,  z_lo <= z <= z_hi

solved by IPOPT with exact first derivatives (CasADi AD; the Hessian of the Lagrangian by IPOPT's limited-memory
quasi-Newton update, since the compiled dynamics carry first derivatives only), warm-started from a periodic orbit.
The paper scans h; this finds h* in one solve.

Objectives: ``"max_vz"`` (mean climb speed), ``"min_A_b"`` (body-oscillation amplitude 2|Theta_1|, the Fourier
coefficient evaluated on the transcription's samples, so that it is differentiable), ``"max_vz_fixed_power"``
(mean climb speed with the mean mechanical power -- the joint couples times the relative wing rates, averaged on
the transcription's samples -- held at its value for the initial design; :func:`mean_power`).

Sensitivities of the optimum to fixed parameters are computed by parametric continuation: the NLP is re-solved,
warm-started, at p -/+ delta and central differences are taken (d objective*/dp and d z*/dp).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import casadi as ca
import numpy as np

from .errors import FlycasError
from .model import FlyModel, ModelOptions
from .orbit import PeriodicOrbit, PeriodicProblem, free_fields, orbit_from_solution, solve_orbit
from .params import DESIGN_PARAMETERS, FlyParams, is_design_parameter, spec
from .periodic import Ipopt, discretisation, solution_from_unknowns, transcription_from, with_entries
from .phase import fly_ode
from .states import long_to_full

__all__ = ["OBJECTIVES", "DesignResult", "optimize_design", "optimize_hinge", "continue_optimum", "mean_power"]

OBJECTIVES = ("max_vz", "min_A_b", "max_vz_fixed_power")

_OBJ_SCALE = {"max_vz": 0.1, "min_A_b": 0.01, "max_vz_fixed_power": 0.1}


def _mean_power_expr(disc, w, p, model_options):
    """Mean mechanical power over the period (sum tau_c . w_r of both joints), from the transcription's samples."""
    model = FlyModel.build(model_options)
    T = disc.ode.period_function(p)
    S = disc.dense(w, p, T)  # ns x n: (v_x, v_z, theta, w_y)
    n = len(disc.dense_tau)
    ys = ca.vertcat(ca.DM.zeros(2, n), S[2, :], S[0, :], S[1, :], S[3, :])
    y = ca.MX.sym("y", 6)
    t = ca.MX.sym("t")
    pp = ca.MX.sym("p", model.n_p)
    pw = ca.Function("power_long", [y, t, pp], [model.power(long_to_full(y), t, pp)])
    P = pw.map(n)(ys, T * ca.DM(disc.dense_tau).T, ca.repmat(p, 1, n))
    return ca.dot(ca.DM(disc.dense_weights), P.T)


def mean_power(orbit) -> float:
    """Mean mechanical power of a periodic orbit [mg mm^2/ms^3 = mW] (joint couples times relative rates)."""
    sol = orbit.solution
    f = _mean_power_function(orbit.model_options, sol.transcription)
    return float(f(sol.w, sol.param_vector))


@functools.lru_cache(maxsize=8)
def _mean_power_function(model_options: ModelOptions, transcription):
    disc = discretisation(fly_ode(model_options), transcription, "vm")
    w = ca.MX.sym("w", disc.nw)
    p = ca.MX.sym("p", disc.n_p)
    return ca.Function("mean_power", [w, p], [_mean_power_expr(disc, w, p, model_options)])


@dataclass
class DesignResult:
    """Result of a design NLP (an ``OptimizeResult``-like record).

    success : IPOPT converged and the optimal orbit passed the independent periodicity check
    status, message, iterations, solve_time_s
    design : {name: optimal value (user units)};  h_star_mm : the hinge height at the optimum
    objective : name; objective_value : mean v_z [m/s] or A_b [deg] at the optimum
    orbit : the optimal PeriodicOrbit (with its multipliers)
    sensitivities : {"d<quantity>/d<param>": value} (user units), filled by :func:`optimize_design`
    """

    success: bool
    status: str
    message: str
    design: dict[str, float]
    objective: str
    objective_value: float
    orbit: PeriodicOrbit
    iterations: int
    solve_time_s: float
    sensitivities: dict[str, float] = field(default_factory=dict)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def h_star_mm(self) -> float:
        return float(self.orbit.params.get("hinge_height_mm"))

    @property
    def mean_vz(self) -> float:
        return float(self.orbit.mean_vz)

    def to_dict(self) -> dict[str, Any]:
        o = self.orbit
        return {
            "success": bool(self.success),
            "status": self.status,
            "message": self.message,
            "objective": self.objective,
            "objective_value": float(self.objective_value),
            "design": {k: float(v) for k, v in self.design.items()},
            "h_star_mm": self.h_star_mm,
            "mean_vz": float(o.mean_vz),
            "mean_vx": float(o.mean_vx),
            "max_abs_multiplier": float(o.max_abs_multiplier),
            "stable": bool(o.stable),
            "multipliers": [[float(m.real), float(m.imag)] for m in o.multipliers],
            "A_b_deg": float(o.A_b_deg),
            "delta_phi_deg": float(o.delta_phi_deg),
            "periodicity_residual": float(o.periodicity_residual),
            "iterations": int(self.iterations),
            "solve_time_s": float(self.solve_time_s),
            "sensitivities": {k: float(v) for k, v in self.sensitivities.items()},
            "bounds": {k: [float(a), float(b)] for k, (a, b) in self.bounds.items()},
            "params": o.params.to_dict(),
            "backend": o.backend,
        }


class _DesignNLP:
    def __init__(self, ode, tr, design_idx, objective, backend, tol, max_iter, print_level, model_options=None):
        disc = discretisation(ode, tr, backend)
        self.disc = disc
        self.idx = list(design_idx)
        self.zscale = np.asarray([ode.param_scale[i] for i in design_idx], dtype=float)
        w = ca.MX.sym("w", disc.nw)
        z = ca.MX.sym("z", len(design_idx))
        pfix = ca.MX.sym("p", disc.n_p)
        paux = ca.MX.sym("paux", 1)  # target mean power (objective 'max_vz_fixed_power')
        p = with_entries(pfix, self.idx, z * ca.DM(self.zscale))
        T = ode.period_function(p)
        g = disc.residual(w, p, T)
        self.n_extra = 0
        if objective == "max_vz_fixed_power":
            # the mean power is held at its value for the parameters given (an extra equality, target in p_aux)
            g = ca.vertcat(g, _mean_power_expr(disc, w, p, model_options) / ca.fabs(paux[0]) - 1.0)
            self.n_extra = 1
        if objective in ("max_vz", "max_vz_fixed_power"):
            f = -disc.averages(w, p, T)[ode.average_names.index("mean_vz")] / _OBJ_SCALE[objective]
        elif objective == "min_A_b":
            S = disc.dense(w, p, T)  # ns x n samples
            tau = disc.dense_tau
            c = ca.DM(disc.dense_weights * np.cos(2 * np.pi * tau)).T
            s = ca.DM(disc.dense_weights * np.sin(2 * np.pi * tau)).T
            th = S[2, :]
            re, im = ca.dot(c, th), ca.dot(s, th)
            f = 2 * ca.sqrt(re * re + im * im + 1e-30) * (180 / math.pi) / _OBJ_SCALE[objective]
        else:
            raise FlycasError(f"objective {objective!r}: expected one of {OBJECTIVES}")
        x = ca.vertcat(w, z)
        self.nx = disc.nw + len(design_idx)
        opts = {
            "ipopt.tol": tol,
            "ipopt.constr_viol_tol": 1e-10,
            "ipopt.max_iter": max_iter,
            "ipopt.print_level": print_level,
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.limited_memory_max_history": 20,
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
        }
        self.solver = ca.nlpsol("design_ipopt", "ipopt", {"x": x, "p": ca.vertcat(pfix, paux), "f": f, "g": g},
                                opts)
        self.objective = objective


@functools.lru_cache(maxsize=16)
def _design_nlp(ode, tr, design_idx, objective, backend, tol, max_iter, print_level, model_options) -> _DesignNLP:
    return _DesignNLP(ode, tr, design_idx, objective, backend, tol, max_iter, print_level, model_options)


def optimize_design(params: FlyParams | None = None, design: Sequence[str] = ("hinge_height_mm",),
                    bounds: dict[str, tuple[float, float]] | None = None, objective: str = "max_vz",
                    transcription=None, guess=None, backend: str | None = None, tol: float = 1e-10,
                    max_iter: int = 500, print_level: int = 0, sensitivities: Sequence[str] = (),
                    sensitivity_step: dict[str, float] | None = None,
                    model: ModelOptions | None = None) -> DesignResult:
    """Optimise design parameters for a property of the periodic orbit (module docstring).

    Parameters
    ----------
    params : values of all parameters (design parameters: initial guesses)
    design : user-facing names of the design parameters (default: the hinge height)
    bounds : {name: (lo, hi)} in user units; default for the hinge height [-2, 8] mm, else the parameter's range
    objective : 'max_vz' or 'min_A_b'
    transcription : MultipleShooting (default) or Collocation
    guess : a PeriodicOrbit (warm start) or None (a periodic orbit at ``params`` is solved first)
    backend : 'c', 'vm' or 'auto' (default with a C compiler: compiled code from the cache; flycas.backend)
    sensitivities : fixed parameters p for which d(objective*)/dp and d(design*)/dp are computed by continuation
    sensitivity_step : {name: delta} (user units) for the central differences (default 1e-3 of the value, or 1e-3)

    Returns
    -------
    DesignResult
    """
    from .backend import resolve_backend

    params = FlyParams() if params is None else params
    model = ModelOptions() if model is None else model
    backend = resolve_backend(backend)
    tr = transcription_from(transcription)
    design = tuple(design)
    if not design:
        raise FlycasError("design: give at least one design parameter")
    for name in design:
        spec(name)
        if not is_design_parameter(name):
            raise FlycasError(f"design parameter {name!r} cannot be optimised (allowed: {DESIGN_PARAMETERS} and "
                              "waveform coefficients)")
    if objective not in OBJECTIVES:
        raise FlycasError(f"objective {objective!r}: expected one of {OBJECTIVES}")
    bnds = {}
    for name in design:
        sp = spec(name)
        lo, hi = (bounds or {}).get(name, (-2.0, 8.0) if name == "hinge_height_mm" else (sp.lo, sp.hi))
        if not (lo < hi):
            raise FlycasError(f"bounds for {name}: ({lo}, {hi}) is empty")
        sp.check(lo, where="lower bound of ")
        sp.check(hi, where="upper bound of ")
        bnds[name] = (float(lo), float(hi))
    ode = fly_ode(model)
    model.check_params(params)
    idx = tuple(params.index(n) for n in design)
    nlp = _design_nlp(ode, tr, idx, objective, backend, float(tol), int(max_iter), int(print_level), model)
    zscale = nlp.zscale
    disc = nlp.disc
    # warm start: a periodic orbit at the initial design
    # the initial orbit: the guess itself if it is the orbit at these parameters, else solved from it
    if not (isinstance(guess, PeriodicOrbit) and guess.solution is not None and guess.solution.transcription == tr
            and np.array_equal(guess.params.to_vector(), params.to_vector())):
        guess = solve_orbit(PeriodicProblem(params=params, model=model), tr, "newton", guess=guess,
                            backend=backend, check=False)
    w0 = guess.solution.w
    pv = params.to_vector()
    z0 = pv[list(idx)] / np.asarray(zscale)
    lbx = np.full(nlp.nx, -np.inf)
    ubx = np.full(nlp.nx, np.inf)
    for k, name in enumerate(design):
        sp = spec(name)
        lbx[disc.nw + k] = bnds[name][0] * sp.scale / zscale[k]
        ubx[disc.nw + k] = bnds[name][1] * sp.scale / zscale[k]
    x0 = np.concatenate([w0, np.clip(z0, lbx[disc.nw:], ubx[disc.nw:])])
    start = time.perf_counter()
    target_power = mean_power(guess) if objective == "max_vz_fixed_power" else 1.0
    sol = nlp.solver(x0=x0, p=np.concatenate([pv, [target_power]]), lbg=0, ubg=0, lbx=lbx, ubx=ubx)
    wall = time.perf_counter() - start
    stats = nlp.solver.stats()
    u = np.asarray(sol["x"]).ravel()
    # IPOPT relaxes bounds by a relative 1e-8; put the design back inside them
    u[disc.nw:] = np.clip(u[disc.nw:], lbx[disc.nw:], ubx[disc.nw:])
    w, z = u[: disc.nw], u[disc.nw:] * np.asarray(zscale)
    popt = pv.copy()
    popt[list(idx)] = z
    converged = bool(stats.get("success", False))
    status = str(stats.get("return_status", "unknown"))
    resid = float(np.max(np.abs(np.asarray(sol["g"])[: disc.nw]))) if np.all(np.isfinite(u)) else float("inf")
    sol = solution_from_unknowns(ode, tr, w, popt, backend=backend, solver=Ipopt(tol=tol, max_iter=max_iter),
                                 converged=converged, status=status, iterations=int(stats.get("iter_count", -1)),
                                 solve_time_s=wall, residual=resid, free=free_fields(design))
    orbit = orbit_from_solution(PeriodicProblem(params=params, model=model), sol)
    try:
        design_vals = {n: orbit.params.get(n) for n in design}
    except ValueError:
        design_vals = {n: float("nan") for n in design}
    value = orbit.A_b_deg if objective == "min_A_b" else orbit.mean_vz
    success = bool(converged and orbit.success)
    message = f"{status}; {orbit.message}" if not success else f"{status}: optimum found"
    at_bound = [n for n in design if min(abs(design_vals[n] - bnds[n][0]), abs(design_vals[n] - bnds[n][1]))
                <= 1e-6 * max(1.0, abs(design_vals[n]))]
    if at_bound:
        message += f" (at a bound: {', '.join(at_bound)})"
    res = DesignResult(success, status, message, design_vals, objective, float(value), orbit,
                       int(stats.get("iter_count", -1)), wall, {}, bnds)
    for name in sensitivities:
        res.sensitivities.update(_sensitivity(res, name, (sensitivity_step or {}).get(name), design, bnds,
                                              objective, tr, backend, tol, max_iter, model))
    return res


def _sensitivity(res: DesignResult, name: str, step, design, bnds, objective, tr, backend, tol, max_iter, model):
    """Central differences of the re-optimised solution with respect to a fixed parameter (continuation)."""
    if name in design:
        raise FlycasError(f"sensitivity parameter {name!r} is a design parameter")
    p0 = res.orbit.params
    v = p0.get(name)
    d = step if step is not None else (1e-3 * abs(v) if v != 0 else 1e-3)
    vals = []
    for sgn in (+1, -1):
        r = optimize_design(p0.with_values(**{name: v + sgn * d}), design, bnds, objective, tr, guess=None,
                            backend=backend, tol=tol, max_iter=max_iter, model=model)
        if not r.success:
            return {f"d{objective}/d{name}": float("nan")}
        vals.append(r)
    q = "A_b_deg" if objective == "min_A_b" else "mean_vz"  # the quantity the objective optimises
    out = {f"d{q}/d{name}": (getattr(vals[0].orbit, q) - getattr(vals[1].orbit, q)) / (2 * d)}
    for n in design:
        out[f"d{n}/d{name}"] = (vals[0].design[n] - vals[1].design[n]) / (2 * d)
    return out


def optimize_hinge(params: FlyParams | None = None, **kw) -> DesignResult:
    """The hinge height of fastest mean ascent at fixed kinematics (``optimize_design`` with the defaults)."""
    return optimize_design(params, ("hinge_height_mm",), **kw)


def continue_optimum(name: str, values: Sequence[float], params: FlyParams | None = None,
                     design: Sequence[str] = ("hinge_height_mm",), **kw) -> list[DesignResult]:
    """The optimum as a function of a fixed parameter (e.g. h*(stroke amplitude), figure 4c, or h*(wing mass)).

    Each NLP starts from the previous optimum: its design values, and its orbit as the initial guess of the orbit
    at the new parameter value (one warm-started Newton solve instead of a cold start).
    """
    params = FlyParams() if params is None else params
    out: list[DesignResult] = []
    prev = None
    for v in values:
        p = params.with_values(**{name: v})
        guess = None
        if prev is not None and prev.success:
            p = p.with_values(**{n: prev.design[n] for n in design})
            guess = prev.orbit
        res = optimize_design(p, design, guess=guess, **kw)
        out.append(res)
        prev = res
    return out
