"""The ``flycas`` command line.

Exit codes: 0 success; 1 a computation ran but did not succeed (integrator or solver failure, reported on
stdout/JSON, never as an answer), or failed inside the numerical engine; 2 bad input (one line on stderr naming what
to change); 130 interrupted.  ``--debug`` (anywhere on the line) shows tracebacks.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import traceback
import warnings
from typing import Sequence

import numpy as np

from .aero import DEFAULT_N_SPAN
from .errors import FlycasError, PlausibilityWarning
from .params import PARAM_NAMES, SPECS, FlyParams, spec
from .version import __version__

__all__ = ["main", "parse_set", "build_parser"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

QUANTITY_UNITS = {"mean_vz": "m/s", "mean_vx": "m/s", "A_b_deg": "deg", "delta_phi_deg": "deg",
                  "mean_pitch_deg": "deg"}


class _ArgumentError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so that all bad input takes the same exit-2 path."""

    def error(self, message):  # noqa: D401
        raise _ArgumentError(f"{self.prog}: {message}")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions kept as written; every meaningful default shown in --help (not None, False or empty, and not
    where the help text already states it)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, [], argparse.SUPPRESS) or not action.option_strings:
            return text
        return text + " (default: %(default)s)"


def parse_set(items: Sequence[str] | None) -> dict[str, float]:
    """Parse ``--set name=value`` items into {user-facing name: float}; raise FlycasError naming the bad item."""
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise FlycasError(f"--set {item!r}: expected name=value, e.g. --set hinge_height_mm=2")
        name, _, text = item.partition("=")
        name = name.strip()
        sp = _any_spec(name)  # unknown names raise with a suggestion
        try:
            value = float(text)
        except ValueError:
            raise FlycasError(f"--set {name}={text!r}: not a number (expected {sp.range_text()}{sp.unit_text})") \
                from None
        out[name] = value
    return out


def _any_spec(name: str):
    """The ParamSpec of a model parameter or of a controller parameter (``controller_*``); unknown names raise with
    the nearest of both lists."""
    from .control.controller import CONTROLLER_PARAMETERS, controller_spec, is_controller_parameter
    from .params import is_coefficient_name, unknown_name_message

    if is_controller_parameter(name):
        return controller_spec(name)
    if name in PARAM_NAMES or is_coefficient_name(name):
        return spec(name)
    raise FlycasError(unknown_name_message(name, PARAM_NAMES + CONTROLLER_PARAMETERS, "parameter"))


def _jsonable(obj):
    from .io import jsonable

    return jsonable(obj)


def _format_multipliers(mu) -> str:
    """Multipliers as text: real ones as 1.23456, complex ones as 1.23456+0.01234i."""
    return ", ".join(f"{m.real:.5f}{m.imag:+.5f}i" if abs(m.imag) > 0 else f"{m.real:.5f}" for m in mu)


def _print_json(obj) -> None:
    print(json.dumps(_jsonable(obj), indent=2, allow_nan=False))


def _value_text(name: str, value: float) -> str:
    sp = spec(name)
    return f"{name} = {value:.6g}{sp.unit_text}"


def _parameter_lines(params: FlyParams, overrides: dict, solved: Sequence[str] = ()) -> list[str]:
    """The parameters that differ from the model fly of the paper, with where each value came from."""
    default = FlyParams().to_dict()
    values = params.to_dict()
    parts = []
    for name in PARAM_NAMES:
        if name in solved:
            parts.append(f"{_value_text(name, values[name])} (solved)")
        elif name in overrides:
            parts.append(f"{_value_text(name, values[name])} (--set)")
        elif values[name] != default[name]:
            parts.append(_value_text(name, values[name]))
    return ["  parameters (others as the paper's fly): " + ("; ".join(parts) if parts else "the paper's fly")]


def _model_options(base, args):
    """The problem's structural model options with --n-span applied."""
    import dataclasses

    if getattr(args, "n_span", None) is None:
        return base
    return dataclasses.replace(base, n_span=args.n_span)


def _check_out(path: str | None, suffixes: tuple[str, ...], force: bool = True) -> None:
    """Validate an output path before any computation (directory exists; extension; no silent overwrite)."""
    if path is None:
        return
    p = pathlib.Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise FlycasError(f"--out {path!r}: expected a file name ending in {' or '.join(suffixes)}")
    if not p.parent.exists():
        raise FlycasError(f"--out {path!r}: directory {p.parent} does not exist")
    if p.exists() and not force:
        raise FlycasError(f"--out {path!r} exists; choose another name, or pass --force to overwrite it")


# --- commands -------------------------------------------------------------------------------------------------
def _cmd_simulate(args) -> int:
    from .model import ModelOptions
    from .simulate import simulate, tethered_force

    overrides = parse_set(args.set)
    params = FlyParams().with_values(_where="--set ", **overrides)
    options = _model_options(ModelOptions(), args)
    if args.beats < 1:
        raise FlycasError(f"--beats {args.beats}: expected an integer >= 1")
    if args.tethered:
        res = tethered_force(params, options=options)
        d = res.to_dict()
        if args.json:
            _print_json(d)
        else:
            fw = d["mean_force_over_weight"]
            print("tethered fly (held upright at rest), wing-beat-averaged aerodynamic force / weight (lab X, Y, Z): "
                  f"({fw[0]:+.3e}, {fw[1]:+.3e}, {fw[2]:+.5f})")
            print(f"  weight m_t g = {d['weight_mN']:.6g} mN; mean force Z = {d['mean_force_mN'][2]:.6g} mN")
            print("\n".join(_parameter_lines(params, overrides)))
        return EXIT_OK
    res = simulate(params, beats=args.beats, kind=args.kind, options=options, backend=args.backend)
    d = res.to_dict()
    if args.json:
        _print_json(d)
    else:
        status = "ok" if res.success else f"FAILED ({res.message})"
        print(f"free flight from rest, {args.kind} model, {res.beats} wing beats: {status}")
        print("\n".join(_parameter_lines(params, overrides)))
        vz, vx = res.mean_vz_per_beat, res.mean_vx_per_beat
        if res.success and len(vz):
            print(f"  mean v_z, last beat: {vz[-1]:+.5f} m/s    mean v_x, last beat: {vx[-1]:+.5f} m/s")
            print(f"  body pitch at the end: {res.pitch_deg[-1]:+.3f} deg")
        print(f"  integration time: {res.wall_time_s:.3f} s")
    return EXIT_OK if res.success else EXIT_FAILED


def _transcription_for(prob, args):
    """The problem's transcription, with --method / --intervals applied (the file's other settings kept when the
    method is unchanged; a new method starts from that method's defaults)."""
    import dataclasses

    from .periodic import Collocation, MultipleShooting

    tr = prob.transcription
    if args.intervals is not None and args.intervals < 1:
        raise FlycasError(f"--intervals {args.intervals}: expected an integer >= 1")
    if args.method:
        current = "collocation" if isinstance(tr, Collocation) else "shooting"
        if args.method != current:
            tr = Collocation() if args.method == "collocation" else MultipleShooting()
    if args.intervals is not None:
        tr = dataclasses.replace(tr, intervals=args.intervals, mesh=None)
    return tr


def _load_kind(path, kind: str, command: str):
    from .problems import load_problem

    prob = load_problem(path)
    if prob.kind != kind:
        cmd = {"orbit": "orbit", "optimize": "optimize", "sweep": "sweep"}.get(prob.kind, prob.kind)
        raise FlycasError(f"{prob.source}: kind = {prob.kind!r}; `flycas {command}` needs kind = {kind!r} "
                          f"(use `flycas {cmd}` for this file)")
    return prob


def _cmd_orbit(args) -> int:
    from .orbit import PeriodicOrbit, solve_orbit

    if str(args.problem).endswith(".json"):
        return _reanalyse_orbit(args, PeriodicOrbit.load(args.problem))
    prob = _load_kind(args.problem, "orbit", "orbit")
    overrides = parse_set(args.set)
    prob = prob.with_overrides(overrides)
    import dataclasses

    prob = dataclasses.replace(prob, model=_model_options(prob.model, args))
    tr = _transcription_for(prob, args)
    _check_out(args.out, (".json",))
    guess = PeriodicOrbit.load(args.guess) if args.guess else None
    if guess is not None:
        guess = guess.s0
    solver = args.solver or prob.solver
    orbit = solve_orbit(prob.periodic_problem(), tr, solver, guess=guess, floquet_method=prob.floquet_method,
                        backend=args.backend or prob.backend)
    if prob.controller is not None:
        from .control.closed_loop import controlled_orbit

        orbit = controlled_orbit(orbit, prob.controller)
    return _report_orbit(args, prob.source, prob.description, orbit, overrides)


def _reanalyse_orbit(args, orbit) -> int:
    if args.set or args.method or args.intervals or args.solver or args.guess:
        raise FlycasError(f"{args.problem}: a saved orbit is re-analysed as it is; --set, --method, --intervals, "
                          "--solver and --guess apply to problem files (use --guess to start from it)")
    return _report_orbit(args, args.problem, "saved orbit", orbit, {})


def _classify_3d(mu3, mu_long) -> list[str]:
    """Label each 3-D multiplier: longitudinal (it is one of the longitudinal map's), heading (the neutral 1) or
    lateral."""
    labels = ["lateral"] * len(mu3)
    free = list(range(len(mu3)))
    for m in mu_long:
        k = min(free, key=lambda i: abs(mu3[i] - m))
        if abs(mu3[k] - m) <= 1e-6 * max(1.0, abs(m)):
            labels[k] = "longitudinal"
            free.remove(k)
    neutral = [i for i in free if abs(mu3[i] - 1.0) <= 1e-8]
    if neutral:
        labels[neutral[0]] = "heading"
    return labels


def _report_orbit(args, source, description, orbit, overrides) -> int:
    d = orbit.to_dict()
    full = None
    if args.full_3d and orbit.success:
        from .stability3d import full_model_multipliers

        full = full_model_multipliers(orbit, backend=orbit.backend).multipliers
        labels = _classify_3d(full, getattr(orbit, "open_loop_multipliers", orbit.multipliers))
        d["multipliers_3d"] = [[float(m.real), float(m.imag)] for m in full]
        d["multipliers_3d_modes"] = labels
        lateral = [abs(m) for m, lab in zip(full, labels) if lab != "heading"]
        d["max_abs_multiplier_3d"] = float(max(lateral))
        d["stable_3d"] = bool(max(lateral) < 1.0)
    if args.out:
        orbit.save(args.out)
    if args.json:
        d.pop("t")
        d.pop("states")
        _print_json(d)
    else:
        print(_orbit_summary(source, description, orbit, overrides))
        if full is not None:
            print("  3-D multipliers (9 minimal coordinates): " + ", ".join(
                f"{_format_multipliers([m])} ({lab})" for m, lab in zip(full, d["multipliers_3d_modes"])))
            verdict = "stable" if d["stable_3d"] else "unstable"
            print(f"  in 3-D: max |mu| = {d['max_abs_multiplier_3d']:.5f} (heading mode excluded) -> {verdict}")
        if args.out:
            print(f"  orbit written to {args.out}")
    return EXIT_OK if orbit.success else EXIT_FAILED


def _orbit_summary(source, description, orbit, overrides) -> str:
    lines = [f"{source}: {description}" if description else str(source)]
    if not orbit.success:
        lines.append(f"  periodic orbit: FAILED -- {orbit.message}; {orbit.iterations} iterations, "
                     f"{orbit.solve_time_s * 1e3:.0f} ms")
        lines.extend(_parameter_lines(orbit.params, overrides))
        lines.append("  no orbit, so no speeds or multipliers are reported; check the parameters (`flycas params`) "
                     "or start from a nearby orbit (--guess ORBIT.json)")
        return "\n".join(lines)
    lines.append(f"  periodic orbit: converged ({orbit.message}); {orbit.iterations} iterations, "
                 f"{orbit.solve_time_s * 1e3:.0f} ms")
    lines.extend(_parameter_lines(orbit.params, overrides, solved=orbit.free))
    lines.append(f"  mean v_x = {_signed(orbit.mean_vx, 6)} m/s   mean v_z = {_signed(orbit.mean_vz, 6)} m/s   "
                 f"mean body pitch = {_signed(orbit.mean_pitch_deg, 4)} deg")
    lines.append(f"  body oscillation A_b = {orbit.A_b_deg:.4f} deg, phase Delta Phi = {orbit.delta_phi_deg:.2f} deg")
    if hasattr(orbit, "controller"):
        lines.extend(_controller_lines(orbit))
        return "\n".join(lines)
    lines.append(f"  Floquet multipliers mu (longitudinal): {_format_multipliers(orbit.multipliers)}")
    lines.append(f"  max |mu| = {orbit.max_abs_multiplier:.5f} -> {'stable' if orbit.stable else 'unstable'} "
                 f"(longitudinal); paper's alpha = exp(mu - 1): max |alpha| = {max(abs(orbit.paper_alpha)):.4f}")
    lines.append(f"  periodicity residual (independent CVODES check): {orbit.periodicity_residual:.2e}")
    lines.extend(_energetics_lines(orbit))
    return "\n".join(lines)


def _controller_lines(orbit) -> list[str]:
    """The closed loop of a ControlledOrbit (text output)."""
    c = orbit.controller
    d = c.to_dict()
    unit = d["actuator_unit"]
    law = c.law()
    lines = [f"  controller: actuator {c.actuator} [{unit}]; " + ", ".join(
        f"{k} = {v:g}" for k, v in d.items() if k.startswith("controller_")
        and (c.actuator == "pause" or "pause" not in k)),
        f"    timing: sensed {360 * ((law.actuation_phase + law.sensing_offset) % 1):g} deg into the wing beat, "
        f"acted on {law.delay} beat(s) later from wing phase {360 * law.actuation_phase:g} deg"]
    lines.append(f"  open-loop multipliers: {_format_multipliers(orbit.open_loop_multipliers)}")
    lines.append(f"    max |mu| = {orbit.open_loop_max_abs_multiplier:.5f} -> "
                 f"{'stable' if orbit.open_loop_stable else 'unstable'} without control")
    nz = [m for m in orbit.multipliers if abs(m) > 1e-12]
    lines.append(f"  closed-loop multipliers ({len(orbit.multipliers)} states, {len(orbit.multipliers) - len(nz)} "
                 f"zero): {_format_multipliers(nz)}")
    lines.append(f"    max |mu| = {orbit.max_abs_multiplier:.5f} -> {'stable' if orbit.stable else 'unstable'} "
                 "with the controller")
    return lines


def _sensitivity_unit(key: str) -> str:
    """'dmean_vz/dstroke_amplitude_deg' -> 'm/s per deg'."""
    num, _, den = key[1:].partition("/d")
    u_num = QUANTITY_UNITS.get(num) or spec(num).unit
    u_den = spec(den).unit
    return f"{u_num} per {u_den}"


def _energetics_lines(orbit) -> list[str]:
    """Power and cost of transport of an orbit, and its plausibility warnings (text output)."""
    e = orbit.energetics
    if not e:
        return []
    cot = e["cost_of_transport"]
    out = [f"  mean power: joints {e['mean_joint_power_mW'] * 1e3:.4f} uW ({e['mass_specific_power_W_kg']:.2f} W/kg; "
           f"{e['mean_positive_joint_power_mW'] * 1e3:.4f} uW without elastic storage), aerodynamic "
           f"{e['mean_aero_power_mW'] * 1e3:.4f} uW, inertial {e['mean_positive_inertial_power_mW'] * 1e3:.4f} uW "
           f"(positive part; mean {e['mean_inertial_power_mW'] * 1e3:+.1e} uW)",
           f"  cost of transport {'undefined (hover)' if cot is None else f'{cot:.4g}'}"]
    out += [f"  warning (plausibility): {m}" for m in orbit.plausibility]
    return out


def _cmd_optimize(args) -> int:
    import dataclasses

    from .optimize import optimize_design

    prob = _load_kind(args.problem, "optimize", "optimize")
    overrides = parse_set(args.set)
    prob = prob.with_overrides(overrides)
    prob = dataclasses.replace(prob, model=_model_options(prob.model, args))
    res = optimize_design(prob.params, prob.design, prob.bounds, prob.objective, prob.transcription,
                          backend=args.backend or prob.backend, sensitivities=prob.sensitivities,
                          model=prob.model)
    d = res.to_dict()
    if args.json:
        _print_json(d)
        return EXIT_OK if res.success else EXIT_FAILED
    print(f"{prob.source}: {prob.description}" if prob.description else prob.source)
    if not res.success:
        print(f"  FAILED: {res.message}; {res.iterations} IPOPT iterations, {res.solve_time_s * 1e3:.0f} ms")
        print("\n".join(_parameter_lines(prob.params, overrides)))
        print("  no optimum is reported")
        return EXIT_FAILED
    print(f"  optimum found: {res.message}; {res.iterations} IPOPT iterations, {res.solve_time_s * 1e3:.0f} ms")
    print("\n".join(_parameter_lines(res.orbit.params, overrides, solved=tuple(res.design))))
    for n, v in res.design.items():
        print(f"  {_value_text(n, v)}")
    print(f"  h* = {res.h_star_mm:.6f} mm   mean v_z* = {res.mean_vz:+.6f} m/s   "
          f"(objective {res.objective} = {res.objective_value:.6g})")
    if res.objective.startswith("max_vz") and res.mean_vz < 0:
        print("  note: the fastest climb at these kinematics is a descent (v_z* < 0): within the bounds no hinge "
              "position lets the fly hover at this stroke amplitude")
    o = res.orbit
    print(f"  multipliers at the optimum: {_format_multipliers(o.multipliers)}  (max |mu| = "
          f"{o.max_abs_multiplier:.5f}, {'stable' if o.stable else 'unstable'})")
    print(f"  A_b = {o.A_b_deg:.4f} deg, Delta Phi = {o.delta_phi_deg:.2f} deg, mean body pitch = "
          f"{_signed(o.mean_pitch_deg, 4)} deg")
    for k, v in res.sensitivities.items():
        print(f"  {k} = {v:.6g} {_sensitivity_unit(k)}")
    return EXIT_OK


def _cmd_sweep(args) -> int:
    import dataclasses

    from .sweep import run_sweep

    prob = _load_kind(args.problem, "sweep", "sweep")
    overrides = parse_set(args.set)
    swept = set(overrides) & {name for name, _ in prob.sweep_axes}
    if swept:
        raise FlycasError(f"--set {sorted(swept)[0]}: that parameter is a swept axis of {prob.source}; "
                          "change the axis in the file instead")
    prob = prob.with_overrides(overrides)
    if args.backend:
        prob = dataclasses.replace(prob, backend=args.backend)
    prob = dataclasses.replace(prob, model=_model_options(prob.model, args))
    if args.workers < 1:
        raise FlycasError(f"--workers {args.workers}: expected >= 1")
    if args.scheduler and args.workers != 1:
        raise FlycasError("--workers and --scheduler exclude each other: the Dask cluster's workers run the chains")
    _check_out(args.out, (".nc",), force=args.force or args.resume)
    executor = client = None
    if args.scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise FlycasError("--scheduler needs Dask: pip install 'flycas[dask]'") from None
        try:
            client = Client(args.scheduler, timeout=30)
        except OSError as err:
            raise FlycasError(f"--scheduler {args.scheduler}: cannot connect ({err})") from None
        executor = client
    try:
        res = run_sweep(prob.sweep_spec(), out=args.out, executor=executor, workers=args.workers,
                        resume=args.resume, progress=False if args.quiet else None, log=_stderr,
                        on_code_change=args.if_code_changed)
    finally:
        if client is not None:
            client.close()
    n = res.data["success"].size
    summary = {"out": args.out, "points": int(n), "failed": res.n_failed, "wall_time_s": res.wall_time_s,
               "points_per_s": n / res.wall_time_s if res.wall_time_s > 0 else None,
               "boundary_crossings": res.crossings}
    if args.json:
        _print_json(summary)
    else:
        print(f"{prob.source}: {n} points, {res.n_failed} failed, {len(res.crossings)} stability-boundary "
              f"crossings located, {res.wall_time_s:.1f} s ({summary['points_per_s']:.1f} points/s)")
        print(f"  written to {args.out}")
    return EXIT_OK if res.n_failed == 0 else EXIT_FAILED


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _cmd_continue(args) -> int:
    import dataclasses

    from .branches import run_continuation

    prob = _load_kind(args.problem, "continue", "continue")
    overrides = parse_set(args.set)
    prob = prob.with_overrides(overrides)
    if args.backend:
        prob = dataclasses.replace(prob, backend=args.backend)
    prob = dataclasses.replace(prob, model=_model_options(prob.model, args))
    cspec = prob.continuation_spec()
    if args.out:
        import importlib.util

        missing = [m for m in ("xarray", "netCDF4") if importlib.util.find_spec(m) is None]
        if missing:
            raise FlycasError(f"--out {args.out}: writing netCDF needs {' and '.join(missing)}: "
                              "pip install 'flycas[io]'")
        _check_out(args.out, (".nc",), force=args.force)
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=cspec.max_steps + (2 * cspec.curve_max_steps if cspec.curve else 0), unit="pt",
                   desc="continue", file=sys.stderr)
    names = {"start": cspec.parameter, "branch": cspec.parameter, "curve": cspec.curve_parameter}

    def progress(stage, sol):
        if bar is not None and sol is not None:
            sp = spec(names[stage])
            bar.update(1)
            bar.set_postfix_str(f"{stage} {sp.name} = {sol.params[sp.field] / sp.scale:.5g}")

    try:
        res = run_continuation(cspec, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    if args.out and res.branch is not None:
        res.save(args.out)
    if args.json:
        _print_json(res.to_dict())
    else:
        print(_continue_summary(prob, res, args.out))
    return EXIT_OK if res.success else EXIT_FAILED


def _continue_summary(prob, res, out) -> str:
    lines = [f"{prob.source}: {prob.description}" if prob.description else prob.source]
    if not res.success:
        lines.append(f"  FAILED ({res.status}): {res.message}")
        lines.append("  no result is reported for a failed continuation; rerun with --json for the points computed "
                     "before the failure")
        return "\n".join(lines)
    d = res.to_dict()
    pts = d["points"]
    name = d["parameter"]
    lines.append(f"  {res.message}")
    lines.append(f"  branch: {len(pts)} points, {name} from {pts[0]['params'][name]:.6g} to "
                 f"{pts[-1]['params'][name]:.6g}; {res.wall_time_s:.1f} s")
    for b in d["bifurcations"]:
        crit = _format_multipliers([complex(a, c) for a, c in b["critical"]])
        lines.append(f"  {b['kind']:<16s} {name} = {b['value']:.10f}  critical mu = {crit}  "
                     f"(|mu| = {abs(complex(*b['critical'][0])):.12f}){'  stability changes' if b['changes_stability'] else ''}")
    if res.spec.curve:
        n1, n2 = d["curve_parameters"]
        lines.append(f"  {d['curve_kind']} curve in ({n2}, {n1}): {len(d['curve'])} points in {res.curve_time_s:.1f} s; "
                     f"max | |mu_critical| - 1 | = {max(abs(c['critical_modulus'] - 1) for c in d['curve_points']):.1e}")
        for c in d["curve_at"]:
            lines.append(f"    {n2} = {c[n2]:9.4f}   {n1} = {c[n1]:.10f}")
    if out:
        lines.append(f"  written to {out}")
    return "\n".join(lines)


def _cmd_plot(args) -> int:
    from . import plots
    from .sweep import load

    if args.figure not in plots.SWEEP_FIGURES:
        raise FlycasError(f"--figure {args.figure!r}: expected one of {', '.join(plots.SWEEP_FIGURES)}")
    out = args.out or f"{pathlib.Path(args.results).stem}_{args.figure}.png"
    _check_out(out, (".png", ".pdf"))
    ds = load(args.results)
    if args.curve:
        if args.figure != "2d":
            raise FlycasError(f"--curve draws the continued stability boundary on figure 2d, not {args.figure}")
        from .branches import load as load_continuation

        fig = plots.fig2d(ds, curve=load_continuation(args.curve))
    else:
        fig = plots.SWEEP_FIGURES[args.figure](ds)
    plots.save(fig, out)
    _close(fig)
    print(out)
    return EXIT_OK


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def _cmd_bench(args) -> int:
    from .bench import run_benchmarks

    log = _stderr if args.json else print
    res = run_benchmarks(repeat=args.repeat, sweep=not args.no_sweep, workers=args.workers, log=log,
                         fresh=not args.no_fresh, quick=args.quick, compile_first=args.compile_first)
    if args.json:
        _print_json(res)
    else:
        print("targets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in res["targets"].items()))
    return EXIT_OK


def _cmd_figure(args) -> int:
    from . import plots
    from .figures import make_figure

    out = args.out or f"fig{args.name}.png"
    _check_out(out, (".png", ".pdf"))
    if args.curve and args.name != "2d":
        raise FlycasError(f"--curve draws the continued stability boundary on figure 2d, not {args.name}")
    fig = make_figure(args.name, from_file=args.from_file, curve=args.curve)
    plots.save(fig, out)
    _close(fig)
    print(out)
    return EXIT_OK


def _cmd_export_c(args) -> int:
    from .export import export_c

    files = export_c(args.directory, n_span=args.n_span)
    for f in files:
        print(f)
    return EXIT_OK


def _cmd_reduced(args) -> int:
    from .reduced import scan_hinge

    overrides = parse_set(args.set)
    params = FlyParams().with_values(_where="--set ", **overrides)
    if args.n_h < 3:
        raise FlycasError(f"--n-h {args.n_h}: expected >= 3 scan points")
    if not args.h_min < args.h_max:
        raise FlycasError(f"--h-min {args.h_min} / --h-max {args.h_max}: expected h-min < h-max")
    r = math.inf if args.lift_to_drag <= 0 else args.lift_to_drag
    scan = scan_hinge(params, np.linspace(args.h_min, args.h_max, args.n_h), lift_to_drag=r)
    d = scan.to_dict()
    d["lift_to_drag"] = args.lift_to_drag
    d["params"] = params.to_dict()
    if args.json:
        _print_json(d)
    else:
        print("reduced two-mass model (section 3.2.2), stroke amplitude "
              f"{params.get('stroke_amplitude_deg'):g} deg, r_L/D = {args.lift_to_drag:g}")
        print("\n".join(_parameter_lines(params, overrides)))
        print(f"  h* from eq 3.11, (m_t/2m_w)(g/w^2):     {scan.h_star_formula_mm:.4f} mm")
        print(f"  h minimising the body oscillation A_b:  {scan.h_min_amplitude_mm:.4f} mm "
              f"(phase Delta Phi there {scan.phase_at_min_deg:.1f} deg)")
        if scan.h_phase_90_mm is not None:
            print(f"  h where Delta Phi = 90 deg:             {scan.h_phase_90_mm:.4f} mm")
    return EXIT_OK


def _cmd_params(args) -> int:
    params = FlyParams().with_values(_where="--set ", **parse_set(args.set))
    values = params.to_dict()
    if args.json:
        _print_json({sp.name: {"value": values[sp.name], "unit": sp.unit, "range": sp.range_text(),
                               "lo": sp.lo, "hi": sp.hi, "lo_open": sp.lo_open, "hi_open": sp.hi_open,
                               "group": sp.group, "doc": sp.doc} for sp in SPECS})
        return EXIT_OK
    from .control.controller import CONTROLLER_SPECS

    width = max(len(n) for n in PARAM_NAMES + tuple(sp.name for sp in CONTROLLER_SPECS))
    for sp in SPECS:
        print(f"{sp.name:<{width}}  {values[sp.name]:>12.6g}  {sp.unit:<7} {sp.range_text():<18} {sp.doc}")
    print("\ncontroller parameters (a [controller] section or --set on problems of kind orbit / sweep; A is the "
          "actuator's unit, deg or ms):")
    for sp in CONTROLLER_SPECS:
        print(f"{sp.name:<{width}}  {sp.default:>12.6g}  {sp.unit:<10} {sp.range_text():<18} {sp.doc}")
    return EXIT_OK


def _cmd_problems(args) -> int:
    from .problems import load_problem, shipped_problems

    rows = []
    for name, path in shipped_problems().items():
        prob = load_problem(path)
        rows.append({"name": name, "kind": prob.kind, "description": prob.description, "path": str(path)})
    if args.json:
        _print_json(rows)
    else:
        width = max(len(r["name"]) for r in rows)
        for r in rows:
            print(f"{r['name']:<{width}}  {r['kind']:<9} {r['description']}")
        print("\nrun one by name (e.g. `flycas orbit hover`); copy one to edit it: its path is in `--json`")
    return EXIT_OK


# --- the parser -----------------------------------------------------------------------------------------------
def _common() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    return p


def _model_args(backend: bool = True) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="override a parameter by its user-facing name (repeatable), e.g. --set hinge_height_mm=2; "
                        "`flycas params` lists them")
    p.add_argument("--n-span", type=int, default=None, metavar="N",
                   help=f"span quadrature points per wing (default: the problem's, else {DEFAULT_N_SPAN})")
    if backend:
        p.add_argument("--backend", choices=("c", "vm", "auto"), default=None,
                       help="c: compiled C dynamics, compiling first if need be; vm: the CasADi virtual machine; "
                            "auto (the default when a C compiler exists): compiled code from the cache, the VM for "
                            "what is not compiled yet while it compiles in the background for later runs (sweeps of "
                            "100 points or more compile first)")
    return p


def _json_arg() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    return p


def _sub(sub, name, summary, description, parents):
    return sub.add_parser(name, help=summary, description=f"{summary[0].upper()}{summary[1:]}.\n\n{description}".rstrip(),
                          parents=parents, formatter_class=_Formatter)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flycas", formatter_class=_Formatter,
                     description="Periodic flight of a model fly (Noest & Wang, J. Fluid Mech. 2018) and of your own "
                                 "periodic-orbit problems, in CasADi.\n\nShipped problem files are found by name: "
                                 "`flycas problems` lists them.",
                     parents=[_common()])
    parser.add_argument("--version", action="version", version=f"flycas {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    common, js = _common(), _json_arg()

    p = _sub(sub, "simulate", "forward simulation of free flight from rest, or the tethered fly",
             "Integrates the longitudinal or 3-D model with CVODES from rest for --beats wing beats, or (--tethered) "
             "averages the aerodynamic force on a fly held upright over one wing beat.", [common, _model_args(), js])
    p.add_argument("--beats", type=int, default=20, help="number of wing beats")
    p.add_argument("--kind", choices=("longitudinal", "3d"), default="longitudinal", help="model")
    p.add_argument("--tethered", action="store_true", help="hold the body fixed; report the mean aerodynamic force")
    p.set_defaults(func=_cmd_simulate)

    p = _sub(sub, "orbit", "periodic flight of a problem file: orbit, trim, Floquet multipliers",
             "PROBLEM is a TOML problem file of kind 'orbit' or a shipped problem's name (hover, ascend, descend), "
             "or an orbit saved with --out (re-analysed, e.g. with --full-3d).", [common, _model_args(), js])
    p.add_argument("problem", help="problem file or name, e.g. hover or problems/hover.toml; or a saved orbit .json")
    p.add_argument("--solver", choices=("ipopt", "newton"), default=None, help="override the problem's solver")
    p.add_argument("--method", choices=("shooting", "collocation"), default=None,
                   help="override the transcription (a new method starts from its own defaults)")
    p.add_argument("--intervals", type=int, default=None, help="override the number of intervals")
    p.add_argument("--guess", default=None, metavar="ORBIT.json", help="start from an orbit saved with --out")
    p.add_argument("--out", default=None, metavar="ORBIT.json", help="write the orbit (with time series) as JSON")
    p.add_argument("--full-3d", action="store_true",
                   help="also the multipliers of the full 3-D model at the orbit (lateral modes)")
    p.set_defaults(func=_cmd_orbit)

    p = _sub(sub, "optimize", "direct NLP: the design (by default the hinge height) of fastest ascent",
             "PROBLEM has kind 'optimize' (shipped: optimal_hinge).", [common, _model_args(), js])
    p.add_argument("problem", help="problem file or name, e.g. optimal_hinge")
    p.set_defaults(func=_cmd_optimize)

    p = _sub(sub, "sweep", "periodic orbits over a parameter grid, written to a netCDF file",
             "PROBLEM has kind 'sweep' (shipped: fig2d, ~9 s on 2 workers).  Finished chains are checkpointed next "
             "to --out; after an interruption --resume continues.", [common, _model_args(), js])
    p.add_argument("problem", help="problem file or name, e.g. fig2d")
    p.add_argument("--out", required=True, metavar="FILE.nc", help="netCDF results file (checkpointed next to it)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out")
    p.add_argument("--workers", type=int, default=1, help="local worker processes")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster (tcp://host:port); start its workers with --nthreads 1")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep from its checkpoint")
    p.add_argument("--if-code-changed", choices=("refuse", "recompute"), default="refuse",
                   help="with --resume, for a checkpoint written by another flycas version, edited model or engine "
                        "sources or another backend: refuse it (default; the message names both) or discard its "
                        "chains and compute the sweep again")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)

    p = _sub(sub, "continue", "pseudo-arclength continuation of periodic orbits and their bifurcations",
             "PROBLEM has kind 'continue' (shipped: continue_h, the branch over the hinge height at 70 deg; "
             "stability_boundary, the Neimark-Sacker curve over the stroke amplitude).", [common, _model_args(), js])
    p.add_argument("problem", help="problem file or name, e.g. continue_h")
    p.add_argument("--out", default=None, metavar="FILE.nc", help="CF netCDF results file")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_continue)

    p = _sub(sub, "plot", "draw a figure (2d, 2e, 3a, 3b) from a sweep results file",
             "RESULTS is a netCDF file written by `flycas sweep` over any one or two parameters.", [common])
    p.add_argument("results", help="netCDF file written by flycas sweep")
    p.add_argument("--figure", default="2d", help="2d, 2e, 3a or 3b")
    p.add_argument("--out", default=None, help="PNG or PDF file (default <RESULTS>_<FIGURE>.png)")
    p.add_argument("--curve", default=None, metavar="FILE.nc",
                   help="figure 2d: also draw the continued boundary from a `flycas continue --out` file")
    p.set_defaults(func=_cmd_plot)

    p = _sub(sub, "figure", "compute and draw a panel of the paper (2a ... 4d)",
             "Set FLYCAS_QUICK=1 for coarse grids (seconds instead of minutes).", [common])
    p.add_argument("name", help="2a, 2b, 2c, 2d, 2e, 3a, 3b, 3d, 3e, 4a, 4b, 4c or 4d")
    p.add_argument("--out", default=None, help="PNG or PDF file (default fig<NAME>.png)")
    p.add_argument("--from", dest="from_file", default=None, metavar="FILE.nc",
                   help="draw 2d, 2e, 3a, 3b from a sweep results file instead of computing the sweep")
    p.add_argument("--curve", default=None, metavar="FILE.nc",
                   help="figure 2d: also draw the continued boundary from a `flycas continue --out` file")
    p.set_defaults(func=_cmd_figure)

    p = _sub(sub, "reduced", "the reduced two-mass model: h* formula, A_b minimum, phase", "",
             [common, _model_args(backend=False), js])
    p.add_argument("--lift-to-drag", type=float, default=1.2, help="r_L/D; 0 means no drag")
    p.add_argument("--h-min", type=float, default=-2.0, help="scan range start [mm]")
    p.add_argument("--h-max", type=float, default=8.0, help="scan range end [mm]")
    p.add_argument("--n-h", type=int, default=101, help="scan points")
    p.set_defaults(func=_cmd_reduced)

    p = _sub(sub, "export-c", "write the generated C dynamics, a header and an example program to DIRECTORY",
             "The parameter vector is in internal units (mm, mg, ms, rad; see flycas_params.h).", [common])
    p.add_argument("directory")
    p.add_argument("--n-span", type=int, default=None, metavar="N", help="span quadrature points per wing")
    p.set_defaults(func=_cmd_export_c)

    p = _sub(sub, "bench", "speed benchmarks against baselines, reported as ratios",
             "Progress on stderr with --json.", [common, js])
    p.add_argument("--quick", action="store_true", help="one repetition and a small sweep (seconds)")
    p.add_argument("--no-sweep", action="store_true", help="skip the sweep benchmark")
    p.add_argument("--no-fresh", action="store_true",
                   help="skip the fresh-process, empty-cache timings (cold main job, 3-D compile; about a minute)")
    p.add_argument("--repeat", type=int, default=5, help="repetitions per timing (median)")
    p.add_argument("--workers", type=int, default=2, help="worker processes for the sweep")
    p.add_argument("--compile-first", action="store_true",
                   help="also time the README's Van der Pol example on an empty cache with backend 'c', compiling "
                        "first (the default before 'auto'; about a minute more)")
    p.set_defaults(func=_cmd_bench)

    p = _sub(sub, "params", "list every parameter with its value, unit and allowed range", "",
             [common, _model_args(backend=False), js])
    p.set_defaults(func=_cmd_params)

    p = _sub(sub, "problems", "list the shipped problem files", "", [common, js])
    p.set_defaults(func=_cmd_problems)
    return parser


def _signed(x: float, digits: int) -> str:
    """x with its sign and ``digits`` decimals, without a '-0.000' for a value that rounds to zero."""
    return f"{round(float(x), digits) + 0.0:+.{digits}f}"


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"flycas: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help(sys.stderr)
            return EXIT_BAD_INPUT
        with warnings.catch_warnings():
            # a warning is one line on stderr, not a source line; plausibility warnings are part of the orbit
            # reports that print them (and sweeps report them once each), so they are not repeated here
            warnings.showwarning = _one_line_warning
            if not debug:
                warnings.simplefilter("ignore", PlausibilityWarning)
            return int(args.func(args))
    except (_ArgumentError, FlycasError) as err:
        if debug:
            traceback.print_exc()
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"flycas: error: {msg}" if not msg.startswith("flycas") else msg, file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        return EXIT_OK
    except KeyboardInterrupt as err:
        note = str(err) if str(err) else "interrupted"
        print(f"flycas: {note}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ImportError as err:
        if debug:
            traceback.print_exc()
        print(f"flycas: error: {err} (an optional dependency is missing: pip install 'flycas[io,dask]')",
              file=sys.stderr)
        return EXIT_FAILED
    except Exception as err:  # the computation failed inside the numerical engine (CasADi, a solver, a file)
        if debug:
            traceback.print_exc()
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"flycas: error: the computation failed ({type(err).__name__}: {first[:300]}); this is not a "
              "problem with your input as far as flycas can tell -- rerun with --debug for the traceback",
              file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
