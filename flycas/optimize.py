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
the transcription's samples -- held at its value for the initial design; :func:`mean_power`), ``"min_power_hover"``
(that mean power, minimised with hovering, mean v_z = 0, as a constraint; issue 29: e.g. the passive wing hinge's
stiffness that hovers at least power).

Sensitivities of the optimum to fixed parameters are computed by parametric continuation: the NLP is re-solved,
warm-started, at p -/+ delta and central differences are taken (d objective*/dp and d z*/dp).

Design for stability (issue 30).  ``radius=rho`` adds "every multiplier inside |mu| <= rho" to the NLP as the smooth
Schur-Cohn conditions of :mod:`flycas.periodic.stability_constraints` on the monodromy matrix -- or, with a
``controller``, on the closed-loop matrix of :mod:`flycas.control` (:mod:`flycas.stability_design`), whose gains
may then be design variables -- so that one IPOPT solve gives the fastest ascent with a stability margin; the
objective ``"min_radius"`` minimises rho itself (the least unstable design within the bounds), and
``conditions={"mean_vz": 0.0}`` keeps the orbit a hover.  The NLP is :class:`flycas.periodic.design_nlp.DesignNLP`
(the same one, without a stability block, for the objectives above); the optimum's spectral radius is re-evaluated
independently (periodic Schur; :func:`flycas.control.controlled_orbit`) and reported beside rho.
:func:`pareto_front` traces the price in speed of a margin by continuation in rho.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import casadi as ca
import numpy as np

from .errors import FlycasError
from .model import FlyModel, ModelOptions
from .orbit import PeriodicOrbit, PeriodicProblem, free_fields, orbit_from_solution, solve_orbit
from .control.controller import controller_spec
from .params import DESIGN_PARAMETERS, FlyParams, is_design_parameter, spec
from .periodic import Ipopt, discretisation, solution_from_unknowns, transcription_from
from .phase import fly_ode
from .states import long_to_full

__all__ = ["OBJECTIVES", "DesignResult", "optimize_design", "optimize_hinge", "continue_optimum", "mean_power",
           "pareto_front"]

OBJECTIVES = ("max_vz", "min_A_b", "max_vz_fixed_power", "min_radius", "min_power_hover")

_OBJ_SCALE = {"max_vz": 0.1, "min_A_b": 0.01, "max_vz_fixed_power": 0.1, "min_power_hover": 0.01}


def _mean_power_expr(disc, w, p, model_options):
    """Mean mechanical power over the period (sum tau_c . w_r of both joints), from the transcription's samples."""
    model = FlyModel.build(model_options)
    T = disc.ode.period_function(p)
    S = disc.dense(w, p, T)  # ns x n: (v_x, v_z, theta, w_y) (+ psi, psi_dot with the wing pitch a state)
    n = len(disc.dense_tau)
    ys = ca.vertcat(ca.DM.zeros(2, n), S[2, :], S[0, :], S[1, :], S[3, :], S[4:, :])
    y = ca.MX.sym("y", model.ny)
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
    objective : name; objective_value : mean v_z [m/s], A_b [deg] or the mean joint power [mW] at the optimum
    orbit : the optimal PeriodicOrbit (with its multipliers)
    sensitivities : {"d<quantity>/d<param>": value} (user units), filled by :func:`optimize_design`
    radius : the stability constraint's rho (the minimised one for objective 'min_radius'), or None
    spectral_radius : max|mu| at the optimum by an independent route (open loop: the orbit's periodic-Schur
    multipliers; closed loop: :func:`flycas.control.controlled_orbit`'s); nan without a constraint
    active : ``abs(spectral_radius - radius) <= 1e-8`` (the constraint binds)
    stability_margins : the smooth conditions at the optimum (all > 0 inside;
    :mod:`flycas.periodic.stability_constraints`)
    controller : the controller with the optimal gains (closed loop), or None;  closed_loop_multipliers
    conditions : the equalities imposed ({'mean_vz': 0.0} for hover)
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
    radius: float | None = None
    spectral_radius: float = float("nan")
    active: bool = False
    stability_margins: list = field(default_factory=list)
    controller: Any = None
    closed_loop_multipliers: Any = None
    conditions: dict = field(default_factory=dict)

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
            "radius": None if self.radius is None else float(self.radius),
            "spectral_radius": float(self.spectral_radius),
            "active": bool(self.active),
            "stability_margins": [float(v) for v in self.stability_margins],
            "controller": None if self.controller is None else self.controller.to_dict(),
            "closed_loop_multipliers": (None if self.closed_loop_multipliers is None else
                                        [[float(m.real), float(m.imag)] for m in self.closed_loop_multipliers]),
            "conditions": {k: float(v) for k, v in self.conditions.items()},
            "params": o.params.to_dict(),
            "backend": o.backend,
        }


def _objective_hook(objective: str, model_options):
    """The fly's objective as an expression of the NLP's symbols (a
    :class:`~flycas.periodic.design_nlp.DesignContext`)."""
    def mean_vz(ctx):
        return ctx.disc.averages(ctx.w, ctx.p, ctx.T)[ctx.ode.average_names.index("mean_vz")]

    def A_b(ctx):
        S = ctx.disc.dense(ctx.w, ctx.p, ctx.T)  # ns x n samples
        tau = ctx.disc.dense_tau
        c = ca.DM(ctx.disc.dense_weights * np.cos(2 * np.pi * tau)).T
        s = ca.DM(ctx.disc.dense_weights * np.sin(2 * np.pi * tau)).T
        th = S[2, :]
        re, im = ca.dot(c, th), ca.dot(s, th)
        return 2 * ca.sqrt(re * re + im * im + 1e-30) * (180 / math.pi)

    if objective in ("max_vz", "max_vz_fixed_power"):
        return mean_vz, "max"
    if objective == "min_A_b":
        return A_b, "min"
    if objective == "min_power_hover":
        return (lambda ctx: _mean_power_expr(ctx.disc, ctx.w, ctx.p, model_options)), "min"
    raise FlycasError(f"objective {objective!r}: expected one of {OBJECTIVES}")


def _power_equality(model_options):
    """The mean power held at its target (objective 'max_vz_fixed_power'; the target is the NLP's auxiliary input)."""
    def eq(ctx):
        return _mean_power_expr(ctx.disc, ctx.w, ctx.p, model_options) / ca.fabs(ctx.aux[0]) - 1.0
    return eq


@functools.lru_cache(maxsize=16)
def _design_nlp(ode, tr, design_fields, objective, backend, tol, max_iter, print_level, model_options,
                stability=None, conditions=(), extra=(), extra_scale=()):
    """The design NLP of :func:`optimize_design` (:class:`~flycas.periodic.design_nlp.DesignNLP`), built once per
    structure.  ``stability``: None, 'open' (the monodromy) or a closed-loop key (:mod:`flycas.stability_design`)."""
    from .periodic.design_nlp import DesignNLP

    if stability is None or stability == "open":
        hook = None if stability is None else "monodromy"
    else:
        from .stability_design import closed_loop_hook

        hook = closed_loop_hook(stability)
    minimize = objective == "min_radius"
    f, sense = (None, "min") if minimize else _objective_hook(objective, model_options)
    eq = _power_equality(model_options) if objective == "max_vz_fixed_power" else None
    return DesignNLP(ode, tr, backend, design_fields, extra=extra, extra_scale=extra_scale,
                     objective=f if f is not None else "", sense=sense, objective_scale=_OBJ_SCALE.get(objective, 1.0),
                     conditions=conditions, equalities=eq, n_aux=1, stability=hook, minimize_radius=minimize,
                     tol=tol, max_iter=max_iter, print_level=print_level)


def optimize_design(params: FlyParams | None = None, design: Sequence[str] = ("hinge_height_mm",),
                    bounds: dict[str, tuple[float, float]] | None = None, objective: str = "max_vz",
                    transcription=None, guess=None, backend: str | None = None, tol: float = 1e-10,
                    max_iter: int = 500, print_level: int = 0, sensitivities: Sequence[str] = (),
                    sensitivity_step: dict[str, float] | None = None,
                    model: ModelOptions | None = None, *, radius: float | None = None, controller=None,
                    conditions: dict[str, float] | None = None) -> DesignResult:
    """Optimise design parameters for a property of the periodic orbit (module docstring).

    Parameters
    ----------
    params : values of all parameters (design parameters: initial guesses)
    design : user-facing names of the design parameters (default: the hinge height); with a ``controller``
        also its gains (:data:`flycas.stability_design.GAIN_NAMES`, user units)
    bounds : {name: (lo, hi)} in user units; default for the hinge height [-2, 8] mm, else the parameter's range
    objective : 'max_vz', 'min_A_b', 'max_vz_fixed_power', 'min_radius' (the smallest spectral radius reachable)
        or 'min_power_hover' (the mean joint power with mean v_z = 0 a condition: include a parameter that trims the
        flight, e.g. the stroke amplitude, in ``design``)
    transcription : MultipleShooting (default) or Collocation
    guess : a PeriodicOrbit (warm start) or None (a periodic orbit at ``params`` is solved first)
    backend : 'c', 'vm' or 'auto' (default with a C compiler: compiled code from the cache; flycas.backend)
    sensitivities : fixed parameters p for which d(objective*)/dp and d(design*)/dp are computed by continuation
    sensitivity_step : {name: delta} (user units) for the central differences (default 1e-3 of the value, or 1e-3)
    radius : rho: every nontrivial multiplier inside |mu| <= rho (smooth Schur-Cohn conditions,
        :mod:`flycas.periodic.stability_constraints`); None: no stability constraint
    controller : a :class:`~flycas.control.Controller` (integer latency, sensing at phase 0): the constraint is on
        the closed loop's multipliers (its gains named in ``design`` are design variables; multiple shooting)
    conditions : {'mean_vz' or 'mean_vx': value [m/s]} equalities on the orbit (e.g. hover: {'mean_vz': 0})

    Returns
    -------
    DesignResult
    """
    from .backend import resolve_backend
    from .orbit import QUANTITIES
    from .periodic.design_nlp import ACTIVE_TOL
    from .stability_design import GAIN_NAMES, actuated_ode, actuated_vector, closed_loop_key, gain_scale

    params = FlyParams() if params is None else params
    model = ModelOptions() if model is None else model
    backend = resolve_backend(backend)
    tr = transcription_from(transcription)
    design = tuple(design)
    if not design:
        raise FlycasError("design: give at least one design parameter")
    if len(set(design)) != len(design):
        raise FlycasError(f"design parameters must be distinct: {list(design)}")
    gains = tuple(n for n in design if n in GAIN_NAMES)
    fly_design = tuple(n for n in design if n not in GAIN_NAMES)
    if gains and controller is None:
        raise FlycasError(f"design parameter {gains[0]!r} is a controller gain: give a controller")
    for name in fly_design:
        spec(name)
        if not is_design_parameter(name):
            raise FlycasError(f"design parameter {name!r} cannot be optimised (allowed: {DESIGN_PARAMETERS} and "
                              "waveform coefficients)")
    if objective not in OBJECTIVES:
        raise FlycasError(f"objective {objective!r}: expected one of {OBJECTIVES}")
    if radius is not None:
        if not (isinstance(radius, (int, float)) and math.isfinite(radius) and 0 < radius):
            raise FlycasError(f"radius = {radius!r}: expected a positive number (the stability margin rho)")
        if objective == "min_radius":
            raise FlycasError("objective 'min_radius' minimises the radius itself: give no radius")
    stable_nlp = radius is not None or objective == "min_radius"
    if controller is not None and not stable_nlp:
        raise FlycasError("a controller only changes stability: give a radius or objective 'min_radius'")
    conditions = dict(conditions or {})
    if objective == "min_power_hover":  # hovering is a constraint: mean v_z = 0
        conditions.setdefault("mean_vz", 0.0)
    for q, v in conditions.items():
        if q not in QUANTITIES:
            raise FlycasError(f"conditions: {q!r}: expected one of {QUANTITIES}")
        if not math.isfinite(float(v)):
            raise FlycasError(f"conditions: {q} = {v!r} is not finite")
    bnds = {}
    for name in design:
        sp = controller_spec(name) if name in GAIN_NAMES else spec(name)
        lo, hi = (bounds or {}).get(name, (-2.0, 8.0) if name == "hinge_height_mm" else (sp.lo, sp.hi))
        if not (lo < hi):
            raise FlycasError(f"bounds for {name}: ({lo}, {hi}) is empty")
        sp.check(lo, where="lower bound of ")
        sp.check(hi, where="upper bound of ")
        bnds[name] = (float(lo), float(hi))
    base_ode = fly_ode(model)
    model.check_params(params)
    fields = free_fields(fly_design)
    if controller is None:
        ode, stability, pv_fixed = base_ode, ("open" if stable_nlp else None), params.to_vector()
        extra, extra_scale = (), ()
    else:
        key = closed_loop_key(controller, gains, params, tr)
        ode, stability, pv_fixed = actuated_ode(model, controller), key, actuated_vector(params, controller)
        extra, extra_scale = gains, tuple(gain_scale(n) for n in gains)
    nlp = _design_nlp(ode, tr, fields, objective, backend, float(tol), int(max_iter), int(print_level), model,
                      stability, tuple(conditions), extra, extra_scale)
    # the initial orbit: the guess itself if it is the orbit at these parameters, else solved from it
    if not (isinstance(guess, PeriodicOrbit) and guess.solution is not None and guess.solution.transcription == tr
            and np.array_equal(guess.params.to_vector(), params.to_vector())):
        guess = solve_orbit(PeriodicProblem(params=params, model=model), tr, "newton", guess=guess,
                            backend=backend, check=False)
    w0 = guess.solution.w
    pv = params.to_vector()
    idx = [params.index(n) for n in fly_design]
    zscale, nw = nlp.zscale, nlp.disc.nw
    lbx, ubx = np.full(nlp.nx, -np.inf), np.full(nlp.nx, np.inf)
    for k, name in enumerate(fly_design):
        sp = spec(name)
        lbx[nw + k] = bnds[name][0] * sp.scale / zscale[k]
        ubx[nw + k] = bnds[name][1] * sp.scale / zscale[k]
    off = nw + len(fly_design)
    y0 = np.zeros(len(gains))
    for k, name in enumerate(gains):
        lbx[off + k], ubx[off + k] = bnds[name][0] / extra_scale[k], bnds[name][1] / extra_scale[k]
        y0[k] = controller.get(name) / extra_scale[k]
    z0 = np.clip(pv[idx] / np.asarray(zscale), lbx[nw:off], ubx[nw:off])
    y0 = np.clip(y0, lbx[off:off + len(gains)], ubx[off:off + len(gains)])
    rho0 = 1.0
    if objective == "min_radius":
        lbx[nlp.nx - 1] = 1e-6
        rho0 = 1.01 * _radius_at(guess, controller, gains, y0 * np.asarray(extra_scale, dtype=float))
    x0 = nlp.pack(w0, [], z0, y0, rho0, [])
    target_power = mean_power(guess) if objective == "max_vz_fixed_power" else 1.0
    out = nlp.solve(x0, pv_fixed, targets=[conditions[c] for c in nlp.conditions],
                    rho=1.0 if radius is None else float(radius), aux=[target_power], lbx=lbx, ubx=ubx)
    wall, stats = out["time_s"], out["stats"]
    u = out["x"]
    # IPOPT relaxes bounds by a relative 1e-8; put the design back inside them
    u = np.where(np.isfinite(lbx), np.maximum(u, lbx), u)
    u = np.where(np.isfinite(ubx), np.minimum(u, ubx), u)
    parts = nlp.split(u)
    w, z = parts["w"], parts["z"] * np.asarray(zscale)
    popt = pv.copy()
    popt[idx] = z
    converged = bool(stats.get("success", False))
    status = str(stats.get("return_status", "unknown"))
    resid = float(np.max(np.abs(out["g"][:nw]))) if np.all(np.isfinite(u)) else float("inf")
    sol = solution_from_unknowns(base_ode, tr, w, popt, backend=backend, solver=Ipopt(tol=tol, max_iter=max_iter),
                                 converged=converged, status=status, iterations=int(stats.get("iter_count", -1)),
                                 solve_time_s=wall, residual=resid, free=fields)
    orbit = orbit_from_solution(PeriodicProblem(params=params, model=model), sol)
    try:
        design_vals = {n: orbit.params.get(n) for n in fly_design}
    except ValueError:
        design_vals = {n: float("nan") for n in fly_design}
    ctl_opt, cl_mu = None, None
    if controller is not None:
        gvals = parts["y"] * np.asarray(extra_scale, dtype=float)
        ctl_opt = controller.with_values(**{n: float(v) for n, v in zip(gains, gvals)})
        design_vals.update({n: float(v) for n, v in zip(gains, gvals)})
    value = (orbit.A_b_deg if objective == "min_A_b" else orbit.energetics["mean_joint_power_mW"]
             if objective == "min_power_hover" else orbit.mean_vz)
    rho = float(parts["rho"][0]) if objective == "min_radius" else radius
    sr, active, margins = float("nan"), False, []
    if stable_nlp:
        if controller is None:
            sr = float(orbit.max_abs_multiplier)
        elif orbit.success:
            from .control.closed_loop import controlled_orbit

            co = controlled_orbit(orbit, ctl_opt)
            cl_mu, sr = co.multipliers, float(co.max_abs_multiplier)
        active = bool(abs(sr - rho) <= ACTIVE_TOL)
        margins = [float(v) for v in out["g"][nlp.n_eq:] / np.where(out["scales"] > 0, out["scales"], 1.0)]
        if objective == "min_radius":
            value = sr
    success = bool(converged and orbit.success and (not stable_nlp or sr <= rho + ACTIVE_TOL))
    message = f"{status}; {orbit.message}" if not success else f"{status}: optimum found"
    if converged and orbit.success and stable_nlp and sr > rho + ACTIVE_TOL:
        message += f"; max|mu| = {sr:.10g} exceeds rho = {rho:.10g}"
    if "Infeasible" in status:  # without a stability constraint (rho None) it is the conditions that cannot be met
        message += (f" (no design within the bounds has max|mu| <= {rho:g})" if stable_nlp else
                    " (no design within the bounds meets the conditions)")
    at_bound = [n for n in design if min(abs(design_vals[n] - bnds[n][0]), abs(design_vals[n] - bnds[n][1]))
                <= 1e-6 * max(1.0, abs(design_vals[n]))]
    if at_bound:
        message += f" (at a bound: {', '.join(at_bound)})"
    res = DesignResult(success, status, message, design_vals, objective, float(value), orbit,
                       int(stats.get("iter_count", -1)), wall, {}, bnds, radius=rho, spectral_radius=sr,
                       active=active, stability_margins=margins, controller=ctl_opt,
                       closed_loop_multipliers=cl_mu, conditions=conditions)
    for name in sensitivities:
        res.sensitivities.update(_sensitivity(res, name, (sensitivity_step or {}).get(name), design, bnds,
                                              objective, tr, backend, tol, max_iter, model,
                                              dict(radius=radius, controller=controller, conditions=conditions)))
    return res


def _radius_at(orbit, controller, gains, gain_values) -> float:
    """max|mu| of the start orbit (open loop) or of its closed loop with the start gains."""
    if controller is None:
        return float(orbit.max_abs_multiplier)
    from .control.closed_loop import controlled_orbit

    ctl = controller.with_values(**{n: float(v) for n, v in zip(gains, gain_values)})
    return float(controlled_orbit(orbit, ctl).max_abs_multiplier)


def _sensitivity(res: DesignResult, name: str, step, design, bnds, objective, tr, backend, tol, max_iter, model,
                 stability=None):
    """Central differences of the re-optimised solution with respect to a fixed parameter (continuation)."""
    if name in design:
        raise FlycasError(f"sensitivity parameter {name!r} is a design parameter")
    p0 = res.orbit.params
    v = p0.get(name)
    d = step if step is not None else (1e-3 * abs(v) if v != 0 else 1e-3)
    vals = []
    for sgn in (+1, -1):
        r = optimize_design(p0.with_values(**{name: v + sgn * d}), design, bnds, objective, tr, guess=None,
                            backend=backend, tol=tol, max_iter=max_iter, model=model, **(stability or {}))
        if not r.success:
            return {f"d{objective}/d{name}": float("nan")}
        vals.append(r)
    q = {"min_A_b": "A_b_deg", "min_radius": "max_abs_multiplier",
         "min_power_hover": "mean_joint_power_mW"}.get(objective, "mean_vz")  # what is optimised
    out = {f"d{q}/d{name}": (vals[0].objective_value - vals[1].objective_value) / (2 * d)}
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


# --- studies ----------------------------------------------------------------------------------------------------
def pareto_front(params: FlyParams, design: Sequence[str], bounds: dict, radii: Sequence[float], *,
                 transcription=None, backend: str | None = None, controller=None, conditions=None, start=None,
                 progress=None) -> tuple:
    """The fastest ascent against the stability margin: max mean v_z s.t. max|mu| <= rho for each rho in
    ``radii`` (decreasing), each NLP warm-started from the previous optimum (continuation in rho).

    Parameters
    ----------
    params, design, bounds : as :func:`flycas.optimize.optimize_design` (user-facing names and units)
    radii : the radii rho, in decreasing order
    start : the unconstrained optimum (a DesignResult), if known; else it is solved first
    progress : optional callable (rho or None, DesignResult) called after every NLP

    Returns
    -------
    (unconstrained, points): the unconstrained optimum and one DesignResult per radius, up to the first that
    failed (infeasible within the bounds, or not converged; it is the last element, with its message).
    """
    from .stability_design import GAIN_NAMES

    radii = [float(r) for r in radii]
    if any(b >= a for a, b in zip(radii, radii[1:])):
        raise FlycasError(f"radii must decrease, got {radii}")
    kw = dict(transcription=transcription, backend=backend, conditions=conditions)
    if start is None:  # the unconstrained optimum does not depend on gains
        fly = tuple(n for n in design if n not in GAIN_NAMES)
        start = optimize_design(params, fly, {k: v for k, v in bounds.items() if k in fly}, **kw)
        if progress:
            progress(None, start)
    points, prev = [], start
    for rho in radii:
        r = optimize_design(prev.orbit.params, design, bounds, guess=prev.orbit, radius=rho, controller=(
            controller if prev.controller is None else prev.controller), **kw)
        points.append(r)
        if progress:
            progress(rho, r)
        if not r.success:
            break
        prev = r
    return start, points
