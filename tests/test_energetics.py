"""Power and energetics (flycas.energetics): the work-energy balance at every instant, the orbit means, the cost of
transport and the mean pitch in orbit results."""

import json
import math

import numpy as np
import pytest

from flycas.body_aero import BodyAero, Surface
from flycas.kinematics_families import FourierKinematics, paper_waveforms
from flycas.model import FlyModel, ModelOptions
from flycas.orbit import MultipleShooting, Newton, PeriodicOrbit, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.states import long_to_full, poincare_to_long

from .conftest import random_params, random_state


@pytest.mark.parametrize("case", ["paper", "fourier_body_drag"])
def test_work_energy_balance_at_every_instant(case):
    if case == "paper":
        opts, prm_of = ModelOptions(n_span=12), lambda rng: random_params(rng)
    else:
        w = paper_waveforms(FlyParams(), (3, 0, 5))
        opts = ModelOptions(n_span=12, kinematics=FourierKinematics((3, 0, 5)),
                            body=BodyAero(drag=True, surface=Surface("isotropic")))
        prm_of = lambda rng: FlyParams().with_values(  # noqa: E731
            body_drag_coefficient=rng.uniform(0, 2), surface_stokes_length_mm=rng.uniform(0, 300),
            surface_drag_area_mm2=rng.uniform(0, 5), surface_height_mm=rng.uniform(-2, 4)).with_waveforms(
            stroke=w.stroke, wing_pitch=w.wing_pitch)
    model = FlyModel.build(opts)
    rng = np.random.default_rng(6)
    for _ in range(6):
        prm, x, t = prm_of(rng), random_state(rng), rng.uniform(0, 4)
        P_joint, P_aero, P_inertial, P_gravity, P_body = (float(v) for v in model.power_split(x, t, prm.to_vector()))
        scale = abs(P_aero) + abs(P_inertial) + abs(P_gravity) + abs(P_body)
        assert P_joint == pytest.approx(P_inertial + P_gravity + P_aero + P_body, abs=1e-12 * scale)
        # the joint power of the paper's full 30x30 system (MX, LAPACK) is the same number
        assert float(model.joint_power(x, t, prm.to_vector())) == pytest.approx(P_joint, rel=1e-9, abs=1e-15)


@pytest.fixture(scope="module")
def nominal():
    """The periodic orbit at the paper's 70 deg amplitude: slowly descending (no trim)."""
    o = solve_orbit(PeriodicProblem(model=ModelOptions(n_span=12)), MultipleShooting(16, 8), Newton(), backend="vm")
    assert o.success, o.message
    return o


def test_orbit_energetics(nominal):
    e = nominal.energetics
    prm = nominal.params
    weight = prm.total_mass * prm.aerodynamics.gravity
    # mean kinetic-energy rate vanishes on a periodic orbit; the joints pay aerodynamics and climbing
    assert abs(e["mean_inertial_power_mW"]) <= 1e-7 * e["mean_aero_power_mW"]
    assert e["mean_joint_power_mW"] == pytest.approx(e["mean_aero_power_mW"] + weight * nominal.mean_vz,
                                                     rel=1e-7)
    assert e["climb_power_mW"] == pytest.approx(weight * nominal.mean_vz, rel=1e-14)
    assert e["mean_positive_joint_power_mW"] >= e["mean_joint_power_mW"] > 0
    assert e["mean_positive_inertial_power_mW"] > 0
    U = math.hypot(nominal.mean_vx, nominal.mean_vz)
    assert e["cost_of_transport"] == pytest.approx(e["mean_joint_power_mW"] / (weight * U), rel=1e-14)
    assert e["mass_specific_power_W_kg"] == pytest.approx(1e3 * e["mean_joint_power_mW"] / prm.total_mass)
    assert abs(e["energy_balance_residual_mW"]) <= 1e-12
    # the mean pitch is the period mean of theta_b
    tau, S, w = nominal.solution.quadrature_samples()
    assert nominal.mean_pitch_deg == pytest.approx(math.degrees(float(w @ S[:, 2])), abs=1e-12)


def test_energetics_in_json_and_round_trip(nominal, tmp_path):
    d = json.loads(json.dumps(nominal.to_dict(), allow_nan=False))
    assert set(d["energetics"]) >= {"mean_aero_power_mW", "mean_inertial_power_mW", "cost_of_transport",
                                    "mean_joint_power_mW"}
    assert "mean_pitch_deg" in d and d["plausibility"] == []
    path = tmp_path / "o.json"
    nominal.save(path)
    back = PeriodicOrbit.load(path)
    assert back.energetics == nominal.energetics and back.mean_pitch_deg == nominal.mean_pitch_deg


def test_cli_prints_power_and_pitch(tmp_path, capsys):
    from flycas.cli import main

    path = tmp_path / "hover.toml"
    path.write_text('kind = "orbit"\n[trim]\nfree = ["stroke_amplitude_deg"]\nmean_vz = 0.0\n'
                    '[transcription]\nintervals = 16\nsteps = 8\n[solver]\nname = "newton"\n[model]\nn_span = 12\n')
    assert main(["orbit", str(path), "--backend", "vm", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["energetics"]["cost_of_transport"] is None  # hover: no speed, no cost of transport
    assert d["energetics"]["mean_aero_power_mW"] > 0 and abs(d["mean_pitch_deg"]) < 1e-6
    assert main(["orbit", str(path), "--backend", "vm"]) == 0
    text = capsys.readouterr().out
    assert "mean power: joints" in text and "cost of transport undefined (hover)" in text
    assert "mean body pitch" in text


# --- issue 25 item 6: the positive parts to the orbit's accuracy -----------------------------------------------
def test_mean_positive_part_of_trigonometric_polynomials_is_exact():
    """mean max(cos 2 pi tau + c, 0) = (sin t0 + c t0) / pi with t0 = acos(-c), from 8 samples (an interpolant
    that is the function itself); without a root the mean, or 0; the weighted sum of max(samples, 0) is far off."""
    from flycas.energetics import mean_positive_part

    tau = np.arange(8) / 8
    for c in (-0.7, 0.0, 0.3, 0.95):
        t0 = math.acos(-c)
        exact = (math.sin(t0) + c * t0) / math.pi
        v = np.cos(2 * np.pi * tau) + c
        assert mean_positive_part(v) == pytest.approx(exact, abs=1e-14), c
        assert abs(np.mean(np.maximum(v, 0.0)) - exact) > 1e-3
    # a degree-5 polynomial with two roots (anywhere between samples), from 12 samples
    f = lambda t: np.cos(2 * np.pi * t) + 0.3 + 0.2 * np.sin(6 * np.pi * t) - 0.05 * np.cos(10 * np.pi * t + 1)  # noqa: E731
    fine = (np.arange(2_000_000) + 0.5) / 2_000_000  # the midpoint rule on a kinked integrand: O(1e-12) here
    assert mean_positive_part(f(np.arange(12) / 12)) == pytest.approx(np.mean(np.maximum(f(fine), 0.0)), abs=1e-11)
    assert mean_positive_part(np.full(6, 0.25)) == 0.25 and mean_positive_part(np.full(6, -1.0)) == 0.0


@pytest.fixture(scope="module")
def hover_meshes():
    """The paper's hover (trimmed amplitude, 24 span points) on meshes 20 x 8, 20 x 16, 20 x 32 and the reference
    40 x 32; for each the new positive part and the old weighted sum of max(P_joint, 0) over the samples."""
    from flycas.problems import load_problem

    pp = load_problem("hover").periodic_problem()
    model = FlyModel.build(pp.model)
    o0 = solve_orbit(pp, MultipleShooting(20, 8), Newton(), backend="vm")
    rows = {}
    for N, M in ((20, 8), (20, 16), (20, 32), (40, 32)):
        o = o0 if (N, M) == (20, 8) else solve_orbit(pp, MultipleShooting(N, M), Newton(), guess=o0.s0,
                                                       backend="vm", check=False, error_estimate=False)
        assert o.success, o.message
        tau, S, w = o.solution.quadrature_samples()
        n = len(tau)
        X = np.column_stack([np.asarray(long_to_full(poincare_to_long(s))).ravel() for s in S])
        P_joint = np.asarray(model.power_split.map(n)(X, o.params.period * tau.reshape(1, -1),
                                                      np.tile(o.params.to_vector().reshape(-1, 1), (1, n)))[0])
        rows[(N, M)] = (o.energetics["mean_positive_joint_power_mW"], float(w @ np.maximum(P_joint.ravel(), 0.0)),
                        tau, w, P_joint.ravel())
    return rows


def test_mean_positive_joint_power_converges_with_the_orbit(hover_meshes):
    """The new mean converges like the RK4 orbit (order 4: halving the step divides the error by 8 or more) to
    1e-10 mW at 20 x 8; the old sum over samples was off by 8e-6 mW there and by more than 1e-7 mW on every mesh
    (kinks at the zero crossings of P: second order at best, erratic)."""
    ref_new, ref_old = hover_meshes[(40, 32)][:2]
    err_new = [abs(hover_meshes[m][0] - ref_new) for m in ((20, 8), (20, 16), (20, 32))]
    err_old = [abs(hover_meshes[m][1] - ref_new) for m in ((20, 8), (20, 16), (20, 32))]
    assert err_new[0] <= 1e-10 and err_new[0] >= 8 * err_new[1] >= 64 * err_new[2], err_new
    assert err_old[0] > 1e-6 and min(err_old) > 1e-7, err_old
    assert abs(ref_old - ref_new) > 1e-9  # even the reference mesh's sum over samples is off


def test_mean_positive_joint_power_is_the_trapezoid_rule_of_max_p_0_within_its_kink_bound(hover_meshes):
    """The reported mean positive joint power against an independent quadrature of max(P_joint, 0): the trapezoid
    rule over the 1280 uniform samples of the 40 x 32 hover orbit (P by the model's power split, not by
    flycas.energetics).  On a periodic smooth integrand the rule is spectrally accurate; each zero crossing of P at
    slope P' [mW per unit phase] costs at most |P'| h^2 / 8 (h = 1/1280: the rule against the exact integral of a hinge
    over one cell), so the two agree within the sum of those bounds, doubled for the curvature inside the crossing
    cells.  |P| or a mean of P would miss by tens of percent."""
    new, old, tau, w, P = hover_meshes[(40, 32)]
    n = len(P)
    assert np.allclose(tau, np.arange(n) / n, atol=1e-13, rtol=0) and np.allclose(w, 1.0 / n, rtol=1e-12, atol=0)
    trapezoid = float(np.mean(np.maximum(P, 0.0)))
    crossing = np.flatnonzero(np.sign(P) != np.sign(np.roll(P, -1)))
    slope = np.abs(np.roll(P, -1) - P)[crossing] * n  # |dP/dtau| across each crossing cell
    bound = 2 * float(np.sum(slope)) / (8 * n * n)
    print(f"mean max(P, 0): flycas {new:.10f} mW, trapezoid over {n} samples {trapezoid:.10f} mW, difference "
          f"{abs(new - trapezoid):.2e} <= kink bound {bound:.2e} mW ({len(crossing)} zero crossings); mean P "
          f"{float(np.mean(P)):.6f}, mean |P| {float(np.mean(np.abs(P))):.6f} mW")
    assert len(crossing) >= 2 and bound < 1e-3 * trapezoid
    assert abs(new - trapezoid) <= bound


def test_positive_part_of_a_collocation_orbit_is_resampled_uniformly(nominal):
    """Collocation's samples are Gauss points: the positive part comes from the collocation polynomials resampled at
    uniform phases, and is then as accurate as the smooth mean joint power (against a fine shooting reference);
    the weighted sum of max(P, 0) over the Gauss points was off by 2e-5 mW."""
    from flycas.energetics import orbit_energetics
    from flycas.orbit import Collocation

    pp = PeriodicProblem(model=ModelOptions(n_span=12))
    ref = solve_orbit(pp, MultipleShooting(40, 32), Newton(), guess=nominal, backend="vm", check=False,
                      error_estimate=False)
    o = solve_orbit(pp, Collocation(32, 4), Newton(), guess=nominal, backend="vm", check=False, error_estimate=False)
    assert ref.success and o.success
    key = "mean_positive_joint_power_mW"
    err_mean = abs(o.energetics["mean_joint_power_mW"] - ref.energetics["mean_joint_power_mW"])
    err_new = abs(o.energetics[key] - ref.energetics[key])
    tau, S, w = o.solution.quadrature_samples()
    err_old = abs(orbit_energetics(o.params, pp.model, tau, S, w, o.mean_vx, o.mean_vz)[key] - ref.energetics[key])
    assert err_new <= 10 * err_mean + 1e-10 and err_old > 100 * max(err_new, err_mean), (err_new, err_mean, err_old)


# --- issue 32: owner tests from the mutation scan (benchmarks/mutation_scan.py flycas/energetics.py) -----------------
# mean_positive_part at its edges: the Nyquist term, odd sample counts, one sample, non-finite samples, tangencies
def _cosine_positive_mean(c: float, b: float) -> float:
    """mean over a period of max(c + b cos x, 0), b > 0: b (sin x0 + (c / b) x0) / pi with x0 = acos(-c / b)."""
    x0 = math.acos(max(-1.0, min(1.0, -c / b)))
    return b * (math.sin(x0) + (c / b) * x0) / math.pi


def test_mean_positive_part_of_a_signal_touching_zero():
    """A smooth signal that touches zero without crossing it: if it is >= 0 the mean positive part is its mean; if
    it is <= 0 the mean positive part is 0 -- never negative.  The tangency is put on and between the bracketing
    grid points (the interpolant's sign there is round-off), for several sample counts and amplitudes."""
    from flycas.energetics import mean_positive_part

    for n in (3, 4, 6, 8, 12, 16):
        tau = np.arange(n) / n
        for j in range(0, 8 * n, 3):  # the tangency at the grid point j / (8 n) of the root bracketing, or near it
            for shift in (0.0, 3e-16, -3e-16):
                for amp in (0.37, 1.0, 5.0):
                    touch = amp * (1.0 - np.cos(2 * np.pi * (tau - j / (8 * n) - shift)))  # >= 0, mean amp
                    assert mean_positive_part(touch) == pytest.approx(amp, rel=1e-12), (n, j, shift, amp)
                    assert abs(mean_positive_part(-touch)) <= 1e-12 * amp, (n, j, shift, amp)


def test_mean_positive_part_of_a_signal_with_six_roots():
    """Three positive arcs (six roots, counted on the reference grid; the arcs pair each rising root with the next
    falling one, the last across tau = 1) of a degree-3 trigonometric polynomial, from 7, 8 and 10 samples:
    against the midpoint rule on 2e6 points (its error on the kinks ~ 6 |p'| h^2 / 8 < 1e-11)."""
    from flycas.energetics import mean_positive_part

    f = lambda t: np.cos(6 * np.pi * t + 0.4) + 0.25 + 0.3 * np.sin(2 * np.pi * t)  # noqa: E731
    fine = f((np.arange(2_000_000) + 0.5) / 2_000_000)
    assert np.count_nonzero(np.sign(fine) != np.sign(np.roll(fine, -1))) == 6
    for n in (7, 8, 10):
        assert mean_positive_part(f(np.arange(n) / n)) == pytest.approx(np.mean(np.maximum(fine, 0.0)), abs=1e-11), n


def test_mean_positive_part_keeps_the_nyquist_cosine_and_the_top_harmonic_of_odd_counts():
    """The interpolant's terms at the edge of the spectrum: for even n the Nyquist term is c_{n/2} cos(pi n tau)
    (counted once), for odd n the top harmonic (n - 1)/2 counts twice like any other; 0.3 + cos(2 pi k tau) sampled
    at the Nyquist (n = 2, 4) or the top (n = 9) frequency has the positive mean of 0.3 + cos x exactly."""
    from flycas.energetics import mean_positive_part

    exact = _cosine_positive_mean(0.3, 1.0)
    for n, k in ((2, 1), (4, 2), (9, 4), (5, 2)):
        v = 0.3 + np.cos(2 * np.pi * k * np.arange(n) / n)
        assert mean_positive_part(v) == pytest.approx(exact, abs=1e-14), (n, k)


def test_mean_positive_part_of_one_sample_and_of_non_finite_samples():
    """One sample is a constant interpolant (its positive part); no samples, or a NaN or an infinite sample, give
    NaN rather than a number."""
    from flycas.energetics import mean_positive_part

    assert mean_positive_part([0.3]) == 0.3 and mean_positive_part([-2.0]) == 0.0
    for bad in ([], [1.0, float("nan"), 2.0], [1.0, float("inf"), 2.0], [-1.0, -float("inf"), 0.5]):
        assert math.isnan(mean_positive_part(bad)), bad


# is_uniform: the periodic trapezoid rule, to round-off
def test_is_uniform_recognises_the_periodic_trapezoid_rule_to_round_off():
    """Phases k/n in order with weights 1/n (n >= 2), as written by any arithmetic (round-off accepted), are the
    trapezoid rule mean_positive_part assumes; a grid shifted, stretched, reordered, or off by 1e-10 in phase or
    relative weight (far above round-off), or unequal weights, are not."""
    from flycas.energetics import is_uniform

    assert is_uniform([0.0, 0.5], [0.5, 0.5])
    for n in (2, 7, 128):
        tau, w = np.arange(n) / n, np.full(n, 1.0 / n)
        assert is_uniform(tau, w) and is_uniform(np.linspace(0.0, 1.0, n, endpoint=False), w / w.sum())
        assert is_uniform(list(tau), list(w))
        off = np.zeros(n)
        off[-1] = 1e-10
        assert not is_uniform(tau + 0.5 / n, w) and not is_uniform(tau * (1 - 1e-3), w)
        assert not is_uniform(tau + off, w) and not is_uniform(np.roll(tau, 1), w)
        assert not is_uniform(tau, w * (1 + off)) and not is_uniform(tau, w * (1 - off))
        g = 1.0 + 0.5 * np.cos(2 * np.pi * tau + 0.3)
        assert not is_uniform(tau, g / g.sum())


# orbit_energetics: the documented keys, speed and cost of transport, body aerodynamics, the positive parts
def test_energetics_keys_are_exactly_the_documented_ones(nominal):
    """The dict has exactly the keys ENERGETICS_KEYS (plus PITCH_ENERGETICS_KEYS, pitch_energetics' values, when the
    wing pitch is a state), all floats on the (descending) nominal orbit."""
    from flycas.energetics import ENERGETICS_KEYS, PITCH_ENERGETICS_KEYS, orbit_energetics, pitch_energetics

    assert list(nominal.energetics) == list(ENERGETICS_KEYS)
    assert all(isinstance(v, float) for v in nominal.energetics.values())
    opts, prm, tau, S, w = _driven_samples()
    e = orbit_energetics(prm, opts, tau, S, w, 0.1, -0.2)
    assert list(e) == list(ENERGETICS_KEYS) + list(PITCH_ENERGETICS_KEYS)
    assert {k: e[k] for k in PITCH_ENERGETICS_KEYS} == pitch_energetics(prm, opts, tau, S, w)
    assert abs(e["energy_balance_residual_mW"]) <= 1e-12 * e["mean_positive_joint_power_mW"]


def test_speed_and_cost_of_transport_from_the_mean_velocity(nominal):
    """The mean speed is |(mean_vx, mean_vz)| (a 3-4-5 triangle: 0.05 m/s), the cost of transport mean joint power /
    (weight x speed), the climb power weight x mean_vz; below HOVER_SPEED the cost of transport is undefined."""
    from flycas.energetics import HOVER_SPEED, orbit_energetics

    prm = nominal.params
    weight = prm.total_mass * prm.aerodynamics.gravity  # mN
    tau, S, w = nominal.solution.quadrature_samples()
    e = orbit_energetics(prm, ModelOptions(n_span=12), tau, S, w, 0.03, -0.04)
    assert e["mean_speed_m_s"] == pytest.approx(0.05, rel=1e-15)
    assert e["climb_power_mW"] == pytest.approx(-0.04 * weight, rel=1e-15)
    assert e["cost_of_transport"] == pytest.approx(e["mean_joint_power_mW"] / (0.05 * weight), rel=1e-14)
    assert e["mean_joint_power_mW"] == pytest.approx(nominal.energetics["mean_joint_power_mW"], rel=1e-15)
    for vx, vz, defined in ((0.5 * HOVER_SPEED, 0.0, False), (0.0, -0.5 * HOVER_SPEED, False),
                            (2 * HOVER_SPEED, 0.0, True), (0.0, 2 * HOVER_SPEED, True)):
        cot = orbit_energetics(prm, ModelOptions(n_span=12), tau, S, w, vx, vz)["cost_of_transport"]
        assert (cot is not None) == defined, (vx, vz)


def test_body_aerodynamic_power_is_dissipated_and_closes_the_balance(nominal):
    """With body drag the body delivers power to the air (mean P_body > 0, the power split's body row at the same
    samples), and the work-energy balance still closes at every sample: the residual is round-off."""
    from flycas.body_aero import BodyAero
    from flycas.energetics import orbit_energetics

    opts = ModelOptions(n_span=12, body=BodyAero(drag=True))
    prm = nominal.params.with_values(body_drag_coefficient=1.5)
    tau, S, w = nominal.solution.quadrature_samples()
    model = FlyModel.build(opts)
    n = len(tau)
    X = np.column_stack([np.asarray(long_to_full(poincare_to_long(s))).ravel() for s in S])
    rows = np.vstack([np.asarray(r).ravel() for r in model.power_split.map(n)(
        X, prm.period * tau.reshape(1, -1), np.tile(prm.to_vector().reshape(-1, 1), (1, n)))])
    e = orbit_energetics(prm, opts, tau, S, w, nominal.mean_vx, nominal.mean_vz)
    body = float(w @ rows[4])
    assert body > 1e-8 and np.all(rows[4] >= -1e-15)
    assert e["mean_body_aero_power_mW"] == pytest.approx(body, rel=1e-12)
    assert e["mean_aero_power_mW"] == pytest.approx(float(w @ rows[1]), rel=1e-12)
    assert abs(e["energy_balance_residual_mW"]) <= 1e-12 * e["mean_positive_joint_power_mW"]


def test_positive_parts_of_samples_out_of_uniform_order(nominal):
    """Samples not at the uniform phases in order (here the uniform ones rolled by one) give the positive parts from
    ``uniform`` when it is given -- an array, or a callable called only then -- identical to the ordered samples';
    without it, the weighted sums of max(P, 0) over the samples (joint and inertial, from the power split).  The
    smooth means do not depend on the order."""
    from flycas.energetics import orbit_energetics

    opts, prm = ModelOptions(n_span=12), nominal.params
    tau, S, w = nominal.solution.quadrature_samples()
    vx, vz = nominal.mean_vx, nominal.mean_vz

    def never():
        raise AssertionError("uniform samples: `uniform` must not be called")

    ordered = orbit_energetics(prm, opts, tau, S, w, vx, vz, uniform=never)
    assert ordered == nominal.energetics
    rt, rS, rw = np.roll(tau, 1), np.roll(S, 1, axis=0), np.roll(w, 1)
    calls = []
    for uniform in (S, lambda: calls.append(1) or S):
        e = orbit_energetics(prm, opts, rt, rS, rw, vx, vz, uniform=uniform)
        assert e == pytest.approx(ordered, rel=1e-13, abs=1e-18)
    assert calls == [1]
    model = FlyModel.build(opts)
    n = len(tau)
    X = np.column_stack([np.asarray(long_to_full(poincare_to_long(s))).ravel() for s in S])
    P = np.vstack([np.asarray(r).ravel() for r in model.power_split.map(n)(
        X, prm.period * tau.reshape(1, -1), np.tile(prm.to_vector().reshape(-1, 1), (1, n)))])
    e = orbit_energetics(prm, opts, rt, rS, rw, vx, vz)
    assert e["mean_positive_joint_power_mW"] == pytest.approx(float(w @ np.maximum(P[0], 0.0)), rel=1e-13)
    assert e["mean_positive_inertial_power_mW"] == pytest.approx(float(w @ np.maximum(P[2], 0.0)), rel=1e-13)
    # the sums over the samples miss the kinks (module docstring): far from the interpolant's exact positive parts
    assert abs(e["mean_positive_joint_power_mW"] - ordered["mean_positive_joint_power_mW"]) > 1e-9
    assert abs(e["mean_positive_inertial_power_mW"] - ordered["mean_positive_inertial_power_mW"]) > 1e-9
    assert e["mean_joint_power_mW"] == pytest.approx(ordered["mean_joint_power_mW"], rel=1e-13)


def test_mean_pitch_is_the_weighted_mean_of_theta_in_degrees():
    """mean_pitch_deg: the quadrature-weighted mean of the Poincare state's third entry theta_b, in degrees."""
    from flycas.energetics import mean_pitch_deg

    S = np.array([[0.1, -0.2, 0.1, 0.7], [0.0, 0.3, 0.2, -0.9], [0.2, 0.1, 0.4, 0.5]])
    assert mean_pitch_deg(S, [0.5, 0.25, 0.25]) == pytest.approx(math.degrees(0.2), rel=1e-15)
    assert mean_pitch_deg(S.tolist(), (0.0, 0.0, 1.0)) == pytest.approx(math.degrees(0.4), rel=1e-15)


# pitch_energetics: the pitch-axis power by origin, the damper, the springs
def _driven_samples():
    """A driven, damped wing-pitch hinge (k = 6 uN mm/rad, c = 0.5 uN mm ms/rad) at 7 random Poincare states
    (v_x, v_z, theta_b, w_y, psi, psi_dot) and phases, with random weights summing to 1."""
    opts = ModelOptions(n_span=8, wing_pitch="driven")
    prm = FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=6.0, wing_pitch_damping_uNmm_ms_rad=0.5)
    rng = np.random.default_rng(3)
    n = 7
    tau = np.sort(rng.uniform(0, 1, n))
    w = rng.uniform(0.5, 1.5, n)
    S = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n),
                         rng.uniform(-0.05, 0.05, n), rng.uniform(1.0, 2.2, n), rng.uniform(-0.1, 0.1, n)])
    return opts, prm, tau, S, w / w.sum()


def test_pitch_energetics_of_a_driven_damped_hinge():
    """Each mean against the hinge's couples at the same samples (FlyModel.pitch_torques, both wings): the pitch-axis
    power sum Q psi_dot and its parts by origin, the damper's c (psi_dot - psi_ref_dot)^2 and the springs'
    d/dt k (psi - psi_ref)^2 / 2 (k, c at their literal internal values 6e-3 mg mm^2/ms^2/rad and 5e-4
    mg mm^2/ms/rad), the largest spring energy; the actuator pays P_pitch + P_spring + P_damping, the stroke
    actuators the joint power minus the pitch-axis power."""
    from flycas.energetics import pitch_energetics

    opts, prm, tau, S, w = _driven_samples()
    k, c = 6e-3, 5e-4  # 1 uN mm = 1e-9 N m = 1e-3 mg mm^2/ms^2
    model = FlyModel.build(opts)
    pv = prm.to_vector()
    rows = []
    for ti, s in zip(tau, S):
        x, t = long_to_full(poincare_to_long(s)), prm.period * ti
        Q, Qi, Qa, Qm, Qg, psi, psid, ref, refd = (np.asarray(v).ravel() for v in model.pitch_torques(x, t, pv))
        rows.append((Q @ psid, Qi @ psid, Qa @ psid, Qm @ psid, Qg @ psid, c * np.sum((psid - refd) ** 2),
                     k * np.sum((psi - ref) * (psid - refd)), 0.5 * k * np.sum((psi - ref) ** 2),
                     float(model.power_split(x, t, pv)[0])))
    pitch, inertial, aero, added, gravity, damping, spring, V, joint = np.array(rows).T
    e = pitch_energetics(prm, opts, tau, S, w)
    for key, value in (("mean_pitch_power_mW", w @ pitch), ("mean_pitch_inertial_power_mW", w @ inertial),
                       ("mean_pitch_aero_power_mW", w @ aero), ("mean_pitch_added_mass_power_mW", w @ added),
                       ("mean_pitch_gravity_power_mW", w @ gravity), ("mean_pitch_damping_power_mW", w @ damping),
                       ("mean_spring_power_mW", w @ spring), ("max_spring_energy_uJ", V.max()),
                       ("mean_positive_pitch_power_mW", w @ np.maximum(pitch, 0.0)),
                       ("mean_stroke_power_mW", w @ (joint - pitch))):
        assert e[key] == pytest.approx(float(value), rel=1e-10, abs=1e-14 * float(np.max(np.abs(joint)))), key
    assert e["mean_pitch_actuator_power_mW"] == pytest.approx(
        e["mean_pitch_power_mW"] + e["mean_spring_power_mW"] + e["mean_pitch_damping_power_mW"], rel=1e-12)
    assert min(abs(e[key]) for key in e) > 1e-8  # every entry is exercised (none vanishes here)
    assert 0 < e["mean_positive_pitch_power_mW"] < float(w @ np.abs(pitch))


def test_pitch_energetics_of_the_prescribed_joint(nominal):
    """The prescribed joint (Bergou et al.'s question on a paper orbit): the pitch actuator delivers the pitch-axis
    power itself, no spring or damper; the stroke and pitch powers add up to the mean joint power, the parts by
    origin to the pitch-axis power."""
    from flycas.energetics import orbit_pitch_energetics

    e = orbit_pitch_energetics(nominal)
    assert e["mean_pitch_actuator_power_mW"] == e["mean_pitch_power_mW"] != 0.0
    assert e["mean_spring_power_mW"] == e["mean_pitch_damping_power_mW"] == e["max_spring_energy_uJ"] == 0.0
    assert e["mean_stroke_power_mW"] + e["mean_pitch_power_mW"] == pytest.approx(
        nominal.energetics["mean_joint_power_mW"], rel=1e-12)
    parts = e["mean_pitch_inertial_power_mW"] + e["mean_pitch_aero_power_mW"] + e["mean_pitch_gravity_power_mW"]
    assert parts == pytest.approx(e["mean_pitch_power_mW"], rel=1e-12)
    assert e["mean_pitch_gravity_power_mW"] != 0.0 and e["mean_pitch_added_mass_power_mW"] != 0.0


def test_orbit_pitch_energetics_of_a_loaded_orbit_says_what_is_missing(nominal, tmp_path):
    """An orbit loaded from a file carries no solution: a FlycasError that names the function, says the solution is
    needed and why it is missing."""
    from flycas.energetics import orbit_pitch_energetics
    from flycas.errors import FlycasError

    nominal.save(tmp_path / "o.json")
    with pytest.raises(FlycasError, match=r"^orbit_pitch_energetics needs the orbit's solution") as err:
        orbit_pitch_energetics(PeriodicOrbit.load(tmp_path / "o.json"))
    assert "loaded from a file" in str(err.value)
