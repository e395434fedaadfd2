"""The solver session: the Jacobian at a solution, factorised, kept by content for the next warm start.

After a solve, the square system F(u) = 0 of :mod:`flycas.periodic.system` is evaluated once more *at the
solution* with its Jacobian (``PeriodicSystem.FJ``).  That one evaluation (:func:`at_solution`) gives the measured
residual (the acceptance rule of :mod:`flycas.periodic.solvers`), the Floquet factors (for multiple shooting the
interval Jacobians are diagonal blocks of dF/dw), the period means of the ODE's averages, the column dF/ds along a
parameter direction (the branch tangent du/ds = -(dF/du)^-1 dF/ds is one back-substitution with the sparse LU,
SciPy's SuperLU) and the matrix the next warm solve iterates with (the chord iteration of
:class:`~flycas.periodic.solvers.Newton`).

Results are plain data (picklable): a solution does not own that factorisation.  It stays here, in a bounded
least-recently-used store keyed by the *content* of what it belongs to -- the system's digest, the unknowns and
the inputs -- and a solution names it by that key (:attr:`flycas.periodic.tangent.BranchTangent.factor_key`).  A
warm start that finds it iterates with it; one that does not (evicted, another process, an unpickled solution)
starts from the same predictor, which the solution carries as plain arrays, and evaluates Jacobians of its own.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

__all__ = ["AtSolution", "at_solution", "factor_key", "remember", "recall", "forget", "STORE_SIZE"]

STORE_SIZE = 64
"""Factorisations kept per process (a sweep or a continuation needs the last one or two)."""

_store: "OrderedDict[str, AtSolution]" = OrderedDict()
_lock = threading.Lock()


@dataclass
class AtSolution:
    """The system at a point u: F (nu,), its infinity norm ``residual``, J = dF/du (scipy CSC) with its SuperLU
    ``lu`` (None if singular), ``col`` = dF/ds along the direction, the FJ Jacobian's nonzeros ``nz`` and the
    period means ``means``."""

    F: np.ndarray
    residual: float
    J: object
    lu: object
    col: np.ndarray
    nz: np.ndarray
    means: np.ndarray

    def jacobian_nz(self, system) -> np.ndarray:
        """dF/du's nonzeros in ``system.jacobian_sparsity`` (the chord iteration's matrix), mapped once."""
        if getattr(self, "_jnz", None) is None:
            self._jnz = system.jacobian_nz_from_fj(self.nz)
        return self._jnz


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


def at_solution(system, u, inputs, e) -> AtSolution | None:
    """One evaluation of (F, [dF/du, dF/ds], q) at u and the sparse LU of dF/du; None if the evaluation fails
    (a CasADi error, or non-finite values)."""
    from scipy.sparse.linalg import splu

    try:
        Fv, Jm, q = system.jacobian_at_solution()(u, *inputs.args(), e)
    except RuntimeError:
        return None
    J, col, nz = _split_columns(Jm, system.nu)
    Fv = np.asarray(Fv).ravel()
    if not (np.all(np.isfinite(Fv)) and np.all(np.isfinite(nz))):
        return None
    try:
        lu = splu(J, permc_spec="COLAMD")
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        lu = None
    return AtSolution(Fv, float(np.max(np.abs(Fv))) if Fv.size else 0.0, J, lu, col, nz, np.asarray(q).ravel())


def factor_key(system, u, inputs) -> str:
    """The content key of the factorisation at u: the system's digest, the unknowns and the inputs."""
    h = hashlib.sha256(system.digest.encode())
    h.update(np.ascontiguousarray(u, dtype=float).tobytes())
    for a in inputs.args():
        h.update(np.ascontiguousarray(np.atleast_1d(np.asarray(a, dtype=float))).tobytes())
    return h.hexdigest()


def remember(key: str, at: AtSolution) -> None:
    """Keep ``at`` under ``key`` (the least recently used entry beyond :data:`STORE_SIZE` is dropped)."""
    with _lock:
        _store[key] = at
        _store.move_to_end(key)
        while len(_store) > STORE_SIZE:
            _store.popitem(last=False)


def recall(key: str | None) -> AtSolution | None:
    """The factorisation kept under ``key``, or None."""
    if key is None:
        return None
    with _lock:
        at = _store.get(key)
        if at is not None:
            _store.move_to_end(key)
        return at


def forget() -> None:
    """Drop every kept factorisation (warm starts then use their predictors with Jacobians of their own)."""
    with _lock:
        _store.clear()
