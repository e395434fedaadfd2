"""Design for stability: the fly's multiplier gradients, and its closed loop as a smooth NLP constraint.

Two things the design NLP of :mod:`flycas.optimize` and the studies (``benchmarks/stability_design_study.py``)
need beyond the engine's :mod:`flycas.periodic.multiplier_sensitivity` and :mod:`flycas.periodic.design_nlp`:

* :func:`orbit_multiplier_sensitivities` -- d mu / d p of a fly orbit for parameters by their user-facing names,
  per user unit (per mm of hinge height, per degree of stroke amplitude, per mg of wing mass ...);
* the closed loop of :mod:`flycas.control` as an expression of the NLP's unknowns: the actuated model's period map
  along the orbit's own shooting intervals gives A = ds_(k+1)/ds_k and B0, B1 = ds_(k+1)/du_(k-1), ds_(k+1)/du_k
  (:func:`flycas.periodic.multiplier_sensitivity.period_map_jacobians`: the same RK4 steps as the beat map of
  :mod:`flycas.control.beat_map` when that takes the orbit's N x M steps -- the tests compare them), and the
  closed-loop matrix is :func:`flycas.control.closed_loop_matrix` itself.  That function is numeric; it is *bilinear*
  in the linearisation (A, B0, B1) and the gains K (read off its formula: A, B0 enter linearly, B1 through
  outer(B1, r_u) with r_u linear in K), so it is written as

      vec(M_cl) = c + E l + F K + G kron(l, K),      l = (vec A, B0, B1),

  with c, E, F, G read off by evaluating ``closed_loop_matrix`` on unit inputs -- exact, because a bilinear map is
  determined by those values -- and the reconstruction is checked against a direct evaluation at a random point
  when it is built (a change of ``closed_loop_matrix`` that broke bilinearity would raise, not go unnoticed).

The closed-loop constraint supports the controllers whose timing makes the beat start at the Poincare section:
integer latencies with sensing at phase 0 (then the sensed state is the section state, H = I, G0 = G1 = 0); the
gains K_theta, K_omega, K_v may be design variables (:data:`GAIN_NAMES`), an integral gain stays fixed.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from .errors import FlycasError
from .params import FlyParams, spec

__all__ = ["GAIN_NAMES", "orbit_multiplier_sensitivities", "closed_loop_key", "closed_loop_hook",
           "closed_loop_expression", "actuated_ode", "actuated_vector", "gain_scale", "INPUTS", "ClosedLoopKey"]

GAIN_NAMES = ("controller_gain_pitch", "controller_gain_pitch_rate", "controller_gain_velocity_x")
"""Controller gains that can be design variables of the closed-loop NLP (user units, :mod:`flycas.control`)."""

INPUTS = ("actuator_previous", "actuator_current")
"""The actuated model's command inputs u_(k-1), u_k (:data:`flycas.control.actuators.INPUT_NAMES`)."""

_GAIN_SCALE = {"controller_gain_pitch": 1.0, "controller_gain_pitch_rate": 10.0, "controller_gain_velocity_x": 10.0}


def gain_scale(name: str) -> float:
    """Typical magnitude of a gain in user units (the NLP's unknowns are gain / scale)."""
    return _GAIN_SCALE[name]


# --- multiplier gradients on the fly's orbits ---------------------------------------------------------------------
def orbit_multiplier_sensitivities(orbit, parameters: Sequence[str], cluster_tol: float = 1e-6):
    """d mu / d p of a fly orbit (:class:`~flycas.orbit.PeriodicOrbit`), parameters by user-facing name.

    The engine's :func:`~flycas.periodic.multiplier_sensitivity.multiplier_sensitivities` on the orbit's solution,
    converted to user units: every derivative is per user unit of its parameter (mm, deg, mg, ...).  Free
    parameters of the orbit (e.g. the trimmed stroke amplitude of a hover) move with the others: their derivatives
    are in ``dfree`` (per user unit of both).  Returns the engine's
    :class:`~flycas.periodic.multiplier_sensitivity.MultiplierSensitivity` with ``parameters`` the user names.
    """
    from .periodic.multiplier_sensitivity import multiplier_sensitivities

    if orbit.solution is None:
        raise FlycasError("orbit_multiplier_sensitivities: the orbit has no solution (loaded from a file?): "
                          "solve it first")
    parameters = tuple(parameters)
    specs = [spec(n) for n in parameters]
    fields = [sp.field for sp in specs]
    s = multiplier_sensitivities(orbit.solution, fields, cluster_tol)
    u = np.array([sp.scale for sp in specs])  # internal units per user unit
    s.dmu = s.dmu * u
    s.dabs = s.dabs * u
    s.darg = s.darg * u
    s.dmax_abs = s.dmax_abs * u
    s.dmonodromy = s.dmonodromy * u[:, None, None]
    s.dperiod = s.dperiod * u
    s.dx0 = s.dx0 * u[:, None]
    s.cluster_dmean = {k: v * u for k, v in s.cluster_dmean.items()}
    free_user = {spec(n).field: n for n in orbit.free}
    s.dfree = {free_user.get(k, k): v * u / spec(free_user[k]).scale if k in free_user else v
               for k, v in s.dfree.items()}
    s.parameters = parameters
    return s


# --- the closed loop as an expression --------------------------------------------------------------------------
@dataclass(frozen=True)
class ClosedLoopKey:
    """What the closed-loop constraint is built from (hashable: NLPs are cached by it).

    controller : the Controller (its fixed gains and timing);  gains : the gains that are design variables
    factors : internal gain per user unit, for (K_theta, K_omega, K_v);  period : T [ms] (enters with K_I only)
    """

    controller: object
    gains: tuple
    factors: tuple
    period: float


def closed_loop_key(controller, gains: Sequence[str], params: FlyParams, transcription) -> ClosedLoopKey:
    """Validate a controller for the closed-loop NLP and describe it (module docstring)."""
    from .periodic import MultipleShooting

    law = controller.law()
    if law.sensing_offset != 0.0 or law.actuation_phase != 0.0:
        raise FlycasError(f"the closed-loop NLP needs an integer latency with sensing at phase 0 (latency "
                          f"{controller.latency_beats:g} beats, sensing phase {controller.sensing_phase_deg:g} deg)")
    if controller.actuator == "pause":
        raise FlycasError("the closed-loop NLP supports the angle actuators (not the pause)")
    if not isinstance(transcription, MultipleShooting) or transcription.mesh is not None:
        raise FlycasError("the closed-loop NLP needs a uniform multiple-shooting transcription (its intervals are "
                          "the beat map's RK4 steps)")
    for g in gains:
        if g not in GAIN_NAMES:
            raise FlycasError(f"{g!r} cannot be a design variable (gains: {', '.join(GAIN_NAMES)})")
    unit = controller.with_values(controller_gain_pitch=1.0, controller_gain_pitch_rate=1.0,
                                  controller_gain_velocity_x=1.0, controller_gain_pitch_integral=0.0)
    factors = tuple(float(v) for v in unit.law().K)
    return ClosedLoopKey(controller, tuple(gains), factors, float(params.period))


def actuated_ode(model, controller):
    """The fly ODE of the actuated model (:mod:`flycas.control.actuators`): parameters + :data:`INPUTS`, ..."""
    from .phase import fly_ode

    return fly_ode(dataclasses.replace(model, kinematics=controller.kinematics(model.kinematics)))


def actuated_vector(params: FlyParams, controller) -> np.ndarray:
    """The actuated model's parameter vector at rest: u_(k-1) = u_k = 0, actuation phase 0 (and the pause's
    shape, unused by the angle actuators)."""
    from .control.actuators import input_values

    law = controller.law()
    return np.concatenate([params.to_vector(), input_values(0.0, 0.0, 0.0, law.pause_phase, law.pause_half_width)])


@functools.lru_cache(maxsize=32)
def _bilinear_form(law, period: float, actuator: str):
    """(c, E, F, G) of vec(M_cl) = c + E l + F K + G kron(l, K) (module docstring), read off
    ``closed_loop_matrix`` and checked at a random point."""
    from .control.beat_map import BeatLinearisation
    from .control.closed_loop import closed_loop_matrix

    def lin(l):
        return BeatLinearisation(A=l[:16].reshape(4, 4, order="F"), B0=l[16:20], B1=l[20:24], H=np.eye(4),
                                 G0=np.zeros(4), G1=np.zeros(4), s_section=np.zeros(4), s_sensed=np.zeros(4),
                                 actuation_phase=0.0, sensing_offset=0.0, period=period, steps=1,
                                 fixed_point_residual=0.0, actuator=actuator)

    def M(l, K):
        return closed_loop_matrix(lin(l), dataclasses.replace(law, K=tuple(float(v) for v in K))).ravel(order="F")

    nl, nk = 24, 3
    zl, zk = np.zeros(nl), np.zeros(nk)
    c = M(zl, zk)
    E = np.column_stack([M(np.eye(nl)[a], zk) - c for a in range(nl)])
    F = np.column_stack([M(zl, np.eye(nk)[j]) - c for j in range(nk)])
    G = np.column_stack([M(np.eye(nl)[a], np.eye(nk)[j]) - c - E[:, a] - F[:, j]
                         for a in range(nl) for j in range(nk)])
    rng = np.random.default_rng(0)
    l, K = rng.standard_normal(nl), rng.standard_normal(nk)
    err = np.max(np.abs(c + E @ l + F @ K + G @ np.kron(l, K) - M(l, K)))
    if err > 1e-12 * max(1.0, np.max(np.abs(M(l, K)))):
        raise FlycasError(f"closed_loop_matrix is not bilinear in (A, B0, B1) and the gains (error {err:.1e}): the "
                          "closed-loop NLP cannot be built on it")
    return c, E, F, G, int(round(np.sqrt(len(c))))


def closed_loop_expression(A, B0, B1, K, law, period: float, actuator: str = "stroke_mean"):
    """:func:`flycas.control.closed_loop_matrix` for symbolic (CasADi) A (4 x 4), B0, B1 (4) and gains K (3,
    internal units), with the law's delay, integral gain and timing (module docstring)."""
    c, E, F, G, n = _bilinear_form(dataclasses.replace(law, K=(0.0, 0.0, 0.0)), float(period), actuator)
    l = ca.vertcat(ca.vec(A), B0, B1)
    v = ca.DM(c) + ca.mtimes(ca.DM(E), l) + ca.mtimes(ca.DM(F), K) + ca.mtimes(ca.DM(G), ca.kron(l, K))
    return ca.reshape(v, n, n)


def closed_loop_hook(key: ClosedLoopKey):
    """The NLP's stability matrix for a closed loop (:class:`~flycas.periodic.design_nlp.StabilityMatrix`): the
    closed-loop matrix of the period map's A, B0, B1 and the gains (the NLP's extra variables, user units)."""
    from .periodic.design_nlp import StabilityMatrix

    ctl = key.controller
    law = ctl.law()
    fixed = np.array([ctl.gain_pitch, ctl.gain_pitch_rate, ctl.gain_velocity_x], dtype=float)

    def build(A, B, y):
        user = [y[key.gains.index(n)] if n in key.gains else fixed[i] for i, n in enumerate(GAIN_NAMES)]
        K = ca.vertcat(*[key.factors[i] * user[i] for i in range(3)])
        return closed_loop_expression(A, B[:, 0], B[:, 1], K, law, key.period, ctl.actuator)

    return StabilityMatrix(inputs=INPUTS, build=build, key=key)

