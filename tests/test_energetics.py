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
    # a degree-5 polynomial with six roots, shifted by a quarter sample (roots anywhere between samples), from 12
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
