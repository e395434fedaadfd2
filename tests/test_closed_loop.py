"""The closed-loop map of flycas.control.closed_loop, fast: the augmented matrix against hand-built matrices and the
delayed PID law stepped directly, its spectrum against NumPy and closed forms, and the orbit plumbing
(grid, linearisation, ControlledOrbit, solve_controlled_orbit) on one coarse orbit.

The slow cross-checks against the nonlinear fly (the independent delay line, simulations, the CLI) are in
tests/test_control.py and tests/test_control3d.py."""

import dataclasses
import json
import math
import types

import numpy as np
import pytest

from flycas.control import Controller, closed_loop, controlled_orbit, orbit_linearisation, solve_controlled_orbit
from flycas.control.beat_map import BeatLinearisation, uniform_grid
from flycas.control.closed_loop import (augmented_matrix, closed_loop_matrix, closed_loop_multipliers,
                                        closed_loop_state_names, orbit_grid)
from flycas.control.controller import ControlLaw
from flycas.errors import FlycasError
from flycas.orbit import PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.periodic import MultipleShooting

VM = "vm"
COARSE = MultipleShooting(intervals=10, steps=4)  # 40 RK4 steps per beat: multipliers within 1e-5 of 20 x 8
# 80 deg stroke amplitude near the hinge height of fastest ascent: open-loop unstable (max |mu| 1.14), and stable
# with these gains (max |mu| 0.98), as in tests/test_control.py
ASCENT = PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=80, hinge_height_mm=0.8479))
GAINS = dict(gain_pitch=0.41, gain_pitch_rate=19.5)
_C = np.zeros((3, 4))
_C[[0, 1, 2], [2, 3, 0]] = 1.0  # the sensed (theta_b, omega_y, v_x) of the state (v_x, v_z, theta_b, omega_y)


@pytest.fixture(scope="module")
def coarse():
    """The ascent orbit on a coarse multiple-shooting mesh, CasADi VM (no compilation)."""
    o = solve_orbit(ASCENT, COARSE, backend=VM)
    assert o.success and o.max_abs_multiplier > 1.1
    return o


def _lin(A, B0, B1, H=None, G0=None, G1=None, phase=0.0, offset=0.0, period=4.0):
    z = np.zeros(4)
    return BeatLinearisation(np.asarray(A, float), np.asarray(B0, float), np.asarray(B1, float),
                             np.eye(4) if H is None else H, z if G0 is None else G0, z if G1 is None else G1,
                             z, z, phase, offset, period, 8, 0.0, "stroke_mean")


# --- the augmented matrix, entry by entry: scalar loops written out from the module docstring ------------------------
A_, B0_, B1_, H_, G0_, G1_, K_, KI_, T_ = 0.9, 0.3, 0.7, 1.1, 0.13, 0.17, 0.5, 0.23, 2.5


def test_scalar_loop_without_delay_or_integrator_is_the_two_by_two_of_the_law():
    """d = 0, K_I = 0: x = (s, u_{k-1}), u_k = K H s_k, s_{k+1} = A s + B0 u_{k-1} + B1 u_k (scalars given as such)."""
    M = augmented_matrix(A_, B0_, B1_, H_, G0_, G1_, K_, 0.0, 0, T_)
    assert M == pytest.approx(np.array([[A_ + B1_ * K_ * H_, B0_], [K_ * H_, 0.0]]), rel=1e-15, abs=0)


def test_scalar_loop_with_integrator_adds_the_rectangle_rule_state():
    """d = 0 with K_I: x = (s, E, u_{k-1}), u_k = (K + T K_I) H s + K_I E, E_{k+1} = E + T H s."""
    M = augmented_matrix(A_, B0_, B1_, H_, G0_, G1_, K_, KI_, 0, T_)
    ke = (K_ + T_ * KI_) * H_
    expected = [[A_ + B1_ * ke, B1_ * KI_, B0_],
                [T_ * H_, 1.0, 0.0],
                [ke, KI_, 0.0]]
    assert M == pytest.approx(np.array(expected), rel=1e-15, abs=0)


def test_scalar_loop_with_two_beats_of_delay_is_the_hand_built_delay_line():
    """d = 2 with K_I: x = (s, E, y_{k-1}, y_{k-2}, u_{k-1}); u_k = (K + T K_I) y_{k-2} + K_I E, the sensed
    y_k = H s + G0 u_{k-1} + G1 u_k enters the line and y_{k-1} moves down it."""
    M = augmented_matrix(A_, B0_, B1_, H_, G0_, G1_, K_, KI_, 2, T_)
    ke = K_ + T_ * KI_
    expected = [[A_, B1_ * KI_, 0.0, B1_ * ke, B0_],
                [0.0, 1.0, 0.0, T_, 0.0],
                [H_, G1_ * KI_, 0.0, G1_ * ke, G0_],
                [0.0, 0.0, 1.0, 0.0, 0.0],
                [0.0, KI_, 0.0, ke, 0.0]]
    assert M == pytest.approx(np.array(expected), rel=1e-15, abs=0)


# --- the augmented matrix against the law stepped directly (any shapes) ---------------------------------------------
def _step_delayed_law(A, B0, B1, H, G0, G1, K, K_I, d, T, s, E, queue, u_prev):
    """One beat of the delayed PID loop written out from closed_loop's module docstring (no augmented matrix):
    u_k = K y_{k-d} + K_I (E_k + T y_{k-d}), E_{k+1} = E_k + T y_{k-d}, s_{k+1} = A s_k + B0 u_{k-1} + B1 u_k and the
    sensed y_k = H s_k + G0 u_{k-1} + G1 u_k joining the queue (y_{k-1}, ..., y_{k-d}); d = 0 senses y_k = H s_k."""
    y_old = H @ s if d == 0 else queue[-1]
    u = K @ y_old + K_I @ (E + T * y_old)
    E_next = E + T * y_old
    s_next = A @ s + B0 @ u_prev + B1 @ u
    queue = [H @ s + G0 @ u_prev + G1 @ u] + queue[:-1] if d else []
    return s_next, E_next, queue, u


def _check_steps(A, B0, B1, H, G0, G1, K, K_I, d, T, rng, beats=5):
    """x_{k+1} = M x_k over ``beats`` beats from a random x_0, against :func:`_step_delayed_law`; the integrator
    entries are those of the sensed quantities with a nonzero column of K_I."""
    n, m, ny = A.shape[0], B0.shape[1], H.shape[0]
    integ = [c for c in range(ny) if np.any(K_I[:, c] != 0)]
    M = augmented_matrix(A, B0, B1, H, G0, G1, K, K_I, d, T)
    assert M.shape == (n + len(integ) + ny * d + m,) * 2
    s, E, u = rng.normal(size=n), rng.normal(size=ny), rng.normal(size=m)
    queue = [rng.normal(size=ny) for _ in range(d)]
    E[[c for c in range(ny) if c not in integ]] = 0.0  # not states: their K_I columns are zero, so they never act
    x = np.concatenate([s, E[integ], *queue, u])
    for _ in range(beats):
        s, E, queue, u = _step_delayed_law(A, B0, B1, H, G0, G1, K, K_I, d, T, s, E, queue, u)
        x = M @ x
        direct = np.concatenate([s, E[integ], *queue, u])
        assert x == pytest.approx(direct, rel=1e-12, abs=1e-12 * np.max(np.abs(direct)))


def _random_loop(rng, n, m, ny):
    """Random A (n, n), B0, B1 (n, m), H (ny, n), G0, G1 (ny, m) and gains K (m, ny)."""
    A, B0, B1 = rng.normal(size=(n, n)) / 2, rng.normal(size=(n, m)), rng.normal(size=(n, m))
    H, G0, G1 = rng.normal(size=(ny, n)), rng.normal(size=(ny, m)), rng.normal(size=(ny, m))
    return A, B0, B1, H, G0, G1, rng.normal(size=(m, ny))


@pytest.mark.parametrize("d", [0, 1, 3])
def test_augmented_matrix_steps_the_delayed_pid_loop_exactly(d):
    """x_{k+1} = M x_k on x = (s, E, y_{k-1}, ..., y_{k-d}, u_{k-1}) for random A, B, H, G, K and a K_I with one zero
    column (so one integrator state), over five beats, against the law stepped directly: equal to round-off."""
    rng = np.random.default_rng(7 + d)
    n, m, ny, T = 3, 2, 2, 0.7
    A, B0, B1, H, G0, G1, K = _random_loop(rng, n, m, ny)
    K_I = np.zeros((m, ny))
    K_I[:, 0] = rng.normal(size=m)  # integrates y_0 only
    _check_steps(A, B0, B1, H, G0, G1, K, K_I, d, T, rng)


@pytest.mark.parametrize("d", [0, 2])
def test_integrators_of_later_sensed_quantities_and_partly_zero_gain_columns(d):
    """Integrators on sensed quantities 1 and 3 of three (not the first, so an integrator's index j differs from its
    quantity's c), one of them driving only one of two actuators (a K_I column with a zero entry is still an
    integrator), n = 4 states, m = 2 actuators: the matrix steps the law exactly."""
    rng = np.random.default_rng(31 + d)
    n, m, ny, T = 4, 2, 3, 1.3
    A, B0, B1, H, G0, G1, K = _random_loop(rng, n, m, ny)
    K_I = np.zeros((m, ny))
    K_I[:, 1] = rng.normal(size=m)
    K_I[1, 2] = 0.4  # the actuator 0 does not integrate quantity 2, the actuator 1 does
    M = augmented_matrix(A, B0, B1, H, G0, G1, K, K_I, d, T)
    assert M.shape == (n + 2 + ny * d + m,) * 2
    _check_steps(A, B0, B1, H, G0, G1, K, K_I, d, T, rng)


@pytest.mark.parametrize("d", [0, 1, 2])
def test_zero_gains_leave_the_open_loop_spectrum_and_zeros_of_the_delay_line(d):
    """K = K_I = 0: the matrix is block triangular, its eigenvalues those of A and ny d + m zeros (NumPy's eigvals of
    A on the same data), whatever H and G."""
    rng = np.random.default_rng(3 + d)
    n, m, ny = 4, 2, 3
    A = rng.normal(size=(n, n))
    args = [rng.normal(size=s) for s in ((n, m), (n, m), (ny, n), (ny, m), (ny, m))]
    M = augmented_matrix(A, *args, np.zeros((m, ny)), np.zeros((m, ny)), d, 3.0)
    assert M.shape == (n + ny * d + m,) * 2
    w = np.linalg.eigvals(M)
    w = w[np.argsort(-np.abs(w))]
    mu = np.linalg.eigvals(A)
    assert np.sort_complex(w[:n]) == pytest.approx(np.sort_complex(mu), abs=1e-12)
    assert np.abs(w[n:]) == pytest.approx(np.zeros(ny * d + m), abs=1e-6)  # a defective zero: round-off ** (1/size)


# --- the longitudinal law on a linearisation ------------------------------------------------------------------------
@pytest.mark.parametrize("d, offset", [(0, 0.0), (1, 0.5), (2, 0.75)])
def test_closed_loop_matrix_senses_theta_omega_and_vx_of_the_sensed_state(d, offset):
    """closed_loop_matrix of a random linearisation and law (gains on theta_b, omega_y, v_x, an integral gain):
    the augmented matrix of the law on y = C z, C picking (theta_b, omega_y, v_x) = entries (2, 3, 0) of the
    state, the integrator on theta_b, T the linearisation's period -- stepped directly as in the docstring."""
    rng = np.random.default_rng(11 + d)
    A = rng.normal(size=(4, 4)) / 2
    B0, B1, G0, G1 = (rng.normal(size=4) for _ in range(4))
    H = np.eye(4) if d == 0 else rng.normal(size=(4, 4))
    lin = _lin(A, B0, B1, H, G0, G1, phase=0.25 if d else 0.0, offset=offset, period=4.5)
    law = ControlLaw((0.3, 7.0, -0.2), 0.05, d, offset, 0.25 if d else 0.0)
    M = closed_loop_matrix(lin, law)
    assert M.shape == (4 + 1 + 3 * d + 1,) * 2
    K_I = np.array([[0.05, 0.0, 0.0]])
    _check_steps(A, B0[:, None], B1[:, None], _C @ H, (_C @ G0)[:, None], (_C @ G1)[:, None],
                 np.array([[0.3, 7.0, -0.2]]), K_I, d, 4.5, rng)


def test_closed_loop_matrix_refuses_a_linearisation_at_other_timing_and_names_both():
    """The linearisation must be at the law's actuation phase and sensing offset (each alone is refused, naming the
    linearisation's and the law's values); one equal to round-off is accepted."""
    z = np.zeros(4)
    law = ControlLaw((0.3, 0.0, 0.0), 0.0, 2, 0.7, 0.3)
    with pytest.raises(FlycasError, match=r"actuation phase 0\.5 / sensing offset 0\.7, the law needs 0\.3 / 0\.7"):
        closed_loop_matrix(_lin(np.eye(4), z, z, phase=0.5, offset=0.7), law)
    with pytest.raises(FlycasError, match=r"actuation phase 0\.3 / sensing offset 0\.5, the law needs 0\.3 / 0\.7"):
        closed_loop_matrix(_lin(np.eye(4), z, z, phase=0.3, offset=0.5), law)
    # 0.1 + 0.2 is 0.3 + 5.6e-17: a phase computed another way
    M = closed_loop_matrix(_lin(np.eye(4), z, z, phase=0.1 + 0.2, offset=0.7 - 1e-16), law)
    assert M.shape == (11, 11)


def test_state_names_label_the_matrix_entries():
    """The augmented state's names (module docstring) for L = 2 with an integrator: the entry named theta_b[k-1] is
    fed theta_b = s[2], omega_y[k-1] s[3], v_x[k-1] s[0]; the integral row keeps itself and the last entry is
    u[k-1]; a law without K_I and delay is (s, u[k-1])."""
    law = Controller(gain_pitch=0.3, gain_pitch_integral=0.01, latency_beats=2).law()
    names = closed_loop_state_names(law)
    assert names == ["v_x", "v_z", "theta_b", "omega_y", "integral_theta_b", "theta_b[k-1]", "omega_y[k-1]",
                     "v_x[k-1]", "theta_b[k-2]", "omega_y[k-2]", "v_x[k-2]", "u[k-1]"]
    z = np.zeros(4)
    M = closed_loop_matrix(_lin(np.eye(4) * 0.5, z + 1.0, z + 2.0), law)
    assert M.shape == (len(names),) * 2
    for q, i in (("theta_b", 2), ("omega_y", 3), ("v_x", 0)):
        assert np.array_equal(M[names.index(f"{q}[k-1]"), :4], np.eye(4)[i])
    assert M[4, 4] == 1.0 and M[-1, names.index("theta_b[k-2]")] == pytest.approx(law.K[0] + 4.0 * law.K_I)
    no_delay = Controller(gain_pitch=0.3, latency_beats=0).law()
    assert closed_loop_state_names(no_delay) == ["v_x", "v_z", "theta_b", "omega_y", "u[k-1]"]


def test_multipliers_are_sorted_by_modulus_then_imaginary_part_with_their_eigenvectors():
    """Zero gains, L = 1: the eigenvalues of a block-diagonal A of known spectrum (-2, 1 +- i, 0.5), sorted by
    decreasing modulus and, at equal modulus, decreasing imaginary part, then the delay line's 4 zeros; each
    column of V an eigenvector of the matrix (M v = mu v)."""
    A = np.zeros((4, 4))
    A[0, 0], A[1:3, 1:3], A[3, 3] = -2.0, [[1.0, -1.0], [1.0, 1.0]], 0.5
    z = np.zeros(4)
    law = ControlLaw((0.0, 0.0, 0.0), 0.0, 1, 0.0, 0.0)
    lin = _lin(A, z + 1.0, z + 2.0, np.eye(4) * 3.0, z + 1.0, z + 1.0)
    mu, V = closed_loop_multipliers(lin, law)
    assert mu[:4] == pytest.approx([-2.0, 1 + 1j, 1 - 1j, 0.5], abs=1e-14)
    assert np.abs(mu[4:]) == pytest.approx(np.zeros(4), abs=1e-6)
    M = closed_loop_matrix(lin, law)
    assert V.shape == M.shape
    for j in range(4):
        assert M @ V[:, j] == pytest.approx(mu[j] * V[:, j], abs=1e-13)


def test_velocity_feedback_multipliers_are_the_roots_of_the_closed_loop_quadratic():
    """A diagonal A, the actuator acting on v_x only, gain K_v on v_x only, L = 0: v_x and u_{k-1} close a loop of
    their own, (v, u)_{k+1} = [[a + b1 K_v, b0], [K_v, 0]] (v, u)_k, whose multipliers are the roots of
    mu^2 - (a + b1 K_v) mu - b0 K_v (np.roots); the other states keep their own (0.3, 0.2, -0.1)."""
    a, b0, b1, kv = 0.8, 0.6, -0.9, 1.7
    lin = _lin(np.diag([a, 0.3, 0.2, -0.1]), [b0, 0, 0, 0], [b1, 0, 0, 0])
    mu, _ = closed_loop_multipliers(lin, ControlLaw((0.0, 0.0, kv), 0.0, 0, 0.0, 0.0))
    roots = np.roots([1.0, -(a + b1 * kv), -b0 * kv])
    expected = np.r_[roots, 0.3, 0.2, -0.1]
    assert mu == pytest.approx(expected[np.lexsort((-expected.imag, -np.abs(expected)))], abs=1e-14)


# --- the orbit's grid and linearisation -----------------------------------------------------------------------------
def test_orbit_grid_is_the_transcriptions_own_rk4_grid_or_a_uniform_one(coarse):
    """Multiple shooting 10 x 4: its own 40 equal steps; ``steps`` = 12: 12 equal steps; collocation on 7 intervals:
    ceil(200 / 7) = 29 equal steps per interval (about 200 per beat); no transcription (a loaded orbit without one):
    200 equal steps."""
    assert orbit_grid(coarse) == pytest.approx(np.arange(40) / 40, abs=1e-15)
    assert np.array_equal(orbit_grid(coarse, 12), np.arange(12) / 12)
    colloc = types.SimpleNamespace(transcription={"type": "Collocation", "intervals": 7, "degree": 3, "mesh": None})
    assert orbit_grid(colloc) == pytest.approx(np.arange(7 * 29) / (7 * 29), abs=1e-15)
    assert np.array_equal(orbit_grid(types.SimpleNamespace(transcription={})), np.arange(200) / 200)


def test_orbit_linearisation_asks_for_the_controllers_actuator_timing_pause_grid_and_backend(coarse, monkeypatch):
    """orbit_linearisation linearises the controller's actuated family about the orbit's own state and parameters,
    at the law's actuation phase and sensing offset (L = 1.25: 0.25 and 0.75), with the pause's centre and
    half-width in radians, wrapping the orbit's own kinematics family, on the orbit's grid, with the backend asked
    for (through controlled_orbit too) or else the orbit's own; once per content (a second controller differing
    only in its gains reuses the result)."""
    calls = []
    real = closed_loop.linearise_beat

    def spy(s0, params, model, kinematics, tau_a, offset, **kw):
        calls.append(dict(s0=s0, params=params, model=model, kinematics=kinematics, tau_a=tau_a, offset=offset, **kw))
        if kinematics.base != coarse.model_options.kinematics:
            return None  # a family without an orbit here: only the request is checked
        return real(s0, params, model, kinematics, tau_a, offset, **{**kw, "backend": VM})  # VM: nothing to compile

    monkeypatch.setattr(closed_loop, "linearise_beat", spy)
    closed_loop._cached_linearisation.cache_clear()
    try:
        c = Controller(actuator="pause", latency_beats=1.25, pause_phase_deg=120.0, pause_width_deg=20.0)
        orbit = dataclasses.replace(coarse, backend="c")
        lin = orbit_linearisation(orbit, c, backend=VM)
        assert orbit_linearisation(orbit, c.with_values(controller_gain_pitch=0.2), backend=VM) is lin
        assert controlled_orbit(orbit, c.with_values(controller_gain_pitch=0.2), backend=VM).linearisation is lin
        orbit_linearisation(orbit, c)
        orbit_linearisation(orbit, c, steps=12, backend=VM)
        fourier = dataclasses.replace(coarse, model={**coarse.model, "kinematics": {"family": "fourier"}})
        orbit_linearisation(fourier, c, backend=VM)
    finally:
        closed_loop._cached_linearisation.cache_clear()
    assert len(calls) == 4
    first, default, uniform, other = calls
    assert other["kinematics"].base == fourier.model_options.kinematics and other["kinematics"].actuator == "pause"
    assert np.array_equal(first["s0"], coarse.s0) and first["params"] == coarse.params
    assert first["model"] == coarse.model_options
    assert first["kinematics"].actuator == "pause" and first["kinematics"].base == coarse.model_options.kinematics
    assert (first["tau_a"], first["offset"]) == (0.25, 0.75) == (lin.actuation_phase, lin.sensing_offset)
    assert first["pause_phase"] == pytest.approx(math.radians(120.0), rel=1e-15)
    assert first["pause_half_width"] == pytest.approx(math.radians(20.0), rel=1e-15)
    assert np.array_equal(first["grid"], orbit_grid(coarse)) and np.array_equal(uniform["grid"], uniform_grid(12))
    assert (first["backend"], default["backend"], uniform["backend"]) == (VM, "c", VM)


# --- ControlledOrbit ------------------------------------------------------------------------------------------------
def test_controlled_orbit_carries_the_orbit_and_the_closed_loops_spectrum(coarse):
    """controlled_orbit on the coarse orbit, L = 1.25 with an integrator: every field of the orbit kept, the
    multipliers and eigenvectors those of the closed-loop matrix of its linearisation (M v = mu v), unstable
    (max |mu| > 1: L = 1.25 is too late for these gains), the open loop's multipliers and verdict beside them, the
    linearisation at the law's timing on the orbit's own grid (40 steps)."""
    c = Controller(**GAINS, gain_pitch_integral=1e-4, latency_beats=1.25)
    co = controlled_orbit(coarse, c, backend=VM)
    for f in ("success", "status", "message", "t", "mean_vx", "mean_vz", "params", "transcription", "backend",
              "iterations", "periodicity_residual"):
        assert np.array_equal(getattr(co, f), getattr(coarse, f)), f
    assert np.array_equal(co.s0, coarse.s0) and co.controller == c
    names = closed_loop_state_names(c.law())
    assert co.closed_loop_state_names == names and len(names) == 4 + 1 + 3 * 2 + 1
    M = closed_loop_matrix(co.linearisation, c.law())
    assert co.multipliers.shape == (len(names),) and co.eigenvectors.shape == M.shape
    assert np.all(np.diff(np.abs(co.multipliers)) <= 1e-15)  # sorted by decreasing modulus
    for j in range(len(names)):
        v = co.eigenvectors[:, j]
        assert np.linalg.norm(M @ v - co.multipliers[j] * v) <= 1e-10 * np.linalg.norm(M)
    assert co.max_abs_multiplier == pytest.approx(np.max(np.abs(np.linalg.eigvals(M))), rel=1e-12)
    assert co.max_abs_multiplier > 1.0 and co.stable is False  # L = 1.25 is too late for these gains (1.010)
    assert np.array_equal(co.open_loop_multipliers, coarse.multipliers)
    assert co.open_loop_max_abs_multiplier == coarse.max_abs_multiplier > 1.0 and not co.open_loop_stable
    assert co.linearisation.steps == 40
    assert (co.linearisation.actuation_phase, co.linearisation.sensing_offset) == (0.25, 0.75)


def test_marginal_open_loop_is_not_stable(coarse):
    """open_loop_stable is max |mu| < 1: a multiplier on the unit circle is not asymptotically stable."""
    fields = {f.name: getattr(coarse, f.name) for f in dataclasses.fields(coarse)}
    co = closed_loop.ControlledOrbit(**fields, open_loop_max_abs_multiplier=1.0)
    assert co.open_loop_stable is False
    assert dataclasses.replace(co, open_loop_max_abs_multiplier=1.0 - 1e-12).open_loop_stable is True


def test_file_keys_hold_the_linearisations_timing_and_a_loaded_orbit_has_none(coarse):
    """ControlledOrbit.to_dict at L = 1.25 (actuation phase 0.25, sensing offset 0.75, distinct): the closed loop's
    multipliers as [re, im], the open loop's and the paper's alpha = exp(mu - 1) of the open loop beside them, the
    actuator sensitivities with the linearisation's timing and steps; JSON-ready; an orbit loaded from a file (no
    linearisation) writes no actuator sensitivities."""
    c = Controller(**GAINS, gain_pitch_integral=1e-4, latency_beats=1.25)
    co = controlled_orbit(coarse, c, backend=VM)
    d = json.loads(json.dumps(co.to_dict()))
    assert d["controller"] == c.to_dict() and d["closed_loop_state_names"] == closed_loop_state_names(c.law())
    assert np.array([complex(*v) for v in d["multipliers"]]) == pytest.approx(co.multipliers, rel=1e-15)
    assert np.array_equal([complex(*v) for v in d["open_loop_multipliers"]], coarse.multipliers)
    assert d["open_loop_max_abs_multiplier"] == coarse.max_abs_multiplier and d["open_loop_stable"] is False
    alpha = np.array([complex(*v) for v in d["paper_alpha"]])
    assert alpha == pytest.approx(np.exp(coarse.multipliers - 1.0), rel=1e-15)
    sens = d["actuator_sensitivity"]
    assert sens == {"B0": list(co.linearisation.B0), "B1": list(co.linearisation.B1),
                    "state_names": ["v_x", "v_z", "theta_b", "omega_y"], "actuation_phase": 0.25,
                    "sensing_offset": 0.75, "steps": 40}
    loaded = dataclasses.replace(co, linearisation=None).to_dict()
    assert "actuator_sensitivity" not in loaded and loaded["paper_alpha"] == d["paper_alpha"]


# --- solve_controlled_orbit -----------------------------------------------------------------------------------------
def test_solve_controlled_orbit_is_solve_orbit_then_controlled_orbit(coarse):
    """solve_controlled_orbit(problem, c, transcription, ...) gives the orbit of solve_orbit with the same arguments
    and the closed loop of controlled_orbit on it (same multipliers to round-off); the defaults are the periodic
    Schur multipliers and the periodicity check; ``steps`` reaches the linearisation, ``floquet_method`` and
    ``check`` the solve; a ControlledOrbit as the guess is a warm start from its orbit (one Newton step at most)."""
    c = Controller(**GAINS)
    co = solve_controlled_orbit(ASCENT, c, COARSE, backend=VM, steps=20)
    ref = controlled_orbit(coarse, c, steps=20, backend=VM)
    assert co.success and co.transcription == COARSE.describe() and co.backend == VM
    assert co.floquet_method == "schur" and co.periodicity_residual < 1e-6  # checked (NaN unchecked)
    assert co.s0 == pytest.approx(coarse.s0, rel=1e-12, abs=1e-14)
    assert co.multipliers == pytest.approx(ref.multipliers, rel=1e-9, abs=1e-12)
    assert co.linearisation.steps == 20 and co.stable and co.max_abs_multiplier < 1.0  # L = 1: stable (0.983)
    warm = solve_controlled_orbit(ASCENT, c, COARSE, solver="newton", guess=co, floquet_method="product",
                                  check=False, backend=VM)
    assert warm.iterations <= 1  # a cold start takes 5
    assert warm.solver["type"] == "Newton" and warm.floquet_method == "product"
    assert math.isnan(warm.periodicity_residual) and warm.linearisation.steps == 40
    assert warm.multipliers == pytest.approx(controlled_orbit(coarse, c, backend=VM).multipliers, rel=1e-9, abs=1e-12)


def test_controlled_orbit_refuses_what_it_cannot_close_and_says_what_to_use():
    """Refused before any work: a ControlledOrbit (it needs the open-loop orbit), a fly whose wing pitch is a state
    (6 entries: not implemented, naming flycas.wing_pitch), a 3-D controller (naming controlled_orbit_3d)."""
    fields = {f.name: None for f in dataclasses.fields(closed_loop.PeriodicOrbit)}
    with pytest.raises(FlycasError, match="controlled_orbit needs the open-loop orbit, got a ControlledOrbit"):
        controlled_orbit(closed_loop.ControlledOrbit(**fields), Controller())
    with pytest.raises(FlycasError, match=r"wing pitch prescribed.*\(flycas.wing_pitch\) are not implemented"):
        controlled_orbit(types.SimpleNamespace(s0=np.zeros(6)), Controller())
    with pytest.raises(FlycasError, match="acts in 3-D: use flycas.control.controlled_orbit_3d"):
        controlled_orbit(types.SimpleNamespace(s0=np.zeros(4)), Controller(roll_actuator="stroke_amplitude_difference"))


def test_failed_orbit_gives_a_failed_controlled_orbit_with_nan_multipliers(coarse):
    """A failed orbit: no linearisation, not stable, one NaN + 0j multiplier per augmented entry (as the engine's failed
    solutions), a NaN eigenvector matrix and max |mu|; the open loop's numbers and the state names kept."""
    c = Controller(**GAINS, gain_pitch_integral=1e-4, latency_beats=2)
    # a failed solve may carry the verdict of its last iterate: the closed loop of a failed orbit is never stable
    failed = controlled_orbit(dataclasses.replace(coarse, success=False, stable=True), c, backend=VM)
    names = closed_loop_state_names(c.law())
    assert not failed.success and failed.stable is False and failed.linearisation is None and failed.controller == c
    assert failed.closed_loop_state_names == names and failed.multipliers.shape == (12,)
    assert np.all(np.isnan(failed.multipliers.real)) and np.all(failed.multipliers.imag == 0.0)
    assert failed.eigenvectors.shape == (12, 12) and np.all(np.isnan(failed.eigenvectors.real))
    assert np.all(failed.eigenvectors.imag == 0.0) and math.isnan(failed.max_abs_multiplier)
    assert np.array_equal(failed.open_loop_multipliers, coarse.multipliers)
    assert failed.open_loop_max_abs_multiplier == coarse.max_abs_multiplier
    d = failed.to_dict()
    assert "actuator_sensitivity" not in d and all(v[1] == 0.0 for v in d["multipliers"])
