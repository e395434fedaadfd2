"""A start for attracting orbits that no guess reaches: settle onto the attractor by simulation.

Newton's method (and IPOPT) converge from a guess inside their basin; for a relaxation oscillation (Van der Pol at
mu = 100: jumps of a relative duration 1e-4 between long slow phases) no crude guess is, and no uniform mesh
resolves the orbit well enough for the discretised problem to be solvable at all.  If the orbit is *attracting*,
the ODE itself finds it: :func:`settle` integrates it from the guess's initial state with an error-controlled
stiff integrator (SciPy's Radau, the Jacobian from CasADi) for ``periods`` periods, and returns the last period --
from the last return to the section through the final state, normal to the flow (autonomous), or the last forcing
period (forced) -- as a continuous interpolant, with the initial mesh that equidistributes its arclength in the
scaled states (so that the fast jumps get intervals before the first Newton solve).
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


def settle(ode, p, x0, T_guess: float, periods: int = SETTLE_PERIODS, rtol: float = 1e-10) -> Settled:
    """Integrate ``ode`` at the parameters ``p`` from ``x0`` for ``periods`` periods of ``T_guess`` (module
    docstring); raises FlycasError if the trajectory does not return to its section (no attracting orbit)."""
    import casadi as ca
    from scipy.integrate import solve_ivp

    x, t = ca.SX.sym("x", ode.ns), ca.SX.sym("t")
    pv = np.asarray(p, dtype=float)
    rhs = ode.f(x, pv) if ode.autonomous_kind else ode.f(x, t, pv)
    F = ca.Function("settle_f", [t, x], [rhs])
    J = ca.Function("settle_J", [t, x], [ca.jacobian(rhs, x)])
    sc = ode.state_scale
    T = float(T_guess) if ode.autonomous_kind else ode.period_of(pv)
    span = periods * T
    sol = solve_ivp(lambda tt, y: np.asarray(F(tt, y)).ravel(), (0.0, span), np.asarray(x0, dtype=float),
                    method="Radau", jac=lambda tt, y: np.asarray(J(tt, y)), rtol=rtol, atol=rtol * sc,
                    dense_output=True)
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        raise FlycasError(f"start='simulate': the simulation failed ({sol.message})")
    if ode.autonomous_kind:
        xe = sol.y[:, -1]
        n = np.asarray(F(span, xe)).ravel() / sc
        if not np.linalg.norm(n) > 0:
            raise FlycasError("start='simulate': the trajectory ended at an equilibrium, not on an orbit")
        g = ((sol.y.T - xe) / sc) @ n  # signed distance to the section through the final state
        up = np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))
        crossings = []
        from scipy.optimize import brentq

        def gi(tt):
            return float(((sol.sol(tt) - xe) / sc) @ n)

        for i in up:
            ta, tb = sol.t[i], sol.t[i + 1]
            ga, gb = gi(ta), gi(tb)
            if gb == 0.0 or ga == 0.0:
                crossings.append(tb if gb == 0.0 else ta)
            elif ga < 0 < gb:
                crossings.append(brentq(gi, ta, tb, xtol=1e-14 * max(1.0, tb)))
        if len(crossings) < 2:
            raise FlycasError(f"start='simulate': the trajectory did not return to its section within {periods} "
                              f"periods of {T:.6g} (no attracting orbit near that period)")
        t1, t0 = crossings[-1], crossings[-2]
        T = t1 - t0
    else:
        t1 = span
        t0 = span - T
    interp = sol.sol
    ret = float(np.max(np.abs((interp(t1) - interp(t0)) / sc)))

    def evaluate(tau):
        tau = np.asarray(tau, dtype=float).ravel()
        return interp(t0 + tau * T).T

    def density(tau):
        X = evaluate(tau)
        V = np.array([np.linalg.norm(np.asarray(F(t0 + s * T, xx)).ravel() / sc) for s, xx in zip(tau, X)])
        return V

    return Settled(evaluate, float(T), ret, density)
