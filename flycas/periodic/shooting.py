"""Multiple shooting with fixed-step classical Runge-Kutta (RK4) intervals.

The period is cut into N intervals (uniform, or a given mesh); the unknowns are the states x_k at the interval
starts; interval k is integrated by M RK4 steps built in CasADi (one step Function of :mod:`flycas.periodic.rk4`,
called M times, the N intervals evaluated by ``Function.map``), and the residual is the mismatch of each interval's
end with the next start (the last with x_0: periodicity)::

    r_k = (Phi_k(x_k) - x_{k+1 mod N}) / scale,     Phi_k = M RK4 steps of size h_k = (tau_{k+1} - tau_k) / M

Accuracy: RK4 is of order 4: the orbit, the period and the multipliers converge as (N M)^-4 (measured by the
tests on Van der Pol).  Cost per residual: 4 N M right-hand-side evaluations; the interval Jacobians J_k = dPhi_k/dx_k
(exact, by AD through the steps) are the Floquet factors.  Multiple shooting keeps unstable orbits well posed
(each interval is short), which single shooting does not.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from . import rk4
from .transcription import Discretisation, check_count, check_mesh, mesh_symbols, periodic_interpolant

__all__ = ["MultipleShooting", "ShootingDiscretisation"]


@dataclass(frozen=True)
class MultipleShooting:
    """Multiple shooting: ``intervals`` intervals per period, each with ``steps`` classical RK4 steps.

    Parameters
    ----------
    intervals : int >= 1
    steps : int >= 1, RK4 steps per interval
    mesh : optional interval boundaries (intervals + 1 phases from 0 to 1); default uniform

    Accuracy is of order 4 in the step (N M)^-1.  The defaults (20 x 8) are chosen by measurement on the model fly
    (``tests/test_accuracy.py``): its multipliers and mean speeds are within 3e-8 of a 80 x 20 reference over the
    fig. 2(d) grid corners and the canonical flights (20 x 5: 8e-7, 20 x 10: 1e-8); every solve reports its own
    Richardson estimate (:func:`flycas.periodic.solve.richardson_estimate`).  Cost per residual: 4 N M
    right-hand-side evaluations.
    """

    intervals: int = 20
    steps: int = 8
    mesh: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("intervals", "steps"):
            object.__setattr__(self, name, check_count("MultipleShooting", name, getattr(self, name)))
        object.__setattr__(self, "mesh", check_mesh(self.mesh, self.intervals, "MultipleShooting"))

    @property
    def key(self) -> tuple:
        return ("shooting", self.intervals, self.steps, self.mesh)

    def structural(self) -> "MultipleShooting":
        """The same transcription without its mesh: what its symbolic Functions depend on (the mesh is an input)."""
        return self if self.mesh is None else MultipleShooting(self.intervals, self.steps)

    def with_mesh(self, mesh) -> "MultipleShooting":
        """The same transcription on another mesh (``intervals + 1`` phases), or uniform for None."""
        return replace(self, mesh=None if mesh is None else tuple(float(v) for v in np.asarray(mesh).ravel()))

    @property
    def order(self) -> int:
        """Convergence order of the transcription in the step size."""
        return 4

    stage_order = order
    adapt = False

    def describe(self) -> dict:
        d = {"type": "MultipleShooting", "intervals": self.intervals, "steps": self.steps}
        if self.mesh is not None:
            d["mesh"] = list(self.mesh)
        return d

    def refined(self, factor: int = 2) -> "MultipleShooting":
        """The same transcription with ``factor`` times as many steps per interval (for error estimates)."""
        return MultipleShooting(self.intervals, self.steps * factor, self.mesh)

    def discretise(self, ode, backend: str = "vm") -> "ShootingDiscretisation":
        return ShootingDiscretisation(ode, self, backend)


class ShootingDiscretisation(Discretisation):
    """:class:`~flycas.periodic.transcription.Discretisation` of multiple shooting (see the module docstring)."""

    def __init__(self, ode, tr: MultipleShooting, backend: str = "vm"):
        self._setup(ode, tr, backend, tr.mesh)
        N, M, ns, nq, n_p = self.N, tr.steps, self.ns, self.nq, self.n_p
        self.step = rk4.step_function(self.f, "rk4_step", ["p", "T"])
        # one interval: M steps from (x, tau0) with step dtau / M
        X, T0, DT, P, T = (ca.MX.sym("x", ns), ca.MX.sym("tau0"), ca.MX.sym("dtau"), ca.MX.sym("p", n_p),
                           ca.MX.sym("T"))
        xs, (qs,), samples = rk4.interval(self.step, X, T0, DT, M, (P, T), nq=1)
        ins = [X, T0, DT, P, T]
        self.interval = ca.Function("interval", ins, [xs, qs], ["x0", "tau0", "dtau", "p", "T"], ["x1", "dq"])
        interval_samples = ca.Function("interval_samples", ins, [ca.horzcat(*samples)])
        interval_jac = ca.Function("interval_jac", ins, [ca.jacobian(xs, X)])
        self.nw = ns * N
        self.phase_per_interval = 1
        self.points_per_interval = 1
        w, Pm, Tm = ca.MX.sym("w", self.nw), ca.MX.sym("P", n_p, N), ca.MX.sym("T", 1, N)
        mesh = ca.MX.sym("mesh", N + 1)
        tau0, dtau = mesh_symbols(mesh)
        Xk = ca.reshape(w, ns, N) * self.scale
        ends, dqs = self.interval.map(N)(Xk, tau0, dtau, Pm, Tm)
        r_n, parts_n = self.residual_from_ends(w, ends, dqs, Tm)
        self.residual_parts_m = ca.Function("residual_parts_m", [w, Pm, Tm, mesh], [r_n, parts_n],
                                            ["w", "P", "T", "mesh"], ["r", "mean"])
        # the same with one parameter vector and period for all intervals
        p, T = ca.MX.sym("p", n_p), ca.MX.sym("T")
        wpT, names = [w, p, T, mesh], ["w", "p", "T", "mesh"]
        args = (Xk, tau0, dtau, ca.repmat(p, 1, N), ca.repmat(T, 1, N))
        ends, dqs = self.interval.map(N)(*args)
        nxt = ca.horzcat(Xk[:, 1:], Xk[:, 0])
        self.residual_m = ca.Function("residual_m", wpT, [ca.reshape((ends - nxt) / self.scale, -1, 1)], names, ["r"])
        self.averages_m = ca.Function("averages_m", wpT, [ca.sum2(dqs) / T], names, ["mean"])
        self.interval_jacobians_m = ca.Function("interval_jacobians_m", wpT, [interval_jac.map(N)(*args)], names,
                                                ["J"])
        jac_q = ca.Function("interval_jac_q", ins, [ca.jacobian(xs, X), qs])
        Jq, dq_ = jac_q.map(N)(*args)
        self.interval_jacobians_averages_m = ca.Function("interval_jacobians_averages_m", wpT,
                                                         [Jq, ca.sum2(dq_) / T], names, ["J", "mean"])
        self.dense_m = ca.Function("dense_m", wpT, [interval_samples.map(N)(*args)], names, ["x"])  # ns x (N M)
        self.phase_points = ca.Function("phase_points", [w], [Xk], ["w"], ["x"])

        self._sensitivities: dict[int, ca.Function] = {}

    # --- symbolic: the intervals' forward sensitivities ---------------------------------------------------------
    def residual_from_ends(self, w, ends, dqs, Tm):
        """(r, parts) from the unknowns w and the intervals' ends (ns, N) and integrals dq (nq, N): the residual
        (Phi_k - x_{k+1}) / scale, length nw, and each interval's share of the averages, dq_k / T_k (nq, N)."""
        Xk = ca.reshape(w, self.ns, self.N) * self.scale
        nxt = ca.horzcat(Xk[:, 1:], Xk[:, 0])
        return ca.reshape((ends - nxt) / self.scale, -1, 1), dqs / ca.repmat(Tm, self.nq, 1)

    def residual_from_outputs(self, w, R, E, Q, Tm):
        """(r, parts) from the intervals' outputs (:meth:`chain_blocks`): no local equations R, the ends E (ns, N)
        and the integrals Q (nq, N)."""
        return self.residual_from_ends(w, E, Q, Tm)

    def chain_blocks(self, nd: int) -> ca.Function:
        """One interval's outputs and their derivatives for the chain-rule Jacobian of the square system:
        (W_k, tau0, dtau, p, T, D) -> (R, E, Q, R_w, R_d, E_w, E_d, Q_w, Q_d) with W_k the interval's block of
        unknowns in physical units (here x_k), R its local equations (none for shooting), E its end state, Q its
        integrals, and their derivatives in W_k and along the nd directions D of (p, T)
        (:meth:`interval_sensitivities`, the RK4 steps differentiated by hand)."""
        key = ("chain", nd)
        if key not in self._sensitivities:
            ns, nq = self.ns, self.nq
            X0, T0, DT = ca.MX.sym("x0", ns), ca.MX.sym("tau0"), ca.MX.sym("dtau")
            p, T, D = ca.MX.sym("p", self.n_p), ca.MX.sym("T"), ca.MX.sym("D", self.n_p + 1, nd)
            x1, dq, Sx, Sd, Qx, Qd = self.interval_sensitivities(nd)(X0, T0, DT, p, T, D)
            z = lambda r, c: ca.MX(r, c)  # noqa: E731
            self._sensitivities[key] = ca.Function(
                "chain_blocks", [X0, T0, DT, p, T, D], [z(0, 1), x1, dq, z(0, ns), z(0, nd), Sx, Sd, Qx, Qd],
                ["W", "tau0", "dtau", "p", "T", "D"], ["R", "E", "Q", "R_w", "R_d", "E_w", "E_d", "Q_w", "Q_d"])
        return self._sensitivities[key]

    def interval_starts(self, w, mesh):
        """The interval start states x_k = scale * w_k as columns (ns, N) and the phases tau_k, dtau_k (1, N) of the
        (symbolic) mesh."""
        tau0, dtau = mesh_symbols(mesh)
        return ca.reshape(w, self.ns, self.N) * self.scale, tau0, dtau

    # --- mesh-dependent quadrature data ------------------------------------------------------------------------
    def phase_tau_of(self, mesh) -> np.ndarray:
        return np.asarray(mesh, dtype=float)[:-1].copy()

    def phase_weights_of(self, mesh) -> np.ndarray:
        return np.diff(np.asarray(mesh, dtype=float))

    def phase_weights_sym(self, mesh):
        """``phase_weights_of`` of a symbolic (N + 1) x 1 mesh, as a 1 x K row."""
        return mesh_symbols(mesh)[1]

    def point_tau_of(self, mesh) -> np.ndarray:
        return np.asarray(mesh, dtype=float)[:-1].copy()

    def dense_tau_of(self, mesh) -> np.ndarray:
        m, M = np.asarray(mesh, dtype=float), self.transcription.steps
        return np.concatenate([m[k] + (m[k + 1] - m[k]) * np.arange(M) / M for k in range(self.N)])

    def dense_weights_of(self, mesh) -> np.ndarray:
        """The periodic trapezoid rule on the step points."""
        M = self.transcription.steps
        return np.repeat(np.diff(np.asarray(mesh, dtype=float)) / M, M)

    def interval_sensitivities(self, nd: int) -> ca.Function:
        """One interval with its forward sensitivities: (x0, tau0, dtau, p, T, D) -> (x1, dq, Sx, Sd, Qx, Qd).

        ``D`` ((n_p + 1) x nd) are nd directions in (p, T); Sx = dx1/dx0 (ns x ns), Sd = dx1/d(p, T) D (ns x nd),
        Qx, Qd the same for the integrals dq (nq x ns, nq x nd).  The M RK4 steps are differentiated by hand --
        the discrete variational equation of the RK4 map, stage by stage, with the right-hand side's Jacobian
        (``f.jacobian()``, compiled with the 'c' backend)::

            x_i = x + c_i h k_{i-1},   S_i = S + c_i h K_{i-1},   k_i = f(x_i),   K_i = f_x(x_i) S_i + f_(p,T)(x_i) D
            x+ = x + h/6 (k_1 + 2 k_2 + 2 k_3 + k_4),   S+ = S + h/6 (K_1 + 2 K_2 + 2 K_3 + K_4)

        -- the same numbers as AD through the steps (the tests compare them with CasADi's AD Jacobian of the
        residual), but every stage evaluates the right-hand side's Jacobian once for all ns + nd directions,
        where CasADi's forward mode through a compiled right-hand side pays per direction block.
        """
        if nd not in self._sensitivities:
            ns, nq, n_p, M = self.ns, self.nq, self.n_p, self.transcription.steps
            f = self.f
            jf = f.jacobian()
            x, q, tau, h, p, T = (ca.MX.sym("x", ns), ca.MX.sym("q", nq), ca.MX.sym("tau"), ca.MX.sym("h"),
                                  ca.MX.sym("p", n_p), ca.MX.sym("T"))
            D = ca.MX.sym("D", n_p + 1, nd)
            Sx, Sd, Qx, Qd = (ca.MX.sym("Sx", ns, ns), ca.MX.sym("Sd", ns, nd), ca.MX.sym("Qx", nq, ns),
                              ca.MX.sym("Qd", nq, nd))

            def stage(xi, ti, Sxi, Sdi):
                k, l = f(xi, ti, p, T)
                fx, _, fp, fT, qx, _, qp, qT = jf(xi, ti, p, T, k, l)
                fD = ca.mtimes(ca.horzcat(fp, fT), D)
                qD = ca.mtimes(ca.horzcat(qp, qT), D)
                return k, l, ca.mtimes(fx, Sxi), ca.mtimes(fx, Sdi) + fD, ca.mtimes(qx, Sxi), ca.mtimes(qx, Sdi) + qD

            def rates(y, t):
                k, l, Kx, Kd, Lx, Ld = stage(y[0], t, y[1], y[2])
                return (k, Kx, Kd), (l, Lx, Ld)

            (dx, dSx, dSd), (dq, dQx, dQd) = rk4.increments(rates, (x, Sx, Sd), tau, h)
            step = ca.Function("rk4_step_sens", [x, q, tau, h, p, T, D, Sx, Sd, Qx, Qd],
                               [x + dx, q + dq, tau + h, Sx + dSx, Sd + dSd, Qx + dQx, Qd + dQd])
            X0, T0, DT = ca.MX.sym("x0", ns), ca.MX.sym("tau0"), ca.MX.sym("dtau")
            st = [X0, ca.MX.zeros(nq), T0, ca.MX.eye(ns), ca.MX.zeros(ns, nd), ca.MX.zeros(nq, ns),
                  ca.MX.zeros(nq, nd)]
            for _ in range(M):
                xs, qs, ts, a, b, c, d = step(st[0], st[1], st[2], DT / M, p, T, D, *st[3:])
                st = [xs, qs, ts, a, b, c, d]
            self._sensitivities[nd] = ca.Function(
                "interval_sens", [X0, T0, DT, p, T, D], [ca.densify(v) for v in (st[0], st[1], *st[3:])],
                ["x0", "tau0", "dtau", "p", "T", "D"], ["x1", "dq", "Sx", "Sd", "Qx", "Qd"])
        return self._sensitivities[nd]

    # --- numeric ---------------------------------------------------------------------------------------------
    def floquet_factors(self, Jw):
        """J_k = dPhi_k/dx_k = diag(scale) (dr_k/dw_k) diag(scale)^-1: the diagonal blocks of the residual's
        Jacobian (r_k = (Phi_k(x_k) - x_{k+1}) / scale, x_k = scale w_k), the same AD numbers as
        ``interval_jacobians`` at the same point."""
        ns, sc = self.ns, self.ode.state_scale
        D = Jw.toarray() if hasattr(Jw, "toarray") else np.asarray(Jw)
        S = sc[:, None] / sc[None, :]
        return [S * D[k * ns:(k + 1) * ns, k * ns:(k + 1) * ns] for k in range(self.N)]

    def guess_from_state(self, x0, p, T) -> np.ndarray:
        sc = self.ode.state_scale
        out, x = [], np.asarray(x0, dtype=float).ravel()
        for k in range(self.N):
            out.append(x)
            x = np.asarray(self.interval(x, self.mesh[k], self.dtau[k], p, T)[0]).ravel()
        return (np.array(out) / sc).ravel()

    def guess_from_samples(self, tau, X) -> np.ndarray:
        tau, X = self._check_samples(tau, X)
        return (periodic_interpolant(tau, X)(self.mesh[:-1]) / self.ode.state_scale).ravel()

    def sample(self, w, p, T, n: int) -> np.ndarray:
        """The orbit at n uniform phases k/n (:meth:`evaluate`)."""
        return self.evaluate(w, p, T, np.arange(n) / n)

    def evaluate(self, w, p, T, tau) -> np.ndarray:
        """Cubic Hermite interpolation between the RK4 step points (values and derivatives T f): O(h^4)."""
        X = np.asarray(self.dense(w, p, T)).T  # (N M, ns) at dense_tau
        X = np.vstack([X, X[:1]])
        tt = np.concatenate([self.dense_tau, [1.0]])
        n_d = len(tt)
        F = np.asarray(self.f.map(n_d)(X.T, tt.reshape(1, -1), np.tile(np.reshape(p, (-1, 1)), (1, n_d)),
                                       np.full((1, n_d), float(T)))[0]).T
        s = np.asarray(tau, dtype=float).ravel()
        j = np.clip(np.searchsorted(tt, s, side="right") - 1, 0, n_d - 2)
        h = (tt[j + 1] - tt[j])[:, None]
        u = ((s - tt[j]) / (tt[j + 1] - tt[j]))[:, None]
        h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
        h01, h11 = -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
        return h00 * X[j] + h10 * h * F[j] + h01 * X[j + 1] + h11 * h * F[j + 1]
