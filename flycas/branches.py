"""The fly's branches of periodic flight and their bifurcations, in user-facing parameters.

A client of :mod:`flycas.periodic.orbit_continuation` and :mod:`flycas.periodic.curves` as :mod:`flycas.orbit` is of the
orbit solver: a :class:`ContinuationSpec` names the continued parameter by its user-facing name and unit
(``hinge_height_mm``, ``stroke_amplitude_deg``), :func:`run_continuation` solves the starting orbit (IPOPT from a cold
start, with the independent periodicity check of :func:`flycas.orbit.solve_orbit`), continues it by pseudo-arclength
to ``stop``, locates its folds, period doublings and Neimark-Sacker points, and -- when asked -- continues one of them
in a second parameter over a range: for the model fly the Neimark-Sacker curve in (hinge height, stroke amplitude)
is the stability boundary max|mu| = 1 of figure 2(d) as one continued curve.

Results (:class:`ContinuationResult`) write to JSON (``to_dict``: the keys of ``flycas continue --json``) and to a
CF-1.10 netCDF file (``save``), and draw on figure 2(d) (:func:`flycas.plots.fig2d` with ``curve=``).

The curve continued is, among the located bifurcations of the requested kind, the first at which the orbit's
stability changes (its critical multipliers are the largest: the stability boundary), else the first one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .errors import FlycasError
from .model import ModelOptions
from .orbit import Condition, PeriodicProblem, free_fields, solve_orbit
from .params import DESIGN_PARAMETERS, SPECS, FlyParams, spec
from .periodic import (Collocation, ContinuationOptions, Ipopt, MultipleShooting, continuation,
                       continue_bifurcation)
from .periodic.bifurcation import FOLD, KINDS, NEIMARK_SACKER, PERIOD_DOUBLING
from .phase import fly_ode
from .version import __version__

__all__ = ["ContinuationSpec", "ContinuationResult", "run_continuation", "load", "STABILITY_TOL", "CURVE_KINDS",
           "user_message"]

STABILITY_TOL = 1e-9
"""A located bifurcation changes the orbit's stability when its critical multipliers' modulus is within this of the
largest nontrivial one (they are then the leading multipliers crossing the unit circle)."""

CURVE_KINDS = (FOLD, PERIOD_DOUBLING, NEIMARK_SACKER)
"""The bifurcations that continue as two-parameter curves."""

_BY_FIELD = {sp.field: sp for sp in SPECS}
_KIND_CODES = {k: i for i, k in enumerate(KINDS)}


def _user(fld: str, internal: float) -> float:
    return float(internal) / _BY_FIELD[fld].scale


def _internal(name: str, user: float) -> float:
    return float(user) * spec(name).scale


def _range(name: str) -> tuple[float, float]:
    """A parameter's allowed range in internal units, open ends pulled in by a relative 1e-9."""
    sp = spec(name)
    lo = sp.lo if math.isfinite(sp.lo) else -1e300
    hi = sp.hi if math.isfinite(sp.hi) else 1e300
    lo, hi = lo + 1e-9 * max(1.0, abs(lo)) * sp.lo_open, hi - 1e-9 * max(1.0, abs(hi)) * sp.hi_open
    return lo * sp.scale, hi * sp.scale


@dataclass(frozen=True)
class ContinuationSpec:
    """What to continue (user-facing names and units).

    Parameters
    ----------
    parameter : the continued parameter (a design parameter, e.g. ``hinge_height_mm``)
    stop : where the branch ends (user units); it starts at ``params``' value of ``parameter``
    params : the starting parameters (FlyParams)
    free, conditions : further free parameters with as many extra conditions (trim), held along the branch
    max_steps : the branch's step limit
    options : the engine's ContinuationOptions (steps in its scaled arclength)
    curve : None, or the bifurcation kind to continue in two parameters ('neimark_sacker', 'period_doubling',
        'fold')
    curve_parameter : the second parameter of the curve;  curve_range : (lo, hi) in its user units, continued both
        ways from the bifurcation to these ends;  curve_values : values of it landed on exactly (reported)
    curve_max_steps : the step limit of each half of the curve
    transcription, backend, model, floquet_method : as for :func:`flycas.orbit.solve_orbit`
    """

    parameter: str
    stop: float
    params: FlyParams = field(default_factory=FlyParams)
    free: tuple[str, ...] = ()
    conditions: tuple[Condition, ...] = ()
    max_steps: int = 200
    options: ContinuationOptions = field(default_factory=ContinuationOptions)
    curve: str | None = None
    curve_parameter: str | None = None
    curve_range: tuple[float, float] | None = None
    curve_values: tuple[float, ...] = ()
    curve_max_steps: int = 400
    transcription: MultipleShooting | Collocation = field(default_factory=MultipleShooting)
    backend: str | None = None
    model: ModelOptions = field(default_factory=ModelOptions)
    floquet_method: str = "schur"

    def __post_init__(self) -> None:
        object.__setattr__(self, "free", tuple(self.free))
        object.__setattr__(self, "conditions", tuple(self.conditions))
        object.__setattr__(self, "curve_values", tuple(float(v) for v in self.curve_values))
        PeriodicProblem(self.params, self.free, self.conditions, self.model)  # validates free / conditions
        names = [self.parameter] + ([self.curve_parameter] if self.curve_parameter else [])
        for name in names:
            spec(name)
            if name not in DESIGN_PARAMETERS:
                raise FlycasError(f"continued parameter {name!r} cannot vary (allowed: {', '.join(DESIGN_PARAMETERS)})")
            if name in self.free:
                raise FlycasError(f"{name!r} is both continued and free (trimmed)")
        sp = spec(self.parameter)
        stop = sp.check(self.stop, where="stop: ")
        if stop == self.params.get(self.parameter):
            raise FlycasError(f"stop = {stop:g}{sp.unit_text}: the branch starts there ({self.parameter} in params)")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) or not 1 <= self.max_steps <= 10 ** 6:
            raise FlycasError(f"max_steps = {self.max_steps!r}: expected an integer in [1, 1000000]")
        if self.curve is None:
            if self.curve_parameter or self.curve_range or self.curve_values:
                raise FlycasError("curve_parameter, curve_range and curve_values need curve = '<bifurcation kind>'")
            return
        if self.curve not in CURVE_KINDS:
            raise FlycasError(f"curve = {self.curve!r}: expected one of {', '.join(CURVE_KINDS)}")
        if not self.curve_parameter or self.curve_range is None:
            raise FlycasError("curve: a two-parameter curve needs curve_parameter and curve_range")
        if self.curve_parameter == self.parameter:
            raise FlycasError(f"curve_parameter = {self.curve_parameter!r} is the continued parameter")
        sp2 = spec(self.curve_parameter)
        lo, hi = (sp2.check(v, where="curve_range: ") for v in self.curve_range)
        start2 = self.params.get(self.curve_parameter)
        if not lo < start2 < hi:
            raise FlycasError(f"curve_range = ({lo:g}, {hi:g}){sp2.unit_text}: it must contain the start "
                              f"{self.curve_parameter} = {start2:g}{sp2.unit_text} strictly")
        object.__setattr__(self, "curve_range", (lo, hi))
        for v in self.curve_values:
            if not lo <= v <= hi:
                raise FlycasError(f"curve_values: {v:g}{sp2.unit_text} lies outside curve_range [{lo:g}, {hi:g}]")
        if isinstance(self.curve_max_steps, bool) or not isinstance(self.curve_max_steps, int) or \
                not 1 <= self.curve_max_steps <= 10 ** 6:
            raise FlycasError(f"curve_max_steps = {self.curve_max_steps!r}: expected an integer in [1, 1000000]")

    def to_dict(self) -> dict:
        d = {"parameter": self.parameter, "stop": self.stop, "params": self.params.to_dict(), "free": list(self.free),
             "conditions": {c.quantity: c.value for c in self.conditions}, "max_steps": self.max_steps,
             "options": dataclasses.asdict(self.options), "curve": self.curve, "curve_parameter": self.curve_parameter,
             "curve_range": None if self.curve_range is None else list(self.curve_range),
             "curve_values": list(self.curve_values), "curve_max_steps": self.curve_max_steps,
             "transcription": self.transcription.describe(), "backend": self.backend,
             "model": dataclasses.asdict(self.model), "floquet_method": self.floquet_method}
        d["options"]["detect"] = list(self.options.detect)
        return d


@dataclass
class ContinuationResult:
    """A branch of the fly's periodic flight, its bifurcations and (optionally) a two-parameter curve.

    success : the start orbit converged, the branch reached its end, and the requested curve was computed
    status, message : what happened (the branch's and curve's status; the reason of a failure)
    branch : the engine's Branch (None if the start failed);  curve_bifurcation : the Bifurcation continued
    curve : the curve's points (PeriodicSolutions, ordered along the curve from the lower end of curve_range)
    curve_theta : (n,) arg of the critical multiplier along the curve [rad];  curve_at : the landed curve_values
    """

    spec: ContinuationSpec
    success: bool
    status: str
    message: str
    branch: Any = None
    curve_bifurcation: Any = None
    curve: list = field(default_factory=list)
    curve_theta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    curve_at: list = field(default_factory=list)
    wall_time_s: float = 0.0
    curve_time_s: float = 0.0

    # --- user-facing views --------------------------------------------------------------------------------------
    @property
    def field(self) -> str:
        return spec(self.spec.parameter).field

    @property
    def parameter(self) -> str:
        """The continued parameter's user-facing name (e.g. ``stroke_amplitude_deg``)."""
        return self.spec.parameter

    @property
    def points(self) -> list:
        """The engine's solutions along the branch (internal units; :meth:`orbit` wraps one for the fly)."""
        return list(self.branch.points) if self.branch is not None else []

    def values(self, name: str | None = None) -> np.ndarray:
        """A parameter's values along the branch in its user unit (default: the continued parameter)."""
        sp = spec(name or self.spec.parameter)
        return np.array([_user(sp.field, s.params[sp.field]) for s in self.points], dtype=float)

    @property
    def max_abs_multiplier(self) -> np.ndarray:
        """(n,) the largest multiplier modulus at every point."""
        return np.array([s.max_abs_multiplier for s in self.points], dtype=float)

    @property
    def stable(self) -> np.ndarray:
        """(n,) bool: the orbit at each point is stable (every |mu| < 1)."""
        return np.array([bool(s.stable) for s in self.points], dtype=bool)

    @property
    def located(self) -> list[dict]:
        """The located bifurcations, in the order met, as user-facing records: kind, parameter, value (user
        unit), params (every parameter, user names), period [ms], theta_deg, multipliers, critical,
        changes_stability, mean_vz [m/s]; the records of ``flycas continue --json``."""
        return [self._bif(b) for b in (self.branch.bifurcations if self.branch is not None else [])]

    def orbit(self, i: int):
        """The fly's :class:`~flycas.orbit.PeriodicOrbit` at point ``i`` of the branch (its A_b, Delta Phi,
        energetics and the independent periodicity check, as ``flycas orbit`` reports them)."""
        from .orbit import orbit_from_solution

        prob = PeriodicProblem(self.spec.params, self.spec.free, self.spec.conditions, self.spec.model)
        return orbit_from_solution(prob, self.points[i])

    def _point(self, sol, names) -> dict:
        mu = sol.multipliers
        return {"params": {n: _user(spec(n).field, sol.params[spec(n).field]) for n in names},
                "period": float(sol.period), "max_abs_multiplier": sol.max_abs_multiplier, "stable": sol.stable,
                "mean_vz": sol.averages["mean_vz"], "mean_vx": sol.averages["mean_vx"],
                "multipliers": [[float(m.real), float(m.imag)] for m in mu]}

    def _bif(self, b) -> dict:
        user = FlyParams.from_vector(b.solution.param_vector).to_dict()
        pts = self.branch.points if self.branch is not None else []
        fld = self.field
        i = int(getattr(b, "index", -1))
        bracket = ([_user(fld, pts[i].params[fld]), _user(fld, pts[i + 1].params[fld])]
                   if 0 <= i < len(pts) - 1 else None)
        return {"kind": b.kind, "parameter": self.spec.parameter, "unit": spec(self.spec.parameter).unit,
                "value": user[self.spec.parameter], "located": bool(getattr(b, "located", True)),
                "bracket": bracket,
                "params": user, "period": float(b.period), "theta_deg": math.degrees(b.theta),
                "multipliers": [[float(m.real), float(m.imag)] for m in b.multipliers],
                "critical": [[float(m.real), float(m.imag)] for m in b.critical],
                "changes_stability": _changes_stability(b), "mean_vz": b.solution.averages["mean_vz"]}

    @property
    def curve_names(self) -> tuple[str, ...]:
        return (self.spec.parameter, self.spec.curve_parameter) if self.spec.curve else ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the keys of ``flycas continue --json``)."""
        names = (self.spec.parameter,) + self.spec.free
        d = {"success": bool(self.success), "status": self.status, "message": self.message,
             "parameter": self.spec.parameter,
             "points": [self._point(s, names) for s in (self.branch.points if self.branch is not None else [])],
             "bifurcations": [self._bif(b) for b in (self.branch.bifurcations if self.branch is not None else [])],
             "wall_time_s": float(self.wall_time_s), "problem": self.spec.to_dict()}
        if self.spec.curve:
            cn = self.curve_names
            d["curve_kind"] = self.spec.curve
            d["curve_parameters"] = list(cn)
            d["curve"] = [{n: _user(spec(n).field, s.params[spec(n).field]) for n in cn} for s in self.curve]
            d["curve_points"] = [dict(self._point(s, cn + self.spec.free), theta_deg=math.degrees(th),
                                      critical_modulus=_critical_modulus(s, self.spec.curve))
                                 for s, th in zip(self.curve, self.curve_theta)]
            d["curve_at"] = [dict({n: _user(spec(n).field, c["solution"].params[spec(n).field]) for n in cn},
                                  theta_deg=math.degrees(c["theta"]),
                                  critical_modulus=_critical_modulus(c["solution"], self.spec.curve))
                             for c in self.curve_at]
            d["curve_bifurcation"] = None if self.curve_bifurcation is None else self._bif(self.curve_bifurcation)
            d["curve_time_s"] = float(self.curve_time_s)
        return d

    def to_dataset(self):
        """An xarray Dataset following CF-1.10: units and long_name on every variable."""
        import xarray as xr

        pts = self.branch.points if self.branch is not None else []
        bifs = self.branch.bifurcations if self.branch is not None else []
        ns = 4
        dv: dict[str, tuple] = {}

        def mult(prefix, dim, sols, what):
            M = np.array([s.multipliers for s in sols], dtype=complex).reshape(len(sols), ns)
            dv[f"{prefix}multipliers_real"] = ([dim, "mode"], M.real,
                                               {"units": "1", "long_name": f"real part of the Floquet multipliers {what}"})
            dv[f"{prefix}multipliers_imag"] = ([dim, "mode"], M.imag,
                                               {"units": "1", "long_name": f"imaginary part of the Floquet multipliers {what}"})

        def common(prefix, dim, sols, what):
            dv[f"{prefix}period"] = ([dim], np.array([s.period for s in sols], float),
                                     {"units": "ms", "long_name": f"wing-beat period {what}"})
            dv[f"{prefix}max_abs_multiplier"] = ([dim], np.array([s.max_abs_multiplier for s in sols], float),
                                                 {"units": "1", "long_name": f"largest Floquet multiplier modulus {what}"})
            dv[f"{prefix}stable"] = ([dim], np.array([s.stable for s in sols], np.int8),
                                     {"units": "1", "long_name": f"orbit stable (all |mu| < 1) {what}",
                                      "flag_values": np.array([0, 1], np.int8), "flag_meanings": "unstable stable"})
            for q, lab in (("mean_vz", "vertical"), ("mean_vx", "horizontal")):
                dv[f"{prefix}{q}"] = ([dim], np.array([s.averages[q] for s in sols], float),
                                      {"units": "m s-1", "long_name": f"mean {lab} speed over a wing beat {what}"})
            mult(prefix, dim, sols, what)

        def param(prefix, dim, name, sols, what):
            s_ = spec(name)
            dv[f"{prefix}{name}"] = ([dim], np.array([_user(s_.field, s.params[s_.field]) for s in sols], float),
                                     {"units": _cf_unit(s_.unit), "long_name": f"{s_.doc} {what}"})

        for name in (self.spec.parameter,) + self.spec.free:
            param("", "point", name, pts, "along the branch")
        dv["arclength"] = (["point"], np.asarray(self.branch.arclength if self.branch is not None else [], float),
                           {"units": "1", "long_name": "arclength along the branch (scaled parameter and orbit)"})
        common("", "point", pts, "along the branch")
        bsol = [b.solution for b in bifs]
        dv["bifurcation_kind"] = (["bifurcation"], np.array([_KIND_CODES[b.kind] for b in bifs], np.int8),
                                  {"units": "1", "long_name": "kind of the located bifurcation",
                                   "flag_values": np.arange(len(KINDS), dtype=np.int8),
                                   "flag_meanings": " ".join(KINDS)})
        dv["bifurcation_theta"] = (["bifurcation"], np.array([math.degrees(b.theta) for b in bifs], float),
                                   {"units": "degree", "long_name": "argument of the critical multiplier"})
        param("bifurcation_", "bifurcation", self.spec.parameter, bsol, "at the located bifurcation")
        common("bifurcation_", "bifurcation", bsol, "at the located bifurcation")
        dv["bifurcation_index"] = (["bifurcation"], np.array([int(b.index) for b in bifs], np.int32),
                                   {"units": "1", "long_name": "the bifurcation lies between the branch points "
                                                               "index and index + 1"})
        dv["bifurcation_located"] = (["bifurcation"], np.array([bool(getattr(b, "located", True)) for b in bifs],
                                                               np.int8),
                                     {"units": "1", "long_name": "the parameter value was located (0: only "
                                                                 "bracketed by the two points)",
                                      "flag_values": np.array([0, 1], np.int8), "flag_meanings": "bracketed located"})
        dv["bifurcation_changes_stability"] = (["bifurcation"], np.array([_changes_stability(b) for b in bifs],
                                                                         np.int8),
                                               {"units": "1", "long_name": "the orbit's stability changes there",
                                                "flag_values": np.array([0, 1], np.int8),
                                                "flag_meanings": "no yes"})
        C = np.full((len(bifs), 2), np.nan, dtype=complex)
        for k, b in enumerate(bifs):
            C[k, : min(2, len(b.critical))] = np.asarray(b.critical, dtype=complex)[:2]
        dv["bifurcation_critical_real"] = (["bifurcation", "critical"], C.real,
                                           {"units": "1", "long_name": "real part of the critical multipliers"})
        dv["bifurcation_critical_imag"] = (["bifurcation", "critical"], C.imag,
                                           {"units": "1", "long_name": "imaginary part of the critical multipliers"})
        if self.spec.curve:
            for name in self.curve_names:
                param("curve_", "curve_point", name, self.curve, f"along the {self.spec.curve} curve")
            dv["curve_theta"] = (["curve_point"], np.degrees(np.asarray(self.curve_theta, float)),
                                 {"units": "degree", "long_name": "argument of the critical multiplier along the curve"})
            dv["curve_critical_modulus"] = (["curve_point"], np.array([_critical_modulus(s, self.spec.curve)
                                                                       for s in self.curve], float),
                                            {"units": "1", "long_name": "modulus of the critical multiplier along "
                                                                        "the curve (1 on the curve)"})
            common("curve_", "curve_point", self.curve, f"along the {self.spec.curve} curve")
            at = [c["solution"] for c in self.curve_at]
            for name in self.curve_names:
                param("curve_at_", "curve_value", name, at, "at the requested curve_values")
            dv["curve_at_theta"] = (["curve_value"], np.array([math.degrees(c["theta"]) for c in self.curve_at]),
                                    {"units": "degree", "long_name": "argument of the critical multiplier at the "
                                                                     "requested curve_values"})
        attrs = {"Conventions": "CF-1.10", "title": "flycas continuation of periodic flight",
                 "institution": "flycas", "source": f"flycas {__version__} (flycas continue)",
                 "history": f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())} flycas continue",
                 "flycas_version": __version__, "success": int(self.success), "status": self.status,
                 "message": self.message, "continued_parameter": self.spec.parameter,
                 "curve_kind": self.spec.curve or "", "problem": json.dumps(self.spec.to_dict(), sort_keys=True),
                 "wall_time_s": float(self.wall_time_s)}
        return xr.Dataset(dv, attrs=attrs)

    def save(self, path) -> None:
        """Write the CF netCDF file atomically (temporary file + rename)."""
        from .io import write_netcdf_atomic

        write_netcdf_atomic(self.to_dataset(), path)


def _cf_unit(unit: str) -> str:
    return {"deg": "degree", "m/s": "m s-1", "m/s^2": "m s-2", "kg/m^3": "kg m-3"}.get(unit, unit)


def _critical_modulus(sol, kind: str) -> float:
    from .periodic.bifurcation import critical_multipliers

    crit, _ = critical_multipliers(kind, sol)
    return float(np.abs(crit[0])) if len(crit) else float("nan")


def _changes_stability(b) -> bool:
    mu = b.solution.nontrivial_multipliers
    return bool(len(b.critical) and np.max(np.abs(b.critical)) >= np.max(np.abs(mu)) - STABILITY_TOL)


def load(path):
    """Read a ``flycas continue --out`` file back as an xarray Dataset (FlycasError for a missing or non-netCDF
    file)."""
    from .io import load_netcdf

    return load_netcdf(path)


def _select(bifs, kind: str):
    """The located point of ``kind`` to continue as a curve: the first that changes the orbit's stability, else the
    first (an unlocated record holds the bracket's end, not the point, and is never chosen)."""
    cand = [b for b in bifs if b.kind == kind and b.located]
    for b in cand:
        if _changes_stability(b):
            return b
    return cand[0] if cand else None


def run_continuation(spec_: ContinuationSpec, progress: Callable[[str, Any], None] | None = None,
                     start=None) -> ContinuationResult:
    """Continue the fly's periodic flight (module docstring).

    ``progress(stage, solution)`` is called after every point ('start', 'branch', 'curve'); a failure is a result
    with ``success=False`` and the reason, never an exception (bad input raises FlycasError before any work).
    ``start``: a solved :class:`~flycas.orbit.PeriodicOrbit` of ``spec_.params`` to start from (default: solve it
    with IPOPT from rest); it must carry its engine solution (an orbit solved in this process, not loaded).

    Every message is in user-facing names and units (:func:`user_message`), built from the branch's status and
    the parameter values of its end point.
    """
    t0 = time.perf_counter()
    ode = fly_ode(spec_.model)
    fld = spec(spec_.parameter).field
    prob = PeriodicProblem(spec_.params, spec_.free, spec_.conditions, spec_.model)
    if start is None:
        orbit = solve_orbit(prob, spec_.transcription, Ipopt(), floquet_method=spec_.floquet_method,
                            backend=spec_.backend)
    else:
        orbit = start
    if progress is not None:
        progress("start", orbit.solution)
    if not orbit.success:
        return ContinuationResult(spec_, False, "failed", f"the starting orbit did not converge: {orbit.message}",
                                  wall_time_s=time.perf_counter() - t0)
    sol = orbit.solution
    free = free_fields(spec_.free)
    cond = {c.quantity: c.value for c in spec_.conditions}
    lo, hi = _range(spec_.parameter)
    cb = (lambda pt: progress("branch", pt.solution)) if progress is not None else None
    branch = continuation(ode, sol, fld, _internal(spec_.parameter, spec_.stop), spec_.max_steps, bounds=(lo, hi),
                          free=free, conditions=cond, options=spec_.options, callback=cb)
    res = ContinuationResult(spec_, branch.success, branch.status, user_message(branch, spec_.parameter,
                                                                                 (spec_.parameter,) + spec_.free),
                             branch=branch)
    if branch.success and spec_.curve:
        bif = _select(branch.bifurcations, spec_.curve)
        if bif is None:
            res.success, res.status = False, "failed"
            res.message = (f"{res.message}; no {spec_.curve} point was located along the branch, so there is no "
                           "curve to continue")
        else:
            _curve(res, ode, bif, free, cond, progress)
    res.wall_time_s = time.perf_counter() - t0
    return res


def _curve(res: ContinuationResult, ode, bif, free, cond, progress) -> None:
    spec_ = res.spec
    t0 = time.perf_counter()
    name2 = spec_.curve_parameter
    f2 = spec(name2).field
    lo, hi = (_internal(name2, v) for v in spec_.curve_range)
    b1 = _range(spec_.parameter)
    bounds = {bif.parameter: b1, f2: (lo, hi)}
    start2 = bif.params[f2]
    cb = (lambda pt: progress("curve", pt.solution)) if progress is not None else None
    halves, msgs, ok = [], [], True
    for end in (hi, lo):
        vals = [_internal(name2, v) for v in spec_.curve_values
                if (start2 < _internal(name2, v) <= hi) or (lo <= _internal(name2, v) < start2)]
        vals = [v for v in vals if (v - start2) * (end - start2) > 0]
        c = continue_bifurcation(ode, bif, f2, stop=end, max_steps=spec_.curve_max_steps, bounds=bounds, free=free,
                                 conditions=cond, options=spec_.options, user_values={f2: vals}, callback=cb)
        halves.append(c)
        msgs.append(f"{'up' if end == hi else 'down'}: "
                    f"{user_message(c, name2, (name2, spec_.parameter) + spec_.free, counts=False)}")
        ok = ok and c.success
    up, down = halves
    # one curve from the lower end to the upper one; both halves start at the re-solved bifurcation
    res.curve = list(reversed(down.points[1:])) + list(up.points)
    res.curve_theta = np.r_[np.asarray(down.theta)[1:][::-1], np.asarray(up.theta)]
    at = list(down.user_points) + list(up.user_points)
    if any(abs(v - start2) <= 1e-12 * max(1.0, abs(start2)) for v in
           (_internal(name2, x) for x in spec_.curve_values)):
        at.append({"parameter": f2, "value": start2, "index": 0, "solution": up.points[0], "theta": up.theta[0]})
    res.curve_at = sorted(at, key=lambda d: d["value"])
    res.curve_bifurcation = bif
    res.curve_time_s = time.perf_counter() - t0
    res.message = f"{res.message}; curve {'; '.join(msgs)}"
    if not ok:
        res.success, res.status = False, "failed"


# --- messages in user-facing names and units -------------------------------------------------------------------
_END_TEXT = {"stop": "reached {v} (the requested stop)", "bounds": "reached the end of the allowed range, {v}",
             "max_steps": "stopped after max_steps = {n} steps at {v}"}


def _user_value_text(name: str, internal: float, digits: int = 10) -> str:
    """``name = value unit`` of an internal value, to ``digits`` significant digits (70 deg, not 69.99999999999999
    deg: the end values a branch lands on are exact to far fewer digits than a float prints)."""
    sp = spec(name)
    return f"{name} = {_user(sp.field, internal):.{digits}g}{sp.unit_text}"


def _translate(text: str) -> str:
    """An engine text with every ``<internal field> = <number>`` rewritten as ``<user name> = <user value> <unit>``
    (for the free-form reason of a failure; the structured parts of a message never need it)."""
    def sub(m):
        sp = _BY_FIELD[m.group(1)]
        return f"{sp.name} = {float(m.group(2)) / sp.scale:.8g}{sp.unit_text}"

    fields = "|".join(sorted((re.escape(f) for f in _BY_FIELD if _BY_FIELD[f].name != f), key=len, reverse=True))
    return re.sub(rf"\b({fields}) = ([-+]?[0-9.]+(?:e[-+]?[0-9]+)?)", sub, text) if fields else text


def user_message(branch, name: str, names: tuple[str, ...] = (), counts: bool = True) -> str:
    """What happened along an engine Branch of the fly ODE, in user-facing names and units.

    Built from the branch's ``status`` and the parameter values of its points, not from the engine's message
    (whose parameters are the ODE's internal fields in internal units): ``stop`` and ``bounds`` give the end value
    of ``name`` (the continued parameter, user-facing), ``max_steps`` where the branch got to, ``hopf`` the two
    points that bracket the Hopf point (the end point is only the first point past it), ``failed`` the last point
    computed and the engine's reason with its values translated.  ``names``: the user-facing parameters to report
    at the last point of a failure (default ``name``).  ``counts``: append the number of points and bifurcations.
    """
    names = tuple(names) or (name,)
    pts = list(branch.points)
    fld = spec(name).field
    status = branch.status
    if not pts:
        text = f"{status}: no points"
    elif status in _END_TEXT:
        digits = 10 if status == "max_steps" else 6
        text = _END_TEXT[status].format(v=_user_value_text(name, pts[-1].params[fld], digits), n=len(pts) - 1)
    elif status == "hopf":
        end = getattr(branch, "end", None) or {}
        sp = spec(name)
        if end.get("value") is not None and end.get("bracket") is None and end.get("parameter") == fld:
            text = (f"the orbit shrank to an equilibrium: the branch ends at the Hopf point "
                    f"{_user_value_text(name, end['value'], 10)} (located on the equilibria)")
        else:
            if end.get("bracket") is not None:
                a, b = (_user(fld, v) for v in end["bracket"])
            else:
                a, b = (_user(fld, p.params[fld]) for p in pts[-2:]) if len(pts) > 1 else (math.nan, math.nan)
            text = (f"the orbit shrank to an equilibrium (a Hopf point) between {name} = {a:.8g} and "
                    f"{b:.8g}{sp.unit_text}, where the branch ends (the Hopf point itself is not located)")
    elif status == "homoclinic":
        hc = getattr(branch, "homoclinic", None) or {}
        v = hc.get("value", pts[-1].params[fld])
        text = (f"the period grew to {hc.get('period', pts[-1].period):.6g} ms while the orbit nearly stopped: a "
                f"homoclinic orbit near {_user_value_text(name, v, 8)}, where the branch ends")
    else:
        last = "; ".join(_user_value_text(n, pts[-1].params[spec(n).field], 8) for n in names)
        reason = branch.message.split("; ")[0] if branch.message else status
        reason = re.sub(r"\s*\(last point:[^)]*\)", "", _translate(reason))
        text = f"{status}: {reason}; last point computed: {last}"
    if counts:
        located = [b for b in branch.bifurcations if getattr(b, "located", True)]
        n_b, n_u = len(located), len(branch.bifurcations) - len(located)
        text += f"; {len(pts)} points, {n_b} bifurcation{'s' if n_b != 1 else ''} located"
        if n_u:
            text += f", {n_u} detected but not located (bracketed)"
    return text
