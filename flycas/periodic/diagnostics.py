"""Checks of a computed orbit that do not trust the transcription: Liouville's identity, independent periodicity.

Liouville's formula for the monodromy matrix of any periodic orbit,

    prod_i mu_i = det M = exp( int_0^T tr(df/dx)(x(t), t) dt ) = exp( int_0^1 tr(d(T f)/dx) dtau ),

is checked with the trace integrated by CVODES along the orbit (started at the solution's x0, tolerances 1e-12),
an integration independent of the transcription that computed the multipliers.  The same integration gives the
orbit's return error |x(T) - x(0)|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["LiouvilleCheck", "liouville_check", "trace_integral"]


@dataclass(frozen=True)
class LiouvilleCheck:
    """``product`` = prod mu (from the multipliers); ``exp_trace_integral`` = exp(int tr J); ``relative_error``
    between the two; ``log_trace_integral`` = the integral itself; ``return_error`` = max |x(T) - x(0)| of the
    independent integration."""

    product: complex
    exp_trace_integral: float
    log_trace_integral: float
    relative_error: float
    return_error: float


def liouville_check(sol, rtol: float = 1e-12, atol: float = 1e-14) -> LiouvilleCheck:
    """Liouville's identity for a :class:`~flycas.periodic.solve.PeriodicSolution` (module docstring)."""
    ode = sol.ode
    f = ode.phase_rhs("vm")
    x, tau, p, T = ca.SX.sym("x", ode.ns), ca.SX.sym("tau"), ca.SX.sym("p", ode.n_p), ca.SX.sym("T")
    dx = f(x, tau, p, T)[0]
    tr = ca.trace(ca.jacobian(dx, x))
    F = ca.integrator("liouville", "cvodes", {"x": x, "t": tau, "p": ca.vertcat(p, T), "ode": dx, "quad": tr},
                      0.0, 1.0, {"abstol": atol, "reltol": rtol})
    out = F(x0=sol.x0, p=np.concatenate([sol.param_vector, [sol.period]]))
    integral = float(out["qf"])
    prod = complex(np.prod(sol.multipliers))
    ref = math.exp(integral)
    return LiouvilleCheck(prod, ref, integral, abs(prod - ref) / abs(ref),
                          float(np.max(np.abs(np.asarray(out["xf"]).ravel() - sol.x0))))


def trace_integral(sol) -> float:
    """T int_0^1 tr f_x(x(tau)) dtau by the transcription's own quadrature (its dense points and weights), i.e.
    log |det M| by Liouville's formula: what ``PeriodicSolution.liouville()`` compares with
    the product of the computed multipliers."""
    ode = sol.ode
    f = ode.phase_rhs("vm")
    x, tau, p, T = ca.SX.sym("x", ode.ns), ca.SX.sym("tau"), ca.SX.sym("p", ode.n_p), ca.SX.sym("T")
    tr = ca.Function("trace", [x, tau, p, T], [ca.trace(ca.jacobian(f(x, tau, p, T)[0], x))])
    tau_q, X, wts = sol.quadrature_samples()
    n = len(tau_q)
    vals = np.asarray(tr.map(n)(X.T, np.reshape(tau_q, (1, -1)), np.tile(np.reshape(sol.param_vector, (-1, 1)),
                                                                       (1, n)), np.full((1, n), sol.period))).ravel()
    return float(np.sum(wts * vals))
