"""Folds (limit points, saddle-nodes) of equilibria: the defining system, its Newton solve, the normal form.

A fold of ``dx/dt = f(x, lambda)`` is an equilibrium where A = df/dx has a simple zero eigenvalue and the branch
of equilibria turns back in lambda.  :func:`locate_fold` finds one from a nearby guess by Newton (CasADi's
rootfinder, exact Jacobian) on the fully augmented system in (x, lambda, v), scaled states x_s = x / s::

    f(x, lambda) / s = 0          (ns)   the equilibrium
    A_s v = 0                     (ns)   v a null vector of A_s = diag(s)^-1 A diag(s)
    c . v - 1 = 0                 (1)    its scale (c: the guess's null vector)

-- 2 ns + 1 equations, regular at a fold with nonzero a and b below (Kuznetsov, *Elements of Applied Bifurcation
Theory*, 3rd ed., sec. 10.2.1).  With q = diag(s) v / |diag(s) v| the critical eigenvector, p the left one
(A^T p = 0, p . q = 1), the normal form on the centre manifold x = x* + y q + ... is

    dy/dt = b (lambda - lambda_F) + a y^2,   a = 1/2 p . B(q, q),   b = p . df/dlambda,

a != 0 (quadratic fold) and b != 0 (transversal: the branch turns; b = 0 is a branch point, where the system is
singular).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca
import numpy as np

from .equilibrium import (EQUILIBRIUM_TOL, check_iterations, check_tol, complex_from_json, complex_to_json, number,
                          scaled_residual, spectrum, spectrum_at, state_vector)
from .equilibrium_forms import check_autonomous, forms
from .hopf import check_parameter, left_null_vector
from .ode import PeriodicODE

__all__ = ["FoldPoint", "locate_fold"]


@dataclass
class FoldPoint:
    """A located fold of equilibria (module docstring); plain data (pickles, ``to_dict`` / ``from_dict``).

    Attributes
    ----------
    success : the defining system converged to ``tol`` (measured) and 0 is an eigenvalue of A there
    status : 'located', 'residual_above_tol', 'not_finite', 'not_an_eigenvalue' or 'solver_error';  message
    parameter, value, params : the parameter, its value at the fold, and every parameter
    x : (ns,) the equilibrium;  q, p : (ns,) right and left null vectors (|q| = 1, p . q = 1)
    a : 1/2 p . B(q, q);  b : p . df/dlambda (module docstring)
    eigenvalues : all eigenvalues of A there;  residual, tol, iterations, solve_time_s : of the Newton solve
    error_estimate : when located along a branch, |value - the test function's zero| (else None)
    state_names, param_names, ode_digest : which ODE this belongs to
    """

    success: bool
    status: str
    message: str
    parameter: str
    value: float
    params: dict[str, float]
    x: np.ndarray
    q: np.ndarray = field(repr=False)
    p: np.ndarray = field(repr=False)
    a: float
    b: float
    eigenvalues: np.ndarray = field(repr=False)
    residual: float
    tol: float
    iterations: int
    solve_time_s: float
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    ode_digest: str = field(repr=False)
    error_estimate: float | None = None
    kind: str = "fold"

    @property
    def param_vector(self) -> np.ndarray:
        return np.array([self.params[k] for k in self.param_names])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "success": bool(self.success), "status": self.status, "message": self.message,
                "parameter": self.parameter, "value": float(self.value), "params": dict(self.params),
                "x": [float(v) for v in self.x], "q": [float(v) for v in self.q], "p": [float(v) for v in self.p],
                "a": float(self.a), "b": float(self.b), "eigenvalues": complex_to_json(self.eigenvalues),
                "residual": float(self.residual), "tol": float(self.tol), "iterations": int(self.iterations),
                "solve_time_s": float(self.solve_time_s), "state_names": list(self.state_names),
                "param_names": list(self.param_names), "ode_digest": self.ode_digest,
                "error_estimate": None if self.error_estimate is None else float(self.error_estimate)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "FoldPoint":
        return cls(success=bool(d["success"]), status=d["status"], message=d["message"], parameter=d["parameter"],
                   value=number(d["value"]), params={k: float(v) for k, v in d["params"].items()},
                   x=np.asarray(d["x"], dtype=float), q=np.asarray(d["q"], dtype=float),
                   p=np.asarray(d["p"], dtype=float), a=number(d["a"]), b=number(d["b"]),
                   eigenvalues=complex_from_json(d["eigenvalues"]), residual=number(d["residual"]),
                   tol=float(d["tol"]), iterations=int(d["iterations"]), solve_time_s=float(d["solve_time_s"]),
                   state_names=tuple(d["state_names"]), param_names=tuple(d["param_names"]),
                   ode_digest=d["ode_digest"], error_estimate=d.get("error_estimate"))


@functools.lru_cache(maxsize=32)
def _fold_system(ode: PeriodicODE, ip: int) -> ca.Function:
    """G(z; p, c) of the fully augmented fold system in z = (x_s, lambda_s, v)."""
    fm = forms(ode)
    Sym, n = fm.sym, ode.ns
    z, p, c = Sym.sym("z", 2 * n + 1), Sym.sym("p", ode.n_p), Sym.sym("c", n)
    xs, lam_s, v = z[:n], z[n], z[n + 1:]
    s = ca.DM(ode.state_scale)
    e = ca.DM.zeros(ode.n_p)
    e[ip] = 1.0
    fx = fm.f(s * xs, p + e * (lam_s * float(ode.param_scale[ip]) - p[ip])) / s
    return ca.Function("fold_system", [z, ca.vertcat(p, c)], [ca.vertcat(fx, ca.jtimes(fx, xs, v),
                                                                         ca.dot(c, v) - 1)])


@functools.lru_cache(maxsize=32)
def _fold_newton(ode: PeriodicODE, ip: int, tol: float, max_iter: int) -> ca.Function:
    return ca.rootfinder("fold_newton", "newton", _fold_system(ode, ip),
                         {"abstol": tol, "abstolStep": 1e-15, "max_iter": max_iter, "error_on_fail": False})


def fold_point_from(ode: PeriodicODE, parameter: str, x, p, v, *, status: str, message: str, residual: float,
                    tol: float, iterations: int = 0, solve_time_s: float = 0.0) -> FoldPoint:
    """The :class:`FoldPoint` record at (x, p) with null vector v: normal form and spectrum evaluated there."""
    ip = check_parameter(ode, parameter)
    fm = forms(ode)
    x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
    A = fm.jacobian(x, p)
    q = np.asarray(v, dtype=float)
    q = q / np.linalg.norm(q)
    q = q * (1.0 if q[int(np.argmax(np.abs(q)))] > 0 else -1.0)
    w = left_null_vector(A).real
    w = w / (w @ q)
    a = 0.5 * float(w @ np.asarray(fm.B(x, p, q, q), dtype=float).ravel())
    b = float(w @ fm.param_jacobian(x, p)[:, ip])
    lam, _ = spectrum(A)
    return FoldPoint(success=status == "located", status=status, message=message, parameter=parameter,
                     value=float(p[ip]), params=ode.param_dict(p), x=x, q=q, p=w, a=a, b=b, eigenvalues=lam,
                     residual=float(residual), tol=float(tol), iterations=int(iterations),
                     solve_time_s=float(solve_time_s), state_names=ode.state_names, param_names=ode.param_names,
                     ode_digest=ode.digest)


def locate_fold(ode: PeriodicODE, params, parameter: str, x_guess, *, v_guess=None, tol: float = EQUILIBRIUM_TOL,
                max_iter: int = 30) -> FoldPoint:
    """Locate a fold of equilibria by Newton on its fully augmented defining system (module docstring).

    Parameters
    ----------
    ode : PeriodicODE, autonomous
    params : {name: value} every parameter, ``parameter``'s entry the guess of the fold value
    parameter : the parameter that is solved for
    x_guess : the equilibrium's guess ((ns,) values, {state: value} or an Equilibrium)
    v_guess : the null vector's guess (ns values); default: the eigenvector of the eigenvalue nearest 0
    tol : bound on the infinity norm of the scaled defining system, measured at the solution
    max_iter : Newton iteration limit

    Returns
    -------
    FoldPoint (``success=False`` with a status and a message when the solve fails; never raises for a failed
    solve)
    """
    check_autonomous(ode)
    ip = check_parameter(ode, parameter)
    tol = check_tol(tol)
    max_iter = check_iterations(max_iter)
    p0 = ode.param_vector(params)
    x0 = state_vector(ode, x_guess, "x_guess")
    s = ode.state_scale
    fm = forms(ode)
    t0 = time.perf_counter()
    n = ode.ns

    def failed(status, message, x, p, res=math.inf, iters=0):
        nan = np.full(n, np.nan)
        lam = spectrum_at(ode, x, p)[1]
        return FoldPoint(success=False, status=status, message=message, parameter=parameter, value=float(p[ip]),
                         params=ode.param_dict(p), x=np.asarray(x, dtype=float), q=nan, p=nan, a=float("nan"),
                         b=float("nan"), eigenvalues=lam, residual=float(res), tol=tol, iterations=iters,
                         solve_time_s=time.perf_counter() - t0, state_names=ode.state_names,
                         param_names=ode.param_names, ode_digest=ode.digest)

    A = fm.jacobian(x0, p0)
    if not np.all(np.isfinite(A)):
        return failed("not_finite", "the Jacobian at the guess is not finite", x0, p0)
    if v_guess is None:
        As = A * s[None, :] / s[:, None]
        lam, V = spectrum(As)
        v0 = V[:, int(np.argmin(np.abs(lam)))].real
    else:
        v0 = np.asarray(v_guess, dtype=float).ravel() / s
    if v0.shape != (n,) or not np.all(np.isfinite(v0)) or not np.any(v0):
        return failed("not_finite", "no usable null-vector guess", x0, p0)
    v0 = v0 / np.linalg.norm(v0)
    z0 = np.concatenate([x0 / s, [p0[ip] / ode.param_scale[ip]], v0])
    args = np.concatenate([p0, v0])
    engine = _fold_newton(ode, ip, tol, max_iter)
    try:
        z = np.asarray(engine(z0, args), dtype=float).ravel()
        iters = int(engine.stats().get("iter_count", -1))
    except RuntimeError as err:
        return failed("solver_error", f"Newton failed: {str(err).splitlines()[0][:200]}", x0, p0)
    x = z[:n] * s
    p = p0.copy()
    p[ip] = z[n] * ode.param_scale[ip]
    if not np.all(np.isfinite(z)):
        return failed("not_finite", "Newton produced non-finite values", x0, p0, iters=iters)
    res = float(np.max(np.abs(np.asarray(_fold_system(ode, ip)(z, args), dtype=float))))
    where = f"{parameter} = {p[ip]:.12g}"
    if res > tol:
        return failed("residual_above_tol", f"the fold system's scaled residual {res:.2e} exceeds the tolerance "
                      f"{tol:.1e} after {iters} Newton iterations (last iterate {where})", x, p, res, iters)
    lam, _ = spectrum(fm.jacobian(x, p))
    gap = float(np.min(np.abs(lam)))
    size = float(np.max(np.abs(lam))) if len(lam) else 1.0
    if gap > 1e-6 * (1.0 + size):
        return failed("not_an_eigenvalue", f"0 is not an eigenvalue at {where} (nearest {gap:.1e})", x, p, res,
                      iters)
    eq_res = scaled_residual(ode, x, p)
    fp = fold_point_from(ode, parameter, x, p, z[n + 1:] * s, status="located",
                         message=f"fold at {where}; {iters} Newton iterations, scaled residual {res:.1e} "
                                 f"(equilibrium {eq_res:.1e})", residual=res, tol=tol, iterations=iters,
                         solve_time_s=time.perf_counter() - t0)
    fp.message += f"; normal form a = {fp.a:.6g}, b = {fp.b:.6g}"
    return fp
