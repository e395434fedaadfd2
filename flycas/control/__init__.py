"""flycas.control: feedback with a sensing delay -- closed-loop orbits and their stability, longitudinal and in 3-D.

A discrete controller senses the body pitch, pitch rate and horizontal speed once per wing beat, and after a latency
of L wing beats moves an actuator (the stroke mean angle, the wing-pitch mean, the stroke amplitude, or a pause of
the wings at reversal), smoothly within a beat.  The closed loop is a periodic map of the fly's state, the
controller's integral and its delay line; its Floquet multipliers come from the exact sensitivities of the actuated
beat map.

Modules (one idea each):

:mod:`~flycas.control.actuators`        the actuated kinematics family and the smooth within-beat transition
:mod:`~flycas.control.controller`       the controller's parameters (user-facing names, units) and its law
:mod:`~flycas.control.beat_map`         the actuated beat map s_{k+1} = P(s_k, u_{k-1}, u_k) and A, B0, B1
:mod:`~flycas.control.closed_loop`      the augmented closed-loop matrix, its multipliers, ControlledOrbit
:mod:`~flycas.control.simulation`       the nonlinear closed loop beat by beat; recovery from a perturbation
:mod:`~flycas.control.design`           stability regions, the largest stabilising latency, optimal gains
:mod:`~flycas.control.pause`            the section-4 experiment: pitch change of a pause vs its phase
:mod:`~flycas.control.actuators3d`      3-D: asymmetric roll and yaw actuators (left/right differences)
:mod:`~flycas.control.beat_map3d`       3-D: the actuated beat map z_{k+1} = P(z_k, u_{k-1}, u_k) and A, B0, B1
:mod:`~flycas.control.closed_loop3d`    3-D: the closed-loop multipliers, the heading apart, ControlledOrbit3D
:mod:`~flycas.control.simulation3d`     3-D: the nonlinear closed loop beat by beat; recovery from a roll

In 3-D a controller also drives a roll actuator (the left/right stroke-amplitude difference) and a yaw actuator
(wing-pitch or stroke-mean difference), each with its own PID law on roll / yaw and their rates::

    c = Controller(gain_pitch=0.23, gain_pitch_rate=4.9, roll_actuator="stroke_amplitude_difference",
                   gain_roll=1.0, gain_roll_rate=10.0, latency_beats=1)
    o3 = controlled_orbit_3d(orbit, c)
    o3.multipliers, o3.modes, o3.heading_multiplier, o3.stable      # the closed loop in 3-D

Example::

    from flycas.orbit import PeriodicProblem
    from flycas.control import Controller, solve_controlled_orbit
    c = Controller(actuator="stroke_mean", gain_pitch=0.4, gain_pitch_rate=15.0, latency_beats=1)
    o = solve_controlled_orbit(PeriodicProblem(...), c)
    o.open_loop_max_abs_multiplier, o.max_abs_multiplier, o.stable
"""

from .actuators import ACTUATOR_UNITS, ACTUATORS, ActuatedKinematics, pause_limits_ms, smooth_step
from .beat_map import BeatLinearisation, linearise_beat
from .closed_loop import (ControlledOrbit, closed_loop_matrix, closed_loop_multipliers, controlled_orbit,
                          orbit_linearisation, solve_controlled_orbit)
from .controller import CONTROLLER_PARAMETERS, CONTROLLER_SPECS, Controller, ControlLaw, controller_spec
from .simulation import ClosedLoopSimulation, RecoveryResult, recovery, simulate_closed_loop
from .actuators3d import ROLL_ACTUATORS, YAW_ACTUATORS, ActuatedKinematics3D
from .beat_map3d import BeatLinearisation3D, linearise_beat_3d
from .closed_loop import augmented_matrix
from .closed_loop3d import (ClosedLoop3D, ControlledOrbit3D, attach_controller, closed_loop_3d, closed_loop_matrix_3d,
                            controlled_orbit_3d, orbit_linearisation_3d)
from .controller import ControlLaw3D
from .simulation3d import ClosedLoopSimulation3D, RollRecovery, roll_recovery, simulate_closed_loop_3d

__all__ = [
    "ACTUATORS",
    "ACTUATOR_UNITS",
    "ActuatedKinematics",
    "pause_limits_ms",
    "smooth_step",
    "BeatLinearisation",
    "linearise_beat",
    "ControlledOrbit",
    "closed_loop_matrix",
    "closed_loop_multipliers",
    "controlled_orbit",
    "orbit_linearisation",
    "solve_controlled_orbit",
    "CONTROLLER_PARAMETERS",
    "CONTROLLER_SPECS",
    "Controller",
    "ControlLaw",
    "controller_spec",
    "ClosedLoopSimulation",
    "RecoveryResult",
    "recovery",
    "simulate_closed_loop",
    "ROLL_ACTUATORS",
    "YAW_ACTUATORS",
    "ActuatedKinematics3D",
    "BeatLinearisation3D",
    "linearise_beat_3d",
    "augmented_matrix",
    "ClosedLoop3D",
    "ControlledOrbit3D",
    "attach_controller",
    "closed_loop_3d",
    "closed_loop_matrix_3d",
    "controlled_orbit_3d",
    "orbit_linearisation_3d",
    "ControlLaw3D",
    "ClosedLoopSimulation3D",
    "RollRecovery",
    "roll_recovery",
    "simulate_closed_loop_3d",
]
