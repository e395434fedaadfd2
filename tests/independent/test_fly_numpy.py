"""Tests of the independent NumPy reference model (fly_numpy.py) against shared/design/reference_rhs.json,
the paper's added-mass values, and mechanical laws (momentum conservation, energy-work balance)."""

import json
import pathlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from . import fly_numpy as fly

REF_PATH = pathlib.Path(__file__).resolve().parents[1] / "data" / "reference_rhs.json"
REF = json.loads(REF_PATH.read_text())
SAMPLES = REF["samples"]
IDS = [f"{s['case']}@{s['t_ms']}" for s in SAMPLES]


def rel(x, y):
    return np.linalg.norm(np.asarray(x) - np.asarray(y)) / np.linalg.norm(y)


# ------------------------------------------------------------------------------------------------ reference

@pytest.mark.parametrize("sample", SAMPLES, ids=IDS)
def test_rhs_matches_reference_converged(sample):
    """Converged span integral (n_span=None) reproduces every reference dstate to 1e-9 relative."""
    d = fly.rhs3d(sample["state"], sample["t_ms"], n_span=None)
    err = rel(d, sample["dstate"])
    print(f"{sample['case']} t={sample['t_ms']}: rel err {err:.2e}")
    assert err <= 1e-9


@pytest.mark.parametrize("sample", SAMPLES, ids=IDS)
def test_midpoint_rule_converges_to_quad(sample):
    """The fixed midpoint rule in theta (xi = -a cos theta) matches the adaptive integral to 1e-10 at
    n_span = 256 (it converges as n^-4, see test_midpoint_rate), and the reference to 1e-9."""
    d_inf = fly.rhs3d(sample["state"], sample["t_ms"], n_span=None)
    d_256 = fly.rhs3d(sample["state"], sample["t_ms"], n_span=256)
    assert rel(d_256, d_inf) <= 1e-10
    assert rel(d_256, sample["dstate"]) <= 1e-9


def test_midpoint_rate():
    """Midpoint-in-theta error falls as n^-4 (the C_R c(xi)^2 term is |sin theta|^3, not smooth-periodic);
    without rotational lift (C_R = 0) it is spectral."""
    s = SAMPLES[2]
    d_inf = fly.rhs3d(s["state"], s["t_ms"])
    e64 = rel(fly.rhs3d(s["state"], s["t_ms"], n_span=64), d_inf)
    e128 = rel(fly.rhs3d(s["state"], s["t_ms"], n_span=128), d_inf)
    assert 12 < e64 / e128 < 20
    p0 = {"C_R": 0.0}
    d0 = fly.rhs3d(s["state"], s["t_ms"], p0)
    assert rel(fly.rhs3d(s["state"], s["t_ms"], p0, n_span=12), d0) < 1e-13


@pytest.mark.parametrize("sample", [s for s in SAMPLES if "phi" in s], ids=[i for i, s in zip(IDS, SAMPLES)
                                                                             if "phi" in s])
def test_wing_angles_match_reference(sample):
    ang = fly.wing_angles(sample["t_ms"])
    for k in ("phi", "dphi", "ddphi", "psi", "dpsi", "ddpsi"):
        assert ang[k] == pytest.approx(sample[k], rel=1e-12, abs=1e-13), k


def test_wing_angle_derivatives_finite_difference():
    """Analytic derivatives vs central differences, with deviation switched on (the reference has theta = 0)."""
    p = {"deviation_amplitude_deg": 12.0, "deviation_mean_deg": 3.0, "deviation_phase_deg": 40.0,
         "deviation_harmonic_N": 2, "stroke_mean_deg": 5.0}
    h = 1e-5
    for t in (0.0, 0.37, 1.1, 2.9):
        a, ap, am = (fly.wing_angles(t + d, p) for d in (0.0, h, -h))
        for x in ("phi", "theta", "psi"):
            assert a["d" + x] == pytest.approx((ap[x] - am[x]) / (2 * h), rel=1e-8, abs=1e-9)
            assert a["dd" + x] == pytest.approx((ap["d" + x] - am["d" + x]) / (2 * h), rel=1e-7, abs=1e-8)


@pytest.mark.parametrize("side", ["right", "left"])
def test_relative_angular_velocity_finite_difference(side):
    """omega_r from the closed form equals the angular velocity of the frame [s, c, n] (skew(R' R^T)),
    and d omega_r/dt its time derivative; the frame is right-handed orthonormal."""
    p = {"deviation_amplitude_deg": 15.0, "deviation_phase_deg": 30.0}
    h = 1e-5
    for t in (0.2, 1.3, 3.3):
        frames = [np.column_stack(fly.wing_frame_body(t + d, p, side)[:3]) for d in (-h, 0.0, h)]
        R = frames[1]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-14) and np.linalg.det(R) == pytest.approx(1.0)
        W = (frames[2] - frames[0]) / (2 * h) @ R.T
        om_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        _, _, _, om, dom = fly.wing_frame_body(t, p, side)
        assert np.allclose(om, om_fd, rtol=1e-8, atol=1e-8)
        om_p, om_m = (fly.wing_frame_body(t + d, p, side)[3] for d in (h, -h))
        assert np.allclose(dom, (om_p - om_m) / (2 * h), rtol=1e-7, atol=1e-7)


def test_planar_states_stay_planar():
    """Symmetric flapping: lateral velocity, roll and yaw rates have zero derivative in the planar samples."""
    for s in SAMPLES:
        if s["case"] == "generic_planar":
            d = fly.rhs3d(s["state"], s["t_ms"])
            assert np.allclose(d[[1, 4, 7, 9, 10, 12]], 0.0, atol=1e-14)


# ------------------------------------------------------------------------------------------------ added mass

def test_added_mass_model_wing():
    m33, m44, m55 = fly.added_mass_coefficients()
    assert m33 == pytest.approx(1.118e-3, rel=1e-3)
    assert m44 == pytest.approx(3.2e-5, rel=1e-2)
    assert m55 == pytest.approx(1.77e-4, rel=1e-2)
    assert m33 / fly.DEFAULTS["wing_mass_mg"] == pytest.approx(0.31, abs=0.005)


def test_added_mass_circular_disc_limit():
    """b -> a: m33 -> (8/3) rho a^3 (circular disc), m44 = m55 -> (16/45) rho a^5."""
    p = {"wing_span_mm": 2.0, "wing_chord_mm": 2.0 * (1 - 1e-7)}
    m33, m44, m55 = fly.added_mass_coefficients(p)
    rho = 1.293e-3
    assert m33 == pytest.approx(8 / 3 * rho, rel=1e-6)
    assert m44 == pytest.approx(16 / 45 * rho, rel=1e-5)
    assert m55 == pytest.approx(16 / 45 * rho, rel=1e-5)


# ------------------------------------------------------------------------------------------------ aerodynamics

def test_blade_element_laws():
    """Lift perpendicular to u and upward for a plate moving horizontally with its leading edge raised;
    drag along -u; a pitch rate that raises the leading edge further increases the lift (Kramer)."""
    s = np.array([0.0, -1.0, 0.0])
    alpha = np.radians(30)
    # moving +x; the leading edge is at -c, so -c should point forward and up
    c = -np.array([np.cos(alpha), 0.0, np.sin(alpha)])
    v = np.array([1.0, 0.0, 0.0])
    F, _ = fly.blade_element_loads(v, np.zeros(3), s, c, n_span=64)
    assert F[2] > 0
    p_nolift = {"C_T": 0.0, "C_R": 0.0}
    FD, _ = fly.blade_element_loads(v, np.zeros(3), s, c, p_nolift, n_span=64)
    assert np.allclose(np.cross(FD, v), 0.0, atol=1e-15) and FD @ v < 0
    FL = F - FD
    assert abs(FL @ v) < 1e-15 * np.linalg.norm(FL)
    # nose-up rotation: leading edge (-c) rotates upward: omega along +s x ... check sign via d(-c)/dt . z > 0
    om = 0.5 * s if np.cross(0.5 * s, -c)[2] > 0 else -0.5 * s
    F2, _ = fly.blade_element_loads(v, om, s, c, n_span=64)
    assert F2[2] > F[2]


def test_blade_element_invariant_under_flipping_axes():
    rng = np.random.default_rng(1)
    v, om = rng.normal(size=3), rng.normal(size=3)
    s = rng.normal(size=3)
    s /= np.linalg.norm(s)
    c = np.cross(s, rng.normal(size=3))
    c /= np.linalg.norm(c)
    F, T = fly.blade_element_loads(v, om, s, c, n_span=50)
    for s2, c2 in ((s, -c), (-s, c), (-s, -c)):
        F2, T2 = fly.blade_element_loads(v, om, s2, c2, n_span=50)
        assert np.allclose(F2, F, rtol=1e-13, atol=1e-16) and np.allclose(T2, T, rtol=1e-13, atol=1e-16)


# ------------------------------------------------------------------------------------------------ mechanics

STATE3D = np.array(SAMPLES[-1]["state"], float)


def _integrate(fun, y0, t0, t1):
    sol = solve_ivp(fun, (t0, t1), y0, method="DOP853", rtol=1e-12, atol=1e-14)
    assert sol.success
    return sol.y[:, -1]


def test_momentum_conserved_without_gravity_and_air():
    """No gravity, no aerodynamics: total linear and angular momentum (about the lab origin) of body + wings
    are constant over a wing beat, although the wings are driven — the joint loads are internal."""
    p = {"gravity_m_s2": 0.0}
    t0, t1 = 0.3, 4.3
    y1 = _integrate(lambda t, y: fly.rhs3d(y, t, p, aero=False), STATE3D, t0, t1)
    e0, e1 = fly.energy_and_momenta(STATE3D, t0, p), fly.energy_and_momenta(y1, t1, p)
    for k in ("linear_momentum", "angular_momentum"):
        assert np.linalg.norm(e1[k] - e0[k]) <= 1e-9 * np.linalg.norm(e0[k]), k
    assert abs(e1["kinetic"] - e0["kinetic"]) > 1e-6 * e0["kinetic"]     # energy is not conserved: motors work


def test_momentum_balance_with_gravity():
    """With gravity: P(t1) - P(t0) = m_t g (t1 - t0)."""
    p = {}
    t0, t1 = 0.3, 2.3
    y1 = _integrate(lambda t, y: fly.rhs3d(y, t, p, aero=False), STATE3D, t0, t1)
    dP = fly.energy_and_momenta(y1, t1)["linear_momentum"] - fly.energy_and_momenta(STATE3D, t0)["linear_momentum"]
    m_t = fly.DEFAULTS["body_mass_mg"] + 2 * fly.DEFAULTS["wing_mass_mg"]
    assert np.allclose(dP, [0.0, 0.0, -m_t * 9.81e-3 * (t1 - t0)], rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("aero", [False, True])
def test_energy_work_balance(aero):
    """E(t1) - E(t0) = work of the joint couples tau_c . omega_r (+ lift/drag power on the wings).
    The joint forces do no net work (both ends of the hinge move together)."""
    p = {}
    n_span = 24

    def power(y, t):
        x, kin = fly.solve_full_system(y, t, p, aero=aero, added_mass=False, n_span=n_span)
        P = 0.0
        for i, side in enumerate(("right", "left")):
            wg = kin["wings"][side]
            tau_c = x[6 + 12 * i + 9:6 + 12 * i + 12]
            P += tau_c @ (wg["om_w"] - kin["om_b"])
            if aero:
                F, T = fly.blade_element_loads(wg["v_w"], wg["om_w"], wg["s"], wg["c"], p, n_span)
                P += F @ wg["v_w"] + T @ wg["om_w"]
        return P

    def f(t, y):
        return np.append(fly.rhs3d(y[:13], t, p, aero=aero, added_mass=False, n_span=n_span), power(y[:13], t))

    t0, t1 = 0.3, 1.3
    y1 = _integrate(f, np.append(STATE3D, 0.0), t0, t1)
    E0, E1 = fly.energy_and_momenta(STATE3D, t0, p)["total"], fly.energy_and_momenta(y1[:13], t1, p)["total"]
    assert E1 - E0 == pytest.approx(y1[13], rel=1e-8, abs=1e-14)


def test_outputs_in_body_components_consistent():
    """body_accelerations and joint_loads agree with rhs3d and the body's Newton-Euler equations."""
    s = SAMPLES[-1]
    st = np.array(s["state"])
    a_b, beta_b = fly.body_accelerations(st, s["t_ms"], n_span=64)
    d = fly.rhs3d(st, s["t_ms"], n_span=64)
    assert np.allclose(d[10:13], beta_b, rtol=1e-14, atol=1e-17)
    assert np.allclose(d[3:6], a_b - np.cross(st[10:13], st[3:6]), rtol=1e-13, atol=1e-17)
    J = fly.joint_loads(st, s["t_ms"], n_span=64)
    m_b = fly.DEFAULTS["body_mass_mg"]
    R = fly.quat_to_matrix(st[6:10])
    g_B = R.T @ np.array([0.0, 0.0, -9.81e-3])
    assert np.allclose(m_b * a_b, m_b * g_B - J["F_right"] - J["F_left"], rtol=1e-12, atol=1e-16)
    I_b = fly.ellipsoid_inertia(m_b, (0.6, 0.6, 1.2))
    om = st[10:13]
    h, y = 1.0, 0.36
    moment = sum(J["tau_" + k] + np.cross(r, J["F_" + k]) for k, r in
                 (("right", np.array([0, -y, h])), ("left", np.array([0, y, h]))))
    assert np.allclose(I_b @ beta_b + np.cross(om, I_b @ om), -moment, rtol=1e-12, atol=1e-16)


def test_unknown_parameter_rejected():
    with pytest.raises(KeyError):
        fly.rhs3d(STATE3D, 0.0, {"hinge_hieght_mm": 1.0})
