"""Mesh adaptation for collocation: the interval boundaries follow the orbit (AUTO's equidistribution).

On a uniform mesh a relaxation oscillation (fast jumps, long slow phases) or an orbit near a homoclinic one
(a long passage near a saddle) is resolved where nothing happens and under-resolved where everything does.  As in
AUTO (Doedel, Keller & Kernevez 1991; Russell & Christiansen 1978), the mesh is moved so that a monitor of the
local error is equidistributed:

* on interval k the collocation polynomial of degree d has a constant d-th derivative
  c_k = d! sum_j lambda_j Z_kj / h_k^d (lambda_j the barycentric weights of the nodes, Z_kj the scaled states);
* the (d+1)-th derivative at the mesh point between intervals k-1 and k is estimated by the difference
  |c_k - c_{k-1}| / ((h_{k-1} + h_k) / 2) (the largest over the states), and on interval k by the mean of its two
  ends, D_k;
* the local error of collocation is ~ h_k^{d+1} D_k, so the new mesh makes int rho dtau with
  rho = D^(1/(d+1)) equal on every interval (piecewise-constant rho, its cumulative integral inverted), with a floor
  of :data:`DENSITY_FLOOR` times the mean density so that no interval grows without bound where rho vanishes.

``solve_periodic`` (:func:`flycas.periodic.solve.adaptive_solve`, for ``Collocation(adapt=True)``) solves on
the initial mesh, re-meshes and re-solves from the solution's own polynomials until the monitor is equidistributed
within :data:`EQUIDISTRIBUTION` (or :data:`MAX_REMESH` times), and, with ``Collocation(tol=...)``, raises the number
of intervals until the error estimate of :mod:`flycas.periodic.accuracy` is within the tolerance -- doubling them,
from the estimate's own refined solution, whose system is then built already -- or fails with status
'accuracy_not_reached', saying what it reached.  Continuation re-meshes between steps the same way
(:mod:`flycas.periodic.orbit_continuation`).  The mesh is an input of the compiled system (:mod:`flycas.periodic.system`):
re-meshing changes numbers, not graphs.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["monitor", "equidistribute", "adapted_mesh", "EQUIDISTRIBUTION", "MAX_REMESH", "DENSITY_FLOOR"]

EQUIDISTRIBUTION = 1.5
"""The mesh counts as adapted when the largest interval's share of the monitor is at most this times the mean."""
MAX_REMESH = 8
"""Re-mesh and re-solve at most this many times per number of intervals."""
DENSITY_FLOOR = 0.05
"""The monitor density is at least this fraction of its mean (no interval grows without bound)."""


def _barycentric(r: np.ndarray) -> np.ndarray:
    diff = r[:, None] - r[None, :]
    np.fill_diagonal(diff, 1.0)
    return 1.0 / np.prod(diff, axis=1)


def monitor(disc, w) -> tuple[np.ndarray, float]:
    """(rho, quality): the monitor density rho (N,) on the intervals of ``disc``'s mesh for the collocation
    unknowns w (module docstring), and the equidistribution quality max_k(rho_k h_k) / mean_k(rho_k h_k)."""
    N, ns = disc.N, disc.ns
    r = np.asarray(disc.r, dtype=float)
    d = len(r) - 1
    Z = np.asarray(w, dtype=float).reshape(N, d + 1, ns)
    h = disc.dtau
    lam = _barycentric(r)
    c = math.factorial(d) * np.einsum("j,kjs->ks", lam, Z) / h[:, None] ** d  # d-th derivatives (N, ns)
    hm = 0.5 * (h + np.roll(h, 1))  # between interval k-1 and k
    e = np.max(np.abs(c - np.roll(c, 1, axis=0)), axis=1) / hm  # (d+1)-th derivative at the left end of k
    D = 0.5 * (e + np.roll(e, -1))
    rho = D ** (1.0 / (d + 1))
    mean = float(np.sum(rho * h))
    if not (np.isfinite(mean) and mean > 0):
        return np.ones(N), 1.0
    rho = np.maximum(rho, DENSITY_FLOOR * mean)
    m = rho * h
    return rho, float(np.max(m) / np.mean(m))


def equidistribute(mesh, rho, N_new: int) -> np.ndarray:
    """The mesh of ``N_new`` intervals on which the piecewise-constant density ``rho`` (on ``mesh``'s intervals)
    has equal integrals."""
    mesh = np.asarray(mesh, dtype=float)
    Phi = np.r_[0.0, np.cumsum(rho * np.diff(mesh))]
    targets = Phi[-1] * np.arange(N_new + 1) / N_new
    new = np.interp(targets, Phi, mesh)
    new[0], new[-1] = 0.0, 1.0
    return new


def adapted_mesh(disc, w, N_new: int | None = None) -> tuple[np.ndarray, float]:
    """(the equidistributing mesh of ``N_new`` (default: as many) intervals for the solution w on ``disc``'s mesh,
    the current quality)."""
    rho, quality = monitor(disc, w)
    return equidistribute(disc.mesh, rho, disc.N if N_new is None else int(N_new)), quality
