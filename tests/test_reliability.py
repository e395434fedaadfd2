"""Reliability: bad input of every class -> exit code 2 and a message naming the key; property-based tests."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flycas.errors import FlycasError
from flycas.model import FlyModel, ModelOptions
from flycas.params import SPECS, FlyParams
from flycas.problems import parse_problem
from flycas.free_flight import simulate


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "flycas", *args], capture_output=True, text=True, timeout=600,
                          **kw)


SWEEP_HEAD = 'kind = "sweep"\n[sweep]\n'
BAD_FILES = [
    (SWEEP_HEAD + '[[sweep.axis]]\nname = "hinge_hieght_mm"\nvalues = [1.0]\n', "hinge_height_mm"),
    (SWEEP_HEAD + '[[sweep.axis]]\nname = "hinge_height_mm"\nvalues = [2.0, 1.0]\n', "increasing"),
    (SWEEP_HEAD + '[[sweep.axis]]\nname = "hinge_height_mm"\nstart = 0.0\nstop = 1.0\nnum = 0\n', "num"),
    (SWEEP_HEAD + '[[sweep.axis]]\nname = "stroke_amplitude_deg"\nvalues = [50.0, 200.0]\n', "stroke_amplitude_deg"),
    (SWEEP_HEAD + '[[sweep.axis]]\nname = "hinge_height_mm"\nvalues = [1.0]\nstep = 2\n', "step"),
    ('kind = "sweep"\n', "[sweep]"),
    ('kind = "optimize"\n[optimize]\nobjective = "max_speed"\n', "objective"),
    ('kind = "optimize"\n[optimize]\nbounds = { wing_mass_mg = [0.001, 0.01] }\n', "wing_mass_mg"),
    ('kind = "optimize"\n[optimize]\nbounds = { hinge_height_mm = [3.0, 1.0] }\n', "hinge_height_mm"),
    ('kind = "optimize"\n[optimize]\nsensitivities = ["hinge_height_mm"]\n', "hinge_height_mm"),
    ('kind = "orbit"\n[trim]\nfree = ["stroke_amplitude_deg"]\nmean_vz = inf\n', "mean_vz"),
    ('kind = "orbit"\n[params]\nhinge_height_mm = nan\n', "hinge_height_mm"),
    ('kind = "orbit"\n[transcription]\nintervals = 20.5\n', "intervals"),
    ('kind = "orbit"\n[transcription]\nmethod = "shooting"\ndegree = 3\n', "degree"),
    ('kind = "orbit"\n[solver]\nbackend = "gpu"\n', "backend"),
    ('kind = "orbit"\n[model]\nn_span = 0\n', "n_span"),
    ('kind = "orbit"\n[floquet]\nmethod = "qr"\n', "method"),
    ('kind = "orbit"\n[params]\nwing_chord_mm = 5.0\n', "wing_chord_mm"),
]


@pytest.mark.parametrize("text,needle", BAD_FILES)
def test_bad_problem_files_exit_2_naming_the_key(tmp_path, text, needle):
    path = tmp_path / "p.toml"
    path.write_text(text)
    cmd = {"sweep": "sweep", "optimize": "optimize"}.get(text.split('"')[1], "orbit")
    r = _cli(cmd, str(path), "--out", str(tmp_path / "o.nc")) if cmd == "sweep" else _cli(cmd, str(path))
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "p.toml" in lines[0], r.stderr


@pytest.mark.parametrize("args,needle", [
    (["orbit", "problems/missing.toml"], "missing.toml"),
    (["sweep", "problems/hover.toml", "--out", "x.nc"], "kind"),
    (["optimize", "problems/hover.toml"], "kind"),
    (["sweep", "problems/fig2d.toml", "--out", "x.nc", "--workers", "0"], "--workers"),
    (["figure", "9x"], "9x"),
    (["plot", "nonexistent.nc", "--figure", "2d", "--out", "x.png"], "nonexistent.nc"),
    (["orbit", "problems/hover.toml", "--set", "hinge_height_mm=100"], "hinge_height_mm"),
    (["simulate", "--kind", "4d"], "--kind"),
    (["bogus-command"], "bogus-command"),
])
def test_bad_cli_arguments_exit_2(args, needle):
    r = _cli(*args)
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


def test_debug_shows_traceback():
    r = _cli("--debug", "simulate", "--set", "stroke_shape_K=3")
    assert r.returncode == 2 and "Traceback" in r.stderr


def test_non_convergence_exit_1_with_summary(tmp_path):
    path = tmp_path / "nc.toml"
    path.write_text('kind = "orbit"\n[params]\nair_density_kg_m3 = 0.0\n[solver]\nname = "newton"\nmax_iter = 5\n')
    r = _cli("orbit", str(path))
    assert r.returncode == 1
    assert "FAILED" in r.stdout and "residual" in r.stdout


def test_non_unit_quaternion_rejected():
    x0 = np.zeros(13)
    x0[6] = 2.0
    with pytest.raises(ValueError, match="quaternion"):
        simulate(x0=x0, kind="3d", beats=1)


# --- property-based -----------------------------------------------------------------------------------------
def _valid_value(sp):
    if sp.integer_set is not None:
        return st.sampled_from(sp.integer_set)
    lo = sp.lo if math.isfinite(sp.lo) else -1e3
    hi = sp.hi if math.isfinite(sp.hi) else 1e3
    # stay inside the open ends and away from extreme geometry
    lo2, hi2 = lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo)
    return st.floats(lo2, hi2, allow_nan=False, allow_infinity=False)


SAFE = {"hinge_height_mm": (-2, 8), "stroke_amplitude_deg": (30, 120), "wing_mass_mg": (1e-4, 0.05),
        "body_mass_mg": (0.3, 3), "frequency_hz": (100, 400), "wing_pitch_amplitude_deg": (10, 80),
        "wing_pitch_phase_deg": (0, 120), "stroke_shape_K": (0.05, 0.95), "wing_pitch_shape_C": (0.2, 5),
        "wing_com_chord_mm": (-0.3, 0.5), "deviation_amplitude_deg": (0, 30)}


@st.composite
def valid_params(draw):
    vals = {k: draw(st.floats(a, b, allow_nan=False)) for k, (a, b) in SAFE.items()}
    vals["deviation_harmonic_N"] = draw(st.sampled_from([1, 2]))
    return FlyParams().with_values(**vals)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_params(), st.floats(0, 10), st.lists(st.floats(-0.5, 0.5), min_size=13, max_size=13))
def test_random_valid_parameters_give_finite_rhs_and_valid_json(params, t, xs):
    model = FlyModel.build(ModelOptions(n_span=8))
    x = np.array(xs)
    q = np.array([1.0, 0, 0, 0]) + x[6:10]
    x[6:10] = q / np.linalg.norm(q)
    dx = np.asarray(model.rhs(x, t, params.to_vector())).ravel()
    assert np.all(np.isfinite(dx))
    d = json.loads(json.dumps(params.to_dict(), allow_nan=False))
    assert FlyParams.from_dict(d) == params


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([s for s in SPECS]), st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5), st.booleans(), st.none()))
def test_random_invalid_values_are_rejected(sp, value):
    try:
        ok = (isinstance(value, float) and math.isfinite(value)
              and (sp.integer_set is None or value in sp.integer_set)
              and (sp.lo < value < sp.hi or (value == sp.lo and not sp.lo_open) or (value == sp.hi and not sp.hi_open)))
    except TypeError:
        ok = False
    if ok:
        return  # a valid value: covered by the test above
    with pytest.raises(ValueError) as err:
        FlyParams().with_values(**{sp.name: value})
    assert sp.name in str(err.value)


toml_scalars = st.one_of(st.integers(-10, 10), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
                         st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=3))
keys = st.sampled_from(["kind", "description", "params", "trim", "transcription", "solver", "model", "sweep",
                        "optimize", "floquet", "hinge_height_mm", "free", "intervals", "name", "axis", "bogus"])
toml_docs = st.recursive(st.dictionaries(keys, toml_scalars, max_size=4),
                         lambda children: st.dictionaries(keys, st.one_of(toml_scalars, children), max_size=4),
                         max_leaves=12)


@settings(max_examples=200, deadline=None)
@given(toml_docs)
def test_random_documents_never_crash_the_loader(doc):
    try:
        parse_problem(doc, source="random.toml")
    except FlycasError as err:
        assert str(err).startswith("random.toml")


@pytest.mark.parametrize("name", ["hover", "ascend", "descend"])
def test_every_default_orbit_problem_converges_from_its_cold_start(name):
    import pathlib

    from flycas.orbit import solve_orbit
    from flycas.problems import load_problem

    prob = load_problem(pathlib.Path(__file__).resolve().parents[1] / "problems" / f"{name}.toml")
    o = solve_orbit(prob.periodic_problem(), prob.transcription, prob.solver, floquet_method=prob.floquet_method)
    assert o.success, o.message
    assert o.periodicity_residual <= 1e-8
