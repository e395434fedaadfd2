"""Pseudo-arclength continuation of periodic orbits in one parameter: :func:`continuation` -> :class:`Branch`.

A branch is a curve y(s) of solutions of the periodic BVP with one parameter lambda more than conditions,
parametrised by its arclength s in the metric of :mod:`flycas.periodic.system` (an orbit's mean square in scaled
states weighs like the scaled parameter).  From a point y_a with unit tangent t_a, one step of length ds is
(Keller's pseudo-arclength method, as in AUTO, COCO and BifurcationKit.jl):

1. predictor  y_pred = y_a + ds t_a;
2. corrector  Newton on {F(y) = 0, <t_a, y - y_pred>_W = 0} -- the engine's one square system with its
   hyperplane row (:mod:`flycas.periodic.system`), solved by :func:`flycas.periodic.solvers.run_solver` (a chord
   iteration with a's Jacobian first) and accepted by the one acceptance rule (measured residual <=
   ``newton_tol``);
3. tangent    at the new point y_b, the solution v of [dF/dy; (W t_a)^T] v = [0; 1] with the Jacobian evaluated
   once at y_b (which also gives the Floquet factors), normalised: t_b = v / |v|_W.  Bordering with the previous
   tangent makes <t_a, t_b>_W > 0: the tangent keeps its orientation through a fold;
4. step control: a corrector that fails, needs more than ``max_newton_iter`` iterations, or turns the tangent by
   more than ``max_angle_deg`` is rejected and the step halved (down to ``min_step``); so is a step whose
   bifurcation counts and test functions disagree (:mod:`flycas.periodic.events`); a step that converged in at most
   ``fast_iter`` iterations lets the next one grow by ``grow`` (up to ``max_step``).

The integral phase condition refers to the previous point (AUTO, COCO), so it follows the orbit's changes of shape.
With an adaptive collocation (``Collocation(adapt=True)``) the mesh is re-equidistributed between steps
(:mod:`flycas.periodic.mesh`): the point and its tangent are carried onto the new mesh by the solution's own
polynomials and the point re-solved there.  Every accepted point carries its orbit, period and Floquet multipliers
(a :class:`~flycas.periodic.solve.PeriodicSolution`).

Between consecutive points bifurcations are detected by counting (:mod:`flycas.periodic.events`) and located by
Brent's method on their test function as a function of sigma in [0, ds], the distance along the predictor from
y_a, with the orbit re-solved by the same corrector at every trial sigma (``locate_tol`` in sigma; the parameter's
error is at most ``locate_tol`` times its scale, and for a fold O(locate_tol^2)).  An event whose location fails is
kept with status 'unlocated', its bracket and the reason, and the branch says so.  The branch lands on ``stop``,
on the ``bounds`` and on ``user_values`` of the parameter exactly.  It ends with status 'hopf' where the orbit
shrinks onto an equilibrium (bracketed, or located by the Hopf locator of the equilibria when available) and with
status 'homoclinic' where the period grows without bound while the orbit approaches an equilibrium.

Two-parameter curves of bifurcations and branch switching at a period doubling run the same loop on other systems
(:mod:`flycas.periodic.curves`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import FlycasError
from . import bifurcation as bf
from . import events as ev
from . import session
from .conditions import IntegralPhase, check_free_conditions
from .ode import PeriodicODE
from .solve import PeriodicSolution, solution_from_unknowns
from .solvers import Newton, accept, captured, run_solver
from .system import SystemInputs, discretisation, periodic_system

__all__ = ["ContinuationOptions", "Branch", "continuation", "Track", "Point", "run_track", "HOPF_AMPLITUDE"]

HOPF_AMPLITUDE = 1e-2
"""A fold located where the orbit's amplitude has fallen below this fraction of the starting orbit's is the Hopf
point where the branch meets the equilibria (the orbit shrinks to a point and lambda turns back as the branch
continues through zero amplitude onto its own phase-shifted copy); the branch ends there with status 'hopf'."""

PERIOD_RESCALE = 2.0
"""The period scale of an autonomous branch is reset to the current period when the two differ by this factor."""

HOMOCLINIC_SLOWDOWN = 1e-3
"""An orbit whose slowest point moves at less than this fraction of its fastest speed is near an equilibrium."""


@dataclass(frozen=True)
class ContinuationOptions:
    """Step-size control, corrector and location settings (module docstring).

    Steps are arclengths in the metric of :mod:`flycas.periodic.system` (scaled parameters, RMS of the scaled
    orbit): 0.05 moves a parameter by at most 5 % of its scale.

    Parameters
    ----------
    step, min_step, max_step : float
        Initial, smallest and largest step.
    max_newton_iter : int
        Corrector iteration limit (a step needing more is rejected; an iteration of the chord corrector, with the
        previous point's Jacobian, counts half).
    fast_iter : int
        A step that converged within this many iterations lets the next one grow by ``grow``.
    grow, shrink : float
        Factors applied to the step after a fast step and after a rejected one.
    max_angle_deg : float
        Largest angle between successive tangents of an accepted step, in degrees.
    newton_tol : float
        The acceptance tolerance of every point: the measured infinity norm of the scaled residual.
    locate_tol : float
        Brent's tolerance in the arclength sigma when locating bifurcations and landing on values.
    detect : tuple of str
        The bifurcation kinds to detect (any of 'fold', 'period_doubling', 'neimark_sacker', 'branch_point').
    homoclinic_period_ratio : float
        An autonomous branch ends with status 'homoclinic' when its period exceeds this many times the smallest
        period met on it while the orbit's slowest point nearly stops (module docstring).
    """

    step: float = 0.05
    min_step: float = 1e-6
    max_step: float = 0.5
    max_newton_iter: int = 8
    fast_iter: int = 3
    grow: float = 1.5
    shrink: float = 0.5
    max_angle_deg: float = 20.0
    newton_tol: float = 1e-11
    locate_tol: float = 1e-11
    detect: tuple[str, ...] = bf.KINDS
    homoclinic_period_ratio: float = 1e3

    def __post_init__(self) -> None:
        def positive(name, hi=math.inf):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v <= hi):
                raise FlycasError(f"ContinuationOptions.{name} = {v!r}: expected a number in (0, {hi:g}]")

        for name in ("step", "min_step", "max_step", "newton_tol", "locate_tol"):
            positive(name)
        positive("max_angle_deg", 90.0)
        positive("shrink", 0.99)
        positive("homoclinic_period_ratio")
        if self.homoclinic_period_ratio <= 1:
            raise FlycasError(f"ContinuationOptions.homoclinic_period_ratio = {self.homoclinic_period_ratio!r}: "
                              "expected a number > 1")
        if not (self.min_step <= self.step <= self.max_step):
            raise FlycasError(f"ContinuationOptions: expected min_step <= step <= max_step, got {self.min_step:g}, "
                              f"{self.step:g}, {self.max_step:g}")
        if isinstance(self.grow, bool) or not isinstance(self.grow, (int, float)) or not 1.0 <= self.grow <= 10.0:
            raise FlycasError(f"ContinuationOptions.grow = {self.grow!r}: expected a number in [1, 10]")
        for name in ("max_newton_iter", "fast_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 1000:
                raise FlycasError(f"ContinuationOptions.{name} = {v!r}: expected an integer in [1, 1000]")
        detect = tuple(self.detect)
        for kind in detect:
            if kind not in bf.KINDS:
                raise FlycasError(f"ContinuationOptions.detect: {kind!r} is not one of {', '.join(bf.KINDS)}")
        object.__setattr__(self, "detect", detect)


@dataclass
class Point:
    """One point of a track: the unknowns u, the unit tangent t (y-space), the system's inputs there (the phase
    references, the mesh), the orbit, the test-function values, the step that reached it, and the factorised
    Jacobian there (``at``, this process only)."""

    u: np.ndarray
    t: np.ndarray
    inputs: SystemInputs
    solution: PeriodicSolution
    tests: dict
    sigma: float = 0.0
    iterations: int = 0
    at: Any = field(default=None, repr=False)

    @property
    def ref(self):
        return self.inputs.ref

    @property
    def qref(self):
        return self.inputs.qref

    @property
    def mesh(self):
        return self.inputs.mesh


class Track:
    """One system being continued (internal to the continuation modules).

    base : the ODE whose orbits the points are;  system : the PeriodicSystem with the hyperplane row (of ``base``
    or of its extension);  p_fixed : the parameter vector of the system's ODE;  targets : of the conditions;
    T_scale : period scale;  labels : names (in ``system.ode``) of the free parameters, in order;  mesh : the
    starting mesh
    """

    def __init__(self, base: PeriodicODE, system, transcription, backend: str, p_fixed, targets, T_scale: float,
                 options: ContinuationOptions, labels: Sequence[str], conditions: Mapping[str, float], mesh=None):
        self.base, self.system, self.tr, self.backend = base, system, transcription, backend
        self.p_fixed = np.asarray(p_fixed, dtype=float)
        self.targets = np.asarray(targets, dtype=float)
        self.T_scale = float(T_scale)
        self.options = options
        self.labels = tuple(labels)
        self.conditions = dict(conditions)
        self.base_disc = discretisation(base, transcription.structural(), backend)
        self.mesh = (discretisation(base, transcription, backend).mesh if mesh is None
                     else np.asarray(mesh, dtype=float))
        self.solver = Newton(float(options.newton_tol), int(options.max_newton_iter))
        self.chord_solver = Newton(float(options.newton_tol), 2 * int(options.max_newton_iter))
        self.trimmed = bool(len(self.targets))
        self.base_free = tuple(labels[len(labels) - len(self.targets):]) if len(self.targets) else ()
        self.adapt = bool(getattr(transcription, "adapt", False))
        self.rejected_by_counts = 0
        self.notes: list[str] = []

    # --- values of a point -----------------------------------------------------------------------------------
    def params(self, u) -> np.ndarray:
        _, _, z = self.system.split(u)
        p = self.p_fixed.copy()
        p[list(self.system.free_idx)] = z
        return p

    def free_values(self, u) -> np.ndarray:
        return self.system.split(u)[2]

    def period(self, u) -> float:
        _, Ts, _ = self.system.split(u)
        return float(Ts * self.T_scale) if self.system.autonomous else self.system.ode.period_of(self.params(u))

    def inputs_at(self, u, mesh, border, pred) -> SystemInputs:
        """The inputs of a corrector from the point u (its phase references) with the hyperplane (border, pred)."""
        sys_ = self.system
        w = sys_.split(u)[0]
        p = self.params(u)[: self.base.n_p]
        ref = sys_.phase_reference(w, p, self.period(u), mesh, self.base_disc)
        return sys_.inputs(self.p_fixed, self.targets, ref, sys_.eigen_reference(w), self.T_scale, border, pred, mesh)

    # --- steps -------------------------------------------------------------------------------------------------
    def correct(self, y_pred, inputs: SystemInputs, previous_at=None, polish: bool = False):
        """Newton from y_pred on the system with the hyperplane of ``inputs``; (u, at, iterations) accepted by the
        acceptance rule, or None.  ``polish``: one more Newton step with the solution's own Jacobian, kept if it is
        accepted too -- a landing's hyperplane row z_k = value is linear, so after that step it holds to
        round-off (a chord iteration, whose Jacobian carries the previous point's border, leaves it at the
        tolerance)."""
        sys_ = self.system
        try:
            u0 = sys_.from_y(y_pred, inputs)
        except RuntimeError:
            return None
        jnz = None if previous_at is None else previous_at.jacobian_nz(sys_)
        run = run_solver(sys_, self.chord_solver if jnz is not None else self.solver, u0, inputs, jnz)
        if not run.solver_success or not np.all(np.isfinite(run.u)):
            return None
        # the step control counts Newton iterations; a chord iteration (with the previous point's Jacobian)
        # contracts about as much as half a Newton step near the solution, so it counts half
        its = max(run.iterations, 0)
        effective = int(math.ceil(its / 2)) if run.jacobian == "previous" else its
        if effective > self.options.max_newton_iter:
            return None
        with captured("continuation"):
            at = session.at_solution(sys_, run.u, inputs, np.zeros(sys_.ode.n_p))
        u = run.u
        if at is not None and not accept(at.residual, self.options.newton_tol) and at.lu is not None:
            u2 = u - at.lu.solve(at.F)
            at2 = session.at_solution(sys_, u2, inputs, np.zeros(sys_.ode.n_p))
            if at2 is not None and at2.residual < at.residual:
                u, at = u2, at2
        if at is None or at.lu is None or not accept(at.residual, self.options.newton_tol):
            return None
        if polish:
            u2 = u - at.lu.solve(at.F)
            at2 = session.at_solution(sys_, u2, inputs, np.zeros(sys_.ode.n_p))
            if at2 is not None and at2.lu is not None and accept(at2.residual, self.options.newton_tol):
                u, at = u2, at2
        return u, at, effective

    def tangent(self, at) -> np.ndarray:
        """The unit tangent from the factorised Jacobian at a point: Keller's bordered solve (module docstring)."""
        sys_ = self.system
        rhs = np.zeros(sys_.nu)
        rhs[sys_.arclength_row] = 1.0
        v = at.lu.solve(rhs)
        t = v[sys_.y_index]
        n = math.sqrt(float(np.sum(sys_.weights * t * t)))
        if not (np.all(np.isfinite(t)) and n > 0):
            raise np.linalg.LinAlgError("singular bordered Jacobian")
        return t / n

    def solution(self, u, at, inputs, iterations: int) -> PeriodicSolution:
        sys_ = self.system
        w = sys_.split(u)[0]
        factors = None
        if sys_.extension is None:
            factors = sys_.disc.with_mesh(inputs.mesh).floquet_factors(at.J[: sys_.nw, : sys_.nw])
        else:
            w = sys_.orbit_w(w)
        p = self.params(u)[: self.base.n_p]
        T = self.period(u) if sys_.autonomous else None
        # the parameters held by conditions (the continued one is not free at a point of the branch)
        free = tuple(n for n in self.labels[1:] if n in self.base.param_names and n in self.base_free)
        means = (dict(zip(self.base.average_names, at.means[: self.base.nq])) if self.base.nq and factors is not None
                 else None)
        tr = self.tr.with_mesh(inputs.mesh)
        sol = solution_from_unknowns(self.base, tr, w, p, T, backend=self.backend, solver=self.solver,
                                     converged=True, status="continuation", iterations=iterations,
                                     residual=at.residual, free=free, conditions=self.conditions, factors=factors,
                                     averages=means, mesh=inputs.mesh, tol=self.options.newton_tol)
        sol.phase = IntegralPhase() if self.base.autonomous_kind else None
        sol._estimate_wanted = sol.success  # the estimate at fixed parameters, computed when first read
        return sol

    def amplitude(self, u) -> float:
        """The orbit's RMS deviation from its mean over the transcription's points, in scaled states."""
        X = self.system.states(self.system.split(u)[0])[:, : self.system.n_x]
        return float(np.sqrt(np.mean((X - X.mean(axis=0)) ** 2)))

    def fold_component(self, t) -> float:
        """The first free parameter's component of a tangent (the fold test function)."""
        return float(t[self.system.nw + self.system.nT])

    def point(self, u, at, inputs, iterations, sigma, orient=None, border=None) -> Point:
        """The point at u from the factorised Jacobian ``at`` (evaluated with the hyperplane row ``border``,
        default ``inputs.tangent``); its tangent oriented along ``orient`` if given.  The branch-point test is the
        bordered determinant times sign(border . t): det [G_y; b^T] is linear in b and vanishes where b . t = 0, so
        this is the sign of det [G_y; t^T], independent of the bordering (events module)."""
        t = self.tangent(at)
        if orient is not None and float(np.sum(self.system.weights * orient * t)) < 0:
            t = -t
        sol = self.solution(u, at, inputs, iterations)
        b = inputs.tangent if border is None else border
        bp = ev.bordered_determinant(at.lu) * (1.0 if float(np.dot(b, t)) >= 0 else -1.0)
        tests = bf.indicators(sol, self.fold_component(t), bp)
        tests[bf.NEIMARK_SACKER + "_pair"] = bf.ns_test(sol)
        return Point(u, t, inputs, sol, tests, sigma, iterations, at)

    def step(self, a: Point, sigma: float):
        """The point at distance sigma along a's predictor, or None if the corrector fails."""
        sys_ = self.system
        y_pred = sys_.y_of(a.u) + sigma * a.t
        border = sys_.weights * a.t
        inputs = a.inputs.replace(tangent=border, predictor=y_pred)
        got = self.correct(y_pred, inputs, a.at)
        if got is None:
            return None
        u, at, it = got
        try:
            b = self.point(u, at, self.inputs_at(u, a.mesh, border, y_pred), it, sigma)
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            return None
        # the point's own inputs carry its phase reference for the next step; the Jacobian was at a's reference
        return b

    def snap(self, pt: Point, k: int, value: float) -> Point:
        """The point of the branch near ``pt`` where free parameter k equals ``value`` exactly: re-solved on the
        hyperplane z_k = value (``pt`` itself if that fails)."""
        sys_ = self.system
        j = sys_.nw + sys_.nT + k
        y = sys_.y_of(pt.u)
        y[j] = value / sys_.zscale[k]
        border = np.zeros(sys_.ny)
        border[j] = 1.0
        got = self.correct(y, pt.inputs.replace(tangent=border, predictor=y), pt.at, polish=True)
        if got is None:
            return pt
        u, at, it = got
        try:
            return self.point(u, at, self.inputs_at(u, pt.mesh, border, y), it, pt.sigma, orient=pt.t)
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            return pt

    def rescaled(self, pt: Point) -> Point:
        """``pt`` with the period scale set to its own period when the period has changed by more than a factor
        :data:`PERIOD_RESCALE` since the scale was set: the scaled period T / T_scale stays O(1), so that the
        arclength measures the period's *relative* change -- a branch approaching a homoclinic orbit, whose period
        grows without bound, then advances geometrically in the period instead of linearly."""
        sys_ = self.system
        if not sys_.autonomous:
            return pt
        T = float(pt.solution.period)
        ratio = T / self.T_scale
        if 1.0 / PERIOD_RESCALE <= ratio <= PERIOD_RESCALE:
            return pt
        u = np.asarray(pt.u, dtype=float).copy()
        T_idx = sys_.nw + np.arange(sys_.N) * sys_.ng
        u[T_idx] /= ratio
        t = np.asarray(pt.t, dtype=float).copy()
        t[sys_.nw] /= ratio
        t /= math.sqrt(float(np.sum(sys_.weights * t * t)))
        self.T_scale = T
        inputs = pt.inputs.replace(T_scale=T)
        # the Jacobian's period columns scale by the same positive factor: no sign of any test changes, but the
        # factorisation no longer matches the unknowns (the next corrector evaluates its own Jacobian)
        return Point(u, t, inputs, pt.solution, pt.tests, pt.sigma, pt.iterations, None)

    def remeshed(self, pt: Point) -> Point:
        """``pt`` carried onto the equidistributing mesh of its orbit (adaptive collocation), re-solved there on
        the hyperplane through it normal to its tangent; ``pt`` itself when the mesh is equidistributed already or
        the re-solve fails."""
        from .mesh import EQUIDISTRIBUTION, adapted_mesh

        sys_ = self.system
        disc = sys_.disc.with_mesh(pt.mesh)
        w = sys_.split(pt.u)[0]
        mesh, quality = adapted_mesh(disc, w)
        if quality <= EQUIDISTRIBUTION:
            return pt
        new = sys_.disc.with_mesh(mesh)
        p = self.params(pt.u)
        T = self.period(pt.u)
        sc = sys_.ode.state_scale
        move = lambda v: (disc.evaluate(v, p, T, new.point_tau) / sc).ravel()  # noqa: E731 -- linear in w
        y = np.r_[move(w), sys_.y_of(pt.u)[sys_.nw:]]
        t = np.r_[move(pt.t[: sys_.nw]), pt.t[sys_.nw:]]
        t /= math.sqrt(float(np.sum(sys_.weights * t * t)))
        u = sys_.from_y(y, self.inputs_at(sys_.from_y(y, pt.inputs.replace(mesh=mesh)), mesh,
                                          sys_.weights * t, y))
        inputs = self.inputs_at(u, mesh, sys_.weights * t, y)
        got = self.correct(y, inputs)
        if got is None:
            return pt
        u, at, it = got
        try:
            return self.point(u, at, self.inputs_at(u, mesh, sys_.weights * t, y), it, pt.sigma, orient=pt.t)
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            return pt


# --- the result ----------------------------------------------------------------------------------------------------
@dataclass
class Branch:
    """A continued branch of periodic orbits (or a curve of bifurcations), ``OptimizeResult``-like, plain data.

    Attributes
    ----------
    success : the branch ended as requested (at ``stop``, a bound, after ``max_steps``, at a Hopf point or a
        homoclinic orbit), not by a failure
    status : 'stop', 'bounds', 'max_steps', 'hopf' (the orbit shrank to an equilibrium), 'homoclinic' (the period
        grew without bound), or 'failed';  message (it says how many events could not be located)
    parameters : the continued parameter(s) (one name; two for a curve of bifurcations)
    points : the PeriodicSolution at every point (each with .params, .period, .multipliers)
    arclength : (n,) cumulative arclength of the points
    bifurcations : the detected Bifurcation records in the order met (``status`` 'located' or 'unlocated')
    user_points : [{'parameter', 'value', 'index', 'solution', 'theta'}] points landed on at requested parameter
        values (theta: the critical multiplier's argument on a curve, else None)
    kind : None for a branch of orbits; the bifurcation kind of a curve
    theta : (n,) arg of the critical multiplier along a curve (None for a branch)
    rejected : steps rejected by the step control (``rejected_by_counts`` of them because the bifurcation counts
        and test functions disagreed);  wall_time_s
    end : {'parameter', 'value', 'status', 'bracket'}: where and how the branch ended, in the ODE's parameter
        names and units ('bracket' (lo, hi) when the end is only bracketed, as at a Hopf point without a locator)
    homoclinic : for status 'homoclinic': {'period', 'parameter', 'value', 'slowest_point', 'slowest_speed',
        'equilibrium', 'distance'} -- the orbit's slowest point and its speed relative to the fastest, the
        equilibrium it approaches (None when there is none: the ghost of a saddle-node on an invariant circle) and
        the orbit's distance to it in scaled states; else None
    notes : stability changes that are no bifurcations of the branch, and other remarks
    ode : the ODE of the points (for a period-doubled branch of a forced ODE: the ODE with twice the period)
    """

    success: bool
    status: str
    message: str
    parameters: tuple[str, ...]
    points: list
    arclength: np.ndarray
    bifurcations: list
    user_points: list
    ode: Any = field(repr=False)
    kind: str | None = None
    theta: np.ndarray | None = None
    rejected: int = 0
    wall_time_s: float = 0.0
    end: dict | None = None
    homoclinic: dict | None = None
    notes: list = field(default_factory=list)
    rejected_by_counts: int = 0

    @property
    def parameter(self) -> str:
        """The continued parameter (the first one of a curve)."""
        return self.parameters[0]

    @property
    def unlocated(self) -> list:
        """The bifurcations that were detected but could not be located."""
        return [b for b in self.bifurcations if not b.located]

    def values(self, name: str) -> np.ndarray:
        """A parameter's values along the branch."""
        return np.array([p.params[name] for p in self.points])

    @property
    def periods(self) -> np.ndarray:
        return np.array([p.period for p in self.points])

    @property
    def curve(self) -> list[dict[str, float]]:
        """The continued parameters at every point, as {name: value} dicts."""
        return [{k: float(p.params[k]) for k in self.parameters} for p in self.points]

    def __len__(self) -> int:
        return len(self.points)

    def to_dict(self) -> dict:
        """JSON-ready dictionary (points by their ``to_dict``)."""
        from .solve import to_jsonable

        return to_jsonable({
            "success": bool(self.success), "status": self.status, "message": self.message,
            "parameters": list(self.parameters), "points": [p.to_dict() for p in self.points],
            "arclength": list(self.arclength), "bifurcations": [b.to_dict() for b in self.bifurcations],
            "user_points": [{k: (v.to_dict() if k == "solution" else v) for k, v in d.items()}
                            for d in self.user_points],
            "kind": self.kind, "theta": None if self.theta is None else list(self.theta),
            "rejected": int(self.rejected), "rejected_by_counts": int(self.rejected_by_counts),
            "wall_time_s": float(self.wall_time_s), "end": self.end, "homoclinic": self.homoclinic,
            "notes": list(self.notes)})

    @classmethod
    def from_dict(cls, d: Mapping, ode: PeriodicODE) -> "Branch":
        """The branch of :meth:`to_dict` (for ``ode``; bifurcation records keep their solutions by index)."""
        pts = [PeriodicSolution.from_dict(p, ode) for p in d["points"]]
        bifs = []
        for b in d["bifurcations"]:
            idx = int(b["index"])
            sol = pts[min(idx, len(pts) - 1)]
            cplx = lambda v: np.array([complex(x, y) for x, y in v])  # noqa: E731
            bifs.append(bf.Bifurcation(kind=b["kind"], parameter=b["parameter"], value=b["value"],
                                       params=dict(b["params"]), period=b["period"],
                                       multipliers=cplx(b["multipliers"]), critical=cplx(b["critical"]),
                                       theta=b["theta"], test_value=b["test_value"], index=idx, solution=sol,
                                       status=b.get("status", "located"),
                                       bracket=None if b.get("bracket") is None else tuple(b["bracket"]),
                                       reason=b.get("reason", "")))
        users = [dict(u, solution=PeriodicSolution.from_dict(u["solution"], ode)) for u in d["user_points"]]
        return cls(success=bool(d["success"]), status=d["status"], message=d["message"],
                   parameters=tuple(d["parameters"]), points=pts, arclength=np.asarray(d["arclength"]),
                   bifurcations=bifs, user_points=users, ode=ode, kind=d.get("kind"),
                   theta=None if d.get("theta") is None else np.asarray(d["theta"]), rejected=d.get("rejected", 0),
                   wall_time_s=d.get("wall_time_s", 0.0), end=d.get("end"), homoclinic=d.get("homoclinic"),
                   notes=list(d.get("notes", [])), rejected_by_counts=d.get("rejected_by_counts", 0))


# --- location ----------------------------------------------------------------------------------------------------
def _land_value(track: Track, a: Point, b: Point, k: int, value: float, tol: float):
    """The point between a and b where free parameter k equals ``value``: one Newton solve on the hyperplane
    z_k = value from the predictor at the linearly interpolated arclength; Brent's method on z_k - value (as for
    the test functions) if that fails or lands outside [a, b] (near a turning point of z_k)."""
    za, zb = track.free_values(a.u)[k], track.free_values(b.u)[k]
    sys_ = track.system
    if za != zb:
        s0 = b.sigma * (value - za) / (zb - za)
        j = sys_.nw + sys_.nT + k
        y = sys_.y_of(a.u) + s0 * a.t
        y[j] = value / sys_.zscale[k]
        border = np.zeros(sys_.ny)
        border[j] = 1.0
        got = track.correct(y, a.inputs.replace(tangent=border, predictor=y), a.at, polish=True)
        if got is not None:
            u, at, it = got
            d = sys_.y_of(u) - sys_.y_of(a.u)
            s = float(np.sum(sys_.weights * a.t * d))  # the arclength coordinate along a's tangent
            if -tol <= s <= b.sigma + tol and math.sqrt(float(np.sum(sys_.weights * d * d))) <= 2 * b.sigma + tol:
                try:
                    return track.point(u, at, track.inputs_at(u, a.mesh, sys_.weights * a.t, y), it, s, orient=a.t,
                                       border=border)
                except (np.linalg.LinAlgError, RuntimeError, ValueError):
                    pass
    return _land(track, a, b, lambda q: track.free_values(q.u)[k] - value, tol, (k, value))[0]


def _land(track: Track, a: Point, b: Point, psi: Callable[[Point], float], tol: float, value=None):
    """Brent's method on psi(point at sigma) for sigma in [0, b.sigma], the orbit re-solved at every trial
    (module docstring).  Returns (the located Point, None) or (None, the reason).  ``value`` = (k, v): psi is
    z_k - v, and the located point is snapped onto z_k = v exactly."""
    from scipy.optimize import brentq

    cache = {0.0: a, float(b.sigma): b}

    def f(s):
        s = float(s)
        if s not in cache:
            pt = track.step(a, s)
            if pt is None:
                raise RuntimeError(f"the corrector failed at sigma = {s:.3e}")
            cache[s] = pt
        v = psi(cache[s])
        if not np.isfinite(v):
            raise RuntimeError(f"the test function is not defined at sigma = {s:.3e}")
        return v

    try:
        fa, fb = f(0.0), f(b.sigma)
    except RuntimeError as err:
        return None, str(err)
    if fa == 0:
        return a, None
    if fb == 0:
        return (b if value is None else track.snap(b, *value)), None
    if fa * fb > 0:
        return None, "the test function has the same sign at both ends"
    try:
        s = brentq(f, 0.0, float(b.sigma), xtol=tol, rtol=4 * np.finfo(float).eps, maxiter=200)
    except (RuntimeError, ValueError) as err:
        return None, str(err)
    if s not in cache:
        f(s)
    return (cache[s] if value is None else track.snap(cache[s], *value)), None


def _psi(kind: str):
    if kind == bf.NEIMARK_SACKER:
        return lambda q: q.tests[bf.NEIMARK_SACKER + "_pair"]
    return lambda q: q.tests[kind]


def _bifurcation(kind: str, track: Track, pt: Point, index: int, name: str) -> bf.Bifurcation:
    crit, theta = bf.critical_multipliers(kind, pt.solution)
    return bf.Bifurcation(kind=kind, parameter=name, value=float(pt.solution.params[name]),
                          params=dict(pt.solution.params), period=float(pt.solution.period),
                          multipliers=pt.solution.multipliers, critical=crit, theta=theta,
                          test_value=float(_psi(kind)(pt)), index=index, solution=pt.solution, tangent=pt.t,
                          period_scale=track.T_scale)


def _unlocated(kind: str, track: Track, a: Point, b: Point, index: int, name: str, reason: str) -> bf.Bifurcation:
    va, vb = float(a.solution.params[name]), float(b.solution.params[name])
    crit, theta = bf.critical_multipliers(kind, b.solution)
    return bf.Bifurcation(kind=kind, parameter=name, value=0.5 * (va + vb), params=dict(b.solution.params),
                          period=float(b.solution.period), multipliers=b.solution.multipliers, critical=crit,
                          theta=theta, test_value=float("nan"), index=index, solution=b.solution, tangent=b.t,
                          period_scale=track.T_scale, status="unlocated", bracket=(va, vb), reason=reason)


# --- ends: Hopf points and homoclinic orbits --------------------------------------------------------------------
def _homoclinic(track: Track, pt: Point, T_min: float) -> dict | None:
    """The homoclinic end (module docstring) at ``pt``, or None: the period is above the ratio times the smallest
    met, and the orbit's slowest point nearly stops -- near an equilibrium, found by Newton from that point, or near
    the ghost of one that does not exist yet (a saddle-node on an invariant circle)."""
    if not track.base.autonomous_kind or track.system.extension is not None:
        return None
    sol = pt.solution
    if not sol.period > track.options.homoclinic_period_ratio * T_min:
        return None
    ode = track.base
    X = sol.evaluate(np.arange(1024) / 1024)
    f = ode.phase_rhs("vm")
    pv = sol.param_vector
    sc = ode.state_scale
    V = np.linalg.norm(np.asarray(f.map(len(X))(X.T, np.zeros((1, len(X))), np.tile(pv.reshape(-1, 1), (1, len(X))),
                                                  np.ones((1, len(X))))[0]).T / sc, axis=1)
    if not V.max() > 0 or V.min() > HOMOCLINIC_SLOWDOWN * V.max():
        return None
    k = int(np.argmin(V))
    out = {"period": float(sol.period), "parameter": track.labels[0], "value": float(sol.params[track.labels[0]]),
           "slowest_point": [float(v) for v in X[k]], "slowest_speed": float(V[k] / V.max()),
           "equilibrium": None, "distance": None}
    try:
        import casadi as ca

        xs = ca.SX.sym("x", ode.ns)
        g = ca.Function("g", [xs], [ode.f(xs, pv)])
        root = ca.rootfinder("eq", "newton", g, {"abstol": 1e-13, "max_iter": 50, "error_on_fail": False})
        with captured("homoclinic equilibrium"):
            xq = np.asarray(root(X[k])).ravel()
        if np.all(np.isfinite(xq)) and np.max(np.abs(np.asarray(g(xq)).ravel() / sc)) < 1e-10:
            out["equilibrium"] = [float(v) for v in xq]
            out["distance"] = float(np.min(np.linalg.norm((X - xq) / sc, axis=1)))
    except RuntimeError:
        pass
    return out


# --- the loop -----------------------------------------------------------------------------------------------------
def run_track(track: Track, start: Point, names: Sequence[str], max_steps: int, stop=None, bounds=None,
              user_values=None, detect: Sequence[str] = (), callback=None) -> dict:
    """Continue ``track`` from ``start`` (module docstring).

    names : the display names of the free parameters (z order); stop : (k, value) on free parameter k;
    bounds : {k: (lo, hi)};  user_values : {k: [values]};  detect : bifurcation kinds;  callback(point) per step.
    Returns {'points', 'bifurcations', 'user_points', 'status', 'message', 'rejected', 'end', 'homoclinic'}.
    """
    opts = track.options
    bounds = dict(bounds or {})
    user_values = {k: list(v) for k, v in (user_values or {}).items()}
    cos_max = math.cos(math.radians(opts.max_angle_deg))
    pts, bifs, users = [start], [], []
    amp0 = track.amplitude(start.u)
    T_min = start.solution.period
    ds, rejected = opts.step, 0
    status, message = "max_steps", f"stopped after max_steps = {max_steps} steps"
    end_info, homoclinic = None, None
    W = track.system.weights
    while len(pts) - 1 < max_steps:
        a = pts[-1]
        b = track.step(a, ds)
        if b is not None and float(np.sum(W * a.t * b.t)) < cos_max:
            b = None  # the tangent turned too far: the step may have jumped to another branch
        cls = None
        if b is not None and b.iterations <= opts.max_newton_iter and detect:
            cls = ev.classify(a.tests, b.tests, a.solution.nontrivial_multipliers, b.solution.nontrivial_multipliers,
                              track.trimmed)
            if not cls.consistent and ds > opts.min_step * (1 + 1e-12):
                track.rejected_by_counts += 1
                b = None
        if b is None or b.iterations > opts.max_newton_iter:
            rejected += 1
            if ds <= opts.min_step * (1 + 1e-12):
                status = "failed"
                message = (f"the corrector failed at the minimum step {opts.min_step:g} after {len(pts) - 1} "
                           f"steps (last point: {_describe(names, track.free_values(a.u))})")
                break
            ds = max(ds * opts.shrink, opts.min_step)
            continue
        za, zb = track.free_values(a.u), track.free_values(b.u)
        events = []  # (sigma, what, payload, point)
        found = [] if cls is None else cls.events
        if cls is not None and not cls.consistent:  # at the smallest step: keep what the counts say, unlocated
            for c in cls.crossings:
                kind = {"+1": bf.FOLD, "-1": bf.PERIOD_DOUBLING, "complex": bf.NEIMARK_SACKER}.get(c.kind)
                if kind in detect:
                    bifs.append(_unlocated(kind, track, a, b, len(pts) - 1, names[0],
                                           f"ambiguous at the smallest step: {cls.reason}"))
        if cls is not None:
            for note in cls.notes:
                track.notes.append(f"between {names[0]} = {za[0]:.8g} and {zb[0]:.8g}: {note}")
        for kind in found:
            if kind not in detect and not (kind == bf.FOLD and track.system.autonomous):
                continue
            pt, why = _land(track, a, b, _psi(kind), opts.locate_tol)
            if pt is not None:
                events.append((pt.sigma, "bifurcation", kind, pt))
            elif kind in detect:
                events.append((b.sigma, "unlocated", (kind, why), b))
        for k, vals in user_values.items():
            for v in vals:
                if (za[k] - v) * (zb[k] - v) < 0 or (zb[k] == v and za[k] != v):
                    pt = _land_value(track, a, b, k, v, opts.locate_tol)
                    if pt is not None:
                        events.append((pt.sigma, "user", (k, v), pt))
        ends = []
        if stop is not None:
            k, v = stop
            if (za[k] - v) * (zb[k] - v) <= 0 and za[k] != v:
                ends.append((k, v, "stop", f"reached {names[k]} = {v:.10g}"))
        for k, (lo, hi) in bounds.items():
            for v in (lo, hi):
                if (za[k] - v) * (zb[k] - v) <= 0 and za[k] != v:
                    ends.append((k, v, "bounds", f"reached the bound {names[k]} = {v:.10g}"))
        end = None
        for k, v, st, msg in ends:
            pt = _land_value(track, a, b, k, v, opts.locate_tol)
            if pt is not None and (end is None or pt.sigma < end[0].sigma):
                end = (pt, st, msg, {"parameter": names[k], "value": float(v), "status": st})
        if ends and end is None:
            status, message = "failed", f"could not land on {ends[0][3].split(' ', 1)[1]}"
            break
        for sigma, what, payload, pt in sorted(events, key=lambda e: e[0]):
            if what == "bifurcation" and payload == bf.FOLD and track.system.autonomous and \
                    track.system.extension is None and track.amplitude(pt.u) < HOPF_AMPLITUDE * amp0 and \
                    (end is None or sigma < end[0].sigma):
                # lambda turns back where the orbit shrinks to an equilibrium: a Hopf point, not a fold of cycles
                end = _hopf_end(track, a, b, pt, names, amp0)
        limit = end[0].sigma if end is not None else math.inf
        for sigma, what, payload, pt in sorted(events, key=lambda e: e[0]):
            if sigma > limit or (end is not None and pt is end[0]):
                continue
            if what == "bifurcation":
                if payload in detect:
                    bifs.append(_bifurcation(payload, track, pt, len(pts) - 1, names[0]))
            elif what == "unlocated":
                kind, why = payload
                bifs.append(_unlocated(kind, track, a, b, len(pts) - 1, names[0], why or "the location failed"))
            else:
                k, v = payload
                users.append({"parameter": names[k], "value": float(v), "index": len(pts) - 1, "point": pt})
        if end is not None:
            pts.append(end[0])
            status, message, end_info = end[1], end[2], end[3]
            if callback is not None:
                callback(end[0])
            break
        if track.adapt:
            b = track.remeshed(b)
        b = track.rescaled(b)
        pts.append(b)
        if callback is not None:
            callback(b)
        T_min = min(T_min, b.solution.period) if track.system.autonomous else T_min
        hc = _homoclinic(track, b, T_min)
        if hc is not None:
            homoclinic = hc
            status = "homoclinic"
            near = (f"approached the equilibrium {np.array2string(np.array(hc['equilibrium']), precision=6)} "
                    f"(distance {hc['distance']:.2e} in scaled states)" if hc["equilibrium"] is not None else
                    f"nearly stopped at {np.array2string(np.array(hc['slowest_point']), precision=6)} (speed "
                    f"{hc['slowest_speed']:.1e} of its largest; no equilibrium there: the ghost of a saddle-node)")
            message = (f"the period grew to {hc['period']:.6g} ({hc['period'] / T_min:.3g} times the shortest on "
                       f"the branch) while the orbit {near}: a homoclinic orbit near {names[0]} = {hc['value']:.10g}")
            end_info = {"parameter": names[0], "value": hc["value"], "status": "homoclinic"}
            break
        if b.iterations <= opts.fast_iter:
            ds = min(ds * opts.grow, opts.max_step)
    return {"points": pts, "bifurcations": bifs, "user_points": users, "status": status, "message": message,
            "rejected": rejected, "end": end_info, "homoclinic": homoclinic}


def _hopf_end(track: Track, a: Point, b: Point, pt: Point, names, amp0: float):
    """The end of a branch at a Hopf point: located on the equilibria when a locator is available (the Hopf point
    of the equilibrium branch), else estimated by the turning point ``pt`` of lambda on the last step, where the orbit
    is smallest (within O(amplitude^2) of the Hopf point), and bracketed by the range of lambda over that step.

    The step may pass through the zero-amplitude orbit onto its mirror image, so that lambda turns back inside it:
    the range of lambda over the step is then not spanned by its two ends, and the turning point is its extremum."""
    lam_a, lam_b = float(track.free_values(a.u)[0]), float(track.free_values(b.u)[0])
    lam_t = float(track.free_values(pt.u)[0])
    lo, hi = min(lam_a, lam_b, lam_t), max(lam_a, lam_b, lam_t)
    located = _locate_hopf(track, pt)
    if located is not None:
        val = located["value"]
        msg = (f"the orbit shrank to an equilibrium: it ends at the Hopf point {names[0]} = {val:.10g} (located on "
               f"the equilibria, omega = {located['omega']:.8g})")
        info = {"parameter": names[0], "value": val, "status": "hopf", "omega": located["omega"]}
    else:
        msg = (f"the orbit shrank to an equilibrium (amplitude {track.amplitude(pt.u):.1e} of {amp0:.1e} at the "
               f"start): a Hopf point near {names[0]} = {lam_t:.8g}, not located on the equilibria (the turning "
               f"point of {names[0]} on the last step, which spans {lo:.8g} to {hi:.8g})")
        info = {"parameter": names[0], "value": lam_t, "status": "hopf", "bracket": (lo, hi)}
    return (pt, "hopf", msg, info)


def _locate_hopf(track: Track, pt: Point):
    """The Hopf point near the small orbit ``pt``, located on the equilibria (Newton on the Hopf point's defining
    system from the orbit, :func:`flycas.periodic.hopf.locate_hopf_from_orbit`), or None."""
    import importlib

    try:
        hopf = importlib.import_module("flycas.periodic.hopf")
    except ImportError:
        return None
    try:
        h = hopf.locate_hopf_from_orbit(track.base, pt.solution, track.labels[0])
    except (RuntimeError, ValueError, np.linalg.LinAlgError, FlycasError):
        return None
    if not h.success:
        return None
    return {"value": float(h.value), "omega": float(h.omega), "l1": float(h.l1), "hopf": h}


def _describe(names, z) -> str:
    return ", ".join(f"{n} = {v:.8g}" for n, v in zip(names, z))


def make_branch(result: dict, track: Track, names: Sequence[str], ode, wall: float, kind=None,
                theta_fn=None) -> Branch:
    pts = result["points"]
    s = np.concatenate([[0.0], np.cumsum([p.sigma for p in pts[1:]])])
    users = [{"parameter": d["parameter"], "value": d["value"], "index": d["index"], "solution": d["point"].solution,
              "theta": None if theta_fn is None else float(theta_fn(d["point"]))} for d in result["user_points"]]
    theta = None if theta_fn is None else np.array([theta_fn(p) for p in pts])
    status = result["status"]
    bifs = result["bifurcations"]
    n_b = sum(b.located for b in bifs)
    n_u = len(bifs) - n_b
    msg = f"{result['message']}; {len(pts)} points, {n_b} bifurcation{'s' if n_b != 1 else ''} located"
    if n_u:
        msg += f", {n_u} detected but NOT located (see branch.unlocated)"
    return Branch(success=status != "failed", status=status, message=msg, parameters=tuple(names),
                  points=[p.solution for p in pts], arclength=s, bifurcations=bifs,
                  user_points=users, ode=ode, kind=kind, theta=theta, rejected=result["rejected"],
                  wall_time_s=wall, end=result.get("end"), homoclinic=result.get("homoclinic"),
                  notes=list(track.notes), rejected_by_counts=track.rejected_by_counts)


# --- public entry point ----------------------------------------------------------------------------------------
def check_start(ode: PeriodicODE, sol) -> None:
    if not isinstance(ode, PeriodicODE):
        raise FlycasError(f"ode: expected a PeriodicODE, got {type(ode).__name__}")
    if not isinstance(sol, PeriodicSolution):
        raise FlycasError(f"sol: expected a PeriodicSolution (from solve_periodic), got {type(sol).__name__}")
    if sol.ode != ode:
        raise FlycasError("sol: a solution of a different ODE")
    if not sol.success:
        raise FlycasError(f"sol: the starting orbit did not converge ({sol.message})")


def check_steps(max_steps) -> int:
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or not 1 <= max_steps <= 10 ** 6:
        raise FlycasError(f"max_steps = {max_steps!r}: expected an integer in [1, 1000000]")
    return int(max_steps)


def check_value(name: str, value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FlycasError(f"{what} = {value!r}: expected a number (a value of {name})") from None
    if not math.isfinite(v):
        raise FlycasError(f"{what} = {value!r}: expected a finite value of {name}")
    return v


def check_bounds(name: str, bounds, start: float):
    if bounds is None:
        return None
    try:
        lo, hi = (float(b) for b in bounds)
    except (TypeError, ValueError):
        raise FlycasError(f"bounds = {bounds!r}: expected (lo, hi) for {name}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise FlycasError(f"bounds = {bounds!r}: expected finite lo < hi for {name}")
    if not lo <= start <= hi:
        raise FlycasError(f"bounds = ({lo:g}, {hi:g}): the start {name} = {start:.10g} lies outside them")
    return lo, hi


def start_point(track: Track, w, T_scaled, z, border, p_base, T, what: str, qref=None) -> Point:
    """The first point: re-solved on the hyperplane border . (y - y0) = 0 through the given unknowns, with the
    tangent bordered by ``border`` (not yet oriented)."""
    sys_ = track.system
    mesh = track.mesh
    ref = sys_.phase_reference(w, p_base, T, mesh, track.base_disc)
    qref = sys_.eigen_reference(w) if qref is None else qref
    inputs0 = sys_.inputs(track.p_fixed, track.targets, ref, qref, track.T_scale, border, np.zeros(sys_.ny), mesh)
    u = sys_.unknowns(w, T_scaled, z, inputs0)
    y0 = sys_.y_of(u)
    inputs = inputs0.replace(predictor=y0)
    got = track.correct(y0, inputs)
    if got is None:
        raise FlycasError(f"{what}: the starting point does not solve the continuation system to the tolerance "
                          f"{track.options.newton_tol:g}")
    u, at, it = got
    try:
        return track.point(u, at, track.inputs_at(u, mesh, border, y0), it, 0.0)
    except (np.linalg.LinAlgError, RuntimeError) as err:
        raise FlycasError(f"{what}: the starting point is singular ({err}); start away from a bifurcation") from None


def oriented(pt: Point, sign: float) -> Point:
    """``pt`` with its tangent reversed if ``sign`` < 0 (the fold and branch-point tests follow the tangent)."""
    if sign < 0:
        pt.t = -pt.t
        pt.tests = dict(pt.tests, fold=-pt.tests["fold"], branch_point=-pt.tests["branch_point"])
    return pt


def continuation(ode: PeriodicODE, sol: PeriodicSolution, parameter: str, stop: float | None = None,
                 max_steps: int = 100, *, bounds: tuple[float, float] | None = None, direction: int | None = None,
                 free: Sequence[str] = (), conditions: Mapping[str, float] | None = None,
                 options: ContinuationOptions | None = None,
                 user_values: Sequence[float] | None = None, callback=None) -> Branch:
    """Continue the periodic orbit ``sol`` of ``ode`` in ``parameter`` by pseudo-arclength (module docstring).

    Parameters
    ----------
    ode : PeriodicODE (autonomous or forced)
    sol : a converged PeriodicSolution of ``ode`` (from :func:`~flycas.periodic.solve_periodic`); its transcription,
        mesh and backend are used along the branch (an adaptive collocation keeps adapting its mesh)
    parameter : the name of the continued parameter
    stop : the branch ends where the parameter first reaches this value (landed on exactly); the first step
        heads towards it
    max_steps : the largest number of steps
    bounds : (lo, hi): the branch also ends where the parameter leaves this interval
    direction : +1 / -1, the sign of the parameter's first change (default: towards ``stop``, else +1)
    free, conditions : further free parameters and as many extra conditions that fix them, held along the branch
        (as in solve_periodic; e.g. a trim condition)
    options : ContinuationOptions
    user_values : parameter values at which points are landed on exactly (``branch.user_points``)
    callback : called with each new point (for progress displays)

    Returns
    -------
    Branch (``success=False`` with a message when the corrector fails at the minimum step; bad input raises
    FlycasError before any work)

    Examples
    --------
    The cycles r^2 = (1 + sqrt(1 + 4 mu)) / 2 of r' = mu r + r^3 - r^5 (in Cartesian coordinates) meet their
    unstable twins at the fold mu = -1/4:

    >>> import casadi as ca, numpy as np
    >>> from flycas.periodic import Collocation, Newton, PeriodicODE, continuation, solve_periodic
    >>> x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    >>> g = mu + (x[0]**2 + x[1]**2) - (x[0]**2 + x[1]**2)**2
    >>> f = ca.Function("hopf", [x, mu], [ca.vertcat(g * x[0] - 2 * np.pi * x[1], 2 * np.pi * x[0] + g * x[1])])
    >>> ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu"])
    >>> t = 2 * np.pi * np.arange(32) / 32
    >>> sol = solve_periodic(ode, {"mu": 0.5}, guess=np.c_[1.2 * np.cos(t), 1.2 * np.sin(t)], period=1.0,
    ...                      transcription=Collocation(20, 4), solver=Newton(), backend="vm")
    >>> branch = continuation(ode, sol, "mu", stop=-1.0, max_steps=100)
    >>> [(b.kind, round(b.value, 8), b.status) for b in branch.bifurcations], branch.status
    ([('fold', -0.25, 'located')], 'hopf')
    """
    start = time.perf_counter()
    check_start(ode, sol)
    opts = options or ContinuationOptions()
    if not isinstance(opts, ContinuationOptions):
        raise FlycasError(f"options: expected ContinuationOptions, got {type(opts).__name__}")
    max_steps = check_steps(max_steps)
    if parameter not in ode.param_names:
        import difflib

        close = difflib.get_close_matches(str(parameter), ode.param_names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FlycasError(f"parameter: unknown parameter {parameter!r}{hint} "
                          f"(parameters: {', '.join(ode.param_names)})")
    free = tuple(free or ())
    if parameter in free:
        raise FlycasError(f"free: {parameter!r} is the continued parameter")
    free_idx, cond_names, targets = check_free_conditions(ode, free, conditions)
    lam0 = float(sol.params[parameter])
    stop = None if stop is None else check_value(parameter, stop, "stop")
    bnds = check_bounds(parameter, bounds, lam0)
    if direction is not None and direction not in (1, -1):
        raise FlycasError(f"direction = {direction!r}: expected +1 or -1")
    if stop is not None and stop == lam0:
        raise FlycasError(f"stop = {stop:g}: the branch starts there")
    if direction is None:
        direction = 1 if stop is None or stop > lam0 else -1
    elif stop is not None and (stop - lam0) * direction < 0:
        raise FlycasError(f"direction = {direction:+d} leads away from stop = {stop:g} (start {lam0:g})")
    ip = ode.param_names.index(parameter)
    names = (parameter,) + free
    idx = (ip,) + tuple(free_idx)
    system = periodic_system(ode, sol.transcription, sol.backend, idx, cond_names,
                             IntegralPhase() if ode.autonomous_kind else None, arclength=True)
    T_scale = float(sol.period) if ode.autonomous_kind else 1.0
    p = sol.param_vector
    track = Track(ode, system, sol.transcription, sol.backend, p, targets, T_scale, opts, names,
                  dict(zip(cond_names, targets)), mesh=sol.mesh)
    border = np.zeros(system.ny)
    border[system.nw + system.nT] = 1.0  # natural-parameter bordering at the start: d(lambda) = 1
    pt = start_point(track, sol.w, 1.0 if ode.autonomous_kind else None, p[list(idx)], border, p, sol.period, "sol")
    pt = oriented(pt, direction * np.sign(track.fold_component(pt.t)))
    res = run_track(track, pt, names, max_steps, stop=None if stop is None else (0, stop),
                    bounds=None if bnds is None else {0: bnds},
                    user_values=None if user_values is None else {0: [check_value(parameter, v, "user_values")
                                                                        for v in user_values]},
                    detect=opts.detect, callback=callback)
    return make_branch(res, track, (parameter,), ode, time.perf_counter() - start)

