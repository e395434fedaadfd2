"""Power and energetics of a periodic orbit: mean aerodynamic and inertial power, cost of transport, mean pitch.

Instantaneous powers come from ``power_split`` of :class:`flycas.model.FlyModel` (free flight, 6x6 elimination),
all in mW (= mg mm^2/ms^3):

    P_joint    = sum tau_c . w_r                       what the wing hinges deliver (the "muscles")
    P_aero     = -sum (F_a . v_w + tau_a . w_w)        what the wings deliver to the air (lift, drag, added mass)
    P_inertial = d/dt (kinetic energy of body + wings)
    P_gravity  = d/dt (potential energy)
    P_body     = -(F_b . v_b + tau_b . w_b)            what the body and its surface deliver to the air

with P_joint = P_inertial + P_gravity + P_aero + P_body at every instant (work-energy theorem).  Over a periodic
orbit the mean of P_inertial vanishes and the mean of P_gravity is the climb power m_t g mean(v_z), so the mean
joint power is the mean aerodynamic power plus the climb power (with perfect elastic storage of the inertial
energy).  Without elastic storage negative work is lost, and the cost is the mean of the positive part,
``mean_positive_joint_power_mW``; likewise ``mean_positive_inertial_power_mW`` is the mean of max(P_inertial, 0),
the inertial power of insect energetics (e.g. Ellington 1984, Sun & Tang 2002).

Means are weighted sums over the transcription's quadrature samples of the orbit (weights summing to 1): smooth
integrands to the transcription's order (the periodic trapezoid rule on the RK4 step points of multiple shooting is
spectrally accurate for them, so their error is the orbit's).  The positive parts max(P, 0) have kinks where P
changes sign, and a sum over samples would integrate them only to second order in the sample spacing (for the
paper's hover the positive joint power's sum moved by 8.5e-6 mW between meshes 20 x 8 and 96 x 12, where the
orbit's own error in it is 6e-11 mW).  They are integrated by :func:`mean_positive_part` instead: P itself is smooth, so its
trigonometric interpolant through uniform samples converges spectrally, and the interpolant's positive part is
integrated exactly, between its roots, with its antiderivative.  The means then have the orbit's accuracy
(``tests/test_energetics.py`` measures it against a fine mesh).  Transcriptions whose samples are not uniform in
phase (collocation, a non-uniform shooting mesh) are resampled uniformly from their own interpolant for this.

The mechanical cost of transport is the dimensionless mean joint power per weight and speed,
COT = mean(P_joint) / (m_t g |U|) with |U| the mean speed (sqrt(mean_vx^2 + mean_vz^2)); it is undefined (None)
in hover.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from .model import FlyModel, ModelOptions
from .params import FlyParams
from .states import long_to_full, poincare_to_long

__all__ = ["ENERGETICS_KEYS", "orbit_energetics", "mean_pitch_deg", "mean_positive_part", "is_uniform",
           "PITCH_ENERGETICS_KEYS", "pitch_energetics", "orbit_pitch_energetics"]

ENERGETICS_KEYS = ("mean_joint_power_mW", "mean_positive_joint_power_mW", "mean_aero_power_mW",
                   "mean_inertial_power_mW", "mean_positive_inertial_power_mW", "mean_body_aero_power_mW",
                   "climb_power_mW", "mass_specific_power_W_kg", "cost_of_transport", "mean_speed_m_s",
                   "energy_balance_residual_mW")
"""Keys of :func:`orbit_energetics` (units in the names; mass-specific power per total mass)."""

HOVER_SPEED = 1e-9
"""Mean speed [m/s] below which the cost of transport is reported as undefined (hover)."""


@functools.lru_cache(maxsize=32)
def _power_samples(options: ModelOptions, n: int):
    """Power split at n longitudinal samples: (S[4, n], t[1, n], p[n_p, n]) -> 5 x n."""
    model = FlyModel.build(options)
    s, t, p = ca.SX.sym("s", model.ny - 2), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)  # 4, or 6 with psi, psi_dot
    x = long_to_full(poincare_to_long(s))
    return ca.Function("power_at_s", [s, t, p], [ca.vertcat(*model.power_split(x, t, p))]).map(n)


def orbit_energetics(params: FlyParams, options: ModelOptions, tau, S, weights, mean_vx: float,
                     mean_vz: float, uniform=None) -> dict:
    """Energetics of a periodic orbit from its samples (module docstring).

    Parameters
    ----------
    params, options : the orbit's parameters and model structure
    tau : (n,) phases in [0, 1);  S : (n, 4) Poincare states (v_x, v_z, theta_b, w_y) ((n, 6) with psi, psi_dot);
        weights : (n,), sum 1
    mean_vx, mean_vz : the orbit's mean speeds [m/s]
    uniform : (m, 4) Poincare states at the uniform phases k/m, for the positive parts when ``tau`` and
        ``weights`` are not uniform (:func:`is_uniform`; e.g. ``sol.sample(m)``); a callable returning them is
        called only then.  Without it such samples give the positive parts by their weighted sums (second order).

    Returns
    -------
    dict with the keys :data:`ENERGETICS_KEYS` (floats; ``cost_of_transport`` None in hover), and those of
    :data:`PITCH_ENERGETICS_KEYS` when the wing pitch is a state.
    """
    tau, S, w = np.asarray(tau, float), np.asarray(S, float), np.asarray(weights, float)
    n = len(tau)
    f = _power_samples(options, n)
    T = params.period
    P = np.asarray(f(S.T, T * tau.reshape(1, -1), np.tile(params.to_vector().reshape(-1, 1), (1, n))))
    joint, aero, inertial, gravity, body = P
    weight = params.total_mass * params.aerodynamics.gravity  # mN
    speed = math.hypot(mean_vx, mean_vz)
    mean_joint = float(w @ joint)
    pos_joint, pos_inertial = _positive_means(f, params, options, tau, S, w, joint, inertial, uniform)
    out = {
        "mean_joint_power_mW": mean_joint,
        "mean_positive_joint_power_mW": pos_joint,
        "mean_aero_power_mW": float(w @ aero),
        "mean_inertial_power_mW": float(w @ inertial),
        "mean_positive_inertial_power_mW": pos_inertial,
        "mean_body_aero_power_mW": float(w @ body),
        "climb_power_mW": float(weight * mean_vz),
        # mW / mg = 1e-3 W / 1e-6 kg = 1e3 W/kg
        "mass_specific_power_W_kg": 1e3 * mean_joint / params.total_mass,
        "cost_of_transport": (mean_joint / (weight * speed)) if speed > HOVER_SPEED else None,
        "mean_speed_m_s": speed,
        "energy_balance_residual_mW": float(w @ (joint - aero - inertial - gravity - body)),
    }
    if options.pitch_state:  # the wing pitch a state: the pitch-axis power by source, the springs
        out.update(pitch_energetics(params, options, tau, S, w))
    return out


PITCH_ENERGETICS_KEYS = ("mean_pitch_power_mW", "mean_positive_pitch_power_mW", "mean_pitch_aero_power_mW",
                         "mean_pitch_added_mass_power_mW", "mean_pitch_inertial_power_mW",
                         "mean_pitch_gravity_power_mW", "mean_stroke_power_mW", "mean_pitch_actuator_power_mW",
                         "mean_pitch_damping_power_mW", "mean_spring_power_mW", "max_spring_energy_uJ")
"""Keys of :func:`pitch_energetics`: period means [mW] of the pitch-axis power Q_psi psi_dot (both wings) and of its
parts by origin (aerodynamic -- of which added mass --, inertial, gravitational; Bergou, Xu & Wang 2007), of the
stroke and deviation actuators' power, the pitch actuator's (driven joint; the pitch-axis power itself for the
prescribed joint), the damper's dissipation and the springs' energy rate (0 on a periodic orbit: a check), and the
largest spring energy over the period [uJ = mg mm^2/ms^2] (:data:`flycas.model.PITCH_POWER_NAMES`)."""


@functools.lru_cache(maxsize=32)
def _pitch_samples(options: ModelOptions, n: int):
    """pitch_power and spring_energy at n longitudinal samples: (S, t[1, n], p[n_p, n]) -> 10 x n."""
    model = FlyModel.build(options)
    s, t, p = ca.SX.sym("s", model.ny - 2), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    x = long_to_full(poincare_to_long(s))
    return ca.Function("pitch_power_at_s", [s, t, p],
                       [ca.vertcat(*model.pitch_power(x, t, p), model.spring_energy(x, t, p))]).map(n)


def pitch_energetics(params: FlyParams, options: ModelOptions, tau, S, weights) -> dict:
    """The pitch-axis energetics of a periodic orbit from its samples (any joint; arguments as for
    :func:`orbit_energetics`).  Returns a dict with the keys :data:`PITCH_ENERGETICS_KEYS`."""
    tau, S, w = np.asarray(tau, float), np.asarray(S, float), np.asarray(weights, float)
    n = len(tau)
    f = _pitch_samples(options, n)
    vals = np.asarray(f(S.T, params.period * tau.reshape(1, -1), np.tile(params.to_vector().reshape(-1, 1), (1, n))))
    pitch, inertial, aero, added, gravity, stroke, actuator, damping, spring, V = vals
    return {
        "mean_pitch_power_mW": float(w @ pitch),
        "mean_positive_pitch_power_mW": float(w @ np.maximum(pitch, 0.0)),
        "mean_pitch_aero_power_mW": float(w @ aero),
        "mean_pitch_added_mass_power_mW": float(w @ added),
        "mean_pitch_inertial_power_mW": float(w @ inertial),
        "mean_pitch_gravity_power_mW": float(w @ gravity),
        "mean_stroke_power_mW": float(w @ stroke),
        "mean_pitch_actuator_power_mW": float(w @ actuator),
        "mean_pitch_damping_power_mW": float(w @ damping),
        "mean_spring_power_mW": float(w @ spring),
        "max_spring_energy_uJ": float(np.max(V)),
    }


def orbit_pitch_energetics(orbit) -> dict:
    """:func:`pitch_energetics` of a :class:`~flycas.orbit.PeriodicOrbit` (its transcription's quadrature samples;
    the orbit must carry its solution) -- for the prescribed joint too: Bergou et al.'s question."""
    if orbit.solution is None:
        from .errors import FlycasError

        raise FlycasError("orbit_pitch_energetics needs the orbit's solution (not an orbit loaded from a file)")
    tau, S, weights = orbit.solution.quadrature_samples()
    return pitch_energetics(orbit.params, orbit.model_options, tau, S, weights)


def mean_pitch_deg(S, weights) -> float:
    """Mean body pitch over the period [deg] from Poincare samples (n, 4) and quadrature weights."""
    return math.degrees(float(np.asarray(weights, float) @ np.asarray(S, float)[:, 2]))


def _positive_means(f, params: FlyParams, options: ModelOptions, tau, S, w, joint, inertial, uniform):
    """(mean max(P_joint, 0), mean max(P_inertial, 0)) by :func:`mean_positive_part` (module docstring)."""
    if not is_uniform(tau, w):
        if uniform is None:
            return float(w @ np.maximum(joint, 0.0)), float(w @ np.maximum(inertial, 0.0))
        Su = np.asarray(uniform() if callable(uniform) else uniform, float)
        m = len(Su)
        fu = _power_samples(options, m)
        tu = params.period * np.arange(m).reshape(1, -1) / m
        Pu = np.asarray(fu(Su.T, tu, np.tile(params.to_vector().reshape(-1, 1), (1, m))))
        joint, inertial = Pu[0], Pu[2]
    return mean_positive_part(joint), mean_positive_part(inertial)


def is_uniform(tau, weights) -> bool:
    """Whether samples are at the uniform phases k/n with equal weights 1/n (the periodic trapezoid rule)."""
    tau, weights = np.asarray(tau, float), np.asarray(weights, float)
    n = len(tau)
    return bool(n >= 2 and np.allclose(tau, np.arange(n) / n, rtol=0.0, atol=1e-13)
                and np.allclose(weights, 1.0 / n, rtol=1e-12, atol=0.0))


def mean_positive_part(values) -> float:
    """The period mean of max(p, 0), p the trigonometric interpolant of ``values`` at the phases k/n (k < n).

    With the interpolant p(tau) = Re sum_k a_k exp(2 pi i k tau) (k = 0 ... n/2; a_0 = c_0, a_k = 2 c_k, the
    Nyquist term c_{n/2} cos(pi n tau) for even n; c_k the discrete Fourier coefficients), its roots are
    bracketed on a grid 8 times finer than the samples and refined by Brent's method, and every arc where p > 0 is
    integrated exactly with the antiderivative c_0 tau + Re sum_{k >= 1} a_k exp(2 pi i k tau) / (2 pi i k).  For a
    smooth periodic P sampled to accuracy e the result converges spectrally in n down to O(e); the weighted sum
    ``mean(max(values, 0))`` is only of second order in 1/n because of the kinks at the roots.  Without roots it
    is max(c_0, 0), the trapezoid rule's mean.
    """
    from scipy.optimize import brentq

    P = np.asarray(values, dtype=float).ravel()
    n = len(P)
    if n == 0 or not np.all(np.isfinite(P)):
        return float("nan")
    c = np.fft.rfft(P) / n
    a = 2.0 * c
    a[0] = c[0]
    if n % 2 == 0:
        a[-1] = c[-1]
    k = np.arange(len(a))
    c0 = float(c[0].real)
    m = 8 * n
    spectrum = np.zeros(m // 2 + 1, dtype=complex)
    spectrum[: len(a)] = 0.5 * m * a
    spectrum[0] = m * a[0]
    grid = np.fft.irfft(spectrum, m)  # p at j / m

    def p(t: float) -> float:
        return float(np.real(np.exp(2j * np.pi * k * t) @ a))

    def antiderivative(t: float) -> float:  # of p - c_0
        return float(np.real(np.exp(2j * np.pi * k[1:] * t) @ (a[1:] / (2j * np.pi * k[1:]))))

    pos = grid > 0.0
    change = np.flatnonzero(pos != np.roll(pos, -1))  # p changes sign in [j/m, (j+1)/m]
    if not len(change):
        return max(c0, 0.0)
    roots, up = [], []
    for j in change:
        lo, hi = j / m, (j + 1) / m
        flo, fhi = p(lo), p(hi)
        if flo == 0.0 or fhi == 0.0 or (flo > 0) == (fhi > 0):  # the grid value's sign disagreed by round-off
            r = lo if abs(flo) <= abs(fhi) else hi
        else:
            r = brentq(p, lo, hi, xtol=1e-15)
        roots.append(r)
        up.append(not pos[j])  # negative before, positive after
    total = 0.0
    for i, (r, rising) in enumerate(zip(roots, up)):
        if not rising:
            continue
        end = roots[(i + 1) % len(roots)]
        # the roots do not decrease from bracket to bracket, and two coincide where p <= 0 touches zero on a grid
        # point (a rising root at the right end of its bracket, the falling one at the left end of the next: an arc
        # of length 0); only the last root's arc wraps past tau = 1 (`end <= r` took a whole period there)
        if i == len(roots) - 1:
            end += 1.0
        total += c0 * (end - r) + antiderivative(end) - antiderivative(r)
    return float(total)
