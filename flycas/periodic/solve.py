"""Solve a periodic BVP: :func:`solve_periodic` and its result :class:`PeriodicSolution`.

``solve_periodic(ode, params, guess, period, transcription, solver, free, conditions)`` discretises the ODE
(:class:`~flycas.periodic.shooting.MultipleShooting` or :class:`~flycas.periodic.collocation.Collocation`), assembles
the square system (:class:`~flycas.periodic.system.PeriodicSystem`), solves it (:class:`~flycas.periodic.solvers.Newton`
or :class:`~flycas.periodic.solvers.Ipopt`) and computes the Floquet multipliers from the exact interval Jacobians
(:mod:`flycas.periodic.floquet`, periodic Schur decomposition by default).

A failed solve is a result (``success=False`` with the solver's status, the residual and a message), never an
exception; only invalid input raises :class:`~flycas.errors.FlycasError`, before any work is done.
"""

from __future__ import annotations

import contextlib
import io
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import FlycasError
from . import floquet
from .collocation import Collocation
from .conditions import PERIOD, check_free_conditions, phase_from
from .ode import PeriodicODE
from .shooting import MultipleShooting
from .solvers import Newton, solver_from
from .system import built_solver, periodic_system
from .tangent import tangent_at

__all__ = ["PeriodicSolution", "solve_periodic", "solution_from_unknowns", "transcription_from", "RESIDUAL_TOL"]

RESIDUAL_TOL = 1e-6
"""A solve the solver calls converged is still rejected if the infinity norm of its scaled residual exceeds this
(a safety net; the solvers' own tolerances are far tighter)."""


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
        kw = {k: (tuple(v) if k == "mesh" else v) for k, v in obj.items() if k != "type"}
        try:
            return (MultipleShooting if obj["type"] == "MultipleShooting" else Collocation)(**kw)
        except TypeError as err:
            raise FlycasError(f"transcription {dict(obj)!r}: {err}") from None
    raise FlycasError(f"transcription {obj!r}: expected MultipleShooting(...) or Collocation(...)")


@dataclass
class PeriodicSolution:
    """A periodic orbit of a :class:`~flycas.periodic.ode.PeriodicODE` and its stability (``OptimizeResult``-like).

    Attributes
    ----------
    success : bool
        The solver converged, the residual is below :data:`RESIDUAL_TOL`, everything is finite, free parameters
        are inside their bounds and the multipliers could be computed.
    status, message : the solver's status string and a human-readable summary
    period : float, the period T (solved for autonomous ODEs)
    x0 : (ns,) the orbit's state at phase 0
    multipliers : (ns,) complex Floquet multipliers sorted by decreasing modulus, the trivial one included
    trivial_index : int or None, the index of the trivial multiplier 1 (autonomous only)
    eigenvectors : (ns, ns) right eigenvectors of the monodromy matrix (columns, matched to ``multipliers``)
    monodromy : (ns, ns) the monodromy matrix (explicit product; see :mod:`flycas.periodic.floquet` on accuracy)
    factors : list of (ns, ns) interval Jacobians [J_0 ... J_{N-1}] whose periodic product is the monodromy
    residual : infinity norm of the scaled residual of the whole system at the solution
    params : {name: value} every parameter, free ones as solved
    averages : {name: value} the period means of the ODE's averages
    free, conditions : what was free and what fixed it
    iterations, solve_time_s : solver iterations and wall time of the solve (without the multipliers)
    transcription, solver, backend, floquet_method : what was used
    ode : the ODE;  w : the transcription's unknowns (for warm starts)
    error_estimate : None, or the Richardson estimate of the discretisation error (:func:`richardson_estimate`):
        {'multipliers': max |mu - mu_refined| / (1 - r^-q), 'averages': {name: ...}, 'refined': the comparison
        transcription, 'ratio': r, 'order': q}; computed on first access (about two Jacobian evaluations)
    evaluations : 'solver' (the plugin used: 'kinsol', 'newton' or 'ipopt'), 'solver_iterations' (-1 where KINSOL
        does not report them), 'FJ' (system Jacobian evaluations after the solver: the one at the solution) and,
        for a warm KINSOL solve, 'solver_jacobian': 'previous' (it iterated with the previous solution's Jacobian
        and evaluated none of its own) or 'own' (that failed and was repeated with Jacobians of its own)
    phases : wall time [s] of the parts of the solve ('solver', 'jacobian_at_solution', 'solve' (both),
        'multipliers', 'error_estimate')
    tangent : the system Jacobian at the solution, factorised, with the branch tangent
        (:class:`~flycas.periodic.tangent.BranchTangent`; the next solve of a continuation starts from its
        predictor; not serialised)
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
    evaluations: dict = field(default_factory=dict)
    phases: dict = field(default_factory=dict)
    tangent: Any = field(default=None, repr=False)
    _estimate: Any = field(default=None, repr=False)
    _estimator: Any = field(default=None, repr=False)

    @property
    def error_estimate(self) -> dict | None:
        """The Richardson error estimate (class docstring), computed when first asked for."""
        if self._estimate is None and self._estimator is not None:
            t0 = time.perf_counter()
            self._estimate = self._estimator()
            self._estimator = None
            self.phases["error_estimate"] = time.perf_counter() - t0
        return self._estimate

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

    def times(self, n: int = 100) -> np.ndarray:
        """The times k T / n of :meth:`sample`."""
        return self.period * np.arange(n) / n

    def quadrature_samples(self):
        """(tau, X, weights): the orbit at the transcription's quadrature points with weights summing to 1 --
        integrates smooth periodic functionals (Fourier coefficients) to the transcription's order."""
        disc = self._disc
        X = np.asarray(disc.dense(self.w, self.param_vector, self.period)).T
        return disc.dense_tau, X, disc.dense_weights

    @property
    def _disc(self):
        from .system import discretisation

        return discretisation(self.ode, self.transcription, self.backend)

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
            "error_estimate": self.error_estimate,
            "evaluations": dict(self.evaluations),
        }


def _bounds_arrays(ode, system, bounds: Mapping[str, tuple[float, float]] | None, free: Sequence[str]):
    """IPOPT's bounds on the unknowns (on every interval's copy of a global) and the list checked afterwards."""
    lbx, ubx = np.full(system.nu, -np.inf), np.full(system.nu, np.inf)
    checks = []
    N, ng, nw = system.N, system.ng, system.nw
    for name, (lo, hi) in (bounds or {}).items():
        lo, hi = float(lo), float(hi)
        if not lo < hi:
            raise FlycasError(f"bounds[{name!r}] = ({lo}, {hi}): expected lo < hi")
        if name == PERIOD:
            if not system.autonomous:
                raise FlycasError("bounds: the period of a forced ODE is not an unknown")
            checks.append((PERIOD, lo, hi))
            continue  # the period is scaled by its guess: it is checked on the solution, not bounded in IPOPT
        if name not in free:
            raise FlycasError(f"bounds given for {name!r}, which is not free (free: {', '.join(free) or 'none'})")
        k = list(free).index(name)
        idx = nw + np.arange(N) * ng + system.nT + k
        lbx[idx] = lo / system.zscale[k]
        ubx[idx] = hi / system.zscale[k]
        checks.append((name, lo, hi))
    return lbx, ubx, checks


def _initial_unknowns(ode, disc, system, guess, period, p0, free_idx):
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
    if isinstance(guess, PeriodicSolution):
        if guess.ode == ode and guess.transcription == disc.transcription:
            w0 = np.array(guess.w, dtype=float)
        else:
            if guess.ode.ns != ode.ns:
                raise FlycasError(f"guess: a solution with {guess.ode.ns} states for an ODE with {ode.ns}")
            K = max(4 * disc.N * 4, 64)
            w0 = disc.guess_from_samples(np.arange(K) / K, guess.sample(K))
        return w0, T0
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
        return disc.guess_from_state(g, p0, T_sweep), T0
    if g.ndim == 2:
        return disc.guess_from_samples(None, g), T0
    raise FlycasError(f"guess: expected shape ({ode.ns},) or (K, {ode.ns}), got {g.shape}")


def solve_periodic(ode: PeriodicODE, params=None, guess=None, period: float | None = None, transcription=None,
                   solver=None, free: Sequence[str] = (), conditions: Mapping[str, float] | None = None,
                   phase=None, bounds: Mapping[str, tuple[float, float]] | None = None,
                   reference: "PeriodicSolution | None" = None, backend: str | None = None,
                   floquet_method: str = "schur", direction=None, error_estimate="lazy"
                   ) -> PeriodicSolution:
    """Solve for a periodic orbit of ``ode`` and its Floquet multipliers.

    Parameters
    ----------
    ode : PeriodicODE (autonomous or forced)
    params : {name: value} (or a vector in the order of ``ode.param_names``); free entries are initial guesses
    guess : the initial guess -- an (ns,) state on or near the orbit (a forward sweep of one period from it), samples
        of one period at uniform phase, shape (K, ns) (e.g. from a simulation; periodic cubic interpolation), or a
        previous PeriodicSolution (warm start).  Forced ODEs accept None: a sweep from x = 0.
    period : the period guess [time units of f] -- autonomous ODEs only (required unless guess is a solution)
    transcription : MultipleShooting (default) or Collocation
    solver : Ipopt (default), Newton, or 'ipopt' / 'newton'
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
    error_estimate : the Richardson estimate of the discretisation error (:func:`richardson_estimate`; multiple
        shooting only): 'lazy' (default: computed when ``sol.error_estimate`` is first read), True (now), False

    Warm starts: from a guess solution of the same system the solve starts at the guess's tangent predictor (when
    the parameters moved along the guess's tangent direction; else at the guess itself).

    Returns
    -------
    PeriodicSolution (``success=False`` with status, message and residual when the solve fails; never raises
    for a failed solve)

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
    ph = phase_from(phase) if ode.autonomous_kind else None
    free = tuple(free or ())
    free_idx, cond_names, targets = check_free_conditions(ode, free, conditions)
    p0 = ode.param_vector(params)
    if isinstance(guess, PeriodicSolution):
        if guess.ode.param_names == ode.param_names:
            for name in free:  # warm start: the free parameters continue from the guess's solved values
                p0[ode.param_names.index(name)] = guess.params[name]
    system = periodic_system(ode, tr, backend, free_idx, cond_names, ph)
    disc = system.disc
    lbx, ubx, bound_checks = _bounds_arrays(ode, system, bounds, free)
    w0, T0 = _initial_unknowns(ode, disc, system, guess, period, p0, free_idx)
    Tscale = T0 if T0 is not None else 1.0
    if ph is not None:
        if reference is not None:
            if not isinstance(reference, PeriodicSolution) or reference.ode != ode:
                raise FlycasError("reference: expected a PeriodicSolution of the same ODE")
            rw = (reference.w if reference.transcription == tr else
                  disc.guess_from_samples(None, reference.sample(max(64, 16 * disc.N))))
            ref = system.reference(rw, reference.param_vector, reference.period)
        else:
            ref = system.reference(w0, p0, T0)
    else:
        ref = np.zeros(0)
    u0 = system.unknowns(w0, 1.0, p0[list(free_idx)], p0, ref, float(Tscale))
    args = (p0, np.asarray(targets, dtype=float), ref, float(Tscale))
    e = _direction(ode, direction, guess, p0, free_idx)
    previous = None
    if isinstance(guess, PeriodicSolution) and guess.tangent is not None \
            and guess.tangent.belongs_to(system, Tscale):
        previous = guess.tangent
        mask = np.ones(ode.n_p, dtype=bool)
        mask[list(free_idx)] = False
        pf = previous.p.copy()
        pf[mask] = p0[mask]  # free entries of p_fixed are not inputs of F: keep them out of the step
        u0 = previous.predictor(pf)
    start = time.perf_counter()
    error = None
    tangent, phases, evals, known = None, {}, {}, {}
    sv_used = sv.resolved(system.nu, warm=previous is not None) if isinstance(sv, Newton) else sv
    jacobian = None
    try:
        if isinstance(sv, Newton):
            u, stats, jacobian = _newton_solve(system, sv_used, u0, args, previous)
        else:
            engine = built_solver(system, sv_used)
            out = engine(x0=u0, p=np.concatenate([args[0], args[1], args[2], [args[3]]]), lbg=0, ubg=0,
                         lbx=lbx.copy(), ubx=ubx.copy())
            u = np.asarray(out["x"]).ravel()
            stats = engine.stats()
    except RuntimeError as err:  # an evaluation failed inside CasADi (NaN, a failed linear solve, ...)
        u, stats, error = np.full(system.nu, np.nan), {}, str(err).strip().splitlines()[0][:300]
    phases["solver"] = time.perf_counter() - start
    if bool(stats.get("success", False)) and np.all(np.isfinite(u)):
        tangent, ph, evals, known = tangent_at(system, u, args, e)
        phases.update(ph)
        if tangent is not None:
            tangent.with_curvature_from(previous)
    evals = {"solver": sv_used.describe().get("plugin", "ipopt"),
             "solver_iterations": int(stats.get("iter_count", -1)), **evals}
    if jacobian is not None:
        evals["solver_jacobian"] = jacobian
    wall = time.perf_counter() - start
    phases["solve"] = wall
    return _assemble(ode, system, tr, sv, backend, floquet_method, u, p0, args, stats, wall, error, free,
                     dict(zip(cond_names, targets)), bound_checks, tangent, phases, evals, error_estimate, known)


def _newton_solve(system, solver: Newton, u0, args, previous):
    """(u, stats, jacobian) of CasADi's Newton rootfinder from u0.  A warm KINSOL solve first iterates with the
    previous solution's Jacobian (``previous.jacobian_nz()``); if that fails it is repeated from u0 with Jacobians of
    its own.  ``jacobian`` says which Jacobian the returned solve used: 'previous', 'own' (the repeat) or None
    (no previous Jacobian to use)."""
    jnz = previous.jacobian_nz() if solver.plugin == "kinsol" and previous is not None else None
    if jnz is not None:
        engine = built_solver(system, solver, given_jacobian=True)
        # CasADi prints KINSOL's failure flags as warnings (through Python's streams): a failure of this first
        # attempt is handled here, by the repeat below, so what it prints is not news
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            u = np.asarray(engine(u0, *args, jnz)).ravel()
        stats = engine.stats()
        if bool(stats.get("success", False)) and np.all(np.isfinite(u)):
            return u, stats, "previous"
        jacobian = "own"
    else:
        jacobian = None
    engine = built_solver(system, solver)
    u = np.asarray(engine(u0, *args)).ravel()
    return u, engine.stats(), jacobian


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


def _assemble(ode, system, tr, sv, backend, floquet_method, u, p_fixed, args, stats, wall, error, free,
              conditions, bound_checks, tangent=None, phases=None, evals=None, error_estimate="lazy", known=None
              ) -> PeriodicSolution:
    converged = bool(stats.get("success", False)) and error is None
    status = str(stats.get("return_status", "error" if error else "unknown"))
    finite = bool(np.all(np.isfinite(u)))
    w, T, z = system.split(u)
    pv = np.asarray(p_fixed, dtype=float).copy()
    if system.free_idx:
        pv[list(system.free_idx)] = z
    T = None if T is None else float(T * args[3])
    known = known or {}
    if not finite:
        resid = float("inf")
    elif "residual" in known:
        resid = float(known["residual"])
    else:
        resid = float(np.max(np.abs(np.asarray(system.F(u, *args)))))
    problems = [f"evaluation failed: {error}"] if error else []
    avg = (dict(zip(ode.average_names, (float(v) for v in known["means"])))
           if "means" in known and ode.nq else None)
    phases = dict(phases or {})
    factors = None
    if tangent is not None and finite:
        factors = system.disc.floquet_factors(tangent.J[: system.nw, : system.nw])
    t0 = time.perf_counter()
    sol = solution_from_unknowns(ode, tr, w, pv, T, backend=backend, solver=sv, converged=converged,
                                 status=status, iterations=int(stats.get("iter_count", -1)), solve_time_s=wall,
                                 residual=resid, free=free, conditions=conditions, floquet_method=floquet_method,
                                 bounds=bound_checks, problems=problems, factors=factors, averages=avg)
    phases["multipliers"] = time.perf_counter() - t0
    sol.tangent = tangent
    sol.evaluations = dict(evals or {})
    sol.phases = phases
    if error_estimate and sol.success and tangent is not None:
        sol._estimator = lambda: richardson_estimate(system, u, args, tangent, sol)
        if error_estimate != "lazy":
            sol.error_estimate  # noqa: B018 -- evaluate now
    return sol


def richardson_estimate(system, u, args, tangent, sol) -> dict | None:
    """Richardson estimate of the discretisation error of a multiple-shooting solution.

    The same system on the refined mesh (2 M RK4 steps per interval) is solved from the solution by one Newton
    step with the solution's own factorisation (its error is O(h^8): the two Jacobians differ by O(h^4)); with the
    refined multipliers mu_f and averages q_f, RK4's order q = 4 gives the estimates |mu - mu_f| / (1 - 2^-q)
    (largest over the multipliers, matched by distance) and |q - q_f| / (1 - 2^-q) of the errors of mu and q.
    Refining rather than coarsening keeps the comparison in the asymptotic range (a coarser mesh can be far from it
    and then under- or over-estimate).  Costs one refined residual and one refined set of interval Jacobians (about
    two Jacobian evaluations of the solve); None for other transcriptions.
    """
    tr = sol.transcription
    if not isinstance(tr, MultipleShooting):
        return None
    from .system import periodic_system

    fine = MultipleShooting(tr.intervals, 2 * tr.steps, tr.mesh)
    fsys = periodic_system(system.ode, fine, sol.backend, system.free_idx, system.cond_names, system.phase)
    try:
        du = tangent.lu.solve(np.asarray(fsys.residual_fn()(u, *args)).ravel())
        uf = u - du
        w, T, z = fsys.split(uf)
        pv = sol.param_vector.copy()
        if fsys.free_idx:
            pv[list(fsys.free_idx)] = z
        Tf = sol.period if T is None else float(T * args[3])
        disc = fsys.disc
        ns = system.ode.ns
        Jm, qm = fsys.sensitivities_fn()(w, pv, Tf)
        J, qf = np.asarray(Jm), np.asarray(qm).ravel()
        muf = floquet.multipliers([J[:, ns * k:ns * (k + 1)] for k in range(disc.N)], sol.floquet_method).multipliers
    except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError):
        return None
    r = fine.steps / tr.steps
    denom = 1.0 - r ** (-tr.order)
    dmu = max((float(np.min(np.abs(muf - m))) for m in sol.multipliers), default=0.0)
    avg = {k: abs(sol.averages[k] - float(qf[i])) / denom for i, k in enumerate(system.ode.average_names)}
    return {"multipliers": dmu / denom, "averages": avg, "refined": fine.describe(), "ratio": r,
            "order": tr.order}


def solution_from_unknowns(ode: PeriodicODE, transcription, w, p, period: float | None = None, *,
                           backend: str = "vm", solver=None, converged: bool = True, status: str = "given",
                           iterations: int = 0, solve_time_s: float = 0.0, residual: float | None = None,
                           free: Sequence[str] = (), conditions: Mapping[str, float] | None = None,
                           floquet_method: str = "schur", bounds=(), problems=(), factors=None, averages=None
                           ) -> PeriodicSolution:
    """A :class:`PeriodicSolution` -- multipliers, averages, success -- from a transcription's unknowns.

    For NLPs built on the engine's building blocks (e.g. a design optimisation whose unknowns include w): the
    orbit (w, p, T) is evaluated exactly as :func:`solve_periodic` evaluates its own solutions.  ``period`` is
    required for autonomous ODEs (forced: T(p)); ``residual`` defaults to the transcription's residual at (w, p, T);
    ``bounds`` is a sequence of (name, lo, hi) checked on the solution; ``factors`` the interval Jacobians if
    they are known already (e.g. blocks of the system Jacobian at the solution), else they are computed; likewise
    ``averages`` ({name: value}).
    """
    from .system import discretisation

    tr = transcription_from(transcription)
    disc = discretisation(ode, tr, backend)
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
    known_avg = averages
    averages = {k: float("nan") for k in ode.average_names}
    problems = list(problems)
    if finite:
        try:
            if factors is None:
                J = np.asarray(disc.interval_jacobians(w, pv, T))
                factors = [J[:, ns * k:ns * (k + 1)] for k in range(disc.N)]
            fl = floquet.multipliers(factors, floquet_method)
            mu, vecs, M = fl.multipliers, fl.eigenvectors, fl.monodromy
            if ode.autonomous_kind:
                x0 = disc.initial_state(w)
                triv = floquet.trivial_index(fl, np.asarray(disc.f(x0, 0.0, pv, T)[0]).ravel())
        except (FloatingPointError, ValueError, np.linalg.LinAlgError, RuntimeError) as err:
            problems.append(f"multipliers not computable: {err}")
        if ode.nq:
            averages = (dict(known_avg) if known_avg is not None else
                        dict(zip(ode.average_names, (float(v) for v in np.asarray(disc.averages(w, pv, T)).ravel()))))
    for name, lo, hi in bounds:
        v = T if name == PERIOD else pv[ode.param_names.index(name)]
        if finite and not lo - 1e-9 * max(1.0, abs(lo)) <= v <= hi + 1e-9 * max(1.0, abs(hi)):
            problems.append(f"{name} = {v:.10g} left its bounds [{lo:.10g}, {hi:.10g}]")
    success = converged and finite and residual <= RESIDUAL_TOL and not problems
    if success:
        message = f"{status}: converged in {iterations} iterations, residual {residual:.1e}"
    elif converged and finite and residual > RESIDUAL_TOL:
        message = f"{status}; rejected: residual {residual:.2e} exceeds {RESIDUAL_TOL:g}"
    elif not converged or not finite:
        message = f"solver did not converge: {status} (residual {residual:.2e})"
    else:
        message = status
    if problems:
        message += "; " + "; ".join(problems)
    return PeriodicSolution(
        success=bool(success), status=status, message=message, period=float(T),
        x0=disc.initial_state(w) if finite else np.full(ns, np.nan), multipliers=mu, trivial_index=triv,
        eigenvectors=vecs, monodromy=M, factors=factors, residual=float(residual), params=ode.param_dict(pv),
        averages=averages, free=tuple(free), conditions=dict(conditions or {}), iterations=int(iterations),
        solve_time_s=float(solve_time_s), transcription=tr, solver=solver if solver is not None else Newton(),
        backend=backend, floquet_method=floquet_method, ode=ode, w=w)
