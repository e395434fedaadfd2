"""The public continuation of the fly: :func:`continue_orbit` (exported as ``flycas.continue_orbit``).

One entry point from whatever a user has -- a :class:`~flycas.orbit.PeriodicProblem`, a solved
:class:`~flycas.orbit.PeriodicOrbit`, a problem file or a shipped problem's name -- to a branch of periodic flight
in one parameter, named by its user-facing name and unit, with its located bifurcations
(:class:`flycas.branches.ContinuationResult`; :mod:`flycas.branches` does the work, :mod:`flycas.diagrams` draws
it).  A module of its own because it reads problem files (:mod:`flycas.problems`), which themselves build the
continuation specs of :mod:`flycas.branches`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from .branches import ContinuationResult, ContinuationSpec, run_continuation
from .errors import FlycasError
from .orbit import Condition, PeriodicOrbit, PeriodicProblem
from .periodic import ContinuationOptions
from .phase import fly_ode
from .problems import Problem, load_problem

__all__ = ["continue_orbit"]


def continue_orbit(problem_or_orbit, parameter: str, stop: float, *, max_steps: int | None = None,
                   options: ContinuationOptions | None = None, detect=None, transcription=None,
                   backend: str | None = None, floquet_method: str | None = None,
                   progress: Callable[[str, Any], None] | None = None) -> ContinuationResult:
    """Continue the fly's periodic flight in one parameter, by pseudo-arclength, and locate its bifurcations.

    Parameters
    ----------
    problem_or_orbit : where the branch starts:
        a :class:`~flycas.orbit.PeriodicProblem` (solved first, IPOPT from rest), a solved
        :class:`~flycas.orbit.PeriodicOrbit` (continued from as it is: same parameters, free parameters and
        conditions, transcription and backend), a problem file's path or a shipped problem's name (kind 'orbit' or
        'continue'; a 'continue' file's other settings are kept), or a :class:`~flycas.problems.Problem`
    parameter : the continued parameter by its user-facing name, e.g. ``"stroke_amplitude_deg"``; it starts at
        the start's value
    stop : where the branch ends, in the parameter's user unit (deg, mm, ...)
    max_steps : the step limit (default: a 'continue' file's, else 200)
    options : :class:`~flycas.periodic.ContinuationOptions` (steps in the engine's scaled arclength);
    detect : the bifurcation kinds to locate (default all: 'fold', 'period_doubling', 'neimark_sacker',
        'branch_point'); overrides ``options.detect``
    transcription, backend, floquet_method : for a problem (default: the problem file's, else multiple shooting
        20 x 8, the compiled backend where a C compiler exists, 'schur'); an orbit keeps its own
    progress : ``progress(stage, solution)`` after every point, as for ``flycas.branches.run_continuation``

    Returns
    -------
    ContinuationResult
        ``success``, ``status`` and ``message`` (user units); ``values(name)`` along the branch in user units,
        ``stable``, ``max_abs_multiplier``, ``located`` (the bifurcations as user-facing records),
        ``orbit(i)`` the :class:`~flycas.orbit.PeriodicOrbit` of point i, ``branch`` the engine's
        :class:`~flycas.periodic.Branch`; ``save(path)`` writes the CF netCDF file of ``flycas continue --out``,
        which :func:`flycas.diagrams.bifurcation_diagram` draws.

    Examples
    --------
    >>> import flycas                                                              # doctest: +SKIP
    >>> start = flycas.PeriodicProblem(flycas.FlyParams().with_values(stroke_amplitude_deg=50))  # doctest: +SKIP
    >>> res = flycas.continue_orbit(start, parameter="stroke_amplitude_deg", stop=70)  # doctest: +SKIP
    >>> [(b["kind"], round(b["value"], 2)) for b in res.located]                   # doctest: +SKIP
    [('neimark_sacker', 59.44)]
    """

    src = problem_or_orbit
    if isinstance(src, (str, bytes)) or hasattr(src, "__fspath__"):
        src = load_problem(src)
    start = None
    base: dict[str, Any] = {}
    if isinstance(src, Problem):
        if src.kind == "continue":
            cs = src.continuation_spec()
            base = {f.name: getattr(cs, f.name) for f in dataclasses.fields(cs)}
        elif src.kind != "orbit":
            raise FlycasError(f"{src.source}: kind = {src.kind!r}; continue_orbit starts from a problem of kind "
                              "'orbit' or 'continue'")
        base.setdefault("transcription", src.transcription)
        base.setdefault("backend", src.backend)
        base.setdefault("floquet_method", src.floquet_method)
        src = src.periodic_problem()
    if isinstance(src, PeriodicOrbit):
        if src.solution is None:
            raise FlycasError("problem_or_orbit: an orbit loaded from a file has no solver state to continue from; "
                              "pass its problem (or solve it again with guess=orbit)")
        if not src.success:
            raise FlycasError(f"problem_or_orbit: the orbit did not converge ({src.message})")
        start = src
        sol = src.solution
        cond = tuple(Condition(q, v) for q, v in sol.conditions.items())
        base.update(params=src.params, free=tuple(src.free), conditions=cond, model=src.model_options,
                    transcription=sol.transcription, backend=sol.backend, floquet_method=sol.floquet_method)
    elif isinstance(src, PeriodicProblem):
        base.update(params=src.params, free=src.free, conditions=src.conditions, model=src.model)
    else:
        raise FlycasError(f"problem_or_orbit: expected a PeriodicProblem, a PeriodicOrbit, a Problem or a problem "
                          f"file, got {type(problem_or_orbit).__name__}")
    if start is None:
        if transcription is not None:
            base["transcription"] = transcription
        if backend is not None:
            base["backend"] = backend
        if floquet_method is not None:
            base["floquet_method"] = floquet_method
    opts = options if options is not None else base.get("options", ContinuationOptions())
    if detect is not None:
        opts = dataclasses.replace(opts, detect=tuple(detect))
    if parameter != base.get("parameter", parameter) or base.get("curve_parameter") == parameter:
        base.update(curve=None, curve_parameter=None, curve_range=None, curve_values=())
    base.update(parameter=parameter, stop=float(stop), options=opts,
                max_steps=max_steps if max_steps is not None else base.get("max_steps", 200))
    if start is not None and start.solution.ode != fly_ode(base["model"]):
        raise FlycasError("problem_or_orbit: the orbit's model differs from the continuation's")
    return run_continuation(ContinuationSpec(**base), progress=progress, start=start)
