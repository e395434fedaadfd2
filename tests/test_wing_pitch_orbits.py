"""Periodic flight with the wing pitch a state (issue 29): the stiff limit (driven -> prescribed, difference ~ 1/k),
the forward/backward mirror symmetry of the rest angle, labelled pitch modes in 2-D and 3-D, energetics with springs
and dampers, sweeps, continuation, the design NLP and the C backend."""

import math

import casadi as ca

import numpy as np
import pytest

from flycas.energetics import orbit_pitch_energetics
from flycas.model import FlyModel, ModelOptions
from flycas.orbit import Condition, MultipleShooting, Newton, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.pitch_analysis import BODY_MODE, PITCH_MODE, mode_labels, mode_labels_3d, pitch_response
from flycas.states import poincare_to_full

PASSIVE = ModelOptions(n_span=16, wing_pitch="passive")
MESH = MultipleShooting(64, 8)
K6 = FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=6.0, stroke_amplitude_deg=86.0)


@pytest.fixture(scope="module")
def passive_orbit():
    """The passive-pitch fly at k = 6 uN mm/rad, rest 90 deg, stroke amplitude 86 deg (near hover)."""
    o = solve_orbit(PeriodicProblem(K6, model=PASSIVE), MESH, Newton())
    assert o.success, o.message
    return o


def test_stiff_limit_driven_tends_to_prescribed_as_one_over_k():
    """A driven wing whose spring's rest angle follows the paper's psi(t) converges to the prescribed-pitch orbit as
    k grows, the difference of the periodic states ~ 1/k: measured 21.5/k, 19.5/k, 18.9/k, 18.7/k at k = 200 ...
    1600 uN mm/rad, so the asserted local slope d log|ds0| / d log k is -1 to 0.03 and k |ds0| settles to 1 %."""
    tr = MultipleShooting(256, 8)  # the stiff spring's fast mode: RK4 at 64 x 8 misses the 1e-7 periodicity check
    ref = solve_orbit(PeriodicProblem(FlyParams(), model=ModelOptions(n_span=16)), tr, Newton())
    assert ref.success, ref.message
    driven = ModelOptions(n_span=16, wing_pitch="driven")
    ks, d, prev = (200.0, 400.0, 800.0, 1600.0), [], None
    for k in ks:
        o = solve_orbit(PeriodicProblem(FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=k), model=driven), tr,
                        Newton(), guess=prev)
        assert o.success, (k, o.message)
        d.append(np.max(np.abs(o.s0[:4] - ref.s0)))
        prev = o
    d = np.array(d)
    slopes = np.diff(np.log(d)) / np.diff(np.log(ks))
    print("stiff limit: k |ds0| =", np.array(ks) * d, "slopes", slopes)
    assert np.all(np.abs(slopes[1:] + 1.0) <= 0.06) and abs(slopes[-1] + 1.0) <= 0.03
    assert abs(ks[-1] * d[-1] / (ks[-2] * d[-2]) - 1.0) <= 0.02
    # and the multipliers tend to the prescribed orbit's
    assert np.max(np.abs(np.sort(np.abs(prev.multipliers))[-4:] - np.sort(np.abs(ref.multipliers)))) <= 20 / ks[-1]


def test_rest_angle_mirror_symmetry():
    """Rest angles psi_0 and 180 deg - psi_0 give mirror-image orbits (forward <-> backward, half a beat apart:
    phi(t + T/2) = -phi(t)): the same mean v_z and multipliers, opposite mean v_x -- an exact symmetry of the model
    that a sign error in the pitch axis, the spring or the mirror of the left wing would break."""
    from flycas.sweep import SweepSpec, run_sweep

    res = run_sweep(SweepSpec(axes=(("wing_pitch_rest_deg", (80.0, 90.0, 100.0)),), params=K6, transcription=MESH,
                              model=PASSIVE))
    assert res.n_failed == 0
    vx, vz, mu = res.data["mean_vx"], res.data["mean_vz"], res.multipliers
    assert abs(vx[0]) > 1e-3 and abs(vx[0] + vx[2]) <= 1e-10 and abs(vx[1]) <= 1e-10
    assert abs(vz[0] - vz[2]) <= 1e-10
    assert np.max(np.abs(np.sort_complex(mu[0]) - np.sort_complex(mu[2]))) <= 1e-8


def test_pitch_modes_are_labelled_and_3d_contains_the_longitudinal(passive_orbit):
    """Six longitudinal multipliers, two of them the wing-pitch pair; in 3-D thirteen: the longitudinal six, the
    neutral heading mode (1 to 1e-10), and a symmetric and an antisymmetric wing-pitch pair."""
    from flycas.stability3d import full_model_multipliers

    labels = mode_labels(passive_orbit)
    assert len(labels) == 6 and labels.count(PITCH_MODE) == 2
    r = full_model_multipliers(passive_orbit, intervals=64, steps=8)
    mu3, lab3 = r.multipliers, mode_labels_3d(r)
    assert len(mu3) == 13
    assert lab3.count("wing pitch (symmetric)") == 2 and lab3.count("wing pitch (antisymmetric)") == 2
    assert np.min(np.abs(mu3 - 1.0)) <= 1e-10
    for m in passive_orbit.multipliers:
        assert np.min(np.abs(mu3 - m)) <= 1e-7 * max(1.0, abs(m))
    sym = [m for m, lab in zip(mu3, lab3) if lab == "wing pitch (symmetric)"]
    pitch2d = [m for m, lab in zip(passive_orbit.multipliers, labels) if lab == PITCH_MODE]
    assert np.max(np.abs(np.sort_complex(sym) - np.sort_complex(pitch2d))) <= 1e-7
    assert BODY_MODE in lab3


def test_pitch_response_and_energetics_of_the_passive_orbit(passive_orbit):
    """The passive wing pitches symmetrically about its rest angle (mean 90 deg to 1e-6 deg), with advanced rotation;
    no pitch actuator, the springs' mean energy rate 0, and the pitch-axis power by origin adds up to the hinge's
    (0 in the mean without damping)."""
    r = pitch_response(passive_orbit)
    assert abs(r["psi_mean_deg"] - 90.0) <= 1e-6
    assert 20.0 < r["psi_amplitude_deg"] < 85.0 and r["rotation_lead_deg"] > 0
    assert r["psi_max_deg"] - r["psi_min_deg"] == pytest.approx(2 * r["psi_amplitude_deg"], rel=1e-12)
    assert not r["past_horizontal"] and 0 < r["psi_min_deg"] < r["psi_max_deg"] < 180
    e = passive_orbit.energetics
    scale = e["mean_positive_pitch_power_mW"]  # the pitch power's own size: the mean of an exact rate is 0 to the
    assert scale > 1e-4                         # quadrature's accuracy (measured 1e-10 of it)
    for key in ("mean_pitch_power_mW", "mean_spring_power_mW"):
        assert abs(e[key]) <= 1e-9 * scale, key
    assert e["mean_pitch_actuator_power_mW"] == 0.0 and e["mean_pitch_damping_power_mW"] == 0.0
    parts = e["mean_pitch_aero_power_mW"] + e["mean_pitch_inertial_power_mW"] + e["mean_pitch_gravity_power_mW"]
    assert abs(parts - e["mean_pitch_power_mW"]) <= 1e-12
    assert e["mean_stroke_power_mW"] == pytest.approx(e["mean_joint_power_mW"], abs=1e-9 * scale)
    assert e["max_spring_energy_uJ"] > 0
    assert orbit_pitch_energetics(passive_orbit) == pytest.approx({k: e[k] for k in orbit_pitch_energetics(
        passive_orbit)}, rel=1e-14, abs=1e-20)


def test_damped_passive_orbit_dissipates_what_the_hinge_takes():
    """With a damper, the pitch-axis power the hinge delivers is minus the damper's dissipation in the mean (the
    springs' energy is periodic): mean Q psi_dot = -mean c psi_dot^2 < 0."""
    prm = K6.with_values(wing_pitch_damping_uNmm_ms_rad=0.5)
    o = solve_orbit(PeriodicProblem(prm, model=PASSIVE), MESH, Newton())
    assert o.success, o.message
    e = o.energetics
    D = e["mean_pitch_damping_power_mW"]
    assert D > 1e-6
    # the springs' mean energy rate vanishes to the orbit's accuracy (RK4 64 x 8, periodic to ~3e-8): 4e-9 of D
    assert abs(e["mean_spring_power_mW"]) <= 1e-7 * D
    assert e["mean_pitch_power_mW"] == pytest.approx(-D, rel=1e-7)


def test_prescribed_pitch_torque_split_is_the_full_systems_couple():
    """For the prescribed joint, Q_hinge = Q_inertial + Q_aero + Q_gravity (the split) equals e_psi . tau_c with tau_c
    from the paper's full 30 x 30 system (LAPACK), for both wings, at random states."""
    from flycas.wing_pitch import pitch_axis

    from .conftest import random_params, random_state

    model = FlyModel.build(ModelOptions(n_span=8))
    rng = np.random.default_rng(21)
    for _ in range(5):
        prm, x, t = random_params(rng), random_state(rng), rng.uniform(0, 5)
        pv = prm.to_vector()
        Q = np.asarray(model.pitch_torques(x, t, pv)[0]).ravel()
        js = dict(zip(model.joint_loads.name_out(), model.joint_loads(x, t, pv)))
        phi, theta, psi = (float(v) for v in model.wing_angles(t, pv))
        for k, side in enumerate(("right", "left")):
            e = np.asarray(ca.evalf(pitch_axis(phi, theta, psi, side))).ravel()
            assert Q[k] == pytest.approx(e @ np.asarray(js[f"tau_c_{side}"]).ravel(), rel=1e-9, abs=1e-15)


def test_c_backend_matches_the_virtual_machine(passive_orbit):
    """The passive orbit from compiled C and from CasADi's virtual machine agree to round-off (the Newton tolerance)."""
    vm = solve_orbit(PeriodicProblem(K6, model=PASSIVE), MESH, Newton(), guess=passive_orbit.s0, backend="vm")
    assert vm.success and passive_orbit.backend == "c"
    assert np.max(np.abs(vm.s0 - passive_orbit.s0)) <= 1e-10
    assert np.max(np.abs(vm.multipliers - passive_orbit.multipliers)) <= 1e-9


def test_continuation_in_stiffness_lands_on_direct_solves():
    """Pseudo-arclength continuation of the passive hover in k (stroke amplitude trimmed): every point is the hover
    a direct trim at that k finds (to 1e-8 deg)."""
    from flycas.branches import ContinuationSpec, run_continuation

    spec = ContinuationSpec("wing_pitch_stiffness_uNmm_rad", 6.5, K6, free=("stroke_amplitude_deg",),
                            conditions=(Condition("mean_vz", 0.0),), max_steps=4, transcription=MESH, model=PASSIVE)
    res = run_continuation(spec)
    pts = res.to_dict()["points"]
    assert len(pts) >= 2
    last = pts[-1]
    k, amp = last["params"]["wing_pitch_stiffness_uNmm_rad"], last["params"]["stroke_amplitude_deg"]
    assert 6.0 < k <= 6.5 + 1e-12  # (user units from internal ones: 6.500000000000001 at the stop)
    direct = solve_orbit(PeriodicProblem(K6.with_values(wing_pitch_stiffness_uNmm_rad=k), ("stroke_amplitude_deg",),
                                         (Condition("mean_vz", 0.0),), PASSIVE), MESH, Newton())
    assert direct.success
    assert abs(direct.params.get("stroke_amplitude_deg") - amp) <= 1e-8


def test_min_power_hover_objective_is_the_hover_trim():
    """The design NLP 'min_power_hover' with the stroke amplitude its only design parameter has one feasible point,
    the hover trim: it finds it, and its objective value is the orbit's mean joint power."""
    from flycas.optimize import optimize_design

    opts = ModelOptions(n_span=12)
    tr = MultipleShooting(20, 8)
    r = optimize_design(FlyParams(), ("stroke_amplitude_deg",), {"stroke_amplitude_deg": (50.0, 100.0)},
                        objective="min_power_hover", transcription=tr, model=opts)
    assert r.success, r.message
    trim = solve_orbit(PeriodicProblem(FlyParams(), ("stroke_amplitude_deg",), (Condition("mean_vz", 0.0),), opts),
                       tr, Newton())
    assert abs(r.design["stroke_amplitude_deg"] - trim.params.get("stroke_amplitude_deg")) <= 1e-6
    assert r.objective_value == pytest.approx(trim.energetics["mean_joint_power_mW"], rel=1e-6)
    assert abs(r.orbit.mean_vz) <= 1e-9


def test_orbit_file_round_trip_names_the_pitch_states(passive_orbit, tmp_path):
    from flycas.orbit import PeriodicOrbit

    d = passive_orbit.to_dict()
    assert d["s0_names"][4:] == ["psi", "psi_dot"] and d["s0_units"][4:] == ["rad", "rad/ms"]
    assert d["state_names"][6:] == ["psi", "psi_dot"] and len(d["states"][0]) == 8
    assert d["model"]["wing_pitch"] == {"joint": "passive"}
    passive_orbit.save(tmp_path / "o.json")
    back = PeriodicOrbit.load(tmp_path / "o.json")
    assert back.pitch_state and back.model_options == PASSIVE
    assert np.array_equal(back.s0, passive_orbit.s0) and np.array_equal(back.multipliers, passive_orbit.multipliers)
    assert back.energetics["mean_stroke_power_mW"] == passive_orbit.energetics["mean_stroke_power_mW"]


def test_fore_aft_symmetry_with_the_pitch_state(passive_orbit):
    """The mirror half a beat later takes the pitch to pi - psi: the passive orbit with psi_0 = 90 deg is its own
    mirror image (to the orbit's accuracy; measured 4e-14), and a rest angle of 80 deg breaks the model's symmetry."""
    from flycas.symmetry import SYMMETRY_TOL, model_symmetry_deviation, orbit_symmetry

    s = orbit_symmetry(passive_orbit)
    assert s["model_symmetric"] and s["orbit_symmetric"] and s["deviation"] <= 1e-9
    assert model_symmetry_deviation(K6, PASSIVE) <= 1e-12
    assert model_symmetry_deviation(K6.with_values(wing_pitch_rest_deg=80.0), PASSIVE) > 1e3 * SYMMETRY_TOL
