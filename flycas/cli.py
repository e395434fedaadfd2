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


def _caused_by_interrupt(err: BaseException) -> bool:
    """Whether ``err`` was raised because of a Ctrl-C: a KeyboardInterrupt raised inside a C extension's callback
    (CasADi's ``DM.__array__``, say) reaches Python as a SystemError from it, and a solver may wrap it again."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


SCHEDULER_TIMEOUT_S = 10.0
"""How long `flycas sweep --scheduler ADDRESS` waits for the scheduler to answer (announced on stderr first)."""

QUANTITY_UNITS = {"mean_vz": "m/s", "mean_vx": "m/s", "A_b_deg": "deg", "delta_phi_deg": "deg",
                  "mean_pitch_deg": "deg", "max_abs_multiplier": "1"}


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
    return f"{name} = {_clean(value):.6g}{sp.unit_text}"


def _clean(value: float) -> float:
    """A value with round-off below 1e-12 of its unit cleared (4.6e-16 deg is 0 deg: radians converted back)."""
    value = float(value)
    return 0.0 if abs(value) < 1e-12 else value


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
        elif abs(values[name] - default[name]) > 1e-12 * max(1.0, abs(default[name])):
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
    from .free_flight import simulate, tethered_force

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
    _check_out(args.out, (".json",))
    if args.out and args.tethered:
        raise FlycasError("--out writes a free-flight trajectory; a tethered fly has none")
    res = simulate(params, beats=args.beats, kind=args.kind, options=options, backend=args.backend)
    d = res.to_dict()
    if args.out:
        _save_trajectory(res, args.out)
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


def _save_trajectory(res, path) -> None:
    """A simulation's samples as JSON (atomic): t [ms], states with their names and units, the parameters."""
    import dataclasses

    from .io import write_json_atomic
    from .states import LONG_STATE_NAMES, LONG_STATE_UNITS, STATE_NAMES

    full = res.kind == "3d"
    units = ["mm"] * 3 + ["m/s"] * 3 + ["1"] * 4 + ["rad/ms"] * 3 if full else list(LONG_STATE_UNITS)
    d = dict(res.to_dict(), t=res.t, states=res.states, state_names=list(STATE_NAMES if full else LONG_STATE_NAMES),
             state_units=units, model=dataclasses.asdict(res.options))
    if not full:  # flycas animate reads 3-D states: the symmetric embedding of the longitudinal ones
        d.update(states=res.full_states, state_names=list(STATE_NAMES),
                 state_units=["mm"] * 3 + ["m/s"] * 3 + ["1"] * 4 + ["rad/ms"] * 3)
    write_json_atomic(path, d)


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
        cmd = "continue" if prob.kind == "equilibrium" else prob.kind  # each other kind is its command's name
        raise FlycasError(f"{prob.source}: kind = {prob.kind!r}; `flycas {command}` needs kind = {kind!r} "
                          f"(use `flycas {cmd}` for this file)")
    return prob


def _cmd_orbit(args) -> int:
    from .orbit import PeriodicOrbit, solve_orbit

    _sensitivity_names(getattr(args, "sensitivities", None))  # bad names are bad input: before any work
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
                        backend=args.backend or prob.backend,
                        error_estimate=False if args.no_error_estimate else "lazy")
    if prob.controller is not None:
        from .control.closed_loop3d import attach_controller

        orbit = attach_controller(orbit, prob.controller, full_3d=args.full_3d)  # 3-D: a 3-D controller or --full-3d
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


def _closed_loop_3d_keys(orbit) -> dict:
    """The --full-3d keys of a closed loop in 3-D (the heading's neutral multiplier, if any, put back and labelled)."""
    mu, modes = list(orbit.multipliers), list(orbit.modes)
    if orbit.heading_multiplier is not None:
        mu.append(orbit.heading_multiplier)
        modes.append("heading")
    return {"multipliers_3d": [[float(m.real), float(m.imag)] for m in mu], "multipliers_3d_modes": modes,
            "max_abs_multiplier_3d": float(orbit.max_abs_multiplier), "stable_3d": bool(orbit.stable)}


def _sensitivity_names(text: str | None) -> tuple[str, ...]:
    """The parameters of --sensitivities (checked: user-facing names of parameters that may vary)."""
    if text is None:
        return ()
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise FlycasError("--sensitivities: give at least one parameter name, e.g. hinge_height_mm")
    for n in names:
        spec(n)
    return names


def _multiplier_sensitivity_lines(s) -> list[str]:
    """--sensitivities as text: d|mu| and d arg(mu) per multiplier and parameter, d max|mu|, clusters."""
    lines = ["  multiplier gradients (exact: left/right eigenvectors and the orbit's implicit derivative):"]
    for j, name in enumerate(s.parameters):
        unit = spec(name).unit
        lines.append(f"    per {unit} of {name}:  d max|mu| = {s.dmax_abs[j]:+.6g}")
        for i, m in enumerate(s.multipliers):
            if np.isnan(s.dabs[i, j]):
                lines.append(f"      mu = {_format_multipliers([m])}: in a near-multiple cluster (not differentiated)")
                continue
            lines.append(f"      mu = {_format_multipliers([m])}: d mu = {s.dmu[i, j]:.6g}, d|mu| = "
                         f"{s.dabs[i, j]:+.6g}, d arg mu = {np.degrees(s.darg[i, j]):+.6g} deg")
    lines += [f"    note: {m}" for m in s.messages]
    return lines


def _report_orbit(args, source, description, orbit, overrides) -> int:
    from .symmetry import orbit_symmetry

    if getattr(orbit, "error_estimate_from", None) is not None:  # seconds: say what is being done
        print("flycas: estimating the errors (finer time mesh, twice the span points"
              + (", sharper sign smoothing" if getattr(orbit.model_options.coefficients, "delta", None) else "")
              + "; --no-error-estimate skips this) ...", file=sys.stderr, flush=True)
    d = orbit.to_dict()
    sym = orbit_symmetry(orbit) if orbit.success else None
    d["symmetry"] = sym
    d["model_summary"] = _model_text(orbit.model_options, orbit.transcription).strip()[len("model: "):]
    sens_names = _sensitivity_names(getattr(args, "sensitivities", None))
    sens = None
    if sens_names and orbit.success:
        from .stability_design import orbit_multiplier_sensitivities

        sens = orbit_multiplier_sensitivities(orbit, sens_names)
        d["multiplier_sensitivities"] = sens.to_dict()
    full = None
    if hasattr(orbit, "heading_multiplier"):  # a closed loop in 3-D: its own verdict
        if args.full_3d and orbit.success:
            d.update(_closed_loop_3d_keys(orbit))
    elif args.full_3d and orbit.success:
        from .stability3d import full_model_multipliers

        result = full_model_multipliers(orbit, backend=orbit.backend)
        full = result.multipliers
        labels = _classify_3d(full, getattr(orbit, "open_loop_multipliers", orbit.multipliers))
        if orbit.pitch_state:  # name the wings' pitch modes (flycas.pitch_analysis)
            from .pitch_analysis import BODY_MODE, mode_labels_3d

            labels = [lab if pl == BODY_MODE else pl for lab, pl in zip(labels, mode_labels_3d(result))]
        d["multipliers_3d"] = [[float(m.real), float(m.imag)] for m in full]
        d["multipliers_3d_modes"] = labels
        lateral = [abs(m) for m, lab in zip(full, labels) if lab != "heading"]
        d["max_abs_multiplier_3d"] = float(max(lateral))
        d["stable_3d"] = bool(max(lateral) < 1.0)
    if orbit.pitch_state and orbit.success:
        from .pitch_analysis import pitch_response

        d["wing_pitch_response"] = pitch_response(orbit)
    if args.out:
        orbit.save(args.out)
    if args.json:
        d.pop("t")
        d.pop("states")
        _print_json(d)
    else:
        print(_orbit_summary(source, description, orbit, overrides, sym))
        if full is not None:
            print(f"  3-D multipliers ({len(full)} minimal coordinates): " + ", ".join(
                f"{_format_multipliers([m])} ({lab})" for m, lab in zip(full, d["multipliers_3d_modes"])))
            verdict = "stable" if d["stable_3d"] else "unstable"
            print(f"  in 3-D: max |mu| = {d['max_abs_multiplier_3d']:.5f} (heading mode excluded) -> {verdict}")
        if sens is not None:
            print("\n".join(_multiplier_sensitivity_lines(sens)))
        if args.out:
            print(f"  orbit written to {args.out}")
    return EXIT_OK if orbit.success else EXIT_FAILED


def _model_text(options, transcription: dict | None = None) -> str:
    """What ran, in words: the kinematics family, the force-coefficient model, body aerodynamics, the span
    quadrature and the transcription."""
    k, c, b = options.kinematics, options.coefficients, options.body
    family = getattr(k, "family", type(k).__name__)
    kin = {"paper": "the paper's (eqs 2.17-2.19)"}.get(family, family)
    if family == "fourier":  # measured kinematics run as their Fourier fit
        kin = f"Fourier series, orders (stroke, deviation, pitch) = {tuple(k.orders)}"
    model = getattr(c, "model", type(c).__name__)
    coef = {"wang": "Wang's, C_L = C_T sin 2a, C_D = A - B cos 2a",
            "dickinson": "Dickinson, Lehmann & Sane (1999) robofly fits"}.get(model, model)
    if model == "expression":
        coef = f"C_L = {c.lift}, C_D = {c.drag}"
    body = "none (as the paper)" if not b.active else ", ".join(
        (["body drag"] if b.drag else []) + ([f"attached {b.surface.kind}"] if b.surface is not None else []))
    text = (f"  model: wing kinematics {kin}; force coefficients {coef}; body aerodynamics {body}; "
            f"{options.n_span} span points per wing")
    if transcription:
        kind = transcription.get("type", "")
        if kind == "MultipleShooting":
            text += (f"; multiple shooting, {transcription.get('intervals')} intervals x {transcription.get('steps')} "
                     "RK4 steps")
        elif kind == "Collocation":
            text += (f"; {transcription.get('scheme', 'legendre')} collocation, {transcription.get('intervals')} "
                     f"intervals of degree {transcription.get('degree')}")
    return text


def _symmetry_text(sym: dict) -> str:
    if not sym["model_symmetric"]:
        return (f"  symmetry: the wing motion is not fore-aft symmetric at these parameters (deviation "
                f"{sym['model_deviation']:.1e}), so neither is the orbit")
    if sym["orbit_symmetric"]:
        return (f"  symmetry: the orbit has the model's fore-aft symmetry (its mirror image half a beat later; "
                f"deviation {sym['deviation']:.0e})")
    return (f"  symmetry: BROKEN -- the orbit is not its own mirror image half a beat later (scaled deviation "
            f"{sym['deviation']:.2g}): an asymmetric orbit of a mirror pair, off the symmetric branch (near a "
            "symmetry-breaking branch point; start from a symmetric orbit with --guess to follow that branch)")


def _header(source, description, overrides, changes=()) -> str:
    """The first line of a report: the problem and its description, which no longer describes the run after
    --set (or --parameter / --stop): then what changed follows it."""
    head = f"{source}: {description}" if description else str(source)
    changed = [_value_text(n, v) if n in PARAM_NAMES else f"{n} = {v:g}" for n, v in overrides.items()]
    changed += list(changes)
    if changed and description:
        head += f" -- as changed by {', '.join(changed)}"
    return head


def _orbit_summary(source, description, orbit, overrides, sym=None) -> str:
    lines = [_header(source, description, overrides)]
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
    lines.append(_model_text(orbit.model_options, orbit.transcription))
    lines.append(f"  mean v_x = {_signed(orbit.mean_vx, 6)} m/s   mean v_z = {_signed(orbit.mean_vz, 6)} m/s   "
                 f"mean body pitch = {_signed(orbit.mean_pitch_deg, 4)} deg")
    if sym is not None:
        lines.append(_symmetry_text(sym))
    lines.append(f"  body oscillation A_b = {orbit.A_b_deg:.4f} deg, phase Delta Phi = {orbit.delta_phi_deg:.2f} deg")
    if hasattr(orbit, "heading_multiplier"):
        lines.extend(_controller_3d_lines(orbit))
        return "\n".join(lines)
    if hasattr(orbit, "controller"):
        lines.extend(_controller_lines(orbit))
        return "\n".join(lines)
    if orbit.pitch_state:
        lines.extend(_pitch_lines(orbit))
    lines.append(f"  Floquet multipliers mu (longitudinal): {_format_multipliers(orbit.multipliers)}")
    lines.append(f"  max |mu| = {orbit.max_abs_multiplier:.5f} -> {'stable' if orbit.stable else 'unstable'} "
                 f"(longitudinal); paper's alpha = exp(mu - 1): max |alpha| = {max(abs(orbit.paper_alpha)):.4f}")
    lines.append(f"  periodicity residual (independent CVODES check): {orbit.periodicity_residual:.2e}")
    lines.extend(_energetics_lines(orbit))
    lines.extend(_error_estimate_lines(orbit))
    return "\n".join(lines)


def _pitch_lines(orbit) -> list[str]:
    """The wing pitch of an orbit whose pitch is a state (flycas.pitch_analysis; text output)."""
    from .pitch_analysis import PITCH_MODE, mode_labels, pitch_response

    r = pitch_response(orbit)
    joint = orbit.model_options.wing_pitch.joint
    lead = r["rotation_lead_deg"]
    pitch_modes = [m for m, lab in zip(orbit.multipliers, mode_labels(orbit)) if lab == PITCH_MODE]
    return [f"  wing pitch ({joint} joint): mean {r['psi_mean_deg']:.3f} deg, amplitude {r['psi_amplitude_deg']:.3f} "
            f"deg (range {r['psi_min_deg']:.2f} .. {r['psi_max_deg']:.2f} deg), delta_psi = {r['delta_psi_deg']:.2f} "
            f"deg: rotation {'leads' if lead >= 0 else 'lags'} the stroke reversal by {abs(lead):.2f} deg",
            f"  wing-pitch modes among the multipliers: {_format_multipliers(pitch_modes) if pitch_modes else 'none'}"
            ] + (["  warning (plausibility): the wing pitches beyond horizontal (psi outside 0 .. 180 deg), where the "
                  "quasi-steady coefficients' data end"] if r["past_horizontal"] else [])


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


def _controller_3d_lines(orbit) -> list[str]:
    """The closed loop of a ControlledOrbit3D (text output): the 3-D verdict, the heading apart."""
    c = orbit.controller
    d = c.to_dict()
    law = c.law()
    acts = [f"pitch {c.actuator} [{d['actuator_unit']}]"]
    acts += [f"{ch} {a} [deg]" for ch, a in (("roll", c.roll_actuator), ("yaw", c.yaw_actuator)) if a]
    lines = [f"  controller (3-D): actuators {', '.join(acts)}; " + ", ".join(
        f"{k} = {v:g}" for k, v in d.items() if k.startswith("controller_") and v != 0.0
        and (c.actuator == "pause" or "pause" not in k) or k == "controller_latency_beats"),
        f"    timing: sensed {360 * ((law.actuation_phase + law.sensing_offset) % 1):g} deg into the wing beat, "
        f"acted on {law.delay} beat(s) later from wing phase {360 * law.actuation_phase:g} deg"]
    lines.append(f"  open-loop multipliers (longitudinal): {_format_multipliers(orbit.open_loop_multipliers)}")
    lines.append(f"  open-loop 3-D multipliers: {_format_multipliers(orbit.open_loop_multipliers_3d)}")
    lines.append(f"    max |mu| = {orbit.open_loop_max_abs_multiplier_3d:.5f} (heading excluded) -> "
                 f"{'stable' if orbit.open_loop_stable_3d else 'unstable'} in 3-D without control")
    shown = [(m, lab) for m, lab in zip(orbit.multipliers, orbit.modes) if lab != "zero"]
    n_zero = len(orbit.multipliers) - len(shown)
    lines.append(f"  closed-loop 3-D multipliers ({len(orbit.closed_loop_state_names)} states, {n_zero} zero): " +
                 ", ".join(f"{_format_multipliers([m])} ({lab})" for m, lab in shown))
    h = orbit.heading_multiplier
    lines.append("    heading: " + (f"{_format_multipliers([h])} (neutral, reported apart)" if h is not None else
                                    "held by the yaw-angle feedback (its mode is labelled and counts)"))
    lines.append(f"    max |mu| = {orbit.max_abs_multiplier:.5f} (heading excluded) -> "
                 f"{'stable' if orbit.stable else 'unstable'} in 3-D with the controller")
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
    if "mean_pitch_power_mW" in e:  # the wing pitch a state: the pitch axis (flycas.energetics)
        uw = {k: 1e3 * v for k, v in e.items() if k.endswith("_mW")}
        out.append(f"  pitch axis: mean power {uw['mean_pitch_power_mW']:+.4f} uW = aerodynamic "
                   f"{uw['mean_pitch_aero_power_mW']:+.4f} (added mass {uw['mean_pitch_added_mass_power_mW']:+.4f}) + "
                   f"inertial {uw['mean_pitch_inertial_power_mW']:+.4f} + gravity "
                   f"{uw['mean_pitch_gravity_power_mW']:+.4f} uW; stroke actuators {uw['mean_stroke_power_mW']:.4f} "
                   f"uW, pitch actuator {uw['mean_pitch_actuator_power_mW']:.4f} uW, damper "
                   f"{uw['mean_pitch_damping_power_mW']:.4f} uW, spring energy up to "
                   f"{e['max_spring_energy_uJ'] * 1e3:.4f} nJ")
    out += [f"  warning (plausibility): {m}" for m in orbit.plausibility]
    return out


def _error_estimate_lines(orbit) -> list[str]:
    """The orbit's error estimate (flycas.accuracy) in a few numbers (text output; all of it is in --json)."""
    est = orbit.error_estimate
    if est is None:
        return ["  error estimate: not computed"]
    if "covers" not in est:  # an orbit file written before the estimate covered the span quadrature
        return [f"  error estimate (time mesh only, as written by an older flycas): multipliers "
                f"+-{est.get('multipliers', float('nan')):.1e}"]

    def part(d, label):
        q, mu = d.get("quantities"), d.get("multiplier_errors")
        if q is None or mu is None or any(v is None for v in mu):
            return f"  {label}: not available"
        items = [f"{name} +-{q[name]:.1e} {spec(name).unit}" for name in orbit.free if q.get(name) is not None]
        items.append(f"multipliers +-{max(mu, default=0.0):.1e}")
        items.append(f"A_b +-{q['A_b_deg']:.1e} deg, Delta Phi +-{q['delta_phi_deg']:.1e} deg")
        items.append(f"mean v_z +-{q['mean_vz']:.1e} m/s")
        if "mean_positive_joint_power_mW" in q:
            items.append(f"joint power +-{q['mean_joint_power_mW'] * 1e3:.1e} uW "
                         f"(+-{q['mean_positive_joint_power_mW'] * 1e3:.1e} uW without elastic storage)")
        return f"  {label}: " + "; ".join(items)

    lines = [part(est, "error estimate (" + " + ".join(c.replace("_", " ") for c in est["covers"]) + ")")]
    for name in ("time_mesh", "span_quadrature"):
        if est[name].get("failed"):
            lines.append(f"    {name.replace('_', ' ')}: not estimated ({est[name]['failed']})")
    smooth = est.get("sign_smoothing")
    if smooth is not None:
        lines.append(part(smooth, f"sign smoothing (delta halved to {smooth['refined']['delta']:g}; beside the "
                                  "estimate, not in it)"))
    return lines


def _cmd_optimize(args) -> int:
    import dataclasses

    from .optimize import optimize_design

    prob = _load_kind(args.problem, "optimize", "optimize")
    overrides = parse_set(args.set)
    prob = prob.with_overrides(overrides)
    prob = dataclasses.replace(prob, model=_model_options(prob.model, args))
    res = optimize_design(prob.params, prob.design, prob.bounds, prob.objective, prob.transcription,
                          backend=args.backend or prob.backend, sensitivities=prob.sensitivities,
                          model=prob.model, radius=prob.radius, controller=prob.controller,
                          conditions=prob.design_conditions)
    d = res.to_dict()
    if args.json:
        _print_json(d)
        return EXIT_OK if res.success else EXIT_FAILED
    print(_header(prob.source, prob.description, overrides))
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
    print("\n".join(_stability_design_lines(res)))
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


def _stability_design_lines(res) -> list[str]:
    """The stability constraint of a design NLP (text output of `flycas optimize`)."""
    if res.radius is None:
        return []
    loop = "closed-loop" if res.controller is not None else "open-loop"
    state = "active" if res.active else "inactive"
    what = "smallest reachable" if res.objective == "min_radius" else "constraint"
    lines = [f"  stability ({loop}): {what} rho = {res.radius:.10g}; max |mu| at the optimum = "
             f"{res.spectral_radius:.10g} ({state}; "
             + ("periodic Schur" if res.controller is None else "flycas.control's closed-loop matrix") + ")"]
    if res.controller is not None:
        c = res.controller
        lines.append(f"  controller ({c.actuator}, latency {c.latency_beats:g} beats): K_theta = {c.gain_pitch:.6g} "
                     f"{'deg/deg'}, K_omega = {c.gain_pitch_rate:.6g} deg ms/deg, K_v = {c.gain_velocity_x:.6g} "
                     "deg/(m/s)")
    return lines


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
            from .errors import MissingDependencyError

            raise MissingDependencyError("--scheduler (a Dask cluster)", "dask[distributed]", "dask") from None
        _stderr(f"flycas: connecting to the Dask scheduler at {args.scheduler} (giving up after "
                f"{SCHEDULER_TIMEOUT_S:g} s) ...")
        try:
            client = Client(args.scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise FlycasError(f"--scheduler {args.scheduler}: no Dask scheduler answered within "
                              f"{SCHEDULER_TIMEOUT_S:g} s ({first[:160]}); start one with `dask scheduler` "
                              "and its workers with `dask worker ADDRESS --nthreads 1`") from None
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

    prob = _continue_problem(args)
    overrides = parse_set(args.set)
    prob = prob.with_overrides(overrides)
    if args.backend:
        prob = dataclasses.replace(prob, backend=args.backend)
    prob = dataclasses.replace(prob, model=_model_options(prob.model, args))
    cspec = _continuation_spec(prob, args)
    if args.out:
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
        changes = ([f"--parameter {args.parameter}"] if args.parameter is not None else []) + \
            ([f"--stop {args.stop:g}"] if args.stop is not None else [])
        print(_continue_summary(prob, res, args.out, overrides, changes))
    return EXIT_OK if res.success else EXIT_FAILED


def _continue_problem(args):
    """The problem of `flycas continue`: a file of kind 'continue', or of kind 'orbit' with --parameter and
    --stop (its orbit continued)."""
    from .problems import load_problem

    prob = load_problem(args.problem)
    if prob.kind == "orbit" and args.parameter is not None and args.stop is not None:
        return prob
    if prob.kind == "orbit":
        raise FlycasError(f"{prob.source}: kind = 'orbit'; `flycas continue` needs kind = 'continue', or "
                          "--parameter NAME and --stop VALUE to continue this problem's orbit")
    return _load_kind(args.problem, "continue", "continue")


def _continuation_spec(prob, args):
    """The problem's ContinuationSpec with --parameter / --stop applied (a new parameter drops the file's curve
    unless the curve's second parameter stays different from it)."""
    import dataclasses

    from .branches import ContinuationSpec

    if prob.kind == "orbit":
        return ContinuationSpec(parameter=args.parameter, stop=args.stop, params=prob.params, free=prob.free,
                                conditions=prob.conditions, transcription=prob.transcription, backend=prob.backend,
                                model=prob.model, floquet_method=prob.floquet_method)
    c = dict(prob.continuation)
    if args.parameter is not None and args.parameter != c["parameter"]:
        c["parameter"] = args.parameter
        if c.get("curve_parameter") == args.parameter:
            raise FlycasError(f"--parameter {args.parameter}: that is the curve's second parameter in "
                              f"{prob.source}; choose another or edit the file")
        if args.stop is None:
            raise FlycasError(f"--parameter {args.parameter}: give --stop VALUE too (the file's stop is for "
                              f"{prob.continuation['parameter']})")
    if args.stop is not None:
        c["stop"] = args.stop
    return dataclasses.replace(prob, continuation=c).continuation_spec()


def _cmd_continue_any(args) -> int:
    """``flycas continue``: a problem of kind 'equilibrium' (any ODE) here, the fly's in :func:`_cmd_continue`."""
    from .problems import load_problem

    if load_problem(args.problem).kind == "equilibrium":
        return _cmd_continue_equilibrium(args)
    return _cmd_continue(args)


def _cmd_continue_equilibrium(args) -> int:
    """``flycas continue`` on a problem of kind 'equilibrium' (:mod:`flycas.equilibrium_problems`)."""
    from .equilibrium_problems import run_equilibrium_problem
    from .io import write_json_atomic
    from .problems import load_problem

    prob = load_problem(args.problem)
    if args.n_span is not None:
        raise FlycasError(f"--n-span applies to the fly's problems; {prob.source} is of kind 'equilibrium'")
    overrides = {}
    for item in args.set or []:
        name, eq_sign, text = item.partition("=")
        try:
            if not eq_sign:
                raise ValueError
            overrides[name.strip()] = float(text)
        except ValueError:
            raise FlycasError(f"--set {item!r}: expected name=number, e.g. --set {prob.ode.param_names[0]}=1.5") \
                from None
    prob = prob.with_overrides(overrides)
    prob = prob.with_continuation(parameter=getattr(args, "parameter", None), stop=getattr(args, "stop", None))
    if args.out:
        _check_out(args.out, (".json",), force=args.force)
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(unit="pt", desc="continue", file=sys.stderr)
    name = prob.continuation["parameter"]

    def progress(stage, rec):
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{stage} {name} = {rec.params[name]:.6g}")

    try:
        study = run_equilibrium_problem(prob, backend=args.backend, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    if args.out:
        write_json_atomic(args.out, study.to_dict())
    if args.json:
        _print_json(study.to_dict())
    else:
        print(study.summary() + (f"\n  written to {args.out}" if args.out else ""))
    return EXIT_OK if study.success else EXIT_FAILED


def _continue_summary(prob, res, out, overrides=None, changes=()) -> str:
    lines = [_header(prob.source, prob.description, overrides or {}, changes)]
    if not res.success:
        lines.append(f"  FAILED ({res.status}): {res.message}")
        lines.append("  no result is reported for a failed continuation; rerun with --json for the points computed "
                     "before the failure")
        return "\n".join(lines)
    d = res.to_dict()
    pts = d["points"]
    name = d["parameter"]
    unit = spec(name).unit_text
    lines.append(f"  {res.message}")
    lines.append(f"  branch: {len(pts)} points, {name} from {pts[0]['params'][name]:.6g} to "
                 f"{pts[-1]['params'][name]:.6g}{unit}; {res.wall_time_s:.1f} s")
    for b in d["bifurcations"]:
        crit = _format_multipliers([complex(a, c) for a, c in b["critical"]])
        where = (f"{name} = {b['value']:.10f}{unit}" if b["located"] or not b["bracket"] else
                 f"between {name} = {b['bracket'][0]:.6g} and {b['bracket'][1]:.6g}{unit} (not located)")
        lines.append(f"  {b['kind']:<16s} {where}  critical mu = {crit}  "
                     f"(|mu| = {abs(complex(*b['critical'][0])):.12f}){'  stability changes' if b['changes_stability'] else ''}")
    if res.spec.curve:
        n1, n2 = d["curve_parameters"]
        u1, u2 = spec(n1).unit_text, spec(n2).unit_text
        lines.append(f"  {d['curve_kind']} curve in ({n2}, {n1}): {len(d['curve'])} points in {res.curve_time_s:.1f} s; "
                     f"max | |mu_critical| - 1 | = {max(abs(c['critical_modulus'] - 1) for c in d['curve_points']):.1e}")
        for c in d["curve_at"]:
            lines.append(f"    {n2} = {c[n2]:9.4f}{u2}   {n1} = {c[n1]:.10f}{u1}")
    if out:
        lines.append(f"  written to {out}")
    return "\n".join(lines)


def _cmd_plot(args) -> int:
    from . import diagrams, plots

    ds = _load_results(args.results)
    stem = pathlib.Path(args.results).stem
    if diagrams.is_branch_file(ds):
        for opt, val in (("--figure", args.figure), ("--var", args.var), ("--curve", args.curve)):
            if val is not None:
                raise FlycasError(f"{opt}: {args.results} is a branch (flycas continue); draw its bifurcation "
                                  "diagram with --y VARIABLE")
        y = args.y or "max_abs_multiplier"
        out = args.out or f"{stem}_{y}.png"
        _check_out(out, (".png", ".pdf"))
        fig = diagrams.bifurcation_diagram(ds, y=y)
    else:
        if args.y is not None:
            raise FlycasError(f"--y: {args.results} is a sweep map; choose its variable with --var NAME")
        if args.figure is not None:
            if args.var is not None:
                raise FlycasError("--figure and --var exclude each other: a paper panel has its own variable")
            if args.figure not in plots.SWEEP_FIGURES:
                raise FlycasError(f"--figure {args.figure!r}: expected one of {', '.join(plots.SWEEP_FIGURES)}")
            if args.curve and args.figure != "2d":
                raise FlycasError(f"--curve draws the continued stability boundary on figure 2d, not {args.figure}")
            out = args.out or f"{stem}_{args.figure}.png"
            _check_out(out, (".png", ".pdf"))
            fig = (plots.fig2d(ds, curve=_load_results(args.curve, branch=True)) if args.curve else
                   plots.SWEEP_FIGURES[args.figure](ds))
        else:
            var = args.var or diagrams.default_variable(ds)
            out = args.out or f"{stem}_{var}.png"
            _check_out(out, (".png", ".pdf"))
            if args.curve:
                fig = diagrams.two_parameter_diagram(ds, [_load_results(args.curve, branch=True)], var=var)
            else:
                fig = diagrams.sweep_map(ds, var=var)
    plots.save(fig, out)
    _close(fig)
    print(out)
    return EXIT_OK


def _load_results(path, branch: bool = False):
    """A results file of flycas sweep or flycas continue (``branch``: only the latter) as a Dataset."""
    from .diagrams import is_branch_file
    from .io import load_netcdf

    ds = load_netcdf(path)
    if is_branch_file(ds):
        return ds
    if branch:
        raise FlycasError(f"{path}: not a results file of flycas continue (--curve expects `flycas continue --out`)")
    if "success" not in ds or "max_abs_multiplier" not in ds:
        raise FlycasError(f"{path}: not a results file of flycas sweep or flycas continue")
    ds["success"] = ds["success"].astype(bool)
    return ds


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def _cmd_animate(args) -> int:
    from .animation import animate

    out = args.out or f"{pathlib.Path(args.source).stem}.gif"
    _check_out(out, (".gif", ".mp4"))
    if args.beats < 1:
        raise FlycasError(f"--beats {args.beats}: expected an integer >= 1")
    anim = animate(args.source, out=out, beats=args.beats, frames_per_beat=args.frames_per_beat, fps=args.fps,
                   elev=args.elev, azim=args.azim, dpi=args.dpi)
    n = len(anim.trajectory.t)
    _close(anim.figure)
    print(f"{out}: {n} frames ({args.frames_per_beat} per wing beat) at {args.fps} frames/s")
    return EXIT_OK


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
    p.add_argument("--out", default=None, metavar="TRAJECTORY.json",
                   help="write the trajectory (times and states) as JSON, e.g. for `flycas animate`")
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
                   help="also the multipliers of the full 3-D model at the orbit (lateral modes); with a controller "
                        "the closed loop in 3-D")
    p.add_argument("--no-error-estimate", action="store_true",
                   help="skip the error estimate of the reported numbers (time mesh, span quadrature, sign "
                        "smoothing; a few seconds)")
    p.add_argument("--sensitivities", default=None, metavar="NAME[,NAME...]",
                   help="exact gradients of the (open-loop) Floquet multipliers with respect to these parameters, "
                        "per user unit (e.g. hinge_height_mm,wing_mass_mg)")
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
    p.add_argument("problem", help="problem file or name, e.g. continue_h; or a problem of kind 'orbit' with "
                                   "--parameter and --stop")
    p.add_argument("--parameter", default=None, metavar="NAME",
                   help="continue in this parameter instead of the file's (user-facing name, e.g. "
                        "stroke_amplitude_deg; it starts at the problem's value, which --set changes)")
    p.add_argument("--stop", type=float, default=None, metavar="VALUE",
                   help="where the branch ends, in the parameter's unit (default: the file's stop)")
    p.add_argument("--out", default=None, metavar="FILE.nc", help="CF netCDF results file")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_continue)
    # problems of kind 'equilibrium' (any ODE) dispatch to their own command; kept below the fly's lines above
    p.description += ("\n\nPROBLEM may also have kind 'equilibrium': any ODE's equilibria continued in a parameter, "
                      "their folds and Hopf points located (with the first Lyapunov coefficient), and the cycles born "
                      "at the Hopf points (shipped: brusselator, brusselator_fd); --out is then a JSON file.")
    p.set_defaults(func=_cmd_continue_any)

    p = _sub(sub, "plot", "draw a results file: a map of any sweep variable, a bifurcation diagram of a branch",
             "RESULTS is a netCDF file written by `flycas sweep` (one or two axes) or `flycas continue`.\n\n"
             "A sweep: the map of --var (default max|mu| for a controller map, else the mean climb speed) with the "
             "stable region max|mu| < 1 hatched and outlined, or a paper panel (--figure).  A branch: its "
             "bifurcation diagram, --y over the continued parameter, stable solid and unstable dashed, every "
             "bifurcation marked and labelled (LP fold, PD period doubling, NS Neimark-Sacker, BP branch point).",
             [common])
    p.add_argument("results", help="netCDF file written by flycas sweep or flycas continue")
    p.add_argument("--var", default=None, metavar="NAME",
                   help="sweep: the variable to map (any of the file's, e.g. max_abs_multiplier, mean_vz, A_b_deg)")
    p.add_argument("--y", default=None, metavar="VARIABLE",
                   help="branch: the quantity over the parameter (default max_abs_multiplier; e.g. period, "
                        "mean_vz)")
    p.add_argument("--figure", default=None, help="sweep: a panel of the paper instead, 2d, 2e, 3a or 3b")
    p.add_argument("--out", default=None,
                   help="PNG or PDF file (default <RESULTS>_<VAR, Y or FIGURE>.png)")
    p.add_argument("--curve", default=None, metavar="FILE.nc",
                   help="sweep: also draw the continued two-parameter curve of a `flycas continue --out` file")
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

    p = _sub(sub, "animate", "animate the flight: body and wings in 3-D over wing beats, written as GIF or MP4",
             "SOURCE is an orbit saved by `flycas orbit --out` (longitudinal; drawn over --beats wing beats, advanced "
             "by its mean speeds) or a trajectory saved by `flycas simulate --out` (longitudinal or 3-D).  GIF needs "
             "nothing beyond matplotlib and Pillow; MP4 needs ffmpeg (pip install 'flycas[video]').  The right wing "
             "tip is marked red, the left blue.", [common])
    p.add_argument("source", help="an orbit or trajectory JSON file")
    p.add_argument("--out", default=None, metavar="FILE.gif|FILE.mp4", help="the animation (default <SOURCE>.gif)")
    p.add_argument("--beats", type=int, default=2, help="wing beats of an orbit")
    p.add_argument("--frames-per-beat", type=int, default=24, help="frames per wing beat")
    p.add_argument("--fps", type=int, default=12, help="frames per second of the file")
    p.add_argument("--elev", type=float, default=15.0, help="camera elevation [deg]")
    p.add_argument("--azim", type=float, default=-60.0,
                   help="camera azimuth [deg] (-90: the fly's left side; 0: its front)")
    p.add_argument("--dpi", type=int, default=80, help="resolution (dots per inch of a 5 x 4.2 inch frame)")
    p.set_defaults(func=_cmd_animate)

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
        from .errors import missing_dependency

        if debug:
            traceback.print_exc()
        known = missing_dependency(err, f"flycas {getattr(locals().get('args'), 'command', None) or ''}".strip())
        if known is None:  # a core module that does not import: a broken installation, not an option to add
            print(f"flycas: error: {err} -- flycas is not installed completely; reinstall it (pip install flycas)",
                  file=sys.stderr)
            return EXIT_FAILED
        print(f"flycas: error: {known}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as err:  # the computation failed inside the numerical engine (CasADi, a solver, a file)
        if _caused_by_interrupt(err):
            print("flycas: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        if debug:
            traceback.print_exc()
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"flycas: error: the computation failed ({type(err).__name__}: {first[:300]}); this is not a "
              "problem with your input as far as flycas can tell -- rerun with --debug for the traceback",
              file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
