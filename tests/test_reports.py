"""What the reports and files of flycas say (issue 28's smaller items): file modes, the model that ran, the
header after --set, round-off, a controlled orbit's paper alpha, the fore-aft symmetry of an orbit, a missing
optional dependency, a dead Dask scheduler, measured kinematics in radians, a pitch axis outside the wing."""

import json
import os
import stat
import time
import warnings

import numpy as np
import pytest

from flycas import FlyParams
from flycas.cli import _clean, _model_text, _parameter_lines, main
from flycas.errors import FlycasError, MissingDependencyError, missing_dependency
from flycas.io import write_json_atomic
from flycas.model import ModelOptions


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_json_files_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        path = tmp_path / "orbit.json"
        write_json_atomic(path, {"a": 1})
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
        path.chmod(0o640)  # a replaced file keeps its mode
        write_json_atomic(path, {"a": 2})
        assert stat.S_IMODE(path.stat().st_mode) == 0o640 and json.loads(path.read_text()) == {"a": 2}
    finally:
        os.umask(old)


def test_orbit_report_names_the_model_the_header_changes_and_the_symmetry(capsys):
    assert main(["orbit", "hover", "--set", "hinge_height_mm=2"]) == 0
    out = capsys.readouterr().out
    head = out.splitlines()[0]
    assert head.endswith("-- as changed by hinge_height_mm = 2 mm"), head
    assert "wing kinematics the paper's (eqs 2.17-2.19)" in out and "force coefficients Wang's" in out
    assert "multiple shooting, 20 intervals x 8 RK4 steps" in out
    assert "symmetry: the orbit has the model's fore-aft symmetry" in out
    assert main(["orbit", "hover", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["symmetry"]["orbit_symmetric"] is True and d["symmetry"]["deviation"] < 1e-9
    assert "Wang" in d["model_summary"] and "paper" in d["model_summary"]


def test_other_models_are_named():
    from flycas import DickinsonCoefficients, ExpressionCoefficients, FourierKinematics

    assert "Dickinson, Lehmann & Sane" in _model_text(ModelOptions(coefficients=DickinsonCoefficients()))
    text = _model_text(ModelOptions(coefficients=ExpressionCoefficients(lift="2*sin(2*alpha)"),
                                    kinematics=FourierKinematics((3, 0, 2))))
    assert "C_L = 2*sin(2*alpha)" in text and "orders (stroke, deviation, pitch) = (3, 0, 2)" in text


def test_an_asymmetric_orbit_near_the_branch_point_is_reported(capsys):
    """Near the symmetry-breaking branch point of the 70 deg row (h = -0.3467 mm) the solve from rest lands on an
    orbit that flies forward; the report says that its symmetry is broken, and the mean v_x confirms it."""
    assert main(["orbit", "nominal", "--set", "hinge_height_mm=-0.3467", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    sym = d["symmetry"]
    if sym["orbit_symmetric"]:  # the solve from rest may also land on the symmetric orbit
        assert abs(d["mean_vx"]) < 1e-9
        pytest.skip("the solve landed on the symmetric orbit")
    assert sym["model_symmetric"] and sym["deviation"] > 1e-3 and abs(d["mean_vx"]) > 1e-3
    assert main(["orbit", "nominal", "--set", "hinge_height_mm=-0.3467"]) == 0
    assert "symmetry: BROKEN" in capsys.readouterr().out


def test_a_wing_motion_without_the_symmetry_is_said_so():
    from flycas import PeriodicProblem, solve_orbit
    from flycas.symmetry import orbit_symmetry

    o = solve_orbit(PeriodicProblem(FlyParams().with_values(stroke_mean_deg=5.0)))
    s = orbit_symmetry(o)
    assert not s["model_symmetric"] and s["orbit_symmetric"] is None and abs(o.mean_vx) > 1e-3


def test_round_off_prints_as_zero():
    assert _clean(4.6e-16) == 0.0 and _clean(-3e-13) == 0.0 and _clean(1e-9) == 1e-9
    p = FlyParams().with_values(stroke_mean_deg=4.6e-16)
    assert "stroke_mean_deg" not in _parameter_lines(p, {})[0]


def test_controlled_orbit_alpha_is_the_open_loops(capsys):
    assert main(["orbit", "controlled_ascent", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    alpha = np.array([complex(*a) for a in d["paper_alpha"]])
    open_mu = np.array([complex(*m) for m in d["open_loop_multipliers"]])
    assert len(alpha) == len(open_mu) == 4 and len(d["multipliers"]) > 4
    np.testing.assert_allclose(alpha, np.exp(open_mu - 1), rtol=1e-15)


def test_a_missing_optional_dependency_is_one_message_and_exit_2(monkeypatch, capsys):
    err = missing_dependency(ModuleNotFoundError("No module named 'dask'", name="dask"), "flycas sweep")
    assert isinstance(err, MissingDependencyError) and isinstance(err, FlycasError)
    assert str(err) == ("flycas sweep needs the Python package dask, which is not installed: "
                        "pip install 'flycas[dask]'")
    assert missing_dependency(ModuleNotFoundError("x", name="numpy")) is None

    import builtins

    real = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.startswith("dask"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    assert main(["sweep", "demo_sweep", "--out", "x.nc", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    msg = capsys.readouterr().err.strip().splitlines()
    assert msg == ["flycas: error: --scheduler (a Dask cluster) needs the Python package dask[distributed], which "
                   "is not installed: pip install 'flycas[dask]'"]


def test_a_dead_scheduler_is_announced_and_fails_within_its_timeout(tmp_path, capsys):
    pytest.importorskip("distributed")
    from flycas.cli import SCHEDULER_TIMEOUT_S

    t0 = time.perf_counter()
    assert main(["sweep", "demo_sweep", "--out", str(tmp_path / "d.nc"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert err.startswith("flycas: connecting to the Dask scheduler at tcp://127.0.0.1:9")
    assert "no Dask scheduler answered within" in err
    assert elapsed < 3 * SCHEDULER_TIMEOUT_S + 10


def test_measured_kinematics_example_ships_and_radians_get_a_hint(tmp_path):
    from flycas.measured_kinematics import load_measured_kinematics
    from flycas.problems import load_problem, shipped_problems

    prob = load_problem("hover_measured")
    assert prob.model.kinematics.orders == (7, 0, 7)
    assert abs(prob.params.get("stroke_amplitude_deg") - 70.0) < 0.01
    csv = shipped_problems()["hover_measured"].parent / "measured_kinematics_example.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_measured_kinematics(csv)  # degrees: no warning
    rad = tmp_path / "rad.csv"
    rows = ["phase, stroke_deg, deviation_deg, wing_pitch_deg"]
    rows += [f"{k / 20}, {1.22 * np.sin(2 * np.pi * k / 20)}, 0.0, {1.57 + 0.9 * np.cos(2 * np.pi * k / 20)}"
             for k in range(20)]
    rad.write_text("\n".join(rows) + "\n")
    with pytest.warns(UserWarning, match="looks like radians"):
        load_measured_kinematics(rad)


def test_a_pitch_axis_outside_the_wing_is_a_plausibility_warning():
    from flycas.plausibility import check_plausibility

    p = FlyParams().with_values(wing_chord_mm=1.0, wing_com_chord_mm=0.565)
    msgs = check_plausibility(p, warn=False)
    assert any("pitch axis (through the hinge along the span) lies 0.065 mm ahead of the leading edge" in m
               for m in msgs), msgs
    p = FlyParams().with_values(wing_com_chord_mm=-0.6)
    assert any("behind the trailing edge" in m for m in check_plausibility(p, warn=False))
    assert not any("pitch axis" in m for m in check_plausibility(FlyParams(), warn=False))
