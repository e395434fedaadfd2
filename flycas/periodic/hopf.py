"""Hopf points of equilibria: the defining system, its Newton solve, and the first Lyapunov coefficient.

A Hopf point of ``dx/dt = f(x, lambda)`` is an equilibrium whose Jacobian A = df/dx has a simple pair of purely
imaginary eigenvalues +-i omega, omega > 0.  :func:`locate_hopf` finds one from a nearby guess by Newton (CasADi's
rootfinder, exact Jacobian) on the *fully augmented* system in the unknowns (x, lambda, q_r, q_i, omega), with q =
q_r + i q_i the critical eigenvector, in the ODE's scaled states x_s = x / s (``ode.state_scale``)::

    f(x, lambda) / s = 0                          (ns)   the equilibrium
    A_s q_r + omega q_i = 0,  A_s q_i - omega q_r = 0   (2 ns)  A_s q = i omega q,   A_s = diag(s)^-1 A diag(s)
    Re <c, q> = 1,  Im <c, q> = 0                 (2)    the scale and complex phase of q (c: the guess's q)

-- 3 ns + 2 equations in as many unknowns, regular at a simple Hopf point with a nonzero transversality
d Re(mu) / d lambda (Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., sec. 10.2).  omega is an unknown of
a real system, so the system has no solution at a *neutral saddle* (real eigenvalues +-kappa), which the
bialternate-product test function of a continuation also detects: a neutral saddle is not a Hopf point, and the
solve reports it as a failure with status 'neutral_saddle' when the eigenvalues nearest the imaginary axis are real.

The first Lyapunov coefficient is Kuznetsov's invariant formula (sec. 3.5, eq. (3.20) and its n-dimensional form)::

    l1 = Re c1 / omega,   c1 = 1/2 <p, C(q, q, conj q) + B(conj q, h20) + 2 B(q, h11)>,
    h20 = (2 i omega I - A)^-1 B(q, q),   h11 = -A^-1 B(q, conj q),

with A q = i omega q, A^T p = -i omega p, <p, q> = conj(p)^T q = 1 and the normalisation <q, q> = 1 in the ODE's
own coordinates (as in MatCont and COCO; the value of l1 depends on that normalisation, its sign does not).  B and C
are the exact second and third derivatives of f (:mod:`flycas.periodic.equilibrium_forms`).  l1 < 0: supercritical
(stable cycles on the side where the equilibrium is unstable); l1 > 0: subcritical.  In the normal form
``dz/dt = (alpha + i omega) z + c1 z |z|^2``, x(t) = x* + 2 Re(z q) + O(|z|^2), the cycles near the Hopf point have
|z|^2 = -alpha / Re c1 with alpha = alpha' (lambda - lambda_H), alpha' = Re d mu / d lambda = Re <p, (dA/dlambda +
B(., x_lambda)) q>, x_lambda = -A^-1 df/dlambda.

Test functions (used by :mod:`flycas.periodic.equilibrium_continuation` to *locate*, never to detect):
:func:`bialternate` is the bialternate product 2A (.) I, whose determinant is prod_{i<j} (lambda_i + lambda_j);
:func:`bialternate_test` evaluates that product from the eigenvalues (sign and log-magnitude) and
:func:`critical_pair` tells which pair makes it vanish -- a complex pair (omega^2 = lambda_i lambda_j > 0: Hopf) or a
real one (lambda_i lambda_j < 0: a neutral saddle).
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
from .equilibrium import (EQUILIBRIUM_TOL, check_iterations, check_tol, complex_from_json, complex_to_json, number,
                          scaled_residual, spectrum, spectrum_at, state_vector)
from .equilibrium_forms import check_autonomous, forms
from .ode import PeriodicODE

__all__ = ["HopfPoint", "locate_hopf", "locate_hopf_from_orbit", "hopf_guess_from_orbit", "hopf_point_from", "lyapunov_coefficient", "bialternate",
           "bialternate_test", "critical_pair", "left_null_vector", "check_parameter", "DEGENERATE_L1"]

DEGENERATE_L1 = 1e-8
"""|Re c1| below this fraction of the sum of the magnitudes of its three terms is a degenerate (Bautin) Hopf point:
criticality 'degenerate', l1 still reported."""


def check_parameter(ode: PeriodicODE, parameter) -> int:
    """The index of ``parameter`` in ``ode.param_names`` (FlycasError with a suggestion otherwise)."""
    if parameter not in ode.param_names:
        import difflib

        close = difflib.get_close_matches(str(parameter), ode.param_names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FlycasError(f"parameter: unknown parameter {parameter!r}{hint} "
                          f"(parameters: {', '.join(ode.param_names)})")
    return ode.param_names.index(parameter)


# --- test functions ---------------------------------------------------------------------------------------------
def bialternate(A) -> np.ndarray:
    """The bialternate product 2A (.) I, of size m = n (n - 1) / 2 (Kuznetsov sec. 10.2.2; Govaerts 2000).

    Rows and columns are the index pairs (p, q) with p > q in lexicographic order; its eigenvalues are the sums
    lambda_i + lambda_j (i < j) of A's, so det(2A (.) I) = prod_{i<j} (lambda_i + lambda_j)."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    pairs = [(p, q) for p in range(1, n) for q in range(p)]
    m = len(pairs)
    out = np.zeros((m, m))
    for i, (p, q) in enumerate(pairs):
        for j, (r, s) in enumerate(pairs):
            if r == q:
                out[i, j] = -A[p, s]
            elif r != p and s == q:
                out[i, j] = A[p, r]
            elif r == p and s == q:
                out[i, j] = A[p, p] + A[q, q]
            elif r == p and s != q:
                out[i, j] = A[q, s]
            elif s == p:
                out[i, j] = -A[q, r]
    return out


def bialternate_test(lam) -> tuple[float, float]:
    """(sign, log|.|) of det(2A (.) I) = prod_{i<j} (lambda_i + lambda_j) from A's eigenvalues ``lam``.

    The product is real (non-real factors come in conjugate pairs); (0, -inf) if a factor vanishes."""
    lam = np.asarray(lam, dtype=complex)
    i, j = np.triu_indices(len(lam), 1)
    s = lam[i] + lam[j]
    mag = np.abs(s)
    if np.any(mag == 0):
        return 0.0, -math.inf
    phase = np.prod(s / mag)
    return float(np.sign(phase.real)), float(np.sum(np.log(mag)))


def critical_pair(lam) -> tuple[str, int, int, float]:
    """The pair of eigenvalues whose sum is smallest relative to their size: ('hopf', i, j, omega) for a complex
    pair (omega = |Im|), ('neutral_saddle', i, j, kappa) for real eigenvalues +-kappa, ('zero', ...) when both
    vanish (a Bogdanov-Takens point)."""
    lam = np.asarray(lam, dtype=complex)
    i, j = np.triu_indices(len(lam), 1)
    size = np.abs(lam[i]) + np.abs(lam[j])
    rel = np.abs(lam[i] + lam[j]) / np.where(size > 0, size, 1.0)
    k = int(np.argmin(rel))
    a, b = lam[i[k]], lam[j[k]]
    prod = (a * b).real
    if size[k] == 0:
        return "zero", int(i[k]), int(j[k]), 0.0
    if prod > 0 and a.imag != 0:
        return "hopf", int(i[k]), int(j[k]), float(math.sqrt(prod))
    return "neutral_saddle", int(i[k]), int(j[k]), float(math.sqrt(abs(prod)))


def left_null_vector(M) -> np.ndarray:
    """w with w^T M = 0, |w| = 1: the left singular vector of M's smallest singular value, conjugated."""
    U, _, _ = np.linalg.svd(np.asarray(M, dtype=complex))
    return np.conj(U[:, -1])


# --- the record -------------------------------------------------------------------------------------------------
@dataclass
class HopfPoint:
    """A located Hopf point of equilibria (module docstring); plain data (pickles, ``to_dict`` / ``from_dict``).

    Attributes
    ----------
    success : the defining system converged to ``tol`` (measured), omega > 0, and +-i omega are eigenvalues of A
    status : 'located', 'residual_above_tol', 'not_finite', 'no_complex_pair', 'neutral_saddle', 'omega_zero',
        'not_an_eigenvalue' or 'solver_error';  message : a sentence
    parameter : the parameter;  value : its value at the Hopf point;  params : {name: value} all parameters
    x : (ns,) the equilibrium;  omega : the Hopf frequency (rad per time unit of f);  period : 2 pi / omega
    q : (ns,) complex, A q = i omega q, <q, q> = 1, phase with Re q . Im q = 0 and |Re q| >= |Im q|
    p : (ns,) complex, A^T p = -i omega p, <p, q> = 1
    c1 : the normal-form coefficient;  l1 : the first Lyapunov coefficient Re c1 / omega
    criticality : 'supercritical' (l1 < 0), 'subcritical' (l1 > 0) or 'degenerate' (:data:`DEGENERATE_L1`)
    alpha_prime, omega_prime : d Re mu / d lambda and d Im mu / d lambda of the critical eigenvalue mu
    h20, h11 : (ns,) the second-order terms of the centre manifold (x = x* + 2 Re(z q) + Re(h20 z^2) + h11 |z|^2)
    eigenvalues : all eigenvalues of A there
    residual : infinity norm of the scaled defining system at the solution;  tol : its acceptance bound
    iterations : Newton iterations;  solve_time_s : wall time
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
    omega: float
    q: np.ndarray = field(repr=False)
    p: np.ndarray = field(repr=False)
    c1: complex
    l1: float
    criticality: str
    alpha_prime: float
    omega_prime: float
    h20: np.ndarray = field(repr=False)
    h11: np.ndarray = field(repr=False)
    eigenvalues: np.ndarray = field(repr=False)
    residual: float
    tol: float
    iterations: int
    solve_time_s: float
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    ode_digest: str = field(repr=False)
    error_estimate: float | None = None
    kind: str = "hopf"

    @property
    def period(self) -> float:
        """2 pi / omega, the period of the cycles born here (in the limit of zero amplitude)."""
        return 2 * math.pi / self.omega if self.omega > 0 else float("nan")

    @property
    def param_vector(self) -> np.ndarray:
        return np.array([self.params[k] for k in self.param_names])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "success": bool(self.success), "status": self.status, "message": self.message,
                "parameter": self.parameter, "value": float(self.value), "params": dict(self.params),
                "x": [float(v) for v in self.x], "omega": float(self.omega), "period": float(self.period),
                "q": complex_to_json(self.q), "p": complex_to_json(self.p), "c1": complex_to_json(self.c1),
                "l1": float(self.l1), "criticality": self.criticality, "alpha_prime": float(self.alpha_prime),
                "omega_prime": float(self.omega_prime), "h20": complex_to_json(self.h20),
                "h11": [float(v) for v in np.real(self.h11)], "eigenvalues": complex_to_json(self.eigenvalues),
                "residual": float(self.residual), "tol": float(self.tol), "iterations": int(self.iterations),
                "solve_time_s": float(self.solve_time_s), "state_names": list(self.state_names),
                "param_names": list(self.param_names), "ode_digest": self.ode_digest,
                "error_estimate": None if self.error_estimate is None else float(self.error_estimate)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "HopfPoint":
        return cls(success=bool(d["success"]), status=d["status"], message=d["message"], parameter=d["parameter"],
                   value=number(d["value"]), params={k: float(v) for k, v in d["params"].items()},
                   x=np.asarray(d["x"], dtype=float), omega=number(d["omega"]), q=complex_from_json(d["q"]),
                   p=complex_from_json(d["p"]), c1=complex(complex_from_json(d["c1"])), l1=number(d["l1"]),
                   criticality=d["criticality"], alpha_prime=number(d["alpha_prime"]),
                   omega_prime=number(d["omega_prime"]), h20=complex_from_json(d["h20"]),
                   h11=np.asarray(d["h11"], dtype=float), eigenvalues=complex_from_json(d["eigenvalues"]),
                   residual=number(d["residual"]), tol=float(d["tol"]), iterations=int(d["iterations"]),
                   solve_time_s=float(d["solve_time_s"]), state_names=tuple(d["state_names"]),
                   param_names=tuple(d["param_names"]), ode_digest=d["ode_digest"],
                   error_estimate=d.get("error_estimate"))


# --- the normal form --------------------------------------------------------------------------------------------
def lyapunov_coefficient(ode: PeriodicODE, x, p, omega: float, q) -> dict[str, Any]:
    """The Hopf normal form at an equilibrium x (parameters p) with A q = i omega q (module docstring).

    Returns {'q', 'p', 'c1', 'l1', 'h20', 'h11', 'terms'}: q normalised (<q, q> = 1, the phase of :class:`HopfPoint`),
    the adjoint p (<p, q> = 1), c1, l1 = Re c1 / omega, the centre-manifold terms, and the three terms of 2 c1
    (for the degeneracy test)."""
    fm = forms(ode)
    x = np.asarray(x, dtype=float)
    A = fm.jacobian(x, p)
    q = np.asarray(q, dtype=complex)
    q = q / np.linalg.norm(q)
    q = q * np.exp(-0.5j * np.angle(np.sum(q * q)))  # Re q . Im q = 0 and |Re q| >= |Im q|
    n = len(q)
    w = left_null_vector(A - 1j * omega * np.eye(n))  # w^T A = i omega w^T, i.e. p = conj(w)
    w = w / (w @ q)
    pv = np.conj(w)
    qb = np.conj(q)
    h11 = -np.linalg.solve(A, fm.B_complex(x, p, q, qb)).real
    h20 = np.linalg.solve(2j * omega * np.eye(n) - A, fm.B_complex(x, p, q, q))
    terms = [w @ fm.C_complex(x, p, q, q, qb), w @ fm.B_complex(x, p, qb, h20), 2 * (w @ fm.B_complex(x, p, q, h11))]
    c1 = 0.5 * complex(sum(terms))
    return {"q": q, "p": pv, "c1": c1, "l1": c1.real / omega, "h20": h20, "h11": h11, "terms": terms}


def _transversality(ode: PeriodicODE, x, p, ip: int, q, pv) -> complex:
    """d mu / d lambda = <p, (dA/dlambda + B(., x_lambda)) q>, x_lambda = -A^-1 df/dlambda (module docstring)."""
    fm = forms(ode)
    A = fm.jacobian(x, p)
    x_lam = -np.linalg.solve(A, fm.param_jacobian(x, p)[:, ip])
    e = np.zeros(ode.n_p)
    e[ip] = 1.0
    dAq = fm.Jp_complex(x, p, q, e) + fm.B_complex(x, p, q, x_lam)
    return complex(np.conj(pv) @ dAq)


def hopf_point_from(ode: PeriodicODE, parameter: str, x, p, omega: float, q, *, status: str, message: str,
                    residual: float, tol: float, iterations: int = 0, solve_time_s: float = 0.0) -> HopfPoint:
    """The :class:`HopfPoint` record at (x, p) with the critical pair +-i omega and eigenvector q: the normal form,
    the transversality and the spectrum evaluated there (``status`` and ``message`` as given)."""
    ip = check_parameter(ode, parameter)
    x = np.asarray(x, dtype=float)
    p = np.asarray(p, dtype=float)
    nf = lyapunov_coefficient(ode, x, p, omega, q)
    dmu = _transversality(ode, x, p, ip, nf["q"], nf["p"])
    lam, _ = spectrum(forms(ode).jacobian(x, p))
    scale = sum(abs(t) for t in nf["terms"])
    l1 = nf["l1"]
    if not np.isfinite(l1):
        crit = "unknown"
    elif abs(2 * nf["c1"].real) <= DEGENERATE_L1 * scale:
        crit = "degenerate"
    else:
        crit = "supercritical" if l1 < 0 else "subcritical"
    return HopfPoint(success=status == "located", status=status, message=message, parameter=parameter,
                     value=float(p[ip]), params=ode.param_dict(p), x=x, omega=float(omega), q=nf["q"], p=nf["p"],
                     c1=nf["c1"], l1=float(l1), criticality=crit, alpha_prime=float(dmu.real),
                     omega_prime=float(dmu.imag), h20=nf["h20"], h11=nf["h11"], eigenvalues=lam,
                     residual=float(residual), tol=float(tol), iterations=int(iterations),
                     solve_time_s=float(solve_time_s), state_names=ode.state_names, param_names=ode.param_names,
                     ode_digest=ode.digest)


# --- the defining system ----------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=32)
def _hopf_system(ode: PeriodicODE, ip: int) -> ca.Function:
    """G(z; p, c, omega_ref) of the fully augmented system (module docstring) in z = (x_s, lambda_s, q_r, q_i, w),
    lambda = lambda_s * param_scale, omega = w * omega_ref."""
    fm = forms(ode)
    Sym, n = fm.sym, ode.ns
    z = Sym.sym("z", 3 * n + 2)
    p = Sym.sym("p", ode.n_p)
    c = Sym.sym("c", 2 * n)
    om_ref = Sym.sym("omega_ref")
    xs, lam_s, qr, qi, w = z[:n], z[n], z[n + 1: 2 * n + 1], z[2 * n + 1: 3 * n + 1], z[3 * n + 1]
    s = ca.DM(ode.state_scale)
    e = ca.DM.zeros(ode.n_p)
    e[ip] = 1.0
    pp = p + e * (lam_s * float(ode.param_scale[ip]) - p[ip])
    fx = fm.f(s * xs, pp) / s
    Aqr = ca.jtimes(fx, xs, qr)
    Aqi = ca.jtimes(fx, xs, qi)
    om = w * om_ref
    cr, ci = c[:n], c[n:]
    G = ca.vertcat(fx, (Aqr + om * qi) / om_ref, (Aqi - om * qr) / om_ref,
                   ca.dot(cr, qr) + ca.dot(ci, qi) - 1, ca.dot(cr, qi) - ca.dot(ci, qr))
    return ca.Function("hopf_system", [z, ca.vertcat(p, c, om_ref)], [G])


@functools.lru_cache(maxsize=32)
def _hopf_newton(ode: PeriodicODE, ip: int, tol: float, max_iter: int) -> ca.Function:
    return ca.rootfinder("hopf_newton", "newton", _hopf_system(ode, ip),
                         {"abstol": tol, "abstolStep": 1e-15, "max_iter": max_iter, "error_on_fail": False})


def _failed(ode, parameter, x, p, status, message, tol, residual=math.inf, iterations=0, elapsed=0.0) -> HopfPoint:
    n = ode.ns
    nan_c = np.full(n, np.nan + 0j)
    lam = spectrum_at(ode, x, p)[1]
    ip = ode.param_names.index(parameter)
    return HopfPoint(success=False, status=status, message=message, parameter=parameter, value=float(p[ip]),
                     params=ode.param_dict(p), x=np.asarray(x, dtype=float), omega=float("nan"), q=nan_c, p=nan_c,
                     c1=complex(np.nan, np.nan), l1=float("nan"), criticality="unknown", alpha_prime=float("nan"),
                     omega_prime=float("nan"), h20=nan_c, h11=np.full(n, np.nan), eigenvalues=lam,
                     residual=float(residual), tol=float(tol), iterations=int(iterations),
                     solve_time_s=float(elapsed), state_names=ode.state_names, param_names=ode.param_names,
                     ode_digest=ode.digest)


def locate_hopf(ode: PeriodicODE, params, parameter: str, x_guess, omega_guess: float | None = None, *,
                q_guess=None, tol: float = EQUILIBRIUM_TOL, max_iter: int = 30) -> HopfPoint:
    """Locate a Hopf point by Newton on its fully augmented defining system from a nearby guess (module docstring).

    Parameters
    ----------
    ode : PeriodicODE, autonomous
    params : {name: value} every parameter, ``parameter``'s entry the guess of the Hopf value
    parameter : the parameter that is solved for
    x_guess : the equilibrium's guess ((ns,) values, {state: value} or an Equilibrium)
    omega_guess : the frequency's guess; default: the imaginary part of the complex eigenvalue nearest the
        imaginary axis at the guess (with it: the complex eigenvalue nearest i omega_guess)
    q_guess : the eigenvector's guess (ns complex values); default: the eigenvector of that eigenvalue
    tol : bound on the infinity norm of the scaled defining system, measured at the solution
    max_iter : Newton iteration limit

    Returns
    -------
    HopfPoint (``success=False`` with a status and a message when Newton fails, the pair is real -- status
    'neutral_saddle' -- or the solution is not a Hopf point; never raises for a failed solve).  An orbit
    continuation that shrinks to an equilibrium can call this at its zero-amplitude end with the orbit's mean as
    ``x_guess`` and 2 pi / T as ``omega_guess``.
    """
    check_autonomous(ode)
    ip = check_parameter(ode, parameter)
    tol = check_tol(tol)
    max_iter = check_iterations(max_iter)
    p0 = ode.param_vector(params)
    x0 = state_vector(ode, x_guess, "x_guess")
    if omega_guess is not None:
        if isinstance(omega_guess, bool) or not isinstance(omega_guess, (int, float)) or not omega_guess > 0 \
                or not math.isfinite(omega_guess):
            raise FlycasError(f"omega_guess = {omega_guess!r}: expected a positive frequency")
    t0 = time.perf_counter()
    fm = forms(ode)
    s = ode.state_scale
    A = fm.jacobian(x0, p0)
    if not np.all(np.isfinite(A)):
        return _failed(ode, parameter, x0, p0, "not_finite", "the Jacobian at the guess is not finite", tol)
    lam, V = spectrum(A)
    cx = np.flatnonzero(lam.imag > 0)
    if q_guess is None or omega_guess is None:
        if len(cx) == 0:
            kind, i, j, kappa = critical_pair(lam)
            why = (f"a neutral saddle (real eigenvalues {lam[i].real:+.6g}, {lam[j].real:+.6g}), not a Hopf point"
                   if kind == "neutral_saddle" else "no complex eigenvalue at the guess")
            return _failed(ode, parameter, x0, p0, "neutral_saddle" if kind == "neutral_saddle" else
                           "no_complex_pair", f"the eigenvalues at the guess are all real: {why}", tol,
                           elapsed=time.perf_counter() - t0)
        if omega_guess is None:
            k = cx[int(np.argmin(np.abs(lam[cx].real)))]
        else:
            k = cx[int(np.argmin(np.abs(lam[cx] - 1j * omega_guess)))]
        om0 = float(lam[k].imag) if omega_guess is None else float(omega_guess)
        q0 = V[:, k] if q_guess is None else np.asarray(q_guess, dtype=complex)
    else:
        om0, q0 = float(omega_guess), np.asarray(q_guess, dtype=complex)
    if q0.shape != (ode.ns,) or not np.all(np.isfinite(q0)) or not np.any(q0):
        raise FlycasError(f"q_guess: expected {ode.ns} finite complex values, not all zero")
    qs = q0 / s
    qs = qs / np.linalg.norm(qs)
    c = np.concatenate([qs.real, qs.imag])
    z0 = np.concatenate([x0 / s, [p0[ip] / ode.param_scale[ip]], qs.real, qs.imag, [1.0]])
    args = np.concatenate([p0, c, [om0]])
    engine = _hopf_newton(ode, ip, tol, max_iter)
    try:
        z = np.asarray(engine(z0, args), dtype=float).ravel()
        stats = engine.stats()
        iters = int(stats.get("iter_count", -1))
    except RuntimeError as err:
        return _failed(ode, parameter, x0, p0, "solver_error", f"Newton failed: {str(err).splitlines()[0][:200]}",
                       tol, elapsed=time.perf_counter() - t0)
    elapsed = time.perf_counter() - t0
    n = ode.ns
    x = z[:n] * s
    p = p0.copy()
    p[ip] = z[n] * ode.param_scale[ip]
    om = float(z[3 * n + 1] * om0)
    q = (z[n + 1: 2 * n + 1] + 1j * z[2 * n + 1: 3 * n + 1]) * s
    if not np.all(np.isfinite(z)):
        return _failed(ode, parameter, x0, p0, "not_finite", "Newton produced non-finite values", tol,
                       iterations=iters, elapsed=elapsed)
    res = float(np.max(np.abs(np.asarray(_hopf_system(ode, ip)(z, args), dtype=float))))
    where = f"{parameter} = {p[ip]:.12g}"
    if res > tol:
        return _failed(ode, parameter, x, p, "residual_above_tol",
                       f"the Hopf system's scaled residual {res:.2e} exceeds the tolerance {tol:.1e} after {iters} "
                       f"Newton iterations (last iterate {where})", tol, res, iters, elapsed)
    if abs(om) <= 1e-8 * max(abs(om0), 1e-300):
        return _failed(ode, parameter, x, p, "omega_zero", f"the frequency vanished at {where}: a Bogdanov-Takens "
                       "point or a fold, not a Hopf point", tol, res, iters, elapsed)
    om = abs(om)
    lam, _ = spectrum(fm.jacobian(x, p))
    gap = float(np.min(np.abs(lam - 1j * om)))
    if gap > 1e-6 * (1.0 + om):
        return _failed(ode, parameter, x, p, "not_an_eigenvalue", f"i omega = {om:.6g}i is not an eigenvalue at "
                       f"{where} (nearest at distance {gap:.1e})", tol, res, iters, elapsed)
    eq_res = scaled_residual(ode, x, p)
    msg = (f"Hopf point at {where}, omega = {om:.12g} (period {2 * math.pi / om:.10g}); {iters} Newton "
           f"iterations, scaled residual {res:.1e} (equilibrium {eq_res:.1e})")
    hp = hopf_point_from(ode, parameter, x, p, om, q, status="located", message=msg, residual=res, tol=tol,
                         iterations=iters, solve_time_s=elapsed)
    hp.message += f"; first Lyapunov coefficient {hp.l1:.6g} ({hp.criticality})"
    return hp


def hopf_guess_from_orbit(sol) -> tuple[np.ndarray, float, np.ndarray]:
    """(x_mean, omega, q) of a small periodic orbit near a Hopf point, the guess of :func:`locate_hopf`: the orbit's
    mean, 2 pi / T, and its first Fourier coefficient sum_k w_k (x(tau_k) - x_mean) e^{-2 pi i tau_k} (x(t) =
    x* + 2 Re(z e^{i omega t} q) + O(|z|^2) near the Hopf point, so that coefficient is z q), by the
    transcription's quadrature (``sol.quadrature_samples()`` of a :class:`~flycas.periodic.PeriodicSolution`)."""
    tau, X, w = sol.quadrature_samples()
    X = np.asarray(X, dtype=float)
    w = np.asarray(w, dtype=float)
    xm = w @ X
    c = (w * np.exp(-2j * np.pi * np.asarray(tau))) @ (X - xm)
    return xm, 2 * math.pi / float(sol.period), c


def locate_hopf_from_orbit(ode: PeriodicODE, sol, parameter: str, *, tol: float = EQUILIBRIUM_TOL,
                           max_iter: int = 30) -> HopfPoint:
    """Locate the Hopf point where a branch of small periodic orbits ends (their amplitude -> 0): Newton on the
    defining system (:func:`locate_hopf`) from :func:`hopf_guess_from_orbit` of the orbit ``sol`` at its parameters.
    The orbit continuation calls this at a zero-amplitude end instead of reporting the last orbit."""
    xm, om, q = hopf_guess_from_orbit(sol)
    if not np.any(q):
        q = None
    return locate_hopf(ode, dict(sol.params), parameter, xm, omega_guess=om, q_guess=q, tol=tol,
                       max_iter=max_iter)
