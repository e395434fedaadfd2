"""Periodic orbits of the model fly: periodicity, multipliers, trim, and the paper's section 3.1."""

import json
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flycas.model import FlyModel, ModelOptions
from flycas.orbit import (Collocation, Condition, Ipopt, MultipleShooting, Newton, PeriodicOrbit, PeriodicProblem,
                          body_oscillation, solve_orbit)
from flycas.phase import fly_ode
from flycas.stability3d import full_model_multipliers
from flycas.params import FlyParams
from flycas.free_flight import perturbation_experiment

HOVER = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))


@pytest.fixture(scope="module")
def hover():
    o = solve_orbit(HOVER)  # default: shooting + IPOPT, cold start
    assert o.success, o.message
    return o


@pytest.fixture(scope="module")
def nominal():
    o = solve_orbit(PeriodicProblem(), solver=Newton())
    assert o.success, o.message
    return o


def _poincare_map_scipy(s0, params, rtol=1e-11):
    """Independent one-period map by SciPy's DOP853 on the exported longitudinal right-hand side."""
    model = FlyModel.build(ModelOptions())
    pv = params.to_vector()
    f = model.rhs_long

    def rhs(t, y):
        return np.asarray(f(y, t, pv)).ravel()

    y0 = np.array([0.0, 0.0, s0[2], s0[0], s0[1], s0[3]])
    sol = solve_ivp(rhs, (0.0, params.period), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    yT = sol.y[:, -1]
    return np.array([yT[3], yT[4], yT[2], yT[5]])


def test_hover_trim_from_cold_start(hover):
    assert abs(hover.mean_vz) <= 1e-10
    amp = hover.params.get("stroke_amplitude_deg")
    assert 60 < amp < 80
    assert hover.free == ("stroke_amplitude_deg",)
    assert hover.to_dict()["params"]["stroke_amplitude_deg"] == pytest.approx(amp)


def test_orbit_is_periodic_under_independent_integration(hover):
    sT = _poincare_map_scipy(hover.s0, hover.params)
    assert np.max(np.abs(sT - hover.s0)) <= 1e-8
    assert hover.periodicity_residual <= 1e-8


def test_multipliers_match_finite_differences_of_independent_integration(nominal):
    prm = nominal.params
    s0 = nominal.s0
    M = np.zeros((4, 4))
    for j in range(4):
        h = 1e-5 * [0.1, 0.1, 0.1, 0.02][j]
        e = np.zeros(4)
        e[j] = h
        M[:, j] = (_poincare_map_scipy(s0 + e, prm, 1e-12) - _poincare_map_scipy(s0 - e, prm, 1e-12)) / (2 * h)
    mu_fd = np.linalg.eigvals(M)
    mu = nominal.multipliers
    for m in mu:
        assert np.min(np.abs(mu_fd - m)) <= 1e-6, (mu, mu_fd)


def test_liouville_identity(hover):
    """prod mu = det M = exp(int_0^T tr(df/ds) dt), the trace integrated by CVODES along the orbit."""
    ode = fly_ode(ModelOptions())
    s, t, p = ca.SX.sym("s", 4), ca.SX.sym("t"), ca.SX.sym("p", ode.n_p)
    ds = ode.f(s, t, p)
    tr = ca.trace(ca.jacobian(ds, s))
    F = ca.integrator("liou", "cvodes", {"x": s, "t": t, "p": p, "ode": ds, "quad": tr}, 0.0,
                      hover.params.period, {"abstol": 1e-14, "reltol": 1e-12})
    out = F(x0=hover.s0, p=hover.params.to_vector())
    integral = float(out["qf"])
    prod = np.prod(hover.multipliers).real
    assert prod == pytest.approx(math.exp(integral), rel=1e-8)


def test_shooting_and_collocation_agree_and_converge(nominal):
    coll = solve_orbit(PeriodicProblem(), Collocation(), Newton(), guess=nominal.s0)
    assert coll.success, coll.message
    assert np.max(np.abs(coll.multipliers - nominal.multipliers)) <= 1e-6
    ref = solve_orbit(PeriodicProblem(), MultipleShooting(40, 20), Newton(), guess=nominal.s0)
    errs_s = [np.max(np.abs(solve_orbit(PeriodicProblem(), MultipleShooting(20, m), Newton(), guess=nominal.s0,
                                        check=False).multipliers - ref.multipliers)) for m in (3, 5, 10)]
    errs_c = [np.max(np.abs(solve_orbit(PeriodicProblem(), Collocation(n, 4), Newton(), guess=nominal.s0,
                                        check=False).multipliers - ref.multipliers)) for n in (20, 40, 80)]
    assert errs_s[0] > errs_s[1] > errs_s[2]
    assert errs_c[0] > errs_c[1] > errs_c[2]


def test_ipopt_and_newton_find_the_same_orbit(nominal):
    o = solve_orbit(PeriodicProblem(), solver=Ipopt())
    assert o.success and np.max(np.abs(o.s0 - nominal.s0)) <= 1e-10


def test_schur_and_product_multipliers_agree(nominal):
    o = solve_orbit(PeriodicProblem(), solver=Newton(), guess=nominal, floquet_method="product")
    assert np.allclose(o.multipliers, nominal.multipliers, atol=1e-12)


def test_longitudinal_multipliers_are_a_subset_of_3d(nominal):
    full = full_model_multipliers(nominal)
    mu3 = full.multipliers
    assert len(mu3) == 9
    for m in nominal.multipliers:
        assert np.min(np.abs(mu3 - m)) <= 1e-6
    # the neutral heading mode: exactly one multiplier equal to 1
    assert np.sum(np.abs(mu3 - 1.0) <= 1e-9) == 1


def test_perturbation_growth_matches_multiplier(hover):
    exp = perturbation_experiment(hover, 0.1, beats=40)
    assert exp.simulation.success
    assert abs(exp.pitch_deviation_per_beat[0] - 0.1) < 1e-12
    rate = exp.fitted_rate()
    want = math.log(hover.max_abs_multiplier)
    assert abs(rate - want) <= 0.05 * abs(want), (rate, want)
    assert np.max(np.abs(exp.pitch_deviation_per_beat)) < 5  # still in the linear range


def test_section_3_1_hover_and_ascent_unstable_descent_stable(hover):
    asc = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=75.0)), solver=Newton())
    des = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=55.0)), solver=Newton())
    assert asc.success and des.success
    assert asc.mean_vz > 0 > des.mean_vz
    assert hover.max_abs_multiplier > 1 and asc.max_abs_multiplier > 1
    assert des.max_abs_multiplier < 1
    assert asc.max_abs_multiplier > hover.max_abs_multiplier  # instability grows with ascent speed


def _stroke_angle_numpy(t, prm):
    """Eq. 2.17 written out independently of flycas.kinematics: phi = phi0 + phi_m asin(K sin wt) / asin K."""
    k = prm.kinematics
    return k.stroke_mean + k.stroke_amplitude * np.arcsin(k.stroke_shape_K * np.sin(k.omega * t)) / np.arcsin(
        k.stroke_shape_K)


def test_body_oscillation_of_a_synthetic_signal():
    """A_b = 2|Theta_1| and Delta Phi = arg Theta_1 - arg Phi_1 of a signal with a known first harmonic and higher
    harmonics, exact to round-off on uniform samples.  The stroke angle (2.17) is odd in sin(wt), so its first
    harmonic is -i |Phi_1| (arg Phi_1 = -90 deg) and Delta Phi = phase of theta's first harmonic + 90 deg."""
    n = 256
    tau = np.arange(n) / n
    a1, p1 = 0.0123, math.radians(37.0)
    theta = (0.3 + a1 * np.cos(2 * np.pi * tau + p1) + 0.02 * np.cos(4 * np.pi * tau - 1.0)
             + 0.007 * np.sin(6 * np.pi * tau) + 0.001 * np.cos(10 * np.pi * tau))
    A_b, dphi = body_oscillation(tau, theta, np.full(n, 1.0 / n), FlyParams())
    assert A_b == pytest.approx(a1, rel=1e-12)
    assert dphi == pytest.approx(37.0 + 90.0, abs=1e-9)
    # the sign convention: theta lagging phi by 30 deg gives Delta Phi = -30 deg
    phi = _stroke_angle_numpy(FlyParams().period * tau, FlyParams())
    lag = np.interp((tau - 30.0 / 360.0) % 1.0, np.append(tau, 1.0), np.append(phi, phi[0]), period=1.0)
    assert body_oscillation(tau, lag, np.full(n, 1.0 / n), FlyParams())[1] == pytest.approx(-30.0, abs=0.05)


def test_body_oscillation_of_the_orbit_against_an_fft_of_an_independent_simulation(hover):
    """The orbit's A_b and Delta Phi against an FFT of theta_b(t) from a CVODES run of one period from s0 (rtol
    1e-12, 512 uniform samples; spectrally accurate) with the stroke angle from eq. 2.17 in NumPy.  Agreement is
    bounded by the transcription's state error (RK4 20 x 10: ~1e-10 rad)."""
    from flycas.free_flight import simulate
    from flycas.states import poincare_to_long

    prm = hover.params
    n = 512
    sim = simulate(prm, beats=1, x0=poincare_to_long(hover.s0), samples_per_beat=n, rtol=1e-12, atol=1e-14)
    assert sim.success
    th = sim.states[:n, 2]
    e = np.exp(-2j * np.pi * np.arange(n) / n)
    Th = np.mean(th * e)
    Ph = np.mean(_stroke_angle_numpy(sim.t[:n], prm) * e)
    A_ref = math.degrees(2 * abs(Th))
    d_ref = (math.degrees(np.angle(Th) - np.angle(Ph)) + 180) % 360 - 180
    assert hover.A_b_deg == pytest.approx(A_ref, abs=1e-7)
    assert hover.delta_phi_deg == pytest.approx(d_ref, abs=1e-6)
    assert 0.3 < hover.A_b_deg < 1.5 and 90 < hover.delta_phi_deg < 120  # the paper's regime (fig 3a-b, h = 1 mm)


def test_orbit_positions_integrate_the_velocities(nominal):
    """The reported positions x(t), z(t) against a CVODES run of one period from s0 (the trapezoid on the RK4 step
    points has error ~T h^2 max|v''| / 12 ~ 1e-6 mm with h = T/200), and z(T)/T is the mean climb speed."""
    from flycas.free_flight import simulate
    from flycas.states import poincare_to_long

    n = len(nominal.t)
    sim = simulate(nominal.params, beats=1, x0=poincare_to_long(nominal.s0), samples_per_beat=n, rtol=1e-12,
                   atol=1e-14)
    assert np.allclose(sim.t[:n], nominal.t, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(sim.states[:n, 0:2] - nominal.states[:, 0:2])) <= 1e-5
    assert sim.states[n, 1] / nominal.period == pytest.approx(nominal.mean_vz, rel=1e-7)
    assert sim.states[n, 0] / nominal.period == pytest.approx(nominal.mean_vx, abs=1e-9)


def test_mean_pitch_against_an_independent_simulation():
    """With the stroke shifted forward (phi_0 = 10 deg) the fly flies with a non-zero mean pitch; the reported mean
    against the time average of theta_b from a CVODES run of one period (400 samples, trapezoid: ~1e-7 deg)."""
    from flycas.free_flight import simulate
    from flycas.states import poincare_to_long

    o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_mean_deg=10.0)), solver=Newton())
    assert o.success, o.message
    sim = simulate(o.params, beats=1, x0=poincare_to_long(o.s0), samples_per_beat=400, rtol=1e-12, atol=1e-14)
    want = math.degrees(np.mean(sim.states[:400, 2]))
    assert abs(want) > 0.5  # a real mean pitch, not the zero of the symmetric stroke
    assert o.mean_pitch_deg == pytest.approx(want, abs=1e-6)


def test_success_requires_the_independent_periodicity_check():
    """A coarse RK4 orbit (4 x 2 steps) solves its own equations but is not an orbit of the ODE: rejected by the
    CVODES check, accepted only when the check is switched off."""
    coarse = solve_orbit(PeriodicProblem(), MultipleShooting(4, 2), Newton())
    assert coarse.success is False and "periodicity check" in coarse.message
    assert coarse.periodicity_residual > 1e-7
    unchecked = solve_orbit(PeriodicProblem(), MultipleShooting(4, 2), Newton(), check=False)
    assert unchecked.success is True


def test_orbit_json_round_trip(tmp_path, hover):
    path = tmp_path / "hover.json"
    hover.save(path)
    back = PeriodicOrbit.load(path)
    assert np.allclose(back.multipliers, hover.multipliers) and back.params == hover.params
    assert back.mean_vz == hover.mean_vz and back.free == hover.free


def test_failed_solve_is_reported_not_raised():
    o = solve_orbit(PeriodicProblem(), solver=Newton(max_iter=1), guess=[0.5, 0.5, 0.5, 0.1])
    assert o.success is False and "did not converge" in o.message


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "flycas", *args], capture_output=True, text=True, timeout=600)


def test_cli_orbit_json_keys():
    r = _cli("orbit", "problems/descend.toml", "--json", "--solver", "newton", "--full-3d")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("success", "mean_vx", "mean_vz", "multipliers", "paper_alpha", "max_abs_multiplier", "stable",
                "A_b_deg", "delta_phi_deg", "periodicity_residual", "solve_time_s", "iterations", "params"):
        assert key in d
    assert d["stable"] is True and len(d["multipliers"]) == 4 and len(d["multipliers"][0]) == 2
    assert d["params"]["stroke_amplitude_deg"] == 55.0
    assert len(d["multipliers_3d"]) == 9


@pytest.mark.parametrize("text,needle", [
    ('kind = "orbit"\n[params]\nhinge_heigth_mm = 1\n', "hinge_height_mm"),
    ('kind = "orbit"\n[trim]\nfree = ["stroke_amplitude_deg"]\n', "conditions"),
    ('kind = "orbit"\n[transcription]\nmethod = "spline"\n', "method"),
    ('kind = "orbbit"\n', "kind"),
    ('[params]\nhinge_height_mm = 1\n', "kind"),
    ('kind = "orbit"\n[solver]\ntol = "small"\n', "tol"),
    ('kind = "orbit"\n[params]\nstroke_shape_K = 2.0\n', "stroke_shape_K"),
    ('kind = "orbit"\n[transcripton]\nmethod = "shooting"\n', "transcription"),
    ('kind = "orbit"\nthis is not toml\n', "TOML"),
])
def test_cli_bad_problem_file_exit_2(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    r = _cli("orbit", str(path))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "bad.toml" in lines[0], r.stderr


def test_lateral_multiplier_confirmed_by_3d_simulation():
    """At the descending orbit the longitudinal multipliers say stable, the 3-D ones a lateral mode unstable: a
    small roll-rate perturbation integrated by CVODES in the 3-D model grows at the predicted rate per beat."""
    from flycas.model import long_to_full
    from flycas.free_flight import simulate

    o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=55.0)), solver=Newton())
    assert o.stable
    mu3 = full_model_multipliers(o).multipliers
    lead = np.max(np.abs(mu3))
    assert lead > 1.0
    s = o.s0
    x = np.asarray(long_to_full([0, 0, s[2], s[0], s[1], s[3]])).ravel()
    x[10] += 1e-6
    r = simulate(o.params, beats=40, x0=x, kind="3d", samples_per_beat=1, rtol=1e-12, atol=1e-15)
    lat = np.linalg.norm(r.states[:, [4, 10, 12]], axis=1)  # v_y, roll and yaw rates
    k = np.arange(20, 41)
    rate = math.exp(np.polyfit(k, np.log(lat[20:41]), 1)[0])
    assert rate == pytest.approx(lead, rel=0.01), (rate, lead)
