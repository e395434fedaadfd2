"""Control in 3-D (issue 31): roll and yaw actuators, the actuated 3-D beat map, the closed-loop 3-D multipliers.

The 55 deg descent at h = 1 mm is longitudinally stable but laterally unstable (a real multiplier 1.08); the tests
check the closed loop in 3-D against independent computations: the 3-D open loop (zero gains), the longitudinal
closed loop (symmetric actuators only), a nonlinear CVODES closed loop on the quaternion model (growth and decay
rates), and central differences of the nonlinear actuated beat (the actuator sensitivities).  The 3-D beat maps use
the compiled backend (one compile of the actuated 3-D model, cached by content)."""

import json
import math

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from flycas import cli
from flycas.control import (ActuatedKinematics3D, Controller, attach_controller, controlled_orbit,
                            controlled_orbit_3d, orbit_linearisation_3d, simulate_closed_loop_3d)
from flycas.control.actuators import ActuatedKinematics, input_values
from flycas.control.actuators3d import input_values_3d
from flycas.control.beat_map3d import SENSED_INDEX_3D, actuated_options_3d
from flycas.control.simulation3d import beat_integrator_3d
from flycas.errors import FlycasError
from flycas.orbit import PeriodicProblem, solve_orbit
from flycas.params import FlyParams, ParamView
from flycas.stability3d import full_model_multipliers
from flycas.states import full_to_minimal, minimal_to_full

ROLL = "stroke_amplitude_difference"


@pytest.fixture(scope="module")
def descent():
    """55 deg stroke amplitude at h = 1 mm: longitudinally stable, a lateral multiplier 1.08 (unstable in 3-D)."""
    o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=55.0)))
    assert o.success and o.stable
    return o


def _match(a, b):
    """The largest distance of an optimal one-to-one matching of two sets of multipliers."""
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


# --- the actuators ------------------------------------------------------------------------------------------------
def _angles(fam, side, inputs, t):
    """(phi, theta, psi) and their first two time derivatives at t [ms] of one wing, by AD of the family."""
    p = np.concatenate([FlyParams().to_vector(), inputs])
    ts = ca.SX.sym("t")
    ang = ca.vertcat(*fam.side_angles(ts, ParamView(ca.DM(p)), side))
    d1 = ca.jacobian(ang, ts)
    return np.asarray(ca.Function("a", [ts], [ca.horzcat(ang, d1, ca.jacobian(d1, ts))])(t))


@pytest.mark.parametrize("yaw", ["stroke_mean_difference", "wing_pitch_difference"])
def test_difference_actuators_set_right_minus_left_and_are_smooth_across_beats(yaw):
    """A quarter into the beat (stroke waveform at its maximum, 1) the right wing's stroke angle minus the left's is
    the roll command u_roll(s) (plus u_yaw(s) for the stroke-mean difference), the wing-pitch difference is u_yaw(s)
    for the wing-pitch difference, the two wings' mean is the longitudinal pitch-actuated family's; and angles,
    rates and accelerations are continuous into the next beat (commands a -> b, then b -> c)."""
    from flycas.control.actuators import actuator_signal

    fam = ActuatedKinematics3D(roll=ROLL, yaw=yaw)
    T = FlyParams().period
    a, b, c = (0.05, -0.1, 0.2), (0.1, 0.2, -0.15), (-0.05, 0.1, 0.3)
    t = T / 4
    u = [actuator_signal(0.25, x, y) for x, y in zip(a, b)]
    right, left = (_angles(fam, s, input_values_3d(a, b, 0.0), t)[:, 0] for s in ("right", "left"))
    ref = ActuatedKinematics(actuator="stroke_mean")
    p0 = np.concatenate([FlyParams().to_vector(), input_values(a[0], b[0], 0.0)])
    ts = ca.SX.sym("t")
    mean = np.asarray(ca.Function("m", [ts], [ca.vertcat(*ref.angles(ts, ParamView(ca.DM(p0))))])(t)).ravel()
    stroke_diff = u[1] + (u[2] if yaw == "stroke_mean_difference" else 0.0)
    pitch_diff = u[2] if yaw == "wing_pitch_difference" else 0.0
    assert abs((right[0] - left[0]) - stroke_diff) <= 1e-12 and abs(u[1]) > 0.05
    assert abs((right[2] - left[2]) - pitch_diff) <= 1e-12
    assert np.max(np.abs(0.5 * (right + left) - mean)) <= 1e-12
    for side in ("right", "left"):
        end = _angles(fam, side, input_values_3d(a, b, 0.0), T)
        start = _angles(fam, side, input_values_3d(b, c, 0.0), 0.0)
        assert np.max(np.abs(end - start)) < 1e-11 and np.max(np.abs(end[:, 1])) > 0.1


def test_3d_actuated_model_with_symmetric_commands_is_the_longitudinal_actuated_model(descent):
    """Zero roll and yaw commands: the 3-D actuated model is the 3-D graph of the longitudinal actuated model (the
    same right-hand side to round-off on any state), and symmetric states stay symmetric."""
    from flycas.model import FlyModel

    opts = descent.model_options
    m3 = FlyModel.build(actuated_options_3d(opts, ActuatedKinematics3D()))
    m1 = FlyModel.build(dict_replace(opts, ActuatedKinematics(actuator="stroke_mean")))
    pv = descent.params.to_vector()
    x = minimal_to_full(np.array([0.1, -0.05, -0.3, 0.2, 0.1, 0.4, 0.01, -0.02, 0.03]))
    for t in (0.4, 2.9):
        p3 = np.concatenate([pv, input_values_3d((0.1, 0, 0), (-0.2, 0, 0), 0.3)])
        p1 = np.concatenate([pv, input_values(0.1, -0.2, 0.3)])
        assert np.max(np.abs(np.asarray(m3.rhs(x, t, p3)) - np.asarray(m1.rhs(x, t, p1)))) <= 1e-13
        xs = minimal_to_full(np.array([0.1, 0, -0.3, 0, 0.1, 0, 0, -0.02, 0]))
        d = np.asarray(m3.rhs(xs, t, p3)).ravel()
        assert np.max(np.abs(d[[4, 10, 12]])) <= 1e-14  # v_y, p, r stay zero
        p3r = np.concatenate([pv, input_values_3d((0, 0.1, 0), (0, 0.2, 0), 0.3)])
        assert np.max(np.abs(np.asarray(m3.rhs(xs, t, p3r)).ravel()[[4, 10, 12]])) > 1e-4  # a roll command rolls


def dict_replace(opts, kin):
    import dataclasses

    return dataclasses.replace(opts, kinematics=kin)


# --- the closed loop against independent computations ---------------------------------------------------------------
@pytest.mark.parametrize("latency", [0, 1, 1.5])
def test_zero_gains_give_the_open_loop_3d_multipliers_plus_zeros(descent, latency):
    c = Controller(latency_beats=latency, roll_actuator=ROLL, yaw_actuator="wing_pitch_difference")
    co = controlled_orbit_3d(descent, c)
    law = c.law_3d()
    n_zero = len(law.sensed) * law.delay + len(law.channels)
    mu3 = full_model_multipliers(descent).multipliers
    nonzero = co.multipliers[np.abs(co.multipliers) > 1e-12]
    assert len(co.multipliers) == 8 + n_zero and len(nonzero) == 8
    assert co.heading_multiplier is not None
    err = _match(np.append(nonzero, co.heading_multiplier), mu3)
    print(f"L = {latency}: closed loop with zero gains vs the 3-D multipliers: {err:.1e}; {n_zero} zeros up to "
          f"{np.max(np.abs(co.multipliers[8:])):.1e}; heading {co.heading_multiplier:.15f}")
    assert err <= 1e-9
    assert np.max(np.abs(co.multipliers[8:])) < 1e-12
    assert abs(co.heading_multiplier - 1.0) <= 1e-12
    assert co.stable is False and co.max_abs_multiplier == pytest.approx(co.open_loop_max_abs_multiplier_3d, abs=1e-9)


@pytest.mark.parametrize("latency, roll_yaw", [(1, True), (1.5, True), (2, False)])
def test_symmetric_actuation_reproduces_the_longitudinal_closed_loop(descent, latency, roll_yaw):
    """Pitch feedback only (roll and yaw actuators present with zero gains, or absent): the longitudinal modes of
    the closed loop in 3-D are today's longitudinal closed loop's multipliers, the lateral ones the open loop's."""
    gains = dict(gain_pitch=0.35, gain_pitch_rate=10.0, gain_pitch_integral=0.002, gain_velocity_x=-5.0)
    c = Controller(latency_beats=latency, **gains)
    c3 = c if not roll_yaw else Controller(latency_beats=latency, roll_actuator=ROLL,
                                           yaw_actuator="stroke_mean_difference", **gains)
    long = controlled_orbit(descent, c)
    co = attach_controller(descent, c3, full_3d=True)
    mine = [m for m, lab in zip(co.multipliers, co.modes) if lab == "longitudinal"]
    theirs = long.multipliers[np.abs(long.multipliers) > 1e-6]  # the defective zeros (1e-8) are not compared
    err = _match(mine, theirs)
    lateral = [m for m, lab in zip(co.multipliers, co.modes) if lab == "lateral"]
    open_lateral = [m for m in full_model_multipliers(descent).multipliers
                    if np.min(np.abs(descent.multipliers - m)) > 1e-9 and abs(m - 1) > 1e-9]
    print(f"L = {latency}: longitudinal modes of the 3-D closed loop vs the longitudinal closed loop: {err:.1e} "
          f"({len(mine)} modes); lateral vs open loop {_match(lateral, open_lateral):.1e}")
    assert len(mine) == len(theirs) and err <= 1e-9
    assert len(lateral) == 4 and _match(lateral, open_lateral) <= 1e-9


def test_euler_rates_are_the_quaternion_kinematics():
    """phi', theta', psi' of :func:`flycas.states.euler_rates` against the attitude kinematics the 3-D model integrates,
    q' = q (x) (0, w) / 2 (body rates w, body -> lab quaternion): for constant w the exact solution is
    q(t) = q(0) (x) (cos(|w| t / 2), sin(|w| t / 2) w / |w|), and the central difference of the Tait-Bryan angles of
    q(+-h) (:func:`flycas.states.full_to_minimal`) is the angles' rate to h^2 |d3 angle / dt3| / 6 + eps / h ~ 1e-10
    (h = 1e-5, rates and angles O(1)); tolerance 1e-8.  Attitudes away from the symmetric plane (|phi|, |theta|,
    |psi| of 0.2 .. 0.9 rad), where every term of the rates matters (on symmetric flight phi = r = 0 and tan(theta) is
    small, so the 3-D multipliers hardly see a wrong sign of the (q sin phi + r cos phi) tan(theta) term)."""
    from flycas.states import euler_rates, full_to_minimal, minimal_to_full

    def hamilton(a, b):
        return np.concatenate([[a[0] * b[0] - a[1:] @ b[1:]], a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])])

    rng = np.random.default_rng(7)
    h, worst = 1e-5, 0.0
    for _ in range(20):
        angles = rng.uniform(0.2, 0.9, 3) * rng.choice([-1.0, 1.0], 3)
        w = rng.uniform(-1.0, 1.0, 3)
        x = minimal_to_full(np.concatenate([[0.3, -0.1, 0.2], angles, w]))
        ang = []
        for t in (h, -h):
            n = np.linalg.norm(w)
            xt = x.copy()
            xt[6:10] = hamilton(x[6:10], np.concatenate([[np.cos(n * t / 2)], np.sin(n * t / 2) * w / n]))
            ang.append(full_to_minimal(xt)[3:6])
        fd = (ang[0] - ang[1]) / (2 * h)
        mine = np.asarray(euler_rates(angles[0], angles[1], w)).ravel()
        worst = max(worst, float(np.max(np.abs(fd - mine))))
    print(f"Euler-angle rates vs the quaternion kinematics (20 attitudes): {worst:.1e}")
    assert worst <= 1e-8


@pytest.mark.parametrize("gains, stable", [((1.0, 10.0, 0.02), True), ((0.3, 2.0, 0.0), False)])
def test_closed_loop_3d_rate_matches_the_nonlinear_simulation(descent, gains, stable):
    """A 0.01 deg roll in the nonlinear closed loop (CVODES on the quaternion model, beat by beat) grows or decays at
    ln max |mu| of the lateral modes per beat: fitted (Prony, the lateral channels v_y, phi_b, omega_x, omega_z) over
    beats 3..30, within 1 % (the stable set with a roll integral large enough to matter: T K_I = 0.08 deg/deg, and
    the law without the integral's current term T K_I y_k decays 15 % faster)."""
    c = Controller(latency_beats=1, roll_actuator=ROLL, gain_roll=gains[0], gain_roll_rate=gains[1],
                   gain_roll_integral=gains[2])
    co = controlled_orbit_3d(descent, c)
    assert co.stable == stable and co.open_loop_stable_3d is False
    lateral = np.array([m for m, lab in zip(co.multipliers, co.modes) if lab == "lateral"])
    sim = simulate_closed_loop_3d(descent, c, beats=30, roll_deg=0.01, samples_per_beat=1)
    assert sim.success
    rate = sim.fitted_rate(3, None, int(np.sum(np.abs(lateral) > 0.05)))
    exact = math.log(np.max(np.abs(lateral)))
    print(f"K = {gains}: ln max|mu| (lateral) = {exact:+.6f}, fitted over beats 3..30: {rate:+.6f}, relative "
          f"difference {abs(rate - exact) / abs(exact):.2e}")
    assert abs(rate - exact) <= 0.01 * abs(exact)


@pytest.mark.parametrize("yaw, channel, latency", [("wing_pitch_difference", 1, 1),
                                                    ("wing_pitch_difference", 2, 1.25),
                                                    ("stroke_mean_difference", 2, 0)])
def test_3d_actuator_sensitivities_match_central_differences_of_the_nonlinear_beat(descent, yaw, channel,
                                                                                    latency):
    """The roll (channel 1) and yaw (channel 2) columns of B0, B1 (and, at a fractional latency, of the sensed
    quantities' G0, G1) against central differences of one beat integrated by CVODES (rtol 1e-12) on the nonlinear
    quaternion model, in the minimal coordinates; the linearisation at 400 RK4 steps per beat."""
    c = Controller(latency_beats=latency, roll_actuator=ROLL, yaw_actuator=yaw)
    law = c.law_3d()
    lin = orbit_linearisation_3d(descent, c, steps=400)
    opts = actuated_options_3d(descent.model_options, c.kinematics_3d(descent.model_options.kinematics))
    grid = tuple(sorted({1.0} | ({law.sensing_offset} if law.sensing_offset > 0 else set())))
    F = beat_integrator_3d(opts, grid, 1e-12, 1e-14, "c")
    pv, T = descent.params.to_vector(), descent.params.period
    x0 = minimal_to_full(lin.z_section)

    def beat(u_prev, u_cur):
        p = np.concatenate([pv, input_values_3d(u_prev, u_cur, law.actuation_phase), [law.actuation_phase * T]])
        out = np.asarray(F(x0=x0, p=p)["xf"]).T
        return full_to_minimal(out[-1]), full_to_minimal(out[0])[list(SENSED_INDEX_3D)]

    h = 1e-4
    e = np.zeros(3)
    e[channel] = h
    (e0p, m0p), (e0m, m0m) = beat(e, np.zeros(3)), beat(-e, np.zeros(3))
    (e1p, m1p), (e1m, m1m) = beat(np.zeros(3), e), beat(np.zeros(3), -e)
    checks = [((e0p - e0m) / (2 * h), lin.B0[:, channel], "B0"), ((e1p - e1m) / (2 * h), lin.B1[:, channel], "B1")]
    if law.sensing_offset > 0:
        checks += [((m0p - m0m) / (2 * h), lin.G0[:, channel], "G0"), ((m1p - m1m) / (2 * h), lin.G1[:, channel], "G1")]
    for fd, exact, name in checks:
        rel = np.max(np.abs(fd - exact)) / np.max(np.abs(exact))
        print(f"{('pitch', 'roll', 'yaw')[channel]} ({yaw if channel == 2 else ROLL}), L = {latency}: {name} "
              f"relative error {rel:.2e}")
        assert np.max(np.abs(exact)) > 1e-4
        assert rel <= 1e-6


def test_yaw_angle_feedback_holds_the_heading(descent):
    """Yaw-rate feedback leaves the heading neutral (reported apart); yaw-angle feedback moves it inside the unit
    circle, and then it is one of the multipliers, labelled."""
    c = Controller(latency_beats=1, roll_actuator=ROLL, yaw_actuator="wing_pitch_difference", gain_roll=1.0,
                   gain_roll_rate=10.0, gain_yaw_rate=5.0)
    free = controlled_orbit_3d(descent, c)
    assert abs(free.heading_multiplier - 1.0) <= 1e-12 and "heading" not in free.modes
    held = controlled_orbit_3d(descent, c.with_values(controller_gain_yaw=0.5))
    assert held.heading_multiplier is None and held.modes.count("heading") == 1
    h = held.multipliers[held.modes.index("heading")]
    print(f"heading multiplier with yaw-angle feedback: {h:.6f}")
    assert abs(h - 1.0) > 1e-6
    assert len(held.multipliers) == len(free.multipliers) + 1


# --- interfaces -------------------------------------------------------------------------------------------------------
def test_shipped_descent_problem_is_stable_in_3d(capsys):
    """`flycas orbit controlled_descent_3d`: open-loop unstable in 3-D, stable with the shipped roll gains at L = 1."""
    code = cli.main(["orbit", "controlled_descent_3d", "--full-3d", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    assert d["controller"]["controller_latency_beats"] == 1.0 and d["controller"]["roll_actuator"] == ROLL
    assert d["open_loop_stable_3d"] is False and d["stable_3d"] is True and d["stable"] is True
    assert d["heading_multiplier"] == [pytest.approx(1.0, abs=1e-12), pytest.approx(0.0, abs=1e-12)]
    assert d["multipliers_3d_modes"].count("heading") == 1
    print(f"controlled descent in 3-D: max |mu| {d['max_abs_multiplier_3d']:.5f} (open loop "
          f"{d['open_loop_max_abs_multiplier_3d']:.5f})")
    cli.main(["orbit", "controlled_descent_3d"])
    text = capsys.readouterr().out
    assert "in 3-D with the controller" in text and "-> stable in 3-D with the controller" in text
    assert "(neutral, reported apart)" in text


def test_longitudinal_controller_with_full_3d_gives_the_closed_loop_3d_verdict(capsys):
    code = cli.main(["orbit", "controlled_hover", "--full-3d", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["closed_loop"] == "3d"
    assert d["stable"] is False and d["stable_3d"] is False  # pitch control leaves the lateral modes open
    lateral = [m for m, lab in zip(d["multipliers_3d"], d["multipliers_3d_modes"]) if lab == "lateral"]
    assert max(math.hypot(*m) for m in lateral) > 1.0


def test_roll_gains_need_a_roll_actuator_and_names_are_checked(tmp_path, capsys):
    from flycas.control.beat_map3d import SENSED_NAMES_3D
    from flycas.states import MINIMAL_3D_NAMES

    assert tuple(MINIMAL_3D_NAMES[i] for i in SENSED_INDEX_3D) == SENSED_NAMES_3D
    law = Controller(roll_actuator=ROLL, gain_roll=2.0, gain_roll_rate=30.0, gain_roll_integral=0.1,
                     gain_pitch=0.5).law_3d()
    roll, phi, p = law.channels.index(1), law.sensed.index(3), law.sensed.index(4)
    assert (law.K[roll, phi], law.K[roll, p], law.K_I[roll, phi], law.K[0, 0]) == (2.0, 30.0, 0.1, 0.5)
    assert np.count_nonzero(law.K) == 3 and np.count_nonzero(law.K_I) == 1
    with pytest.raises(FlycasError, match="roll_actuator"):
        Controller(gain_roll=1.0)
    code = cli.main(["orbit", "descend", "--set", "controller_gain_roll=1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "roll_actuator = 'stroke_amplitude_difference'" in err[0]
    path = tmp_path / "bad.toml"
    path.write_text('kind = "orbit"\n[controller]\nroll_actuator = "stroke_amplitude_diference"\n')
    code = cli.main(["orbit", str(path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "stroke_amplitude_difference" in err[0]


def test_roll_gain_by_latency_sweep_reports_the_closed_loop_in_3d(descent, tmp_path):
    """A (roll gain x latency) sweep: every point is the closed loop in 3-D (max |mu| without the heading), equal to
    the direct computation."""
    from flycas.sweep import SweepSpec, run_sweep

    c = Controller(roll_actuator=ROLL, gain_roll_rate=10.0)
    spec = SweepSpec(axes=(("controller_latency_beats", (0.0, 1.0)), ("controller_gain_roll", (0.0, 1.0, 2.0))),
                     params=descent.params, controller=c, locate_boundary=True)
    res = run_sweep(spec, out=tmp_path / "roll.nc", workers=1, progress=False)
    rho = np.asarray(res.data["max_abs_multiplier"])
    for i, L in enumerate((0.0, 1.0)):
        for j, k in enumerate((0.0, 1.0, 2.0)):
            want = controlled_orbit_3d(descent, c.with_values(controller_latency_beats=L, controller_gain_roll=k))
            assert rho[i, j] == pytest.approx(want.max_abs_multiplier, abs=1e-9)
    assert rho[1, 0] > 1.0 > rho[1, 1]
    with pytest.raises(FlycasError, match="roll_actuator"):
        SweepSpec(axes=(("controller_gain_roll", (0.0, 1.0)),), controller=Controller())


@pytest.mark.parametrize("three_d", [False, True], ids=["longitudinal", "3-D"])
@pytest.mark.parametrize("name,value", [("actuation_phase", 1.0), ("sensing_offset", -0.1)])
def test_beat_phases_outside_a_beat_are_refused_before_any_work(three_d, name, value):
    """Both actuated beat maps check their phases (one function, checked_beat): a fraction of a beat in [0, 1)."""
    from flycas.control.beat_map import linearise_beat
    from flycas.control.beat_map3d import linearise_beat_3d
    from flycas.model import ModelOptions
    from flycas.params import FlyParams

    phases = {"actuation_phase": 0.0, "sensing_offset": 0.0, name: value}
    with pytest.raises(FlycasError, match=rf"{name} = {value!r}: expected a fraction of a beat in \[0, 1\)"):
        if three_d:
            linearise_beat_3d(np.zeros(4), FlyParams(), ModelOptions(), ActuatedKinematics3D(), backend="vm",
                              **phases)
        else:
            linearise_beat(np.zeros(4), FlyParams(), ModelOptions(), ActuatedKinematics(), backend="vm", **phases)
