"""Actuators of the 3-D model: a symmetric pitch actuator and asymmetric roll and yaw actuators, smooth within a beat.

:class:`ActuatedKinematics3D` wraps a kinematics family like :class:`~flycas.control.actuators.ActuatedKinematics`,
but with three actuator channels c = pitch, roll, yaw, each moving from its previous command to its current one
along the quintic smooth step of :mod:`flycas.control.actuators` during the beat that starts at the actuation phase
tau_a (so a wing angle and its first two time derivatives stay continuous across beats whatever the commands):

    u_c(t) = u_c,prev + (u_c,cur - u_c,prev) sigma(f t - tau_a).

The pitch channel is one of the symmetric actuators of :data:`flycas.control.actuators.ACTUATORS` (both wings alike,
as in the longitudinal model).  The roll and yaw channels are *differences* between the wings: a difference
actuator d on the internal field F moves the right wing's F by +d/2 and the left wing's by -d/2, so

    u = F_right - F_left          (the right wing's hinge is at y_B < 0; :data:`flycas.kinematics.SIDES`)

Roll (:data:`ROLL_ACTUATORS`)
    ``stroke_amplitude_difference`` [rad]: phi_m,right - phi_m,left, the left/right stroke-amplitude asymmetry fruit
    flies roll with (Beatus, Guckenheimer & Cohen, J. R. Soc. Interface 2015).
Yaw (:data:`YAW_ACTUATORS`)
    ``stroke_mean_difference`` [rad]: phi_0,right - phi_0,left (one stroke shifted forward, the other back);
    ``wing_pitch_difference`` [rad]: psi_0,right - psi_0,left, the wing-pitch (angle-of-attack) asymmetry of
    yaw turns (Ristroph et al., PNAS 2010).

Which way a positive command turns the fly is the physics' answer, measured by the beat map's sensitivities
(docs/MODEL.md, "Control in 3-D"), not a convention.  The inputs (:data:`INPUT_NAMES_3D`: the three previous
commands, the three current ones, tau_a, the pause's centre and half-width) are nine entries of the parameter
vector after the base family's coefficients, so one compiled 3-D model per (pitch, roll, yaw) actuator choice
serves every command and timing.  With all commands zero it is the base model; with the roll and yaw commands zero
the wings move alike and the model is the longitudinal actuated one (tests).  Like the longitudinal actuated family
it is a one-beat model, for t in [tau_a T, (tau_a + 1) T].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from ..errors import FlycasError
from ..kinematics_families import PaperKinematics, kinematics_from
from ..params import unknown_name_message
from .actuators import ACTUATED_FIELD, ACTUATORS, actuator_signal, pause_profile, shifted_view

__all__ = ["ROLL_ACTUATORS", "YAW_ACTUATORS", "DIFFERENCE_FIELD", "INPUT_NAMES_3D", "CHANNELS",
           "ActuatedKinematics3D", "input_values_3d", "DEFAULT_ROLL_ACTUATOR", "DEFAULT_YAW_ACTUATOR"]

CHANNELS = ("pitch", "roll", "yaw")
"""The actuator channels, in the order of the command vectors."""

ROLL_ACTUATORS = ("stroke_amplitude_difference",)
"""Actuators of the roll channel (module docstring)."""

YAW_ACTUATORS = ("stroke_mean_difference", "wing_pitch_difference")
"""Actuators of the yaw channel (module docstring)."""

DEFAULT_ROLL_ACTUATOR = "stroke_amplitude_difference"
DEFAULT_YAW_ACTUATOR = "wing_pitch_difference"

DIFFERENCE_FIELD = {"stroke_amplitude_difference": "stroke_amplitude", "stroke_mean_difference": "stroke_mean",
                    "wing_pitch_difference": "wing_pitch_mean"}
"""The internal parameter field whose right-minus-left difference each asymmetric actuator sets."""

INPUT_NAMES_3D = ("pitch_previous", "roll_previous", "yaw_previous", "pitch_current", "roll_current", "yaw_current",
                  "actuation_phase", "pause_phase", "pause_half_width")
"""Names of the 3-D actuated model's extra parameters (internal units: rad, or ms for a pause; tau_a in beats;
the pause's centre and half-width in rad of wing phase)."""

_SIGN = {"right": 1.0, "left": -1.0}


def input_values_3d(u_prev, u_cur, actuation_phase: float, pause_phase: float = math.pi / 2,
                    pause_half_width: float = math.pi / 6) -> list[float]:
    """The 3-D actuated model's extra parameters (:data:`INPUT_NAMES_3D`) from the (pitch, roll, yaw) commands."""
    a, b = [float(v) for v in u_prev], [float(v) for v in u_cur]
    if len(a) != 3 or len(b) != 3:
        raise FlycasError(f"3-D actuator commands: expected 3 entries (pitch, roll, yaw), got {len(a)} and {len(b)}")
    return a + b + [float(actuation_phase), float(pause_phase), float(pause_half_width)]


@dataclass(frozen=True)
class ActuatedKinematics3D:
    """A kinematics family with a pitch, a roll and a yaw actuator (module docstring).

    Parameters
    ----------
    base : kinematics family
        The family that is actuated (default: the paper's eqs 2.17-2.19).
    pitch : str
        Symmetric actuator of the pitch channel (:data:`flycas.control.actuators.ACTUATORS`).
    roll : str
        One of :data:`ROLL_ACTUATORS`.
    yaw : str
        One of :data:`YAW_ACTUATORS`.

    The two wings move differently (``side_angles``), so the family drives the 3-D model only
    (``asymmetric = True``; :func:`flycas.phase.fly_ode` refuses it).
    """

    base: Any = field(default_factory=PaperKinematics)
    pitch: str = "stroke_mean"
    roll: str = DEFAULT_ROLL_ACTUATOR
    yaw: str = DEFAULT_YAW_ACTUATOR
    family: str = field(default="actuated_3d", init=False)
    asymmetric: bool = field(default=True, init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "base", kinematics_from(self.base))
        if getattr(self.base, "family", "") in ("actuated", "actuated_3d"):
            raise FlycasError("an actuated kinematics family cannot be actuated again")
        for name, value, allowed in (("pitch actuator", self.pitch, ACTUATORS),
                                     ("roll actuator", self.roll, ROLL_ACTUATORS),
                                     ("yaw actuator", self.yaw, YAW_ACTUATORS)):
            if value not in allowed:
                raise FlycasError(unknown_name_message(value, allowed, name))

    @property
    def orders(self) -> tuple[int, int, int]:
        """The base family's waveform orders (the actuators add inputs, not waveform coefficients)."""
        return self.base.orders

    def coefficient_names(self) -> tuple[str, ...]:
        """The base family's coefficient names followed by :data:`INPUT_NAMES_3D`."""
        return tuple(self.base.coefficient_names()) + INPUT_NAMES_3D

    def inputs(self, P):
        """The nine inputs (:data:`INPUT_NAMES_3D`) from the parameter view P."""
        return P.waveform_coefficients(len(self.base.coefficient_names()), len(INPUT_NAMES_3D))

    def side_angles(self, t, P, side: str):
        """(phi, theta, psi) [rad] of wing ``side`` at time t [ms] with the actuators applied (module docstring)."""
        v = self.inputs(P)
        u_prev, u_cur, tau_a, x_p, w = v[0:3], v[3:6], v[6], v[7], v[8]
        s = P.frequency * t - tau_a
        u = [actuator_signal(s, a, b) for a, b in zip(u_prev, u_cur)]
        sign = _SIGN[side]
        shifts: dict = {}
        tw = t
        if self.pitch == "pause":
            xi_p = ca.fmod(x_p - 2 * math.pi * tau_a + 4 * math.pi, 2 * math.pi)
            tw = t - u[0] * pause_profile(2 * math.pi * s, xi_p, w)
        else:
            shifts[ACTUATED_FIELD[self.pitch]] = u[0]
        for fld, d in ((DIFFERENCE_FIELD[self.roll], sign * u[1] / 2), (DIFFERENCE_FIELD[self.yaw], sign * u[2] / 2)):
            shifts[fld] = shifts[fld] + d if fld in shifts else d
        return self.base.angles(tw, shifted_view(P, shifts))

    def angles(self, t, P):
        """The right wing's angles (what a one-wing, symmetric model would use; the 3-D model asks each wing's
        :meth:`side_angles`)."""
        return self.side_angles(t, P, "right")
