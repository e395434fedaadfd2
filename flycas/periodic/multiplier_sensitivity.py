"""Exact gradients of Floquet multipliers with respect to parameters: d mu_i / d p.

For a simple multiplier mu of the monodromy matrix M with right and left eigenvectors v, w (M v = mu v,
w^H M = mu w^H), first-order perturbation theory gives (Wilkinson; Kato)::

    d mu / d p = w^H (dM/dp) v / (w^H v).

Here M = J_(N-1) ... J_0 is the periodic product of the transcription's interval Jacobians J_k(x_k, p, T), the
very matrices whose periodic Schur form gives the multipliers (:mod:`flycas.periodic.floquet`), and dM/dp is their
*total* derivative: the orbit itself moves with p, so

    dM/dp = d/ds M(w + s dw, p + s dp, T + s dT) at s = 0,   (dw, dT, dz) = -(dF/du)^-1 dF/dp,

where F(u) = 0 is the orbit's square system (transcription, phase condition, extra conditions on free parameters
z; :mod:`flycas.periodic.system`) and (dw, dT, dz) its implicit-function derivative along p -- one sparse
back-substitution per parameter with the system Jacobian at the solution.  The directional derivative of M is
CasADi's forward AD through the interval Jacobians (second derivatives of the right-hand side, taken on the
'vm' discretisation, whose graphs are differentiable to any order; the numbers are those of any backend).
Nothing is differenced: the tests compare with central differences of re-solved orbits (relative 1e-6 and better).

These are derivatives of the *discrete* multipliers (those :func:`~flycas.periodic.solve_periodic` reports, at the
transcription's accuracy).  For an autonomous orbit the phase condition is the integral one referenced to the orbit
itself (what a re-solve from the orbit uses); the trivial multiplier's derivative is of the size of the
transcription's error (it is exactly 0 for the ODE).

Complex pairs.  A real matrix's complex multipliers come in pairs mu, conj(mu) with conjugate derivatives; their
common modulus and argument have ``d|mu| = Re(conj(mu) dmu) / |mu|`` and ``d arg mu = Im(dmu / mu)`` (reported as
``dabs``, ``darg``).

Near-multiple multipliers.  The formula holds for simple multipliers, and its sensitivity to rounding grows with
the eigenvalue condition number kappa = ||v|| ||w|| / |w^H v| (reported for every multiplier); two multipliers a
distance delta apart have kappa ~ 1/delta and derivatives that change over parameter steps of order delta (a real
pair about to become complex has d mu ~ delta^-1).  Multipliers closer than ``cluster_tol`` (relative) are
reported as a *cluster*: their individual derivatives are NaN (not computed, never silently wrong), and the
derivative of the cluster's mean, tr(W^H dM V (W^H V)^-1) / k over the cluster's invariant subspace, which is smooth
through the collision, is given instead (``cluster_dmean``).  The spectral radius has a derivative only where it is
attained by one real multiplier or one complex pair; elsewhere ``dmax_abs`` is NaN and ``messages`` says why.

Cost: one evaluation of the system Jacobian per parameter and one forward pass of second derivatives through the
intervals (:func:`interval_blocks`: each interval's RK4 steps one inlined SX graph) for all parameters together --
about 2 s for the fly's 20 x 8 shooting mesh and three parameters on a loaded machine, after a one-off build of the
graphs (~10 s).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from ..errors import FlycasError

__all__ = ["MultiplierSensitivity", "multiplier_sensitivities", "monodromy_function", "orbit_tangents",
           "interval_blocks", "chain_blocks", "period_map_jacobians"]


@functools.lru_cache(maxsize=32)
def interval_blocks(ode, transcription, inputs: tuple = ()) -> ca.Function:
    """(w, p, T) -> Y = [Y_0 ... Y_(N-1)], Y_k = [J_k, dPhi_k/du] (ns x (ns + m) each): every interval's state
    Jacobian and its end state's derivative with respect to the parameters ``inputs`` (m of them), on the 'vm'
    discretisation.  For multiple shooting each interval's M RK4 steps are one inlined SX graph (common
    subexpressions merged), which CasADi differentiates once more about five times faster than the MX graph of
    step calls; collocation uses its condensed interval Jacobians (``inputs`` must be empty)."""
    from .shooting import MultipleShooting
    from .system import discretisation

    disc = discretisation(ode, transcription, "vm")
    ns, n_p, N = disc.ns, disc.n_p, disc.N
    w, p, T = ca.MX.sym("w", disc.nw), ca.MX.sym("p", n_p), ca.MX.sym("T")
    idx = [ode.param_names.index(n) for n in inputs]
    if isinstance(transcription, MultipleShooting) and disc.Sym is ca.SX:
        M = transcription.steps
        x0, tau0, dtau, ps, Ts = (ca.SX.sym("x0", ns), ca.SX.sym("tau0"), ca.SX.sym("dtau"), ca.SX.sym("p", n_p),
                                  ca.SX.sym("T"))
        xs, qs, ts = x0, ca.SX.zeros(disc.nq), tau0
        for _ in range(M):
            xs, qs, ts = disc.step(xs, qs, ts, dtau / M, ps, Ts)
        blocks = [ca.jacobian(xs, x0)] + ([ca.jacobian(xs, ps[idx])] if idx else [])
        one = ca.Function("interval_block", [x0, tau0, dtau, ps, Ts], [ca.horzcat(*blocks)])
        X0, t0, dt = disc.interval_starts(w, ca.DM(disc.mesh_input))
        Y = one.map(N)(X0, t0, dt, ca.repmat(p, 1, N), ca.repmat(T, 1, N))
    else:
        if idx:
            raise FlycasError("parameter inputs of the period map need multiple shooting (the RK4 intervals)")
        Y = disc.interval_jacobians(w, p, T)
    return ca.Function("interval_blocks", [w, p, T], [Y], ["w", "p", "T"], ["Y"])


def chain_blocks(Y, ns: int, m: int, N: int):
    """(A, B) of the period map from the interval blocks Y (:func:`interval_blocks`): A = J_(N-1) ... J_0 and
    B = sum_k J_(N-1) ... J_(k+1) dPhi_k/du (recursively A <- J_k A, B <- J_k B + dPhi_k/du)."""
    w = ns + m
    A = Y[:, :ns]
    B = Y[:, ns:w]
    for k in range(1, N):
        Jk = Y[:, w * k:w * k + ns]
        A, B = ca.mtimes(Jk, A), (ca.mtimes(Jk, B) + Y[:, w * k + ns:w * (k + 1)] if m else B)
    return A, B


def period_map_jacobians(ode, transcription, param_names: Sequence[str]) -> ca.Function:
    """(w, p, T) -> (A, B): the period map's Jacobians along the orbit's shooting intervals ('vm' graphs).

    A = J_(N-1) ... J_0 (the monodromy) and B = sum_k J_(N-1) ... J_(k+1) dPhi_k/dp_S, the derivative of the end
    state with respect to the parameters ``param_names`` at fixed start: for a period map with inputs (a
    controller's commands, parameters of the ODE) the linearisation x_(k+1) = A x_k + B u.  Multiple shooting only.
    """
    fn = interval_blocks(ode, transcription, tuple(param_names))
    w, p, T = (ca.MX.sym(n, fn.size1_in(i)) for i, n in enumerate(("w", "p", "T")))
    ns, N = ode.ns, transcription.intervals
    A, B = chain_blocks(fn(w, p, T), ns, len(param_names), N)
    return ca.Function("period_map_jacobians", [w, p, T], [A, B], ["w", "p", "T"], ["A", "B"])


@functools.lru_cache(maxsize=32)
def monodromy_function(ode, transcription) -> ca.Function:
    """(w, p, T) -> M, the periodic product J_(N-1) ... J_0 of the interval Jacobians, on the 'vm' discretisation
    (:func:`interval_blocks`; differentiable to any order: NLPs and :func:`multiplier_sensitivities` differentiate
    it)."""
    fn = interval_blocks(ode, transcription, ())
    w, p, T = (ca.MX.sym(n, fn.size1_in(i)) for i, n in enumerate(("w", "p", "T")))
    M, _ = chain_blocks(fn(w, p, T), ode.ns, 0, transcription.intervals)
    return ca.Function("monodromy", [w, p, T], [M], ["w", "p", "T"], ["M"])


@functools.lru_cache(maxsize=32)
def _monodromy_directional(ode, transcription, k: int) -> ca.Function:
    """(w, p, T, D) -> dM (ns^2 x k): the derivative of vec(M) along the k columns of D in (w, p, T)."""
    f = monodromy_function(ode, transcription)
    w, p, T = (ca.MX.sym(n, f.size1_in(i)) for i, n in enumerate(("w", "p", "T")))
    x = ca.vertcat(w, p, T)
    D = ca.MX.sym("D", x.numel(), k)
    dM = ca.jtimes(ca.vec(f(w, p, T)), x, D)
    return ca.Function("monodromy_directional", [w, p, T, D], [dM])


def orbit_tangents(sol, directions: np.ndarray) -> dict:
    """The implicit-function derivative of a solved orbit along parameter directions (the one door to internals).

    With F(u; p) = 0 the orbit's square system (:mod:`flycas.periodic.system`: the transcription's residual, the
    integral phase condition referenced to the orbit itself for autonomous ODEs, the extra conditions of the free
    parameters), its Jacobian at the solution gives du/dp = -(dF/du)^-1 dF/dp, one back-substitution per direction.

    Parameters
    ----------
    sol : a successful PeriodicSolution
    directions : (n_p, k) directions in the fixed parameters (zero in the free ones)

    Returns
    -------
    {'w': (nw, k) dw, 'T': (k,) dT (autonomous: the period's derivative; forced: of T(p)), 'free': (nz, k) the
    free parameters' derivatives, 'p': (n_p, k) the total parameter derivatives (directions plus free),
    'residual': the system's residual at the solution}

    This is the only function of the module that uses the engine's internal system assembly
    (``periodic_system``, its ``inputs``/``phase_reference``/``unknowns``/``split`` and the Jacobian at the solution
    ``jacobian_at_solution``); an engine that stores its solver state elsewhere re-points it here.
    """
    from scipy.sparse.linalg import splu

    from .conditions import IntegralPhase
    from .system import discretisation, periodic_system

    ode = sol.ode
    E = np.asarray(directions, dtype=float).reshape(ode.n_p, -1)
    free_idx = tuple(ode.param_names.index(n) for n in sol.free)
    cond_names = tuple(sol.conditions)
    targets = np.array([sol.conditions[c] for c in cond_names], dtype=float)
    phase = IntegralPhase() if ode.autonomous_kind else None
    system = periodic_system(ode, sol.transcription, sol.backend, free_idx, cond_names, phase)
    p = sol.param_vector
    Tscale = float(sol.period) if ode.autonomous_kind else 1.0
    mesh = discretisation(ode, sol.transcription, sol.backend).mesh if sol.mesh is None else sol.mesh
    ref = system.phase_reference(sol.w, p, sol.period, mesh)
    inputs = system.inputs(p, targets, ref, (), Tscale, (), (), mesh)
    u = system.unknowns(sol.w, 1.0 if ode.autonomous_kind else None, p[list(free_idx)], inputs)
    fj = system.jacobian_at_solution()
    nu = system.nu
    lu, cols, resid = None, [], float("nan")
    for j in range(E.shape[1]):
        Fv, Jm, _ = fj(u, *inputs.args(), E[:, j])
        S = Jm.sparse().tocsc()
        if lu is None:
            lu = splu(S[:, :nu].tocsc(), permc_spec="COLAMD")
            Fv = np.asarray(Fv).ravel()
            resid = float(np.max(np.abs(Fv))) if Fv.size else 0.0
        cols.append(-lu.solve(np.asarray(S[:, nu].todense()).ravel()))
    dW, dT, dZ = [], [], []
    for du in cols:
        w, Ts, z = system.split(du)
        dW.append(w)
        dT.append(0.0 if Ts is None else float(Ts) * Tscale)
        dZ.append(z)
    dW = np.array(dW).T.reshape(system.nw, E.shape[1])
    dZ = np.array(dZ).T.reshape(len(free_idx), E.shape[1])
    dP = E.copy()
    if free_idx:
        dP[list(free_idx), :] = dZ
    if not ode.autonomous_kind:
        pp = ca.MX.sym("p", ode.n_p)
        gT = np.asarray(ca.Function("dTdp", [pp], [ca.jacobian(ode.period_function(pp), pp)])(p)).reshape(1, -1)
        dT = list((gT @ dP).ravel())
    return {"w": dW, "T": np.asarray(dT, dtype=float), "free": dZ, "p": dP, "residual": resid}


@dataclass
class MultiplierSensitivity:
    """Derivatives of an orbit's Floquet multipliers (module docstring).  Plain data.

    Attributes
    ----------
    parameters : names of the parameters p_j (the ODE's; derivatives per unit of each, in the ODE's units)
    multipliers : (ns,) the multipliers, in the solution's order (sorted by decreasing modulus)
    dmu : (ns, k) complex d mu_i / d p_j (NaN for members of a cluster)
    dabs, darg : (ns, k) d|mu_i|/dp_j and d arg(mu_i)/dp_j [rad per unit]
    dmax_abs : (k,) derivative of the spectral radius over the nontrivial multipliers (NaN where it has none)
    condition : (ns,) eigenvalue condition numbers kappa_i = ||v|| ||w|| / |w^H v|
    gap : (ns,) distance to the nearest other multiplier
    clusters : tuples of indices of near-multiple multipliers (closer than ``cluster_tol`` relative)
    cluster_dmean : {cluster: (k,) complex derivative of the cluster's mean}
    dmonodromy : (k, ns, ns) dM/dp_j;  dperiod : (k,) dT/dp_j;  dfree : {free parameter: (k,)};  dx0 : (k, ns)
    trivial_index : index of the trivial multiplier (autonomous), else None
    residual : the orbit's system residual where the derivative was taken
    messages : what could not be differentiated, and why
    """

    parameters: tuple[str, ...]
    multipliers: np.ndarray
    dmu: np.ndarray
    dabs: np.ndarray
    darg: np.ndarray
    dmax_abs: np.ndarray
    condition: np.ndarray
    gap: np.ndarray
    clusters: tuple = ()
    cluster_dmean: dict = field(default_factory=dict)
    dmonodromy: np.ndarray | None = None
    dperiod: np.ndarray | None = None
    dfree: dict = field(default_factory=dict)
    dx0: np.ndarray | None = None
    trivial_index: int | None = None
    residual: float = float("nan")
    messages: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready (complex numbers as [re, im])."""
        c = lambda z: [float(np.real(z)), float(np.imag(z))]  # noqa: E731
        return {
            "parameters": list(self.parameters),
            "multipliers": [c(m) for m in self.multipliers],
            "dmu": [[c(v) for v in row] for row in self.dmu],
            "dabs": self.dabs.tolist(),
            "darg": self.darg.tolist(),
            "dmax_abs": [float(v) for v in self.dmax_abs],
            "condition": [float(v) for v in self.condition],
            "gap": [float(v) for v in self.gap],
            "clusters": [list(cl) for cl in self.clusters],
            "cluster_dmean": {",".join(map(str, k)): [c(v) for v in vals] for k, vals in self.cluster_dmean.items()},
            "dperiod": None if self.dperiod is None else [float(v) for v in self.dperiod],
            "dfree": {k: [float(x) for x in v] for k, v in self.dfree.items()},
            "trivial_index": self.trivial_index,
            "messages": list(self.messages),
        }


def _eigen_triplets(M, mu_ref):
    """Eigenvalues, right and left eigenvectors of M, matched to the reference multipliers ``mu_ref``."""
    from scipy.linalg import eig

    lam, W, V = eig(M, left=True, right=True)
    order, free = [], list(range(len(lam)))
    for m in mu_ref:
        i = min(free, key=lambda j: abs(lam[j] - m))
        order.append(i)
        free.remove(i)
    return lam[order], V[:, order], W[:, order]


def _spectral_projector(M, members):
    """The spectral projector of M onto the invariant subspace of the eigenvalues nearest ``members`` (a cluster):
    P = Z [[I, -R], [0, 0]] Z^H from the reordered complex Schur form M = Z T Z^H, with T11 R - R T22 = -T12
    (block diagonalisation).  d(sum of the cluster's eigenvalues) = tr(P dM), also for a defective cluster."""
    from scipy.linalg import schur, solve_sylvester

    n, kc = M.shape[0], len(members)
    lam = np.linalg.eigvals(M)
    chosen = set()
    for m in members:
        chosen.add(min((i for i in range(n) if i not in chosen), key=lambda i: abs(lam[i] - m)))
    radius = max(abs(lam[i] - np.mean(members)) for i in chosen) * (1 + 1e-9) + 1e-300
    centre = np.mean(members)
    T, Z, sdim = schur(M.astype(complex), output="complex", sort=lambda z: abs(z - centre) <= radius)
    if sdim != kc:
        raise FlycasError(f"cluster {members}: its invariant subspace could not be separated ({sdim} of {kc})")
    R = solve_sylvester(T[:kc, :kc], -T[kc:, kc:], -T[:kc, kc:]) if kc < n else np.zeros((kc, 0))
    B = np.zeros((n, n), dtype=complex)
    B[:kc, :kc] = np.eye(kc)
    B[:kc, kc:] = -R
    return Z @ B @ Z.conj().T


def multiplier_sensitivities(sol, parameters: Sequence[str], cluster_tol: float = 1e-6) -> MultiplierSensitivity:
    """d mu_i / d p_j of a solved orbit, exactly (module docstring).

    Parameters
    ----------
    sol : a successful :class:`~flycas.periodic.PeriodicSolution`
    parameters : names of the ODE's parameters (not free ones: those are unknowns of the orbit)
    cluster_tol : multipliers closer than cluster_tol * max(1, |mu|) form a cluster (module docstring)

    Returns
    -------
    MultiplierSensitivity

    Examples
    --------
    >>> import casadi as ca
    >>> from flycas.periodic import Collocation, Newton, PeriodicODE, solve_periodic
    >>> from flycas.periodic.multiplier_sensitivity import multiplier_sensitivities
    >>> x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    >>> f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
    >>> ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu"])
    >>> sol = solve_periodic(ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.5, transcription=Collocation(40, 4),
    ...                      solver=Newton())
    >>> s = multiplier_sensitivities(sol, ["mu"])
    >>> s.dmu.shape
    (2, 1)
    """
    ode = sol.ode
    parameters = tuple(parameters)
    if not sol.success:
        raise FlycasError(f"multiplier_sensitivities: the orbit did not converge ({sol.message})")
    if not parameters:
        raise FlycasError("multiplier_sensitivities: give at least one parameter")
    for name in parameters:
        if name not in ode.param_names:
            raise FlycasError(f"parameters: unknown parameter {name!r} (parameters: {', '.join(ode.param_names)})")
        if name in sol.free:
            raise FlycasError(f"parameters: {name!r} is free in this orbit (an unknown fixed by its condition), so "
                              "the orbit has no derivative with respect to it")
    if not (np.isfinite(cluster_tol) and cluster_tol >= 0):
        raise FlycasError(f"cluster_tol = {cluster_tol!r}: expected a number >= 0")
    k = len(parameters)
    E = np.zeros((ode.n_p, k))
    for j, name in enumerate(parameters):
        E[ode.param_names.index(name), j] = 1.0
    tan = orbit_tangents(sol, E)
    D = np.vstack([tan["w"], tan["p"], tan["T"].reshape(1, -1)])
    dM = np.asarray(_monodromy_directional(ode, sol.transcription, k)(sol.w, sol.param_vector, sol.period, D))
    ns = ode.ns
    dMs = np.stack([dM[:, j].reshape(ns, ns, order="F") for j in range(k)])
    M = np.asarray(monodromy_function(ode, sol.transcription)(sol.w, sol.param_vector, sol.period))
    mu = np.asarray(sol.multipliers, dtype=complex)
    lam, V, W = _eigen_triplets(M, mu)
    whv = np.einsum("ij,ij->j", W.conj(), V)
    cond = np.linalg.norm(V, axis=0) * np.linalg.norm(W, axis=0) / np.maximum(np.abs(whv), 1e-300)
    gap = np.array([np.min(np.abs(np.delete(mu, i) - mu[i])) if ns > 1 else np.inf for i in range(ns)])
    # clusters: connected components of "closer than cluster_tol"
    close = np.abs(mu[:, None] - mu[None, :]) <= cluster_tol * np.maximum(1.0, np.abs(mu))[:, None]
    seen, clusters = set(), []
    for i in range(ns):
        if i in seen:
            continue
        comp, stack = {i}, [i]
        while stack:
            a = stack.pop()
            for b in np.flatnonzero(close[a]):
                if b not in comp:
                    comp.add(int(b))
                    stack.append(int(b))
        seen |= comp
        if len(comp) > 1:
            clusters.append(tuple(sorted(comp)))
    in_cluster = {i for cl in clusters for i in cl}
    dmu = np.full((ns, k), np.nan + 0j)
    for i in range(ns):
        if i not in in_cluster:
            dmu[i] = np.array([W[:, i].conj() @ dMs[j] @ V[:, i] for j in range(k)]) / whv[i]
    messages = []
    cluster_dmean = {}
    for cl in clusters:
        P = _spectral_projector(M, mu[list(cl)])
        cluster_dmean[cl] = np.array([np.trace(P @ dMs[j]) for j in range(k)]) / len(cl)
        messages.append(f"multipliers {', '.join(str(i) for i in cl)} ({', '.join(f'{mu[i]:.6g}' for i in cl)}) are "
                        f"a near-multiple cluster (closer than {cluster_tol:g}): their individual derivatives are "
                        "not defined to working accuracy and are reported as NaN; cluster_dmean is the derivative "
                        "of their mean")
    absmu = np.abs(mu)
    with np.errstate(invalid="ignore", divide="ignore"):
        dabs = np.real(np.conj(mu)[:, None] * dmu) / absmu[:, None]
        darg = np.imag(dmu / mu[:, None])
    # the spectral radius over the nontrivial multipliers
    nontriv = [i for i in range(ns) if i != sol.trivial_index]
    dmax = np.full(k, np.nan)
    if nontriv:
        r = max(absmu[i] for i in nontriv)
        lead = [i for i in nontriv if absmu[i] >= r - cluster_tol * max(1.0, r)]
        conj_pair = (len(lead) == 2 and abs(mu[lead[0]] - np.conj(mu[lead[1]])) <= 1e-12 * max(1.0, r)
                     and abs(mu[lead[0]].imag) > 0)
        if len(lead) == 1 or conj_pair:
            dmax = dabs[lead[0]].copy()
            if np.any(np.isnan(dmax)):
                messages.append("the spectral radius is attained by a near-multiple cluster: no derivative")
        else:
            messages.append(f"the spectral radius is attained by {len(lead)} multipliers of equal modulus "
                            f"({', '.join(f'{mu[i]:.6g}' for i in lead)}): it has directional derivatives only")
    dx0 = (tan["w"][:ns, :] * ode.state_scale[:, None]).T
    free_names = tuple(sol.free)
    return MultiplierSensitivity(
        parameters=parameters, multipliers=mu, dmu=dmu, dabs=dabs, darg=darg, dmax_abs=dmax, condition=cond,
        gap=gap, clusters=tuple(clusters), cluster_dmean=cluster_dmean, dmonodromy=dMs, dperiod=tan["T"],
        dfree={n: tan["free"][i] for i, n in enumerate(free_names)}, dx0=dx0, trivial_index=sol.trivial_index,
        residual=tan["residual"], messages=messages)
