"""Continuation of equilibria in one parameter, with their folds, Hopf points and branch points:
:func:`continue_equilibria` -> :class:`EquilibriumBranch`.

The branch is the curve y(s) = (x / s_x, lambda / s_lambda) of solutions of f(x, lambda) = 0 (scaled states and
parameter; ``ode.state_scale``, ``ode.param_scale``), parametrised by its Euclidean arclength in those scaled
variables -- the metric of the orbit continuation (:mod:`flycas.periodic.system`), in which an orbit's
mean-square weighs like its states.  One step of length ds from y_a with unit tangent t_a is Keller's
pseudo-arclength method: predictor y_a + ds t_a; corrector CasADi's Newton rootfinder (exact Jacobian) on
{f / s_x = 0, t_a . (y - y_pred) = 0}; tangent at the new point from [df/dy; t_a^T] v = [0; 1], normalised, so
that it keeps its orientation through folds.  Step control is that of the orbit continuation, with the same
:class:`~flycas.periodic.orbit_continuation.ContinuationOptions` fields (step, min_step, max_step, max_newton_iter,
fast_iter, grow, shrink, max_angle_deg, newton_tol, locate_tol; ``detect`` is this function's own argument): a
failed corrector or a tangent that turns by more than max_angle_deg halves the step.  Every accepted point is an
:class:`~flycas.periodic.equilibrium.Equilibrium` whose measured scaled residual is at most ``newton_tol``.

Detection counts, test functions locate
---------------------------------------
At every accepted point the eigenvalues of A = df/dx are *counted*: n_r real and n_c non-real ones in the open
right half plane.  Between consecutive points a and b, with d = (n_r + n_c)(b) - (n_r + n_c)(a):

* d = +-1 with n_r changing by d: one real eigenvalue crossed 0.  Then det A must change sign.  If the tangent's
  parameter component t_lambda changes sign too, it is a **fold** (located by Brent's method on t_lambda, then
  polished by Newton on the fold's defining system, :func:`~flycas.periodic.equilibrium_fold.locate_fold`);
  otherwise a **branch point** (located by Brent's method on det A; reported, not switched).
* d = +-2 with n_c changing by d: a complex pair crossed the imaginary axis, a **Hopf point**.  The bialternate
  product det(2A (.) I) = prod_{i<j} (lambda_i + lambda_j) (:func:`~flycas.periodic.hopf.bialternate_test`) must
  change sign and det A must not; Brent's method on the bialternate product locates its zero, the pair that
  vanishes there must be complex (:func:`~flycas.periodic.hopf.critical_pair`: omega^2 = lambda_i lambda_j > 0),
  and Newton on the Hopf point's defining system (:func:`~flycas.periodic.hopf.locate_hopf`) polishes it and
  gives omega, the eigenvectors and the first Lyapunov coefficient.
* d = 0: no crossing.  The bialternate product also vanishes at a **neutral saddle** (real eigenvalues
  +-kappa, nothing bifurcates): a sign change of it without a change of the counts is one, located and reported
  as kind 'neutral_saddle' only if ``detect`` asks for it, and never as a Hopf point.

Where the counts and the test functions disagree (a sign change without the matching count change, two events in
one step, |d| > 2), the step is rejected and halved; at the minimum step the point is accepted and the event kept
with status 'unlocated', its bracketing points and the reason -- as is an event whose location fails.  A located
event's ``error_estimate`` is the distance in the parameter between the Brent zero of the test function and the
Newton solution of the defining system (two independent routes to the same point).

The branch lands exactly on ``stop``, on the ``bounds`` and on ``user_values`` of the parameter (one Newton solve
on the hyperplane lambda = value).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import FlycasError
from .orbit_continuation import ContinuationOptions
from .equilibrium import Equilibrium, analysed, number, scaled_residual
from .equilibrium_fold import FoldPoint, locate_fold
from .equilibrium_forms import check_autonomous, forms
from .hopf import HopfPoint, bialternate_test, check_parameter, critical_pair, locate_hopf
from .ode import PeriodicODE

__all__ = ["continue_equilibria", "EquilibriumBranch", "EquilibriumEvent", "EVENT_KINDS", "DEFAULT_DETECT"]

EVENT_KINDS = ("fold", "hopf", "branch_point", "neutral_saddle")
DEFAULT_DETECT = ("fold", "hopf", "branch_point")


# --- records ----------------------------------------------------------------------------------------------------
def _point_from_dict(kind: str, d):
    if d is None:
        return None
    if kind == "hopf" and "omega" in d:
        return HopfPoint.from_dict(d)
    if kind == "fold" and "a" in d:
        return FoldPoint.from_dict(d)
    return Equilibrium.from_dict(d)


@dataclass
class EquilibriumEvent:
    """A bifurcation (or neutral saddle) met along a branch of equilibria (module docstring).

    Attributes
    ----------
    kind : 'fold', 'hopf', 'branch_point' or 'neutral_saddle'; 'unknown' for an unlocated change of the counts that
        the test functions could not tell apart at the minimum step
    status : 'located' or 'unlocated';  reason : why it could not be located ('' if located);  message
    parameter : the continued parameter;  value : its value at the event (nan if unlocated)
    estimate : the zero of the test function (Brent), or the bracket's midpoint if there is none
    bracket : the parameter at the two accepted points between which the counts changed
    index : the event lies between ``branch.points[index]`` and ``branch.points[index + 1]``
    counts : ((n_r, n_c) before, (n_r, n_c) after): unstable real and complex eigenvalues at the bracket
    error_estimate : |value - estimate| for a located event (None otherwise)
    x : (ns,) the state at the event (nan if unlocated)
    omega : the Hopf frequency; kappa for a neutral saddle (+-kappa); nan otherwise
    point : a HopfPoint (hopf), a FoldPoint (fold) or the Equilibrium there (branch point, neutral saddle); None
        if unlocated
    """

    kind: str
    status: str
    parameter: str
    value: float
    estimate: float
    bracket: tuple[float, float]
    index: int
    counts: tuple
    message: str = ""
    reason: str = ""
    error_estimate: float | None = None
    x: np.ndarray = field(default=None, repr=False)
    omega: float = float("nan")
    point: Any = field(default=None, repr=False)

    @property
    def located(self) -> bool:
        return self.status == "located"

    @property
    def changes_stability(self) -> bool:
        """The equilibrium is stable on exactly one side of the event."""
        (ra, ca_), (rb, cb) = self.counts
        return (ra + ca_ == 0) != (rb + cb == 0)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "status": self.status, "parameter": self.parameter, "value": float(self.value),
                "estimate": float(self.estimate), "bracket": [float(v) for v in self.bracket],
                "index": int(self.index), "counts": [list(map(int, c)) for c in self.counts],
                "message": self.message, "reason": self.reason,
                "error_estimate": None if self.error_estimate is None else float(self.error_estimate),
                "x": None if self.x is None else [float(v) for v in self.x], "omega": float(self.omega),
                "changes_stability": self.changes_stability,
                "point": None if self.point is None else self.point.to_dict()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "EquilibriumEvent":
        return cls(kind=d["kind"], status=d["status"], parameter=d["parameter"], value=number(d["value"]),
                   estimate=number(d["estimate"]), bracket=tuple(float(v) for v in d["bracket"]),
                   index=int(d["index"]), counts=tuple(tuple(int(v) for v in c) for c in d["counts"]),
                   message=d.get("message", ""), reason=d.get("reason", ""), error_estimate=d.get("error_estimate"),
                   x=None if d.get("x") is None else np.asarray(d["x"], dtype=float),
                   omega=number(d.get("omega")), point=_point_from_dict(d["kind"], d.get("point")))


@dataclass
class EquilibriumBranch:
    """A continued branch of equilibria (module docstring); plain data (pickles, ``to_dict`` / ``from_dict``).

    Attributes
    ----------
    success : the branch ended as requested (``stop``, a bound, ``max_steps``), not by a failure
    status : 'stop', 'bounds', 'max_steps' or 'failed';  message : with the events located and unlocated
    parameter : the continued parameter
    points : the Equilibrium at every accepted point (each with eigenvalues and counts)
    arclength : (n,) cumulative arclength (scaled variables)
    bifurcations : the EquilibriumEvents in the order met (located and unlocated)
    user_points : [{'value', 'index', 'point'}] points landed on at requested parameter values
    rejected : steps rejected by the step control;  wall_time_s
    state_names, param_names, ode_digest : which ODE this belongs to
    """

    success: bool
    status: str
    message: str
    parameter: str
    points: list
    arclength: np.ndarray
    bifurcations: list
    user_points: list
    rejected: int
    wall_time_s: float
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    ode_digest: str = field(repr=False)

    def __len__(self) -> int:
        return len(self.points)

    def values(self, name: str) -> np.ndarray:
        """A parameter's values along the branch."""
        return np.array([p.params[name] for p in self.points])

    @property
    def states(self) -> np.ndarray:
        """(n, ns) the equilibria."""
        return np.array([p.x for p in self.points])

    @property
    def stable(self) -> np.ndarray:
        return np.array([p.stable for p in self.points])

    @property
    def n_unstable(self) -> np.ndarray:
        return np.array([p.n_unstable for p in self.points])

    def events(self, kind: str | None = None, located: bool | None = True) -> list:
        """The events of a kind (all kinds if None); located ones only (default), unlocated only, or all (None)."""
        return [e for e in self.bifurcations if (kind is None or e.kind == kind)
                and (located is None or e.located == located)]

    @property
    def hopf_points(self) -> list:
        """The located Hopf points (HopfPoint records, ready for :func:`~flycas.periodic.cycles_from_hopf`)."""
        return [e.point for e in self.events("hopf")]

    @property
    def folds(self) -> list:
        return [e.point for e in self.events("fold")]

    @property
    def unlocated(self) -> list:
        return self.events(None, located=False)

    def summary(self) -> str:
        """Text lines: the branch's message and one line per event."""
        lam = self.values(self.parameter)
        lines = [self.message,
                 f"{len(self.points)} points, {self.parameter} from {lam[0]:.10g} to {lam[-1]:.10g}; "
                 f"{self.rejected} steps rejected; {self.wall_time_s:.2f} s"]
        for e in self.bifurcations:
            if e.located:
                extra = ""
                if e.kind == "hopf" and isinstance(e.point, HopfPoint):
                    extra = f"  omega = {e.omega:.10g}, l1 = {e.point.l1:.6g} ({e.point.criticality})"
                elif e.kind == "neutral_saddle":
                    extra = f"  eigenvalues +-{e.omega:.6g} (not a bifurcation)"
                elif e.kind == "fold" and isinstance(e.point, FoldPoint):
                    extra = f"  a = {e.point.a:.6g}"
                err = "" if e.error_estimate is None else f" (+- {e.error_estimate:.1e})"
                lines.append(f"{e.kind:<15s} {self.parameter} = {e.value:.12g}{err}{extra}")
            else:
                lines.append(f"{e.kind:<15s} UNLOCATED between {self.parameter} = {e.bracket[0]:.10g} and "
                             f"{e.bracket[1]:.10g}: {e.reason}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {"success": bool(self.success), "status": self.status, "message": self.message,
                "parameter": self.parameter, "points": [p.to_dict() for p in self.points],
                "arclength": [float(v) for v in self.arclength],
                "bifurcations": [e.to_dict() for e in self.bifurcations],
                "user_points": [{"value": float(u["value"]), "index": int(u["index"]), "point": u["point"].to_dict()}
                                for u in self.user_points],
                "rejected": int(self.rejected), "wall_time_s": float(self.wall_time_s),
                "state_names": list(self.state_names), "param_names": list(self.param_names),
                "ode_digest": self.ode_digest}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "EquilibriumBranch":
        return cls(success=bool(d["success"]), status=d["status"], message=d["message"], parameter=d["parameter"],
                   points=[Equilibrium.from_dict(p) for p in d["points"]],
                   arclength=np.asarray(d["arclength"], dtype=float),
                   bifurcations=[EquilibriumEvent.from_dict(e) for e in d["bifurcations"]],
                   user_points=[{"value": float(u["value"]), "index": int(u["index"]),
                                 "point": Equilibrium.from_dict(u["point"])} for u in d["user_points"]],
                   rejected=int(d["rejected"]), wall_time_s=float(d["wall_time_s"]),
                   state_names=tuple(d["state_names"]), param_names=tuple(d["param_names"]),
                   ode_digest=d["ode_digest"])


# --- the continued system ---------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=32)
def _system(ode: PeriodicODE, ip: int):
    """(G, dG/dy, rootfinder factory input) for y = (x_s, lambda_s): G = [f / s; border . (y - y_pred)] with the
    inputs (y, [p; border; y_pred])."""
    fm = forms(ode)
    Sym, n = fm.sym, ode.ns
    y = Sym.sym("y", n + 1)
    p, border, y_pred = Sym.sym("p", ode.n_p), Sym.sym("border", n + 1), Sym.sym("y_pred", n + 1)
    s = ca.DM(ode.state_scale)
    e = ca.DM.zeros(ode.n_p)
    e[ip] = 1.0
    fx = fm.f(s * y[:n], p + e * (y[n] * float(ode.param_scale[ip]) - p[ip])) / s
    G = ca.vertcat(fx, ca.dot(border, y - y_pred))
    args = ca.vertcat(p, border, y_pred)
    return (ca.Function("equilibrium_branch", [y, args], [G]),
            ca.Function("equilibrium_branch_jac", [y, args], [ca.jacobian(fx, y)]))


@functools.lru_cache(maxsize=32)
def _corrector(ode: PeriodicODE, ip: int, tol: float, max_iter: int) -> ca.Function:
    return ca.rootfinder("equilibrium_corrector", "newton", _system(ode, ip)[0],
                         {"abstol": tol, "abstolStep": 1e-15, "max_iter": max_iter, "error_on_fail": False})


@dataclass
class _Point:
    y: np.ndarray
    t: np.ndarray
    eq: Equilibrium
    sigma: float
    iterations: int
    det: tuple          # (sign, log|det A|)
    bialt: tuple        # (sign, log|det(2A (.) I)|)

    @property
    def t_lambda(self) -> float:
        return float(self.t[-1])

    @property
    def counts(self) -> tuple[int, int]:
        return self.eq.n_unstable_real, self.eq.n_unstable_complex


def _det_test(lam) -> tuple[float, float]:
    lam = np.asarray(lam, dtype=complex)
    mag = np.abs(lam)
    if np.any(mag == 0):
        return 0.0, -math.inf
    return float(np.sign(np.prod(lam / mag).real)), float(np.sum(np.log(mag)))


class _Track:
    """The continuation of one ODE in one parameter (internal)."""

    def __init__(self, ode: PeriodicODE, ip: int, p_fixed, options: ContinuationOptions):
        self.ode, self.ip, self.options = ode, ip, options
        self.p_fixed = np.asarray(p_fixed, dtype=float)
        self.n = ode.ns
        self.s = ode.state_scale
        self.lam_scale = float(ode.param_scale[ip])
        self.G, self.JG = _system(ode, ip)
        self.engine = _corrector(ode, ip, float(options.newton_tol), int(options.max_newton_iter))

    def params(self, y) -> np.ndarray:
        p = self.p_fixed.copy()
        p[self.ip] = y[-1] * self.lam_scale
        return p

    def lam(self, y) -> float:
        return float(y[-1] * self.lam_scale)

    def correct(self, y_pred, border):
        """Newton on {f / s = 0, border . (y - y_pred) = 0} from y_pred: (y, iterations) or None."""
        args = np.concatenate([self.p_fixed, border, y_pred])
        try:
            y = np.asarray(self.engine(y_pred, args), dtype=float).ravel()
            iters = int(self.engine.stats().get("iter_count", -1))
        except RuntimeError:
            return None
        if not np.all(np.isfinite(y)):
            return None
        return y, iters

    def tangent(self, y, border) -> np.ndarray:
        J = np.asarray(self.JG(y, np.concatenate([self.p_fixed, border, y])), dtype=float)
        M = np.vstack([J, border[None, :]])
        rhs = np.zeros(self.n + 1)
        rhs[-1] = 1.0
        v = np.linalg.solve(M, rhs)
        nv = float(np.linalg.norm(v))
        if not (np.all(np.isfinite(v)) and nv > 0):
            raise np.linalg.LinAlgError("singular bordered Jacobian")
        return v / nv

    def point(self, y, border, iterations: int, sigma: float):
        """The accepted-point record at y (None if its measured residual exceeds newton_tol or the tangent is
        singular)."""
        x, p = y[:-1] * self.s, self.params(y)
        res = scaled_residual(self.ode, x, p)
        eq = analysed(self.ode, x, p, residual=res, tol=float(self.options.newton_tol), iterations=iterations,
                      solve_time_s=0.0)
        if not eq.success:
            return None
        try:
            t = self.tangent(y, border)  # border . t > 0 by construction: the orientation carries through folds
        except np.linalg.LinAlgError:
            return None
        return _Point(y, t, eq, sigma, iterations, _det_test(eq.eigenvalues), bialternate_test(eq.eigenvalues))

    def step(self, a: _Point, sigma: float):
        y_pred = a.y + sigma * a.t
        out = self.correct(y_pred, a.t)
        if out is None:
            return None
        return self.point(out[0], a.t, out[1], sigma)

    def on_value(self, a: _Point, b: _Point, value: float):
        """The point between a and b where lambda = value: Newton on the hyperplane lambda = value from the
        linearly interpolated predictor (None if it fails)."""
        la, lb = self.lam(a.y), self.lam(b.y)
        frac = (value - la) / (lb - la) if lb != la else 0.5
        y = a.y + frac * b.sigma * a.t
        y[-1] = value / self.lam_scale
        border = np.zeros(self.n + 1)
        border[-1] = 1.0
        out = self.correct(y, border)
        if out is None:
            return None
        pt = self.point(out[0], a.t, out[1], float(a.t @ (out[0] - a.y)))
        if pt is not None:  # exact, as solved (the hyperplane is linear: Newton meets it to the last bit)
            pt.y[-1] = value / self.lam_scale
            pt.eq.params[self.ode.param_names[self.ip]] = float(value)
        return pt


def _brent(track: _Track, a: _Point, b: _Point, psi: Callable[[_Point], float], tol: float):
    """Brent's method on psi(point at sigma) for sigma in [0, b.sigma], re-solving at every trial: the Point at the
    zero, or (None, reason)."""
    from scipy.optimize import brentq

    cache = {0.0: a, float(b.sigma): b}

    def f(s):
        s = float(s)
        if s not in cache:
            pt = track.step(a, s)
            # a trial can land exactly on a branch point, where the corrector's Jacobian is singular: the test
            # function is zero to O(delta) a little beside it
            delta = 1e-9 * float(b.sigma)
            for s_near in (s + delta, s - delta):
                if pt is None and 0.0 < s_near < b.sigma:
                    pt = track.step(a, s_near)
            if pt is None:
                raise RuntimeError(f"the corrector failed at sigma = {s:.6g} inside the bracket")
            cache[s] = pt
        return psi(cache[s])

    try:
        fa, fb = f(0.0), f(b.sigma)
        if fa == 0:
            return a, ""
        if fb == 0:
            return b, ""
        if fa * fb > 0:
            return None, "the test function does not change sign between the bracketing points"
        s = brentq(f, 0.0, float(b.sigma), xtol=tol, rtol=4 * np.finfo(float).eps, maxiter=200)
        if s not in cache:
            f(s)
        return cache[s], ""
    except (RuntimeError, ValueError) as err:
        return None, str(err)


def _relative(test: tuple, ref: tuple) -> float:
    """A continuous real test value sign * exp(log - log_ref) (O(1) near the reference point)."""
    sign, log = test
    if sign == 0:
        return 0.0
    return sign * math.exp(max(min(log - ref[1], 700.0), -700.0))


# --- classification of a step -----------------------------------------------------------------------------------
def _classify(a: _Point, b: _Point) -> tuple[str | None, str]:
    """(event kind or None, '' if counts and test functions agree, else the disagreement)."""
    (ra, ca_), (rb, cb) = a.counts, b.counts
    d = (rb + cb) - (ra + ca_)
    det_change = a.det[0] * b.det[0] <= 0
    bi_change = a.bialt[0] * b.bialt[0] <= 0
    fold_change = a.t_lambda * b.t_lambda < 0
    counts = f"unstable (real, complex) {a.counts} -> {b.counts}"
    if abs(d) == 1 and rb - ra == d and cb == ca_:
        if not det_change or bi_change:
            return None, f"{counts} but det A {'does not change' if not det_change else 'changes'} sign and the " \
                         f"bialternate product {'changes' if bi_change else 'does not change'} sign"
        return ("fold" if fold_change else "branch_point"), ""
    if abs(d) == 2 and cb - ca_ == d and rb == ra:
        if det_change or not bi_change or fold_change:
            return None, f"{counts} but the test functions (det A, bialternate, t_lambda) change sign " \
                         f"{det_change}, {bi_change}, {fold_change}"
        return "hopf", ""
    if d == 0:
        if det_change or fold_change:
            return None, f"{counts} but det A or t_lambda changes sign"
        return ("neutral_saddle" if bi_change else None), ""
    return None, f"{counts}: more than one crossing in one step"


# --- location ---------------------------------------------------------------------------------------------------
def _event(kind, track, a, b, index, status, value, estimate, reason="", message="", error=None, x=None,
           omega=float("nan"), point=None) -> EquilibriumEvent:
    name = track.ode.param_names[track.ip]
    return EquilibriumEvent(kind=kind, status=status, parameter=name, value=float(value), estimate=float(estimate),
                            bracket=(track.lam(a.y), track.lam(b.y)), index=index, counts=(a.counts, b.counts),
                            message=message, reason=reason, error_estimate=error,
                            x=np.full(track.n, np.nan) if x is None else np.asarray(x, dtype=float), omega=omega,
                            point=point)


def _unlocated(kind, track, a, b, index, reason) -> EquilibriumEvent:
    mid = 0.5 * (track.lam(a.y) + track.lam(b.y))
    return _event(kind, track, a, b, index, "unlocated", float("nan"), mid, reason=reason,
                  message=f"{kind} not located: {reason}")


def _same_point_tol(track: _Track, lam: float) -> float:
    return 1e-6 * (track.lam_scale + abs(lam))


def _discrepancy(track: _Track, v1: float, v2: float) -> float:
    """|v1 - v2|, floored at the rounding level of the parameter (two routes that agree to the last bit have not
    located the point more accurately than that)."""
    return max(abs(v1 - v2), 4 * np.finfo(float).eps * max(abs(v1), track.lam_scale))


def _polished(kind: str, track: _Track, a: _Point, b: _Point, index: int, pt, lam_c: float) -> EquilibriumEvent:
    """The event from the Newton solve ``pt`` (a FoldPoint or HopfPoint) of its defining system started at the
    test function's zero lam_c: located if it converged to the same point, else unlocated with the reason."""
    name = track.ode.param_names[track.ip]
    what = "fold" if kind == "fold" else "Hopf point"
    if not pt.success:
        return _unlocated(kind, track, a, b, index, f"the {what}'s defining system failed from the test "
                                                    f"function's zero {name} = {lam_c:.12g}: {pt.message}")
    err = _discrepancy(track, pt.value, lam_c)
    if err > _same_point_tol(track, lam_c):
        return _unlocated(kind, track, a, b, index, f"the {what}'s defining system converged to {name} = "
                                                    f"{pt.value:.12g}, away from the test function's zero {lam_c:.12g}")
    pt.error_estimate = err
    return _event(kind, track, a, b, index, "located", pt.value, lam_c, message=pt.message, error=err, x=pt.x,
                  omega=getattr(pt, "omega", float("nan")), point=pt)


def _locate(kind: str, track: _Track, a: _Point, b: _Point, index: int, tol: float) -> EquilibriumEvent:
    """Locate the event ``kind`` found between a and b (module docstring)."""
    name = track.ode.param_names[track.ip]
    lt = float(track.options.locate_tol)
    if kind == "fold":
        c, why = _brent(track, a, b, lambda q: q.t_lambda, lt)
    elif kind == "branch_point":
        c, why = _brent(track, a, b, lambda q: _relative(q.det, a.det), lt)
    else:
        c, why = _brent(track, a, b, lambda q: _relative(q.bialt, a.bialt), lt)
    if c is None:
        return _unlocated(kind, track, a, b, index, f"the test function's zero was not found ({why})")
    lam_c = track.lam(c.y)
    eq = c.eq
    if kind == "fold":
        return _polished(kind, track, a, b, index, locate_fold(track.ode, eq.params, name, eq.x, tol=tol), lam_c)
    if kind == "branch_point":
        err = lt * track.lam_scale * abs(c.t_lambda)
        return _event(kind, track, a, b, index, "located", lam_c, lam_c, error=err, x=eq.x, point=eq,
                      message=f"branch point at {name} = {lam_c:.12g} (det A changes sign, the parameter does not "
                              f"turn back); located by Brent's method to {err:.1e}")
    pair, i, j, om = critical_pair(eq.eigenvalues)
    if kind == "neutral_saddle":
        if pair != "neutral_saddle":
            return _unlocated(kind, track, a, b, index, f"the bialternate product vanishes at {name} = "
                                                        f"{lam_c:.12g} on a {pair} pair, not on real +-kappa")
        err = lt * track.lam_scale * abs(c.t_lambda)
        return _event(kind, track, a, b, index, "located", lam_c, lam_c, error=err, x=eq.x, omega=om, point=eq,
                      message=f"neutral saddle at {name} = {lam_c:.12g}: real eigenvalues +-{om:.6g} (the "
                              "bialternate product vanishes; not a Hopf point, nothing bifurcates)")
    if pair != "hopf":
        return _unlocated(kind, track, a, b, index, f"the bialternate product vanishes at {name} = {lam_c:.12g} on "
                                                    f"a {pair.replace('_', ' ')} pair, not on a complex pair "
                                                    "(counts and test function disagree)")
    hp = locate_hopf(track.ode, eq.params, name, eq.x, omega_guess=om, q_guess=eq.eigenvectors[:, i], tol=tol)
    return _polished(kind, track, a, b, index, hp, lam_c)


# --- the loop ---------------------------------------------------------------------------------------------------
def _check_number(name, v, what) -> float:
    if isinstance(v, bool):
        raise FlycasError(f"{what} = {v!r}: expected a number (a value of {name})")
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise FlycasError(f"{what} = {v!r}: expected a number (a value of {name})") from None
    if not math.isfinite(v):
        raise FlycasError(f"{what} = {v!r}: expected a finite value of {name}")
    return v


def continue_equilibria(ode: PeriodicODE, start: Equilibrium, parameter: str, stop: float | None = None,
                        max_steps: int = 200, *, bounds: tuple[float, float] | None = None,
                        direction: int | None = None, options: ContinuationOptions | None = None,
                        detect: Sequence[str] = DEFAULT_DETECT, user_values: Sequence[float] | None = None,
                        tol: float | None = None, callback=None) -> EquilibriumBranch:
    """Continue the equilibrium ``start`` of ``ode`` in ``parameter`` by pseudo-arclength (module docstring).

    Parameters
    ----------
    ode : PeriodicODE, autonomous
    start : a converged Equilibrium of ``ode`` (:func:`~flycas.periodic.solve_equilibrium`)
    parameter : the continued parameter
    stop : the branch ends where the parameter first reaches this value (landed on exactly)
    max_steps : the largest number of steps
    bounds : (lo, hi): the branch also ends where the parameter leaves this interval
    direction : +1 / -1, the sign of the parameter's first change (default: towards ``stop``, else +1)
    options : ContinuationOptions (step control; ``newton_tol`` bounds every point's measured scaled residual,
        ``locate_tol`` is Brent's tolerance in the arclength; ``options.detect`` is not used)
    detect : the event kinds to locate, among 'fold', 'hopf', 'branch_point', 'neutral_saddle' (default: the
        first three; counting runs always, and an undetected kind is neither located nor reported)
    user_values : parameter values at which points are landed on exactly (``branch.user_points``)
    tol : the defining systems' tolerance for folds and Hopf points (default: ``options.newton_tol``)
    callback : called with each new Equilibrium (progress displays)

    Returns
    -------
    EquilibriumBranch (``success=False`` with a message when the corrector fails at the minimum step; bad input
    raises FlycasError before any work)

    Examples
    --------
    >>> from flycas.periodic import continue_equilibria, solve_equilibrium
    >>> from flycas.periodic.examples import brusselator
    >>> ode = brusselator()
    >>> eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, guess=[1.0, 1.5])
    >>> branch = continue_equilibria(ode, eq, "b", stop=3.0)
    >>> [(e.kind, round(e.value, 10)) for e in branch.bifurcations]
    [('hopf', 2.0)]
    """
    t_start = time.perf_counter()
    check_autonomous(ode)
    ip = check_parameter(ode, parameter)
    if not isinstance(start, Equilibrium):
        raise FlycasError(f"start: expected an Equilibrium (from solve_equilibrium), got {type(start).__name__}")
    if start.ode_digest != ode.digest:
        raise FlycasError("start: an equilibrium of a different ODE")
    if not start.success:
        raise FlycasError(f"start: the starting equilibrium did not converge ({start.message})")
    opts = options or ContinuationOptions()
    if not isinstance(opts, ContinuationOptions):
        raise FlycasError(f"options: expected ContinuationOptions, got {type(opts).__name__}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or not 1 <= max_steps <= 10 ** 6:
        raise FlycasError(f"max_steps = {max_steps!r}: expected an integer in [1, 1000000]")
    detect = tuple(detect)
    for k in detect:
        if k not in EVENT_KINDS:
            raise FlycasError(f"detect: {k!r} is not one of {', '.join(EVENT_KINDS)}")
    tol = float(opts.newton_tol) if tol is None else tol
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < 1:
        raise FlycasError(f"tol = {tol!r}: expected a number in (0, 1)")
    lam0 = float(start.params[parameter])
    stop = None if stop is None else _check_number(parameter, stop, "stop")
    if stop is not None and stop == lam0:
        raise FlycasError(f"stop = {stop:g}: the branch starts there")
    if bounds is not None:
        try:
            lo, hi = (float(v) for v in bounds)
        except (TypeError, ValueError):
            raise FlycasError(f"bounds = {bounds!r}: expected (lo, hi) for {parameter}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise FlycasError(f"bounds = {bounds!r}: expected finite lo < hi for {parameter}")
        if not lo <= lam0 <= hi:
            raise FlycasError(f"bounds = ({lo:g}, {hi:g}): the start {parameter} = {lam0:.10g} lies outside them")
        bounds = (lo, hi)
    if direction is not None and direction not in (1, -1):
        raise FlycasError(f"direction = {direction!r}: expected +1 or -1")
    if direction is None:
        direction = 1 if stop is None or stop > lam0 else -1
    elif stop is not None and (stop - lam0) * direction < 0:
        raise FlycasError(f"direction = {direction:+d} leads away from stop = {stop:g} (start {lam0:g})")
    uvals = [_check_number(parameter, v, "user_values") for v in (user_values or ())]

    track = _Track(ode, ip, start.param_vector, opts)
    y0 = np.concatenate([start.x / ode.state_scale, [lam0 / track.lam_scale]])
    e_lam = np.zeros(ode.ns + 1)
    e_lam[-1] = 1.0
    out = track.correct(y0, e_lam)
    first = None if out is None else track.point(out[0], e_lam, out[1], 0.0)
    if first is None:
        raise FlycasError(f"start: the equilibrium at {parameter} = {lam0:.10g} is singular for the continuation "
                          "(a fold or branch point?) or does not meet the tolerance; start away from it")
    if first.t_lambda * direction < 0:
        first.t = -first.t
    pts, events, users = [first], [], []
    ds, rejected = float(opts.step), 0
    cos_max = math.cos(math.radians(opts.max_angle_deg))
    status, message = "max_steps", f"stopped after max_steps = {max_steps} steps"
    while len(pts) - 1 < max_steps:
        a = pts[-1]
        b = track.step(a, ds)
        why = ""
        if b is None:
            why = "corrector"
        elif float(a.t @ b.t) < cos_max:
            why, b = "angle", None
        kind, disagreement = (None, "") if b is None else _classify(a, b)
        at_min = ds <= opts.min_step * (1 + 1e-12)
        if b is None or (disagreement and not at_min):
            rejected += 1
            if at_min:
                status = "failed"
                message = (f"the corrector failed at the minimum step {opts.min_step:g} after {len(pts) - 1} steps "
                           f"(last point {parameter} = {track.lam(a.y):.10g})")
                break
            ds = max(ds * opts.shrink, opts.min_step)
            continue
        index = len(pts) - 1
        new_events = []
        if disagreement:
            new_events.append(_unlocated("unknown", track, a, b, index, "eigenvalue counts and test functions "
                                         f"disagree at the minimum step: {disagreement}"))
        elif kind is not None and kind in detect:
            new_events.append(_locate(kind, track, a, b, index, tol))
        la, lb = track.lam(a.y), track.lam(b.y)
        ends = []
        if stop is not None and (la - stop) * (lb - stop) <= 0 and la != stop:
            ends.append((stop, "stop", f"reached {parameter} = {stop:.10g}"))
        if bounds is not None:
            for v in bounds:
                if (la - v) * (lb - v) <= 0 and la != v:
                    ends.append((v, "bounds", f"reached the bound {parameter} = {v:.10g}"))
        end = None
        for v, st, msg in ends:
            pt = track.on_value(a, b, v)
            if pt is not None and (end is None or pt.sigma < end[0].sigma):
                end = (pt, st, msg)
        if ends and end is None:
            status, message = "failed", f"could not land on {parameter} = {ends[0][0]:.10g}"
            break
        limit = end[0].sigma if end is not None else math.inf
        for v in uvals:
            if ((la - v) * (lb - v) < 0 or (lb == v and la != v)):
                pt = track.on_value(a, b, v)
                if pt is not None and pt.sigma <= limit:
                    users.append({"value": float(v), "index": index, "point": pt.eq})
        for ev in new_events:
            if end is None or _before_end(ev, track, a, end[0]):
                events.append(ev)
        if end is not None:
            pts.append(end[0])
            status, message = end[1], end[2]
            if callback is not None:
                callback(end[0].eq)
            break
        pts.append(b)
        if callback is not None:
            callback(b.eq)
        if b.iterations <= opts.fast_iter:
            ds = min(ds * opts.grow, opts.max_step)
    s = np.concatenate([[0.0], np.cumsum([p.sigma for p in pts[1:]])])
    located = [e for e in events if e.located]
    unloc = [e for e in events if not e.located]
    parts = [message, f"{len(pts)} points"]
    for k in EVENT_KINDS:
        n = sum(e.kind == k for e in located)
        if n:
            parts.append(f"{n} {k.replace('_', ' ')}{'s' if n > 1 else ''} located")
    if unloc:
        parts.append(f"{len(unloc)} event{'s' if len(unloc) > 1 else ''} NOT located ("
                     + "; ".join(f"{e.kind} between {e.bracket[0]:.8g} and {e.bracket[1]:.8g}: {e.reason}"
                                 for e in unloc) + ")")
    return EquilibriumBranch(success=status != "failed", status=status, message="; ".join(parts),
                             parameter=parameter, points=[p.eq for p in pts], arclength=s, bifurcations=events,
                             user_points=users, rejected=rejected, wall_time_s=time.perf_counter() - t_start,
                             state_names=ode.state_names, param_names=ode.param_names, ode_digest=ode.digest)


def _before_end(ev: EquilibriumEvent, track: _Track, a: _Point, end: _Point) -> bool:
    """Whether an event lies between a and the branch's end point (in the parameter, which is monotone there)."""
    v = ev.value if ev.located else ev.estimate
    la, le = track.lam(a.y), track.lam(end.y)
    return (v - la) * (v - le) <= 0 or not math.isfinite(v)
