"""Periodic flight of the fly (section 2.4): orbits, trim, body oscillation, stability.

The fly is a client of the general engine :mod:`flycas.periodic`: its longitudinal model is a forced periodic ODE
(:func:`flycas.phase.fly_ode`; state s = (v_x, v_z, theta_b, omega_y), forcing period 1/f), and a periodic orbit is
a state s0 at t = 0 that returns to itself after one wing beat.  This module adds what is specific to the fly:

* :class:`PeriodicProblem` -- the parameters (:class:`~flycas.params.FlyParams`), which of them are free (by
  user-facing name, e.g. ``stroke_amplitude_deg``) and the extra conditions that fix them (:class:`Condition`:
  ``mean_vz = 0`` is hovering), the model structure;
* :func:`solve_orbit` -> :class:`PeriodicOrbit` -- the orbit with its mean speeds, the body-oscillation amplitude
  A_b and phase Delta Phi (figure 3a-b), the Floquet multipliers and the paper's alpha = exp(mu - 1) (eq 2.20,
  docs/MODEL.md), and an independent periodicity check by CVODES that ``success`` requires.

Transcriptions and solvers are the engine's (:class:`~flycas.periodic.MultipleShooting`,
:class:`~flycas.periodic.Collocation`, :class:`~flycas.periodic.Newton`, :class:`~flycas.periodic.Ipopt`; re-exported
here).  The 3-D (lateral) multipliers of a longitudinal orbit are in :mod:`flycas.stability3d`.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .errors import FlycasError
from .model import ModelOptions
from .params import DESIGN_PARAMETERS, FlyParams, ParamView, is_design_parameter, spec
from .periodic import (Collocation, Ipopt, MultipleShooting, Newton, PeriodicSolution, solve_periodic,
                       solver_from, transcription_from)
from .phase import AVERAGE_NAMES, STATE_SCALE, fly_ode
from .states import POINCARE_NAMES, long_state_names, long_state_units, poincare_names, poincare_units

__all__ = [
    "Condition",
    "PeriodicProblem",
    "MultipleShooting",
    "Collocation",
    "Ipopt",
    "Newton",
    "PeriodicOrbit",
    "solve_orbit",
    "orbit_from_solution",
    "body_oscillation",
    "periodicity_check",
    "paper_alpha",
    "QUANTITIES",
    "STATE_SCALE",
    "POINCARE_NAMES",
    "PERIODICITY_TOL",
    "free_fields",
]

QUANTITIES = AVERAGE_NAMES
"""Quantities that extra conditions can prescribe: mean horizontal and vertical speed over a period [m/s]."""

PERIODICITY_TOL = 1e-7
"""An orbit is reported successful only if the independent CVODES check returns within this (state units)."""

PITCH_TRANSCRIPTION = MultipleShooting(64, 8)
"""The default transcription when the wing pitch is a state (:mod:`flycas.wing_pitch`): the pitch reversals are
sharper than the body's motion, and RK4 with 20 x 8 steps leaves the passive hover 2.7e-6 from periodic, 64 x 8
about 3e-8 (fourth order; measured on the passive hover at k = 6 uN mm/rad)."""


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
            if not is_design_parameter(name):
                raise FlycasError(f"free parameter {name!r} cannot be an unknown (allowed: {DESIGN_PARAMETERS} "
                                  "and waveform coefficients)")
            if name not in self.params.param_names:
                raise FlycasError(f"free parameter {name!r} is not a parameter of this problem "
                                  f"(waveform orders {self.params.waveform.orders})")
        if len(set(self.free)) != len(self.free):
            raise FlycasError(f"free parameters must be distinct: {self.free}")
        if len(self.free) != len(self.conditions):
            raise FlycasError(f"{len(self.free)} free parameter(s) need as many extra conditions, "
                              f"got {len(self.conditions)}")
        if len({c.quantity for c in self.conditions}) != len(self.conditions):
            raise FlycasError(f"conditions must prescribe distinct quantities: {self.conditions}")
        self.model.check_params(self.params)


def free_fields(names) -> tuple[str, ...]:
    """The fly ODE's parameter names (internal fields) of user-facing parameter names."""
    return tuple(spec(n).field for n in names)


def _internal_bounds(names) -> dict[str, tuple[float, float]]:
    """Each parameter's allowed range in internal units, keyed by its field name (for the engine's bounds)."""
    out = {}
    for name in names:
        sp = spec(name)
        out[sp.field] = (sp.lo * sp.scale, sp.hi * sp.scale)
    return out


# --- result -------------------------------------------------------------------------------------------------------
def paper_alpha(mu) -> np.ndarray:
    """The paper's alpha = exp(lambda T) with lambda the eigenvalues of D = (dM/ds - I)/T: alpha = exp(mu - 1)."""
    return np.exp(np.asarray(mu, dtype=complex) - 1.0)


@dataclass
class PeriodicOrbit:
    """A periodic orbit of the longitudinal model and its stability (an ``OptimizeResult``-like record).

    Attributes
    ----------
    success : bool
        The solver converged **and** the independent periodicity check passed.
    status, message : solver status string and a human-readable summary
    s0 : (4,) Poincare state (v_x, v_z, theta_b, w_y) at t = 0 [m/s, m/s, rad, rad/ms]; (6,) with the wing pitch
        (psi, psi_dot) [rad, rad/ms] a state (:mod:`flycas.wing_pitch`)
    t : (n,) sample times [ms] over one period; states : (n, 6) longitudinal states (x, z, theta_b, v_x, v_z, w_y)
        ((n, 8) with psi, psi_dot)
    mean_vx, mean_vz : mean speeds over the period [m/s]
    A_b_deg, delta_phi_deg : body-pitch oscillation amplitude 2|Theta_1| and phase arg Theta_1 - arg Phi_1 [deg]
    mean_pitch_deg : the period mean of the body pitch theta_b [deg] (positive: top tilted forward)
    multipliers : (4,) complex Floquet multipliers (sorted by modulus); eigenvectors : (4, 4) columns in s
        ((6,) and (6, 6) with the pitch state: :func:`flycas.pitch_analysis.mode_labels` names the modes)
    max_abs_multiplier, stable
    periodicity_residual : max |s(T) - s(0)| of an independent CVODES integration (rtol 1e-12) from s0
    iterations, solve_time_s : solver iterations and wall time
    params : FlyParams (including solved free parameters); free : names of the free parameters
    energetics : mean powers [mW], mass-specific power, cost of transport (:func:`flycas.energetics.orbit_energetics`)
    error_estimate : the estimated error of each of these numbers, all discretisations included
        (:func:`flycas.accuracy.orbit_error_estimate`; computed when first read)
    plausibility : warnings of :func:`flycas.plausibility.check_plausibility` for the solved parameters (issued as
        :class:`~flycas.plausibility.PlausibilityWarning` too; they never make an orbit fail)
    transcription, solver : descriptions of what was used
    solution : the engine's :class:`~flycas.periodic.PeriodicSolution` (None after loading from a file)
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
    mean_pitch_deg: float = float("nan")
    plausibility: list = field(default_factory=list)
    solution: PeriodicSolution | None = field(default=None, repr=False)
    loaded_error_estimate: dict | None = field(default=None, repr=False)
    energetics_data: dict | None = field(default=None, repr=False)
    energetics_from: Any = field(default=None, repr=False)
    error_estimate_from: Any = field(default=None, repr=False)

    @property
    def energetics(self) -> dict:
        """Mean powers, mass-specific power and cost of transport (:func:`flycas.energetics.orbit_energetics`),
        computed from the orbit's samples when first read (a few ms: sweeps that do not ask do not pay)."""
        if self.energetics_data is None:
            self.energetics_data = self.energetics_from() if self.energetics_from is not None else {}
            self.energetics_from = None
        return self.energetics_data

    @property
    def error_estimate(self) -> dict | None:
        """The error estimate of every reported number, all discretisations included (time mesh, span quadrature;
        the smoothing of sign changes beside them): :func:`flycas.accuracy.orbit_error_estimate`, computed when
        first read (seconds: sweeps that do not ask do not pay); None if not asked for (``error_estimate=False``)
        or the solve failed."""
        if self.error_estimate_from is not None:
            self.loaded_error_estimate = self.error_estimate_from()
            self.error_estimate_from = None
        return self.loaded_error_estimate

    @property
    def interval_jacobians(self) -> list | None:
        """The exact interval Jacobians [J_0 ... J_{N-1}] (None after loading from a file)."""
        return None if self.solution is None else self.solution.factors

    @property
    def paper_alpha(self) -> np.ndarray:
        """The paper's alpha = exp(mu - 1) (eq 2.20, docs/MODEL.md)."""
        return paper_alpha(self.multipliers)

    @property
    def period(self) -> float:
        """The wing-beat period T = 1/f [ms]."""
        return self.params.period

    @property
    def model_options(self) -> ModelOptions:
        return ModelOptions(**self.model) if self.model else ModelOptions()

    @property
    def pitch_state(self) -> bool:
        """Whether the wing pitch is a state of this orbit (s0 and states end with psi, psi_dot)."""
        return len(self.s0) > 4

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
            "mean_pitch_deg": float(self.mean_pitch_deg),
            "energetics": {k: (None if v is None else float(v)) for k, v in self.energetics.items()},
            "plausibility": list(self.plausibility),
            "periodicity_residual": float(self.periodicity_residual),
            "solve_time_s": float(self.solve_time_s),
            "iterations": int(self.iterations),
            "s0": [float(v) for v in self.s0],
            "s0_names": list(poincare_names(self.pitch_state)),
            "s0_units": list(poincare_units(self.pitch_state)),
            "free": list(self.free),
            "params": self.params.to_dict(),
            "transcription": self.transcription,
            "solver": self.solver,
            "floquet_method": self.floquet_method,
            "model": self.model,
            "backend": self.backend,
            "error_estimate": self.error_estimate,
            "eigenvectors": [[[float(v.real), float(v.imag)] for v in col] for col in self.eigenvectors.T],
            "t": [float(v) for v in self.t],
            "state_names": list(long_state_names(self.pitch_state)),
            "state_units": list(long_state_units(self.pitch_state)),
            "states": [[float(v) for v in row] for row in self.states],
        }

    def save(self, path) -> None:
        """Write to a JSON file (atomically: temporary file + rename)."""
        from .io import write_json_atomic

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
            model=d.get("model", {}), backend=d.get("backend", "vm"), energetics_data=dict(d.get("energetics", {})),
            mean_pitch_deg=(float("nan") if d.get("mean_pitch_deg") is None else float(d["mean_pitch_deg"])),
            plausibility=list(d.get("plausibility", [])),
            loaded_error_estimate=d.get("error_estimate"),
        )

    @classmethod
    def load(cls, path) -> "PeriodicOrbit":
        """Read an orbit written by :meth:`save` (``flycas orbit --out``); raises FlycasError for anything else."""
        try:
            with open(path) as fh:
                d = json.load(fh)
            return cls.from_dict(d)
        except FileNotFoundError:
            raise FlycasError(f"{path}: no such file") from None
        except (ValueError, KeyError, TypeError) as err:
            raise FlycasError(f"{path}: not an orbit file written by flycas orbit --out ({err})") from None


# --- the fly's orbit quantities ------------------------------------------------------------------------------
@functools.lru_cache(maxsize=16)
def _stroke_angle(kinematics=None) -> ca.Function:
    """phi(t, p): the stroke angle of the kinematics family (eq. 2.17 by default; parameters are an input)."""
    from .kinematics_families import kinematics_from
    from .params import SPECS

    family = kinematics_from(kinematics)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", len(SPECS) + 2 * sum(family.orders))
    return ca.Function("stroke_angle", [t, p], [family.angles(t, ParamView(p))[0]])


@functools.lru_cache(maxsize=32)
def _stroke_angle_map(n: int, kinematics=None) -> tuple[ca.Function, tuple[int, ...]]:
    """:func:`_stroke_angle` mapped over n samples (built once per n and family), and the indices of the parameters
    phi depends on (structurally)."""
    f = _stroke_angle(kinematics)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", f.size1_in(1))
    used = np.flatnonzero(np.diff(ca.jacobian(f(t, p), p).sparsity().get_ccs()[0]))
    return f.map(n), tuple(int(i) for i in used)


@functools.lru_cache(maxsize=64)
def _stroke_harmonic(kinematics, used_values: tuple[float, ...], T: float, tau_bytes: bytes, weights_bytes: bytes):
    """Phi_1 = sum_k w_k phi(T tau_k) exp(-2 pi i tau_k) for the parameter values ``used_values`` of the entries phi
    depends on -- cached: along a sweep of the hinge position or the body the wing motion stays the same."""
    tau, weights = np.frombuffer(tau_bytes), np.frombuffer(weights_bytes)
    n = len(tau)
    f, used = _stroke_angle_map(n, kinematics)
    p = np.zeros(f.size1_in(1))
    p[list(used)] = used_values
    phi = np.asarray(f(T * tau.reshape(1, -1), np.tile(p.reshape(-1, 1), (1, n)))).ravel()
    return complex(np.sum(weights * phi * np.exp(-2j * np.pi * tau)))


def body_oscillation(tau: np.ndarray, theta: np.ndarray, weights: np.ndarray, params: FlyParams, kinematics=None):
    """A_b = 2 |Theta_1| and Delta Phi = arg Theta_1 - arg Phi_1 (deg), first harmonics over one period.

    ``tau`` phase samples in [0, 1), ``weights`` quadrature weights summing to 1 (docs/MODEL.md, figure 3a-b);
    ``kinematics`` the wing-kinematics family whose stroke angle phi is used (default the paper's).
    """
    tau, weights = np.ascontiguousarray(tau, dtype=float), np.ascontiguousarray(weights, dtype=float)
    used = _stroke_angle_map(len(tau), kinematics)[1]
    pv = params.to_vector()
    Ph = _stroke_harmonic(kinematics, tuple(float(pv[i]) for i in used), float(params.period), tau.tobytes(),
                          weights.tobytes())
    Th = np.sum(weights * theta * np.exp(-2j * np.pi * tau))
    dphi = math.degrees(np.angle(Th) - np.angle(Ph))
    dphi = (dphi + 180.0) % 360.0 - 180.0
    if dphi == -180.0:
        dphi = 180.0
    return 2.0 * abs(Th), dphi


@functools.lru_cache(maxsize=16)
def _period_map(options: ModelOptions, backend: str):
    """s(0) -> s(T): CVODES over one wing beat of the Poincare state, in phase time (Adams, functional iteration).

    Variable-step, variable-order Adams-Moulton (orders up to 12) with fixed-point corrector iterations: no
    Jacobians, and a method unrelated to the RK4 shooting whose orbit it checks.  The orbit is not stiff (its
    multipliers are O(1) per beat), so functional iteration converges at the step sizes the tolerances ask for.
    """
    g = fly_ode(options).phase_rhs(backend)
    Sym = ca.SX if g.is_a("SXFunction") else ca.MX
    x, tau, pa = Sym.sym("s", g.size1_in(0)), Sym.sym("tau"), Sym.sym("p", g.size1_in(2) + 1)
    ds = g(x, tau, pa[:-1], pa[-1])[0]
    opts = {"abstol": 1e-14, "reltol": 1e-12, "max_num_steps": 100000, "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional"}
    return ca.integrator("flycas_period_map", "cvodes", {"x": x, "t": tau, "p": pa, "ode": ds}, 0.0, 1.0, opts)


def periodicity_check(s0: np.ndarray, params: FlyParams, options: ModelOptions, backend: str = "vm") -> float:
    """max |s(T) - s(0)| from an independent CVODES integration (Adams, rtol 1e-12, atol 1e-14) of one period
    (the CVODES integrator ``_period_map``); inf if the integration fails."""
    F = _period_map(options, backend)
    try:
        sT = np.asarray(F(x0=np.asarray(s0, dtype=float), p=np.concatenate([params.to_vector(), [params.period]]))
                        ["xf"]).ravel()
    except RuntimeError:
        return float("inf")
    if not np.all(np.isfinite(sT)):
        return float("inf")
    return float(np.max(np.abs(sT - np.asarray(s0))))


def solve_orbit(problem: PeriodicProblem | None = None, transcription=None, solver=None, guess=None,
                floquet_method: str = "schur", check: bool = True, backend: str | None = None,
                direction: str | None = None, error_estimate="lazy") -> PeriodicOrbit:
    """Solve a periodic-orbit problem of the fly.

    Parameters
    ----------
    problem : PeriodicProblem (default: the model fly, nothing free)
    transcription : MultipleShooting (default; :data:`PITCH_TRANSCRIPTION` with the wing pitch a state) or
        Collocation
    solver : Ipopt (default), Newton, or the strings 'ipopt' / 'newton'
    guess : initial guess: None (cold start: a forward sweep of one period from rest), a (4,) Poincare state s0,
        or a PeriodicOrbit (warm start: its unknowns when the transcription matches, else its samples)
    floquet_method : 'schur' (periodic Schur, default) or 'product'
    check : run the independent periodicity check (CVODES); ``success`` requires it to pass
    backend : 'auto' (default with a C compiler: compiled code from the cache, else the VM), 'c' or 'vm'
    direction : user-facing name of a parameter along which a continuation will move (e.g.
        ``"hinge_height_mm"``): the solution then carries the branch tangent along it, and the next solve along
        it starts from the tangent predictor (default: the step from a guess orbit's parameters)
    error_estimate : the error estimate of every reported number (``orbit.error_estimate``,
        :func:`flycas.accuracy.orbit_error_estimate`): 'lazy' (computed when first read), True, False

    Returns
    -------
    PeriodicOrbit (``success=False`` with a message when the solver fails; a failure never raises)

    Examples
    --------
    >>> from flycas import Condition, PeriodicProblem, solve_orbit
    >>> hover = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
    >>> orbit = solve_orbit(hover)                                     # doctest: +SKIP
    >>> orbit.params.get("stroke_amplitude_deg"), orbit.max_abs_multiplier   # doctest: +SKIP
    """
    problem = PeriodicProblem() if problem is None else problem
    if transcription is None and problem.model.pitch_state:
        transcription = PITCH_TRANSCRIPTION
    tr = transcription_from(transcription)
    sv = solver_from(solver)
    if isinstance(guess, PeriodicOrbit):
        guess = guess.solution if guess.solution is not None else guess.s0
    if guess is None and problem.model.pitch_state:
        from .pitch_analysis import orbit_guess

        guess = orbit_guess(problem.params, problem.model)
    dirv = None
    if direction is not None:
        sp = spec(direction)
        dirv = {sp.field: sp.scale}  # one user unit of the parameter, in internal units
    sol = solve_periodic(fly_ode(problem.model), problem.params.to_vector(), guess=guess, transcription=tr,
                         solver=sv, free=free_fields(problem.free),
                         conditions={c.quantity: c.value for c in problem.conditions},
                         bounds=_internal_bounds(problem.free), backend=backend, floquet_method=floquet_method,
                         direction=dirv, error_estimate=error_estimate)
    return orbit_from_solution(problem, sol, check, error_estimate)


def orbit_from_solution(problem: PeriodicProblem, sol: PeriodicSolution, check: bool = True,
                        error_estimate="lazy") -> PeriodicOrbit:
    """Wrap the engine's solution of the fly ODE into a :class:`PeriodicOrbit` (A_b, Delta Phi, positions, the
    independent periodicity check; ``error_estimate`` as for :func:`solve_orbit`)."""
    ok, message = sol.success, sol.message
    try:
        params = problem.params.with_vector(sol.param_vector)
    except ValueError as err:  # a free parameter left its range
        params = problem.params
        ok, message = False, f"{sol.status}; free parameter out of range: {err}"
    finite = bool(np.all(np.isfinite(sol.w)))
    tau, S, weights = (sol.quadrature_samples() if finite
                       else (np.zeros(1), np.full((1, sol.ode.ns), np.nan), np.ones(1)))
    if finite:
        A_b, dphi = body_oscillation(tau, S[:, 2], weights, params, problem.model.kinematics)
    else:
        A_b, dphi = float("nan"), float("nan")
    T = params.period
    tt = T * tau
    x = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 0] + S[:-1, 0]))])
    zz = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 1] + S[:-1, 1]))])
    states = np.column_stack([x, zz, S[:, 2], S[:, 0], S[:, 1], S[:, 3], S[:, 4:]])  # + (psi, psi_dot)
    residual = (periodicity_check(sol.x0, params, problem.model, sol.backend) if (check and finite and ok)
                else float("nan"))
    success = bool(ok and finite and (not check or residual <= PERIODICITY_TOL))
    if ok and not success:
        message = (f"{sol.status}; rejected: independent periodicity check {residual:.2e} "
                   f"(tolerance {PERIODICITY_TOL:g}; a finer transcription -- more intervals or steps -- "
                   "resolves sharper right-hand sides)")
    elif ok:
        message = (f"{sol.status}: converged, periodicity check {residual:.1e}" if check else
                   f"{sol.status}: converged (residual {sol.residual:.1e}; periodicity not checked)")
    mu = sol.multipliers
    max_abs = float(np.max(np.abs(mu))) if np.all(np.isfinite(mu)) else float("nan")
    if finite:
        from .energetics import mean_pitch_deg, orbit_energetics

        mvx, mvz = float(sol.averages["mean_vx"]), float(sol.averages["mean_vz"])

        def energetics():  # positive parts from uniform samples (flycas.energetics): resampled only if need be
            return orbit_energetics(params, problem.model, tau, S, weights, mvx, mvz,
                                    uniform=lambda: sol.sample(2 * len(tau)))

        pitch = mean_pitch_deg(S, weights)
    else:
        energetics, pitch = None, float("nan")
    from .plausibility import check_plausibility

    plausible = check_plausibility(params, problem.model) if ok else []
    orbit = PeriodicOrbit(
        success=success, status=sol.status, message=message, s0=sol.x0, t=tt, states=states,
        mean_vx=float(sol.averages["mean_vx"]), mean_vz=float(sol.averages["mean_vz"]), A_b_deg=math.degrees(A_b),
        delta_phi_deg=float(dphi), multipliers=mu, eigenvectors=sol.eigenvectors, max_abs_multiplier=max_abs,
        stable=bool(max_abs < 1.0), periodicity_residual=residual, iterations=sol.iterations,
        solve_time_s=sol.solve_time_s, params=params, free=problem.free, transcription=sol.transcription.describe(),
        solver=sol.solver.describe(), floquet_method=sol.floquet_method, model=asdict(problem.model),
        backend=sol.backend, energetics_from=energetics, mean_pitch_deg=pitch, plausibility=plausible, solution=sol,
    )
    if error_estimate and success:
        from .accuracy import orbit_error_estimate

        orbit_of = functools.partial(orbit_from_solution, check=False, error_estimate=False)
        orbit.error_estimate_from = functools.partial(orbit_error_estimate, problem, orbit, orbit_of)
        if error_estimate != "lazy":
            orbit.error_estimate  # noqa: B018 -- evaluate now
    return orbit
