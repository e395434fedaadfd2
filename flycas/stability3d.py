"""Stability of a longitudinal orbit in the full 3-D model: the lateral modes the paper does not compute.

The 3-D model is written in the 9 minimal coordinates z of :mod:`flycas.states` (:data:`MINIMAL_3D_NAMES`:
heading-frame velocity, Tait-Bryan angles roll, pitch, yaw, body rates; the cyclic positions dropped), which need no
quaternion and carry no spurious multiplier from |q|; :func:`minimal_rhs` is the 13-state right-hand side in those
coordinates.  On symmetric flight z is the orbit's Poincare state itself, so the 3-D Poincare map -- RK4
(:mod:`flycas.periodic.rk4`) on the mesh and steps the orbit was solved with (its multiple-shooting intervals,
uniform or not; :func:`flycas.periodic.rk4.transcription_grid`) -- restricted to symmetric flight takes the same steps
of the same right-hand side (to round-off) in the same coordinates as the discrete map whose fixed point the
engine solved: the orbit's state is a fixed point of the 3-D map and the orbit's multipliers are among the 3-D ones,
to round-off.  The interval Jacobians J_k (exact, by AD) are the Floquet factors, their periodic product's
eigenvalues computed by the engine's Floquet methods (:mod:`flycas.periodic.floquet`).  Turning the whole flight
about the vertical gives another orbit, and the heading psi_b is a cyclic coordinate, so the heading mode is neutral:
exactly one multiplier is 1, its eigenvector the heading's unit vector (:data:`flycas.states.HEADING_INDEX`).
Tait-Bryan angles are singular at theta_b = +-90 deg: an orbit that pitches that far is refused.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .errors import FlycasError
from .model import ModelOptions
from .params import param_index
from .periodic import FloquetResult, multipliers, rk4
from .phase import simulation_rhs
from .states import (HEADING_INDEX, LATERAL_MINIMAL, LONGITUDINAL_MINIMAL, MINIMAL_3D_NAMES, euler_rates,
                     heading_frame_matrix, minimal_to_full, poincare_to_minimal)

__all__ = ["MINIMAL_3D_NAMES", "full_model_multipliers", "minimal_rhs", "orbit_mesh", "DEFAULT_STEPS_3D",
           "LONGITUDINAL_MINIMAL", "LATERAL_MINIMAL", "HEADING_INDEX", "FIXED_POINT_TOL", "MAX_PITCH_DEG"]

FIXED_POINT_TOL = 1e-12
"""The 3-D map's fixed point is refined by Newton (on the symmetric coordinates) until max |P(z) - z| is below this
(it is there already for an orbit solved by multiple shooting: the map is the orbit's own)."""

DEFAULT_STEPS_3D = 200
"""RK4 steps per period of the 3-D map of an orbit whose transcription has no RK4 map of its own (collocation)."""

MAX_PITCH_DEG = 80.0
"""The Tait-Bryan coordinates are used while |theta_b| stays below this [deg] (they are singular at 90 deg)."""


def _d_heading_frame(phi, theta, dphi, dtheta):
    """d/dt of M = Ry(theta) Rx(phi) for the angle rates (dphi, dtheta) (SX/MX)."""
    c, s = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(phi), ca.sin(phi)
    o, z = 1 + 0 * phi, 0 * phi
    Ry = ca.vertcat(ca.horzcat(c, z, s), ca.horzcat(z, o, z), ca.horzcat(-s, z, c))
    dRy = ca.vertcat(ca.horzcat(-s, z, c), ca.horzcat(z, z, z), ca.horzcat(-c, z, -s))
    Rx = ca.vertcat(ca.horzcat(o, z, z), ca.horzcat(z, cp, -sp), ca.horzcat(z, sp, cp))
    dRx = ca.vertcat(ca.horzcat(z, z, z), ca.horzcat(z, -sp, -cp), ca.horzcat(z, cp, -sp))
    return ca.mtimes(dRy, Rx) * dtheta + ca.mtimes(Ry, dRx) * dphi


@functools.lru_cache(maxsize=8)
def minimal_rhs(model_options: ModelOptions, backend: str) -> ca.Function:
    """The 3-D right-hand side in the minimal coordinates, phase time: (z[9], tau, p) -> dz/dtau.

    tau = t / T, T = 1/f from p; from the simulation's (compiled) 13-state right-hand side::

        v_h' = M v_b' + M' v_b,  M = Ry(theta) Rx(phi),  v_b = M^T v_h;   (phi, theta, psi)' = T euler_rates;
        w_b' from the 13-state model
    """
    g = simulation_rhs(model_options, "3d", backend)
    Sym = ca.SX if g.is_a("SXFunction") else ca.MX
    n_p = g.size1_in(2) - 1
    z, tau, p = Sym.sym("z", 9), Sym.sym("tau"), Sym.sym("p", n_p)
    x = minimal_to_full(z)
    dx = g(x, tau, ca.vertcat(p, 0))
    T = 1.0 / p[param_index("frequency_hz")]
    phi, theta = z[3], z[4]
    angles = T * euler_rates(phi, theta, z[6:9])
    v_b = x[3:6]
    dv_h = ca.mtimes(heading_frame_matrix(phi, theta), dx[3:6]) + ca.mtimes(
        _d_heading_frame(phi, theta, angles[0], angles[1]), v_b)
    return ca.Function("flycas_rhs_minimal", [z, tau, p], [ca.vertcat(dv_h, angles, dx[10:13])],
                       ["z", "tau", "p"], ["dz"])


@functools.lru_cache(maxsize=8)
def _interval9(model_options: ModelOptions, M: int, backend: str = "vm"):
    """M equal RK4 steps of the minimal 3-D model from tau0 over dtau, and the exact Jacobian:
    (z, tau0, dtau, p) -> (z1, dz1/dz)."""
    step = rk4.step_function(minimal_rhs(model_options, backend), "rk4_step_minimal")
    Z, T0, DT, P = ca.MX.sym("z", 9), ca.MX.sym("tau0"), ca.MX.sym("dtau"), ca.MX.sym("p", step.size1_in(3))
    zs, _, _ = rk4.interval(step, Z, T0, DT, M, (P,))
    return ca.Function("interval_minimal", [Z, T0, DT, P], [zs, ca.jacobian(zs, Z)])


def check_pitch(theta_b, where: str = "") -> None:
    """Raise FlycasError if a body pitch [rad] reaches :data:`MAX_PITCH_DEG`, where the coordinates are singular."""
    worst = float(np.max(np.abs(np.asarray(theta_b, dtype=float))))
    if not worst < np.radians(MAX_PITCH_DEG):
        raise FlycasError(f"{where}the body pitch reaches {np.degrees(worst):.1f} deg; the 3-D map's Tait-Bryan "
                          f"coordinates are used below {MAX_PITCH_DEG:g} deg")


def orbit_mesh(orbit, intervals: int | None = None, steps: int | None = None) -> tuple[np.ndarray, int, str]:
    """(mesh, steps per interval, description) of the 3-D map of ``orbit``: its own transcription's (module
    docstring) unless ``intervals`` or ``steps`` is given (a uniform mesh, 20 intervals x 10 steps by default)."""
    if intervals is not None or steps is not None:
        N, M = int(intervals or 20), int(steps or 10)
        return np.linspace(0.0, 1.0, N + 1), M, f"{N} x {M} uniform RK4 steps"
    tr = dict(orbit.transcription or {})
    if tr.get("type") in ("MultipleShooting", "Collocation"):
        N = int(tr["intervals"])
        mesh = np.asarray(tr["mesh"], dtype=float) if tr.get("mesh") is not None else np.linspace(0.0, 1.0, N + 1)
        mesh[-1] = 1.0
        if tr["type"] == "MultipleShooting":
            return mesh, int(tr["steps"]), rk4.transcription_grid(tr)[1]
        M = -(-DEFAULT_STEPS_3D // N)
        return mesh, M, rk4.transcription_grid(tr, DEFAULT_STEPS_3D)[1]
    return np.linspace(0.0, 1.0, 21), 10, "20 x 10 uniform RK4 steps"


def full_model_multipliers(orbit, intervals: int | None = None, steps: int | None = None, method: str = "schur",
                           backend: str | None = None) -> FloquetResult:
    """Floquet multipliers of the full 3-D model at a longitudinal periodic orbit (module docstring).

    Parameters
    ----------
    orbit : a :class:`~flycas.orbit.PeriodicOrbit` (its s0, parameters, model options and transcription are used)
    intervals, steps : a uniform RK4 discretisation of the 3-D Poincare map instead of the orbit's own mesh and steps
    method : 'schur' or 'product' (:func:`flycas.periodic.multipliers`)
    backend : 'c' or 'vm'

    Returns
    -------
    FloquetResult with 9 multipliers (longitudinal and lateral, one neutral heading mode), eigenvectors in the
    minimal coordinates :data:`MINIMAL_3D_NAMES`.
    """
    from .backend import resolve_backend

    options = ModelOptions(**orbit.model) if orbit.model else ModelOptions()
    mesh, M, _ = orbit_mesh(orbit, intervals, steps)
    F = _interval9(options, int(M), resolve_backend(backend))
    pv = orbit.params.to_vector()
    z0 = poincare_to_minimal(orbit.s0)
    S = list(LONGITUDINAL_MINIMAL)
    for _ in range(6):
        zs, factors = _period(F, z0, mesh, pv)
        check_pitch([z[4] for z in zs], "full_model_multipliers: ")
        r = zs[-1] - z0
        if np.max(np.abs(r)) <= FIXED_POINT_TOL or not np.all(np.isfinite(r)):
            break
        M9 = np.eye(9)
        for J in factors:
            M9 = J @ M9
        z0 = z0.copy()
        z0[S] -= np.linalg.solve(M9[np.ix_(S, S)] - np.eye(len(S)), r[S])
    return multipliers(factors, method)


def _period(F, z0, mesh, pv):
    """The interval starts (and the end) of one period from z0, and the interval Jacobians."""
    zs, factors = [np.asarray(z0, dtype=float)], []
    for k in range(len(mesh) - 1):
        zn, J = F(zs[-1], mesh[k], mesh[k + 1] - mesh[k], pv)
        zs.append(np.asarray(zn).ravel())
        factors.append(np.asarray(J))
    return zs, factors
