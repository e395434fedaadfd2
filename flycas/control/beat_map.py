"""The actuated beat map and its exact linearisation: s_{k+1} = P(s_k, u_{k-1}, u_k).

One wing beat of the longitudinal fly, from the actuation phase tau_a to tau_a + 1, with the actuator moving from
u_{k-1} to u_k along the smooth step of :mod:`flycas.control.actuators`, maps the Poincare state
s = (v_x, v_z, theta_b, omega_y) at the start of the beat to the state at its end.  Linearised about the periodic
orbit (u = 0, the controller at its set point; the design notes' METHODS.md, "Closed-loop maps"):

    ds_{k+1} = A ds_k + B0 du_{k-1} + B1 du_k,      A = dP/ds, B0 = dP/du_{k-1}, B1 = dP/du_k,

and, for a controller that senses at the offset theta_m into the beat, the sensed state
z_k = Q(s_k, u_{k-1}, u_k) at phase tau_a + theta_m with its own Jacobians H = dQ/ds, G0, G1.

Method: the beat is integrated by classical RK4 (:mod:`flycas.periodic.rk4`, the engine's own steps) on the
actuated model's phase right-hand side (``PeriodicODE.phase_rhs`` of :func:`flycas.phase.fly_ode`: the same
compiled function the orbit engine uses), on the step grid of the orbit's own transcription
(:func:`flycas.periodic.rk4.transcription_grid`: for multiple shooting its intervals' steps, uniform mesh or not),
the steps that contain tau_a and tau_a + theta_m split there -- and every Jacobian is CasADi's AD of those steps:
exact derivatives of the discrete map, the same discrete map whose fixed point and Floquet factors the engine
computes.  At tau_a = 0 the section state is the orbit's s0 and A is the orbit's monodromy (its eigenvalues the
orbit's multipliers to round-off); at tau_a > 0 the state at tau_a is carried there by the grid's steps and refined
by Newton's method on P(s, 0, 0) = s (A is then similar to the monodromy at phase 0, exactly when tau_a is a point of
the grid).  The accuracy of A, B0, B1 is that of RK4 on that grid, (steps per beat)^-4 (~1e-10 relative at 200
steps for the model fly); ``steps`` asks for a uniform grid instead.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import FlycasError
from ..model import ModelOptions
from ..params import FlyParams
from ..periodic import rk4
from ..phase import fly_ode
from .actuators import INPUT_NAMES, ActuatedKinematics, check_pause_inside

__all__ = ["BeatLinearisation", "linearise_beat", "actuated_options", "beat_function", "beat_steps", "carry_to",
           "uniform_grid", "DEFAULT_STEPS", "FIXED_POINT_TOL", "SENSED_INDEX"]

DEFAULT_STEPS = 200
"""RK4 steps per beat on a uniform grid (when neither the orbit's transcription nor the caller gives a grid)."""

FIXED_POINT_TOL = 1e-11
"""Newton on P(s, 0, 0) = s stops when max |P(s) - s| is below this (state units)."""

SENSED_INDEX = (2, 3, 0)
"""Indices of the sensed (theta_b, omega_y, v_x) in the Poincare state s = (v_x, v_z, theta_b, omega_y)."""


def actuated_options(model: ModelOptions, kinematics: ActuatedKinematics) -> ModelOptions:
    """The structural options of the actuated model: ``model`` with its kinematics family wrapped."""
    if kinematics.base != model.kinematics:
        raise FlycasError("the actuated family must wrap the model's own kinematics family")
    return dataclasses.replace(model, kinematics=kinematics)


@functools.lru_cache(maxsize=32)
def beat_function(options: ModelOptions, n: int, n1: int, backend: str) -> ca.Function:
    """The actuated beat map and its Jacobians as one CasADi Function, on any sequence of ``n`` RK4 steps.

    (s0[4], p[n_p - 5], u[2] = (u_prev, u_cur), tau_a, pause[2] = (x_p, w), taus[1 x n], hs[1 x n], T) ->
    (s_end[4], s_mid[4], J_end = d s_end/d(s0, u) [4 x 6], J_mid = d s_mid/d(s0, u) [4 x 6]): step j starts at phase
    taus[j] with size hs[j] (:func:`beat_steps`); s_mid is the state after the first ``n1`` steps (0: s_mid = s0).
    """
    ode = fly_ode(options)
    f = ode.phase_rhs(backend)
    n_p = ode.n_p
    if ode.param_names[-len(INPUT_NAMES):] != INPUT_NAMES:
        raise FlycasError("beat_function needs an actuated model (flycas.control.actuators)")
    run = rk4.chain(rk4.state_step(f, "rk4_phase_step"), n)
    s0, pb, u = ca.MX.sym("s0", 4), ca.MX.sym("p", n_p - len(INPUT_NAMES)), ca.MX.sym("u", 2)
    tau_a, pause, T = ca.MX.sym("tau_a"), ca.MX.sym("pause", 2), ca.MX.sym("T")
    taus, hs = ca.MX.sym("taus", 1, n), ca.MX.sym("hs", 1, n)
    p = ca.vertcat(pb, u, tau_a, pause)
    X = run(s0, taus, hs, p, T)
    end = X[:, n - 1]
    mid = X[:, n1 - 1] if n1 > 0 else s0
    v = ca.vertcat(s0, u)
    return ca.Function("actuated_beat", [s0, pb, u, tau_a, pause, taus, hs, T],
                       [end, mid, ca.jacobian(end, v), ca.jacobian(mid, v)],
                       ["s0", "p", "u", "tau_a", "pause", "taus", "hs", "T"], ["s_end", "s_mid", "J_end", "J_mid"])


def beat_steps(grid, actuation_phase: float, sensing_offset: float) -> tuple[np.ndarray, np.ndarray, int]:
    """The RK4 steps of one beat [tau_a, tau_a + 1] on the step grid ``grid`` (phases of step starts in [0, 1)), split
    at the sensing instant tau_a + theta_m: (taus, hs, n1), n1 the steps before the sensing (0 when theta_m = 0).
    On a grid that contains tau_a and tau_a + theta_m every step is the grid's own: the beat map is the orbit's
    discrete map started at tau_a."""
    breaks = [actuation_phase + sensing_offset] if sensing_offset > 0.0 else []
    taus, hs, at = rk4.span_steps(grid, actuation_phase, 1.0, breaks)
    return taus, hs, (at[0] if breaks else 0)


def carry_to(s0, grid, actuation_phase: float, step_map) -> np.ndarray:
    """The orbit's state at tau_a from its state at phase 0, by the grid's RK4 steps from 0 to tau_a (actuator at
    rest: the base model); ``step_map(s, taus, hs)`` integrates a sequence of steps."""
    s = np.asarray(s0, dtype=float).ravel()
    if actuation_phase <= 0.0:
        return s
    taus, hs, _ = rk4.span_steps(grid, 0.0, actuation_phase)
    return step_map(s, taus, hs)


@dataclass(frozen=True)
class BeatLinearisation:
    """The linearised actuated beat map about a periodic orbit (module docstring).

    Attributes
    ----------
    A : (4, 4) dP/ds;  B0, B1 : (4,) dP/du_{k-1}, dP/du_k [state units per internal actuator unit]
    H : (4, 4) dQ/ds;  G0, G1 : (4,) dQ/du_{k-1}, dQ/du_k for the sensed state Q at theta_m (H = I, G = 0 at 0)
    s_section : (4,) the orbit's state at the actuation phase tau_a (the fixed point of the beat map)
    s_sensed : (4,) the orbit's state at the sensing phase (the controller's set point)
    actuation_phase, sensing_offset : tau_a and theta_m [fractions of a beat]
    period : T [ms];  steps : RK4 steps per beat;  fixed_point_residual : max |P(s) - s| at s_section
    actuator : the actuated family's actuator name
    """

    A: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    H: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    s_section: np.ndarray
    s_sensed: np.ndarray
    actuation_phase: float
    sensing_offset: float
    period: float
    steps: int
    fixed_point_residual: float
    actuator: str

    @property
    def open_loop_multipliers(self) -> np.ndarray:
        """Eigenvalues of A, sorted by decreasing modulus."""
        mu = np.linalg.eigvals(self.A)
        return mu[np.lexsort((-mu.imag, -np.abs(mu)))]


def uniform_grid(steps: int) -> np.ndarray:
    """A uniform step grid of ``steps`` RK4 steps per beat (phases of the step starts)."""
    if not (isinstance(steps, (int, np.integer)) and steps >= 2):
        raise FlycasError(f"steps = {steps!r}: expected an integer >= 2")
    return np.arange(int(steps)) / int(steps)


def checked_beat(backend, grid, steps: int, actuation_phase: float, sensing_offset: float, pause_actuated: bool,
                 pause_phase: float, pause_half_width: float) -> tuple[str, np.ndarray, np.ndarray]:
    """The checked inputs of an actuated beat map (the longitudinal one and the 3-D one): the resolved backend, the
    step grid (``steps`` uniform steps when ``grid`` is None) and the pause's (centre, half-width); bad phases raise
    FlycasError."""
    from ..backend import resolve_backend

    backend = resolve_backend(backend)
    grid = uniform_grid(steps) if grid is None else np.asarray(grid, dtype=float)
    for name, v in (("actuation_phase", actuation_phase), ("sensing_offset", sensing_offset)):
        if not 0.0 <= v < 1.0:
            raise FlycasError(f"{name} = {v!r}: expected a fraction of a beat in [0, 1)")
    if pause_actuated:
        check_pause_inside(pause_phase, pause_half_width, actuation_phase)
    return backend, grid, np.array([pause_phase, pause_half_width], dtype=float)


def linearise_beat(s0, params: FlyParams, model: ModelOptions, kinematics: ActuatedKinematics,
                   actuation_phase: float = 0.0, sensing_offset: float = 0.0, steps: int = DEFAULT_STEPS,
                   backend: str | None = None, pause_phase: float = math.pi / 2,
                   pause_half_width: float = math.pi / 6, grid=None) -> BeatLinearisation:
    """Linearise the actuated beat map about the periodic orbit through ``s0`` (its Poincare state at phase 0).

    Parameters
    ----------
    s0 : (4,) the orbit's state at w t = 0 [m/s, m/s, rad, rad/ms]
    params, model : the orbit's parameters and (unactuated) structural options
    kinematics : the actuated family (wrapping ``model.kinematics``)
    actuation_phase : tau_a in [0, 1): where the beats start
    sensing_offset : theta_m in [0, 1): where, into the beat, the controller senses
    steps : RK4 steps per beat on a uniform grid (module docstring); ignored when ``grid`` is given
    backend : 'c', 'vm' or 'auto' (default with a C compiler: compiled code from the cache)
    pause_phase, pause_half_width : the pause's centre (wing phase) and half-width [rad]; actuator 'pause' only
    grid : the RK4 step grid (phases of the step starts in [0, 1), e.g. :func:`flycas.periodic.rk4.transcription_grid`
        of the orbit's transcription); the beat's steps are the grid's, split at tau_a and tau_a + theta_m
    """
    backend, grid, pause = checked_beat(backend, grid, steps, actuation_phase, sensing_offset,
                                        kinematics.actuator == "pause", pause_phase, pause_half_width)
    opts = actuated_options(model, kinematics)
    pb = params.to_vector()
    T = params.period
    zero = np.zeros(2)

    def step_map(s, taus, hs):  # the actuator at rest: the base model
        return np.asarray(beat_function(opts, len(taus), 0, backend)(s, pb, zero, 0.0, pause, taus, hs, T)[0]).ravel()

    s = carry_to(s0, grid, actuation_phase, step_map)
    taus, hs, n1 = beat_steps(grid, actuation_phase, sensing_offset)
    F = beat_function(opts, len(taus), n1, backend)
    for _ in range(6):
        end, mid, J_end, J_mid = (np.asarray(v) for v in F(s, pb, zero, actuation_phase, pause, taus, hs, T))
        r = end.ravel() - s
        residual = float(np.max(np.abs(r)))
        if residual <= FIXED_POINT_TOL or not np.all(np.isfinite(r)):
            break
        s = s - np.linalg.solve(J_end[:, :4] - np.eye(4), r)
    else:
        end, mid, J_end, J_mid = (np.asarray(v) for v in F(s, pb, zero, actuation_phase, pause, taus, hs, T))
        residual = float(np.max(np.abs(end.ravel() - s)))
    return BeatLinearisation(
        A=J_end[:, :4].copy(), B0=J_end[:, 4].copy(), B1=J_end[:, 5].copy(), H=J_mid[:, :4].copy(),
        G0=J_mid[:, 4].copy(), G1=J_mid[:, 5].copy(), s_section=s.copy(), s_sensed=mid.ravel().copy(),
        actuation_phase=float(actuation_phase), sensing_offset=float(sensing_offset), period=float(T),
        steps=len(taus), fixed_point_residual=residual, actuator=kinematics.actuator)
