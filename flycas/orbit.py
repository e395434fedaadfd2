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
    'radau' per interval.  Gauss-Legendre of degree d is superconvergent of order 2d at the interval ends."""

    intervals: int = 40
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


# --- the discretised periodic ODE -----------------------------------------------------------------------------
def _poincare_ode(model: FlyModel):
    """ds/dtau and d(x, z)/dtau in phase time tau = t/T, as an SX Function (s, tau, p) -> (ds, dq)."""
    s = ca.SX.sym("s", 4)
    tau = ca.SX.sym("tau")
    p = ca.SX.sym("p", model.n_p)
    T = 1.0 / p[_IFREQ]
    y = ca.vertcat(0, 0, s[2], s[0], s[1], s[3])
    dy = model.rhs_long(y, T * tau, p)
    ds = T * ca.vertcat(dy[3], dy[4], dy[2], dy[5])
    dq = T * ca.vertcat(dy[0], dy[1])
    return ca.Function("poincare_ode", [s, tau, p], [ds, dq], ["s", "tau", "p"], ["ds", "dq"])


class _Discretisation:
    """Unknowns w (scaled), residuals and derived quantities of one transcription of the periodic BVP."""

    def __init__(self, model: FlyModel, tr):
        self.tr = tr
        self.model = model
        self.ode = _poincare_ode(model)
        self.n_p = model.n_p
        N = tr.intervals
        self.N = N
        p = ca.MX.sym("p", self.n_p)
        if isinstance(tr, MultipleShooting):
            self._build_shooting(p)
        else:
            self._build_collocation(p)

    # shooting ----------------------------------------------------------------------------------------------
    def _build_shooting(self, p):
        N, M = self.tr.intervals, self.tr.steps
        h = 1.0 / (N * M)
        s, q, tau, ps = ca.SX.sym("s", 4), ca.SX.sym("q", 2), ca.SX.sym("tau"), ca.SX.sym("p", self.n_p)
        f = self.ode
        k1, l1 = f(s, tau, ps)
        k2, l2 = f(s + h / 2 * k1, tau + h / 2, ps)
        k3, l3 = f(s + h / 2 * k2, tau + h / 2, ps)
        k4, l4 = f(s + h * k3, tau + h, ps)
        s_next = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q_next = q + h / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
        step = ca.Function("rk4_step", [s, q, tau, ps], [s_next, q_next, tau + h])
        # One interval = M steps; intervals mapped over the N start phases.
        S = ca.MX.sym("S", 4)
        Q = ca.MX.sym("Q", 2)
        T0 = ca.MX.sym("tau0")
        P = ca.MX.sym("p", self.n_p)
        xs, qs, ts = S, ca.MX.zeros(2), T0
        samples = []
        for _ in range(M):
            samples.append(xs)
            xs, qs, ts = step(xs, qs, ts, P)
        self.interval = ca.Function("interval", [S, T0, P], [xs, qs], ["s0", "tau0", "p"], ["s1", "dq"])
        self.interval_samples = ca.Function("interval_samples", [S, T0, P], [ca.horzcat(*samples)])
        self.interval_jac = ca.Function("interval_jac", [S, T0, P], [ca.jacobian(xs, S)])
        taus = np.arange(N) / N
        self.taus = taus
        # unknowns: scaled s_k, k = 0..N-1
        self.nw = 4 * N
        w = ca.MX.sym("w", self.nw)
        Sk = ca.reshape(w, 4, N) * ca.DM(STATE_SCALE)
        ends, dqs = self.interval.map(N)(Sk, ca.DM(taus).T, ca.repmat(p, 1, N))
        nxt = ca.horzcat(Sk[:, 1:], Sk[:, 0])
        G = ca.reshape((ends - nxt) / ca.DM(STATE_SCALE), -1, 1)
        dq = ca.sum2(dqs)
        T = 1.0 / p[_IFREQ]
        self.G = ca.Function("G", [w, p], [G])
        self.mean_v = ca.Function("mean_v", [w, p], [dq / T])  # (mean v_x, mean v_z), mm/ms = m/s
        self.s0 = lambda wv: np.asarray(wv[:4]).ravel() * STATE_SCALE
        jacs = self.interval_jac.map(N)(Sk, ca.DM(taus).T, ca.repmat(p, 1, N))
        self.jacobians = ca.Function("jacobians", [w, p], [jacs])  # 4 x 4N, [J_0 ... J_{N-1}]
        smp = self.interval_samples.map(N)(Sk, ca.DM(taus).T, ca.repmat(p, 1, N))
        self.dense = ca.Function("dense", [w, p], [smp])  # 4 x (N M): uniform samples on [0, 1)
        self.dense_tau = np.arange(N * M) / (N * M)
        self.dense_weights = np.full(N * M, 1.0 / (N * M))  # periodic trapezoid

    def shooting_guess(self, pv: np.ndarray, s0: np.ndarray) -> np.ndarray:
        """Unknowns from integrating the interval maps from s0 (a forward sweep, no periodicity)."""
        out = []
        s = np.asarray(s0, dtype=float)
        for k in range(self.N):
            out.append(s)
            s = np.asarray(self.interval(s, self.taus[k], pv)[0]).ravel()
        return (np.array(out) / STATE_SCALE).ravel()

    # collocation --------------------------------------------------------------------------------------------
    def _build_collocation(self, p):
        N, d = self.tr.intervals, self.tr.degree
        h = 1.0 / N
        r = [0.0] + list(ca.collocation_points(d, self.tr.scheme))
        C = np.zeros((d + 1, d + 1))  # C[j, r]: derivative of basis j at point r
        D = np.zeros(d + 1)  # basis values at the interval end
        B = np.zeros(d + 1)  # quadrature weights
        for j in range(d + 1):
            coeff = np.array([1.0])
            for rr in range(d + 1):
                if rr != j:
                    coeff = np.convolve(coeff, [1.0 / (r[j] - r[rr]), -r[rr] / (r[j] - r[rr])])
            poly = np.poly1d(coeff)
            D[j] = poly(1.0)
            dpoly = np.polyder(poly)
            for rr in range(d + 1):
                C[j, rr] = dpoly(r[rr])
            B[j] = np.polyint(poly)(1.0)
        self.colloc = (r, C, D, B)
        s0 = ca.SX.sym("s0", 4)
        Sc = ca.SX.sym("Sc", 4 * d)  # [S_1; ...; S_d] stacked
        tau0 = ca.SX.sym("tau0")
        ps = ca.SX.sym("p", self.n_p)
        Xs = [s0] + [Sc[4 * j:4 * j + 4] for j in range(d)]
        eqs, end, dq = [], D[0] * s0, ca.SX.zeros(2)
        for j in range(1, d + 1):
            xp = sum(C[rr, j] * Xs[rr] for rr in range(d + 1))
            fj, qj = self.ode(Xs[j], tau0 + h * r[j], ps)
            eqs.append((h * fj - xp) / ca.DM(STATE_SCALE))
            end = end + D[j] * Xs[j]
            dq = dq + B[j] * h * qj
        eqs = ca.vertcat(*eqs)
        self.interval_eqs = ca.Function("colloc_interval", [s0, Sc, tau0, ps], [eqs, end, dq])
        # condensed interval Jacobian: d end / d s0 with the collocation equations eliminated
        dE_ds0 = ca.jacobian(end, s0)
        dE_dSc = ca.jacobian(end, Sc)
        dg_ds0 = ca.jacobian(eqs, s0)
        dg_dSc = ca.jacobian(eqs, Sc)
        Jc = dE_ds0 - dE_dSc @ ca.solve(dg_dSc, dg_ds0)
        self.interval_jac = ca.Function("colloc_jac", [s0, Sc, tau0, ps], [Jc])
        taus = np.arange(N) / N
        self.taus = taus
        nper = 4 * (d + 1)
        self.nw = nper * N
        w = ca.MX.sym("w", self.nw)
        W = ca.reshape(w, nper, N)
        S0 = W[0:4, :] * ca.DM(STATE_SCALE)
        SC = [W[4 + 4 * j:8 + 4 * j, :] * ca.DM(STATE_SCALE) for j in range(d)]
        ScAll = ca.vertcat(*SC)  # 4d x N, column = vec of (4 x d)
        fm = self.interval_eqs.map(N)
        eq_all, ends, dqs = fm(S0, ScAll, ca.DM(taus).T, ca.repmat(p, 1, N))
        nxt = ca.horzcat(S0[:, 1:], S0[:, 0])
        cont = (ends - nxt) / ca.DM(STATE_SCALE)
        G = ca.vertcat(eq_all, cont)
        self.G = ca.Function("G", [w, p], [ca.reshape(G, -1, 1)])
        T = 1.0 / p[_IFREQ]
        self.mean_v = ca.Function("mean_v", [w, p], [ca.sum2(dqs) / T])
        self.s0 = lambda wv: np.asarray(wv[:4]).ravel() * STATE_SCALE
        jacs = self.interval_jac.map(N)(S0, ScAll, ca.DM(taus).T, ca.repmat(p, 1, N))
        self.jacobians = ca.Function("jacobians", [w, p], [jacs])
        # dense output: the collocation points themselves, with the Gauss quadrature weights
        self.dense = ca.Function("dense", [w, p], [ca.horzcat(*[ca.horzcat(*[SC[j][:, k] for j in range(d)])
                                                                for k in range(N)])])
        self.dense_tau = np.array([(k + r[j]) * h for k in range(N) for j in range(1, d + 1)])
        self.dense_weights = np.array([B[j] * h for k in range(N) for j in range(1, d + 1)])

    def collocation_guess(self, pv: np.ndarray, s0: np.ndarray) -> np.ndarray:
        """Unknowns from a forward integration (CVODES) sampled at the collocation points."""
        from .simulate import simulate

        r = self.colloc[0]
        d = self.tr.degree
        prm = FlyParams.from_vector(pv)
        # sample finely and interpolate linearly: only an initial guess
        res = simulate(prm, beats=1, x0=[0, 0, s0[2], s0[0], s0[1], s0[3]], samples_per_beat=20 * self.N,
                       rtol=1e-8, atol=1e-10, options=self.model.options)
        if not res.success:
            Y = np.tile(np.array([0, 0, s0[2], s0[0], s0[1], s0[3]]), (20 * self.N + 1, 1))
        else:
            Y = res.states
        tgrid = np.linspace(0, 1, len(Y))
        S = np.column_stack([Y[:, 3], Y[:, 4], Y[:, 2], Y[:, 5]])
        out = []
        for k in range(self.N):
            for j in range(d + 1):
                tk = (k + r[j]) / self.N
                out.append([np.interp(tk, tgrid, S[:, i]) for i in range(4)] / STATE_SCALE)
        return np.array(out).ravel()

    def guess(self, pv, s0):
        if isinstance(self.tr, MultipleShooting):
            return self.shooting_guess(pv, s0)
        return self.collocation_guess(pv, s0)


@functools.lru_cache(maxsize=32)
def _discretisation(model_options: ModelOptions, tr_key: tuple) -> _Discretisation:
    tr = MultipleShooting(*tr_key[1:]) if tr_key[0] == "shooting" else Collocation(*tr_key[1:])
    return _Discretisation(FlyModel.build(model_options), tr)


class _System:
    """The square system in unknowns u = [w; z_scaled] (z = free parameters) for one problem structure."""

    def __init__(self, disc: _Discretisation, free: tuple[str, ...], quantities: tuple[str, ...]):
        self.disc = disc
        self.free = free
        self.idx = [param_index(n) for n in free]
        self.zscale = np.array([_param_scale(n) for n in free])
        nz = len(free)
        self.nz = nz
        w = ca.MX.sym("w", disc.nw)
        zs = ca.MX.sym("z", nz)
        pfix = ca.MX.sym("p", disc.n_p)
        target = ca.MX.sym("target", nz)
        p = pfix
        for k, i in enumerate(self.idx):
            p = _set_entry(p, i, zs[k] * self.zscale[k])
        mv = disc.mean_v(w, p)
        conds = [mv[QUANTITIES.index(qn)] - target[k] for k, qn in enumerate(quantities)]
        u = ca.vertcat(w, zs)
        G = ca.vertcat(disc.G(w, p), *conds)
        self.nu = disc.nw + nz
        self.F = ca.Function("F", [u, pfix, target], [G])
        self.p_of = ca.Function("p_of", [u, pfix], [p])
        self.u_sym, self.pfix_sym, self.target_sym, self.G_sym = u, pfix, target, G

    def split(self, u: np.ndarray):
        u = np.asarray(u).ravel()
        return u[: self.disc.nw], u[self.disc.nw:] * self.zscale


def _param_scale(name: str) -> float:
    sp = spec(name)
    v = abs(FlyParams().to_vector()[param_index(name)])
    return v if v > 0 else sp.scale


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
def _system(model_options: ModelOptions, tr_key: tuple, free: tuple, quantities: tuple) -> _System:
    return _System(_discretisation(model_options, tr_key), free, quantities)


@functools.lru_cache(maxsize=32)
def _newton_solver(model_options, tr_key, free, quantities, solver_key):
    sys_ = _system(model_options, tr_key, free, quantities)
    _, tol, max_iter = solver_key
    return ca.rootfinder("orbit_newton", "newton", sys_.F,
                         {"abstol": tol, "abstolStep": 1e-14, "max_iter": max_iter, "error_on_fail": False})


@functools.lru_cache(maxsize=32)
def _ipopt_solver(model_options, tr_key, free, quantities, solver_key):
    sys_ = _system(model_options, tr_key, free, quantities)
    _, tol, max_iter, print_level, linsol = solver_key
    nlp = {"x": sys_.u_sym, "p": ca.vertcat(sys_.pfix_sym, sys_.target_sym), "f": 0, "g": sys_.G_sym}
    opts = {
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": tol,
        "ipopt.max_iter": max_iter,
        "ipopt.print_level": print_level,
        "ipopt.linear_solver": linsol,
        "ipopt.hessian_approximation": "limited-memory",
        "print_time": False,
        "error_on_fail": False,
    }
    return ca.nlpsol("orbit_ipopt", "ipopt", nlp, opts)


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
    _u: np.ndarray | None = field(default=None, repr=False)
    _interval_jacobians: list | None = field(default=None, repr=False)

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
        )

    @classmethod
    def load(cls, path) -> "PeriodicOrbit":
        with open(path) as fh:
            return cls.from_dict(json.load(fh))


def _describe(obj) -> dict:
    d = asdict(obj)
    d["type"] = type(obj).__name__
    return d


def body_oscillation(tau: np.ndarray, theta: np.ndarray, weights: np.ndarray, params: FlyParams):
    """A_b = 2 |Theta_1| and Delta Phi = arg Theta_1 - arg Phi_1 (deg), first harmonics over one period.

    ``tau`` phase samples in [0, 1), ``weights`` quadrature weights summing to 1 (MODEL.md, figure 3a-b).
    """
    from .kinematics import wing_angles

    t = ca.SX.sym("t")
    phi_f = ca.Function("phi", [t], [wing_angles(t, ParamView(ca.DM(params.to_vector())))[0]])
    T = params.period
    phi = np.asarray(phi_f.map(len(tau))(T * tau.reshape(1, -1))).ravel()
    e = np.exp(-2j * np.pi * tau)
    Th = np.sum(weights * theta * e)
    Ph = np.sum(weights * phi * e)
    dphi = math.degrees(np.angle(Th) - np.angle(Ph))
    dphi = (dphi + 180.0) % 360.0 - 180.0
    if dphi == -180.0:
        dphi = 180.0
    return 2.0 * abs(Th), dphi


def periodicity_check(s0: np.ndarray, params: FlyParams, options: ModelOptions) -> float:
    """max |s(T) - s(0)| from an independent CVODES integration (rtol 1e-12, atol 1e-14) of one period."""
    from .simulate import simulate

    y0 = np.array([0.0, 0.0, s0[2], s0[0], s0[1], s0[3]])
    res = simulate(params, beats=1, x0=y0, samples_per_beat=1, rtol=1e-12, atol=1e-14, options=options)
    if not res.success:
        return float("inf")
    yT = res.states[-1]
    sT = np.array([yT[3], yT[4], yT[2], yT[5]])
    return float(np.max(np.abs(sT - s0)))


PERIODICITY_TOL = 1e-7
"""An orbit is reported successful only if the independent CVODES check returns within this (state units)."""


def solve_orbit(problem: PeriodicProblem | None = None, transcription=None, solver=None, guess=None,
                floquet_method: str = "schur", check: bool = True) -> PeriodicOrbit:
    """Solve a periodic-orbit problem.

    Parameters
    ----------
    problem : PeriodicProblem (default: the model fly, nothing free)
    transcription : MultipleShooting (default) or Collocation
    solver : Ipopt (default), Newton, or the strings 'ipopt' / 'newton'
    guess : initial guess: None (cold start: forward sweep from rest), a (4,) Poincare state s0, or a
        PeriodicOrbit of the same transcription (warm start: its unknowns and free parameters)
    floquet_method : 'schur' (periodic Schur, default) or 'product'
    check : run the independent periodicity check (CVODES); ``success`` requires it to pass

    Returns
    -------
    PeriodicOrbit (``success=False`` with a message when the solver fails; never raises for a solver failure)
    """
    problem = PeriodicProblem() if problem is None else problem
    tr = _transcription_from(transcription)
    sv = _solver_from(solver)
    quantities = tuple(c.quantity for c in problem.conditions)
    sys_ = _system(problem.model, tr.key, problem.free, quantities)
    disc = sys_.disc
    pfix = problem.params.to_vector()
    target = np.array([c.value for c in problem.conditions], dtype=float)
    z0 = pfix[sys_.idx] / sys_.zscale if sys_.nz else np.zeros(0)
    if isinstance(guess, PeriodicOrbit) and guess._u is not None and len(guess._u) == sys_.nu \
            and guess.transcription.get("type") == type(tr).__name__:
        w0 = guess._u[: disc.nw]
        z0 = guess.params.to_vector()[sys_.idx] / sys_.zscale if sys_.nz else z0
    else:
        s_init = np.zeros(4) if guess is None else (guess.s0 if isinstance(guess, PeriodicOrbit)
                                                    else np.asarray(guess, dtype=float).ravel())
        if s_init.shape != (4,):
            raise FlycasError(f"guess must be a 4-vector (v_x, v_z, theta_b, w_y) or a PeriodicOrbit, got {guess!r}")
        pv0 = pfix.copy()
        w0 = disc.guess(pv0, s_init)
    u0 = np.concatenate([w0, z0])

    start = time.perf_counter()
    if isinstance(sv, Newton):
        rf = _newton_solver(problem.model, tr.key, problem.free, quantities, sv.key)
        u = np.asarray(rf(u0, pfix, target)).ravel()
        stats = rf.stats()
        ok = bool(stats.get("success", False))
        status = stats.get("return_status", "unknown")
        iters = int(stats.get("iter_count", -1))
    else:
        lbx = -np.inf * np.ones(sys_.nu)
        ubx = np.inf * np.ones(sys_.nu)
        for k, name in enumerate(problem.free):
            sp = spec(name)
            lbx[disc.nw + k] = sp.lo * sp.scale / sys_.zscale[k]
            ubx[disc.nw + k] = sp.hi * sp.scale / sys_.zscale[k]
        nlp = _ipopt_solver(problem.model, tr.key, problem.free, quantities, sv.key)
        sol = nlp(x0=u0, p=np.concatenate([pfix, target]), lbg=0, ubg=0, lbx=lbx, ubx=ubx)
        u = np.asarray(sol["x"]).ravel()
        stats = nlp.stats()
        ok = bool(stats.get("success", False))
        status = stats.get("return_status", "unknown")
        iters = int(stats.get("iter_count", -1))
    wall = time.perf_counter() - start
    return _make_orbit(problem, tr, sv, sys_, u, pfix, target, ok, status, iters, wall, floquet_method, check)


def _make_orbit(problem, tr, sv, sys_, u, pfix, target, ok, status, iters, wall, floquet_method, check):
    disc = sys_.disc
    w, z = sys_.split(u)
    pv = pfix.copy()
    pv[sys_.idx] = z
    message = status
    try:
        params = FlyParams.from_vector(pv)
    except ValueError as err:  # a free parameter left its range
        params = problem.params
        ok, message = False, f"{status}; free parameter out of range: {err}"
    finite = bool(np.all(np.isfinite(u)))
    resid = np.asarray(sys_.F(u, pfix, target)).ravel() if finite else np.array([np.inf])
    resid_max = float(np.max(np.abs(resid))) if resid.size else 0.0
    mv = np.asarray(disc.mean_v(w, pv)).ravel() if finite else np.array([np.nan, np.nan])
    s0 = disc.s0(w)
    # Floquet multipliers from the exact interval Jacobians
    try:
        J = np.asarray(disc.jacobians(w, pv))
        factors = [J[:, 4 * k:4 * k + 4] for k in range(disc.N)]
        fl = floquet.multipliers(factors, floquet_method)
        mu, vecs = fl.multipliers, fl.eigenvectors
    except (FloatingPointError, ValueError, np.linalg.LinAlgError) as err:
        factors = None
        mu, vecs = np.full(4, np.nan + 0j), np.full((4, 4), np.nan + 0j)
        ok, message = False, f"{message}; multipliers not computable: {err}"
    # dense samples for A_b, Delta Phi and the stored trajectory
    S = np.asarray(disc.dense(w, pv)).T if finite else np.full((len(disc.dense_tau), 4), np.nan)
    tau = disc.dense_tau
    T = params.period
    A_b, dphi = body_oscillation(tau, S[:, 2], disc.dense_weights, params) if finite else (np.nan, np.nan)
    # positions along the orbit from the sampled velocities (trapezoid on the non-uniform grid, for display)
    tt = T * tau
    x = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 0] + S[:-1, 0]))])
    zz = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 1] + S[:-1, 1]))])
    states = np.column_stack([x, zz, S[:, 2], S[:, 0], S[:, 1], S[:, 3]])
    residual = periodicity_check(s0, params, problem.model) if (check and finite) else float("nan")
    success = bool(ok and finite and resid_max < 1e-6 and (not check or residual <= PERIODICITY_TOL))
    if ok and not success:
        message = (f"{status}; rejected: residual {resid_max:.2e}, independent periodicity check "
                   f"{residual:.2e} (tolerance {PERIODICITY_TOL:g})")
    elif not ok:
        message = f"solver did not converge: {message} (max residual {resid_max:.2e})"
    else:
        message = f"{status}: converged, periodicity check {residual:.1e}"
    max_abs = float(np.max(np.abs(mu))) if np.all(np.isfinite(mu)) else float("nan")
    return PeriodicOrbit(
        success=success, status=status, message=message, s0=s0, t=tt, states=states,
        mean_vx=float(mv[0]), mean_vz=float(mv[1]), A_b_deg=math.degrees(A_b), delta_phi_deg=float(dphi),
        multipliers=mu, eigenvectors=vecs, max_abs_multiplier=max_abs, stable=bool(max_abs < 1.0),
        periodicity_residual=residual, iterations=iters, solve_time_s=wall, params=params, free=problem.free,
        transcription=_describe(tr), solver=_describe(sv), floquet_method=floquet_method, _u=u,
        _interval_jacobians=factors,
    )
