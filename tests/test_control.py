"""Controlled flight (issue 15): actuators, the closed-loop map and its multipliers, against independent checks.

The orbits are solved with the default (compiled) backend; the actuated beat maps use the CasADi virtual machine
(backend 'vm'), whose compile time is nil, except where a shipped problem file is run as the CLI runs it."""

import io
import json
import math
import pathlib
import re
from contextlib import redirect_stdout

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from flycas.control import (Controller, closed_loop_matrix, closed_loop_multipliers, controlled_orbit,
                            orbit_linearisation, simulate_closed_loop)
from flycas.control import actuators
from flycas.control.actuators import ACTUATORS, ActuatedKinematics, input_values
from flycas.control.beat_map import actuated_options
from flycas.control.simulation import beat_integrator
from flycas.errors import FlycasError
from flycas.orbit import PeriodicProblem, solve_orbit
from flycas.params import FlyParams, ParamView
from flycas.states import long_to_poincare, poincare_to_long
from tests.independent.delay_line import DelayLineLoop

ROOT = pathlib.Path(__file__).resolve().parents[1]
VM = "vm"


@pytest.fixture(scope="module")
def ascent():
    """80 deg stroke amplitude near the hinge height of fastest ascent: open-loop unstable (max |mu| 1.14)."""
    o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=80, hinge_height_mm=0.8479)))
    assert o.success and o.max_abs_multiplier > 1.1
    return o


# --- actuators: smooth within the beat ----------------------------------------------------------------------------
def _angle_derivatives(actuator, inputs, t):
    """(phi, theta, psi) and their first two time derivatives at time t [ms], by AD of the actuated family."""
    fam = ActuatedKinematics(actuator=actuator)
    p = np.concatenate([FlyParams().to_vector(), inputs])
    ts = ca.SX.sym("t")
    ang = ca.vertcat(*fam.angles(ts, ParamView(ca.DM(p))))
    d1 = ca.jacobian(ang, ts)
    d2 = ca.jacobian(d1, ts)
    return np.asarray(ca.Function("a", [ts], [ca.horzcat(ang, d1, d2)])(t))


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_wing_angles_and_two_derivatives_are_continuous_across_beats(actuator, monkeypatch):
    """Beat k ends with the command going a -> b, beat k + 1 starts with b -> c: the three wing angles, their rates and
    accelerations agree at the boundary.  The same check fails for a linear ramp instead of the smooth step (and for
    the pause, whose time warp b vanishes to second order at the beat's ends whatever the ramp, for a warp that does
    not give the paused time back within the beat)."""
    T = FlyParams().period
    a, b, c = (0.05, -0.08, 0.06) if actuator == "pause" else (0.1, -0.2, 0.15)
    end = _angle_derivatives(actuator, input_values(a, b, 0.0), T)
    start = _angle_derivatives(actuator, input_values(b, c, 0.0), 0.0)
    # the wing motion is T-periodic: compare beat k's end at t = T with beat k + 1's start at t = 0
    assert np.max(np.abs(end - start)) < 1e-11
    assert np.max(np.abs(end[:, 1])) > 0.1  # the wing moves (the comparison is not of zeros)
    monkeypatch.setattr(actuators, "smooth_step", lambda s: s)
    if actuator == "pause":
        monkeypatch.setattr(actuators, "pause_profile", lambda xi, xi_p, w: xi / (2 * math.pi))
    end = _angle_derivatives(actuator, input_values(a, b, 0.0), T)
    start = _angle_derivatives(actuator, input_values(b, c, 0.0), 0.0)
    assert np.max(np.abs(end - start)) > 1e-3


def test_actuated_model_at_rest_is_the_base_model(ascent):
    from flycas.model import FlyModel

    base = FlyModel.build(ascent.model_options)
    y = np.array([0.1, -0.2, 0.3, 0.05, -0.02, 0.01])
    for act in ACTUATORS:
        m = FlyModel.build(actuated_options(ascent.model_options, ActuatedKinematics(actuator=act)))
        p = np.concatenate([ascent.params.to_vector(), input_values(0.0, 0.0, 0.3)])
        for t in (0.3, 1.7):
            assert np.array_equal(np.asarray(base.rhs_long(y, t, ascent.params.to_vector())),
                                  np.asarray(m.rhs_long(y, t, p)))


# --- the linearisation ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("latency", [0, 1, 2, 3, 1.5])
def test_zero_gains_give_the_open_loop_multipliers_plus_zeros(ascent, latency):
    c = Controller(latency_beats=latency)
    co = controlled_orbit(ascent, c, backend=VM)
    law = c.law()
    n_zero = 3 * law.delay + 1
    assert len(co.multipliers) == 4 + n_zero
    mu = co.multipliers
    print(f"L = {latency}: max |closed - open| = {np.max(np.abs(mu[:4] - ascent.multipliers)):.2e}, "
          f"{n_zero} zeros up to {np.max(np.abs(mu[4:])):.1e}")
    assert np.all(np.abs(mu[4:]) < 1e-12)
    assert np.max(np.abs(mu[:4] - ascent.multipliers)) <= 1e-9
    assert np.array_equal(co.open_loop_multipliers, ascent.multipliers)


@pytest.mark.parametrize("actuator, latency", [("stroke_mean", 1), ("pause", 1), ("wing_pitch_mean", 1.25),
                                               ("stroke_amplitude", 0)])
def test_actuator_sensitivities_match_central_differences_of_the_nonlinear_beat(ascent, actuator, latency):
    """B0, B1 (and, for a fractional latency, the sensed state's H-free parts G0, G1) against central differences
    of one beat integrated by CVODES (rtol 1e-12) on the nonlinear actuated model.  The linearisation is the exact
    derivative of the RK4 beat map; at 400 steps per beat the RK4 map's own truncation error is far below the
    tolerance (at the default mesh's 20 x 8 = 160 steps the pause's C^3 bump alone leaves 1.2e-5)."""
    c = Controller(actuator=actuator, latency_beats=latency)
    law = c.law()
    lin = orbit_linearisation(ascent, c, steps=400, backend=VM)
    opts = actuated_options(ascent.model_options, c.kinematics(ascent.model_options.kinematics))
    grid = tuple(sorted({1.0} | ({law.sensing_offset} if law.sensing_offset > 0 else set())))
    F = beat_integrator(opts, grid, 1e-12, 1e-14, VM)
    pv, T = ascent.params.to_vector(), ascent.params.period
    y0 = poincare_to_long(lin.s_section)

    def beat(u_prev, u_cur):
        p = np.concatenate([pv, input_values(u_prev, u_cur, law.actuation_phase, law.pause_phase,
                                             law.pause_half_width), [law.actuation_phase * T]])
        out = np.asarray(F(x0=y0, p=p)["xf"]).T
        return long_to_poincare(out[-1]), long_to_poincare(out[0])

    h = 1e-3 if actuator == "pause" else 1e-4
    (e0p, m0p), (e0m, m0m) = beat(h, 0.0), beat(-h, 0.0)
    (e1p, m1p), (e1m, m1m) = beat(0.0, h), beat(0.0, -h)
    checks = [((e0p - e0m) / (2 * h), lin.B0), ((e1p - e1m) / (2 * h), lin.B1)]
    if law.sensing_offset > 0:
        checks += [((m0p - m0m) / (2 * h), lin.G0), ((m1p - m1m) / (2 * h), lin.G1)]
    for (fd, exact), name in zip(checks, ("B0", "B1", "G0", "G1")):
        print(f"{actuator}, L = {latency}: {name} relative error {np.max(np.abs(fd - exact)) / np.max(np.abs(exact)):.2e}")
        assert np.max(np.abs(exact)) > 1e-4
        assert np.max(np.abs(fd - exact)) <= 1e-6 * np.max(np.abs(exact))


# --- closed-loop multipliers against the nonlinear closed loop ------------------------------------------------------
@pytest.mark.parametrize("gains, stable", [((0.41, 19.5), True), ((0.2, 5.0), False)])
def test_closed_loop_rate_matches_the_nonlinear_simulation(ascent, gains, stable):
    """A 0.01 deg pitch perturbation in the nonlinear closed loop (CVODES, beat by beat) grows or decays at
    ln max |mu| per beat: fitted (Prony, all four state channels) over beats 3..30, within 1 %."""
    c = Controller(latency_beats=1, gain_pitch=gains[0], gain_pitch_rate=gains[1])
    co = controlled_orbit(ascent, c, backend=VM)
    assert co.stable == stable and ascent.max_abs_multiplier > 1
    sim = simulate_closed_loop(ascent, c, beats=30, pitch_deg=0.01, samples_per_beat=1, backend=VM)
    assert sim.success
    order = int(np.sum(np.abs(co.multipliers) > 0.05))
    rate = sim.fitted_rate(3, None, order)
    exact = math.log(co.max_abs_multiplier)
    print(f"K = {gains}: ln max|mu| = {exact:+.6f}, fitted over beats 3..30: {rate:+.6f}, relative difference "
          f"{abs(rate - exact) / abs(exact):.2e}")
    assert abs(rate - exact) <= 0.01 * abs(exact)


# --- two implementations of the delay: measurement delay line vs explicit output delay states -------------------------
def _match(a, b):
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


@pytest.mark.parametrize("latency", [0, 2])
def test_latency_L_equals_a_latency_0_controller_behind_L_delay_states(ascent, latency):
    gains = dict(gain_pitch=0.35, gain_pitch_rate=10.0, gain_pitch_integral=0.002, gain_velocity_x=-5.0)
    c = Controller(latency_beats=latency, **gains)
    mu, _ = closed_loop_multipliers(orbit_linearisation(ascent, c, backend=VM), c.law())
    loop = DelayLineLoop(ascent, latency=latency, **gains)
    nu = np.linalg.eigvals(loop.jacobian())
    big_mu, big_nu = mu[np.abs(mu) > 1e-6], nu[np.abs(nu) > 1e-6]
    assert len(big_mu) == len(big_nu) == 4 + 1 + latency + 1  # the fly, the integral, the queue, u_{k-1}
    print(f"L = {latency}: nonzero multipliers, delay line vs explicit delay states (central differences): "
          f"{_match(big_mu, big_nu):.2e}")
    assert _match(big_mu, big_nu) <= 1e-7
    # and the nonlinear trajectories after a 0.5 deg perturbation, beat by beat
    sim = simulate_closed_loop(ascent, c, beats=8, pitch_deg=0.5, samples_per_beat=1, backend=VM)
    z = loop.start(math.radians(0.5))
    pitch = [z[2]]
    for _ in range(8):
        z = loop.step(z)
        pitch.append(z[2])
    print(f"L = {latency}: nonlinear pitch per beat, the two implementations: "
          f"{np.max(np.abs(sim.section[:, 2] - np.array(pitch))):.2e} rad")
    assert np.max(np.abs(sim.section[:, 2] - np.array(pitch))) <= 1e-9
    assert np.max(np.abs(np.diff(pitch))) > 1e-4  # the pitch does move


def test_fractional_latency_equals_the_delay_line_written_out_in_phase_0_beats(ascent):
    """L = 1.25 with every gain nonzero: flycas's closed loop (beats from the actuation phase 0.25, sensing 0.75 into
    them, the previous and current commands' effect on the sensed state G0, G1) against the delay line written
    out in beats from the Poincare section, where a beat holds the end of one command's ramp and the start of the
    next (tests/independent/delay_line.py).  The two maps are conjugate: their nonzero multipliers agree.  The
    tolerance is the integer-latency test's: central differences of CVODES at rtol 1e-12 against the exact derivative
    of flycas's RK4 beat map; the split beat's two integrations double the integration noise, so the differences
    take steps 1e-4 (scaled), where noise and truncation are both near 1e-8 (the mismatch does not change from 160 to
    640 RK4 steps per beat: it is not flycas's truncation)."""
    gains = dict(gain_pitch=0.35, gain_pitch_rate=10.0, gain_pitch_integral=0.002, gain_velocity_x=-5.0)
    c = Controller(latency_beats=1.25, **gains)
    law = c.law()
    assert (law.delay, law.sensing_offset, law.actuation_phase) == (2, 0.75, 0.25)
    mu, _ = closed_loop_multipliers(orbit_linearisation(ascent, c, backend=VM), law)
    nu = np.linalg.eigvals(DelayLineLoop(ascent, latency=1.25, **gains).jacobian(1e-4, 1e-4))
    big_mu, big_nu = mu[np.abs(mu) > 1e-6], nu[np.abs(nu) > 1e-6]
    assert len(big_mu) == len(big_nu) == 4 + 1 + 3  # the fly, the integral, c_(m-1), c_(m-2), c_(m-3)
    print(f"L = 1.25: nonzero multipliers, flycas vs the phase-0 delay line: {_match(big_mu, big_nu):.2e} "
          f"(max |mu| {np.max(np.abs(big_mu)):.4f}, open loop {ascent.max_abs_multiplier:.4f})")
    assert abs(np.max(np.abs(big_mu)) - ascent.max_abs_multiplier) > 1e-2  # the gains do act
    assert _match(big_mu, big_nu) <= 1e-7


def test_pause_in_closed_loop_is_the_delay_line_with_a_pause(ascent):
    """The pause actuator in the nonlinear closed loop (never simulated otherwise): simulate_closed_loop with a pause at
    the back reversal (270 deg, half-width 40 deg: not the defaults) against the delay line's beat by beat, whose gains
    are converted from ms/deg by 180/pi here.  Both integrate at rtol 1e-12: the trajectories then agree to 2e-10 rad
    (at flycas's default rtol 1e-11 to 2e-9: the difference is the integrators' tolerance)."""
    gains = dict(gain_pitch=0.02, gain_pitch_rate=0.5, gain_pitch_integral=1e-4, gain_velocity_x=-0.2)
    shape = dict(pause_phase_deg=270.0, pause_width_deg=40.0)
    c = Controller(actuator="pause", latency_beats=1, **gains, **shape)
    loop = DelayLineLoop(ascent, latency=1, actuator="pause", **gains, **shape)
    sim = simulate_closed_loop(ascent, c, beats=6, pitch_deg=0.5, samples_per_beat=1, rtol=1e-12, atol=1e-14,
                               backend=VM)
    assert sim.success
    z = loop.start(math.radians(0.5))
    pitch, commands = [z[2]], []
    for _ in range(6):
        z = loop.step(z)
        pitch.append(z[2])
        commands.append(z[-1])
    print(f"pause, L = 1: nonlinear pitch per beat, flycas vs the delay line: "
          f"{np.max(np.abs(sim.section[:, 2] - np.array(pitch))):.2e} rad; commands up to "
          f"{np.max(np.abs(commands)):.3g} ms, differing by {np.max(np.abs(sim.commands - commands)):.2e} ms")
    assert np.max(np.abs(commands)) > 1e-3  # the pause does act
    assert np.max(np.abs(sim.commands - np.array(commands))) <= 1e-7 * np.max(np.abs(commands))
    assert np.max(np.abs(sim.section[:, 2] - np.array(pitch))) <= 1e-9


def _eigenvalue_conditions(M):
    """Eigenvalues of M and their condition numbers kappa_i = |x_i| |y_i| / |y_i^H x_i| (right x_i, left y_i)."""
    import scipy.linalg

    w, vl, vr = scipy.linalg.eig(M, left=True, right=True)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    with np.errstate(divide="ignore"):
        return w, np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / den


def test_latency_L_matrix_equals_latency_0_matrix_with_explicit_delay_states(ascent):
    """The same identity in linear algebra: the latency-3 closed-loop matrix M3 against the latency-0 law's command
    row fed through a shift register of three states, written out here (D).

    M3 acts on (s, y_{k-1}, y_{k-2}, y_{k-3}, u_{k-1}) with the sensed vectors y = H s (3 entries each), D on
    (s, c_{k-1}, c_{k-2}, c_{k-3}, u_{k-1}) with the scalar commands c = K y; Q = diag(I, K, K, K, 1) maps the first
    onto the second, and the identity is Q M3 = D Q exactly (so D's 8 eigenvalues are eigenvalues of M3 and the 6
    others are zeros: the shift register of the 2 x 3 sensed entries K does not see).

    Tolerances from the arithmetic: (1) the products of Q M3 - D Q entrywise within 2 gamma_n (|Q| |M3| + |D| |Q|),
    gamma_n = n eps / (1 - n eps) (Higham, Accuracy and Stability, Lemma 3.5 / eq. 3.13); (2) each of D's eigenvalues
    within n eps (kappa_M3 |M3|_2 + kappa_D |D|_2) of its partner in M3 (LAPACK's QR algorithm is backward stable,
    |E| <= p(n) eps |M|, and first-order perturbation moves a simple eigenvalue by kappa |E|): M3 is badly scaled for
    its smallest eigenvalue (-0.0124: its eigenvector grows like lambda^-i along the delay line, kappa ~ 3e5), which a
    fixed 1e-12 did not account for; (3) M3's zero eigenvalue is defective (Jordan blocks up to 3, the delay line), so
    its 6 computed copies lie within (n eps |M3|_2)^(1/6) of 0 (a perturbation E moves an eigenvalue of a size-m
    Jordan block by O(|E|^(1/m)), m <= 6 here).
    """
    c0 = Controller(gain_pitch=0.3, gain_pitch_rate=9.0, latency_beats=0)
    c3 = c0.with_values(controller_latency_beats=3)
    lin = orbit_linearisation(ascent, c0, backend=VM)
    M0 = closed_loop_matrix(lin, c0.law())          # state (s, u_{k-1}); row 4 is the latency-0 command c_k
    r = M0[4, :4]                                   # c_k = r s_k
    n = 4 + 3 + 1                                   # (s, c_{k-1}, c_{k-2}, c_{k-3}, u_{k-1})
    D = np.zeros((n, n))
    D[:4, :4] = lin.A
    D[:4, 7] = lin.B0
    D[:4, 6] = lin.B1                               # u_k = c_{k-3}
    D[4, :4] = r                                    # push c_k
    D[5, 4] = D[6, 5] = 1.0
    D[7, 6] = 1.0                                   # u_k becomes u_{k-1}
    M3 = closed_loop_matrix(lin, c3.law())
    N = M3.shape[0]
    assert N == 4 + 3 * 3 + 1
    K = np.asarray(c3.law().K, dtype=float)
    Q = np.zeros((n, N))
    Q[:4, :4] = np.eye(4)
    for i in range(3):
        Q[4 + i, 4 + 3 * i:7 + 3 * i] = K
    Q[7, N - 1] = 1.0
    eps = np.finfo(float).eps
    gamma = N * eps / (1 - N * eps)
    gap = np.abs(Q @ M3 - D @ Q)
    bound = 2 * gamma * (np.abs(Q) @ np.abs(M3) + np.abs(D) @ np.abs(Q))
    print(f"Q M3 - D Q: max {gap.max():.1e}, max ratio to the round-off bound "
          f"{np.max(gap[bound > 0] / bound[bound > 0]):.2f}; exact zero where the bound is 0: {np.all(gap[bound == 0] == 0)}")
    assert np.all(gap <= bound)
    mu3, k3 = _eigenvalue_conditions(M3)
    nu, kd = _eigenvalue_conditions(D)
    cost = np.abs(nu[:, None] - mu3[None, :])
    i, j = linear_sum_assignment(cost)              # each of D's eigenvalues to one of M3's
    tol = N * eps * (kd[i] * np.linalg.norm(D, 2) + k3[j] * np.linalg.norm(M3, 2))
    for a, b, e, t in zip(nu[i], mu3[j], cost[i, j], tol):
        print(f"  {a:.12f} vs {b:.12f}: {e:.1e} (bound {t:.1e})")
    assert np.all(cost[i, j] <= tol)
    rest = np.delete(mu3, j)
    zero_radius = (N * eps * np.linalg.norm(M3, 2)) ** (1 / len(rest))
    print(f"M3's other {len(rest)} eigenvalues: max |mu| {np.abs(rest).max():.1e} (bound {zero_radius:.1e})")
    assert len(rest) == 6 and np.all(np.abs(rest) <= zero_radius)


# --- interfaces -------------------------------------------------------------------------------------------------------
def test_controlled_ascent_problem_is_open_loop_unstable_and_closed_loop_stable():
    from flycas.cli import main
    from flycas.optimize import optimize_hinge
    from flycas.problems import load_problem

    prob = load_problem(ROOT / "problems" / "controlled_ascent.toml")
    assert prob.params.get("stroke_amplitude_deg") == 80.0
    h_star = optimize_hinge(FlyParams().with_values(stroke_amplitude_deg=80)).h_star_mm
    assert abs(prob.params.get("hinge_height_mm") - h_star) < 1e-4
    assert prob.controller.actuator == "stroke_mean" and prob.controller.latency_beats == 1.0
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["orbit", str(ROOT / "problems" / "controlled_ascent.toml"), "--json"])
    d = json.loads(buf.getvalue())
    print(f"flycas orbit problems/controlled_ascent.toml --json: open_loop_max_abs_multiplier "
          f"{d['open_loop_max_abs_multiplier']:.6f}, max_abs_multiplier {d['max_abs_multiplier']:.6f}, stable "
          f"{d['stable']}; h* = {h_star:.6f} mm")
    assert code == 0 and d["success"]
    assert d["open_loop_max_abs_multiplier"] > 1 and not d["open_loop_stable"]
    assert d["max_abs_multiplier"] < 1 and d["stable"]
    assert len(d["open_loop_multipliers"]) == 4 and len(d["multipliers"]) == 8
    assert max(math.hypot(*m) for m in d["multipliers"]) == pytest.approx(d["max_abs_multiplier"], rel=1e-12)
    assert d["controller"]["controller_gain_pitch"] == 0.67


def test_controller_section_is_validated():
    from flycas.problems import parse_problem

    base = {"kind": "orbit", "controller": {"actuator": "stroke_mean", "controller_gain_pitch": 0.5}}
    assert parse_problem(base).controller.gain_pitch == 0.5
    with pytest.raises(FlycasError, match="did you mean 'controller_gain_pitch_rate'"):
        parse_problem({"kind": "orbit", "controller": {"controller_gain_pich_rate": 1.0}})
    with pytest.raises(FlycasError, match="actuator"):
        parse_problem({"kind": "orbit", "controller": {"actuator": "stroke_men"}})
    with pytest.raises(FlycasError, match="controller_latency_beats"):
        parse_problem({"kind": "orbit", "controller": {"controller_latency_beats": -1.0}})
    with pytest.raises(FlycasError, match="acts through the stability constraint"):  # issue 30: needs a radius
        parse_problem({"kind": "optimize", "controller": {}})
    p = parse_problem({"kind": "orbit"}).with_overrides({"controller_gain_pitch_rate": 3.0, "hinge_height_mm": 2.0})
    assert p.controller.gain_pitch_rate == 3.0 and p.params.get("hinge_height_mm") == 2.0


def test_gain_by_latency_sweep_reports_the_closed_loop(ascent, tmp_path):
    """`flycas sweep` over controller_latency_beats x controller_gain_pitch_rate: one problem file; every point's
    max |mu| is the closed loop's, and the located boundaries have max |mu| = 1."""
    from flycas.cli import main
    from flycas.sweep import load

    toml = tmp_path / "map.toml"
    toml.write_text("""kind = "sweep"
[params]
stroke_amplitude_deg = 80.0
hinge_height_mm = 0.8479
[controller]
actuator = "stroke_mean"
controller_gain_pitch = 0.5
controller_gain_pitch_rate = 9.0
[[sweep.axis]]
name = "controller_latency_beats"
values = [0.0, 2.0]
[[sweep.axis]]
name = "controller_gain_pitch_rate"
values = [2.0, 9.0, 16.0]
""")
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["sweep", str(toml), "--out", str(tmp_path / "map.nc"), "--quiet", "--json"])
    summary = json.loads(buf.getvalue())
    assert code == 0 and summary["failed"] == 0
    ds = load(tmp_path / "map.nc")
    c = Controller(gain_pitch=0.5, gain_pitch_rate=9.0)
    for i, L in enumerate((0.0, 2.0)):
        for j, kw in enumerate((2.0, 9.0, 16.0)):
            direct = controlled_orbit(ascent, c.with_values(controller_latency_beats=L, controller_gain_pitch_rate=kw))
            got = float(ds["max_abs_multiplier"].sel(controller_latency_beats=L, controller_gain_pitch_rate=kw))
            assert got == pytest.approx(direct.max_abs_multiplier, abs=1e-9)
    rho = ds["max_abs_multiplier"].values
    assert rho[0, 0] > 1 > rho[0, 1]
    crossings = summary["boundary_crossings"]
    assert len(crossings) >= 1
    for cr in crossings:  # located boundaries have max |mu| = 1
        assert abs(cr["max_abs_multiplier"] - 1) < 1e-6
    print("sweep crossings:", [(cr["outer"], round(cr["value"], 4)) for cr in crossings])


def test_pause_at_opposite_reversals_pitches_the_body_opposite_ways(ascent):
    """The stroke is symmetric under half a beat with the body pitch oscillation reversed, so pauses half a beat
    apart change the pitch by opposite amounts (to the transcription's accuracy)."""
    from flycas.control.pause import pause_phase_response

    r = pause_phase_response(ascent, [90.0, 270.0], backend=VM)
    a, b = r.dtheta_deg_per_ms
    assert abs(a) > 0.1 and abs(a + b) < 1e-6 * abs(a)


# --- design: the largest stabilising latency and the optimal gains --------------------------------------------------
PD = ("controller_gain_pitch", "controller_gain_pitch_rate")
COARSE = (np.linspace(-1, 4, 6), np.linspace(-10, 60, 8))


def test_largest_stabilising_latency_is_where_the_last_stabilising_gains_vanish(ascent):
    """The bisected latency L*: its gains stabilise (closed-loop multipliers recomputed from scratch), and 0.05 beats
    later no gain of a fine grid around them does -- a grid search independent of the optimiser the bisection used."""
    from flycas.control.design import largest_stabilising_latency, stability_map

    lim = largest_stabilising_latency(ascent, Controller(), PD, COARSE, [3.0, 4.0], tolerance=0.05, backend=VM)
    print(f"L* = {lim.latency_beats:.4f} beats = {lim.latency_ms:.3f} ms at K = {lim.gains_below}")
    assert 3.0 <= lim.latency_beats < 4.0 and lim.rho_below < 1.0 < lim.rho_above
    k_th, k_om = lim.gains_below
    below = controlled_orbit(ascent, Controller(latency_beats=lim.latency_beats, gain_pitch=k_th, gain_pitch_rate=k_om),
                             backend=VM)
    assert below.stable
    rho = stability_map(ascent, Controller(latency_beats=lim.latency_beats + 0.05), PD[0],
                        np.linspace(k_th - 0.3, k_th + 0.3, 31), PD[1], np.linspace(k_om - 5, k_om + 5, 31), backend=VM)
    assert rho.min() > 1.0


def test_optimal_gains_are_not_beaten_by_a_fine_grid_and_respect_bounds(ascent):
    """optimise_gains (grid + Nelder-Mead) on the controlled modes' radius at L = 1: no point of a 41 x 41 grid
    around the optimum is lower; with bounds the optimum stays inside them; bounds of the wrong shape are an error."""
    from flycas.control.design import optimise_gains, stability_map

    c = Controller(latency_beats=1)
    opt = optimise_gains(ascent, c, PD, COARSE, objective="controlled", check_points=0, backend=VM)
    k_th, k_om = opt.gains
    rho = stability_map(ascent, c, PD[0], np.linspace(k_th - 0.1, k_th + 0.1, 41), PD[1],
                        np.linspace(k_om - 2, k_om + 2, 41), objective="controlled", backend=VM)
    print(f"optimum {opt.gains}: {opt.rho:.6f}; fine grid min {rho.min():.6f}")
    assert opt.rho < 1.0 and rho.min() >= opt.rho - 1e-7
    box = [(0.0, k_th - 0.1), (0.0, 30.0)]  # excludes the unbounded optimum
    b = optimise_gains(ascent, c, PD, (np.linspace(0, k_th - 0.1, 4), np.linspace(0, 30, 4)), objective="controlled",
                       check_points=20, bounds=box, backend=VM)
    assert all(lo <= g <= hi for g, (lo, hi) in zip(b.gains, box))
    assert b.rho > opt.rho and b.gains[0] == pytest.approx(k_th - 0.1, abs=1e-4)  # on the bound nearest the optimum
    with pytest.raises(FlycasError, match="bounds"):
        optimise_gains(ascent, c, PD, COARSE, bounds=[(0.0, 1.0)], backend=VM)


# --- the controller: its law in internal units, its timing and its parameters (no orbit) -----------------------------
ROLL_ACT, YAW_ACT = "stroke_amplitude_difference", "stroke_mean_difference"


def _command_user_units(gains, deviations_user, integral_user):
    """The module docstring's PID law written out in user units: sum of gain x deviation [A, deg or ms]."""
    return sum(g * e for g, e in zip(gains, deviations_user)) + gains[-1] * integral_user


@pytest.mark.parametrize("actuator", ["stroke_mean", "pause"])
def test_law_in_internal_units_gives_the_command_of_the_user_unit_law(actuator):
    """u = K eps + K_I T sum eps in internal units (rad, rad/ms, m/s; actuator rad or ms) is the user-unit law's
    command (deg, deg/ms, m/s; actuator deg or ms) converted by math.radians: the unit conversion, checked independently
    of the code's pi/180 factors, to round-off."""
    c = Controller(actuator=actuator, gain_pitch=0.7, gain_pitch_rate=-13.0, gain_velocity_x=2.5,
                   gain_pitch_integral=0.03)
    eps_deg, eps_deg_ms, eps_v, integral_deg_ms = 2.0, 0.3, -0.08, 5.0
    u_user = _command_user_units((0.7, -13.0, 2.5, 0.03), (eps_deg, eps_deg_ms, eps_v), integral_deg_ms)
    law = c.law()
    u = (np.dot(law.K, [math.radians(eps_deg), math.radians(eps_deg_ms), eps_v])
         + law.K_I * math.radians(integral_deg_ms))
    expected = u_user if actuator == "pause" else math.radians(u_user)
    assert u == pytest.approx(expected, rel=1e-14)
    assert law.has_integrator and not Controller(actuator=actuator, gain_pitch=0.7).law().has_integrator


@pytest.mark.parametrize("latency, sensing_deg, expected", [
    (0.0, 0.0, (0, 0.0, 0.0)),
    (0.0, 90.0, (0, 0.0, 0.25)),       # no latency: the beats start where the controller senses
    (2.0, 180.0, (2, 0.0, 0.5)),
    (1.25, 0.0, (2, 0.75, 0.25)),      # fractional: sensed 0.75 into beat j, acting on beat j + 2
    (0.5, 270.0, (1, 0.5, 0.25)),      # frac(0.75 + 0.5) = 0.25
    (1 + 1e-13, 90.0, (1, 0.0, 0.25)),  # within 1e-12 of an integer: that integer, exactly
    (2 - 1e-13, 180.0, (2, 0.0, 0.5)),
    (0.21, 284.4, (1, 0.79, 0.0)),     # 0.79 + 0.21 = 1 exactly, 1 - 1.1e-16 in floating point: phase 0
])
def test_timing_is_ceil_of_the_latency_and_the_fractional_phases_of_the_docstring(latency, sensing_deg, expected):
    """d = ceil(L), theta_m = frac(-L), tau_a = frac(tau_m + L) (module docstring), in [0, 1): an integer latency
    (to 1e-12) senses at the start of its beat and acts at the sensing phase exactly, and a sum that is 1 in exact
    arithmetic starts the beats at the Poincare section, phase 0 (where A is the orbit's monodromy)."""
    law = Controller(latency_beats=latency, sensing_phase_deg=sensing_deg).law()
    d, theta_m, tau_a = expected
    assert law.delay == d
    assert law.sensing_offset == pytest.approx(theta_m, abs=1e-15) and 0.0 <= law.sensing_offset < 1.0
    assert law.actuation_phase == pytest.approx(tau_a, abs=1e-15) and 0.0 <= law.actuation_phase < 1.0
    if theta_m == 0.0:
        assert law.sensing_offset == 0.0
    if tau_a == 0.0:
        assert law.actuation_phase == 0.0


def test_pause_shape_is_converted_to_radians_of_wing_phase():
    """The pause's centre and half-width enter the law in rad (ControlLaw); the user gives deg."""
    law = Controller(actuator="pause", pause_phase_deg=270.0, pause_width_deg=40.0).law()
    assert (law.pause_phase, law.pause_half_width) == pytest.approx((1.5 * math.pi, 2 * math.pi / 9), rel=1e-15)


@pytest.mark.parametrize("roll, yaw", [(True, True), (True, False), (False, True)])
def test_law_3d_rows_give_each_channels_pid_command_on_its_own_angle_and_rate(roll, yaw):
    """Each driven channel's row of the 3-D law: u_roll = K_phi eps_phi + K_p eps_p + K_I,phi sum T eps_phi, u_yaw
    likewise on (psi_b, omega_z), the pitch row the longitudinal law (module docstring), on the sensed quantities
    SENSED_NAMES_3D in internal units, against the user-unit law converted by math.radians; the timing is the
    longitudinal law's."""
    from flycas.control.beat_map3d import SENSED_NAMES_3D

    g_roll, g_yaw = (0.4, 6.0, 0.01), (-0.9, 3.0, 0.02)
    c = Controller(gain_pitch=0.7, gain_pitch_rate=-13.0, gain_velocity_x=2.5, gain_pitch_integral=0.03,
                   latency_beats=1.25, sensing_phase_deg=90.0,
                   **(dict(roll_actuator=ROLL_ACT, gain_roll=g_roll[0], gain_roll_rate=g_roll[1],
                           gain_roll_integral=g_roll[2]) if roll else {}),
                   **(dict(yaw_actuator=YAW_ACT, gain_yaw=g_yaw[0], gain_yaw_rate=g_yaw[1],
                           gain_yaw_integral=g_yaw[2]) if yaw else {}))
    law3, law = c.law_3d(), c.law()
    channels = (0,) + ((1,) if roll else ()) + ((2,) if yaw else ())
    names = ("theta_b", "omega_y", "v_x") + (("phi_b", "omega_x") if roll else ()) + (("psi_b", "omega_z") if yaw else ())
    assert law3.channels == channels
    assert tuple(SENSED_NAMES_3D[i] for i in law3.sensed) == names
    assert law3.K.shape == law3.K_I.shape == (len(channels), len(names))
    # deviations in user units (deg, deg/ms; v_x in m/s) and the integrated angles (deg ms)
    user = dict(theta_b=2.0, omega_y=0.3, v_x=-0.08, phi_b=-1.5, omega_x=0.2, psi_b=3.0, omega_z=-0.4)
    integral = dict(theta_b=5.0, phi_b=-7.0, psi_b=4.0)
    y = np.array([user[n] if n == "v_x" else math.radians(user[n]) for n in names])
    E = np.array([math.radians(integral.get(n, 0.0)) for n in names])
    u = law3.K @ y + law3.K_I @ E
    expected = [_command_user_units((0.7, -13.0, 2.5, 0.03), (user["theta_b"], user["omega_y"], user["v_x"]),
                                    integral["theta_b"])]
    if roll:
        expected.append(_command_user_units(g_roll, (user["phi_b"], user["omega_x"]), integral["phi_b"]))
    if yaw:
        expected.append(_command_user_units(g_yaw, (user["psi_b"], user["omega_z"]), integral["psi_b"]))
    assert u == pytest.approx(np.radians(expected), rel=1e-14)
    assert (law3.delay, law3.sensing_offset, law3.actuation_phase) == (law.delay, law.sensing_offset,
                                                                        law.actuation_phase) == (2, 0.75, 0.5)
    assert (law3.pause_phase, law3.pause_half_width) == (law.pause_phase, law.pause_half_width)
    assert law3.senses_heading == yaw


def test_heading_is_held_only_by_yaw_angle_feedback():
    """senses_heading: K_psi or K_I,psi nonzero (a yaw-rate gain alone leaves the heading neutral)."""
    assert not Controller(yaw_actuator=YAW_ACT, gain_yaw_rate=2.0).law_3d().senses_heading
    assert Controller(yaw_actuator=YAW_ACT, gain_yaw_integral=0.01).law_3d().senses_heading
    assert not Controller(roll_actuator=ROLL_ACT, gain_roll=1.0).law_3d().senses_heading
    assert Controller().law_3d().channels == (0,) and not Controller().three_d


def test_actuated_families_carry_the_controllers_actuators_and_the_3d_defaults():
    """kinematics wraps the base family with the pitch actuator; kinematics_3d adds the roll and yaw actuators, the
    defaults of actuators3d for a channel not driven, so that a pitch-only controller and one naming the default
    actuators share one actuated model (equal families)."""
    from flycas.control.actuators3d import DEFAULT_ROLL_ACTUATOR, DEFAULT_YAW_ACTUATOR
    from flycas.kinematics_families import FourierKinematics

    base = FourierKinematics((1, 0, 1))  # not the default family (which a missing base would give)
    fam = Controller(actuator="pause").kinematics(base)
    assert (fam.base, fam.actuator) == (base, "pause")
    k3 = Controller(actuator="wing_pitch_mean").kinematics_3d(base)
    assert (k3.base, k3.pitch, k3.roll, k3.yaw) == (base, "wing_pitch_mean", DEFAULT_ROLL_ACTUATOR, DEFAULT_YAW_ACTUATOR)
    assert k3 == Controller(actuator="wing_pitch_mean", roll_actuator=DEFAULT_ROLL_ACTUATOR,
                            yaw_actuator=DEFAULT_YAW_ACTUATOR).kinematics_3d(base)
    k3y = Controller(yaw_actuator=YAW_ACT).kinematics_3d(base)
    assert (k3y.roll, k3y.yaw) == (DEFAULT_ROLL_ACTUATOR, YAW_ACT) and YAW_ACT != DEFAULT_YAW_ACTUATOR


@pytest.mark.parametrize("kind", list(ACTUATORS) + ["3-D"])
def test_to_dict_from_dict_round_trip_with_the_actuator_unit(kind):
    """from_dict(to_dict(c)) == c; to_dict writes the actuator's unit (deg, ms for the pause); a longitudinal
    controller writes no 3-D key, a 3-D one writes its actuators and all 3-D gains.  (The controllers are built in
    the test, not at collection: a broken Controller fails these tests, not the file's collection.)"""
    from flycas.control.actuators import ACTUATOR_UNITS
    from flycas.control.controller import THREE_D_SPECS

    c = (Controller(actuator="pause", roll_actuator=ROLL_ACT, yaw_actuator=YAW_ACT, gain_roll=1.0, gain_yaw_rate=-2.0,
                    gain_yaw_integral=0.01) if kind == "3-D" else
         Controller(actuator=kind, gain_pitch=0.5, latency_beats=1.5))
    d = c.to_dict()
    assert Controller.from_dict(d) == c
    assert d["actuator"] == c.actuator and d["actuator_unit"] == ACTUATOR_UNITS[c.actuator]
    assert d["actuator_unit"] == ("ms" if c.actuator == "pause" else "deg")
    assert d["controller_gain_pitch"] == c.gain_pitch and d["controller_latency_beats"] == c.latency_beats
    assert c.get("controller_latency_beats") == c.latency_beats
    three_d = set(THREE_D_SPECS) | {"roll_actuator", "yaw_actuator"}
    if c.three_d:
        assert three_d <= set(d) and (d["roll_actuator"], d["yaw_actuator"]) == (ROLL_ACT, YAW_ACT)
        assert (d["controller_gain_roll"], d["controller_gain_yaw_rate"]) == (1.0, -2.0)
    else:
        assert not three_d & set(d)
    assert Controller.from_dict({}) == Controller() and Controller().actuator == "stroke_mean"


WHERE = "p.toml [controller]: "


@pytest.mark.parametrize("values, parts", [
    ({"actuator": 3}, ("actuator = 3", "expected one of stroke_mean, wing_pitch_mean, stroke_amplitude, pause")),
    ({"actuator": "stroke_men"}, ("unknown actuator 'stroke_men'", "did you mean 'stroke_mean'")),
    ({"actuator": "pause", "actuator_unit": "deg"}, ("actuator_unit = 'deg'", "actuator 'pause'")),
    ({"roll_actuator": 5}, ("roll_actuator = 5", "expected one of stroke_amplitude_difference")),
    ({"yaw_actuator": 5}, ("yaw_actuator = 5", "expected one of stroke_mean_difference, wing_pitch_difference")),
    ({"yaw_actuator": "wing_pitch_diff"}, ("unknown yaw_actuator 'wing_pitch_diff'",
                                           "did you mean 'wing_pitch_difference'")),
    ({"controller_gain_pich": 1.0}, ("unknown controller parameter 'controller_gain_pich'",
                                     "did you mean 'controller_gain_pitch'")),
    ({"controller_latency_beats": 25.0}, ("controller_latency_beats = 25 beats", "[0, 20]")),
    ({"roll_actuator": ROLL_ACT, "controller_gain_roll": 2e6}, ("controller_gain_roll = 2000000 deg/deg",
                                                                "[-1e+06, 1e+06]")),
])
def test_bad_controller_section_names_its_place_the_value_and_what_is_allowed(values, parts):
    """from_dict's errors start with the caller's place (file and section), name the key and its value and say what
    is allowed (the valid names, the nearest name or the range with its unit)."""
    with pytest.raises(FlycasError) as e:
        Controller.from_dict(values, where=WHERE)
    msg = str(e.value)
    assert msg.startswith(WHERE + parts[0]), msg
    assert all(p in msg for p in parts), msg
    with pytest.raises(FlycasError) as e:  # without a place, the message starts with what is wrong
        Controller.from_dict(values)
    assert str(e.value).startswith(parts[0]), str(e.value)


@pytest.mark.parametrize("kw, parts", [
    (dict(gain_roll=1.0), ("controller_gain_roll = 1 needs a roll actuator",
                           "add roll_actuator = 'stroke_amplitude_difference' to the [controller] section",
                           "(roll actuators: stroke_amplitude_difference)")),
    (dict(gain_yaw_rate=2.5), ("controller_gain_yaw_rate = 2.5 needs a yaw actuator",
                               "add yaw_actuator = 'wing_pitch_difference' to the [controller] section",
                               "(yaw actuators: stroke_mean_difference, wing_pitch_difference)")),
    (dict(actuator="stroke"), ("unknown actuator 'stroke'",)),
    (dict(actuator="zzz"), ("unknown actuator 'zzz'", "valid names: stroke_mean, wing_pitch_mean")),
    (dict(roll_actuator="stroke_amplitude"), ("unknown roll_actuator 'stroke_amplitude'",
                                              "did you mean 'stroke_amplitude_difference'")),
    (dict(yaw_actuator="zzz"), ("unknown yaw_actuator 'zzz'",
                                "valid names: stroke_mean_difference, wing_pitch_difference")),
    (dict(latency_beats=20.5), ("controller_latency_beats = 20.5 beats is outside the allowed range [0, 20]",)),
    (dict(sensing_phase_deg=360.0), ("controller_sensing_phase_deg = 360 deg", "[0, 360)")),
    (dict(pause_width_deg=0.0), ("controller_pause_width_deg = 0 deg", "(0, 90]")),
])
def test_controller_refuses_what_it_cannot_act_on_and_says_the_remedy(kw, parts):
    """A roll (yaw) gain without its actuator names the gain, its value, the line to add and the actuators to choose
    from; unknown actuators name the nearest or the valid ones; values outside the documented ranges name the range."""
    with pytest.raises(FlycasError) as e:
        Controller(**kw)
    msg = str(e.value)
    assert msg.startswith(parts[0]), msg
    assert all(p in msg for p in parts), msg


def test_documented_ranges_are_closed_where_the_docstring_says():
    """The latency's upper end MAX_LATENCY_BEATS, latency 0, the gains' +-1e6 and a 90 deg pause half-width are
    accepted; parameter values are stored as floats."""
    from flycas.control.controller import MAX_LATENCY_BEATS

    assert MAX_LATENCY_BEATS == 20.0
    c = Controller(latency_beats=MAX_LATENCY_BEATS, gain_pitch=-1e6, gain_pitch_rate=1e6, pause_width_deg=90.0)
    assert c.law().delay == 20 and Controller(latency_beats=0).law().delay == 0
    assert type(Controller(gain_pitch=1).gain_pitch) is float


def test_with_values_replaces_by_user_name_and_keeps_the_rest():
    """with_values changes only the named parameters (a 3-D controller stays 3-D); unknown names and bad values
    raise naming the parameter (after the caller's place)."""
    from flycas.control.controller import controller_spec, is_controller_parameter

    c = Controller(actuator="pause", roll_actuator=ROLL_ACT, gain_roll=1.0, gain_pitch=0.2)
    d = c.with_values(controller_latency_beats=2.5, controller_gain_roll_rate=3.0)
    assert (d.latency_beats, d.gain_roll_rate, d.gain_roll, d.gain_pitch, d.actuator, d.roll_actuator) == (
        2.5, 3.0, 1.0, 0.2, "pause", ROLL_ACT)
    with pytest.raises(FlycasError, match=r"^controller_latency_beats = -1 beats is outside"):
        c.with_values(controller_latency_beats=-1)
    with pytest.raises(FlycasError, match=r"^sweep axis x: controller_latency_beats = -1 beats"):
        c.with_values(_where="sweep axis x: ", controller_latency_beats=-1)
    with pytest.raises(FlycasError, match=r"^unknown controller parameter 'controller_gain_rol'; did you mean "
                                          r"'controller_gain_roll'\?"):
        c.with_values(controller_gain_rol=1.0)
    with pytest.raises(FlycasError, match=r"^unknown controller parameter 'controller_gain_pich'; did you mean "
                                          r"'controller_gain_pitch'\?"):
        c.get("controller_gain_pich")
    assert controller_spec("controller_pause_width_deg").lo_open
    assert is_controller_parameter("controller_gain_yaw") and not is_controller_parameter("stroke_amplitude_deg")


# --- the actuated beat map: its steps, its fixed point and its refusals -------------------------------------------
def test_uniform_grid_has_equal_steps_and_refuses_what_is_not_an_integer_of_at_least_two():
    """uniform_grid(n) = k / n, k = 0..n-1 (NumPy integers too); fewer than 2 steps, floats, bools and strings are
    refused naming the value and what is expected."""
    from flycas.control.beat_map import uniform_grid

    assert np.array_equal(uniform_grid(4), [0.0, 0.25, 0.5, 0.75])
    assert np.array_equal(uniform_grid(np.int64(2)), [0.0, 0.5])
    for bad in (1, 0, 4.0, "4", None):
        with pytest.raises(FlycasError, match=rf"^steps = {re.escape(repr(bad))}: expected an integer >= 2$"):
            uniform_grid(bad)


def test_open_loop_multipliers_are_sorted_by_decreasing_modulus_then_imaginary_part():
    """BeatLinearisation.open_loop_multipliers: the eigenvalues of A (NumPy on a block-diagonal A of known spectrum
    -2, 1 +- 1j, 0.5), largest modulus first, a complex pair with its positive imaginary part first."""
    from flycas.control.beat_map import BeatLinearisation

    A = np.zeros((4, 4))
    A[0, 0], A[3, 3] = 0.5, -2.0
    A[1:3, 1:3] = [[1.0, -1.0], [1.0, 1.0]]  # eigenvalues 1 +- 1j
    z = np.zeros(4)
    lin = BeatLinearisation(A, z, z, np.eye(4), z, z, z, z, 0.0, 0.0, 1.0, 8, 0.0, "stroke_mean")
    assert lin.open_loop_multipliers == pytest.approx([-2.0, 1 + 1j, 1 - 1j, 0.5], abs=1e-14)


def test_beat_steps_start_at_the_actuation_phase_and_split_at_the_sensing_instant():
    """One beat [tau_a, tau_a + 1] on a uniform 8-step grid: the grid's steps, the one containing tau_a + theta_m
    split there, and n1 = the steps before the sensing (0 without an offset); sizes sum to one beat."""
    from flycas.control.beat_map import beat_steps, uniform_grid

    grid = uniform_grid(8)
    taus, hs, n1 = beat_steps(grid, 0.25, 0.3)  # senses at 0.55, inside the step [0.5, 0.625)
    assert n1 == 3 and taus[n1] == pytest.approx(0.55, abs=1e-15)
    assert taus == pytest.approx([0.25, 0.375, 0.5, 0.55, 0.625, 0.75, 0.875, 1.0, 1.125], abs=1e-15)
    assert np.sum(hs) == pytest.approx(1.0, abs=1e-15) and np.allclose(taus[1:], taus[:-1] + hs[:-1], atol=1e-15)
    taus, hs, n1 = beat_steps(grid, 0.25, 0.0)
    assert n1 == 0 and taus == pytest.approx(0.25 + np.arange(8) / 8, abs=1e-15)
    taus, hs, n1 = beat_steps(grid, 0.0, 0.5)  # on a grid point: no split
    assert n1 == 4 and len(taus) == 8


def test_carry_to_moves_the_orbit_state_by_the_grid_steps_from_phase_0():
    """carry_to: phase 0 is the orbit's own state (no step taken); otherwise the grid's steps from 0 to tau_a, here
    recorded by a step map that adds the steps' sizes."""
    from flycas.control.beat_map import carry_to, uniform_grid

    calls = []

    def step_map(s, taus, hs):
        calls.append((np.array(taus), np.array(hs)))
        return s + np.sum(hs)

    s0 = np.array([0.1, -0.2, 0.3, 0.4])
    assert np.array_equal(carry_to(s0, uniform_grid(8), 0.0, step_map), s0) and not calls
    s = carry_to(list(s0), uniform_grid(8), 0.3, step_map)
    assert s == pytest.approx(s0 + 0.3, abs=1e-15)
    (taus, hs), = calls
    assert taus == pytest.approx([0.0, 0.125, 0.25], abs=1e-15) and hs == pytest.approx([0.125, 0.125, 0.05])


def test_actuated_beat_map_refuses_a_foreign_or_unactuated_model():
    """actuated_options wraps the model's own kinematics only; beat_function needs the actuated model's inputs."""
    from flycas.control.beat_map import beat_function
    from flycas.kinematics_families import FourierKinematics
    from flycas.model import ModelOptions

    with pytest.raises(FlycasError, match="^the actuated family must wrap the model's own kinematics family$"):
        actuated_options(ModelOptions(), ActuatedKinematics(FourierKinematics()))
    with pytest.raises(FlycasError, match=r"^beat_function needs an actuated model \(flycas.control.actuators\)$"):
        beat_function(ModelOptions(), 2, 0, VM)


def test_sensed_state_is_the_state_after_the_first_n1_steps():
    """beat_function's s_mid and J_mid after n1 steps are s_end and J_end of the beat cut after those steps (the same
    RK4 steps), and the start state with d s/d(s, u) = [I 0] for n1 = 0; with a moving actuator (u = 0.02, 0.05 rad)."""
    from flycas.control.beat_map import beat_function
    from flycas.model import ModelOptions

    opts = actuated_options(ModelOptions(), ActuatedKinematics())
    pv, T = FlyParams().to_vector(), FlyParams().period
    s0, u, pause = np.array([0.1, -0.05, 0.2, 0.01]), np.array([0.02, 0.05]), np.array([math.pi / 2, math.pi / 6])
    taus, hs = np.array([0.0, 0.3, 0.6]), np.array([0.3, 0.3, 0.4])
    out = {n1: [np.asarray(v) for v in beat_function(opts, 3, n1, VM)(s0, pv, u, 0.0, pause, taus, hs, T)]
           for n1 in (0, 1, 2)}
    for n1 in (1, 2):
        end, _, J_end, _ = (np.asarray(v) for v in beat_function(opts, n1, 0, VM)(s0, pv, u, 0.0, pause, taus[:n1],
                                                                                    hs[:n1], T))
        assert np.array_equal(out[n1][1], end) and np.array_equal(out[n1][3], J_end)
        assert np.max(np.abs(out[n1][3][:, 4:])) > 1e-3  # the actuator acts on the state
        assert np.array_equal(out[n1][0], out[0][0])  # the beat's end does not depend on where it is sensed
    assert np.array_equal(out[0][1].ravel(), s0) and np.array_equal(out[0][3], np.eye(4, 6))


def test_beat_fixed_point_on_a_coarse_uniform_grid_is_found_by_newton(ascent):
    """On a 20-step uniform grid (not the orbit's transcription) the orbit's s0 is not a fixed point of the RK4 beat
    map; linearise_beat's Newton iteration returns one: max |P(s) - s| <= FIXED_POINT_TOL, evaluated here, and equal to
    the reported residual; A is the map's Jacobian there and H = I, G = 0 for sensing at the beat's start."""
    from flycas.control.beat_map import FIXED_POINT_TOL, beat_function, beat_steps, linearise_beat, uniform_grid

    c = Controller()
    kin = c.kinematics(ascent.model_options.kinematics)
    lin = linearise_beat(ascent.s0, ascent.params, ascent.model_options, kin, steps=20, backend=VM)
    opts = actuated_options(ascent.model_options, kin)
    taus, hs, _ = beat_steps(uniform_grid(20), 0.0, 0.0)
    F = beat_function(opts, 20, 0, VM)
    pv, T, zero, pause = ascent.params.to_vector(), ascent.params.period, np.zeros(2), np.array([math.pi / 2, math.pi / 6])

    def P(s):
        end, _, J, _ = F(s, pv, zero, 0.0, pause, taus, hs, T)
        return np.asarray(end).ravel(), np.asarray(J)

    start_residual = np.max(np.abs(P(np.asarray(ascent.s0))[0] - ascent.s0))
    end, J = P(lin.s_section)
    residual = np.max(np.abs(end - lin.s_section))
    print(f"20 RK4 steps: |P(s0) - s0| = {start_residual:.1e}, after Newton {residual:.1e} "
          f"(reported {lin.fixed_point_residual:.1e})")
    assert start_residual > 1e3 * FIXED_POINT_TOL  # Newton has work to do
    assert residual <= FIXED_POINT_TOL and lin.fixed_point_residual <= FIXED_POINT_TOL
    assert residual == pytest.approx(lin.fixed_point_residual, abs=1e-15)
    assert np.array_equal(lin.A, J[:, :4]) and np.array_equal(lin.B0, J[:, 4]) and np.array_equal(lin.B1, J[:, 5])
    assert np.array_equal(lin.H, np.eye(4)) and not lin.G0.any() and not lin.G1.any()
    assert np.array_equal(lin.s_sensed, lin.s_section)
    assert (lin.steps, lin.actuator, lin.period, lin.actuation_phase, lin.sensing_offset) == (20, "stroke_mean", T,
                                                                                             0.0, 0.0)


def test_newton_stopped_at_its_iteration_limit_reports_the_returned_states_residual(ascent, monkeypatch):
    """With a tolerance Newton cannot meet (monkeypatched below 0), linearise_beat stops after its iterations and
    still returns a consistent result: the residual, A, B0 and B1 are those of the state it returns (evaluated here)."""
    from flycas.control import beat_map
    from flycas.control.beat_map import beat_function, beat_steps, linearise_beat, uniform_grid

    monkeypatch.setattr(beat_map, "FIXED_POINT_TOL", -1.0)
    kin = Controller().kinematics(ascent.model_options.kinematics)
    lin = linearise_beat(ascent.s0, ascent.params, ascent.model_options, kin, steps=20, backend=VM)
    taus, hs, _ = beat_steps(uniform_grid(20), 0.0, 0.0)
    end, _, J, _ = (np.asarray(v) for v in beat_function(actuated_options(ascent.model_options, kin), 20, 0, VM)(
        lin.s_section, ascent.params.to_vector(), np.zeros(2), 0.0, np.array([math.pi / 2, math.pi / 6]), taus, hs,
        ascent.params.period))
    assert lin.fixed_point_residual == np.max(np.abs(end.ravel() - lin.s_section)) < 1e-12
    assert np.array_equal(lin.A, J[:, :4]) and np.array_equal(lin.B0, J[:, 4]) and np.array_equal(lin.B1, J[:, 5])


def test_state_carried_to_a_grid_point_is_the_fixed_point_and_a_similar_to_the_monodromy(ascent, monkeypatch):
    """tau_a = 0.5 on the orbit's own step grid: the orbit's state carried there by the grid's steps is already a fixed
    point of the beat map started there (to round-off; Newton switched off by a tolerance of 1), and A is similar to
    the monodromy: its eigenvalues are the orbit's multipliers (the zero-gain test's 1e-9)."""
    from flycas.control import beat_map
    from flycas.control.beat_map import linearise_beat
    from flycas.control.closed_loop import orbit_grid

    grid = orbit_grid(ascent)
    assert 0.5 in grid
    monkeypatch.setattr(beat_map, "FIXED_POINT_TOL", 1.0)
    lin = linearise_beat(ascent.s0, ascent.params, ascent.model_options,
                         Controller().kinematics(ascent.model_options.kinematics), 0.5, grid=grid, backend=VM)
    print(f"carried to 0.5: |P(s) - s| = {lin.fixed_point_residual:.1e}, moved {np.max(np.abs(lin.s_section - ascent.s0)):.3f}")
    assert lin.fixed_point_residual <= 1e-12 and np.max(np.abs(lin.s_section - ascent.s0)) > 1e-3
    assert _match(lin.open_loop_multipliers, ascent.multipliers) <= 1e-9


def test_pause_straddling_the_start_of_the_beat_is_refused_before_any_work():
    """The pause bump must lie inside the beat that starts at tau_a: a pause centred at 90 deg with half-width 30 deg
    and beats starting at 90 deg (tau_a = 0.25) is refused, naming the pause, the phase and the parameters to move;
    the other actuators never read the pause, so checked_beat passes their beats there (and returns the uniform grid
    and the pause as floats)."""
    from flycas.control.beat_map import checked_beat, linearise_beat, uniform_grid
    from flycas.model import ModelOptions

    with pytest.raises(FlycasError) as e:
        linearise_beat(np.zeros(4), FlyParams(), ModelOptions(), ActuatedKinematics(actuator="pause"), 0.25,
                       backend=VM, pause_phase=math.pi / 2, pause_half_width=math.pi / 6)
    msg = str(e.value)
    for part in ("centre 90 deg", "half-width 30 deg", "straddles the actuation phase 90 deg",
                 "controller_pause_phase_deg", "controller_sensing_phase_deg"):
        assert part in msg, msg
    backend, grid, pause = checked_beat(VM, None, 8, 0.25, 0.5, False, math.pi / 2, math.pi / 6)
    assert backend == VM and np.array_equal(grid, uniform_grid(8))
    assert pause.dtype == float and np.array_equal(pause, [math.pi / 2, math.pi / 6])
    _, grid, _ = checked_beat(VM, (0.0, 0.5), 8, 0.0, 0.0, True, math.pi / 2, math.pi / 6)
    assert grid.dtype == float and np.array_equal(grid, [0.0, 0.5])


# --- controlled_orbit (the augmented matrix itself, without a fly: tests/test_closed_loop.py) -----------------------
def test_controlled_orbit_refuses_what_it_cannot_close_and_fails_with_a_failed_orbit(ascent):
    """controlled_orbit needs the open-loop orbit of the longitudinal fly and a longitudinal controller (each refusal
    names the way out); a failed orbit gives a failed, unstable ControlledOrbit whose multipliers are NaN, one per
    entry of the augmented state."""
    import dataclasses

    c = Controller(gain_pitch=0.41, gain_pitch_rate=19.5)
    co = controlled_orbit(ascent, c, backend=VM)
    with pytest.raises(FlycasError, match="needs the open-loop orbit, got a ControlledOrbit"):
        controlled_orbit(co, c, backend=VM)
    with pytest.raises(FlycasError, match="use flycas.control.controlled_orbit_3d"):
        controlled_orbit(ascent, Controller(roll_actuator=ROLL_ACT), backend=VM)
    with pytest.raises(FlycasError, match="needs the wing pitch prescribed"):  # a wing-pitch state: 6 entries
        controlled_orbit(dataclasses.replace(ascent, s0=np.zeros(6)), c, backend=VM)
    failed = controlled_orbit(dataclasses.replace(ascent, success=False), c.with_values(controller_latency_beats=2),
                              backend=VM)
    assert not failed.success and not failed.stable and failed.linearisation is None
    assert failed.multipliers.shape == (4 + 3 * 2 + 1,) and np.all(np.isnan(failed.multipliers))
    assert failed.eigenvectors.shape == (11, 11) and math.isnan(failed.max_abs_multiplier)
    assert np.array_equal(failed.open_loop_multipliers, ascent.multipliers)


def test_controlled_orbit_file_keys_hold_the_open_and_closed_loop(ascent):
    """ControlledOrbit.to_dict: the closed loop's multipliers and verdict, the open loop's beside them (stable iff
    max |mu| < 1), the paper's alpha = exp(mu - 1) of the open-loop multipliers, the controller and the actuator
    sensitivities B0, B1 of the linearisation with its timing."""
    c = Controller(gain_pitch=0.41, gain_pitch_rate=19.5)
    co = controlled_orbit(ascent, c, backend=VM)
    d = co.to_dict()
    assert d["controller"] == c.to_dict() and d["closed_loop_state_names"] == co.closed_loop_state_names
    assert d["stable"] and d["max_abs_multiplier"] == co.max_abs_multiplier < 1.0
    mu_open = np.array([complex(*v) for v in d["open_loop_multipliers"]])
    assert np.array_equal(mu_open, ascent.multipliers)
    assert d["open_loop_max_abs_multiplier"] == ascent.max_abs_multiplier > 1.0 and d["open_loop_stable"] is False
    alpha = np.array([complex(*v) for v in d["paper_alpha"]])
    assert alpha == pytest.approx(np.exp(ascent.multipliers - 1.0), rel=1e-15)
    sens = d["actuator_sensitivity"]
    assert sens["B0"] == list(co.linearisation.B0) and sens["B1"] == list(co.linearisation.B1)
    assert sens["state_names"] == ["v_x", "v_z", "theta_b", "omega_y"]
    assert (sens["actuation_phase"], sens["sensing_offset"], sens["steps"]) == (0.0, 0.0, co.linearisation.steps)
    json.dumps(d)  # JSON-ready
