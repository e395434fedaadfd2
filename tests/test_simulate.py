"""Forward simulation, the tethered fly, and the longitudinal model as a restriction of the 3-D model."""

import json
import subprocess
import sys

import numpy as np
import pytest

from flycas.model import full_to_long, long_to_full
from flycas.params import FlyParams
from flycas.free_flight import simulate, tethered_force

from .conftest import random_params


def test_tethered_force_is_vertical_and_near_weight():
    res = tethered_force(FlyParams())
    F = res.mean_force
    assert abs(F[0]) <= 1e-9 * np.linalg.norm(F) and abs(F[1]) <= 1e-9 * np.linalg.norm(F)
    ratio = res.mean_force_over_weight[2]
    assert 0.5 <= ratio <= 2.0, ratio  # the model fly roughly supports its weight at 70 deg
    # the weight of the whole fly, body and both wings (section 2.3: 1.1 mg + 2 x 3.6e-3 mg, g = 9.81 m/s^2), mN
    assert res.weight == pytest.approx((1.1 + 2 * 3.6e-3) * 9.81e-3, rel=1e-12)
    # more stroke amplitude, more lift
    assert tethered_force(FlyParams().with_values(stroke_amplitude_deg=90)).mean_force_over_weight[2] > ratio


def test_tethered_average_is_converged_in_time():
    a = tethered_force(FlyParams(), n_time=1000).mean_force[2]
    b = tethered_force(FlyParams(), n_time=4000).mean_force[2]
    assert abs(a - b) <= 1e-6 * abs(b)


def test_longitudinal_rhs_is_the_3d_rhs_on_symmetric_states(model):
    rng = np.random.default_rng(20)
    for _ in range(10):
        prm = random_params(rng).with_values(deviation_amplitude_deg=0.0)
        y = rng.normal(size=6) * [1, 1, 0.5, 0.3, 0.3, 0.03]
        t = rng.uniform(0, 4)
        dy = model.eval_rhs_long(y, t, prm)
        x = np.asarray(long_to_full(y)).ravel()
        dx = model.eval_rhs(x, t, prm)
        # d/dt of the lab velocity from the 3-D model: R (v' + w x v)
        th = y[2]
        R = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
        a_lab = R @ (dx[3:6] + np.cross(x[10:13], x[3:6]))
        assert np.allclose(dy[3:5], a_lab[[0, 2]], rtol=1e-13, atol=1e-16)
        assert dy[5] == pytest.approx(dx[11], rel=1e-13, abs=1e-16)
        assert np.allclose(dy[0:3], [y[3], y[4], y[5]])
        assert np.allclose(full_to_long(x), y)


def test_longitudinal_and_3d_trajectories_agree():
    y0 = np.array([0.0, 0.0, 0.1, 0.05, -0.02, 0.01])
    kw = dict(beats=5, samples_per_beat=10, rtol=1e-12, atol=1e-14)
    a = simulate(FlyParams(), x0=y0, kind="longitudinal", **kw)
    b = simulate(FlyParams(), x0=np.asarray(long_to_full(y0)).ravel(), kind="3d", **kw)
    assert a.success and b.success
    diff = np.max(np.abs(a.states - b.longitudinal_states))
    assert diff <= 1e-9, diff


def test_free_flight_from_rest_20_beats():
    res = simulate(FlyParams(), beats=20)
    assert res.success
    vz = res.mean_vz_per_beat
    assert vz.shape == (20,) and np.all(np.isfinite(vz))
    assert res.mean_vx_per_beat.shape == (20,)
    loads = res.body_loads()
    assert loads["F_aero"].shape == (len(res.t), 3)
    # at rest at t = 0 the lab-frame velocity is zero and the pitch is zero
    assert np.allclose(res.lab_velocity[0], 0) and res.pitch_deg[0] == 0


def test_failed_integration_is_a_result_not_an_exception():
    # a step budget far too small for the tolerance makes CVODES give up
    res = simulate(FlyParams(), beats=3, samples_per_beat=2, max_steps=3)
    assert res.success is False
    assert "integration failed" in res.message
    assert res.states.shape == (1, 6)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "flycas", *args], capture_output=True, text=True, timeout=300)


def test_cli_simulate_json():
    r = _cli("simulate", "--beats", "3", "--json", "--set", "hinge_height_mm=2")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["success"] is True and len(d["mean_vz_per_beat"]) == 3 and len(d["mean_vx_per_beat"]) == 3
    assert d["params"]["hinge_height_mm"] == 2.0


def test_cli_tethered_json():
    r = _cli("simulate", "--tethered", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert len(d["mean_force_over_weight"]) == 3
    assert d["mean_force_over_weight"][2] == pytest.approx(tethered_force().mean_force_over_weight[2], rel=1e-12)


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--set", "hinge_heigth_mm=2"], "hinge_height_mm"),
    (["simulate", "--set", "stroke_shape_K=1.5"], "stroke_shape_K"),
    (["simulate", "--set", "wing_mass_mg=abc"], "wing_mass_mg"),
    (["simulate", "--set", "wing_mass_mg"], "wing_mass_mg"),
    (["simulate", "--beats", "0"], "--beats"),
    (["simulate", "--beats", "x"], "--beats"),
    (["simulate", "--set", "deviation_harmonic_N=3"], "deviation_harmonic_N"),
    (["simulate", "--set", "frequency_hz=nan"], "frequency_hz"),
])
def test_cli_bad_input_exit_2_one_line(args, needle):
    r = _cli(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


def test_tethered_force_against_an_independent_blade_element_sum():
    """The mean aerodynamic force on the tethered fly equals the mean of the quasi-steady blade-element forces
    computed by the independent NumPy model (flycas.baselines.fly_numpy, 150 span points) at the same 100 times:
    the added-mass force is minus the rate of change of the fluid impulse, periodic, so its mean vanishes.
    Tolerance: the span-quadrature error of flycas at 64 points over a wing beat (6e-8 relative, measured; the
    reference's own at 150 points is below 3e-8)."""
    from flycas.baselines import fly_numpy as ref
    from flycas.model import ModelOptions

    prm = FlyParams()
    n = 100
    res = tethered_force(prm, n_time=n, options=ModelOptions(n_span=64))
    pd = prm.to_dict()
    sx, sy = pd["wing_com_span_mm"], pd["wing_com_chord_mm"]
    total = np.zeros(3)
    for t in np.arange(n) * prm.period / n:
        for side in ("right", "left"):
            s_hat, c_hat, _, om_r, _ = ref.wing_frame_body(t, pd, side)
            v_w = np.cross(om_r, sx * s_hat + sy * c_hat)  # the hinge is fixed: the COM moves with the wing
            total += ref.blade_element_loads(v_w, om_r, s_hat, c_hat, pd, n_span=150)[0]
    want = total / n
    assert np.linalg.norm(res.mean_force - want) <= 1e-6 * np.linalg.norm(want), (res.mean_force, want)


def test_per_beat_mean_speeds_and_pitch_of_a_simulation():
    """mean_vz_per_beat (from the positions) against the time average of the sampled v_z (trapezoid, error
    ~ (T/n)^2 |v''| / 12 with n = 80 samples per beat), and the reported pitch against the state."""
    res = simulate(FlyParams(), beats=3, samples_per_beat=80)
    assert res.success
    k = res.samples_per_beat
    for b in range(3):
        seg = res.states[b * k:(b + 1) * k + 1]
        v_mean = np.trapezoid(seg[:, 4], dx=1.0 / k)
        assert res.mean_vz_per_beat[b] == pytest.approx(v_mean, abs=2e-5)
        assert res.mean_vx_per_beat[b] == pytest.approx(np.trapezoid(seg[:, 3], dx=1.0 / k), abs=2e-5)
    assert res.to_dict()["final_pitch_deg"] == pytest.approx(np.degrees(res.states[-1, 2]), rel=1e-12)
    pitched = simulate(FlyParams(), beats=1, kind="3d", x0=np.asarray(long_to_full([0, 0, 0.3, 0, 0, 0])).ravel())
    assert pitched.pitch_deg[0] == pytest.approx(np.degrees(0.3), rel=1e-12)
