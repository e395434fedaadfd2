"""The command line as a new user meets it: help, defaults, consistent options, honest output, exit codes.

Most cases call ``flycas.cli.main`` in this process (the same code path as the ``flycas`` script, minus the
interpreter start); the ones about processes (signals, tracebacks) run the script.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flycas import cli
from flycas.errors import FlycasError


def run(capsys, *args):
    code = cli.main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# --- help and options --------------------------------------------------------------------------------------------
COMMANDS = ["simulate", "orbit", "optimize", "sweep", "continue", "plot", "figure", "reduced", "export-c", "bench", "params",
            "problems"]


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_has_a_description_and_shows_its_defaults(command):
    text = cli.build_parser()._subparsers._group_actions[0].choices[command].format_help()
    lines = text.splitlines()
    desc = [ln for ln in lines[lines.index("") + 1:] if ln.strip()][0]
    assert desc[0].isupper() and desc.endswith("."), desc
    assert "--debug" in text
    options = text.split("\noptions:\n", 1)[1]
    for action in cli.build_parser()._subparsers._group_actions[0].choices[command]._actions:
        if action.option_strings and action.default not in (None, False, [], "==SUPPRESS==") and action.help:
            entry = options.split("  " + action.option_strings[-1], 1)[1].split("\n  -", 1)[0]
            assert "default" in entry, (action.dest, entry)


@pytest.mark.parametrize("command", ["simulate", "orbit", "optimize", "sweep", "continue"])
def test_model_options_are_on_every_computing_command(command):
    opts = {s for a in cli.build_parser()._subparsers._group_actions[0].choices[command]._actions
            for s in a.option_strings}
    assert {"--set", "--n-span", "--backend", "--json", "--debug"} <= opts


def test_debug_after_the_subcommand_shows_the_traceback():
    r = subprocess.run([sys.executable, "-m", "flycas", "simulate", "--set", "stroke_shape_K=3", "--debug"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" in r.stderr


def test_params_json_carries_units_and_ranges(capsys):
    code, out, _ = run(capsys, "params", "--json")
    d = json.loads(out)
    assert code == 0 and d["stroke_amplitude_deg"]["unit"] == "deg"
    assert d["stroke_amplitude_deg"]["range"] == "(0, 180]" and d["stroke_amplitude_deg"]["value"] == 70.0


def test_tethered_text_and_json_use_one_force_unit(capsys):
    _, out, _ = run(capsys, "simulate", "--tethered")
    code, js, _ = run(capsys, "simulate", "--tethered", "--json")
    d = json.loads(js)
    assert code == 0 and "mN" in out and "uN" not in out and "µN" not in out
    assert f"{d['weight_mN']:.6g} mN" in out


def test_problems_lists_the_shipped_files(capsys):
    code, out, _ = run(capsys, "problems")
    assert code == 0
    for name in ("hover", "nominal", "fig2d", "demo_sweep", "optimal_hinge"):
        assert name in out


# --- honest output -----------------------------------------------------------------------------------------------
def test_orbit_echoes_the_parameters_used_and_prints_the_mean_pitch(capsys):
    code, out, _ = run(capsys, "orbit", "nominal", "--set", "hinge_height_mm=2")
    assert code == 0
    assert "hinge_height_mm = 2 mm (--set)" in out and "mean body pitch" in out


def test_collocation_by_option_passes_the_independent_check(capsys):
    """--method collocation starts from collocation's own defaults (80 x 4), not the file's 20 shooting intervals."""
    code, out, _ = run(capsys, "orbit", "hover", "--method", "collocation", "--json")
    d = json.loads(out)
    assert code == 0 and d["success"], d["message"]
    tr = d["transcription"]
    assert {k: tr[k] for k in ("type", "intervals", "degree", "scheme", "adapt")} == {
        "type": "Collocation", "intervals": 80, "degree": 4, "scheme": "legendre", "adapt": True}
    assert len(tr["mesh"]) == 81 and tr["mesh"][0] == 0.0 and tr["mesh"][-1] == 1.0  # the adapted mesh it solved on
    assert d["periodicity_residual"] <= 1e-7


def test_intervals_keep_the_files_other_settings(capsys, tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('kind = "orbit"\n[transcription]\nmethod = "shooting"\nintervals = 20\nsteps = 6\n'
                    '[solver]\nname = "newton"\n')
    code, out, _ = run(capsys, "orbit", str(path), "--intervals", "30", "--json")
    assert code == 0 and json.loads(out)["transcription"] == {"type": "MultipleShooting", "intervals": 30,
                                                              "steps": 6}


def test_a_failed_trim_prints_no_answer(capsys):
    """At 90 Hz the fly cannot hover for any stroke amplitude: exit 1, FAILED, no trimmed value, no multipliers,
    and the out-of-range value with its digits."""
    code, out, _ = run(capsys, "orbit", "hover", "--set", "frequency_hz=90")
    assert code == 1 and "FAILED" in out
    assert "(solved)" not in out and "Floquet multipliers" not in out and "70.000000" not in out
    assert "frequency_hz = 90 Hz (--set)" in out
    assert re.search(r"stroke_amplitude_deg = 180\.0+\d* deg is outside the allowed range \(0, 180\] deg", out)


def test_optimize_reports_units_of_sensitivities_and_explains_a_descent(capsys):
    code, out, _ = run(capsys, "optimize", "optimal_hinge")
    assert code == 0
    assert "dmean_vz/dstroke_amplitude_deg = " in out and "m/s per deg" in out
    assert "dhinge_height_mm/dstroke_amplitude_deg" in out and "mm per deg" in out
    assert "is a descent" in out  # at 70 deg even the fastest climb descends


def test_full_3d_labels_the_modes_and_gives_a_3d_verdict(capsys):
    code, out, _ = run(capsys, "orbit", "descend", "--full-3d", "--json")
    d = json.loads(out)
    assert code == 0
    modes = d["multipliers_3d_modes"]
    assert modes.count("longitudinal") == 4 and modes.count("heading") == 1 and modes.count("lateral") == 4
    assert d["stable"] is True and d["stable_3d"] is False  # the stable descent is laterally unstable
    code, text, _ = run(capsys, "orbit", "descend", "--full-3d")
    assert "(lateral)" in text and "in 3-D:" in text and "unstable" in text.split("in 3-D:")[1]


def test_saved_orbit_is_reanalysed_and_used_as_a_guess(capsys, tmp_path):
    saved = tmp_path / "o.json"
    code, _, _ = run(capsys, "orbit", "nominal", "--out", str(saved))
    d = json.loads(saved.read_text())
    assert code == 0 and d["state_names"] == ["x", "z", "theta_b", "v_x", "v_z", "omega_y"]
    assert d["s0_names"] == ["v_x", "v_z", "theta_b", "omega_y"] and d["s0_units"][0] == "m/s"
    code, out, _ = run(capsys, "orbit", str(saved), "--json")
    assert code == 0 and json.loads(out)["mean_vz"] == d["mean_vz"]
    code, out, _ = run(capsys, "orbit", "nominal", "--guess", str(saved), "--json")
    assert code == 0 and json.loads(out)["iterations"] <= 1


# --- nothing silent: bad input and surprises are errors with one line ---------------------------------------------
@pytest.mark.parametrize("args,needle", [
    (["orbit", "hover", "--intervals", "0"], "--intervals"),
    (["orbit", "fig2d"], "kind = 'sweep'"),
    (["orbit", "optimal_hinge"], "flycas optimize"),
    (["sweep", "demo_sweep"], "--out"),
    (["sweep", "demo_sweep", "--out", "x.nc", "--set", "hinge_height_mm=2"], "swept axis"),
    (["sweep", "demo_sweep", "--out", "x.txt"], ".nc"),
    (["plot", "missing.nc"], "missing.nc"),
    (["orbit", "hovr"], "did you mean 'hover'"),
])
def test_surprising_input_is_an_error(capsys, args, needle):
    code, _, err = run(capsys, *args)
    assert code == 2 and needle in _one_line(err)


def test_existing_results_file_is_not_overwritten_silently(capsys, tmp_path):
    out = tmp_path / "s.nc"
    out.write_bytes(b"precious")
    code, _, err = run(capsys, "sweep", "demo_sweep", "--out", str(out), "--quiet")
    assert code == 2 and "--force" in _one_line(err) and out.read_bytes() == b"precious"


def test_resume_without_a_checkpoint_says_so(capsys, tmp_path):
    code, _, err = run(capsys, "sweep", "demo_sweep", "--out", str(tmp_path / "s.nc"), "--quiet", "--resume")
    assert code == 0 and "nothing to resume" in err


def test_ctrl_c_on_a_sweep_says_what_was_saved(tmp_path):
    out = tmp_path / "s.nc"
    ckpt = tmp_path / "s.nc.checkpoint.jsonl"
    p = subprocess.Popen([sys.executable, "-m", "flycas", "sweep", "fig2d", "--out", str(out), "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while time.time() - t0 < 300 and not (ckpt.exists() and len(ckpt.read_text().splitlines()) >= 2):
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "--resume" in err and "chains are saved" in err and not out.exists()


# --- plots of any sweep ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_sweeps(tmp_path_factory):
    from flycas.sweep import SweepSpec, run_sweep

    d = tmp_path_factory.mktemp("sweeps")
    specs = {
        "three_amplitudes": SweepSpec(axes=(("stroke_amplitude_deg", (60.0, 70.0, 80.0)),
                                            ("hinge_height_mm", (0.0, 1.0, 2.0))), locate_boundary=False),
        "one_axis": SweepSpec(axes=(("hinge_height_mm", (0.0, 1.0, 2.0)),), locate_boundary=False),
        "other_axes": SweepSpec(axes=(("wing_mass_mg", (0.003, 0.0036)), ("hinge_height_mm", (0.5, 1.0))),
                                locate_boundary=False),
    }
    paths = {}
    for name, spec in specs.items():
        paths[name] = d / f"{name}.nc"
        run_sweep(spec, out=paths[name], progress=False)
    return paths


def test_plots_of_any_sweep(capsys, small_sweeps, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from flycas import plots
    from flycas.sweep import load

    ds = load(small_sweeps["three_amplitudes"])
    fig = plots.fig3a(ds)
    assert len(fig.axes[0].get_lines()) == 3 and fig.axes[0].get_title() == ""  # every amplitude, no paper title
    for name, figs in (("one_axis", ("2e", "3a", "3b")), ("other_axes", ("2d", "2e", "3a", "3b"))):
        for f in figs:
            png = tmp_path / f"{name}_{f}.png"
            code, out, err = run(capsys, "plot", str(small_sweeps[name]), "--figure", f, "--out", str(png))
            assert code == 0, err
            assert png.stat().st_size > 5000
    code, _, err = run(capsys, "plot", str(small_sweeps["one_axis"]), "--figure", "2d")
    assert code == 2 and "two-axis" in _one_line(err)


def test_paper_figures_have_titles_and_a_labelled_reference_line(capsys, small_sweeps):
    from flycas import plots
    from flycas.sweep import load

    ds = load(small_sweeps["three_amplitudes"])
    fig = plots.fig2d(ds, title=plots.PAPER_TITLES["2d"], reference_h=1.0)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("h = 1 mm" in lab for lab in labels) and fig.axes[0].get_title().startswith("Fig. 2(d)")
    colours = [ln.get_color() for ln in plots.fig3a(ds).axes[0].get_lines()]
    # no near-white curve: every colour keeps contrast on white (luminance below 0.8)
    assert all(0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2] < 0.8 for c in colours)


def test_figure_4d_axis_labels_are_plain_numbers(monkeypatch):
    """Log axes read 0.5, 1, 2 -- not 5x10^-1 (FLYCAS_QUICK grid)."""
    from flycas.figures import make_figure

    fig = make_figure("4d", quick=True)
    fig.canvas.draw()
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels() + fig.axes[0].get_yticklabels() if t.get_text()]
    assert labels and not any("10^" in s or "times" in s for s in labels), labels


# --- docs the code cites ---------------------------------------------------------------------------------------------
def test_every_cited_design_note_is_in_the_repository():
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[1]
    cited = set()
    for p in list((root / "flycas").rglob("*.py")) + [root / "README.md"]:
        cited |= set(re.findall(r"docs/[A-Za-z_]+\.md", p.read_text()))
    assert "docs/MODEL.md" in cited
    for c in cited:
        assert (root / c).is_file(), c
    assert "notebooks/" in (root / "README.md").read_text()


def test_compiling_is_announced_with_an_estimate(tmp_path, monkeypatch, capsys):
    import casadi as ca

    from flycas import backend

    if not backend.compiler_available():
        pytest.skip("no C compiler")
    monkeypatch.setenv("FLYCAS_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("FLYCAS_QUIET", raising=False)
    x = ca.SX.sym("x", 2)
    backend.compile_function(ca.Function("flycas_announce_test", [x], [ca.sin(x) * 3.25]))
    err = capsys.readouterr().err
    assert "compiling flycas_announce_test to C once" in err and "compiled" in err
    assert "under a second" in err or re.search(r"about \d+ s", err)  # the estimate, never "about 0 s"
    backend.forget_loaded()
    backend.compile_function(ca.Function("flycas_announce_test", [x], [ca.sin(x) * 3.25]))
    assert "compiling" not in capsys.readouterr().err  # a cache hit is silent


def test_numbers_in_the_sweep_summary_are_for_the_file_written(capsys, tmp_path):
    out = tmp_path / "d.nc"
    code, text, _ = run(capsys, "sweep", "demo_sweep", "--out", str(out), "--quiet", "--json")
    d = json.loads(text)
    from flycas.sweep import load

    ds = load(out)
    assert code == 0 and d["points"] == ds["success"].size == 15 and d["failed"] == 0
    assert len(d["boundary_crossings"]) == ds.sizes["crossing"]
    assert np.all(np.isfinite(ds["mean_vz"].values))
    assert os.path.exists(out)


# --- issue 32: every JSON output path reports a failed solve with exit 1 ---------------------------------------------
_COARSE = '[transcription]\nmethod = "shooting"\nintervals = 6\nsteps = 4\n'
_FAILING = {  # the cheapest failure of each command, forced through its problem file
    # Newton stopped after one iteration (residual 4e-4 from the default guess)
    "orbit": ('kind = "orbit"\n' + _COARSE + '[solver]\nname = "newton"\nmax_iter = 1\n', ()),
    # 5 m/s forward within 0.1 mm of the default hinge: IPOPT detects the infeasibility
    "optimize": ('kind = "optimize"\n[optimize]\nobjective = "max_vz"\ndesign = ["hinge_height_mm"]\n'
                 'bounds = { hinge_height_mm = [0.9, 1.1] }\nmean_vx = 5.0\n' + _COARSE, ()),
    # 6 x 4 RK4 steps per beat: every orbit fails the independent periodicity check (1e-5 against 1e-7)
    "sweep": ('kind = "sweep"\n[[sweep.axis]]\nname = "hinge_height_mm"\nvalues = [1.0, 1.2]\n' + _COARSE,
              ("--out", "{tmp}/s.nc", "--quiet")),
    "continue": ('kind = "continue"\n[continue]\nparameter = "hinge_height_mm"\nstop = 1.5\nmax_steps = 3\n' + _COARSE,
                 ("--quiet",)),
    # du/dt = 1 + u^2 + b has no real equilibrium
    "continue equilibrium": ('kind = "equilibrium"\n[ode]\nstates = ["u"]\nrhs = ["1 + u^2 + b"]\n[params]\nb = 0.5\n'
                             '[equilibrium]\nguess = { u = 1.0 }\n[continuation]\nparameter = "b"\nstop = 1.0\n',
                             ("--quiet",)),
}


@pytest.mark.parametrize("case", list(_FAILING))
def test_a_failed_solve_exits_1_on_every_json_path(case, capsys, tmp_path):
    """orbit, optimize, sweep, continue (orbits and equilibria) with --json: a failed solve is a reported result
    (exit 1, the brief's rule), one JSON object on stdout that says it failed -- never exit 0."""
    text, extra = _FAILING[case]
    path = tmp_path / "fail.toml"
    path.write_text(text)
    command = case.split()[0]
    backend = () if case == "continue equilibrium" else ("--backend", "vm")
    code, out, _ = run(capsys, command, str(path), "--json", *backend,
                       *(a.replace("{tmp}", str(tmp_path)) for a in extra))
    d = json.loads(out)
    assert code == 1, (case, code, d.get("message"))
    if case == "sweep":
        assert d["points"] == 2 and d["failed"] == 2
    else:
        assert d["success"] is False and d["message"], d


def test_a_failed_free_flight_exits_1_with_json(capsys, monkeypatch):
    """simulate --json: CVODES failing (forced: its integrator raises as CVODES does on a step-budget overrun) is a
    reported result -- flycas.free_flight turns it into success = False with the message, the CLI exits 1."""
    from flycas import free_flight

    def failing(*args, **kwargs):
        def F(**kw):
            raise RuntimeError("Error in Function::call for 'flycas_free_flight' [IntegratorInternal] at .../cvodes: "
                               "CV_TOO_MUCH_WORK (forced by the test)")
        return F

    monkeypatch.setattr(free_flight, "_integrator", failing)
    code, out, _ = run(capsys, "simulate", "--beats", "2", "--json", "--backend", "vm")
    d = json.loads(out)
    assert code == 1 and d["success"] is False and "CV_TOO_MUCH_WORK" in d["message"], (code, d["message"])
