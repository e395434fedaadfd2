"""The discrete, delayed pitch controller: its parameters (user-facing names and units) and its law.

Once per wing beat the controller senses the body pitch theta_b, the pitch rate omega_y and the horizontal velocity
v_x at the *sensing phase* tau_m of the beat (``controller_sensing_phase_deg``; phase 0 is the Poincare section,
w t = 0 mod 2 pi), forms the deviations eps = (theta_b - theta_b*, omega_y - omega_y*, v_x - v_x*) from its set point
(the periodic orbit's own values at that phase), and after a latency of L wing beats (``controller_latency_beats``,
L >= 0, fractional allowed) starts moving the actuator (:mod:`flycas.control.actuators`) to

    u = K_theta eps_theta + K_omega eps_omega + K_v eps_vx + K_I sum_{i <= j} T eps_theta,i        (PID law)

(j the beat sensed, T = 1/f the wing-beat period; the sum is the rectangle rule for int eps_theta dt).  The change
takes one wing beat, along the smooth step of :mod:`flycas.control.actuators`, starting at the *actuation phase*
tau_a = frac(tau_m + L).  The sign is u = +K eps: a positive gain raises the actuator when the sensed quantity is
above its set point.  Which sign stabilises is the physics' answer, not a convention (for ``stroke_mean`` a body
tilted forward, theta_b > 0, is righted by moving the stroke forward: docs/MODEL.md, "Control").

User-facing parameters (:data:`CONTROLLER_SPECS`; A is the actuator's unit, deg or ms, :data:`ACTUATOR_UNITS`):

=================================  ==========  =====================================================================
controller_gain_pitch              A/deg       K_theta
controller_gain_pitch_rate         A ms/deg    K_omega (per deg/ms of pitch rate)
controller_gain_pitch_integral     A/(deg ms)  K_I (per deg ms of integrated pitch deviation)
controller_gain_velocity_x         A/(m/s)     K_v
controller_latency_beats           beats       L: from sensing to the start of the actuator's change
controller_sensing_phase_deg       deg         tau_m: wing phase w t of the measurement within the beat
controller_pause_phase_deg         deg         wing phase of the pause centre (actuator 'pause')
controller_pause_width_deg         deg         half-width of the pause (actuator 'pause')
=================================  ==========  =====================================================================

Timing, in beats that start at the actuation phase tau_a: the measurement of beat j is taken at the offset
theta_m = frac(-L) into it and acts on beat j + d, d = ceil(L) (d = L for an integer L, with theta_m = 0).  A
controller with K_I = 0 has no integrator state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

from ..errors import FlycasError
from ..params import ParamSpec, unknown_name_message
from .actuators import ACTUATOR_UNITS, ACTUATORS, ActuatedKinematics

__all__ = ["Controller", "ControlLaw", "CONTROLLER_SPECS", "CONTROLLER_PARAMETERS", "SENSED_NAMES",
           "SENSED_UNITS", "controller_spec", "is_controller_parameter", "MAX_LATENCY_BEATS"]

MAX_LATENCY_BEATS = 20.0
"""The largest latency accepted [wing beats]."""

SENSED_NAMES = ("theta_b", "omega_y", "v_x")
"""What the controller senses, in this order (internal units rad, rad/ms, m/s)."""

SENSED_UNITS = ("rad", "rad/ms", "m/s")

_DEG = math.pi / 180.0


def _c(name, fld, unit, default, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False, doc=""):
    return ParamSpec(name, "controller", fld, unit, 1.0, default, lo, hi, lo_open, hi_open, doc)


CONTROLLER_SPECS: tuple[ParamSpec, ...] = (
    _c("controller_gain_pitch", "gain_pitch", "A/deg", 0.0, -1e6, 1e6,
       doc="K_theta: actuator change per deg of pitch deviation (A: deg, or ms for the pause)"),
    _c("controller_gain_pitch_rate", "gain_pitch_rate", "A ms/deg", 0.0, -1e6, 1e6,
       doc="K_omega: actuator change per deg/ms of pitch-rate deviation"),
    _c("controller_gain_pitch_integral", "gain_pitch_integral", "A/(deg ms)", 0.0, -1e6, 1e6,
       doc="K_I: actuator change per deg ms of integrated pitch deviation"),
    _c("controller_gain_velocity_x", "gain_velocity_x", "A/(m/s)", 0.0, -1e6, 1e6,
       doc="K_v: actuator change per m/s of horizontal-velocity deviation"),
    _c("controller_latency_beats", "latency_beats", "beats", 1.0, 0.0, MAX_LATENCY_BEATS,
       doc="L: wing beats from the measurement to the start of the actuator's change (fractional allowed)"),
    _c("controller_sensing_phase_deg", "sensing_phase_deg", "deg", 0.0, 0.0, 360.0, hi_open=True,
       doc="wing phase w t at which the controller senses, once per beat"),
    _c("controller_pause_phase_deg", "pause_phase_deg", "deg", 90.0, 0.0, 360.0, hi_open=True,
       doc="wing phase w t of the pause centre (90: the front-most stroke reversal); actuator 'pause' only"),
    _c("controller_pause_width_deg", "pause_width_deg", "deg", 30.0, 0.0, 90.0, lo_open=True,
       doc="half-width of the pause in wing phase; actuator 'pause' only"),
)

CONTROLLER_PARAMETERS: tuple[str, ...] = tuple(s.name for s in CONTROLLER_SPECS)
"""User-facing names of the controller's numeric parameters (usable with ``--set`` and as sweep axes)."""

_BY_NAME = {s.name: s for s in CONTROLLER_SPECS}


def is_controller_parameter(name: str) -> bool:
    return name in _BY_NAME


def controller_spec(name: str) -> ParamSpec:
    """The :class:`~flycas.params.ParamSpec` of a controller parameter; unknown names raise with a suggestion."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise FlycasError(unknown_name_message(name, CONTROLLER_PARAMETERS, "controller parameter")) from None


@dataclass(frozen=True)
class ControlLaw:
    """The controller in internal units, as the closed-loop map uses it.

    Attributes
    ----------
    K : (3,) gains on (theta_b [rad], omega_y [rad/ms], v_x [m/s]) deviations, in internal actuator units (rad or
        ms) per internal unit
    K_I : gain on T sum eps_theta [actuator unit per rad ms]; 0 means no integrator state
    delay : d, whole beats from the beat sensed to the beat acted on
    sensing_offset : theta_m, offset of the measurement into its beat [fraction of a beat]
    actuation_phase : tau_a [fraction of a beat]: where the beats of the closed-loop map start
    pause_phase, pause_half_width : the pause's centre (wing phase) and half-width [rad] (actuator 'pause'; the
        defaults pi/2, pi/6 otherwise, unused)
    """

    K: tuple[float, float, float]
    K_I: float
    delay: int
    sensing_offset: float
    actuation_phase: float
    pause_phase: float = math.pi / 2
    pause_half_width: float = math.pi / 6

    @property
    def has_integrator(self) -> bool:
        return self.K_I != 0.0


def _timing(latency: float, sensing_phase: float) -> tuple[int, float, float]:
    """(d, theta_m, tau_a) of a latency L [beats] and a sensing phase tau_m [beats] (module docstring)."""
    n = round(latency)
    if abs(latency - n) <= 1e-12:
        latency = float(n)
    tau_a = (sensing_phase + latency) % 1.0
    offset = (-latency) % 1.0
    if offset > 1.0 - 1e-12:
        offset = 0.0
    if tau_a > 1.0 - 1e-12:
        tau_a = 0.0
    d = int(math.ceil(latency - 1e-12))
    return d, offset, tau_a


@dataclass(frozen=True)
class Controller:
    """A discrete, delayed PID controller of body pitch (module docstring).  Values in user units.

    Attributes
    ----------
    actuator : one of :data:`flycas.control.actuators.ACTUATORS`
    gain_pitch, gain_pitch_rate, gain_pitch_integral, gain_velocity_x : the gains [A/deg, A ms/deg, A/(deg ms),
        A/(m/s)], A the actuator's unit (:data:`ACTUATOR_UNITS`: deg, or ms for the pause)
    latency_beats : L [beats]
    sensing_phase_deg, pause_phase_deg, pause_width_deg : [deg]

    Examples
    --------
    >>> from flycas.control import Controller
    >>> c = Controller.from_dict({"controller_gain_pitch": 0.5, "controller_latency_beats": 1})
    >>> c.law().delay, c.to_dict()["controller_gain_pitch"]
    (1, 0.5)
    """

    actuator: str = "stroke_mean"
    gain_pitch: float = 0.0
    gain_pitch_rate: float = 0.0
    gain_pitch_integral: float = 0.0
    gain_velocity_x: float = 0.0
    latency_beats: float = 1.0
    sensing_phase_deg: float = 0.0
    pause_phase_deg: float = 90.0
    pause_width_deg: float = 30.0

    def __post_init__(self) -> None:
        if self.actuator not in ACTUATORS:
            close = unknown_name_message(self.actuator, ACTUATORS, "actuator")
            raise FlycasError(close)
        for sp in CONTROLLER_SPECS:
            object.__setattr__(self, sp.field, sp.check(getattr(self, sp.field)))

    # --- user-facing names --------------------------------------------------------------------------------
    def get(self, name: str) -> float:
        """A parameter by its user-facing name (user units)."""
        return float(getattr(self, controller_spec(name).field))

    def to_dict(self) -> dict[str, Any]:
        """{'actuator': ..., user-facing name: value, ...} (JSON-ready), with the actuator's unit."""
        out: dict[str, Any] = {"actuator": self.actuator, "actuator_unit": ACTUATOR_UNITS[self.actuator]}
        out.update({sp.name: float(getattr(self, sp.field)) for sp in CONTROLLER_SPECS})
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], where: str = "") -> "Controller":
        """From user-facing names (and ``actuator``); ``actuator_unit`` (as written by :meth:`to_dict`) is checked."""
        values = dict(values)
        actuator = values.pop("actuator", "stroke_mean")
        unit = values.pop("actuator_unit", None)
        if not isinstance(actuator, str):
            raise FlycasError(f"{where}actuator = {actuator!r}: expected one of {', '.join(ACTUATORS)}")
        if actuator not in ACTUATORS:
            raise FlycasError(where + unknown_name_message(actuator, ACTUATORS, "actuator"))
        if unit is not None and unit != ACTUATOR_UNITS[actuator]:
            raise FlycasError(f"{where}actuator_unit = {unit!r} does not match actuator {actuator!r}")
        return cls(actuator=actuator).with_values(_where=where, **values)

    def with_values(self, _where: str = "", **user_values: Any) -> "Controller":
        """A copy with parameters replaced by user-facing name (unknown names raise with a suggestion)."""
        kw = {}
        for name, value in user_values.items():
            if name not in _BY_NAME:
                raise FlycasError(_where + unknown_name_message(name, CONTROLLER_PARAMETERS, "controller parameter"))
            sp = _BY_NAME[name]
            kw[sp.field] = sp.check(value, where=_where)
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d.update(kw)
        return Controller(**d)

    # --- internal ----------------------------------------------------------------------------------------
    @property
    def actuator_scale(self) -> float:
        """Internal actuator units per user unit (pi/180 for the angle actuators, 1 for the pause in ms)."""
        return 1.0 if self.actuator == "pause" else _DEG

    def law(self) -> ControlLaw:
        """The law in internal units (gains converted from user units; timing from the latency and phase)."""
        a = self.actuator_scale
        K = (self.gain_pitch * a / _DEG, self.gain_pitch_rate * a / _DEG, self.gain_velocity_x * a)
        d, offset, tau_a = _timing(self.latency_beats, self.sensing_phase_deg / 360.0)
        pause = ((self.pause_phase_deg * _DEG, self.pause_width_deg * _DEG) if self.actuator == "pause" else
                 (math.pi / 2, math.pi / 6))
        return ControlLaw(tuple(float(k) for k in K), float(self.gain_pitch_integral * a / _DEG), d, offset, tau_a,
                          *pause)

    def kinematics(self, base) -> ActuatedKinematics:
        """The actuated kinematics family for a base family (one model per actuator: the pause's centre and width are
        inputs, :data:`flycas.control.actuators.INPUT_NAMES`)."""
        return ActuatedKinematics(base, self.actuator)

    @property
    def gains_zero(self) -> bool:
        return not np.any([self.gain_pitch, self.gain_pitch_rate, self.gain_pitch_integral, self.gain_velocity_x])
