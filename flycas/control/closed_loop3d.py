"""Closed-loop 3-D multipliers: the fly in 3-D with pitch, roll and yaw feedback, the heading mode reported apart.

With the linearised actuated 3-D beat map of :mod:`flycas.control.beat_map3d` (A, B0, B1 in the minimal coordinates
z; H, G0, G1 for the sensed quantities) and the 3-D law of :class:`~flycas.control.controller.ControlLaw3D`, the
closed loop is the augmented map of :func:`flycas.control.closed_loop.augmented_matrix` -- the same construction as
the longitudinal closed loop, with the channels the controller drives (pitch; roll and yaw when it has their
actuators) and the quantities their laws sense:

    x_k = (dz_k [9], E_k, y_{k-1}, ..., y_{k-d}, du_{k-1}),

its eigenvalues the closed-loop 3-D multipliers.  With all gains zero they are the 3-D multipliers of the orbit and
ny d + m zeros; with roll and yaw gains zero the longitudinal ones among them are the longitudinal closed loop's
(the mirror symmetry decouples the symmetric and the lateral modes exactly); the tests check both.

The heading.  Turning the whole flight about the vertical changes only the heading psi_b, which the dynamics do
not feel, so the open loop has the multiplier 1 with eigenvector e_psi; a controller that does not sense psi keeps
it exactly.  That neutral multiplier is identified (the eigenvalue 1 whose mode is the heading: the largest share of
psi in its state part) and reported apart (``heading_multiplier``): ``multipliers``, ``max_abs_multiplier`` and
``stable`` are those of every other mode, the verdict "stable in 3-D" meaning all of them inside the unit circle.  A
controller that senses yaw (K_psi or K_I,psi nonzero) holds the heading: no multiplier is neutral, and the heading's
mode is labelled but counts like every other.

Each multiplier is labelled by its mode (:func:`mode_labels`): 'longitudinal' or 'lateral' by where its eigenvector
lives (the symmetric coordinates, the pitch channel's sensed quantities, integral and command, or the rest; the
decoupling makes the split exact), 'heading', or 'zero' (the delay line's and the actuators' memory, exactly 0).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import FlycasError
from ..orbit import PeriodicOrbit
from ..states import HEADING_INDEX, LONGITUDINAL_MINIMAL, MINIMAL_3D_NAMES
from .beat_map3d import SENSED_NAMES_3D, BeatLinearisation3D, linearise_beat_3d
from .closed_loop import ControlledOrbit, augmented_matrix, controlled_orbit, orbit_grid
from .controller import Controller, ControlLaw3D
from .actuators3d import CHANNELS

__all__ = ["closed_loop_matrix_3d", "closed_loop_state_names_3d", "closed_loop_3d", "ClosedLoop3D",
           "ControlledOrbit3D", "controlled_orbit_3d", "orbit_linearisation_3d", "mode_labels", "attach_controller",
           "ZERO_TOL", "HEADING_TOL"]

ZERO_TOL = 1e-6
"""A closed-loop multiplier of modulus below this counts as one of the delay line's zeros: they are exact zeros with
zero gains, and a defective zero of multiplicity k (the delay line behind a fractional latency) is computed as
about eps^(1/k), 1e-8 for k = 2, 6e-6 for k = 3."""

HEADING_TOL = 1e-8
"""The neutral heading multiplier is 1 within this (it is 1 to round-off when nothing senses the heading)."""


def closed_loop_state_names_3d(law: ControlLaw3D) -> list[str]:
    """Names of the augmented state's entries, in order (module docstring)."""
    names = list(MINIMAL_3D_NAMES)
    integ = [c for c in range(len(law.sensed)) if np.any(law.K_I[:, c] != 0.0)]
    names += [f"integral_{SENSED_NAMES_3D[law.sensed[c]]}" for c in integ]
    for i in range(1, law.delay + 1):
        names += [f"{SENSED_NAMES_3D[j]}[k-{i}]" for j in law.sensed]
    return names + [f"u_{CHANNELS[c]}[k-1]" for c in law.channels]


def _longitudinal_entries(law: ControlLaw3D) -> np.ndarray:
    """Which augmented-state entries are symmetric (longitudinal): the symmetric coordinates, and the pitch channel's
    sensed quantities (theta_b, omega_y, v_x: the first three of SENSED_NAMES_3D), integral and command."""
    sym = [i in LONGITUDINAL_MINIMAL for i in range(9)]
    integ = [c for c in range(len(law.sensed)) if np.any(law.K_I[:, c] != 0.0)]
    sym += [law.sensed[c] < 3 for c in integ]
    for _ in range(law.delay):
        sym += [j < 3 for j in law.sensed]
    sym += [c == 0 for c in law.channels]
    return np.array(sym)


def closed_loop_matrix_3d(lin: BeatLinearisation3D, law: ControlLaw3D) -> np.ndarray:
    """The augmented 3-D closed-loop matrix (module docstring); ``lin`` at the law's actuation phase and sensing
    offset."""
    if abs(lin.actuation_phase - law.actuation_phase) > 1e-12 or abs(lin.sensing_offset - law.sensing_offset) > 1e-12:
        raise FlycasError(f"the linearisation is at actuation phase {lin.actuation_phase:g} / sensing offset "
                          f"{lin.sensing_offset:g}, the law needs {law.actuation_phase:g} / {law.sensing_offset:g}")
    ch, se = list(law.channels), list(law.sensed)
    return augmented_matrix(lin.A, lin.B0[:, ch], lin.B1[:, ch], lin.H[se, :], lin.G0[np.ix_(se, ch)],
                            lin.G1[np.ix_(se, ch)], law.K, law.K_I, law.delay, lin.period)


def mode_labels(w: np.ndarray, V: np.ndarray, law: ControlLaw3D) -> tuple[list[str], int | None]:
    """(a label per eigenpair, the index of the neutral heading multiplier or None) (module docstring)."""
    sym = _longitudinal_entries(law)
    labels = []
    for i in range(len(w)):
        if abs(w[i]) < ZERO_TOL:
            labels.append("zero")
            continue
        v = np.abs(V[:, i]) ** 2
        labels.append("longitudinal" if v[sym].sum() > v[~sym].sum() else "lateral")
    heading_share = np.array([abs(V[HEADING_INDEX, i]) / max(np.linalg.norm(V[:9, i]), 1e-300)
                              for i in range(len(w))])
    lateral = [i for i, lab in enumerate(labels) if lab == "lateral"]
    neutral = None
    if not law.senses_heading:
        cands = [i for i in lateral if abs(w[i] - 1.0) <= HEADING_TOL]
        if cands:
            neutral = max(cands, key=lambda i: heading_share[i])
            labels[neutral] = "heading"
    elif lateral:
        labels[max(lateral, key=lambda i: heading_share[i])] = "heading"
    return labels, neutral


@dataclass(frozen=True)
class ClosedLoop3D:
    """The closed-loop 3-D multipliers (module docstring).

    Attributes
    ----------
    multipliers : every closed-loop multiplier but the neutral heading one, sorted by decreasing modulus
    eigenvectors : their right eigenvectors (columns, in ``state_names``)
    modes : a label per multiplier: 'longitudinal', 'lateral', 'heading' (the controlled heading mode) or 'zero'
    heading_multiplier : the neutral heading multiplier (None when the controller senses the heading)
    state_names : the augmented state
    matrix : the closed-loop matrix
    """

    multipliers: np.ndarray
    eigenvectors: np.ndarray
    modes: list
    heading_multiplier: complex | None
    state_names: list
    matrix: np.ndarray

    @property
    def max_abs_multiplier(self) -> float:
        """max |mu| over every mode but the neutral heading."""
        return float(np.max(np.abs(self.multipliers))) if len(self.multipliers) else 0.0

    @property
    def stable(self) -> bool:
        return self.max_abs_multiplier < 1.0

    def max_abs(self, mode: str) -> float:
        """max |mu| over the modes with this label (0 if none)."""
        sel = [abs(m) for m, lab in zip(self.multipliers, self.modes) if lab == mode]
        return float(max(sel)) if sel else 0.0


def closed_loop_3d(lin: BeatLinearisation3D, law: ControlLaw3D) -> ClosedLoop3D:
    """The closed-loop 3-D multipliers, their modes and the heading (module docstring)."""
    M = closed_loop_matrix_3d(lin, law)
    w, V = np.linalg.eig(M)
    order = np.lexsort((-w.imag, -np.abs(w)))
    w, V = w[order], V[:, order]
    labels, neutral = mode_labels(w, V, law)
    keep = [i for i in range(len(w)) if i != neutral]
    return ClosedLoop3D(w[keep], V[:, keep], [labels[i] for i in keep],
                        None if neutral is None else complex(w[neutral]), closed_loop_state_names_3d(law), M)


@functools.lru_cache(maxsize=64)
def _cached_linearisation_3d(s0: tuple, pvec: tuple, orders: tuple, model, kinematics, tau_a: float, offset: float,
                             grid: tuple, backend: str, pause: tuple) -> BeatLinearisation3D:
    from ..params import FlyParams

    params = FlyParams.from_vector(np.array(pvec), orders)
    return linearise_beat_3d(np.array(s0), params, model, kinematics, tau_a, offset, np.array(grid), backend,
                             pause[0], pause[1])


def orbit_linearisation_3d(orbit: PeriodicOrbit, controller: Controller, steps: int | None = None,
                           backend: str | None = None) -> BeatLinearisation3D:
    """The actuated 3-D beat map of ``controller``'s actuators linearised about ``orbit`` at the controller's timing,
    on the orbit's own step grid (``steps``: a uniform grid instead); cached by content, so a sweep over gains
    reuses one linearisation per orbit and timing."""
    law = controller.law()
    model = orbit.model_options
    kin = controller.kinematics_3d(model.kinematics)
    grid = tuple(float(v) for v in orbit_grid(orbit, steps))
    backend = backend or orbit.backend
    return _cached_linearisation_3d(tuple(float(v) for v in orbit.s0),
                                    tuple(float(v) for v in orbit.params.to_vector()),
                                    tuple(orbit.params.waveform.orders), model, kin, law.actuation_phase,
                                    law.sensing_offset, grid, backend, (law.pause_phase, law.pause_half_width))


@dataclass
class ControlledOrbit3D(ControlledOrbit):
    """A periodic orbit with a controller attached, in 3-D (module docstring).

    ``multipliers``, ``eigenvectors``, ``max_abs_multiplier`` and ``stable`` are the closed-loop 3-D ones without
    the neutral heading multiplier (``heading_multiplier``, None when the controller holds the heading); ``modes``
    labels them.  ``open_loop_multipliers`` are the orbit's own (longitudinal) multipliers,
    ``open_loop_multipliers_3d`` its 3-D ones (the heading's 1 included) and ``open_loop_max_abs_multiplier_3d``
    their largest modulus but the heading's.
    """

    modes: list = field(default_factory=list)
    heading_multiplier: complex | None = None
    open_loop_multipliers_3d: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    open_loop_max_abs_multiplier_3d: float = float("nan")
    linearisation_3d: BeatLinearisation3D | None = field(default=None, repr=False)

    @property
    def open_loop_stable_3d(self) -> bool:
        return bool(self.open_loop_max_abs_multiplier_3d < 1.0)

    def max_abs(self, mode: str) -> float:
        """max |mu| of the closed loop over the modes with this label (0 if none)."""
        sel = [abs(m) for m, lab in zip(self.multipliers, self.modes) if lab == mode]
        return float(max(sel)) if sel else 0.0

    def to_dict(self) -> dict[str, Any]:
        """The orbit's keys plus the controller, the open loop (longitudinal and 3-D) and the closed loop's modes."""
        d = PeriodicOrbit.to_dict(self)
        h = self.heading_multiplier
        d.update({
            "controller": self.controller.to_dict(),
            "closed_loop": "3d",
            "closed_loop_state_names": list(self.closed_loop_state_names),
            "multiplier_modes": list(self.modes),
            "heading_multiplier": None if h is None else [float(h.real), float(h.imag)],
            "open_loop_multipliers": [[float(m.real), float(m.imag)] for m in self.open_loop_multipliers],
            "open_loop_max_abs_multiplier": float(self.open_loop_max_abs_multiplier),
            "open_loop_stable": self.open_loop_stable,
            "open_loop_multipliers_3d": [[float(m.real), float(m.imag)] for m in self.open_loop_multipliers_3d],
            "open_loop_max_abs_multiplier_3d": float(self.open_loop_max_abs_multiplier_3d),
            "open_loop_stable_3d": self.open_loop_stable_3d,
        })
        lin = self.linearisation_3d
        if lin is not None:
            ch = list(self.controller.law_3d().channels)
            d["actuator_sensitivity"] = {
                "channels": [CHANNELS[c] for c in ch], "actuators": [lin.actuators[c] for c in ch],
                "B0": lin.B0[:, ch].T.tolist(), "B1": lin.B1[:, ch].T.tolist(), "state_names": list(MINIMAL_3D_NAMES),
                "actuation_phase": lin.actuation_phase, "sensing_offset": lin.sensing_offset, "steps": lin.steps,
                "fixed_point_residual": lin.fixed_point_residual}
        return d


def controlled_orbit_3d(orbit: PeriodicOrbit, controller: Controller, steps: int | None = None,
                        backend: str | None = None) -> ControlledOrbit3D:
    """Attach ``controller`` to a solved orbit in 3-D: the closed-loop 3-D multipliers (module docstring).

    ``orbit`` is the open-loop orbit (a longitudinal :class:`ControlledOrbit` is accepted: its orbit is used);
    ``controller`` any controller (without roll and yaw actuators only its pitch channel acts, and the lateral
    modes stay open-loop).  A failed orbit gives a failed result (no multipliers).  ``steps``: a uniform RK4 grid of
    that many steps per beat instead of the orbit's own.
    """
    if isinstance(orbit, ControlledOrbit3D):
        raise FlycasError("controlled_orbit_3d needs the open-loop orbit, got a ControlledOrbit3D")
    law = controller.law_3d()
    base = {f: getattr(orbit, f) for f in PeriodicOrbit.__dataclass_fields__}
    mu_open = np.asarray(orbit.open_loop_multipliers if isinstance(orbit, ControlledOrbit) else orbit.multipliers)
    mu_open_max = float(np.max(np.abs(mu_open))) if len(mu_open) else float("nan")
    names = closed_loop_state_names_3d(law)
    common = dict(controller=controller, open_loop_multipliers=mu_open, open_loop_max_abs_multiplier=mu_open_max)
    if not orbit.success:
        n = len(names)
        base.update(multipliers=np.full(n, np.nan + 0j), eigenvectors=np.full((n, n), np.nan + 0j),
                    max_abs_multiplier=float("nan"), stable=False)
        return ControlledOrbit3D(**base, **common, closed_loop_state_names=names)
    lin = orbit_linearisation_3d(orbit, controller, steps, backend)
    cl = closed_loop_3d(lin, law)
    mu3 = lin.open_loop_multipliers
    i_h = int(np.argmin(np.abs(mu3 - 1.0)))
    open_max = float(np.max(np.abs(np.delete(mu3, i_h))))
    base.update(multipliers=cl.multipliers, eigenvectors=cl.eigenvectors, max_abs_multiplier=cl.max_abs_multiplier,
                stable=cl.stable)
    return ControlledOrbit3D(**base, **common, closed_loop_state_names=cl.state_names, modes=cl.modes,
                             heading_multiplier=cl.heading_multiplier, open_loop_multipliers_3d=mu3,
                             open_loop_max_abs_multiplier_3d=open_max, linearisation_3d=lin)


def attach_controller(orbit: PeriodicOrbit, controller: Controller, full_3d: bool = False, steps: int | None = None,
                      backend: str | None = None) -> ControlledOrbit:
    """The closed loop of ``controller`` at a solved orbit: in 3-D (:func:`controlled_orbit_3d`) for a 3-D controller
    or with ``full_3d``, else the longitudinal closed loop (:func:`flycas.control.controlled_orbit`)."""
    if controller.three_d or full_3d:
        return controlled_orbit_3d(orbit, controller, steps=steps, backend=backend)
    return controlled_orbit(orbit, controller, steps=steps, backend=backend)
