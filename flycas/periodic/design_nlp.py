"""Direct design NLPs of periodic orbits, with smooth stability constraints: max J(orbit, z) s.t. max|mu| <= rho.

One NLP whose unknowns are the orbit (the transcription's unknowns w, and the period T of an autonomous orbit), the
design variables z (parameters of the ODE, by name, with bounds) and optional extra variables y that enter only
the objective and the stability matrix (e.g. a controller's gains)::

    max_{w, T, z, y}  J(w, p(z), T, y)
    s.t.  r(w, p(z), T) = 0                       the transcription (ODE and periodicity)
          phase(w) = 0                            autonomous: (x(0) - x_ref(0)) . f_ref = 0, x_ref the start orbit
          mean_i(w, p(z), T) = target_i           optional conditions on the ODE's averages (or on the period)
          g(A(w, p(z), T, y) / rho) > 0           the stability constraint (:mod:`flycas.periodic.stability_constraints`)
          z_lo <= z <= z_hi,  y_lo <= y <= y_hi

A is by default the monodromy matrix (:func:`~flycas.periodic.multiplier_sensitivity.monodromy_function`: the
periodic product of the interval Jacobians, the matrix whose periodic Schur form gives the multipliers), or any
matrix expression a client builds (a closed-loop map).  For an autonomous orbit the trivial multiplier is deflated:
an extra unknown lambda with det(lambda I - A) = 0, started at the orbit's trivial multiplier.  With
``minimize_radius`` rho itself is an unknown and the objective: the smallest spectral radius reachable within the
bounds (the "least unstable" design).

Solved by IPOPT with exact first derivatives (CasADi AD; the stability constraint's derivative contains second
derivatives of the right-hand side, taken on the 'vm' discretisation) and a limited-memory Hessian.  Each stability
condition is scaled by 1 / |dg_i/d rho| at the starting point, so that a violation of the NLP's tolerance
(``constr_viol_tol`` = 1e-10) is a violation of max|mu| <= rho of about the same size.  After the solve the orbit is
re-evaluated as :func:`~flycas.periodic.solve_periodic` evaluates its own (residual, multipliers by periodic Schur)
and the measured spectral radius is reported beside rho: the constraint is *active* when they agree to 1e-8.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import FlycasError
from .conditions import PERIOD, with_entries
from .multiplier_sensitivity import chain_blocks, interval_blocks
from .stability_constraints import characteristic_coefficients, condition_count, conditions_function

__all__ = ["DesignContext", "DesignNLP", "PeriodicDesign", "StabilityMatrix", "MONODROMY", "optimize_periodic",
           "ACTIVE_TOL"]

ACTIVE_TOL = 1e-8
"""The stability constraint is reported active when the measured spectral radius is within this of rho."""


@dataclass(frozen=True)
class DesignContext:
    """The symbols a client's objective, equalities and stability matrix are written in.

    disc : the Discretisation (backend of the NLP);  w, p, T : orbit unknowns, the parameter vector (design entries
    substituted) and the period (MX);  y : the extra variables (MX, internal units);  aux : the client's auxiliary
    NLP parameters (MX);  ode, transcription
    """

    ode: Any
    transcription: Any
    disc: Any
    w: Any
    p: Any
    T: Any
    y: Any
    aux: Any


@dataclass(frozen=True)
class StabilityMatrix:
    """Which matrix the stability constraint is on, as a function of the period map's Jacobians.

    inputs : names of ODE parameters u whose end-state derivative B = d x(T) / d u (fixed start) is needed
    build : callable (A, B, y) -> square matrix (CasADi), y the extra variables; None: A itself (the monodromy)
    key : a hashable description (NLPs are cached by it)
    """

    inputs: tuple = ()
    build: Any = None
    key: Any = "monodromy"


MONODROMY = StabilityMatrix()
"""The open-loop constraint: on the monodromy matrix."""


class _StabilityConstraint(ca.Callback):
    """The stability block of the NLP's constraints as one node with its own Jacobian.

    CasADi's colouring would differentiate the dense stability rows together with the banded orbit residual, one
    forward sweep of second derivatives per unknown; here the Jacobian is the chain rule through the interval
    blocks -- dY/dx (block-diagonal in the orbit's unknowns: ns + n_design + 1 directions per interval) times
    dg/dY of the cheap linear algebra after them -- evaluated once per point (cached: CasADi may ask for it once per
    batch of directions)."""

    def __init__(self, name: str, g_fn: ca.Function, jac_fn: ca.Function):
        ca.Callback.__init__(self)
        self._g = g_fn
        self._jac = _CachedJacobian(f"jac_{name}", g_fn, jac_fn)
        self.construct(name, {})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return self._g.sparsity_in(i)

    def get_sparsity_out(self, i):
        return self._g.sparsity_out(0)

    def eval(self, arg):
        return [self._g(arg[0], arg[1])]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        return self._jac


class _CachedJacobian(ca.Callback):
    """(x, P, g) -> (dg/dx, dg/dP = 0) of a :class:`_StabilityConstraint`, evaluated once per point."""

    def __init__(self, name: str, g_fn: ca.Function, jac_fn: ca.Function):
        ca.Callback.__init__(self)
        self._g, self._jac_fn = g_fn, jac_fn
        self._key, self._value = None, None
        self.construct(name, {})

    def get_n_in(self):
        return 3

    def get_n_out(self):
        return 2

    def get_sparsity_in(self, i):
        return self._g.sparsity_in(i) if i < 2 else self._g.sparsity_out(0)

    def get_sparsity_out(self, i):
        if i == 0:
            return self._jac_fn.sparsity_out(0)
        return ca.Sparsity(self._g.size1_out(0), self._g.numel_in(1))

    def eval(self, arg):
        key = (np.asarray(arg[0]).tobytes(), np.asarray(arg[1]).tobytes())
        if key != self._key:
            self._key, self._value = key, self._jac_fn(arg[0], arg[1])
        return [self._value, ca.DM(self.get_sparsity_out(1), 0.0)]


class DesignNLP:
    """The NLP of the module docstring, built once for a structure; solved by :meth:`solve` for any fixed
    parameters, radius, bounds and start.

    Parameters
    ----------
    ode, transcription, backend : the orbit's ODE and transcription; the backend of the residual and the objective
    design : names of the ODE's parameters that are design variables (scaled by the ODE's param_scale)
    extra, extra_scale : names and scales of extra variables (they enter only the client's hooks)
    objective : the name of an average (maximised or minimised by ``sense``), or a callable ctx -> MX scalar
    sense : 'max' or 'min';  objective_scale : the objective is divided by it (IPOPT works on O(1) numbers)
    conditions : names of equality conditions on averages (or 'period'); their targets are given to :meth:`solve`
    equalities : optional callable ctx -> MX column, further equalities (= 0);  n_aux : client parameters' length
    stability : None (no constraint), 'monodromy', or a :class:`StabilityMatrix`
    minimize_radius : rho is an unknown and the objective (then ``objective`` is ignored)
    tol, max_iter, print_level : IPOPT's

    The unknowns are x = (w, T / T_scale [autonomous], z / z_scale, y / y_scale, rho [minimize_radius], lambda
    [autonomous with a stability constraint]); the NLP's parameters P = (p_fixed, T_scale, targets, rho, the
    stability conditions' scales, the phase reference (x_ref(0), f_ref) [autonomous], aux).
    """

    def __init__(self, ode, transcription, backend: str, design: Sequence[str], *, extra: Sequence[str] = (),
                 extra_scale: Sequence[float] = (), objective: str | Callable = "", sense: str = "max",
                 objective_scale: float = 1.0, conditions: Sequence[str] = (), equalities: Callable | None = None,
                 n_aux: int = 0, stability=None, minimize_radius: bool = False, tol: float = 1e-10,
                 max_iter: int = 500, print_level: int = 0):
        from .solvers import optimisation_solver
        from .system import discretisation

        if sense not in ("max", "min"):
            raise FlycasError(f"sense = {sense!r}: expected 'max' or 'min'")
        for name in design:
            if name not in ode.param_names:
                raise FlycasError(f"design: unknown parameter {name!r} (parameters: {', '.join(ode.param_names)})")
        if len(set(design)) != len(design) or not (design or extra):
            raise FlycasError(f"design: expected distinct parameter names, got {list(design)}")
        if stability == "monodromy":
            stability = MONODROMY
        if stability is not None and not isinstance(stability, StabilityMatrix):
            raise FlycasError(f"stability = {stability!r}: expected None, 'monodromy' or a StabilityMatrix")
        if minimize_radius and stability is None:
            raise FlycasError("minimize_radius needs a stability constraint")
        for c in conditions:
            if c not in ode.average_names and c != PERIOD:
                raise FlycasError(f"conditions: {c!r} is not an average of this ODE (nor 'period')")
        self.ode, self.transcription, self.backend = ode, transcription, backend
        disc = discretisation(ode, transcription, backend)
        self.disc = disc
        self.design, self.extra = tuple(design), tuple(extra)
        self.idx = [ode.param_names.index(n) for n in design]
        self.zscale = np.array([ode.param_scale[i] for i in self.idx], dtype=float)
        self.yscale = np.asarray(list(extra_scale), dtype=float).reshape(-1)
        if len(self.yscale) != len(self.extra):
            raise FlycasError("extra_scale: one scale per extra variable")
        self.autonomous = ode.autonomous_kind
        self.conditions = tuple(conditions)
        self.stability = stability
        self.minimize_radius = bool(minimize_radius)
        ns, nw, nz, ny, N = disc.ns, disc.nw, len(self.idx), len(self.extra), disc.N
        self.layout = {"w": nw, "T": int(self.autonomous), "z": nz, "y": ny, "rho": int(self.minimize_radius),
                       "lam": int(self.autonomous and stability is not None)}
        self.nx = sum(self.layout.values())
        x = ca.MX.sym("x", self.nx)
        parts, k = {}, 0
        for key, n in self.layout.items():
            parts[key] = x[k:k + n]
            k += n
        w, Ts, z, y, rho_x, lam = (parts[key] for key in ("w", "T", "z", "y", "rho", "lam"))
        # the stability matrix's size, from its symbolic construction on stand-in blocks
        m = len(stability.inputs) if stability is not None else 0
        if stability is not None:
            Ysym = ca.MX.sym("Y", ns, (ns + m) * N)
            A_, B_ = chain_blocks(Ysym, ns, m, N)
            ysym = ca.MX.sym("y", ny)
            n_mat = (A_ if stability.build is None else stability.build(A_, B_, ysym)).size1()
            self.ng_stab = condition_count(n_mat, self.autonomous)
            self.matrix_size = n_mat
        else:
            self.ng_stab, self.matrix_size = 0, 0
        sizes = {"p": ode.n_p, "T_scale": 1, "targets": len(self.conditions), "rho": 1, "scales": self.ng_stab,
                 "ref": 2 * ns if self.autonomous else 0, "aux": int(n_aux)}
        self.P_layout = sizes
        P = ca.MX.sym("P", sum(sizes.values()))
        pp, k = {}, 0
        for key, n in sizes.items():
            pp[key] = P[k:k + n]
            k += n
        pfix, Tscale, targets, rho_p, scales, ref, aux = (pp[key] for key in sizes)
        self.np_nlp = P.numel()
        p = with_entries(pfix, self.idx, z * ca.DM(self.zscale))
        T = Ts[0] * Tscale if self.autonomous else ode.period_function(p)
        yv = y * ca.DM(self.yscale) if ny else y
        ctx = DesignContext(ode, transcription, disc, w, p, T, yv, aux)
        g = [disc.residual(w, p, T)]
        if self.autonomous:
            sc = ca.DM(ode.state_scale)
            x0 = w[:ns] * sc
            g.append(ca.dot((x0 - ref[:ns]) / sc, ref[ns:] / sc) / ca.norm_2(ref[ns:] / sc))
        if self.conditions:
            means = disc.averages(w, p, T)
            for j, c in enumerate(self.conditions):
                g.append((T if c == PERIOD else means[ode.average_names.index(c)]) - targets[j])
        if equalities is not None:
            g.append(equalities(ctx))
        self.n_eq = sum(v.numel() for v in g)
        if stability is not None:
            blocks = interval_blocks(ode, transcription, tuple(stability.inputs))
            Y = blocks(w, p, T)
            Yv = ca.MX.sym("Y", Y.sparsity())
            A_, B_ = chain_blocks(Yv, ns, m, N)
            Mat = A_ if stability.build is None else stability.build(A_, B_, yv)
            rho = rho_x[0] if self.minimize_radius else rho_p[0]
            lam_e = lam[0] if self.layout["lam"] else 0.0
            raw = conditions_function(n_mat, self.autonomous)(Mat, rho, lam_e)
            outs = []
            if self.autonomous:  # lambda is an eigenvalue of A: det(lambda I - A) = 0 (p(lambda / rho) of A / rho)
                c = characteristic_coefficients(Mat / rho)
                outs.append(sum(c[j] * (lam_e / rho) ** j for j in range(n_mat + 1)))
                self.n_eq += 1
            outs.append(raw * scales)
            out = ca.vertcat(*outs)
            chain = ca.Function("stability_chain", [Yv, x, P], [out, ca.jacobian(out, Yv), ca.jacobian(out, x)])
            Yx = ca.Function("stability_blocks", [x, P], [ca.vec(Y), ca.jacobian(ca.vec(Y), x)])
            yvec, dY = Yx(x, P)
            o, dC_dY, dC_dx = chain(ca.reshape(yvec, Y.size1(), Y.size2()), x, P)
            g_fn = ca.Function("stability_g", [x, P], [chain(Y, x, P)[0]])
            jac_fn = ca.Function("stability_jac", [x, P], [ca.mtimes(dC_dY, dY) + dC_dx])
            self._stability = _StabilityConstraint("stability", g_fn, jac_fn)
            g.append(self._stability(x, P))
            self._matrix_fn = ca.Function("stability_matrix", [x, P], [ca.substitute(Mat, Yv, Y)])
            Ms, rs, ls = ca.SX.sym("M", n_mat, n_mat), ca.SX.sym("rho"), ca.SX.sym("lam")
            gr = conditions_function(n_mat, self.autonomous)(Ms, rs, ls)
            self._raw_drho = ca.Function("stability_drho", [Ms, rs, ls], [gr, ca.jacobian(gr, rs)])
        # objective
        if self.minimize_radius:
            f = ca.log(rho_x[0])  # relative changes of rho: the NLP is scaled alike for rho = 1 and 1e-5
        elif isinstance(objective, str):
            if objective not in ode.average_names:
                raise FlycasError(f"objective {objective!r}: expected one of the ODE's averages "
                                  f"{ode.average_names} or a callable")
            f = disc.averages(w, p, T)[ode.average_names.index(objective)]
        elif callable(objective):
            f = objective(ctx)
        else:
            raise FlycasError(f"objective {objective!r}: expected an average's name or a callable")
        if not self.minimize_radius and sense == "max":
            f = -f
        f = f / float(objective_scale)
        self.sense = "min" if self.minimize_radius else sense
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
        if stability is not None:
            # no relaxation of the bounds: an optimum at a bound is then exactly on it, so that the orbit evaluated
            # afterwards has the NLP's multipliers (a relaxed bound moves max|mu| by ~1e-8 relative)
            opts["ipopt.bound_relax_factor"] = 0.0
        self.solver = optimisation_solver("design_nlp", {"x": x, "p": P, "f": f, "g": ca.vertcat(*g)}, opts)
        self.tol, self.max_iter = tol, max_iter

    # --- numeric ---------------------------------------------------------------------------------------------
    def split(self, x) -> dict:
        """{'w', 'T' (scaled), 'z' (scaled), 'y' (scaled), 'rho', 'lam'} of an unknown vector."""
        x = np.asarray(x, dtype=float).ravel()
        out, k = {}, 0
        for key, n in self.layout.items():
            out[key] = x[k:k + n]
            k += n
        return out

    def pack(self, w, T_scaled, z, y, rho, lam) -> np.ndarray:
        """The unknown vector from its parts (scaled; entries the layout does not have are ignored)."""
        vals = {"w": w, "T": T_scaled, "z": z, "y": y, "rho": rho, "lam": lam}
        return np.concatenate([np.resize(np.asarray(vals[k], dtype=float).ravel(), n) if n else np.zeros(0)
                               for k, n in self.layout.items()])

    def parameters(self, p_fixed, *, T_scale=1.0, targets=(), rho=1.0, scales=None, ref=None, aux=()):
        """The NLP's parameter vector P."""
        vals = {"p": p_fixed, "T_scale": [T_scale], "targets": targets, "rho": [rho],
                "scales": np.ones(self.ng_stab) if scales is None else scales,
                "ref": np.zeros(self.P_layout["ref"]) if ref is None else ref, "aux": aux}
        out = [np.asarray(vals[k], dtype=float).ravel() for k in self.P_layout]
        for k, v in zip(self.P_layout, out):
            if v.size != self.P_layout[k]:
                raise FlycasError(f"DesignNLP: {k} has {v.size} entries, expected {self.P_layout[k]}")
        return np.concatenate(out)

    def matrix(self, x, P) -> np.ndarray:
        """The stability matrix at the unknowns x."""
        return np.asarray(self._matrix_fn(x, P))

    def stability_scales(self, x, P) -> np.ndarray:
        """1 / |dg_i/d rho| of the raw stability conditions at x (module docstring)."""
        parts = self.split(x)
        rho = float(parts["rho"][0]) if self.minimize_radius else float(P[sum(list(self.P_layout.values())[:3])])
        lam = float(parts["lam"][0]) if self.layout["lam"] else 0.0
        _, d = self._raw_drho(self.matrix(x, P), rho, lam)
        d = np.abs(np.asarray(d).ravel())
        return 1.0 / np.where(np.isfinite(d) & (d > 1e-12), d, 1.0)

    def solve(self, x0, p_fixed, *, T_scale: float = 1.0, targets=(), rho: float = 1.0, ref=None, aux=(),
              lbx=None, ubx=None) -> dict:
        """One IPOPT solve from x0: {'x', 'stats', 'g', 'time_s', 'scales', 'f', 'P'}."""
        P = self.parameters(p_fixed, T_scale=T_scale, targets=targets, rho=rho, ref=ref, aux=aux)
        scales = np.zeros(0)
        if self.ng_stab:
            scales = self.stability_scales(x0, P)
            P = self.parameters(p_fixed, T_scale=T_scale, targets=targets, rho=rho, scales=scales, ref=ref, aux=aux)
        lbg = np.zeros(self.n_eq + self.ng_stab)
        ubg = np.concatenate([np.zeros(self.n_eq), np.full(self.ng_stab, np.inf)])
        lbx = np.full(self.nx, -np.inf) if lbx is None else lbx
        ubx = np.full(self.nx, np.inf) if ubx is None else ubx
        t0 = time.perf_counter()
        out = self.solver(x0=x0, p=P, lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx)
        wall = time.perf_counter() - t0
        return {"x": np.asarray(out["x"]).ravel(), "stats": self.solver.stats(), "g": np.asarray(out["g"]).ravel(),
                "time_s": wall, "scales": scales, "f": float(out["f"]), "P": P}


@dataclass
class PeriodicDesign:
    """Result of :func:`optimize_periodic` (``OptimizeResult``-like; plain data).

    success : IPOPT converged, the orbit passed the engine's checks and max|mu| <= rho (+ ACTIVE_TOL)
    status, message, iterations, solve_time_s
    design : {parameter: optimal value};  objective, objective_value
    radius : the constraint's rho (the minimised one with ``minimize_radius``), or None without a constraint
    spectral_radius : max |mu| over the nontrivial multipliers of the optimal orbit, by periodic Schur
    active : whether the stability constraint is active (|spectral_radius - rho| <= ACTIVE_TOL)
    margins : the stability conditions at the optimum (all > 0 strictly inside)
    solution : the optimal orbit (a PeriodicSolution whose free parameters are the design)
    """

    success: bool
    status: str
    message: str
    design: dict
    objective: str
    objective_value: float
    radius: float | None
    spectral_radius: float
    active: bool
    margins: np.ndarray
    solution: Any
    iterations: int
    solve_time_s: float
    bounds: dict = field(default_factory=dict)


def _as_solution(sol_guess, ode, tr, backend, params, period):
    from .solve import PeriodicSolution, solve_periodic

    if isinstance(sol_guess, PeriodicSolution) and sol_guess.transcription == tr and sol_guess.ode == ode \
            and np.array_equal(sol_guess.param_vector, ode.param_vector(params)):
        return sol_guess
    return solve_periodic(ode, params, guess=sol_guess, period=period, transcription=tr, backend=backend,
                          error_estimate=False)


def optimize_periodic(ode, params, design: Sequence[str], bounds: Mapping[str, tuple[float, float]],
                      objective: str = "", sense: str = "max", *, radius: float | None = None,
                      minimize_radius: bool = False, conditions: Mapping[str, float] | None = None,
                      transcription=None, guess=None, period: float | None = None, backend: str = "vm",
                      objective_scale: float = 1.0, tol: float = 1e-10, max_iter: int = 500,
                      print_level: int = 0) -> PeriodicDesign:
    """Optimise a periodic orbit's average over design parameters, with max|mu| <= ``radius`` (module docstring).

    Parameters
    ----------
    ode : PeriodicODE;  params : {name: value} (design entries are the start)
    design : parameter names;  bounds : {name: (lo, hi)} for each of them (the ODE's units)
    objective : an average's name (ignored with ``minimize_radius``);  sense : 'max' or 'min'
    radius : rho of the stability constraint (None: no constraint);  minimize_radius : minimise rho instead
    conditions : {average name or 'period': target} equalities
    transcription, guess, period, backend : of the start orbit (solved at ``params`` unless ``guess`` is the
        orbit there)

    Returns
    -------
    PeriodicDesign
    """
    from .solve import solution_from_unknowns, transcription_from
    from .solvers import Ipopt

    tr = transcription_from(transcription)
    design = tuple(design)
    for name in design:
        if name not in (bounds or {}):
            raise FlycasError(f"bounds: give (lo, hi) for the design parameter {name!r}")
        lo, hi = bounds[name]
        if not (lo < hi):
            raise FlycasError(f"bounds for {name}: ({lo}, {hi}) is empty")
    if radius is not None and not (math.isfinite(radius) and radius > 0):
        raise FlycasError(f"radius = {radius!r}: expected a positive number")
    conditions = dict(conditions or {})
    stability = "monodromy" if (radius is not None or minimize_radius) else None
    nlp = DesignNLP(ode, tr, backend, design, objective=objective, sense=sense, objective_scale=objective_scale,
                    conditions=tuple(conditions), stability=stability, minimize_radius=minimize_radius, tol=tol,
                    max_iter=max_iter, print_level=print_level)
    start = _as_solution(guess, ode, tr, backend, params, period)
    if not start.success:
        raise FlycasError(f"the start orbit did not converge: {start.message}")
    return _solve_design(nlp, start, bounds, conditions, radius, Ipopt(tol=tol, max_iter=max_iter),
                         objective if not minimize_radius else "radius", solution_from_unknowns)


def _solve_design(nlp: DesignNLP, start, bounds, conditions, radius, solver, objective_name, from_unknowns):
    ode, disc = nlp.ode, nlp.disc
    pv = start.param_vector
    z0 = pv[nlp.idx] / nlp.zscale
    lbx, ubx = np.full(nlp.nx, -np.inf), np.full(nlp.nx, np.inf)
    off = nlp.layout["w"] + nlp.layout["T"]
    for k, name in enumerate(nlp.design):
        lbx[off + k] = bounds[name][0] / nlp.zscale[k]
        ubx[off + k] = bounds[name][1] / nlp.zscale[k]
    z0 = np.clip(z0, lbx[off:off + len(z0)], ubx[off:off + len(z0)])
    Tscale = float(start.period) if nlp.autonomous else 1.0
    mu = start.multipliers
    rho0 = 1.01 * start.max_abs_multiplier if nlp.minimize_radius else radius
    lam0 = float(np.real(mu[start.trivial_index])) if nlp.layout["lam"] else 0.0
    x0 = nlp.pack(start.w, 1.0, z0, [], rho0 if rho0 is not None else 1.0, lam0)
    ref = None
    if nlp.autonomous:
        x_ref = disc.initial_state(start.w)
        f_ref = np.asarray(disc.f(x_ref, 0.0, pv, start.period)[0]).ravel()
        ref = np.concatenate([x_ref, f_ref])
    if nlp.minimize_radius:
        rl = off + nlp.layout["z"] + nlp.layout["y"]
        lbx[rl] = 1e-6
    out = nlp.solve(x0, pv, T_scale=Tscale, targets=[conditions[c] for c in nlp.conditions],
                    rho=1.0 if radius is None else radius, ref=ref, lbx=lbx, ubx=ubx)
    parts = nlp.split(out["x"])
    stats = out["stats"]
    z = np.clip(parts["z"], lbx[off:off + len(z0)], ubx[off:off + len(z0)]) * nlp.zscale
    popt = pv.copy()
    popt[nlp.idx] = z
    T = float(parts["T"][0]) * Tscale if nlp.autonomous else None
    converged = bool(stats.get("success", False))
    status = str(stats.get("return_status", "unknown"))
    finite = bool(np.all(np.isfinite(out["x"])))
    resid = float(np.max(np.abs(out["g"][: disc.nw]))) if finite else float("inf")
    sol = from_unknowns(ode, nlp.transcription, parts["w"], popt, T, backend=nlp.backend, solver=solver,
                        converged=converged, status=status, iterations=int(stats.get("iter_count", -1)),
                        solve_time_s=out["time_s"], residual=resid, free=nlp.design)
    rho = float(parts["rho"][0]) if nlp.minimize_radius else radius
    sr = sol.max_abs_multiplier
    margins = (out["g"][nlp.n_eq:] / np.where(out["scales"] > 0, out["scales"], 1.0) if nlp.ng_stab
               else np.zeros(0))
    active = bool(rho is not None and abs(sr - rho) <= ACTIVE_TOL)
    ok = bool(converged and sol.success and (rho is None or sr <= rho + ACTIVE_TOL))
    message = f"{status}: optimum found" if ok else f"{status}; {sol.message}"
    if rho is not None and converged and sol.success and sr > rho + ACTIVE_TOL:
        message += f"; max|mu| = {sr:.10g} exceeds rho = {rho:.10g}"
    if converged is False and "Infeasible" in status:
        message += " (no design within the bounds satisfies the constraints)"
    value = (rho if nlp.minimize_radius else float(sol.averages.get(objective_name, float("nan")))
             if isinstance(objective_name, str) else float("nan"))
    return PeriodicDesign(ok, status, message, {n: float(popt[i]) for n, i in zip(nlp.design, nlp.idx)},
                          objective_name if isinstance(objective_name, str) else "custom", value, rho, sr, active,
                          margins, sol, int(stats.get("iter_count", -1)), out["time_s"],
                          {n: tuple(map(float, bounds[n])) for n in nlp.design})
