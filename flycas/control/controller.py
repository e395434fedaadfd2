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

=================================  ============  ===================================================================
controller_gain_pitch              A/deg         K_theta
controller_gain_pitch_rate         A ms/deg      K_omega (per deg/ms of pitch rate)
controller_gain_pitch_integral     A/(deg ms)    K_I (per deg ms of integrated pitch deviation)
controller_gain_velocity_x         A/(m/s)       K_v
controller_latency_beats           beats         L: from sensing to the start of the actuator's change
controller_sensing_phase_deg       deg           tau_m: wing phase w t of the measurement within the beat
controller_pause_phase_deg         deg           wing phase of the pause centre (actuator 'pause')
controller_pause_width_deg         deg           half-width of the pause (actuator 'pause')
controller_gain_roll               deg/deg       K_phi: roll actuator change per deg of roll deviation (3-D)
controller_gain_roll_rate          deg ms/deg    K_p: per deg/ms of roll-rate deviation
controller_gain_roll_integral      deg/(deg ms)  K_I,phi: per deg ms of integrated roll deviation
controller_gain_yaw                deg/deg       K_psi: yaw actuator change per deg of yaw (heading) deviation (3-D)
controller_gain_yaw_rate           deg ms/deg    K_r: per deg/ms of yaw-rate deviation
controller_gain_yaw_integral       deg/(deg ms)  K_I,psi: per deg ms of integrated yaw deviation
=================================  ============  ===================================================================

In 3-D (:mod:`flycas.control.closed_loop3d`) a controller may also drive a roll and a yaw actuator
(``roll_actuator``, ``yaw_actuator``: the asymmetric actuators of :mod:`flycas.control.actuators3d`, deg), each with
its own PID law on its own angle and body rate, sensed like the pitch
(:data:`flycas.control.beat_map3d.SENSED_NAMES_3D`), with the same latency and timing:

    u_roll = K_phi eps_phi + K_p eps_p + K_I,phi sum T eps_phi,    u_yaw = K_psi eps_psi + K_r eps_r + K_I,psi sum T eps_psi

A controller with a roll or yaw actuator is a 3-D controller (:attr:`Controller.three_d`): its closed loop is the
3-D one.  A roll (yaw) gain needs the roll (yaw) actuator.  A controller that senses yaw (K_psi or K_I,psi nonzero)
holds the heading; otherwise the heading mode stays neutral.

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
from .actuators3d import DEFAULT_ROLL_ACTUATOR, DEFAULT_YAW_ACTUATOR, ROLL_ACTUATORS, YAW_ACTUATORS, \
    ActuatedKinematics3D

__all__ = ["Controller", "ControlLaw", "ControlLaw3D", "CONTROLLER_SPECS", "CONTROLLER_PARAMETERS", "SENSED_NAMES",
           "SENSED_UNITS", "controller_spec", "is_controller_parameter", "MAX_LATENCY_BEATS", "THREE_D_SPECS",
           "ROLL_SPECS", "YAW_SPECS"]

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
    _c("controller_gain_roll", "gain_roll", "deg/deg", 0.0, -1e6, 1e6,
       doc="K_phi: roll actuator change per deg of roll deviation (3-D; needs roll_actuator)"),
    _c("controller_gain_roll_rate", "gain_roll_rate", "deg ms/deg", 0.0, -1e6, 1e6,
       doc="K_p: roll actuator change per deg/ms of roll-rate deviation (3-D)"),
    _c("controller_gain_roll_integral", "gain_roll_integral", "deg/(deg ms)", 0.0, -1e6, 1e6,
       doc="K_I,phi: roll actuator change per deg ms of integrated roll deviation (3-D)"),
    _c("controller_gain_yaw", "gain_yaw", "deg/deg", 0.0, -1e6, 1e6,
       doc="K_psi: yaw actuator change per deg of yaw (heading) deviation (3-D; needs yaw_actuator)"),
    _c("controller_gain_yaw_rate", "gain_yaw_rate", "deg ms/deg", 0.0, -1e6, 1e6,
       doc="K_r: yaw actuator change per deg/ms of yaw-rate deviation (3-D)"),
    _c("controller_gain_yaw_integral", "gain_yaw_integral", "deg/(deg ms)", 0.0, -1e6, 1e6,
       doc="K_I,psi: yaw actuator change per deg ms of integrated yaw deviation (3-D)"),
)

ROLL_SPECS = ("controller_gain_roll", "controller_gain_roll_rate", "controller_gain_roll_integral")
YAW_SPECS = ("controller_gain_yaw", "controller_gain_yaw_rate", "controller_gain_yaw_integral")
THREE_D_SPECS = ROLL_SPECS + YAW_SPECS
"""The 3-D controller's parameters (written to files only by 3-D controllers)."""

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
    roll_actuator: str | None = None
    yaw_actuator: str | None = None
    gain_roll: float = 0.0
    gain_roll_rate: float = 0.0
    gain_roll_integral: float = 0.0
    gain_yaw: float = 0.0
    gain_yaw_rate: float = 0.0
    gain_yaw_integral: float = 0.0

    def __post_init__(self) -> None:
        if self.actuator not in ACTUATORS:
            close = unknown_name_message(self.actuator, ACTUATORS, "actuator")
            raise FlycasError(close)
        for key, value, allowed in (("roll_actuator", self.roll_actuator, ROLL_ACTUATORS),
                                    ("yaw_actuator", self.yaw_actuator, YAW_ACTUATORS)):
            if value is not None and value not in allowed:
                raise FlycasError(unknown_name_message(value, allowed, key))
        for sp in CONTROLLER_SPECS:
            object.__setattr__(self, sp.field, sp.check(getattr(self, sp.field)))
        for names, act, key, default in ((ROLL_SPECS, self.roll_actuator, "roll_actuator", DEFAULT_ROLL_ACTUATOR),
                                         (YAW_SPECS, self.yaw_actuator, "yaw_actuator", DEFAULT_YAW_ACTUATOR)):
            bad = [n for n in names if act is None and getattr(self, _BY_NAME[n].field) != 0.0]
            if bad:
                allowed = ROLL_ACTUATORS if key == "roll_actuator" else YAW_ACTUATORS
                raise FlycasError(f"{bad[0]} = {getattr(self, _BY_NAME[bad[0]].field):g} needs a {key.split('_')[0]} "
                                  f"actuator: add {key} = {default!r} to the [controller] section ({key.split('_')[0]}"
                                  f" actuators: {', '.join(allowed)})")

    # --- user-facing names --------------------------------------------------------------------------------
    def get(self, name: str) -> float:
        """A parameter by its user-facing name (user units)."""
        return float(getattr(self, controller_spec(name).field))

    def to_dict(self) -> dict[str, Any]:
        """{'actuator': ..., user-facing name: value, ...} (JSON-ready), with the actuator's unit; a 3-D controller
        adds its roll and yaw actuators and gains (a longitudinal one writes exactly what it always did)."""
        out: dict[str, Any] = {"actuator": self.actuator, "actuator_unit": ACTUATOR_UNITS[self.actuator]}
        out.update({sp.name: float(getattr(self, sp.field)) for sp in CONTROLLER_SPECS
                    if self.three_d or sp.name not in THREE_D_SPECS})
        if self.three_d:
            out.update(roll_actuator=self.roll_actuator, yaw_actuator=self.yaw_actuator)
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], where: str = "") -> "Controller":
        """From user-facing names (and ``actuator``, ``roll_actuator``, ``yaw_actuator``); ``actuator_unit`` (as
        written by :meth:`to_dict`) is checked."""
        values = dict(values)
        actuator = values.pop("actuator", "stroke_mean")
        unit = values.pop("actuator_unit", None)
        if not isinstance(actuator, str):
            raise FlycasError(f"{where}actuator = {actuator!r}: expected one of {', '.join(ACTUATORS)}")
        if actuator not in ACTUATORS:
            raise FlycasError(where + unknown_name_message(actuator, ACTUATORS, "actuator"))
        if unit is not None and unit != ACTUATOR_UNITS[actuator]:
            raise FlycasError(f"{where}actuator_unit = {unit!r} does not match actuator {actuator!r}")
        sides = {}
        for key, allowed in (("roll_actuator", ROLL_ACTUATORS), ("yaw_actuator", YAW_ACTUATORS)):
            v = values.pop(key, None)
            if v is not None and (not isinstance(v, str) or v not in allowed):
                raise FlycasError(where + (unknown_name_message(v, allowed, key) if isinstance(v, str) else
                                           f"{key} = {v!r}: expected one of {', '.join(allowed)}"))
            sides[key] = v
        gains3 = {k: values.pop(k) for k in list(values) if k in THREE_D_SPECS}
        base = cls(actuator=actuator, **sides).with_values(_where=where, **values)
        return base.with_values(_where=where, **gains3)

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

    # --- 3-D ---------------------------------------------------------------------------------------------------
    @property
    def three_d(self) -> bool:
        """A 3-D controller: it drives a roll or a yaw actuator (its closed loop is the 3-D one)."""
        return self.roll_actuator is not None or self.yaw_actuator is not None

    @property
    def senses_heading(self) -> bool:
        """It feeds the yaw angle (the heading) back, so the heading mode is not neutral."""
        return self.yaw_actuator is not None and (self.gain_yaw != 0.0 or self.gain_yaw_integral != 0.0)

    def kinematics_3d(self, base) -> ActuatedKinematics3D:
        """The 3-D actuated family for a base family: the pitch actuator and the roll and yaw actuators (the defaults
        of :mod:`flycas.control.actuators3d` for a channel the controller does not drive, at zero command, so that one
        compiled model serves controllers with and without it)."""
        return ActuatedKinematics3D(base, self.actuator, self.roll_actuator or DEFAULT_ROLL_ACTUATOR,
                                    self.yaw_actuator or DEFAULT_YAW_ACTUATOR)

    def law_3d(self) -> "ControlLaw3D":
        """The 3-D law in internal units: the channels the controller drives (pitch always; roll, yaw with their
        actuators), the sensed quantities they use, the gain matrices and the timing."""
        base = self.law()
        channels = [0] + ([1] if self.roll_actuator else []) + ([2] if self.yaw_actuator else [])
        sensed = [i for c in channels for i in _SENSED_OF_CHANNEL[c]]
        K, KI = np.zeros((len(channels), len(sensed))), np.zeros((len(channels), len(sensed)))
        K[0, :3], KI[0, 0] = base.K, base.K_I
        # the roll and yaw actuators are angles in deg: deg/deg, deg ms/deg, deg/(deg ms) are the same numbers in rad
        gains = {1: (self.gain_roll, self.gain_roll_rate, self.gain_roll_integral),
                 2: (self.gain_yaw, self.gain_yaw_rate, self.gain_yaw_integral)}
        for row, c in enumerate(channels[1:], start=1):
            angle, rate = (sensed.index(i) for i in _SENSED_OF_CHANNEL[c])
            K[row, angle], K[row, rate], KI[row, angle] = gains[c]
        return ControlLaw3D(tuple(channels), tuple(sensed), K, KI, base.delay, base.sensing_offset,
                            base.actuation_phase, base.pause_phase, base.pause_half_width, self.senses_heading)


_SENSED_OF_CHANNEL = {0: (0, 1, 2), 1: (3, 4), 2: (5, 6)}
"""The sensed quantities (indices into SENSED_NAMES_3D) each actuator channel's law uses: pitch (theta_b, omega_y,
v_x), roll (phi_b, omega_x), yaw (psi_b, omega_z)."""


@dataclass(frozen=True, eq=False)
class ControlLaw3D:
    """The 3-D controller in internal units (:meth:`Controller.law_3d`).

    Attributes
    ----------
    channels : the actuator channels driven (indices into (pitch, roll, yaw))
    sensed : the sensed quantities used (indices into :data:`flycas.control.beat_map3d.SENSED_NAMES_3D`)
    K, K_I : (len(channels), len(sensed)) gains and integral gains [internal actuator unit per internal unit]; the
        law is u = K y_{k-d} + K_I (E_k + T y_{k-d}) with E_{k+1} = E_k + T y_{k-d} on the integrated quantities
    delay, sensing_offset, actuation_phase, pause_phase, pause_half_width : as :class:`ControlLaw`
    senses_heading : the yaw angle is fed back (the heading mode is not neutral)
    """

    channels: tuple
    sensed: tuple
    K: np.ndarray
    K_I: np.ndarray
    delay: int
    sensing_offset: float
    actuation_phase: float
    pause_phase: float
    pause_half_width: float
    senses_heading: bool
