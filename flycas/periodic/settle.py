"""A start for attracting orbits that no guess reaches: settle onto the attractor by simulation.

Newton's method (and IPOPT) converge from a guess inside their basin; for a relaxation oscillation (Van der Pol at
mu = 100: jumps of a relative duration 1e-4 between long slow phases) no crude guess is, and no uniform mesh
resolves the orbit well enough for the discretised problem to be solvable at all.  If the orbit is *attracting*,
the ODE itself finds it: :func:`settle` integrates it from the guess's initial state with an error-controlled
stiff integrator (CVODES through CasADi) for ``periods`` periods, and returns the next period -- up to the first
return to the section through its first state, normal to the flow (autonomous), or one forcing period (forced) --
as a cubic Hermite interpolant of a fine output grid, with the initial mesh that equidistributes its arclength in
the scaled states (so that the fast jumps get intervals before the first Newton solve).
``solve_periodic(..., start="simulate")`` uses it; the result says so (``evaluations['start'] = 'simulation'``).

It finds the attractor the trajectory goes to, which need not be the orbit the guess was meant for: for an unstable
orbit use a guess (or continuation) instead.  It is an explicit choice, never a silent fallback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FlycasError

__all__ = ["Settled", "settle", "SETTLE_PERIODS", "MESH_FLOOR"]

SETTLE_PERIODS = 20
"""Periods (of the guess) simulated before the last one is taken."""
MESH_FLOOR = 0.2
"""The initial mesh's density is at least this fraction of its mean (arclength-equidistributed otherwise)."""


@dataclass
class Settled:
    """The last period of a settled trajectory: ``evaluate(tau) -> (len(tau), ns)`` for tau in [0, 1], its period
    ``T``, the ``mesh(N)`` that equidistributes its scaled arclength, and the return error (the distance, in scaled
    states, between the start and the end of the period: a measure of how far from periodic it settled)."""

    evaluate: object
    T: float
    return_error: float
    density: object

    def mesh(self, N: int) -> np.ndarray:
        t = np.linspace(0.0, 1.0, 20 * N + 1)
        rho = self.density(t)
        rho = np.maximum(rho, MESH_FLOOR * float(np.mean(rho)))
        Phi = np.r_[0.0, np.cumsum(0.5 * (rho[1:] + rho[:-1]) * np.diff(t))]
        m = np.interp(Phi[-1] * np.arange(N + 1) / N, Phi, t)
        m[0], m[-1] = 0.0, 1.0
        return m


def settle(ode, p, x0, T_guess: float, periods: int = SETTLE_PERIODS, rtol: float = 1e-10,
           samples: int = 20000) -> Settled:
    """Integrate ``ode`` at the parameters ``p`` from ``x0`` for ``periods`` periods of ``T_guess`` (module
    docstring) with CasADi's CVODES (BDF, error-controlled), then one period and a fifth more on a grid of
    ``samples`` outputs per period; the last period is interpolated by cubic Hermite polynomials (values and
    derivatives at the grid).  Raises FlycasError if the trajectory does not return to its section."""
    import casadi as ca

    xs, t = ca.SX.sym("x", ode.ns), ca.SX.sym("t")
    pv = np.asarray(p, dtype=float)
    rhs = ode.f(xs, pv) if ode.autonomous_kind else ode.f(xs, t, pv)
    F = ca.Function("settle_f", [xs, t], [rhs])
    sc = ode.state_scale
    T = float(T_guess) if ode.autonomous_kind else ode.period_of(pv)
    dae = {"x": xs, "t": t, "ode": rhs} if not ode.autonomous_kind else {"x": xs, "ode": rhs}
    opts = {"abstol": rtol * float(np.min(sc)), "reltol": rtol, "max_num_steps": 10 ** 7}
    try:
        run = ca.integrator("settle_run", "cvodes", dae, 0.0, periods * T, opts)
        xe = np.asarray(run(x0=np.asarray(x0, dtype=float))["xf"]).ravel()
        grid = periods * T + np.linspace(0.0, 1.2 * T, int(1.2 * samples) + 1)
        sweep = ca.integrator("settle_grid", "cvodes", dae, periods * T, list(grid[1:]), opts)
        X = np.c_[xe, np.asarray(sweep(x0=xe)["xf"])].T
    except RuntimeError as err:
        raise FlycasError(f"start='simulate': the simulation failed ({str(err).splitlines()[0][:200]})") from None
    if not np.all(np.isfinite(X)):
        raise FlycasError("start='simulate': the simulation diverged")
    V = np.asarray(F.map(len(grid))(X.T, grid.reshape(1, -1))).T
    if ode.autonomous_kind:
        n = V[0] / sc
        if not np.linalg.norm(n) > 0:
            raise FlycasError("start='simulate': the trajectory ended at an equilibrium, not on an orbit")
        g = ((X - X[0]) / sc) @ n  # signed distance to the section through the grid's first state
        k0 = max(1, int(0.5 * samples))  # the return, not the start itself
        up = np.flatnonzero((g[k0:-1] < 0) & (g[k0 + 1:] >= 0)) + k0
        if not len(up):
            raise FlycasError(f"start='simulate': the trajectory did not return to its section within 1.2 periods of "
                              f"{T:.6g} after {periods} of them (no attracting orbit near that period)")
        i = int(up[0])
        T = float(grid[i] - g[i] * (grid[i + 1] - grid[i]) / (g[i + 1] - g[i]) - grid[0])
    t0 = grid[0]
    ret = float(np.max(np.abs((_hermite(grid, X, V, np.array([t0 + T])) - X[0]) / sc)))

    def evaluate(tau):
        return _hermite(grid, X, V, t0 + np.asarray(tau, dtype=float).ravel() * T)

    def density(tau):
        tt = t0 + np.asarray(tau, dtype=float).ravel() * T
        return np.linalg.norm(_hermite_slope(grid, V, tt) / sc, axis=1)

    return Settled(evaluate, T, ret, density)


def _hermite(t, X, V, s):
    """Cubic Hermite interpolation of the samples X (n, ns) with derivatives V at the times t, at the times s."""
    j = np.clip(np.searchsorted(t, s, side="right") - 1, 0, len(t) - 2)
    h = (t[j + 1] - t[j])[:, None]
    u = ((s - t[j]) / (t[j + 1] - t[j]))[:, None]
    h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
    h01, h11 = -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
    return h00 * X[j] + h10 * h * V[j] + h01 * X[j + 1] + h11 * h * V[j + 1]


def _hermite_slope(t, V, s):
    """The derivative at the times s, linearly interpolated between the samples' derivatives V."""
    j = np.clip(np.searchsorted(t, s, side="right") - 1, 0, len(t) - 2)
    u = ((s - t[j]) / (t[j + 1] - t[j]))[:, None]
    return (1 - u) * V[j] + u * V[j + 1]
