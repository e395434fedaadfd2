"""Classical fourth-order Runge-Kutta (RK4): the one implementation of the step, its sensitivities and its grids.

Every fixed-step RK4 integration in flycas is built here: the engine's multiple shooting
(:mod:`flycas.periodic.shooting`), and on top of the engine the fly's actuated beat maps and its 3-D Poincare
map, which are integrated on the step grid of the orbit's own transcription, so that the map whose multipliers
they report is the discrete map whose fixed point the engine solved.

One step of dy/dtau = f(y, tau) with step h (Butcher tableau c = (0, 1/2, 1/2, 1), b = (1, 2, 2, 1)/6)::

    k1 = f(y, tau),  k2 = f(y + h/2 k1, tau + h/2),  k3 = f(y + h/2 k2, tau + h/2),  k4 = f(y + h k3, tau + h)
    y+ = y + h/6 (k1 + 2 k2 + 2 k3 + k4)                                                   (order 4 in h)

:func:`increments` writes it for a state made of blocks (a state and its sensitivities, say) and for quadratures
that ride along without feeding back (period integrals); :func:`step_function` and :func:`state_step` wrap it as
CasADi Functions of a right-hand side; :func:`interval` chains M equal steps (a shooting interval) and
:func:`chain` any sequence of steps with their own phases and sizes (``Function.mapaccum``, one graph node for
the whole sequence).  :func:`step_points` gives the step grid of a shooting mesh and :func:`span_steps` the steps
of that periodic grid over a span [start, start + length], the span's ends and any other break points inserted
(the step that contains a break is split in two; every other step is the grid's own), and
:func:`transcription_grid` the step grid of a transcription (that of multiple shooting is its own).

Nothing here knows what is integrated: the engine imports nothing of the fly.
"""

from __future__ import annotations

from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ..errors import FlycasError

__all__ = ["increments", "step_function", "state_step", "interval", "chain", "step_points", "span_steps",
           "transcription_grid", "BREAK_TOL"]

BREAK_TOL = 1e-12
"""Phases closer than this [fraction of a period] to a grid point coincide with it (no step of that length)."""


def increments(rates: Callable, y: Sequence, tau, h):
    """The increments of one classical RK4 step (module docstring), symbolically.

    Parameters
    ----------
    rates : callable
        ``rates(y, tau) -> (dy, dq)``: tuples of the rates of the state blocks ``y`` (same order and shapes) and of
        quadratures (any number, possibly none) that do not feed back into the rates.
    y : sequence of CasADi expressions
        The state blocks at the start of the step.
    tau, h : CasADi expressions
        Phase at the start of the step and step size.

    Returns
    -------
    (Delta y, Delta q) : tuples of h/6 (k1 + 2 k2 + 2 k3 + k4) per block; the step ends at y + Delta y, tau + h.
    """
    y = tuple(y)
    s1 = rates(y, tau)
    s2 = rates(tuple(a + h / 2 * k for a, k in zip(y, s1[0])), tau + h / 2)
    s3 = rates(tuple(a + h / 2 * k for a, k in zip(y, s2[0])), tau + h / 2)
    s4 = rates(tuple(a + h * k for a, k in zip(y, s3[0])), tau + h)

    def comb(parts):
        return tuple(h / 6 * (a + 2 * b + 2 * c + d) for a, b, c, d in zip(*parts))

    return comb([s[0] for s in (s1, s2, s3, s4)]), comb([s[1] for s in (s1, s2, s3, s4)])


def _sym_of(f: ca.Function):
    """SX (inlined, CSE) for an SX right-hand side on the virtual machine; MX calls of anything else."""
    return ca.SX if f.is_a("SXFunction") else ca.MX


def step_function(f: ca.Function, name: str = "rk4_step", arg_names: Sequence[str] | None = None) -> ca.Function:
    """One RK4 step of a right-hand side with quadratures, as a Function.

    ``f``: ``(x, tau, *args) -> (dx/dtau, *dq/dtau)``.  Returns ``(x, q_1, ..., tau, h, *args) -> (x_next, q_1_next,
    ..., tau_next)``, the quadratures q_i integrated alongside (not fed back); input names x, q (or q1, q2, ... for
    several), tau, h and ``arg_names`` (default f's own input names), outputs x_next, q_next (q1_next, ...), tau_next.
    """
    Sym = _sym_of(f)
    nq = f.n_out() - 1
    n_args = f.n_in() - 2
    x, tau, h = Sym.sym("x", f.size1_in(0)), Sym.sym("tau"), Sym.sym("h")
    qs = [Sym.sym("q", f.size1_out(1 + i)) for i in range(nq)]
    args = [Sym.sym(f.name_in(2 + i), f.sparsity_in(2 + i)) for i in range(n_args)]

    def rates(y, t):
        out = f(y[0], t, *args)
        out = out if isinstance(out, (list, tuple)) else [out]
        return (out[0],), tuple(out[1:])

    (dx,), dqs = increments(rates, (x,), tau, h)
    outs = [x + dx] + [q + d for q, d in zip(qs, dqs)] + [tau + h]
    q_names = ["q"] if nq == 1 else [f"q{i + 1}" for i in range(nq)]
    names_in = ["x"] + q_names + ["tau", "h"] + list(arg_names or [f.name_in(2 + i) for i in range(n_args)])
    names_out = ["x_next"] + [f"{n}_next" for n in q_names] + ["tau_next"]
    return ca.Function(name, [x, *qs, tau, h, *args], ca.cse(outs) if Sym is ca.SX else outs, names_in, names_out)


def state_step(f: ca.Function, name: str = "rk4_state_step") -> ca.Function:
    """One RK4 step of the first output of ``f`` ``(x, tau, *args) -> (dx/dtau, ...)``, as ``(x, tau, h, *args) ->
    x_next``.

    The form :func:`chain` accumulates; further outputs of ``f`` (quadratures) are not integrated.
    """
    Sym = _sym_of(f)
    n_args = f.n_in() - 2
    x, tau, h = Sym.sym("x", f.size1_in(0)), Sym.sym("tau"), Sym.sym("h")
    args = [Sym.sym(f.name_in(2 + i), f.sparsity_in(2 + i)) for i in range(n_args)]

    def rates(y, t):
        out = f(y[0], t, *args)
        return ((out[0] if isinstance(out, (list, tuple)) else out),), ()

    (dx,), _ = increments(rates, (x,), tau, h)
    out = [x + dx]
    return ca.Function(name, [x, tau, h, *args], ca.cse(out) if Sym is ca.SX else out,
                       ["x", "tau", "h"] + [f.name_in(2 + i) for i in range(n_args)], ["x_next"])


def interval(step: ca.Function, x0, tau0, dtau, steps: int, args: Sequence = (), nq: int = 0):
    """M = ``steps`` equal RK4 steps of a :func:`step_function` from (x0, tau0) over the phase length ``dtau``.

    Symbolic (MX).  Returns (x1, [q1 ...], samples): the end state, the quadratures' increments (from zero) and the
    states at the M step starts as a list.
    """
    if not (isinstance(steps, (int, np.integer)) and steps >= 1):
        raise FlycasError(f"steps = {steps!r}: expected an integer >= 1")
    h = dtau / steps
    xs, qs, ts = x0, [ca.MX.zeros(step.size1_in(1 + i)) for i in range(nq)], tau0
    samples = []
    for _ in range(int(steps)):
        samples.append(xs)
        out = step(xs, *qs, ts, h, *args)
        xs, qs, ts = out[0], list(out[1:1 + nq]), out[1 + nq]
    return xs, qs, samples


def chain(step: ca.Function, n: int) -> ca.Function:
    """n steps of a :func:`state_step` in one node: ``(x0, taus (1 x n), hs (1 x n), *args) -> X (ns x n)``, X[:, j]
    the state after step j (step j starts at phase taus[j] with size hs[j]; ``args`` broadcast to every step)."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise FlycasError(f"n = {n!r}: expected an integer >= 1")
    return step.mapaccum(f"{step.name()}_chain{int(n)}", int(n))


def step_points(mesh: Sequence[float], steps: int) -> np.ndarray:
    """The step starts of a shooting mesh (interval boundaries 0 = tau_0 < ... < tau_N = 1, ``steps`` equal RK4 steps
    per interval): tau_k + j (tau_{k+1} - tau_k) / M, j = 0..M-1, increasing, in [0, 1)."""
    mesh = np.asarray(mesh, dtype=float)
    dtau = np.diff(mesh)
    M = int(steps)
    return np.concatenate([mesh[k] + dtau[k] * np.arange(M) / M for k in range(len(dtau))])


def span_steps(points: Sequence[float], start: float, length: float = 1.0,
               breaks: Sequence[float] = ()) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The RK4 steps of a periodic step grid over the span [start, start + length] (phases, period 1).

    ``points`` are the grid's step starts in [0, 1) (:func:`step_points`); the span's ends and the ``breaks``
    (absolute phases inside the span) are inserted: a step that contains one is split there.  Returns (taus, hs,
    at): the steps' start phases (increasing from ``start``) and sizes, and for every break the number of steps
    from ``start`` to it.  A break within :data:`BREAK_TOL` of a grid point uses that point.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 1 or len(pts) < 1 or pts[0] != 0.0 or np.any(np.diff(pts) <= 0) or pts[-1] >= 1.0:
        raise FlycasError("step grid: expected increasing phases in [0, 1) starting at 0")
    if not 0.0 < length <= 1.0:
        raise FlycasError(f"span length {length!r}: expected (0, 1] periods")
    stop = start + length
    k0 = int(np.floor(start)) - 1
    grid = np.concatenate([pts + k for k in range(k0, int(np.ceil(stop)) + 1)])
    inner = grid[(grid > start + BREAK_TOL) & (grid < stop - BREAK_TOL)]
    marks = [float(start), float(stop)]
    for b in breaks:
        b = float(b)
        if not start - BREAK_TOL <= b <= stop + BREAK_TOL:
            raise FlycasError(f"break {b!r} outside the span [{start!r}, {stop!r}]")
        near = inner[np.abs(inner - b) <= BREAK_TOL] if len(inner) else inner
        marks.append(float(near[0]) if len(near) else min(max(b, start), stop))
    nodes = np.unique(np.concatenate([inner, marks]))
    # nodes closer than BREAK_TOL (a break on a span end) merge
    keep = np.concatenate([[True], np.diff(nodes) > BREAK_TOL])
    nodes = nodes[keep]
    nodes[0], nodes[-1] = start, stop
    taus, hs = nodes[:-1], np.diff(nodes)
    at = []
    for b in marks[2:]:
        at.append(int(np.argmin(np.abs(nodes - b))))
    return taus, hs, at


def transcription_grid(transcription, steps_per_period: int = 200) -> tuple[np.ndarray, str]:
    """The RK4 step grid of a transcription (an instance or its ``describe()`` dict), and a one-line description.

    Multiple shooting: its own step starts (:func:`step_points` of its mesh, uniform or not, with its steps per
    interval), so that RK4 on this grid over a period *is* the transcription's discrete map.  Collocation has no RK4
    map of its own: its mesh with ceil(``steps_per_period`` / N) equal steps per interval.  None (unknown): a
    uniform grid of ``steps_per_period`` steps.
    """
    d = transcription.describe() if hasattr(transcription, "describe") else dict(transcription or {})
    kind = d.get("type")
    if kind in ("MultipleShooting", "Collocation"):
        N = int(d["intervals"])
        mesh = np.asarray(d["mesh"], dtype=float) if d.get("mesh") is not None else np.linspace(0.0, 1.0, N + 1)
        mesh[-1] = 1.0
        uniform = d.get("mesh") is None
        if kind == "MultipleShooting":
            M = int(d["steps"])
            return step_points(mesh, M), (f"the orbit's multiple shooting, {N} x {M} RK4 steps"
                                          f"{'' if uniform else ' on its non-uniform mesh'}")
        M = -(-int(steps_per_period) // N)
        return step_points(mesh, M), (f"RK4 on the orbit's collocation mesh, {N} intervals x {M} steps "
                                      f"(collocation has no RK4 map of its own)")
    n = int(steps_per_period)
    return np.arange(n) / n, f"{n} uniform RK4 steps"
