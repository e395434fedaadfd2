"""Closed-loop orbits and their Floquet multipliers: the augmented linear map of fly + controller + delay line.

With the linearised beat map of :mod:`flycas.control.beat_map`,

    ds_{k+1} = A ds_k + B0 du_{k-1} + B1 du_k,     dz_k = H ds_k + G0 du_{k-1} + G1 du_k   (state sensed),

the sensed deviations y_k = C dz_k (C picks theta_b, omega_y, v_x) and the law of :mod:`flycas.control.controller`
with delay d (whole beats from the beat sensed to the beat acted on),

    u_k = K y_{k-d} + K_I (E_k + T y_{theta,k-d}),     E_{k+1} = E_k + T y_{theta,k-d},

the closed loop is one linear map of the augmented state (the design notes' METHODS.md, "Closed-loop maps")

    x_k = (ds_k, E_k, y_{k-1}, ..., y_{k-d}, du_{k-1})        [4 + (1 if K_I != 0) + 3 d + 1 entries],

whose eigenvalues are the closed-loop Floquet multipliers (for d = 0 the law reads y_k = C ds_k directly, the
sensing offset being 0).  The integrator E is part of the state only when K_I != 0: with K_I = 0 it would be a
neutral mode (multiplier 1) that nothing observes.  With all gains zero the matrix is block triangular and its
eigenvalues are those of A -- the open-loop multipliers -- and 3 d + 1 zeros (the delay line and the actuator's
memory), which the tests check to round-off.

The closed-loop periodic orbit is the open-loop orbit: the controller's set point is the orbit's own measurement,
so on the orbit every deviation, the integrator and every command are zero and only stability changes.
:func:`controlled_orbit` attaches a controller to a solved orbit; :func:`solve_controlled_orbit` solves the orbit
first.  Both return a :class:`ControlledOrbit`, a :class:`~flycas.orbit.PeriodicOrbit` whose ``multipliers``,
``max_abs_multiplier`` and ``stable`` are the closed loop's, with the open loop's beside them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import FlycasError
from ..orbit import PeriodicOrbit, PeriodicProblem, solve_orbit
from ..periodic import MultipleShooting
from ..periodic import rk4
from .beat_map import DEFAULT_STEPS, SENSED_INDEX, BeatLinearisation, linearise_beat, uniform_grid
from .controller import SENSED_NAMES, Controller, ControlLaw

__all__ = ["closed_loop_matrix", "augmented_matrix", "closed_loop_state_names", "closed_loop_multipliers", "ControlledOrbit",
           "controlled_orbit", "solve_controlled_orbit", "orbit_linearisation", "orbit_grid"]

_C = np.zeros((3, 4))
_C[range(3), SENSED_INDEX] = 1.0


def closed_loop_state_names(law: ControlLaw) -> list[str]:
    """Names of the augmented state's entries (module docstring), in order."""
    names = ["v_x", "v_z", "theta_b", "omega_y"]
    if law.has_integrator:
        names.append("integral_theta_b")
    for i in range(1, law.delay + 1):
        names += [f"{q}[k-{i}]" for q in SENSED_NAMES]
    return names + ["u[k-1]"]


def augmented_matrix(A, B0, B1, H, G0, G1, K, K_I, delay: int, period: float) -> np.ndarray:
    """The augmented closed-loop matrix of any linearised actuated beat map and delayed PID law (module docstring).

    Parameters
    ----------
    A : (n, n);  B0, B1 : (n, m)   ds_{k+1} = A ds_k + B0 du_{k-1} + B1 du_k
    H : (ny, n);  G0, G1 : (ny, m) the sensed deviations y_k = H ds_k + G0 du_{k-1} + G1 du_k (``delay`` = 0: sensed
        at the section, y_k = H ds_k; G unused)
    K, K_I : (m, ny) gains: u_k = K y_{k-d} + K_I (E_k + T y_{k-d}), E_{k+1} = E_k + T y_{k-d}, one integrator per
        sensed quantity with a nonzero column of K_I
    delay : d [whole beats];  period : T [ms]

    Returns the matrix on x_k = (ds_k, E_k, y_{k-1}, ..., y_{k-d}, du_{k-1}), n + n_E + ny d + m entries.
    """
    A, B0, B1, H, G0, G1, K, K_I = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (A, B0, B1, H, G0, G1, K, K_I))
    n, m, ny, d = A.shape[0], B0.shape[1], H.shape[0], int(delay)
    integ = [c for c in range(ny) if np.any(K_I[:, c] != 0.0)]
    nE = len(integ)
    N = n + nE + ny * d + m
    S, U = slice(0, n), slice(N - m, N)

    def Y(i):  # block of y_{k-i}, i = 1..d
        start = n + nE + ny * (i - 1)
        return slice(start, start + ny)

    K_eff = K + period * K_I  # u_k = K_eff y_{k-d} + K_I E_k
    R_u = np.zeros((m, N))    # u_k as rows over the augmented state
    if d == 0:
        R_u[:, S] = K_eff @ H
    else:
        R_u[:, Y(d)] = K_eff
    for j, c in enumerate(integ):
        R_u[:, n + j] += K_I[:, c]
    M = np.zeros((N, N))
    M[S, S] = A
    M[S, U] = B0
    M[S, :] += B1 @ R_u
    for j, c in enumerate(integ):
        M[n + j, n + j] = 1.0
        if d == 0:
            M[n + j, S] += period * H[c]
        else:
            M[n + j, Y(d).start + c] += period
    if d >= 1:
        M[Y(1), S] = H
        M[Y(1), U] = G0
        M[Y(1), :] += G1 @ R_u
        for i in range(1, d):
            M[Y(i + 1), Y(i)] = np.eye(ny)
    M[U, :] = R_u
    return M


def closed_loop_matrix(lin: BeatLinearisation, law: ControlLaw) -> np.ndarray:
    """The augmented closed-loop matrix (module docstring), shape (n, n) with n = 4 + [K_I != 0] + 3 d + 1.

    ``lin`` must be the linearisation at the law's actuation phase and sensing offset.
    """
    if abs(lin.actuation_phase - law.actuation_phase) > 1e-12 or abs(lin.sensing_offset - law.sensing_offset) > 1e-12:
        raise FlycasError(f"the linearisation is at actuation phase {lin.actuation_phase:g} / sensing offset "
                          f"{lin.sensing_offset:g}, the law needs {law.actuation_phase:g} / {law.sensing_offset:g}")
    KI = np.zeros((1, 3))
    KI[0, 0] = law.K_I
    return augmented_matrix(lin.A, lin.B0[:, None], lin.B1[:, None], _C @ lin.H, _C @ lin.G0[:, None],
                            _C @ lin.G1[:, None], np.asarray(law.K, dtype=float)[None, :], KI, law.delay, lin.period)


def closed_loop_multipliers(lin: BeatLinearisation, law: ControlLaw):
    """(multipliers sorted by decreasing modulus, right eigenvectors as columns) of :func:`closed_loop_matrix`."""
    M = closed_loop_matrix(lin, law)
    w, V = np.linalg.eig(M)
    order = np.lexsort((-w.imag, -np.abs(w)))
    return w[order], V[:, order]


@functools.lru_cache(maxsize=64)
def _cached_linearisation(s0: tuple, pvec: tuple, orders: tuple, model, kinematics, tau_a: float, offset: float,
                          grid: tuple, backend: str, pause: tuple) -> BeatLinearisation:
    from ..params import FlyParams

    params = FlyParams.from_vector(np.array(pvec), orders)
    return linearise_beat(np.array(s0), params, model, kinematics, tau_a, offset, backend=backend,
                          pause_phase=pause[0], pause_half_width=pause[1], grid=np.array(grid))


def orbit_grid(orbit: PeriodicOrbit, steps: int | None = None) -> np.ndarray:
    """The RK4 step grid of the beat maps of ``orbit``: its own transcription's
    (:func:`flycas.periodic.rk4.transcription_grid`; collocation: its mesh with about 200 steps per beat), or a
    uniform grid of ``steps`` steps when given."""
    if steps is not None:
        return uniform_grid(int(steps))
    return rk4.transcription_grid(orbit.transcription, DEFAULT_STEPS)[0]


def orbit_linearisation(orbit: PeriodicOrbit, controller: Controller, steps: int | None = None,
                        backend: str | None = None) -> BeatLinearisation:
    """The actuated beat map of ``controller``'s actuator linearised about ``orbit`` at the controller's actuation
    phase and sensing offset, on the orbit's own step grid (:func:`orbit_grid`; ``steps``: a uniform grid instead),
    cached by content: the orbit's state and parameters, the model, the actuator, the timing, the grid and the
    backend -- a sweep over gains reuses one linearisation."""
    law = controller.law()
    model = orbit.model_options
    kin = controller.kinematics(model.kinematics)
    grid = tuple(float(v) for v in orbit_grid(orbit, steps))
    backend = backend or orbit.backend
    return _cached_linearisation(tuple(float(v) for v in orbit.s0), tuple(float(v) for v in orbit.params.to_vector()),
                                 tuple(orbit.params.waveform.orders), model, kin, law.actuation_phase,
                                 law.sensing_offset, grid, backend, (law.pause_phase, law.pause_half_width))


@dataclass
class ControlledOrbit(PeriodicOrbit):
    """A periodic orbit with a controller attached (module docstring).

    ``multipliers`` (the augmented map's eigenvalues, sorted by decreasing modulus), ``eigenvectors`` (columns, in
    the augmented state :attr:`closed_loop_state_names`), ``max_abs_multiplier`` and ``stable`` are the closed loop's;
    ``open_loop_multipliers`` and ``open_loop_max_abs_multiplier`` are the orbit's own (its Floquet multipliers
    from the engine).  ``linearisation`` holds A, B0, B1 (None after loading from a file).
    """

    controller: Controller = field(default_factory=Controller)
    open_loop_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    open_loop_max_abs_multiplier: float = float("nan")
    closed_loop_state_names: list = field(default_factory=list)
    linearisation: BeatLinearisation | None = field(default=None, repr=False)

    @property
    def open_loop_stable(self) -> bool:
        return bool(self.open_loop_max_abs_multiplier < 1.0)

    def to_dict(self) -> dict[str, Any]:
        """The orbit's keys (multipliers etc. of the closed loop) plus the controller and the open loop."""
        d = super().to_dict()
        lin = self.linearisation
        d.update({
            "controller": self.controller.to_dict(),
            "closed_loop_state_names": list(self.closed_loop_state_names),
            "open_loop_multipliers": [[float(m.real), float(m.imag)] for m in self.open_loop_multipliers],
            "open_loop_max_abs_multiplier": float(self.open_loop_max_abs_multiplier),
            "open_loop_stable": self.open_loop_stable,
            # the paper's alpha = exp(mu - 1) describes the fly's own map: of the open-loop multipliers (the closed
            # loop's include the delay line's zeros, for which exp(-1) would mean nothing)
            "paper_alpha": [[float(a.real), float(a.imag)] for a in np.exp(self.open_loop_multipliers - 1.0)],
        })
        if lin is not None:
            d["actuator_sensitivity"] = {"B0": [float(v) for v in lin.B0], "B1": [float(v) for v in lin.B1],
                                         "state_names": ["v_x", "v_z", "theta_b", "omega_y"],
                                         "actuation_phase": lin.actuation_phase,
                                         "sensing_offset": lin.sensing_offset, "steps": lin.steps}
        return d


def controlled_orbit(orbit: PeriodicOrbit, controller: Controller, steps: int | None = None,
                     backend: str | None = None) -> ControlledOrbit:
    """Attach ``controller`` to a solved orbit: the closed-loop multipliers (module docstring).

    A failed orbit gives a failed ControlledOrbit (no multipliers).  ``steps``: a uniform grid of that many RK4
    steps per beat for the linearisation (default: the orbit's own step grid, :func:`orbit_grid`).
    """
    if isinstance(orbit, ControlledOrbit):
        raise FlycasError("controlled_orbit needs the open-loop orbit, got a ControlledOrbit")
    if controller.three_d:
        raise FlycasError("a controller with roll or yaw actuators acts in 3-D: use "
                          "flycas.control.controlled_orbit_3d (or attach_controller)")
    law = controller.law()
    base = {f: getattr(orbit, f) for f in PeriodicOrbit.__dataclass_fields__}
    mu_open = np.asarray(orbit.multipliers)
    names = closed_loop_state_names(law)
    if not orbit.success:
        n = len(names)
        base.update(multipliers=np.full(n, np.nan + 0j), eigenvectors=np.full((n, n), np.nan + 0j),
                    max_abs_multiplier=float("nan"), stable=False)
        return ControlledOrbit(**base, controller=controller, open_loop_multipliers=mu_open,
                               open_loop_max_abs_multiplier=float(orbit.max_abs_multiplier),
                               closed_loop_state_names=names)
    lin = orbit_linearisation(orbit, controller, steps, backend)
    mu, V = closed_loop_multipliers(lin, law)
    max_abs = float(np.max(np.abs(mu)))
    base.update(multipliers=mu, eigenvectors=V, max_abs_multiplier=max_abs, stable=bool(max_abs < 1.0))
    return ControlledOrbit(**base, controller=controller, open_loop_multipliers=mu_open,
                           open_loop_max_abs_multiplier=float(orbit.max_abs_multiplier),
                           closed_loop_state_names=names, linearisation=lin)


def solve_controlled_orbit(problem: PeriodicProblem, controller: Controller, transcription=None, solver=None,
                           guess=None, floquet_method: str = "schur", check: bool = True,
                           backend: str | None = None, steps: int | None = None) -> ControlledOrbit:
    """Solve the periodic orbit (:func:`flycas.orbit.solve_orbit`, same arguments) and attach the controller.

    ``guess`` may be a ControlledOrbit (its orbit is the warm start).
    """
    if transcription is None:
        transcription = MultipleShooting()
    orbit = solve_orbit(problem, transcription, solver, guess=guess, floquet_method=floquet_method, check=check,
                        backend=backend)
    return controlled_orbit(orbit, controller, steps=steps, backend=backend)
