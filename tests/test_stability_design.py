"""Design for stability on the fly: the default NLPs unchanged, the closed loop as an NLP expression equal to
flycas.control's, and stability-constrained optima that are converged orbits on (or inside) their radius."""

import math

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.optimize import optimize_design, optimize_hinge
from flycas.orbit import PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.periodic import MultipleShooting

# h* of the NLPs before issue 30 (optimize_hinge at 60, 70, 80 deg; commit bcad8e9, printed with repr)
H_STAR_BEFORE = {60.0: 0.7749454632825136, 70.0: 0.815634285178291, 80.0: 0.8479138354915086}


@pytest.mark.parametrize("amplitude", sorted(H_STAR_BEFORE))
def test_default_nlps_give_the_same_h_star(amplitude):
    r = optimize_hinge(FlyParams().with_values(stroke_amplitude_deg=amplitude))
    assert r.success and r.radius is None and math.isnan(r.spectral_radius)
    assert abs(r.h_star_mm - H_STAR_BEFORE[amplitude]) <= 1e-6


def test_closed_loop_expression_is_flycas_control_on_the_orbits_own_steps():
    """A, B0, B1 of the actuated period map along the orbit's shooting intervals equal linearise_beat's with the
    same N x M RK4 steps (to round-off), and the bilinear form reproduces closed_loop_matrix exactly."""
    from flycas.control import Controller, closed_loop_matrix, linearise_beat
    from flycas.model import ModelOptions
    from flycas.periodic.multiplier_sensitivity import period_map_jacobians
    from flycas.stability_design import INPUTS, actuated_ode, actuated_vector, closed_loop_expression

    tr = MultipleShooting(10, 4)
    p = FlyParams().with_values(stroke_amplitude_deg=80, hinge_height_mm=0.8479)
    o = solve_orbit(PeriodicProblem(params=p), tr, check=False)
    for latency in (1, 2):
        c = Controller(gain_pitch=0.67, gain_pitch_rate=8.8, gain_velocity_x=-3.0, latency_beats=latency)
        lin = linearise_beat(o.s0, p, ModelOptions(), c.kinematics(ModelOptions().kinematics), 0.0, 0.0, 40, "vm")
        A, B = (np.asarray(v) for v in period_map_jacobians(actuated_ode(ModelOptions(), c), tr, INPUTS)(
            o.solution.w, actuated_vector(p, c), p.period))
        assert np.max(np.abs(A - lin.A)) <= 1e-12 * np.max(np.abs(lin.A))
        assert np.max(np.abs(B[:, 0] - lin.B0)) <= 1e-12 * np.max(np.abs(lin.B0))
        assert np.max(np.abs(B[:, 1] - lin.B1)) <= 1e-12 * np.max(np.abs(lin.B1))
        law = c.law()
        M = np.asarray(ca.evalf(closed_loop_expression(ca.DM(lin.A), ca.DM(lin.B0), ca.DM(lin.B1), ca.DM(law.K),
                                                        law, lin.period)))
        assert M.shape == (4 + 3 * latency + 1,) * 2
        assert np.max(np.abs(M - closed_loop_matrix(lin, law))) <= 1e-14 * np.max(np.abs(M))


def test_bad_input_raises_before_any_work():
    from flycas.control import Controller

    with pytest.raises(FlycasError, match="radius"):
        optimize_design(radius=-1.0)
    with pytest.raises(FlycasError, match="give no radius"):
        optimize_design(objective="min_radius", radius=1.0)
    with pytest.raises(FlycasError, match="controller gain"):
        optimize_design(design=("controller_gain_pitch",), radius=1.0)
    with pytest.raises(FlycasError, match="only changes stability"):
        optimize_design(controller=Controller())
    with pytest.raises(FlycasError, match="integer latency"):
        optimize_design(controller=Controller(latency_beats=1.5), radius=1.0)
    with pytest.raises(FlycasError, match="conditions"):
        optimize_design(conditions={"mean_vy": 0.0}, radius=1.0)


RADII = (1.2, 1.0)


@pytest.fixture(scope="module")
def front():
    """The fastest ascent at 80 deg over the hinge height with max|mu| <= rho (the default mesh: its orbits pass the
    independent periodicity check)."""
    from flycas.optimize import pareto_front

    p = FlyParams().with_values(stroke_amplitude_deg=80, hinge_height_mm=0.8479)
    return pareto_front(p, ("hinge_height_mm",), {"hinge_height_mm": (-2.0, 8.0)}, RADII)


def test_pareto_front_points_are_converged_orbits_on_or_inside_their_radius(front):
    start, points = front
    assert start.success and len(points) == len(RADII)
    for rho, r in zip(RADII, points):
        assert r.success and r.orbit.success, r.message  # IPOPT converged, the CVODES periodicity check passed
        sr = r.orbit.max_abs_multiplier  # the orbit's periodic-Schur multipliers, evaluated after the NLP
        assert sr == r.spectral_radius and sr <= rho + 1e-8
        assert r.active == (abs(sr - rho) <= 1e-8)
    # rho = 1.2 is above the unconstrained optimum's 1.139: inactive, the optimum is h*
    assert not points[0].active and abs(points[0].h_star_mm - H_STAR_BEFORE[80.0]) <= 1e-6
    assert points[1].active
    vz = [start.mean_vz] + [r.mean_vz for r in points]
    assert all(a >= b - 1e-12 for a, b in zip(vz, vz[1:]))  # the front is monotone: a margin costs speed


def test_active_optimum_lies_on_the_stability_boundary(front):
    """Orbits solved independently (Newton) a little either side of the rho = 1 optimum's hinge height straddle
    max|mu| = 1, and the climb speed rises towards the unstable side: the NLP stopped where stability ends."""
    start, points = front
    r = points[-1]
    h = r.h_star_mm
    out = []
    for dh in (-1e-5, 1e-5):
        o = solve_orbit(PeriodicProblem(params=r.orbit.params.with_values(hinge_height_mm=h + dh)), guess=r.orbit,
                        solver="newton")
        assert o.success
        out.append((o.max_abs_multiplier, o.mean_vz))
    (sr_lo, vz_lo), (sr_hi, vz_hi) = out
    assert (sr_lo - 1.0) * (sr_hi - 1.0) < 0  # the boundary is between them
    faster_side_unstable = (vz_hi > vz_lo) == (sr_hi > 1.0)
    assert faster_side_unstable


def test_closed_loop_co_design_reaches_the_unconstrained_speed_when_gains_can_stabilise():
    """At 80 deg, from h = 1.1 mm and gains (0.3, 5.0) outside the stability region (closed-loop max|mu| > 1), the
    NLP over (h, K_theta, K_omega) with closed-loop max|mu| <= 0.99 returns h* and v_z* (gains can stabilise the
    fastest ascent, whose heave multiplier 0.982 is below 0.99), and the closed loop flycas.control builds at the
    optimum -- its own beat map and matrix -- is inside 0.99."""
    from flycas.control import Controller, controlled_orbit

    p = FlyParams().with_values(stroke_amplitude_deg=80, hinge_height_mm=1.1)
    c = Controller(latency_beats=1, gain_pitch=0.3, gain_pitch_rate=5.0)
    start = controlled_orbit(solve_orbit(PeriodicProblem(params=p)), c)
    assert start.max_abs_multiplier > 1.0
    design = ("hinge_height_mm", "controller_gain_pitch", "controller_gain_pitch_rate")
    bounds = {"hinge_height_mm": (-2.0, 8.0), "controller_gain_pitch": (-2.0, 4.0),
              "controller_gain_pitch_rate": (-20.0, 40.0)}
    r = optimize_design(p, design, bounds, radius=0.99, controller=c)
    assert r.success, r.message
    assert abs(r.h_star_mm - H_STAR_BEFORE[80.0]) <= 1e-6
    co = controlled_orbit(r.orbit, r.controller)
    assert co.max_abs_multiplier == pytest.approx(r.spectral_radius, abs=1e-12) and co.max_abs_multiplier <= 0.99
    assert r.controller.gain_pitch == r.design["controller_gain_pitch"]


# --- the command line ----------------------------------------------------------------------------------------------
def _run(capsys, *args):
    from flycas import cli

    code = cli.main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_orbit_sensitivities_on_the_command_line(capsys):
    import json

    code, out, err = _run(capsys, "orbit", "ascend", "--sensitivities", "hinge_height_mm,wing_mass_mg", "--json")
    assert code == 0, err
    s = json.loads(out)["multiplier_sensitivities"]
    assert s["parameters"] == ["hinge_height_mm", "wing_mass_mg"] and len(s["dmu"]) == 4
    assert all(math.isfinite(v) for v in s["dmax_abs"])
    code, out, err = _run(capsys, "orbit", "ascend", "--sensitivities", "hinge_height_mm")
    assert code == 0 and "per mm of hinge_height_mm:  d max|mu| = " in out
    code, out, err = _run(capsys, "orbit", "ascend", "--sensitivities", "hinge_hieght_mm")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "hinge_height_mm" in err


def test_optimize_with_a_stability_margin_from_a_problem_file(capsys, tmp_path):
    import json

    code, out, err = _run(capsys, "optimize", "stable_ascent", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["success"] and d["radius"] == 1.0 and d["active"]
    assert abs(d["spectral_radius"] - 1.0) <= 1e-8 and d["max_abs_multiplier"] == d["spectral_radius"]
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "optimize"\n[optimize]\nobjective = "min_radius"\nradius = 0.9\n')
    code, out, err = _run(capsys, "optimize", str(bad))
    assert code == 2 and "give no radius" in err
    bad.write_text('kind = "optimize"\n[optimize]\ndesign = ["controller_gain_pitch"]\nradius = 0.9\n')
    code, out, err = _run(capsys, "optimize", str(bad))
    assert code == 2 and "[controller]" in err
