"""Newton-Euler dynamics of the body and two wings with ball-joint constraints (section 2.1, eqs 2.1-2.11).

Everything is written in **body-frame components**; accelerations are inertial (time derivatives in the lab
frame), expressed in body components (docs/MODEL.md, "Dynamics").  For one wing with COM at p = r_b + d relative to
the body COM (r_b the hinge, d the wing COM relative to the hinge), the joint constraints 2.5-2.6 make the wing
accelerations affine in the body's::

    a_w    = a_b + beta_b x p + kappa,   kappa = w x (w x p) + 2 w x d' + d''
    beta_w = beta_b + eps,               eps   = w x w_r + (w_r)'_B

with w the body angular velocity, w_r the prescribed relative angular velocity and ()' derivatives of body
components.  (The seed's eq 2.5 omits the transport term w x w_r.)  External wing loads are affine in the wing's
own acceleration (added mass, eqs 2.12-2.13)::

    F_ext = F0 - M_add a_w,      tau_ext = tau0 - J_add beta_w      (torque about the wing COM)

The joint force F_c and couple tau_c act from the body on the wing; the moment of F_c is r x F_c (the seed's
eqs 2.2/2.4 write r x tau_c, docs/MODEL.md item 2).  Two equivalent solutions are provided:

* :func:`body_accelerations` eliminates the joint loads in closed form, leaving the symmetric positive definite
  6x6 system of total linear momentum and angular momentum about the body COM (the fast path used by the RHS);
* :func:`joint_system` assembles and solves the paper's full linear system A x = B with
  x = [a_b, beta_b, (a_w, beta_w, F_c, tau_c) per wing] (30 unknowns), for the joint loads and as a cross-check.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import casadi as ca

from .geometry import cross, quat_mul, quat_to_rotmat, skew
from .kinematics import SIDES, WingMotion, wing_motion
from .params import ParamView

__all__ = [
    "QUAT_STABILISATION",
    "BodyState",
    "WingState",
    "WingLoads",
    "LoadModel",
    "BodyLoadModel",
    "split_state",
    "ellipsoid_inertia",
    "body_inertia",
    "wing_inertia_body",
    "gravity_body",
    "wing_states",
    "body_accelerations",
    "body_accelerations_mirror",
    "LONGITUDINAL_ROWS",
    "wing_accelerations",
    "joint_loads_from_accelerations",
    "joint_system",
    "unpack_joint_solution",
    "state_derivative",
    "no_loads",
]

QUAT_STABILISATION = 1.0
"""Gain k [1/ms] of the quaternion-norm stabilisation q' = q*(0, w)/2 + k (1 - |q|^2) q.

The extra term vanishes on |q| = 1, so it leaves the physical right-hand side unchanged there, and makes the unit
sphere attracting (|q|^2 - 1 decays like exp(-2 k t)), so integration error in the norm cannot accumulate over
long simulations.  The rotation matrix is built from q/|q| in any case.
"""


@dataclass(frozen=True)
class BodyState:
    """The 13-state vector split into its parts: r (lab), v (body comps), q (body->lab), w (body comps)."""

    r: object
    v: object
    q: object
    w: object
    R: object


def split_state(x) -> BodyState:
    """Split ``x = [r(3), v_B(3), q(4), w_B(3)]`` into a :class:`BodyState` (with R = R(q/|q|))."""
    r, v, q, w = x[0:3], x[3:6], x[6:10], x[10:13]
    return BodyState(r, v, q, w, quat_to_rotmat(q))


@dataclass(frozen=True)
class WingState:
    """Kinematic state of one wing at one instant, body components.

    ``p`` wing COM relative to the body COM [mm]; ``v`` inertial wing-COM velocity (= velocity relative to the
    still air) [mm/ms]; ``w`` inertial wing angular velocity [rad/ms]; ``kappa`` and ``eps`` the parts of the wing's
    linear and angular accelerations that do not depend on the body accelerations (module docstring);
    ``motion`` the prescribed relative motion.
    """

    motion: WingMotion
    p: object
    v: object
    w: object
    kappa: object
    eps: object


@dataclass(frozen=True)
class WingLoads:
    """External (aerodynamic) loads on one wing, body components, affine in the wing's own accelerations.

    Total force ``force - added_mass @ a_w``; total torque about the wing COM ``torque - added_inertia @ beta_w``.
    """

    force: object
    torque: object
    added_mass: object
    added_inertia: object


LoadModel = Callable[[WingState, ParamView, object], WingLoads]
"""``loads(wing_state, P, R_body_to_lab) -> WingLoads``: the interface through which aerodynamics plugs in."""

BodyLoadModel = Callable[[BodyState, ParamView], tuple]
"""``body_loads(body_state, P) -> (F, tau)``: external loads on the body itself (body components, torque about the
body COM), independent of the accelerations -- e.g. quasi-steady body drag (:mod:`flycas.body_aero`)."""


def no_loads(ws: WingState, P: ParamView, R) -> WingLoads:
    """The load model with no external loads on the wings."""
    z3 = ca.SX.zeros(3)
    return WingLoads(z3, z3, ca.SX.zeros(3, 3), ca.SX.zeros(3, 3))


def ellipsoid_inertia(mass, a, b, c):
    """Inertia tensor of a solid ellipsoid with semi-axes a, b, c along its own x, y, z [mg mm^2]."""
    return ca.diag(ca.vertcat(b * b + c * c, a * a + c * c, a * a + b * b)) * (mass / 5.0)


def body_inertia(P: ParamView):
    """Body inertia about its COM in body components: semi-axes (width/2, width/2, length/2)."""
    hw, hl = P.body_width / 2, P.body_length / 2
    return ellipsoid_inertia(P.body_mass, hw, hw, hl)


def wing_inertia_body(P: ParamView, motion: WingMotion):
    """Wing inertia about its COM, in body components: R diag(...) R^T, semi-axes (span, chord, thickness)/2."""
    I_w = ellipsoid_inertia(P.wing_mass, P.wing_span / 2, P.wing_chord / 2, P.wing_thickness / 2)
    return motion.R @ I_w @ motion.R.T


def gravity_body(R, P: ParamView):
    """Gravitational acceleration (0, 0, -g) of the lab frame, in body components."""
    return R.T @ ca.vertcat(0, 0, -P.gravity)


def _family_angles(kinematics, side: str):
    """The angles(t, P) of wing ``side`` under a kinematics family (None: the paper's)."""
    if kinematics is None:
        return None
    side_angles = getattr(kinematics, "side_angles", None)
    if side_angles is None:
        return kinematics.angles
    return lambda t, P: side_angles(t, P, side)


def wing_states(bs: BodyState, t, P: ParamView, sides: Sequence[str] = SIDES, kinematics=None) -> list[WingState]:
    """Kinematic states of the wings given the body state and the prescribed motion at time t.

    ``kinematics``: a family of :mod:`flycas.kinematics_families` (anything with ``angles(t, P)``; a family whose two
    wings move differently, e.g. the asymmetric actuators of :mod:`flycas.control.actuators3d`, has
    ``side_angles(t, P, side)`` instead); None is the paper's eqs 2.17-2.19."""
    out = []
    for side in sides:
        m = wing_motion(t, P, side, _family_angles(kinematics, side))
        p = m.hinge + m.d
        v = bs.v + cross(bs.w, p) + m.d_dot
        w = bs.w + m.omega_r
        kappa = cross(bs.w, cross(bs.w, p)) + 2 * cross(bs.w, m.d_dot) + m.d_ddot
        eps = cross(bs.w, m.omega_r) + m.omega_r_dot
        out.append(WingState(m, p, v, w, kappa, eps))
    return out


def _wing_terms(ws: WingState, P: ParamView, loads: WingLoads):
    I_w = wing_inertia_body(P, ws.motion)
    M_w = P.wing_mass * ca.SX.eye(3) + loads.added_mass
    J_w = I_w + loads.added_inertia
    gyro = cross(ws.w, I_w @ ws.w)
    return I_w, M_w, J_w, gyro


def _wing_blocks(ws: WingState, ld: WingLoads, P: ParamView, g):
    """One wing's contribution (A11, A12, A22, b1, b2) to the 6x6 body system of :func:`body_accelerations`."""
    I_w, M_w, J_w, gyro = _wing_terms(ws, P, ld)
    P_x = skew(ws.p)
    A11 = M_w
    A12 = -M_w @ P_x
    A22 = J_w - P_x @ M_w @ P_x
    b1 = ld.force - M_w @ ws.kappa
    b2 = -(J_w @ ws.eps + gyro - ld.torque + cross(ws.p, M_w @ ws.kappa - P.wing_mass * g - ld.force))
    return A11, A12, A22, b1, b2


def _body_blocks(bs: BodyState, P: ParamView, g, body_loads: BodyLoadModel | None):
    """The body's own part (A11, A12, A22, b1, b2) of the 6x6 system: inertia, gravity of the whole fly, the
    body's gyroscopic term and, if given, the loads on the body itself."""
    I_b = body_inertia(P)
    b1 = P.total_mass * g
    b2 = -cross(bs.w, I_b @ bs.w)
    if body_loads is not None:
        F_body, tau_body = body_loads(bs, P)
        b1, b2 = b1 + F_body, b2 + tau_body
    return P.body_mass * ca.SX.eye(3), ca.SX.zeros(3, 3), I_b, b1, b2


def body_accelerations(bs: BodyState, t, P: ParamView, load_model: LoadModel = no_loads, kinematics=None,
                       body_loads: BodyLoadModel | None = None):
    """Inertial body accelerations (a_b, beta_b), body components, by the 6x6 elimination of the joint loads.

    Equations: total linear momentum m_b a_b + sum M_w a_w = m_t g + sum F0 (+ F_body), and angular momentum about
    the body COM, I_b beta_b + w x I_b w + sum [J_w beta_w + w_w x I_w w_w - tau0 + p x (M_w a_w - m_w g - F0)]
    = tau_body, with a_w, beta_w from the constraints (module docstring).  ``kinematics`` selects the wing
    kinematics family (None: the paper's); ``body_loads`` adds loads on the body itself (None: none).

    Returns
    -------
    a_b, beta_b : SX 3-vectors [mm/ms^2, rad/ms^2]
    wings : list of (WingState, WingLoads)
    """
    g = gravity_body(bs.R, P)
    A11, A12, A22, b1, b2 = _body_blocks(bs, P, g, body_loads)
    wings = []
    for ws in wing_states(bs, t, P, kinematics=kinematics):
        ld = load_model(ws, P, bs.R)
        a11, a12, a22, c1, c2 = _wing_blocks(ws, ld, P, g)
        A11, A12, A22, b1, b2 = A11 + a11, A12 + a12, A22 + a22, b1 + c1, b2 + c2
        wings.append((ws, ld))
    A = ca.vertcat(ca.horzcat(A11, A12), ca.horzcat(A12.T, A22))
    sol = ca.solve(A, ca.vertcat(b1, b2))
    return sol[0:3], sol[3:6], wings


LONGITUDINAL_ROWS = (0, 2, 4)
"""Rows (a_x, a_z, beta_y) of the 6-vector (a_b, beta_b) that are even under the mirror y -> -y."""


def body_accelerations_mirror(bs: BodyState, t, P: ParamView, load_model: LoadModel = no_loads, kinematics=None,
                              body_loads: BodyLoadModel | None = None):
    """:func:`body_accelerations` for a state symmetric about the body's x-z plane, evaluating one wing.

    On such a state (v_y = 0, w_x = w_z = 0, q a rotation about y) with the wings moving symmetrically, the left
    wing is the mirror image of the right: with S = diag(1, -1, 1) its polar vectors (position, velocity, force)
    are S times the right wing's, its axial vectors (angular velocity, torque) -S times, its tensors S T S.  Its
    contribution to the 6x6 system is therefore D A_R D and D b_R with D = diag(S, -S), and the sum
    A_R + D A_R D vanishes between the even rows (a_x, a_z, beta_y) and the odd ones; so do the odd rows of b.
    The system splits: the lateral accelerations are zero and the longitudinal ones solve the 3x3 system of the
    even rows, A_body + 2 A_R, b_body + 2 b_R.  Same equations as :func:`body_accelerations` (a test checks them
    equal to round-off), at about half the cost.  Not valid on asymmetric states.  ``kinematics`` and
    ``body_loads`` as in :func:`body_accelerations` (one family drives both wings alike, so the wings stay mirror
    images).  Loads on the body itself do not enter the matrix, so its even rows are the 3-D graph's whatever
    their symmetry; a lateral part of them (a tilted plate) is dropped here as the longitudinal restriction of
    the 3-D graph drops it.

    Returns a_b, beta_b (3-vectors, lateral components exactly 0) and [(WingState, WingLoads)] of the right wing.
    """
    g = gravity_body(bs.R, P)
    A11, A12, A22, b1, b2 = _body_blocks(bs, P, g, body_loads)
    (ws,) = wing_states(bs, t, P, sides=("right",), kinematics=kinematics)
    ld = load_model(ws, P, bs.R)
    a11, a12, a22, c1, c2 = _wing_blocks(ws, ld, P, g)
    A = ca.vertcat(ca.horzcat(A11 + 2 * a11, A12 + 2 * a12), ca.horzcat((A12 + 2 * a12).T, A22 + 2 * a22))
    b = ca.vertcat(b1 + 2 * c1, b2 + 2 * c2)
    rows = list(LONGITUDINAL_ROWS)
    x = ca.solve(A[rows, rows], b[rows])
    z = 0 * x[0]
    return ca.vertcat(x[0], z, x[1]), ca.vertcat(z, x[2], z), [(ws, ld)]


def wing_accelerations(ws: WingState, a_b, beta_b):
    """The wing's inertial accelerations from the body's by the joint constraints (2.5-2.6): (a_w, beta_w)."""
    return a_b + cross(beta_b, ws.p) + ws.kappa, beta_b + ws.eps


def joint_loads_from_accelerations(bs: BodyState, a_b, beta_b, wings, P: ParamView):
    """Joint force F_c and couple tau_c (from body on wing, body components) given the body accelerations."""
    g = gravity_body(bs.R, P)
    out = []
    for ws, ld in wings:
        I_w, M_w, J_w, gyro = _wing_terms(ws, P, ld)
        a_w, beta_w = wing_accelerations(ws, a_b, beta_b)
        F_c = M_w @ a_w - P.wing_mass * g - ld.force
        tau_c = J_w @ beta_w + gyro - ld.torque + cross(ws.motion.d, F_c)
        out.append((F_c, tau_c, a_w, beta_w))
    return out


def joint_system(bs: BodyState, t, P: ParamView, load_model: LoadModel = no_loads, kinematics=None,
                 body_loads: BodyLoadModel | None = None):
    """Assemble and solve the paper's full system A x = B (section 2.1), body components.

    Unknowns x = [a_b, beta_b, a_w^R, beta_w^R, F_c^R, tau_c^R, a_w^L, beta_w^L, F_c^L, tau_c^L] (30).
    Rows: body translation (2.1) and rotation (2.2, with r_b x F_c), per wing its translation (2.3), rotation
    about its COM (2.4, with r_w x F_c), the relative angular acceleration constraint (2.5 with the transport
    term) and the hinge match (2.6).

    Returns a dict with the system 'A' (30x30), 'B' (30), the solution 'a_b', 'beta_b' and per side 'a_w_<side>', 'beta_w_<side>', 'F_c_<side>', 'tau_c_<side>'.
    """
    g = gravity_body(bs.R, P)
    I_b = body_inertia(P)
    ws_list = wing_states(bs, t, P, kinematics=kinematics)
    n = 6 + 12 * len(ws_list)
    A = ca.SX.zeros(n, n)
    B = ca.SX.zeros(n, 1)
    E = ca.SX.eye(3)
    A[0:3, 0:3] = P.body_mass * E
    B[0:3] = P.body_mass * g
    A[3:6, 3:6] = I_b
    B[3:6] = -cross(bs.w, I_b @ bs.w)
    if body_loads is not None:
        F_body, tau_body = body_loads(bs, P)
        B[0:3] += F_body
        B[3:6] += tau_body
    for k, ws in enumerate(ws_list):
        o = 6 + 12 * k
        ia, ib, iF, it = o, o + 3, o + 6, o + 9
        ld = load_model(ws, P, bs.R)
        I_w, M_w, J_w, gyro = _wing_terms(ws, P, ld)
        r_b = ws.motion.hinge
        r_w = -ws.motion.d
        # body equations: + sum F_c, + sum (tau_c + r_b x F_c)
        A[0:3, iF:iF + 3] = E
        A[3:6, iF:iF + 3] = skew(r_b)
        A[3:6, it:it + 3] = E
        # wing translation: M_w a_w - F_c = m_w g + F0
        r = o
        A[r:r + 3, ia:ia + 3] = M_w
        A[r:r + 3, iF:iF + 3] = -E
        B[r:r + 3] = P.wing_mass * g + ld.force
        # wing rotation about its COM: J_w beta_w - tau_c - r_w x F_c = tau0 - w_w x I_w w_w
        r = o + 3
        A[r:r + 3, ib:ib + 3] = J_w
        A[r:r + 3, it:it + 3] = -E
        A[r:r + 3, iF:iF + 3] = -skew(r_w)
        B[r:r + 3] = ld.torque - gyro
        # relative angular acceleration: beta_w - beta_b = w x w_r + (w_r)'
        r = o + 6
        A[r:r + 3, ib:ib + 3] = E
        A[r:r + 3, 3:6] = -E
        B[r:r + 3] = ws.eps
        # hinge match: a_b + beta_b x r_b + w x (w x r_b) = a_w + beta_w x r_w + w_w x (w_w x r_w)
        r = o + 9
        A[r:r + 3, 0:3] = E
        A[r:r + 3, 3:6] = -skew(r_b)
        A[r:r + 3, ia:ia + 3] = -E
        A[r:r + 3, ib:ib + 3] = skew(r_w)
        B[r:r + 3] = cross(ws.w, cross(ws.w, r_w)) - cross(bs.w, cross(bs.w, r_b))
    return A, B


def unpack_joint_solution(x, sides: Sequence[str] = SIDES) -> dict:
    """Name the parts of the solution of :func:`joint_system`: 'a_b', 'beta_b' and per side 'a_w_<side>',
    'beta_w_<side>', 'F_c_<side>', 'tau_c_<side>'."""
    out = {"a_b": x[0:3], "beta_b": x[3:6]}
    for k, side in enumerate(sides):
        o = 6 + 12 * k
        out[f"a_w_{side}"] = x[o:o + 3]
        out[f"beta_w_{side}"] = x[o + 3:o + 6]
        out[f"F_c_{side}"] = x[o + 6:o + 9]
        out[f"tau_c_{side}"] = x[o + 9:o + 12]
    return out


def state_derivative(bs: BodyState, a_b, beta_b):
    """Body kinematics (eqs 2.7-2.10): d/dt of [r, v_B, q, w_B] given the inertial body accelerations.

    r' = R v (2.7, 2.11); v' = a_b - w x v (2.8); q' = q*(0, w)/2 + k (1 - |q|^2) q (2.9 with the norm
    stabilisation of :data:`QUAT_STABILISATION`); w' = beta_b (2.10).
    """
    r_dot = bs.R @ bs.v
    v_dot = a_b - cross(bs.w, bs.v)
    q_dot = 0.5 * quat_mul(bs.q, ca.vertcat(0, bs.w)) + QUAT_STABILISATION * (1 - ca.dot(bs.q, bs.q)) * bs.q
    return ca.vertcat(r_dot, v_dot, q_dot, beta_b)
