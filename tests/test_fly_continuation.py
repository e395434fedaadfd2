"""The public continuation of the fly (flycas.continue_orbit, `flycas continue --parameter/--stop`) and user units
in everything `flycas continue` writes.

- continue_orbit in the stroke amplitude at h = 1 mm locates the Neimark-Sacker point near 59.4 deg, and two
  independent `flycas orbit` solves on either side of it are stable below and unstable above.
- No message, netCDF attribute or JSON field of `flycas continue` (on problems in mm and in deg, with a
  two-parameter curve) names an internal field (``hinge_height``, ``stroke_amplitude``, ...): the internal names
  come with internal units (rad), the user-facing ones carry their unit (``_mm``, ``_deg``).
"""

import json
import re
import types

import numpy as np
import pytest
import xarray as xr

import flycas
from flycas.branches import user_message
from flycas.cli import main
from flycas.params import SPECS

INTERNAL = re.compile(r"\b(" + "|".join(s.field for s in SPECS if s.field != s.name) + r")\b")


def _internal_names(text: str) -> list[str]:
    return [text[max(0, m.start() - 60): m.end() + 30] for m in INTERNAL.finditer(text)]


@pytest.fixture(scope="module")
def amplitude_branch():
    start = flycas.PeriodicProblem(flycas.FlyParams().with_values(stroke_amplitude_deg=55.0, hinge_height_mm=1.0))
    return flycas.continue_orbit(start, parameter="stroke_amplitude_deg", stop=64.0)


def test_continue_orbit_finds_the_neimark_sacker_point_near_59_4_deg(amplitude_branch, capsys):
    res = amplitude_branch
    assert res.success and res.status == "stop", res.message
    assert res.message.startswith("reached stroke_amplitude_deg = 64 deg")
    ns = [b for b in res.located if b["kind"] == "neimark_sacker"]
    assert len(ns) == 1 and ns[0]["changes_stability"]
    value = ns[0]["value"]
    assert abs(value - 59.4) < 0.1, value
    lo, hi = ns[0]["bracket"]
    assert lo < value < hi
    crit = complex(*ns[0]["critical"][0])
    assert abs(abs(crit) - 1) < 1e-9 and abs(crit.imag) > 0.05  # a complex pair on the unit circle
    # the branch's own stability flags change there, and nowhere else
    v, st = res.values(), res.stable
    assert np.all(st[v < value]) and not np.any(st[v > value])
    # independent `flycas orbit` solves (IPOPT from rest) 0.1 deg on either side agree
    verdicts = {}
    for a in (value - 0.1, value + 0.1):
        capsys.readouterr()
        code = main(["orbit", "nominal", "--set", f"stroke_amplitude_deg={a:.6f}", "--json"])
        d = json.loads(capsys.readouterr().out)
        assert code == 0 and d["success"]
        verdicts[a < value] = d
    assert verdicts[True]["stable"] and not verdicts[False]["stable"]
    # and their max|mu| lies on the branch's curve (interpolated between its neighbouring points)
    for below, d in verdicts.items():
        a = d["params"]["stroke_amplitude_deg"]
        i = np.searchsorted(v, a)
        mu_branch = np.interp(a, v[i - 1: i + 1], res.max_abs_multiplier[i - 1: i + 1])
        assert abs(d["max_abs_multiplier"] - mu_branch) < 2e-3, (a, d["max_abs_multiplier"], mu_branch)
    # the orbit of a point is the fly's, with its checks
    orbit = res.orbit(0)
    assert orbit.success and abs(orbit.params.get("stroke_amplitude_deg") - 55.0) < 1e-12


def test_continue_orbit_from_a_solved_orbit_and_bad_input(amplitude_branch):
    orbit = amplitude_branch.orbit(3)
    res = flycas.continue_orbit(orbit, parameter="hinge_height_mm", stop=1.05, max_steps=5)
    assert res.success, res.message
    assert res.values()[0] == 1.0 and res.values()[-1] == 1.05
    assert np.isclose(res.values("stroke_amplitude_deg")[0], orbit.params.get("stroke_amplitude_deg"))
    with pytest.raises(flycas.FlycasError, match="stop"):
        flycas.continue_orbit(orbit, parameter="hinge_height_mm", stop=1.0)
    with pytest.raises(flycas.FlycasError, match="unknown parameter"):
        flycas.continue_orbit(orbit, parameter="hinge_hieght_mm", stop=2.0)


def _fake_branch(status, values_internal, message="", field="stroke_amplitude"):
    pts = [types.SimpleNamespace(params={field: v}) for v in values_internal]
    return types.SimpleNamespace(status=status, points=pts, bifurcations=[], message=message)


def test_user_message_is_built_from_the_status_and_the_end_point():
    deg = np.pi / 180
    m = user_message(_fake_branch("stop", [1.2, 100 * deg]), "stroke_amplitude_deg")
    assert m.startswith("reached stroke_amplitude_deg = 100 deg") and "2 points" in m
    m = user_message(_fake_branch("hopf", [1.9, 1.996089564], field="hinge_height"), "hinge_height_mm")
    assert "between hinge_height_mm = 1.9 and 1.9960896 mm" in m and "not located" in m
    m = user_message(_fake_branch("failed", [0.5, 0.6], "the corrector failed at the minimum step 1e-06 after 3 "
                                                       "steps (last point: stroke_amplitude = 0.6)"),
                     "stroke_amplitude_deg")
    assert not _internal_names(m), m
    assert "corrector failed" in m and f"stroke_amplitude_deg = {0.6 / deg:.8g} deg" in m


MINI_CURVE = """kind = "continue"
description = "a short Neimark-Sacker curve"
[params]
stroke_amplitude_deg = 70.0
hinge_height_mm = 2.45
[continue]
parameter = "hinge_height_mm"
stop = 2.6
max_steps = 20
detect = ["neimark_sacker"]
curve = "neimark_sacker"
curve_parameter = "stroke_amplitude_deg"
curve_range = [69.5, 70.5]
curve_values = [69.75]
curve_max_steps = 10
"""


def test_no_internal_name_in_any_output_of_flycas_continue(tmp_path, capsys):
    (tmp_path / "curve.toml").write_text(MINI_CURVE)
    runs = {  # hinge height in mm; a curve in degrees; the stroke amplitude (deg) continued from an orbit problem
        "mm": ["continue", "continue_h", "--set", "hinge_height_mm=2.5", "--stop", "2.6"],
        "curve": ["continue", str(tmp_path / "curve.toml")],
        "deg": ["continue", "nominal", "--parameter", "stroke_amplitude_deg", "--stop", "70.5"],
    }
    for key, argv in runs.items():
        out = tmp_path / f"{key}.nc"
        capsys.readouterr()
        assert main(argv + ["--out", str(out), "--quiet"]) == 0, key
        text = capsys.readouterr()
        assert main(argv + ["--json", "--quiet"]) == 0, key
        js = capsys.readouterr()
        found = _internal_names(text.out + text.err) + _internal_names(js.out + js.err)
        ds = xr.load_dataset(out)
        for k, v in ds.attrs.items():
            found += _internal_names(f"{k} = {v}")
        for name in ds.variables:
            found += _internal_names(name) + _internal_names(json.dumps({k: str(v) for k, v in ds[name].attrs.items()}))
        assert not found, (key, found[:5])
        assert "reached" in ds.attrs["message"]
        unit = "deg" if key != "mm" else "mm"
        assert re.search(rf"reached \w+_{unit} = [-0-9.]+ {unit}", text.out), text.out
        if key == "curve":
            assert re.search(r"stroke_amplitude_deg = +69.7500 deg +hinge_height_mm = [0-9.]+ mm", text.out), text.out


def test_continue_cli_overrides_and_their_errors(capsys):
    assert main(["continue", "hover", "--parameter", "hinge_height_mm"]) == 2
    assert "--parameter NAME and --stop VALUE" in capsys.readouterr().err
    assert main(["continue", "continue_h", "--parameter", "stroke_amplitude_deg"]) == 2
    assert "give --stop VALUE too" in capsys.readouterr().err
    assert main(["continue", "stability_boundary", "--parameter", "stroke_amplitude_deg", "--stop", "80"]) == 2
    assert "curve's second parameter" in capsys.readouterr().err
    assert main(["continue", "continue_h", "--stop", "100"]) == 2
    assert "outside the allowed range" in capsys.readouterr().err


def test_the_curve_starts_from_a_located_point_only():
    """`flycas continue` with a curve picks the located point of the kind that changes stability, else the first
    located one, never an unlocated record (which holds the bracket's end, not the point): with only unlocated
    records there is no curve to continue (the run's message says so) instead of a refusal from the engine."""
    from flycas.branches import _select

    def rec(kind, located, crit, mu):
        sol = types.SimpleNamespace(nontrivial_multipliers=np.array(mu))
        return types.SimpleNamespace(kind=kind, located=located, critical=np.array(crit), solution=sol)

    unl = rec("neimark_sacker", False, [1.0, 1.0], [1.0, 1.0, 0.5])
    quiet = rec("neimark_sacker", True, [1.0, 1.0], [1.2, 1.0, 1.0])  # another multiplier is larger: no change
    change = rec("neimark_sacker", True, [1.0, 1.0], [1.0, 1.0, 0.5])
    fold = rec("fold", True, [1.0], [1.0, 0.3])
    assert _select([unl, quiet, change], "neimark_sacker") is change
    assert _select([unl, quiet], "neimark_sacker") is quiet
    assert _select([unl, fold], "neimark_sacker") is None and _select([unl, fold], "fold") is fold
