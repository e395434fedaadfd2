"""The square system of a periodic BVP in bordered-sparse form (:class:`PeriodicSystem`).

Equations, mathematically::

    r(w, p, T) = 0                     the transcription (ODE + periodicity), nw equations
    phase(w; ref) = 0                  autonomous only (:mod:`flycas.periodic.conditions`)
    c_i(w, p, T) = target_i            one extra condition per free parameter (an average, or the period)

with unknowns w, the period T of an autonomous orbit and the free parameters z.  Written like this, T and z are
dense columns of the Jacobian (every interval depends on them) and the phase and average conditions are dense
rows (sums over all intervals); CasADi's Jacobian colouring is unidirectional, so one dense row *and* one dense
column cost one directional derivative per unknown -- for Van der Pol on 80 x 4 collocation a 200 times more
expensive Jacobian than the residual.  The system is therefore assembled in the equivalent *bordered-sparse* form
(as AUTO's and COCO's linear algebra does by hand):

* every interval k has its own copy g_k of the global unknowns g = (T / T_scale, z), with copy equations
  g_{k+1} - g_k = 0;
* every integral condition (the phase integral, each average) is a running sum I_k = I_{k-1} + Delta_k of its
  per-interval contributions Delta_k, with the condition imposed on the last one: I_{N-1} = target.

Both are linear and exact (the solution is the same), and every equation then involves only one interval and its
neighbour, so the Jacobian is block-banded and costs a few directional derivatives, independent of N.

For multiple shooting that Jacobian is not left to CasADi's forward mode through the
compiled right-hand side (which pays per colour -- 2 ns + 1 directions here -- for every RK4 stage): the intervals'
outputs Y_k depend only on their own start, their copy of the globals and the direction s, so dF/du = H_u + H_Y
dY/du with the cheap equations H differentiated by CasADi and the block-diagonal dY/du from
``interval_sensitivities`` (the RK4 steps differentiated by hand, one right-hand-side Jacobian per stage for all
directions) -- on the fly's default mesh in about half the time of CasADi's forward mode (``flycas bench``:
``warm_orbit_phases_s``), and equal to it to round-off (``tests/test_periodic.py``).

``F(u, p_fixed, targets, ref, T_scale)`` is one CasADi Function; targets, the phase reference and the period scale
are inputs, so one system (and one solver) serves every solve of a continuation or a sweep.  Systems are cached by
the ODE's content digest and the structure (transcription, backend, free parameters, condition names, phase
condition) -- never by a label.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .conditions import PERIOD, IntegralPhase, PoincarePhase

__all__ = ["PeriodicSystem", "periodic_system", "discretisation", "built_solver", "per_interval_params"]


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
def discretisation(ode, transcription, backend: str = "vm"):
    """The transcription's :class:`~flycas.periodic.transcription.Discretisation` of ``ode`` (built once, cached
    by the ODE's digest and the transcription's value)."""
    return transcription.discretise(ode, backend)


class PeriodicSystem:
    """The square system (module docstring) for one structure.

    Attributes
    ----------
    disc : the Discretisation;  ode : the ODE
    free_idx : indices of the free parameters;  zscale : their scales;  cond_names : condition names
    phase : IntegralPhase, PoincarePhase or None (forced)
    ng, ni : numbers of global unknowns (T of an autonomous orbit, then z) and integral conditions per interval
    nu : number of unknowns;  n_ref : length of the phase reference input
    F : casadi.Function (u, p_fixed, targets, ref, T_scale) -> residual (nu)
    FJ : casadi.Function (u, p_fixed, targets, ref, T_scale, e) -> (F, [dF/du, dF/ds], q), the residual, its
        sparse Jacobian (nu x (nu + 1)) with one extra column, the derivative along p_fixed + s e at s = 0 (a
        continuation direction), and the period means q of the ODE's averages; built on first use, once per system.
        With multiple shooting the Jacobian is assembled by the chain rule from the intervals' forward
        sensitivities (``_chain_rule``: every RK4 stage evaluates the right-hand side's Jacobian once), else
        by CasADi's AD; ``FJ_ad`` is always the latter (the tests compare the two)
    u_sym, G_sym, param_syms : the symbols and the residual expression (for NLPs built on top)
    """

    def __init__(self, disc, free_idx: tuple[int, ...], cond_names: tuple[str, ...], phase):
        self.disc = disc
        ode = disc.ode
        self.ode = ode
        self.free_idx = tuple(free_idx)
        self.zscale = np.array([ode.param_scale[i] for i in free_idx], dtype=float)
        self.cond_names = tuple(cond_names)
        self.autonomous = ode.autonomous_kind
        self.phase = phase if self.autonomous else None
        N, nw, nz, ns = disc.N, disc.nw, len(free_idx), disc.ns
        self.N, self.nw, self.nz = N, nw, nz
        self.nT = 1 if self.autonomous else 0
        self.ng = self.nT + nz
        # integral conditions: the phase integral, then the average conditions (the period condition is local)
        self.integral_names = ((("phase",) if isinstance(self.phase, IntegralPhase) else ())
                               + tuple(c for c in self.cond_names if c != PERIOD))
        self.ni = len(self.integral_names)
        self.nu = nw + (self.ng + self.ni) * N
        K = len(disc.phase_tau)
        if isinstance(self.phase, IntegralPhase):
            self.n_ref = 2 * ns * K + 1
        elif isinstance(self.phase, PoincarePhase):
            self.n_ref = 2 * ns
        else:
            self.n_ref = 0
        u = ca.MX.sym("u", self.nu)
        pfix = ca.MX.sym("p", ode.n_p)
        target = ca.MX.sym("target", len(self.cond_names))
        ref = ca.MX.sym("ref", self.n_ref)
        Tscale = ca.MX.sym("T_scale")
        w, Gm, _ = self._split_sym(u)
        P, Tr = self._interval_params(pfix, Gm, Tscale)
        r, parts = disc.residual_parts_n(w, P, Tr)  # one evaluation of the intervals for both
        G, self._means = self._equations(u, target, ref, P, Tr, r, parts)
        self.u_sym, self.G_sym = u, G
        self.param_syms = (pfix, target, ref, Tscale)
        self.F = ca.Function("F", [u, pfix, target, ref, Tscale], [G], ["u", "p", "target", "ref", "T_scale"],
                             ["F"])
        self._contrib_fn = (ca.Function("contributions", [u, pfix, ref, Tscale], [self._contributions(w, P, Tr, ref)])
                            if self.ni else None)
        self._FJ_inputs = (u, pfix, target, ref, Tscale)
        self._FJ = None
        self._newton_fns = [None, None, None]  # residual_fn, newton_jacobian, jacobian_at_solution
        self._given_jacobian_fns = None
        self._fj_to_newton = None
        self._sens_fn = None

    @property
    def FJ(self) -> ca.Function:
        """(u, p, target, ref, T_scale, e) -> (F, J_aug, q): see the class docstring.  By the chain rule through
        the intervals' forward sensitivities where the transcription provides them (``_chain_rule``), else by
        CasADi's AD (:attr:`FJ_ad`)."""
        if self._FJ is None:
            chain = self._chain_rule(with_direction=True)
            if chain is None:
                self._FJ = self.FJ_ad
            else:
                ins, G, J, q = chain
                self._FJ = ca.Function("FJ", ins, [G, J, q], ["u", "p", "target", "ref", "T_scale", "e"],
                                       ["F", "J", "q"])
        return self._FJ

    @property
    def FJ_ad(self) -> ca.Function:
        """:attr:`FJ` by CasADi's AD through the whole residual (forward mode with a colouring of the block-banded
        Jacobian) -- the reference the chain rule is tested against."""
        u, p, target, ref, Tscale = self._FJ_inputs
        e, s = ca.MX.sym("e", self.ode.n_p), ca.MX.sym("s")
        G, q = ca.substitute([self.G_sym, self._means], [p], [p + s * e])
        J = ca.jacobian(G, ca.vertcat(u, s))
        G0, J0, q0 = ca.substitute([G, J, q], [s], [ca.MX(0)])
        return ca.Function("FJ_ad", [u, p, target, ref, Tscale, e], [G0, J0, q0],
                           ["u", "p", "target", "ref", "T_scale", "e"], ["F", "J", "q"])

    def _chain_rule(self, with_direction: bool):
        """(inputs, F, J, q) with J = dF/du (and, ``with_direction``, the column dF/ds along p + s e) by the chain
        rule through the intervals, or None if the transcription has no ``interval_sensitivities``.

        F = H(u, s, Y(u, s)), with Y = (ends, dq) of the N intervals; H (the continuity, copy, integral and
        condition equations given the intervals' outputs) is cheap and differentiated by CasADi, and
        dY/d(u, s) is block-sparse: interval k depends on its own start w_k, its copy g_k of the globals and s
        only, and ``interval_sensitivities`` gives those ns + ng + 1 columns in one pass (forward sensitivities
        of the RK4 steps).  dF/d(u, s) = H_(u,s) + H_Y dY/d(u, s)."""
        disc = self.disc
        if not hasattr(disc, "interval_sensitivities"):
            return None
        ode, N, ns, nq, ng, nw, nu = self.ode, self.N, disc.ns, disc.nq, self.ng, self.nw, self.nu
        u, pfix, target, ref, Tscale = self._FJ_inputs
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
        X0, tau0, dtau = disc.interval_starts(w)
        sens = disc.interval_sensitivities(nd).map(N)(X0, tau0, dtau, P0, Tr0, D)  # ends, dq, Sx, Sd, Qx, Qd
        # H and its Jacobian with the intervals' outputs as symbols, a Function called once on them (substituting
        # them into the expressions instead would copy the intervals' call)
        Y = [ca.MX.sym(n, v.sparsity()) for n, v in zip(("E", "Q", "Sx", "Sd", "Qx", "Qd"), sens)]
        E, Q, Sx, Sd, Qx, Qd = Y
        G_H, q_H = self._equations(u, target, ref, P, Tr, *disc.residual_from_ends(w, E, Q, Tr))
        ncol = nu + (1 if with_direction else 0)
        J = ca.jacobian(G_H, ca.vertcat(u, s) if with_direction else u)
        scale_row = ca.repmat(ca.DM(ode.state_scale).T, 1, N)  # dx_k/dw_k = diag(scale)
        for Yk, dY_dx, dY_dd, ny in ((E, Sx, Sd, ns), (Q, Qx, Qd, nq)):
            if ny:
                sp, columns = _interval_block_sparsity(N, ns, ng, ny, nw, ncol, with_direction)
                nz = ca.vertcat(ca.vec(dY_dx * ca.repmat(scale_row, ny, 1)), *(ca.vec(dY_dd[:, c]) for c in columns))
                J = J + ca.mtimes(ca.jacobian(G_H, ca.vec(Yk)), ca.MX(sp, nz))
        G_H, J, q_H = ca.substitute([G_H, J, q_H], [s], [ca.MX(0)])
        ins = [u, pfix, target, ref, Tscale, *e_in]
        G0, J0, q0 = ca.Function("chain_rule", ins + Y, [G_H, J, q_H])(*ins, *sens)
        return ins, G0, J0, q0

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

    def sensitivities_fn(self) -> ca.Function:
        """The discretisation's interval Jacobians with the period means, (w, p, T) -> (J, q), compiled once per
        system with the 'c' backend (the error estimate evaluates them on a refined mesh)."""
        if self._sens_fn is None:
            self._sens_fn = self.compiled(self.disc.interval_jacobians_averages)
        return self._sens_fn

    def residual_fn(self) -> ca.Function:
        """F for numeric evaluation: with the 'c' backend compiled to C and linked against the right-hand side's
        library (the MX graph -- the RK4 steps -- then runs without the virtual machine's per-operation
        overhead); else ``F`` itself."""
        if self._newton_fns[0] is None:
            self._newton_fns[0] = self.compiled(self.F)
        return self._newton_fns[0]

    def newton_jacobian(self) -> ca.Function:
        """(u, p, target, ref, T_scale) -> (dF/du, F): the ``jacobian_function`` of CasADi's Newton rootfinder
        (:class:`~flycas.periodic.solvers.Newton`), compiled like :meth:`residual_fn`."""
        if self._newton_fns[1] is None:
            self._newton_fns[1] = self.compiled(self._newton_jacobian_graph)
        return self._newton_fns[1]

    @functools.cached_property
    def _newton_jacobian_graph(self) -> ca.Function:
        """:meth:`newton_jacobian` before compilation (its sparsity needs no compiler)."""
        chain = self._chain_rule(with_direction=False)
        if chain is None:
            ins, G, J = self._FJ_inputs, self.G_sym, ca.jacobian(self.G_sym, self.u_sym)
        else:
            ins, G, J, _ = chain
        return ca.Function("newton_jac", list(ins), [J, G], ["u", "p", "target", "ref", "T_scale"], ["jac", "F"])

    @property
    def jacobian_sparsity(self) -> ca.Sparsity:
        """The sparsity of dF/du (:meth:`newton_jacobian`'s first output)."""
        return self._newton_jacobian_graph.sparsity_out(0)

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

    def given_jacobian_fns(self) -> tuple[ca.Function, ca.Function]:
        """(residual, jacobian_function) of a rootfinder that iterates with a *given* matrix in place of dF/du:
        both take the matrix's nonzeros (in :attr:`jacobian_sparsity`) as a last input ``J_nz``; the residual is
        the exact F.  KINSOL's modified Newton keeps its Jacobian over several iterations anyway; with these it
        keeps the Jacobian of the previous solve of a continuation (:class:`~flycas.periodic.solvers.Newton`).
        The jacobian_function has the matrix as its only output (CasADi's rootfinder accepts that; with F as a
        second output, as CasADi's own has, each Jacobian request would evaluate the residual once more for
        nothing)."""
        if self._given_jacobian_fns is None:
            u, p, target, ref, Tscale = self._FJ_inputs
            sp = self.jacobian_sparsity
            jnz = ca.MX.sym("J_nz", sp.nnz())
            Fu = self.residual_fn()(u, p, target, ref, Tscale)
            ins, names = [u, p, target, ref, Tscale, jnz], ["u", "p", "target", "ref", "T_scale", "J_nz"]
            self._given_jacobian_fns = (ca.Function("F_given_jac", ins, [Fu], names, ["F"]),
                                        ca.Function("given_jac", ins, [ca.MX(sp, jnz)], names, ["jac"]))
        return self._given_jacobian_fns

    def jacobian_at_solution(self) -> ca.Function:
        """``FJ`` for numeric evaluation at a solution (:mod:`flycas.periodic.tangent`), compiled like
        :meth:`residual_fn`."""
        if self._newton_fns[2] is None:
            self._newton_fns[2] = self.compiled(self.FJ)
        return self._newton_fns[2]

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
        # a forced orbit with nothing free: no globals, no integrals
        return ca.repmat(pfix, 1, N), ca.repmat(ode.period_function(pfix), 1, N)

    def _equations(self, u, target, ref, P, Tr, r, parts):
        """(G, means): the square system's equations (module docstring) from the transcription's residual r and
        the intervals' shares of the averages ``parts``; the period means (nq)."""
        N = self.N
        w, Gm, Im = self._split_sym(u)
        eqs = [r] + ([ca.reshape(Gm[:, 1:] - Gm[:, :-1], -1, 1)] if self.ng else [])
        means = ca.sum2(parts) if self.ode.nq else ca.MX.zeros(0, 1)
        if self.ni:
            contrib = self._contributions(w, P, Tr, ref, parts)  # ni x N
            eqs.append(ca.reshape(Im - ca.horzcat(ca.MX.zeros(self.ni, 1), Im[:, :-1]) - contrib, -1, 1))
        if isinstance(self.phase, PoincarePhase):
            eqs.append(self._poincare_expr(w, ref))
        for k, name in enumerate(self.cond_names):
            if name == PERIOD:
                eqs.append(Tr[N - 1] - target[k])
            else:
                eqs.append(Im[self.integral_names.index(name), N - 1] - target[k])
        if isinstance(self.phase, IntegralPhase):
            eqs.append(Im[0, N - 1])
        return ca.vertcat(*eqs), means

    def _contributions(self, w, P, Tr, ref, parts=None):
        """(ni, N): each interval's share of every integral condition (``parts``: the average parts, if known)."""
        disc, ns, N = self.disc, self.disc.ns, self.N
        out = []
        for name in self.integral_names:
            if name == "phase":
                K = len(disc.phase_tau)
                m = disc.phase_per_interval
                sc = ca.DM(disc.ode.state_scale)
                Xr = ca.reshape(ref[: ns * K], ns, K)
                Dr = ca.reshape(ref[ns * K:2 * ns * K], ns, K)
                den = ref[2 * ns * K]  # the reference derivative's L2 norm (scaled states), so that this is O(1)
                X = disc.phase_points(w)
                wts = ca.DM(disc.phase_weights).T
                pts = wts * ca.sum1(((X - Xr) / sc) * (Dr / sc)) / den  # 1 x K
                out.append(ca.sum1(ca.reshape(pts, m, N)))
            else:
                if parts is None:
                    parts = disc.average_parts(w, P, Tr)
                out.append(parts[self.ode.average_names.index(name), :])
        return ca.vertcat(*out)

    def _poincare_expr(self, w, ref):
        ns = self.disc.ns
        sc = ca.DM(self.disc.ode.state_scale)
        xr, fr = ref[:ns], ref[ns:]
        x0 = w[:ns] * sc
        return ca.dot((x0 - xr) / sc, fr / sc) / ca.norm_2(fr / sc)

    # --- numeric helpers -------------------------------------------------------------------------------------
    def split(self, u):
        """(w, T / T_scale or None, free parameter values) from the unknowns (interval 0's copy of the globals)."""
        u = np.asarray(u, dtype=float).ravel()
        w = u[: self.nw]
        g = u[self.nw:self.nw + self.ng * self.N].reshape(self.N, self.ng)[0] if self.ng else np.zeros(0)
        T = g[0] if self.autonomous else None
        z = g[self.nT:] * self.zscale
        return w, T, z

    def unknowns(self, w, T_scaled, z, p_fixed, ref, Tscale) -> np.ndarray:
        """The full unknown vector from w, the scaled period (autonomous) and the free parameter values: globals
        copied to every interval, running sums consistent with them."""
        g = np.concatenate([[T_scaled] if self.autonomous else [], np.asarray(z, dtype=float) / self.zscale])
        G = np.tile(g, self.N)
        u = np.concatenate([np.asarray(w, dtype=float), G, np.zeros(self.ni * self.N)])
        if self.ni:
            C = np.asarray(self._contrib_fn(u, p_fixed, ref, Tscale))
            u[self.nw + self.ng * self.N:] = np.cumsum(C, axis=1).ravel(order="F")
        return u

    def reference(self, w, p, T) -> np.ndarray:
        """The phase reference input for the orbit (w, p, T) of this discretisation."""
        disc = self.disc
        if self.phase is None:
            return np.zeros(0)
        if isinstance(self.phase, IntegralPhase):
            X = np.asarray(disc.phase_points(w))
            K = X.shape[1]
            D = np.asarray(disc.f.map(K)(X, ca.DM(disc.phase_tau).T, np.tile(np.reshape(p, (-1, 1)), (1, K)),
                                         np.full((1, K), float(T)))[0])
            sc = disc.ode.state_scale.reshape(-1, 1)
            den = float(np.sqrt(np.sum(disc.phase_weights * np.sum((D / sc) ** 2, axis=0))))
            return np.concatenate([X.ravel(order="F"), D.ravel(order="F"), [den if den > 0 else 1.0]])
        x0 = disc.initial_state(w)
        f0 = np.asarray(disc.f(x0, 0.0, p, T)[0]).ravel()
        return np.concatenate([x0, f0])


def _interval_block_sparsity(N: int, ns: int, ng: int, ny: int, nw: int, ncol: int, with_direction: bool):
    """(sparsity, columns) of dY/d(u, s) for ny outputs per interval (rows k ny ... k ny + ny - 1 of interval k):
    dense blocks in the columns of w_k (k ns ...), of g_k (nw + k ng ...) and of s (the last), in CCS order; and
    the column index lists into the direction outputs (ny, N nd) for the g blocks and for s -- their values in the
    same order are the nonzeros after the w blocks' (vec of dY/dx times the state scale)."""
    nd = ng + (1 if with_direction else 0)
    rows, cols = [], []
    for k in range(N):
        for i in range(ns):
            rows.extend(range(k * ny, (k + 1) * ny))
            cols.extend([k * ns + i] * ny)
    g_cols = [k * nd + j for k in range(N) for j in range(ng)]
    for k in range(N):
        for j in range(ng):
            rows.extend(range(k * ny, (k + 1) * ny))
            cols.extend([nw + k * ng + j] * ny)
    columns = [g_cols] if ng else []
    if with_direction:
        rows.extend(range(N * ny))
        cols.extend([ncol - 1] * (N * ny))
        columns.append([k * nd + ng for k in range(N)])
    sp = ca.Sparsity.triplet(N * ny, ncol, rows, cols)
    r, c = sp.get_triplet()
    if list(r) != rows or list(c) != cols:  # the nonzeros are assembled in this order
        raise AssertionError("interval block sparsity: triplets not in CCS order")
    return sp, columns


@functools.lru_cache(maxsize=64)
def periodic_system(ode, transcription, backend: str, free_idx: tuple[int, ...], cond_names: tuple[str, ...],
                    phase) -> PeriodicSystem:
    """The cached :class:`PeriodicSystem` of this structure."""
    return PeriodicSystem(discretisation(ode, transcription, backend), free_idx, cond_names, phase)


@functools.lru_cache(maxsize=64)
def built_solver(system: PeriodicSystem, solver, given_jacobian: bool = False):
    """The CasADi rootfinder / nlpsol of ``solver`` for ``system`` (built once per pair); ``given_jacobian``: the
    Newton rootfinder that iterates with a given Jacobian (:class:`~flycas.periodic.solvers.Newton`)."""
    return solver.build(system, given_jacobian=True) if given_jacobian else solver.build(system)
