"""Independent NumPy/SciPy reference implementation of the model fly (Noest & Wang 2018): the tests' cross-check
and the NumPy baseline of the benchmarks.

Written from the paper (sections 2.1-2.3) and ``shared/design/MODEL.md`` only, to cross-check the CasADi
package flycas.  It deliberately takes a different route from a reduced body-only system: at each instant it
assembles and solves the paper's FULL linear system ``A x = B`` (eqs 2.1-2.6) with the unknowns

    x = [a_b, beta_b, (a_w, beta_w, F_c, tau_c) for the right wing, (...) for the left wing]   (30 unknowns)

written in LAB-frame components (inertial accelerations).  F_c, tau_c act from the body on the wing.

Units inside: mm, mg, ms.  Velocities are mm/ms (= m/s), accelerations mm/ms^2, forces mg mm/ms^2 (= 1e-3 N),
torques mg mm^2/ms^2, angles rad, angular velocities rad/ms.  Parameters are passed as a plain dict with the
user-facing keys of :data:`DEFAULTS` (degrees, Hz, kg/m^3, m/s^2); missing keys take the default value.

Conventions (docs/MODEL.md, where it corrects the paper):

* psi(t) = psi0 + psim tanh(C sin(w t - delta_psi)) / tanh C  (minus sign);
* moment of the joint force is r x F_c (not r x tau_c) in eqs 2.2 and 2.4;
* the wing's inertial angular acceleration is beta_w = beta_b + R (omega_b x omega_r + (d omega_r/dt)_B),
  including the transport term omega_b x omega_r missing from eq 2.5;
* added mass (eqs 2.12-2.13) as Kirchhoff's equations in wing axes (x = span, y = chord, z = normal), with the
  acceleration-dependent parts -m33 (n.a_w) n, -m44 (s.beta_w) s, -m55 (c.beta_w) c put into A.

State (13,): [r_lab (3), v_body (3, body components), q = (q0, q1, q2, q3) (Hamilton, scalar first, rotating
body components to lab components), omega_body (3, body components)].
"""

import numpy as np
from scipy.integrate import quad_vec
from scipy.special import ellipe, ellipk

DEFAULTS = dict(
    hinge_height_mm=1.0,
    hinge_lateral_mm=0.36,
    wing_com_span_mm=0.87,
    wing_com_chord_mm=0.25,
    body_mass_mg=1.1,
    wing_mass_mg=3.6e-3,
    body_length_mm=2.4,
    body_width_mm=1.2,
    wing_span_mm=2.0,
    wing_chord_mm=1.0,
    wing_thickness_mm=0.1,
    stroke_amplitude_deg=70.0,
    stroke_mean_deg=0.0,
    stroke_shape_K=0.7,
    deviation_amplitude_deg=0.0,
    deviation_mean_deg=0.0,
    deviation_phase_deg=0.0,
    deviation_harmonic_N=1,
    wing_pitch_amplitude_deg=53.0,
    wing_pitch_mean_deg=90.0,
    wing_pitch_phase_deg=72.4,
    wing_pitch_shape_C=2.4,
    frequency_hz=250.0,
    C_T=1.5,
    C_R=np.pi,
    drag_A=1.4,
    drag_B=1.0,
    air_density_kg_m3=1.293,
    gravity_m_s2=9.81,
)


# ----------------------------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------------------------

INERT = dict(air_viscosity_Pa_s=None, body_drag_coefficient=0.0, surface_drag_area_mm2=0.0,
             surface_stokes_length_mm=0.0, surface_height_mm=None, wing_pitch_stiffness_uNmm_rad=None,
             wing_pitch_rest_deg=None, wing_pitch_damping_uNmm_ms_rad=None)
"""Parameters of flycas's body aerodynamics and wing-pitch hinge (beyond the paper), accepted only where they change
nothing: the drag coefficients must be 0 (None: any value, inert without drag; the hinge's only act on a wing whose
pitch is a state).  This reference implements the paper's model, with the wing pitch prescribed."""


def _p(params):
    """Merge ``params`` over :data:`DEFAULTS`; unknown keys are an error (so are non-zero body-drag settings)."""
    params = {} if params is None else dict(params)
    for key, inert in INERT.items():
        if key in params:
            value = params.pop(key)
            if inert is not None and value != inert:
                raise KeyError(f"{key} = {value!r}: body aerodynamics is not part of this reference implementation")
    unknown = set(params) - set(DEFAULTS)
    if unknown:
        raise KeyError(f"unknown parameter(s): {sorted(unknown)}")
    p = dict(DEFAULTS)
    p.update(params)
    return p


def _omega(p):
    """Angular wing-beat frequency w = 2 pi f in rad/ms."""
    return 2.0 * np.pi * p["frequency_hz"] * 1e-3


def _rho(p):
    """Air density in mg/mm^3 (1 kg/m^3 = 1e-3 mg/mm^3)."""
    return p["air_density_kg_m3"] * 1e-3


def _g(p):
    """Gravitational acceleration in mm/ms^2 (1 m/s^2 = 1e-3 mm/ms^2)."""
    return p["gravity_m_s2"] * 1e-3


def skew(v):
    """Cross-product matrix: skew(v) @ w == np.cross(v, w)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_to_matrix(q):
    """Rotation matrix R(q) (body components -> lab components) of a unit Hamilton quaternion (q0, q1, q2, q3)."""
    q0, q1, q2, q3 = q
    return np.array([
        [1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
        [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)],
        [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)],
    ])


def quat_mul(p, q):
    """Hamilton product p * q of scalar-first quaternions."""
    p0, pv = p[0], np.asarray(p[1:])
    q0, qv = q[0], np.asarray(q[1:])
    return np.concatenate([[p0 * q0 - pv @ qv], p0 * qv + q0 * pv + np.cross(pv, qv)])


def ellipsoid_inertia(mass, semi_axes):
    """Principal inertia diag (mg mm^2) of a solid ellipsoid of ``mass`` (mg) with ``semi_axes`` (mm)."""
    a, b, c = semi_axes
    return np.diag([mass * (b * b + c * c) / 5.0, mass * (a * a + c * c) / 5.0, mass * (a * a + b * b) / 5.0])


# ----------------------------------------------------------------------------------------------------------
# 1. wing kinematics (section 2.2, eqs 2.17-2.19 with docs/MODEL.md's psi sign)
# ----------------------------------------------------------------------------------------------------------

def wing_angles(t_ms, params=None):
    """Prescribed wing angles and their time derivatives.

    phi   = phi0 + phim asin(K sin wt) / asin K                 (stroke, eq 2.17)
    theta = theta0 + thetam cos(N wt + delta_theta)            (deviation, eq 2.18)
    psi   = psi0 + psim tanh(C sin(wt - delta_psi)) / tanh C    (pitch, eq 2.19 with docs/MODEL.md's minus sign)

    Parameters
    ----------
    t_ms : float
        Time in ms.
    params : dict, optional
        User-facing parameters (see :data:`DEFAULTS`).

    Returns
    -------
    dict
        phi, dphi, ddphi, theta, dtheta, ddtheta, psi, dpsi, ddpsi in rad, rad/ms, rad/ms^2
        (derivatives derived analytically).
    """
    p = _p(params)
    w = _omega(p)
    t = float(t_ms)

    # stroke
    K = p["stroke_shape_K"]
    phim = np.radians(p["stroke_amplitude_deg"])
    phi0 = np.radians(p["stroke_mean_deg"])
    S, Cw = np.sin(w * t), np.cos(w * t)
    D = 1.0 - K * K * S * S
    scale = phim / np.arcsin(K)
    phi = phi0 + scale * np.arcsin(K * S)
    dphi = scale * K * w * Cw / np.sqrt(D)
    ddphi = scale * K * (K * K - 1.0) * w * w * S / D ** 1.5

    # deviation
    N = p["deviation_harmonic_N"]
    thm = np.radians(p["deviation_amplitude_deg"])
    th0 = np.radians(p["deviation_mean_deg"])
    dth = np.radians(p["deviation_phase_deg"])
    arg = N * w * t + dth
    theta = th0 + thm * np.cos(arg)
    dtheta = -thm * N * w * np.sin(arg)
    ddtheta = -thm * (N * w) ** 2 * np.cos(arg)

    # wing pitch
    C = p["wing_pitch_shape_C"]
    psim = np.radians(p["wing_pitch_amplitude_deg"])
    psi0 = np.radians(p["wing_pitch_mean_deg"])
    dpsi_ph = np.radians(p["wing_pitch_phase_deg"])
    ph = w * t - dpsi_ph
    X = C * np.sin(ph)
    dX = C * w * np.cos(ph)
    ddX = -C * w * w * np.sin(ph)
    th = np.tanh(X)
    sech2 = 1.0 - th * th
    sc = psim / np.tanh(C)
    psi = psi0 + sc * th
    dpsi = sc * sech2 * dX
    ddpsi = sc * (sech2 * ddX - 2.0 * th * sech2 * dX * dX)

    return dict(phi=phi, dphi=dphi, ddphi=ddphi, theta=theta, dtheta=dtheta, ddtheta=ddtheta,
                psi=psi, dpsi=dpsi, ddpsi=ddpsi)


def wing_frame_body(t_ms, params=None, side="right"):
    """Wing axes and relative angular motion in BODY components.

    Right wing (docs/MODEL.md): e_h = (cos phi, sin phi, 0), s = (cos th sin phi, -cos th cos phi, sin th),
    c = -cos psi e_h - sin psi (s x e_h), n = s x c.  This frame equals R_z(phi) R_x(-theta) R_y(-psi) R0, so
    the angular velocity relative to the body is omega_r = dphi z_B - dtheta e_h + dpsi s.
    The left wing is the mirror image (y -> -y) of s and c, n = s x c; its omega_r is -M omega_r(right) with
    M = diag(1, -1, 1) (angular velocity is a pseudo-vector).

    Returns
    -------
    s, c, n : ndarray (3,)
        Span, chord and normal unit vectors (body components).
    omega_r : ndarray (3,)
        Wing angular velocity relative to the body, body components (rad/ms).
    domega_r : ndarray (3,)
        Time derivative of the body components of omega_r (rad/ms^2).
    """
    ang = wing_angles(t_ms, params)
    phi, th, psi = ang["phi"], ang["theta"], ang["psi"]
    dphi, dth, dpsi = ang["dphi"], ang["dtheta"], ang["dpsi"]
    ddphi, ddth, ddpsi = ang["ddphi"], ang["ddtheta"], ang["ddpsi"]

    z = np.array([0.0, 0.0, 1.0])
    e_h = np.array([np.cos(phi), np.sin(phi), 0.0])
    s = np.array([np.cos(th) * np.sin(phi), -np.cos(th) * np.cos(phi), np.sin(th)])
    c = -np.cos(psi) * e_h - np.sin(psi) * np.cross(s, e_h)
    n = np.cross(s, c)

    omega_r = dphi * z - dth * e_h + dpsi * s
    de_h = dphi * np.cross(z, e_h)
    ds = np.cross(omega_r, s)
    domega_r = ddphi * z - ddth * e_h - dth * de_h + ddpsi * s + dpsi * ds

    if side == "left":
        M = np.array([1.0, -1.0, 1.0])
        s, c = M * s, M * c
        n = np.cross(s, c)
        omega_r, domega_r = -M * omega_r, -M * domega_r
    elif side != "right":
        raise ValueError("side must be 'right' or 'left'")
    return s, c, n, omega_r, domega_r


# ----------------------------------------------------------------------------------------------------------
# 2. added mass coefficients (eqs 2.14-2.16)
# ----------------------------------------------------------------------------------------------------------

def added_mass_coefficients(params=None):
    """Added mass m33 (mg) and added moments of inertia m44, m55 (mg mm^2) of the elliptic wing.

    a = span/2, b = chord/2, k = 1 - (b/a)^2 used as the *parameter* m of ``scipy.special.ellipk/ellipe``.
    """
    p = _p(params)
    rho = _rho(p)
    a = p["wing_span_mm"] / 2.0
    b = p["wing_chord_mm"] / 2.0
    k = 1.0 - (b / a) ** 2
    E, K = ellipe(k), ellipk(k)
    m33 = 4.0 / 3.0 * np.pi * rho * a * b * b / E
    m44 = 4.0 / 15.0 * np.pi * rho * a * b ** 4 * (a * a - b * b) / ((2 * a * a - b * b) * E - b * b * K)
    m55 = 4.0 / 15.0 * np.pi * rho * a ** 3 * b * b * (a * a - b * b) / ((a * a - 2 * b * b) * E + b * b * K)
    return m33, m44, m55


# ----------------------------------------------------------------------------------------------------------
# 3. quasi-steady lift and drag, blade-element integral (section 2.1.1, docs/MODEL.md form)
# ----------------------------------------------------------------------------------------------------------

def _element_density(xi, v_com, omega_w, s_hat, c_hat, p):
    """Force density f (per unit span, mg/ms^2) and torque density xi s x f at span position xi (mm)."""
    a = p["wing_span_mm"] / 2.0
    b = p["wing_chord_mm"] / 2.0
    rho = _rho(p)
    C_T, C_R, A, B = p["C_T"], p["C_R"], p["drag_A"], p["drag_B"]
    n_hat = np.cross(s_hat, c_hat)

    chord = 2.0 * b * np.sqrt(max(0.0, 1.0 - (xi / a) ** 2))
    u = v_com + np.cross(omega_w, xi * s_hat)
    u = u - (u @ s_hat) * s_hat
    uu = u @ u
    umag = np.sqrt(uu)
    uc, un = u @ c_hat, u @ n_hat
    sin2a = 2.0 * uc * un / uu
    cos2a = (uc * uc - un * un) / uu
    omega_s = omega_w @ s_hat

    Gamma = 0.5 * chord * (C_T * umag * sin2a - C_R * chord * omega_s) * s_hat
    f_L = -rho * np.cross(Gamma, u)
    f_D = -rho * 0.5 * chord * umag * (A - B * cos2a) * u
    f = f_L + f_D
    return f, xi * np.cross(s_hat, f)


def midpoint_nodes(n_span, a):
    """Span nodes xi_k (mm) and weights w_k (mm) of the rule after xi = -a cos(theta):
    theta_k = (k - 1/2) pi / n, xi_k = -a cos theta_k, w_k = (pi/n) a sin theta_k, k = 1..n."""
    k = np.arange(1, n_span + 1)
    thk = (k - 0.5) * np.pi / n_span
    return -a * np.cos(thk), (np.pi / n_span) * a * np.sin(thk)


def blade_element_loads(v_com, omega_w, s_hat, c_hat, params=None, n_span=None):
    """Quasi-steady lift + drag of one wing (no added mass), integrated over the span.

    Element at COM + xi s_hat, xi in [-a, a] (mm), chord c(xi) = 2b sqrt(1 - xi^2/a^2), velocity relative to the
    still air u = v_com + omega_w x (xi s_hat), projected normal to the span.  With n = s x c,
    sin 2alpha = 2 (u.c)(u.n)/|u|^2, cos 2alpha = ((u.c)^2 - (u.n)^2)/|u|^2, omega_s = omega_w . s:

        Gamma = (c/2) [C_T |u| sin 2alpha - C_R c omega_s] s,  f_L = -rho Gamma x u,
        f_D = -rho (c/2) |u| (A - B cos 2alpha) u.

    Parameters
    ----------
    v_com : (3,) wing COM velocity relative to air (mm/ms).
    omega_w : (3,) wing angular velocity (rad/ms).
    s_hat, c_hat : (3,) span and chord unit vectors.  All in one common frame.
    params : dict, optional.
    n_span : int or None
        int: the midpoint rule in theta of :func:`midpoint_nodes`.  None: adaptive
        ``scipy.integrate.quad_vec`` in theta (xi = -a cos theta) to ~1e-13 relative.

    Returns
    -------
    force : (3,) total force (mg mm/ms^2), torque : (3,) torque about the wing COM (mg mm^2/ms^2).
    """
    p = _p(params)
    a = p["wing_span_mm"] / 2.0
    v_com, omega_w = np.asarray(v_com, float), np.asarray(omega_w, float)
    s_hat, c_hat = np.asarray(s_hat, float), np.asarray(c_hat, float)

    if n_span is not None:
        xs, ws = midpoint_nodes(int(n_span), a)
        F = np.zeros(3)
        T = np.zeros(3)
        for xi, wk in zip(xs, ws):
            f, tau = _element_density(xi, v_com, omega_w, s_hat, c_hat, p)
            F += wk * f
            T += wk * tau
        return F, T

    def integrand(th):
        xi = -a * np.cos(th)
        f, tau = _element_density(xi, v_com, omega_w, s_hat, c_hat, p)
        return np.concatenate([f, tau]) * a * np.sin(th)

    val, _err = quad_vec(integrand, 0.0, np.pi, epsabs=0.0, epsrel=1e-14, norm="max", limit=2000)
    return val[:3], val[3:]


# ----------------------------------------------------------------------------------------------------------
# 4-6. dynamics: the full 30 x 30 linear system in lab components
# ----------------------------------------------------------------------------------------------------------

def _geometry(p):
    """Masses (mg), body-frame inertias (mg mm^2) and hinge positions (mm) of the model."""
    m_b, m_w = p["body_mass_mg"], p["wing_mass_mg"]
    w_, L = p["body_width_mm"], p["body_length_mm"]
    I_b = ellipsoid_inertia(m_b, (w_ / 2, w_ / 2, L / 2))
    I_w = ellipsoid_inertia(m_w, (p["wing_span_mm"] / 2, p["wing_chord_mm"] / 2, p["wing_thickness_mm"] / 2))
    h, y = p["hinge_height_mm"], p["hinge_lateral_mm"]
    hinges = {"right": np.array([0.0, -y, h]), "left": np.array([0.0, y, h])}
    return m_b, m_w, I_b, I_w, hinges


def _kinematics(state, t_ms, p):
    """All instantaneous positions and velocities, in LAB components.

    Returns a dict with R (body->lab), body position/velocity/angular velocity, and per wing ('right', 'left'):
    s, c, n, R_w (wing axes -> lab), r_b (hinge rel. body COM), r_w (hinge rel. wing COM), COM position x_w,
    COM velocity v_w, omega_w, and beta_rel = beta_w - beta_b = R (omega_b x omega_r + d omega_r/dt|_B).
    """
    state = np.asarray(state, float)
    m_b, m_w, I_b, I_w, hinges = _geometry(p)
    R = quat_to_matrix(state[6:10])
    v_b = R @ state[3:6]
    om_b_B = state[10:13]
    om_b = R @ om_b_B
    out = dict(R=R, x_b=state[0:3].copy(), v_b=v_b, om_b=om_b, wings={})
    sx, sy = p["wing_com_span_mm"], p["wing_com_chord_mm"]
    for side in ("right", "left"):
        s_B, c_B, n_B, omr_B, domr_B = wing_frame_body(t_ms, p, side)
        s, c, n = R @ s_B, R @ c_B, R @ n_B
        r_b = R @ hinges[side]
        r_w = -(sx * s + sy * c)
        om_w = om_b + R @ omr_B
        beta_rel = R @ (np.cross(om_b_B, omr_B) + domr_B)
        x_w = out["x_b"] + r_b - r_w
        v_w = v_b + np.cross(om_b, r_b) - np.cross(om_w, r_w)
        out["wings"][side] = dict(s=s, c=c, n=n, R_w=np.column_stack([s, c, n]), r_b=r_b, r_w=r_w,
                                  om_w=om_w, beta_rel=beta_rel, x_w=x_w, v_w=v_w)
    return out


def solve_full_system(state, t_ms, params=None, aero=True, added_mass=True, n_span=None):
    """Assemble and solve the paper's A x = B (eqs 2.1-2.6) in LAB components.

    Unknowns (30): x = [a_b, beta_b, then for 'right' and 'left': a_w, beta_w, F_c, tau_c].
    Equations::

      body:   m_b a_b + sum F_c = m_b g
              I_b beta_b + sum (tau_c + r_b x F_c) = -omega_b x I_b omega_b
      wing:   (m_w 1 + m33 n n^T) a_w - F_c = m_w g + F_LD + F_am,known
              (I_w + m44 s s^T + m55 c c^T) beta_w - tau_c - r_w x F_c = -omega_w x I_w omega_w + tau_LD + tau_am,known
      joint:  beta_w - beta_b = beta_rel
              a_b - r_b x beta_b - a_w + r_w x beta_w = omega_w x (omega_w x r_w) - omega_b x (omega_b x r_b)

    (a x r = -r x a is used to write the beta terms as matrices).

    Returns
    -------
    x : (30,) solution, lab components (mm/ms^2, rad/ms^2, mg mm/ms^2, mg mm^2/ms^2).
    kin : dict from ``_kinematics``.
    """
    p = _p(params)
    m_b, m_w, I_b_B, I_w_W, _ = _geometry(p)
    kin = _kinematics(state, t_ms, p)
    R = kin["R"]
    g = np.array([0.0, 0.0, -_g(p)])
    I3 = np.eye(3)
    m33, m44, m55 = added_mass_coefficients(p)

    A = np.zeros((30, 30))
    Bv = np.zeros(30)
    I_b = R @ I_b_B @ R.T
    om_b = kin["om_b"]
    # body rows 0..5, columns a_b 0..2, beta_b 3..5
    A[0:3, 0:3] = m_b * I3
    Bv[0:3] = m_b * g
    A[3:6, 3:6] = I_b
    Bv[3:6] = -np.cross(om_b, I_b @ om_b)

    for i, side in enumerate(("right", "left")):
        wg = kin["wings"][side]
        o = 6 + 12 * i                      # first column (and row) of this wing's block
        ca, cb, cF, cT = o, o + 3, o + 6, o + 9
        s, c, n, r_b, r_w, om_w, v_w = (wg[k] for k in ("s", "c", "n", "r_b", "r_w", "om_w", "v_w"))
        I_w = wg["R_w"] @ I_w_W @ wg["R_w"].T

        # body rows receive the joint loads
        A[0:3, cF:cF + 3] += I3
        A[3:6, cF:cF + 3] += skew(r_b)
        A[3:6, cT:cT + 3] += I3

        M_lin = m_w * I3
        M_rot = I_w.copy()
        F_ext = m_w * g
        T_ext = -np.cross(om_w, I_w @ om_w)
        if aero:
            F_LD, T_LD = blade_element_loads(v_w, om_w, s, c, p, n_span)
            F_ext = F_ext + F_LD
            T_ext = T_ext + T_LD
            if added_mass:
                vx, vy, vz = v_w @ s, v_w @ c, v_w @ n
                wx, wy, wz = om_w @ s, om_w @ c, om_w @ n
                # Kirchhoff, wing axes; v_z' = n.a_w - n.(omega_w x v_w): the n.a_w part goes into A
                F_known = (-m33 * vz * wy) * s + (m33 * vz * wx) * c + (m33 * (n @ np.cross(om_w, v_w))) * n
                T_known = ((m55 * wy * wz - m33 * vy * vz) * s + (-m44 * wx * wz + m33 * vx * vz) * c
                           + ((m44 - m55) * wx * wy) * n)
                M_lin = M_lin + m33 * np.outer(n, n)
                M_rot = M_rot + m44 * np.outer(s, s) + m55 * np.outer(c, c)
                F_ext = F_ext + F_known
                T_ext = T_ext + T_known

        # wing translation rows o..o+2
        r0 = o
        A[r0:r0 + 3, ca:ca + 3] = M_lin
        A[r0:r0 + 3, cF:cF + 3] = -I3
        Bv[r0:r0 + 3] = F_ext
        # wing rotation rows o+3..o+5
        r1 = o + 3
        A[r1:r1 + 3, cb:cb + 3] = M_rot
        A[r1:r1 + 3, cT:cT + 3] = -I3
        A[r1:r1 + 3, cF:cF + 3] = -skew(r_w)
        Bv[r1:r1 + 3] = T_ext
        # relative angular acceleration rows o+6..o+8
        r2 = o + 6
        A[r2:r2 + 3, cb:cb + 3] = I3
        A[r2:r2 + 3, 3:6] = -I3
        Bv[r2:r2 + 3] = wg["beta_rel"]
        # hinge acceleration match rows o+9..o+11
        r3 = o + 9
        A[r3:r3 + 3, 0:3] = I3
        A[r3:r3 + 3, 3:6] = -skew(r_b)
        A[r3:r3 + 3, ca:ca + 3] = -I3
        A[r3:r3 + 3, cb:cb + 3] = skew(r_w)
        Bv[r3:r3 + 3] = np.cross(om_w, np.cross(om_w, r_w)) - np.cross(om_b, np.cross(om_b, r_b))

    x = np.linalg.solve(A, Bv)
    return x, kin


def rhs3d(state, t_ms, params=None, aero=True, added_mass=True, n_span=None):
    """13-state right-hand side d(state)/dt (eqs 2.7-2.10).

    dr/dt = R v_B;  dv_B/dt = R^T a_b - omega_B x v_B;  dq/dt = q * (0, omega_B) / 2;  domega_B/dt = R^T beta_b,
    with a_b, beta_b (lab) from :func:`solve_full_system`.  aero=False switches off lift, drag and added mass;
    added_mass=False keeps lift and drag only.
    """
    state = np.asarray(state, float)
    x, kin = solve_full_system(state, t_ms, params, aero, added_mass, n_span)
    R = kin["R"]
    v_B, q, om_B = state[3:6], state[6:10], state[10:13]
    out = np.empty(13)
    out[0:3] = R @ v_B
    out[3:6] = R.T @ x[0:3] - np.cross(om_B, v_B)
    out[6:10] = 0.5 * quat_mul(q, np.concatenate([[0.0], om_B]))
    out[10:13] = R.T @ x[3:6]
    return out


def body_accelerations(state, t_ms, params=None, aero=True, added_mass=True, n_span=None):
    """Inertial body-COM acceleration a_b (mm/ms^2) and angular acceleration beta_b (rad/ms^2), BODY components."""
    x, kin = solve_full_system(state, t_ms, params, aero, added_mass, n_span)
    R = kin["R"]
    return R.T @ x[0:3], R.T @ x[3:6]


def joint_loads(state, t_ms, params=None, aero=True, added_mass=True, n_span=None):
    """Joint force (mg mm/ms^2) and couple (mg mm^2/ms^2) from the body on each wing, BODY components.

    Returns dict with 'F_right', 'tau_right', 'F_left', 'tau_left' (right wing: hinge at y < 0).
    """
    x, kin = solve_full_system(state, t_ms, params, aero, added_mass, n_span)
    R = kin["R"]
    out = {}
    for i, side in enumerate(("right", "left")):
        o = 6 + 12 * i
        out["F_" + side] = R.T @ x[o + 6:o + 9]
        out["tau_" + side] = R.T @ x[o + 9:o + 12]
    return out


def wing_accelerations(state, t_ms, params=None, aero=True, added_mass=True, n_span=None):
    """Wing COM accelerations a_w (mm/ms^2) and angular accelerations beta_w (rad/ms^2), LAB components."""
    x, _ = solve_full_system(state, t_ms, params, aero, added_mass, n_span)
    return {side: (x[6 + 12 * i:9 + 12 * i], x[9 + 12 * i:12 + 12 * i]) for i, side in enumerate(("right", "left"))}


# ----------------------------------------------------------------------------------------------------------
# 7. energy and momenta
# ----------------------------------------------------------------------------------------------------------

def energy_and_momenta(state, t_ms, params=None):
    """Mechanical invariants of the rigid body + two wings (no added/fluid mass).

    Returns
    -------
    dict
        'kinetic' (mg mm^2/ms^2), 'potential' (gravity, m g z of each COM in lab), 'total',
        'linear_momentum' (lab, mg mm/ms), 'angular_momentum' (about the lab origin, lab components, mg mm^2/ms).
    """
    p = _p(params)
    m_b, m_w, I_b_B, I_w_W, _ = _geometry(p)
    kin = _kinematics(state, t_ms, p)
    R = kin["R"]
    g = _g(p)
    I_b = R @ I_b_B @ R.T
    x_b, v_b, om_b = kin["x_b"], kin["v_b"], kin["om_b"]
    T = 0.5 * m_b * v_b @ v_b + 0.5 * om_b @ I_b @ om_b
    V = m_b * g * x_b[2]
    P = m_b * v_b
    L = m_b * np.cross(x_b, v_b) + I_b @ om_b
    for wg in kin["wings"].values():
        I_w = wg["R_w"] @ I_w_W @ wg["R_w"].T
        x_w, v_w, om_w = wg["x_w"], wg["v_w"], wg["om_w"]
        T += 0.5 * m_w * v_w @ v_w + 0.5 * om_w @ I_w @ om_w
        V += m_w * g * x_w[2]
        P = P + m_w * v_w
        L = L + m_w * np.cross(x_w, v_w) + I_w @ om_w
    return dict(kinetic=T, potential=V, total=T + V, linear_momentum=P, angular_momentum=L)
