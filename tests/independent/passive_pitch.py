"""Independent cross-check: the periodic pitch response of ONE passive wing on a tethered body (docs/MODEL.md,
section "Wing pitch as a degree of freedom", "Independent implementation: a passive wing on a tethered body").

Written from docs/MODEL.md only, with NumPy/SciPy; it reuses the independent rigid-fly reference
``tests/independent/fly_numpy.py`` (= ``flycas.baselines.fly_numpy``) for the parameter table, the span nodes of the
midpoint rule and the added-mass coefficients, and nothing of flycas's model code.

The configuration
-----------------
The body is held at rest at the origin, upright (body frame = lab frame, long axis +Z, stroke plane horizontal).
Only the RIGHT wing is modelled (hinge at y_B < 0; the hinge position itself drops out because the hinge is fixed
and gravity is uniform).  Its stroke phi(t) and deviation theta(t) are prescribed (eqs 2.17-2.18, exact time
derivatives); its pitch psi is a state, with the passive torsional hinge Q = -k (psi - psi0) - c psi_dot.

Wing axes (body = lab components), e_h = (cos phi, sin phi, 0), z = (0, 0, 1):

    s = (cos th sin phi, -cos th cos phi, sin th),   c = -cos psi e_h - sin psi (s x e_h),   n = s x c,

angular velocity and its derivative (the wing's, since the body is fixed),

    omega = phi' z - th' e_h + psi' s,
    beta  = phi'' z - th'' e_h - th' phi' (z x e_h) + psi'' s + psi' (omega x s),

wing COM at d = s_x s + s_y c from the (fixed) hinge, v = omega x d, a = beta x d + omega x (omega x d).

The equation (moments about the hinge, components on the pitch axis e_psi = s):

    s . [ I_w beta + omega x I_w omega + d x m_w (a - g) ] = -k (psi - psi0) - c psi' + s . [ tau_a + d x F_a ],

g = (0, 0, -g), I_w = R diag(m_w (b^2+t^2)/5, m_w (a^2+t^2)/5, m_w (a^2+b^2)/5) R^T, R = [s c n].  Aerodynamic loads
(only with ``aero``): blade elements (lift with translational and rotational circulation, drag; force F_BE and
its moment tau_BE about the wing COM) and, with ``added_mass``, Kirchhoff's added-mass force and torque F_AM, tau_AM
(eqs 2.12-2.13 in wing axes x = s, y = c, z = n).  The equation is affine in psi''; its psi'' coefficient is

    I_pitch + I_added = m_w (b^2 + t^2)/5 + m_w s_y^2  [+ m44 + m33 s_y^2 with added mass].

Units: mm, mg, ms (torque mg mm^2/ms^2 = 1e-6 N m); k [uN mm/rad] and c [uN mm ms/rad] are scaled by 1e-3.

The periodic response psi(t + T) = psi(t) is found by Newton shooting on (psi(0), psi'(0)), with the flow map
integrated by ``scipy.integrate.solve_ivp`` (DOP853, rtol = atol = 1e-12) and its Jacobian by finite differences
of the flow.
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

try:  # inside the repository: tests/independent/passive_pitch.py next to the alias module fly_numpy.py
    from tests.independent import fly_numpy as _fn
except ImportError:  # pragma: no cover - the installed package, or the stand-alone copy of the baseline
    try:
        from flycas.baselines import fly_numpy as _fn
    except ImportError:
        import fly_numpy_baseline as _fn

__all__ = ["tethered_periodic_pitch", "PITCH_DEFAULTS", "TetheredPassiveWing"]

PITCH_DEFAULTS = dict(
    wing_pitch_stiffness_uNmm_rad=3.0,
    wing_pitch_rest_deg=90.0,
    wing_pitch_damping_uNmm_ms_rad=0.0,
)
"""The hinge's parameters (docs/MODEL.md table), user units."""

PRESCRIBED_PITCH_KEYS = ("wing_pitch_amplitude_deg", "wing_pitch_mean_deg", "wing_pitch_phase_deg",
                         "wing_pitch_shape_C")
"""Keys of the prescribed pitch waveform (eq 2.19): accepted, ignored by the passive wing."""

# integration and shooting settings
RTOL = 1e-12
ATOL = 1e-12
METHOD = "DOP853"
NEWTON_TOL = 2e-12          # periodicity residual [rad] at which the shooting stops
ACCEPT_TOL = 1e-9           # residual above which no periodic response is reported (RuntimeError)
MAX_NEWTON = 40
SETTLE_PERIODS = 3          # cheap transient periods before Newton when the response is damped
FD_STEP = 1e-6              # finite-difference step of the flow-map Jacobian [rad, rad * (1/T)]

# converged span rule (n_span = None): split + geometrically graded Gauss-Legendre in vartheta
_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)
_GRADE_RATIO = 0.15
_GRADE_LEVELS = 10


def _merge(params):
    """User parameters -> (fly_numpy-style dict with every key of DEFAULTS, hinge dict).  Unknown keys: KeyError."""
    params = {} if params is None else dict(params)
    hinge = dict(PITCH_DEFAULTS)
    for key in PITCH_DEFAULTS:
        if key in params:
            hinge[key] = float(params.pop(key))
    for key in PRESCRIBED_PITCH_KEYS:
        params.pop(key, None)
    for key in getattr(_fn, "INERT", {}):
        # body aerodynamics: the body is held at rest in still air, so these loads vanish whatever their value
        params.pop(key, None)
    unknown = set(params) - set(_fn.DEFAULTS)
    if unknown:
        raise KeyError(f"unknown parameter(s): {sorted(unknown)}")
    p = dict(_fn.DEFAULTS)
    p.update(params)
    if not hinge["wing_pitch_stiffness_uNmm_rad"] > 0.0:
        raise ValueError("wing_pitch_stiffness_uNmm_rad must be > 0")
    if hinge["wing_pitch_damping_uNmm_ms_rad"] < 0.0:
        raise ValueError("wing_pitch_damping_uNmm_ms_rad must be >= 0")
    return p, hinge


def _cross(u, v):
    return np.array([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


class TetheredPassiveWing:
    """The right wing with a passive pitch hinge on the fixed, upright body.

    ``rhs(t, y)`` is the first-order system y = (psi, psi_dot) [rad, rad/ms]; ``terms(t, psi, psi_dot, psi_ddot)``
    returns the pieces of the pitch equation (for tests and diagnostics).
    """

    def __init__(self, params=None, *, aero=True, added_mass=True, n_span=None):
        p, hinge = _merge(params)
        self.p = p
        self.aero = bool(aero)
        self.added_mass = bool(aero and added_mass)
        self.n_span = None if n_span is None else int(n_span)
        if self.n_span is not None and self.n_span < 1:
            raise ValueError("n_span must be a positive integer or None")

        # hinge (internal units)
        self.k = hinge["wing_pitch_stiffness_uNmm_rad"] * 1e-3          # mg mm^2/(ms^2 rad)
        self.psi0 = math.radians(hinge["wing_pitch_rest_deg"])          # rad
        self.c_damp = hinge["wing_pitch_damping_uNmm_ms_rad"] * 1e-3    # mg mm^2/(ms rad)

        # kinematics (eqs 2.17-2.18)
        self.w = 2.0 * math.pi * p["frequency_hz"] * 1e-3               # rad/ms
        self.T = 1.0 / (p["frequency_hz"] * 1e-3)                       # ms
        self.K = p["stroke_shape_K"]
        self.phim = math.radians(p["stroke_amplitude_deg"])
        self.phi0 = math.radians(p["stroke_mean_deg"])
        self.thm = math.radians(p["deviation_amplitude_deg"])
        self.th0 = math.radians(p["deviation_mean_deg"])
        self.dth = math.radians(p["deviation_phase_deg"])
        self.N = p["deviation_harmonic_N"]

        # wing geometry and mass
        self.a = p["wing_span_mm"] / 2.0
        self.b = p["wing_chord_mm"] / 2.0
        self.tt = p["wing_thickness_mm"] / 2.0
        self.m_w = p["wing_mass_mg"]
        a, b, t, m = self.a, self.b, self.tt, self.m_w
        self.I_w = np.array([m * (b * b + t * t) / 5.0, m * (a * a + t * t) / 5.0, m * (a * a + b * b) / 5.0])
        self.s_x = p["wing_com_span_mm"]
        self.s_y = p["wing_com_chord_mm"]
        self.g = np.array([0.0, 0.0, -p["gravity_m_s2"] * 1e-3])        # mm/ms^2

        # aerodynamics
        self.rho = p["air_density_kg_m3"] * 1e-3                        # mg/mm^3
        self.C_T, self.C_R = p["C_T"], p["C_R"]
        self.A_d, self.B_d = p["drag_A"], p["drag_B"]
        self.m33, self.m44, self.m55 = _fn.added_mass_coefficients(p)
        self.c2_0 = 16.0 * a * b * b / 3.0          # int c^2 dxi
        self.c2_2 = 16.0 * a ** 3 * b * b / 15.0    # int c^2 xi^2 dxi   (int c^2 xi dxi = 0)
        if self.n_span is not None:
            xi, wk = _fn.midpoint_nodes(self.n_span, a)
            self._mid_xi = np.asarray(xi, float)
            self._mid_w = np.asarray(wk, float)
            self._mid_chord = 2.0 * b * np.sqrt(np.clip(1.0 - (self._mid_xi / a) ** 2, 0.0, None))

        # pitch moment of inertia (the psi'' coefficient)
        self.I_pitch = self.I_w[0] + m * self.s_y ** 2
        self.I_added = (self.m44 + self.m33 * self.s_y ** 2) if self.added_mass else 0.0
        self.J = self.I_pitch + self.I_added

    # ------------------------------------------------------------------------------------------------------
    # prescribed angles
    # ------------------------------------------------------------------------------------------------------
    def stroke_deviation(self, t):
        """phi, phi', phi'', theta, theta', theta'' at time t [ms] (eqs 2.17-2.18, exact derivatives)."""
        w, K = self.w, self.K
        S, Cw = math.sin(w * t), math.cos(w * t)
        D = 1.0 - K * K * S * S
        sc = self.phim / math.asin(K)
        phi = self.phi0 + sc * math.asin(K * S)
        dphi = sc * K * w * Cw / math.sqrt(D)
        ddphi = sc * K * (K * K - 1.0) * w * w * S / D ** 1.5
        Nw = self.N * w
        arg = Nw * t + self.dth
        th = self.th0 + self.thm * math.cos(arg)
        dth = -self.thm * Nw * math.sin(arg)
        ddth = -self.thm * Nw * Nw * math.cos(arg)
        return phi, dphi, ddphi, th, dth, ddth

    def frame(self, t, psi):
        """Wing axes s, c, n (body = lab components) at time t and pitch psi."""
        phi, _, _, th, _, _ = self.stroke_deviation(t)
        e_h = np.array([math.cos(phi), math.sin(phi), 0.0])
        s = np.array([math.cos(th) * math.sin(phi), -math.cos(th) * math.cos(phi), math.sin(th)])
        c = -math.cos(psi) * e_h - math.sin(psi) * _cross(s, e_h)
        return s, c, _cross(s, c)

    def kinematics(self, t, psi, psi_dot, psi_ddot=0.0):
        """Axes, angular velocity/acceleration and COM position/velocity/acceleration relative to the hinge."""
        phi, dphi, ddphi, th, dth, ddth = self.stroke_deviation(t)
        z = np.array([0.0, 0.0, 1.0])
        e_h = np.array([math.cos(phi), math.sin(phi), 0.0])
        z_x_eh = np.array([-e_h[1], e_h[0], 0.0])
        s = np.array([math.cos(th) * math.sin(phi), -math.cos(th) * math.cos(phi), math.sin(th)])
        c = -math.cos(psi) * e_h - math.sin(psi) * _cross(s, e_h)
        n = _cross(s, c)
        om = dphi * z - dth * e_h + psi_dot * s
        beta = ddphi * z - ddth * e_h - dth * dphi * z_x_eh + psi_ddot * s + psi_dot * _cross(om, s)
        d = self.s_x * s + self.s_y * c
        v = _cross(om, d)
        acc = _cross(beta, d) + _cross(om, v)
        return dict(s=s, c=c, n=n, omega=om, beta=beta, d=d, v=v, a=acc, phi=phi, dphi=dphi, theta=th, dtheta=dth)

    def inertia_dot(self, kin, x):
        """I_w x for the wing's axes."""
        s, c, n = kin["s"], kin["c"], kin["n"]
        I1, I2, I3 = self.I_w
        return I1 * (s @ x) * s + I2 * (c @ x) * c + I3 * (n @ x) * n

    # ------------------------------------------------------------------------------------------------------
    # aerodynamics
    # ------------------------------------------------------------------------------------------------------
    def _translational(self, A0c, A0n, B0c, B0n, xi, wts, chord):
        """Sum over span nodes of the translational lift + drag; returns (Fc, Fn, Tc, Tn) in (c, n) components.

        u = uc c + un n (u has no span component); s x u = uc n - un c.
        f_L = -rho c C_T (uc un / |u|) (uc n - un c),  f_D = -rho (c/2) (A |u| - B (uc^2 - un^2)/|u|) (uc c + un n).
        """
        uc = A0c + xi * B0c
        un = A0n + xi * B0n
        uu = uc * uc + un * un
        um = np.sqrt(uu)
        inv = np.divide(1.0, um, out=np.zeros_like(um), where=um > 0.0)
        rho = self.rho
        lift = -rho * chord * self.C_T * uc * un * inv            # f_L = lift * (uc n - un c)
        drag = -rho * 0.5 * chord * (self.A_d * um - self.B_d * (uc * uc - un * un) * inv)   # f_D = drag * u
        fc = -lift * un + drag * uc
        fn = lift * uc + drag * un
        Fc, Fn = wts @ fc, wts @ fn
        # torque density xi s x f = xi (fc n - fn c)
        Tn, Tc = wts @ (xi * fc), -(wts @ (xi * fn))
        return Fc, Fn, Tc, Tn

    def _converged_nodes(self, A0c, A0n, B0c, B0n):
        """Nodes xi, weights (in xi) and chords of the converged rule: vartheta in [0, pi] (xi = -a cos vartheta)
        split where |u(xi)| is smallest and each arc graded geometrically towards the split point."""
        a, b = self.a, self.b
        BB = B0c * B0c + B0n * B0n
        edges = []
        if BB == 0.0:       # u is the same along the span: a smooth integrand
            edges = [(0.0, math.pi / 2), (math.pi / 2, math.pi)]
        else:
            # the point of the span line where |u| is smallest, clipped to the wing (then the nearest tip)
            xs = min(a, max(-a, -(A0c * B0c + A0n * B0n) / BB))
            split = math.acos(min(1.0, max(-1.0, -xs / a)))
            r = _GRADE_RATIO
            if split > 0.0:
                L1 = split
                pts = [0.0] + [split - L1 * r ** j for j in range(1, _GRADE_LEVELS + 1)] + [split]
                edges += list(zip(pts[:-1], pts[1:]))
            if split < math.pi:
                L2 = math.pi - split
                pts = [split] + [split + L2 * r ** j for j in range(_GRADE_LEVELS, 0, -1)] + [math.pi]
                edges += list(zip(pts[:-1], pts[1:]))
        e = np.array(edges)
        lo, hi = e[:, :1], e[:, 1:]
        half = 0.5 * (hi - lo)
        th = (lo + half * (1.0 + _GL_X[None, :])).ravel()
        wth = (half * _GL_W[None, :]).ravel()
        sin_th = np.sin(th)
        xi = -a * np.cos(th)
        return xi, wth * a * sin_th, 2.0 * b * sin_th

    def blade_element_loads(self, kin):
        """Total blade-element force F_BE and its moment tau_BE about the wing COM (lab components)."""
        s, c, n, om, v = kin["s"], kin["c"], kin["n"], kin["omega"], kin["v"]
        # element velocity u(xi) = P(v + xi omega x s), P the projection normal to the span: u = A0 + xi B0
        B0 = _cross(om, s)                    # already normal to s
        A0c, A0n = v @ c, v @ n
        B0c, B0n = B0 @ c, B0 @ n
        if self.n_span is not None:
            xi, wts, chord = self._mid_xi, self._mid_w, self._mid_chord
        else:
            xi, wts, chord = self._converged_nodes(A0c, A0n, B0c, B0n)
        Fc, Fn, Tc, Tn = self._translational(A0c, A0n, B0c, B0n, xi, wts, chord)
        # rotational lift: Gamma_R = -(C_R/2) c^2 omega_s s, f_R = -rho Gamma_R x u = rho (C_R/2) omega_s c^2 (s x u),
        # linear in u(xi) = A0 + xi B0: integrated exactly with the moments of c(xi)^2
        om_s = om @ s
        kR = self.rho * 0.5 * self.C_R * om_s
        Fc += kR * self.c2_0 * (-A0n)
        Fn += kR * self.c2_0 * A0c
        # moment: int xi s x f_R = kR int c^2 xi^2 (s x (s x B0)) = -kR c2_2 B0 ... in (c, n): s x (B0c n - B0n c)
        Tc += -kR * self.c2_2 * B0c
        Tn += -kR * self.c2_2 * B0n
        return Fc * c + Fn * n, Tc * c + Tn * n

    def added_mass_loads(self, kin):
        """Kirchhoff added-mass force and torque about the COM (eqs 2.12-2.13, docs/MODEL.md form)."""
        s, c, n, om, v, acc, beta = (kin[k] for k in ("s", "c", "n", "omega", "v", "a", "beta"))
        m33, m44, m55 = self.m33, self.m44, self.m55
        vx, vy, vz = v @ s, v @ c, v @ n
        wx, wy, wz = om @ s, om @ c, om @ n
        vz_dot = n @ acc - n @ _cross(om, v)
        bx, by = beta @ s, beta @ c
        F = -m33 * vz * wy * s + m33 * vz * wx * c - m33 * vz_dot * n
        tau = ((m55 * wy * wz - m33 * vy * vz - m44 * bx) * s + (-m44 * wx * wz + m33 * vx * vz - m55 * by) * c
               + (m44 - m55) * wx * wy * n)
        return F, tau

    # ------------------------------------------------------------------------------------------------------
    # the pitch equation
    # ------------------------------------------------------------------------------------------------------
    def terms(self, t, psi, psi_dot, psi_ddot):
        """The pieces of the pitch equation for a given psi''.  Returns dict with

        lhs   = s . [I_w beta + omega x I_w omega + d x m_w (a - g)],
        Q     = -k (psi - psi0) - c psi',
        aero  = s . [tau_a + d x F_a]  (0 without aero),
        residual = lhs - Q - aero (zero on a solution), and the kinematics and loads.
        """
        kin = self.kinematics(t, psi, psi_dot, psi_ddot)
        s, d, om, beta, acc = kin["s"], kin["d"], kin["omega"], kin["beta"], kin["a"]
        Iom = self.inertia_dot(kin, om)
        lhs = s @ (self.inertia_dot(kin, beta) + _cross(om, Iom) + _cross(d, self.m_w * (acc - self.g)))
        Q = -self.k * (psi - self.psi0) - self.c_damp * psi_dot
        F_a = np.zeros(3)
        tau_a = np.zeros(3)
        if self.aero:
            F_be, tau_be = self.blade_element_loads(kin)
            F_a, tau_a = F_a + F_be, tau_a + tau_be
            if self.added_mass:
                F_am, tau_am = self.added_mass_loads(kin)
                F_a, tau_a = F_a + F_am, tau_a + tau_am
        aero = s @ (tau_a + _cross(d, F_a))
        return dict(lhs=lhs, Q=Q, aero=aero, residual=lhs - Q - aero, F_a=F_a, tau_a=tau_a, kin=kin)

    def psi_ddot(self, t, psi, psi_dot):
        """psi'' from the pitch equation (affine in psi'', coefficient I_pitch + I_added)."""
        r0 = self.terms(t, psi, psi_dot, 0.0)["residual"]
        return -r0 / self.J

    def rhs(self, t, y):
        return np.array([y[1], self.psi_ddot(t, y[0], y[1])])

    # ------------------------------------------------------------------------------------------------------
    # energy (diagnostic)
    # ------------------------------------------------------------------------------------------------------
    def energy(self, t, psi, psi_dot):
        """Wing kinetic energy + spring energy + gravity potential of the wing COM relative to the hinge."""
        kin = self.kinematics(t, psi, psi_dot)
        om, v, d = kin["omega"], kin["v"], kin["d"]
        E_kin = 0.5 * self.m_w * (v @ v) + 0.5 * om @ self.inertia_dot(kin, om)
        E_spring = 0.5 * self.k * (psi - self.psi0) ** 2
        E_grav = -self.m_w * (self.g @ d)
        return E_kin + E_spring + E_grav

    # ------------------------------------------------------------------------------------------------------
    # flow map and shooting
    # ------------------------------------------------------------------------------------------------------
    def integrate(self, y0, t0=0.0, t1=None, *, rtol=RTOL, atol=ATOL, method=METHOD, dense=False, t_eval=None):
        t1 = self.T if t1 is None else t1
        sol = solve_ivp(self.rhs, (t0, t1), np.asarray(y0, float), method=method, rtol=rtol, atol=atol,
                        dense_output=dense, t_eval=t_eval)
        if not sol.success:
            raise RuntimeError(f"integration failed: {sol.message}")
        return sol

    def flow(self, y0, **kw):
        return self.integrate(y0, **kw).y[:, -1]

    def residual_norm(self, r):
        return max(abs(r[0]), self.T * abs(r[1]))

    def periodic_initial_state(self, guess=None, *, rtol=RTOL, atol=ATOL, method=METHOD, max_iter=None,
                               tol=NEWTON_TOL):
        """Newton shooting on (psi(0), psi'(0)); returns (y0, residual, iterations)."""
        max_iter = MAX_NEWTON if max_iter is None else max_iter
        kw = dict(rtol=rtol, atol=atol, method=method)
        y = np.array([self.psi0, 0.0]) if guess is None else np.asarray(guess, float).copy()
        if guess is None and (self.aero or self.c_damp > 0.0):
            for _ in range(SETTLE_PERIODS):   # a cheap transient to reach the basin of the attracting orbit
                y = self.flow(y, rtol=1e-8, atol=1e-10, method=method)
        scale = np.array([1.0, 1.0 / self.T])
        yT = self.flow(y, **kw)
        r = yT - y
        res = self.residual_norm(r)
        for it in range(max_iter):
            if res <= tol:
                return y, res, it
            # Jacobian of the periodicity map y -> Phi_T(y) - y by forward differences of the flow
            Jm = np.empty((2, 2))
            for j in range(2):
                h = FD_STEP * scale[j]
                yp = y.copy()
                yp[j] += h
                Jm[:, j] = (self.flow(yp, **kw) - yT) / h
            Jm -= np.eye(2)
            try:
                dy = -np.linalg.solve(Jm, r)
            except np.linalg.LinAlgError as exc:
                raise RuntimeError(f"singular shooting Jacobian: {exc}") from exc
            lam = 1.0
            while True:   # backtracking: accept the step when the residual decreases
                y_new = y + lam * dy
                try:
                    yT_new = self.flow(y_new, **kw)
                    r_new = yT_new - y_new
                    res_new = self.residual_norm(r_new)
                except RuntimeError:
                    res_new = np.inf
                if res_new < res or lam < 1e-3:
                    break
                lam *= 0.5
            if not np.isfinite(res_new):
                break
            if res_new >= res and res <= ACCEPT_TOL:
                return y, res, it        # limited by the integration accuracy, already acceptable
            y, yT, r, res = y_new, yT_new, r_new, res_new
        if res <= ACCEPT_TOL:
            return y, res, max_iter
        raise RuntimeError(f"no periodic pitch response found (periodicity residual {res:.3e} rad)")


def tethered_periodic_pitch(params: dict | None = None, times_ms=None, *, aero: bool = True,
                            added_mass: bool = True, n_span: int | None = None) -> dict:
    """Periodic pitch response of the passive right wing on the tethered body (docs/MODEL.md).

    params : user-facing parameters (the keys of fly_numpy.DEFAULTS, in their units, plus
        wing_pitch_stiffness_uNmm_rad, wing_pitch_rest_deg, wing_pitch_damping_uNmm_ms_rad); missing keys take
        the defaults of the tables of docs/MODEL.md; flycas's body-aerodynamics keys (fly_numpy.INERT) and the
        prescribed-pitch keys wing_pitch_amplitude_deg, wing_pitch_mean_deg, wing_pitch_phase_deg,
        wing_pitch_shape_C are accepted and have no effect; any other key raises KeyError.
    times_ms : times in [0, T) [ms] at which to return the response (default: 200 uniform samples t_j = j T/200);
        other times are taken modulo T.
    aero : blade-element lift and drag on the wing; added_mass : added mass too (only with aero).
    n_span : None -- the span integral converged (split, graded Gauss-Legendre rule in vartheta); an integer n --
        flycas's span_rule = "midpoint": translational lift and drag by the midpoint rule in vartheta with n nodes
        (fly_numpy.midpoint_nodes), the rotational-lift term integrated exactly from the moments of c(xi)^2.

    Returns {"t_ms": times (n,), "psi": (n,) [rad], "psi_dot": (n,) [rad/ms], "period_ms": T,
             "periodicity_residual": max(|psi(T) - psi(0)|, T |psi_dot(T) - psi_dot(0)|) [rad]};
    raises RuntimeError if no periodic response is found.
    """
    wing = TetheredPassiveWing(params, aero=aero, added_mass=added_mass, n_span=n_span)
    T = wing.T
    if times_ms is None:
        t = np.arange(200) * (T / 200.0)
    else:
        t = np.atleast_1d(np.asarray(times_ms, float))
    y0, _res, _it = wing.periodic_initial_state()
    sol = wing.integrate(y0, dense=True)
    yT = sol.y[:, -1]
    residual = wing.residual_norm(yT - y0)
    if not residual <= ACCEPT_TOL:
        raise RuntimeError(f"no periodic pitch response found (periodicity residual {residual:.3e} rad)")
    tm = np.mod(t, T)
    Y = sol.sol(tm) if tm.size else np.zeros((2, 0))
    return {"t_ms": t, "psi": np.asarray(Y[0], float), "psi_dot": np.asarray(Y[1], float), "period_ms": T,
            "periodicity_residual": float(residual)}
