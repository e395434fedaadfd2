"""The solvers of the square system F(u) = 0 (:mod:`flycas.periodic.system`) and the one acceptance rule.

:class:`Newton`
    CasADi's ``rootfinder`` on F with the exact sparse Jacobian (the chain rule for multiple shooting, AD otherwise;
    compiled with the 'c' backend).  ``plugin='newton'`` (and ``'auto'``, the default) is CasADi's own Newton method
    with a sparse LU and a backtracking line search on max|F|; its ``max_iter`` is the number of Jacobian
    evaluations (iterations).  From a warm start -- a neighbouring solution of the same system, whose Jacobian is
    still in the solver session (:mod:`flycas.periodic.session`) -- it first runs the *chord* iteration (modified
    Newton) with that Jacobian, which evaluates no Jacobian at all and converges linearly from the tangent
    predictor, and repeats the solve with Jacobians of its own only if that fails.  ``plugin='kinsol'`` is SUNDIALS
    KINSOL (dense LU, modified Newton, ``strategy='linesearch'``).  CasADi's KINSOL interface passes its
    ``max_iter`` option to ``KINSetMaxNewtonStep`` (a step *length*), so flycas does not pass it: KINSOL keeps its own
    limit of 200 iterations, its iteration count is read from KINSOL's printed report, and a solve that needed more
    than ``max_iter`` iterations is rejected (status ``max_iter``).
:class:`Ipopt`
    IPOPT (interior point, with MUMPS) on the feasibility NLP ``min 0 s.t. F(u) = 0`` with optional bounds on the
    free parameters and a lower bound on the period; its filter line search makes it robust from cold starts.
    Exact constraint Jacobian; the Hessian of the Lagrangian by IPOPT's limited-memory quasi-Newton update.
    ``options`` passes any IPOPT option through (names as in the IPOPT manual).

The acceptance rule (:func:`accept`), the same for every result of the engine -- an orbit, a continuation
corrector, a location trial, a landing on a value, a warm start: a solution is accepted only if the infinity norm
of its scaled residual, *measured* after the solver returned, is at most the tolerance the user asked for
(``Newton.tol``, ``Ipopt.tol``, ``ContinuationOptions.newton_tol``).  The solver's own flag is recorded but not
trusted: CasADi's Newton also stops on a small step (``abstolStep``) and calls that success.  When the measured
residual is above the tolerance, one full Newton step with the exact Jacobian at the solution -- which is evaluated
there anyway, for the multipliers -- polishes it, and the polished point is accepted if its measured residual is
within the tolerance.  :data:`RESIDUAL_TOL` is no acceptance rule: it is the diagnostic bound above which a
residual counts as "not a solution at all" in messages.

Tolerances are bounds on the infinity norm of the scaled residual (states divided by the ODE's state scale), i.e. a
relative accuracy of the continuity and periodicity equations -- not the accuracy of the orbit, which the
discretisation error bounds (:mod:`flycas.periodic.accuracy`).  CasADi and IPOPT are not thread-safe: run parallel
solves in processes.
"""

from __future__ import annotations

import contextlib
import io
import logging
import re
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..errors import FlycasError

__all__ = ["Newton", "NEWTON_PLUGINS", "Ipopt", "solver_from", "RESIDUAL_TOL", "SolverRun", "run_solver",
           "accept", "captured", "built_solver", "optimisation_solver"]

log = logging.getLogger("flycas.periodic")

RESIDUAL_TOL = 1e-6
"""A diagnostic bound, not the acceptance rule (module docstring): a measured residual above it means the point is
not a solution at all (messages say 'did not converge' rather than 'not within the tolerance')."""

NEWTON_PLUGINS = ("auto", "newton", "kinsol")
KINSOL_MAX_ITER = 200  # KINSOL's own default limit (KINSetNumMaxIters), which CasADi leaves in place


def _positive(owner: str, name: str, value, integer: bool = False) -> None:
    ok = isinstance(value, int) and not isinstance(value, bool) if integer else isinstance(value, (int, float))
    if not ok or not value > 0 or value != value:
        raise FlycasError(f"{owner}.{name} = {value!r}: expected a positive {'integer' if integer else 'number'}")


@dataclass(frozen=True)
class Newton:
    """Newton's method by CasADi's ``rootfinder`` on the square system (module docstring).

    Parameters
    ----------
    tol : float
        A solution is accepted only if the infinity norm of its scaled residual, measured after the solve, is at
        most this (module docstring: the acceptance rule).
    max_iter : int
        Iteration limit (Jacobian evaluations of CasADi's Newton; KINSOL's reported iterations).
    plugin : {'auto', 'newton', 'kinsol'}
        'newton' (and 'auto', the default): CasADi's Newton with a line search, a chord iteration with the previous
        solution's Jacobian first from a warm start; 'kinsol': SUNDIALS KINSOL with a line search (module
        docstring on its iteration limit).
    """

    tol: float = 1e-12
    max_iter: int = 50
    plugin: str = "auto"

    def __post_init__(self) -> None:
        _positive("Newton", "tol", self.tol)
        _positive("Newton", "max_iter", self.max_iter, integer=True)
        if self.plugin not in NEWTON_PLUGINS:
            raise FlycasError(f"Newton.plugin = {self.plugin!r}: expected one of {', '.join(NEWTON_PLUGINS)}")

    @property
    def key(self) -> tuple:
        return ("newton", float(self.tol), int(self.max_iter), self.plugin)

    def describe(self) -> dict:
        return {"type": "Newton", "tol": self.tol, "max_iter": self.max_iter, "plugin": self.plugin}

    @property
    def concrete_plugin(self) -> str:
        return "newton" if self.plugin == "auto" else self.plugin

    def build(self, system, given_jacobian: bool = False) -> ca.Function:
        """CasADi's rootfinder on the system's residual with ``system.newton_jacobian()``; ``given_jacobian``: the
        rootfinder takes one more input, the nonzeros of the matrix it iterates with in place of dF/du
        (``system.given_jacobian_fns()``, the chord iteration)."""
        plugin = self.concrete_plugin
        if plugin == "kinsol":
            opts = {"abstol": self.tol, "error_on_fail": False, "linear_solver_type": "dense",
                    "strategy": "linesearch", "print_level": 1}
        else:
            # the chord iteration from a warm start runs without the line search: its step is not a Newton step,
            # and from inside the region of fast convergence a line search only adds residual evaluations
            opts = {"abstol": self.tol, "abstolStep": 1e-16, "max_iter": self.max_iter, "error_on_fail": False,
                    "line_search": not given_jacobian}
        if given_jacobian:
            residual, jac = system.given_jacobian_fns()
            if plugin == "kinsol":
                jac = ca.Function("given_jac_only", [jac.mx_in(i) for i in range(jac.n_in())],
                                  [jac(*jac.mx_in())[0]], [jac.name_in(i) for i in range(jac.n_in())], ["jac"])
            opts["jacobian_function"] = jac
            return ca.rootfinder(f"periodic_{plugin}_chord", plugin, residual, opts)
        jac = system.newton_jacobian()
        if plugin == "kinsol":
            jac = ca.Function("jac_only", [jac.mx_in(i) for i in range(jac.n_in())], [jac(*jac.mx_in())[0]],
                              [jac.name_in(i) for i in range(jac.n_in())], ["jac"])
        opts["jacobian_function"] = jac
        return ca.rootfinder(f"periodic_{plugin}", plugin, system.residual_fn(), opts)


@dataclass(frozen=True)
class Ipopt:
    """IPOPT on the feasibility NLP (module docstring).

    tol : the acceptance tolerance on the measured scaled residual, and IPOPT's ``tol`` and ``constr_viol_tol``
    max_iter : iteration limit;  print_level : IPOPT's (0 = silent)
    linear_solver : IPOPT's linear solver ('mumps' ships with CasADi)
    options : further IPOPT options, passed through (a dict; names without the ``ipopt.`` prefix)
    """

    tol: float = 1e-12
    max_iter: int = 200
    print_level: int = 0
    linear_solver: str = "mumps"
    options: Any = field(default=())

    def __post_init__(self) -> None:
        _positive("Ipopt", "tol", self.tol)
        _positive("Ipopt", "max_iter", self.max_iter, integer=True)
        if not isinstance(self.print_level, int) or not 0 <= self.print_level <= 12:
            raise FlycasError(f"Ipopt.print_level = {self.print_level!r}: expected an integer in [0, 12]")
        opts = self.options
        if isinstance(opts, Mapping):
            opts = tuple(sorted((str(k), v) for k, v in opts.items()))
        elif not isinstance(opts, tuple):
            raise FlycasError(f"Ipopt.options = {opts!r}: expected a dict of IPOPT options")
        object.__setattr__(self, "options", opts)

    @property
    def key(self) -> tuple:
        return ("ipopt", float(self.tol), int(self.max_iter), int(self.print_level), self.linear_solver,
                self.options)

    def describe(self) -> dict:
        d = {"type": "Ipopt", "tol": self.tol, "max_iter": self.max_iter, "print_level": self.print_level,
             "linear_solver": self.linear_solver}
        if self.options:
            d["options"] = dict(self.options)
        return d

    def nlp_options(self) -> dict:
        opts = {
            "ipopt.tol": self.tol,
            "ipopt.constr_viol_tol": self.tol,
            "ipopt.max_iter": self.max_iter,
            "ipopt.print_level": self.print_level,
            "ipopt.linear_solver": self.linear_solver,
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
        }
        for k, v in self.options:
            opts[k if k.startswith("ipopt.") else f"ipopt.{k}"] = v
        return opts

    def build(self, system) -> ca.Function:
        nlp = {"x": system.u_sym, "p": ca.vertcat(*system.param_syms), "f": 0, "g": system.G_sym}
        return ca.nlpsol("periodic_ipopt", "ipopt", nlp, self.nlp_options())


def optimisation_solver(name: str, nlp: dict, options: dict) -> ca.Function:
    """IPOPT (CasADi's nlpsol) on an optimisation NLP ``{x, p, f, g}`` built on the engine's discretisation -- a
    design NLP (:mod:`flycas.periodic.design_nlp`: an objective and a stability constraint, not a square system) --
    with IPOPT's ``options`` as given, so that the engine builds every nlpsol in this module."""
    return ca.nlpsol(name, "ipopt", nlp, options)


def solver_from(obj):
    """A solver object from None (IPOPT), 'ipopt', 'newton', or an instance."""
    if obj is None or obj == "ipopt":
        return Ipopt()
    if obj == "newton":
        return Newton()
    if isinstance(obj, (Ipopt, Newton)):
        return obj
    raise FlycasError(f"solver {obj!r}: expected Newton(...), Ipopt(...), 'newton' or 'ipopt'")


_built: dict = {}


def built_solver(system, solver, given_jacobian: bool = False):
    """The CasADi rootfinder / nlpsol of ``solver`` for ``system``, built once per (system content, solver); kept
    with the system object, so that it lives as long as the system's cache entry."""
    key = (solver.key, bool(given_jacobian))
    store = system.__dict__.setdefault("_solvers", {})
    if key not in store:
        store[key] = solver.build(system, given_jacobian=True) if given_jacobian else solver.build(system)
    return store[key]


# --- CasADi's and NumPy's warnings -------------------------------------------------------------------------------
_CASADI_LINE = re.compile(r"CasADi - \S+ \S+ WARNING\(\"?(.*?)\"?\) \[")


@contextlib.contextmanager
def captured(what: str):
    """Capture what CasADi prints during a solver call (per-evaluation warnings such as "NaN detected for output
    g" on overflowing trial steps, KINSOL's reports) and NumPy's floating-point warnings; the distinct CasADi
    warnings are logged once each on the ``flycas.periodic`` logger at DEBUG level with their count (the result
    of the call reports the failure, if any).  Yields a list that receives the captured text."""
    out, err = io.StringIO(), io.StringIO()
    box: list[str] = []
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), np.errstate(all="ignore"):
        yield box
    text = out.getvalue() + err.getvalue()
    box.append(text)
    counts: dict[str, int] = {}
    for line in text.splitlines():
        m = _CASADI_LINE.search(line)
        if m:
            msg = re.sub(r"\d+", "#", m.group(1))
            counts[msg] = counts.get(msg, 0) + 1
    for msg, n in counts.items():
        log.debug("%s: CasADi warned %d time%s: %s", what, n, "s" if n != 1 else "", msg)


# --- one solver run ----------------------------------------------------------------------------------------------
@dataclass
class SolverRun:
    """What a solver returned (before the acceptance rule).

    u : the returned unknowns;  solver_success : the solver's own flag;  solver_status : its return status
    iterations : its iteration count (-1 unknown);  jacobian : 'previous' (a chord iteration with a given Jacobian
    converged), 'own' (it failed and the solve was repeated with Jacobians of its own) or None (no given Jacobian)
    error : the message of an evaluation error inside CasADi, or None;  plugin : 'newton', 'kinsol' or 'ipopt'
    """

    u: np.ndarray
    solver_success: bool
    solver_status: str
    iterations: int
    jacobian: str | None
    error: str | None
    plugin: str


def _kinsol_iterations(text: str) -> int:
    """KINSOL's nonlinear iteration count from its printed report (print_level 1: a line 'nni = k' per step)."""
    found = re.findall(r"nni\s*=\s*(\d+)", text)
    return int(found[-1]) if found else -1


def run_solver(system, solver, u0, inputs, previous_jnz=None, lbx=None, ubx=None) -> SolverRun:
    """Run ``solver`` (Newton or Ipopt) on ``system`` from ``u0``; a Newton solve with ``previous_jnz`` (the
    previous solution's Jacobian nonzeros in ``system.jacobian_sparsity``) first iterates with that matrix."""
    args = inputs.args()
    u0 = np.asarray(u0, dtype=float)
    if isinstance(solver, Ipopt):
        engine = built_solver(system, solver)
        p = np.concatenate([np.atleast_1d(np.asarray(a, dtype=float)).ravel() for a in args])
        try:
            with captured("IPOPT"):
                out = engine(x0=u0, p=p, lbg=0, ubg=0,
                             lbx=-np.inf if lbx is None else lbx, ubx=np.inf if ubx is None else ubx)
        except RuntimeError as err:
            return SolverRun(np.full(system.nu, np.nan), False, "error", -1, None, _first_line(err), "ipopt")
        st = engine.stats()
        return SolverRun(np.asarray(out["x"]).ravel(), bool(st.get("success", False)),
                         str(st.get("return_status", "unknown")), int(st.get("iter_count", -1)), None, None, "ipopt")
    plugin = solver.concrete_plugin
    jacobian = None
    if previous_jnz is not None:
        engine = built_solver(system, solver, given_jacobian=True)
        try:
            with captured("chord") as box:
                u = np.asarray(engine(u0, *args, previous_jnz)).ravel()
            st = engine.stats()
            ok = bool(st.get("success", False)) and np.all(np.isfinite(u))
            if ok:
                # CasADi's Newton can report success for a chord iteration that diverged (its step test on
                # non-finite values): the measured residual decides, and a failed chord falls back to Newton
                F = np.asarray(system.residual_fn()(u, *args)).ravel()
                ok = accept(float(np.max(np.abs(F))) if F.size else 0.0, solver.tol)
        except RuntimeError:
            ok = False
        if ok:
            its = _kinsol_iterations(box[0]) if plugin == "kinsol" else int(st.get("iter_count", -1))
            return SolverRun(u, True, str(st.get("return_status", "success")), its, "previous", None, plugin)
        jacobian = "own"
    engine = built_solver(system, solver)
    try:
        with captured(f"Newton ({plugin})") as box:
            u = np.asarray(engine(u0, *args)).ravel()
    except RuntimeError as err:
        return SolverRun(np.full(system.nu, np.nan), False, "error", -1, jacobian, _first_line(err), plugin)
    st = engine.stats()
    success = bool(st.get("success", False))
    status = str(st.get("return_status") or ("success" if success else "solver_failed"))
    if plugin == "kinsol":
        its = _kinsol_iterations(box[0])
        if success and its > solver.max_iter:
            success, status = False, "max_iter"
    else:
        its = int(st.get("iter_count", -1))
    return SolverRun(u, success, status, its, jacobian, None, plugin)


def _first_line(err) -> str:
    return str(err).strip().splitlines()[0][:300] if str(err).strip() else type(err).__name__


def accept(residual: float, tol: float) -> bool:
    """The acceptance rule (module docstring): the measured residual is finite and at most ``tol``."""
    return bool(np.isfinite(residual) and residual <= tol)
