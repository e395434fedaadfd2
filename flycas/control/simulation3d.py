"""The nonlinear 3-D closed loop, beat by beat: growth and decay of small perturbations, recovery from large rolls.

Each wing beat of the 3-D fly (the 13-state model, quaternion attitude) is integrated by CVODES (tight tolerances)
on the actuated 3-D model of :mod:`flycas.control.actuators3d`, the three actuator channels moving from u_{k-1} to
u_k; between beats the controller of :meth:`flycas.control.Controller.law_3d` runs in ordinary arithmetic: it senses
the Tait-Bryan angles, body rates and forward speed (:data:`flycas.control.beat_map3d.SENSED_NAMES_3D`, from the
quaternion state by :func:`flycas.states.full_to_minimal`) at the sensing offset of every beat, keeps the last d
measurements and the integrals, and issues

    u_k = K y_{k-d} + K_I (E_k + T y_{k-d}),     E_{k+1} = E_k + T y_{k-d}

with y the deviation from the set point -- the orbit's own sensed values -- the yaw deviation taken in (-180, 180]
deg.  Before the perturbation the controller is at rest.  This is the nonlinear counterpart of
:func:`flycas.control.closed_loop3d.closed_loop_matrix_3d` (a different integrator, the quaternion model instead of the
minimal coordinates, the law written out here): for small perturbations the lateral deviations grow or decay like
the lateral modes' max |mu|^k (tests).

A roll perturbation turns the body about its x_B axis by ``roll_deg`` at the start of a beat, keeping the velocity
of its centre of mass and its body rates (in minimal coordinates: phi_b += roll, nothing else).
:func:`roll_recovery` times the return of the roll angle (Beatus, Guckenheimer & Cohen 2015 measured 30 +- 7 ms for
perturbations up to 100 deg in fruit flies).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import FlycasError
from ..states import HEADING_INDEX, LATERAL_MINIMAL, full_to_minimal, minimal_to_full
from .actuators import pause_limits_ms
from .actuators3d import input_values_3d
from .beat_map3d import SENSED_INDEX_3D, actuated_options_3d
from .closed_loop3d import orbit_linearisation_3d
from .controller import Controller
from .simulation import beat_integrator, prony_rate, recovery_time

__all__ = ["ClosedLoopSimulation3D", "simulate_closed_loop_3d", "RollRecovery", "roll_recovery",
           "beat_integrator_3d", "MINIMAL_SCALE"]

MINIMAL_SCALE = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.02, 0.02, 0.02])
"""Typical magnitudes of the minimal coordinates (m/s, rad, rad/ms; :data:`flycas.states.MINIMAL_3D_NAMES`)."""

_ROLL = 3


def beat_integrator_3d(options, grid: tuple[float, ...], rtol: float, atol: float, backend: str):
    """CVODES over one beat of the actuated 3-D model (:func:`flycas.control.simulation.beat_integrator` of kind
    '3d'): (x0[13], p = [params; inputs; t0]) -> states at the phases ``grid``; inputs as
    :func:`flycas.control.actuators3d.input_values_3d`, t0 = tau_a T."""
    return beat_integrator(options, grid, rtol, atol, backend, "3d")


def _wrap(angle):
    """An angle [rad] in (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2 * math.pi)


@dataclass
class ClosedLoopSimulation3D:
    """A nonlinear 3-D closed-loop simulation (module docstring).

    Attributes
    ----------
    t : (n,) times [ms] from the start of the first beat: ``samples_per_beat`` per beat
    minimal : (n, 9) the minimal coordinates at ``t``;  reference : (n, 9) the unperturbed orbit's
    section : (beats + 1, 9) the minimal coordinates at the start of every beat;  section_reference : (9,)
    commands : (beats, 3) the (pitch, roll, yaw) commands reached at the end of beat k [internal units]
    measurements : (beats, ny) the sensed deviations the law used (the controller's sensed quantities)
    controller, period, success, message, wall_time_s, samples_per_beat
    """

    t: np.ndarray
    minimal: np.ndarray
    reference: np.ndarray
    section: np.ndarray
    section_reference: np.ndarray
    commands: np.ndarray
    measurements: np.ndarray
    controller: Controller
    period: float
    success: bool
    message: str
    wall_time_s: float
    samples_per_beat: int = 20
    extra: dict = field(default_factory=dict)

    @property
    def roll_deviation_deg(self) -> np.ndarray:
        """(n,) phi_b(t) - phi_b*(t) [deg]."""
        return np.degrees(self.minimal[:, _ROLL] - self.reference[:, _ROLL])

    @property
    def section_deviation(self) -> np.ndarray:
        """(beats + 1, 9) the deviation at the start of every beat over :data:`MINIMAL_SCALE` (yaw wrapped)."""
        d = self.section - self.section_reference
        d[:, HEADING_INDEX] = [_wrap(a) for a in d[:, HEADING_INDEX]]
        return d / MINIMAL_SCALE

    def fitted_rate(self, start: int, stop: int | None = None, order: int = 4, heading: bool = False) -> float:
        """Growth rate per beat ln max|mu| fitted (:func:`flycas.control.simulation.prony_rate`) to the lateral
        section deviations (v_y, phi_b, omega_x, omega_z; with ``heading`` also psi_b) of beats ``start``..``stop``.
        Without the heading the neutral heading mode does not enter (nothing else depends on psi)."""
        cols = [i for i in LATERAL_MINIMAL if heading or i != HEADING_INDEX]
        return prony_rate(self.section_deviation[start:stop, cols], order)

    def to_dict(self) -> dict:
        return {"success": bool(self.success), "message": self.message, "controller": self.controller.to_dict(),
                "period_ms": self.period, "t_ms": [float(v) for v in self.t],
                "roll_deviation_deg": [float(v) for v in self.roll_deviation_deg],
                "commands": self.commands.tolist(), "wall_time_s": self.wall_time_s}


def simulate_closed_loop_3d(orbit, controller: Controller, beats: int = 30, roll_deg: float = 0.0,
                            deviation=None, samples_per_beat: int = 20, rtol: float = 1e-11, atol: float = 1e-13,
                            backend: str | None = None, steps: int | None = None) -> ClosedLoopSimulation3D:
    """Simulate the controlled fly in 3-D for ``beats`` beats from the orbit perturbed at the start of the first beat.

    Parameters
    ----------
    orbit : PeriodicOrbit (open loop, solved)
    controller : Controller (its pitch channel, and its roll and yaw channels if it has their actuators)
    beats : number of wing beats
    roll_deg : roll perturbation [deg] (module docstring)
    deviation : optional (9,) perturbation of the minimal coordinates (:data:`flycas.states.MINIMAL_3D_NAMES`)
    samples_per_beat : output samples per beat (the sensing instant is always one of the integrator's outputs)
    rtol, atol : CVODES tolerances
    backend : 'c' or 'vm' (default: the orbit's)
    steps : a uniform RK4 grid for the orbit's state at the actuation phase (as for the linearisation)
    """
    if not orbit.success:
        raise FlycasError("simulate_closed_loop_3d needs a solved orbit (orbit.success is False)")
    if not (isinstance(beats, (int, np.integer)) and beats >= 1):
        raise FlycasError(f"beats = {beats!r}: expected an integer >= 1")
    if not (isinstance(samples_per_beat, (int, np.integer)) and samples_per_beat >= 1):
        raise FlycasError(f"samples_per_beat = {samples_per_beat!r}: expected an integer >= 1")
    backend = backend or orbit.backend
    law = controller.law_3d()
    lin = orbit_linearisation_3d(orbit, controller, steps, backend)
    opts = actuated_options_3d(orbit.model_options, controller.kinematics_3d(orbit.model_options.kinematics))
    theta_m = law.sensing_offset
    grid = sorted({k / samples_per_beat for k in range(1, samples_per_beat + 1)} | ({theta_m} if theta_m > 0 else set()))
    i_sense = grid.index(theta_m) if theta_m > 0 else None
    F = beat_integrator_3d(opts, tuple(grid), float(rtol), float(atol), backend)
    T = orbit.params.period
    pv = orbit.params.to_vector()
    t0 = law.actuation_phase * T
    lo, hi = pause_limits_ms(orbit.params.get("frequency_hz"), law.pause_half_width)
    sensed = [SENSED_INDEX_3D[j] for j in law.sensed]
    y_set = lin.y_sensed[list(law.sensed)]
    yaw_col = [c for c, j in enumerate(law.sensed) if j == 5]

    def measure(x):
        y = full_to_minimal(x)[sensed] - y_set
        for c in yaw_col:
            y[c] = _wrap(y[c])
        return y

    def inputs(a, b):
        return input_values_3d(a, b, law.actuation_phase, law.pause_phase, law.pause_half_width)

    z_ref = lin.z_section.copy()
    z0 = z_ref.copy()
    z0[_ROLL] += math.radians(roll_deg)
    if deviation is not None:
        dev = np.asarray(deviation, dtype=float).ravel()
        if dev.shape != (9,):
            raise FlycasError(f"deviation: expected 9 entries ({', '.join(('v_x', 'v_y', 'v_z', 'phi_b', 'theta_b'))}"
                              f", ...), got {dev.size}")
        z0 = z0 + dev
    x, x_ref0 = minimal_to_full(z0), minimal_to_full(z_ref)
    ny, m = len(law.sensed), len(law.channels)
    start = time.perf_counter()
    times, zs, refs, section, commands, meas = [0.0], [z0], [z_ref], [z0], [], []
    memory = [np.zeros(ny) for _ in range(law.delay)]  # y_{k-1}, ..., y_{k-d}
    E = np.zeros(ny)
    u_prev = np.zeros(3)
    ok, message = True, "ok"
    ref_beat = None
    for k in range(beats):
        y_delayed = measure(x) if law.delay == 0 else memory[-1]
        u_ch = law.K @ y_delayed + law.K_I @ (E + T * y_delayed)
        E = E + T * y_delayed
        u = np.zeros(3)
        u[list(law.channels)] = u_ch
        if controller.actuator == "pause" and not lo < u[0] < hi:
            ok, message = False, (f"beat {k}: the pause command {u[0]:.4g} ms left the range ({lo:.4g}, {hi:.4g}) ms "
                                  "in which the wing motion stays monotonic")
            break
        try:
            out = np.asarray(F(x0=x, p=np.concatenate([pv, inputs(u_prev, u), [t0]]))["xf"]).T
            if ref_beat is None:
                ref_out = np.asarray(F(x0=x_ref0, p=np.concatenate([pv, inputs(np.zeros(3), np.zeros(3)), [t0]]))
                                     ["xf"]).T
                ref_beat = [full_to_minimal(r) for r in ref_out]
        except RuntimeError as err:
            ok, message = False, f"beat {k}: integration failed: {str(err).splitlines()[0][:200]}"
            break
        if not np.all(np.isfinite(out)):
            ok, message = False, f"beat {k}: non-finite state"
            break
        if law.delay >= 1:
            memory = [measure(out[i_sense] if i_sense is not None else x)] + memory[:-1]
        meas.append(memory[0] if law.delay >= 1 else y_delayed)
        commands.append(u)
        for j, ph in enumerate(grid):
            times.append((k + ph) * T)
            zs.append(full_to_minimal(out[j]))
            refs.append(ref_beat[j])
        x = out[-1]
        section.append(zs[-1])
        u_prev = u
    wall = time.perf_counter() - start
    return ClosedLoopSimulation3D(
        t=np.array(times), minimal=np.array(zs), reference=np.array(refs), section=np.array(section),
        section_reference=z_ref, commands=np.array(commands).reshape(-1, 3), measurements=np.array(meas).reshape(-1, ny),
        controller=controller, period=T, success=ok, message=message, wall_time_s=wall,
        samples_per_beat=int(samples_per_beat))


@dataclass(frozen=True)
class RollRecovery:
    """Recovery from a roll perturbation (:func:`roll_recovery`).

    Attributes
    ----------
    perturbation_deg : the initial roll [deg];  threshold_deg : the band |phi_b - phi_b*| < threshold [deg]
    recovery_time_ms : the first time after which the roll stays inside the band to the end of the simulation [ms
        from the perturbation] (nan if it never does, or the simulation failed)
    response_time_ms : when the actuators first move: d T [ms]
    peak_roll_deg : the largest |roll deviation| [deg];  peak_commands_deg : the largest |command| per channel
        (pitch, roll, yaw) [deg, or ms for a pause]
    simulation : the ClosedLoopSimulation3D
    """

    perturbation_deg: float
    threshold_deg: float
    recovery_time_ms: float
    response_time_ms: float
    peak_roll_deg: float
    peak_commands_deg: tuple
    simulation: ClosedLoopSimulation3D

    def to_dict(self) -> dict:
        return {"perturbation_deg": self.perturbation_deg, "threshold_deg": self.threshold_deg,
                "recovery_time_ms": self.recovery_time_ms, "response_time_ms": self.response_time_ms,
                "peak_roll_deg": self.peak_roll_deg, "peak_commands_deg": list(self.peak_commands_deg),
                "success": bool(self.simulation.success), "message": self.simulation.message}


def roll_recovery(orbit, controller: Controller, roll_deg: float = 30.0, threshold_fraction: float = 0.1,
                  beats: int = 40, samples_per_beat: int = 20, backend: str | None = None, rtol: float = 1e-10,
                  atol: float = 1e-12) -> RollRecovery:
    """Roll the fly by ``roll_deg`` at the start of a beat and time the closed loop's recovery: recovered means
    |phi_b(t) - phi_b*(t)| < ``threshold_fraction`` x |roll_deg| from then on to the end of the simulation."""
    sim = simulate_closed_loop_3d(orbit, controller, beats=beats, roll_deg=roll_deg,
                                  samples_per_beat=samples_per_beat, backend=backend, rtol=rtol, atol=atol)
    band = abs(roll_deg) * float(threshold_fraction)
    dev = np.abs(sim.roll_deviation_deg)
    rec = recovery_time(sim.t, dev, band) if sim.success else float("nan")
    law = controller.law_3d()
    scale = np.array([controller.actuator_scale, math.radians(1.0), math.radians(1.0)])
    peak = (tuple(float(v) for v in np.max(np.abs(sim.commands), axis=0) / scale) if len(sim.commands)
            else (0.0, 0.0, 0.0))
    return RollRecovery(float(roll_deg), band, rec, law.delay * sim.period, float(np.max(dev)), peak, sim)
