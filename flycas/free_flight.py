"""Forward flight simulation and the tethered fly.

Integration uses CasADi's CVODES (BDF/Adams with Newton iterations and exact Jacobians) on the model's exported
right-hand side in the wing-beat phase tau = (t - t0)/T, so that one integrator serves every frequency; tolerances
default to rtol = 1e-10, atol = 1e-12.  The quaternion of the 3-D model stays on the unit sphere by the stabilised
kinematics (:data:`flycas.dynamics.QUAT_STABILISATION`); :attr:`SimulationResult.quaternion_norm_error` reports
the largest deviation seen.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .errors import FlycasError
from .model import FlyModel, ModelOptions
from .params import FlyParams
from .phase import simulation_rhs
from .states import full_to_long, long_to_full, poincare_to_long, rest_state

__all__ = ["SimulationResult", "simulate", "tethered_force", "TetheredResult", "PerturbationResult",
           "perturbation_experiment"]

QUATERNION_TOL = 1e-6
"""A 3-D simulation whose quaternion norm leaves 1 by more than this is reported as failed."""


@functools.lru_cache(maxsize=32)
def _integrator(options: ModelOptions, kind: str, samples_per_beat: int, beats: int, rtol: float, atol: float,
                max_steps: int, backend: str = "vm"):
    g = simulation_rhs(options, kind, backend)
    Sym = ca.SX if g.is_a("SXFunction") else ca.MX
    x, tau, pa = Sym.sym("x", g.size1_in(0)), Sym.sym("tau"), Sym.sym("p", g.size1_in(2))
    grid = [k / samples_per_beat for k in range(1, beats * samples_per_beat + 1)]
    dae = {"x": x, "t": tau, "p": pa, "ode": g(x, tau, pa)}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps}
    return ca.integrator("flycas_sim", "cvodes", dae, 0.0, grid, opts)


@dataclass
class SimulationResult:
    """A forward simulation.

    Attributes
    ----------
    t : (n,) time [ms];  states : (n, nx) states (13 for ``kind='3d'``, 6 for ``'longitudinal'``)
    kind, params, beats, samples_per_beat, options
    success, message : integrator outcome (a failed integration is a result, not an exception)
    wall_time_s : integration wall time
    """

    t: np.ndarray
    states: np.ndarray
    kind: str
    params: FlyParams
    beats: int
    samples_per_beat: int
    options: ModelOptions
    success: bool
    message: str
    wall_time_s: float
    backend: str = "vm"
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def longitudinal_states(self) -> np.ndarray:
        """(n, 6) states (x, z, theta_b, v_x, v_z, w_y), projected from the 3-D states if needed."""
        if self.kind == "longitudinal":
            return self.states
        return np.array([full_to_long(x) for x in self.states])

    @property
    def full_states(self) -> np.ndarray:
        """(n, 13) 3-D states (embedded from the longitudinal ones if needed)."""
        if self.kind == "3d":
            return self.states
        return np.array([np.asarray(long_to_full(y)).ravel() for y in self.states])

    @property
    def lab_velocity(self) -> np.ndarray:
        """(n, 3) velocity of the body COM in the lab frame [m/s]."""
        X = self.full_states
        out = np.empty((len(X), 3))
        from .geometry import quat_to_rotmat

        for i, x in enumerate(X):
            out[i] = np.asarray(quat_to_rotmat(ca.DM(x[6:10])) @ ca.DM(x[3:6])).ravel()
        return out

    @property
    def pitch_deg(self) -> np.ndarray:
        """(n,) body pitch theta_b [deg]."""
        return np.degrees(self.longitudinal_states[:, 2])

    @property
    def quaternion_norm_error(self) -> float:
        """max_t | |q| - 1 | along the trajectory (0 for the longitudinal model)."""
        if self.kind != "3d":
            return 0.0
        return float(np.max(np.abs(np.linalg.norm(self.states[:, 6:10], axis=1) - 1.0)))

    def _per_beat_mean(self, col: int) -> np.ndarray:
        X = self.full_states
        T = self.params.period
        idx = np.arange(0, self.beats + 1) * self.samples_per_beat
        idx = idx[idx < len(X)]
        return np.diff(X[idx, col]) / T

    @property
    def mean_vx_per_beat(self) -> np.ndarray:
        """Mean horizontal (X) speed over each wing beat, (x(kT+T) - x(kT))/T [m/s]."""
        return self._per_beat_mean(0)

    @property
    def mean_vz_per_beat(self) -> np.ndarray:
        """Mean vertical (Z, up) speed over each wing beat [m/s]."""
        return self._per_beat_mean(2)

    def body_loads(self) -> dict[str, np.ndarray]:
        """Loads of the wings on the body at every sample, lab components, (n, 3) each (see FlyModel.body_loads)."""
        if "loads" not in self._cache:
            model = FlyModel.build(self.options)
            X = self.full_states
            n = len(X)
            f = model.body_loads_free.map(n)
            out = f(X.T, self.t.reshape(1, -1), np.tile(self.params.to_vector().reshape(-1, 1), (1, n)))
            from .geometry import quat_to_rotmat

            Rs = [np.asarray(quat_to_rotmat(ca.DM(x[6:10]))) for x in X]
            res = {}
            for name, val in zip(model.body_loads_free.name_out(), out):
                v = np.asarray(val).T
                res[name] = np.array([R @ vi for R, vi in zip(Rs, v)])
            self._cache["loads"] = res
        return self._cache["loads"]

    def to_dict(self) -> dict:
        """JSON-ready summary (no time series)."""
        return {
            "success": bool(self.success),
            "message": self.message,
            "kind": self.kind,
            "beats": self.beats,
            "mean_vx_per_beat": [float(v) for v in self.mean_vx_per_beat],
            "mean_vz_per_beat": [float(v) for v in self.mean_vz_per_beat],
            "final_pitch_deg": float(self.pitch_deg[-1]),
            "quaternion_norm_error": self.quaternion_norm_error,
            "wall_time_s": self.wall_time_s,
            "backend": self.backend,
            "params": self.params.to_dict(),
        }


def simulate(params: FlyParams | None = None, beats: int = 10, x0=None, kind: str = "longitudinal",
             samples_per_beat: int = 40, t0: float = 0.0, rtol: float = 1e-10, atol: float = 1e-12,
             options: ModelOptions | None = None, max_steps: int = 100000,
             backend: str | None = None) -> SimulationResult:
    """Integrate the free-flight model for ``beats`` wing beats.

    Parameters
    ----------
    params : model parameters (default: the model fly)
    beats : number of wing beats (>= 1)
    x0 : initial state; 6-vector for ``kind='longitudinal'``, 13-vector for ``'3d'``; default: at rest, upright.
        With the wing pitch a state (``options.wing_pitch``) 8 and 17 states; a 6- or 13-vector gets the wings at
        their spring's reference angle at rest (:func:`flycas.wing_pitch.pitch_reference`)
    kind : ``'longitudinal'`` (x, z, theta_b, v_x, v_z, w_y) or ``'3d'`` (13 states)
    samples_per_beat : output samples per wing beat
    t0 : start time [ms] (the wing phase at the start is 2 pi f t0)
    rtol, atol : CVODES tolerances
    options : structural model options
    max_steps : CVODES step budget between two output samples
    backend : 'auto' (default with a C compiler: compiled code from the cache, else the VM; flycas.backend), 'c' or 'vm'

    Returns
    -------
    SimulationResult (``success=False`` with the integrator's message if CVODES fails).
    """
    params = FlyParams() if params is None else params
    options = ModelOptions() if options is None else options
    options.check_params(params)
    if kind not in ("longitudinal", "3d"):
        raise FlycasError(f"kind = {kind!r}: expected 'longitudinal' or '3d'")
    if not isinstance(beats, (int, np.integer)) or beats < 1:
        raise FlycasError(f"beats = {beats!r}: expected an integer >= 1")
    if not isinstance(samples_per_beat, (int, np.integer)) or samples_per_beat < 1:
        raise FlycasError(f"samples_per_beat = {samples_per_beat!r}: expected an integer >= 1")
    nx = 13 if kind == "3d" else 6
    if x0 is None:
        x0 = rest_state() if kind == "3d" else np.zeros(6)
    if options.pitch_state:  # the wing pitch a state: (psi, psi_dot) per wing after the body's states
        from .wing_pitch import pitch_reference

        nx += 4 if kind == "3d" else 2
        if np.size(x0) == nx - (4 if kind == "3d" else 2):
            x0 = np.concatenate([np.asarray(x0, float).ravel(), list(pitch_reference(params, options, t0))
                                 * (2 if kind == "3d" else 1)])
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (nx,):
        raise FlycasError(f"x0 has {x0.size} entries, expected {nx} for kind={kind!r}")
    if not np.all(np.isfinite(x0)):
        raise FlycasError("x0 contains non-finite values")
    if kind == "3d" and abs(np.linalg.norm(x0[6:10]) - 1.0) > QUATERNION_TOL:
        raise FlycasError(f"x0: the quaternion x0[6:10] has norm {np.linalg.norm(x0[6:10]):.6g}; expected a unit "
                         "quaternion (q0, q1, q2, q3)")
    from .backend import resolve_backend

    backend = resolve_backend(backend)
    F = _integrator(options, kind, int(samples_per_beat), int(beats), float(rtol), float(atol), int(max_steps),
                    backend)
    T = params.period
    t = t0 + T * np.arange(0, beats * samples_per_beat + 1) / samples_per_beat
    pv = np.concatenate([params.to_vector(), [t0]])
    start = time.perf_counter()
    try:
        xf = np.asarray(F(x0=x0, p=pv)["xf"]).T
        states = np.vstack([x0, xf])
        ok = bool(np.all(np.isfinite(states)))
        msg = "ok" if ok else "non-finite state"
        if ok and kind == "3d":
            qerr = float(np.max(np.abs(np.linalg.norm(states[:, 6:10], axis=1) - 1.0)))
            if qerr > QUATERNION_TOL:
                ok, msg = False, f"non-unit quaternion: | |q| - 1 | reached {qerr:.2e} (tolerance {QUATERNION_TOL:g})"
    except RuntimeError as err:
        states = x0.reshape(1, -1)
        t = t[:1]
        ok, msg = False, f"integration failed: {str(err).splitlines()[0][:200]}"
    wall = time.perf_counter() - start
    return SimulationResult(t, states, kind, params, int(beats), int(samples_per_beat), options, ok, msg, wall,
                            backend)


@dataclass(frozen=True)
class TetheredResult:
    """Wing-beat-averaged aerodynamic force on a fly held fixed (upright, at rest), lab components."""

    mean_force: np.ndarray
    weight: float
    n_time: int
    params: FlyParams

    @property
    def mean_force_over_weight(self) -> np.ndarray:
        return self.mean_force / self.weight

    def to_dict(self) -> dict:
        return {
            "success": True,
            "mean_force_mN": [float(v) for v in self.mean_force],  # internal force unit mg mm/ms^2 = mN
            "mean_force_over_weight": [float(v) for v in self.mean_force_over_weight],
            "weight_mN": float(self.weight),
            "n_time": self.n_time,
            "params": self.params.to_dict(),
        }


def tethered_force(params: FlyParams | None = None, n_time: int = 2000,
                   options: ModelOptions | None = None) -> TetheredResult:
    """Average over one wing beat of the total aerodynamic force (lift, drag, added mass) on both wings.

    The body is held fixed upright at rest (a_b = beta_b = 0), so the wings move exactly as prescribed.  The
    average is the periodic trapezoidal rule with ``n_time`` samples (spectrally accurate for a smooth periodic
    integrand).  Force in mg mm/ms^2 (= mN); ``mean_force_over_weight`` divides by m_t g.
    """
    params = FlyParams() if params is None else params
    options = ModelOptions() if options is None else options
    options.check_params(params)
    model = FlyModel.build(options)
    T = params.period
    ts = np.arange(n_time) * T / n_time
    f = model.body_loads.map(n_time)
    x = np.tile(rest_state().reshape(-1, 1), (1, n_time))
    zeros = np.zeros((3, n_time))
    out = f(x, ts.reshape(1, -1), np.tile(params.to_vector().reshape(-1, 1), (1, n_time)), zeros, zeros)
    F = np.asarray(out[model.body_loads.name_out().index("F_aero")])
    weight = params.total_mass * params.aerodynamics.gravity
    return TetheredResult(F.mean(axis=1), float(weight), int(n_time), params)


@dataclass
class PerturbationResult:
    """A perturbation experiment (figure 2a-c): the periodic orbit started with a pitch deviation.

    ``simulation`` holds the perturbed time series; ``pitch_deviation_per_beat`` the pitch difference from the
    periodic orbit, theta_b(kT) - theta_b*(0), sampled once per wing beat [deg]; ``multipliers`` the orbit's.
    """

    simulation: SimulationResult
    pitch_deviation_deg: float
    pitch_deviation_per_beat: np.ndarray
    multipliers: np.ndarray

    def fitted_rate(self, start: int = 5, stop: int | None = None, order: int = 4) -> float:
        """Growth rate per beat of the deviation envelope, fitted from the sampled pitch alone.

        A deviation that is a sum of Floquet modes obeys a linear recurrence d_{k+n} = sum_j a_j d_{k+j} whose
        characteristic roots are the multipliers (Prony's method).  The coefficients are fitted by least squares
        over beats ``start``..``stop``; the result is ln max|root|, which is ln max|mu| when the data are linear.
        """
        d = self.pitch_deviation_per_beat[start:stop]
        n = order
        if len(d) < 2 * n + 2:
            raise FlycasError(f"need at least {2 * n + 2} beats for an order-{n} fit, have {len(d)}")
        A = np.column_stack([d[j:len(d) - n + j] for j in range(n)])
        b = d[n:]
        coef, *_ = np.linalg.lstsq(A, b, rcond=None)
        roots = np.roots(np.concatenate([[1.0], -coef[::-1]]))
        return float(np.log(np.max(np.abs(roots))))


def perturbation_experiment(orbit, pitch_deviation_deg: float, beats: int = 40, samples_per_beat: int = 20,
                            rtol: float = 1e-11, atol: float = 1e-13, backend: str | None = None) -> PerturbationResult:
    """Start from the periodic state of ``orbit`` with body pitch changed by ``pitch_deviation_deg`` and integrate.

    The paper uses 0.1 deg for hovering and ascending flight and 20 deg for descending flight (figure 2a-c).
    """
    s0 = np.asarray(orbit.s0, dtype=float)
    y0 = poincare_to_long(s0)
    y0[2] += math.radians(pitch_deviation_deg)
    options = ModelOptions(**orbit.model) if getattr(orbit, "model", None) else ModelOptions()
    sim = simulate(orbit.params, beats=beats, x0=y0, samples_per_beat=samples_per_beat, rtol=rtol, atol=atol,
                   options=options, backend=backend)
    idx = np.arange(0, len(sim.states), samples_per_beat)
    dev = np.degrees(sim.states[idx, 2] - s0[2])
    return PerturbationResult(sim, float(pitch_deviation_deg), dev, np.asarray(orbit.multipliers))
