"""Problem files of kind ``"equilibrium"``: a study of any autonomous ODE from its equilibria, for ``flycas continue``.

Where AUTO, MatCont and BifurcationKit.jl start: an equilibrium, continued in one parameter, its folds and Hopf
points located, and the branches of cycles born at the Hopf points.  The file (validated completely before any
computation, with the nearest valid key suggested for a typo)::

    kind = "equilibrium"
    description = "The Brusselator: a supercritical Hopf point at b = 1 + a^2"

    [ode]                                # either expressions in the states and parameters ...
    states = ["u", "v"]
    rhs = ["a - (b + 1) * u + u^2 * v", "b * u - u^2 * v"]
    state_scale = [1.0, 1.0]             # optional typical magnitudes
    # ... or a Python callable returning a PeriodicODE.autonomous (its parameters named in [params]):
    # function = "flycas.periodic.examples:brusselator_fd"     (or "models.py:my_ode", relative to this file)

    [params]                             # every parameter of the ODE (those of a function's ODE with defaults
    a = 1.0                              # may be left out)
    b = 1.5

    [equilibrium]
    guess = [1.0, 1.5]                   # or { u = 1.0, v = 1.5 }
    tol = 1e-12                          # bound on the measured scaled residual

    [continuation]
    parameter = "b"
    stop = 3.0
    max_steps = 200
    detect = ["fold", "hopf", "branch_point"]      # and/or "neutral_saddle"

    [cycles]                             # optional: the cycles born at the located Hopf points
    stop = 2.5                           # on the side where they exist
    max_steps = 100
    amplitude = 0.02                     # the first cycle's RMS in scaled states
    intervals = 40                       # collocation mesh (Gauss-Legendre, degree points per interval)
    degree = 4

:func:`run_equilibrium_problem` runs it and returns an :class:`EquilibriumStudy` (plain data, ``to_dict``).
The expression language is :mod:`flycas.ode_expressions`; a ``function`` is imported and called without
arguments -- it is code of the file's author, run as such.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import math
import pathlib
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

from .errors import FlycasError
from .schema import NUMBER, Key, validate_table

__all__ = ["KIND", "SCHEMA", "EquilibriumProblem", "EquilibriumStudy", "parse_equilibrium_problem",
           "run_equilibrium_problem"]

KIND = "equilibrium"
EVENT_KINDS = ("fold", "hopf", "branch_point", "neutral_saddle")


def _range(lo, hi, integer=False, open_lo=False):
    def check(v):
        ok = math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi
        what = "an integer" if integer else "a number"
        return None if ok else f"{what} in {'(' if open_lo else '['}{lo:g}, {hi:g}]"
    return check


def _finite(v):
    return None if math.isfinite(v) else "a finite number"


def _string_list(v):
    return None if v and all(isinstance(x, str) for x in v) else "a non-empty list of strings"


def _numbers(v):
    ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    return None if ok else "a list of finite numbers"


def _pair(v):
    return None if len(v) == 2 and _numbers(v) is None and v[0] < v[1] else "[lo, hi] with finite lo < hi"


def _kinds(v):
    for x in v:
        if x not in EVENT_KINDS:
            close = difflib.get_close_matches(str(x), EVENT_KINDS, n=1)
            return (f"a list of event kinds among {', '.join(EVENT_KINDS)}; {x!r} is not one"
                    + (f" (did you mean {close[0]!r}?)" if close else ""))
    return None


def _function_spec(v):
    return None if v.count(":") == 1 and all(v.split(":")) else "'module:callable' or 'file.py:callable'"


def _hopf_choice(v):
    if v == "all":
        return None
    if isinstance(v, list) and v and all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < 1000
                                         for i in v):
        return None
    return "'all' or a list of indices (0, 1, ...) of the located Hopf points, in the order met"


def _one_of(*values):
    def check(v):
        return None if v in values else "one of " + ", ".join(repr(x) for x in values)
    return check


SCHEMA: dict[str, dict[str, Key]] = {
    "": {
        "kind": Key(str, "what the file describes: 'equilibrium' here", _one_of(KIND), required=True),
        "description": Key(str, "free text"),
    },
    "ode": {
        "states": Key(list, "the state names (with rhs)", _string_list),
        "rhs": Key(list, "one expression per state in the states and parameters (flycas.ode_expressions)",
                   _string_list),
        "function": Key(str, "a callable returning a PeriodicODE.autonomous: 'module:callable' or 'file.py:callable'",
                        _function_spec),
        "state_scale": Key((list, dict), "typical magnitudes of the states (with rhs)"),
        "param_scale": Key((list, dict), "typical magnitudes of the parameters (with rhs)"),
    },
    "equilibrium": {
        "guess": Key((list, dict), "the starting equilibrium's guess: a list in state order or {state = value}",
                     required=True),
        "tol": Key(NUMBER, "bound on the measured scaled residual max |f_i| / scale_i", _range(0, 1e-2, open_lo=True)),
        "max_iter": Key(int, "Newton iteration limit", _range(1, 10000, integer=True)),
    },
    "continuation": {
        "parameter": Key(str, "the continued parameter", required=True),
        "stop": Key(NUMBER, "where the branch ends", _finite),
        "bounds": Key(list, "[lo, hi]: the branch also ends where the parameter leaves them", _pair),
        "direction": Key(int, "+1 or -1: the sign of the parameter's first change", _one_of(1, -1)),
        "max_steps": Key(int, "step limit of the branch", _range(1, 1000000, integer=True)),
        "step": Key(NUMBER, "first arclength step (scaled states and parameter)", _range(0, 10, open_lo=True)),
        "min_step": Key(NUMBER, "smallest arclength step", _range(0, 10, open_lo=True)),
        "max_step": Key(NUMBER, "largest arclength step", _range(0, 10, open_lo=True)),
        "detect": Key(list, "event kinds to locate", _kinds),
        "user_values": Key(list, "parameter values landed on exactly", _numbers),
    },
    "cycles": {
        "hopf": Key((str, list), "which located Hopf points to start from", _hopf_choice),
        "stop": Key(NUMBER, "where each branch of cycles ends", _finite),
        "max_steps": Key(int, "step limit of each branch of cycles", _range(1, 1000000, integer=True)),
        "amplitude": Key(NUMBER, "the first cycle's RMS deviation from the equilibrium, scaled states",
                         _range(0, 1, open_lo=True)),
        "intervals": Key(int, "collocation intervals per period", _range(1, 2000, integer=True)),
        "degree": Key(int, "collocation points per interval (Gauss-Legendre)", _range(1, 9, integer=True)),
        "step": Key(NUMBER, "first arclength step", _range(0, 10, open_lo=True)),
        "max_step": Key(NUMBER, "largest arclength step", _range(0, 10, open_lo=True)),
        "user_values": Key(list, "parameter values landed on exactly", _numbers),
    },
}
SECTIONS = tuple(s for s in SCHEMA if s) + ("params",)


def _validate(source: str, section: str, table: Mapping[str, Any]) -> dict[str, Any]:
    return validate_table(source, section, table, SCHEMA[section])


def _load_function(spec: str, source: str):
    module, _, attr = spec.partition(":")
    where = f"{source}: [ode] function = {spec!r}"
    if module.endswith(".py"):
        path = pathlib.Path(module)
        if not path.is_absolute():
            path = pathlib.Path(source).resolve().parent / path
        if not path.is_file():
            raise FlycasError(f"{where}: no such file {path}")
        spec_ = importlib.util.spec_from_file_location(f"flycas_user_{path.stem}", path)
        mod = importlib.util.module_from_spec(spec_)
        spec_.loader.exec_module(mod)
    else:
        try:
            mod = importlib.import_module(module)
        except ImportError as err:
            raise FlycasError(f"{where}: cannot import {module!r} ({err})") from None
    fn = getattr(mod, attr, None)
    if not callable(fn):
        raise FlycasError(f"{where}: {module} has no callable {attr!r}")
    return fn


def _build_ode(source: str, ode_tab: Mapping[str, Any], param_names: list[str]):
    from .periodic import PeriodicODE

    if "function" in ode_tab:
        extra = set(ode_tab) - {"function"}
        if extra:
            raise FlycasError(f"{source}: [ode] {sorted(extra)[0]!r} applies to an ODE given by rhs, not by a "
                              "function (set it in the function)")
        ode = _load_function(ode_tab["function"], source)()
        if not isinstance(ode, PeriodicODE) or not ode.autonomous_kind:
            raise FlycasError(f"{source}: [ode] function = {ode_tab['function']!r} must return a "
                              f"PeriodicODE.autonomous, returned {type(ode).__name__}")
        return ode
    if "rhs" not in ode_tab or "states" not in ode_tab:
        raise FlycasError(f"{source}: [ode] needs states and rhs (one expression per state), or a function")
    from .ode_expressions import ode_from_expressions

    return ode_from_expressions(ode_tab["states"], param_names, ode_tab["rhs"],
                                state_scale=ode_tab.get("state_scale"), param_scale=ode_tab.get("param_scale"),
                                name=pathlib.Path(source).stem or "ode", where=f"{source}: [ode] rhs",
                                all_params_used=True)


@dataclass(frozen=True)
class EquilibriumProblem:
    """A validated problem file of kind 'equilibrium' (module docstring)."""

    source: str
    description: str
    ode: Any = field(repr=False)
    params: dict
    guess: Any
    equilibrium: dict
    continuation: dict
    cycles: dict | None
    kind: str = KIND

    def with_overrides(self, overrides: Mapping[str, float]) -> "EquilibriumProblem":
        """A copy with parameters replaced (``--set name=value``, names of the ODE's parameters)."""
        for name in overrides:
            if name not in self.ode.param_names:
                close = difflib.get_close_matches(name, self.ode.param_names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise FlycasError(f"--set {name}: not a parameter of {self.source}{hint} (parameters: "
                                  f"{', '.join(self.ode.param_names)})")
        new = dict(self.params, **{k: float(v) for k, v in overrides.items()})
        return replace(self, params=new)

    def with_continuation(self, parameter: str | None = None, stop: float | None = None) -> "EquilibriumProblem":
        """A copy continued in another ``parameter`` and/or to another ``stop`` (``flycas continue --parameter
        --stop``); None keeps the file's."""
        if parameter is None and stop is None:
            return self
        co = dict(self.continuation)
        if parameter is not None:
            if parameter not in self.ode.param_names:
                close = difflib.get_close_matches(parameter, self.ode.param_names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise FlycasError(f"--parameter {parameter}: not a parameter of {self.source}{hint} (parameters: "
                                  f"{', '.join(self.ode.param_names)})")
            if parameter != co["parameter"]:
                co = {k: v for k, v in co.items() if k not in ("stop", "bounds", "user_values", "direction")}
            co["parameter"] = parameter
        if stop is not None:
            if stop == self.params[co["parameter"]]:
                raise FlycasError(f"--stop {stop:g}: the branch starts there ({co['parameter']} = {stop:g})")
            co["stop"] = float(stop)
            co.pop("direction", None)
        return replace(self, continuation=co)

    def options(self, section: dict):
        from .periodic import ContinuationOptions

        kw = {k: float(section[k]) for k in ("step", "min_step", "max_step") if k in section}
        try:
            return ContinuationOptions(**kw)
        except ValueError as err:
            raise FlycasError(f"{self.source}: {err}") from None


def parse_equilibrium_problem(doc: Mapping[str, Any], source: str = "<problem>") -> EquilibriumProblem:
    """Validate a parsed TOML document of kind 'equilibrium' and build its ODE (raises FlycasError naming the key)."""
    for name, value in doc.items():
        if isinstance(value, dict) and name not in SECTIONS:
            close = difflib.get_close_matches(name, SECTIONS, n=1, cutoff=0.6)
            hint = f"; did you mean [{close[0]}]?" if close else f"; valid sections: {', '.join(SECTIONS)}"
            raise FlycasError(f"{source}: unknown section [{name}]{hint}")
    head = _validate(source, "", {k: v for k, v in doc.items() if not isinstance(v, dict)})
    for s in ("ode", "equilibrium", "continuation"):
        if s not in doc:
            raise FlycasError(f"{source}: kind = 'equilibrium' needs an [{s}] section")
    ode_tab = _validate(source, "ode", doc["ode"])
    ptab = doc.get("params", {})
    for k, v in ptab.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise FlycasError(f"{source}: [params] {k} = {v!r}: expected a finite number")
    ode = _build_ode(source, ode_tab, list(ptab))
    unknown = [k for k in ptab if k not in ode.param_names]
    if unknown:
        close = difflib.get_close_matches(unknown[0], ode.param_names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FlycasError(f"{source}: [params] {unknown[0]!r} is not a parameter of the ODE{hint} (parameters: "
                          f"{', '.join(ode.param_names)})")
    try:
        params = ode.param_dict(ode.param_vector({k: float(v) for k, v in ptab.items()}))
    except FlycasError as err:
        raise FlycasError(f"{source}: [params] {err}") from None
    eq = _validate(source, "equilibrium", doc["equilibrium"])
    from .periodic.equilibrium import state_vector

    try:
        guess = state_vector(ode, eq["guess"], "guess")
    except FlycasError as err:
        raise FlycasError(f"{source}: [equilibrium] {err}") from None
    co = _validate(source, "continuation", doc["continuation"])
    if co["parameter"] not in ode.param_names:
        close = difflib.get_close_matches(co["parameter"], ode.param_names, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise FlycasError(f"{source}: [continuation] parameter = {co['parameter']!r}: expected a parameter of the "
                          f"ODE ({', '.join(ode.param_names)}){hint}")
    lam0 = params[co["parameter"]]
    if "stop" in co and co["stop"] == lam0:
        raise FlycasError(f"{source}: [continuation] stop = {co['stop']!r}: the branch starts there")
    if "bounds" in co and not co["bounds"][0] <= lam0 <= co["bounds"][1]:
        raise FlycasError(f"{source}: [continuation] bounds = {co['bounds']!r}: the start "
                          f"{co['parameter']} = {lam0:g} lies outside them")
    if "stop" in co and "direction" in co and (co["stop"] - lam0) * co["direction"] < 0:
        raise FlycasError(f"{source}: [continuation] direction = {co['direction']} leads away from stop")
    cy = _validate(source, "cycles", doc["cycles"]) if "cycles" in doc else None
    prob = EquilibriumProblem(source=source, description=head.get("description", ""), ode=ode, params=params,
                              guess=guess, equilibrium=eq, continuation=co, cycles=cy)
    prob.options(co)
    if cy is not None:
        prob.options(cy)
    return prob


# --- running a study ---------------------------------------------------------------------------------------------
@dataclass
class EquilibriumStudy:
    """The result of a problem of kind 'equilibrium': the starting equilibrium, its branch, and the branches of cycles
    from the located Hopf points (``cycles``: [(index of the Hopf point, Branch)]).

    success : every part ran as asked (the starting equilibrium converged, the branch ended as requested, every
    branch of cycles did); status, message; wall_time_s : {'equilibrium', 'branch', 'cycles', 'total'} seconds.
    """

    success: bool
    status: str
    message: str
    problem: EquilibriumProblem = field(repr=False)
    equilibrium: Any
    branch: Any = None
    cycles: list = field(default_factory=list)
    wall_time_s: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        def cycle_branch(i, b):
            name = b.parameters[0]
            pts = [{"params": dict(p.params), name: float(p.params[name]), "period": float(p.period),
                    "stable": bool(p.stable), "max_abs_multiplier": float(p.max_abs_multiplier),
                    "x0": [float(v) for v in p.x0], "residual": float(p.residual)} for p in b.points]
            return {"hopf_index": int(i), "success": bool(b.success), "status": b.status, "message": b.message,
                    "parameter": name, "points": pts, "bifurcations": [x.to_dict() for x in b.bifurcations],
                    "user_points": [{"value": float(u["value"]), "period": float(u["solution"].period)}
                                    for u in b.user_points], "wall_time_s": float(b.wall_time_s)}

        return {"kind": KIND, "source": self.problem.source, "success": bool(self.success), "status": self.status,
                "message": self.message, "equilibrium": self.equilibrium.to_dict(),
                "branch": None if self.branch is None else self.branch.to_dict(),
                "cycles": [cycle_branch(i, b) for i, b in self.cycles], "wall_time_s": dict(self.wall_time_s)}

    def summary(self) -> str:
        p = self.problem
        lines = [f"{p.source}: {p.description}" if p.description else p.source]
        eq = self.equilibrium
        pairs = [f"{n} = {v:.10g}" for n, v in zip(eq.state_names, eq.x)]
        state = ", ".join(pairs) if len(pairs) <= 6 else ", ".join(pairs[:3] + ["...", pairs[-1]])
        lines.append(f"  equilibrium: {state}  ({eq.message})")
        if not eq.success:
            lines.append(f"  FAILED: {self.message}")
            return "\n".join(lines)
        if self.branch is not None:
            lines += ["  " + s for s in self.branch.summary().splitlines()]
        for i, b in self.cycles:
            name = b.parameters[0]
            head = f"  cycles from Hopf point {i}: {b.message}"
            lines.append(head)
            if b.points:
                lam = [q.params[name] for q in b.points]
                per = [q.period for q in b.points]
                lines.append(f"    {len(b.points)} cycles, {name} from {lam[0]:.8g} to {lam[-1]:.8g}, period from "
                             f"{per[0]:.8g} to {per[-1]:.8g}; {'stable' if b.points[-1].stable else 'unstable'} at "
                             f"the end; {b.wall_time_s:.1f} s")
            for u in b.user_points:
                lines.append(f"    {name} = {u['value']:.10g}: period {u['solution'].period:.12g}")
        lines.append(f"  {self.message}; {self.wall_time_s.get('total', 0):.1f} s")
        return "\n".join(lines)


def run_equilibrium_problem(prob: EquilibriumProblem, *, backend: str | None = None, progress=None
                            ) -> EquilibriumStudy:
    """Run a problem of kind 'equilibrium': the equilibrium, its branch with events, the cycles from its Hopf points.

    ``progress(stage, record)`` is called per accepted point ('branch' with an Equilibrium, 'cycles' with a
    PeriodicSolution).  Solver failures are results (``success=False``), never exceptions."""
    from .periodic import Collocation, continue_equilibria, cycles_from_hopf, solve_equilibrium
    from .periodic.hopf_cycles import side

    t0 = time.perf_counter()
    times = {}
    ekw = {k: prob.equilibrium[k] for k in ("tol", "max_iter") if k in prob.equilibrium}
    eq = solve_equilibrium(prob.ode, prob.params, prob.guess, **ekw)
    times["equilibrium"] = time.perf_counter() - t0
    if not eq.success:
        times["total"] = time.perf_counter() - t0
        return EquilibriumStudy(False, "equilibrium_failed", f"the starting equilibrium did not converge: "
                                f"{eq.message}", prob, eq, wall_time_s=times)
    co = prob.continuation
    t1 = time.perf_counter()
    branch = continue_equilibria(
        prob.ode, eq, co["parameter"], stop=co.get("stop"), max_steps=co.get("max_steps", 200),
        bounds=None if "bounds" not in co else tuple(co["bounds"]), direction=co.get("direction"),
        options=prob.options(co), detect=tuple(co.get("detect", ("fold", "hopf", "branch_point"))),
        user_values=co.get("user_values"), tol=ekw.get("tol"),
        callback=None if progress is None else (lambda e: progress("branch", e)))
    times["branch"] = time.perf_counter() - t1
    cycles = []
    notes = []
    t2 = time.perf_counter()
    cy = prob.cycles
    if cy is not None and branch.success:
        hopfs = branch.hopf_points
        choice = cy.get("hopf", "all")
        chosen = list(range(len(hopfs))) if choice == "all" else list(choice)
        missing = [i for i in chosen if i >= len(hopfs)]
        if missing:
            notes.append(f"[cycles] hopf = {choice!r}: the branch located {len(hopfs)} Hopf point(s)")
        if not hopfs:
            notes.append("no Hopf point was located, so no cycles")
        tr = Collocation(cy.get("intervals", 40), cy.get("degree", 4))
        for i in [i for i in chosen if i < len(hopfs)]:
            hp = hopfs[i]
            if hp.criticality == "degenerate":
                notes.append(f"Hopf point {i} is degenerate (l1 = {hp.l1:.3g}): no cycles started")
                continue
            stop = cy.get("stop")
            if stop is not None and (stop - hp.value) * side(hp) <= 0:
                notes.append(f"Hopf point {i} ({hp.criticality}): [cycles] stop = {stop:g} lies on the side without "
                             "cycles")
                continue
            b = cycles_from_hopf(prob.ode, hp, stop=stop, max_steps=cy.get("max_steps", 100),
                                 amplitude=cy.get("amplitude", 0.02), transcription=tr, backend=backend,
                                 options=prob.options(cy), user_values=cy.get("user_values"),
                                 callback=None if progress is None else
                                 (lambda pt: progress("cycles", getattr(pt, "solution", pt))))
            cycles.append((i, b))
    times["cycles"] = time.perf_counter() - t2
    times["total"] = time.perf_counter() - t0
    ok = branch.success and not branch.unlocated and all(b.success for _, b in cycles) and not notes  # notes: parts not done
    parts = ["study complete" if ok else "study INCOMPLETE"]
    if not branch.success:
        parts.append(f"the branch failed: {branch.message}")
    for i, b in cycles:
        if not b.success:
            parts.append(f"the cycles from Hopf point {i} failed: {b.message}")
    if branch.unlocated:
        parts.append(f"{len(branch.unlocated)} event(s) of the branch not located")
    parts += notes
    status = "complete" if ok else ("branch_failed" if not branch.success else "incomplete")
    return EquilibriumStudy(ok, status, "; ".join(parts), prob, eq, branch, cycles, times)
