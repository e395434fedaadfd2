"""State layouts of the fly and the one home of their repackings: 3-D <-> longitudinal <-> Poincare.

Layouts (docs/MODEL.md, section 2.4)::

    3-D           x = [r_lab (3), v_body (3), q = (q0..q3) body->lab (4), w_body (3)]     13 states
    longitudinal  y = [x, z, theta_b, v_x, v_z, omega_y]   lab-frame position and velocity, pitch, pitch rate
    Poincare      s = (v_x, v_z, theta_b, omega_y)          the periodic part of y (positions are cyclic)
    3-D minimal   z = [v_h (3), phi_b, theta_b, psi_b, w_body (3)]                        9 states
                  velocity in the heading frame, Tait-Bryan angles, body rates (:data:`MINIMAL_3D_NAMES`)

Units: mm, m/s (= mm/ms), rad, rad/ms.  The longitudinal state is the 3-D state restricted to symmetric flight in
the X-Z plane; :func:`long_to_full` embeds it (body-frame velocity R(theta)^T (v_x, 0, v_z), quaternion of a
rotation about +y), :func:`full_to_long` projects back.

The 3-D minimal coordinates z (position-free, no quaternion) describe the orientation by the Tait-Bryan angles of
R(q) = Rz(psi) Ry(theta) Rx(phi) -- yaw psi about the lab vertical Z (the heading), pitch theta about the yawed y
axis, roll phi about the body's x_B axis -- and the velocity in the *heading frame*, the lab axes turned by psi
about Z: v_h = Rz(psi)^T v_lab = Ry(theta) Rx(phi) v_body.  On symmetric flight z = (v_x, 0, v_z, 0, theta_b, 0, 0,
omega_y, 0) is the Poincare state itself, and the heading psi is cyclic (the dynamics do not depend on it).  The
angles are singular at theta = +-90 deg (:func:`full_to_minimal` works away from there).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .geometry import quat_mul, quat_pitch, rot_y

__all__ = ["STATE_NAMES", "LONG_STATE_NAMES", "POINCARE_NAMES", "POINCARE_UNITS", "LONG_STATE_UNITS",
           "long_to_full", "full_to_long", "poincare_to_long", "long_to_poincare", "poincare_to_full", "rest_state",
           "MINIMAL_3D_NAMES", "MINIMAL_3D_UNITS", "LONGITUDINAL_MINIMAL", "LATERAL_MINIMAL", "HEADING_INDEX",
           "minimal_to_full", "full_to_minimal", "poincare_to_minimal", "heading_frame_matrix", "euler_rates"]

STATE_NAMES = ("x", "y", "z", "u", "v", "w", "q0", "q1", "q2", "q3", "p", "q", "r")
"""Names of the 13 states: lab position, body-frame velocity, quaternion, body-frame angular velocity."""

LONG_STATE_NAMES = ("x", "z", "theta_b", "v_x", "v_z", "omega_y")
"""Names of the 6 longitudinal states (lab-frame position and velocity, pitch and pitch rate)."""

LONG_STATE_UNITS = ("mm", "mm", "rad", "m/s", "m/s", "rad/ms")

POINCARE_NAMES = ("v_x", "v_z", "theta_b", "omega_y")
"""The periodic (Poincare) state s, in this order: lab-frame velocities [m/s], pitch [rad], pitch rate [rad/ms]."""

POINCARE_UNITS = ("m/s", "m/s", "rad", "rad/ms")

_LONG_OF_S = (3, 4, 2, 5)  # y-indices of (v_x, v_z, theta_b, omega_y)


def poincare_to_long(s, x: float = 0.0, z: float = 0.0):
    """The longitudinal state (x, z, theta_b, v_x, v_z, omega_y) of a Poincare state s (positions given).

    Works on NumPy arrays (returns an array) and on CasADi SX/MX (returns a vertcat)."""
    if isinstance(s, (ca.SX, ca.MX)):
        return ca.vertcat(x, z, s[2], s[0], s[1], s[3])
    s = np.asarray(s, dtype=float).ravel()
    return np.array([x, z, s[2], s[0], s[1], s[3]])


def long_to_poincare(y):
    """The Poincare state (v_x, v_z, theta_b, omega_y) of a longitudinal state, or of rows of states (n, 6)."""
    if isinstance(y, (ca.SX, ca.MX)):
        return ca.vertcat(*[y[i] for i in _LONG_OF_S])
    y = np.asarray(y, dtype=float)
    return y[..., list(_LONG_OF_S)]


def long_to_full(y):
    """Embed a longitudinal state (x, z, theta, v_x, v_z, w_y) into the 13-state vector (SX/MX/DM/array)."""
    if isinstance(y, (list, tuple, np.ndarray)):
        y = ca.DM(np.asarray(y, dtype=float))
    th = y[2]
    R = rot_y(th)
    v_b = R.T @ ca.vertcat(y[3], 0 * th, y[4])
    return ca.vertcat(y[0], 0 * th, y[1], v_b, quat_pitch(th), 0 * th, y[5], 0 * th)


def full_to_long(x):
    """Project a symmetric 13-state vector onto (x, z, theta, v_x, v_z, w_y) (numeric, NumPy)."""
    x = np.asarray(x, dtype=float).ravel()
    q = x[6:10] / np.linalg.norm(x[6:10])
    th = 2.0 * np.arctan2(q[2], q[0])
    c, s = np.cos(th), np.sin(th)
    u, w = x[3], x[5]
    return np.array([x[0], x[2], th, c * u + s * w, -s * u + c * w, x[11]])


def poincare_to_full(s) -> np.ndarray:
    """The 13-state vector (at the origin) of a Poincare state, NumPy (13,)."""
    return np.asarray(long_to_full(poincare_to_long(s))).ravel()


def rest_state(theta_b: float = 0.0) -> np.ndarray:
    """The 13-state vector of a fly at rest at the origin with body pitch ``theta_b`` [rad]."""
    return np.asarray(long_to_full(np.array([0, 0, theta_b, 0, 0, 0.0]))).ravel()


MINIMAL_3D_NAMES = ("v_x", "v_y", "v_z", "phi_b", "theta_b", "psi_b", "omega_x", "omega_y", "omega_z")
"""The 9 minimal coordinates z of 3-D flight (module docstring): heading-frame velocity [m/s], roll, pitch, yaw
[rad], body rates [rad/ms]."""

MINIMAL_3D_UNITS = ("m/s", "m/s", "m/s", "rad", "rad", "rad", "rad/ms", "rad/ms", "rad/ms")

LONGITUDINAL_MINIMAL = (0, 2, 4, 7)
"""Indices of (v_x, v_z, theta_b, omega_y) in z: the Poincare state s, the coordinates of symmetric flight."""

LATERAL_MINIMAL = (1, 3, 5, 6, 8)
"""Indices of (v_y, phi_b, psi_b, omega_x, omega_z) in z: odd under the mirror y -> -y."""

HEADING_INDEX = 5
"""Index of the heading psi_b in z (a cyclic coordinate: turning the flight about the vertical changes only it)."""


def _rot_x(a):
    c, s = ca.cos(a), ca.sin(a)
    o, z = 1 + 0 * a, 0 * a
    return ca.vertcat(ca.horzcat(o, z, z), ca.horzcat(z, c, -s), ca.horzcat(z, s, c))


def _quat_axis(a, axis: int):
    """Unit quaternion of a rotation by a about the body axis ``axis`` (0, 1, 2)."""
    z = 0 * a
    v = [z, z, z]
    v[axis] = ca.sin(a / 2)
    return ca.vertcat(ca.cos(a / 2), *v)


def heading_frame_matrix(phi, theta):
    """M = Ry(theta) Rx(phi): body components -> heading-frame components (SX/MX)."""
    return ca.mtimes(rot_y(theta), _rot_x(phi))


def euler_rates(phi, theta, w):
    """The rates of the Tait-Bryan angles from the body rates (SX/MX).

    (phi', theta', psi') [rad/ms] from w = (p, q, r) [rad/ms]::

        phi' = p + (q sin phi + r cos phi) tan theta,  theta' = q cos phi - r sin phi,
        psi' = (q sin phi + r cos phi) / cos theta
    """
    p, q, r = w[0], w[1], w[2]
    a = q * ca.sin(phi) + r * ca.cos(phi)
    return ca.vertcat(p + a * ca.tan(theta), q * ca.cos(phi) - r * ca.sin(phi), a / ca.cos(theta))


def minimal_to_full(z, r=None):
    """The 13-state vector of minimal coordinates z (SX/MX; numeric input gives an array), lab position ``r``
    (default the origin)."""
    numeric = not isinstance(z, (ca.SX, ca.MX))
    zz = ca.DM(np.asarray(z, dtype=float).ravel()) if numeric else z
    phi, theta, psi = zz[3], zz[4], zz[5]
    v_b = ca.mtimes(heading_frame_matrix(phi, theta).T, zz[0:3])
    q = quat_mul(quat_mul(_quat_axis(psi, 2), _quat_axis(theta, 1)), _quat_axis(phi, 0))
    pos = ca.vertcat(0 * phi, 0 * phi, 0 * phi) if r is None else r
    out = ca.vertcat(pos, v_b, q, zz[6:9])
    return np.asarray(out).ravel() if numeric else out


def full_to_minimal(x):
    """The minimal coordinates z of a 13-state vector (SX/MX; numeric input gives an array); q is normalised."""
    numeric = not isinstance(x, (ca.SX, ca.MX))
    xx = ca.DM(np.asarray(x, dtype=float).ravel()) if numeric else x
    q = xx[6:10] / ca.norm_2(xx[6:10])
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    phi = ca.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 ** 2 + q2 ** 2))
    theta = ca.asin(2 * (q0 * q2 - q3 * q1))
    psi = ca.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2))
    v_h = ca.mtimes(heading_frame_matrix(phi, theta), xx[3:6])
    out = ca.vertcat(v_h, phi, theta, psi, xx[10:13])
    return np.asarray(out).ravel() if numeric else out


def poincare_to_minimal(s) -> np.ndarray:
    """The minimal coordinates z (9,) of a Poincare state s (symmetric flight), NumPy."""
    s = np.asarray(s, dtype=float).ravel()
    z = np.zeros(9)
    z[list(LONGITUDINAL_MINIMAL)] = s
    return z
