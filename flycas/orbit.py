"""Periodic flight as a boundary value problem (section 2.4), solved with IPOPT or CasADi's Newton rootfinder.

A periodic orbit of the longitudinal model is a state s = (v_x, v_z, theta_b, w_y) at t = 0 that returns to itself
after one wing-beat period T; the cyclic positions x, z start at 0 and their change over the period gives the mean
speeds.  Three separate objects describe a solve (STYLE.md, "problem != discretisation != solver"):

* :class:`PeriodicProblem` -- *what*: parameters, which parameters are free and which extra conditions fix them
  (trim), the model structure;
* a transcription -- *how to discretise*: :class:`MultipleShooting` (N intervals, each integrated by M fixed RK4
  steps built in CasADi, vectorised with ``Function.map``) or :class:`Collocation` (N intervals, Gauss-Legendre or
  Radau points of degree d);
* a solver -- *how to solve*: :class:`Ipopt` (default; required for NLPs) or :class:`Newton` (CasADi
  ``rootfinder``, the fast path for square systems inside sweeps).

Time is scaled by the period, tau = t/T in [0, 1], so that a free wing-beat frequency needs no new mesh.  The
unknowns are scaled by :data:`STATE_SCALE` so that they are O(1) for IPOPT.  Symbolic transcriptions are built
once per structure (memoised on hashable keys); parameter values are inputs.

:func:`solve_orbit` returns a :class:`PeriodicOrbit` with the orbit, its mean speeds, body-oscillation amplitude and
phase, the Floquet multipliers (from the exact interval Jacobians, :mod:`flycas.floquet`), an independent
periodicity check by CVODES, and the solver diagnostics.
"""

from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import casadi as ca
import numpy as np

from . import floquet
from .errors import FlycasError
from .model import FlyModel, ModelOptions, long_to_full
from .params import DESIGN_PARAMETERS, PARAM_NAMES, FlyParams, ParamView, param_index, spec

__all__ = [
    "Condition",
    "PeriodicProblem",
    "MultipleShooting",
    "Collocation",
    "Ipopt",
    "Newton",
    "PeriodicOrbit",
    "solve_orbit",
    "QUANTITIES",
    "STATE_SCALE",
    "POINCARE_NAMES",
    "PeriodicODE",
    "PeriodicSolution",
    "solve_periodic",
    "fly_ode",
    "orbit_from_solution",
    "assemble_solution",
    "full_model_multipliers",
    "MINIMAL_3D_NAMES",
]

POINCARE_NAMES = ("v_x", "v_z", "theta_b", "omega_y")
"""The periodic (Poincare) state s, in this order: lab-frame velocities [m/s], pitch [rad], pitch rate [rad/ms]."""

STATE_SCALE = np.array([0.1, 0.1, 0.1, 0.02])
"""Typical magnitudes of s used to scale the unknowns (m/s, m/s, rad, rad/ms)."""

QUANTITIES = ("mean_vx", "mean_vz")
"""Quantities that extra conditions can prescribe: mean horizontal and vertical speed over a period [m/s]."""

_IFREQ = param_index("frequency_hz")


# --- problem ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Condition:
    """An extra condition ``quantity = value`` (quantity in :data:`QUANTITIES`, value in m/s)."""

    quantity: str
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.quantity not in QUANTITIES:
            raise FlycasError(f"condition quantity {self.quantity!r}: expected one of {QUANTITIES}")
        if not math.isfinite(float(self.value)):
            raise FlycasError(f"condition {self.quantity} = {self.value!r}: not a finite number")


@dataclass(frozen=True)
class PeriodicProblem:
    """A periodic-orbit problem of the longitudinal model.

    Parameters
    ----------
    params : FlyParams
        Parameter values (for free parameters: the initial guess).
    free : tuple of str
        User-facing names of parameters that become unknowns (e.g. ``("stroke_amplitude_deg",)``).
    conditions : tuple of Condition
        One extra condition per free parameter (e.g. ``(Condition("mean_vz", 0.0),)`` for hovering).
    model : ModelOptions
        Structural model options.
    """

    params: FlyParams = field(default_factory=FlyParams)
    free: tuple[str, ...] = ()
    conditions: tuple[Condition, ...] = ()
    model: ModelOptions = field(default_factory=ModelOptions)

    def __post_init__(self) -> None:
        object.__setattr__(self, "free", tuple(self.free))
        object.__setattr__(self, "conditions", tuple(self.conditions))
        for name in self.free:
            spec(name)
            if name not in DESIGN_PARAMETERS:
                raise FlycasError(f"free parameter {name!r} cannot be an unknown (allowed: {DESIGN_PARAMETERS})")
        if len(set(self.free)) != len(self.free):
            raise FlycasError(f"free parameters must be distinct: {self.free}")
        if len(self.free) != len(self.conditions):
            raise FlycasError(f"{len(self.free)} free parameter(s) need as many extra conditions, "
                              f"got {len(self.conditions)}")

    @property
    def free_index(self) -> list[int]:
        return [param_index(n) for n in self.free]


# --- transcriptions ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MultipleShooting:
    """Multiple shooting: ``intervals`` intervals per period, each with ``steps`` classical RK4 steps.

    Accuracy: the RK4 map converges as (N M)^-4 or faster; with the defaults (20 x 10 = 200 steps per period) the
    one-period state error of the model fly is ~2e-10.  Cost per residual: 4 N M right-hand-side evaluations.
    """

    intervals: int = 20
    steps: int = 10

    def __post_init__(self) -> None:
        for name in ("intervals", "steps"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise FlycasError(f"MultipleShooting.{name} = {v!r}: expected an integer >= 1")

    @property
    def key(self):
        return ("shooting", int(self.intervals), int(self.steps))


@dataclass(frozen=True)
class Collocation:
    """Direct collocation: ``intervals`` intervals, ``degree`` collocation points of ``scheme`` 'legendre' or
    'radau' per interval.  Gauss-Legendre of degree d is superconvergent of order 2d at the interval ends; the
    default 80 x 4 returns the model fly's orbit to 4e-11 (independent CVODES check) and its multipliers to 6e-9."""

    intervals: int = 80
    degree: int = 4
    scheme: str = "legendre"

    def __post_init__(self) -> None:
        for name in ("intervals", "degree"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise FlycasError(f"Collocation.{name} = {v!r}: expected an integer >= 1")
        if self.degree > 9:
            raise FlycasError(f"Collocation.degree = {self.degree}: expected <= 9")
        if self.scheme not in ("legendre", "radau"):
            raise FlycasError(f"Collocation.scheme = {self.scheme!r}: expected 'legendre' or 'radau'")

    @property
    def key(self):
        return ("collocation", int(self.intervals), int(self.degree), self.scheme)


# --- solvers ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Ipopt:
    """IPOPT (with MUMPS) on the feasibility NLP  min 0  s.t.  G(w) = 0, bounds on free parameters."""

    tol: float = 1e-12
    max_iter: int = 200
    print_level: int = 0
    linear_solver: str = "mumps"

    @property
    def key(self):
        return ("ipopt", float(self.tol), int(self.max_iter), int(self.print_level), self.linear_solver)


@dataclass(frozen=True)
class Newton:
    """CasADi's ``rootfinder('newton')`` on the square system G(w) = 0 (exact sparse Jacobian)."""

    tol: float = 1e-12
    max_iter: int = 50

    @property
    def key(self):
        return ("newton", float(self.tol), int(self.max_iter))


def _transcription_from(obj) -> MultipleShooting | Collocation:
    if obj is None:
        return MultipleShooting()
    if isinstance(obj, (MultipleShooting, Collocation)):
        return obj
    raise FlycasError(f"transcription {obj!r}: expected MultipleShooting(...) or Collocation(...)")


def _solver_from(obj) -> Ipopt | Newton:
    if obj is None:
        return Ipopt()
    if isinstance(obj, str):
        if obj == "ipopt":
            return Ipopt()
        if obj == "newton":
            return Newton()
        raise FlycasError(f"solver {obj!r}: expected 'ipopt' or 'newton'")
    if isinstance(obj, (Ipopt, Newton)):
        return obj
    raise FlycasError(f"solver {obj!r}: expected Ipopt(...) or Newton(...)")


# --- the periodic ODE ---------------------------------------------------------------------------------------
class PeriodicODE:
    """A T-periodically forced ODE  ds/dt = f(s, t, p),  dq/dt = g(s, t, p)  for the BVP machinery.

    ``s`` (ns) is the periodic state; ``q`` (nq) are cyclic quantities whose change over a period defines the
    means ``(q(T) - q(0))/T`` (for the fly: the positions x, z, whose means are the mean speeds).

    Parameters
    ----------
    rhs : casadi.Function (s, t, p) -> (ds/dt, dq/dt)
    period : casadi.Function (p) -> T, the forcing period (may depend on a parameter, e.g. the frequency)
    state_scale : (ns,) typical magnitudes of s (unknowns and residuals are scaled by them)
    state_names, mean_names : labels
    key : hashable identifier of the ODE structure (transcriptions are memoised on it)
    """

    def __init__(self, rhs: ca.Function, period: ca.Function, state_scale, state_names=None, mean_names=None,
                 key=None):
        self.rhs = rhs
        self.period = period
        self.ns = rhs.size1_in(0)
        self.nq = rhs.size1_out(1)
        self.n_p = rhs.size1_in(2)
        self.state_scale = np.asarray(state_scale, dtype=float).ravel()
        if self.state_scale.shape != (self.ns,) or np.any(self.state_scale <= 0):
            raise FlycasError(f"state_scale must be {self.ns} positive numbers")
        self.state_names = tuple(state_names or (f"s{i}" for i in range(self.ns)))
        self.mean_names = tuple(mean_names or (f"mean_q{i}" for i in range(self.nq)))
        self.key = key if key is not None else ("custom", id(self))
        s, tau, p = ca.SX.sym("s", self.ns), ca.SX.sym("tau"), ca.SX.sym("p", self.n_p)
        T = period(p)
        ds, dq = rhs(s, T * tau, p)
        # phase time tau = t / T in [0, 1]
        self.phase_rhs = ca.Function("phase_rhs", [s, tau, p], ca.cse([T * ds, T * dq]), ["s", "tau", "p"],
                                     ["ds", "dq"])
        self._compiled: dict[str, ca.Function] = {}

    def phase_rhs_for(self, backend: str) -> ca.Function:
        """The phase-time right-hand side for a backend: 'vm' (SX, CasADi virtual machine) or 'c' (compiled)."""
        if backend == "vm":
            return self.phase_rhs
        if backend not in self._compiled:
            from .codegen import compile_function

            self._compiled[backend] = compile_function(self.phase_rhs)
        return self._compiled[backend]

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return isinstance(other, PeriodicODE) and other.key == self.key


@functools.lru_cache(maxsize=16)
def fly_ode(model_options: ModelOptions) -> PeriodicODE:
    """The fly's longitudinal model as a periodic ODE: s = (v_x, v_z, theta_b, w_y), q = (x, z)."""
    model = FlyModel.build(model_options)
    s, t, p = ca.SX.sym("s", 4), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    y = ca.vertcat(0, 0, s[2], s[0], s[1], s[3])
    dy = model.rhs_long(y, t, p)
    rhs = ca.Function("fly_poincare", [s, t, p], [ca.vertcat(dy[3], dy[4], dy[2], dy[5]), ca.vertcat(dy[0], dy[1])])
    period = ca.Function("fly_period", [p], [1.0 / p[_IFREQ]])
    return PeriodicODE(rhs, period, STATE_SCALE, POINCARE_NAMES, QUANTITIES, key=("fly", model_options))


class _Discretisation:
    """Unknowns w (scaled), residuals and derived quantities of one transcription of the periodic BVP."""

    def __init__(self, ode: PeriodicODE, tr, backend: str = "vm"):
        self.tr = tr
        self.ode = ode
        self.backend = backend
        self.f = ode.phase_rhs_for(backend)
        # symbolic type of the per-step graphs: SX (inlined, CSE) for the VM; MX calls of the compiled code
        self.Sym = ca.SX if self.f.is_a("SXFunction") else ca.MX
        self.n_p = ode.n_p
        self.ns, self.nq = ode.ns, ode.nq
        self.scale = ca.DM(ode.state_scale)
        self.N = tr.intervals
        p = ca.MX.sym("p", self.n_p)
        self.T = ode.period(p)
        if isinstance(tr, MultipleShooting):
            self._build_shooting(p)
        else:
            self._build_collocation(p)

    def s0(self, w) -> np.ndarray:
        return np.asarray(w[: self.ns]).ravel() * self.ode.state_scale

    # shooting ----------------------------------------------------------------------------------------------
    def _build_shooting(self, p):
        N, M, ns, nq = self.tr.intervals, self.tr.steps, self.ns, self.nq
        h = 1.0 / (N * M)
        Sym = self.Sym
        s, q, tau, ps = Sym.sym("s", ns), Sym.sym("q", nq), Sym.sym("tau"), Sym.sym("p", self.n_p)
        f = self.f
        k1, l1 = f(s, tau, ps)
        k2, l2 = f(s + h / 2 * k1, tau + h / 2, ps)
        k3, l3 = f(s + h / 2 * k2, tau + h / 2, ps)
        k4, l4 = f(s + h * k3, tau + h, ps)
        s_next = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q_next = q + h / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
        outs = [s_next, q_next, tau + h]
        step = ca.Function("rk4_step", [s, q, tau, ps], ca.cse(outs) if Sym is ca.SX else outs)
        self.step = step
        # One interval = M steps; the N intervals are evaluated by Function.map.
        S, T0, P = ca.MX.sym("S", ns), ca.MX.sym("tau0"), ca.MX.sym("p", self.n_p)
        xs, qs, ts = S, ca.MX.zeros(nq), T0
        samples = []
        for _ in range(M):
            samples.append(xs)
            xs, qs, ts = step(xs, qs, ts, P)
        self.interval = ca.Function("interval", [S, T0, P], [xs, qs], ["s0", "tau0", "p"], ["s1", "dq"])
        interval_samples = ca.Function("interval_samples", [S, T0, P], [ca.horzcat(*samples)])
        interval_jac = ca.Function("interval_jac", [S, T0, P], [ca.jacobian(xs, S)])
        taus = np.arange(N) / N
        self.taus = taus
        self.nw = ns * N
        w = ca.MX.sym("w", self.nw)
        Sk = ca.reshape(w, ns, N) * self.scale
        args = (Sk, ca.DM(taus).T, ca.repmat(p, 1, N))
        ends, dqs = self.interval.map(N)(*args)
        nxt = ca.horzcat(Sk[:, 1:], Sk[:, 0])
        self.G = ca.Function("G", [w, p], [ca.reshape((ends - nxt) / self.scale, -1, 1)])
        self.means = ca.Function("means", [w, p], [ca.sum2(dqs) / self.T])
        self.jacobians = ca.Function("jacobians", [w, p], [interval_jac.map(N)(*args)])  # ns x ns N
        self.dense = ca.Function("dense", [w, p], [interval_samples.map(N)(*args)])  # ns x (N M) on [0, 1)
        self.dense_tau = np.arange(N * M) / (N * M)
        self.dense_weights = np.full(N * M, 1.0 / (N * M))  # periodic trapezoid

    # collocation --------------------------------------------------------------------------------------------
    def _build_collocation(self, p):
        N, d, ns, nq = self.tr.intervals, self.tr.degree, self.ns, self.nq
        h = 1.0 / N
        r = [0.0] + list(ca.collocation_points(d, self.tr.scheme))
        C = np.zeros((d + 1, d + 1))  # C[j, k]: derivative of Lagrange basis j at point k
        D = np.zeros(d + 1)  # basis values at the interval end
        B = np.zeros(d + 1)  # quadrature weights
        for j in range(d + 1):
            coeff = np.array([1.0])
            for k in range(d + 1):
                if k != j:
                    coeff = np.convolve(coeff, [1.0 / (r[j] - r[k]), -r[k] / (r[j] - r[k])])
            poly = np.poly1d(coeff)
            D[j] = poly(1.0)
            dpoly = np.polyder(poly)
            for k in range(d + 1):
                C[j, k] = dpoly(r[k])
            B[j] = np.polyint(poly)(1.0)
        self.colloc = (r, C, D, B)
        Sym = self.Sym
        s0 = Sym.sym("s0", ns)
        Sc = Sym.sym("Sc", ns * d)  # [S_1; ...; S_d]
        tau0 = Sym.sym("tau0")
        ps = Sym.sym("p", self.n_p)
        Xs = [s0] + [Sc[ns * j:ns * (j + 1)] for j in range(d)]
        eqs, end, dq = [], D[0] * s0, Sym.zeros(nq)
        for j in range(1, d + 1):
            xp = sum(C[k, j] * Xs[k] for k in range(d + 1))
            fj, qj = self.f(Xs[j], tau0 + h * r[j], ps)
            eqs.append((h * fj - xp) / self.scale)
            end = end + D[j] * Xs[j]
            dq = dq + B[j] * h * qj
        eqs = ca.vertcat(*eqs)
        outs = [eqs, end, dq]
        interval_eqs = ca.Function("colloc_interval", [s0, Sc, tau0, ps], ca.cse(outs) if Sym is ca.SX else outs)
        # condensed interval Jacobian d end / d s0 with the collocation equations eliminated
        Jc = ca.jacobian(end, s0) - ca.jacobian(end, Sc) @ ca.solve(ca.jacobian(eqs, Sc), ca.jacobian(eqs, s0))
        interval_jac = ca.Function("colloc_jac", [s0, Sc, tau0, ps], [Jc])
        taus = np.arange(N) / N
        self.taus = taus
        nper = ns * (d + 1)
        self.nw = nper * N
        w = ca.MX.sym("w", self.nw)
        W = ca.reshape(w, nper, N)
        S0 = W[0:ns, :] * self.scale
        SC = [W[ns * (j + 1):ns * (j + 2), :] * self.scale for j in range(d)]
        args = (S0, ca.vertcat(*SC), ca.DM(taus).T, ca.repmat(p, 1, N))
        eq_all, ends, dqs = interval_eqs.map(N)(*args)
        nxt = ca.horzcat(S0[:, 1:], S0[:, 0])
        G = ca.vertcat(eq_all, (ends - nxt) / self.scale)
        self.G = ca.Function("G", [w, p], [ca.reshape(G, -1, 1)])
        self.means = ca.Function("means", [w, p], [ca.sum2(dqs) / self.T])
        self.jacobians = ca.Function("jacobians", [w, p], [interval_jac.map(N)(*args)])
        # dense output: the collocation points, with the Gauss weights (exact for the Fourier coefficients
        # to the order of the method)
        cols = [SC[j][:, k] for k in range(N) for j in range(d)]
        self.dense = ca.Function("dense", [w, p], [ca.horzcat(*cols)])
        self.dense_tau = np.array([(k + r[j]) * h for k in range(N) for j in range(1, d + 1)])
        self.dense_weights = np.array([B[j] * h for k in range(N) for j in range(1, d + 1)])

    # initial guesses ------------------------------------------------------------------------------------------
    def guess(self, pv: np.ndarray, s_init: np.ndarray) -> np.ndarray:
        """Unknowns from a forward sweep of the RK4 interval maps from ``s_init`` (no periodicity imposed)."""
        sc = self.ode.state_scale
        if isinstance(self.tr, MultipleShooting):
            out, s = [], np.asarray(s_init, dtype=float)
            for k in range(self.N):
                out.append(s)
                s = np.asarray(self.interval(s, self.taus[k], pv)[0]).ravel()
            return (np.array(out) / sc).ravel()
        # collocation: a fine RK4 sweep, interpolated at the collocation points
        sweep = _discretisation(self.ode, MultipleShooting(self.N, 8).key, self.backend)
        pts = np.asarray(sweep.dense(sweep.guess(pv, s_init), pv)).T  # (8N, ns) on [0, 1)
        tgrid = sweep.dense_tau
        r = self.colloc[0]
        out = []
        for k in range(self.N):
            for j in range(self.tr.degree + 1):
                tk = (k + r[j]) / self.N
                out.append(np.array([np.interp(tk, tgrid, pts[:, i]) for i in range(self.ns)]) / sc)
        return np.array(out).ravel()


def _transcription_of_key(key):
    return MultipleShooting(*key[1:]) if key[0] == "shooting" else Collocation(*key[1:])


@functools.lru_cache(maxsize=32)
def _discretisation(ode: PeriodicODE, tr_key: tuple, backend: str = "vm") -> _Discretisation:
    return _Discretisation(ode, _transcription_of_key(tr_key), backend)


class _System:
    """The square system in u = [w; z] (z = free parameters scaled by ``zscale``) for one problem structure.

    Residual F(u, p_fixed, targets) = [G(w, p); means(w, p)[cond] - targets].
    """

    def __init__(self, disc: _Discretisation, free_idx: tuple[int, ...], zscale: tuple[float, ...],
                 cond_idx: tuple[int, ...]):
        self.disc = disc
        self.idx = list(free_idx)
        self.zscale = np.asarray(zscale, dtype=float)
        nz = len(free_idx)
        self.nz = nz
        w = ca.MX.sym("w", disc.nw)
        zs = ca.MX.sym("z", nz)
        pfix = ca.MX.sym("p", disc.n_p)
        target = ca.MX.sym("target", nz)
        p = pfix
        for k, i in enumerate(self.idx):
            p = _set_entry(p, i, zs[k] * self.zscale[k])
        mv = disc.means(w, p)
        conds = [mv[ci] - target[k] for k, ci in enumerate(cond_idx)]
        u = ca.vertcat(w, zs)
        G = ca.vertcat(disc.G(w, p), *conds)
        self.nu = disc.nw + nz
        self.F = ca.Function("F", [u, pfix, target], [G])
        self.u_sym, self.pfix_sym, self.target_sym, self.G_sym = u, pfix, target, G

    def split(self, u: np.ndarray):
        u = np.asarray(u).ravel()
        return u[: self.disc.nw], u[self.disc.nw:] * self.zscale


def _set_entry(p, i, value):
    n = p.numel()
    parts = []
    if i > 0:
        parts.append(p[0:i])
    parts.append(value)
    if i < n - 1:
        parts.append(p[i + 1:n])
    return ca.vertcat(*parts)


@functools.lru_cache(maxsize=32)
def _system(ode: PeriodicODE, tr_key: tuple, free_idx: tuple, zscale: tuple, cond_idx: tuple,
            backend: str = "vm") -> _System:
    return _System(_discretisation(ode, tr_key, backend), free_idx, zscale, cond_idx)


@functools.lru_cache(maxsize=32)
def _newton_solver(sys_key, solver_key):
    sys_ = _system(*sys_key)
    _, tol, max_iter = solver_key
    return ca.rootfinder("orbit_newton", "newton", sys_.F,
                         {"abstol": tol, "abstolStep": 1e-14, "max_iter": max_iter, "error_on_fail": False})


@functools.lru_cache(maxsize=32)
def _ipopt_solver(sys_key, solver_key):
    sys_ = _system(*sys_key)
    _, tol, max_iter, print_level, linsol = solver_key
    nlp = {"x": sys_.u_sym, "p": ca.vertcat(sys_.pfix_sym, sys_.target_sym), "f": 0, "g": sys_.G_sym}
    opts = {
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": tol,
        "ipopt.max_iter": max_iter,
        "ipopt.print_level": print_level,
        "ipopt.linear_solver": linsol,
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.sb": "yes",
        "print_time": False,
        "error_on_fail": False,
    }
    return ca.nlpsol("orbit_ipopt", "ipopt", nlp, opts)


@dataclass
class PeriodicSolution:
    """Raw result of :func:`solve_periodic` for any :class:`PeriodicODE`.

    converged : the solver's own convergence flag; status : its status string; residual : max |F(u)| (scaled)
    s0 : (ns,) periodic state at t = 0; p : (n_p,) parameter vector including solved free parameters
    means : (nq,) means of dq/dt over a period; factors : interval Jacobians [J_0 ... J_{N-1}]
    dense_tau, dense_states, dense_weights : samples over one period (phase in [0, 1)) and quadrature weights
    iterations, solve_time_s; u : the unknowns (for warm starts)
    """

    converged: bool
    status: str
    residual: float
    s0: np.ndarray
    p: np.ndarray
    means: np.ndarray
    factors: list
    dense_tau: np.ndarray
    dense_states: np.ndarray
    dense_weights: np.ndarray
    iterations: int
    solve_time_s: float
    u: np.ndarray
    transcription: Any = None
    backend: str = "vm"


def solve_periodic(ode: PeriodicODE, p, transcription=None, solver=None, free: Sequence[int] = (),
                   free_scale: Sequence[float] | None = None, conditions: Sequence[tuple[int, float]] = (),
                   guess=None, bounds: Sequence[tuple[float, float]] | None = None,
                   backend: str | None = None) -> PeriodicSolution:
    """Solve the periodic BVP of a :class:`PeriodicODE` (the engine under :func:`solve_orbit`).

    Parameters
    ----------
    ode : PeriodicODE;  p : (n_p,) parameter values (initial guesses for free entries)
    transcription : MultipleShooting (default) or Collocation;  solver : Ipopt (default) or Newton
    free : indices of parameters that are unknowns;  free_scale : their typical magnitudes (default 1)
    conditions : (index into the means, target) per free parameter
    guess : None (sweep from s = 0), an (ns,) initial state, or a PeriodicSolution of the same structure
    bounds : (lo, hi) per free parameter (IPOPT only)
    backend : 'c' (compiled right-hand side, default when a C compiler exists) or 'vm'
    """
    from .codegen import resolve_backend

    backend = resolve_backend(backend)
    tr = _transcription_from(transcription)
    sv = _solver_from(solver)
    free = tuple(int(i) for i in free)
    zscale = tuple(float(v) for v in (free_scale if free_scale is not None else [1.0] * len(free)))
    if len(conditions) != len(free):
        raise FlycasError(f"{len(free)} free parameter(s) need as many conditions, got {len(conditions)}")
    cond_idx = tuple(int(c[0]) for c in conditions)
    target = np.array([float(c[1]) for c in conditions])
    sys_key = (ode, tr.key, free, zscale, cond_idx, backend)
    sys_ = _system(*sys_key)
    disc = sys_.disc
    pfix = np.asarray(p, dtype=float).ravel().copy()
    if isinstance(guess, PeriodicSolution) and len(guess.u) == sys_.nu and guess.transcription == tr.key:
        u0 = guess.u.copy()
        if sys_.nz:
            u0[disc.nw:] = guess.p[list(free)] / np.asarray(zscale)
    else:
        if guess is None:
            s_init = np.zeros(ode.ns)
        elif isinstance(guess, PeriodicSolution):
            s_init = guess.s0
        else:
            s_init = np.asarray(guess, dtype=float).ravel()
        if s_init.shape != (ode.ns,):
            raise FlycasError(f"guess must be a {ode.ns}-vector or a previous solution, got shape {s_init.shape}")
        u0 = np.concatenate([disc.guess(pfix, s_init), pfix[list(free)] / np.asarray(zscale)])
    start = time.perf_counter()
    if isinstance(sv, Newton):
        rf = _newton_solver(sys_key, sv.key)
        u = np.asarray(rf(u0, pfix, target)).ravel()
        stats = rf.stats()
        iters = int(stats.get("iter_count", -1))
    else:
        lbx, ubx = -np.inf * np.ones(sys_.nu), np.inf * np.ones(sys_.nu)
        for k, (lo, hi) in enumerate(bounds or []):
            lbx[disc.nw + k], ubx[disc.nw + k] = lo / zscale[k], hi / zscale[k]
        nlp = _ipopt_solver(sys_key, sv.key)
        sol = nlp(x0=u0, p=np.concatenate([pfix, target]), lbg=0, ubg=0, lbx=lbx, ubx=ubx)
        u = np.asarray(sol["x"]).ravel()
        stats = nlp.stats()
        iters = int(stats.get("iter_count", -1))
    wall = time.perf_counter() - start
    converged = bool(stats.get("success", False))
    status = str(stats.get("return_status", "unknown"))
    w, z = sys_.split(u)
    pv = pfix.copy()
    pv[list(free)] = z
    finite = bool(np.all(np.isfinite(u)))
    resid = float(np.max(np.abs(np.asarray(sys_.F(u, pfix, target))))) if (finite and sys_.nu) else float("inf")
    return assemble_solution(disc, u, w, pv, converged, status, resid, iters, wall)


def assemble_solution(disc: "_Discretisation", u, w, pv, converged: bool, status: str, resid: float, iters: int,
                      wall: float) -> PeriodicSolution:
    """A :class:`PeriodicSolution` from the unknowns of a discretisation (shared by orbit and design solves)."""
    ode = disc.ode
    finite = bool(np.all(np.isfinite(u)))
    if finite:
        means = np.asarray(disc.means(w, pv)).ravel()
        J = np.asarray(disc.jacobians(w, pv))
        factors = [J[:, ode.ns * k:ode.ns * (k + 1)] for k in range(disc.N)]
        dense = np.asarray(disc.dense(w, pv)).T
    else:
        resid, means, factors = float("inf"), np.full(ode.nq, np.nan), None
        dense = np.full((len(disc.dense_tau), ode.ns), np.nan)
    return PeriodicSolution(converged and finite, status, resid, disc.s0(w), pv, means, factors, disc.dense_tau,
                            dense, disc.dense_weights, iters, wall, np.asarray(u).ravel(), disc.tr.key,
                            disc.backend)


# --- result -------------------------------------------------------------------------------------------------------
@dataclass
class PeriodicOrbit:
    """A periodic orbit of the longitudinal model and its stability (an ``OptimizeResult``-like record).

    Attributes
    ----------
    success : bool
        The solver converged **and** the independent periodicity check passed.
    status, message : solver status string and a human-readable summary
    s0 : (4,) Poincare state (v_x, v_z, theta_b, w_y) at t = 0
    t : (n,) sample times [ms] over one period; states : (n, 6) longitudinal states (x, z, theta_b, v_x, v_z, w_y)
    mean_vx, mean_vz : mean speeds over the period [m/s]
    A_b_deg, delta_phi_deg : body-pitch oscillation amplitude 2|Theta_1| and phase arg Theta_1 - arg Phi_1 [deg]
    multipliers : (4,) complex Floquet multipliers (sorted by modulus); eigenvectors : (4, 4) columns in s
    max_abs_multiplier, stable
    periodicity_residual : max |s(T) - s(0)| of an independent CVODES integration (rtol 1e-12) from s0
    iterations, solve_time_s : solver iterations and wall time
    params : FlyParams (including solved free parameters); free : names of the free parameters
    transcription, solver : descriptions of what was used
    """

    success: bool
    status: str
    message: str
    s0: np.ndarray
    t: np.ndarray
    states: np.ndarray
    mean_vx: float
    mean_vz: float
    A_b_deg: float
    delta_phi_deg: float
    multipliers: np.ndarray
    eigenvectors: np.ndarray
    max_abs_multiplier: float
    stable: bool
    periodicity_residual: float
    iterations: int
    solve_time_s: float
    params: FlyParams
    free: tuple[str, ...] = ()
    transcription: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    floquet_method: str = "schur"
    model: dict = field(default_factory=dict)
    backend: str = "vm"
    _raw: PeriodicSolution | None = field(default=None, repr=False)

    @property
    def interval_jacobians(self) -> list | None:
        """The exact interval Jacobians [J_0 ... J_{N-1}] (None after loading from a file)."""
        return None if self._raw is None else self._raw.factors

    @property
    def paper_alpha(self) -> np.ndarray:
        """The paper's alpha = exp(mu - 1) (eq 2.20, MODEL.md)."""
        return floquet.paper_alpha(self.multipliers)

    @property
    def period(self) -> float:
        return self.params.period

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the keys of ``flycas orbit --json``)."""
        return {
            "success": bool(self.success),
            "status": self.status,
            "message": self.message,
            "mean_vx": float(self.mean_vx),
            "mean_vz": float(self.mean_vz),
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "paper_alpha": [[float(a.real), float(a.imag)] for a in self.paper_alpha],
            "max_abs_multiplier": float(self.max_abs_multiplier),
            "stable": bool(self.stable),
            "A_b_deg": float(self.A_b_deg),
            "delta_phi_deg": float(self.delta_phi_deg),
            "periodicity_residual": float(self.periodicity_residual),
            "solve_time_s": float(self.solve_time_s),
            "iterations": int(self.iterations),
            "s0": [float(v) for v in self.s0],
            "free": list(self.free),
            "params": self.params.to_dict(),
            "transcription": self.transcription,
            "solver": self.solver,
            "floquet_method": self.floquet_method,
            "model": self.model,
            "backend": self.backend,
            "eigenvectors": [[[float(v.real), float(v.imag)] for v in col] for col in self.eigenvectors.T],
            "t": [float(v) for v in self.t],
            "states": [[float(v) for v in row] for row in self.states],
        }

    def save(self, path) -> None:
        """Write to a JSON file (atomically: temporary file + rename)."""
        from .results import write_json_atomic

        write_json_atomic(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: dict) -> "PeriodicOrbit":
        mu = np.array([complex(a, b) for a, b in d["multipliers"]])
        ev = np.array([[complex(a, b) for a, b in col] for col in d["eigenvectors"]]).T
        return cls(
            success=bool(d["success"]), status=d["status"], message=d["message"], s0=np.array(d["s0"]),
            t=np.array(d["t"]), states=np.array(d["states"]), mean_vx=d["mean_vx"], mean_vz=d["mean_vz"],
            A_b_deg=d["A_b_deg"], delta_phi_deg=d["delta_phi_deg"], multipliers=mu, eigenvectors=ev,
            max_abs_multiplier=d["max_abs_multiplier"], stable=bool(d["stable"]),
            periodicity_residual=d["periodicity_residual"], iterations=int(d["iterations"]),
            solve_time_s=d["solve_time_s"], params=FlyParams.from_dict(d["params"]), free=tuple(d["free"]),
            transcription=d["transcription"], solver=d["solver"], floquet_method=d.get("floquet_method", "schur"),
            model=d.get("model", {}), backend=d.get("backend", "vm"),
        )

    @classmethod
    def load(cls, path) -> "PeriodicOrbit":
        with open(path) as fh:
            return cls.from_dict(json.load(fh))


def _describe(obj) -> dict:
    d = asdict(obj)
    d["type"] = type(obj).__name__
    return d


@functools.lru_cache(maxsize=1)
def _stroke_angle() -> ca.Function:
    """phi(t, p): the stroke angle of eq. 2.17 (built once; parameters are an input)."""
    from .kinematics import wing_angles

    t, p = ca.SX.sym("t"), ca.SX.sym("p", len(PARAM_NAMES))
    return ca.Function("stroke_angle", [t, p], [wing_angles(t, ParamView(p))[0]])


def body_oscillation(tau: np.ndarray, theta: np.ndarray, weights: np.ndarray, params: FlyParams):
    """A_b = 2 |Theta_1| and Delta Phi = arg Theta_1 - arg Phi_1 (deg), first harmonics over one period.

    ``tau`` phase samples in [0, 1), ``weights`` quadrature weights summing to 1 (MODEL.md, figure 3a-b).
    """
    T = params.period
    n = len(tau)
    phi = np.asarray(_stroke_angle().map(n)(T * tau.reshape(1, -1),
                                            np.tile(params.to_vector().reshape(-1, 1), (1, n)))).ravel()
    e = np.exp(-2j * np.pi * tau)
    Th = np.sum(weights * theta * e)
    Ph = np.sum(weights * phi * e)
    dphi = math.degrees(np.angle(Th) - np.angle(Ph))
    dphi = (dphi + 180.0) % 360.0 - 180.0
    if dphi == -180.0:
        dphi = 180.0
    return 2.0 * abs(Th), dphi


def periodicity_check(s0: np.ndarray, params: FlyParams, options: ModelOptions, backend: str = "vm") -> float:
    """max |s(T) - s(0)| from an independent CVODES integration (rtol 1e-12, atol 1e-14) of one period."""
    from .simulate import simulate

    y0 = np.array([0.0, 0.0, s0[2], s0[0], s0[1], s0[3]])
    res = simulate(params, beats=1, x0=y0, samples_per_beat=1, rtol=1e-12, atol=1e-14, options=options,
                   backend=backend)
    if not res.success:
        return float("inf")
    yT = res.states[-1]
    sT = np.array([yT[3], yT[4], yT[2], yT[5]])
    return float(np.max(np.abs(sT - s0)))


PERIODICITY_TOL = 1e-7
"""An orbit is reported successful only if the independent CVODES check returns within this (state units)."""


def solve_orbit(problem: PeriodicProblem | None = None, transcription=None, solver=None, guess=None,
                floquet_method: str = "schur", check: bool = True, backend: str | None = None) -> PeriodicOrbit:
    """Solve a periodic-orbit problem of the fly.

    Parameters
    ----------
    problem : PeriodicProblem (default: the model fly, nothing free)
    transcription : MultipleShooting (default) or Collocation
    solver : Ipopt (default), Newton, or the strings 'ipopt' / 'newton'
    guess : initial guess: None (cold start: a forward sweep of one period from rest), a (4,) Poincare state s0,
        or a PeriodicOrbit (warm start: its unknowns when the transcription matches, else its s0)
    floquet_method : 'schur' (periodic Schur, default) or 'product'
    check : run the independent periodicity check (CVODES); ``success`` requires it to pass
    backend : 'c' (compiled dynamics; default when a C compiler exists) or 'vm' (CasADi virtual machine)

    Returns
    -------
    PeriodicOrbit (``success=False`` with a message when the solver fails; a failure never raises)

    Examples
    --------
    >>> hover = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
    >>> orbit = solve_orbit(hover)                                     # doctest: +SKIP
    >>> orbit.params.get("stroke_amplitude_deg"), orbit.max_abs_multiplier   # doctest: +SKIP
    """
    problem = PeriodicProblem() if problem is None else problem
    tr = _transcription_from(transcription)
    ode = fly_ode(problem.model)
    raw_guess = guess._raw if isinstance(guess, PeriodicOrbit) and guess._raw is not None else guess
    if isinstance(raw_guess, PeriodicOrbit):
        raw_guess = raw_guess.s0
    bounds = []
    for name in problem.free:
        sp = spec(name)
        bounds.append((sp.lo * sp.scale, sp.hi * sp.scale))
    sol = solve_periodic(
        ode, problem.params.to_vector(), tr, solver, free=problem.free_index,
        free_scale=[_param_scale(n) for n in problem.free],
        conditions=[(QUANTITIES.index(c.quantity), c.value) for c in problem.conditions],
        guess=raw_guess, bounds=bounds, backend=backend)
    return orbit_from_solution(problem, tr, _solver_from(solver), sol, floquet_method, check)


def _param_scale(name: str) -> float:
    v = abs(FlyParams().to_vector()[param_index(name)])
    return v if v > 0 else spec(name).scale


def orbit_from_solution(problem, tr, sv, sol: PeriodicSolution, floquet_method="schur", check=True) -> PeriodicOrbit:
    """Wrap a :class:`PeriodicSolution` of the fly's ODE into a :class:`PeriodicOrbit` (multipliers, A_b, check)."""
    ok = sol.converged
    message = sol.status
    try:
        params = FlyParams.from_vector(sol.p)
    except ValueError as err:  # a free parameter left its range
        params = problem.params
        ok, message = False, f"{sol.status}; free parameter out of range: {err}"
    finite = bool(np.all(np.isfinite(sol.u)))
    mu, vecs = np.full(4, np.nan + 0j), np.full((4, 4), np.nan + 0j)
    if sol.factors is not None:
        try:
            fl = floquet.multipliers(sol.factors, floquet_method)
            mu, vecs = fl.multipliers, fl.eigenvectors
        except (FloatingPointError, ValueError, np.linalg.LinAlgError) as err:
            ok, message = False, f"{message}; multipliers not computable: {err}"
    S = sol.dense_states
    tau = sol.dense_tau
    T = params.period
    if finite:
        A_b, dphi = body_oscillation(tau, S[:, 2], sol.dense_weights, params)
    else:
        A_b, dphi = float("nan"), float("nan")
    tt = T * tau
    x = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 0] + S[:-1, 0]))])
    zz = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 1] + S[:-1, 1]))])
    states = np.column_stack([x, zz, S[:, 2], S[:, 0], S[:, 1], S[:, 3]])
    residual = periodicity_check(sol.s0, params, problem.model, sol.backend) if (check and finite) else float("nan")
    success = bool(ok and finite and sol.residual < 1e-6 and (not check or residual <= PERIODICITY_TOL))
    if ok and not success:
        message = (f"{sol.status}; rejected: residual {sol.residual:.2e}, independent periodicity check "
                   f"{residual:.2e} (tolerance {PERIODICITY_TOL:g})")
    elif not ok:
        message = f"solver did not converge: {message} (max residual {sol.residual:.2e})"
    else:
        message = f"{sol.status}: converged, periodicity check {residual:.1e}"
    max_abs = float(np.max(np.abs(mu))) if np.all(np.isfinite(mu)) else float("nan")
    mean_vx, mean_vz = (float(v) for v in sol.means)
    return PeriodicOrbit(
        success=success, status=sol.status, message=message, s0=sol.s0, t=tt, states=states,
        mean_vx=mean_vx, mean_vz=mean_vz, A_b_deg=math.degrees(A_b), delta_phi_deg=float(dphi),
        multipliers=mu, eigenvectors=vecs, max_abs_multiplier=max_abs, stable=bool(max_abs < 1.0),
        periodicity_residual=residual, iterations=sol.iterations, solve_time_s=sol.solve_time_s, params=params,
        free=problem.free, transcription=_describe(tr), solver=_describe(sv), floquet_method=floquet_method,
        model=asdict(problem.model), backend=sol.backend, _raw=sol,
    )


# --- stability in the full 3-D model ----------------------------------------------------------------------------
MINIMAL_3D_NAMES = ("u", "v", "w", "d_roll", "d_pitch", "d_yaw", "p", "q", "r")
"""Minimal coordinates of the 3-D Poincare map: body-frame velocity, a body-frame rotation vector, body rates."""


@functools.lru_cache(maxsize=8)
def _full_rhs10(model_options: ModelOptions, backend: str):
    """The position-free 3-D right-hand side (v_B, q, w_B) in phase time, from the simulation's (compiled) RHS."""
    from .simulate import _phase_rhs

    g = _phase_rhs(model_options, "3d", backend)
    Sym = ca.SX if g.is_a("SXFunction") else ca.MX
    n_p = g.size1_in(2) - 1
    x, tau, p = Sym.sym("x", 10), Sym.sym("tau"), Sym.sym("p", n_p)
    dx = g(ca.vertcat(0, 0, 0, x), tau, ca.vertcat(p, 0))[3:13]
    return ca.Function("flycas_rhs10", [x, tau, p], [dx])


@functools.lru_cache(maxsize=8)
def _full_interval(model_options: ModelOptions, N: int, M: int, backend: str = "vm"):
    """RK4 interval map of the 10-state position-free 3-D model (v_B, q, w_B) and its exact Jacobian."""
    f = _full_rhs10(model_options, backend)
    Sym = ca.SX if f.is_a("SXFunction") else ca.MX
    x, tau, p = Sym.sym("x", 10), Sym.sym("tau"), Sym.sym("p", f.size1_in(2))
    h = 1.0 / (N * M)
    k1 = f(x, tau, p)
    k2 = f(x + h / 2 * k1, tau + h / 2, p)
    k3 = f(x + h / 2 * k2, tau + h / 2, p)
    k4 = f(x + h * k3, tau + h, p)
    out = [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)]
    step = ca.Function("step10", [x, tau, p], ca.cse(out) if Sym is ca.SX else out)
    X, T0, P = ca.MX.sym("x", 10), ca.MX.sym("tau0"), ca.MX.sym("p", f.size1_in(2))
    xs = X
    for j in range(M):
        xs = step(xs, T0 + j * h, P)
    return ca.Function("interval10", [X, T0, P], [xs, ca.jacobian(xs, X)])


def _chart(x: np.ndarray):
    """E (10 x 9): minimal -> full perturbations at x; P (9 x 10): full -> minimal (P E = I)."""
    q = x[3:7] / np.linalg.norm(x[3:7])
    q0, qv = q[0], q[1:]

    def qmul_right(a):  # matrix of delta -> q * (0, delta) / 2
        L = np.zeros((4, 3))
        L[0, :] = -qv
        L[1:, :] = q0 * np.eye(3) + np.array([[0, -qv[2], qv[1]], [qv[2], 0, -qv[0]], [-qv[1], qv[0], 0]])
        return 0.5 * L

    E = np.zeros((10, 9))
    E[0:3, 0:3] = np.eye(3)
    E[3:7, 3:6] = qmul_right(q)
    E[7:10, 6:9] = np.eye(3)
    P = np.zeros((9, 10))
    P[0:3, 0:3] = np.eye(3)
    P[3:6, 3:7] = 4.0 * qmul_right(q).T  # delta = 2 vec(conj(q) * dq) = 2 L^T dq, and L^T L = I for unit q
    P[6:9, 7:10] = np.eye(3)
    return E, P


def full_model_multipliers(orbit: "PeriodicOrbit", intervals: int = 20, steps: int = 10,
                           method: str = "schur", backend: str | None = None) -> floquet.FloquetResult:
    """Floquet multipliers of the full 3-D model at a longitudinal periodic orbit (lateral and longitudinal modes).

    The orbit's initial state is embedded in the 13-state model; the cyclic positions are dropped (the RHS does not
    depend on them) and the quaternion is replaced by a body-frame rotation vector, so that the 9 minimal
    coordinates :data:`MINIMAL_3D_NAMES` carry no spurious multiplier from |q|.  The map is the RK4 discretisation
    with ``intervals x steps`` steps per period, its interval Jacobians J_k by AD, reduced to
    J_k^min = P(x_{k+1}) J_k E(x_k).  Rotating the whole orbit about the vertical gives another orbit, so the heading
    mode is neutral: exactly one multiplier is 1 (to round-off).
    """
    from .codegen import resolve_backend

    F = _full_interval(ModelOptions(**orbit.model) if orbit.model else ModelOptions(), int(intervals), int(steps),
                       resolve_backend(backend))
    pv = orbit.params.to_vector()
    s0 = orbit.s0
    x = np.asarray(long_to_full([0.0, 0.0, s0[2], s0[0], s0[1], s0[3]])).ravel()[3:13]
    factors, xs = [], [x]
    for k in range(intervals):
        xn, J = F(xs[-1], k / intervals, pv)
        xs.append(np.asarray(xn).ravel())
        factors.append(np.asarray(J))
    mins = []
    for k in range(intervals):
        E, _ = _chart(xs[k])
        _, P = _chart(xs[k + 1])
        mins.append(P @ factors[k] @ E)
    return floquet.multipliers(mins, method)
