"""Numbers of the wing-pitch joint (docs/MODEL.md, "Wing pitch as a degree of freedom"): the pitch moment of inertia
and natural frequency, the periodic response of a passive wing on a tethered body, the pitch response of a free
orbit (amplitude, mean, phase against the stroke) and which Floquet modes are wing-pitch modes.

* :func:`pitch_inertia`, :func:`pitch_natural_frequency_hz`, :func:`stiffness_for_frequency` -- I_pitch =
  m_w (b^2 + t^2)/5 + m_w s_y^2 and I_added = m44 + m33 s_y^2; the natural frequency sqrt(k/I)/(2 pi).
* :func:`tethered_pitch_response` -- the T-periodic pitch response of the (right) wing on the body held upright at
  rest (a_b = beta_b = 0): a 2-state forced ODE (:func:`tethered_pitch_ode`) solved by
  :func:`flycas.periodic.solve_periodic`, then sampled by an independent CVODES integration from the periodic state
  (the check that it is periodic).  The independent NumPy/SciPy implementation ``tests/independent/passive_pitch.py``
  computes the same.
* :func:`pitch_response` -- of a free-flight orbit with the pitch a state: the pitch's mean, amplitude (half its
  peak-to-peak), first-harmonic amplitude, and its phase relative to the stroke, delta_psi = arg Phi_1 - arg Psi_1
  (the paper's wing_pitch_phase_deg of the same first harmonic; rotation leads the stroke reversal by
  90 deg - delta_psi).
* :func:`mode_labels` -- 'wing pitch' or 'body' per Floquet multiplier, by where its eigenvector lives.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .aero import added_mass_coefficients_numeric
from .errors import FlycasError
from .model import FlyModel, ModelOptions
from .params import FlyParams
from .periodic import MultipleShooting, Newton, PeriodicODE, PeriodicSolution, solve_periodic
from .wing_pitch import pitch_reference
from .phase import FIELD_NAMES, PITCH_STATE_SCALE, STATE_SCALE, fly_ode

__all__ = ["pitch_inertia", "pitch_natural_frequency_hz", "stiffness_for_frequency", "tethered_pitch_ode",
           "TetheredPitchResponse", "tethered_pitch_response", "orbit_guess", "pitch_response",
           "pitch_phase_deg", "pitch_fractions", "mode_labels", "mode_labels_3d", "PITCH_MODE", "BODY_MODE"]

PITCH_MODE = "wing pitch"
BODY_MODE = "body"


def pitch_inertia(params: FlyParams, added_mass: bool = True) -> tuple[float, float]:
    """(I_pitch, I_added) [mg mm^2]: the wing's moment of inertia about its pitch axis (through the hinge along the
    span), m_w (b^2 + t^2)/5 + m_w s_y^2, and the added inertia m44 + m33 s_y^2 of the air (0 without
    ``added_mass``); docs/MODEL.md, "The pitch-axis loads"."""
    m = params.morphology
    b, t = m.wing_chord / 2, m.wing_thickness / 2
    I_pitch = m.wing_mass * (b * b + t * t) / 5 + m.wing_mass * m.wing_com_chord ** 2
    if not added_mass:
        return I_pitch, 0.0
    m33, m44, _ = added_mass_coefficients_numeric(params)
    return I_pitch, m44 + m33 * m.wing_com_chord ** 2


def pitch_natural_frequency_hz(params: FlyParams, added_mass: bool = True) -> float:
    """sqrt(k / (I_pitch + I_added)) / (2 pi) [Hz] of the wing on its pitch hinge (no aerodynamic stiffness)."""
    I_p, I_a = pitch_inertia(params, added_mass)
    return math.sqrt(params.morphology.wing_pitch_stiffness / (I_p + I_a)) / (2 * math.pi) * 1e3


def stiffness_for_frequency(params: FlyParams, frequency_hz: float, added_mass: bool = True) -> float:
    """The stiffness ``wing_pitch_stiffness_uNmm_rad`` whose natural frequency is ``frequency_hz``."""
    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise FlycasError(f"frequency_hz = {frequency_hz!r}: expected a positive number (Hz)")
    I_p, I_a = pitch_inertia(params, added_mass)
    k = (I_p + I_a) * (2 * math.pi * frequency_hz * 1e-3) ** 2  # mg mm^2/(ms^2 rad)
    return k / 1e-3


def _require_pitch(options: ModelOptions) -> None:
    if not options.pitch_state:
        raise FlycasError("the wing pitch is prescribed in this model; choose ModelOptions(wing_pitch='passive') "
                          "or 'driven' (problem files: [wing_pitch] joint = ...)")


@functools.lru_cache(maxsize=16)
def tethered_pitch_ode(options: ModelOptions) -> PeriodicODE:
    """The right wing's pitch (psi, psi_dot) on the body held upright at rest, as a forced periodic ODE in the
    fly's parameters (those of :func:`flycas.phase.fly_ode`); the model's ``pitch_rhs_tethered``."""
    _require_pitch(options)
    model = FlyModel.build(options)
    s, t, p = ca.SX.sym("s", 2), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    body = ca.DM([0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0])
    x = ca.vertcat(body, s[0], s[1], s[0], s[1])
    f = ca.Function("tethered_pitch", [s, t, p], [model.pitch_rhs_tethered(x, t, p)[0:2]], ["s", "t", "p"], ["ds"])
    base = fly_ode(options)
    period = ca.Function("fly_period", [p], [1.0 / p[FIELD_NAMES.index("frequency")]])
    return PeriodicODE.forced(f, period, ("psi", "psi_dot"), base.param_names, state_scale=PITCH_STATE_SCALE,
                              param_scale=base.param_scale, param_defaults=base.param_defaults,
                              name="tethered_pitch")


@dataclass
class TetheredPitchResponse:
    """The periodic pitch response of the wing on the tethered body.

    success : the periodic solve converged and the CVODES check returned to the start within ``check_tol``
    t_ms, psi, psi_dot : samples [ms, rad, rad/ms] at the requested times (CVODES from the periodic state)
    period_ms : T;  periodicity_residual : max(|psi(T) - psi(0)|, T |psi_dot(T) - psi_dot(0)|) by CVODES [rad]
    multipliers : Floquet multipliers of the response (both |mu| < 1: it attracts nearby solutions)
    solution : the engine's PeriodicSolution;  message
    """

    success: bool
    t_ms: np.ndarray
    psi: np.ndarray
    psi_dot: np.ndarray
    period_ms: float
    periodicity_residual: float
    multipliers: np.ndarray
    message: str
    solution: PeriodicSolution | None = field(default=None, repr=False)


def tethered_pitch_response(params: FlyParams | None = None, options: ModelOptions | None = None, times_ms=None,
                            transcription=None, guess=None, check_tol: float = 1e-8) -> TetheredPitchResponse:
    """The T-periodic pitch response of the right wing on the body held upright at rest (module docstring).

    Parameters
    ----------
    params : the fly's parameters (k, psi_0, c of the hinge; the stroke of the kinematics family)
    options : model structure with ``wing_pitch`` 'passive' or 'driven' (default passive)
    times_ms : times in [0, T) [ms] to sample (default 200 uniform samples)
    transcription : of the periodic solve; default RK4 multiple shooting with 128 x 8 steps, the intervals doubled
        (up to 1024) until the CVODES check passes (a stiff driven spring needs more)
    guess : initial (psi, psi_dot) (default the spring's reference at t = 0, at rest)
    check_tol : the CVODES periodicity check [rad] that ``success`` requires

    Returns
    -------
    TetheredPitchResponse (``success=False`` with a message if the solve or the check fails).
    """
    params = FlyParams() if params is None else params
    options = ModelOptions(wing_pitch="passive") if options is None else options
    _require_pitch(options)
    options.check_params(params)
    T = params.period
    times = np.arange(200) * T / 200 if times_ms is None else np.asarray(times_ms, dtype=float).ravel()
    if np.any(times < 0) or np.any(times >= T) or not np.all(np.isfinite(times)):
        raise FlycasError(f"times_ms: expected times in [0, {T:g}) ms (one period)")
    ode = tethered_pitch_ode(options)
    if guess is None:
        guess = (pitch_reference(params, options)[0], 0.0)
    guess = np.asarray(guess, float)
    pv = np.concatenate([params.to_vector(), [T]])
    nan = np.full(len(times), np.nan)
    for tr in ([transcription] if transcription is not None else [MultipleShooting(n, 8) for n in (128, 256, 512,
                                                                                                  1024)]):
        sol = solve_periodic(ode, params.to_vector(), guess=guess, transcription=tr, solver=Newton(),
                             error_estimate=False)
        if not sol.success:
            return TetheredPitchResponse(False, times, nan, nan, T, float("nan"), sol.multipliers,
                                         f"periodic solve failed: {sol.message}", sol)
        x0 = np.asarray(sol.x0, float)
        xT = _advance(options, x0, 0.0, 1.0, pv)
        res = float(max(abs(xT[0] - x0[0]), T * abs(xT[1] - x0[1])))
        if res <= check_tol:
            break
        guess = sol
    # CVODES from the periodic state through the requested phases (in increasing order)
    order = np.argsort(times)
    psi, psi_dot = np.empty(len(times)), np.empty(len(times))
    x, t_prev = x0, 0.0
    for i, tk in zip(order, times[order] / T):
        if tk > t_prev:
            x = _advance(options, x, t_prev, tk, pv)
            t_prev = tk
        psi[i], psi_dot[i] = x
    ok = res <= check_tol
    msg = (f"periodic response ({sol.transcription}), CVODES periodicity check {res:.1e} rad" if ok else
           f"rejected: CVODES periodicity check {res:.2e} rad > {check_tol:g} ({sol.transcription}; refine it)")
    return TetheredPitchResponse(ok, times, psi, psi_dot, T, res, sol.multipliers, msg, sol)


@functools.lru_cache(maxsize=16)
def _segment_integrator(options: ModelOptions):
    """CVODES (BDF, rtol 1e-12) of the tethered pitch over a phase interval [tau0, tau1] given as parameters."""
    ode = tethered_pitch_ode(options)
    s, tau, pa = ca.SX.sym("s", 2), ca.SX.sym("tau"), ca.SX.sym("p", ode.n_p + 3)
    T, a, b = pa[ode.n_p], pa[ode.n_p + 1], pa[ode.n_p + 2]
    ph = a + (b - a) * tau
    ds = (b - a) * T * ode.f(s, T * ph, pa[:ode.n_p])
    return ca.integrator("tethered_pitch_segment", "cvodes", {"x": s, "t": tau, "p": pa, "ode": ds}, 0.0, 1.0,
                         {"abstol": 1e-13, "reltol": 1e-12, "max_num_steps": 200000})


def _advance(options, x, tau0, tau1, pv):
    F = _segment_integrator(options)
    return np.asarray(F(x0=x, p=np.concatenate([pv, [tau0, tau1]]))["xf"]).ravel()


def orbit_guess(params: FlyParams, options: ModelOptions, samples: int = 64) -> np.ndarray:
    """A cold-start guess for a free-flight orbit with the pitch a state: (samples, 6) states at uniform phase,
    the body at rest and the wings on their tethered periodic response (or, when that is not found, on the
    spring's reference psi_ref(t) at rest)."""
    _require_pitch(options)
    T = params.period
    times = np.arange(samples) * T / samples
    S = np.zeros((samples, 6))
    r = tethered_pitch_response(params, options, times_ms=times, transcription=MultipleShooting(128, 8),
                                check_tol=math.inf)
    if r.solution is not None and r.solution.success:
        S[:, 4], S[:, 5] = r.psi, r.psi_dot
    else:
        S[:, 4:6] = [pitch_reference(params, options, t) for t in times]
    return S


def _uniform_samples(orbit, n: int):
    """(tau, S) at n uniform phases of the orbit, by CVODES from s0 (the simulation's integrator)."""
    from .free_flight import simulate
    from .states import long_to_poincare, poincare_to_long

    sim = simulate(orbit.params, beats=1, x0=poincare_to_long(orbit.s0), samples_per_beat=n, rtol=1e-11,
                   atol=1e-13, options=orbit.model_options, backend=orbit.backend)
    if not sim.success:
        raise FlycasError(f"pitch_response: the integration of the orbit failed ({sim.message})")
    return np.arange(n) / n, long_to_poincare(sim.states[:n])


def _first_harmonic(x: np.ndarray) -> complex:
    """X_1 = mean(x exp(-2 pi i tau)) over uniform samples of one period (as for Delta Phi, docs/MODEL.md)."""
    n = len(x)
    return complex(np.mean(x * np.exp(-2j * np.pi * np.arange(n) / n)))


def _peak(x: np.ndarray, largest: bool) -> float:
    """The extreme of periodic samples, refined by the parabola through the extreme sample and its neighbours."""
    i = int(np.argmax(x) if largest else np.argmin(x))
    a, b, c = x[i - 1], x[i], x[(i + 1) % len(x)]
    den = a - 2 * b + c
    return float(b - 0.125 * (c - a) ** 2 / den) if den != 0 else float(b)


def pitch_phase_deg(psi: np.ndarray, phi: np.ndarray) -> float:
    """delta_psi = arg Phi_1 - arg Psi_1 [deg] in (-180, 180] from uniform samples of one period of psi and phi:
    the paper's ``wing_pitch_phase_deg`` of the first harmonic (72.4 deg for eq 2.19 itself)."""
    d = math.degrees(np.angle(_first_harmonic(np.asarray(phi, float))) - np.angle(_first_harmonic(np.asarray(psi,
                                                                                                            float))))
    d = (d + 180.0) % 360.0 - 180.0
    return 180.0 if d == -180.0 else d


def pitch_response(orbit, samples: int = 720) -> dict:
    """The wing pitch of a periodic orbit with the pitch a state (module docstring).

    Returns {"psi_mean_deg", "psi_amplitude_deg" (half of max - min), "psi_max_deg", "psi_min_deg",
    "psi_first_harmonic_deg" (2 |Psi_1|), "delta_psi_deg" (arg Phi_1 - arg Psi_1 in (-180, 180]),
    "rotation_lead_deg" (90 - delta_psi: positive = advanced rotation), "past_horizontal" (psi leaves [0, 180] deg:
    the wing turns over beyond horizontal, where the quasi-steady model's data end)}, from ``samples`` uniform samples
    of an independent CVODES integration of the orbit from s0.
    """
    if len(orbit.s0) != 6:
        raise FlycasError("pitch_response: the orbit's wing pitch is prescribed (no pitch state)")
    tau, S = _uniform_samples(orbit, int(samples))
    psi = S[:, 4]
    model = FlyModel.build(orbit.model_options)
    T = orbit.params.period
    phi = np.asarray(model.wing_angles.map(len(tau))(T * tau.reshape(1, -1),
                                                     np.tile(orbit.params.to_vector().reshape(-1, 1),
                                                             (1, len(tau))))[0]).ravel()
    Ps = _first_harmonic(psi)
    dpsi = pitch_phase_deg(psi, phi)
    hi, lo = _peak(psi, True), _peak(psi, False)
    return {"psi_mean_deg": math.degrees(float(np.mean(psi))), "psi_amplitude_deg": math.degrees(0.5 * (hi - lo)),
            "psi_max_deg": math.degrees(hi), "psi_min_deg": math.degrees(lo),
            "psi_first_harmonic_deg": math.degrees(2 * abs(Ps)), "delta_psi_deg": dpsi,
            "rotation_lead_deg": 90.0 - dpsi, "past_horizontal": bool(lo < 0.0 or hi > math.pi)}


def pitch_fractions(orbit) -> np.ndarray:
    """Per Floquet multiplier of ``orbit`` (in its order), the fraction of its eigenvector's scaled squared norm on
    (psi, psi_dot) (scales :data:`flycas.phase.STATE_SCALE`, :data:`~flycas.phase.PITCH_STATE_SCALE`); zeros for
    prescribed pitch."""
    V = np.asarray(orbit.eigenvectors)
    n = V.shape[0]
    if n == 4:
        return np.zeros(V.shape[1])
    scale = np.concatenate([STATE_SCALE, PITCH_STATE_SCALE])[:n]
    W = np.abs(V / scale.reshape(-1, 1)) ** 2
    return W[4:].sum(axis=0) / W.sum(axis=0)


def mode_labels(orbit, threshold: float = 0.5) -> tuple[str, ...]:
    """'wing pitch' or 'body' per Floquet multiplier of ``orbit`` (in its order): a mode is a wing-pitch mode when
    more than ``threshold`` of its eigenvector lies on (psi, psi_dot) (:func:`pitch_fractions`); modes that share
    body and pitch motion evenly are 'body'.  All 'body' for prescribed pitch."""
    return tuple(PITCH_MODE if f > threshold else BODY_MODE for f in pitch_fractions(orbit))


MINIMAL_3D_SCALE = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.02, 0.02, 0.02])
"""Typical magnitudes of the 9 body coordinates of :data:`flycas.stability3d.MINIMAL_3D_NAMES` (m/s, rad, rad/ms),
as :data:`flycas.phase.STATE_SCALE` for the longitudinal ones."""


def mode_labels_3d(result, threshold: float = 0.5) -> tuple[str, ...]:
    """Labels of the 3-D multipliers of :func:`flycas.stability3d.full_model_multipliers` (13 with the pitch states):
    'wing pitch (symmetric)' or 'wing pitch (antisymmetric)' when more than ``threshold`` of the scaled
    eigenvector lies on the wings' (psi, psi_dot) -- both wings alike or opposite --, else 'body'."""
    V = np.asarray(result.eigenvectors)
    n = V.shape[0]
    if n == 9:
        return (BODY_MODE,) * V.shape[1]
    scale = np.concatenate([MINIMAL_3D_SCALE, np.tile(PITCH_STATE_SCALE, 2)])
    W = np.abs(V / scale.reshape(-1, 1)) ** 2
    frac = W[9:].sum(axis=0) / W.sum(axis=0)
    out = []
    for j, f in enumerate(frac):
        if f <= threshold:
            out.append(BODY_MODE)
            continue
        right, left = V[9:11, j], V[11:13, j]
        sym = np.linalg.norm(right + left) >= np.linalg.norm(right - left)
        out.append(f"{PITCH_MODE} ({'symmetric' if sym else 'antisymmetric'})")
    return tuple(out)
