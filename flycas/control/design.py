"""Controller design on the closed-loop multipliers: stability maps, the largest stabilising latency, optimal gains.

Everything here evaluates the augmented closed-loop matrix of :mod:`flycas.control.closed_loop` on the cached
linearisation of the beat map (one per orbit, actuator and timing), so a map of 10^4 gains costs a fraction of a
second; the latency changes the linearisation only through the actuation phase and the sensing offset
(fractional latencies), which :func:`~flycas.control.closed_loop.orbit_linearisation` caches too.

The spectral radius rho(K) = max |mu_i(K)| is continuous but not smooth (it has kinks where two multipliers
exchange the lead, and a multiple eigenvalue is not differentiable), so it is minimised by a derivative-free method:
the best points of a grid are refined by Nelder-Mead (SciPy, tolerance ``xatol`` in the gains and ``fatol`` in
rho), and the result is checked by evaluating rho at random points of a small box around it (:class:`GainOptimum`
reports the smallest value found there, which must not be below the optimum by more than ``fatol``).

For a 3-D controller (roll and yaw actuators; :mod:`flycas.control.closed_loop3d`) every function here that takes
the objective 'max' works on the closed loop in 3-D, the neutral heading multiplier excluded: stability maps over the
roll gains and the latency, optimal roll gains, the largest stabilising roll latency.

The *heave mode*.  Pitch feedback hardly moves one open-loop multiplier: the real one whose eigenvector is almost
pure vertical speed v_z (0.982 for the fastest ascent at 80 deg, 0.987 for hover at h = 1 mm), so over a whole region
of gains max |mu| equals it and its minimiser is not unique.  :func:`controlled_radius` is the spectral radius
without that mode (identified by its eigenvector: the closed-loop mode whose state part is dominated by v_z); its
minimiser is what :func:`optimise_gains` returns with ``objective='controlled'``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import FlycasError
from ..phase import STATE_SCALE
from ..states import MINIMAL_3D_NAMES
from .closed_loop import closed_loop_matrix, orbit_linearisation
from .closed_loop3d import closed_loop_3d, orbit_linearisation_3d
from .controller import Controller

__all__ = ["spectral_radius", "controlled_radius", "lateral_radius", "linear_roll_itae", "heave_mode", "stability_map", "region_bounds", "GainOptimum",
           "optimise_gains", "LatencyLimit", "largest_stabilising_latency", "HEAVE_SHARE", "linear_settling_beats",
           "linear_pitch_itae", "stability_region"]

ROLL_INDEX = MINIMAL_3D_NAMES.index("phi_b")
"""Index of the roll angle in the 3-D closed loop's state (the minimal coordinates come first)."""

HEAVE_SHARE = 0.9
"""A closed-loop mode is the heave mode when v_z carries at least this share of its (scaled) state part's norm."""


def _eig(orbit, controller: Controller, backend=None):
    if controller.three_d:
        raise FlycasError("objective 'controlled' (the heave mode excluded) is for longitudinal controllers; a 3-D "
                          "controller's objective is 'max' (every mode but the neutral heading)")
    lin = orbit_linearisation(orbit, controller, backend=backend)
    M = closed_loop_matrix(lin, controller.law())
    return np.linalg.eig(M)


def spectral_radius(orbit, controller: Controller, backend=None) -> float:
    """max |mu| of the closed loop; for a 3-D controller (:attr:`Controller.three_d`) that of the closed loop in 3-D,
    the neutral heading multiplier excluded (:mod:`flycas.control.closed_loop3d`)."""
    if controller.three_d:
        lin = orbit_linearisation_3d(orbit, controller, backend=backend)
        return closed_loop_3d(lin, controller.law_3d()).max_abs_multiplier
    w, _ = _eig(orbit, controller, backend)
    return float(np.max(np.abs(w)))


def lateral_radius(orbit, controller: Controller, backend=None) -> float:
    """max |mu| over the lateral modes of the closed loop in 3-D (a 3-D controller; the heading excluded): what roll
    and yaw feedback act on -- the symmetric and the lateral modes decouple exactly, so it does not depend on the
    pitch gains."""
    if not controller.three_d:
        raise FlycasError("objective 'lateral' needs a 3-D controller (roll_actuator or yaw_actuator)")
    lin = orbit_linearisation_3d(orbit, controller, backend=backend)
    return closed_loop_3d(lin, controller.law_3d()).max_abs("lateral")


def heave_mode(w: np.ndarray, V: np.ndarray) -> int | None:
    """Index of the heave mode among closed-loop eigenpairs (w, V): real, and v_z dominates its scaled state part;
    None if no mode qualifies."""
    best, share_best = None, HEAVE_SHARE
    for i in range(len(w)):
        if abs(w[i].imag) > 1e-12:
            continue
        s = V[:4, i] / STATE_SCALE
        n = np.linalg.norm(s)
        if n == 0:
            continue
        share = abs(s[1]) / n
        if share >= share_best:
            best, share_best = i, share
    return best


def controlled_radius(orbit, controller: Controller, backend=None) -> float:
    """max |mu| over the closed-loop multipliers other than the heave mode (module docstring)."""
    w, V = _eig(orbit, controller, backend)
    i = heave_mode(w, V)
    rest = np.delete(w, i) if i is not None else w
    return float(np.max(np.abs(rest)))


def stability_map(orbit, controller: Controller, x_name: str, x_values: Sequence[float], y_name: str,
                  y_values: Sequence[float], objective: str = "max", backend=None) -> np.ndarray:
    """rho over a grid of two controller parameters (user-facing names and units), shape (len(x), len(y)).

    ``objective`` 'max' (max |mu|), 'controlled' (:func:`controlled_radius`), 'itae' (:func:`linear_pitch_itae`),
    'lateral' (:func:`lateral_radius`) or 'roll_itae' (:func:`linear_roll_itae`).  The other parameters are those of
    ``controller``.  The latency may be one of the two axes (each value gets its linearisation).
    """
    f = _objective(objective)
    out = np.empty((len(x_values), len(y_values)))
    for i, x in enumerate(x_values):
        for j, y in enumerate(y_values):
            out[i, j] = f(orbit, controller.with_values(**{x_name: float(x), y_name: float(y)}), backend=backend)
    return out


def _objective(objective: str):
    if objective == "max":
        return spectral_radius
    if objective == "controlled":
        return controlled_radius
    if objective == "itae":
        return linear_pitch_itae
    if objective == "lateral":
        return lateral_radius
    if objective == "roll_itae":
        return linear_roll_itae
    raise FlycasError(f"objective = {objective!r}: expected 'max', 'controlled', 'itae', 'lateral' or 'roll_itae'")


def stability_region(orbit, controller: Controller, x_name: str, x_range, y_name: str, y_range, n: int = 121,
                     max_expansions: int = 4, seed=None, backend=None, objective: str = "max") -> dict:
    """The region max |mu| < 1 in two controller parameters, on a grid that grows until the region is inside it
    (``objective`` as for :func:`stability_map`: 'lateral' gives the region in which a 3-D controller's roll and yaw
    feedback stabilise the lateral modes).

    Starts from ``x_range`` x ``y_range`` (n x n points); while the region touches an edge of the grid, that edge
    moves out by the grid's width (at most ``max_expansions`` times).  Then the bounding box of the region, padded by
    two cells, is gridded again at n x n and its bounds returned (:func:`region_bounds`, with ``x``, ``y`` the
    grids and ``rho`` the map of the final grid, and ``expanded`` how often the first grid grew).  A region too
    small for the first grid is found from ``seed``, a stabilising (x, y) (e.g. :func:`optimise_gains`' optimum of
    max |mu|): the grid restarts on a box of a twentieth of the ranges around it.
    """
    x0, x1 = (float(v) for v in x_range)
    y0, y1 = (float(v) for v in y_range)
    grown = 0
    seeded = False
    while True:
        xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
        rho = stability_map(orbit, controller, x_name, xs, y_name, ys, objective=objective, backend=backend)
        inside = rho < 1.0
        if not inside.any() and seed is not None and not seeded:
            seeded = True
            wx, wy = (x1 - x0) / 40, (y1 - y0) / 40
            x0, x1, y0, y1 = seed[0] - wx, seed[0] + wx, seed[1] - wy, seed[1] + wy
            continue
        if not inside.any() or grown >= max_expansions:
            break
        edges = {"x0": inside[0].any(), "x1": inside[-1].any(), "y0": inside[:, 0].any(), "y1": inside[:, -1].any()}
        if not any(edges.values()):
            break
        wx, wy = x1 - x0, y1 - y0
        x0, x1 = x0 - wx * edges["x0"], x1 + wx * edges["x1"]
        y0, y1 = y0 - wy * edges["y0"], y1 + wy * edges["y1"]
        grown += 1
    if inside.any():
        b = region_bounds(rho, xs, ys)
        dx, dy = xs[1] - xs[0], ys[1] - ys[0]
        xs = np.linspace(b["x"][0] - 2 * dx, b["x"][1] + 2 * dx, n)
        ys = np.linspace(b["y"][0] - 2 * dy, b["y"][1] + 2 * dy, n)
        rho = stability_map(orbit, controller, x_name, xs, y_name, ys, objective=objective, backend=backend)
    out = region_bounds(rho, xs, ys)
    out.update(x_grid=xs, y_grid=ys, rho=rho, expanded=grown, seeded=seeded)
    return out


def region_bounds(rho: np.ndarray, x_values, y_values, level: float = 1.0) -> dict:
    """The bounding box of {rho < level} on a grid: x range, y range, the number of grid points inside, the grid
    spacing (the bounds' resolution), and whether the region touches the grid's edge (then a bound is the grid's).
    """
    inside = np.asarray(rho) < level
    x, y = np.asarray(x_values, float), np.asarray(y_values, float)
    out = {"points": int(inside.sum()), "dx": float(np.diff(x).max()) if len(x) > 1 else 0.0,
           "dy": float(np.diff(y).max()) if len(y) > 1 else 0.0}
    if not inside.any():
        out.update(x=None, y=None, touches_edge=False)
        return out
    I, J = np.nonzero(inside)
    out.update(x=[float(x[I.min()]), float(x[I.max()])], y=[float(y[J.min()]), float(y[J.max()])],
               touches_edge=bool(I.min() == 0 or J.min() == 0 or I.max() == len(x) - 1 or J.max() == len(y) - 1))
    return out


@dataclass(frozen=True)
class GainOptimum:
    """The result of :func:`optimise_gains`.

    Attributes
    ----------
    names, gains : tuple
        The optimised controller parameters and their values (user units).
    rho : float
        The objective at the optimum.
    max_abs_multiplier : float
        max |mu| there (all modes).
    objective : str
        'max', 'controlled' or 'itae'.
    evaluations : int
        Objective evaluations used.
    check_min : float
        The smallest objective among ``check_points`` random points within +-``check_box`` (relative, and at least
        +-``check_box`` absolute) of the optimum -- not below ``rho - fatol`` for a local minimum.
    controller : Controller
        The optimal controller.
    method : str
        A description of the method.
    starts : list
        The Nelder-Mead starting points.
    local_optima : list
        [[gains..., objective], ...]: every start's result.
    """

    names: tuple[str, ...]
    gains: tuple[float, ...]
    rho: float
    max_abs_multiplier: float
    objective: str
    evaluations: int
    check_min: float
    controller: Controller
    method: str = ""
    starts: list = field(default_factory=list)
    local_optima: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"names": list(self.names), "gains": list(self.gains), "rho": self.rho,
                "max_abs_multiplier": self.max_abs_multiplier, "objective": self.objective,
                "evaluations": self.evaluations, "check_min": self.check_min, "method": self.method,
                "controller": self.controller.to_dict()}


def optimise_gains(orbit, controller: Controller, names: Sequence[str], grids: Sequence[Sequence[float]],
                   objective: str = "controlled", n_starts: int = 3, xatol: float = 1e-6, fatol: float = 1e-10,
                   max_evaluations: int = 4000, check_points: int = 200, check_box: float = 1e-3, seed: int = 0,
                   starts=(), bounds=None, backend=None) -> GainOptimum:
    """Minimise the closed loop's spectral radius over the controller parameters ``names`` (module docstring).

    ``grids`` gives each parameter's grid for the global search (their product is evaluated); the ``n_starts``
    best grid points start Nelder-Mead (at most ``max_evaluations`` evaluations each); the best result is checked on
    ``check_points`` random points.  ``starts`` adds initial points of one's own (e.g. a known stabilising gain,
    where no grid point has a finite objective).  ``bounds`` ((lo, hi) per parameter, or None: unbounded) confines
    Nelder-Mead and the check to a box, e.g. that of the grids, where large gains would ask the actuator for more
    than a wing can give.
    """
    from scipy.optimize import minimize

    names = tuple(names)
    if len(grids) != len(names):
        raise FlycasError(f"{len(names)} parameters need as many grids, got {len(grids)}")
    f0 = _objective(objective)
    if bounds is not None:
        bounds = [(float(lo), float(hi)) for lo, hi in bounds]
        if len(bounds) != len(names) or any(not lo < hi for lo, hi in bounds):
            raise FlycasError(f"bounds must be {len(names)} pairs (lo, hi) with lo < hi, got {bounds}")
    count = [0]

    def f(z):
        count[0] += 1
        return f0(orbit, controller.with_values(**dict(zip(names, (float(v) for v in z)))), backend=backend)

    mesh = np.array(np.meshgrid(*[np.asarray(g, float) for g in grids], indexing="ij")).reshape(len(names), -1).T
    values = np.array([f(z) for z in mesh])
    extra = [np.asarray(z, float).ravel() for z in starts]
    if len(mesh) == 0 and not extra:
        raise FlycasError("optimise_gains needs a grid point or a start: every grid is empty and no starts are given")
    starts = np.vstack([mesh[np.argsort(values)[:n_starts]]] + [z[None, :] for z in extra])
    best, local = None, []
    for z0 in starts:
        if bounds is not None:
            z0 = np.clip(z0, [b[0] for b in bounds], [b[1] for b in bounds])
        res = minimize(f, z0, method="Nelder-Mead", bounds=bounds,
                       options={"xatol": xatol, "fatol": fatol, "maxiter": max_evaluations,
                                "maxfev": max_evaluations})
        local.append([float(v) for v in res.x] + [float(res.fun)])
        if best is None or res.fun < best.fun:
            best = res
    rng = np.random.default_rng(seed)
    z = np.asarray(best.x)
    box = np.maximum(np.abs(z) * check_box, check_box)
    lo, hi = (np.array([b[k] for b in bounds]) for k in (0, 1)) if bounds is not None else (-np.inf, np.inf)
    check = min([f(np.clip(z + box * rng.uniform(-1, 1, len(z)), lo, hi)) for _ in range(check_points)],
                default=float(best.fun))
    opt = controller.with_values(**dict(zip(names, (float(v) for v in z))))
    method = (f"grid of {len(mesh)} points, Nelder-Mead from the best {len(starts)} (xatol {xatol:g}, fatol "
              f"{fatol:g}{', within the bounds ' + str(bounds) if bounds is not None else ''}), checked on "
              f"{check_points} random points within +-{check_box:g} (relative)")
    return GainOptimum(names, tuple(float(v) for v in z), float(best.fun), spectral_radius(orbit, opt, backend),
                       objective, count[0], float(check), opt, method, [list(map(float, s)) for s in starts],
                       local)


@dataclass(frozen=True)
class LatencyLimit:
    """The largest latency at which some gains stabilise (:func:`largest_stabilising_latency`).

    Attributes
    ----------
    latency_beats, latency_ms : float
        L* [beats] and L* T [ms].
    rho_below, rho_above : float
        min over the gains of max |mu| just below and just above L* (< 1 and >= 1).
    gains_below : tuple
        The minimising gains just below L*.
    names : tuple
        The gains' user-facing names.
    samples : list
        [[L, min rho], ...]: the scan and the bisection.
    tolerance_beats : float
        The bisection's tolerance [beats].
    """

    latency_beats: float
    latency_ms: float
    rho_below: float
    rho_above: float
    gains_below: tuple[float, ...]
    names: tuple[str, ...]
    samples: list
    tolerance_beats: float

    def to_dict(self) -> dict:
        return {"latency_beats": self.latency_beats, "latency_ms": self.latency_ms, "rho_below": self.rho_below,
                "rho_above": self.rho_above, "gains_below": list(self.gains_below), "names": list(self.names),
                "samples": self.samples, "tolerance_beats": self.tolerance_beats}


def largest_stabilising_latency(orbit, controller: Controller, names: Sequence[str], grids, latencies,
                                tolerance: float = 1e-3, backend=None, objective: str = "max") -> LatencyLimit:
    """Scan ``latencies`` (beats, increasing) for min over the gains ``names`` of max |mu| (:func:`optimise_gains`
    with ``objective`` 'max' at each; 'lateral': the lateral modes of a 3-D controller, e.g. the largest latency at
    which roll feedback can stabilise them), then bisect between the largest stabilisable latency of the scan and the
    next one to ``tolerance`` beats.  (The scan, not the bisection, guards against stabilisable islands at larger
    latencies: make it fine enough.)"""
    names = tuple(names)

    def best(L):
        r = optimise_gains(orbit, controller.with_values(controller_latency_beats=float(L)), names, grids,
                           objective=objective, n_starts=3, check_points=0, backend=backend)
        return r.rho, r.gains

    latencies = [float(v) for v in latencies]
    scan = [best(L) for L in latencies]
    samples = [[L, float(r)] for L, (r, _) in zip(latencies, scan)]
    ok = [i for i, (r, _) in enumerate(scan) if r < 1.0]
    if not ok:
        raise FlycasError("no latency of the scan is stabilisable with these gains")
    if ok[-1] == len(latencies) - 1:
        raise FlycasError(f"every latency of the scan up to {latencies[-1]} beats is stabilisable: extend the scan")
    i = ok[-1]
    lo, (lo_val, lo_gains) = latencies[i], scan[i]
    hi, (hi_val, _) = latencies[i + 1], scan[i + 1]
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        rho, g = best(mid)
        samples.append([mid, float(rho)])
        if rho < 1.0:
            lo, lo_val, lo_gains = mid, rho, g
        else:
            hi, hi_val = mid, rho
    samples.sort()
    T = orbit.params.period
    return LatencyLimit(lo, lo * T, float(lo_val), float(hi_val), tuple(lo_gains), names, samples, float(tolerance))


def linear_settling_beats(orbit, controller: Controller, fraction: float = 0.1, beats: int = 200,
                          backend=None) -> float:
    """Beats until the *linearised* closed loop's pitch deviation, after a pitch perturbation at the start of a beat,
    stays below ``fraction`` (in (0, 1]) of it for good (sampled once per beat, at the actuation phase; inf if not
    within ``beats``).  A cheap screen for fast-recovering gains; :func:`flycas.control.simulation.recovery` times the
    nonlinear recovery."""
    if controller.three_d:
        raise FlycasError("linear_settling_beats is for longitudinal controllers (the pitch response); use the 3-D simulation "
                          "(flycas.control.simulation3d) for a 3-D controller")
    if not 0.0 < fraction <= 1.0:
        raise FlycasError(f"fraction = {fraction!r}: expected a fraction of the perturbation in (0, 1]")
    lin = orbit_linearisation(orbit, controller, backend=backend)
    M = closed_loop_matrix(lin, controller.law())
    z = np.zeros(M.shape[0])
    z[2] = 1.0
    dev = np.empty(beats + 1)
    dev[0] = 1.0
    for k in range(beats):
        z = M @ z
        dev[k + 1] = z[2]
    out = np.flatnonzero(np.abs(dev) >= fraction)
    if out[-1] == beats:
        return float("inf")
    return float(out[-1] + 1)


def linear_pitch_itae(orbit, controller: Controller, beats: int = 150, backend=None) -> float:
    """ITAE of the linearised closed loop's pitch response: sum_k k |dtheta_k| / |dtheta_0| over ``beats`` beats
    after a pitch perturbation at the start of a beat (sampled at the actuation phase), a continuous measure of how
    fast and how cleanly the pitch recovers (inf where the loop is unstable)."""
    if controller.three_d:
        raise FlycasError("linear_pitch_itae is for longitudinal controllers (the pitch response); use the 3-D simulation "
                          "(flycas.control.simulation3d) for a 3-D controller")
    lin = orbit_linearisation(orbit, controller, backend=backend)
    M = closed_loop_matrix(lin, controller.law())
    if np.max(np.abs(np.linalg.eigvals(M))) >= 1.0:
        return float("inf")
    z = np.zeros(M.shape[0])
    z[2] = 1.0
    total = 0.0
    for k in range(1, beats + 1):
        z = M @ z
        total += k * abs(z[2])
    return float(total)


def linear_roll_itae(orbit, controller: Controller, beats: int = 150, backend=None) -> float:
    """ITAE of the linearised 3-D closed loop's roll response: sum_k k |dphi_k| / |dphi_0| over ``beats`` beats after
    a roll perturbation at the start of a beat (sampled at the actuation phase), the 3-D counterpart of
    :func:`linear_pitch_itae` (inf where the loop is unstable, the heading aside)."""
    if not controller.three_d:
        raise FlycasError("linear_roll_itae needs a 3-D controller (roll_actuator or yaw_actuator)")
    lin = orbit_linearisation_3d(orbit, controller, backend=backend)
    cl = closed_loop_3d(lin, controller.law_3d())
    if cl.max_abs_multiplier >= 1.0:
        return float("inf")
    z = np.zeros(cl.matrix.shape[0])
    z[ROLL_INDEX] = 1.0
    total = 0.0
    for k in range(1, beats + 1):
        z = cl.matrix @ z
        total += k * abs(z[ROLL_INDEX])
    return float(total)
