"""Stability of a longitudinal orbit in the full 3-D model: the lateral modes the paper does not compute.

The orbit's initial state is embedded in the 13-state model; the cyclic positions are dropped (the right-hand side
does not depend on them) and the quaternion is replaced by a body-frame rotation vector, so that the 9 minimal
coordinates :data:`MINIMAL_3D_NAMES` carry no spurious multiplier from |q|.  The Poincare map is the RK4
discretisation with ``intervals x steps`` steps per period; its interval Jacobians J_k (exact, by AD) are reduced to
J_k^min = P(x_{k+1}) J_k E(x_k) and their periodic product's eigenvalues computed by the engine's Floquet methods
(:mod:`flycas.periodic.floquet`).  Rotating the whole orbit about the vertical gives another orbit, so the heading
mode is neutral: exactly one multiplier is 1 (to round-off).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .model import ModelOptions
from .periodic import FloquetResult, multipliers
from .phase import simulation_rhs
from .states import poincare_to_full

__all__ = ["MINIMAL_3D_NAMES", "full_model_multipliers"]

MINIMAL_3D_NAMES = ("u", "v", "w", "d_roll", "d_pitch", "d_yaw", "p", "q", "r")
"""Minimal coordinates of the 3-D Poincare map: body-frame velocity, a body-frame rotation vector, body rates;
followed by :data:`flycas.states.PITCH_STATE_NAMES_3D` when the wing pitch is a state (13 coordinates)."""


@functools.lru_cache(maxsize=8)
def _rhs10(model_options: ModelOptions, backend: str):
    """The position-free 3-D right-hand side (v_B, q, w_B) in phase time, from the simulation's (compiled) RHS."""
    g = simulation_rhs(model_options, "3d", backend)
    Sym = ca.SX if g.is_a("SXFunction") else ca.MX
    n_p, n = g.size1_in(2) - 1, g.size1_in(0) - 3  # 10, or 14 with the wings' pitch states
    x, tau, p = Sym.sym("x", n), Sym.sym("tau"), Sym.sym("p", n_p)
    dx = g(ca.vertcat(0, 0, 0, x), tau, ca.vertcat(p, 0))[3:3 + n]
    return ca.Function("flycas_rhs10", [x, tau, p], [dx])


@functools.lru_cache(maxsize=8)
def _interval10(model_options: ModelOptions, N: int, M: int, backend: str = "vm"):
    """RK4 interval map of the 10-state position-free 3-D model (v_B, q, w_B) and its exact Jacobian."""
    f = _rhs10(model_options, backend)
    Sym = ca.SX if f.is_a("SXFunction") else ca.MX
    n = f.size1_in(0)
    x, tau, p = Sym.sym("x", n), Sym.sym("tau"), Sym.sym("p", f.size1_in(2))
    h = 1.0 / (N * M)
    k1 = f(x, tau, p)
    k2 = f(x + h / 2 * k1, tau + h / 2, p)
    k3 = f(x + h / 2 * k2, tau + h / 2, p)
    k4 = f(x + h * k3, tau + h, p)
    out = [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)]
    step = ca.Function("step10", [x, tau, p], ca.cse(out) if Sym is ca.SX else out)
    X, T0, P = ca.MX.sym("x", n), ca.MX.sym("tau0"), ca.MX.sym("p", f.size1_in(2))
    xs = X
    for j in range(M):
        xs = step(xs, T0 + j * h, P)
    return ca.Function("interval10", [X, T0, P], [xs, ca.jacobian(xs, X)])


def _chart(x: np.ndarray):
    """E (10 x 9): minimal -> full perturbations at x; P (9 x 10): full -> minimal (P E = I); the wings' pitch
    states (x[10:]) map to themselves."""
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
    tail = len(x) - 10
    if tail:
        E = np.block([[E, np.zeros((10, tail))], [np.zeros((tail, 9)), np.eye(tail)]])
        P = np.block([[P, np.zeros((9, tail))], [np.zeros((tail, 10)), np.eye(tail)]])
    return E, P


def full_model_multipliers(orbit, intervals: int = 20, steps: int = 10, method: str = "schur",
                           backend: str | None = None) -> FloquetResult:
    """Floquet multipliers of the full 3-D model at a longitudinal periodic orbit (module docstring).

    Parameters
    ----------
    orbit : a :class:`~flycas.orbit.PeriodicOrbit` (its s0, parameters and model options are used)
    intervals, steps : the RK4 discretisation of the 3-D Poincare map
    method : 'schur' or 'product' (:func:`flycas.periodic.multipliers`)
    backend : 'c' or 'vm'

    Returns
    -------
    FloquetResult with 9 multipliers (longitudinal and lateral, one neutral heading mode); 13 with the wings'
    pitch states (:func:`flycas.pitch_analysis.mode_labels_3d` names the modes).
    """
    from .backend import resolve_backend

    options = ModelOptions(**orbit.model) if orbit.model else ModelOptions()
    F = _interval10(options, int(intervals), int(steps), resolve_backend(backend))
    pv = orbit.params.to_vector()
    xs = [poincare_to_full(orbit.s0)[3:]]
    factors = []
    for k in range(intervals):
        xn, J = F(xs[-1], k / intervals, pv)
        xs.append(np.asarray(xn).ravel())
        factors.append(np.asarray(J))
    mins = []
    for k in range(intervals):
        E, _ = _chart(xs[k])
        _, P = _chart(xs[k + 1])
        mins.append(P @ factors[k] @ E)
    return multipliers(mins, method)
