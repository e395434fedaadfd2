"""Solve a periodic BVP: :func:`solve_periodic` and its result :class:`PeriodicSolution`.

``solve_periodic(ode, params, guess, period, transcription, solver, free, conditions)`` discretises the ODE
(:class:`~flycas.periodic.shooting.MultipleShooting` or :class:`~flycas.periodic.collocation.Collocation`), assembles
the square system (:class:`~flycas.periodic.system.PeriodicSystem`), solves it (:class:`~flycas.periodic.solvers.Newton`
or :class:`~flycas.periodic.solvers.Ipopt`), applies the acceptance rule of :mod:`flycas.periodic.solvers` (the
residual measured at the solution within the requested tolerance), rejects the degenerate solutions of
:mod:`flycas.periodic.guards` (the T -> 0 solution, equilibria, k-fold covers -- these are re-solved on their minimal
period by default), and computes the Floquet multipliers from the exact interval Jacobians
(:mod:`flycas.periodic.floquet`, periodic Schur decomposition by default).  Collocation adapts its mesh by default
(:mod:`flycas.periodic.mesh`); every successful solution carries an error estimate (:mod:`flycas.periodic.accuracy`).

A failed solve is a result (``success=False`` with a status naming the cause, the residual and a message), never an
exception; only invalid input raises :class:`~flycas.errors.FlycasError`, before any work is done.  Results are plain
data: picklable, with ``to_dict``/``from_dict``; the factorised Jacobian a warm start reuses lives in the solver
session (:mod:`flycas.periodic.session`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import FlycasError
from . import floquet, guards, session
from .collocation import Collocation
from .conditions import PERIOD, IntegralPhase, PoincarePhase, check_free_conditions, phase_from
from .ode import PeriodicODE
from .shooting import MultipleShooting
from .solvers import RESIDUAL_TOL, Ipopt, Newton, accept, captured, run_solver, solver_from
from .system import SystemInputs, discretisation, periodic_system
from .mesh import EQUIDISTRIBUTION, MAX_REMESH, adapted_mesh
from .settle import Settled
from .tangent import BranchTangent

__all__ = ["PeriodicSolution", "solve_periodic", "solution_from_unknowns", "transcription_from", "RESIDUAL_TOL",
           "MINIMAL_PERIOD", "STARTS", "to_jsonable"]

STARTS = ("guess", "simulate")
"""Where :func:`solve_periodic` starts: from the guess (default), or from the last period of a simulation from the
guess's initial state (:mod:`flycas.periodic.settle`: for attracting orbits no guess reaches)."""

MINIMAL_PERIOD = ("resolve", "reject")
"""What :func:`solve_periodic` does with a k-fold cover of an orbit: re-solve it on its minimal period T/k
(default), or reject it (``success=False``, status 'multiple_cover')."""


def transcription_from(obj):
    """A transcription object from None (MultipleShooting()), 'shooting', 'collocation', an instance, or the dict
    of its ``describe()`` (as stored in result files)."""
    if obj is None or obj == "shooting":
        return MultipleShooting()
    if obj == "collocation":
        return Collocation()
    if isinstance(obj, (MultipleShooting, Collocation)):
        return obj
    if isinstance(obj, Mapping) and obj.get("type") in ("MultipleShooting", "Collocation"):
        kw = {k: (tuple(v) if k == "mesh" and v is not None else v) for k, v in obj.items() if k != "type"}
        try:
            return (MultipleShooting if obj["type"] == "MultipleShooting" else Collocation)(**kw)
        except TypeError as err:
            raise FlycasError(f"transcription {dict(obj)!r}: {err}") from None
    raise FlycasError(f"transcription {obj!r}: expected MultipleShooting(...) or Collocation(...)")


@dataclass
class PeriodicSolution:
    """A periodic orbit of a :class:`~flycas.periodic.ode.PeriodicODE` and its stability (``OptimizeResult``-like,
    plain data: picklable, ``to_dict``/``from_dict``).

    Attributes
    ----------
    success : bool
        Accepted: the solver converged, the measured residual is within the requested tolerance, the solution is
        not degenerate (:mod:`flycas.periodic.guards`), everything is finite, free parameters are inside their
        bounds, the multipliers could be computed and (collocation with a tolerance) the error estimate is within it.
    status, message : the cause of a failure ('period_collapsed', 'equilibrium', 'multiple_cover',
        'residual_above_tol', 'max_iter', 'accuracy_not_reached', or the solver's own status) or, on success, the
        solver's status; and a human-readable summary
    period : float, the period T (solved for autonomous ODEs)
    x0 : (ns,) the orbit's state at phase 0
    multipliers : (ns,) complex Floquet multipliers sorted by decreasing modulus, the trivial one included (of an
        autonomous orbit computed with the trivial one deflated: :func:`flycas.periodic.floquet.autonomous_multipliers`)
    log_abs_multipliers : (ns,) log |mu| in the same order, exact where mu underflows (planar orbits), or None
    trivial_index : int or None, the index of the trivial multiplier 1 (autonomous only)
    eigenvectors : (ns, ns) right eigenvectors of the monodromy matrix (columns, matched to ``multipliers``)
    monodromy : (ns, ns) the monodromy matrix (explicit product; see :mod:`flycas.periodic.floquet` on accuracy)
    factors : list of (ns, ns) interval Jacobians [J_0 ... J_{N-1}] whose periodic product is the monodromy
    residual : infinity norm of the scaled residual of the whole system at the solution, measured
    tol : the tolerance the residual was accepted against
    solver_success, solver_status : what the solver itself reported (recorded, not trusted)
    params : {name: value} every parameter, free ones as solved
    averages : {name: value} the period means of the ODE's averages
    free, conditions : what was free and what fixed it
    iterations, solve_time_s : solver iterations and wall time of the solve (without the multipliers)
    transcription, solver, backend, floquet_method : what was used (``transcription.mesh`` the mesh solved on)
    mesh : (N + 1,) the interval boundaries the orbit was solved on
    ode : the ODE;  w : the transcription's unknowns
    unknowns, inputs, phase : the square system's unknowns and inputs at the solution and the phase condition
        (what the error estimate and warm starts rebuild the system from)
    error_estimate : dict of the estimated discretisation errors (:func:`flycas.periodic.accuracy.estimate`):
        'period', 'multipliers', 'states', 'averages', 'params', with the method; computed on first access unless
        the solve computed it (never None for a successful solve, unless the estimate itself failed: then it says so)
    evaluations : what the solve did: 'solver' (the plugin: 'newton', 'kinsol' or 'ipopt'), 'solver_iterations',
        'start' ('cold', 'guess' or 'predictor': the tangent predictor of a neighbouring solution), 'solver_jacobian'
        ('previous': a chord iteration with the previous solution's Jacobian, 'own', or None), 'FJ' (Jacobian
        evaluations at the solution), 'polished' (one Newton step with the exact Jacobian brought the residual
        within the tolerance), 'minimal_period_fold' (k when a k-fold cover was re-solved), 'remeshes' and
        'intervals' (collocation's mesh adaptation)
    phases : wall time [s] of the parts of the solve ('solver', 'jacobian_at_solution', 'solve', 'multipliers',
        'error_estimate', 'adaptation')
    tangent : the warm-start record (:class:`~flycas.periodic.tangent.BranchTangent`; plain data naming the
        factorisation in the solver session) -- the next solve of a sweep or a continuation starts from its
        predictor
    """

    success: bool
    status: str
    message: str
    period: float
    x0: np.ndarray
    multipliers: np.ndarray
    trivial_index: int | None
    eigenvectors: np.ndarray
    monodromy: np.ndarray
    factors: list | None
    residual: float
    params: dict[str, float]
    averages: dict[str, float]
    free: tuple[str, ...]
    conditions: dict[str, float]
    iterations: int
    solve_time_s: float
    transcription: Any
    solver: Any
    backend: str
    floquet_method: str
    ode: PeriodicODE = field(repr=False)
    w: np.ndarray = field(repr=False)
    mesh: np.ndarray | None = field(default=None, repr=False)
    tol: float = RESIDUAL_TOL
    log_abs_multipliers: np.ndarray | None = field(default=None, repr=False)
    solver_success: bool | None = None
    solver_status: str | None = None
    unknowns: np.ndarray | None = field(default=None, repr=False)
    inputs: SystemInputs | None = field(default=None, repr=False)
    phase: Any = field(default=None, repr=False)
    evaluations: dict = field(default_factory=dict)
    phases: dict = field(default_factory=dict)
    tangent: BranchTangent | None = field(default=None, repr=False)
    _estimate: Any = field(default=None, repr=False)
    _estimate_wanted: bool = field(default=False, repr=False)

    @property
    def error_estimate(self) -> dict | None:
        """The estimated discretisation errors (:func:`flycas.periodic.accuracy.estimate`), computed when first
        asked for."""
        if self._estimate is None and self._estimate_wanted:
            from .accuracy import estimate

            t0 = time.perf_counter()
            self._estimate = estimate(self)
            self.phases["error_estimate"] = time.perf_counter() - t0
        return self._estimate

    @property
    def system(self):
        """The square system this orbit solves (:func:`~flycas.periodic.system.periodic_system`, rebuilt from the
        cache by content): with :attr:`unknowns` and :attr:`inputs` it reproduces the solve."""
        ode = self.ode
        free_idx = tuple(ode.param_names.index(n) for n in self.free)
        return periodic_system(ode, self.transcription, self.backend, free_idx, tuple(self.conditions), self.phase)

    @property
    def warm(self) -> BranchTangent | None:
        """The warm-start record (alias of :attr:`tangent`)."""
        return self.tangent

    # --- derived ---------------------------------------------------------------------------------------------
    @property
    def param_vector(self) -> np.ndarray:
        """(n_p,) parameter vector, in the order of ``ode.param_names``."""
        return np.array([self.params[k] for k in self.ode.param_names])

    @property
    def nontrivial_multipliers(self) -> np.ndarray:
        """The multipliers without the trivial one (all of them for a forced ODE)."""
        if self.trivial_index is None:
            return self.multipliers
        return np.delete(self.multipliers, self.trivial_index)

    @property
    def max_abs_multiplier(self) -> float:
        """max |mu| over the nontrivial multipliers (nan if they could not be computed)."""
        mu = self.nontrivial_multipliers
        return float(np.max(np.abs(mu))) if len(mu) and np.all(np.isfinite(mu)) else float("nan")

    @property
    def stable(self) -> bool:
        """All nontrivial multipliers inside the unit circle (orbital stability)."""
        return bool(self.max_abs_multiplier < 1.0)

    def sample(self, n: int = 100) -> np.ndarray:
        """The orbit at ``n`` uniform phases k/n (k = 0..n-1), shape (n, ns), from the transcription's interpolant
        (cubic Hermite between RK4 steps; the collocation polynomials)."""
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise FlycasError(f"sample(n = {n!r}): expected an integer >= 1")
        return self._disc.sample(self.w, self.param_vector, self.period, int(n))

    def evaluate(self, tau) -> np.ndarray:
        """The orbit at the phases ``tau`` in [0, 1] (any), shape (len(tau), ns), from the transcription's
        interpolant."""
        return self._disc.evaluate(self.w, self.param_vector, self.period, np.asarray(tau, dtype=float).ravel())

    def times(self, n: int = 100) -> np.ndarray:
        """The times k T / n of :meth:`sample`."""
        return self.period * np.arange(n) / n

    def quadrature_samples(self):
        """(tau, X, weights): the orbit at the transcription's quadrature points with weights summing to 1 --
        integrates smooth periodic functionals (Fourier coefficients) to the transcription's order."""
        disc = self._disc
        X = np.asarray(disc.dense(self.w, self.param_vector, self.period)).T
        return disc.dense_tau, X, disc.dense_weights

    def liouville(self) -> dict:
        """Liouville's identity on the transcription's own quadrature: the product of the multipliers against
        exp(T int_0^1 tr f_x dtau), as log moduli (a free accuracy check of every orbit; the independent CVODES
        integration is :func:`flycas.periodic.liouville_check`).  {'log_product', 'log_exp_trace', 'error'}, the
        error being |log|prod mu| - int tr| (for a nontrivial product; relative error of the product ~ this)."""
        from .diagnostics import trace_integral

        integral = trace_integral(self)
        logs = (self.log_abs_multipliers if self.log_abs_multipliers is not None else
                np.log(np.abs(self.multipliers)))
        logp = float(np.sum(logs))
        return {"log_product": logp, "log_exp_trace": integral, "error": abs(logp - integral)}

    @property
    def _disc(self):
        disc = discretisation(self.ode, self.transcription.structural(), self.backend)
        return disc if self.mesh is None else disc.with_mesh(self.mesh)

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_refined", None)
        if self._estimate_wanted and self._estimate is None and self.success:
            self.error_estimate  # noqa: B018 -- data travels with its estimate, not with a recipe for it
            state["_estimate"] = self._estimate
        return state

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (complex numbers as [re, im])."""
        cplx = lambda z: [float(np.real(z)), float(np.imag(z))]  # noqa: E731
        return {
            "success": bool(self.success),
            "status": self.status,
            "message": self.message,
            "kind": self.ode.kind,
            "period": float(self.period),
            "state_names": list(self.ode.state_names),
            "x0": [float(v) for v in self.x0],
            "multipliers": [cplx(m) for m in self.multipliers],
            "trivial_index": self.trivial_index,
            "max_abs_multiplier": self.max_abs_multiplier,
            "stable": self.stable,
            "residual": float(self.residual),
            "tol": float(self.tol),
            "solver_success": self.solver_success,
            "solver_status": self.solver_status,
            "params": dict(self.params),
            "averages": dict(self.averages),
            "free": list(self.free),
            "conditions": dict(self.conditions),
            "iterations": int(self.iterations),
            "solve_time_s": float(self.solve_time_s),
            "transcription": self.transcription.describe(),
            "solver": self.solver.describe(),
            "backend": self.backend,
            "floquet_method": self.floquet_method,
            "mesh": None if self.mesh is None else [float(v) for v in self.mesh],
            "w": [float(v) for v in self.w],
            "error_estimate": to_jsonable(self.error_estimate),
            "evaluations": to_jsonable(dict(self.evaluations)),
        }

    @classmethod
    def from_dict(cls, d: Mapping, ode: PeriodicODE) -> "PeriodicSolution":
        """The solution of :meth:`to_dict` (for ``ode``, which a dict cannot carry); its multipliers and averages as
        stored, the factors recomputed from the unknowns."""
        if list(d["state_names"]) != list(ode.state_names):
            raise FlycasError("from_dict: the stored solution is of an ODE with other states "
                              f"({d['state_names']} vs {list(ode.state_names)})")
        tr = transcription_from(d["transcription"])
        sv = Ipopt(**{k: v for k, v in d["solver"].items() if k != "type"}) if d["solver"]["type"] == "Ipopt" \
            else Newton(**{k: v for k, v in d["solver"].items() if k != "type"})
        mu = np.array([complex(a, b) for a, b in d["multipliers"]])
        sol = solution_from_unknowns(ode, tr, d["w"], ode.param_vector(d["params"]), d["period"],
                                     backend=d["backend"], solver=sv, converged=bool(d["success"]),
                                     status=d["status"], iterations=d["iterations"], solve_time_s=d["solve_time_s"],
                                     residual=d["residual"], free=d["free"], conditions=d["conditions"],
                                     floquet_method=d["floquet_method"], averages=d["averages"],
                                     tol=d.get("tol", RESIDUAL_TOL))
        sol.success, sol.message = bool(d["success"]), d["message"]
        sol.multipliers = mu
        sol.solver_success, sol.solver_status = d.get("solver_success"), d.get("solver_status")
        sol.evaluations = dict(d.get("evaluations", {}))
        sol._estimate = d.get("error_estimate")
        return sol


def to_jsonable(v):
    """``v`` with NumPy scalars and arrays turned into Python numbers and lists (for JSON)."""
    if isinstance(v, dict):
        return {str(k): to_jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [to_jsonable(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return to_jsonable(v.tolist())
    if isinstance(v, np.bool_):
        return bool(v)
    return v


# --- input handling ---------------------------------------------------------------------------------------------
def _bounds_arrays(ode, system, bounds, free, T_scale: float, T_floor: float | None):
    """IPOPT's bounds on the unknowns (on every interval's copy of a global) and the list checked afterwards.
    The period of an autonomous orbit is bounded below by ``T_floor`` (the guard against T -> 0)."""
    lbx, ubx = np.full(system.nu, -np.inf), np.full(system.nu, np.inf)
    checks = []
    N, ng, nw = system.N, system.ng, system.nw
    T_idx = nw + np.arange(N) * ng if system.autonomous else None
    if T_idx is not None and T_floor is not None:
        lbx[T_idx] = T_floor / T_scale
    for name, (lo, hi) in (bounds or {}).items():
        lo, hi = float(lo), float(hi)
        if not lo < hi:
            raise FlycasError(f"bounds[{name!r}] = ({lo}, {hi}): expected lo < hi")
        if name == PERIOD:
            if not system.autonomous:
                raise FlycasError("bounds: the period of a forced ODE is not an unknown")
            lbx[T_idx] = np.maximum(lbx[T_idx], lo / T_scale)
            ubx[T_idx] = hi / T_scale
            checks.append((PERIOD, lo, hi))
            continue
        if name not in free:
            raise FlycasError(f"bounds given for {name!r}, which is not free (free: {', '.join(free) or 'none'})")
        k = list(free).index(name)
        idx = nw + np.arange(N) * ng + system.nT + k
        lbx[idx] = lo / system.zscale[k]
        ubx[idx] = hi / system.zscale[k]
        checks.append((name, lo, hi))
    return lbx, ubx, checks


def _initial_unknowns(ode, disc, guess, period, p0):
    """(w0, T0) from the guess: a solution, an (ns,) state, or (K, ns) samples at uniform phase."""
    if ode.autonomous_kind:
        if isinstance(guess, PeriodicSolution):
            T0 = float(guess.period) if period is None else float(period)
        elif period is None:
            raise FlycasError("an autonomous orbit needs a period guess: solve_periodic(..., period=T)")
        else:
            T0 = float(period)
        if not (np.isfinite(T0) and T0 > 0):
            raise FlycasError(f"period = {period!r}: expected a positive number")
    else:
        if period is not None:
            raise FlycasError("period: a forced ODE's period is the forcing period (ode.period_of(p)); "
                              "give period= for autonomous ODEs only")
        T0 = None
    if isinstance(guess, Settled):
        return (guess.evaluate(disc.point_tau) / ode.state_scale).ravel(), (T0 if T0 is not None else None)
    if isinstance(guess, PeriodicSolution):
        if guess.ode.ns != ode.ns:
            raise FlycasError(f"guess: a solution with {guess.ode.ns} states for an ODE with {ode.ns}")
        if (guess.ode == ode and guess.transcription.structural() == disc.transcription.structural()
                and guess.mesh is not None and np.array_equal(guess.mesh, disc.mesh)):
            return np.array(guess.w, dtype=float), T0
        return disc.guess_from_solution(guess), T0
    T_sweep = T0 if T0 is not None else ode.period_of(p0)
    if guess is None:
        if ode.autonomous_kind:
            raise FlycasError("an autonomous orbit needs a guess: a state near the cycle (ns,) or samples of one "
                              "period (K, ns), e.g. from a simulation")
        return disc.guess_from_state(np.zeros(ode.ns), p0, T_sweep), T0
    g = np.asarray(guess, dtype=float)
    if g.ndim == 1:
        if g.shape != (ode.ns,):
            raise FlycasError(f"guess: expected an initial state of shape ({ode.ns},) or samples (K, {ode.ns}), "
                              f"got shape {g.shape}")
        if not np.all(np.isfinite(g)):
            raise FlycasError("guess contains non-finite values")
        with captured("initial sweep"):
            return disc.guess_from_state(g, p0, T_sweep), T0
    if g.ndim == 2:
        return disc.guess_from_samples(None, g), T0
    raise FlycasError(f"guess: expected shape ({ode.ns},) or (K, {ode.ns}), got {g.shape}")


def _direction(ode, direction, guess, p0, free_idx) -> np.ndarray:
    """The tangent direction in parameter space (internal units): given, or the step from the guess's parameters."""
    if direction is not None:
        if isinstance(direction, Mapping):
            e = np.zeros(ode.n_p)
            for k, v in direction.items():
                if k not in ode.param_names:
                    raise FlycasError(f"direction: unknown parameter {k!r}")
                e[ode.param_names.index(k)] = float(v)
        else:
            e = np.asarray(direction, dtype=float).ravel()
            if e.shape != (ode.n_p,):
                raise FlycasError(f"direction: expected {ode.n_p} values, got shape {e.shape}")
        if not np.all(np.isfinite(e)):
            raise FlycasError("direction: not finite")
    elif isinstance(guess, PeriodicSolution) and guess.ode.param_names == ode.param_names:
        e = p0 - guess.param_vector
    else:
        e = np.zeros(ode.n_p)
    e = e.copy()
    e[list(free_idx)] = 0.0
    return e


@dataclass(frozen=True)
class _Problem:
    """The validated request of one :func:`solve_periodic` call (everything but the guess and the mesh)."""

    ode: PeriodicODE
    backend: str
    solver: Any
    free: tuple[str, ...]
    free_idx: tuple[int, ...]
    cond_names: tuple[str, ...]
    targets: tuple[float, ...]
    phase: Any
    bounds: Any
    floquet_method: str
    error_estimate: Any
    minimal_period: str

    @property
    def tol(self) -> float:
        return float(self.solver.tol)


def solve_periodic(ode: PeriodicODE, params=None, guess=None, period: float | None = None, transcription=None,
                   solver=None, free: Sequence[str] = (), conditions: Mapping[str, float] | None = None,
                   phase=None, bounds: Mapping[str, tuple[float, float]] | None = None,
                   reference: "PeriodicSolution | None" = None, backend: str | None = None,
                   floquet_method: str = "schur", direction=None, error_estimate="lazy",
                   minimal_period: str = "resolve", start: str = "guess") -> PeriodicSolution:
    """Solve for a periodic orbit of ``ode`` and its Floquet multipliers.

    Parameters
    ----------
    ode : PeriodicODE (autonomous or forced)
    params : {name: value} (or a vector in the order of ``ode.param_names``); free entries are initial guesses
    guess : the initial guess -- an (ns,) state on or near the orbit (a forward sweep of one period from it), samples
        of one period at uniform phase, shape (K, ns) (e.g. from a simulation; periodic cubic interpolation), or a
        previous PeriodicSolution (warm start).  Forced ODEs accept None: a sweep from x = 0.
    period : the period guess [time units of f] -- autonomous ODEs only (required unless guess is a solution)
    transcription : MultipleShooting (default) or Collocation (its mesh adapted by default:
        :class:`~flycas.periodic.collocation.Collocation`)
    solver : Ipopt (default), Newton, or 'ipopt' / 'newton'; its ``tol`` is the acceptance tolerance
    free : names of parameters that become unknowns
    conditions : {name: value}, one per free parameter; names are the ODE's averages or 'period'
    phase : IntegralPhase (default) or PoincarePhase, autonomous only
    bounds : {name: (lo, hi)} for free parameters (and 'period'); IPOPT enforces them, and a solution of either
        solver outside them is reported as failed
    reference : the orbit the phase condition refers to (default: the initial guess)
    backend : 'auto' (default with a C compiler: compiled code from the cache, else the VM; flycas.backend), 'c' or 'vm'
    floquet_method : 'schur' (periodic Schur; every multiplier to round-off) or 'product'
    direction : parameter direction ({name: value} or a vector) of the branch tangent stored with the solution
        (:mod:`flycas.periodic.tangent`); default: the step from a guess solution's parameters to these
    error_estimate : the estimate of the discretisation error (:func:`flycas.periodic.accuracy.estimate`): 'lazy'
        (default: computed when ``sol.error_estimate`` is first read), True (now), False (never)
    minimal_period : 'resolve' (default) or 'reject': what to do when the solve converged to an orbit of period
        T/k traversed k times (:mod:`flycas.periodic.guards`)
    start : 'guess' (default) or 'simulate': start from the last period of a simulation from the guess's initial
        state, on the mesh that equidistributes its arclength (:mod:`flycas.periodic.settle`) -- for *attracting*
        orbits that no guess reaches (relaxation oscillations); the result records ``evaluations['start']``

    Warm starts: from a guess solution of the same system the solve starts at the guess's tangent predictor (when
    the parameters moved along the guess's tangent direction; else at the guess itself), and a Newton solve first
    iterates with the guess's Jacobian (:mod:`flycas.periodic.session`).

    Returns
    -------
    PeriodicSolution (``success=False`` with status, message and residual when the solve fails or is degenerate;
    never raises for a failed solve)

    Examples
    --------
    >>> import casadi as ca
    >>> from flycas.periodic import PeriodicODE, solve_periodic, Collocation, Newton
    >>> x, p = ca.SX.sym("x", 2), ca.SX.sym("mu")
    >>> f = ca.Function("vdp", [x, p], [ca.vertcat(x[1], p * (1 - x[0]**2) * x[1] - x[0])])
    >>> ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu"])
    >>> sol = solve_periodic(ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.5,
    ...                      transcription=Collocation(40, 4), solver=Newton(), backend="vm")
    >>> round(sol.period, 8)
    6.66328686
    """
    from ..backend import resolve_backend

    if not isinstance(ode, PeriodicODE):
        raise FlycasError(f"ode: expected a PeriodicODE, got {type(ode).__name__}")
    backend = resolve_backend(backend)
    tr = transcription_from(transcription)
    sv = solver_from(solver)
    if floquet_method not in floquet.METHODS:
        raise FlycasError(f"floquet_method = {floquet_method!r}: expected one of {floquet.METHODS}")
    if phase is not None and not ode.autonomous_kind:
        raise FlycasError("phase: a forced ODE has no phase condition (its phase is fixed by the forcing)")
    if start not in STARTS:
        raise FlycasError(f"start = {start!r}: expected one of {', '.join(STARTS)}")
    if minimal_period not in MINIMAL_PERIOD:
        raise FlycasError(f"minimal_period = {minimal_period!r}: expected one of {', '.join(MINIMAL_PERIOD)}")
    ph = phase_from(phase) if ode.autonomous_kind else None
    free = tuple(free or ())
    free_idx, cond_names, targets = check_free_conditions(ode, free, conditions)
    p0 = ode.param_vector(params)
    if isinstance(guess, PeriodicSolution) and guess.ode.param_names == ode.param_names:
        for name in free:  # warm start: the free parameters continue from the guess's solved values
            p0[ode.param_names.index(name)] = guess.params[name]
    if reference is not None and (not isinstance(reference, PeriodicSolution) or reference.ode != ode):
        raise FlycasError("reference: expected a PeriodicSolution of the same ODE")
    prob = _Problem(ode, backend, sv, free, tuple(free_idx), tuple(cond_names), tuple(targets), ph, bounds,
                    floquet_method, error_estimate, minimal_period)
    e = _direction(ode, direction, guess, p0, free_idx)
    if start == "simulate":
        guess, period, tr = _settled_start(ode, p0, guess, period, tr)
    if isinstance(tr, Collocation) and tr.adapt:
        sol = adaptive_solve(prob, tr, p0, guess, period, reference, e)
    else:
        sol = solve_on_mesh(prob, tr, p0, guess, period, reference, e)
    return _minimal_period(prob, sol, tr, p0, e)


def _settled_start(ode, p0, guess, period, tr):
    """(the settled trajectory as the guess, its period, the transcription on its arclength mesh) for
    start='simulate'."""
    from .settle import settle

    if isinstance(guess, PeriodicSolution):
        x0, Tg = guess.x0, guess.period if period is None else period
    elif guess is None:
        x0, Tg = np.zeros(ode.ns), period
    else:
        g = np.asarray(guess, dtype=float)
        x0 = g if g.ndim == 1 else g[0]
        Tg = period
    if ode.autonomous_kind and (Tg is None or not Tg > 0):
        raise FlycasError("start='simulate': an autonomous orbit needs a period guess (the simulation's length)")
    if np.shape(x0) != (ode.ns,) or not np.all(np.isfinite(x0)):
        raise FlycasError(f"start='simulate': the guess needs a finite initial state of shape ({ode.ns},)")
    st = settle(ode, p0, x0, Tg if ode.autonomous_kind else None)
    if tr.mesh is None:
        tr = tr.with_mesh(st.mesh(tr.intervals))
    return st, (st.T if ode.autonomous_kind else None), tr


def solve_on_mesh(prob: _Problem, tr, p0, guess, period, reference, e, T_scale: float | None = None
                  ) -> PeriodicSolution:
    """One solve on the transcription's own mesh (no adaptation): the system, the solver, the acceptance rule, the
    guards and the multipliers."""
    ode = prob.ode
    system = periodic_system(ode, tr, prob.backend, prob.free_idx, prob.cond_names, prob.phase)
    disc = discretisation(ode, tr, prob.backend)
    mesh = disc.mesh.copy()
    w0, T0 = _initial_unknowns(ode, disc, guess, period, p0)
    previous = None
    if isinstance(guess, PeriodicSolution) and guess.tangent is not None and guess.tangent.belongs_to(system, mesh):
        previous = guess.tangent
    if T_scale is None:
        T_scale = previous.T_scale if previous is not None else (T0 if T0 is not None else 1.0)
    if prob.phase is not None:
        if reference is not None:
            rw = (reference.w if reference.mesh is not None and np.array_equal(reference.mesh, mesh)
                  and reference.transcription.structural() == tr.structural()
                  else disc.guess_from_solution(reference))
            ref = system.phase_reference(rw, reference.param_vector, reference.period, mesh)
        else:
            ref = system.phase_reference(w0, p0, T0, mesh)
    else:
        ref = np.zeros(0)
    inputs = system.inputs(p0, prob.targets, ref, (), T_scale, (), (), mesh)
    start = "cold"
    if previous is not None:
        mask = np.ones(ode.n_p, dtype=bool)
        mask[list(prob.free_idx)] = False
        pf = previous.p.copy()
        pf[mask] = p0[mask]  # free entries of p_fixed are not inputs of F: keep them out of the step
        u0 = previous.predictor(pf)
        start = "predictor" if previous.step_along(pf) else "guess"
    else:
        u0 = system.unknowns(w0, None if T0 is None else T0 / T_scale, p0[list(prob.free_idx)], inputs)
        start = ("guess" if isinstance(guess, PeriodicSolution) else
                 "simulation" if isinstance(guess, Settled) else "cold")
    lbx = ubx = None
    bound_checks = []
    T_floor = guards.PERIOD_FLOOR * T0 if T0 is not None else None
    if isinstance(prob.solver, Ipopt) or prob.bounds:
        lbx, ubx, bound_checks = _bounds_arrays(ode, system, prob.bounds, prob.free, T_scale, T_floor)
    a_guess = guards.amplitude(system.states(w0)[:, : system.n_x] * ode.state_scale, ode.state_scale) \
        if ode.autonomous_kind else None
    t0 = time.perf_counter()
    prev_at = previous.at if previous is not None and isinstance(prob.solver, Newton) else None
    run = run_solver(system, prob.solver, u0, inputs, None if prev_at is None else prev_at.jacobian_nz(system),
                     lbx, ubx)
    phases = {"solver": time.perf_counter() - t0}
    evals = {"solver": run.plugin, "solver_iterations": run.iterations, "start": start,
             "solver_jacobian": run.jacobian}
    sol = finish(prob, system, tr, inputs, run, e, previous, phases, evals, bound_checks, T0, a_guess)
    sol.solve_time_s = time.perf_counter() - t0
    sol.phases["solve"] = sol.solve_time_s
    return sol


def finish(prob: _Problem, system, tr, inputs: SystemInputs, run, e, previous, phases, evals, bound_checks, T_guess,
           a_guess) -> PeriodicSolution:
    """The acceptance rule, the guards and the multipliers at what the solver returned (module docstring)."""
    ode, tol = prob.ode, prob.tol
    u = np.asarray(run.u, dtype=float)
    finite = bool(np.all(np.isfinite(u)))
    t0 = time.perf_counter()
    at = session.at_solution(system, u, inputs, e) if finite else None
    nFJ = 1 if at is not None else 0
    polished = False
    if at is not None and not accept(at.residual, tol) and at.lu is not None and run.solver_success:
        with np.errstate(all="ignore"):
            u2 = u - at.lu.solve(at.F)
        at2 = session.at_solution(system, u2, inputs, e) if np.all(np.isfinite(u2)) else None
        nFJ += 1
        if at2 is not None and at2.residual < at.residual:
            u, at, polished = u2, at2, True
    phases["jacobian_at_solution"] = time.perf_counter() - t0
    residual = at.residual if at is not None else float("inf")
    evals.update({"FJ": nFJ, "polished": polished})
    w, Ts, z = system.split(u)
    pv = np.asarray(inputs.p, dtype=float).copy()
    if system.free_idx:
        pv[list(system.free_idx)] = z
    T = None if Ts is None else float(Ts * inputs.T_scale)
    problems = []
    status = run.solver_status
    if run.error:
        problems.append(f"evaluation failed: {run.error}")
    if not run.solver_success:
        reason = f"did not converge: the solver stopped with status {run.solver_status}"
    elif not finite or at is None:
        reason, status = ("did not converge: the solver returned a non-finite point, or one where the system's "
                          "Jacobian cannot be evaluated", "evaluation_error")
    elif not accept(residual, tol):
        reason, status = (f"did not converge to the tolerance: the measured residual {residual:.2e} exceeds "
                          f"{tol:g}" + (" after a Newton step with the exact Jacobian" if polished else ""),
                          "residual_above_tol")
    else:
        reason = None
    degenerate = None
    if reason is None and ode.autonomous_kind:
        disc = system.disc.with_mesh(inputs.mesh)
        a = guards.amplitude(system.states(w)[:, : system.n_x] * ode.state_scale, ode.state_scale)
        if T_guess is not None and guards.collapsed_period(T, T_guess):
            degenerate = ("period_collapsed", f"the period collapsed to T = {T:.3g} (guess {T_guess:.6g}): the "
                          f"trivial solution T -> 0, not an orbit; give a period guess closer to the orbit's or "
                          f"samples of one period")
        elif guards.is_equilibrium(a, a_guess):
            xs = disc.initial_state(w)
            degenerate = ("equilibrium", f"the solution is an equilibrium (amplitude {a:.1e} of the state scales"
                          + (f", {a_guess:.1e} in the guess" if a_guess else "")
                          + f"; x = {np.array2string(xs, precision=6)}), not an orbit; start nearer the cycle")
    factors = None
    if at is not None and finite:
        factors = system.disc.with_mesh(inputs.mesh).floquet_factors(at.J[: system.nw, : system.nw])
    means = dict(zip(ode.average_names, (float(v) for v in at.means))) if at is not None and ode.nq else None
    t1 = time.perf_counter()
    converged = reason is None and degenerate is None
    tr_out = tr if (tr.mesh is None and _uniform(inputs.mesh)) else tr.with_mesh(inputs.mesh)
    sol = solution_from_unknowns(ode, tr_out, w, pv, T, backend=prob.backend, solver=prob.solver, converged=converged,
                                 status=status, iterations=run.iterations, residual=residual, free=prob.free,
                                 conditions=dict(zip(prob.cond_names, prob.targets)),
                                 floquet_method=prob.floquet_method, bounds=bound_checks, problems=problems,
                                 factors=factors, averages=means, mesh=inputs.mesh, tol=tol)
    phases["multipliers"] = time.perf_counter() - t1
    if reason is not None:
        sol.message = f"{reason}; residual {residual:.2e}" + ("; " + "; ".join(problems) if problems else "")
    if degenerate is not None:
        sol.success, sol.status, sol.message = False, degenerate[0], degenerate[1]
    sol.solver_success, sol.solver_status = bool(run.solver_success), run.solver_status
    sol.unknowns, sol.inputs, sol.phase = u, inputs, prob.phase
    sol.evaluations = dict(evals)
    sol.phases = dict(phases)
    if at is not None and sol.success:
        key = session.factor_key(system, u, inputs)
        session.remember(key, at)
        tangent = None if at.lu is None else -at.lu.solve(at.col)
        sol.tangent = BranchTangent(system.digest, u, np.asarray(inputs.p, dtype=float).copy(), float(inputs.T_scale),
                                    np.asarray(inputs.mesh, dtype=float).copy(), np.asarray(e, dtype=float).copy(),
                                    tangent, factor_key=key)
        sol.tangent.with_curvature_from(previous)
    if prob.error_estimate and sol.success:
        sol._estimate_wanted = True
        if prob.error_estimate != "lazy":
            sol.error_estimate  # noqa: B018 -- evaluate now
    return sol


def _uniform(mesh) -> bool:
    m = np.asarray(mesh, dtype=float)
    return bool(np.max(np.abs(m - np.linspace(0.0, 1.0, len(m)))) <= 1e-15)


# --- collocation's mesh adaptation (flycas.periodic.mesh) ----------------------------------------------------------
def adaptive_solve(prob, tr, p0, guess, period, reference, e):
    """:func:`~flycas.periodic.solve_periodic` for ``Collocation(adapt=True)`` (module docstring)."""
    t0 = time.perf_counter()
    sol = solve_on_mesh(prob, tr, p0, guess, period, reference, e)
    first_start = sol.evaluations.get("start")
    remeshes, N = 0, tr.intervals
    history = []
    if sol.success:
        while True:
            sol, n = _equidistribute(prob, tr, sol, e)
            remeshes += n
            if tr.tol is None:
                break
            est = sol.error_estimate
            err = est.get("max", float("nan")) if est else float("nan")
            history.append((sol.transcription.intervals, err))
            if np.isfinite(err) and err <= tr.tol:
                break
            if sol.transcription.intervals >= tr.max_intervals or not np.isfinite(err):
                why = (f"the error estimate failed ({est.get('failed')})" if not np.isfinite(err) else
                       f"the estimated error {err:.2e} exceeds the tolerance {tr.tol:g} at the largest number of "
                       f"intervals allowed, {sol.transcription.intervals} (max_intervals)")
                sol.success, sol.status = False, "accuracy_not_reached"
                sol.message = f"{why}; " + sol.message
                break
            # the number of intervals the estimate asks for (errors ~ N^-order), at least 1.25 and at most 2 times the
            # present one; at twice, the estimate's own refined solution (every interval split in two) is the start
            # and its system is built already
            N0 = sol.transcription.intervals
            g = min(2.0, max(1.25, 1.2 * (err / tr.tol) ** (1.0 / tr.order)))
            N = min(tr.max_intervals, int(math.ceil(g * N0)))
            refined = _refined_solution(sol)
            if N >= int(1.9 * N0) and 2 * N0 <= tr.max_intervals and refined is not None:
                N, start, mesh = 2 * N0, refined, refined.mesh
            else:
                start, mesh = sol, adapted_mesh(sol._disc, sol.w, N)[0]
            nxt = solve_on_mesh(prob, tr.with_intervals(N, mesh), sol.param_vector, start, None, sol, e,
                                T_scale=sol.inputs.T_scale)
            if not nxt.success:
                sol.success, sol.status = False, "accuracy_not_reached"
                sol.message = (f"the solve on {N} intervals (to reach the tolerance {tr.tol:g} from the estimate "
                               f"{err:.2e}) failed: {nxt.message}")
                break
            sol = nxt
    sol.evaluations["start"] = first_start  # how the adaptation began (its re-solves start from its own solutions)
    sol.evaluations["remeshes"] = remeshes
    sol.evaluations["intervals"] = sol.transcription.intervals
    if history:
        sol.evaluations["accuracy_history"] = [[int(n), float(v)] for n, v in history]
    sol.phases["adaptation"] = time.perf_counter() - t0
    return sol


def _equidistribute(prob, tr, sol, e):
    """Re-mesh and re-solve ``sol`` at its number of intervals until the monitor is equidistributed."""
    n = 0
    for _ in range(MAX_REMESH):
        disc = sol._disc
        mesh, quality = adapted_mesh(disc, sol.w)
        if quality <= EQUIDISTRIBUTION:
            break
        nxt = solve_on_mesh(prob, sol.transcription.with_mesh(mesh), sol.param_vector, sol, None, sol, e,
                            T_scale=sol.inputs.T_scale)
        if not nxt.success:
            sol.evaluations["remesh_failed"] = nxt.message
            break
        sol, n = nxt, n + 1
    return sol, n


def _refined_solution(sol):
    """The error estimate's refined solution of ``sol`` (collocation, every interval split in two) as a
    PeriodicSolution, or None."""
    data = sol.__dict__.get("_refined")
    if data is None:
        return None
    tr, w, p, T, mesh = data
    return solution_from_unknowns(sol.ode, tr, w, p, T, backend=sol.backend, solver=sol.solver, status="refined",
                                  free=sol.free, conditions=sol.conditions, floquet_method=sol.floquet_method,
                                  mesh=mesh)


def _minimal_period(prob: _Problem, sol: PeriodicSolution, tr, p0, e, depth: int = 0) -> PeriodicSolution:
    """The k-fold cover guard (:mod:`flycas.periodic.guards`): re-solve on the minimal period, or reject."""
    ode = prob.ode
    if not (sol.success and ode.autonomous_kind) or depth > 2:
        return sol
    k = guards.minimal_period_fold(sol.evaluate, ode.state_scale)
    if k == 1:
        return sol
    msg = (f"the solve converged to an orbit of period T/{k} = {sol.period / k:.10g} traversed {k} times "
           f"(x(T/{k}) = x(0)), not to an orbit of period {sol.period:.10g}")
    if prob.minimal_period == "reject":
        sol.success, sol.status, sol.message = False, "multiple_cover", msg + "; rejected (minimal_period='reject')"
        sol.evaluations["minimal_period_fold"] = k
        return sol
    n = max(64, 8 * sol.transcription.intervals)
    samples = sol.evaluate(np.arange(n) / (n * k))
    tr1 = tr.with_mesh(None) if tr.mesh is not None else tr
    again = (adaptive_solve if isinstance(tr1, Collocation) and tr1.adapt else solve_on_mesh)(
        prob, tr1, sol.param_vector, samples, sol.period / k, None, e)
    again.evaluations["minimal_period_fold"] = k
    again.message = f"{again.message} ({msg}; re-solved on the minimal period)"
    return _minimal_period(prob, again, tr, p0, e, depth + 1)


def solution_from_unknowns(ode: PeriodicODE, transcription, w, p, period: float | None = None, *,
                           backend: str = "vm", solver=None, converged: bool = True, status: str = "given",
                           iterations: int = 0, solve_time_s: float = 0.0, residual: float | None = None,
                           free: Sequence[str] = (), conditions: Mapping[str, float] | None = None,
                           floquet_method: str = "schur", bounds=(), problems=(), factors=None, averages=None,
                           mesh=None, tol: float | None = None) -> PeriodicSolution:
    """A :class:`PeriodicSolution` -- multipliers, averages, success -- from a transcription's unknowns.

    For NLPs built on the engine's building blocks (e.g. a design optimisation whose unknowns include w): the
    orbit (w, p, T) is evaluated exactly as :func:`solve_periodic` evaluates its own solutions.  ``period`` is
    required for autonomous ODEs (forced: T(p)); ``residual`` defaults to the transcription's residual at (w, p, T);
    ``bounds`` is a sequence of (name, lo, hi) checked on the solution; ``factors`` the interval Jacobians if
    they are known already (e.g. blocks of the system Jacobian at the solution), else they are computed; likewise
    ``averages`` ({name: value}).  ``mesh`` defaults to the transcription's; ``tol`` (default the solver's) is the
    bound the residual is accepted against.
    """
    tr = transcription_from(transcription)
    disc = discretisation(ode, tr, backend)
    if mesh is not None:
        disc = disc.with_mesh(mesh)
    sv = solver if solver is not None else Newton()
    tol = float(getattr(sv, "tol", RESIDUAL_TOL)) if tol is None else float(tol)
    w = np.asarray(w, dtype=float).ravel()
    pv = np.asarray(p, dtype=float).ravel()
    finite = bool(np.all(np.isfinite(w)) and np.all(np.isfinite(pv)))
    if period is None:
        if ode.autonomous_kind:
            raise FlycasError("solution_from_unknowns: an autonomous ODE needs the period")
        T = ode.period_of(pv) if finite else float("nan")
    else:
        T = float(period)
    finite = finite and np.isfinite(T)
    if residual is None:
        residual = float(np.max(np.abs(np.asarray(disc.residual(w, pv, T))))) if finite else float("inf")
    ns = ode.ns
    mu, vecs, M, triv = (np.full(ns, np.nan + 0j), np.full((ns, ns), np.nan + 0j), np.full((ns, ns), np.nan), None)
    log_abs = None
    known_avg = averages
    averages = {k: float("nan") for k in ode.average_names}
    problems = list(problems)
    if finite:
        try:
            with np.errstate(all="ignore"):
                if factors is None:
                    J = np.asarray(disc.interval_jacobians(w, pv, T))
                    factors = [J[:, ns * k:ns * (k + 1)] for k in range(disc.N)]
                fl = disc.multipliers(factors, w, pv, T, floquet_method)
            mu, vecs, M = fl.multipliers, fl.eigenvectors, fl.monodromy
            if ode.autonomous_kind:
                triv = fl.trivial if fl.trivial is not None else floquet.trivial_index(
                    fl, np.asarray(disc.f(disc.initial_state(w), 0.0, pv, T)[0]).ravel())
            log_abs = fl.log_abs
        except (FloatingPointError, ValueError, np.linalg.LinAlgError, RuntimeError) as err:
            problems.append(f"multipliers not computable: {err}")
        if ode.nq:
            averages = (dict(known_avg) if known_avg is not None else
                        dict(zip(ode.average_names, (float(v) for v in np.asarray(disc.averages(w, pv, T)).ravel()))))
    for name, lo, hi in bounds:
        v = T if name == PERIOD else pv[ode.param_names.index(name)]
        if finite and not lo - 1e-9 * max(1.0, abs(lo)) <= v <= hi + 1e-9 * max(1.0, abs(hi)):
            problems.append(f"{name} = {v:.10g} left its bounds [{lo:.10g}, {hi:.10g}]")
    within = finite and accept(residual, tol)
    success = converged and within and not problems
    if success:
        message = f"{status}: converged in {iterations} iterations, residual {residual:.1e} (tolerance {tol:g})"
    elif converged and finite and not within:
        message = f"{status}; rejected: the residual {residual:.2e} exceeds the tolerance {tol:g}"
    elif not converged or not finite:
        message = f"did not converge: {status} (residual {residual:.2e})"
    else:
        message = status
    if problems:
        message += "; " + "; ".join(problems)
    if converged and finite and not within and status not in ("given",):
        status = "residual_above_tol"
    return PeriodicSolution(
        success=bool(success), status=status, message=message, period=float(T),
        x0=disc.initial_state(w) if finite else np.full(ns, np.nan), multipliers=mu, trivial_index=triv,
        eigenvectors=vecs, monodromy=M, factors=factors, residual=float(residual), params=ode.param_dict(pv),
        averages=averages, free=tuple(free), conditions=dict(conditions or {}), iterations=int(iterations),
        solve_time_s=float(solve_time_s), transcription=tr, solver=sv, backend=backend,
        floquet_method=floquet_method, ode=ode, w=w, mesh=disc.mesh.copy(), tol=tol,
        log_abs_multipliers=None if log_abs is None else np.asarray(log_abs, dtype=float))
