"""The direct NLP for the hinge position of fastest ascent."""

import json
import subprocess
import sys

import numpy as np
import pytest

from flycas.optimize import continue_optimum, optimize_design, optimize_hinge
from flycas.orbit import Newton, PeriodicProblem, solve_orbit
from flycas.params import FlyParams


@pytest.fixture(scope="module")
def opt():
    r = optimize_hinge()
    assert r.success, r.message
    return r


def _vz(h, guess=None):
    o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(hinge_height_mm=h)), solver=Newton(),
                    guess=guess, check=False)
    assert o.success or o.status == "success"
    return o.mean_vz, o


def test_optimum_is_stationary_and_maximal(opt):
    """dv_z/dh by central differences of independent orbit solves at h* +- d vanishes within its FD error.

    The truncation error of the central difference D(d) is estimated from D(2d) (Richardson: D(2d) - D(d) =
    3 c d^2 + ...); the orbit solves converge to ~1e-13 m/s, adding ~1e-13/d of noise.
    """
    h, v0 = opt.h_star_mm, opt.mean_vz
    d = 0.02
    vp, _ = _vz(h + d, opt.orbit)
    vm, _ = _vz(h - d, opt.orbit)
    vpp, _ = _vz(h + 2 * d, opt.orbit)
    vmm, _ = _vz(h - 2 * d, opt.orbit)
    D1, D2 = (vp - vm) / (2 * d), (vpp - vmm) / (4 * d)
    fd_error = abs(D2 - D1) + 1e-13 / d
    assert abs(D1) <= fd_error, (D1, D2)
    assert v0 >= vp and v0 >= vm and v0 >= vpp and v0 >= vmm
    # and the derivative is resolved: it is clearly non-zero a little away from h*
    assert abs((vpp - v0) / (2 * d)) > 10 * fd_error


def test_optimum_agrees_with_fine_scan(opt):
    """The NLP's h* against the maximum of a 1-D scan (parabola through the best three points), to 0.01 mm."""
    hs = np.arange(0.0, 1.61, 0.1)
    vz, prev = [], None
    for h in hs:
        v, prev = _vz(h, prev)
        vz.append(v)
    vz = np.array(vz)
    i = int(np.argmax(vz))
    assert 0 < i < len(hs) - 1
    c = np.polyfit(hs[i - 1:i + 2], vz[i - 1:i + 2], 2)
    h_scan = -c[1] / (2 * c[0])
    assert abs(h_scan - opt.h_star_mm) <= 0.01, (h_scan, opt.h_star_mm)


@pytest.mark.parametrize("h0", [-1.0, 4.0])
def test_same_optimum_from_different_starts(opt, h0):
    r = optimize_hinge(FlyParams().with_values(hinge_height_mm=h0))
    assert r.success
    assert abs(r.h_star_mm - opt.h_star_mm) <= 1e-6


def test_min_body_oscillation_objective_and_bounds():
    r = optimize_design(objective="min_A_b")
    assert r.success and 0.3 < r.h_star_mm < 0.9
    # the oscillation is smaller there than at the climb optimum and at h = 1
    assert r.orbit.A_b_deg < _vz(1.0)[1].A_b_deg
    b = optimize_hinge(bounds={"hinge_height_mm": (1.5, 3.0)})
    assert b.success and b.h_star_mm == pytest.approx(1.5, abs=1e-6) and "bound" in b.message


def test_continuation_over_amplitude_is_smooth():
    rs = continue_optimum("stroke_amplitude_deg", [65.0, 70.0, 75.0])
    assert all(r.success for r in rs)
    h = [r.h_star_mm for r in rs]
    assert np.all(np.diff([r.mean_vz for r in rs]) > 0)
    assert max(h) - min(h) < 0.1  # h* nearly independent of the stroke amplitude


def test_cli_optimize_json():
    r = subprocess.run([sys.executable, "-m", "flycas", "optimize", "problems/optimal_hinge.toml", "--json"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for k in ("success", "h_star_mm", "mean_vz", "max_abs_multiplier", "multipliers", "solve_time_s", "params"):
        assert k in d
    assert d["success"] and -2 <= d["h_star_mm"] <= 8
    assert "dhinge_height_mm/dstroke_amplitude_deg" in d["sensitivities"]


def test_power_functions_agree_and_fixed_power_optimum():
    """The SX power (6x6 route) equals the joint power of the full system; the fixed-power NLP holds the power."""
    from flycas.model import FlyModel, ModelOptions
    from flycas.optimize import mean_power

    from .conftest import random_params, random_state

    m = FlyModel.build(ModelOptions())
    rng = np.random.default_rng(50)
    for _ in range(5):
        prm, x, t = random_params(rng), random_state(rng), rng.uniform(0, 4)
        a = float(m.power(x, t, prm.to_vector()))
        b = float(m.joint_power(x, t, prm.to_vector()))
        assert a == pytest.approx(b, rel=1e-9)
    base = solve_orbit(PeriodicProblem(), solver=Newton())
    P0 = mean_power(base)
    assert P0 > 0  # the wings do work on the air
    r = optimize_design(design=("hinge_height_mm", "stroke_amplitude_deg"), objective="max_vz_fixed_power",
                        bounds={"stroke_amplitude_deg": (40.0, 120.0)})
    assert r.success, r.message
    assert mean_power(r.orbit) == pytest.approx(P0, rel=1e-7)
    assert r.mean_vz >= base.mean_vz
