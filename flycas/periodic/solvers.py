"""The solvers of the square periodic system F(u) = 0: CasADi's Newton rootfinder and IPOPT.

:class:`Newton`
    CasADi's ``rootfinder`` on F with the exact sparse Jacobian of F (AD; with the 'c' backend compiled to C) as
    its ``jacobian_function``: the plugin ``'kinsol'`` (SUNDIALS KINSOL, modified Newton with a dense LU and a line
    search) or ``'newton'`` (CasADi's full Newton, sparse LU).  ``plugin='auto'`` (default) takes KINSOL for warm
    starts -- each solve of a sweep or a continuation starts from the previous solution's tangent predictor
    (:mod:`flycas.periodic.tangent`) -- on systems up to :data:`KINSOL_MAX_UNKNOWNS` unknowns, and CasADi's Newton
    otherwise (measured in ``benchmarks/newton_plugins.py``: KINSOL 1.9 x faster warm on the fly, but it fails from
    3 of 15 cold starts where full Newton converges).  A warm KINSOL solve iterates with the exact Jacobian at the
    previous solution (computed there for its Floquet factors) instead of a new one at the predictor, and repeats
    the solve with a new Jacobian only if that fails.  No globalisation beyond the line search: from a poor guess
    either may fail -- use IPOPT there.
:class:`Ipopt`
    IPOPT (interior point, with MUMPS) on the feasibility NLP ``min 0 s.t. F(u) = 0`` with optional bounds on the
    free parameters; its filter line search makes it robust from cold starts.  Exact constraint Jacobian; the
    Hessian of the Lagrangian by IPOPT's limited-memory quasi-Newton update (the compiled right-hand sides carry
    first derivatives only).  ``options`` passes any IPOPT option through (names as in the IPOPT manual, e.g.
    ``{"mu_strategy": "adaptive"}``).

Tolerances: ``tol`` is the bound on the infinity norm of the scaled residual (states divided by the ODE's state
scale), i.e. a relative accuracy of the orbit's continuity and periodicity equations.  CasADi and IPOPT are not
thread-safe: run parallel solves in processes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca

from ..errors import FlycasError

__all__ = ["Newton", "NEWTON_PLUGINS", "KINSOL_MAX_UNKNOWNS", "Ipopt", "solver_from"]


def _positive(owner: str, name: str, value, integer: bool = False) -> None:
    ok = isinstance(value, int) and not isinstance(value, bool) if integer else isinstance(value, (int, float))
    if not ok or not value > 0 or value != value:
        raise FlycasError(f"{owner}.{name} = {value!r}: expected a positive {'integer' if integer else 'number'}")


NEWTON_PLUGINS = ("auto", "kinsol", "newton")

KINSOL_MAX_UNKNOWNS = 400
"""'auto' uses KINSOL (dense LU) only for systems up to this size: beyond it the dense factorisation costs more
than CasADi's sparse one saves (measured: ``benchmarks/newton_plugins.py``)."""


@dataclass(frozen=True)
class Newton:
    """Newton's method by CasADi's ``rootfinder`` on the square system (module docstring).

    Parameters
    ----------
    tol : float
        Stop when the infinity norm of the scaled residual is below this.
    max_iter : int
        Iteration limit.
    plugin : {'auto', 'kinsol', 'newton'}
        'kinsol' (SUNDIALS KINSOL: modified Newton, which keeps a Jacobian over several iterations, with a dense LU
        and a line search; from a warm start it keeps the previous solution's Jacobian, and repeats the solve with
        Jacobians of its own only if that fails), 'newton' (CasADi's own full Newton with a sparse LU and a line
        search, a new Jacobian every iteration), or 'auto' (default): KINSOL from a warm start (a neighbouring solution's tangent
        predictor, inside the region of fast convergence, where reusing the Jacobian saves most of the cost) on
        systems of at most :data:`KINSOL_MAX_UNKNOWNS` unknowns, CasADi's Newton otherwise (from a cold guess
        KINSOL's step bound makes it fail where full Newton converges: ``benchmarks/newton_plugins.py``).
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

    def resolved(self, nu: int, warm: bool) -> "Newton":
        """The solver with a concrete plugin for a system of ``nu`` unknowns from a warm or a cold start."""
        if self.plugin != "auto":
            return self
        plugin = "kinsol" if warm and nu <= KINSOL_MAX_UNKNOWNS else "newton"
        return Newton(self.tol, self.max_iter, plugin)

    def build(self, system, given_jacobian: bool = False) -> ca.Function:
        """CasADi's rootfinder on the system's residual, its Jacobian from ``system.newton_jacobian()`` (both
        compiled with the 'c' backend); 'auto' builds CasADi's Newton.

        ``given_jacobian`` (KINSOL only): the rootfinder takes one more input, the nonzeros of a matrix that KINSOL
        uses in place of dF/du (``system.given_jacobian_fns()``) -- in a continuation the exact Jacobian at the
        previous solution, which :func:`~flycas.periodic.tangent.tangent_at` has computed anyway.  The residual
        is exact, so the root is the same to the tolerance; only the rate of convergence is linear instead of
        quadratic (modified Newton, which KINSOL does by design), and the step's own Jacobian is saved."""
        if self.plugin == "auto":
            return Newton(self.tol, self.max_iter, "newton").build(system, given_jacobian)
        opts = {"abstol": self.tol, "max_iter": self.max_iter, "error_on_fail": False,
                "jacobian_function": system.newton_jacobian()}
        if self.plugin == "kinsol":
            opts.update({"linear_solver_type": "dense", "disable_internal_warnings": True})
        else:
            opts["abstolStep"] = 1e-14
        if given_jacobian:
            if self.plugin != "kinsol":
                raise FlycasError(f"Newton(plugin={self.plugin!r}): a given Jacobian needs plugin='kinsol'")
            residual, opts["jacobian_function"] = system.given_jacobian_fns()
            return ca.rootfinder("periodic_kinsol_given_jacobian", "kinsol", residual, opts)
        return ca.rootfinder("periodic_newton", self.plugin, system.residual_fn(), opts)


@dataclass(frozen=True)
class Ipopt:
    """IPOPT on the feasibility NLP (module docstring).

    tol : IPOPT's ``tol`` and ``constr_viol_tol``;  max_iter : iteration limit;  print_level : IPOPT's (0 = silent)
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


def solver_from(obj):
    """A solver object from None (IPOPT), 'ipopt', 'newton', or an instance."""
    if obj is None or obj == "ipopt":
        return Ipopt()
    if obj == "newton":
        return Newton()
    if isinstance(obj, (Ipopt, Newton)):
        return obj
    raise FlycasError(f"solver {obj!r}: expected Newton(...), Ipopt(...), 'newton' or 'ipopt'")
