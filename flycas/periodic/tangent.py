"""The system Jacobian at a solution: Floquet factors, the branch tangent and the predictor of the next solve.

After a solve (CasADi's Newton rootfinder or IPOPT), the square system F(u) = 0 of :mod:`flycas.periodic.system`
is evaluated once more *at the solution* with its Jacobian (``PeriodicSystem.FJ``, compiled by
``PeriodicSystem.jacobian_at_solution``).  That one evaluation gives

* the Floquet factors: for multiple shooting the interval Jacobians are diagonal blocks of dF/dw
  (:meth:`~flycas.periodic.transcription.Discretisation.floquet_factors`), so no second sensitivity pass is needed;
* the period means of the ODE's averages;
* the matrix the next warm solve of a continuation iterates with (KINSOL's modified Newton with the previous
  solution's Jacobian, :class:`~flycas.periodic.solvers.Newton`), so that a warm solve evaluates one system
  Jacobian, this one, instead of two;
* the branch tangent along a parameter direction e: with p = p0 + s e, the Jacobian carries one more column
  dF/ds, and du/ds = -(dF/du)^-1 dF/ds is one back-substitution with the sparse LU (SciPy's SuperLU) of dF/du.

The next solve of a continuation along e starts from the predictor u + ds du/ds (+ ds^2/2 d2u/ds2, the curvature
being the change of the tangent over the last step; the first-order predictor misses the solution by O(ds^2),
tests/test_accuracy.py).  The factorisation is also what the Richardson error estimate uses
(:func:`flycas.periodic.solve.richardson_estimate`) to carry the solution to a refined mesh by one Newton step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["BranchTangent", "tangent_at"]


def _split_columns(Jm, nu: int):
    """(dF/du as scipy CSC, dF/ds dense, all nonzeros) from FJ's (nu, nu + 1) Jacobian output: its first nu columns'
    nonzeros are a prefix of the column-compressed nonzeros."""
    from scipy.sparse import csc_matrix

    colind, row = Jm.sparsity().get_ccs()
    colind, row = np.asarray(colind), np.asarray(row)
    nz = np.asarray(Jm.nonzeros(), dtype=float)
    k = colind[nu]
    col = np.zeros(nu)
    col[row[k:]] = nz[k:]
    return csc_matrix((nz[:k], row[:k], colind[: nu + 1]), shape=(nu, nu)), col, nz


@dataclass
class BranchTangent:
    """The system Jacobian at a solution, factorised, with the branch tangent (module docstring).

    Attributes
    ----------
    system : the :class:`~flycas.periodic.system.PeriodicSystem` it belongs to (compared by identity: a tangent
        is only meaningful for the very system whose unknowns it describes)
    u : (nu,) the unknowns at the solution;  p : (n_p,) the fixed parameters there;  T_scale : period scale
    J : scipy CSC (nu, nu), dF/du;  lu : its SuperLU factorisation
    direction : (n_p,) the parameter direction e;  tangent : (nu,) du/ds along e
    curvature : (nu,) d2u/ds2 along e, or None (then the predictor is of first order)
    fj_nonzeros : the nonzeros of FJ's Jacobian output at u (:meth:`jacobian_nz` maps them), or None
    """

    system: object
    u: np.ndarray
    p: np.ndarray
    T_scale: float
    J: object
    lu: object
    direction: np.ndarray
    tangent: np.ndarray
    curvature: np.ndarray | None = None
    fj_nonzeros: np.ndarray | None = None
    _jacobian_nz: np.ndarray | None = field(default=None, repr=False)

    def jacobian_nz(self) -> np.ndarray | None:
        """dF/du's nonzeros in the sparsity of ``system.jacobian_sparsity``: the matrix the next warm KINSOL solve
        iterates with (:class:`~flycas.periodic.solvers.Newton`); None without FJ's nonzeros.  Mapped on first
        use, so that solves that never start a warm KINSOL solve (IPOPT) do not pay for it."""
        if self.fj_nonzeros is None:
            return None
        if self._jacobian_nz is None:
            self._jacobian_nz = self.system.jacobian_nz_from_fj(self.fj_nonzeros)
        return self._jacobian_nz

    def belongs_to(self, system, T_scale: float) -> bool:
        return self.system is system and self.T_scale == float(T_scale)

    def step_along(self, p_new: np.ndarray, rtol: float = 1e-9) -> float | None:
        """ds with p_new - p = ds e, or None if the step is not along the stored direction."""
        dp = np.asarray(p_new, dtype=float) - self.p
        e = self.direction
        ee = float(e @ e)
        if ee == 0.0:
            return None if np.any(dp) else 0.0
        ds = float(dp @ e) / ee
        if np.max(np.abs(dp - ds * e)) > rtol * max(np.max(np.abs(dp)), 1e-300):
            return None
        return ds

    def predictor(self, p_new: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
        """u + ds du/ds (+ ds^2/2 d2u/ds2) when p_new - p = ds e (a step along the stored direction), else u."""
        ds = self.step_along(p_new, rtol)
        if not ds:
            return self.u.copy()
        u = self.u + ds * self.tangent
        if self.curvature is not None:
            u = u + 0.5 * ds * ds * self.curvature
        return u

    def with_curvature_from(self, previous: "BranchTangent | None") -> None:
        """Set the curvature from the previous solve's tangent along the same direction (a step ds apart)."""
        if previous is None or not np.array_equal(previous.direction, self.direction):
            return
        ds = previous.step_along(self.p)
        if ds:
            self.curvature = (self.tangent - previous.tangent) / ds


def tangent_at(system, u, args, e) -> tuple[BranchTangent | None, dict, dict, dict]:
    """One evaluation of (F, [dF/du, dF/ds], q) at the solution u: (tangent, phases, evaluations, known).

    ``args`` = (p_fixed, targets, ref, T_scale), the system's other inputs; ``e`` the parameter direction.
    ``known`` holds the residual (infinity norm) and the period means at u.  (None, {}, {}, {}) if the evaluation
    or the factorisation fails (the solve is then assembled without them).
    """
    from scipy.sparse.linalg import splu

    t0 = time.perf_counter()
    try:
        Fv, Jm, q = system.jacobian_at_solution()(u, *args, e)
        J, col, nz = _split_columns(Jm, system.nu)
        lu = splu(J, permc_spec="COLAMD")
    except (RuntimeError, ValueError):  # CasADi evaluation error; SuperLU: "singular matrix"
        return None, {}, {}, {}
    tan = BranchTangent(system, np.array(u, dtype=float), np.asarray(args[0], dtype=float).copy(), float(args[3]),
                        J, lu, np.asarray(e, dtype=float).copy(), -lu.solve(col), fj_nonzeros=nz)
    Fv = np.asarray(Fv).ravel()
    known = {"residual": float(np.max(np.abs(Fv))) if Fv.size else 0.0, "means": np.asarray(q).ravel()}
    return tan, {"jacobian_at_solution": time.perf_counter() - t0}, {"FJ": 1}, known
