"""Wing pitch as a degree of freedom (issue 29, flycas.wing_pitch): the pitch axis, the two solution routes, the
longitudinal restriction, the prescribed joint recovered, energy conservation and the work-energy balance, the linear
natural frequencies."""

import math

import casadi as ca
import numpy as np
import pytest

from flycas import dynamics as dyn
from flycas import wing_pitch as wp
from flycas.kinematics_families import FourierKinematics
from flycas.model import FlyModel, ModelOptions
from flycas.params import FlyParams, ParamView
from flycas.pitch_analysis import pitch_inertia, pitch_natural_frequency_hz, stiffness_for_frequency
from flycas.states import long_to_full, rest_state

from .conftest import random_params, random_state


def pitch_params(rng, base=None):
    base = random_params(rng) if base is None else base
    return base.with_values(wing_pitch_stiffness_uNmm_rad=rng.uniform(1, 20), wing_pitch_rest_deg=rng.uniform(60, 120),
                            wing_pitch_damping_uNmm_ms_rad=rng.uniform(0, 2))


def pitch_state(rng, x13=None):
    x13 = random_state(rng) if x13 is None else x13
    return np.concatenate([x13, rng.uniform(0.5, 2.6, 1), rng.uniform(-2, 2, 1), rng.uniform(0.5, 2.6, 1),
                           rng.uniform(-2, 2, 1)])


@pytest.fixture(scope="module", params=["passive", "driven"])
def pitch_model(request):
    return FlyModel.build(ModelOptions(n_span=8, wing_pitch=request.param))


def test_pitch_axis_is_the_derivative_of_the_relative_rate_and_mirrors():
    """e_psi = d omega_r / d psi_dot (AD) is s_hat for the right wing and -s_hat for the left; the chord turns about
    it (dc/dpsi = e_psi x c); u = e_psi x d = +- s_y n_hat."""
    x, t, p = ca.SX.sym("x", 17), ca.SX.sym("t"), ca.SX.sym("p", FlyModel.build(ModelOptions(aero=False)).n_p)
    P = ParamView(p)
    bs = dyn.split_state(x)
    pws = wp.pitch_wing_states(bs, t, P, [(x[13], x[14]), (x[15], x[16])], "passive")
    outs = []
    for pw, sign in zip(pws, (1.0, -1.0)):
        m = pw.state.motion
        outs += [pw.axis - ca.jacobian(m.omega_r, pw.psi_dot), pw.axis - sign * m.s,
                 ca.jacobian(m.c, pw.psi) - ca.cross(pw.axis, m.c), pw.u - sign * P.wing_com_chord * m.n]
    f = ca.Function("f", [x, t, p], outs)
    rng = np.random.default_rng(1)
    for _ in range(5):
        prm = random_params(rng).with_values(deviation_amplitude_deg=20.0)
        for v in f(pitch_state(rng), rng.uniform(0, 5), prm.to_vector()):
            assert np.max(np.abs(np.asarray(v))) <= 1e-14


@pytest.mark.parametrize("aero", [False, True])
def test_elimination_matches_the_full_32_by_32_system(aero):
    """The (6 + 2) system of the elimination against the paper's full system extended by psi_ddot and the pitch
    rows (LAPACK LU on 32 x 32): the same body and pitch accelerations and joint loads."""
    model = FlyModel.build(ModelOptions(n_span=8, aero=aero, wing_pitch="passive"))
    rng = np.random.default_rng(2)
    for _ in range(6):
        prm, x, t = pitch_params(rng), pitch_state(rng), rng.uniform(0, 5)
        pv = prm.to_vector()
        a_b, beta_b, dd = (np.asarray(v).ravel() for v in model.accelerations(x, t, pv))
        full = [np.asarray(v).ravel() for v in model.joint_loads(x, t, pv)]
        for got, want in ((a_b, full[0]), (beta_b, full[1]), (dd, full[6])):
            assert np.max(np.abs(got - want)) <= 1e-10 * max(1.0, np.max(np.abs(want))), (got, want)
        elim = [np.asarray(v).ravel() for v in model.joint_loads_eliminated(x, t, pv)]
        for got, want in zip(elim, full[2:6]):
            assert np.max(np.abs(got - want)) <= 1e-10 * max(1e-3, np.max(np.abs(want)))
        # the pitch rows hold: the joint couple's pitch-axis component is the spring's
        Q = np.asarray(model.pitch_torques(x, t, pv)[0]).ravel()
        k, c = prm.morphology.wing_pitch_stiffness, prm.morphology.wing_pitch_damping
        want = [-k * (x[13] - prm.morphology.wing_pitch_rest) - c * x[14],
                -k * (x[15] - prm.morphology.wing_pitch_rest) - c * x[16]]
        assert np.allclose(Q, want, rtol=1e-10, atol=1e-12)


def test_longitudinal_model_is_the_symmetric_restriction(pitch_model):
    """rhs_long (one wing, 4x4) equals the 3-D graph (both wings, 8x8) on symmetric states, and the 3-D model keeps
    a symmetric state symmetric (no lateral acceleration, equal pitch accelerations)."""
    rng = np.random.default_rng(3)
    for _ in range(6):
        prm = pitch_params(rng)
        y = np.concatenate([rng.normal(size=2), [rng.uniform(-0.5, 0.5)], 0.3 * rng.normal(size=2),
                            [0.05 * rng.normal()], [rng.uniform(0.6, 2.5), rng.uniform(-2, 2)]])
        t = rng.uniform(0, 5)
        a = np.asarray(pitch_model.rhs_long(y, t, prm.to_vector())).ravel()
        b = np.asarray(pitch_model.rhs_long_3d(y, t, prm.to_vector())).ravel()
        assert np.max(np.abs(a - b)) <= 1e-13 * max(1.0, np.max(np.abs(b)))
        dx = np.asarray(pitch_model.rhs(np.asarray(long_to_full(y)).ravel(), t, prm.to_vector())).ravel()
        assert np.max(np.abs(dx[[1, 4, 10, 12]])) <= 1e-14 and abs(dx[14] - dx[16]) <= 1e-13 * abs(dx[14])


def test_passive_joint_recovers_the_prescribed_model():
    """On the prescribed motion's state (psi, psi_dot = the paper's psi(t), psi_dot(t)) and with a spring whose rest
    angle makes its couple the one the prescribed hinge delivers (psi_0 = psi + Q_hinge/k), the passive joint gives
    the prescribed psi_ddot and the prescribed body accelerations: the two graphs agree."""
    presc = FlyModel.build(ModelOptions(n_span=8))
    passive = FlyModel.build(ModelOptions(n_span=8, wing_pitch="passive"))
    t_s = ca.SX.sym("t")
    p_s = ca.SX.sym("p", presc.n_p)
    psi = presc.wing_angles(t_s, p_s)[2]
    psi_f = ca.Function("psi", [t_s, p_s], [psi, ca.jacobian(psi, t_s), ca.jacobian(ca.jacobian(psi, t_s), t_s)])
    rng = np.random.default_rng(4)
    for _ in range(6):
        prm, x13, t = random_params(rng), random_state(rng), rng.uniform(0, 5)
        x13[[1, 4, 10, 12]] = 0.0  # symmetric, so that both wings need the same couple
        x13[6:10] = [math.cos(0.2), 0, math.sin(0.2), 0]
        pv = prm.to_vector()
        ps, ps_d, ps_dd = (float(v) for v in psi_f(t, pv))
        Q = float(np.asarray(presc.pitch_torques(x13, t, pv)[0]).ravel()[0])
        k = 0.05  # internal units: the rest angle stays within its range
        prm_p = prm.with_values(wing_pitch_stiffness_uNmm_rad=k / 1e-3,
                                wing_pitch_rest_deg=math.degrees(ps + Q / k), wing_pitch_damping_uNmm_ms_rad=0.0)
        x = np.concatenate([x13, [ps, ps_d, ps, ps_d]])
        a_b, beta_b, dd = (np.asarray(v).ravel() for v in passive.accelerations(x, t, prm_p.to_vector()))
        a0, b0 = (np.asarray(v).ravel() for v in presc.accelerations(x13, t, pv))
        assert np.allclose(dd, ps_dd, rtol=1e-10, atol=1e-12), (dd, ps_dd)
        assert np.allclose(a_b, a0, rtol=1e-10, atol=1e-14) and np.allclose(beta_b, b0, rtol=1e-10, atol=1e-14)


def _energy_rate(model):
    """d/dt of (kinetic + potential + springs) along the right-hand side (AD), and the powers that pay for it."""
    x, t, p = ca.SX.sym("x", model.nx), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    kin, pot = model.energy(x, t, p)
    E = kin + pot + model.spring_energy(x, t, p)
    f = model.rhs(x, t, p)
    dE = ca.jtimes(E, x, f) + ca.jacobian(E, t)
    pw = dict(zip(model.pitch_power.name_out(), model.pitch_power(x, t, p)))
    ps = dict(zip(model.power_split.name_out(), model.power_split(x, t, p)))
    supplied = pw["P_stroke"] + pw["P_actuator"] - ps["P_aero"] - ps["P_body_aero"] - pw["P_damping"]
    rates = ps["P_inertial"] + ps["P_gravity"] + pw["P_spring"]
    return ca.Function("dE", [x, t, p], [dE, supplied, ps["P_joint"], rates])


@pytest.mark.parametrize("aero", [False, True])
def test_work_energy_balance_at_every_instant(pitch_model, aero):
    """P_stroke + P_actuator = d/dt (E_kin + E_pot + V_s) + P_aero + P_body + P_damping at random states, with dE/dt
    by AD along the right-hand side (docs/MODEL.md, "Energy and power"); the joint power of the full 32 x 32 system
    is the same number."""
    model = pitch_model if aero else FlyModel.build(ModelOptions(aero=False, wing_pitch=pitch_model.options.wing_pitch))
    f = _energy_rate(model)
    rng = np.random.default_rng(5)
    for _ in range(8):
        prm, x, t = pitch_params(rng), pitch_state(rng), rng.uniform(0, 5)
        dE, supplied, P_joint, rates = (float(v) for v in f(x, t, prm.to_vector()))
        assert abs(dE - supplied) <= 1e-10 * (abs(dE) + abs(supplied)), (dE, supplied)
        assert abs(dE - rates) <= 1e-10 * abs(dE)
        assert float(model.joint_power(x, t, prm.to_vector())) == pytest.approx(P_joint, rel=1e-9, abs=1e-15)


def _fixed_stroke(aero=False, joint="passive"):
    """A wing whose stroke and deviation are constant (Fourier family of order 0: each angle at its mean)."""
    return ModelOptions(aero=aero, n_span=8, wing_pitch=joint, kinematics=FourierKinematics((0, 0, 0)))


def _tethered_integrator(model, grid, rtol=1e-13):
    """CVODES of the pitch tail of the 17-state model on the tethered body (the rest state), over ``grid`` [ms]."""
    s, t, p = ca.SX.sym("s", 4), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    x = ca.vertcat(ca.DM(rest_state()), s)
    return ca.integrator("tethered", "cvodes", {"x": s, "t": t, "p": p, "ode": model.pitch_rhs_tethered(x, t, p)},
                         0.0, list(grid), {"abstol": 1e-15, "reltol": rtol, "max_num_steps": 1000000})


def test_energy_conserved_over_20_beats_on_a_fixed_body():
    """Aerodynamics off, body fixed, stroke and deviation at rest, c = 0: wing kinetic + spring + the wings' potential
    energy stays constant over 20 wing beats to the integrator's tolerance: within 1e-8 of the oscillation's energy
    at CVODES rtol 1e-13 (measured 3e-9), and the drift is the integrator's (10x larger at rtol 1e-10; a wrong
    pitch-axis term would change the energy by O(1))."""
    model = FlyModel.build(_fixed_stroke())
    prm = FlyParams().with_values(stroke_mean_deg=25.0, deviation_mean_deg=10.0, wing_pitch_stiffness_uNmm_rad=4.0,
                                  wing_pitch_rest_deg=100.0)
    pv = prm.to_vector()
    grid = np.linspace(0, 20 * prm.period, 401)[1:]
    rest = math.radians(100.0)
    s0 = np.array([rest + 0.8, 0.0, rest - 0.5, 1.0])

    def energy(s):
        x = np.concatenate([rest_state(), s])
        kin, pot = (float(v) for v in model.energy(x, 0.0, pv))
        return kin + pot + float(model.spring_energy(x, 0.0, pv))

    oscillation = energy(s0) - energy(np.array([rest, 0.0, rest, 0.0]))
    drift = {}
    for rtol in (1e-10, 1e-13):
        S = np.asarray(_tethered_integrator(model, grid, rtol)(x0=s0, p=pv)["xf"]).T
        assert np.ptp(S[:, 0]) > 1.0  # the wing really swings through the spring's range
        drift[rtol] = max(abs(energy(sj) - energy(s0)) for sj in S) / oscillation
    assert drift[1e-13] <= 1e-8, drift
    assert drift[1e-10] >= 10 * drift[1e-13], drift


def _tethered_jacobian(model, prm, psi0):
    """Eigenvalues of the right wing's (psi, psi_dot) Jacobian at rest on the tethered body."""
    s, p = ca.SX.sym("s", 4), ca.SX.sym("p", model.n_p)
    x = ca.vertcat(ca.DM(rest_state()), s)
    J = ca.Function("J", [s, p], [ca.jacobian(model.pitch_rhs_tethered(x, 0.0, p), s)])
    return np.linalg.eigvals(np.asarray(J([psi0, 0.0, psi0, 0.0], prm.to_vector()))[:2, :2])


def _measured_frequency(model, prm, psi0, amplitude, cycles=20, f_guess=None):
    """The oscillation frequency [Hz] of the tethered wing released from psi_0 + amplitude at rest: upward zero
    crossings of psi - psi_0 located by quintic interpolation of dense CVODES samples, averaged over ``cycles``."""
    T = 1e3 / f_guess
    grid = np.linspace(0, (cycles + 1.5) * T, int((cycles + 1.5) * 200) + 1)[1:]
    F = _tethered_integrator(model, grid, rtol=1e-13)
    s0 = np.array([psi0 + amplitude, 0.0, psi0 + amplitude, 0.0])
    psi = np.concatenate([[s0[0]], np.asarray(F(x0=s0, p=prm.to_vector())["xf"])[0]]) - psi0
    t = np.concatenate([[0.0], grid])
    crossings = []
    for i in np.flatnonzero((psi[:-1] < 0) & (psi[1:] >= 0)):
        if 3 <= i < len(t) - 4:
            sl = slice(i - 2, i + 4)
            c = np.polynomial.polynomial.Polynomial.fit(t[sl], psi[sl], 5)
            roots = [r.real for r in c.roots() if abs(r.imag) < 1e-9 and t[i] <= r.real <= t[i + 1]]
            crossings.append(roots[0])
    n = len(crossings) - 1
    return 1e3 * n / (crossings[-1] - crossings[0])


@pytest.mark.parametrize("case", ["inertia", "added_mass"])
def test_linear_natural_frequency(case):
    """Small-amplitude passive pitch of a wing on a fixed body, stroke at rest, no gravity: aerodynamics and added mass
    off, the wing oscillates at sqrt(k/I_pitch); with added mass on (blade-element coefficients 0), at
    sqrt(k/(I_pitch + I_added)) -- both from the linearisation (eigenvalues) and from a simulation (zero
    crossings over 20 cycles), to <= 1e-6 relative."""
    prm = FlyParams().with_values(gravity_m_s2=0.0, wing_pitch_stiffness_uNmm_rad=3.7, wing_pitch_rest_deg=80.0,
                                  stroke_mean_deg=15.0)
    I_p, I_a = pitch_inertia(prm)
    k = prm.morphology.wing_pitch_stiffness
    if case == "inertia":
        model, I = FlyModel.build(_fixed_stroke()), I_p
    else:
        prm = prm.with_values(C_T=0.0, C_R=0.0, drag_A=0.0, drag_B=0.0)
        model, I = FlyModel.build(_fixed_stroke(aero=True)), I_p + I_a
    omega_n = math.sqrt(k / I)  # rad/ms
    f_n = omega_n / (2 * math.pi) * 1e3
    assert pitch_natural_frequency_hz(prm, added_mass=case == "added_mass") == pytest.approx(f_n, rel=1e-14)
    assert stiffness_for_frequency(prm, f_n, added_mass=case == "added_mass") == pytest.approx(3.7, rel=1e-13)
    lam = _tethered_jacobian(model, prm, prm.morphology.wing_pitch_rest)
    assert np.max(np.abs(lam.real)) <= 1e-12 * omega_n
    assert np.max(np.abs(np.abs(lam.imag) - omega_n)) <= 1e-12 * omega_n
    f_sim = _measured_frequency(model, prm, prm.morphology.wing_pitch_rest, 1e-3, f_guess=f_n)
    assert abs(f_sim - f_n) <= 1e-6 * f_n, (f_sim, f_n)


def test_linear_frequency_with_full_aerodynamics_is_the_added_mass_one():
    """With lift and drag on too, the forces are quadratic in the (small) velocities: the linearisation at rest
    still oscillates at sqrt(k/(I_pitch + I_added)) (1e-6 relative; the regularised speed adds a damping of
    order rho eps)."""
    prm = FlyParams().with_values(gravity_m_s2=0.0, wing_pitch_stiffness_uNmm_rad=3.7, wing_pitch_rest_deg=80.0)
    model = FlyModel.build(_fixed_stroke(aero=True))
    I_p, I_a = pitch_inertia(prm)
    omega_n = math.sqrt(prm.morphology.wing_pitch_stiffness / (I_p + I_a))
    lam = _tethered_jacobian(model, prm, prm.morphology.wing_pitch_rest)
    assert np.max(np.abs(np.abs(lam) - omega_n)) <= 1e-6 * omega_n


# --- problem files ----------------------------------------------------------------------------------------------
def _problem(text):
    import tomllib

    from flycas.problems import parse_problem

    return parse_problem(tomllib.loads(text), source="p.toml")


def test_problem_file_selects_the_joint_and_a_finer_default_mesh():
    prob = _problem('kind = "orbit"\n[wing_pitch]\njoint = "passive"\n[params]\nwing_pitch_stiffness_uNmm_rad = 7.5\n')
    assert prob.model.wing_pitch == wp.WingPitch("passive") and prob.model.pitch_state
    assert prob.params.get("wing_pitch_stiffness_uNmm_rad") == 7.5
    assert prob.transcription.intervals == 64
    assert _problem('kind = "orbit"\n[wing_pitch]\njoint = "driven"\n[transcription]\nintervals = 30\n'
                    ).transcription.intervals == 30
    assert not _problem('kind = "orbit"\n').model.pitch_state
    from flycas.problems import load_problem

    shipped = load_problem("passive_hover")
    assert shipped.model.wing_pitch.joint == "passive" and shipped.free == ("stroke_amplitude_deg",)


@pytest.mark.parametrize("text, words", [
    ('kind = "orbit"\n[params]\nwing_pitch_rest_deg = 80.0\n', "wing_pitch_rest_deg has no effect"),
    ('kind = "orbit"\n[wing_pitch]\njoint = "driven"\n[params]\nwing_pitch_rest_deg = 80.0\n', "joint = 'passive'"),
    ('kind = "orbit"\n[wing_pitch]\njoint = "springy"\n', "joint = 'springy': expected one of"),
    ('kind = "orbit"\n[wing_pitch]\n', "missing required key 'joint'"),
    ('kind = "orbit"\n[wing_pitch]\njoint = "passive"\n[controller]\nactuator = "stroke_mean"\n',
     "needs the wing pitch prescribed"),
])
def test_problem_file_errors_name_the_key(text, words):
    from flycas.errors import FlycasError

    with pytest.raises(FlycasError, match=words):
        _problem(text)


def test_set_of_a_hinge_parameter_needs_a_pitch_joint():
    from flycas.errors import FlycasError

    with pytest.raises(FlycasError, match="has no effect with the wing pitch prescribed"):
        _problem('kind = "orbit"\n').with_overrides({"wing_pitch_stiffness_uNmm_rad": 4.0})
    assert _problem('kind = "orbit"\n[wing_pitch]\njoint = "passive"\n').with_overrides(
        {"wing_pitch_stiffness_uNmm_rad": 4.0}).params.get("wing_pitch_stiffness_uNmm_rad") == 4.0


def test_model_options_round_trip_and_bad_joint():
    from dataclasses import asdict

    from flycas.errors import FlycasError

    o = ModelOptions(n_span=8, wing_pitch="driven")
    assert ModelOptions(**asdict(o)) == o
    with pytest.raises(FlycasError, match="wing_pitch joint = 'free'"):
        ModelOptions(wing_pitch="free")


def test_pitch_phase_of_the_papers_waveform_is_its_phase_parameter():
    """delta_psi = arg Phi_1 - arg Psi_1 of eq 2.19 against eq 2.17 is the paper's wing_pitch_phase_deg (the first
    harmonic of tanh(C sin(wt - d)) has phase -d - 90 deg, that of asin(K sin wt) -90 deg), whatever C and K."""
    from flycas.pitch_analysis import pitch_phase_deg

    model = FlyModel.build(ModelOptions(aero=False))
    for d, C, K in ((72.4, 2.4, 0.7), (100.0, 0.5, 0.2), (-30.0, 5.0, 0.95)):
        prm = FlyParams().with_values(wing_pitch_phase_deg=d, wing_pitch_shape_C=C, stroke_shape_K=K)
        ts = np.arange(256) * prm.period / 256
        ang = np.array([[float(v) for v in model.wing_angles(t, prm.to_vector())] for t in ts])
        assert pitch_phase_deg(ang[:, 2], ang[:, 0]) == pytest.approx(d, abs=1e-9)


def test_added_mass_part_of_the_pitch_torque():
    """With the blade-element coefficients zero, the aerodynamic pitch torque is the added mass's alone:
    Q_aero = Q_added_mass at random states (and the split adds up to the hinge's couple)."""
    model = FlyModel.build(ModelOptions(n_span=8, wing_pitch="passive"))
    rng = np.random.default_rng(8)
    for _ in range(5):
        prm = pitch_params(rng).with_values(C_T=0.0, C_R=0.0, drag_A=0.0, drag_B=0.0)
        x, t = pitch_state(rng), rng.uniform(0, 5)
        Q = dict(zip(model.pitch_torques.name_out(), (np.asarray(v).ravel() for v in
                                                       model.pitch_torques(x, t, prm.to_vector()))))
        assert np.max(np.abs(Q["Q_added_mass"])) > 1e-6
        assert np.allclose(Q["Q_aero"], Q["Q_added_mass"], rtol=1e-12, atol=1e-18)
        assert np.allclose(Q["Q_inertial"] + Q["Q_aero"] + Q["Q_gravity"], Q["Q_hinge"], rtol=1e-12, atol=1e-18)
