"""The actuated 3-D beat map and its exact linearisation: z_{k+1} = P(z_k, u_{k-1}, u_k), u = (pitch, roll, yaw).

One wing beat of the 3-D fly, from the actuation phase tau_a to tau_a + 1, with the three actuator channels of
:mod:`flycas.control.actuators3d` moving from u_{k-1} to u_k, maps the state at the start of the beat to the state at
its end.  The state is the 3-D model's minimal coordinates z (:data:`flycas.states.MINIMAL_3D_NAMES`: heading-frame
velocity, Tait-Bryan roll, pitch and yaw, body rates; :func:`flycas.stability3d.minimal_rhs`).  About the periodic
orbit (symmetric, longitudinal flight; the controller at its set point, u = 0),

    dz_{k+1} = A dz_k + B0 du_{k-1} + B1 du_k,      A = dP/dz, B0 = dP/du_{k-1}, B1 = dP/du_k,

and the sensed quantities y = C z at the sensing instant tau_a + theta_m, y_k = H dz_k + G0 du_{k-1} + G1 du_k.

What the controller senses (:data:`SENSED_NAMES_3D`, internal units) are coordinates of z:

``theta_b``, ``phi_b``, ``psi_b``
    the Tait-Bryan angles, R(q) = Rz(psi) Ry(theta) Rx(phi): pitch (the longitudinal model's theta_b), roll about
    the body's x_B axis (the stroke plane tilting to the side; docs/MODEL.md, "Frames"), yaw about the lab vertical
    (the heading).
``omega_y``, ``omega_x``, ``omega_z``
    the body rates (what the halteres sense): pitch rate (the longitudinal model's omega_y), roll rate, yaw rate.
``v_x``
    the forward speed: the horizontal velocity along the heading [m/s] (the longitudinal model's v_x).

Every one of them but psi is unchanged when the whole flight turns about the vertical, so a controller that does not
sense psi leaves the heading mode neutral (multiplier 1 exactly: psi is a cyclic coordinate).

Method, as for the longitudinal beat map (:mod:`flycas.control.beat_map`): classical RK4
(:mod:`flycas.periodic.rk4`) on the orbit's own step grid, the steps that contain tau_a and tau_a + theta_m split
there, every Jacobian CasADi's AD of those steps.  On symmetric states the 3-D map is the longitudinal one (the
same steps, coordinates and right-hand side), so the orbit's state carried to tau_a is its fixed point to round-off;
Newton's method on the symmetric coordinates makes sure of it (to :data:`FIXED_POINT_TOL`).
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
from ..stability3d import check_pitch, minimal_rhs
from ..states import HEADING_INDEX, LONGITUDINAL_MINIMAL, poincare_to_minimal
from .actuators3d import INPUT_NAMES_3D, ActuatedKinematics3D
from .beat_map import DEFAULT_STEPS, beat_steps, checked_beat

__all__ = ["SENSED_NAMES_3D", "SENSED_UNITS_3D", "SENSED_INDEX_3D", "BeatLinearisation3D", "linearise_beat_3d",
           "beat_function_3d", "actuated_options_3d", "FIXED_POINT_TOL"]

SENSED_NAMES_3D = ("theta_b", "omega_y", "v_x", "phi_b", "omega_x", "psi_b", "omega_z")
"""What the 3-D controller senses, in this order (module docstring): the longitudinal controller's three, then roll
and roll rate, yaw and yaw rate."""

SENSED_UNITS_3D = ("rad", "rad/ms", "m/s", "rad", "rad/ms", "rad", "rad/ms")

SENSED_INDEX_3D = (4, 7, 0, 3, 6, 5, 8)
"""Indices of :data:`SENSED_NAMES_3D` in the minimal coordinates z."""

FIXED_POINT_TOL = 1e-12
"""Newton on the 3-D beat map's fixed point stops when max |P(z) - z| is below this (state units)."""


def actuated_options_3d(model: ModelOptions, kinematics: ActuatedKinematics3D) -> ModelOptions:
    """The structural options of the 3-D actuated model: ``model`` with its kinematics family wrapped."""
    if kinematics.base != model.kinematics:
        raise FlycasError("the actuated family must wrap the model's own kinematics family")
    return dataclasses.replace(model, kinematics=kinematics)


@functools.lru_cache(maxsize=32)
def beat_function_3d(options: ModelOptions, n: int, n1: int, backend: str) -> ca.Function:
    """The actuated 3-D beat map and its Jacobians as one CasADi Function, on a sequence of ``n`` RK4 steps.

    (z0[9], p[n_p - 9], u[6] = (u_prev[3], u_cur[3]), tau_a, pause[2] = (x_p, w), taus[1 x n], hs[1 x n]) ->
    (z_end[9], z_mid[9], J_end = d z_end/d(z0, u) [9 x 15], J_mid = d z_mid/d(z0, u) [9 x 15]): step j starts at
    phase taus[j] with size hs[j]; z_mid is the state after the first ``n1`` steps (``n1`` = 0: z0).
    """
    f = minimal_rhs(options, backend)
    n_p = f.size1_in(2)
    run = rk4.chain(rk4.state_step(f, "rk4_step_3d"), n)
    z0, pb, u = ca.MX.sym("z0", 9), ca.MX.sym("p", n_p - len(INPUT_NAMES_3D)), ca.MX.sym("u", 6)
    tau_a, pause = ca.MX.sym("tau_a"), ca.MX.sym("pause", 2)
    taus, hs = ca.MX.sym("taus", 1, n), ca.MX.sym("hs", 1, n)
    Z = run(z0, taus, hs, ca.vertcat(pb, u, tau_a, pause))
    both = ca.vertcat(Z[:, n - 1], Z[:, n1 - 1] if n1 > 0 else z0)
    J = ca.jacobian(both, ca.vertcat(z0, u))  # one sweep for both (two separate Jacobians cost twice)
    return ca.Function("actuated_beat_3d", [z0, pb, u, tau_a, pause, taus, hs],
                       [both[:9], both[9:], J[:9, :], J[9:, :]],
                       ["z0", "p", "u", "tau_a", "pause", "taus", "hs"], ["z_end", "z_mid", "J_end", "J_mid"])


@functools.lru_cache(maxsize=32)
def state_map_3d(options: ModelOptions, n: int, backend: str) -> ca.Function:
    """(z0, p, u, tau_a, pause, taus, hs) -> (z_end, d z_end / d z0): the beat map without the command sensitivities
    (for Newton and for carrying the orbit to tau_a)."""
    f = minimal_rhs(options, backend)
    run = rk4.chain(rk4.state_step(f, "rk4_step_3d"), n)
    z0, pb = ca.MX.sym("z0", 9), ca.MX.sym("p", f.size1_in(2) - len(INPUT_NAMES_3D))
    u, tau_a, pause = ca.MX.sym("u", 6), ca.MX.sym("tau_a"), ca.MX.sym("pause", 2)
    taus, hs = ca.MX.sym("taus", 1, n), ca.MX.sym("hs", 1, n)
    end = run(z0, taus, hs, ca.vertcat(pb, u, tau_a, pause))[:, n - 1]
    return ca.Function("beat_state_3d", [z0, pb, u, tau_a, pause, taus, hs], [end, ca.jacobian(end, z0)])


@dataclass(frozen=True)
class BeatLinearisation3D:
    """The linearised actuated 3-D beat map about a symmetric periodic orbit (module docstring).

    Attributes
    ----------
    A : (9, 9);  B0, B1 : (9, 3) per (pitch, roll, yaw) command [state units per internal actuator unit]
    H : (7, 9);  G0, G1 : (7, 3): the sensed quantities :data:`SENSED_NAMES_3D` at the sensing instant
    z_section : (9,) the fixed point at the actuation phase;  y_sensed : (7,) the set point (the sensed quantities)
    actuation_phase, sensing_offset : tau_a, theta_m [beats];  period : T [ms];  steps : RK4 steps per beat
    fixed_point_residual : max |P(z) - z| at z_section;  actuators : (pitch, roll, yaw) actuator names
    """

    A: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    H: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    z_section: np.ndarray
    y_sensed: np.ndarray
    actuation_phase: float
    sensing_offset: float
    period: float
    steps: int
    fixed_point_residual: float
    actuators: tuple[str, str, str]

    @property
    def open_loop_multipliers(self) -> np.ndarray:
        """Eigenvalues of A (the 3-D multipliers at the actuation phase), sorted by decreasing modulus."""
        mu = np.linalg.eigvals(self.A)
        return mu[np.lexsort((-mu.imag, -np.abs(mu)))]

    @property
    def heading(self) -> np.ndarray:
        """(9,) the heading mode's direction (the unit vector of psi_b; A heading = heading exactly)."""
        e = np.zeros(9)
        e[HEADING_INDEX] = 1.0
        return e


def linearise_beat_3d(s0, params: FlyParams, model: ModelOptions, kinematics: ActuatedKinematics3D,
                      actuation_phase: float = 0.0, sensing_offset: float = 0.0, grid=None,
                      backend: str | None = None, pause_phase: float = math.pi / 2,
                      pause_half_width: float = math.pi / 6) -> BeatLinearisation3D:
    """Linearise the actuated 3-D beat map about the symmetric periodic orbit through ``s0``.

    Parameters
    ----------
    s0 : (4,) the orbit's Poincare state at w t = 0 (v_x, v_z, theta_b, omega_y) [m/s, m/s, rad, rad/ms]
    params, model : the orbit's parameters and (unactuated) structural options
    kinematics : the 3-D actuated family (wrapping ``model.kinematics``)
    actuation_phase, sensing_offset : tau_a and theta_m in [0, 1) [beats]
    grid : the RK4 step grid (phases of the step starts in [0, 1); default ``flycas.control.beat_map.DEFAULT_STEPS``
        uniform steps)
    backend : 'c' or 'vm' (default: 'c' when a compiler exists)
    pause_phase, pause_half_width : the pause's centre and half-width [rad] (pitch actuator 'pause' only)
    """
    backend, grid, pause = checked_beat(backend, grid, DEFAULT_STEPS, actuation_phase, sensing_offset,
                                        kinematics.pitch == "pause", pause_phase, pause_half_width)
    opts = actuated_options_3d(model, kinematics)
    pb = params.to_vector()
    zero = np.zeros(6)
    z = poincare_to_minimal(s0)
    if actuation_phase > 0.0:
        taus, hs, _ = rk4.span_steps(grid, 0.0, actuation_phase)
        z = np.asarray(state_map_3d(opts, len(taus), backend)(z, pb, zero, 0.0, pause, taus, hs)[0]).ravel()
    taus, hs, n1 = beat_steps(grid, actuation_phase, sensing_offset)
    F = beat_function_3d(opts, len(taus), n1, backend)
    S = list(LONGITUDINAL_MINIMAL)
    for _ in range(8):
        end, mid, J_end, J_mid = (np.asarray(v) for v in F(z, pb, zero, actuation_phase, pause, taus, hs))
        r = end.ravel() - z
        residual = float(np.max(np.abs(r)))
        if residual <= FIXED_POINT_TOL or not np.all(np.isfinite(r)):
            break
        z = z.copy()
        z[S] -= np.linalg.solve(J_end[np.ix_(S, S)] - np.eye(len(S)), r[S])
    else:  # not converged: the map, its Jacobians and the residual at the state returned (as linearise_beat does)
        end, mid, J_end, J_mid = (np.asarray(v) for v in F(z, pb, zero, actuation_phase, pause, taus, hs))
        residual = float(np.max(np.abs(end.ravel() - z)))
    check_pitch([z[4], end.ravel()[4], mid.ravel()[4]], "the 3-D beat map: ")
    C = np.zeros((7, 9))
    C[range(7), SENSED_INDEX_3D] = 1.0
    return BeatLinearisation3D(
        A=J_end[:, :9].copy(), B0=J_end[:, 9:12].copy(), B1=J_end[:, 12:15].copy(), H=C @ J_mid[:, :9],
        G0=C @ J_mid[:, 9:12], G1=C @ J_mid[:, 12:15], z_section=z.copy(), y_sensed=C @ mid.ravel(),
        actuation_phase=float(actuation_phase), sensing_offset=float(sensing_offset), period=float(params.period),
        steps=len(taus), fixed_point_residual=residual, actuators=(kinematics.pitch, kinematics.roll, kinematics.yaw))
