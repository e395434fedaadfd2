"""The warm-start record of a solution: the branch tangent and the predictor of the next solve (plain data).

A solve along a parameter direction e (a continuation step, the next point of a sweep) starts from the previous
solution's predictor u + ds du/ds (+ ds^2/2 d2u/ds2, the curvature being the change of the tangent over the last
step; the first-order predictor misses the solution by O(ds^2), tests/test_accuracy.py), with du/ds =
-(dF/du)^-1 dF/ds from the factorised Jacobian at the solution (:func:`flycas.periodic.session.at_solution`).
:class:`BranchTangent` holds that predictor as plain arrays and names the factorisation in the solver session
(:mod:`flycas.periodic.session`) by its content key, so that a solution stays picklable and a warm start survives
the loss of the factorisation (it then evaluates Jacobians of its own).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import session

__all__ = ["BranchTangent"]


@dataclass
class BranchTangent:
    """The warm-start record of one solution (module docstring).

    Attributes
    ----------
    system_digest : the content identity of the system whose unknowns ``u`` are (:attr:`PeriodicSystem.digest`)
    u : (nu,) the unknowns at the solution;  p : (n_p,) the fixed parameters there;  T_scale : the period scale
    mesh : (N + 1,) the mesh the unknowns live on
    direction : (n_p,) the parameter direction e;  tangent : (nu,) du/ds along e (None if the Jacobian is singular)
    curvature : (nu,) d2u/ds2 along e, or None (then the predictor is of first order)
    factor_key : the key of the factorised Jacobian at u in the solver session
    """

    system_digest: str
    u: np.ndarray
    p: np.ndarray
    T_scale: float
    mesh: np.ndarray
    direction: np.ndarray
    tangent: np.ndarray | None
    curvature: np.ndarray | None = None
    factor_key: str | None = None

    # --- the factorisation, if the session still has it ---------------------------------------------------------
    @property
    def at(self):
        """The :class:`~flycas.periodic.session.AtSolution` at u from the session, or None (evicted)."""
        return session.recall(self.factor_key)

    @property
    def J(self):
        """dF/du at the solution (scipy CSC), or None if the session no longer has it."""
        at = self.at
        return None if at is None else at.J

    @property
    def lu(self):
        at = self.at
        return None if at is None else at.lu

    def belongs_to(self, system, mesh=None) -> bool:
        """Whether these unknowns are unknowns of ``system`` (by content) on ``mesh`` (default: any)."""
        return self.system_digest == system.digest and (mesh is None or np.array_equal(self.mesh, mesh))

    # --- the predictor -----------------------------------------------------------------------------------------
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
        if not ds or self.tangent is None:
            return self.u.copy()
        u = self.u + ds * self.tangent
        if self.curvature is not None:
            u = u + 0.5 * ds * ds * self.curvature
        return u

    def with_curvature_from(self, previous: "BranchTangent | None") -> None:
        """Set the curvature from the previous solve's tangent along the same direction (a step ds apart)."""
        if (previous is None or self.tangent is None or previous.tangent is None
                or previous.system_digest != self.system_digest or not np.array_equal(previous.mesh, self.mesh)
                or not np.array_equal(previous.direction, self.direction)):
            return
        ds = previous.step_along(self.p)
        if ds:
            self.curvature = (self.tangent - previous.tangent) / ds
