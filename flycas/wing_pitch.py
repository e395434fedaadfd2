"""Wing pitch as a degree of freedom: the torsional hinge, passive or driven (docs/MODEL.md, "Wing pitch as a degree
of freedom").

The structural option :class:`WingPitch` selects the joint about each wing's pitch axis:

``prescribed`` (default)
    psi(t) of the kinematics family, as in the paper (the model of :mod:`flycas.dynamics`, unchanged).
``passive``
    psi is a state of each wing; the hinge's couple about the pitch axis is a spring and a damper,
    Q = -k (psi - psi_0) - c psi_dot (parameters ``wing_pitch_stiffness_uNmm_rad``, ``wing_pitch_rest_deg``,
    ``wing_pitch_damping_uNmm_ms_rad``).
``driven``
    the same element between the wing and an actuator shaft whose angle follows the family's psi(t) = psi_ref(t)
    (series-elastic): Q = -k (psi - psi_ref) - c (psi_dot - psi_ref_dot).  As k -> infinity it is the prescribed
    joint.

Equations (body components, notation of :mod:`flycas.dynamics`).  With psi a state the wing accelerations are
affine in the body's and in psi_ddot::

    a_w    = a_b + beta_b x p + kappa_0 + psi_ddot (e_psi x d),      beta_w = beta_b + eps_0 + psi_ddot e_psi

(kappa_0, eps_0 the prescribed-motion terms evaluated at psi_ddot = 0; e_psi = d omega_r / d psi_dot the pitch axis:
s_hat for the right wing, -s_hat for the left).  The unknowns (a_b, beta_b, psi_ddot per wing) solve the body's
momentum equations (:func:`flycas.dynamics.body_accelerations`, unchanged in form) and per wing
``e_psi . tau_c = Q``: the pitch-axis component of the joint couple is the spring's.  The system is the symmetric
positive definite mass matrix of (body, psi_R, psi_L): 8x8 in 3-D, 4x4 for the longitudinal restriction (both
wings alike, :func:`body_pitch_accelerations_mirror`).  :func:`pitch_joint_system` is the paper's full system
extended by psi_ddot and the pitch row per wing (32x32), the cross-check.

The pitch-axis couple splits by origin, Q_psi = Q_inertial + Q_aero + Q_gravity (:func:`pitch_torques`); its power
Q_psi psi_dot is Bergou, Xu & Wang's (2007) rotational power.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import casadi as ca

from .errors import FlycasError
from .geometry import cross
from .kinematics import SIDES, wing_axes, wing_motion
from . import dynamics as dyn
from .params import ParamView

__all__ = [
    "JOINTS",
    "WingPitch",
    "wing_pitch_from",
    "PitchWing",
    "pitch_axis",
    "pitch_wing_states",
    "pitch_blocks",
    "solved_wing_state",
    "body_pitch_accelerations",
    "body_pitch_accelerations_mirror",
    "pitch_accelerations_given_body",
    "pitch_joint_system",
    "pitch_torques",
    "spring_energy",
    "pitch_reference",
]

JOINTS = ("prescribed", "passive", "driven")
"""The wing-pitch joint models (module docstring)."""


@dataclass(frozen=True)
class WingPitch:
    """The wing-pitch joint, a structural model option (:class:`flycas.model.ModelOptions` ``wing_pitch``).

    joint : 'prescribed' (psi(t) of the kinematics family; default), 'passive' (psi a state with a torsional spring
        of rest angle psi_0 and a damper) or 'driven' (the spring's rest angle follows the family's psi(t))
    """

    joint: str = "prescribed"

    def __post_init__(self) -> None:
        if self.joint not in JOINTS:
            raise FlycasError(f"wing_pitch joint = {self.joint!r}: expected one of {', '.join(JOINTS)}")

    @property
    def has_state(self) -> bool:
        """Whether psi (and psi_dot) are states of each wing."""
        return self.joint != "prescribed"


def wing_pitch_from(spec: Any) -> WingPitch:
    """A :class:`WingPitch` from itself, None (prescribed), a joint name, or a dict (as ``asdict`` writes it)."""
    if isinstance(spec, WingPitch):
        return spec
    if spec is None:
        return WingPitch()
    if isinstance(spec, str):
        return WingPitch(spec)
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"joint"}
        if unknown:
            raise FlycasError(f"wing_pitch: unknown key {sorted(unknown)[0]!r} (expected 'joint')")
        return WingPitch(**dict(spec))
    raise FlycasError(f"wing_pitch = {spec!r}: expected a WingPitch, a joint name ({', '.join(JOINTS)}) or a dict")


def pitch_axis(phi, theta, psi, side: str):
    """The pitch axis e_psi = d omega_r / d psi_dot of one wing (body components): the axis about which the chord
    turns when psi grows, 1/2 sum_i r_i x dr_i/dpsi over the columns of R = [s c n] (s_hat for the right wing,
    -s_hat for the left; docs/MODEL.md)."""
    q = ca.SX.sym("psi_axis")
    R = ca.horzcat(*wing_axes(phi, theta, q, side))
    e = 0.5 * sum((cross(R[:, i], ca.jacobian(R[:, i], q)) for i in range(3)), ca.SX.zeros(3))
    return ca.substitute(e, q, psi)


@dataclass(frozen=True)
class PitchWing:
    """One wing whose pitch is a state, at one instant (body components).

    state : the :class:`~flycas.dynamics.WingState` with psi, psi_dot from the state and psi_ddot = 0 (its kappa,
    eps are kappa_0, eps_0 of the module docstring)
    axis : the pitch axis e_psi;  u : e_psi x d, the coefficient of psi_ddot in a_w
    psi, psi_dot : the state [rad, rad/ms];  psi_ref, psi_ref_dot : the spring's rest angle and its rate
    couple : the hinge's pitch-axis couple on the wing, Q = -k (psi - psi_ref) - c (psi_dot - psi_ref_dot)
    """

    state: dyn.WingState
    axis: Any
    u: Any
    psi: Any
    psi_dot: Any
    psi_ref: Any
    psi_ref_dot: Any
    couple: Any


def _reference(joint: str, t, P: ParamView, angles):
    """(psi_ref, psi_ref_dot): the rest angle psi_0 (passive) or the family's psi(t) and its rate (driven)."""
    if joint == "passive":
        return P.wing_pitch_rest, 0 * t
    if joint == "driven":
        psi = angles(t, P)[2]
        return psi, ca.jacobian(psi, t)
    raise FlycasError(f"wing_pitch joint = {joint!r} has no pitch state")


def pitch_wing_states(bs: dyn.BodyState, t, P: ParamView, pitch_states: Sequence[tuple], joint: str,
                      kinematics=None, sides: Sequence[str] = SIDES) -> list[PitchWing]:
    """The wings' kinematic states with pitch states ``pitch_states = [(psi, psi_dot) per side]`` (SX symbols).

    The kinematics family gives phi(t), theta(t) (and psi_ref(t) for the driven joint); the wing's rates are total
    derivatives along the pitch state (:func:`flycas.kinematics.wing_motion` with ``pitch``), evaluated at
    psi_ddot = 0 (the psi_ddot terms are ``axis`` and ``u``).
    """
    from .kinematics import wing_angles

    angles = wing_angles if kinematics is None else kinematics.angles
    if len(pitch_states) != len(sides):
        raise FlycasError(f"{len(pitch_states)} pitch states for {len(sides)} wings")
    psi_ref, psi_ref_dot = _reference(joint, t, P, angles)
    out = []
    for side, (psi, psi_dot) in zip(sides, pitch_states):
        dd = ca.SX.sym("psi_ddot")
        m = wing_motion(t, P, side, angles, pitch=(psi, psi_dot, dd))
        # the psi_ddot terms are kept apart (axis, u): the motion at psi_ddot = 0
        m = dataclasses.replace(m, omega_r_dot=ca.substitute(m.omega_r_dot, dd, 0),
                                d_ddot=ca.substitute(m.d_ddot, dd, 0))
        p = m.hinge + m.d
        v = bs.v + cross(bs.w, p) + m.d_dot
        w = bs.w + m.omega_r
        kappa = cross(bs.w, cross(bs.w, p)) + 2 * cross(bs.w, m.d_dot) + m.d_ddot
        eps = cross(bs.w, m.omega_r) + m.omega_r_dot
        e = pitch_axis(m.phi, m.theta, psi, side)
        Q = -P.wing_pitch_stiffness * (psi - psi_ref) - P.wing_pitch_damping * (psi_dot - psi_ref_dot)
        out.append(PitchWing(dyn.WingState(m, p, v, w, kappa, eps), e, cross(e, m.d), psi, psi_dot, psi_ref,
                             psi_ref_dot, Q))
    return out


def pitch_blocks(pw: PitchWing, ld: dyn.WingLoads, P: ParamView, g):
    """One wing's pitch column and row: (C1, C2, D, q) with the psi_ddot column (C1, C2) of the body rows (linear,
    angular), the diagonal entry D and the right-hand side q of the pitch row ``e_psi . tau_c = Q``::

        C1 = M_w u,   C2 = J_w e + p x M_w u,   D = e . J_w e + u . M_w u,
        q  = Q - e . [J_w eps_0 + w_w x I_w w_w - tau_0 + d x (M_w kappa_0 - m_w g - F_0)]

    (the pitch row's coefficients of a_b and beta_b are C1 and C2: the system is symmetric)."""
    ws = pw.state
    I_w, M_w, J_w, gyro = dyn.wing_terms(ws, P, ld)
    e, u = pw.axis, pw.u
    Mu = M_w @ u
    C1 = Mu
    C2 = J_w @ e + cross(ws.p, Mu)
    D = ca.dot(e, J_w @ e) + ca.dot(u, Mu)
    F_c0 = M_w @ ws.kappa - P.wing_mass * g - ld.force
    q = pw.couple - ca.dot(e, J_w @ ws.eps + gyro - ld.torque + cross(ws.motion.d, F_c0))
    return C1, C2, D, q


def solved_wing_state(pw: PitchWing, psi_ddot) -> dyn.WingState:
    """The wing's :class:`~flycas.dynamics.WingState` with psi_ddot put in (kappa, eps, and the motion's
    omega_r_dot, d_ddot): every function of :mod:`flycas.dynamics` then applies unchanged (joint loads, powers)."""
    ws = pw.state
    m = dataclasses.replace(ws.motion, omega_r_dot=ws.motion.omega_r_dot + psi_ddot * pw.axis,
                            d_ddot=ws.motion.d_ddot + psi_ddot * pw.u)
    return dataclasses.replace(ws, motion=m, kappa=ws.kappa + psi_ddot * pw.u, eps=ws.eps + psi_ddot * pw.axis)


def body_pitch_accelerations(bs: dyn.BodyState, pws: Sequence[PitchWing], P: ParamView,
                             load_model: dyn.LoadModel = dyn.no_loads, body_loads: dyn.BodyLoadModel | None = None):
    """Inertial body accelerations and the wings' pitch accelerations: the (6 + n_wings) system (module docstring).

    Returns a_b, beta_b (SX 3-vectors), psi_ddot (list per wing [rad/ms^2]) and [(WingState, WingLoads)] with the
    solved psi_ddot in the wing states (:func:`solved_wing_state`).
    """
    g = dyn.gravity_body(bs.R, P)
    A11, A12, A22, b1, b2 = dyn.body_blocks(bs, P, g, body_loads)
    cols, diag, rhs, lds = [], [], [], []
    for pw in pws:
        ld = load_model(pw.state, P, bs.R)
        a11, a12, a22, c1, c2 = dyn.wing_blocks(pw.state, ld, P, g)
        A11, A12, A22, b1, b2 = A11 + a11, A12 + a12, A22 + a22, b1 + c1, b2 + c2
        C1, C2, D, q = pitch_blocks(pw, ld, P, g)
        cols.append(ca.vertcat(C1, C2))
        diag.append(D)
        rhs.append(q)
        lds.append(ld)
    n = len(pws)
    C = ca.horzcat(*cols)
    # the pitch rows' coefficients of (a_b, beta_b) are the columns' transpose (pitch_blocks): A is symmetric
    A = ca.vertcat(ca.horzcat(A11, A12, C[0:3, :]), ca.horzcat(A12.T, A22, C[3:6, :]),
                   ca.horzcat(C.T, ca.diag(ca.vertcat(*diag))))
    sol = ca.solve(A, ca.vertcat(b1, b2, *rhs))
    dd = [sol[6 + k] for k in range(n)]
    wings = [(solved_wing_state(pw, d), ld) for pw, d, ld in zip(pws, dd, lds)]
    return sol[0:3], sol[3:6], dd, wings


def body_pitch_accelerations_mirror(bs: dyn.BodyState, pw: PitchWing, P: ParamView,
                                    load_model: dyn.LoadModel = dyn.no_loads,
                                    body_loads: dyn.BodyLoadModel | None = None):
    """:func:`body_pitch_accelerations` on a state symmetric about the x-z plane with both wings at the same pitch
    state, evaluating the right wing only (``pw``).

    The left wing is the mirror image of the right (its e_psi = -S s_hat makes the mirror image of the pitching
    right wing the left wing pitching alike, docs/MODEL.md), so psi_ddot_L = psi_ddot_R and its contribution to
    the body rows is D (A_R, b_R, C_R) as in :func:`flycas.dynamics.body_accelerations_mirror`.  The even rows
    (a_x, a_z, beta_y) with twice the right wing's part, and the right wing's pitch row, make a 4x4 system.

    Returns a_b, beta_b (lateral components exactly 0), psi_ddot and [(WingState, WingLoads)] of the right wing.
    """
    g = dyn.gravity_body(bs.R, P)
    A11, A12, A22, b1, b2 = dyn.body_blocks(bs, P, g, body_loads)
    ld = load_model(pw.state, P, bs.R)
    a11, a12, a22, c1, c2 = dyn.wing_blocks(pw.state, ld, P, g)
    C1, C2, D, q = pitch_blocks(pw, ld, P, g)
    A = ca.vertcat(ca.horzcat(A11 + 2 * a11, A12 + 2 * a12), ca.horzcat((A12 + 2 * a12).T, A22 + 2 * a22))
    b = ca.vertcat(b1 + 2 * c1, b2 + 2 * c2)
    C = ca.vertcat(C1, C2)
    rows = list(dyn.LONGITUDINAL_ROWS)
    M = ca.vertcat(ca.horzcat(A[rows, rows], 2 * C[rows]), ca.horzcat(C[rows].T, D))
    x = ca.solve(M, ca.vertcat(b[rows], q))
    z = 0 * x[0]
    return (ca.vertcat(x[0], z, x[1]), ca.vertcat(z, x[2], z), x[3],
            [(solved_wing_state(pw, x[3]), ld)])


def pitch_accelerations_given_body(bs: dyn.BodyState, pws: Sequence[PitchWing], P: ParamView, a_b, beta_b,
                                   load_model: dyn.LoadModel = dyn.no_loads):
    """The wings' pitch accelerations when the body's accelerations are given (a tethered body: a_b = beta_b = 0):
    each wing's pitch row alone, D psi_ddot = q - C1 . a_b - C2 . beta_b.

    Returns psi_ddot (list per wing) and [(WingState, WingLoads)] with it put in."""
    g = dyn.gravity_body(bs.R, P)
    out, wings = [], []
    for pw in pws:
        ld = load_model(pw.state, P, bs.R)
        C1, C2, D, q = pitch_blocks(pw, ld, P, g)
        dd = (q - ca.dot(C1, a_b) - ca.dot(C2, beta_b)) / D
        out.append(dd)
        wings.append((solved_wing_state(pw, dd), ld))
    return out, wings


def pitch_joint_system(bs: dyn.BodyState, t, pws: Sequence[PitchWing], P: ParamView,
                       load_model: dyn.LoadModel = dyn.no_loads, body_loads: dyn.BodyLoadModel | None = None):
    """The paper's full system A x = B (:func:`flycas.dynamics.joint_system`) with the pitch states: one more
    unknown psi_ddot and one more row ``e_psi . tau_c = Q`` per wing (32x32 for two wings).

    Unknowns x = [the 30 of :func:`flycas.dynamics.joint_system`, psi_ddot_R, psi_ddot_L]; the relative
    angular-acceleration rows become beta_w - beta_b - psi_ddot e_psi = eps_0.  Returns (A, B).
    """
    A30, B30 = dyn.joint_system(bs, t, P, load_model, body_loads=body_loads, wings=[pw.state for pw in pws])
    n0, n = A30.size1(), A30.size1() + len(pws)
    A = ca.SX.zeros(n, n)
    B = ca.SX.zeros(n, 1)
    A[0:n0, 0:n0] = A30
    B[0:n0] = B30
    for k, pw in enumerate(pws):
        o = 6 + 12 * k
        A[o + 6:o + 9, n0 + k] = -pw.axis
        A[n0 + k, o + 9:o + 12] = pw.axis.T
        B[n0 + k] = pw.couple
    return A, B


def pitch_torques(ws: dyn.WingState, ld: dyn.WingLoads, axis, P: ParamView, g, a_w, beta_w,
                  added_mass_loads=None) -> dict:
    """The pitch-axis couple the hinge exerts on a wing, split by origin (docs/MODEL.md, "The pitch-axis loads").

    Q_inertial = e . [I_w beta_w + w_w x I_w w_w + d x m_w a_w], Q_aero = -e . [tau_a + d x F_a] (lift, drag and
    added mass: F_a = F_0 - M_add a_w, tau_a = tau_0 - J_add beta_w), Q_gravity = -e . [d x m_w g];
    Q_hinge = their sum = e . tau_c.  ``added_mass_loads = (F0, tau0, M_add, J_add)`` of the added mass alone
    (:func:`flycas.aero.added_mass_loads`) gives the added-mass part Q_added_mass of Q_aero (else 0).
    Returns {name: SX scalar} [mg mm^2/ms^2]."""
    d = ws.motion.d
    I_w = dyn.wing_inertia_body(P, ws.motion)
    F_a = ld.force - ld.added_mass @ a_w
    tau_a = ld.torque - ld.added_inertia @ beta_w
    out = {
        "Q_inertial": ca.dot(axis, I_w @ beta_w + cross(ws.w, I_w @ ws.w) + cross(d, P.wing_mass * a_w)),
        "Q_aero": -ca.dot(axis, tau_a + cross(d, F_a)),
        "Q_gravity": -ca.dot(axis, cross(d, P.wing_mass * g)),
    }
    out["Q_hinge"] = out["Q_inertial"] + out["Q_aero"] + out["Q_gravity"]
    if added_mass_loads is None:
        out["Q_added_mass"] = 0 * out["Q_aero"]
    else:
        F0, tau0, M_add, J_add = added_mass_loads
        out["Q_added_mass"] = -ca.dot(axis, tau0 - J_add @ beta_w + cross(d, F0 - M_add @ a_w))
    return out


def spring_energy(pw: PitchWing, P: ParamView):
    """V_s = k (psi - psi_ref)^2 / 2 of one wing's hinge spring [mg mm^2/ms^2 = uJ]."""
    return 0.5 * P.wing_pitch_stiffness * (pw.psi - pw.psi_ref) ** 2


def pitch_reference(params, options, t: float = 0.0) -> tuple[float, float]:
    """(psi_ref, psi_ref_dot) at time t [rad, rad/ms] of a parameter set (:class:`~flycas.params.FlyParams`) and
    model options with a pitch state: the rest angle psi_0 (passive) or the family's psi(t) and its rate (driven)
    -- where the spring is relaxed."""
    joint = options.wing_pitch.joint
    if joint == "passive":
        return params.morphology.wing_pitch_rest, 0.0
    if joint != "driven":
        raise FlycasError("the wing pitch is prescribed in this model; choose ModelOptions(wing_pitch='passive') "
                          "or 'driven' (problem files: [wing_pitch] joint = ...)")
    ts = ca.SX.sym("t")
    psi = options.kinematics.angles(ts, ParamView(ca.DM(params.to_vector())))[2]
    a, b = ca.Function("psi_ref", [ts], [psi, ca.jacobian(psi, ts)])(t)
    return float(a), float(b)
