"""Equilibria of an autonomous ODE and their linear stability: :func:`solve_equilibrium` -> :class:`Equilibrium`.

An equilibrium of ``dx/dt = f(x, p)`` (a :meth:`PeriodicODE.autonomous <flycas.periodic.PeriodicODE.autonomous>`
ODE) is a root of f at fixed parameters.  It is solved by CasADi's Newton rootfinder (plugin ``'newton'``: full
Newton with a line search and the exact Jacobian by algorithmic differentiation) on the *scaled* residual

    r(x) = f(x, p) / s,        s = ``ode.state_scale``,

and accepted only when the residual measured afterwards, ``max_i |f_i(x, p)| / s_i`` (units: 1 / the time unit of
f), is at most the tolerance the caller asked for -- the solver's own success flag is never enough.  Its stability
is that of the Jacobian J = df/dx at the root (LAPACK's ``geev`` through NumPy): the eigenvalues lambda_i with
their right eigenvectors (columns of unit 2-norm, in the ODE's own coordinates), sorted by decreasing real part,
and the numbers of eigenvalues in the open right half plane -- real and complex ones separately, as the
continuation of :mod:`flycas.periodic.equilibrium_continuation` counts them to detect bifurcations.  LAPACK returns
the eigenvalues of a real matrix as exact conjugate pairs and real eigenvalues with a zero imaginary part, so
"real" means ``Im lambda == 0``.

A result is plain data (NumPy arrays, floats, strings; no CasADi object): it pickles, and :meth:`Equilibrium.to_dict`
/ :meth:`Equilibrium.from_dict` round-trip it through JSON.  A failed solve is a result with ``success=False``, a
status and a message, never an exception; bad input raises :class:`~flycas.errors.FlycasError` before any work.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..errors import FlycasError
from .equilibrium_forms import check_autonomous, forms
from .ode import PeriodicODE

__all__ = ["Equilibrium", "solve_equilibrium", "spectrum", "scaled_residual", "complex_to_json",
           "complex_from_json", "number", "state_vector", "spectrum_at", "EQUILIBRIUM_TOL"]

EQUILIBRIUM_TOL = 1e-12
"""Default bound on the measured scaled residual max_i |f_i| / s_i of an accepted equilibrium."""


def complex_to_json(z) -> dict:
    """A complex array as {'re': nested list, 'im': nested list} (JSON has no complex numbers)."""
    z = np.asarray(z, dtype=complex)
    return {"re": z.real.tolist(), "im": z.imag.tolist()}


def complex_from_json(d) -> np.ndarray:
    return np.asarray(d["re"], dtype=float) + 1j * np.asarray(d["im"], dtype=float)


def number(v) -> float:
    """float(v), with None (a non-finite number written as JSON null) read as nan."""
    return float("nan") if v is None else float(v)


def spectrum(J) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (sorted by decreasing real part, then decreasing imaginary part) and right eigenvectors
    (columns, unit 2-norm) of a real square matrix."""
    lam, V = np.linalg.eig(np.asarray(J, dtype=float))
    order = np.lexsort((-lam.imag, -lam.real))
    return lam[order], V[:, order]


def spectrum_at(ode: PeriodicODE, x, p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(J, eigenvalues, eigenvectors) of df/dx at (x, p); NaN arrays where x or J is not finite."""
    n = ode.ns
    x = np.asarray(x, dtype=float)
    J = forms(ode).jacobian(x, p) if np.all(np.isfinite(x)) and np.all(np.isfinite(p)) else np.full((n, n), np.nan)
    if np.all(np.isfinite(J)):
        return (J, *spectrum(J))
    return J, np.full(n, np.nan + 0j), np.full((n, n), np.nan + 0j)


def counts(lam) -> tuple[int, int]:
    """(real, complex) numbers of eigenvalues with a positive real part (module docstring: real = Im == 0)."""
    lam = np.asarray(lam, dtype=complex)
    pos = lam.real > 0
    return int(np.sum(pos & (lam.imag == 0))), int(np.sum(pos & (lam.imag != 0)))


def state_vector(ode: PeriodicODE, guess, what: str = "guess") -> np.ndarray:
    """(ns,) state from a sequence, a {state name: value} dict or an :class:`Equilibrium`."""
    if isinstance(guess, Equilibrium):
        if guess.state_names != ode.state_names:
            raise FlycasError(f"{what}: an equilibrium of an ODE with states {list(guess.state_names)}")
        return np.array(guess.x, dtype=float)
    if isinstance(guess, Mapping):
        unknown = [k for k in guess if k not in ode.state_names]
        if unknown:
            raise FlycasError(f"{what}: unknown state {unknown[0]!r} (states: {', '.join(ode.state_names)})")
        missing = [k for k in ode.state_names if k not in guess]
        if missing:
            raise FlycasError(f"{what}: no value for the state(s) {', '.join(missing)}")
        x = np.array([float(guess[k]) for k in ode.state_names])
    else:
        try:
            x = np.asarray(guess, dtype=float).ravel()
        except (TypeError, ValueError):
            raise FlycasError(f"{what}: expected {ode.ns} numbers, got {guess!r}") from None
        if x.shape != (ode.ns,):
            raise FlycasError(f"{what}: expected {ode.ns} values ({', '.join(ode.state_names)}), got shape "
                              f"{np.shape(guess)}")
    if not np.all(np.isfinite(x)):
        raise FlycasError(f"{what}: every state must be finite, got {x.tolist()}")
    return x


def check_tol(tol, what: str = "tol") -> float:
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (0 < tol < 1) or tol != tol:
        raise FlycasError(f"{what} = {tol!r}: expected a number in (0, 1) (a bound on the scaled residual)")
    return float(tol)


def check_iterations(max_iter, what: str = "max_iter") -> int:
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or not 1 <= max_iter <= 10000:
        raise FlycasError(f"{what} = {max_iter!r}: expected an integer in [1, 10000]")
    return int(max_iter)


@dataclass
class Equilibrium:
    """An equilibrium of an autonomous ODE and its linear stability (``OptimizeResult``-like; module docstring).

    Attributes
    ----------
    success : the solver returned, everything is finite and the measured residual is at most ``tol``
    status : 'converged', 'residual_above_tol', 'not_finite' or 'solver_error';  message : a sentence
    x : (ns,) the state (the ODE's units)
    params : {name: value} every parameter
    residual : max_i |f_i(x, p)| / state_scale_i measured at ``x`` (1 / the time unit of f)
    tol : the tolerance it was accepted against
    eigenvalues : (ns,) complex, sorted by decreasing real part;  eigenvectors : (ns, ns) complex, columns
    jacobian : (ns, ns) df/dx at x
    n_unstable_real, n_unstable_complex : eigenvalues with Re > 0 that are real / not real
    iterations, solve_time_s : Newton iterations and the wall time of the solve
    state_names, param_names : the ODE's names;  ode_digest : the ODE's content digest (which ODE this belongs to)
    """

    success: bool
    status: str
    message: str
    x: np.ndarray
    params: dict[str, float]
    residual: float
    tol: float
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray = field(repr=False)
    jacobian: np.ndarray = field(repr=False)
    n_unstable_real: int
    n_unstable_complex: int
    iterations: int
    solve_time_s: float
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    ode_digest: str = field(repr=False)

    @property
    def n_unstable(self) -> int:
        """Eigenvalues in the open right half plane."""
        return self.n_unstable_real + self.n_unstable_complex

    @property
    def max_real_part(self) -> float:
        return float(np.max(self.eigenvalues.real)) if len(self.eigenvalues) else float("nan")

    @property
    def stable(self) -> bool:
        """Every eigenvalue in the open left half plane (asymptotic stability)."""
        return bool(self.max_real_part < 0)

    @property
    def param_vector(self) -> np.ndarray:
        return np.array([self.params[k] for k in self.param_names])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (complex arrays as {'re', 'im'})."""
        return {"success": bool(self.success), "status": self.status, "message": self.message,
                "x": [float(v) for v in self.x], "params": dict(self.params), "residual": float(self.residual),
                "tol": float(self.tol), "eigenvalues": complex_to_json(self.eigenvalues),
                "eigenvectors": complex_to_json(self.eigenvectors), "jacobian": np.asarray(self.jacobian).tolist(),
                "n_unstable_real": int(self.n_unstable_real), "n_unstable_complex": int(self.n_unstable_complex),
                "stable": self.stable, "iterations": int(self.iterations),
                "solve_time_s": float(self.solve_time_s), "state_names": list(self.state_names),
                "param_names": list(self.param_names), "ode_digest": self.ode_digest}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Equilibrium":
        n = len(d["x"])
        return cls(success=bool(d["success"]), status=d["status"], message=d["message"],
                   x=np.asarray(d["x"], dtype=float), params={k: float(v) for k, v in d["params"].items()},
                   residual=number(d["residual"]), tol=float(d["tol"]),
                   eigenvalues=complex_from_json(d["eigenvalues"]).reshape(n),
                   eigenvectors=complex_from_json(d["eigenvectors"]).reshape(n, n),
                   jacobian=np.asarray(d["jacobian"], dtype=float).reshape(n, n),
                   n_unstable_real=int(d["n_unstable_real"]), n_unstable_complex=int(d["n_unstable_complex"]),
                   iterations=int(d["iterations"]), solve_time_s=float(d["solve_time_s"]),
                   state_names=tuple(d["state_names"]), param_names=tuple(d["param_names"]),
                   ode_digest=d["ode_digest"])


def scaled_residual(ode: PeriodicODE, x, p) -> float:
    """max_i |f_i(x, p)| / state_scale_i (inf if not finite)."""
    r = forms(ode).rhs(x, p) / ode.state_scale
    return float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else float("inf")


def analysed(ode: PeriodicODE, x, p, *, residual: float, tol: float, iterations: int, solve_time_s: float,
             solver_ok: bool = True, solver_message: str = "") -> Equilibrium:
    """The :class:`Equilibrium` record of a computed point: its spectrum and the acceptance rule (module
    docstring)."""
    x = np.asarray(x, dtype=float)
    J, lam, V = spectrum_at(ode, x, p)
    nr, nc = counts(lam)
    finite = bool(np.all(np.isfinite(x)) and np.isfinite(residual) and np.all(np.isfinite(lam)))
    if not finite:
        status, msg = "not_finite", "the solve produced non-finite values"
    elif not solver_ok:
        status, msg = "solver_error", f"the Newton solver failed ({solver_message})"
    elif residual > tol:
        status, msg = "residual_above_tol", (f"the scaled residual {residual:.2e} exceeds the tolerance {tol:.1e}"
                                             + (f" ({solver_message})" if solver_message else ""))
    else:
        status = "converged"
        kind = "stable" if np.max(lam.real) < 0 else f"unstable ({nr + nc} eigenvalue(s) with Re > 0)"
        msg = f"converged in {iterations} iterations, scaled residual {residual:.1e}; {kind}"
    return Equilibrium(success=status == "converged", status=status, message=msg, x=x,
                       params=ode.param_dict(p), residual=float(residual), tol=float(tol), eigenvalues=lam,
                       eigenvectors=V, jacobian=J, n_unstable_real=nr, n_unstable_complex=nc,
                       iterations=int(iterations), solve_time_s=float(solve_time_s), state_names=ode.state_names,
                       param_names=ode.param_names, ode_digest=ode.digest)


@functools.lru_cache(maxsize=32)
def _newton(ode: PeriodicODE, tol: float, max_iter: int) -> ca.Function:
    """CasADi's Newton rootfinder on the scaled residual r(xs) = f(s * xs, p) / s in the scaled state xs."""
    fm = forms(ode)
    Sym = fm.sym
    xs, p = Sym.sym("xs", ode.ns), Sym.sym("p", ode.n_p)
    s = ca.DM(ode.state_scale)
    g = ca.Function("equilibrium_residual", [xs, p], [fm.f(s * xs, p) / s])
    return ca.rootfinder("equilibrium_newton", "newton", g,
                         {"abstol": tol, "abstolStep": 1e-15, "max_iter": max_iter, "error_on_fail": False})


def solve_equilibrium(ode: PeriodicODE, params=None, guess=None, *, tol: float = EQUILIBRIUM_TOL,
                      max_iter: int = 50) -> Equilibrium:
    """An equilibrium f(x, p) = 0 of the autonomous ``ode`` near ``guess``, with its eigenvalues (module docstring).

    Parameters
    ----------
    ode : PeriodicODE, autonomous
    params : {name: value} (or a vector in the order of ``ode.param_names``)
    guess : the initial state: (ns,) values, a {state name: value} dict, or an Equilibrium (warm start)
    tol : accept the root only if max_i |f_i(x, p)| / state_scale_i <= tol, measured after the solve
    max_iter : Newton iteration limit

    Returns
    -------
    Equilibrium (``success=False`` with status and message when the solve fails; never raises for a failed solve)

    Examples
    --------
    >>> import casadi as ca
    >>> from flycas.periodic import PeriodicODE, solve_equilibrium
    >>> x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    >>> f = ca.Function("brusselator", [x, p], [ca.vertcat(p[0] - (p[1] + 1) * x[0] + x[0]**2 * x[1],
    ...                                                    p[1] * x[0] - x[0]**2 * x[1])])
    >>> ode = PeriodicODE.autonomous(f, ["u", "v"], ["a", "b"])
    >>> eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, guess=[1.2, 1.2])
    >>> eq.success, eq.x.round(12).tolist(), eq.stable
    (True, [1.0, 1.5], True)
    """
    check_autonomous(ode)
    tol = check_tol(tol)
    max_iter = check_iterations(max_iter)
    p = ode.param_vector(params)
    if guess is None:
        raise FlycasError("guess: an equilibrium needs an initial state (ns values or {state: value})")
    x0 = state_vector(ode, guess)
    engine = _newton(ode, tol, max_iter)
    t0 = time.perf_counter()
    ok, note = True, ""
    try:
        xs = np.asarray(engine(x0 / ode.state_scale, p), dtype=float).ravel()
        stats = engine.stats()
        iters = int(stats.get("iter_count", -1))
        if not stats.get("success", False):
            note = f"the solver reports {stats.get('return_status', 'no convergence')!r} after {iters} iterations"
    except RuntimeError as err:
        xs, iters, ok, note = np.full(ode.ns, np.nan), 0, False, str(err).strip().splitlines()[0][:200]
    elapsed = time.perf_counter() - t0
    x = xs * ode.state_scale
    res = scaled_residual(ode, x, p) if np.all(np.isfinite(x)) else math.inf
    return analysed(ode, x, p, residual=res, tol=tol, iterations=iters, solve_time_s=elapsed, solver_ok=ok,
                    solver_message=note)
