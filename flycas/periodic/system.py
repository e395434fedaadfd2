"""The one square system of the engine, in bordered-sparse form (:class:`PeriodicSystem`).

Every square system that flycas.periodic solves -- a periodic orbit, a point of its continuation (with the
pseudo-arclength row), a trial of a bifurcation's location, a landing on a parameter value, a point of a
two-parameter curve of bifurcations (with the orbit's critical Floquet eigenfunction), a period-doubled orbit -- is
an instance of this class, built by :func:`periodic_system` and solved by :func:`flycas.periodic.solvers.run_solver`
with one acceptance rule.  Mathematically, with unknowns w (the transcription's scaled states), the period T of an
autonomous orbit (scaled: T / T_scale) and the free parameters z (scaled by their scales)::

    r(w, p, T) = 0                                   the transcription (ODE + periodicity), nw equations
    (x(0) - x_ref(0)) . f_ref = 0                    autonomous, Poincare phase (:mod:`flycas.periodic.conditions`)
    int_0^1 (x - x_ref) . x_ref' dtau = 0            autonomous, integral phase (the default)
    c_i(w, p, T) = target_i                          one extra condition per free parameter (an average, the period)
    v(T) = e^{i theta} v(0)                          eigen extension: the twisted wrap-around of the eigenfunction
    int |v|^2 = 1,  int (v_r,ref . v_i - v_i,ref . v_r) = 0      eigen extension: scale and complex phase of v
    int |q|^2 + kappa^2 = 1,  int q . x_ref' dtau = 0          jordan extension: scale, q orthogonal to the flow
    <t, y - y_pred>_W = 0                            pseudo-arclength (Keller), or a hyperplane z_k = value

(the extensions are :mod:`flycas.periodic.variational`'s ODEs; ``n_x`` orbit states come first).

Bordered-sparse form.  Written like this, T and z are dense columns of the Jacobian (every interval depends on
them) and the integral conditions are dense rows; CasADi's Jacobian colouring is unidirectional, so a dense row
*and* a dense column cost one directional derivative per unknown.  The system is therefore assembled as AUTO's and
COCO's linear algebra is by hand: every interval k has its own copy g_k of the globals g = (T / T_scale, z / z_scale)
with copy equations g_{k+1} - g_k = 0, and every integral is a running sum I_k = I_{k-1} + Delta_k of its
per-interval contributions with the condition imposed on the last one.  Both are linear and exact, and every equation
then involves one interval and its neighbour: the Jacobian is block-banded and costs a few directional derivatives,
independent of N.  The unknowns are u = (w, G, I): G the ng x N copies (column k = interval k's), I the ni x N running
sums.

The mesh is an input.  ``F(u, p, target, ref, qref, T_scale, tangent, predictor, mesh)``: the fixed parameters, the
targets of the conditions, the phase reference, the eigenfunction's gauge reference, the period scale, the bordering
vector W t and the predictor of the hyperplane row, and the interval boundaries are all inputs, so one system (and
one compiled solver) serves every solve of a continuation, a sweep or a mesh adaptation.  Systems are cached by the
ODE's content digest and the structure (transcription without its mesh, backend, free parameters, conditions, phase,
extension, hyperplane row) -- never by a label; :attr:`PeriodicSystem.digest` is that identity as a string, which
warm-start records (:mod:`flycas.periodic.session`) refer to.

Jacobian.  dF/du is assembled by the chain rule through the intervals (``chain_blocks`` of the transcription): the
intervals' outputs Y_k (local equations, end state, integrals) depend only on their own block of unknowns, their copy
of the globals and the direction s, so dF/du = H_u + H_Y dY/du with the cheap equations H differentiated by CasADi
and the block-diagonal dY/du from one interval's derivatives -- for multiple shooting the RK4 steps' forward
sensitivities differentiated by hand (one right-hand-side Jacobian per stage for all directions), for collocation
AD of a single interval.  It equals CasADi's AD of the whole residual (``FJ_ad``) to round-off
(``tests/test_periodic.py``), at a fraction of its cost to build and to evaluate.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .conditions import PERIOD, IntegralPhase, PoincarePhase

__all__ = ["PeriodicSystem", "SystemInputs", "periodic_system", "discretisation", "per_interval_params",
           "EIGEN", "JORDAN", "EIGEN_NORM"]

EIGEN, JORDAN = "eigen", "jordan"
EIGEN_NORM = "eigen_norm"  # the name of the extensions' normalisation average (flycas.periodic.variational)
INPUT_NAMES = ("u", "p", "target", "ref", "qref", "T_scale", "tangent", "predictor", "mesh")


def per_interval_params(pfix, Gm, free_idx, zscale, row0: int, N: int):
    """The parameter matrix (n_p, N) of the bordered-sparse form: ``pfix`` in every column, the free entries
    ``free_idx`` from the intervals' copies of the free parameters, rows ``row0 + k`` of ``Gm`` times ``zscale[k]``."""
    P = ca.repmat(pfix, 1, N)
    if not len(free_idx):
        return P
    rows = [P[i, :] for i in range(pfix.numel())]
    for k, i in enumerate(free_idx):
        rows[i] = Gm[row0 + k, :] * zscale[k]
    return ca.vertcat(*rows)


@functools.lru_cache(maxsize=64)
def _structural_discretisation(ode, transcription, backend: str):
    return transcription.discretise(ode, backend)


@functools.lru_cache(maxsize=256)
def discretisation(ode, transcription, backend: str = "vm"):
    """The transcription's :class:`~flycas.periodic.transcription.Discretisation` of ``ode`` at the transcription's
    mesh (uniform if it has none): a view of the Functions built once per (ODE digest, structure, backend)."""
    disc = _structural_discretisation(ode, transcription.structural(), backend)
    return disc if transcription.mesh is None else disc.with_mesh(transcription.mesh)


@dataclass(frozen=True)
class SystemInputs:
    """The inputs of a :class:`PeriodicSystem` besides the unknowns (empty arrays where the system has none).

    p : (n_p,) the full parameter vector of the system's ODE (free entries are overwritten by their unknowns)
    target : targets of the conditions;  ref : the phase reference;  qref : the eigen extension's gauge reference
    T_scale : the period scale (an autonomous orbit's unknown is T / T_scale; 1 for a forced one)
    tangent, predictor : the hyperplane row's bordering vector W t and point y_pred (arclength systems)
    mesh : (N + 1,) the interval boundaries
    """

    p: np.ndarray
    target: np.ndarray
    ref: np.ndarray
    qref: np.ndarray
    T_scale: float
    tangent: np.ndarray
    predictor: np.ndarray
    mesh: np.ndarray

    def args(self) -> tuple:
        """The inputs in the order of ``PeriodicSystem.F`` (after u)."""
        return (self.p, self.target, self.ref, self.qref, float(self.T_scale), self.tangent, self.predictor,
                self.mesh)

    def replace(self, **kw) -> "SystemInputs":
        d = dict(p=self.p, target=self.target, ref=self.ref, qref=self.qref, T_scale=self.T_scale,
                 tangent=self.tangent, predictor=self.predictor, mesh=self.mesh)
        d.update(kw)
        return SystemInputs(**d)

    def to_dict(self) -> dict:
        return {k: (float(v) if k == "T_scale" else np.asarray(v, dtype=float).tolist())
                for k, v in self.__dict__.items()}

    @staticmethod
    def from_dict(d) -> "SystemInputs":
        return SystemInputs(**{k: (float(v) if k == "T_scale" else np.asarray(v, dtype=float))
                               for k, v in d.items()})


class PeriodicSystem:
    """The square system (module docstring) of one structure; build it with :func:`periodic_system`.

    Attributes
    ----------
    disc : the structural Discretisation (its mesh is not used: the mesh is an input);  ode : its ODE
    n_x : orbit states (the first n_x states of ``ode``; ``ode.ns`` unless extended)
    free_idx : indices of the free parameters in ``ode``'s parameter vector;  zscale : their scales
    cond_names : condition names (averages of ``ode`` or 'period'), with targets as an input
    phase : IntegralPhase, PoincarePhase or None (forced);  extension : None, 'eigen' or 'jordan'
    arclength : whether the last equation is the hyperplane row <tangent, y - predictor> = 0
    ng, ni : global unknowns (T of an autonomous orbit, then z) and integral conditions per interval
    nu : unknowns;  ny : unknowns of the y-space (w and one copy of the globals);  n_points : points in w
    n_ref, n_qref, n_tan : lengths of the ref, qref and tangent/predictor inputs
    F : casadi.Function (u, p, target, ref, qref, T_scale, tangent, predictor, mesh) -> residual (nu)
    FJ : the same inputs and a parameter direction e -> (F, [dF/du, dF/ds], q): the residual, its sparse Jacobian
        with one extra column, the derivative along p + s e at s = 0, and the period means q of the ODE's averages
        (by the chain rule for multiple shooting, else CasADi's AD; ``FJ_ad`` is always the latter)
    u_sym, G_sym, param_syms : the symbols and the residual expression (for NLPs built on top)
    arclength_row : the index of the hyperplane row (None without one): solving J v = e_row gives Keller's
        bordered tangent with <t_old, v>_W = 1
    weights : (ny,) the arclength metric W: 1 / n_points for every entry of w (an orbit's mean square in scaled
        states weighs like one parameter), 1 for the scaled period and each scaled parameter (AUTO's and COCO's L2
        norm of the orbit beside the parameters)
    digest : the system's content identity (str)
    """

    def __init__(self, disc, free_idx: tuple[int, ...], cond_names: tuple[str, ...], phase,
                 extension: str | None = None, n_x: int | None = None, arclength: bool = False):
        self.disc = disc
        ode = disc.ode
        self.ode = ode
        self.n_x = int(ode.ns if n_x is None else n_x)
        self.free_idx = tuple(int(i) for i in free_idx)
        self.zscale = np.array([ode.param_scale[i] for i in self.free_idx], dtype=float)
        self.cond_names = tuple(cond_names)
        self.autonomous = ode.autonomous_kind
        self.phase = phase if self.autonomous else None
        self.extension = extension
        self.arclength = bool(arclength)
        N, nw, ns = disc.N, disc.nw, disc.ns
        if nw % N or nw % ns:
            raise AssertionError("the transcription's unknowns are not N blocks of whole state vectors")
        self.N, self.nw, self.nz = N, nw, len(self.free_idx)
        self.nT = 1 if self.autonomous else 0
        self.ng = self.nT + self.nz
        self.ny = nw + self.ng
        self.n_points = nw // ns
        names = ["phase"] if isinstance(self.phase, IntegralPhase) else []
        names += [c for c in self.cond_names if c != PERIOD]
        if extension == EIGEN:
            names += [EIGEN_NORM, "gauge"]
        elif extension == JORDAN:
            names += [EIGEN_NORM, "ortho"]
        if self.arclength:
            names += ["arclength"]
        self.integral_names = tuple(names)
        self.ni = len(names)
        self.nu = nw + (self.ng + self.ni) * N
        K = len(disc.phase_tau)
        self.K = K
        nx = self.n_x
        self.n_ref = (2 * nx * K + 1 if isinstance(self.phase, IntegralPhase) else
                      2 * nx if isinstance(self.phase, PoincarePhase) else 0)
        self.n_qref = 2 * nx * K if extension == EIGEN else 0
        self.n_tan = self.ny if self.arclength else 0
        syms = [ca.MX.sym("u", self.nu), ca.MX.sym("p", ode.n_p), ca.MX.sym("target", len(self.cond_names)),
                ca.MX.sym("ref", self.n_ref), ca.MX.sym("qref", self.n_qref), ca.MX.sym("T_scale"),
                ca.MX.sym("tangent", self.n_tan), ca.MX.sym("predictor", self.n_tan), ca.MX.sym("mesh", N + 1)]
        self._inputs = tuple(syms)
        u, pfix, target, ref, qref, Tscale, tan, pred, mesh = syms
        w, Gm, _ = self._split_sym(u)
        P, Tr = self._interval_params(pfix, Gm, Tscale)
        r, parts = disc.residual_parts_m(w, P, Tr, mesh)  # one evaluation of the intervals for both
        G, self._means = self._equations(syms, P, Tr, r, parts)
        if G.numel() != self.nu:
            raise AssertionError(f"the system is not square: {G.numel()} equations, {self.nu} unknowns")
        self.u_sym, self.G_sym = u, G
        self.param_syms = tuple(syms[1:])
        self.arclength_row = self.nu - 1 if self.arclength else None
        self.F = ca.Function("F", list(syms), [G], list(INPUT_NAMES), ["F"])
        self._contrib_fn = (ca.Function("contributions", list(syms), [self._contributions(syms, P, Tr, parts)],
                                        list(INPUT_NAMES), ["c"]) if self.ni else None)
        self.y_index = np.r_[np.arange(nw), nw + np.arange(self.ng)]
        self.weights = np.r_[np.full(nw, 1.0 / self.n_points), np.ones(self.ng)]
        self._FJ = None
        self._compiled: dict[str, ca.Function] = {}
        self._fj_to_newton = None

    # --- identity ----------------------------------------------------------------------------------------------
    @functools.cached_property
    def digest(self) -> str:
        """SHA-256 of what defines the system: the ODE's digest, the transcription's structure, the backend and the
        structure of the equations."""
        h = hashlib.sha256()
        for part in (self.ode.digest, repr(self.disc.transcription.structural().key), self.disc.backend,
                     repr(self.free_idx), repr(self.cond_names), repr(None if self.phase is None else self.phase.key),
                     repr(self.extension), repr(self.n_x), repr(self.arclength)):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()

    # --- symbolic parts ----------------------------------------------------------------------------------------
    def _split_sym(self, u):
        """(w, Gm, Im) of the symbolic unknowns: Gm column k interval k's copy of the globals, Im column k the
        running sums up to interval k."""
        nw, N = self.nw, self.N
        return (u[:nw], ca.reshape(u[nw:nw + self.ng * N], self.ng, N),
                ca.reshape(u[nw + self.ng * N:], self.ni, N))

    def _interval_params(self, pfix, Gm, Tscale, intervals: int | None = None):
        """(P, Tr): every interval's parameter vector (n_p, N) and period (1, N) (``intervals`` columns of Gm)."""
        N, ode = intervals or self.N, self.ode
        if self.ng:
            P = per_interval_params(pfix, Gm, self.free_idx, self.zscale, self.nT, N)
            return P, (Gm[0, :] * Tscale if self.autonomous else ode.period_function.map(N)(P))
        # a forced orbit with nothing free: no globals, no integrals of its own
        return ca.repmat(pfix, 1, N), ca.repmat(ode.period_function(pfix), 1, N)

    def _twist(self, w, theta):
        """The eigen extension's boundary condition v(T) = e^{i theta} v(0) instead of v(T) = v(0): the
        transcription's last ns residuals are (x_end - x(0)) / scale, and this adds (v(0) - R(theta) v(0)) / scale
        to the eigenfunction's rows (R the rotation of (v_r, v_i) by theta)."""
        nx, ns = self.n_x, self.disc.ns
        sc = self.ode.state_scale
        vr = w[nx:2 * nx] * ca.DM(sc[nx:2 * nx])
        vi = w[2 * nx:3 * nx] * ca.DM(sc[2 * nx:3 * nx])
        c, s = ca.cos(theta), ca.sin(theta)
        return ca.vertcat(ca.MX.zeros(nx), (vr - (c * vr - s * vi)) / ca.DM(sc[nx:2 * nx]),
                          (vi - (s * vr + c * vi)) / ca.DM(sc[2 * nx:3 * nx]), ca.MX.zeros(ns - 3 * nx))

    def _equations(self, syms, P, Tr, r, parts):
        """(G, means): the equations (module docstring) from the transcription's residual r and the intervals'
        shares of the averages ``parts``; the period means (nq)."""
        u, pfix, target, ref, qref, Tscale, tan, pred, mesh = syms
        N, ns = self.N, self.disc.ns
        w, Gm, Im = self._split_sym(u)
        if self.extension == EIGEN:
            r = ca.vertcat(r[:-ns], r[-ns:] + self._twist(w, P[self.ode.n_p - 1, N - 1]))
        eqs = [r] + ([ca.reshape(Gm[:, 1:] - Gm[:, :-1], -1, 1)] if self.ng else [])
        means = ca.sum2(parts) if self.ode.nq else ca.MX.zeros(0, 1)
        if self.ni:
            contrib = self._contributions(syms, P, Tr, parts)  # ni x N
            eqs.append(ca.reshape(Im - ca.horzcat(ca.MX.zeros(self.ni, 1), Im[:, :-1]) - contrib, -1, 1))
        last = {name: Im[k, N - 1] for k, name in enumerate(self.integral_names)}
        if isinstance(self.phase, PoincarePhase):
            eqs.append(self._poincare_expr(w, ref))
        for k, name in enumerate(self.cond_names):
            eqs.append((Tr[N - 1] if name == PERIOD else last[name]) - target[k])
        if self.extension == EIGEN:
            eqs += [last[EIGEN_NORM] - 1.0, last["gauge"]]
        elif self.extension == JORDAN:
            eqs += [last[EIGEN_NORM] - 1.0, last["ortho"]]
        if isinstance(self.phase, IntegralPhase):
            eqs.append(last["phase"])
        if self.arclength:
            eqs.append(last["arclength"])
        return ca.vertcat(*eqs), means

    def _per_interval(self, pts):
        """Sum the quadrature points' values (1 x K) interval by interval (1 x N)."""
        return ca.sum1(ca.reshape(pts, self.disc.phase_per_interval, self.N))

    def _contributions(self, syms, P, Tr, parts):
        """(ni, N): each interval's share of every integral condition (``parts``: the average parts)."""
        u, pfix, target, ref, qref, Tscale, tan, pred, mesh = syms
        disc, nx, K, N = self.disc, self.n_x, self.K, self.N
        w, Gm, _ = self._split_sym(u)
        sc = ca.DM(self.ode.state_scale[:nx])
        wts = disc.phase_weights_sym(mesh)
        X = disc.phase_points(w) if (isinstance(self.phase, IntegralPhase) or self.extension) else None
        if isinstance(self.phase, IntegralPhase):
            Xr = ca.reshape(ref[: nx * K], nx, K)
            Dr = ca.reshape(ref[nx * K:2 * nx * K], nx, K)
            den = ref[2 * nx * K]  # the reference derivative's L2 norm (scaled states), so that the row is O(1)
        out = []
        for name in self.integral_names:
            if name == "phase":
                out.append(self._per_interval(wts * ca.sum1(((X[:nx, :] - Xr) / sc) * (Dr / sc)) / den))
            elif name == "gauge":
                qr, qi = X[nx:2 * nx, :] / sc, X[2 * nx:3 * nx, :] / sc
                Qr, Qi = ca.reshape(qref[: nx * K], nx, K), ca.reshape(qref[nx * K:], nx, K)
                out.append(self._per_interval(wts * ca.sum1(Qr * qi - Qi * qr)))
            elif name == "ortho":
                q = X[nx:2 * nx, :] / sc
                out.append(self._per_interval(wts * ca.sum1(q * (Dr / sc)) / den))
            elif name == "arclength":
                b = self.nw // N
                blocks = ca.sum1(ca.reshape(tan[:self.nw] * (w - pred[:self.nw]), b, N))
                glob = ca.dot(tan[self.nw:], Gm[:, 0] - pred[self.nw:]) if self.ng else 0
                out.append(blocks + ca.horzcat(glob, ca.MX.zeros(1, N - 1)))
            else:
                out.append(parts[self.ode.average_names.index(name), :])
        return ca.vertcat(*out)

    def _poincare_expr(self, w, ref):
        nx = self.n_x
        sc = ca.DM(self.ode.state_scale[:nx])
        xr, fr = ref[:nx], ref[nx:]
        x0 = w[:nx] * sc
        return ca.dot((x0 - xr) / sc, fr / sc) / ca.norm_2(fr / sc)

    # --- Jacobians ---------------------------------------------------------------------------------------------
    @property
    def FJ(self) -> ca.Function:
        """(u, p, target, ref, qref, T_scale, tangent, predictor, mesh, e) -> (F, J_aug, q): see the class
        docstring.  By the chain rule through the intervals' forward sensitivities where the transcription
        provides them (``_chain_rule``), else by CasADi's AD (:attr:`FJ_ad`)."""
        if self._FJ is None:
            chain = self._chain_rule(with_direction=True)
            if chain is None:
                self._FJ = self.FJ_ad
            else:
                ins, G, J, q = chain
                self._FJ = ca.Function("FJ", ins, [G, J, q], list(INPUT_NAMES) + ["e"], ["F", "J", "q"])
        return self._FJ

    @functools.cached_property
    def FJ_ad(self) -> ca.Function:
        """:attr:`FJ` by CasADi's AD through the whole residual (forward mode with a colouring of the block-banded
        Jacobian) -- the reference the chain rule is tested against."""
        p = self._inputs[1]
        e, s = ca.MX.sym("e", self.ode.n_p), ca.MX.sym("s")
        G, q = ca.substitute([self.G_sym, self._means], [p], [p + s * e])
        J = ca.jacobian(G, ca.vertcat(self.u_sym, s))
        G0, J0, q0 = ca.substitute([G, J, q], [s], [ca.MX(0)])
        return ca.Function("FJ_ad", list(self._inputs) + [e], [G0, J0, q0], list(INPUT_NAMES) + ["e"],
                           ["F", "J", "q"])

    def _chain_rule(self, with_direction: bool):
        """(inputs, F, J, q) with J = dF/du (and, ``with_direction``, the column dF/ds along p + s e) by the chain
        rule through the intervals, or None if the transcription has no ``chain_blocks``.

        F = H(u, s, Y(u, s)), with Y = (R, E, Q) the N intervals' local equations, ends and integrals; H (the
        continuity, copy, integral and condition equations given the intervals' outputs) is cheap and differentiated
        by CasADi, and dY/d(u, s) is block-sparse: interval k depends on its own block of unknowns W_k, its copy g_k
        of the globals and s only, and ``chain_blocks`` gives those columns in one evaluation (multiple shooting:
        the RK4 steps' forward sensitivities, one right-hand-side Jacobian per stage for all directions;
        collocation: AD of one interval).  dF/d(u, s) = H_(u,s) + H_Y dY/d(u, s)."""
        disc = self.disc
        if not hasattr(disc, "chain_blocks"):
            return None
        ode, N, ns, ng, nw, nu = self.ode, self.N, disc.ns, self.ng, self.nw, self.nu
        syms = list(self._inputs)
        u, pfix, target, ref, qref, Tscale, tan, pred, mesh = syms
        s = ca.MX.sym("s")
        e_in = [ca.MX.sym("e", ode.n_p)] if with_direction else []
        pf = pfix + s * e_in[0] if with_direction else pfix
        w, Gm, _ = self._split_sym(u)
        P, Tr = self._interval_params(pf, Gm, Tscale)  # in H, which is differentiated in s by CasADi
        P0, Tr0 = self._interval_params(pfix, Gm, Tscale) if with_direction else (P, Tr)  # at s = 0, for the intervals
        # the directions in (p, T) of one interval at s = 0: d(p_k, T_k)/d(g_k, s)
        g1 = ca.MX.sym("g", ng)
        dirs = ca.vertcat(g1, s) if with_direction else g1
        nd = dirs.numel()
        if nd:
            D1 = ca.Function("directions", [g1, pfix, s, *e_in, Tscale],
                             [ca.densify(ca.jacobian(ca.vertcat(*self._interval_params(pf, g1, Tscale, 1)), dirs))])
            D = D1.map(N)(Gm, pfix, 0, *e_in, Tscale)
        else:
            D = ca.MX(ode.n_p + 1, 0)
        W0, tau0, dtau = disc.interval_starts(w, mesh)
        blocks = disc.chain_blocks(nd).map(N)(W0, tau0, dtau, P0, Tr0, D)  # R, E, Q, R_w, R_d, E_w, E_d, Q_w, Q_d
        # H and its Jacobian with the intervals' outputs as symbols, a Function called once on them (substituting
        # them into the expressions instead would copy the intervals' call)
        Y = [ca.MX.sym(n, v.sparsity()) for n, v in zip(("R", "E", "Q", "Rw", "Rd", "Ew", "Ed", "Qw", "Qd"), blocks)]
        R, E, Q, Rw, Rd, Ew, Ed, Qw, Qd = Y
        sy = [u, pf, target, ref, qref, Tscale, tan, pred, mesh]
        G_H, q_H = self._equations(sy, P, Tr, *disc.residual_from_outputs(w, R, E, Q, Tr))
        ncol = nu + (1 if with_direction else 0)
        J = ca.jacobian(G_H, ca.vertcat(u, s) if with_direction else u)
        b = nw // N
        scale_row = ca.repmat(ca.DM(np.tile(ode.state_scale, b // ns)).T, 1, N)  # dW_k/dw_k = diag(scale)
        for Yk, dY_dw, dY_dd in ((R, Rw, Rd), (E, Ew, Ed), (Q, Qw, Qd)):
            ny = Yk.size1()
            if ny:
                sp, columns = _interval_block_sparsity(N, b, ng, ny, nw, ncol, with_direction)
                nz = ca.vertcat(ca.vec(dY_dw * ca.repmat(scale_row, ny, 1)), *(ca.vec(dY_dd[:, c]) for c in columns))
                J = J + ca.mtimes(ca.jacobian(G_H, ca.vec(Yk)), ca.MX(sp, nz))
        G_H, J, q_H = ca.substitute([G_H, J, q_H], [s], [ca.MX(0)])
        ins = syms + e_in
        G0, J0, q0 = ca.Function("chain_rule", ins + Y, [G_H, J, q_H])(*ins, *blocks)
        return ins, G0, J0, q0

    @functools.cached_property
    def _newton_jacobian_graph(self) -> ca.Function:
        """(inputs) -> (dF/du, F), the ``jacobian_function`` of CasADi's Newton rootfinder, before compilation."""
        chain = self._chain_rule(with_direction=False)
        if chain is None:
            ins, G, J = list(self._inputs), self.G_sym, ca.jacobian(self.G_sym, self.u_sym)
        else:
            ins, G, J, _ = chain
        return ca.Function("newton_jac", ins, [J, G], list(INPUT_NAMES), ["jac", "F"])

    @property
    def jacobian_sparsity(self) -> ca.Sparsity:
        """The sparsity of dF/du (:meth:`newton_jacobian`'s first output)."""
        return self._newton_jacobian_graph.sparsity_out(0)

    # --- numeric Functions (compiled with the 'c' backend) -------------------------------------------------------
    def compiled(self, fn: ca.Function) -> ca.Function:
        """``fn`` (an MX Function built on this system's discretisation) compiled to C and linked against the
        right-hand side's library when the backend is 'c' (waiting for the compiler) or 'auto' (from the cache, else
        ``fn`` on the VM while the library is compiled in the background: :mod:`flycas.backend`); else ``fn``
        itself."""
        f = self.disc.f
        if self.disc.backend in ("c", "auto") and f.class_name() == "External":  # [backend policy hook 2 of 2]
            from ..backend import compile_function, library_of

            lib = library_of(f)
            if lib is not None:
                return compile_function(fn, with_jacobian=False, link=(lib,), wait=self.disc.backend == "c")
        return fn

    def _numeric(self, name: str, build) -> ca.Function:
        if name not in self._compiled:
            self._compiled[name] = self.compiled(build())
        return self._compiled[name]

    def residual_fn(self) -> ca.Function:
        """F for numeric evaluation (compiled like :meth:`compiled`)."""
        return self._numeric("F", lambda: self.F)

    def newton_jacobian(self) -> ca.Function:
        """(inputs) -> (dF/du, F): the ``jacobian_function`` of CasADi's Newton rootfinder."""
        return self._numeric("newton_jac", lambda: self._newton_jacobian_graph)

    def jacobian_at_solution(self) -> ca.Function:
        """``FJ`` for numeric evaluation at a solution (:mod:`flycas.periodic.session`)."""
        return self._numeric("FJ", lambda: self.FJ)

    def sensitivities_fn(self) -> ca.Function:
        """The discretisation's interval Jacobians with the period means, (w, p, T, mesh) -> (J, q) (the error
        estimate evaluates them on a refined mesh)."""
        return self._numeric("sensitivities", lambda: self.disc.interval_jacobians_averages_m)

    def given_jacobian_fns(self) -> tuple[ca.Function, ca.Function]:
        """(residual, jacobian_function) of a rootfinder that iterates with a *given* matrix in place of dF/du: both
        take the matrix's nonzeros (in :attr:`jacobian_sparsity`) as a last input ``J_nz``; the residual is the exact
        F.  With the previous solution's Jacobian this is a chord (modified Newton) iteration: the root is the same
        to the tolerance, the rate of convergence linear instead of quadratic, and no Jacobian is evaluated."""
        if "given" not in self._compiled:
            sp = self.jacobian_sparsity
            syms = list(self._inputs)
            jnz = ca.MX.sym("J_nz", sp.nnz())
            Fu = self.residual_fn()(*syms)
            ins, names = syms + [jnz], list(INPUT_NAMES) + ["J_nz"]
            self._compiled["given"] = (ca.Function("F_given_jac", ins, [Fu], names, ["F"]),
                                       ca.Function("given_jac", ins, [ca.MX(sp, jnz), Fu], names, ["jac", "F"]))
        return self._compiled["given"]

    def jacobian_nz_from_fj(self, fj_nonzeros) -> np.ndarray:
        """dF/du's nonzeros in :attr:`jacobian_sparsity` from the nonzeros of FJ's Jacobian output (whose first nu
        columns are dF/du, possibly with another structure; entries FJ does not have are zero)."""
        if self._fj_to_newton is None:
            def entries(sp, ncol):
                colind, row = sp.get_ccs()
                cols = np.repeat(np.arange(sp.size2()), np.diff(colind))
                keep = cols < ncol
                return {(int(r), int(c)): k for k, (r, c) in enumerate(zip(np.asarray(row)[keep], cols[keep]))}
            fj = entries(self.FJ.sparsity_out(1), self.nu)
            newton = entries(self.jacobian_sparsity, self.nu)
            index = np.full(len(newton), -1)
            for rc, k in newton.items():
                index[k] = fj.get(rc, -1)
            self._fj_to_newton = index
        v = np.append(np.asarray(fj_nonzeros, dtype=float).ravel(), 0.0)  # index -1: the appended zero
        return v[self._fj_to_newton]

    # --- numeric helpers -------------------------------------------------------------------------------------
    def split(self, u):
        """(w, T / T_scale or None, free parameter values in physical units) from the unknowns (interval 0's copy
        of the globals)."""
        y = self.y_of(u)
        g = y[self.nw:]
        return y[: self.nw], (g[0] if self.autonomous else None), g[self.nT:] * self.zscale

    def y_of(self, u) -> np.ndarray:
        """y = (w, interval 0's globals) of a full unknown vector."""
        return np.asarray(u, dtype=float).ravel()[self.y_index]

    def unknowns(self, w, T_scaled, z, inputs: SystemInputs) -> np.ndarray:
        """The full unknown vector from w, the scaled period (autonomous), the free parameter values (physical
        units) and the other inputs: globals copied to every interval, running sums consistent with them."""
        g = np.r_[[T_scaled] if self.autonomous else [], np.asarray(z, dtype=float) / self.zscale]
        u = np.r_[np.asarray(w, dtype=float), np.tile(g, self.N), np.zeros(self.ni * self.N)]
        if self.ni:
            C = np.asarray(self._contrib_fn(u, *inputs.args()))
            u[self.nw + self.ng * self.N:] = np.cumsum(C, axis=1).ravel(order="F")
        return u

    def from_y(self, y, inputs: SystemInputs) -> np.ndarray:
        """The full unknown vector of a y-space point (w, scaled globals)."""
        y = np.asarray(y, dtype=float)
        g = y[self.nw:]
        return self.unknowns(y[: self.nw], g[0] if self.autonomous else None, g[self.nT:] * self.zscale, inputs)

    def states(self, w) -> np.ndarray:
        """The (scaled) states at the transcription's points, shape (points, ns)."""
        return np.asarray(w, dtype=float).reshape(self.n_points, self.disc.ns)

    def orbit_w(self, w) -> np.ndarray:
        """The orbit's own unknowns (the first n_x states at every point), for an extended ODE."""
        return self.states(w)[:, : self.n_x].ravel() if self.n_x < self.disc.ns else np.asarray(w, dtype=float)

    def phase_reference(self, w, p_base, T, mesh, base_disc=None) -> np.ndarray:
        """The phase reference input for the orbit part of ``w`` at the parameters ``p_base`` of the orbit's ODE:
        [X, T f(X), norm] at the phase points (integral phase), [x(0), T f(x(0))] (Poincare), empty (forced).
        ``base_disc``: the discretisation of the ODE that was extended (same transcription), default this one."""
        if self.phase is None:
            return np.zeros(0)
        bd = (self.disc if base_disc is None else base_disc).with_mesh(mesh)
        wo = self.orbit_w(w)
        if isinstance(self.phase, IntegralPhase):
            X = np.asarray(bd.phase_points(wo))
            K = X.shape[1]
            D = np.asarray(bd.f.map(K)(X, ca.DM(bd.phase_tau).T, np.tile(np.reshape(p_base, (-1, 1)), (1, K)),
                                       np.full((1, K), float(T)))[0])
            sc = bd.ode.state_scale.reshape(-1, 1)
            den = float(np.sqrt(np.sum(bd.phase_weights * np.sum((D / sc) ** 2, axis=0))))
            return np.concatenate([X.ravel(order="F"), D.ravel(order="F"), [den if den > 0 else 1.0]])
        x0 = bd.initial_state(wo)
        f0 = np.asarray(bd.f(x0, 0.0, p_base, T)[0]).ravel()
        return np.concatenate([x0, f0])

    def eigen_reference(self, w) -> np.ndarray:
        """The gauge reference [q_r, q_i] (scaled states at the phase points) of the eigen extension."""
        if self.extension != EIGEN:
            return np.zeros(0)
        nx = self.n_x
        X = np.asarray(self.disc.phase_points(w)) / self.ode.state_scale.reshape(-1, 1)
        return np.concatenate([X[nx:2 * nx].ravel(order="F"), X[2 * nx:3 * nx].ravel(order="F")])

    def inputs(self, p, target=(), ref=(), qref=(), T_scale: float = 1.0, tangent=(), predictor=(),
               mesh=None) -> SystemInputs:
        """A :class:`SystemInputs` with the sizes checked (mesh: uniform for None)."""
        from .transcription import uniform_mesh

        arr = lambda v: np.asarray(v, dtype=float).ravel()  # noqa: E731
        out = SystemInputs(arr(p), arr(target), arr(ref), arr(qref), float(T_scale), arr(tangent), arr(predictor),
                           uniform_mesh(self.N) if mesh is None else arr(mesh))
        sizes = (self.ode.n_p, len(self.cond_names), self.n_ref, self.n_qref, None, self.n_tan, self.n_tan, self.N + 1)
        for name, v, n in zip(("p", "target", "ref", "qref", "T_scale", "tangent", "predictor", "mesh"),
                              out.args(), sizes):
            if n is not None and np.size(v) != n:
                raise AssertionError(f"system input {name}: {np.size(v)} values for {n}")
        return out


def _interval_block_sparsity(N: int, ns: int, ng: int, ny: int, nw: int, ncol: int, with_direction: bool):
    """(sparsity, columns) of dY/d(u, s) for ny outputs per interval (rows k ny ... k ny + ny - 1 of interval k):
    dense blocks in the columns of w_k (k ns ..., ``ns`` the size of an interval's block of w), of g_k
    (nw + k ng ...) and of s (the last), in CCS order; and the column index lists into the direction outputs
    (ny, N nd) for the g blocks and for s -- their values in the same order are the nonzeros after the w blocks'
    (vec of dY/dW times the state scale)."""
    nd = ng + (1 if with_direction else 0)
    k = np.arange(N)
    # w blocks: column k ns + i holds rows k ny ... k ny + ny - 1
    rows_w = (k[:, None, None] * ny + np.arange(ny)[None, None, :]).repeat(ns, axis=1).ravel()
    cols_w = (k[:, None, None] * ns + np.arange(ns)[None, :, None]).repeat(ny, axis=2).ravel()
    rows_g = (k[:, None, None] * ny + np.arange(ny)[None, None, :]).repeat(ng, axis=1).ravel()
    cols_g = (nw + k[:, None, None] * ng + np.arange(ng)[None, :, None]).repeat(ny, axis=2).ravel()
    rows, cols = [rows_w, rows_g], [cols_w, cols_g]
    g_cols = [int(kk * nd + j) for kk in range(N) for j in range(ng)]
    columns = [g_cols] if ng else []
    if with_direction:
        rows.append(np.arange(N * ny))
        cols.append(np.full(N * ny, ncol - 1))
        columns.append([int(kk * nd + ng) for kk in range(N)])
    rows, cols = np.concatenate(rows).tolist(), np.concatenate(cols).tolist()
    sp = ca.Sparsity.triplet(N * ny, ncol, rows, cols)
    r, c = sp.get_triplet()
    if list(r) != rows or list(c) != cols:  # the nonzeros are assembled in this order
        raise AssertionError("interval block sparsity: triplets not in CCS order")
    return sp, columns


@functools.lru_cache(maxsize=64)
def _system(ode, structural_tr, backend, free_idx, cond_names, phase, extension, n_x, arclength) -> PeriodicSystem:
    return PeriodicSystem(_structural_discretisation(ode, structural_tr, backend), free_idx, cond_names, phase,
                          extension, n_x, arclength)


def periodic_system(ode, transcription, backend: str, free_idx: tuple[int, ...], cond_names: tuple[str, ...],
                    phase, extension: str | None = None, n_x: int | None = None,
                    arclength: bool = False) -> PeriodicSystem:
    """The cached :class:`PeriodicSystem` of this structure (keyed by the ODE's content digest and the
    transcription's structure: the mesh is an input, not part of the system)."""
    if not ode.autonomous_kind:
        phase = None
    return _system(ode, transcription.structural(), backend, tuple(free_idx), tuple(cond_names), phase, extension,
                   None if n_x is None or n_x == ode.ns else int(n_x), bool(arclength))
