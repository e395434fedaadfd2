"""Actuators: how a controller's output changes the wing kinematics, smoothly within a wing beat.

An actuator is a kinematics family (:mod:`flycas.kinematics_families`) that wraps another one, ``base``, and changes
one quantity of it by an actuator value u(t).  During one wing beat -- from the *actuation phase* tau_a to
tau_a + 1 (phase tau = f t) -- u moves from the previous command u_prev to the current one u_cur along a smooth
step,

    u(t) = u_prev + (u_cur - u_prev) sigma(s),    s = f t - tau_a in [0, 1],
    sigma(s) = s^3 (10 - 15 s + 6 s^2)                       (the quintic smooth step)

with sigma(0) = 0, sigma(1) = 1 and sigma', sigma'' = 0 at both ends, so that a wing angle and its first two time
derivatives are continuous from one beat to the next whatever the commands are (tests check it).  The angles
depend on t through u(t) *before* the time derivatives are taken (:func:`flycas.kinematics.wing_motion`
differentiates the family's angles by AD), so the wing's angular velocity and acceleration -- and every
sensitivity of the beat map -- include the smoothing.

Actuators (internal units of u in brackets):

``stroke_mean`` [rad]
    phi_0 -> phi_0 + u: shifts the whole stroke, and so the front-most stroke angle phi_0 + phi_m, forward
    (u > 0) or backward -- the pitch actuator fruit flies use (Whitehead et al., J. Exp. Biol. 2015).
``wing_pitch_mean`` [rad]
    psi_0 -> psi_0 + u (the hawkmoth's mean wing rotation angle; Cheng, Deng & Hedrick, J. Exp. Biol. 2011).
``stroke_amplitude`` [rad]
    phi_m -> phi_m + u.
``pause`` [ms]
    A brief pause of the wings centred at the wing phase x_p (input ``pause_phase``, e.g. 90 deg: the front-most
    stroke reversal, phi = phi_0 + phi_m), the seed paper's section-4 proposal.  All three wing angles are evaluated at a
    warped time t_w = t - u b(xi) with xi = 2 pi s the phase within the beat and

        b(xi) = F((xi - xi_p) / w) - C(xi),
        F(y) = int_{-1}^{y} (1 - r^2)^4 dr / (256/315)   (clamped to [0, 1]),
        C(xi) = (3 xi/2 - 2 sin xi + sin(2 xi)/4) / (3 pi),

    xi_p = x_p - 2 pi tau_a (mod 2 pi) the pause centre in the beat and w its half-width (input
    ``pause_half_width``, rad of wing phase; the bump must lie inside the beat: w <= xi_p <= 2 pi - w).  dF/dxi is a compact C^3 bump: near xi_p the wing slows
    down (for u at :func:`pause_limits_ms`'s upper end it stops at xi_p) and falls behind by u; C then gives that
    time back smoothly over the rest of the beat (dC/dxi = (1 - cos xi)^2 / (3 pi)), so the beat keeps its period.
    b, b' and b'' vanish at xi = 0 and 2 pi, so the wing motion is C^2 across beats for any commands.  u is the
    pause duration -- the time the wing loses in the bump; u < 0 hurries the wing through the reversal.

The inputs (u_prev, u_cur, tau_a, x_p, w) are five extra entries of the parameter vector, after the base family's
waveform coefficients (names :data:`INPUT_NAMES`; the last two are read by the pause only), so one compiled model
per actuator serves every command, actuation phase and pause shape.
The actuated model is a one-beat model: it is meant for t in [tau_a T, (tau_a + 1) T] (the beat map of
:mod:`flycas.control.beat_map`); with u_prev = u_cur = 0 it is the base model exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from ..errors import FlycasError
from ..kinematics_families import PaperKinematics, kinematics_from

__all__ = ["ACTUATORS", "ACTUATOR_UNITS", "INPUT_NAMES", "ActuatedKinematics", "smooth_step", "actuator_signal",
           "pause_profile", "pause_limits_ms", "input_values", "check_pause_inside", "shifted_view", "ACTUATED_FIELD"]

ACTUATORS = ("stroke_mean", "wing_pitch_mean", "stroke_amplitude", "pause")
"""The actuators, by name (module docstring)."""

ACTUATOR_UNITS = {"stroke_mean": "deg", "wing_pitch_mean": "deg", "stroke_amplitude": "deg", "pause": "ms"}
"""The user-facing unit of each actuator's value (internally rad for the angles, ms for the pause)."""

ACTUATED_FIELD = {"stroke_mean": "stroke_mean", "wing_pitch_mean": "wing_pitch_mean",
                  "stroke_amplitude": "stroke_amplitude"}
"""The internal parameter field each angle actuator shifts."""

INPUT_NAMES = ("actuator_previous", "actuator_current", "actuation_phase", "pause_phase", "pause_half_width")
"""Names of the actuated model's extra parameters: u_prev, u_cur (internal units of the actuator), the actuation
phase tau_a (fraction of a beat, in [0, 1)), the pause centre x_p and half-width w (wing phase, rad)."""


def input_values(u_prev: float, u_cur: float, actuation_phase: float, pause_phase: float = math.pi / 2,
                 pause_half_width: float = math.pi / 6) -> list[float]:
    """The actuated model's extra parameters (:data:`INPUT_NAMES`) as a list, in order."""
    return [float(u_prev), float(u_cur), float(actuation_phase), float(pause_phase), float(pause_half_width)]

_BUMP_NORM = 256.0 / 315.0  # int_{-1}^{1} (1 - r^2)^4 dr


def smooth_step(s):
    """sigma(s) = s^3 (10 - 15 s + 6 s^2): 0 -> 1 on [0, 1] with zero first and second derivatives at both ends."""
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


def actuator_signal(s, u_prev, u_cur):
    """u = u_prev + (u_cur - u_prev) sigma(s), the actuator value at beat progress s in [0, 1]."""
    return u_prev + (u_cur - u_prev) * smooth_step(s)


def _bump_fraction(y):
    """F(y) of the module docstring: the fraction of the bump (1 - r^2)^4 accumulated up to y (0 below -1, 1 above 1)."""
    yc = ca.fmin(ca.fmax(y, -1.0), 1.0)
    q = yc - 4 * yc ** 3 / 3 + 6 * yc ** 5 / 5 - 4 * yc ** 7 / 7 + yc ** 9 / 9
    return (q + 128.0 / 315.0) / _BUMP_NORM


def pause_profile(xi, xi_p, half_width):
    """b(xi) of the module docstring [dimensionless]: the warped time is t_w = t - u b(xi).

    ``xi`` the phase within the beat [rad, 0..2 pi], ``xi_p`` the pause centre and ``half_width`` its half-width
    [rad]; symbolic or numeric (CasADi).  b(0) = b(2 pi) = 0 with zero first and second derivatives there.
    """
    comp = (1.5 * xi - 2 * ca.sin(xi) + 0.25 * ca.sin(2 * xi)) / (3 * math.pi)
    return _bump_fraction((xi - xi_p) / half_width) - comp


def check_pause_inside(pause_phase: float, half_width: float, actuation_phase: float) -> None:
    """Raise FlycasError unless the pause bump (centre ``pause_phase``, ``half_width``, rad of wing phase) lies inside
    the beat that starts at the actuation phase tau_a [fraction of a beat]."""
    if not 0.0 < half_width <= math.pi / 2:
        raise FlycasError(f"pause half-width {math.degrees(half_width):g} deg: expected (0, 90] deg")
    xi_p = (pause_phase - 2 * math.pi * actuation_phase) % (2 * math.pi)
    if not (half_width <= xi_p <= 2 * math.pi - half_width):
        raise FlycasError(
            f"the pause (centre {math.degrees(pause_phase):g} deg, half-width {math.degrees(half_width):g} deg of wing "
            f"phase) straddles the actuation phase {360 * actuation_phase:g} deg, where the beats of the closed-loop "
            "map start: move controller_pause_phase_deg, controller_sensing_phase_deg or the latency")


def pause_limits_ms(frequency_hz: float, half_width: float) -> tuple[float, float]:
    """The pause durations u [ms] for which the warped time t_w stays monotonic (the wing never runs backwards).

    dt_w/dt = 1 - u 2 pi f b'(xi) with max b' <= 1/(w 256/315) (the bump's peak; the compensation only lowers it)
    and min b' = -4/(3 pi) (the compensation's peak at xi = pi, the bump being zero there when it is narrower than
    the half beat).  Returns (lower, upper), both exclusive.
    """
    f = float(frequency_hz) * 1e-3  # 1/ms
    upper = half_width * _BUMP_NORM / (2 * math.pi * f)
    lower = -1.0 / (2 * math.pi * f * 4.0 / (3 * math.pi))
    return lower, upper


class _Shifted:
    """A parameter view in which internal fields are shifted by expressions (all else forwarded)."""

    __slots__ = ("_view", "_shifts")

    def __init__(self, view, shifts: dict):
        self._view, self._shifts = view, dict(shifts)

    def __getattr__(self, name):
        value = getattr(self._view, name)
        delta = self._shifts.get(name)
        return value if delta is None else value + delta


def shifted_view(view, shifts: dict):
    """The parameter view ``view`` with the internal fields of ``shifts`` (name -> expression) shifted by them."""
    return _Shifted(view, shifts)


@dataclass(frozen=True)
class ActuatedKinematics:
    """A kinematics family with an actuator (module docstring).

    Parameters
    ----------
    base : kinematics family
        The family that is actuated (default: the paper's eqs 2.17-2.19).
    actuator : str
        One of :data:`ACTUATORS`.

    The model built from it (:class:`flycas.model.ModelOptions` ``kinematics``) has the base family's parameters
    followed by :data:`INPUT_NAMES`.  Not serialisable into a problem file: it is built by
    :mod:`flycas.control` from a controller.
    """

    base: Any = field(default_factory=PaperKinematics)
    actuator: str = "stroke_mean"
    family: str = field(default="actuated", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "base", kinematics_from(self.base))
        if isinstance(self.base, ActuatedKinematics):
            raise FlycasError("an actuated kinematics family cannot be actuated again")
        if self.actuator not in ACTUATORS:
            raise FlycasError(f"actuator {self.actuator!r}: expected one of {', '.join(ACTUATORS)}")

    @property
    def orders(self) -> tuple[int, int, int]:
        """The base family's waveform orders (the actuator adds inputs, not waveform coefficients)."""
        return self.base.orders

    def coefficient_names(self) -> tuple[str, ...]:
        """The base family's coefficient names followed by :data:`INPUT_NAMES`."""
        return tuple(self.base.coefficient_names()) + INPUT_NAMES

    def inputs(self, P):
        """(u_prev, u_cur, tau_a, x_p, w) from the parameter view P."""
        return P.waveform_coefficients(len(self.base.coefficient_names()), len(INPUT_NAMES))

    def angles(self, t, P):
        """(phi, theta, psi) [rad] at time t [ms] with the actuator applied (module docstring)."""
        u_prev, u_cur, tau_a, x_p, w = self.inputs(P)
        s = P.frequency * t - tau_a
        u = actuator_signal(s, u_prev, u_cur)
        if self.actuator == "pause":
            xi_p = ca.fmod(x_p - 2 * math.pi * tau_a + 4 * math.pi, 2 * math.pi)
            tw = t - u * pause_profile(2 * math.pi * s, xi_p, w)
            return self.base.angles(tw, P)
        return self.base.angles(t, _Shifted(P, {ACTUATED_FIELD[self.actuator]: u}))
