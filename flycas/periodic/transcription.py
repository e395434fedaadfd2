"""What every transcription of the periodic boundary value problem provides: :class:`Discretisation`.

A transcription turns the periodic BVP of a :class:`~flycas.periodic.ode.PeriodicODE` in phase time,
``dx/dtau = T f``, ``x(1) = x(0)``, into a finite set of unknowns w (scaled by the ODE's state scale) and equations
r(w, p, T) = 0.  Multiple shooting (:mod:`flycas.periodic.shooting`) and collocation
(:mod:`flycas.periodic.collocation`) implement this interface; the square system, the solvers and the Floquet
analysis (:mod:`flycas.periodic.system`, :mod:`flycas.periodic.solve`) are written against it alone, so a new
transcription plugs in without touching them.

All symbolic members are CasADi Functions built once per (ODE, transcription structure, backend); parameter
values, the period and the mesh -- ``N`` intervals with boundaries ``mesh`` (0 = mesh[0] < ... < mesh[N] = 1) -- are
inputs, so that a non-uniform or adapted mesh reuses them (:class:`Discretisation`).
"""

from __future__ import annotations

import copy

import numpy as np
import casadi as ca

from ..errors import FlycasError

__all__ = ["Discretisation", "check_mesh", "check_count", "periodic_interpolant", "uniform_mesh", "mesh_symbols"]


def check_count(owner: str, name: str, value, hi: int | None = None) -> int:
    """An integer >= 1 (and <= hi), or a FlycasError naming ``owner.name``."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1 or (hi and value > hi):
        raise FlycasError(f"{owner}.{name} = {value!r}: expected an integer >= 1" + (f" and <= {hi}" if hi else ""))
    return int(value)


def check_mesh(mesh, intervals: int, owner: str) -> tuple[float, ...] | None:
    """Validate an optional mesh: N + 1 strictly increasing phases from 0 to 1 (returned as a tuple)."""
    if mesh is None:
        return None
    m = np.asarray(mesh, dtype=float).ravel()
    if m.shape != (intervals + 1,) or not np.all(np.isfinite(m)):
        raise FlycasError(f"{owner}.mesh: expected {intervals + 1} finite phases (intervals + 1), got {m.size}")
    if abs(m[0]) > 1e-15 or abs(m[-1] - 1.0) > 1e-15 or not np.all(np.diff(m) > 0):
        raise FlycasError(f"{owner}.mesh: expected strictly increasing phases from 0 to 1")
    m[0], m[-1] = 0.0, 1.0
    return tuple(float(v) for v in m)


def periodic_interpolant(tau: np.ndarray, X: np.ndarray):
    """A periodic cubic spline through samples X[i] at phases tau[i] in [0, 1) (period 1), as a callable.

    Used to turn samples of one period (a simulation, another transcription's solution) into an initial guess.
    """
    from scipy.interpolate import CubicSpline

    tau = np.asarray(tau, dtype=float)
    X = np.asarray(X, dtype=float)
    order = np.argsort(tau)
    tau, X = tau[order], X[order]
    t = np.concatenate([tau, [tau[0] + 1.0]])
    Y = np.vstack([X, X[:1]])
    if len(t) < 4:
        return lambda s: np.array([np.interp(np.mod(s, 1.0), t, Y[:, i]) for i in range(Y.shape[1])]).T
    spline = CubicSpline(t, Y, bc_type="periodic", axis=0)
    return lambda s: spline(tau[0] + np.mod(np.asarray(s, dtype=float) - tau[0], 1.0))


class Discretisation:
    """A transcription of one ODE's periodic BVP (base class; built by ``transcription.discretise(ode, backend)``).

    The symbolic members are built once per (ODE, transcription structure, backend) -- the structure being the type,
    the number of intervals and the steps or degree, *not* the mesh: the interval boundaries are an input
    ``mesh`` ((N + 1) x 1, 0 = mesh[0] < ... < mesh[N] = 1) of every Function whose name ends in ``_m``, so that a
    mesh adaptation or a non-uniform mesh changes numbers, not graphs (and never triggers a compilation).  A
    Discretisation object is a *view* of those Functions at one mesh (:attr:`mesh`, the transcription's own or
    uniform); :meth:`with_mesh` gives the view at another mesh, sharing the Functions.  The Functions without the
    ``_m`` suffix are the ``_m`` ones at the view's mesh (built on first use).

    Attributes
    ----------
    ode, transcription, backend : what it was built from
    f : the ODE's phase right-hand side (x, tau, p, T) -> (dx/dtau, dq/dtau) for the backend
    ns, nq, n_p, N : states, averages, parameters, intervals
    mesh : (N + 1,) interval boundaries in phase of this view;  dtau : their differences
    nw : number of unknowns w (states divided by the ODE's state scale)
    points_per_interval : points whose states make up w, per interval (shooting 1, collocation d + 1)
    residual_parts_m : casadi.Function (w, P[n_p, N], T[1, N], mesh) -> (r, parts): the discretised ODE and
        periodicity (scaled, length nw) with a parameter vector and a period per interval (the square system gives
        every interval its own copy of a global unknown, :mod:`flycas.periodic.system`), and each interval's share
        of the averages (nq, N)
    residual : (w, p, T) -> r at the view's mesh;  averages : (w, p, T) -> (nq,) the period means (1/T) int_0^1
        (T g) dtau by the transcription's quadrature
    interval_jacobians_m : (w, p, T, mesh) -> (ns, ns N), [J_0 ... J_{N-1}] exact (AD): the interval transition
        matrices whose periodic product is the monodromy matrix;  interval_jacobians : the same at the view's mesh
    interval_jacobians_averages_m : (w, p, T, mesh) -> (J, means) in one evaluation
    phase_points : casadi.Function (w) -> (ns, K), states at the phases ``phase_tau`` (linear in w, mesh
        independent) with quadrature weights ``phase_weights`` -- what the integral phase condition integrates;
        ``phase_per_interval`` of them per interval, interval by interval
    dense_m : (w, p, T, mesh) -> (ns, K'), states at ``dense_tau`` with weights ``dense_weights``
        (quadrature of smooth periodic functionals, e.g. Fourier coefficients of the orbit)
    point_tau : the phases of the points whose (scaled) states make up w: w is N contiguous blocks, one per
        interval, each the states at that interval's points one after the other, the first being x(0); and the
        last ns entries of ``residual`` are the periodicity condition (x_end - x(0)) / scale.  The square system
        relies on this layout (:mod:`flycas.periodic.system`)
    """

    ode = None
    transcription = None
    backend = "vm"

    def _setup(self, ode, transcription, backend, mesh):
        self.ode = ode
        self.transcription = transcription
        self.backend = backend
        self.f = ode.phase_rhs(backend)
        # SX (inlined, CSE) graphs on the virtual machine; MX calls of the compiled right-hand side otherwise
        self.Sym = ca.SX if self.f.is_a("SXFunction") else ca.MX
        self.ns, self.nq, self.n_p = ode.ns, ode.nq, ode.n_p
        self.N = int(transcription.intervals)
        self.scale = ca.DM(ode.state_scale)
        self._set_mesh(mesh)

    def _set_mesh(self, mesh):
        self.mesh = uniform_mesh(self.N) if mesh is None else np.asarray(mesh, dtype=float).copy()
        self.mesh[0], self.mesh[-1] = 0.0, 1.0
        self.dtau = np.diff(self.mesh)
        self._views = {}

    def with_mesh(self, mesh) -> "Discretisation":
        """This discretisation at another mesh of the same number of intervals (a view sharing every Function)."""
        m = np.asarray(mesh, dtype=float).ravel()
        if m.shape != (self.N + 1,):
            raise FlycasError(f"with_mesh: expected {self.N + 1} phases, got {m.size}")
        if np.array_equal(m, self.mesh):
            return self
        out = copy.copy(self)
        out._set_mesh(m)
        return out

    @property
    def mesh_input(self) -> np.ndarray:
        """The view's mesh as the ``mesh`` input of the ``_m`` Functions, (N + 1, 1)."""
        return self.mesh.reshape(-1, 1)

    def _at_mesh(self, name: str, fn: ca.Function) -> ca.Function:
        """``fn`` (w, p, T, mesh) -> ... as (w, p, T) -> ... at the view's mesh (built once per view)."""
        if name not in self._views:
            ins = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in() - 1)]
            outs = fn(*ins, ca.DM(self.mesh_input))
            outs = list(outs) if isinstance(outs, (list, tuple)) else [outs]
            self._views[name] = ca.Function(name, ins, outs, [fn.name_in(i) for i in range(fn.n_in() - 1)],
                                            [fn.name_out(i) for i in range(fn.n_out())])
        return self._views[name]

    @property
    def residual(self) -> ca.Function:
        return self._at_mesh("residual", self.residual_m)

    @property
    def averages(self) -> ca.Function:
        return self._at_mesh("averages", self.averages_m)

    @property
    def interval_jacobians(self) -> ca.Function:
        return self._at_mesh("interval_jacobians", self.interval_jacobians_m)

    @property
    def interval_jacobians_averages(self) -> ca.Function:
        return self._at_mesh("interval_jacobians_averages", self.interval_jacobians_averages_m)

    @property
    def dense(self) -> ca.Function:
        return self._at_mesh("dense", self.dense_m)

    # --- mesh-dependent quadrature data of the view ---------------------------------------------------------------
    @property
    def phase_tau(self) -> np.ndarray:
        return self.phase_tau_of(self.mesh)

    @property
    def phase_weights(self) -> np.ndarray:
        return self.phase_weights_of(self.mesh)

    @property
    def dense_tau(self) -> np.ndarray:
        return self.dense_tau_of(self.mesh)

    @property
    def dense_weights(self) -> np.ndarray:
        return self.dense_weights_of(self.mesh)

    @property
    def point_tau(self) -> np.ndarray:
        return self.point_tau_of(self.mesh)

    # --- numeric helpers (subclasses implement the rest) ---------------------------------------------------------
    def initial_state(self, w) -> np.ndarray:
        """x(0) from the unknowns, (ns,)."""
        return np.asarray(w[: self.ns], dtype=float).ravel() * self.ode.state_scale

    def guess_from_state(self, x0, p, T) -> np.ndarray:  # pragma: no cover - interface
        """Unknowns from a forward sweep of one period from the state ``x0`` (no periodicity imposed)."""
        raise NotImplementedError

    def guess_from_samples(self, tau, X) -> np.ndarray:  # pragma: no cover - interface
        """Unknowns from samples X (K, ns) of one period at phases ``tau`` (periodic cubic interpolation)."""
        raise NotImplementedError

    def guess_from_solution(self, sol) -> np.ndarray:
        """Unknowns from another solution (another transcription, mesh or number of intervals): its own
        interpolant evaluated at this discretisation's points (exact for a collocation solution's polynomials)."""
        if sol.ode.ns != self.ns:
            raise FlycasError(f"guess: a solution with {sol.ode.ns} states for an ODE with {self.ns}")
        return (sol.evaluate(self.point_tau) / self.ode.state_scale).ravel()

    def flow_directions(self, w, p, T) -> list:
        """T f(x_k) / scale at the start of every interval of the view's mesh: the flow directions that deflate an
        autonomous orbit's trivial multiplier (:func:`flycas.periodic.floquet.autonomous_multipliers`)."""
        X = self.evaluate(w, p, T, self.mesh[:-1])
        n = len(X)
        F = np.asarray(self.f.map(n)(X.T, np.reshape(self.mesh[:-1], (1, -1)), np.tile(np.reshape(p, (-1, 1)), (1, n)),
                                     np.full((1, n), float(T)))[0]).T
        return list(F / self.ode.state_scale)

    def multipliers(self, factors, w, p, T, method: str = "schur"):
        """The Floquet multipliers of the periodic product of ``factors`` for the orbit (w, p, T) of this view:
        the trivial one deflated for an autonomous ODE (:mod:`flycas.periodic.floquet`)."""
        from . import floquet

        if self.ode.autonomous_kind:
            return floquet.autonomous_multipliers(factors, self.flow_directions(w, p, T), method)
        return floquet.multipliers(factors, method)

    def floquet_factors(self, Jw):
        """The interval Jacobians [J_0 ... J_{N-1}] from dr/dw, the residual's Jacobian in the unknowns w at the
        solution (scipy sparse, nw x nw), if this transcription can read them off it; else None (they are then
        computed by ``interval_jacobians``)."""
        return None

    def sample(self, w, p, T, n: int) -> np.ndarray:  # pragma: no cover - interface
        """The orbit at n uniform phases k/n, shape (n, ns), from the transcription's own interpolant."""
        raise NotImplementedError

    def evaluate(self, w, p, T, tau) -> np.ndarray:  # pragma: no cover - interface
        """The orbit at the phases ``tau`` (any, in [0, 1]), shape (len(tau), ns), from the transcription's own
        interpolant."""
        raise NotImplementedError

    def _check_samples(self, tau, X):
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.ns:
            raise FlycasError(f"guess samples: expected shape (K, {self.ns}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise FlycasError("guess samples contain non-finite values")
        if tau is None:
            tau = np.arange(len(X)) / len(X)
        return np.asarray(tau, dtype=float), X


def uniform_mesh(N: int) -> np.ndarray:
    """The uniform mesh of N intervals on [0, 1], (N + 1,)."""
    return np.linspace(0.0, 1.0, int(N) + 1)


def mesh_symbols(mesh):
    """(tau0, dtau): the interval starts and lengths (1, N) of a symbolic or numeric (N + 1) x 1 mesh."""
    return mesh[:-1].T, (mesh[1:] - mesh[:-1]).T
