"""Stability of a longitudinal orbit in the full 3-D model: the lateral modes the paper does not compute.

The orbit's initial state is embedded in the 13-state model; the cyclic positions are dropped (the right-hand side
does not depend on them) and the quaternion is replaced by a body-frame rotation vector, so that the 9 minimal
coordinates :data:`MINIMAL_3D_NAMES` carry no spurious multiplier from |q| (:func:`rotation_chart`).  The Poincare
map is the RK4 discretisation (:mod:`flycas.periodic.rk4`) on the mesh and steps the orbit was solved with (its
multiple-shooting intervals, uniform or not; :func:`flycas.periodic.rk4.transcription_grid`): restricted to
symmetric flight it takes the very steps of the discrete map whose fixed point the engine solved, in other
coordinates (body-frame velocity and quaternion instead of lab-frame velocity and pitch), which RK4 integrates to
its own order -- so the orbit's state is a fixed point of the 3-D map, and the orbit's multipliers are among the 3-D
ones, to the RK4 truncation error of that change of coordinates (about 1e-10 for the model fly at 20 x 8 steps; on
another mesh, e.g. a fixed 20 x 10, the transcriptions' difference, 1e-8).  Its interval Jacobians J_k (exact, by AD) are
reduced to J_k^min = P(x_{k+1}) J_k E(x_k) and their periodic product's eigenvalues computed by the engine's Floquet
methods (:mod:`flycas.periodic.floquet`).  Rotating the whole orbit about the vertical gives another orbit, so the
heading mode is neutral: exactly one multiplier is 1 (to round-off); its eigenvector is :func:`heading_direction`.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .model import ModelOptions
from .periodic import FloquetResult, multipliers, rk4
from .phase import simulation_rhs
from .states import poincare_to_full

__all__ = ["MINIMAL_3D_NAMES", "full_model_multipliers", "rotation_chart", "heading_direction", "orbit_mesh",
           "DEFAULT_STEPS_3D"]

MINIMAL_3D_NAMES = ("u", "v", "w", "d_roll", "d_pitch", "d_yaw", "p", "q", "r")
"""Minimal coordinates of the 3-D Poincare map: body-frame velocity, a body-frame rotation vector, body rates."""

DEFAULT_STEPS_3D = 200
"""RK4 steps per period of the 3-D map of an orbit whose transcription has no RK4 map of its own (collocation)."""


@functools.lru_cache(maxsize=8)
def _rhs10(model_options: ModelOptions, backend: str):
    """The position-free 3-D right-hand side (v_B, q, w_B) in phase time, from the simulation's (compiled) RHS."""
    g = simulation_rhs(model_options, "3d", backend)
    Sym = ca.SX if g.is_a("SXFunction") else ca.MX
    n_p = g.size1_in(2) - 1
    x, tau, p = Sym.sym("x", 10), Sym.sym("tau"), Sym.sym("p", n_p)
    dx = g(ca.vertcat(0, 0, 0, x), tau, ca.vertcat(p, 0))[3:13]
    return ca.Function("flycas_rhs10", [x, tau, p], [dx], ["x", "tau", "p"], ["dx"])


@functools.lru_cache(maxsize=8)
def _interval10(model_options: ModelOptions, M: int, backend: str = "vm"):
    """M equal RK4 steps of the 10-state position-free 3-D model (v_B, q, w_B) from tau0 over dtau, and the exact
    Jacobian: (x, tau0, dtau, p) -> (x1, dx1/dx)."""
    step = rk4.step_function(_rhs10(model_options, backend), "rk4_step10")
    X, T0, DT, P = ca.MX.sym("x", 10), ca.MX.sym("tau0"), ca.MX.sym("dtau"), ca.MX.sym("p", step.size1_in(3))
    xs, _, _ = rk4.interval(step, X, T0, DT, M, (P,))
    return ca.Function("interval10", [X, T0, DT, P], [xs, ca.jacobian(xs, X)])


def rotation_chart(x: np.ndarray):
    """E (10 x 9): minimal -> full perturbations at x; P (9 x 10): full -> minimal (P E = I).

    x = (v_B, q, w_B); the rotation part is delta, q + dq = q * (1, delta / 2) (body-frame rotation vector)."""
    q = x[3:7] / np.linalg.norm(x[3:7])
    q0, qv = q[0], q[1:]
    L = np.zeros((4, 3))  # delta -> q * (0, delta) / 2
    L[0, :] = -qv
    L[1:, :] = q0 * np.eye(3) + np.array([[0, -qv[2], qv[1]], [qv[2], 0, -qv[0]], [-qv[1], qv[0], 0]])
    L *= 0.5
    E = np.zeros((10, 9))
    E[0:3, 0:3] = np.eye(3)
    E[3:7, 3:6] = L
    E[7:10, 6:9] = np.eye(3)
    P = np.zeros((9, 10))
    P[0:3, 0:3] = np.eye(3)
    P[3:6, 3:7] = 4.0 * L.T  # delta = 2 vec(conj(q) * dq) = 2 L^T dq, and L^T L = I/4 for unit q
    P[6:9, 7:10] = np.eye(3)
    return E, P


def heading_direction(x: np.ndarray) -> np.ndarray:
    """(9,) the heading mode in minimal coordinates at x = (v_B, q, w_B): a rotation of the whole flight about the lab
    vertical, delta = R(q)^T e_Z (the body components of the vertical), velocities and rates unchanged."""
    q = x[3:7] / np.linalg.norm(x[3:7])
    q0, q1, q2, q3 = q
    ez_body = np.array([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 ** 2 + q2 ** 2)])
    out = np.zeros(9)
    out[3:6] = ez_body
    return out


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
    FloquetResult with 9 multipliers (longitudinal and lateral, one neutral heading mode).
    """
    from .backend import resolve_backend

    options = ModelOptions(**orbit.model) if orbit.model else ModelOptions()
    mesh, M, _ = orbit_mesh(orbit, intervals, steps)
    F = _interval10(options, int(M), resolve_backend(backend))
    pv = orbit.params.to_vector()
    xs = [poincare_to_full(orbit.s0)[3:13]]
    factors = []
    for k in range(len(mesh) - 1):
        xn, J = F(xs[-1], mesh[k], mesh[k + 1] - mesh[k], pv)
        xs.append(np.asarray(xn).ravel())
        factors.append(np.asarray(J))
    mins = []
    for k in range(len(factors)):
        E, _ = rotation_chart(xs[k])
        _, P = rotation_chart(xs[k + 1])
        mins.append(P @ factors[k] @ E)
    return multipliers(mins, method)
