"""Orthogonal collocation on finite elements: Gauss-Legendre or Radau points.

On each of N intervals the state is the degree-d polynomial through the interval start x_k and the d collocation
states X_kj at tau_k + r_j h_k (r_j from ``casadi.collocation_points``); the ODE holds at the collocation points and
the polynomial's end meets the next interval's start (the last meets x_0: periodicity)::

    h_k T f(X_kj) - sum_i C_ij Z_ki = 0,    sum_i D_i Z_ki - x_{k+1 mod N} = 0,    Z_k = [x_k, X_k1 ... X_kd]

with r_j = ``casadi.collocation_points(d, scheme)`` and (C, D, B) the derivative, end-value and quadrature
coefficients of the Lagrange basis on [0, r_1 ... r_d] (:func:`collocation_coefficients`; B are the quadrature
weights of the averages).

Accuracy: Gauss-Legendre of degree d is superconvergent of order 2d at the interval ends (the orbit, the period and
the multipliers); Radau (IIA) of order 2d - 1.  Both are A-stable and suit stiff problems.  The interval
Jacobians are the condensed ones, dx_end/dx_k with the collocation equations eliminated (implicit function
theorem), so the monodromy is that of the collocation polynomial's flow.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..errors import FlycasError
from .transcription import Discretisation, check_count, check_mesh, mesh_symbols, periodic_interpolant

__all__ = ["Collocation", "CollocationDiscretisation", "SCHEMES", "collocation_coefficients"]

SCHEMES = ("legendre", "radau")


def collocation_coefficients(tau):
    """(C, D, B) of the Lagrange basis on the nodes [0, tau_1 ... tau_d], as ``casadi.collocation_coeff(tau)``.

    C[i, j] = l_i'(tau_j) (the slopes at the collocation points are Z C / h), D[i] = l_i(1) (the end state is Z D),
    B[j] = int_0^1 L_j with L_j the Lagrange basis on the collocation points alone (the quadrature of values there).  Computed in barycentric form -- differentiation
    matrix with the negative-sum rows, end values by the barycentric formula, integrals by Gauss-Legendre -- which
    is exact to ~1e-14 at every degree.  ``casadi.collocation_coeff`` builds the basis in monomial form and agrees
    to 4e-14 up to degree 4, but its error grows about tenfold per degree (2e-10 in the derivative of a constant at
    degree 8, measured), which caps the attainable orbit accuracy near 1e-9; the tests compare the two.
    """
    def weights(nodes):
        diff = nodes[:, None] - nodes[None, :]
        np.fill_diagonal(diff, 1.0)
        return diff, 1.0 / np.prod(diff, axis=1)  # barycentric weights

    def basis(nodes, lam, t):
        out = np.empty((len(t), len(nodes)))
        for a, ti in enumerate(t):
            dd = ti - nodes
            if np.any(dd == 0):
                out[a] = (dd == 0).astype(float)
            else:
                wts = lam / dd
                out[a] = wts / wts.sum()
        return out

    r = np.asarray(tau, dtype=float).ravel()
    x = np.concatenate([[0.0], r])
    diff, lam = weights(x)
    Dm = (lam[None, :] / lam[:, None]) / diff  # Dm[i, j] = l_j'(x_i), i != j
    np.fill_diagonal(Dm, 0.0)
    np.fill_diagonal(Dm, -Dm.sum(axis=1))  # the derivative of a constant is exactly zero
    C = Dm[1:, :].T
    D = basis(x, lam, [1.0])[0]
    # B: the integrals of the Lagrange basis on the collocation points alone (the quadrature of values there)
    _, lam_r = weights(r)
    g, gw = np.polynomial.legendre.leggauss(len(r) + 1)
    B = (0.5 * gw) @ basis(r, lam_r, 0.5 * (g + 1))
    return C, D, B


@dataclass(frozen=True)
class Collocation:
    """Direct collocation: ``intervals`` intervals with ``degree`` points of ``scheme`` 'legendre' or 'radau'.

    Parameters
    ----------
    intervals : int >= 1, the (initial) number of intervals
    degree : int in [1, 9]
    scheme : 'legendre' (order 2d) or 'radau' (order 2d - 1)
    mesh : optional interval boundaries (intervals + 1 phases from 0 to 1); default uniform
    adapt : adapt the mesh to the orbit (default True): the interval boundaries are moved so that a monitor of the
        local error is equidistributed, between Newton solves of :func:`~flycas.periodic.solve_periodic` and between
        continuation steps (:mod:`flycas.periodic.mesh`); False keeps ``mesh`` (or the uniform mesh)
    tol : optional bound on the estimated discretisation error (:mod:`flycas.periodic.accuracy`: the largest of
        the estimated errors of the period, relative to the period, of the states at the mesh points and of the
        multipliers, in scaled units); with ``adapt`` the number of intervals is raised until the estimate is
        within it, and a solve that cannot reach it within ``max_intervals`` fails with status
        'accuracy_not_reached'.  None (default): the mesh is adapted at the given number of intervals
    max_intervals : the largest number of intervals that ``tol`` may ask for

    The default 80 x 4 Legendre returns the model fly's orbit to 4e-11 (independent CVODES check) and its
    multipliers to 6e-9.
    """

    intervals: int = 80
    degree: int = 4
    scheme: str = "legendre"
    mesh: tuple[float, ...] | None = None
    adapt: bool = True
    tol: float | None = None
    max_intervals: int = 2000

    def __post_init__(self) -> None:
        object.__setattr__(self, "intervals", check_count("Collocation", "intervals", self.intervals))
        object.__setattr__(self, "degree", check_count("Collocation", "degree", self.degree, hi=9))
        if self.scheme not in SCHEMES:
            raise FlycasError(f"Collocation.scheme = {self.scheme!r}: expected 'legendre' or 'radau'")
        object.__setattr__(self, "mesh", check_mesh(self.mesh, self.intervals, "Collocation"))
        if not isinstance(self.adapt, (bool, np.bool_)):
            raise FlycasError(f"Collocation.adapt = {self.adapt!r}: expected True or False")
        object.__setattr__(self, "adapt", bool(self.adapt))
        if self.tol is not None:
            t = self.tol
            if isinstance(t, bool) or not isinstance(t, (int, float)) or not (0 < t < 1):
                raise FlycasError(f"Collocation.tol = {t!r}: expected None or a number in (0, 1)")
            object.__setattr__(self, "tol", float(t))
        object.__setattr__(self, "max_intervals",
                           check_count("Collocation", "max_intervals", self.max_intervals, hi=100000))
        if self.max_intervals < self.intervals:
            raise FlycasError(f"Collocation.max_intervals = {self.max_intervals}: expected at least intervals = "
                              f"{self.intervals}")

    @property
    def key(self) -> tuple:
        return ("collocation", self.intervals, self.degree, self.scheme, self.mesh, self.adapt, self.tol,
                self.max_intervals)

    def structural(self) -> "Collocation":
        """The transcription without its mesh and adaptation settings: what its symbolic Functions depend on (the
        mesh is an input)."""
        return Collocation(self.intervals, self.degree, self.scheme, adapt=False, max_intervals=self.intervals)

    def with_mesh(self, mesh) -> "Collocation":
        """The same transcription on another mesh (``intervals + 1`` phases), or uniform for None."""
        return replace(self, mesh=None if mesh is None else tuple(float(v) for v in np.asarray(mesh).ravel()))

    def with_intervals(self, intervals: int, mesh=None) -> "Collocation":
        """The same transcription with another number of intervals (on ``mesh``, default uniform)."""
        m = None if mesh is None else tuple(float(v) for v in np.asarray(mesh).ravel())
        return replace(self, intervals=int(intervals), mesh=m, max_intervals=max(self.max_intervals, int(intervals)))

    @property
    def order(self) -> int:
        """Convergence order at the interval ends: 2d (Gauss-Legendre) or 2d - 1 (Radau)."""
        return 2 * self.degree if self.scheme == "legendre" else 2 * self.degree - 1

    @property
    def stage_order(self) -> int:
        """Convergence order of the states between the interval ends: d + 1 (Gauss-Legendre), d (Radau)."""
        return self.degree + 1 if self.scheme == "legendre" else self.degree

    def describe(self) -> dict:
        d = {"type": "Collocation", "intervals": self.intervals, "degree": self.degree, "scheme": self.scheme,
             "adapt": self.adapt}
        if self.tol is not None:
            d["tol"] = self.tol
            d["max_intervals"] = self.max_intervals
        if self.mesh is not None:
            d["mesh"] = list(self.mesh)
        return d

    def refined(self, factor: int = 2) -> "Collocation":
        """The same transcription with each interval split into ``factor`` equal parts, not adapted (for error
        estimates)."""
        m = np.linspace(0.0, 1.0, self.intervals + 1) if self.mesh is None else np.asarray(self.mesh)
        fine = np.concatenate([m[k] + (m[k + 1] - m[k]) * np.arange(factor) / factor for k in range(len(m) - 1)]
                              + [[1.0]])
        return Collocation(self.intervals * factor, self.degree, self.scheme,
                           None if self.mesh is None else tuple(fine), adapt=False)

    def discretise(self, ode, backend: str = "vm") -> "CollocationDiscretisation":
        return CollocationDiscretisation(ode, self, backend)


class CollocationDiscretisation(Discretisation):
    """:class:`~flycas.periodic.transcription.Discretisation` of collocation (see the module docstring)."""

    def __init__(self, ode, tr: Collocation, backend: str = "vm"):
        self._setup(ode, tr, backend, tr.mesh)
        N, d, ns, nq, n_p = self.N, tr.degree, self.ns, self.nq, self.n_p
        r = list(ca.collocation_points(d, tr.scheme))
        C, D, B = collocation_coefficients(r)
        self.r = np.array([0.0] + r)
        self.C, self.D, self.B = C, D.ravel(), B.ravel()
        Sym, f = self.Sym, self.f
        x0, Xc, tau0, h, ps, Ts = (Sym.sym("x0", ns), Sym.sym("Xc", ns * d), Sym.sym("tau0"), Sym.sym("h"),
                                   Sym.sym("p", n_p), Sym.sym("T"))
        Z = [x0] + [Xc[ns * j:ns * (j + 1)] for j in range(d)]
        eqs, end, dq = [], self.D[0] * x0, Sym.zeros(nq)
        for j in range(d):
            slope = sum(C[i, j] * Z[i] for i in range(d + 1))
            fj, qj = f(Z[j + 1], tau0 + h * r[j], ps, Ts)
            eqs.append((h * fj - slope) / self.scale)
            end = end + self.D[j + 1] * Z[j + 1]
            dq = dq + self.B[j] * h * qj
        eqs = ca.vertcat(*eqs)
        ins = [x0, Xc, tau0, h, ps, Ts]
        outs = [eqs, end, dq]
        interval_eqs = ca.Function("colloc_interval", ins, ca.cse(outs) if Sym is ca.SX else outs)
        self._interval_eqs = interval_eqs
        self._chain: dict[int, ca.Function] = {}
        # condensed interval Jacobian d end / d x0 with the collocation equations eliminated
        Jc = ca.jacobian(end, x0) - ca.jacobian(end, Xc) @ ca.solve(ca.jacobian(eqs, Xc), ca.jacobian(eqs, x0))
        interval_jac = ca.Function("colloc_jac", ins, [Jc])
        nper = ns * (d + 1)
        self.nw = nper * N
        self.phase_per_interval = d
        self.points_per_interval = d + 1
        w = ca.MX.sym("w", self.nw)
        mesh = ca.MX.sym("mesh", N + 1)
        tau0, dtau = mesh_symbols(mesh)
        W = ca.reshape(w, nper, N)
        S0 = W[0:ns, :] * self.scale
        SC = [W[ns * (j + 1):ns * (j + 2), :] * self.scale for j in range(d)]
        nxt = ca.horzcat(S0[:, 1:], S0[:, 0])
        # the collocation points' states, interval by interval (k major, j minor): a reshape of w's blocks
        cols = ca.reshape(W[ns:, :], ns, d * N) * ca.repmat(self.scale, 1, d * N)

        def mapped(P, T):
            return interval_eqs.map(N)(S0, ca.vertcat(*SC), tau0, dtau, P, T)

        def residual_of(eq_all, ends):
            return ca.reshape(ca.vertcat(eq_all, (ends - nxt) / self.scale), -1, 1)

        Pm, Tm = ca.MX.sym("P", n_p, N), ca.MX.sym("T", 1, N)
        eq_all, ends, dqs = mapped(Pm, Tm)
        self.residual_parts_m = ca.Function("residual_parts_m", [w, Pm, Tm, mesh],
                                            [residual_of(eq_all, ends), dqs / ca.repmat(Tm, nq, 1)],
                                            ["w", "P", "T", "mesh"], ["r", "mean"])
        p, Tn = ca.MX.sym("p", n_p), ca.MX.sym("T")
        Pr, Tr = ca.repmat(p, 1, N), ca.repmat(Tn, 1, N)
        eq_all, ends, dqs = mapped(Pr, Tr)
        wpT, names = [w, p, Tn, mesh], ["w", "p", "T", "mesh"]
        self.residual_m = ca.Function("residual_m", wpT, [residual_of(eq_all, ends)], names, ["r"])
        self.averages_m = ca.Function("averages_m", wpT, [ca.sum2(dqs) / Tn], names, ["mean"])
        args = (S0, ca.vertcat(*SC), tau0, dtau, Pr, Tr)
        Jm = interval_jac.map(N)(*args)
        self.interval_jacobians_m = ca.Function("interval_jacobians_m", wpT, [Jm], names, ["J"])
        self.interval_jacobians_averages_m = ca.Function("interval_jacobians_averages_m", wpT,
                                                         [Jm, ca.sum2(dqs) / Tn], names, ["J", "mean"])
        self.dense_m = ca.Function("dense_m", wpT, [cols], names, ["x"])
        self.phase_points = ca.Function("phase_points", [w], [cols], ["w"], ["x"])

    # --- the chain-rule Jacobian's blocks -------------------------------------------------------------------
    def residual_from_outputs(self, w, R, E, Q, Tm):
        """(r, parts) from the intervals' outputs (:meth:`chain_blocks`): the collocation equations R (d ns, N), the
        polynomials' ends E (ns, N) and the integrals Q (nq, N) -- the residual in the order of ``residual_m``."""
        ns, N = self.ns, self.N
        W = ca.reshape(w, ns * len(self.r), N)
        S0 = W[0:ns, :] * self.scale
        nxt = ca.horzcat(S0[:, 1:], S0[:, 0])
        return ca.reshape(ca.vertcat(R, (E - nxt) / self.scale), -1, 1), Q / ca.repmat(Tm, self.nq, 1)

    def chain_blocks(self, nd: int) -> ca.Function:
        """One interval's outputs and their derivatives for the chain-rule Jacobian of the square system:
        (W_k, tau0, dtau, p, T, D) -> (R, E, Q, R_w, R_d, E_w, E_d, Q_w, Q_d) with W_k = [x_k, X_k1 ... X_kd] the
        interval's block of unknowns in physical units, R its collocation equations, E the polynomial's end, Q its
        integrals, and their derivatives in W_k and along the nd directions D of (p, T) -- by AD of the one
        interval (small, and the same for every interval), so that the square system's Jacobian is assembled from
        N such blocks instead of by AD of the whole residual."""
        if nd not in self._chain:
            ns, d, n_p = self.ns, len(self.r) - 1, self.n_p
            Sym = self.Sym
            Wk, t0, h, p, T = (Sym.sym("W", ns * (d + 1)), Sym.sym("tau0"), Sym.sym("dtau"), Sym.sym("p", n_p),
                               Sym.sym("T"))
            D = Sym.sym("D", n_p + 1, nd)
            R, E, Q = self._interval_eqs(Wk[:ns], Wk[ns:], t0, h, p, T)
            pT = ca.vertcat(p, T)
            outs = [R, E, Q]
            for y in (R, E, Q):
                outs += [ca.jacobian(y, Wk), ca.mtimes(ca.jacobian(y, pT), D)]
            outs = [ca.densify(o) for o in outs]
            if Sym is ca.SX:
                outs = ca.cse(outs)
            self._chain[nd] = ca.Function("chain_blocks", [Wk, t0, h, p, T, D], outs,
                                          ["W", "tau0", "dtau", "p", "T", "D"],
                                          ["R", "E", "Q", "R_w", "R_d", "E_w", "E_d", "Q_w", "Q_d"])
        return self._chain[nd]

    def interval_starts(self, w, mesh):
        """The intervals' blocks of unknowns in physical units as columns ((d + 1) ns, N) and the phases tau_k,
        dtau_k (1, N) of the (symbolic) mesh."""
        tau0, dtau = mesh_symbols(mesh)
        scale = ca.repmat(self.scale, len(self.r), 1)
        return ca.reshape(w, self.ns * len(self.r), self.N) * ca.repmat(scale, 1, self.N), tau0, dtau

    # --- mesh-dependent quadrature data ------------------------------------------------------------------------
    def phase_tau_of(self, mesh) -> np.ndarray:
        m = np.asarray(mesh, dtype=float)
        return np.array([m[k] + self.r[j + 1] * (m[k + 1] - m[k]) for k in range(self.N) for j in range(len(self.r) - 1)])

    def phase_weights_of(self, mesh) -> np.ndarray:
        h = np.diff(np.asarray(mesh, dtype=float))
        return np.array([self.B[j] * h[k] for k in range(self.N) for j in range(len(self.r) - 1)])

    def phase_weights_sym(self, mesh):
        """``phase_weights_of`` of a symbolic (N + 1) x 1 mesh, as a 1 x K row."""
        return ca.reshape(ca.mtimes(ca.DM(self.B), mesh_symbols(mesh)[1]), 1, -1)

    dense_tau_of = phase_tau_of
    dense_weights_of = phase_weights_of

    def point_tau_of(self, mesh) -> np.ndarray:
        """Phases of all unknowns, interval by interval: tau_k + r_j h_k, j = 0..d."""
        m = np.asarray(mesh, dtype=float)
        return np.array([m[k] + self.r[j] * (m[k + 1] - m[k]) for k in range(self.N) for j in range(len(self.r))])

    # --- numeric ---------------------------------------------------------------------------------------------
    def guess_from_state(self, x0, p, T) -> np.ndarray:
        """A fine RK4 sweep of one period (8 steps per interval) from ``x0``, interpolated at the points."""
        from .shooting import MultipleShooting
        from .system import discretisation

        sweep = discretisation(self.ode, MultipleShooting(self.N, 8), self.backend).with_mesh(self.mesh)
        pts = np.asarray(sweep.dense(sweep.guess_from_state(x0, p, T), p, T)).T  # (8N, ns) on [0, 1)
        tgrid = sweep.dense_tau
        sc = self.ode.state_scale
        out = [np.array([np.interp(tk, tgrid, pts[:, i]) for i in range(self.ns)]) / sc for tk in self.point_tau]
        return np.array(out).ravel()

    def guess_from_samples(self, tau, X) -> np.ndarray:
        tau, X = self._check_samples(tau, X)
        return (periodic_interpolant(tau, X)(self.point_tau) / self.ode.state_scale).ravel()

    def sample(self, w, p, T, n: int) -> np.ndarray:
        """The orbit at n uniform phases k/n (:meth:`evaluate`)."""
        return self.evaluate(w, p, T, np.arange(n) / n)

    def evaluate(self, w, p, T, tau) -> np.ndarray:
        """The collocation polynomials (Lagrange form through [x_k, X_k1 ... X_kd]) at the phases ``tau``."""
        sc = self.ode.state_scale
        Z = np.asarray(w, dtype=float).reshape(self.N, len(self.r), self.ns) * sc
        s = np.asarray(tau, dtype=float).ravel()
        n = len(s)
        k = np.clip(np.searchsorted(self.mesh, s, side="right") - 1, 0, self.N - 1)
        u = (s - self.mesh[k]) / self.dtau[k]
        L = np.ones((n, len(self.r)))
        for j in range(len(self.r)):
            for i in range(len(self.r)):
                if i != j:
                    L[:, j] *= (u - self.r[i]) / (self.r[j] - self.r[i])
        return np.einsum("nj,njs->ns", L, Z[k])
