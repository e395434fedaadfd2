"""Parameter sweeps of periodic orbits with continuation, on any executor, checkpointed and resumable.

A sweep is a grid over one or two parameters (any symbolic parameter, by its user-facing name).  The last axis is
the *continuation* axis: for every value of the first axis one chain starts at the grid point nearest the base
parameter value (solved from a cold start: Newton from a forward sweep of one period, IPOPT if that fails) and
walks outwards in both directions, each solve started from its converged neighbour's second-order tangent
predictor (CasADi's Newton, :mod:`flycas.periodic.tangent`; on failure IPOPT,
then halved continuation steps, up to ``max_halvings`` times, before the point is recorded as failed -- a failure
never stops the sweep).

Chains are independent, so they run on any :class:`concurrent.futures.Executor`: a local process pool
(``workers``), or a Dask cluster (``dask.distributed.Client(...).get_executor()``).  Each chain is a
deterministic computation, so the results do not depend on which executor ran them.

Along every chain the stability boundary is located exactly: where max|mu| - 1 changes sign between neighbours,
Brent's method on warm-started orbit solves finds the crossing to ``boundary_xtol`` in the parameter, and records
its type (a real multiplier through +1, through -1, or a complex pair).

With a controller (``SweepSpec.controller``, :mod:`flycas.control`) every point is the closed loop: the orbit is the
open-loop one, ``max_abs_multiplier`` and the multipliers are the closed loop's, and the controller's parameters
(``controller_gain_pitch``, ``controller_latency_beats``, ...) can be axes -- a (gain x latency) stability map is
one sweep.  The linearisation of the beat map is cached, so a chain over gains costs one per orbit.

Nothing is lost: every finished chain is appended (with a checksum) to ``<out>.checkpoint.jsonl``; ``resume=True``
recomputes only the missing chains; the final netCDF file is written atomically (temporary file + rename) and the
checkpoint removed; a lock file ``<out>.lock`` refuses a second sweep writing to the same output.

A checkpoint knows the code that computed it (:func:`code_identity`: the flycas version, the SHA-256 of the
package's sources that compute the numbers, and the backend), in its header and in every chain.  Resuming with
other code -- an upgrade of flycas, an edited model, another backend -- would put chains of two codes into one
file under the new label, so it is refused with a message naming both (``on_code_change="refuse"``, the default)
or, as the user chooses, the old chains are discarded and the sweep computed again (``on_code_change="recompute"``;
CLI ``--if-code-changed recompute``).  A chain returned by a worker running other code (a Dask cluster with another
flycas) is refused the same way.

Backend: a sweep's numbers must not depend on what the compile cache holds, so the default backend is decided by
the grid alone (:func:`flycas.backend.backend_for_workload`): compiled C, compiling first, from
:data:`COMPILE_FIRST_POINTS` points up (where that is faster overall even on an empty cache), the CasADi virtual
machine below.
"""

from __future__ import annotations

import concurrent.futures as cf
from concurrent.futures.process import BrokenProcessPool
import dataclasses
import functools
import hashlib
import json
import os
import pathlib
import signal
import sys
import threading
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .version import __version__
from .backend import backend_for_workload
from .errors import FlycasError, PlausibilityWarning
from .model import ModelOptions
from .orbit import PeriodicProblem, solve_orbit
from .periodic import Collocation, Ipopt, MultipleShooting, Newton, transcription_from
from .params import DESIGN_PARAMETERS, FlyParams, is_design_parameter, spec
from .control.closed_loop3d import attach_controller
from .control.controller import CONTROLLER_PARAMETERS, Controller, controller_spec, is_controller_parameter

__all__ = ["SweepSpec", "SweepResult", "run_sweep", "load", "chains_of", "run_chain", "POINT_FIELDS",
           "CheckpointError", "CodeChangedError", "COMPILE_FIRST_POINTS", "ON_CODE_CHANGE", "code_identity",
           "sweep_backend", "sources_digest"]

COMPILE_FIRST_POINTS = 100
"""Sweeps of at least this many grid points compile the model first (backend 'c'); smaller ones run on the CasADi
virtual machine (unless a backend is given).  Measured on an empty cache, one process, a one-axis sweep of the
model fly (``flycas bench`` machine, loaded; CPU seconds, whole process): 12 solves 10.9 s compiled-first against
4.9 s on the VM, 46 solves 13.8 s against 8.4 s, 126 solves 14.5 s against 15.5 s -- compiling (9.6 s there)
pays from about 110 solves, 9 ms a solve compiled against 94 ms on the VM.  Measured again on the engine of
issue 27 items 1-2 (load 5.5, hinge-height chains without boundary location): 12 solves 6.2 s against 3.0 s,
46 solves 6.8 s against 5.3 s -- a smaller compile, break-even near 80 solves; 100 is kept (between the two)."""

ON_CODE_CHANGE = ("refuse", "recompute")
"""What a resume does with a checkpoint written by other code (module docstring)."""

POINT_FIELDS = ("success", "mean_vx", "mean_vz", "max_abs_multiplier", "A_b_deg", "delta_phi_deg", "iterations",
                "wall_time_s")
"""Per-point quantities stored in a sweep (named as in the orbit JSON), plus the multipliers."""

UNITS = {"mean_vx": "m/s", "mean_vz": "m/s", "max_abs_multiplier": "1", "A_b_deg": "deg", "delta_phi_deg": "deg",
         "iterations": "1", "wall_time_s": "s", "success": "1"}
"""Units of the per-point quantities, as UDUNITS strings (CF)."""

LONG_NAMES = {
    "success": "the orbit solve converged and passed the independent periodicity check",
    "mean_vx": "mean horizontal (forward) speed over one wing beat",
    "mean_vz": "mean vertical (climb) speed over one wing beat",
    "max_abs_multiplier": "largest modulus of the Floquet multipliers (stable below 1)",
    "A_b_deg": "body-pitch oscillation amplitude 2|Theta_1|",
    "delta_phi_deg": "phase by which the body pitch leads the stroke angle, arg Theta_1 - arg Phi_1",
    "iterations": "solver iterations",
    "wall_time_s": "wall time of the point's solve",
}


class CheckpointError(FlycasError):
    """A checkpoint that cannot be used (corrupt, from a different sweep, or written by other code)."""


_NOT_NUMERIC = frozenset({"cli.py", "__main__.py", "bench.py", "plots.py", "figures.py", "diagrams.py",
                          "animation.py"})
"""Modules of the package that cannot change a sweep's numbers (front ends, plotting, benchmarks): left out of
:func:`code_identity`'s digest, so that editing them does not invalidate checkpoints."""


def sources_digest(root: pathlib.Path) -> str:
    """SHA-256 of the Python sources of the package at ``root`` (relative paths and bytes, in path order), the
    modules of ``_NOT_NUMERIC`` left out."""
    h = hashlib.sha256()
    for path in sorted(pathlib.Path(root).rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel in _NOT_NUMERIC or "__pycache__" in rel:
            continue
        h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def _source_digest() -> str:
    return sources_digest(pathlib.Path(__file__).resolve().parent)


def code_identity(backend: str) -> dict:
    """The code a sweep's chains are computed with: ``flycas_version``, ``code_sha256`` -- the SHA-256 of every
    source file of the installed flycas package (model, engine, control, orbit layer; not the front ends in
    ``_NOT_NUMERIC``), so an edited model changes it even without a new version -- and the ``backend`` ('c' or
    'vm': they agree to round-off, not bit for bit)."""
    return {"flycas_version": __version__, "code_sha256": _source_digest(), "backend": backend}


def _describe_code(code: dict | None) -> str:
    if not code:
        return "an unknown flycas version (a checkpoint from before flycas recorded its code)"
    return (f"flycas {code.get('flycas_version')} (sources {str(code.get('code_sha256'))[:12]}, backend "
            f"{code.get('backend')})")


def sweep_backend(spec_: "SweepSpec") -> str:
    """The backend the chains of ``spec_`` run with: its own, else by the grid's size (module docstring)."""
    return backend_for_workload(spec_.backend, int(np.prod(spec_.shape)), COMPILE_FIRST_POINTS)


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    axes : ((name, values), ...) -- one or two axes, user-facing names and user units; the last is continued.
    params : base parameters (the continuation starts nearest to their values)
    transcription, backend, model, floquet_method : as for :func:`flycas.orbit.solve_orbit`
    max_halvings : continuation-step halvings before a point is recorded as failed
    locate_boundary : find the stability boundary max|mu| = 1 along each chain
    boundary_xtol : its accuracy in the continued parameter (user units)
    controller : a :class:`~flycas.control.Controller` (None: the open loop); its parameters may be axes
    """

    axes: tuple[tuple[str, tuple[float, ...]], ...]
    params: FlyParams = field(default_factory=FlyParams)
    transcription: MultipleShooting | Collocation = field(default_factory=MultipleShooting)
    backend: str | None = None
    model: ModelOptions = field(default_factory=ModelOptions)
    floquet_method: str = "schur"
    max_halvings: int = 3
    locate_boundary: bool = True
    boundary_xtol: float = 1e-7
    controller: Controller | None = None

    def __post_init__(self) -> None:
        axes = tuple((str(n), tuple(float(v) for v in vals)) for n, vals in self.axes)
        object.__setattr__(self, "axes", axes)
        if not 1 <= len(axes) <= 2:
            raise FlycasError(f"a sweep has one or two axes, got {len(axes)}")
        names = [n for n, _ in axes]
        if len(set(names)) != len(names):
            raise FlycasError(f"sweep axes must be distinct: {names}")
        for name, vals in axes:
            if is_controller_parameter(name):
                sp = controller_spec(name)
                if self.controller is None:
                    raise FlycasError(f"sweep axis {name!r} is a controller parameter: the sweep needs a controller")
                for v in vals:  # e.g. a roll gain needs the controller's roll actuator
                    self.controller.with_values(_where=f"sweep axis {name}: ", **{name: v})
            else:
                sp = spec(name)
                if not is_design_parameter(name):
                    raise FlycasError(f"sweep axis {name!r} cannot be varied (allowed: {', '.join(DESIGN_PARAMETERS)}"
                                      f", {', '.join(CONTROLLER_PARAMETERS)})")
            if len(vals) < 1:
                raise FlycasError(f"sweep axis {name}: no values")
            for v in vals:
                sp.check(v, where="sweep axis ")
            if len(vals) > 1 and not (np.all(np.diff(vals) > 0)):
                raise FlycasError(f"sweep axis {name}: values must be strictly increasing")

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.axes)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.axes)

    def to_dict(self) -> dict:
        d = {
            "axes": [[n, list(v)] for n, v in self.axes],
            "params": self.params.to_dict(),
            "transcription": self.transcription.describe(),
            "backend": self.backend,
            "model": dataclasses.asdict(self.model),
            "floquet_method": self.floquet_method,
            "max_halvings": self.max_halvings,
            "locate_boundary": self.locate_boundary,
            "boundary_xtol": self.boundary_xtol,
        }
        if self.controller is not None:  # (absent otherwise: open-loop sweeps keep their digests)
            d["controller"] = self.controller.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SweepSpec":
        transcription = transcription_from(d["transcription"])
        return cls(axes=tuple((n, tuple(v)) for n, v in d["axes"]), params=FlyParams.from_dict(d["params"]),
                   transcription=transcription, backend=d["backend"], model=ModelOptions(**d["model"]),
                   floquet_method=d["floquet_method"], max_halvings=d["max_halvings"],
                   locate_boundary=d["locate_boundary"], boundary_xtol=d["boundary_xtol"],
                   controller=None if d.get("controller") is None else Controller.from_dict(d["controller"]))

    def digest(self) -> str:
        """Identity of the sweep (what a checkpoint must match to be resumed)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class Chain:
    """One continuation chain: the fixed index on the first axis (or None) and the visiting order."""

    id: int
    outer: int | None
    start: int
    n: int


def chains_of(spec_: SweepSpec) -> list[Chain]:
    """The continuation chains of a sweep: one per value of the first axis (one in total for a 1-D sweep)."""
    name, vals = spec_.axes[-1]
    base = spec_.controller.get(name) if is_controller_parameter(name) else spec_.params.get(name)
    start = int(np.argmin(np.abs(np.asarray(vals) - base)))
    n = len(vals)
    if len(spec_.axes) == 1:
        return [Chain(0, None, start, n)]
    return [Chain(i, i, start, n) for i in range(len(spec_.axes[0][1]))]


def _axis_spec(name: str):
    """The ParamSpec of an axis: a model parameter or a controller parameter."""
    return controller_spec(name) if is_controller_parameter(name) else spec(name)


def _axis_unit(name: str, controller) -> str:
    """An axis's unit as a person reads it: a controller gain's actuator unit A replaced by the actuator's own."""
    unit = _axis_spec(name).unit
    if controller is not None and is_controller_parameter(name):
        import re

        unit = re.sub(r"\bA\b", controller.to_dict()["actuator_unit"], unit)
    return unit


def _point_values(spec_: SweepSpec, chain: Chain, value: float) -> dict[str, float]:
    vals = {spec_.axes[-1][0]: value}
    if chain.outer is not None:
        vals[spec_.axes[0][0]] = spec_.axes[0][1][chain.outer]
    return vals


def _point_params(spec_: SweepSpec, chain: Chain, value: float) -> FlyParams:
    vals = _point_values(spec_, chain, value)
    return spec_.params.with_values(**{k: v for k, v in vals.items() if not is_controller_parameter(k)})


def _point_controller(spec_: SweepSpec, chain: Chain, value: float) -> Controller | None:
    if spec_.controller is None:
        return None
    vals = _point_values(spec_, chain, value)
    return spec_.controller.with_values(**{k: v for k, v in vals.items() if is_controller_parameter(k)})


def _record(orbit, wall: float) -> dict:
    mu = orbit.multipliers
    return {
        "success": bool(orbit.success),
        "mean_vx": float(orbit.mean_vx),
        "mean_vz": float(orbit.mean_vz),
        "max_abs_multiplier": float(orbit.max_abs_multiplier),
        "A_b_deg": float(orbit.A_b_deg),
        "delta_phi_deg": float(orbit.delta_phi_deg),
        "iterations": int(orbit.iterations),
        "wall_time_s": float(wall),
        "multipliers": [[float(m.real), float(m.imag)] for m in mu],
        "message": orbit.message,
    }


class _Solver:
    def __init__(self, spec_: SweepSpec, chain: Chain, stop: threading.Event | None = None,
                 backend: str | None = None):
        self.spec, self.chain, self.stop = spec_, chain, stop
        self.backend = sweep_backend(spec_) if backend is None else backend
        self.stats = {"solves": 0, "kinsol": 0, "newton": 0, "ipopt": 0, "FJ": 0, "jacobian_previous": 0,
                      "jacobian_own": 0}

    def _count(self, o):
        self.stats["solves"] += 1
        ev = o.solution.evaluations if o.solution is not None else {}
        if ev.get("solver") in self.stats:
            self.stats[ev["solver"]] += 1
        self.stats["FJ"] += int(ev.get("FJ", 0))
        if ev.get("solver_jacobian") in ("previous", "own"):
            self.stats["jacobian_" + ev["solver_jacobian"]] += 1
        return o

    def solve(self, value: float, guess, cold: bool = False):
        """The orbit at ``value`` of the continued parameter, from ``guess`` (a neighbouring orbit on the chain:
        Newton from its tangent predictor; IPOPT if that fails)."""
        # IPOPT catches Ctrl-C inside its iterations and returns a failure; a requested stop is honoured here
        if self.stop is not None and self.stop.is_set():
            raise KeyboardInterrupt
        prob = PeriodicProblem(params=_point_params(self.spec, self.chain, value), model=self.spec.model)
        axis = self.spec.axes[-1][0]  # the continued parameter: the tangent predictor's direction (a controller
        #                               parameter leaves the orbit as it is: no direction)
        kw = dict(transcription=self.spec.transcription, floquet_method=self.spec.floquet_method,
                  backend=self.backend, direction=None if is_controller_parameter(axis) else axis)
        if cold:  # Newton from a forward sweep of one period; IPOPT (globalised) if that fails
            o = self._count(solve_orbit(prob, solver=Newton(), guess=None, **kw))
            if not o.success:
                o = self._count(solve_orbit(prob, solver=Ipopt(), guess=None, **kw))
        else:
            o = self._count(solve_orbit(prob, solver=Newton(), guess=guess, **kw))
            if not o.success:
                o = self._count(solve_orbit(prob, solver=Ipopt(), guess=guess, **kw))
        controller = _point_controller(self.spec, self.chain, value)
        return o if controller is None else attach_controller(o, controller)  # a 3-D controller: the 3-D loop

    def continue_to(self, v_prev: float, v: float, prev, depth: int):
        """Solve at v from the solution at v_prev, halving the step on failure."""
        o = self.solve(v, prev)
        if o.success or depth >= self.spec.max_halvings:
            return o
        mid = 0.5 * (v_prev + v)
        om = self.continue_to(v_prev, mid, prev, depth + 1)
        if not om.success:
            return o
        return self.continue_to(mid, v, om, depth + 1)


def _critical(orbit) -> str:
    m = orbit.multipliers[int(np.argmax(np.abs(orbit.multipliers)))]
    if abs(m.imag) > 1e-8:
        return "complex pair"
    return "+1" if m.real > 0 else "-1"


def _locate_crossing(sol: _Solver, va: float, oa, vb: float, ob, xtol: float) -> dict | None:
    """Brent's method on f(v) = max|mu(v)| - 1 between two converged neighbours of a chain."""
    from scipy.optimize import brentq

    cache = {va: oa, vb: ob}

    def f(v):
        near = min(cache, key=lambda u: abs(u - v))
        o = sol.solve(v, cache[near])
        if not o.success:
            raise RuntimeError(f"orbit solve failed at {v}")
        cache[v] = o
        return o.max_abs_multiplier - 1.0

    try:
        v = brentq(f, va, vb, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=100)
    except (RuntimeError, ValueError):
        return None
    o = cache.get(v) or sol.solve(v, cache[min(cache, key=lambda u: abs(u - v))])
    return {"value": float(v), "type": _critical(o), "mean_vz": float(o.mean_vz),
            "outer": None if sol.chain.outer is None else float(sol.spec.axes[0][1][sol.chain.outer]),
            "max_abs_multiplier": float(o.max_abs_multiplier)}


_ENGINE_LOCK = threading.Lock()
"""CasADi and IPOPT are not thread-safe: chains run one at a time in a process, whatever executor calls them."""


def run_chain(spec_dict: dict, chain: Chain, backend: str | None = None) -> dict:
    """Compute one chain (module docstring) with ``backend`` (default: :func:`sweep_backend`).  Top-level and
    picklable, for any executor.

    Returns {"chain": id, "points": [[inner index, record], ...], "crossings": [...], "stats": {"solves", "kinsol",
    "newton", "ipopt", "FJ", "jacobian_previous", "jacobian_own"}, "plausibility": [message, ...], "code":
    :func:`code_identity`} (the numbers of orbit solves, by solver, of system Jacobians at solutions, and of warm
    KINSOL solves that iterated with the previous solution's Jacobian or had to repeat with their own; boundary
    location included; the distinct plausibility warnings of its orbits; the code that computed it).
    """
    with _ENGINE_LOCK:
        return _run_chain(spec_dict, chain, None, backend)


def _run_chain(spec_dict: dict, chain: Chain, stop: threading.Event | None = None,
               backend: str | None = None) -> dict:
    # plausibility warnings repeat for every orbit of a chain: collect them (once each) for the caller to report
    # in one line, instead of a warning with a source line per orbit from every worker process
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PlausibilityWarning)
        res = _chain_points(spec_dict, chain, stop, backend)
    if stop is not None and stop.is_set():
        # Ctrl-C reached an orbit solve whose solver swallowed it (IPOPT returns a failure) or which reported it as
        # a failed point: the chain's last points may be interruptions, not results -- it is not saved
        raise KeyboardInterrupt
    notes = []
    for w in caught:
        if issubclass(w.category, PlausibilityWarning):
            if str(w.message) not in notes:
                notes.append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    res["plausibility"] = notes
    return res


def _chain_points(spec_dict: dict, chain: Chain, stop: threading.Event | None, backend: str | None) -> dict:
    spec_ = SweepSpec.from_dict(spec_dict)
    vals = spec_.axes[-1][1]
    sol = _Solver(spec_, chain, stop, backend)
    points: dict[int, dict] = {}
    t0 = time.perf_counter()
    o0 = sol.solve(vals[chain.start], None, cold=True)
    points[chain.start] = _record(o0, time.perf_counter() - t0)
    solved = {chain.start: o0}
    crossings = []
    for direction in (+1, -1):
        prev_i, prev = chain.start, o0
        i = chain.start + direction
        while 0 <= i < chain.n:
            t0 = time.perf_counter()
            if prev.success:
                o = sol.continue_to(vals[prev_i], vals[i], prev, 0)
            else:
                o = sol.solve(vals[i], None, cold=True)
            points[i] = _record(o, time.perf_counter() - t0)
            if o.success:
                if spec_.locate_boundary and prev.success and \
                        (prev.max_abs_multiplier - 1.0) * (o.max_abs_multiplier - 1.0) < 0:
                    a, b = sorted([(vals[prev_i], prev), (vals[i], o)], key=lambda z: z[0])
                    c = _locate_crossing(sol, a[0], a[1], b[0], b[1], spec_.boundary_xtol)
                    if c is not None:
                        crossings.append(c)
                prev_i, prev = i, o
                solved[i] = o
            i += direction
    crossings.sort(key=lambda c: c["value"])
    return {"chain": chain.id, "points": [[i, points[i]] for i in sorted(points)], "crossings": crossings,
            "stats": dict(sol.stats), "code": code_identity(sol.backend)}


# --- checkpoints -----------------------------------------------------------------------------------------------
def _line(obj: dict) -> str:
    body = json.dumps(obj, sort_keys=True, allow_nan=True)
    return json.dumps({"sha256": hashlib.sha256(body.encode()).hexdigest(), "data": obj}, allow_nan=True) + "\n"


def _parse_line(text: str) -> dict | None:
    try:
        d = json.loads(text)
        body = json.dumps(d["data"], sort_keys=True, allow_nan=True)
        if hashlib.sha256(body.encode()).hexdigest() != d["sha256"]:
            return None
        return d["data"]
    except (ValueError, KeyError, TypeError):
        return None


class CodeChangedError(CheckpointError):
    """A checkpoint written by other code than this process runs (another flycas version, edited sources, another
    backend); ``then`` and ``now`` are the two :func:`code_identity` records (``then`` None: not recorded)."""

    def __init__(self, message: str, then: dict | None = None, now: dict | None = None):
        super().__init__(message)
        self.then, self.now = then, now


def _header(spec_: SweepSpec, code: dict) -> dict:
    return {"flycas_sweep_checkpoint": 2, "spec_sha256": spec_.digest(), "spec": spec_.to_dict(), "code": code}


def _code_changed(path, then: dict | None, now: dict) -> CodeChangedError:
    return CodeChangedError(
        f"{path}: the checkpoint was written by {_describe_code(then)}, but this is {_describe_code(now)}: resuming "
        "would mix chains computed by two codes. Compute the sweep again with this code (CLI: --resume "
        "--if-code-changed recompute; Python: run_sweep(..., resume=True, on_code_change='recompute')), or resume "
        "with the code that wrote it", then, now)


def read_checkpoint(path: pathlib.Path, spec_: SweepSpec, code: dict | None = None) -> dict[int, dict]:
    """Finished chains in a checkpoint.  A torn last line (a killed writer) is dropped with a warning; any other
    damage, or a checkpoint of a different sweep, raises :class:`CheckpointError`; one written by other code than
    ``code`` (default: :func:`code_identity` with the sweep's backend) -- in its header or in any chain -- raises
    :class:`CodeChangedError`, whose message names both."""
    code = code_identity(sweep_backend(spec_)) if code is None else code
    raw = path.read_text().splitlines(keepends=True)
    if not raw:
        return {}
    header = _parse_line(raw[0])
    if header is None or header.get("flycas_sweep_checkpoint") not in (1, 2):
        raise CheckpointError(f"{path}: not a flycas sweep checkpoint, or its header is corrupt")
    if header.get("spec_sha256") != spec_.digest():
        raise CheckpointError(f"{path}: the checkpoint belongs to a different sweep (grid or settings changed); "
                              "delete it or restore the original problem")
    if header.get("code") != code:
        raise _code_changed(path, header.get("code"), code)
    out: dict[int, dict] = {}
    for k, text in enumerate(raw[1:], start=2):
        d = _parse_line(text)
        last = k == len(raw)
        if d is None or not text.endswith("\n"):
            if last:
                warnings.warn(f"{path}: line {k} is incomplete (interrupted write); that chain is recomputed")
                continue
            raise CheckpointError(f"{path}: line {k} is corrupt (checksum mismatch); the checkpoint cannot be "
                                  "trusted -- delete it to start over")
        if d["chain"] in out:
            raise CheckpointError(f"{path}: chain {d['chain']} appears twice")
        if d.get("code") != code:
            raise _code_changed(path, d.get("code"), code)
        out[d["chain"]] = d
    return out


class _Lock:
    """An exclusive lock file (O_EXCL) holding the owner's pid; a lock whose owner is gone is taken over."""

    def __init__(self, path: pathlib.Path):
        self.path = path

    def __enter__(self):
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                with os.fdopen(fd, "w") as fh:
                    fh.write(str(os.getpid()))
                return self
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or "0")
                except (OSError, ValueError):
                    pid = 0
                if pid > 0 and _alive(pid):
                    raise FlycasError(f"{self.path}: another sweep (pid {pid}) is writing to this output; "
                                      "wait for it or choose another --out") from None
                self.path.unlink(missing_ok=True)
        raise FlycasError(f"{self.path}: could not take the lock")

    def __exit__(self, *exc):
        self.path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# --- results ---------------------------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """A finished sweep: the spec, per-point arrays (shape = grid), multipliers (grid + 4), boundary crossings, and
    ``stats``: the numbers of orbit solves (by solver) and of system Jacobians at solutions over all chains."""

    spec: SweepSpec
    data: dict[str, np.ndarray]
    multipliers: np.ndarray
    crossings: list[dict]
    wall_time_s: float = 0.0
    stats: dict = field(default_factory=dict)

    @property
    def n_failed(self) -> int:
        return int(np.sum(~self.data["success"].astype(bool)))

    def to_dataset(self):
        """An xarray Dataset, CF-compliant (CF-1.10): labelled axes with units, every per-point quantity with its
        ``long_name`` and ``units``, ``success`` as a flag variable, the settings as global attributes."""
        import xarray as xr

        dims = list(self.spec.names)
        ctl = self.spec.controller
        coords = {n: (n, np.asarray(v), {"units": _axis_unit(n, ctl), "long_name": _axis_spec(n).doc})
                  for n, v in self.spec.axes}
        n_modes = self.multipliers.shape[-1]
        nb = len(self.crossings)
        coords["mode"] = ("mode", np.arange(n_modes, dtype=np.int32),
                          {"long_name": "index of the Floquet multiplier, by decreasing modulus", "units": "1"})
        coords["crossing"] = ("crossing", np.arange(nb, dtype=np.int32),
                              {"long_name": "index of a located stability-boundary crossing", "units": "1"})
        data_vars = {}
        for k in POINT_FIELDS:
            arr = self.data[k]
            attrs = {"units": UNITS[k], "long_name": LONG_NAMES[k]}
            if k == "success":
                arr = arr.astype(np.int8)
                attrs = {"long_name": LONG_NAMES[k], "flag_values": np.array([0, 1], dtype=np.int8),
                         "flag_meanings": "failed converged"}
            data_vars[k] = (dims, arr, attrs)
        data_vars["multipliers_real"] = (dims + ["mode"], self.multipliers.real,
                                         {"units": "1", "long_name": "real part of the Floquet multiplier"})
        data_vars["multipliers_imag"] = (dims + ["mode"], self.multipliers.imag,
                                         {"units": "1", "long_name": "imaginary part of the Floquet multiplier"})
        inner, outer = self.spec.names[-1], self.spec.names[0]
        data_vars["boundary_value"] = (["crossing"], np.array([c["value"] for c in self.crossings], float),
                                       {"units": _axis_unit(inner, ctl), "long_name": f"{inner} where max|mu| = 1"})
        data_vars["boundary_outer"] = (["crossing"], np.array([np.nan if c["outer"] is None else c["outer"]
                                                               for c in self.crossings], float),
                                       {"units": _axis_unit(outer, ctl) if len(dims) == 2 else "1",
                                        "long_name": (f"{outer} of the chain the crossing lies on" if len(dims) == 2
                                                      else "unused (one-axis sweep)")})
        data_vars["boundary_type"] = (["crossing"], np.array([c["type"] for c in self.crossings] if nb else [],
                                                             dtype=object).astype(str),
                                      {"long_name": "how max|mu| crosses 1: '+1', '-1' or 'complex pair'"})
        attrs = {
            "Conventions": "CF-1.10",
            "title": "flycas parameter sweep of periodic orbits",
            "source": f"flycas {__version__}",
            "references": "Noest & Wang, J. Fluid Mech. 2018, Optimal wing hinge position for fast ascent in a "
                          "model fly",
            "flycas_version": __version__,
            "swept": json.dumps(list(self.spec.names)),
            "spec": json.dumps(self.spec.to_dict(), sort_keys=True),
            "fixed_params": json.dumps(self.spec.params.to_dict(), sort_keys=True),
            "n_failed": self.n_failed,
            "wall_time_s": float(self.wall_time_s),
        }
        return xr.Dataset(data_vars, coords=coords, attrs=attrs)

    def save(self, path) -> None:
        """Write the netCDF file atomically."""
        from .io import write_netcdf_atomic

        write_netcdf_atomic(self.to_dataset(), path)


def load(path):
    """Read a sweep results file back as an xarray Dataset (``success`` as bool); FlycasError for a missing file or
    one that flycas did not write."""
    import xarray as xr

    path = pathlib.Path(path)
    if not path.is_file():
        raise FlycasError(f"{path}: no such results file")
    try:
        ds = xr.load_dataset(path, engine="netcdf4")
    except (OSError, ValueError) as err:
        raise FlycasError(f"{path}: not a netCDF results file ({str(err).splitlines()[0][:120]})") from None
    if "success" not in ds or "mean_vz" not in ds:
        raise FlycasError(f"{path}: not a results file of flycas sweep (no success / mean_vz variables)")
    ds["success"] = ds["success"].astype(bool)
    return ds


def _assemble(spec_: SweepSpec, done: dict[int, dict], wall: float) -> SweepResult:
    shape = spec_.shape
    data = {k: np.full(shape, np.nan) for k in POINT_FIELDS}
    data["success"] = np.zeros(shape, dtype=bool)
    data["iterations"] = np.full(shape, -1, dtype=np.int64)
    n_modes = max([4] + [len(rec["multipliers"]) for ch in done.values() for _, rec in ch["points"]])
    mult = np.full(shape + (n_modes,), np.nan + 0j)
    crossings = []
    for cid in sorted(done):
        ch = done[cid]
        chain = chains_of(spec_)[cid]
        for i, rec in ch["points"]:
            idx = (i,) if chain.outer is None else (chain.outer, i)
            for k in POINT_FIELDS:
                data[k][idx] = rec[k]
            mult[idx][: len(rec["multipliers"])] = [complex(a, b) for a, b in rec["multipliers"]]
        crossings.extend(ch["crossings"])
    stats: dict[str, int] = {}
    for ch in done.values():
        for k, v in ch.get("stats", {}).items():
            stats[k] = stats.get(k, 0) + int(v)
    return SweepResult(spec_, data, mult, crossings, wall, stats)


def _on_interrupt(stop: threading.Event):
    """Make Ctrl-C also set ``stop`` (IPOPT swallows the KeyboardInterrupt it receives); returns the previous
    handler, or None where handlers cannot be set (not the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        stop.set()
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    return previous


def _dask_threads(executor) -> int:
    """The largest number of threads of a Dask cluster's workers (0 when ``executor`` is not Dask's)."""
    client = executor if hasattr(executor, "scheduler_info") else getattr(executor, "_client", None)
    if client is None or not hasattr(client, "scheduler_info"):
        return 0
    workers = client.scheduler_info().get("workers", {})
    return max((int(w.get("nthreads", 1)) for w in workers.values()), default=0)


def _as_executor(executor):
    """A Dask Client is accepted in place of its executor."""
    if hasattr(executor, "get_executor") and hasattr(executor, "scheduler_info"):
        return executor.get_executor()
    return executor


def run_sweep(spec_: SweepSpec, out=None, executor: cf.Executor | None = None, workers: int = 1,
              resume: bool = False, progress: bool | None = None, log=None,
              on_code_change: str = "refuse") -> SweepResult:
    """Run a sweep (module docstring).

    Parameters
    ----------
    spec_ : SweepSpec
    out : path of the netCDF result (None: keep in memory only, no checkpoint)
    executor : any concurrent.futures.Executor, or a ``dask.distributed.Client``; default: a local process pool
        with ``workers`` processes (``workers=1``: run in this process).  CasADi and IPOPT are not thread-safe:
        chains in one process run one at a time, so Dask workers should have one thread each
        (``dask worker ADDRESS --nthreads 1 --nworkers N``); a threaded worker is safe but no faster, and a
        message says so.
    resume : continue from ``<out>.checkpoint.jsonl``; without it an existing checkpoint is an error
    on_code_change : what a resume does with a checkpoint written by other code (another flycas version, edited
        sources, another backend: :func:`code_identity`): 'refuse' (:class:`CodeChangedError`, naming both codes) or
        'recompute' (discard its chains and compute the sweep again, with a message)
    progress : show a tqdm progress bar (default: when stderr is a terminal)
    log : callable for messages (default: warnings.warn); the CLI passes a printer to stderr

    Notes
    -----
    With ``workers > 1`` the pool's processes are started by "spawn", which imports the calling script again: in a
    script, call :func:`run_sweep` under ``if __name__ == "__main__":``.
    """
    say = log if log is not None else (lambda message: warnings.warn(message, stacklevel=3))
    if on_code_change not in ON_CODE_CHANGE:
        raise FlycasError(f"on_code_change = {on_code_change!r}: expected one of {ON_CODE_CHANGE}")
    chains = chains_of(spec_)
    spec_dict = spec_.to_dict()
    backend = sweep_backend(spec_)
    code = code_identity(backend)
    done: dict[int, dict] = {}
    ckpt = lock = None
    threads = _dask_threads(executor) if executor is not None else 0
    if threads > 1:
        say(f"flycas: the Dask workers have {threads} threads each; CasADi and IPOPT are not thread-safe, so each "
            "worker runs one chain at a time -- start workers with `dask worker ADDRESS --nthreads 1 --nworkers N` "
            "to use every core")
    executor = _as_executor(executor)
    if out is not None:
        try:  # fail before computing anything if the result file could not be written
            import netCDF4  # noqa: F401
            import xarray  # noqa: F401
        except ImportError as err:
            raise FlycasError(f"writing {out} needs xarray and netCDF4 ({err}): pip install 'flycas[io]'") from None
        out = pathlib.Path(out)
        if not out.parent.exists():
            raise FlycasError(f"{out}: directory {out.parent} does not exist")
        ckpt = out.with_name(out.name + ".checkpoint.jsonl")
        lock = _Lock(out.with_name(out.name + ".lock"))
        lock.__enter__()
    try:
        if ckpt is not None and ckpt.exists():
            if not resume:
                raise FlycasError(f"{ckpt} exists from an interrupted sweep: resume it (CLI: --resume; Python: "
                                  "run_sweep(..., resume=True)) or delete it to start over")
            try:
                done = read_checkpoint(ckpt, spec_, code)
                say(f"flycas: resuming from {ckpt}: {len(done)} of {len(chains)} chains already done")
            except CodeChangedError as err:
                if on_code_change != "recompute":
                    raise
                done = {}
                say(f"flycas: {ckpt} was written by {_describe_code(err.then)}, this is {_describe_code(err.now)}: "
                    "its chains are discarded and the sweep is computed again (on_code_change='recompute')")
            # rewrite the checkpoint without a torn tail so that appends stay well-formed
            text = _line(_header(spec_, code))
            text += "".join(_line(done[c]) for c in sorted(done))
            from .io import write_bytes_atomic

            write_bytes_atomic(ckpt, text.encode())
        elif ckpt is not None:
            if resume:
                say(f"flycas: nothing to resume ({ckpt} does not exist): computing the sweep from the start")
            with open(ckpt, "w") as fh:
                fh.write(_line(_header(spec_, code)))
                fh.flush()
                os.fsync(fh.fileno())
        todo = [c for c in chains if c.id not in done]
        n_points = int(np.prod(spec_.shape))
        show = sys.stderr.isatty() if progress is None else progress
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=n_points, initial=sum(len(d["points"]) for d in done.values()), unit="pt",
                       desc="sweep", file=sys.stderr)
        failures = sum(1 for d in done.values() for _, r in d["points"] if not r["success"])
        start = time.perf_counter()

        noted: set[str] = set()

        def finished(res: dict) -> None:
            nonlocal failures
            if res.get("code") != code:  # a worker with another flycas (a Dask cluster installed apart)
                raise FlycasError(f"chain {res['chain']} was computed by {_describe_code(res.get('code'))} on a "
                                  f"worker, but this sweep runs {_describe_code(code)}: every worker must run the "
                                  "same flycas")
            done[res["chain"]] = res
            for msg in res.get("plausibility", ()):
                if msg not in noted:
                    noted.add(msg)
                    if log is None:  # library use: a PlausibilityWarning, which callers can filter
                        warnings.warn(msg, PlausibilityWarning, stacklevel=2)
                    else:
                        log(f"flycas: plausibility: {msg}")
            if ckpt is not None:
                with open(ckpt, "a") as fh:
                    fh.write(_line(res))
                    fh.flush()
                    os.fsync(fh.fileno())
            failures += sum(1 for _, r in res["points"] if not r["success"])
            if bar is not None:
                bar.update(len(res["points"]))
                bar.set_postfix(failed=failures)

        own = None
        if executor is None and workers > 1:
            import multiprocessing as mp

            own = cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
            executor = own
        stop = threading.Event()
        previous = _on_interrupt(stop) if executor is None else None
        try:
            if executor is None:
                for c in todo:
                    with _ENGINE_LOCK:
                        finished(_run_chain(spec_dict, c, stop, backend))
            else:
                futs = [executor.submit(run_chain, spec_dict, c, backend) for c in todo]
                for fut in cf.as_completed(futs):
                    finished(fut.result())
        except BrokenProcessPool:
            if ckpt is not None and not done:
                ckpt.unlink(missing_ok=True)  # nothing finished: nothing to resume
            raise FlycasError("the sweep's worker processes could not start (they are started by 'spawn', which "
                              "imports the calling script again): in a script, call run_sweep under "
                              "`if __name__ == \"__main__\":`") from None
        except (KeyboardInterrupt, Exception) as err:
            if not isinstance(err, KeyboardInterrupt) and not stop.is_set():
                raise
            # a Ctrl-C raised inside a C extension's callback arrives wrapped (SystemError: "... returned a result
            # with an exception set", from the KeyboardInterrupt): once a stop is requested it is the interrupt
            if ckpt is not None:
                raise KeyboardInterrupt(f"interrupted: {len(done)} of {len(chains)} chains are saved in {ckpt}; "
                                        "rerun with --resume (Python: resume=True) to continue") from None
            raise KeyboardInterrupt("interrupted (nothing was saved: no output file)") from None
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
            if own is not None:
                own.shutdown(cancel_futures=True)
            if bar is not None:
                bar.close()
        result = _assemble(spec_, done, time.perf_counter() - start)
        if out is not None:
            result.save(out)
            ckpt.unlink(missing_ok=True)
        return result
    finally:
        if lock is not None:
            lock.__exit__(None, None, None)
