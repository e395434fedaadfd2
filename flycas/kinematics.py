"""Prescribed wing motion relative to the body (section 2.2, eqs 2.17-2.19; docs/MODEL.md conventions).

Wing angles as functions of time::

    phi(t)   = phi_0 + phi_m asin(K sin wt) / asin K                    (2.17)
    theta(t) = theta_0 + theta_m cos(N wt + delta_theta)                (2.18)
    psi(t)   = psi_0 + psi_m tanh(C sin(wt - delta_psi)) / tanh C       (2.19, docs/MODEL.md sign)

Right wing (hinge at y_B < 0), in body components, with e_h = (cos phi, sin phi, 0)::

    s_hat = (cos theta sin phi, -cos theta cos phi, sin theta)
    c_hat = -cos psi e_h - sin psi (s_hat x e_h)
    n_hat = s_hat x c_hat

The left wing is the mirror image y -> -y of s_hat and c_hat, with its own n_hat = s_hat x c_hat.

All time derivatives (relative angular velocity and acceleration, COM velocity relative to the body) are obtained
by CasADi's algorithmic differentiation of these expressions with respect to t; nothing is differentiated by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .errors import FlycasError
from .geometry import cross
from .params import ParamView

__all__ = ["SIDES", "WingMotion", "wing_angles", "wing_axes", "wing_motion"]

SIDES = ("right", "left")
"""Wing labels; the right wing's hinge is at y_B = -hinge_lateral, the left wing's at +hinge_lateral."""

_MIRROR = {"right": 1.0, "left": -1.0}


def wing_angles(t, P: ParamView):
    """Stroke phi, deviation theta and wing pitch psi [rad] at time t [ms] (eqs 2.17-2.19)."""
    wt = P.omega * t
    K, C = P.stroke_shape_K, P.wing_pitch_shape_C
    phi = P.stroke_mean + P.stroke_amplitude * ca.asin(K * ca.sin(wt)) / ca.asin(K)
    theta = P.deviation_mean + P.deviation_amplitude * ca.cos(P.deviation_harmonic_N * wt + P.deviation_phase)
    psi = P.wing_pitch_mean + P.wing_pitch_amplitude * ca.tanh(C * ca.sin(wt - P.wing_pitch_phase)) / ca.tanh(C)
    return phi, theta, psi


def wing_axes(phi, theta, psi, side: str):
    """Span s_hat, chord c_hat and normal n_hat = s_hat x c_hat of one wing, in body components."""
    if side not in _MIRROR:
        raise FlycasError(f"side = {side!r}: expected one of {SIDES}")
    e_h = ca.vertcat(ca.cos(phi), ca.sin(phi), 0 * phi)
    s = ca.vertcat(ca.cos(theta) * ca.sin(phi), -ca.cos(theta) * ca.cos(phi), ca.sin(theta))
    c = -ca.cos(psi) * e_h - ca.sin(psi) * cross(s, e_h)
    if side == "left":
        m = ca.DM([1.0, -1.0, 1.0])
        s, c = m * s, m * c
    return s, c, cross(s, c)


@dataclass(frozen=True)
class WingMotion:
    """Prescribed motion of one wing relative to the body, as CasADi expressions of (t, p), in body components.

    Attributes
    ----------
    side : str
    phi, theta, psi : wing angles [rad]
    R : 3x3 rotation, wing frame W (columns s_hat, c_hat, n_hat) -> body frame B
    s, c, n : wing axes
    hinge : hinge position relative to the body COM, r_b [mm]
    d : wing COM relative to the hinge, s_x s_hat + s_y c_hat [mm] (so r_w = -d)
    d_dot, d_ddot : first and second time derivatives of d's body components [mm/ms, mm/ms^2]
    omega_r : wing angular velocity relative to the body [rad/ms]
    omega_r_dot : time derivative of omega_r's body components [rad/ms^2]
    """

    side: str
    phi: object
    theta: object
    psi: object
    R: object
    s: object
    c: object
    n: object
    hinge: object
    d: object
    d_dot: object
    d_ddot: object
    omega_r: object
    omega_r_dot: object


def _ddt(expr, t):
    """Exact total time derivative of an expression that depends on time only through the symbol t."""
    return ca.jacobian(expr, t)


def _total_ddt(expr, t, pitch):
    """d/dt of an expression of (t, psi, psi_dot) along psi' = psi_dot, psi_dot' = psi_ddot: the chain rule with
    ``pitch = (psi, psi_dot, psi_ddot)`` symbols (docs/MODEL.md, "Kinematics with a pitch state")."""
    psi, psi_dot, psi_ddot = pitch
    return _ddt(expr, t) + ca.jacobian(expr, psi) * psi_dot + ca.jacobian(expr, psi_dot) * psi_ddot


def wing_motion(t, P: ParamView, side: str, angles=None, pitch=None) -> WingMotion:
    """The prescribed motion of wing ``side`` at time ``t`` (an SX symbol), derivatives by AD.

    ``angles(t, P) -> (phi, theta, psi)`` gives the wing angles (default :func:`wing_angles`, eqs 2.17-2.19; the
    kinematics families of :mod:`flycas.kinematics_families` supply others).  The relative angular velocity follows
    from R_dot = [omega_r]x R as omega_r = 1/2 sum_i r_i x r_i_dot over the columns r_i of R (exact for any
    rotation matrix).

    ``pitch = (psi, psi_dot, psi_ddot)`` (SX symbols) makes the wing pitch a state (:mod:`flycas.wing_pitch`): the
    family's psi(t) is replaced by the symbol psi, and time derivatives are total derivatives along
    psi' = psi_dot, psi_dot' = psi_ddot, so omega_r is linear in psi_dot and omega_r_dot, d_ddot affine in psi_ddot.
    """
    if not isinstance(t, ca.SX) or not t.is_symbolic():
        raise TypeError("wing_motion needs t as a scalar casadi.SX symbol (derivatives are taken w.r.t. it)")
    phi, theta, psi = (wing_angles if angles is None else angles)(t, P)
    if pitch is None:
        def ddt(e):
            return _ddt(e, t)
    else:
        psi = pitch[0]

        def ddt(e):
            return _total_ddt(e, t, pitch)
    s, c, n = wing_axes(phi, theta, psi, side)
    R = ca.horzcat(s, c, n)
    omega_r = 0.5 * sum((cross(R[:, i], ddt(R[:, i])) for i in range(3)), ca.SX.zeros(3))
    omega_r_dot = ddt(omega_r)
    sign_y = -1.0 if side == "right" else 1.0
    hinge = ca.vertcat(0 * t, sign_y * P.hinge_lateral, P.hinge_height)
    d = P.wing_com_span * s + P.wing_com_chord * c
    # d is fixed in the wing: its rates follow from the AD-derived w_r by the rigid-body identities
    # (the tests check them against AD of d itself).
    d_dot = cross(omega_r, d)
    d_ddot = cross(omega_r_dot, d) + cross(omega_r, d_dot)
    return WingMotion(side, phi, theta, psi, R, s, c, n, hinge, d, d_dot, d_ddot, omega_r, omega_r_dot)
