"""The fly's right-hand sides in wing-beat phase, built and compiled once per model structure.

* :func:`fly_ode` -- the longitudinal model as a forced :class:`~flycas.periodic.PeriodicODE` for the periodic-orbit
  engine: state s = (v_x, v_z, theta_b, omega_y) (:data:`flycas.states.POINCARE_NAMES`; followed by the wing's
  (psi, psi_dot) when the wing pitch is a state, :mod:`flycas.wing_pitch`), forcing period
  T = 1/f (the wing-beat frequency is a parameter, so it can be free), averages (mean_vx, mean_vz), the period
  means of the lab-frame velocity [m/s].  Parameters are the internal fields of :class:`~flycas.params.FlyParams`
  (mm, mg, ms, rad; names without units, e.g. ``stroke_amplitude`` in rad), in the order of the parameter vector,
  followed by the waveform coefficients of the model's kinematics family (``stroke_sin1``, ...; dimensionless).
* :func:`simulation_rhs` -- dx/dtau = T f(x, t0 + T tau, p) of the longitudinal or 3-D model for forward
  simulations, as a Function (x, tau, [p; t0]).  The longitudinal one is built from the orbit engine's compiled
  phase right-hand side, so one compiled library serves simulations and orbit solves.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .errors import FlycasError
from .model import FlyModel, ModelOptions
from .params import SPECS, FlyParams, param_index
from .periodic import PeriodicODE
from .states import long_to_poincare, poincare_names, poincare_to_long

__all__ = ["fly_ode", "simulation_rhs", "STATE_SCALE", "PITCH_STATE_SCALE", "AVERAGE_NAMES", "FIELD_NAMES"]

STATE_SCALE = np.array([0.1, 0.1, 0.1, 0.02])
"""Typical magnitudes of s used to scale the unknowns (m/s, m/s, rad, rad/ms)."""

PITCH_STATE_SCALE = np.array([1.0, 1.0])
"""Typical magnitudes of the pitch tail (psi, psi_dot) of s [rad, rad/ms] (wing pitch joints with a state)."""

AVERAGE_NAMES = ("mean_vx", "mean_vz")
"""The fly ODE's averages: mean horizontal and vertical speed over a period [m/s]."""

FIELD_NAMES = tuple(sp.field for sp in SPECS)
"""The fly ODE's parameter names: the internal fields of FlyParams (internal units), in parameter-vector order."""

_IFREQ = param_index("frequency_hz")


def _param_scale(n_coefficients: int = 0) -> np.ndarray:
    """Typical magnitude of each parameter (internal units): its default, or its unit scale if the default is 0;
    1 for the waveform coefficients (fractions of an amplitude)."""
    v = np.abs(FlyParams().to_vector())
    base = np.where(v > 0, v, np.array([sp.scale for sp in SPECS]))
    return np.concatenate([base, np.ones(n_coefficients)])


@functools.lru_cache(maxsize=16)
def fly_ode(model_options: ModelOptions = ModelOptions()) -> PeriodicODE:
    """The fly's longitudinal model as a forced periodic ODE (module docstring)."""
    if getattr(model_options.kinematics, "asymmetric", False):
        raise FlycasError("the longitudinal model needs wings that move alike; an asymmetric kinematics family "
                          f"({model_options.kinematics.family!r}) drives the 3-D model only")
    model = FlyModel.build(model_options)
    pitch = model_options.pitch_state
    s, t, p = ca.SX.sym("s", 6 if pitch else 4), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    dy = model.rhs_long(poincare_to_long(s), t, p)
    f = ca.Function("fly_poincare", [s, t, p], [long_to_poincare(dy)], ["s", "t", "p"], ["ds"])
    g = ca.Function("fly_mean_velocity", [s, t, p], [ca.vertcat(dy[0], dy[1])], ["s", "t", "p"], ["v"])
    period = ca.Function("fly_period", [p], [1.0 / p[_IFREQ]])
    coefs = model_options.kinematics.coefficient_names()
    defaults = np.concatenate([FlyParams().to_vector(), np.zeros(len(coefs))])
    return PeriodicODE.forced(f, period, poincare_names(pitch), FIELD_NAMES + tuple(coefs), averages=g,
                              average_names=AVERAGE_NAMES,
                              state_scale=np.concatenate([STATE_SCALE, PITCH_STATE_SCALE]) if pitch else STATE_SCALE,
                              param_scale=_param_scale(len(coefs)), param_defaults=defaults, name="fly")


@functools.lru_cache(maxsize=16)
def simulation_rhs(options: ModelOptions, kind: str, backend: str) -> ca.Function:
    """dx/dtau = T f(x, t0 + T tau, p) as a Function (x, tau, [p; t0]); compiled for backend 'c'."""
    model = FlyModel.build(options)
    if kind == "longitudinal":
        g = fly_ode(options).phase_rhs(backend)
        Sym = ca.SX if g.is_a("SXFunction") else ca.MX
        y, tau, pa = Sym.sym("y", model.ny), Sym.sym("tau"), Sym.sym("p", model.n_p + 1)
        p, t0 = pa[: model.n_p], pa[model.n_p]
        T = 1.0 / p[_IFREQ]
        ds, dq = g(long_to_poincare(y), tau + t0 * p[_IFREQ], p, T)
        dy = ca.vertcat(dq[0], dq[1], ds[2], ds[0], ds[1], ds[3], *[ds[i] for i in range(4, model.ny - 2)])
        return ca.Function("flycas_sim_longitudinal", [y, tau, pa], [dy])
    if kind != "3d":
        raise FlycasError(f"kind = {kind!r}: expected 'longitudinal' or '3d'")
    x, tau, pa = ca.SX.sym("x", model.nx), ca.SX.sym("tau"), ca.SX.sym("p", model.n_p + 1)
    p, t0 = pa[: model.n_p], pa[model.n_p]
    T = 1.0 / p[_IFREQ]
    g = ca.Function("flycas_sim_3d", [x, tau, pa], ca.cse([T * model.rhs(x, t0 + T * tau, p)]))
    if backend in ("c", "auto"):
        from .backend import compile_function

        g = compile_function(g, wait=backend == "c")  # 'auto': from the cache, else the VM (flycas.backend)
    return g
