"""State layouts of the fly and the one home of their repackings: 3-D <-> longitudinal <-> Poincare.

Layouts (docs/MODEL.md, section 2.4)::

    3-D           x = [r_lab (3), v_body (3), q = (q0..q3) body->lab (4), w_body (3)]     13 states
    longitudinal  y = [x, z, theta_b, v_x, v_z, omega_y]   lab-frame position and velocity, pitch, pitch rate
    Poincare      s = (v_x, v_z, theta_b, omega_y)          the periodic part of y (positions are cyclic)

Units: mm, m/s (= mm/ms), rad, rad/ms.  The longitudinal state is the 3-D state restricted to symmetric flight in
the X-Z plane; :func:`long_to_full` embeds it (body-frame velocity R(theta)^T (v_x, 0, v_z), quaternion of a
rotation about +y), :func:`full_to_long` projects back.

With the wing pitch a state (:mod:`flycas.wing_pitch`, joints 'passive' and 'driven') every layout carries a tail of
pitch states after the body's (docs/MODEL.md)::

    3-D           x = [13 body states, psi_R, psi_dot_R, psi_L, psi_dot_L]                      17 states
    longitudinal  y = [6 body states, psi, psi_dot]   (both wings alike)                           8 states
    Poincare      s = (v_x, v_z, theta_b, omega_y, psi, psi_dot)                                   6 states

and the repackings carry the tail along (the longitudinal psi is both wings' in 3-D).  Without it they are
unchanged.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .geometry import quat_pitch, rot_y

__all__ = ["STATE_NAMES", "LONG_STATE_NAMES", "POINCARE_NAMES", "POINCARE_UNITS", "LONG_STATE_UNITS",
           "long_to_full", "full_to_long", "poincare_to_long", "long_to_poincare", "poincare_to_full", "rest_state",
           "PITCH_STATE_NAMES", "PITCH_STATE_UNITS", "PITCH_STATE_NAMES_3D", "poincare_names", "poincare_units",
           "long_state_names", "long_state_units", "state_names"]

STATE_NAMES = ("x", "y", "z", "u", "v", "w", "q0", "q1", "q2", "q3", "p", "q", "r")
"""Names of the 13 states: lab position, body-frame velocity, quaternion, body-frame angular velocity."""

LONG_STATE_NAMES = ("x", "z", "theta_b", "v_x", "v_z", "omega_y")
"""Names of the 6 longitudinal states (lab-frame position and velocity, pitch and pitch rate)."""

LONG_STATE_UNITS = ("mm", "mm", "rad", "m/s", "m/s", "rad/ms")

POINCARE_NAMES = ("v_x", "v_z", "theta_b", "omega_y")
"""The periodic (Poincare) state s, in this order: lab-frame velocities [m/s], pitch [rad], pitch rate [rad/ms]."""

POINCARE_UNITS = ("m/s", "m/s", "rad", "rad/ms")

_LONG_OF_S = (3, 4, 2, 5)  # y-indices of (v_x, v_z, theta_b, omega_y)

PITCH_STATE_NAMES = ("psi", "psi_dot")
"""The pitch tail of the longitudinal and Poincare states (both wings alike): wing pitch [rad] and its rate [rad/ms]."""

PITCH_STATE_UNITS = ("rad", "rad/ms")

PITCH_STATE_NAMES_3D = ("psi_right", "psi_dot_right", "psi_left", "psi_dot_left")
"""The pitch tail of the 3-D state: each wing's pitch and rate (right wing: hinge at y_B < 0)."""


def poincare_names(pitch: bool = False) -> tuple[str, ...]:
    """Names of the Poincare state: :data:`POINCARE_NAMES`, followed by :data:`PITCH_STATE_NAMES` with ``pitch``."""
    return POINCARE_NAMES + (PITCH_STATE_NAMES if pitch else ())


def poincare_units(pitch: bool = False) -> tuple[str, ...]:
    return POINCARE_UNITS + (PITCH_STATE_UNITS if pitch else ())


def long_state_names(pitch: bool = False) -> tuple[str, ...]:
    return LONG_STATE_NAMES + (PITCH_STATE_NAMES if pitch else ())


def long_state_units(pitch: bool = False) -> tuple[str, ...]:
    return LONG_STATE_UNITS + (PITCH_STATE_UNITS if pitch else ())


def state_names(pitch: bool = False) -> tuple[str, ...]:
    """Names of the 3-D state: :data:`STATE_NAMES`, then :data:`PITCH_STATE_NAMES_3D` with ``pitch``."""
    return STATE_NAMES + (PITCH_STATE_NAMES_3D if pitch else ())


def _numel(v) -> int:
    return v.numel() if isinstance(v, (ca.SX, ca.MX, ca.DM)) else len(v)


def poincare_to_long(s, x: float = 0.0, z: float = 0.0):
    """The longitudinal state (x, z, theta_b, v_x, v_z, omega_y) of a Poincare state s (positions given).

    Works on NumPy arrays (returns an array) and on CasADi SX/MX (returns a vertcat).  A pitch tail s[4:] is
    carried along (module docstring)."""
    if isinstance(s, (ca.SX, ca.MX)):
        if s.numel() > 4:
            return ca.vertcat(x, z, s[2], s[0], s[1], s[3], s[4:])
        return ca.vertcat(x, z, s[2], s[0], s[1], s[3])
    s = np.asarray(s, dtype=float).ravel()
    if len(s) > 4:
        return np.concatenate([[x, z, s[2], s[0], s[1], s[3]], s[4:]])
    return np.array([x, z, s[2], s[0], s[1], s[3]])


def long_to_poincare(y):
    """The Poincare state (v_x, v_z, theta_b, omega_y) of a longitudinal state, or of rows of states (n, 6); a pitch
    tail y[6:] is carried along."""
    if isinstance(y, (ca.SX, ca.MX)):
        return ca.vertcat(*[y[i] for i in _LONG_OF_S], *[y[i] for i in range(6, y.numel())])
    y = np.asarray(y, dtype=float)
    return y[..., list(_LONG_OF_S) + list(range(6, y.shape[-1]))]


def long_to_full(y):
    """Embed a longitudinal state (x, z, theta, v_x, v_z, w_y) into the 13-state vector (SX/MX/DM/array); a pitch
    tail (psi, psi_dot) becomes both wings' (psi_R, psi_dot_R, psi_L, psi_dot_L)."""
    if isinstance(y, (list, tuple, np.ndarray)):
        y = ca.DM(np.asarray(y, dtype=float))
    th = y[2]
    R = rot_y(th)
    v_b = R.T @ ca.vertcat(y[3], 0 * th, y[4])
    if _numel(y) > 6:
        return ca.vertcat(y[0], 0 * th, y[1], v_b, quat_pitch(th), 0 * th, y[5], 0 * th, y[6], y[7], y[6], y[7])
    return ca.vertcat(y[0], 0 * th, y[1], v_b, quat_pitch(th), 0 * th, y[5], 0 * th)


def full_to_long(x):
    """Project a symmetric 13-state vector onto (x, z, theta, v_x, v_z, w_y) (numeric, NumPy)."""
    x = np.asarray(x, dtype=float).ravel()
    q = x[6:10] / np.linalg.norm(x[6:10])
    th = 2.0 * np.arctan2(q[2], q[0])
    c, s = np.cos(th), np.sin(th)
    u, w = x[3], x[5]
    y = np.array([x[0], x[2], th, c * u + s * w, -s * u + c * w, x[11]])
    return np.concatenate([y, x[13:15]]) if len(x) > 13 else y


def poincare_to_full(s) -> np.ndarray:
    """The 13-state vector (at the origin) of a Poincare state, NumPy (13,)."""
    return np.asarray(long_to_full(poincare_to_long(s))).ravel()


def rest_state(theta_b: float = 0.0, pitch=None) -> np.ndarray:
    """The 13-state vector of a fly at rest at the origin with body pitch ``theta_b`` [rad]; with ``pitch =
    (psi, psi_dot)`` the 17-state vector with both wings at that pitch state."""
    tail = [] if pitch is None else [float(pitch[0]), float(pitch[1])]
    return np.asarray(long_to_full(np.array([0, 0, theta_b, 0, 0, 0.0] + tail))).ravel()
