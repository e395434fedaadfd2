"""Problem files: TOML -> validated, typed :class:`Problem` -> solver objects.

A problem file is validated completely before any computation starts.  Every key is typed and carries its unit in
its name; unknown or misspelt keys, wrong types, out-of-range or non-finite values and missing required keys are
rejected with a :class:`~flycas.errors.FlycasError` naming the file, the key and what was expected (with the
nearest valid key for a typo).

Layout (every section optional except where a ``kind`` needs it)::

    kind = "orbit"                      # what the file describes: "orbit", "optimize", "sweep" or "continue"
                                        # ("equilibrium": a study of any ODE, flycas.equilibrium_problems)
    description = "..."

    [params]                            # any parameter by its user-facing name (see `flycas params`)
    hinge_height_mm = 1.0

    [trim]                              # free parameters and as many extra conditions
    free = ["stroke_amplitude_deg"]
    mean_vz = 0.0                       # m/s (mean_vx likewise)

    [transcription]
    method = "shooting"                 # or "collocation"
    intervals = 20
    steps = 8                           # RK4 steps per interval (shooting)
    degree = 4                          # collocation points per interval (collocation)
    scheme = "legendre"                 # or "radau" (collocation)

    [solver]
    name = "ipopt"                      # or "newton"
    tol = 1e-12
    max_iter = 200
    backend = "c"                       # or "vm", "auto"; default: "auto" when a C compiler is available

    [optimize]                          # kind = "optimize" only
    objective = "max_vz"                # or "min_A_b", "max_vz_fixed_power", "min_radius", "min_power_hover"
    design = ["hinge_height_mm"]        # with a [controller] also its gains, e.g. "controller_gain_pitch"
    bounds = { hinge_height_mm = [-2.0, 8.0] }
    sensitivities = ["stroke_amplitude_deg"]
    radius = 0.95                       # stability margin: every multiplier inside |mu| <= 0.95
    mean_vz = 0.0                       # hold the mean climb speed (hover); mean_vx likewise

    [sweep]                             # kind = "sweep" only; the last axis is the continuation axis
    max_halvings = 3
    [[sweep.axis]]
    name = "stroke_amplitude_deg"
    start = 50.0
    stop = 100.0
    num = 21                            # or: values = [50.0, 60.0, ...]
    [[sweep.axis]]
    name = "hinge_height_mm"
    start = -2.0
    stop = 8.0
    num = 41

    [continue]                          # kind = "continue" only: pseudo-arclength continuation
    parameter = "hinge_height_mm"       # the continued parameter; it starts at its [params] value
    stop = 8.0                          # where the branch ends (user units)
    max_steps = 200
    step = 0.05                         # first step, max_step, min_step: arclength (scaled parameter + orbit)
    detect = ["fold", "period_doubling", "neimark_sacker"]
    curve = "neimark_sacker"            # continue that bifurcation in a second parameter:
    curve_parameter = "stroke_amplitude_deg"
    curve_range = [50.0, 100.0]         #   both ways from the bifurcation to these ends
    curve_values = [60.0, 80.0]         #   values of it landed on exactly (reported)

    [floquet]
    method = "schur"                    # or "product"

    [model]
    n_span = 24                         # span quadrature points per wing

    [controller]                        # kind = "orbit" or "sweep": feedback on body pitch (flycas.control)
    actuator = "stroke_mean"            # or "wing_pitch_mean", "stroke_amplitude", "pause"
    controller_gain_pitch = 0.4         # A/deg (A: the actuator's unit, deg or ms)
    controller_gain_pitch_rate = 15.0   # A ms/deg
    controller_gain_pitch_integral = 0.0  # A/(deg ms)
    controller_gain_velocity_x = 0.0    # A/(m/s)
    controller_latency_beats = 1.0      # wing beats from sensing to acting
    controller_sensing_phase_deg = 0.0  # wing phase of the measurement
    roll_actuator = "stroke_amplitude_difference"  # 3-D control: roll and yaw actuators (flycas.control.actuators3d)
    yaw_actuator = "wing_pitch_difference"         #   or "stroke_mean_difference"
    controller_gain_roll = 1.0          # deg/deg; also _roll_rate (deg ms/deg), _roll_integral, _yaw, _yaw_rate, ...

    [kinematics] / [aero] / [body] / [scale]   # model structure: see flycas.problem_sections
    family = "fourier"                  # wing kinematics: "paper" (default), "fourier" (orders = [...]), "measured"

    [wing_pitch]                        # the wing-pitch joint (flycas.wing_pitch; docs/MODEL.md)
    joint = "passive"                   # "prescribed" (default), "passive" (psi a state, torsional spring of
                                        # [params] wing_pitch_stiffness_uNmm_rad, wing_pitch_rest_deg,
                                        # wing_pitch_damping_uNmm_ms_rad) or "driven" (the rest angle follows psi(t))
                                        # without [transcription] intervals: 64 (flycas.orbit.PITCH_TRANSCRIPTION)
"""

from __future__ import annotations

import difflib
import math
import pathlib
import tomllib
from dataclasses import dataclass, field

import numpy as np
from typing import Any, Mapping

from .errors import FlycasError
from .schema import NUMBER, Key, validate_table
from .model import ModelOptions
from .orbit import PITCH_TRANSCRIPTION, QUANTITIES, Condition, PeriodicProblem
from .periodic import Collocation, Ipopt, MultipleShooting, Newton
from .params import DESIGN_PARAMETERS, PARAM_NAMES, FlyParams, is_coefficient_name, is_design_parameter, spec
from .control.actuators import ACTUATORS
from .control.actuators3d import ROLL_ACTUATORS, YAW_ACTUATORS
from .control.controller import CONTROLLER_PARAMETERS, CONTROLLER_SPECS, Controller, controller_spec, \
    is_controller_parameter

__all__ = ["Problem", "load_problem", "parse_problem", "SCHEMA", "find_problem", "shipped_problems", "shipped_data"]

KINDS = ("orbit", "optimize", "sweep", "continue", "equilibrium")

_HINGE_PARAMETERS = ("wing_pitch_stiffness_uNmm_rad", "wing_pitch_rest_deg", "wing_pitch_damping_uNmm_ms_rad")
"""[params] that act only with [wing_pitch] joint = 'passive' or 'driven' (so setting them otherwise is an error)."""


def _int_range(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f"an integer in [{lo}, {hi}]"
    return check


def _float_range(lo, hi, open_lo=False):
    def check(v):
        if not math.isfinite(v):
            return f"a finite number in {'(' if open_lo else '['}{lo:g}, {hi:g}]"
        ok = (v > lo if open_lo else v >= lo) and v <= hi
        return None if ok else f"a number in {'(' if open_lo else '['}{lo:g}, {hi:g}]"
    return check


def _one_of(*values):
    def check(v):
        return None if v in values else "one of " + ", ".join(repr(x) for x in values)
    return check


def _finite(v):
    return None if math.isfinite(v) else "a finite number"


def _hint(name, valid) -> str:
    close = difflib.get_close_matches(str(name), list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _names_in(v, valid, what: str, distinct: bool = False, coefficients: bool = False):
    """None if v is a list of names from ``valid`` (or waveform coefficients, if allowed), else what was expected
    (with the nearest valid name)."""
    if not all(isinstance(x, str) for x in v):
        return "a list of parameter names"
    for x in v:
        if x not in valid and not (coefficients and is_coefficient_name(x)):
            return f"a list of {what}; {x!r} is not one{_hint(x, valid)}"
    if distinct and len(set(v)) != len(v):
        return "a list of distinct parameter names"
    return None


def _free_list(v):
    return _names_in(v, DESIGN_PARAMETERS, "parameter names that may be free", distinct=True, coefficients=True)


def _design_list(v):
    """Design variables of [optimize]: parameters that may be free, and (with a [controller]) its gains."""
    from .stability_design import GAIN_NAMES

    return _names_in(v, DESIGN_PARAMETERS + GAIN_NAMES, "design parameters (or controller gains)", distinct=True,
                     coefficients=True)


def _bounds_table(v):
    from .stability_design import GAIN_NAMES

    for name, b in v.items():
        if not (is_design_parameter(name) or name in GAIN_NAMES):
            return (f"a table of design parameter -> [lo, hi]; {name!r} is not a design parameter"
                    f"{_hint(name, DESIGN_PARAMETERS)}")
        if not (isinstance(b, list) and len(b) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                           and math.isfinite(x) for x in b) and b[0] < b[1]):
            return f"a table of design parameter -> [lo, hi] with finite lo < hi; {name} = {b!r}"
    return None


def _axes_list(v):
    if not (1 <= len(v) <= 2):
        return "one or two [[sweep.axis]] tables"
    for a in v:
        if not isinstance(a, dict):
            return "[[sweep.axis]] tables with name and values (or start, stop, num)"
        unknown = set(a) - {"name", "values", "start", "stop", "num"}
        if unknown:
            return f"axis keys among name, values, start, stop, num; unknown {sorted(unknown)[0]!r}"
        name = a.get("name")
        if not (is_design_parameter(name) or is_controller_parameter(name)):
            return (f"an axis name that is a parameter that may vary; {name!r} is not one"
                    f"{_hint(name, DESIGN_PARAMETERS + CONTROLLER_PARAMETERS)}")
        if "values" in a:
            if set(a) & {"start", "stop", "num"}:
                return f"either values or start/stop/num for axis {name}, not both"
            vals = a["values"]
            if not (isinstance(vals, list) and vals and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            and math.isfinite(x) for x in vals)):
                return f"a non-empty list of finite numbers for {name}.values"
        else:
            ok = all(isinstance(a.get(k), (int, float)) and not isinstance(a.get(k), bool) for k in ("start", "stop"))
            n = a.get("num")
            if not ok or not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 100000:
                return f"finite start, stop and an integer num in [1, 100000] for axis {name}"
            if not (math.isfinite(a["start"]) and math.isfinite(a["stop"]) and a["start"] < a["stop"] or n == 1):
                return f"finite start < stop for axis {name}"
    return None


def _param_list(v):
    return _names_in(v, PARAM_NAMES, "parameter names")


def _design_name(v):
    return None if v in DESIGN_PARAMETERS else \
        f"a parameter that may vary; {v!r} is not one{_hint(v, DESIGN_PARAMETERS)}"


def _kinds_list(v):
    from .periodic.bifurcation import KINDS as BIF

    for x in v:
        if x not in BIF:
            return f"a list of bifurcation kinds among {', '.join(BIF)}; {x!r} is not one{_hint(x, BIF)}"
    return None


def _curve_kind(v):
    kinds = ("fold", "period_doubling", "neimark_sacker")
    return None if v in kinds else f"one of {', '.join(repr(k) for k in kinds)}"


def _pair(v):
    ok = len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    return None if ok and v[0] < v[1] else "[lo, hi] with finite lo < hi"


def _numbers(v):
    ok = all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    return None if ok else "a list of finite numbers"


def _orders_list(v):
    ok = len(v) == 3 and all(isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= 1000 for n in v)
    return None if ok else "three integers in [0, 1000] (stroke, deviation, wing pitch)"


def _positive_pair(v):
    ok = (len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0
                              for x in v) and v[0] < v[1])
    return None if ok else "two positive numbers lo < hi"


def _axis_list(v):
    ok = (len(v) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
          and any(x != 0 for x in v))
    return None if ok else "three finite numbers, not all zero"


def _controller_value(sp):
    def check(v):
        try:
            sp.check(v)
        except FlycasError:
            return f"a number in {sp.range_text()} {sp.unit}"
        return None
    return check


def _frequency_law(v):
    if isinstance(v, str):
        return None if v in ("froude", "constant", "tip_speed") else "'froude', 'constant', 'tip_speed' or a number"
    return None if math.isfinite(v) and abs(v) <= 10 else "an exponent in [-10, 10]"

SCHEMA: dict[str, dict[str, Key]] = {
    "": {
        "kind": Key(str, "what the file describes", _one_of(*KINDS), required=True),
        "description": Key(str, "free text"),
    },
    "trim": {
        "free": Key(list, "parameters that become unknowns", _free_list, required=True),
        **{q: Key(NUMBER, f"prescribed {q} [m/s]", _finite) for q in QUANTITIES},
    },
    "transcription": {
        "method": Key(str, "'shooting' or 'collocation'", _one_of("shooting", "collocation")),
        "intervals": Key(int, "number of intervals per period", _int_range(1, 2000)),
        "steps": Key(int, "RK4 steps per interval (shooting)", _int_range(1, 1000)),
        "degree": Key(int, "collocation points per interval", _int_range(1, 9)),
        "scheme": Key(str, "'legendre' or 'radau'", _one_of("legendre", "radau")),
    },
    "solver": {
        "name": Key(str, "'ipopt' or 'newton'", _one_of("ipopt", "newton")),
        "tol": Key(NUMBER, "convergence tolerance", _float_range(0.0, 1e-2, open_lo=True)),
        "max_iter": Key(int, "iteration limit", _int_range(1, 100000)),
        "print_level": Key(int, "IPOPT print level", _int_range(0, 12)),
        "backend": Key(str, "'c' (compiled dynamics, compiling first), 'vm' (CasADi virtual machine) or 'auto' "
                       "(compiled code from the cache, the VM for the rest: flycas.backend)",
                       _one_of("c", "vm", "auto")),
    },
    "optimize": {
        "objective": Key(str, "'max_vz', 'min_A_b', 'max_vz_fixed_power', 'min_radius' or 'min_power_hover'",
                         _one_of("max_vz", "min_A_b", "max_vz_fixed_power", "min_radius", "min_power_hover")),
        "design": Key(list, "design parameters (default: hinge_height_mm); with a [controller] also its gains",
                      _design_list),
        "bounds": Key(dict, "bounds per design parameter, e.g. { hinge_height_mm = [-2, 8] }", _bounds_table),
        "sensitivities": Key(list, "fixed parameters for d(optimum)/dp by continuation", _param_list),
        "radius": Key(NUMBER, "stability margin rho: every multiplier inside |mu| <= rho (of the closed loop with a "
                      "[controller])", _float_range(0.0, 10.0, open_lo=True)),
        **{q: Key(NUMBER, f"hold {q} at this value [m/s] (hover: mean_vz = 0)", _finite) for q in QUANTITIES},
    },
    "sweep": {
        "axis": Key(list, "the swept axes ([[sweep.axis]] tables)", _axes_list, required=True),
        "max_halvings": Key(int, "continuation-step halvings before a point is marked failed", _int_range(0, 10)),
        "locate_boundary": Key(bool, "locate the stability boundary along each chain"),
    },
    "continue": {
        "parameter": Key(str, "the continued parameter (user-facing name)", _design_name, required=True),
        "stop": Key(NUMBER, "where the branch ends (user units)", _finite, required=True),
        "max_steps": Key(int, "step limit of the branch", _int_range(1, 1000000)),
        "step": Key(NUMBER, "first arclength step", _float_range(0.0, 10.0, open_lo=True)),
        "min_step": Key(NUMBER, "smallest arclength step", _float_range(0.0, 10.0, open_lo=True)),
        "max_step": Key(NUMBER, "largest arclength step", _float_range(0.0, 10.0, open_lo=True)),
        "detect": Key(list, "bifurcation kinds to locate", _kinds_list),
        "curve": Key(str, "bifurcation kind to continue in two parameters", _curve_kind),
        "curve_parameter": Key(str, "the curve's second parameter", _design_name),
        "curve_range": Key(list, "[lo, hi] of the second parameter (user units)", _pair),
        "curve_values": Key(list, "values of the second parameter landed on exactly", _numbers),
        "curve_max_steps": Key(int, "step limit of each half of the curve", _int_range(1, 1000000)),
    },
    "floquet": {
        "method": Key(str, "'schur' or 'product'", _one_of("schur", "product")),
    },
    "model": {
        "n_span": Key(int, "span quadrature points per wing", _int_range(1, 1000)),
        "added_mass": Key(bool, "include added mass"),
        "aero": Key(bool, "include aerodynamic loads"),
    },
    "kinematics": {
        "family": Key(str, "wing-kinematics family", _one_of("paper", "fourier", "measured")),
        "orders": Key(list, "harmonic orders [stroke, deviation, wing pitch] of the Fourier family", _orders_list),
        "fit": Key(str, "initial Fourier coefficients: 'paper' (the paper's waveforms) or 'zero'",
                   _one_of("paper", "zero")),
        "file": Key(str, "time series of the wing angles over one beat (CSV; relative to the problem file)"),
        "order": Key(int, "largest harmonic fitted to the measured time series", _int_range(0, 1000)),
    },
    "aero": {
        "model": Key(str, "force-coefficient model", _one_of("wang", "dickinson", "expression")),
        "lift": Key(str, "C_L(alpha), alpha the acute angle of attack [rad] (model = 'expression')"),
        "drag": Key(str, "C_D(alpha) (model = 'expression')"),
        "delta": Key(NUMBER, "smoothing width of |u_c|, |u_n| relative to |u|", _float_range(0.0, 0.5, open_lo=True)),
        "reynolds_range": Key(list, "[lo, hi] Reynolds numbers the expressions are meant for", _positive_pair),
    },
    "body": {
        "drag": Key(bool, "quadratic drag on the body ellipsoid ([params] body_drag_coefficient)"),
        "surface": Key(str, "an attached surface", _one_of("isotropic", "fibre", "plate")),
        "surface_axis": Key(list, "fibre direction / plate normal [x, y, z] in the body frame", _axis_list),
    },
    "controller": {
        "actuator": Key(str, "what the controller moves", _one_of(*ACTUATORS)),
        "roll_actuator": Key(str, "the 3-D controller's roll actuator", _one_of(*ROLL_ACTUATORS)),
        "yaw_actuator": Key(str, "the 3-D controller's yaw actuator", _one_of(*YAW_ACTUATORS)),
        **{sp.name: Key(NUMBER, f"{sp.doc} [{sp.unit}]", _controller_value(sp)) for sp in CONTROLLER_SPECS},
    },
    "wing_pitch": {
        "joint": Key(str, "the wing-pitch joint: 'prescribed' (psi(t) of [kinematics]), 'passive' (a torsional "
                          "spring, [params] wing_pitch_stiffness_uNmm_rad and the like) or 'driven' (the spring's "
                          "rest angle follows psi(t))",
                     _one_of("prescribed", "passive", "driven"), required=True),
    },
    "scale": {
        "factor": Key(NUMBER, "length scale factor s (masses x s^3)", _float_range(0.0, 1e4, open_lo=True),
                      required=True),
        "frequency_law": Key((str, int, float), "'froude', 'constant', 'tip_speed' or an exponent", _frequency_law),
    },
}


@dataclass(frozen=True)
class Problem:
    """A validated problem file."""

    kind: str
    source: str
    description: str = ""
    params: FlyParams = field(default_factory=FlyParams)
    free: tuple[str, ...] = ()
    conditions: tuple[Condition, ...] = ()
    transcription: MultipleShooting | Collocation = field(default_factory=MultipleShooting)
    solver: Ipopt | Newton = field(default_factory=Ipopt)
    floquet_method: str = "schur"
    model: ModelOptions = field(default_factory=ModelOptions)
    backend: str | None = None
    objective: str = "max_vz"
    design: tuple[str, ...] = ("hinge_height_mm",)
    bounds: dict = field(default_factory=dict)
    sensitivities: tuple[str, ...] = ()
    sweep_axes: tuple = ()
    max_halvings: int = 3
    locate_boundary: bool = True
    continuation: dict = field(default_factory=dict)
    controller: Controller | None = None
    radius: float | None = None
    design_conditions: dict = field(default_factory=dict)

    def continuation_spec(self):
        """The :class:`flycas.branches.ContinuationSpec` of a kind = 'continue' file."""
        from .branches import ContinuationSpec
        from .periodic import ContinuationOptions

        c = self.continuation
        opts = {k: float(c[k]) for k in ("step", "min_step", "max_step") if k in c}
        if "detect" in c:
            opts["detect"] = tuple(c["detect"])
        try:
            options = ContinuationOptions(**opts)
            return ContinuationSpec(
                parameter=c["parameter"], stop=float(c["stop"]), params=self.params, free=self.free,
                conditions=self.conditions, max_steps=c.get("max_steps", 200), options=options,
                curve=c.get("curve"), curve_parameter=c.get("curve_parameter"),
                curve_range=None if "curve_range" not in c else tuple(float(v) for v in c["curve_range"]),
                curve_values=tuple(float(v) for v in c.get("curve_values", ())),
                curve_max_steps=c.get("curve_max_steps", 400), transcription=self.transcription,
                backend=self.backend, model=self.model, floquet_method=self.floquet_method)
        except ValueError as err:
            raise FlycasError(f"{self.source}: [continue] {err}") from None

    def sweep_spec(self):
        """The :class:`flycas.sweep.SweepSpec` of a kind = 'sweep' file."""
        from .sweep import SweepSpec

        controller = self.controller
        if controller is None and any(is_controller_parameter(n) for n, _ in self.sweep_axes):
            controller = Controller()
        return SweepSpec(axes=self.sweep_axes, params=self.params, transcription=self.transcription,
                         backend=self.backend, model=self.model, floquet_method=self.floquet_method,
                         max_halvings=self.max_halvings, locate_boundary=self.locate_boundary,
                         controller=controller)

    def periodic_problem(self) -> PeriodicProblem:
        return PeriodicProblem(self.params, self.free, self.conditions, self.model)

    def with_overrides(self, overrides: Mapping[str, float]) -> "Problem":
        """A copy with parameters replaced (``--set name=value``); controller parameters (``controller_*``) go to
        the controller, which a problem of kind 'orbit' or 'sweep' without a [controller] section gets (the
        defaults of :class:`~flycas.control.Controller`) when one of them is set."""
        import dataclasses

        where = f"{self.source}: --set "
        fly = {k: v for k, v in overrides.items() if not is_controller_parameter(k)}
        hinge = sorted(k for k in fly if k in _HINGE_PARAMETERS)
        if hinge and not self.model.pitch_state:
            raise FlycasError(f"{where}{hinge[0]}: has no effect with the wing pitch prescribed (this problem has no "
                              "[wing_pitch] joint = 'passive' or 'driven')")
        ctl = {k: v for k, v in overrides.items() if is_controller_parameter(k)}
        controller = self.controller
        if ctl:
            if self.kind not in ("orbit", "sweep", "optimize"):
                raise FlycasError(f"{where}{sorted(ctl)[0]}: controllers apply to problems of kind 'orbit', "
                                  f"'sweep' or 'optimize', this one is {self.kind!r}")
            if self.kind == "optimize" and self.controller is None:
                raise FlycasError(f"{where}{sorted(ctl)[0]}: this optimize problem has no [controller]")
            controller = (controller or Controller()).with_values(_where=where, **ctl)
        return dataclasses.replace(self, params=self.params.with_values(_where=where, **fly), controller=controller)


def _validate_section(where: str, section: str, table: Mapping[str, Any]) -> dict[str, Any]:
    return validate_table(where, section, table, SCHEMA[section])


def parse_problem(doc: Mapping[str, Any], source: str = "<problem>") -> Problem:
    """Validate a parsed TOML document and build a :class:`Problem` (raises FlycasError naming the key); a document
    of kind 'equilibrium' (any ODE, not the fly) gives an :class:`~flycas.equilibrium_problems.EquilibriumProblem`."""
    if doc.get("kind") == "equilibrium":
        from .equilibrium_problems import parse_equilibrium_problem

        return parse_equilibrium_problem(doc, source)
    sections = set(SCHEMA) - {""} | {"params"}
    top = {k: v for k, v in doc.items() if not isinstance(v, dict)}
    for name, value in doc.items():
        if isinstance(value, dict) and name not in sections:
            close = difflib.get_close_matches(name, sorted(sections), n=1, cutoff=0.6)
            hint = f"; did you mean [{close[0]}]?" if close else f"; valid sections: {', '.join(sorted(sections))}"
            raise FlycasError(f"{source}: unknown section [{name}]{hint}")
    head = _validate_section(source, "", top)
    # parameters
    ptab = doc.get("params", {})
    values = {}
    for name, value in ptab.items():
        if name not in PARAM_NAMES and not is_coefficient_name(name):
            close = difflib.get_close_matches(name, PARAM_NAMES, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else "; run `flycas params` for the list"
            raise FlycasError(f"{source}: [params] unknown parameter {name!r}{hint}")
        try:
            spec(name).check(value, where="")
        except ValueError as err:
            raise FlycasError(f"{source}: [params] {err}") from None
        values[name] = value
    from .problem_sections import build_structure

    structure = {s: _validate_section(source, s, doc[s]) if s in doc else {} for s in ("kinematics", "aero", "body",
                                                                                         "scale")}
    params, kinematics, coefficients, body = build_structure(source, values, **{
        "kin": structure["kinematics"], "aero": structure["aero"], "body": structure["body"],
        "scale": structure["scale"]})
    # trim
    free, conditions = (), ()
    if "trim" in doc:
        trim = _validate_section(source, "trim", doc["trim"])
        free = tuple(trim["free"])
        conditions = tuple(Condition(q, float(trim[q])) for q in QUANTITIES if q in trim)
        if len(conditions) != len(free):
            raise FlycasError(f"{source}: [trim] {len(free)} free parameter(s) need as many conditions "
                              f"({' or '.join(QUANTITIES)}), got {len(conditions)}")
    # transcription
    pitch = _validate_section(source, "wing_pitch", doc["wing_pitch"]) if "wing_pitch" in doc else {}
    joint = pitch.get("joint", "prescribed")
    hinge = sorted(k for k in ptab if k in _HINGE_PARAMETERS)
    if hinge and joint == "prescribed":
        raise FlycasError(f"{source}: [params] {hinge[0]} has no effect with the wing pitch prescribed; set "
                          "[wing_pitch] joint = 'passive' or 'driven'")
    if joint == "driven" and "wing_pitch_rest_deg" in ptab:
        raise FlycasError(f"{source}: [params] wing_pitch_rest_deg has no effect with [wing_pitch] joint = 'driven' "
                          "(its rest angle follows the kinematics' psi(t)); it applies to joint = 'passive'")
    tr = _validate_section(source, "transcription", doc.get("transcription", {}))
    method = tr.get("method", "shooting")
    if method == "shooting":
        bad = {"degree", "scheme"} & set(tr)
        if bad:
            raise FlycasError(f"{source}: [transcription] key {sorted(bad)[0]!r} applies to method = 'collocation'")
        if joint != "prescribed" and "intervals" not in tr:  # the pitch reversals need a finer mesh
            tr = {**tr, "intervals": PITCH_TRANSCRIPTION.intervals}
        transcription = MultipleShooting(**{k: tr[k] for k in ("intervals", "steps") if k in tr})
    else:
        if "steps" in tr:
            raise FlycasError(f"{source}: [transcription] key 'steps' applies to method = 'shooting'")
        transcription = Collocation(**{k: tr[k] for k in ("intervals", "degree", "scheme") if k in tr})
    sv = _validate_section(source, "solver", doc.get("solver", {}))
    name = sv.get("name", "ipopt")
    backend = sv.pop("backend", None)
    if name == "newton":
        if "print_level" in sv:
            raise FlycasError(f"{source}: [solver] key 'print_level' applies to name = 'ipopt'")
        solver = Newton(**{k: sv[k] for k in ("tol", "max_iter") if k in sv})
    else:
        solver = Ipopt(**{k: sv[k] for k in ("tol", "max_iter", "print_level") if k in sv})
    op = _validate_section(source, "optimize", doc.get("optimize", {}))
    if op and head["kind"] != "optimize":
        raise FlycasError(f"{source}: [optimize] needs kind = 'optimize'")
    if head["kind"] == "optimize" and "trim" in doc:
        raise FlycasError(f"{source}: [trim] does not apply to kind = 'optimize' (the design parameters are free)")
    design = tuple(op.get("design", ("hinge_height_mm",)))
    bounds = {k: (float(v[0]), float(v[1])) for k, v in op.get("bounds", {}).items()}
    for k in bounds:
        if k not in design:
            raise FlycasError(f"{source}: [optimize] bounds given for {k!r}, which is not in design {list(design)}")
    from .stability_design import GAIN_NAMES

    gains = [n for n in design if n in GAIN_NAMES]
    if gains and "controller" not in doc:
        raise FlycasError(f"{source}: [optimize] design {gains[0]!r} is a controller gain: add a [controller] section")
    if head["kind"] == "optimize" and "controller" in doc and "radius" not in op \
            and op.get("objective") != "min_radius":
        raise FlycasError(f"{source}: [controller] in an optimize problem acts through the stability constraint: give "
                          "[optimize] radius (or objective = 'min_radius')")
    if "radius" in op and op.get("objective") == "min_radius":
        raise FlycasError(f"{source}: [optimize] objective 'min_radius' minimises the radius: give no radius")
    sens = tuple(op.get("sensitivities", ()))
    clash = set(sens) & set(design)
    if clash:
        raise FlycasError(f"{source}: [optimize] sensitivities: {sorted(clash)[0]!r} is a design parameter")
    sw = _validate_section(source, "sweep", doc["sweep"]) if "sweep" in doc else {}
    if head["kind"] == "sweep" and not sw:
        raise FlycasError(f"{source}: kind = 'sweep' needs a [sweep] section with [[sweep.axis]] tables")
    if sw and head["kind"] != "sweep":
        raise FlycasError(f"{source}: [sweep] needs kind = 'sweep'")
    axes = []
    for a in sw.get("axis", []):
        if "values" in a:
            vals = tuple(float(x) for x in a["values"])
        else:
            vals = tuple(float(x) for x in np.linspace(a["start"], a["stop"], a["num"]))
        sp = controller_spec(a["name"]) if is_controller_parameter(a["name"]) else spec(a["name"])
        for x in vals:
            try:
                sp.check(x, where=f"[[sweep.axis]] {a['name']}: ")
            except ValueError as err:
                raise FlycasError(f"{source}: {err}") from None
        if len(vals) > 1 and not np.all(np.diff(vals) > 0):
            raise FlycasError(f"{source}: [[sweep.axis]] {a['name']}: values must be strictly increasing")
        axes.append((a["name"], vals))
    if len(axes) == 2 and axes[0][0] == axes[1][0]:
        raise FlycasError(f"{source}: [[sweep.axis]] the two axes are both {axes[0][0]!r}")
    co = _validate_section(source, "continue", doc["continue"]) if "continue" in doc else {}
    if head["kind"] == "continue" and not co:
        raise FlycasError(f"{source}: kind = 'continue' needs a [continue] section with parameter and stop")
    if co and head["kind"] != "continue":
        raise FlycasError(f"{source}: [continue] needs kind = 'continue'")
    controller = None
    if "controller" in doc:
        if head["kind"] not in ("orbit", "sweep", "optimize"):
            raise FlycasError(f"{source}: [controller] applies to kind = 'orbit', 'sweep' or 'optimize', not "
                              f"{head['kind']!r}")
        ctl = _validate_section(source, "controller", doc["controller"])
        controller = Controller.from_dict(ctl, where=f"{source}: [controller] ")
        if joint != "prescribed":
            raise FlycasError(f"{source}: [controller] needs the wing pitch prescribed; controllers of a fly with "
                              f"[wing_pitch] joint = {joint!r} are not implemented")
    fl = _validate_section(source, "floquet", doc.get("floquet", {}))
    mo = _validate_section(source, "model", doc.get("model", {}))
    model = ModelOptions(**mo, kinematics=kinematics, coefficients=coefficients, body=body, wing_pitch=joint)
    problem = Problem(kind=head["kind"], source=source, description=head.get("description", ""), params=params,
                      free=free, conditions=conditions, transcription=transcription, solver=solver,
                      floquet_method=fl.get("method", "schur"), model=model, backend=backend,
                      objective=op.get("objective", "max_vz"), design=design, bounds=bounds, sensitivities=sens,
                      sweep_axes=tuple(axes), max_halvings=sw.get("max_halvings", 3),
                      locate_boundary=sw.get("locate_boundary", True), continuation=co, controller=controller,
                      radius=None if "radius" not in op else float(op["radius"]),
                      design_conditions={q: float(op[q]) for q in QUANTITIES if q in op})
    if problem.kind == "continue":
        problem.continuation_spec()  # the cross-checks (ranges, the start, the curve) before any work
    return problem


def shipped_problems() -> dict[str, pathlib.Path]:
    """The problem files that ship with flycas (the repository's ``problems/``), by name (file name without .toml)."""
    from importlib import resources

    root = resources.files("flycas") / "problem_files"
    return {p.name[:-5]: pathlib.Path(str(p)) for p in sorted(root.iterdir(), key=lambda q: q.name)
            if p.name.endswith(".toml")}


def shipped_data(name: str) -> pathlib.Path:
    """A committed result file that ships with flycas (the repository's ``docs/data``: ``fig2d.nc``,
    ``stability_boundary.nc``, ``controlled_ascent_map.nc``, ``control_study.json``, ...), by file name, so that the
    documentation's examples and the notebooks read it from any directory."""
    from importlib import resources

    root = resources.files("flycas") / "data"
    names = sorted(p.name for p in root.iterdir() if not p.name.startswith((".", "_")))
    if name not in names:
        close = difflib.get_close_matches(str(name), names, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FlycasError(f"{name!r}: no shipped data file of that name{hint} (shipped: {', '.join(names)})")
    return pathlib.Path(str(root / name))


def find_problem(spec) -> pathlib.Path:
    """The file of a problem given as a path, or as the name of a shipped problem (``hover``, ``hover.toml`` or
    ``problems/hover.toml`` when no such file exists where you are)."""
    path = pathlib.Path(spec)
    if path.is_file():
        return path
    shipped = shipped_problems()
    name = path.name[:-5] if path.name.endswith(".toml") else path.name
    if name in shipped and (len(path.parts) == 1 or path.parent.name == "problems"):
        return shipped[name]
    close = difflib.get_close_matches(name, list(shipped), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise FlycasError(f"{spec}: no such problem file, and no shipped problem of that name{hint} "
                      f"(shipped: {', '.join(shipped)})")


def load_problem(path) -> Problem:
    """Read and validate a TOML problem file, given as a path or a shipped problem's name (:func:`find_problem`)."""
    path = find_problem(path)
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise FlycasError(f"{path}: not valid TOML: {err}") from None
    except UnicodeDecodeError:
        raise FlycasError(f"{path}: not a text file") from None
    return parse_problem(doc, source=str(path))
