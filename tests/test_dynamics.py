"""Multibody dynamics: conservation laws, work-energy, symmetry, the two solution routes, an independent model."""

import casadi as ca
import numpy as np
import pytest

from flycas.model import FlyModel, ModelOptions, long_to_full
from flycas.params import FlyParams, param_index, symbolic_vector
from flycas.free_flight import simulate

from .conftest import random_params, random_state
from .independent import fly_numpy as ref

NO_GRAVITY = FlyParams().with_values(gravity_m_s2=0.0)


def _traj_invariants(model, res):
    pv = res.params.to_vector()
    P, L = [], []
    for t, x in zip(res.t, res.states):
        Pl, Ll = model.momenta(x, t, pv)
        P.append(np.asarray(Pl).ravel())
        L.append(np.asarray(Ll).ravel())
    return np.array(P), np.array(L)


def test_momenta_conserved_without_gravity_and_loads(rigid_model):
    """Forced flapping, no gravity, no aerodynamics: P and L (about the lab origin) stay constant over 10 beats."""
    rng = np.random.default_rng(10)
    x0 = random_state(rng, scale_v=0.2, scale_w=0.05)
    prm = NO_GRAVITY.with_values(deviation_amplitude_deg=10.0, stroke_mean_deg=5.0)
    res = simulate(prm, beats=10, x0=x0, kind="3d", samples_per_beat=20, rtol=1e-13, atol=1e-15,
                   options=ModelOptions(aero=False))
    assert res.success
    P, L = _traj_invariants(rigid_model, res)
    drift_P = np.max(np.linalg.norm(P - P[0], axis=1)) / np.linalg.norm(P[0])
    drift_L = np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0])
    assert drift_P <= 1e-9, drift_P
    assert drift_L <= 1e-9, drift_L
    # and the motion is not trivial: the body is really shaken by the wings
    assert np.ptp(res.states[:, 3:6]) > 1e-3


def test_linear_momentum_rate_is_weight(rigid_model):
    """With gravity on (no aero), dP/dt = m_t g exactly, at random states (AD directional derivative)."""
    x, t, p = ca.SX.sym("x", 13), ca.SX.sym("t"), ca.SX.sym("p", rigid_model.n_p)
    P_lab, _ = rigid_model.momenta(x, t, p)
    dP = ca.jtimes(P_lab, x, rigid_model.rhs(x, t, p)) + ca.jacobian(P_lab, t)
    f = ca.Function("dP", [x, t, p], [dP])
    rng = np.random.default_rng(11)
    for _ in range(20):
        prm = random_params(rng)
        got = np.asarray(f(random_state(rng), rng.uniform(0, 5), prm.to_vector())).ravel()
        want = np.array([0, 0, -prm.total_mass * prm.aerodynamics.gravity])
        assert np.allclose(got, want, rtol=0, atol=1e-12 * np.linalg.norm(want))


def _energy_rate(model):
    x, t, p = ca.SX.sym("x", 13), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    kin, pot = model.energy(x, t, p)
    E = kin + pot
    dE = ca.jtimes(E, x, model.rhs(x, t, p)) + ca.jacobian(E, t)
    return ca.Function("dE", [x, t, p], [dE])


def test_work_energy_theorem(rigid_model):
    """d/dt (kinetic + potential) = power of the joint couples, sum tau_c . w_r, at random states (1e-9 rel)."""
    f = _energy_rate(rigid_model)
    rng = np.random.default_rng(12)
    for _ in range(30):
        prm = random_params(rng)
        x, t = random_state(rng), rng.uniform(0, 5)
        dE = float(f(x, t, prm.to_vector()))
        P = float(rigid_model.joint_power(x, t, prm.to_vector()))
        assert abs(dE - P) <= 1e-9 * abs(P), (dE, P)


def test_symmetric_flapping_stays_symmetric(model):
    """From a symmetric state, lateral velocity, roll and yaw stay zero (<= 1e-12) in the 3-D model."""
    x0 = np.asarray(long_to_full([0.0, 0.0, 0.3, 0.2, -0.1, 0.02])).ravel()
    res = simulate(FlyParams(), beats=5, x0=x0, kind="3d", samples_per_beat=20)
    assert res.success
    X = res.states
    lateral = np.max(np.abs(X[:, [1, 4, 7, 9, 10, 12]]))  # y, v_y, q1, q3, w_x, w_z
    assert lateral <= 1e-12, lateral
    assert np.ptp(X[:, 8]) > 1e-3  # pitch does change


def test_quaternion_norm_stays_unit_over_50_beats():
    rng = np.random.default_rng(13)
    x0 = random_state(rng, scale_v=0.1, scale_w=0.02)
    prm = FlyParams().with_values(deviation_amplitude_deg=8.0)
    res = simulate(prm, beats=50, x0=x0, kind="3d", samples_per_beat=4)
    assert res.success
    assert res.quaternion_norm_error <= 1e-10, res.quaternion_norm_error


@pytest.mark.parametrize("aero", [False, True])
def test_elimination_matches_full_linear_system(aero):
    """The 6x6 body system and the paper's full 30x30 A x = B give the same body accelerations.

    Both are backward-stable solves, so they agree to about cond(A) * machine epsilon; the bound used is
    10 cond(A) eps with cond(A) computed at each sample (typically 1e4-1e6: wing inertia ~1e-5 mg mm^2 beside
    unit constraint rows).
    """
    m = FlyModel.build(ModelOptions(aero=aero))
    rng = np.random.default_rng(14)
    for _ in range(20):
        prm, x, t = random_params(rng), random_state(rng), rng.uniform(0, 5)
        a1, b1 = (np.asarray(v).ravel() for v in m.accelerations(x, t, prm.to_vector()))
        js = [np.asarray(v).ravel() for v in m.joint_loads(x, t, prm.to_vector())]
        A = np.asarray(m.joint_system(x, t, prm.to_vector())[0])
        assert A.shape == (30, 30)
        tol = 10 * np.linalg.cond(A) * np.finfo(float).eps
        scale = np.linalg.norm(np.concatenate([a1, b1]))
        assert np.linalg.norm(np.concatenate([a1 - js[0], b1 - js[1]])) <= tol * scale


@pytest.mark.parametrize("aero", [False, True])
def test_joint_loads_of_the_elimination_match_the_full_system(aero):
    """F_c and tau_c from the 6x6 route (F_c = M_w a_w - m_w g - F0, tau_c = J_w beta_w + gyro - tau0 + d x F_c)
    against the paper's 30x30 system solved by pivoted LU, at random states (both backward stable: agreement to
    10 cond(A) eps of the load's magnitude; every term of tau_c, d x F_c included, is of that order or larger)."""
    m = FlyModel.build(ModelOptions(aero=aero))
    rng = np.random.default_rng(17)
    for _ in range(20):
        prm, x, t = random_params(rng), random_state(rng), rng.uniform(0, 5)
        pv = prm.to_vector()
        full = [np.asarray(v).ravel() for v in m.joint_loads(x, t, pv)][2:]
        elim = [np.asarray(v).ravel() for v in m.joint_loads_eliminated(x, t, pv)]
        tol = 10 * np.linalg.cond(np.asarray(m.joint_system(x, t, pv)[0])) * np.finfo(float).eps
        for name, a, b in zip(m.joint_loads_eliminated.name_out(), full, elim):
            assert np.linalg.norm(a - b) <= tol * np.linalg.norm(a), (name, a, b)


def _ref_dict(prm: FlyParams):
    return prm.to_dict()


def test_independent_numpy_implementation_rigid(rigid_model):
    """An independent NumPy model (full 30x30 system in lab components) gives the same accelerations."""
    rng = np.random.default_rng(15)
    worst = 0.0
    for _ in range(50):
        prm, x, t = random_params(rng), random_state(rng), rng.uniform(0, 5)
        a, b = (np.asarray(v).ravel() for v in rigid_model.accelerations(x, t, prm.to_vector()))
        ra, rb = ref.body_accelerations(x, t, _ref_dict(prm), aero=False)
        err = np.linalg.norm(np.concatenate([a - ra, b - rb])) / np.linalg.norm(np.concatenate([ra, rb]))
        worst = max(worst, err)
    assert worst <= 1e-10, worst


def test_joint_loads_match_independent(rigid_model):
    rng = np.random.default_rng(16)
    for _ in range(10):
        prm, x, t = random_params(rng), random_state(rng), rng.uniform(0, 5)
        js = [np.asarray(v).ravel() for v in rigid_model.joint_loads(x, t, prm.to_vector())]
        r = ref.joint_loads(x, t, _ref_dict(prm), aero=False)
        for k, key in [(2, "F_right"), (3, "tau_right"), (4, "F_left"), (5, "tau_left")]:
            assert np.allclose(js[k], r[key], rtol=1e-9, atol=1e-12 * np.linalg.norm(r[key]) + 1e-18), key


@pytest.mark.parametrize("name", ["hinge_height_mm", "stroke_amplitude_deg"])
def test_jacobian_wrt_symbolic_parameter(model, name):
    """The exported RHS differentiates w.r.t. a symbolic parameter; AD matches a central difference (1e-6)."""
    prm = FlyParams()
    pv, z = symbolic_vector(prm, [name])
    x = ca.SX.sym("x", 13)
    t = ca.SX.sym("t")
    J = ca.Function("J", [x, t, z], [ca.jacobian(model.rhs(x, t, pv), z)])
    rng = np.random.default_rng(17)
    i = param_index(name)
    for _ in range(5):
        xs, ts = random_state(rng), rng.uniform(0, 4)
        z0 = prm.to_vector()[i]
        got = np.asarray(J(xs, ts, z0)).ravel()
        h = 1e-6 * max(1.0, abs(z0))
        pp, pm = prm.to_vector(), prm.to_vector()
        pp[i] += h
        pm[i] -= h
        fd = (np.asarray(model.rhs(xs, ts, pp)) - np.asarray(model.rhs(xs, ts, pm))).ravel() / (2 * h)
        assert np.linalg.norm(got - fd) <= 1e-6 * max(np.linalg.norm(got), 1e-12)
        assert np.linalg.norm(got) > 0
