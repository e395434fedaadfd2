"""The nonlinear closed loop, simulated beat by beat: the controlled fly after a perturbation.

Each wing beat (from the actuation phase tau_a to tau_a + 1) is integrated by CVODES on the actuated longitudinal
model (:mod:`flycas.control.actuators`, the full nonlinear right-hand side) with the actuator moving from u_{k-1}
to u_k; between beats the controller of :mod:`flycas.control.controller` runs in ordinary arithmetic: it senses
(theta_b, omega_y, v_x) at the sensing offset of every beat, keeps the measurements of the last d beats and the
integral, and issues

    u_k = K y_{k-d} + K_I (E_k + T y_{theta,k-d}),     E_{k+1} = E_k + T y_{theta,k-d},

with y the deviation from the set point -- the orbit's own state at the sensing phase, so that the unperturbed
orbit is a solution of the closed loop.  Before the perturbation the controller is at rest (y, E, u all zero).
This is the nonlinear counterpart of :func:`flycas.control.closed_loop.closed_loop_matrix`: for small perturbations
its per-beat deviations grow or decay like max |mu|^k (tests).

:func:`recovery` measures how long the controlled fly takes to recover from a pitch perturbation.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import FlycasError
from ..phase import simulation_rhs
from ..states import long_to_poincare, poincare_to_long
from .actuators import input_values, pause_limits_ms
from .beat_map import SENSED_INDEX, actuated_options
from .closed_loop import orbit_linearisation
from .controller import Controller

__all__ = ["ClosedLoopSimulation", "simulate_closed_loop", "RecoveryResult", "recovery", "prony_rate",
           "beat_integrator", "recovery_time"]


@functools.lru_cache(maxsize=32)
def beat_integrator(options, grid: tuple[float, ...], rtol: float, atol: float, backend: str,
                    kind: str = "longitudinal"):
    """CVODES over one beat of the actuated longitudinal (``kind`` '3d': 3-D) model: (x0[6] (x0[13]), p = [params;
    inputs; t0]) -> states at the phases ``grid`` (in (0, 1], increasing) counted from the start of the beat;
    ``inputs`` as :func:`flycas.control.actuators.input_values` (:func:`flycas.control.actuators3d.input_values_3d`),
    t0 = tau_a T."""
    g = simulation_rhs(options, kind, backend)
    Sym = ca.SX if g.is_a("SXFunction") else ca.MX
    x, tau, pa = Sym.sym("x", g.size1_in(0)), Sym.sym("tau"), Sym.sym("p", g.size1_in(2))
    dae = {"x": x, "t": tau, "p": pa, "ode": g(x, tau, pa)}
    return ca.integrator("flycas_closed_loop_beat", "cvodes", dae, 0.0, list(grid),
                         {"abstol": atol, "reltol": rtol, "max_num_steps": 100000})


def prony_rate(series: np.ndarray, order: int) -> float:
    """ln max |root| of the linear recurrence of order ``order`` fitted by least squares to a sequence.

    ``series`` is (n,) or (n, channels): every channel of a linear map's iterates obeys the recurrence whose
    characteristic roots are the map's eigenvalues (Prony's method), so the fitted ln max|root| is the growth rate
    per step, ln max |mu| when the data are linear.  The channels share the coefficients.
    """
    d = np.asarray(series, dtype=float)
    if d.ndim == 1:
        d = d[:, None]
    n = int(order)
    if len(d) < 2 * n + 2:
        raise FlycasError(f"need at least {2 * n + 2} beats for an order-{n} fit, have {len(d)}")
    rows = [np.column_stack([d[j:len(d) - n + j, c] for j in range(n)]) for c in range(d.shape[1])]
    A = np.vstack(rows)
    b = np.concatenate([d[n:, c] for c in range(d.shape[1])])
    coef, *_ = np.linalg.lstsq(A, b, rcond=None)
    roots = np.roots(np.concatenate([[1.0], -coef[::-1]]))
    return float(np.log(np.max(np.abs(roots))))


@dataclass
class ClosedLoopSimulation:
    """A nonlinear closed-loop simulation (module docstring).

    Attributes
    ----------
    t : (n,) times [ms] from the start of the first beat (the perturbation): ``samples_per_beat`` per beat, and the
        sensing instant
    states : (n, 6) longitudinal states (x, z, theta_b, v_x, v_z, omega_y) at ``t``
    reference : (n, 6) the unperturbed orbit at the same times (the same integrator, no perturbation)
    section : (beats + 1, 4) Poincare states at the start of every beat (the actuation phase)
    section_reference : (4,) the orbit's state there
    commands : (beats,) u_k, the actuator value reached at the end of beat k [internal units: rad or ms]
    measurements : (beats, 3) y_k, the sensed deviations (theta_b [rad], omega_y [rad/ms], v_x [m/s])
    controller, period, success, message, wall_time_s
    """

    t: np.ndarray
    states: np.ndarray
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
    def pitch_deviation_deg(self) -> np.ndarray:
        """(n,) theta_b(t) - theta_b*(t) [deg], the pitch's deviation from the unperturbed orbit."""
        return np.degrees(self.states[:, 2] - self.reference[:, 2])

    @property
    def pitch_deviation_per_beat_deg(self) -> np.ndarray:
        """(beats + 1,) the pitch deviation at the start of every beat [deg]."""
        return np.degrees(self.section[:, 2] - self.section_reference[2])

    @property
    def section_deviation(self) -> np.ndarray:
        """(beats + 1, 4) the Poincare-state deviation at the start of every beat, divided by the fly ODE's typical
        magnitudes (:data:`flycas.phase.STATE_SCALE`)."""
        from ..phase import STATE_SCALE

        return (self.section - self.section_reference) / STATE_SCALE

    def fitted_rate(self, start: int, stop: int | None = None, order: int = 4) -> float:
        """Growth rate per beat ln max|mu| fitted (:func:`prony_rate`) to the section deviations of beats
        ``start``..``stop``, all four state channels."""
        return prony_rate(self.section_deviation[start:stop], order)

    def to_dict(self) -> dict:
        return {"success": bool(self.success), "message": self.message, "controller": self.controller.to_dict(),
                "period_ms": self.period, "t_ms": [float(v) for v in self.t],
                "pitch_deviation_deg": [float(v) for v in self.pitch_deviation_deg],
                "pitch_deviation_per_beat_deg": [float(v) for v in self.pitch_deviation_per_beat_deg],
                "commands": [float(v) for v in self.commands], "wall_time_s": self.wall_time_s}


def simulate_closed_loop(orbit, controller: Controller, beats: int = 30, pitch_deg: float = 0.0,
                         deviation=None, samples_per_beat: int = 20, rtol: float = 1e-11, atol: float = 1e-13,
                         backend: str | None = None, steps: int | None = None) -> ClosedLoopSimulation:
    """Simulate the controlled fly for ``beats`` beats from the orbit perturbed at the start of the first beat.

    Parameters
    ----------
    orbit : PeriodicOrbit (open loop, solved)
    controller : Controller
    beats : number of wing beats
    pitch_deg : pitch perturbation added to theta_b at the start [deg]
    deviation : optional (4,) Poincare-state perturbation (v_x, v_z, theta_b, omega_y) added as well
    samples_per_beat : output samples per beat (the sensing offset is always one of the integrator's outputs)
    rtol, atol : CVODES tolerances
    backend : 'c' or 'vm' (default: the orbit's)
    steps : RK4 steps per beat used to carry the orbit to the actuation phase (as for the linearisation)

    The orbit's state at the actuation phase and at the sensing phase are the linearisation's (the fixed point of
    the RK4 beat map); the unperturbed reference is integrated by the same CVODES integrator, so the deviations are
    not polluted by the two integrators' difference.
    """
    if not orbit.success:
        raise FlycasError("simulate_closed_loop needs a solved orbit (orbit.success is False)")
    if not (isinstance(beats, (int, np.integer)) and beats >= 1):
        raise FlycasError(f"beats = {beats!r}: expected an integer >= 1")
    if not (isinstance(samples_per_beat, (int, np.integer)) and samples_per_beat >= 1):
        raise FlycasError(f"samples_per_beat = {samples_per_beat!r}: expected an integer >= 1")
    backend = backend or orbit.backend
    law = controller.law()
    lin = orbit_linearisation(orbit, controller, steps, backend)
    model = orbit.model_options
    opts = actuated_options(model, controller.kinematics(model.kinematics))
    theta_m = law.sensing_offset
    grid = sorted({k / samples_per_beat for k in range(1, samples_per_beat + 1)} | ({theta_m} if theta_m > 0 else set()))
    i_sense = grid.index(theta_m) if theta_m > 0 else None
    F = beat_integrator(opts, tuple(grid), float(rtol), float(atol), backend)
    T = orbit.params.period
    pv = orbit.params.to_vector()
    t0 = law.actuation_phase * T
    lo, hi = pause_limits_ms(orbit.params.get("frequency_hz"), law.pause_half_width)

    def inputs(a, b):
        return input_values(a, b, law.actuation_phase, law.pause_phase, law.pause_half_width)

    K = np.asarray(law.K)
    y_set = lin.s_sensed[list(SENSED_INDEX)]
    y0_ref = poincare_to_long(lin.s_section)
    y0 = y0_ref.copy()
    y0[2] += math.radians(pitch_deg)
    if deviation is not None:
        dev = np.asarray(deviation, dtype=float).ravel()
        if dev.shape != (4,):
            raise FlycasError(f"deviation: expected 4 entries (v_x, v_z, theta_b, omega_y), got {dev.size}")
        y0 += poincare_to_long(dev)
    start = time.perf_counter()
    times, states, refs, section, commands, meas = [0.0], [y0], [y0_ref], [long_to_poincare(y0)], [], []
    memory = [np.zeros(3) for _ in range(law.delay)]  # y_{k-1}, ..., y_{k-d}
    E, u_prev = 0.0, 0.0
    y, y_ref = y0, y0_ref
    ok, message = True, "ok"
    ref_cache: list | None = None
    for k in range(beats):
        y_delayed = (long_to_poincare(y)[list(SENSED_INDEX)] - y_set) if law.delay == 0 else memory[-1]
        u = float(K @ y_delayed + law.K_I * (E + T * y_delayed[0]))
        E += T * y_delayed[0]
        if controller.actuator == "pause" and not lo < u < hi:
            ok, message = False, (f"beat {k}: the pause command {u:.4g} ms left the range ({lo:.4g}, {hi:.4g}) ms in "
                                  "which the wing motion stays monotonic")
            break
        try:
            out = np.asarray(F(x0=y, p=np.concatenate([pv, inputs(u_prev, u), [t0]]))["xf"]).T
            if ref_cache is None:
                ref_cache = np.asarray(F(x0=y_ref, p=np.concatenate([pv, inputs(0.0, 0.0), [t0]]))["xf"]).T
        except RuntimeError as err:
            ok, message = False, f"beat {k}: integration failed: {str(err).splitlines()[0][:200]}"
            break
        if not np.all(np.isfinite(out)):
            ok, message = False, f"beat {k}: non-finite state"
            break
        if law.delay >= 1:
            z = out[i_sense] if i_sense is not None else y
            memory = [long_to_poincare(z)[list(SENSED_INDEX)] - y_set] + memory[:-1]
        meas.append(memory[0] if law.delay >= 1 else y_delayed)
        commands.append(u)
        ref_beat = ref_cache.copy()
        ref_beat[:, 0] += y_ref[0] - y0_ref[0]  # the orbit's positions advance from beat to beat
        ref_beat[:, 1] += y_ref[1] - y0_ref[1]
        for j, ph in enumerate(grid):
            times.append((k + ph) * T)
            states.append(out[j])
            refs.append(ref_beat[j])
        y = out[-1]
        y_ref = ref_beat[-1]
        section.append(long_to_poincare(y))
        u_prev = u
    wall = time.perf_counter() - start
    return ClosedLoopSimulation(
        t=np.array(times), states=np.array(states), reference=np.array(refs), section=np.array(section),
        section_reference=lin.s_section.copy(), commands=np.array(commands), measurements=np.array(meas).reshape(-1, 3),
        controller=controller, period=T, success=ok, message=message, wall_time_s=wall,
        samples_per_beat=int(samples_per_beat))


def recovery_time(t, deviation, band: float) -> float:
    """The first time after which |deviation| stays below ``band`` to the end of the samples (t [ms], deviation in
    the band's unit), the last crossing into the band interpolated linearly; 0 if never outside, nan if still
    outside at the end."""
    dev = np.abs(np.asarray(deviation, dtype=float))
    outside = np.flatnonzero(dev >= band)
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(dev) - 1:
        return float("nan")  # still outside at the end
    i = outside[-1]
    a, b = dev[i], dev[i + 1]
    return float(t[i] + (t[i + 1] - t[i]) * (a - band) / (a - b))


@dataclass(frozen=True)
class RecoveryResult:
    """Recovery from a pitch perturbation (:func:`recovery`).

    Attributes
    ----------
    perturbation_deg : the initial pitch deviation [deg]
    threshold_deg : the band |theta_b - theta_b*| < threshold that counts as recovered [deg]
    recovery_time_ms : the first time after which the pitch deviation stays inside the band until the end of the
        simulation [ms from the perturbation] (nan if it never does)
    response_time_ms : when the actuator starts to move after the perturbation: d T, i.e. the latency L T plus
        the wait theta_m T for the first sensing [ms]
    peak_command : the largest |u| [user units of the actuator: deg or ms]
    simulation : the ClosedLoopSimulation
    """

    perturbation_deg: float
    threshold_deg: float
    recovery_time_ms: float
    response_time_ms: float
    peak_command: float
    simulation: ClosedLoopSimulation

    def to_dict(self) -> dict:
        return {"perturbation_deg": self.perturbation_deg, "threshold_deg": self.threshold_deg,
                "recovery_time_ms": self.recovery_time_ms, "response_time_ms": self.response_time_ms,
                "peak_command": self.peak_command, "success": bool(self.simulation.success),
                "message": self.simulation.message}


def recovery(orbit, controller: Controller, pitch_deg: float = 20.0, threshold_fraction: float = 0.1,
             beats: int = 40, samples_per_beat: int = 20, backend: str | None = None, rtol: float = 1e-10,
             atol: float = 1e-12) -> RecoveryResult:
    """Perturb the pitch by ``pitch_deg`` at the start of a beat and time the closed loop's recovery.

    Recovered means |theta_b(t) - theta_b*(t)| < ``threshold_fraction`` x |pitch_deg| from then on until the end of
    the simulation (``beats`` beats), theta_b* the unperturbed orbit's pitch at the same time.  The response time is
    when the actuator first moves: the perturbation happens at the start of a beat, is sensed at the sensing
    offset theta_m of that beat and acted on d beats after the start of that beat, i.e. after (L + theta_m) T.
    """
    sim = simulate_closed_loop(orbit, controller, beats=beats, pitch_deg=pitch_deg, samples_per_beat=samples_per_beat,
                               backend=backend, rtol=rtol, atol=atol)
    law = controller.law()
    band = abs(pitch_deg) * float(threshold_fraction)
    rec = recovery_time(sim.t, sim.pitch_deviation_deg, band) if sim.success else float("nan")
    response = law.delay * sim.period
    peak = float(np.max(np.abs(sim.commands))) / controller.actuator_scale if len(sim.commands) else 0.0
    return RecoveryResult(float(pitch_deg), band, rec, response, peak, sim)
