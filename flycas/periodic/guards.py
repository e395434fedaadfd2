"""Degenerate solutions of the periodic BVP of an autonomous ODE, told apart from orbits.

The BVP dx/dtau = T f(x), x(1) = x(0) with a phase condition has solutions that are no periodic orbits of period
T, and Newton's method finds them from poor guesses -- with a residual as small as a true orbit's:

* **T -> 0.**  At T = 0 every constant x solves the BVP, and the integral phase condition holds for any constant
  (int (c - x_ref) . x_ref' = 0 for a periodic reference).  :func:`collapsed_period` flags a period below
  :data:`PERIOD_FLOOR` times the guess's (AUTO and COCO bound the period away from zero in the unknowns; IPOPT solves
  get that bound, :func:`flycas.periodic.solve.solve_periodic`).
* **Equilibria.**  A constant orbit at an equilibrium x* (f(x*) = 0) solves the BVP for *every* T, and its
  "multipliers" are exp(T eig(f_x)).  :func:`is_equilibrium` flags an orbit whose peak-to-peak amplitude, in every
  state divided by the state scale, is below :data:`EQUILIBRIUM_AMPLITUDE`, or below :data:`COLLAPSE_RATIO` times the
  guess's (an orbit cannot tell a cycle much smaller than its guess from an equilibrium; give a guess of its size).
* **Multiple covers.**  The orbit of period T/k traversed k times solves the BVP of period T, with the multipliers
  of the k-fold map (mu^k).  :func:`minimal_period_fold` finds the largest k in 2..4 with
  max_tau |x(tau + 1/k) - x(tau)| <= :data:`COVER_TOL` times the amplitude (a simple closed orbit has distances of
  the order of its diameter there; a k-fold cover has discretisation error).

Forced ODEs have none of these (their period is the forcing's; a constant response can be a true periodic orbit).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PERIOD_FLOOR", "EQUILIBRIUM_AMPLITUDE", "COLLAPSE_RATIO", "COVER_TOL", "amplitude", "collapsed_period",
           "is_equilibrium", "minimal_period_fold"]

PERIOD_FLOOR = 1e-2
"""A period below this fraction of the guess's is the T -> 0 solution."""
EQUILIBRIUM_AMPLITUDE = 1e-7
"""An orbit whose peak-to-peak amplitude is below this in every scaled state is an equilibrium."""
COLLAPSE_RATIO = 1e-4
"""An orbit whose amplitude fell below this fraction of its guess's collapsed onto an equilibrium."""
COVER_TOL = 1e-3
"""Relative distance (to the amplitude) below which x(tau + 1/k) = x(tau) at every sampled tau."""


def amplitude(X: np.ndarray, scale: np.ndarray) -> float:
    """The largest peak-to-peak amplitude over the states of samples X (K, ns), each divided by its scale."""
    X = np.asarray(X, dtype=float)
    if X.size == 0 or not np.all(np.isfinite(X)):
        return float("nan")
    return float(np.max((X.max(axis=0) - X.min(axis=0)) / np.asarray(scale, dtype=float)))


def collapsed_period(T: float, T_guess: float) -> bool:
    """Whether the period collapsed towards the trivial solution T -> 0 (module docstring)."""
    return bool(not T > PERIOD_FLOOR * abs(T_guess))


def is_equilibrium(a: float, a_guess: float | None) -> bool:
    """Whether an orbit of amplitude ``a`` (its guess's ``a_guess``, or None) is an equilibrium."""
    if not np.isfinite(a):
        return False
    if a <= EQUILIBRIUM_AMPLITUDE:
        return True
    return bool(a_guess is not None and np.isfinite(a_guess) and a <= COLLAPSE_RATIO * a_guess)


def minimal_period_fold(evaluate, scale: np.ndarray, n: int = 256, kmax: int = 4) -> int:
    """The largest k in 2..kmax such that the orbit (``evaluate(tau) -> (len(tau), ns)`` over one period) repeats
    after 1/k of it (module docstring), or 1."""
    tau = np.arange(n) / n
    X = evaluate(tau) / scale
    a = float(np.max(X.max(axis=0) - X.min(axis=0)))
    if not (np.isfinite(a) and a > 0):
        return 1
    for k in range(kmax, 1, -1):
        Y = evaluate(np.mod(tau + 1.0 / k, 1.0)) / scale
        if float(np.max(np.abs(Y - X))) <= COVER_TOL * a:
            return k
    return 1
