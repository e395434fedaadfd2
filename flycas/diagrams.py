"""Bifurcation diagrams: branches, two-parameter curves over a sweep map, multipliers along a branch; maps of any
sweep variable.

Every branch is drawn through one small record, :class:`Curve`: the parameter (name and unit), the points' x and y,
their stability, their multipliers (optional) and the special points (:class:`SpecialPoint`: kind, short label,
x, y, where along the branch it lies, whether it was located and whether the stability changes there).  An
*adapter* turns a source into that record; :func:`as_curve` picks the adapter registered for the source's type:

- a :class:`flycas.periodic.Branch` of any ODE (:func:`curve_from_branch`; names and units as the ODE has them);
- a :class:`flycas.branches.ContinuationResult` of the fly (:func:`curve_from_result`; user-facing names and
  units: ``hinge_height_mm``, ``stroke_amplitude_deg``, ...);
- a ``flycas continue --out`` file, read as an xarray Dataset (:func:`curve_from_dataset`).

Other kinds of branches (e.g. branches of equilibria) plot with the same functions once an adapter for them is
registered with :func:`register_adapter` -- it only needs to fill a :class:`Curve`.  Branches of equilibria
(:class:`flycas.periodic.EquilibriumBranch`) have one (:func:`curve_from_equilibrium_branch`), and
:func:`equilibrium_diagram` joins them to the branches of cycles born at their Hopf points.

Drawing (each function takes an optional ``ax`` and returns the figure; none calls ``plt.show()``):

- :func:`bifurcation_diagram` -- a quantity over the parameter, stable parts solid, unstable ones dashed, split
  exactly at the located bifurcations where the stability changes (a change of stability between two points
  without a located point is drawn as a dotted grey link, not guessed), every special point marked by kind and
  labelled (AUTO's two-letter labels: LP fold, PD period doubling, NS Neimark-Sacker, BP branch point, HB Hopf);
- :func:`multiplier_diagram` -- the Floquet multipliers of every point in the complex plane, coloured by the
  parameter, with the unit circle and the critical multipliers of the special points;
- :func:`sweep_map` -- any variable of a ``flycas sweep`` file over its one or two axes, the stable region
  max|mu| < 1 hatched and outlined by the contour max|mu| = 1, labelled; user units on every axis and colourbar;
- :func:`two_parameter_diagram` -- a sweep map with continued two-parameter curves of bifurcations on it.

This module is the fly's and the engine's plotting layer: it may import :mod:`flycas.periodic`, which never imports
it (``tests/test_layering.py``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .errors import FlycasError

__all__ = ["Curve", "SpecialPoint", "TwoParameterCurve", "as_curve", "register_adapter", "curve_from_branch",
           "curve_from_result", "curve_from_dataset", "bifurcation_diagram", "multiplier_diagram", "sweep_map",
           "two_parameter_diagram", "two_parameter_curve", "default_variable", "LABELS", "KIND_NAMES",
           "is_branch_file", "user_unit", "segments" "curve_from_equilibrium_branch", "cycle_curve", "equilibrium_diagram", "EQUILIBRIUM_LABELS",]

LABELS = {"fold": "LP", "period_doubling": "PD", "neimark_sacker": "NS", "branch_point": "BP", "hopf": "HB"}
"""Short labels of the special points (AUTO's: limit point, period doubling, torus/Neimark-Sacker, branch point,
Hopf bifurcation)."""

KIND_NAMES = {"fold": "fold (limit point)", "period_doubling": "period doubling", "neimark_sacker": "Neimark–Sacker",
              "branch_point": "branch point", "hopf": "Hopf point"}

_MARKERS = {"fold": "s", "period_doubling": "D", "neimark_sacker": "o", "branch_point": "^", "hopf": "*"}
_COLOURS = {"fold": "tab:orange", "period_doubling": "tab:purple", "neimark_sacker": "tab:red",
            "branch_point": "tab:green", "hopf": "tab:brown"}

_PRETTY = {"hinge_height_mm": "hinge height h", "stroke_amplitude_deg": "stroke amplitude $\\phi_m$",
           "wing_mass_mg": "wing mass $m_w$", "frequency_hz": "wing-beat frequency f",
           "max_abs_multiplier": "max |μ|", "period": "period T", "mean_vz": "mean vertical speed $v_z$",
           "mean_vx": "mean horizontal speed $v_x$", "A_b_deg": "body oscillation $A_b$",
           "delta_phi_deg": "phase ΔΦ", "controller_latency_beats": "latency L",
           "controller_gain_pitch": "pitch gain $K_\\theta$", "controller_gain_pitch_rate": "pitch-rate gain "
           "$K_\\omega$", "controller_gain_pitch_integral": "integral gain $K_I$",
           "controller_gain_velocity_x": "velocity gain $K_v$"}


# --- the record ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpecialPoint:
    """A special point of a branch (a bifurcation, a Hopf end, ...).

    kind : e.g. 'fold', 'period_doubling', 'neimark_sacker', 'branch_point', 'hopf'
    label : the short label drawn beside it (:data:`LABELS`)
    x, y : where it is drawn (parameter value in the curve's unit; the curve's quantity)
    index : it lies between the curve's points ``index`` and ``index + 1`` (-1: unknown)
    located : its parameter value was located (False: only bracketed by the two points)
    changes_stability : the orbit's (or equilibrium's) stability changes there
    critical : the critical multipliers (or eigenvalues) there, for :func:`multiplier_diagram`
    """

    kind: str
    label: str
    x: float
    y: float
    index: int = -1
    located: bool = True
    changes_stability: bool = False
    critical: tuple = ()


@dataclass(frozen=True)
class Curve:
    """A branch as plain data: what :func:`bifurcation_diagram` and :func:`multiplier_diagram` draw.

    parameter, unit : the continued parameter's name and unit ('' for none)
    quantity, quantity_unit : the name and unit of y
    x, y : (n,) the points, in order along the branch
    stable : (n,) bool
    special : the special points (:class:`SpecialPoint`)
    multipliers : None, or (n, m) complex: the multipliers at every point (for :func:`multiplier_diagram`)
    label : the branch's name in a legend ('' for none)
    """

    parameter: str
    unit: str
    quantity: str
    quantity_unit: str
    x: np.ndarray
    y: np.ndarray
    stable: np.ndarray
    special: tuple[SpecialPoint, ...] = ()
    multipliers: np.ndarray | None = None
    label: str = ""

    def __post_init__(self) -> None:
        x, y = np.asarray(self.x, dtype=float).ravel(), np.asarray(self.y, dtype=float).ravel()
        st = np.asarray(self.stable, dtype=bool).ravel()
        if not (len(x) == len(y) == len(st)):
            raise FlycasError(f"Curve: x, y and stable must have one entry per point, got {len(x)}, {len(y)}, "
                              f"{len(st)}")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "stable", st)
        object.__setattr__(self, "special", tuple(self.special))


@dataclass(frozen=True)
class TwoParameterCurve:
    """A curve of bifurcations in two parameters: (x_name, y_name) with their values, its kind and a label."""

    kind: str
    x_name: str
    y_name: str
    x: np.ndarray
    y: np.ndarray
    label: str = ""


# --- adapters -----------------------------------------------------------------------------------------------------
_ADAPTERS: list[tuple[Callable[[Any], bool], Callable[..., Curve]]] = []


def register_adapter(accepts: Callable[[Any], bool], adapter: Callable[..., Curve]) -> None:
    """Register an adapter: ``accepts(source)`` says whether it handles a source, ``adapter(source, y=None)``
    returns its :class:`Curve` (y: the quantity to draw, None for the source's default).  Later registrations are
    tried first, so a more specific adapter overrides a general one."""
    _ADAPTERS.insert(0, (accepts, adapter))


def as_curve(source, y=None) -> Curve:
    """The :class:`Curve` of a source (a Curve is returned as it is) through the registered adapters."""
    if isinstance(source, Curve):
        return source
    for accepts, adapter in _ADAPTERS:
        if accepts(source):
            return adapter(source, y=y)
    raise FlycasError(f"no diagram adapter for a {type(source).__name__} (expected a flycas.periodic Branch, a "
                      "ContinuationResult, a `flycas continue --out` dataset or a Curve)")


def _is_special_record(b) -> bool:
    return hasattr(b, "kind") and hasattr(b, "value")


def _state_quantity(sols, y: str, names: Sequence[str]):
    """'max:NAME', 'min:NAME', 'amplitude:NAME' of a state over each orbit (sampled at 200 phases)."""
    how, _, state = y.partition(":")
    if state not in names:
        raise FlycasError(f"y = {y!r}: {state!r} is not a state (states: {', '.join(names)})")
    k = list(names).index(state)
    out = []
    for s in sols:
        v = np.asarray(s.sample(200))[:, k]
        out.append(v.max() if how == "max" else v.min() if how == "min" else 0.5 * (v.max() - v.min()))
    return np.array(out, dtype=float)


def _solution_quantity(sols, y, params_of=None):
    """y of engine solutions: 'period', 'max_abs_multiplier', an average, a parameter, 'max:/min:/amplitude:STATE'
    or a callable of a PeriodicSolution."""
    if callable(y):
        return np.array([float(y(s)) for s in sols], dtype=float)
    if y == "period":
        return np.array([s.period for s in sols], dtype=float)
    if y == "max_abs_multiplier":
        return np.array([s.max_abs_multiplier for s in sols], dtype=float)
    if isinstance(y, str) and y.split(":")[0] in ("max", "min", "amplitude") and ":" in y:
        return _state_quantity(sols, y, sols[0].ode.state_names if sols else ())
    if sols and y in sols[0].averages:
        return np.array([s.averages[y] for s in sols], dtype=float)
    if sols and params_of is not None and params_of(sols[0], y) is not None:
        return np.array([params_of(s, y) for s in sols], dtype=float)
    if sols and y in sols[0].params:
        return np.array([s.params[y] for s in sols], dtype=float)
    options = ["period", "max_abs_multiplier", "max:STATE", "min:STATE", "amplitude:STATE"]
    if sols:
        options += list(sols[0].averages) + list(sols[0].params)
    raise FlycasError(f"y = {y!r}: expected one of {', '.join(options)} or a function of a solution")


def _multipliers(sols) -> np.ndarray | None:
    if not sols:
        return None
    m = max(len(s.multipliers) for s in sols)
    out = np.full((len(sols), m), np.nan + 0j)
    for i, s in enumerate(sols):
        out[i, : len(s.multipliers)] = s.multipliers
    return out


def _changes(b, sol) -> bool:
    mu = np.asarray(sol.nontrivial_multipliers if hasattr(sol, "nontrivial_multipliers") else sol.multipliers)
    crit = np.asarray(getattr(b, "critical", ()))
    return bool(len(crit) and len(mu) and np.max(np.abs(crit)) >= np.max(np.abs(mu)) - 1e-9)


def curve_from_branch(branch, y=None) -> Curve:
    """The :class:`Curve` of an engine :class:`flycas.periodic.Branch` (any ODE; names and values as its ODE has
    them, no units).  y: 'max_abs_multiplier' (default), 'period', an average's name, a parameter's name,
    'max:STATE' / 'min:STATE' / 'amplitude:STATE' (over each orbit), or a function of a PeriodicSolution."""
    y = "max_abs_multiplier" if y is None else y
    sols = list(branch.points)
    name = branch.parameter
    x = np.array([s.params[name] for s in sols], dtype=float)
    yy = _solution_quantity(sols, y)
    special = []
    for b in branch.bifurcations:
        special.append(SpecialPoint(b.kind, LABELS.get(b.kind, b.kind[:2].upper()), float(b.value),
                                    float(_solution_quantity([b.solution], y)[0]), int(b.index),
                                    bool(getattr(b, "located", True)), _changes(b, b.solution),
                                    tuple(np.asarray(b.critical))))
    if branch.status == "hopf" and len(sols) > 1:
        special.append(SpecialPoint("hopf", LABELS["hopf"], x[-1], yy[-1], len(sols) - 2, False, False))
    qname = y if isinstance(y, str) else getattr(y, "__name__", "y")
    return Curve(name, "", qname, "", x, yy, np.array([s.stable for s in sols], dtype=bool), tuple(special),
                 _multipliers(sols), label="")


def _fly_units():
    from .params import SPECS

    return {s.name: s for s in SPECS}


_QUANTITY_UNITS = {"period": "ms", "max_abs_multiplier": "", "mean_vz": "m/s", "mean_vx": "m/s"}


def curve_from_result(res, y=None) -> Curve:
    """The :class:`Curve` of the fly's :class:`flycas.branches.ContinuationResult`, in user-facing names and units.
    y: 'max_abs_multiplier' (default), 'period' [ms], 'mean_vz' / 'mean_vx' [m/s], a free (trimmed) parameter's
    user-facing name, 'max:theta_b' etc. over each orbit (internal state units), or a function of a solution."""
    y = "max_abs_multiplier" if y is None else y
    specs = _fly_units()
    name = res.spec.parameter
    sols = res.points

    def params_of(sol, n):
        sp = specs.get(n)
        return None if sp is None else sol.params[sp.field] / sp.scale

    yy = _solution_quantity(sols, y, params_of) if sols else np.zeros(0)
    special = []
    for b, rec in zip(res.branch.bifurcations if res.branch is not None else [], res.located):
        special.append(SpecialPoint(b.kind, LABELS.get(b.kind, b.kind[:2].upper()), float(rec["value"]),
                                    float(_solution_quantity([b.solution], y, params_of)[0]), int(b.index),
                                    bool(rec.get("located", True)), bool(rec["changes_stability"]),
                                    tuple(np.asarray(b.critical))))
    if res.status == "hopf" and len(sols) > 1:
        special.append(SpecialPoint("hopf", LABELS["hopf"], res.values()[-1], yy[-1], len(sols) - 2, False,
                                    False))
    if isinstance(y, str):
        qunit = specs[y].unit if y in specs else _QUANTITY_UNITS.get(y, "")
        qname = y
    else:
        qname, qunit = getattr(y, "__name__", "y"), ""
    return Curve(name, specs[name].unit, qname, qunit, res.values(), yy, res.stable, tuple(special),
                 _multipliers(sols), label="")


def is_branch_file(ds) -> bool:
    """Whether a Dataset is a ``flycas continue --out`` file (a branch with a ``point`` dimension)."""
    return hasattr(ds, "attrs") and "continued_parameter" in ds.attrs and "point" in getattr(ds, "dims", {})


def _ds_unit(ds, var) -> str:
    u = ds[var].attrs.get("units", "")
    return {"1": "", "degree": "deg", "m s-1": "m/s"}.get(u, u)


def curve_from_dataset(ds, y=None) -> Curve:
    """The :class:`Curve` of a ``flycas continue --out`` file (an xarray Dataset of :func:`flycas.branches.load`):
    y any of its variables along the ``point`` dimension (default 'max_abs_multiplier'), units from the file."""
    y = "max_abs_multiplier" if y is None else y
    name = ds.attrs["continued_parameter"]
    along = [v for v in ds.data_vars if ds[v].dims == ("point",)]
    if y not in along:
        raise FlycasError(f"--y {y}: not a variable along the branch of this file (variables: {', '.join(along)})")
    x = ds[name].values.astype(float)
    yy = ds[y].values.astype(float)
    stable = ds["stable"].values.astype(bool)
    special = []
    if ds.sizes.get("bifurcation", 0):
        from .periodic.bifurcation import KINDS

        codes = ds["bifurcation_kind"].values
        meanings = ds["bifurcation_kind"].attrs.get("flag_meanings", " ".join(KINDS)).split()
        bx = ds[f"bifurcation_{name}"].values.astype(float)
        by = ds[f"bifurcation_{y}"].values.astype(float) if f"bifurcation_{y}" in ds else \
            np.interp(bx, *_monotone(x, yy)) if len(x) > 1 else np.full(len(bx), np.nan)
        idx = ds["bifurcation_index"].values.astype(int) if "bifurcation_index" in ds else [-1] * len(bx)
        located = ds["bifurcation_located"].values.astype(bool) if "bifurcation_located" in ds else [True] * len(bx)
        changes = (ds["bifurcation_changes_stability"].values.astype(bool) if "bifurcation_changes_stability" in ds
                   else [True] * len(bx))
        crit = [()] * len(bx)
        if "bifurcation_critical_real" in ds:
            cr = ds["bifurcation_critical_real"].values + 1j * ds["bifurcation_critical_imag"].values
            crit = [tuple(c[np.isfinite(c)]) for c in cr]
        for k in range(len(bx)):
            kind = meanings[int(codes[k])]
            special.append(SpecialPoint(kind, LABELS.get(kind, kind[:2].upper()), bx[k], float(by[k]), int(idx[k]),
                                        bool(located[k]), bool(changes[k]), crit[k]))
    mult = None
    if "multipliers_real" in ds:
        mult = ds["multipliers_real"].values + 1j * ds["multipliers_imag"].values
    return Curve(name, _ds_unit(ds, name), y, _ds_unit(ds, y), x, yy, stable, tuple(special), mult)


def _monotone(x, y):
    o = np.argsort(x)
    return x[o], y[o]


def _is_engine_branch(obj) -> bool:
    from .periodic import Branch

    return isinstance(obj, Branch)


def _is_result(obj) -> bool:
    return type(obj).__name__ == "ContinuationResult" and hasattr(obj, "spec") and hasattr(obj, "branch")


register_adapter(_is_engine_branch, curve_from_branch)
register_adapter(is_branch_file, curve_from_dataset)
register_adapter(_is_result, curve_from_result)


# --- labels -------------------------------------------------------------------------------------------------------
def user_unit(unit: str, actuator_unit: str | None = None) -> str:
    """A unit as a person reads it: CF spellings back to flycas's (degree -> deg, m s-1 -> m/s, 1 -> ''), and the
    controller's actuator unit A replaced by the actuator's own (deg, or ms for the pause)."""
    u = {"1": "", "degree": "deg", "m s-1": "m/s", "m s-2": "m/s^2"}.get(unit, unit or "")
    if actuator_unit:
        u = re.sub(r"\bA\b", actuator_unit, u)
    return u


def _label(name: str, unit: str) -> str:
    text = _PRETTY.get(name, name)
    return f"{text} ({unit})" if unit else text


# --- segments -------------------------------------------------------------------------------------------------------
def segments(curve: Curve) -> list[dict]:
    """The pieces a branch is drawn in: [{'x', 'y', 'stable'}] for stable / unstable parts, split exactly at the
    located special points where the stability changes, plus [{'x', 'y', 'stable': None}] links between two
    points whose stability differs without a located point between them (drawn dotted: not guessed)."""
    x, y, st = curve.x, curve.y, curve.stable
    n = len(x)
    if n == 0:
        return []
    by_interval: dict[int, list[SpecialPoint]] = {}
    for sp in curve.special:
        if sp.located and sp.changes_stability and 0 <= sp.index < n - 1:
            by_interval.setdefault(sp.index, []).append(sp)
    out = []
    cur_x, cur_y, cur_st = [x[0]], [y[0]], bool(st[0])
    for i in range(n - 1):
        splits = sorted(by_interval.get(i, []), key=lambda p: abs(p.x - x[i]))
        if splits:
            state = bool(st[i])
            for p in splits:
                cur_x.append(p.x)
                cur_y.append(p.y)
                out.append({"x": np.array(cur_x), "y": np.array(cur_y), "stable": cur_st})
                state = not state
                cur_x, cur_y, cur_st = [p.x], [p.y], state
            cur_x.append(x[i + 1])
            cur_y.append(y[i + 1])
            cur_st = bool(st[i + 1]) if len(cur_x) == 2 else cur_st
            continue
        if bool(st[i + 1]) != bool(st[i]):
            out.append({"x": np.array(cur_x), "y": np.array(cur_y), "stable": cur_st})
            out.append({"x": np.array([x[i], x[i + 1]]), "y": np.array([y[i], y[i + 1]]), "stable": None})
            cur_x, cur_y, cur_st = [x[i + 1]], [y[i + 1]], bool(st[i + 1])
            continue
        cur_x.append(x[i + 1])
        cur_y.append(y[i + 1])
    out.append({"x": np.array(cur_x), "y": np.array(cur_y), "stable": cur_st})
    return [s for s in out if len(s["x"]) >= 2 or s["stable"] is None] or [out[-1]]


def _axes(ax, size=(5.0, 3.6)):
    if ax is None:
        import matplotlib.pyplot as plt  # headless machines fall back to Agg by themselves

        fig, ax = plt.subplots(figsize=size, constrained_layout=True)
        return fig, ax
    return ax.figure, ax


# --- drawing --------------------------------------------------------------------------------------------------------
def bifurcation_diagram(source, y=None, ax=None, title: str | None = None, color: str = "k",
                        label: str | None = None, annotate: bool = True):
    """A bifurcation diagram: ``y`` over the continued parameter, stable solid, unstable dashed, every special
    point marked and labelled by kind.

    Parameters
    ----------
    source : a :class:`Curve`, or anything :func:`as_curve` adapts (an engine Branch, a ContinuationResult, a
        ``flycas continue --out`` Dataset); or a list of them, drawn on the same axes
    y : the quantity (see the adapters; default max|mu|)
    ax : matplotlib Axes to draw on (default: a new figure)
    color, label : the branch's colour and legend label
    annotate : write each special point's label (LP, PD, NS, BP, HB) beside it

    Returns
    -------
    matplotlib.figure.Figure
        Its lines carry gids: 'branch-stable', 'branch-unstable', 'branch-unresolved' and 'special-<kind>'.
    """
    sources = source if isinstance(source, (list, tuple)) else [source]
    fig, ax = _axes(ax)
    seen = set()
    curves = [as_curve(s, y) for s in sources]
    colours = [color] if len(curves) == 1 else [f"C{k}" for k in range(len(curves))]
    for k, (c, col) in enumerate(zip(curves, colours)):
        for seg in segments(c):
            style = {True: "-", False: "--", None: ":"}[seg["stable"]]
            gid = {True: "branch-stable", False: "branch-unstable", None: "branch-unresolved"}[seg["stable"]]
            lab = None
            if seg["stable"] is None and "unres" not in seen:
                lab, _ = "stability changes (not located)", seen.add("unres")
            ax.plot(seg["x"], seg["y"], style, color=("0.55" if seg["stable"] is None else col), lw=1.4,
                    gid=gid, label=lab)
        if label or c.label:
            ax.plot([], [], "-", color=col, label=label or c.label)
        span = max(float(np.ptp(c.x)) if len(c.x) else 0.0, 1e-300)
        for j, sp in enumerate(c.special):
            # labels of points closer than 3 % of the branch's extent are stacked, not drawn over each other
            stack = sum(abs(q.x - sp.x) < 0.03 * span for q in c.special[:j])
            lab = None
            if sp.kind not in seen:
                seen.add(sp.kind)
                lab = f"{KIND_NAMES.get(sp.kind, sp.kind)} ({sp.label})" + ("" if sp.located else ", bracketed")
            ax.plot([sp.x], [sp.y], _MARKERS.get(sp.kind, "o"), ms=6, mfc=_COLOURS.get(sp.kind, "C3") if sp.located
                    else "w", mec=_COLOURS.get(sp.kind, "C3"), ls="none", gid=f"special-{sp.kind}", label=lab,
                    zorder=5)
            if annotate:
                ax.annotate(sp.label, (sp.x, sp.y), xytext=(4, 4 + 9 * stack), textcoords="offset points", fontsize=7,
                            color=_COLOURS.get(sp.kind, "C3"))
    c0 = curves[0]
    ax.plot([], [], "-", color="0.3", label="stable")
    ax.plot([], [], "--", color="0.3", label="unstable")
    if c0.quantity == "max_abs_multiplier":
        ax.axhline(1.0, color="0.7", lw=0.6, zorder=0)
    ax.set_xlabel(_label(c0.parameter, c0.unit))
    ax.set_ylabel(_label(c0.quantity, c0.quantity_unit))
    ax.legend(fontsize=7, framealpha=0.7)
    if title:
        ax.set_title(title)
    return fig


def multiplier_diagram(source, ax=None, title: str | None = None, cmap: str = "viridis"):
    """The multipliers of every point of a branch in the complex plane, coloured by the parameter, with the unit
    circle and the critical multipliers of the special points (marked by kind).  ``source``: as for
    :func:`bifurcation_diagram` (one branch).  Returns the figure."""
    c = as_curve(source)
    if c.multipliers is None:
        raise FlycasError("multiplier_diagram: the source carries no multipliers")
    fig, ax = _axes(ax, (4.8, 4.2))
    t = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(t), np.sin(t), "k-", lw=0.8, gid="unit-circle")
    M = np.asarray(c.multipliers)
    X = np.repeat(c.x[:, None], M.shape[1], axis=1)
    ok = np.isfinite(M)
    sc = ax.scatter(M.real[ok], M.imag[ok], c=X[ok], s=8, cmap=cmap, zorder=3)
    fig.colorbar(sc, ax=ax, label=_label(c.parameter, c.unit))
    seen = set()
    for sp in c.special:
        if not sp.critical:
            continue
        crit = np.asarray(sp.critical, dtype=complex)
        lab = None if sp.kind in seen else f"{KIND_NAMES.get(sp.kind, sp.kind)} ({sp.label})"
        seen.add(sp.kind)
        ax.plot(crit.real, crit.imag, _MARKERS.get(sp.kind, "o"), ms=8, mfc="none", mec=_COLOURS.get(sp.kind, "C3"),
                mew=1.5, ls="none", label=lab, zorder=4)
    ax.set_aspect("equal")
    ax.set_xlabel("Re μ")
    ax.set_ylabel("Im μ")
    if seen:
        ax.legend(fontsize=7, loc="upper left", framealpha=0.7)
    if title:
        ax.set_title(title)
    return fig


# --- sweep maps -----------------------------------------------------------------------------------------------------
def _sweep_dims(ds) -> tuple[str, ...]:
    return tuple(ds["max_abs_multiplier"].dims if "max_abs_multiplier" in ds else ds["success"].dims)


def _actuator_unit(ds) -> str | None:
    try:
        ctl = json.loads(ds.attrs.get("spec", "{}")).get("controller")
    except (ValueError, TypeError):
        return None
    return ctl.get("actuator_unit") if isinstance(ctl, dict) else None


def default_variable(ds) -> str:
    """The variable a sweep map shows by default: max|mu| for a controller map (an axis is a controller
    parameter: the climb speed does not change with the gains), else the mean climb speed."""
    return "max_abs_multiplier" if any(d.startswith("controller_") for d in _sweep_dims(ds)) else "mean_vz"


def _map_variables(ds) -> list[str]:
    dims = set(_sweep_dims(ds))
    return [v for v in ds.data_vars if set(ds[v].dims) == dims and v != "success"]


def _masked(ds, var) -> np.ndarray:
    dims = _sweep_dims(ds)
    v = ds[var].transpose(*dims).values.astype(float)
    ok = ds["success"].transpose(*dims).values.astype(bool) if "success" in ds else np.ones(v.shape, bool)
    return np.where(ok, v, np.nan)


def _var_label(ds, var, act) -> str:
    unit = user_unit(ds[var].attrs.get("units", ""), act)
    if var in _PRETTY:
        return _label(var, unit)
    long = ds[var].attrs.get("long_name", var)
    return f"{var} ({unit})" if unit else long if len(long) < 40 else var


def sweep_map(ds, var: str | None = None, ax=None, title: str | None = None, cmap: str = "viridis"):
    """Any variable of a ``flycas sweep`` file over its axes, with the stable region max|mu| < 1 marked.

    Two axes: filled contours of ``var`` (colourbar in its user unit), the stable region hatched and outlined by
    the contour max|mu| = 1 (gid 'stability-boundary'), labelled.  One axis: ``var`` over it, stable points
    solid and the stable intervals shaded.  Axes and colourbar in user units (a controller gain's actuator unit A
    read from the file).  ``var``: default :func:`default_variable`.  Returns the figure.
    """
    var = default_variable(ds) if var is None else var
    names = _map_variables(ds)
    if var not in names:
        raise FlycasError(f"--var {var}: not a variable of this sweep (variables: {', '.join(names)})")
    dims = _sweep_dims(ds)
    act = _actuator_unit(ds)
    v = _masked(ds, var)
    mu = _masked(ds, "max_abs_multiplier")
    fig, ax = _axes(ax, (5.2, 3.9))
    if len(dims) == 2:
        outer, inner = dims
        xv, yv = ds[inner].values.astype(float), ds[outer].values.astype(float)
        finite = v[np.isfinite(v)]
        if finite.size and np.ptp(finite) <= 1e-9 * max(1.0, np.max(np.abs(finite))):
            ax.text(0.5, 1.02, f"{var} is constant here ({np.mean(finite):.6g})", transform=ax.transAxes,
                    ha="center", fontsize=7)
        cf = ax.contourf(xv, yv, v, levels=21, cmap=cmap)
        cf.set_gid("map")
        fig.colorbar(cf, ax=ax, label=_var_label(ds, var, act))
        if np.nanmin(mu) < 1.0 < np.nanmax(mu):
            hatch = ax.contourf(xv, yv, mu, levels=[np.nanmin(mu) - 1.0, 1.0], colors="none", hatches=["//"])
            hatch.set_gid("stable-region")
            cs = ax.contour(xv, yv, mu, levels=[1.0], colors="w", linewidths=1.6)
            cs.set_gid("stability-boundary")
            ax.contour(xv, yv, mu, levels=[1.0], colors="k", linewidths=0.6)
        from matplotlib.patches import Patch

        handles = [Patch(facecolor="none", edgecolor="0.2", hatch="//", label="stable, max|μ| < 1")]
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="w", lw=1.6, path_effects=None, label="max|μ| = 1"))
        if "boundary_value" in ds and ds.sizes.get("crossing", 0):
            ax.plot(ds["boundary_value"].values, ds["boundary_outer"].values, "o", ms=3, mfc="w", mec="r",
                    gid="boundary-located")
            handles.append(Line2D([], [], ls="none", marker="o", ms=3, mfc="w", mec="r", label="|μ| = 1 (located)"))
        leg = ax.legend(handles=handles, fontsize=7, loc="best", framealpha=0.75)
        leg.get_frame().set_facecolor("0.85")
        ax.set_xlabel(_label(inner, user_unit(ds[inner].attrs.get("units", ""), act)))
        ax.set_ylabel(_label(outer, user_unit(ds[outer].attrs.get("units", ""), act)))
    elif len(dims) == 1:
        (d,) = dims
        xv = ds[d].values.astype(float)
        stable = mu < 1
        ax.plot(xv, v, "-", color="0.5", lw=0.8)
        ax.plot(xv[stable], v[stable], "o", ms=3, color="tab:blue", label="stable, max|μ| < 1")
        ax.plot(xv[~stable], v[~stable], "o", ms=3, color="tab:red", label="unstable")
        for lo, hi in _runs(xv, stable):
            ax.axvspan(lo, hi, color="tab:blue", alpha=0.12, lw=0, gid="stable-region")
        ax.set_xlabel(_label(d, user_unit(ds[d].attrs.get("units", ""), act)))
        ax.set_ylabel(_var_label(ds, var, act))
        ax.legend(fontsize=7)
    else:
        raise FlycasError(f"a sweep map needs one or two axes; this file has {len(dims)}")
    if title:
        ax.set_title(title)
    return fig


def _runs(x, mask):
    """(lo, hi) of the runs of True in mask along x."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if (not m or i == len(mask) - 1) and start is not None:
            end = i if m else i - 1
            out.append((x[start], x[end]))
            start = None
    return out


def two_parameter_curve(source) -> TwoParameterCurve:
    """The two-parameter curve of a source: a ``flycas continue --out`` Dataset with a curve, a ContinuationResult
    with one, an engine Branch of a bifurcation curve (``branch.kind``), or a TwoParameterCurve."""
    if isinstance(source, TwoParameterCurve):
        return source
    if _is_engine_branch(source):
        if source.kind is None or len(source.parameters) < 2:
            raise FlycasError("two_parameter_curve: this Branch is not a curve of bifurcations in two parameters")
        a, b = source.parameters[:2]
        return TwoParameterCurve(source.kind, a, b, source.values(a), source.values(b),
                                 KIND_NAMES.get(source.kind, source.kind))
    if _is_result(source):
        names = source.curve_names
        if not names:
            raise FlycasError("two_parameter_curve: this continuation computed no curve")
        specs = _fly_units()
        vals = [np.array([s.params[specs[n].field] / specs[n].scale for s in source.curve]) for n in names]
        return TwoParameterCurve(source.spec.curve, names[0], names[1], vals[0], vals[1],
                                 KIND_NAMES.get(source.spec.curve, source.spec.curve))
    if hasattr(source, "attrs") and "curve_kind" in source.attrs and source.attrs["curve_kind"]:
        names = [v[len("curve_"):] for v in source.data_vars if source[v].dims == ("curve_point",)
                 and v[len("curve_"):] in _fly_units()]
        first = source.attrs["continued_parameter"]
        second = [n for n in names if n != first]
        if first not in names or not second:
            raise FlycasError("two_parameter_curve: the file's curve lacks its parameters")
        kind = source.attrs["curve_kind"]
        return TwoParameterCurve(kind, first, second[0], source[f"curve_{first}"].values,
                                 source[f"curve_{second[0]}"].values, KIND_NAMES.get(kind, kind))
    raise FlycasError(f"two_parameter_curve: cannot read a curve from a {type(source).__name__}")


def two_parameter_diagram(ds, curves: Sequence = (), var: str | None = None, ax=None, title: str | None = None):
    """A sweep map (:func:`sweep_map` of ``var``) with continued curves of bifurcations on it, each matched to the
    map's axes by its parameters' names (drawn in whichever order the map has them).  Returns the figure."""
    fig = sweep_map(ds, var=var, ax=ax, title=title)
    ax = fig.axes[0] if ax is None else ax
    dims = _sweep_dims(ds)
    if len(dims) != 2:
        raise FlycasError("two_parameter_diagram needs a two-axis sweep")
    outer, inner = dims
    xlim, ylim = ax.get_xlim(), ax.get_ylim()
    for k, src in enumerate(curves):
        c = two_parameter_curve(src)
        if {c.x_name, c.y_name} != {outer, inner}:
            raise FlycasError(f"curve in ({c.x_name}, {c.y_name}) does not match the map's axes ({inner}, {outer})")
        xs, ys = (c.x, c.y) if c.x_name == inner else (c.y, c.x)
        ax.plot(xs, ys, "-", color=("r", "m", "c", "y")[k % 4], lw=1.1, gid=f"curve-{c.kind}",
                label=f"{c.label} curve (continued)")
    ax.set_xlim(xlim)
    ax.set_ylim(ylim)
    handles, labels = ax.get_legend_handles_labels()
    old = ax.get_legend()
    if old is not None:
        handles = list(old.legend_handles) + handles
        labels = [t.get_text() for t in old.get_texts()] + labels
    ax.legend(handles, labels, fontsize=7, framealpha=0.75)
    return fig


# --- branches of equilibria and the cycles born at their Hopf points (issue 26) ------------------------------------
EQUILIBRIUM_LABELS = {"fold": "LP", "hopf": "HB", "branch_point": "BP", "neutral_saddle": "NSd", "unknown": "?"}
"""Short labels of the special points of a branch of equilibria (AUTO's LP, HB, BP; 'NSd' a neutral saddle, which
is not a bifurcation; '?' an event the counts saw but could not tell apart)."""


def _is_equilibrium_branch(obj) -> bool:
    from .periodic import EquilibriumBranch

    return isinstance(obj, EquilibriumBranch)


def _equilibrium_values(X, state_names, y) -> tuple[np.ndarray, str]:
    """y of equilibria X (n, ns): 'norm' (the Euclidean norm |x|), a state's name, or a function of the state."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if y is None or y == "norm":
        return np.linalg.norm(X, axis=1), "norm"
    if callable(y):
        return np.array([float(y(x)) for x in X]), getattr(y, "__name__", "y")
    if y in state_names:
        return X[:, list(state_names).index(y)], y
    raise FlycasError(f"y = {y!r}: expected 'norm', a state ({', '.join(state_names)}) or a function of the state")


def curve_from_equilibrium_branch(branch, y=None) -> Curve:
    """The :class:`Curve` of a :class:`flycas.periodic.EquilibriumBranch`: y 'norm' (default, |x|), a state's
    name, or a function of the state vector; stable where every eigenvalue has Re < 0; its folds (LP), Hopf points
    (HB), branch points (BP) and neutral saddles (NSd) as special points (unlocated ones drawn hollow, at the
    bracket's midpoint)."""
    X = branch.states
    yy, qname = _equilibrium_values(X, branch.state_names, y)
    x = branch.values(branch.parameter)
    special = []
    for e in branch.bifurcations:
        if e.located:
            ex, ey = float(e.value), float(_equilibrium_values(e.x, branch.state_names, y)[0][0])
        else:
            ex = float(e.estimate)
            ey = float(np.interp(ex, *_monotone(x[e.index: e.index + 2], yy[e.index: e.index + 2])))
        crit = (1j * e.omega, -1j * e.omega) if e.kind == "hopf" else (e.omega, -e.omega) \
            if e.kind == "neutral_saddle" else (0.0,) if e.kind in ("fold", "branch_point") else ()
        special.append(SpecialPoint(e.kind, EQUILIBRIUM_LABELS.get(e.kind, e.kind[:2].upper()), ex, ey,
                                    int(e.index), bool(e.located), bool(e.changes_stability), crit))
    return Curve(branch.parameter, "", qname, "", x, yy, branch.stable, tuple(special), None, label="equilibria")


register_adapter(_is_equilibrium_branch, curve_from_equilibrium_branch)


def _cycle_norm(sol) -> float:
    """The orbit's L2 norm sqrt((1/T) int |x|^2 dt) (AUTO's), by the transcription's quadrature; |x*| at zero
    amplitude, so that a branch of cycles meets its equilibrium at the Hopf point."""
    _, X, w = sol.quadrature_samples()
    return float(np.sqrt(np.sum(w * np.sum(np.asarray(X) ** 2, axis=1))))


def cycle_curve(cycles, y=None, hopf=None, which: str = "max") -> Curve:
    """The :class:`Curve` of a branch of cycles in the quantity of an equilibrium diagram: y 'norm' (default: the
    L2 norm over the orbit) or a state's name (its ``which`` = 'max' or 'min' over the orbit), starting at ``hopf``
    (a HopfPoint: the equilibrium where the cycles are born) so that the two branches join."""
    if which not in ("max", "min"):
        raise FlycasError(f"which = {which!r}: expected 'max' or 'min'")
    names = cycles.ode.state_names
    if y is None or y == "norm":
        qy, qname = _cycle_norm, "norm"
    elif y in names:
        qy, qname = f"{which}:{y}", y
    else:
        raise FlycasError(f"y = {y!r}: expected 'norm' or a state ({', '.join(names)})")
    c = curve_from_branch(cycles, y=qy)
    if hopf is None or not len(c.x):
        return Curve(c.parameter, c.unit, qname, "", c.x, c.y, c.stable, c.special, c.multipliers, label="cycles")
    h_y = float(_equilibrium_values(hopf.x, hopf.state_names, "norm" if qname == "norm" else y)[0][0])
    special = tuple(SpecialPoint(s.kind, s.label, s.x, s.y, s.index + 1 if s.index >= 0 else -1, s.located,
                                 s.changes_stability, s.critical) for s in c.special)
    return Curve(c.parameter, c.unit, qname, "", np.r_[hopf.value, c.x], np.r_[h_y, c.y], np.r_[c.stable[0], c.stable],
                 special, None, label="cycles")


def equilibrium_diagram(branch, cycles=(), y=None, ax=None, title: str | None = None, annotate: bool = True):
    """The bifurcation diagram of a branch of equilibria joined to the branches of cycles born at its Hopf points:
    ``y`` over the parameter -- 'norm' (default; |x| of the equilibria, the L2 norm of the cycles) or a state (the
    equilibria's value, the cycles' maximum and minimum) -- stable solid, unstable dashed, special points labelled
    (:func:`bifurcation_diagram` draws each curve).

    Parameters
    ----------
    branch : a :class:`flycas.periodic.EquilibriumBranch`
    cycles : Branches of cycles (:func:`flycas.periodic.cycles_from_hopf`), each joined at the Hopf point of
        ``branch`` it starts nearest to
    y, ax, title, annotate : as for :func:`bifurcation_diagram`

    Returns
    -------
    matplotlib.figure.Figure (lines with the gids of :func:`bifurcation_diagram`)
    """
    fig, ax = _axes(ax)
    eq_curve = curve_from_equilibrium_branch(branch, y)
    bifurcation_diagram(eq_curve, ax=ax, color="k", label="equilibria", annotate=annotate)
    hopfs = branch.hopf_points
    for k, cyc in enumerate(cycles):
        hopf = None
        if hopfs and len(cyc.points):
            start = cyc.points[0].params[branch.parameter]
            hopf = min(hopfs, key=lambda h: abs(h.value - start))
        col = f"C{k}"
        label = f"cycles{'' if len(cycles) == 1 else f' {k + 1}'}"
        bifurcation_diagram(cycle_curve(cyc, y, hopf, "max"), ax=ax, color=col, label=label, annotate=annotate)
        if y is not None and y != "norm":
            bifurcation_diagram(cycle_curve(cyc, y, hopf, "min"), ax=ax, color=col, annotate=False)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(list(unique.values()), list(unique.keys()), fontsize=7, framealpha=0.7)
    ax.set_ylabel(eq_curve.quantity if y is None or y == "norm" else y)
    if title:
        ax.set_title(title)
    return fig
