"""The reduced two-point-mass model of section 3.2.2: anti-resonance and the optimal hinge position.

Two point masses m_w ride on the wing-COM trajectory of the full model's kinematics (eqs 3.4-3.5),
x_w = s_x sin(phi) - s_y cos(psi) cos(phi),  z_w = h - s_y sin(psi),  under a constant lift m_t g / 2 per wing and a
drag of fixed lift-to-drag ratio r (eq 3.1, with the paper's m_l read as m_t, docs/MODEL.md item 5)::

    F_x = -m_w x_w'' - sgn(phi') (m_t g / (2 r)) cos(phi)                        (3.1)
    F_z = -m_w z_w'' + m_t g / 2                                                   (3.2)
    tau_y = 2 (1 - 2 m_w/m_t) (z_w F_x - x_w F_z) = tau_I + tau_L + tau_D          (3.3, 3.6-3.8)

and the body pitches by I theta_b'' = tau_y with I = I_b + 2 m_w (1 - 2m_w/m_t)^2 h^2 + m_b (2 m_w/m_t)^2 h^2.

Secular part.  tau_y has a non-zero mean (x_w has one through s_y, and the drag term through the stroke shape).
A constant torque would add a parabola tau_0 t^2 / (2 I) to theta_b -- a steady pitch acceleration that in free
flight is removed by trim (the full model's periodic orbit has zero mean torque) and that carries no information
about the oscillation.  The periodic steady state is therefore the unique zero-mean periodic solution of
I theta_b'' = tau_y - <tau_y>:  Theta_k = -tau_k / (I k^2 w^2) for every harmonic k != 0.

The optimal hinge position of eq 3.11 (with L cancelled, docs/MODEL.md item 7) is h* = (m_t / 2 m_w)(g / w^2): in the
limit of rotating strokes (phi = w t) with s_y = 0 the inertial torque 2 m_w h w^2 s_x sin(wt)(1 - 2m_w/m_t) and the
lift torque -m_t g s_x sin(wt)(1 - 2m_w/m_t) cancel identically there (eqs 3.9-3.10).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .errors import FlycasError
from .kinematics import wing_angles
from .params import PARAM_NAMES, FlyParams, ParamView

__all__ = ["ReducedModel", "h_star_formula", "ReducedScan", "scan_hinge", "comparison_with_full_model"]


def h_star_formula(params: FlyParams) -> float:
    """Eq 3.11 with L cancelled: h* = (m_t / 2 m_w) (g / w^2) [mm]."""
    m = params.morphology
    w = params.kinematics.omega
    return m.total_mass / (2.0 * m.wing_mass) * params.aerodynamics.gravity / w ** 2


@functools.lru_cache(maxsize=4)
def _com_function(rotating: bool) -> ca.Function:
    """(t, p) -> phi, phi', x_w, z_w, x_w'', z_w'' by AD of eqs 3.4-3.5 (right wing; phi = w t if rotating)."""
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", len(PARAM_NAMES))
    P = ParamView(p)
    phi, _, psi = wing_angles(t, P)
    if rotating:
        phi = P.omega * t
    x_w = P.wing_com_span * ca.sin(phi) - P.wing_com_chord * ca.cos(psi) * ca.cos(phi)
    z_w = P.hinge_height - P.wing_com_chord * ca.sin(psi)
    d = lambda e: ca.jacobian(e, t)  # noqa: E731
    return ca.Function("reduced_com", [t, p], [phi, d(phi), x_w, z_w, d(d(x_w)), d(d(z_w))])


@dataclass(frozen=True)
class ReducedModel:
    """The two-mass model for a parameter set.

    Parameters
    ----------
    params : FlyParams (h, masses, s_x, s_y, kinematics, g, body size)
    lift_to_drag : r_L/D (the paper's 1.2); ``math.inf`` switches drag off
    rotating_stroke : replace the stroke by phi = w t (the limit of eqs 3.9-3.10)
    n_time : samples per period for the Fourier coefficients (periodic trapezoid)
    """

    params: FlyParams = field(default_factory=FlyParams)
    lift_to_drag: float = 1.2
    rotating_stroke: bool = False
    n_time: int = 4096

    def __post_init__(self) -> None:
        if not (self.lift_to_drag > 0):
            raise FlycasError(f"lift_to_drag = {self.lift_to_drag!r}: expected a positive number (or inf)")
        if self.n_time < 16:
            raise FlycasError(f"n_time = {self.n_time}: expected >= 16")

    @property
    def times(self) -> np.ndarray:
        """Sample times over one period [ms] (n_time points, uniform, endpoint excluded)."""
        return np.arange(self.n_time) * self.params.period / self.n_time

    def wing_com(self, t=None) -> dict[str, np.ndarray]:
        """phi, phi', x_w, z_w, x_w'', z_w'' at times t [ms] (default :attr:`times`)."""
        t = self.times if t is None else np.atleast_1d(np.asarray(t, dtype=float))
        f = _com_function(self.rotating_stroke).map(len(t))
        out = f(t.reshape(1, -1), np.tile(self.params.to_vector().reshape(-1, 1), (1, len(t))))
        names = ("phi", "dphi", "x_w", "z_w", "ddx_w", "ddz_w")
        return {n: np.asarray(v).ravel() for n, v in zip(names, out)}

    @property
    def mass_factor(self) -> float:
        m = self.params.morphology
        return 1.0 - 2.0 * m.wing_mass / m.total_mass

    def inertia(self) -> float:
        """I = I_b + 2 m_w (1 - 2m_w/m_t)^2 h^2 + m_b (2 m_w/m_t)^2 h^2 [mg mm^2], I_b the body about y."""
        m = self.params.morphology
        I_b = m.body_mass / 5.0 * ((m.body_width / 2) ** 2 + (m.body_length / 2) ** 2)
        h = m.hinge_height
        mu = 2 * m.wing_mass / m.total_mass
        return I_b + 2 * m.wing_mass * (1 - mu) ** 2 * h * h + m.body_mass * mu ** 2 * h * h

    def forces(self, t=None) -> dict[str, np.ndarray]:
        """F_x, F_z on the body per wing pair (eqs 3.1-3.2, summed over both wings) and tau_y (3.3) with its parts.

        Returns a dict with 'F_x', 'F_z' (both wings, mg mm/ms^2), 'tau_y', 'tau_I', 'tau_L', 'tau_D'
        (mg mm^2/ms^2) at times t.
        """
        c = self.wing_com(t)
        m = self.params.morphology
        mt, mw, g = m.total_mass, m.wing_mass, self.params.aerodynamics.gravity
        r = self.lift_to_drag
        drag = 0.0 if math.isinf(r) else np.sign(c["dphi"]) * mt * g / (2 * r) * np.cos(c["phi"])
        Fx = -mw * c["ddx_w"] - drag
        Fz = -mw * c["ddz_w"] + mt * g / 2
        k = self.mass_factor
        tau_I = -2 * mw * (c["z_w"] * c["ddx_w"] - c["x_w"] * c["ddz_w"]) * k
        tau_L = -c["x_w"] * mt * g * k
        tau_D = -2 * c["z_w"] * drag * k
        tau_y = 2 * k * (c["z_w"] * Fx - c["x_w"] * Fz)
        return {"F_x": 2 * Fx, "F_z": 2 * Fz, "tau_y": tau_y, "tau_I": tau_I, "tau_L": tau_L, "tau_D": tau_D}

    def pitch_response(self) -> dict[str, np.ndarray | complex | float]:
        """Zero-mean periodic solution of I theta'' = tau_y - <tau_y> (module docstring).

        Returns 't', 'theta' [rad] over one period, 'Theta1' (complex first harmonic of theta), 'Phi1' (of phi;
        for the rotating stroke, the harmonic of sin(wt) rotated to phase 0 is used: Phi1 = -i/2 ... see
        :meth:`body_oscillation`), 'mean_torque'.
        """
        t = self.times
        tau = self.forces()["tau_y"]
        n = len(t)
        T = self.params.period
        w = 2 * math.pi / T
        C = np.fft.rfft(tau) / n  # tau = sum C_k e^{i k w t} (+ c.c.)
        k = np.arange(len(C))
        Th = np.zeros_like(C)
        Th[1:] = -C[1:] / (self.inertia() * (k[1:] * w) ** 2)
        theta = np.fft.irfft(Th * n, n)
        return {"t": t, "theta": theta, "Theta1": complex(Th[1]), "mean_torque": float(C[0].real)}

    def body_oscillation(self) -> tuple[float, float]:
        """(A_b [deg], Delta Phi [deg]) as in docs/MODEL.md: A_b = 2|Theta_1|, Delta Phi = arg Theta_1 - arg Phi_1.

        For the rotating stroke (phi = w t is not periodic) the reference is sin(wt), whose first coefficient is
        -i/2, i.e. the phase of the stroke's periodic part.
        """
        resp = self.pitch_response()
        Th = resp["Theta1"]
        if self.rotating_stroke:
            Ph = -0.5j
        else:
            phi = self.wing_com()["phi"]
            Ph = np.fft.rfft(phi)[1] / len(phi)
        dphi = math.degrees(np.angle(Th) - np.angle(Ph))
        dphi = (dphi + 180.0) % 360.0 - 180.0
        return math.degrees(2 * abs(Th)), (180.0 if dphi == -180.0 else dphi)


@dataclass(frozen=True)
class ReducedScan:
    """A_b and Delta Phi of the reduced model over hinge heights."""

    h_mm: np.ndarray
    A_b_deg: np.ndarray
    delta_phi_deg: np.ndarray
    h_min_amplitude_mm: float
    phase_at_min_deg: float
    h_phase_90_mm: float | None
    h_star_formula_mm: float

    def to_dict(self) -> dict:
        return {
            "h_star_formula_mm": self.h_star_formula_mm,
            "h_min_amplitude_mm": self.h_min_amplitude_mm,
            "phase_at_min_deg": self.phase_at_min_deg,
            "h_phase_90_mm": self.h_phase_90_mm,
            "h_mm": self.h_mm.tolist(),
            "A_b_deg": self.A_b_deg.tolist(),
            "delta_phi_deg": self.delta_phi_deg.tolist(),
        }


def _at_h(params: FlyParams, h: float, **kw) -> ReducedModel:
    return ReducedModel(params.with_values(hinge_height_mm=h), **kw)


def scan_hinge(params: FlyParams | None = None, h_mm=None, lift_to_drag: float = 1.2,
               rotating_stroke: bool = False, n_time: int = 4096) -> ReducedScan:
    """Reduced-model A_b(h), Delta Phi(h) (figure 3d-e), the A_b-minimising h and where Delta Phi crosses 90 deg.

    The minimum is located by bounded Brent minimisation of A_b(h) between the neighbours of the best grid point;
    the 90-degree crossing by Brent root finding on Delta Phi - 90 where it changes sign.
    """
    params = FlyParams() if params is None else params
    h_mm = np.linspace(-2, 8, 101) if h_mm is None else np.asarray(h_mm, dtype=float)
    kw = dict(lift_to_drag=lift_to_drag, rotating_stroke=rotating_stroke, n_time=n_time)
    res = np.array([_at_h(params, h, **kw).body_oscillation() for h in h_mm])
    A, P = res[:, 0], res[:, 1]
    i = int(np.argmin(A))
    lo, hi = h_mm[max(i - 1, 0)], h_mm[min(i + 1, len(h_mm) - 1)]
    from scipy.optimize import brentq, minimize_scalar  # imported here: scipy.optimize costs 0.4 s at import

    opt = minimize_scalar(lambda h: _at_h(params, h, **kw).body_oscillation()[0], bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-9})
    h_min = float(opt.x)
    phase_min = _at_h(params, h_min, **kw).body_oscillation()[1]
    h90 = None
    d = P - 90.0
    for j in range(len(h_mm) - 1):
        if d[j] * d[j + 1] < 0 and abs(P[j] - P[j + 1]) < 170:  # a genuine crossing, not a wrap-around
            h90 = float(brentq(lambda h: _at_h(params, h, **kw).body_oscillation()[1] - 90.0, h_mm[j], h_mm[j + 1],
                               xtol=1e-10))
            break
    return ReducedScan(h_mm, A, P, h_min, float(phase_min), h90, h_star_formula(params))


def comparison_with_full_model(orbit, lift_to_drag: float = 1.2, n_time: int = 400) -> dict[str, np.ndarray]:
    """Instantaneous forces and pitch torque on the body over one wing beat: reduced model vs the full model.

    Full model: the loads of the wings on the body along the periodic orbit (aerodynamic + wing inertia, the
    parts the reduced model represents; wing weight excluded), rotated to the lab frame, torque about the body COM.
    Reduced model: eqs 3.1-3.3 at the same parameters.  Figure 4(a-b).

    Returns 't' [ms] and, for 'full' and 'reduced', 'F_x', 'F_z' [mg mm/ms^2 = mN] and 'tau_y' [mg mm^2/ms^2 = mN mm].
    """
    from .model import FlyModel, ModelOptions
    from .free_flight import simulate
    from .states import long_to_full, poincare_to_long

    params = orbit.params
    options = ModelOptions(**orbit.model) if orbit.model else ModelOptions()
    s0 = orbit.s0
    sim = simulate(params, beats=1, x0=poincare_to_long(s0), samples_per_beat=n_time, rtol=1e-11,
                   atol=1e-13, options=options)
    t = sim.t[:-1]
    Y = sim.states[:-1]
    model = FlyModel.build(options)
    X = np.column_stack([np.asarray(long_to_full(y)).ravel() for y in Y])
    out = model.body_loads_free.map(len(t))(X, t.reshape(1, -1), np.tile(params.to_vector().reshape(-1, 1),
                                                                       (1, len(t))))
    names = model.body_loads_free.name_out()
    F = np.asarray(out[names.index("F_aero")]) + np.asarray(out[names.index("F_inertial")])
    Tq = np.asarray(out[names.index("tau_aero")]) + np.asarray(out[names.index("tau_inertial")])
    th = Y[:, 2]
    Fx_lab = np.cos(th) * F[0] + np.sin(th) * F[2]
    Fz_lab = -np.sin(th) * F[0] + np.cos(th) * F[2]
    red = ReducedModel(params, lift_to_drag=lift_to_drag).forces(t)
    return {"t": t,
            "full": {"F_x": Fx_lab, "F_z": Fz_lab, "tau_y": Tq[1]},
            "reduced": {"F_x": red["F_x"], "F_z": red["F_z"], "tau_y": red["tau_y"]}}
