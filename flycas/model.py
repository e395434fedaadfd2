"""The exported model: CasADi Functions of (state, t, p), built once per model structure.

:class:`FlyModel` holds the symbolic right-hand sides of the 3-D 13-state model and of the longitudinal
6-state model (the 3-D graph restricted to symmetric flight by substitution), the joint loads from the paper's
full linear system, the energy and the momenta.  Model *parameters* are inputs (the vector ``p`` of
:mod:`flycas.params`), so changing h or the stroke amplitude never rebuilds anything; only structural options
(:class:`ModelOptions`) select a different graph.

State layouts: :mod:`flycas.states` (3-D 13 states, longitudinal 6 states; the repackings between them).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .errors import FlycasError
from . import dynamics as dyn
from .aero import DEFAULT_N_SPAN, DEFAULT_SPAN_RULE, SPAN_RULES
from .body_aero import BodyAero, body_aero_from, make_body_load_model
from .coefficients import WangCoefficients, coefficients_from
from .kinematics_families import PaperKinematics, check_compatible, kinematics_from
from .geometry import cross, rot_y
from .params import PARAM_NAMES, FlyParams, ParamView
from .states import LONG_STATE_NAMES, STATE_NAMES, full_to_long, long_to_full, rest_state
from . import wing_pitch as wp
from .wing_pitch import WingPitch, wing_pitch_from

__all__ = ["ModelOptions", "FlyModel", "STATE_NAMES", "LONG_STATE_NAMES", "long_to_full", "full_to_long", "rest_state",
           "PITCH_TORQUE_NAMES", "PITCH_POWER_NAMES"]

PITCH_TORQUE_NAMES = ("Q_hinge", "Q_inertial", "Q_aero", "Q_added_mass", "Q_gravity", "psi", "psi_dot", "psi_ref",
                      "psi_ref_dot")
"""Outputs of ``FlyModel.pitch_torques`` (each a 2-vector: right, left wing): the hinge's pitch-axis couple on the
wing and its parts by origin [mg mm^2/ms^2 = uN m] (:func:`flycas.wing_pitch.pitch_torques`; Q_added_mass is part
of Q_aero), the pitch state [rad, rad/ms] and the spring's reference angle and rate (= psi, psi_dot for the
prescribed joint)."""

PITCH_POWER_NAMES = ("P_pitch", "P_pitch_inertial", "P_pitch_aero", "P_pitch_added_mass", "P_pitch_gravity",
                     "P_stroke", "P_actuator", "P_damping", "P_spring")
"""Outputs of ``FlyModel.pitch_power`` (both wings summed) [mW]: the pitch-axis power Q_hinge psi_dot and its parts
by origin; the stroke and deviation actuators' power (the joint power minus the pitch-axis power); the pitch
actuator's (Q psi_ref_dot for the driven joint, 0 for the passive one, the pitch-axis power for the prescribed
joint); the damper's dissipation c (psi_dot - psi_ref_dot)^2; the rate of the springs' energy.  Per wing
P_actuator = P_pitch + P_spring + P_damping (docs/MODEL.md, "Energy and power")."""


@dataclass(frozen=True)
class ModelOptions:
    """Structural options of the model graph (everything else is a parameter input).

    aero : include quasi-steady lift and drag on the wings (section 2.1.1)
    added_mass : include the added-mass loads (eqs 2.12-2.16); only with ``aero``
    n_span : number of span quadrature points per wing (default :data:`flycas.aero.DEFAULT_N_SPAN`)
    speed_eps : regularisation speed [m/s] in |u| -> sqrt(u.u + eps^2) (see :mod:`flycas.aero`)
    span_rule : span quadrature, 'split' (at the slowest element; default) or 'midpoint' (:mod:`flycas.aero`)
    kinematics : wing-kinematics family (:mod:`flycas.kinematics_families`; default the paper's eqs 2.17-2.19)
    coefficients : translational force-coefficient model (:mod:`flycas.coefficients`; default Wang's)
    body : body aerodynamics (:mod:`flycas.body_aero`; default none, as in the paper)
    wing_pitch : the wing-pitch joint (:class:`flycas.wing_pitch.WingPitch`: 'prescribed', the default and the
    paper's, 'passive' or 'driven'); with a pitch state the model's states grow by (psi, psi_dot) per wing
    (:mod:`flycas.states`)

    ``kinematics``, ``coefficients``, ``body`` and ``wing_pitch`` also accept the dicts ``dataclasses.asdict``
    writes (and names such as ``'dickinson'``), so ``ModelOptions(**asdict(options))`` round-trips through JSON.
    """

    aero: bool = True
    added_mass: bool = True
    n_span: int = DEFAULT_N_SPAN
    speed_eps: float = 1e-6
    span_rule: str = DEFAULT_SPAN_RULE
    kinematics: Any = field(default_factory=PaperKinematics)
    coefficients: Any = field(default_factory=WangCoefficients)
    body: Any = field(default_factory=BodyAero)
    wing_pitch: Any = field(default_factory=WingPitch)

    def __post_init__(self) -> None:
        if self.span_rule not in SPAN_RULES:
            raise FlycasError(f"span_rule = {self.span_rule!r}: expected one of {SPAN_RULES}")
        split = self.span_rule == "split"
        if (not isinstance(self.n_span, (int, np.integer)) or isinstance(self.n_span, bool) or self.n_span < 1
                or (split and (self.n_span < 2 or self.n_span % 2))):
            raise FlycasError(f"n_span = {self.n_span!r}: expected an integer >= 1 (even and >= 2 for span_rule "
                              f"'split')")
        if not (np.isfinite(self.speed_eps) and self.speed_eps > 0):
            raise FlycasError(f"speed_eps = {self.speed_eps!r}: expected a positive number (m/s)")
        object.__setattr__(self, "kinematics", kinematics_from(self.kinematics))
        object.__setattr__(self, "coefficients", coefficients_from(self.coefficients))
        object.__setattr__(self, "body", body_aero_from(self.body))
        object.__setattr__(self, "wing_pitch", wing_pitch_from(self.wing_pitch))

    @property
    def pitch_state(self) -> bool:
        """Whether the wing pitch is a state (joint 'passive' or 'driven'; :mod:`flycas.wing_pitch`)."""
        return self.wing_pitch.has_state

    def check_params(self, params, where: str = "") -> None:
        """Raise FlycasError unless ``params`` fits this structure (waveform coefficients of the family)."""
        check_compatible(self.kinematics, params, where)


def _load_model(opts: ModelOptions):
    if not opts.aero:
        return dyn.no_loads
    from .aero import make_load_model

    return make_load_model(n_span=opts.n_span, speed_eps=opts.speed_eps, added_mass=opts.added_mass,
                           coefficients=opts.coefficients, span_rule=opts.span_rule)


class FlyModel:
    """The symbolic fly, exported as CasADi Functions with the parameter vector as an input.

    Use :meth:`FlyModel.build` (memoised on the structural :class:`ModelOptions`) rather than the constructor.
    The attributes below are all ``casadi.Function``.

    Attributes
    ----------
    rhs(x[13], t, p) -> dx[13]
        The 3-D right-hand side (eqs 2.1-2.11 via the 6x6 body system).
    rhs_long(y[6], t, p) -> dy[6]
        The longitudinal right-hand side: the 3-D equations on the symmetric state, with the left wing's loads the
        mirror image of the right's (one wing evaluated; :func:`flycas.dynamics.body_accelerations_mirror`).
    rhs_long_3d(y[6], t, p) -> dy[6]
        The same from the full 3-D graph (both wings, 6x6 system) evaluated on the symmetric state; equal to
        ``rhs_long`` to round-off (tested).
    accelerations(x, t, p) -> (a_b, beta_b)
        Inertial body accelerations, body components.
    joint_loads(x, t, p) -> (a_b, beta_b, F_c_right, tau_c_right, F_c_left, tau_c_left)
        From the paper's full 30x30 system A x = B; loads act from body on wing, body components.
    joint_system(x, t, p) -> (A, B)
        The paper's linear system A x = B itself (30x30 and 30), unknowns ordered as in
        :func:`flycas.dynamics.joint_system`.
    joint_loads_eliminated(x, t, p) -> (F_c_right, tau_c_right, F_c_left, tau_c_left)
        The same joint loads from the 6x6 elimination (the fast path's own joint loads; an SX graph).
    joint_power(x, t, p) -> P
        Power delivered by the joints, sum tau_c . w_r (the hinge forces do no net work) [mg mm^2/ms^3 = 1e-3 W],
        from the full 30x30 system; ``power`` is the same from the 6x6 elimination (an SX graph).
    energy(x, t, p) -> (kinetic, potential)
        Rigid-body kinetic energy of body + wings and gravitational potential energy.
    momenta(x, t, p) -> (P_lab, L_lab)
        Total linear momentum and angular momentum about the lab origin, lab components.
    body_loads(x, t, p, a_b, beta_b) -> (F_aero, tau_aero, F_inertial, tau_inertial, F_wing_weight, ...)
        The eight outputs (F_aero, tau_aero, F_inertial, tau_inertial, F_wing_weight, tau_wing_weight, F_joint,
        tau_joint): what the two wings exert on the body through the joints, split by origin, for given body
        accelerations:
        the aerodynamic loads on the wings (incl. added mass), the wings' inertial reaction (-m_w a_w, and
        -I_w beta_w - w_w x I_w w_w), their weight; F_joint (= -sum F_c) is the sum.  Body components, torques
        about the body COM.  ``body_loads_free(x, t, p)`` is the same with the free-flight accelerations.
    body_aero_loads(x, t, p) -> (F, tau)
        Aerodynamic loads on the body itself (:mod:`flycas.body_aero`; zero unless ``options.body`` enables them),
        body components, torque about the body COM.
    wing_angles(t, p) -> (phi, theta, psi)
        The wing angles of the kinematics family [rad].
    power_split(x, t, p) -> (P_joint, P_aero, P_inertial, P_gravity, P_body_aero)
        Free-flight power balance [mW]: the joints' power sum tau_c . w_r; the power the wings deliver to the air,
        -sum (F_a . v_w + tau_a . w_w) with F_a, tau_a the aerodynamic loads incl. added mass; the rate of change
        of the kinetic energy of body and wings; that of the potential energy; and the power the body delivers to
        the air.  By the work-energy theorem P_joint = P_inertial + P_gravity + P_aero + P_body_aero (the hinge
        forces do no net work), which the tests check.
    pitch_torques(x, t, p) -> (Q_hinge, Q_inertial, Q_aero, Q_added_mass, Q_gravity, psi, psi_dot, psi_ref, ...)
        The hinges' couples about the wings' pitch axes and their parts by origin (:data:`PITCH_TORQUE_NAMES`, each
        a 2-vector: right, left), free flight.  ``pitch_power(x, t, p)`` (:data:`PITCH_POWER_NAMES`) the powers
        about the pitch axes and the stroke actuators', ``spring_energy(x, t, p)`` the hinge springs' energy [uJ].
        For the prescribed joint they are built when first used.

    With the wing pitch a state (``options.wing_pitch`` 'passive' or 'driven'; :mod:`flycas.wing_pitch`) the same
    attributes take x[17] = (the 13 states, psi_R, psi_dot_R, psi_L, psi_dot_L) and y[8] = (the 6, psi, psi_dot)
    (``nx``, ``ny``: 13 and 6, or 17 and 8); ``accelerations`` has a third output psi_ddot (right, left),
    ``joint_loads`` (from the full 32x32 system) too, ``body_loads`` solves the pitch rows for the given body
    accelerations, and ``pitch_rhs_tethered(x, t, p)`` is d/dt of the pitch states on a body whose accelerations are
    zero (the tethered wing), at the body state in x.
    """

    def __init__(self, options: ModelOptions = ModelOptions()):
        self.options = options
        self.n_p = len(PARAM_NAMES) + len(options.kinematics.coefficient_names())  # SPECS + the family's own
        self.nx, self.ny = 13, 6
        if options.pitch_state:
            # psi a state of each wing: the same attributes on 17 (3-D) and 8 (longitudinal) states
            self._build_pitch(_load_model(options), make_body_load_model(options.body, options.speed_eps))
            return
        x = ca.SX.sym("x", 13)
        t = ca.SX.sym("t")
        p = ca.SX.sym("p", self.n_p)
        P = ParamView(p)
        loads = _load_model(options)
        family = options.kinematics
        body = make_body_load_model(options.body, options.speed_eps)
        bs = dyn.split_state(x)

        a_b, beta_b, wings = dyn.body_accelerations(bs, t, P, loads, kinematics=family, body_loads=body)
        dx = dyn.state_derivative(bs, a_b, beta_b)
        xin = ["x", "t", "p"]
        # Common-subexpression elimination: AD of the kinematics and the two mirror-image wings build many
        # identical subgraphs; ca.cse merges them (the 3-D RHS shrinks by about a third).
        self.rhs = ca.Function("flycas_rhs", [x, t, p], ca.cse([dx]), xin, ["dx"])
        self.accelerations = ca.Function("flycas_accelerations", [x, t, p], ca.cse([a_b, beta_b]),
                                         xin, ["a_b", "beta_b"])

        A_js, B_js = dyn.joint_system(bs, t, P, loads, kinematics=family, body_loads=body)
        ws_list = [w for w, _ in wings]
        w_r = ca.horzcat(*[w.motion.omega_r for w in ws_list])
        self.joint_system = ca.Function("flycas_joint_system", [x, t, p], [A_js, B_js], xin, ["A", "B"])
        # Solved as MX with LAPACK's pivoted LU (backward stable), not by SX symbolic QR.
        xm, tm, pm = ca.MX.sym("x", 13), ca.MX.sym("t"), ca.MX.sym("p", self.n_p)
        Am, Bm = self.joint_system(xm, tm, pm)
        js = dyn.unpack_joint_solution(ca.solve(Am, Bm, "lapacklu"))
        names = ["a_b", "beta_b", "F_c_right", "tau_c_right", "F_c_left", "tau_c_left"]
        self.joint_loads = ca.Function("flycas_joint_loads", [xm, tm, pm], [js[k] for k in names], xin, names)
        w_rm = ca.Function("w_r", [x, t, p], [w_r])(xm, tm, pm)
        power = sum(ca.dot(js[f"tau_c_{w.motion.side}"], w_rm[:, k]) for k, w in enumerate(ws_list))
        self.joint_power = ca.Function("flycas_joint_power", [xm, tm, pm], [power], xin, ["P"])
        self._export_loads(x, t, p, P, bs, a_b, beta_b, wings, body, "")

        # Loads on the body, split by origin, for given body accelerations (free flight: from `accelerations`;
        # tethered: zero).  Body components; torques about the body COM.
        a_in, b_in = ca.SX.sym("a_b", 3), ca.SX.sym("beta_b", 3)
        loads_out = self._body_loads(bs, t, P, loads, a_in, b_in, family)
        names = list(loads_out)
        self.body_loads = ca.Function("flycas_body_loads", [x, t, p, a_in, b_in], list(loads_out.values()),
                                      xin + ["a_b", "beta_b"], names)
        ab_, bb_ = self.accelerations(x, t, p)
        self.body_loads_free = ca.Function("flycas_body_loads_free", [x, t, p],
                                           self.body_loads(x, t, p, ab_, bb_), xin, names)

        # Longitudinal model: the same equations on the symmetric state, with the left wing's loads taken as the
        # mirror image of the right's (dynamics.body_accelerations_mirror): one wing evaluated, a 3x3 solve.
        y = ca.SX.sym("y", 6)
        bs_y = dyn.split_state(long_to_full(y))
        ab_f, bb_f, _ = dyn.body_accelerations_mirror(bs_y, t, P, loads, kinematics=family, body_loads=body)
        th = y[2]
        a_lab = rot_y(th) @ ab_f
        dy = ca.vertcat(y[3], y[4], y[5], a_lab[0], a_lab[2], bb_f[1])
        self.rhs_long = ca.Function("flycas_rhs_long", [y, t, p], ca.cse([dy]),
                                    ["y", "t", "p"], ["dy"])
        # the same restricted from the full 3-D graph (both wings, 6x6 system): the reference the mirror form is
        # tested against
        ab_3, bb_3 = self.accelerations(long_to_full(y), t, p)
        a_lab3 = rot_y(th) @ ab_3
        self.rhs_long_3d = ca.Function("flycas_rhs_long_3d", [y, t, p],
                                       [ca.vertcat(y[3], y[4], y[5], a_lab3[0], a_lab3[2], bb_3[1])],
                                       ["y", "t", "p"], ["dy"])

    def _export_loads(self, x, t, p, P, bs, a_b, beta_b, wings, body, suffix: str) -> None:
        """power, joint_loads_eliminated, body_aero_loads, power_split, wing_angles, energy and momenta (class
        docstring) from the free-flight accelerations and the wings [(WingState, WingLoads)] of either joint."""
        xin = ["x", "t", "p"]
        # the power from the 6x6 elimination, as an SX graph (cheap, differentiable, code-generatable)
        jl = dyn.joint_loads_from_accelerations(bs, a_b, beta_b, wings, P)
        power_sx = sum(ca.dot(tau_c, ws.motion.omega_r) for (_, tau_c, _, _), (ws, _) in zip(jl, wings))
        self.power = ca.Function(f"flycas_power{suffix}", [x, t, p], ca.cse([power_sx]), xin, ["P"])
        jl_names = [f"{q}_{ws.motion.side}" for ws, _ in wings for q in ("F_c", "tau_c")]
        self.joint_loads_eliminated = ca.Function(f"flycas_joint_loads_6x6{suffix}", [x, t, p],
                                                  ca.cse([v for F_c, tau_c, _, _ in jl for v in (F_c, tau_c)]),
                                                  xin, jl_names)
        F_body, tau_body = body(bs, P) if body is not None else (ca.SX.zeros(3), ca.SX.zeros(3))
        self.body_aero_loads = ca.Function(f"flycas_body_aero_loads{suffix}", [x, t, p], [F_body, tau_body], xin,
                                           ["F", "tau"])
        split = self._power_split(bs, a_b, beta_b, wings, P, F_body, tau_body)
        self.power_split = ca.Function(f"flycas_power_split{suffix}", [x, t, p], ca.cse([power_sx] + split), xin,
                                       ["P_joint", "P_aero", "P_inertial", "P_gravity", "P_body_aero"])
        self.wing_angles = ca.Function("flycas_wing_angles", [t, p], list(self.options.kinematics.angles(t, P)),
                                       ["t", "p"], ["phi", "theta", "psi"])
        kin, pot, P_lab, L_lab = self._energy_momenta(bs, [ws for ws, _ in wings], P)
        self.energy = ca.Function(f"flycas_energy{suffix}", [x, t, p], [kin, pot], xin, ["kinetic", "potential"])
        self.momenta = ca.Function(f"flycas_momenta{suffix}", [x, t, p], [P_lab, L_lab], xin, ["P_lab", "L_lab"])

    def _build_pitch(self, loads, body) -> None:
        """The attributes of the class docstring for a joint with pitch states (docs/MODEL.md, "Wing pitch as a degree
        of freedom"): x[17] = (13 body states, psi_R, psi_dot_R, psi_L, psi_dot_L), y[8] = (6, psi, psi_dot)."""
        options = self.options
        joint, family = options.wing_pitch.joint, options.kinematics
        self.nx, self.ny = 17, 8
        x, t, p = ca.SX.sym("x", 17), ca.SX.sym("t"), ca.SX.sym("p", self.n_p)
        P = ParamView(p)
        xin = ["x", "t", "p"]
        bs = dyn.split_state(x)
        pws = wp.pitch_wing_states(bs, t, P, [(x[13], x[14]), (x[15], x[16])], joint, family)
        a_b, beta_b, dd, wings = wp.body_pitch_accelerations(bs, pws, P, loads, body)
        dx = ca.vertcat(dyn.state_derivative(bs, a_b, beta_b), x[14], dd[0], x[16], dd[1])
        self.rhs = ca.Function("flycas_rhs_pitch", [x, t, p], ca.cse([dx]), xin, ["dx"])
        self.accelerations = ca.Function("flycas_accelerations_pitch", [x, t, p],
                                         ca.cse([a_b, beta_b, ca.vertcat(*dd)]), xin, ["a_b", "beta_b", "psi_ddot"])

        # the full system extended by psi_ddot (32x32), solved by LAPACK's pivoted LU as for the rigid joints
        A_js, B_js = wp.pitch_joint_system(bs, t, pws, P, loads, body)
        self.joint_system = ca.Function("flycas_joint_system_pitch", [x, t, p], [A_js, B_js], xin, ["A", "B"])
        xm, tm, pm = ca.MX.sym("x", 17), ca.MX.sym("t"), ca.MX.sym("p", self.n_p)
        Am, Bm = self.joint_system(xm, tm, pm)
        sol = ca.solve(Am, Bm, "lapacklu")
        js = dyn.unpack_joint_solution(sol)
        names = ["a_b", "beta_b", "F_c_right", "tau_c_right", "F_c_left", "tau_c_left"]
        self.joint_loads = ca.Function("flycas_joint_loads_pitch", [xm, tm, pm],
                                       [js[k] for k in names] + [sol[30:32]], xin, names + ["psi_ddot"])
        w_r = ca.horzcat(*[ws.motion.omega_r for ws, _ in wings])
        w_rm = ca.Function("w_r", [x, t, p], [w_r])(xm, tm, pm)
        power = sum(ca.dot(js[f"tau_c_{side}"], w_rm[:, k]) for k, side in enumerate(("right", "left")))
        self.joint_power = ca.Function("flycas_joint_power_pitch", [xm, tm, pm], [power], xin, ["P"])
        self._export_loads(x, t, p, P, bs, a_b, beta_b, wings, body, "_pitch")

        # loads on the body for given body accelerations: psi_ddot then follows from the pitch rows alone
        a_in, b_in = ca.SX.sym("a_b", 3), ca.SX.sym("beta_b", 3)
        dd_given, wings_given = wp.pitch_accelerations_given_body(bs, pws, P, a_in, b_in, loads)
        loads_out = self._body_loads(bs, t, P, loads, a_in, b_in, wings=wings_given)
        names = list(loads_out)
        self.body_loads = ca.Function("flycas_body_loads_pitch", [x, t, p, a_in, b_in], list(loads_out.values()),
                                      xin + ["a_b", "beta_b"], names)
        ab_, bb_, _ = self.accelerations(x, t, p)
        self.body_loads_free = ca.Function("flycas_body_loads_free_pitch", [x, t, p],
                                           self.body_loads(x, t, p, ab_, bb_), xin, names)
        z3 = ca.SX.zeros(3)
        self.pitch_rhs_tethered = ca.Function(
            "flycas_pitch_rhs_tethered", [x, t, p],
            ca.cse([ca.vertcat(x[14], ca.substitute(dd_given[0], ca.vertcat(a_in, b_in), ca.vertcat(z3, z3)),
                               x[16], ca.substitute(dd_given[1], ca.vertcat(a_in, b_in), ca.vertcat(z3, z3)))]),
            xin, ["dpitch"])
        self._pitch_outputs(bs, a_b, beta_b, [(pw, ws, ld) for pw, (ws, ld) in zip(pws, wings)], P, x, t, p)

        # longitudinal: the mirror-symmetric restriction, one wing evaluated (a 4x4 system)
        y = ca.SX.sym("y", 8)
        bs_y = dyn.split_state(long_to_full(y))
        (pw_y,) = wp.pitch_wing_states(bs_y, t, P, [(y[6], y[7])], joint, family, sides=("right",))
        ab_f, bb_f, dd_y, _ = wp.body_pitch_accelerations_mirror(bs_y, pw_y, P, loads, body)
        a_lab = rot_y(y[2]) @ ab_f
        dy = ca.vertcat(y[3], y[4], y[5], a_lab[0], a_lab[2], bb_f[1], y[7], dd_y)
        self.rhs_long = ca.Function("flycas_rhs_long_pitch", [y, t, p], ca.cse([dy]), ["y", "t", "p"], ["dy"])
        ab_3, bb_3, dd_3 = self.accelerations(long_to_full(y), t, p)
        a_lab3 = rot_y(y[2]) @ ab_3
        self.rhs_long_3d = ca.Function("flycas_rhs_long_3d_pitch", [y, t, p],
                                       [ca.vertcat(y[3], y[4], y[5], a_lab3[0], a_lab3[2], bb_3[1], y[7], dd_3[0])],
                                       ["y", "t", "p"], ["dy"])

    def _pitch_outputs(self, bs, a_b, beta_b, wings, P, x, t, p) -> None:
        """pitch_torques, pitch_power and spring_energy (class docstring) from [(PitchWing or None, WingState,
        WingLoads)] per wing with the free-flight accelerations (None: the prescribed joint)."""
        from .aero import added_mass_loads

        g = dyn.gravity_body(bs.R, P)
        cols = {k: [] for k in PITCH_TORQUE_NAMES}
        power = {k: 0 for k in PITCH_POWER_NAMES}
        V = 0
        for pw, ws, ld in wings:
            m = ws.motion
            a_w, beta_w = dyn.wing_accelerations(ws, a_b, beta_b)
            am = (added_mass_loads(ws.v, ws.w, m.s, m.c, m.n, P) if self.options.aero and self.options.added_mass
                  else None)
            if pw is None:
                axis = wp.pitch_axis(m.phi, m.theta, m.psi, m.side)
                psi, psi_dot = m.psi, ca.jacobian(m.psi, t)
                psi_ref, psi_ref_dot = psi, psi_dot
            else:
                axis, psi, psi_dot, psi_ref, psi_ref_dot = pw.axis, pw.psi, pw.psi_dot, pw.psi_ref, pw.psi_ref_dot
            Q = wp.pitch_torques(ws, ld, axis, P, g, a_w, beta_w, am)
            for k, v in (("psi", psi), ("psi_dot", psi_dot), ("psi_ref", psi_ref), ("psi_ref_dot", psi_ref_dot)):
                Q[k] = v
            for k in PITCH_TORQUE_NAMES:
                cols[k].append(Q[k])
            _, tau_c, _, _ = dyn.joint_loads_from_accelerations(bs, a_b, beta_b, [(ws, ld)], P)[0]
            P_pitch = Q["Q_hinge"] * psi_dot
            power["P_pitch"] += P_pitch
            for src in ("inertial", "aero", "added_mass", "gravity"):
                power[f"P_pitch_{src}"] += Q[f"Q_{src}"] * psi_dot
            power["P_stroke"] += ca.dot(tau_c, m.omega_r) - P_pitch
            if pw is None:  # the hinge itself is the pitch actuator
                power["P_actuator"] += P_pitch
            else:
                rate = psi_dot - psi_ref_dot
                power["P_actuator"] += pw.couple * psi_ref_dot
                power["P_damping"] += P.wing_pitch_damping * rate * rate
                power["P_spring"] += P.wing_pitch_stiffness * (psi - psi_ref) * rate
                V = V + wp.spring_energy(pw, P)
        xin = ["x", "t", "p"]
        self.pitch_torques = ca.Function("flycas_pitch_torques", [x, t, p],
                                         ca.cse([ca.vertcat(*cols[k]) for k in PITCH_TORQUE_NAMES]), xin,
                                         list(PITCH_TORQUE_NAMES))
        self.pitch_power = ca.Function("flycas_pitch_power", [x, t, p],
                                       ca.cse([power[k] + 0 * t for k in PITCH_POWER_NAMES]), xin,
                                       list(PITCH_POWER_NAMES))
        self.spring_energy = ca.Function("flycas_spring_energy", [x, t, p], [V + 0 * t], xin, ["V"])

    def _build_prescribed_pitch(self) -> None:
        """Build pitch_torques, pitch_power and spring_energy of a prescribed-pitch model on first use (they are not
        part of the default graph, so building the model costs nothing more)."""
        x, t, p = ca.SX.sym("x", 13), ca.SX.sym("t"), ca.SX.sym("p", self.n_p)
        P = ParamView(p)
        bs = dyn.split_state(x)
        a_b, beta_b, wings = dyn.body_accelerations(bs, t, P, _load_model(self.options),
                                                    kinematics=self.options.kinematics,
                                                    body_loads=make_body_load_model(self.options.body,
                                                                                    self.options.speed_eps))
        self._pitch_outputs(bs, a_b, beta_b, [(None, ws, ld) for ws, ld in wings], P, x, t, p)

    def __getattr__(self, name: str):
        # pitch_torques / pitch_power / spring_energy of the prescribed joint are built when first asked for
        if name in ("pitch_torques", "pitch_power", "spring_energy") and "options" in self.__dict__:
            self._build_prescribed_pitch()
            return self.__dict__[name]
        raise AttributeError(name)

    @staticmethod
    @functools.lru_cache(maxsize=16)
    def build(options: ModelOptions = ModelOptions()) -> "FlyModel":
        """The model for these structural options (memoised: each structure is built once per process)."""
        return FlyModel(options)

    @staticmethod
    def _power_split(bs, a_b, beta_b, wings, P, F_body, tau_body):
        """[P_aero, P_inertial, P_gravity, P_body_aero] of the free-flight accelerations (class docstring)."""
        g = dyn.gravity_body(bs.R, P)
        I_b = dyn.body_inertia(P)
        P_aero = 0
        P_inertial = P.body_mass * ca.dot(a_b, bs.v) + ca.dot(bs.w, I_b @ beta_b)
        P_gravity = -P.body_mass * ca.dot(g, bs.v)
        for ws, ld in wings:
            a_w, beta_w = dyn.wing_accelerations(ws, a_b, beta_b)
            F_a = ld.force - ld.added_mass @ a_w
            tau_a = ld.torque - ld.added_inertia @ beta_w
            P_aero = P_aero - ca.dot(F_a, ws.v) - ca.dot(tau_a, ws.w)
            I_w = dyn.wing_inertia_body(P, ws.motion)
            P_inertial = P_inertial + P.wing_mass * ca.dot(a_w, ws.v) + ca.dot(ws.w, I_w @ beta_w)
            P_gravity = P_gravity - P.wing_mass * ca.dot(g, ws.v)
        P_body = -ca.dot(F_body, bs.v) - ca.dot(tau_body, bs.w)
        return [P_aero, P_inertial, P_gravity, P_body]

    @staticmethod
    def _body_loads(bs, t, P, load_model, a_b, beta_b, kinematics=None, wings=None):
        """Loads on the body by origin (class docstring); ``wings`` [(WingState, WingLoads)] replaces the prescribed
        wings (the pitch-state joints pass theirs, with psi_ddot solved for the given body accelerations)."""
        g = dyn.gravity_body(bs.R, P)
        z = ca.SX.zeros(3)
        out = {k: z for k in ("F_aero", "tau_aero", "F_inertial", "tau_inertial", "F_wing_weight",
                              "tau_wing_weight")}
        if wings is None:
            wings = [(ws, load_model(ws, P, bs.R)) for ws in dyn.wing_states(bs, t, P, kinematics=kinematics)]
        for ws, ld in wings:
            I_w = dyn.wing_inertia_body(P, ws.motion)
            a_w, beta_w = dyn.wing_accelerations(ws, a_b, beta_b)
            F_a = ld.force - ld.added_mass @ a_w
            tau_a = ld.torque - ld.added_inertia @ beta_w
            out["F_aero"] = out["F_aero"] + F_a
            out["tau_aero"] = out["tau_aero"] + tau_a + cross(ws.p, F_a)
            F_i = -P.wing_mass * a_w
            out["F_inertial"] = out["F_inertial"] + F_i
            out["tau_inertial"] = out["tau_inertial"] - I_w @ beta_w - cross(ws.w, I_w @ ws.w) + cross(ws.p, F_i)
            out["F_wing_weight"] = out["F_wing_weight"] + P.wing_mass * g
            out["tau_wing_weight"] = out["tau_wing_weight"] + cross(ws.p, P.wing_mass * g)
        out["F_joint"] = out["F_aero"] + out["F_inertial"] + out["F_wing_weight"]
        out["tau_joint"] = out["tau_aero"] + out["tau_inertial"] + out["tau_wing_weight"]
        return out

    @staticmethod
    def _energy_momenta(bs, ws_list, P):
        I_b = dyn.body_inertia(P)
        kin = 0.5 * P.body_mass * ca.dot(bs.v, bs.v) + 0.5 * ca.dot(bs.w, I_b @ bs.w)
        pot = P.body_mass * P.gravity * bs.r[2]
        P_lab = bs.R @ (P.body_mass * bs.v)
        L_lab = cross(bs.r, P_lab) + bs.R @ (I_b @ bs.w)
        for ws in ws_list:
            I_w = dyn.wing_inertia_body(P, ws.motion)
            kin += 0.5 * P.wing_mass * ca.dot(ws.v, ws.v) + 0.5 * ca.dot(ws.w, I_w @ ws.w)
            r_w = bs.r + bs.R @ ws.p
            pot += P.wing_mass * P.gravity * r_w[2]
            p_w = bs.R @ (P.wing_mass * ws.v)
            P_lab += p_w
            L_lab += cross(r_w, p_w) + bs.R @ (I_w @ ws.w)
        return kin, pot, P_lab, L_lab

    # --- numeric conveniences -------------------------------------------------------------------------------
    def eval_rhs(self, x, t: float, params: FlyParams) -> np.ndarray:
        """Numeric 3-D right-hand side, shape (13,)."""
        self.options.check_params(params)
        return np.asarray(self.rhs(x, t, params.to_vector())).ravel()

    def eval_rhs_long(self, y, t: float, params: FlyParams) -> np.ndarray:
        """Numeric longitudinal right-hand side, shape (6,)."""
        self.options.check_params(params)
        return np.asarray(self.rhs_long(y, t, params.to_vector())).ravel()
