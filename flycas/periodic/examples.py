"""Canonical autonomous ODEs with known equilibria and bifurcations, for trying and testing the engine.

:func:`lorenz`
    dx/dt = sigma (y - x), dy/dt = x (rho - z) - y, dz/dt = x y - beta z.  The nontrivial equilibria
    (+-sqrt(beta (rho - 1)), +-sqrt(beta (rho - 1)), rho - 1) lose stability at the subcritical Hopf point
    rho_H = sigma (sigma + beta + 3) / (sigma - beta - 1) (24.7368... for sigma = 10, beta = 8/3).
:func:`brusselator`
    du/dt = a - (b + 1) u + u^2 v, dv/dt = b u - u^2 v.  The equilibrium (a, b / a) has a supercritical Hopf point at
    b = 1 + a^2 with omega = a.
:func:`brusselator_fd`
    The Brusselator reaction-diffusion PDE u_t = D_u u_xx / L^2 + f(u, v), v_t = D_v v_xx / L^2 + g(u, v) on
    x in [0, 1] with u = a, v = b / a at both ends, discretised in space as in AUTO-07p's demo ``brf`` (Doedel et
    al.): fourth-order compact finite differences on ``interior`` points x_i = i / (interior + 1), the boundary
    values' second derivatives taken from the PDE (-f / D at a fixed boundary); 2 x interior states, ordered
    (u_1..u_n, v_1..v_n), and parameters (a, b, Du, Dv, L) with AUTO's values (2, 5.45, 0.008, 0.004, 0.4) as
    defaults.  The homogeneous state (a, b / a) is an equilibrium for every L; the compact scheme's eigenvalues of
    the second derivative, m_k = 12 N^2 (2 cos(k pi / N) - 2) / (10 + 2 cos(k pi / N)), N = interior + 1, give its
    first Hopf point where the trace of the k = 1 mode vanishes: L_H^2 = -(Du + Dv) m_1 / (b - 1 - a^2).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .ode import PeriodicODE

__all__ = ["lorenz", "brusselator", "brusselator_fd", "brusselator_fd_hopf"]


def lorenz(state_scale: float = 10.0) -> PeriodicODE:
    """The Lorenz system (module docstring); parameters (sigma, rho, beta), defaults (10, 28, 8/3)."""
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 3)
    f = ca.Function("lorenz", [x, p], [ca.vertcat(p[0] * (x[1] - x[0]), x[0] * (p[1] - x[2]) - x[1],
                                                  x[0] * x[1] - p[2] * x[2])])
    return PeriodicODE.autonomous(f, ["x", "y", "z"], ["sigma", "rho", "beta"], state_scale=[state_scale] * 3,
                                  param_scale=[10.0, 10.0, 1.0], param_defaults=[10.0, 28.0, 8.0 / 3.0])


def brusselator() -> PeriodicODE:
    """The Brusselator (module docstring); parameters (a, b), defaults (1, 1.5)."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    u, v = x[0], x[1]
    f = ca.Function("brusselator", [x, p], [ca.vertcat(p[0] - (p[1] + 1) * u + u ** 2 * v, p[1] * u - u ** 2 * v)])
    return PeriodicODE.autonomous(f, ["u", "v"], ["a", "b"], param_defaults=[1.0, 1.5])


def _compact_operators(interior: int):
    """(D0^-1, D0^-1 D2) of the compact fourth-order second derivative on ``interior`` points of [0, 1]."""
    n, N = interior, interior + 1
    D0 = np.diag(np.full(n, 10 / 12)) + np.diag(np.full(n - 1, 1 / 12), 1) + np.diag(np.full(n - 1, 1 / 12), -1)
    D2 = N ** 2 * (np.diag(np.full(n, -2.0)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1))
    DI = np.linalg.inv(D0)
    return DI, DI @ D2


def brusselator_fd(interior: int = 8) -> PeriodicODE:
    """The finite-difference Brusselator of AUTO's demo ``brf`` (module docstring): 2 x ``interior`` states."""
    if isinstance(interior, bool) or not isinstance(interior, int) or not 2 <= interior <= 500:
        from ..errors import FlycasError

        raise FlycasError(f"interior = {interior!r}: expected an integer in [2, 500]")
    n, N = interior, interior + 1
    DI, DD = _compact_operators(n)
    U, p = ca.SX.sym("U", 2 * n), ca.SX.sym("p", 5)
    a, b, Du, Dv, L = (p[i] for i in range(5))
    X, Y = U[:n], U[n:]

    def reaction(u, v):
        return a - (b + 1) * u + u ** 2 * v, b * u - u ** 2 * v

    ends = (a, b / a)
    f_end = reaction(*ends)
    out = []
    for j, (W, D) in enumerate(((X, Du), (Y, Dv))):
        d = D / L ** 2
        boundary = (ca.DM(DI[:, 0]) + ca.DM(DI[:, n - 1])) * (d * N ** 2 * ends[j] + f_end[j] / 12)
        out.append(d * ca.mtimes(ca.DM(DD), W) + boundary + reaction(X, Y)[j])
    f = ca.Function("brusselator_fd", [U, p], [ca.vertcat(*out)])
    names = [f"u{i + 1}" for i in range(n)] + [f"v{i + 1}" for i in range(n)]
    return PeriodicODE.autonomous(f, names, ["a", "b", "Du", "Dv", "L"], param_scale=[1.0, 1.0, 0.01, 0.01, 0.1],
                                  param_defaults=[2.0, 5.45, 0.008, 0.004, 0.4], name=f"brusselator_fd{n}")


def brusselator_fd_hopf(interior: int = 8, a: float = 2.0, b: float = 5.45, Du: float = 0.008,
                        Dv: float = 0.004) -> float:
    """The exact L of the first Hopf point of :func:`brusselator_fd`'s homogeneous equilibrium (module
    docstring)."""
    N = interior + 1
    c = np.cos(np.pi / N)
    m1 = 12 * N ** 2 * (2 * c - 2) / (10 + 2 * c)
    return float(np.sqrt(-(Du + Dv) * m1 / (b - 1 - a ** 2)))
