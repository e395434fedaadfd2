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
from .beat_map import DEFAULT_STEPS, SENSED_INDEX, BeatLinearisation, linearise_beat
from .controller import SENSED_NAMES, Controller, ControlLaw

__all__ = ["closed_loop_matrix", "closed_loop_state_names", "closed_loop_multipliers", "ControlledOrbit",
           "controlled_orbit", "solve_controlled_orbit", "orbit_linearisation"]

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


def closed_loop_matrix(lin: BeatLinearisation, law: ControlLaw) -> np.ndarray:
    """The augmented closed-loop matrix (module docstring), shape (n, n) with n = 4 + [K_I != 0] + 3 d + 1.

    ``lin`` must be the linearisation at the law's actuation phase and sensing offset.
    """
    if abs(lin.actuation_phase - law.actuation_phase) > 1e-12 or abs(lin.sensing_offset - law.sensing_offset) > 1e-12:
        raise FlycasError(f"the linearisation is at actuation phase {lin.actuation_phase:g} / sensing offset "
                          f"{lin.sensing_offset:g}, the law needs {law.actuation_phase:g} / {law.sensing_offset:g}")
    d, nE = law.delay, int(law.has_integrator)
    n = 4 + nE + 3 * d + 1
    S, E, U = slice(0, 4), 4, n - 1

    def Y(i):  # block of y_{k-i}, i = 1..d
        start = 4 + nE + 3 * (i - 1)
        return slice(start, start + 3)

    K = np.asarray(law.K, dtype=float)
    K_eff = K + np.array([law.K_I * lin.period, 0.0, 0.0])  # u_k = K_eff y_{k-d} + K_I E_k
    r_u = np.zeros(n)                                         # u_k as a row over the augmented state
    if d == 0:
        r_u[S] = K_eff @ _C
    else:
        r_u[Y(d)] = K_eff
    if nE:
        r_u[E] += law.K_I
    M = np.zeros((n, n))
    M[S, S] = lin.A
    M[S, U] = lin.B0
    M[S, :] += np.outer(lin.B1, r_u)
    if nE:
        M[E, E] = 1.0
        if d == 0:
            M[E, S] += lin.period * _C[0]
        else:
            M[E, Y(d).start] += lin.period
    if d >= 1:
        M[Y(1), S] = _C @ lin.H
        M[Y(1), U] = _C @ lin.G0
        M[Y(1), :] += np.outer(_C @ lin.G1, r_u)
        for i in range(1, d):
            M[Y(i + 1), Y(i)] = np.eye(3)
    M[U, :] = r_u
    return M


def closed_loop_multipliers(lin: BeatLinearisation, law: ControlLaw):
    """(multipliers sorted by decreasing modulus, right eigenvectors as columns) of :func:`closed_loop_matrix`."""
    M = closed_loop_matrix(lin, law)
    w, V = np.linalg.eig(M)
    order = np.lexsort((-w.imag, -np.abs(w)))
    return w[order], V[:, order]


@functools.lru_cache(maxsize=64)
def _cached_linearisation(s0: tuple, pvec: tuple, orders: tuple, model, kinematics, tau_a: float, offset: float,
                          steps: int, backend: str, pause: tuple) -> BeatLinearisation:
    from ..params import FlyParams

    params = FlyParams.from_vector(np.array(pvec), orders)
    return linearise_beat(np.array(s0), params, model, kinematics, tau_a, offset, steps, backend, *pause)


def _steps_of(orbit: PeriodicOrbit) -> int:
    tr = orbit.transcription or {}
    if tr.get("type") == "MultipleShooting" and "mesh" not in tr:
        return int(tr["intervals"]) * int(tr["steps"])
    return DEFAULT_STEPS


def orbit_linearisation(orbit: PeriodicOrbit, controller: Controller, steps: int | None = None,
                        backend: str | None = None) -> BeatLinearisation:
    """The actuated beat map of ``controller``'s actuator linearised about ``orbit`` at the controller's actuation
    phase and sensing offset (cached by content: the orbit's state and parameters, the model, the actuator, the
    timing, the steps and the backend -- a sweep over gains reuses one linearisation)."""
    law = controller.law()
    model = orbit.model_options
    kin = controller.kinematics(model.kinematics)
    steps = _steps_of(orbit) if steps is None else int(steps)
    backend = backend or orbit.backend
    return _cached_linearisation(tuple(float(v) for v in orbit.s0), tuple(float(v) for v in orbit.params.to_vector()),
                                 tuple(orbit.params.waveform.orders), model, kin, law.actuation_phase,
                                 law.sensing_offset, steps, backend, (law.pause_phase, law.pause_half_width))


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

    A failed orbit gives a failed ControlledOrbit (no multipliers).  ``steps`` RK4 steps per beat for the
    linearisation (default: the orbit's shooting transcription's intervals x steps, else 200).
    """
    if isinstance(orbit, ControlledOrbit):
        raise FlycasError("controlled_orbit needs the open-loop orbit, got a ControlledOrbit")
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
