"""Owner test of flycas.control.design: the radii, the linear pitch and roll measures, stability maps and regions,
optimal gains, the largest stabilising latency, and their results' dictionaries.

Two kinds of check.  On the fly (the 80 deg ascent of tests/test_control.py, open-loop unstable, max |mu| 1.14;
beat maps on the CasADi VM) every figure is recomputed from the closed-loop matrix of
:mod:`flycas.control.closed_loop` (or :mod:`~flycas.control.closed_loop3d`) by other means: NumPy's eigenvalues,
the modal expansion of the pitch response, brute-force grids instead of the optimiser, the exact decoupling of the
lateral block.  On hand-made inputs (a diagonal beat map, whose multipliers and responses are known in closed form,
analytic objectives whose stability region is a known rectangle, a fake optimiser whose minimum over the gains is a
known function of the latency) every branch, bound and refusal is reached in milliseconds and checked against the
documented algorithm written out by hand.
"""

import json
import math
import types
import warnings

import numpy as np
import pytest
from scipy import optimize

from flycas.control import Controller, design
from flycas.control.beat_map3d import SENSED_INDEX_3D, BeatLinearisation3D
from flycas.control.closed_loop import closed_loop_matrix, orbit_linearisation
from flycas.control.closed_loop3d import closed_loop_matrix_3d, closed_loop_state_names_3d, orbit_linearisation_3d
from flycas.control.design import GainOptimum, LatencyLimit
from flycas.errors import FlycasError
from tests.test_closed_loop import _lin
from tests.test_control import COARSE, PD, VM, ascent  # noqa: F401  (the module-scoped orbit fixture)

ROLL = "stroke_amplitude_difference"
RP = ("controller_gain_roll", "controller_gain_roll_rate")
STABLE = dict(gain_pitch=0.668, gain_pitch_rate=8.8)  # near the optimum of the controlled radius at L = 1 (0.79)
ORBIT = types.SimpleNamespace(params=types.SimpleNamespace(period=4.0))  # a stand-in orbit for the hand-made tests


@pytest.fixture
def vm_only(monkeypatch):
    """Every linearisation design.py asks for must be on the backend the test passed (a dropped ``backend`` would
    silently compile the actuated model); returns the controllers linearised, in order (one per evaluation)."""
    calls = []

    def guard(real):
        def linearisation(orbit, controller, steps=None, backend=None):
            assert backend == VM, f"design.py asked for backend {backend!r}"
            calls.append(controller)
            return real(orbit, controller, steps, backend)
        return linearisation

    monkeypatch.setattr(design, "orbit_linearisation", guard(orbit_linearisation))
    monkeypatch.setattr(design, "orbit_linearisation_3d", guard(orbit_linearisation_3d))
    return calls


# --- independent computations on the fly's closed-loop matrix ---------------------------------------------------------
def _matrix(orbit, c):
    return closed_loop_matrix(orbit_linearisation(orbit, c, backend=VM), c.law())


def _matrix_3d(orbit, c):
    return closed_loop_matrix_3d(orbit_linearisation_3d(orbit, c, backend=VM), c.law_3d())


def _modal_response(M, index, beats):
    """Entry ``index`` of M^k e_index for k = 0..beats by the modal expansion sum_i V_i c_i mu_i^k (not by stepping
    the map), with cond(V): the expansion's error is about cond(V) eps."""
    w, V = np.linalg.eig(M)
    e = np.zeros(len(M))
    e[index] = 1.0
    c = np.linalg.solve(V, e)
    return np.real((V[index] * c) @ (w[:, None] ** np.arange(beats + 1))), np.linalg.cond(V)


def _itae(dev):
    return float(sum(k * abs(d) for k, d in enumerate(dev)))


def _heave_multiplier(orbit):
    """The open-loop heave multiplier: the orbit's (engine's) real multiplier near 0.98 (MODEL: v_z-dominated)."""
    real = [m.real for m in orbit.multipliers if abs(m.imag) < 1e-12 and 0.9 < m.real < 1.0]
    assert len(real) == 1
    return real[0]


def _without_nearest(w, value):
    """The multipliers w without the one nearest ``value``, and that distance."""
    i = int(np.argmin(np.abs(w - value)))
    return np.delete(w, i), float(abs(w[i] - value))


# --- the radii and the linear measures on the fly ---------------------------------------------------------------------
def test_spectral_radius_is_the_largest_eigenvalue_modulus_and_the_open_loop_at_zero_gains(ascent, vm_only):
    """max |mu| against NumPy's eigvals of the closed-loop matrix (eig and eigvals are LAPACK's on the same matrix:
    1e-12 relative); with zero gains the closed loop's largest multiplier is the orbit's own Floquet multiplier from
    the engine's periodic Schur decomposition (the RK4 beat map on the orbit's grid: 1e-9, as tests/test_control.py
    finds), whatever the latency."""
    for latency in (1, 2):
        for gains in ({}, STABLE, dict(gain_pitch=0.41, gain_pitch_rate=19.5)):
            c = Controller(latency_beats=latency, **gains)
            rho = design.spectral_radius(ascent, c, backend=VM)
            ref = float(np.max(np.abs(np.linalg.eigvals(_matrix(ascent, c)))))
            print(f"L = {latency}, {gains}: max|mu| = {rho:.12f} (eigvals {ref:.12f})")
            assert rho == pytest.approx(ref, rel=1e-12)
            if not gains:
                assert abs(rho - ascent.max_abs_multiplier) <= 1e-9
    assert all(c.latency_beats in (1, 2) for c in vm_only) and len(vm_only) == 6


def test_controlled_radius_leaves_out_the_heave_mode_that_pitch_feedback_hardly_moves(ascent, vm_only):
    """The module's claim: pitch feedback hardly moves the heave multiplier (the open loop's real 0.982).  The
    closed-loop multiplier nearest it is within 1e-4 of it, and the controlled radius is max |mu| over the others
    (1e-12); at the optimum of the controlled radius the heave mode is the largest multiplier, so the two radii
    differ there by about 0.2."""
    mu_heave = _heave_multiplier(ascent)
    for gains in (STABLE, dict(gain_pitch=0.41, gain_pitch_rate=19.5), dict(gain_pitch=0.2, gain_pitch_rate=5.0)):
        c = Controller(latency_beats=1, **gains)
        rest, moved = _without_nearest(np.linalg.eigvals(_matrix(ascent, c)), mu_heave)
        got = design.controlled_radius(ascent, c, backend=VM)
        print(f"{gains}: heave moved by {moved:.1e}; controlled radius {got:.6f}, max|mu| "
              f"{design.spectral_radius(ascent, c, backend=VM):.6f}")
        assert moved < 1e-4
        assert got == pytest.approx(float(np.max(np.abs(rest))), rel=1e-12)
    c = Controller(latency_beats=1, **STABLE)
    assert design.spectral_radius(ascent, c, backend=VM) - design.controlled_radius(ascent, c, backend=VM) > 0.15


def test_pitch_itae_and_settling_are_those_of_the_modal_pitch_response(ascent, vm_only):
    """The linearised pitch response to a unit pitch deviation, theta_k, by the modal expansion of the closed-loop
    matrix (its eigenvectors' condition number < 1e4 here, so theta_k is good to 1e-12): ITAE = sum_{k=1}^{150}
    k |theta_k| (1e-10 relative), settling = 1 + the last beat with |theta_k| >= 0.1 within 200 beats (exact: no
    |theta_k| is within 1e-6 of 0.1).  Unstable gains give inf for both; a loop that settles after beat 10 has not
    settled within 10 beats."""
    for gains in (STABLE, dict(gain_pitch=0.897, gain_pitch_rate=10.93)):
        c = Controller(latency_beats=1, **gains)
        theta, cond = _modal_response(_matrix(ascent, c), 2, 200)
        assert cond < 1e4
        settle = float(np.flatnonzero(np.abs(theta) >= 0.1)[-1] + 1)
        assert np.min(np.abs(np.abs(theta) - 0.1)) > 1e-6
        itae = design.linear_pitch_itae(ascent, c, backend=VM)
        beats = design.linear_settling_beats(ascent, c, backend=VM)
        print(f"{gains}: ITAE {itae:.6f} (modal {_itae(theta[:151]):.6f}), settles in {beats:g} beats ({settle:g})")
        assert itae == pytest.approx(_itae(theta[:151]), rel=1e-10)
        assert beats == settle and 10 < settle < 50
        assert design.linear_settling_beats(ascent, c, beats=10, backend=VM) == math.inf
        assert design.linear_pitch_itae(ascent, c, beats=10, backend=VM) == pytest.approx(_itae(theta[:11]), rel=1e-10)
    open_loop = Controller(latency_beats=1)
    assert design.linear_pitch_itae(ascent, open_loop, backend=VM) == math.inf
    assert design.linear_settling_beats(ascent, open_loop, backend=VM) == math.inf


def test_stability_map_entry_ij_is_the_objective_at_x_i_y_j_with_the_latency_on_an_axis(ascent, vm_only):
    """A 3 x 2 map over the latency (whole beats: one linearisation, three delay lines) and K_theta, K_omega held at
    8.8: entry (i, j) is max |mu| (eigvals), the controlled radius (eigvals without the multiplier nearest the
    open-loop heave one) and the ITAE (modal response) of that controller, each to 1e-10 relative."""
    lat, kth = [1.0, 2.0, 3.0], [0.41, 0.668]
    base = Controller(gain_pitch_rate=8.8)
    maps = {obj: design.stability_map(ascent, base, "controller_latency_beats", lat, PD[0], kth, objective=obj,
                                      backend=VM) for obj in ("max", "controlled", "itae")}
    assert np.array_equal(design.stability_map(ascent, base, "controller_latency_beats", lat, PD[0], kth,
                                               backend=VM), maps["max"])  # 'max' is the default objective
    mu_heave = _heave_multiplier(ascent)
    for i, L in enumerate(lat):
        for j, k in enumerate(kth):
            c = Controller(latency_beats=L, gain_pitch=k, gain_pitch_rate=8.8)
            w = np.linalg.eigvals(_matrix(ascent, c))
            assert maps["max"].shape == (3, 2) and maps["max"][i, j] == pytest.approx(np.max(np.abs(w)), rel=1e-10)
            assert maps["controlled"][i, j] == pytest.approx(np.max(np.abs(_without_nearest(w, mu_heave)[0])),
                                                             rel=1e-10)
            if np.max(np.abs(w)) >= 1.0:
                assert maps["itae"][i, j] == math.inf
            elif L == 1:  # a whole-beat delay line is defective (a multiple zero): the modal expansion only at L = 1
                assert maps["itae"][i, j] == pytest.approx(_itae(_modal_response(_matrix(ascent, c), 2, 150)[0]),
                                                           rel=1e-10)
    print("max|mu| map:\n", maps["max"], "\nITAE map:\n", maps["itae"])
    assert np.isfinite(maps["itae"]).any() and np.isinf(maps["itae"]).any()


def test_optimal_gains_of_max_mu_at_four_beats_are_not_beaten_by_a_brute_force_grid(ascent, vm_only):
    """At L = 4 no gains stabilise and the minimum of max |mu| is sharp (1.0155, not the heave plateau).  The
    optimum is not above the minimum of a 41 x 41 grid around it (eigvals; 1e-9: the grid's points are no better than
    the optimiser's), its max |mu| and every start's local optimum are the eigvals' values at their gains (1e-12),
    the starts are the three best points of the search grid (brute force), the check points are not below the optimum
    by more than fatol, and the evaluations are the linearisations asked for (one per evaluation, plus one for
    max |mu| at the optimum)."""
    c = Controller(latency_beats=4)
    opt = design.optimise_gains(ascent, c, PD, COARSE, objective="max", backend=VM)

    def rho(g):
        return float(np.max(np.abs(np.linalg.eigvals(_matrix(ascent, c.with_values(**dict(zip(PD, g))))))))

    k_th, k_om = opt.gains
    fine = min(rho((a, b)) for a in np.linspace(k_th - 0.1, k_th + 0.1, 41)
               for b in np.linspace(k_om - 2, k_om + 2, 41))
    grid = sorted(((rho((a, b)), (a, b)) for a in COARSE[0] for b in COARSE[1]))
    print(f"optimum {opt.gains}: {opt.rho:.9f}, fine grid {fine:.9f}, check min {opt.check_min:.9f}, "
          f"{opt.evaluations} evaluations")
    assert 1.0 < opt.rho <= fine + 1e-9
    assert opt.max_abs_multiplier == pytest.approx(rho(opt.gains), rel=1e-12) == opt.rho
    assert [tuple(s) for s in opt.starts] == [g for _, g in grid[:3]]
    for *g, value in opt.local_optima:
        assert value == pytest.approx(rho(g), rel=1e-12) and value >= opt.rho
    assert opt.check_min >= opt.rho - 1e-10
    n_nm = len(vm_only) - 1 - 48 - 200
    assert n_nm > 0 and opt.evaluations == len(vm_only) - 1
    assert opt.controller == c.with_values(**dict(zip(PD, opt.gains)))


def test_largest_stabilising_latency_over_whole_beats_is_three(ascent, vm_only):
    """Scan L = 1, 2, 3, 4 with a tolerance of one beat (no bisection: all four share one linearisation): L* = 3
    beats = 12 ms.  Its gains stabilise (eigvals, and rho_below is their max |mu| to 1e-12); at L = 4 no point of a
    41 x 41 grid over the search box stabilises, and the optimiser's rho_above is not above that grid's minimum."""
    lim = design.largest_stabilising_latency(ascent, Controller(), PD, COARSE, [1, 2, 3, 4], tolerance=1.0,
                                             backend=VM)
    print(lim)
    assert lim.latency_beats == 3.0 and lim.latency_ms == 3.0 * ascent.params.period
    c3 = Controller(latency_beats=3).with_values(**dict(zip(PD, lim.gains_below)))
    below = float(np.max(np.abs(np.linalg.eigvals(_matrix(ascent, c3)))))
    assert below < 1.0 and lim.rho_below == pytest.approx(below, rel=1e-12)
    c4 = Controller(latency_beats=4)
    grid = min(float(np.max(np.abs(np.linalg.eigvals(_matrix(ascent, c4.with_values(**dict(zip(PD, (a, b)))))))))
               for a in np.linspace(-1, 4, 41) for b in np.linspace(-10, 60, 41))
    assert 1.0 < lim.rho_above <= grid + 1e-9
    assert [s[0] for s in lim.samples] == [1.0, 2.0, 3.0, 4.0] and lim.samples[2][1] == lim.rho_below
    d = json.loads(json.dumps(lim.to_dict()))
    assert d["latency_beats"] == 3.0 and d["gains_below"] == list(lim.gains_below) and d["names"] == list(PD)


def test_3d_radii_and_roll_itae_against_the_closed_loop_in_3d(ascent, vm_only):
    """A 3-D controller (roll actuator, roll gains 0.5 deg/deg and 10 deg ms/deg) on the ascent, against the 3-D
    closed-loop matrix: max |mu| is that of its eigenvalues without the neutral heading multiplier (within 1e-8 of 1,
    closed_loop3d's HEADING_TOL); the lateral radius is the spectral radius of the lateral block alone (v_y, the roll
    and yaw angles and rates, the roll sensed and commanded) without the heading -- the mirror symmetry decouples it
    from the symmetric block to round-off (1e-9 relative) -- and is the same whatever the pitch gains (1e-12); the roll
    ITAE is that of the modal roll response (1e-9).  Zero roll gains leave the lateral modes unstable (1.02): inf."""
    c = Controller(latency_beats=1, roll_actuator=ROLL, gain_roll=0.5, gain_roll_rate=10.0, **STABLE)
    M = _matrix_3d(ascent, c)
    rest, off = _without_nearest(np.linalg.eigvals(M), 1.0)
    assert off <= 1e-8
    names = closed_loop_state_names_3d(c.law_3d())
    lat_names = ("v_y", "phi_b", "psi_b", "omega_x", "omega_z", "u_roll")
    lat = np.array([n.split("[")[0] in lat_names for n in names])
    coupling = max(np.max(np.abs(M[np.ix_(lat, ~lat)])), np.max(np.abs(M[np.ix_(~lat, lat)])))
    lat_rest, _ = _without_nearest(np.linalg.eigvals(M[np.ix_(lat, lat)]), 1.0)
    radius, lateral = design.spectral_radius(ascent, c, backend=VM), design.lateral_radius(ascent, c, backend=VM)
    roll, cond = _modal_response(M, 3, 150)
    itae = design.linear_roll_itae(ascent, c, backend=VM)
    print(f"3-D max|mu| {radius:.9f}, lateral {lateral:.9f} (block {np.max(np.abs(lat_rest)):.9f}, coupling "
          f"{coupling:.1e}), roll ITAE {itae:.6f} (modal {_itae(roll):.6f}, cond {cond:.1e})")
    assert radius == pytest.approx(float(np.max(np.abs(rest))), rel=1e-12) and radius < 1.0
    assert coupling <= 1e-12 * np.max(np.abs(M))
    assert lateral == pytest.approx(float(np.max(np.abs(lat_rest))), rel=1e-9) and lateral < radius
    assert design.lateral_radius(ascent, c.with_values(controller_gain_pitch=0.0, controller_gain_pitch_rate=0.0),
                                 backend=VM) == pytest.approx(lateral, rel=1e-12)
    assert cond < 1e6 and itae == pytest.approx(_itae(roll), rel=1e-9)
    # the maps over the roll gains: zero roll gains (the open loop's lateral multiplier 1.02) and the gains above
    m = {obj: design.stability_map(ascent, c, RP[0], [0.0, 0.5], RP[1], [0.0, 10.0], objective=obj, backend=VM)
         for obj in ("lateral", "roll_itae", "max")}
    assert m["lateral"][1, 1] == lateral and m["roll_itae"][1, 1] == itae and m["max"][1, 1] == radius
    assert m["lateral"][0, 0] > 1.0 and m["roll_itae"][0, 0] == math.inf
    assert m["max"][0, 0] == pytest.approx(m["lateral"][0, 0], rel=1e-12)  # the lateral mode is the largest


# --- hand-made beat maps: multipliers and responses in closed form ----------------------------------------------------
E_THETA = np.array([0.0, 0.0, 1.0, 0.0])  # the actuator moves theta_b alone


def _hand_made_map(monkeypatch, diag=None, A=None):
    """design.py's linearisation becomes the beat map A (default diag(diag)) over (v_x, v_z, theta_b, omega_y), with
    B0 = 0 and B1 = e_theta.  At L = 0 the closed loop is [[A + B1 K C, 0], [K C, 0]]: its multipliers are those of
    A + B1 K C and a zero, and for diagonal A a unit pitch deviation decays as theta_k = (A_22 + K_theta)^k."""
    lin = _lin(np.diag(diag) if A is None else A, np.zeros(4), E_THETA)

    def linearisation(orbit, controller, steps=None, backend=None):
        assert orbit is ORBIT and backend == VM
        return lin

    monkeypatch.setattr(design, "orbit_linearisation", linearisation)


def _hand_made_map_3d(monkeypatch, diag):
    """The 3-D counterpart: A = diag over (v_x, v_y, v_z, phi_b, theta_b, psi_b, omega_x, omega_y, omega_z), the roll
    command moving phi_b alone, sensing at the section (H = C): the closed-loop multipliers are diag with phi_b's
    shifted by K_phi, and zeros; the heading's 1 is neutral."""
    B1 = np.zeros((9, 3))
    B1[3, 1] = 1.0
    C = np.zeros((7, 9))
    C[range(7), SENSED_INDEX_3D] = 1.0
    lin = BeatLinearisation3D(np.diag(diag), np.zeros((9, 3)), B1, C, np.zeros((7, 3)), np.zeros((7, 3)), np.zeros(9),
                              np.zeros(7), 0.0, 0.0, 4.0, 8, 0.0, ("stroke_mean", ROLL, "stroke_mean_difference"))

    def linearisation(orbit, controller, steps=None, backend=None):
        assert orbit is ORBIT and backend == VM
        return lin

    monkeypatch.setattr(design, "orbit_linearisation_3d", linearisation)


def _geometric_itae(q, beats):
    """sum_{k=1}^{N} k q^k = q (1 - (N + 1) q^N + N q^(N + 1)) / (1 - q)^2."""
    return q * (1 - (beats + 1) * q ** beats + beats * q ** (beats + 1)) / (1 - q) ** 2


def test_heave_mode_is_the_real_mode_whose_scaled_state_part_is_at_least_nine_tenths_v_z():
    """Hand-made eigenpairs, each a trap for one way of getting the rule wrong: a complex mode of pure v_z (not the
    heave mode: it is not real), a mode without a state part (a delay-line zero: skipped, no 0/0 -- NumPy is told to
    raise on one), a mode that is v_z-dominated only before scaling by STATE_SCALE (v_z 0.1 m/s against omega_y 0.03
    rad/ms, typical sizes 0.1 and 0.02), a far-from-normalised mode of small v_z share, and the heave mode itself,
    whose |imag| = 1e-12 counts as real; among qualifying modes the largest share wins.  The threshold is inclusive:
    a state part (3, 9, 3, 1) once scaled has v_z share 9/10 exactly."""
    w = np.array([0.95 + 0.3j, 0.0, 0.7, 0.98, 0.9, 0.99 + 1e-12j])
    V = np.zeros((6, 6), complex)
    V[:4, 0] = (0, 0.1, 0, 0)
    V[4:, 1] = (1.0, 0.5)
    V[:4, 2] = (0, 0.1, 0, 0.03)  # scaled (0, 1, 0, 1.5): share 0.55
    V[:4, 3] = (0.03, 0.2, 0.02, 0.001)  # scaled (0.3, 2, 0.2, 0.05): share 0.984
    V[:4, 4] = (0.5, 0.1, 0.5, 0.1)  # scaled (5, 1, 5, 5): share 0.11
    V[:4, 5] = (0.01, 0.1, 0, 0)  # scaled (0.1, 1, 0, 0): share 0.995
    with np.errstate(all="raise"):
        assert design.heave_mode(w, V) == 5
        assert design.heave_mode(w[:5], V[:, :5]) == 3
        assert design.heave_mode(w[:3], V[:, :3]) is None
        exact = np.array([[0.3], [0.9], [0.3], [0.02], [0.0]])
        assert design.heave_mode(np.array([0.98]), exact) == 0
        exact[0, 0] = 0.31  # share 0.897
        assert design.heave_mode(np.array([0.98]), exact) is None


def test_controlled_radius_is_the_spectral_radius_without_the_heave_mode_and_without_it_when_none(monkeypatch):
    """diag(0.5, 0.95, 0.6, 0.4): the v_z multiplier 0.95 is the heave mode, the controlled radius 0.6 (max |mu| 0.95);
    with v_z and theta_b mixed half and half ([[0.6, 0.3], [0.3, 0.6]]: multipliers 0.9 and 0.3, eigenvectors
    (1, +-1)) no mode qualifies and the controlled radius is max |mu| = 0.9.  Round-off only (1e-14)."""
    c = Controller(latency_beats=0)
    _hand_made_map(monkeypatch, [0.5, 0.95, 0.6, 0.4])
    assert design.spectral_radius(ORBIT, c, backend=VM) == pytest.approx(0.95, abs=1e-14)
    assert design.controlled_radius(ORBIT, c, backend=VM) == pytest.approx(0.6, abs=1e-14)
    _hand_made_map(monkeypatch, A=[[0.5, 0, 0, 0], [0, 0.6, 0.3, 0], [0, 0.3, 0.6, 0], [0, 0, 0, 0.4]])
    assert design.controlled_radius(ORBIT, c, backend=VM) == pytest.approx(0.9, abs=1e-14)
    assert design.spectral_radius(ORBIT, c, backend=VM) == pytest.approx(0.9, abs=1e-14)


def test_pitch_itae_is_the_closed_form_sum_of_a_geometric_pitch_response(monkeypatch):
    """theta_b's open-loop multiplier 1.2, K_theta = -2.19: theta_k = (-0.99)^k.  ITAE = sum_{k=1}^{150} k 0.99^k in
    closed form (1e-12: 150 rounded products); the 151st term would add 33 (0.7 %).  Three beats: 0.99 + 2 0.99^2 +
    3 0.99^3.  A multiplier of modulus 1 exactly (a neutral v_x mode, which the pitch deviation does not even excite)
    or 1.5 makes the loop not stable: inf."""
    c = Controller(latency_beats=0, gain_pitch=-2.19)
    q = abs(1.2 + c.law().K[0])
    _hand_made_map(monkeypatch, [0.3, 0.2, 1.2, 0.1])
    itae = design.linear_pitch_itae(ORBIT, c, backend=VM)
    print(f"ITAE {itae:.9f}, closed form {_geometric_itae(q, 150):.9f}")
    assert itae == pytest.approx(_geometric_itae(q, 150), rel=1e-12)
    assert design.linear_pitch_itae(ORBIT, c, beats=3, backend=VM) == pytest.approx(q + 2 * q ** 2 + 3 * q ** 3,
                                                                                     rel=1e-14)
    for v_x in (1.0, 1.5):
        _hand_made_map(monkeypatch, [v_x, 0.2, 1.2, 0.1])
        assert design.linear_pitch_itae(ORBIT, c, backend=VM) == math.inf


def test_settling_beats_of_a_halving_pitch_response(monkeypatch):
    """theta_k = (+-1/2)^k exactly (dyadic): |theta_2| = 1/4 is not below a fraction 1/4, so it settles after beat 3;
    with the default fraction 0.1 after beat 4 (theta_3 = 1/8); within 3 beats it has not settled (inf), within 4 it
    has; decaying by 0.05 per beat it has settled after one.  theta_k = r^k with r = 0.1^(1/200.5) crosses 0.1
    between beats 200 and 201 (by 0.6 %): not settled within the default 200 beats, settled in 201."""
    c = Controller(latency_beats=0)
    for r in (0.5, -0.5):
        _hand_made_map(monkeypatch, [0.3, 0.2, r, 0.1])
        assert design.linear_settling_beats(ORBIT, c, fraction=0.25, backend=VM) == 3.0
        assert design.linear_settling_beats(ORBIT, c, backend=VM) == 4.0
        assert design.linear_settling_beats(ORBIT, c, beats=3, backend=VM) == math.inf
        assert design.linear_settling_beats(ORBIT, c, beats=4, backend=VM) == 4.0
    _hand_made_map(monkeypatch, [0.3, 0.2, 0.05, 0.1])  # below 0.1 from the first beat on
    assert design.linear_settling_beats(ORBIT, c, backend=VM) == 1.0
    _hand_made_map(monkeypatch, [0.3, 0.2, 0.1 ** (1 / 200.5), 0.1])
    assert design.linear_settling_beats(ORBIT, c, backend=VM) == math.inf
    assert design.linear_settling_beats(ORBIT, c, beats=201, backend=VM) == 201.0
    # a fraction of the perturbation is in (0, 1]: 1 itself settles when the response first falls below it
    _hand_made_map(monkeypatch, [0.3, 0.2, 0.5, 0.1])
    assert design.linear_settling_beats(ORBIT, c, fraction=1.0, backend=VM) == 1.0
    for bad in (1.5, 0.0, -0.1):
        with pytest.raises(FlycasError) as e:
            design.linear_settling_beats(ORBIT, c, fraction=bad, backend=VM)
        assert str(e.value) == f"fraction = {bad!r}: expected a fraction of the perturbation in (0, 1]"


def test_3d_radii_and_roll_itae_on_a_hand_made_3d_beat_map(monkeypatch):
    """diag(0.5, 0.7, 0.6, 1.2, 0.995, 1, 0.3, 0.4, 0.2) with K_phi = -2.19: the roll multiplier -0.99.  max |mu|
    without the heading is theta_b's 0.995, the lateral radius |-0.99|, the roll ITAE the closed-form sum (1e-12).
    theta_b's multiplier at 1 exactly or at 1.5 (the heading's 1 is neutral and does not count): inf."""
    c = Controller(latency_beats=0, roll_actuator=ROLL, gain_roll=-2.19)
    q = abs(1.2 + c.law_3d().K[1, 3])
    diag = [0.5, 0.7, 0.6, 1.2, 0.995, 1.0, 0.3, 0.4, 0.2]
    _hand_made_map_3d(monkeypatch, diag)
    assert design.spectral_radius(ORBIT, c, backend=VM) == pytest.approx(0.995, abs=1e-14)
    assert design.lateral_radius(ORBIT, c, backend=VM) == pytest.approx(q, abs=1e-14)
    assert design.linear_roll_itae(ORBIT, c, backend=VM) == pytest.approx(_geometric_itae(q, 150), rel=1e-12)
    assert design.linear_roll_itae(ORBIT, c, beats=2, backend=VM) == pytest.approx(q + 2 * q ** 2, rel=1e-14)
    for theta in (1.0, 1.5):
        _hand_made_map_3d(monkeypatch, diag[:4] + [theta] + diag[5:])
        assert design.linear_roll_itae(ORBIT, c, backend=VM) == math.inf


_3D = Controller(roll_actuator=ROLL)
_LONGITUDINAL = "is for longitudinal controllers (the pitch response); use the 3-D simulation " \
                "(flycas.control.simulation3d) for a 3-D controller"


@pytest.mark.parametrize("function, controller, message", [
    ("controlled_radius", _3D, "objective 'controlled' (the heave mode excluded) is for longitudinal controllers; a "
                               "3-D controller's objective is 'max' (every mode but the neutral heading)"),
    ("lateral_radius", Controller(), "objective 'lateral' needs a 3-D controller (roll_actuator or yaw_actuator)"),
    ("linear_settling_beats", _3D, "linear_settling_beats " + _LONGITUDINAL),
    ("linear_pitch_itae", _3D, "linear_pitch_itae " + _LONGITUDINAL),
    ("linear_roll_itae", Controller(), "linear_roll_itae needs a 3-D controller (roll_actuator or yaw_actuator)"),
])
def test_measures_refuse_the_other_kind_of_controller_before_any_work_and_say_what_to_use(function, controller,
                                                                                          message):
    """Each measure names itself and what to use instead (the whole message is checked: it is the user's only
    guide); no orbit is needed to be refused."""
    with pytest.raises(FlycasError) as e:
        getattr(design, function)(None, controller, backend=VM)
    assert str(e.value) == message


def test_each_objective_name_selects_its_measure_and_an_unknown_one_is_refused(monkeypatch):
    """stability_map and optimise_gains evaluate the measure the objective names (each replaced here by a constant
    of its own, which also checks that the orbit and the backend are passed on); an unknown objective (names are
    case-sensitive) is refused with the allowed ones before any evaluation."""
    measures = {"max": "spectral_radius", "controlled": "controlled_radius", "itae": "linear_pitch_itae",
                "lateral": "lateral_radius", "roll_itae": "linear_roll_itae"}
    for k, (objective, name) in enumerate(measures.items()):
        def measure(orbit, controller, backend=None, value=0.1 * (k + 1)):
            assert orbit is ORBIT and backend == VM and controller.gain_pitch == 0.5
            return value
        monkeypatch.setattr(design, name, measure)
    for k, objective in enumerate(measures):
        got = design.stability_map(ORBIT, Controller(), PD[0], [0.5], PD[1], [1.0], objective=objective, backend=VM)
        assert got.shape == (1, 1) and got[0, 0] == 0.1 * (k + 1)
    allowed = "expected 'max', 'controlled', 'itae', 'lateral' or 'roll_itae'"
    with pytest.raises(FlycasError) as e:
        design.stability_map(ORBIT, Controller(), PD[0], [0.5], PD[1], [1.0], objective="Max", backend=VM)
    assert str(e.value) == f"objective = 'Max': {allowed}"
    with pytest.raises(FlycasError) as e:
        design.optimise_gains(ORBIT, Controller(), PD, COARSE, objective="ITAE", backend=VM)
    assert str(e.value) == f"objective = 'ITAE': {allowed}"


# --- region_bounds on hand-made maps ----------------------------------------------------------------------------------
def test_region_bounds_of_an_interior_region_one_cell_from_every_edge():
    """rho < 1 on rows 1..3 of 5 and columns 1..4 of 6 (but for one cell at exactly 1, which is not inside: the
    region is max |mu| < 1), the rest at 1.5 (outside for the default level, inside for 1.6).  The bounding box is
    read off the grid, the resolution is the largest grid step (a non-uniform x grid: 0.5)."""
    x, y = [0.0, 0.25, 0.75, 1.0, 1.5], [-2.0, -1.0, 0.0, 1.0, 2.0, 3.0]
    rho = np.full((5, 6), 1.5)
    rho[1:4, 1:5] = 0.5
    rho[2, 2] = 1.0
    assert design.region_bounds(rho, x, y) == {"points": 11, "dx": 0.5, "dy": 1.0, "x": [0.25, 1.0],
                                               "y": [-1.0, 2.0], "touches_edge": False}
    assert design.region_bounds(rho, x, y, level=1.6) == {"points": 30, "dx": 0.5, "dy": 1.0, "x": [0.0, 1.5],
                                                          "y": [-2.0, 3.0], "touches_edge": True}


@pytest.mark.parametrize("cell", [(0, 2), (4, 2), (2, 0), (2, 5)])
def test_region_bounds_touch_the_edge_on_any_one_side(cell):
    """A one-point region on one edge of a 5 x 6 grid: the bound on that side is the grid's own."""
    x, y = np.linspace(0.0, 1.0, 5), np.linspace(10.0, 20.0, 6)
    rho = np.full((5, 6), 3.0)
    rho[cell] = 0.0
    b = design.region_bounds(rho, x, y)
    assert b == {"points": 1, "dx": 0.25, "dy": 2.0, "x": [x[cell[0]]] * 2, "y": [y[cell[1]]] * 2,
                 "touches_edge": True}


def test_region_bounds_without_a_region_and_on_grids_of_one_and_two_points():
    """No point below the level: no bounds, not touching.  A single grid point has no spacing (0), two points the one
    step between them."""
    assert design.region_bounds(np.ones((2, 3)), [0.0, 0.5], [1.0, 2.0, 4.0]) == {
        "points": 0, "dx": 0.5, "dy": 2.0, "x": None, "y": None, "touches_edge": False}
    assert design.region_bounds([[0.5]], [2.0], [3.0]) == {"points": 1, "dx": 0.0, "dy": 0.0, "x": [2.0, 2.0],
                                                           "y": [3.0, 3.0], "touches_edge": True}
    assert design.region_bounds([[0.5, 2.0]], [2.0], [3.0, 5.0])["dy"] == 2.0


# --- stability_region: the documented grid algorithm on analytic maps -------------------------------------------------
def _analytic_maps(monkeypatch, f, measure="spectral_radius"):
    """design.<measure> becomes rho = f(K_theta, K_omega); every stability_map the region asks for is recorded as
    (xs, ys, rho) after checking it against f point by point (x along the first axis), and more than 12 maps are
    refused (the region's loop must end)."""
    def rho(orbit, controller, backend=None):
        assert orbit is ORBIT and backend == VM
        return f(controller.gain_pitch, controller.gain_pitch_rate)

    monkeypatch.setattr(design, measure, rho)
    maps, real = [], design.stability_map

    def recorded(orbit, controller, x_name, xs, y_name, ys, objective=None, backend=None):
        assert len(maps) < 12, "stability_region does not stop"
        out = real(orbit, controller, x_name, xs, y_name, ys, objective=objective, backend=backend)
        assert np.array_equal(out, [[f(x, y) for y in ys] for x in xs])
        maps.append((np.asarray(xs), np.asarray(ys), out))
        return out

    monkeypatch.setattr(design, "stability_map", recorded)
    return maps


def _box(cx, ax, cy, ay):
    """max(|x - cx| / ax, |y - cy| / ay): below 1 on the open rectangle (cx +- ax) x (cy +- ay), 1 on its edges."""
    return lambda x, y: max(abs(x - cx) / ax, abs(y - cy) / ay)


def _grids(maps, *boxes, n):
    """The recorded maps' grids are linspace(x0, x1, n) x linspace(y0, y1, n) for the boxes given (1e-12: linspace's
    rounding of the hand-computed ends)."""
    assert len(maps) == len(boxes)
    for (xs, ys, _), (x0, x1, y0, y1) in zip(maps, boxes):
        assert xs == pytest.approx(np.linspace(x0, x1, n), abs=1e-12)
        assert ys == pytest.approx(np.linspace(y0, y1, n), abs=1e-12)


def _result(out, maps, **expected):
    """The region's result: the last map and its grids, and the bounds expected on them (1e-12)."""
    xs, ys, rho = maps[-1]
    assert np.array_equal(out["x_grid"], xs) and np.array_equal(out["y_grid"], ys) and np.array_equal(out["rho"], rho)
    assert set(out) == {"points", "dx", "dy", "x", "y", "touches_edge", "x_grid", "y_grid", "rho", "expanded",
                        "seeded"}
    for key, value in expected.items():
        assert out[key] == (pytest.approx(value, abs=1e-12) if isinstance(value, (list, float)) else value), key


def test_stability_region_inside_the_first_grid_is_regridded_on_its_box_padded_by_two_cells(monkeypatch):
    """The defaults (121 x 121, objective 'max'): the rectangle (0, 2) x (0, 32) in the grid (0, 2) x (0, 32) --
    rho = 1 exactly on the grid's edges, so the region is one cell inside every edge and does not touch it.  The
    second grid is its box padded by two cells, [1/60 - 2/60, 2 - 1/60 + 2/60] x [4/15 - 8/15, 32 - 4/15 + 8/15];
    there the first points inside are one step from the ends: x in [1/3600, 2 - 1/3600], y in [1/225, 32 - 1/225]."""
    maps = _analytic_maps(monkeypatch, _box(1.0, 1.0, 16.0, 16.0))
    out = design.stability_region(ORBIT, Controller(), PD[0], (0, 2), PD[1], (0, 32), backend=VM)
    _grids(maps, (0, 2, 0, 32), (-1 / 60, 2 + 1 / 60, -4 / 15, 32 + 4 / 15), n=121)
    _result(out, maps, points=119 * 119, x=[1 / 3600, 2 - 1 / 3600], y=[1 / 225, 32 - 1 / 225], dx=122 / 7200,
            dy=488 / 1800, touches_edge=False, expanded=0, seeded=False)


@pytest.mark.parametrize("centre, grids, x", [
    (-1.0, [(0, 2), (-2, 2), (-6, 2), (-4, 2)], [-2.5, 0.5]),
    (3.0, [(0, 2), (0, 4), (0, 8), (0, 6)], [1.5, 4.5]),  # the mirror image x -> 2 - x
])
def test_stability_region_grows_by_the_grids_width_on_each_edge_it_touches(monkeypatch, centre, grids, x):
    """The rectangle (-3, 1) x (4, 44) from the grid (0, 2) x (0, 32), 9 x 9: it touches the x0 and y1 edges, which
    move out by the grid's width -> (-2, 2) x (0, 64); it touches x0 again -> (-6, 2) x (0, 64), where it is inside
    (-2..0 x 8..40); padded by two cells (1 and 8) -> (-4, 2) x (-8, 56), whose points inside give the bounds.  The
    mirror image (1, 5) x (4, 44) grows on the x1 edge instead: an edge the region does not touch stays put."""
    maps = _analytic_maps(monkeypatch, _box(centre, 2.0, 24.0, 20.0))
    out = design.stability_region(ORBIT, Controller(), PD[0], (0, 2), PD[1], (0, 32), n=9, backend=VM)
    _grids(maps, *[g + y for g, y in zip(grids, [(0, 32), (0, 64), (0, 64), (-8, 56)])], n=9)
    _result(out, maps, points=25, x=x, y=[8.0, 40.0], dx=0.75, dy=8.0, touches_edge=False, expanded=2,
            seeded=False)


def test_stability_region_stops_growing_after_max_expansions(monkeypatch):
    """The first rectangle above with max_expansions = 1: after one expansion the box of the second grid (-2..0.5 x
    8..40) is padded by two of its cells (0.5 and 8) -> (-3, 1.5) x (-8, 56), although the region touched its edge."""
    maps = _analytic_maps(monkeypatch, _box(-1.0, 2.0, 24.0, 20.0))
    out = design.stability_region(ORBIT, Controller(), PD[0], (0, 2), PD[1], (0, 32), n=9, max_expansions=1,
                                  backend=VM)
    _grids(maps, (0, 2, 0, 32), (-2, 2, 0, 64), (-3, 1.5, -8, 56), n=9)
    _result(out, maps, points=35, x=[-2.4375, 0.9375], y=[8.0, 40.0], expanded=1, touches_edge=False)


def test_stability_region_everywhere_stops_after_four_expansions_and_touches_the_edge(monkeypatch):
    """rho = 0.5 everywhere: every edge touches, so each of the default four expansions triples the grid,
    (0, 1) -> (-1, 2) -> (-4, 5) -> (-13, 14) -> (-40, 41); the whole last grid is the box, padded by two cells of
    40.5; the region still touches the edge (a bound is the grid's)."""
    maps = _analytic_maps(monkeypatch, lambda x, y: 0.5)
    out = design.stability_region(ORBIT, Controller(), PD[0], (0, 1), PD[1], (0, 1), n=3, backend=VM)
    ends = [(0, 1), (-1, 2), (-4, 5), (-13, 14), (-40, 41), (-121, 122)]
    _grids(maps, *[e + e for e in ends], n=3)
    _result(out, maps, points=9, x=[-121.0, 122.0], y=[-121.0, 122.0], touches_edge=True, expanded=4, seeded=False)


def test_stability_region_too_small_for_the_first_grid_is_found_from_the_seed(monkeypatch):
    """The rectangle 1 +- 0.0625 x 15 +- 0.75 falls between the points of the grid (-2, 8) x (-20, 80), 11 x 11;
    from the seed (1, 15) the grid restarts on a twentieth of the ranges' widths about it, (0.75, 1.25) x (12.5,
    17.5), where it is inside (0.95..1.05 x 14.5..15.5); padded by two cells (0.05, 0.5) -> (0.85, 1.15) x (13.5,
    16.5)."""
    maps = _analytic_maps(monkeypatch, _box(1.0, 0.0625, 15.0, 0.75))
    out = design.stability_region(ORBIT, Controller(), PD[0], (-2, 8), PD[1], (-20, 80), n=11, seed=(1.0, 15.0),
                                  backend=VM)
    _grids(maps, (-2, 8, -20, 80), (0.75, 1.25, 12.5, 17.5), (0.85, 1.15, 13.5, 16.5), n=11)
    _result(out, maps, points=25, x=[0.94, 1.06], y=[14.4, 15.6], dx=0.03, dy=0.3, touches_edge=False, expanded=0,
            seeded=True)


def test_stability_region_ignores_the_seed_when_the_first_grid_finds_the_region_and_passes_the_objective(
        monkeypatch):
    """objective 'controlled' (the rectangle (0, 2) x (0, 32) of the first test, now of the controlled radius; max
    |mu| must not be asked) with a seed: the first 9 x 9 grid finds the region, so the seed is not used; padded by two
    cells (0.25, 4) -> (-0.25, 2.25) x (-4, 36)."""
    maps = _analytic_maps(monkeypatch, _box(1.0, 1.0, 16.0, 16.0), "controlled_radius")
    monkeypatch.setattr(design, "spectral_radius", None)
    out = design.stability_region(ORBIT, Controller(), PD[0], (0, 2), PD[1], (0, 32), n=9, seed=(1.0, 16.0),
                                  objective="controlled", backend=VM)
    _grids(maps, (0, 2, 0, 32), (-0.25, 2.25, -4, 36), n=9)
    _result(out, maps, points=49, x=[0.0625, 1.9375], y=[1.0, 31.0], touches_edge=False, expanded=0, seeded=False)


@pytest.mark.parametrize("seed", [None, (1.0, 1.0)])
def test_stability_region_without_any_stabilising_point(monkeypatch, seed):
    """rho = 2 everywhere: no region (no bounds, not touching) on the first grid, or on the seed's box after it --
    and the search stops there."""
    maps = _analytic_maps(monkeypatch, lambda x, y: 2.0)
    out = design.stability_region(ORBIT, Controller(), PD[0], (0, 2), PD[1], (0, 4), n=5, seed=seed, backend=VM)
    boxes = [(0, 2, 0, 4)] + ([(0.95, 1.05, 0.9, 1.1)] if seed else [])
    _grids(maps, *boxes, n=5)
    _result(out, maps, points=0, x=None, y=None, touches_edge=False, expanded=0, seeded=seed is not None)


# --- optimise_gains on analytic objectives ----------------------------------------------------------------------------
def _analytic_objective(monkeypatch, f, measure="controlled_radius"):
    """design.<measure> becomes f(K_theta, K_omega); returns the list of the gains it is evaluated at, in order."""
    points = []

    def objective(orbit, controller, backend=None):
        assert orbit is ORBIT and backend == VM
        points.append((controller.gain_pitch, controller.gain_pitch_rate))
        return f(controller.gain_pitch, controller.gain_pitch_rate)

    monkeypatch.setattr(design, measure, objective)
    return points


def _spy_nelder_mead(monkeypatch):
    """Record every scipy.optimize.minimize call optimise_gains makes (start, keywords, result)."""
    calls, real = [], optimize.minimize

    def minimize(fun, x0, **kw):
        res = real(fun, x0, **kw)
        calls.append(dict(x0=np.array(x0, float), res=res, **kw))
        return res

    monkeypatch.setattr(optimize, "minimize", minimize)
    return calls


NM_OPTIONS = {"xatol": 1e-6, "fatol": 1e-10, "maxiter": 4000, "maxfev": 4000}


def _check_points(points, z, box, seed, lo=-np.inf, hi=np.inf):
    """The check's points are z + box u, u uniform in [-1, 1]^2 from NumPy's generator seeded with ``seed``, clipped
    to the bounds (1e-15: the same arithmetic)."""
    rng = np.random.default_rng(seed)
    expected = [np.clip(z + box * rng.uniform(-1, 1, 2), lo, hi) for _ in points]
    assert np.asarray(points) == pytest.approx(np.asarray(expected), abs=1e-15)


def test_optimal_gains_of_a_quadratic_bowl_are_its_minimum_found_as_documented(monkeypatch):
    """0.5 + 0.1 ((K_theta - 1.3)^2 + (K_omega + 2.7)^2 / 2), its minimiser (1.3, -2.7) off the 7 x 5 grid:
    the optimum is found to 1e-5 (Nelder-Mead's xatol 1e-6), its objective within 1e-10 of 0.5 (fatol), and the
    record is the documented procedure: the whole grid first, Nelder-Mead (SciPy's, with the tolerances and the
    evaluation cap of the signature) from its three best points and from the start given, the best local optimum,
    200 check points drawn with seed 0 within +-1e-3 relative (+-1e-3 absolute at least) of it and not below it,
    max |mu| (a different function here) at the optimum, every evaluation counted."""
    f = lambda x, y: 0.5 + 0.1 * ((x - 1.3) ** 2 + 0.5 * (y + 2.7) ** 2)  # noqa: E731
    points = _analytic_objective(monkeypatch, f)
    at_max = _analytic_objective(monkeypatch, lambda x, y: f(x, y) + 0.25, "spectral_radius")
    nm = _spy_nelder_mead(monkeypatch)
    grids = (np.linspace(-2, 4, 7), np.linspace(-10, 10, 5))
    base = Controller(latency_beats=2, gain_velocity_x=-3.0)
    opt = design.optimise_gains(ORBIT, base, PD, grids, starts=[(3.5, 6.0)], backend=VM)
    print(f"optimum {opt.gains}: {opt.rho:.12f}; {opt.evaluations} evaluations; check min {opt.check_min:.12f}")
    assert opt.gains == pytest.approx((1.3, -2.7), abs=1e-5) and 0.5 <= opt.rho <= 0.5 + 1e-10
    assert opt.names == PD and opt.objective == "controlled" and opt.rho == f(*opt.gains)
    assert opt.max_abs_multiplier == f(*opt.gains) + 0.25 and at_max == [opt.gains]
    grid = [(x, y) for x in grids[0] for y in grids[1]]
    assert sorted(points[:35]) == sorted(grid)
    best3 = sorted(grid, key=lambda g: f(*g))[:3]
    assert opt.starts == [list(g) for g in best3] + [[3.5, 6.0]]
    assert len(nm) == 4
    for call, start, local in zip(nm, opt.starts, opt.local_optima):
        assert np.array_equal(call["x0"], start) and call["method"] == "Nelder-Mead" and call["bounds"] is None
        assert call["options"] == NM_OPTIONS
        assert local == [*call["res"].x, call["res"].fun] and local[-1] == f(*local[:2])
    assert list(opt.gains) + [opt.rho] == min(opt.local_optima, key=lambda v: v[-1])
    checks = points[-200:]
    z = np.array(opt.gains)
    _check_points(checks, z, np.maximum(np.abs(z) * 1e-3, 1e-3), seed=0)
    assert opt.check_min == min(f(*p) for p in checks) and opt.check_min >= opt.rho - 1e-10
    assert opt.evaluations == len(points) == 35 + sum(c["res"].nfev for c in nm) + 200
    assert opt.controller == base.with_values(**dict(zip(PD, opt.gains)))
    assert opt.method == ("grid of 35 points, Nelder-Mead from the best 4 (xatol 1e-06, fatol 1e-10), checked on "
                          "200 random points within +-0.001 (relative)")
    d = json.loads(json.dumps(opt.to_dict()))
    assert d == {"names": list(PD), "gains": list(opt.gains), "rho": opt.rho,
                 "max_abs_multiplier": opt.max_abs_multiplier, "objective": "controlled",
                 "evaluations": opt.evaluations, "check_min": opt.check_min, "method": opt.method,
                 "controller": base.with_values(**dict(zip(PD, opt.gains))).to_dict()}
    assert Controller.from_dict(d["controller"]) == opt.controller


def test_optimal_gains_within_bounds_stop_at_the_nearest_corner_and_clip_starts_and_checks(monkeypatch):
    """The minimum (5, -20) lies outside the box [0, 2] x [-5, 5]: the optimum is its corner (2, -5) (1e-6), the
    bounds (as floats) are SciPy's, a start outside the box is clipped into it first (SciPy would warn: warnings are
    errors here), and the 50 check points about the corner (seed 7) are clipped into the box -- some onto each active
    bound, none beyond."""
    f = lambda x, y: 0.5 + (x - 5) ** 2 + (y + 20) ** 2  # noqa: E731
    points = _analytic_objective(monkeypatch, f, "spectral_radius")
    nm = _spy_nelder_mead(monkeypatch)
    box = [(0, 2), (-5, 5)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        opt = design.optimise_gains(ORBIT, Controller(), PD, (np.linspace(0, 2, 3), np.linspace(-5, 5, 3)),
                                    objective="max", check_points=50, seed=7, bounds=box, starts=[(3.0, -8.0)],
                                    backend=VM)
    print(f"optimum {opt.gains}: {opt.rho:.9f}, check min {opt.check_min:.9f}")
    assert opt.gains == pytest.approx((2.0, -5.0), abs=1e-6) and opt.rho == f(*opt.gains)
    assert [tuple(c["x0"]) for c in nm][-1] == (2.0, -5.0) and opt.starts[-1] == [3.0, -8.0]
    assert all(c["bounds"] == [(0.0, 2.0), (-5.0, 5.0)] and c["options"] == NM_OPTIONS for c in nm)
    assert all(0.0 <= x <= 2.0 and -5.0 <= y <= 5.0 for x, y in points)
    checks = points[-51:-1]  # the last evaluation is max |mu| at the optimum
    z = np.array(opt.gains)
    _check_points(checks, z, np.maximum(np.abs(z) * 1e-3, 1e-3), seed=7, lo=[0.0, -5.0], hi=[2.0, 5.0])
    assert any(x == 2.0 for x, _ in checks) and any(y == -5.0 for _, y in checks)
    assert opt.check_min == min(f(*p) for p in checks) >= opt.rho - 1e-10
    assert opt.evaluations == len(points) - 1
    assert opt.method == ("grid of 9 points, Nelder-Mead from the best 4 (xatol 1e-06, fatol 1e-10, within the "
                          "bounds [(0.0, 2.0), (-5.0, 5.0)]), checked on 50 random points within +-0.001 (relative)")


def test_equal_local_optima_keep_the_first_start_and_no_check_keeps_the_optimum(monkeypatch):
    """On a plateau (0.5 on the unit disc about (1, 1), like max |mu| on the heave plateau) every start stays where
    it is with the same objective: the first start's (the best grid point's) optimum is kept, not a later equal one.
    Without check points the check's minimum is the optimum's objective and only the grid and Nelder-Mead count."""
    points = _analytic_objective(monkeypatch, lambda x, y: 0.5 + max(0.0, (x - 1) ** 2 + (y - 1) ** 2 - 1))
    _analytic_objective(monkeypatch, lambda x, y: 0.9, "spectral_radius")
    nm = _spy_nelder_mead(monkeypatch)
    opt = design.optimise_gains(ORBIT, Controller(), PD, (np.linspace(0, 2, 5), np.linspace(0, 2, 5)),
                                check_points=0, backend=VM)
    values = [v[-1] for v in opt.local_optima]
    assert values == [0.5, 0.5, 0.5] and len({tuple(v[:2]) for v in opt.local_optima}) == 3
    assert list(opt.gains) == opt.local_optima[0][:2] and opt.rho == 0.5
    assert opt.check_min == 0.5 and opt.evaluations == len(points) == 25 + sum(c["res"].nfev for c in nm)
    assert opt.method.endswith("checked on 0 random points within +-0.001 (relative)")


@pytest.mark.parametrize("grids, bounds, message", [
    ((np.linspace(0, 1, 3),), None, "2 parameters need as many grids, got 1"),
    (COARSE, [(0, 1)], "bounds must be 2 pairs (lo, hi) with lo < hi, got [(0.0, 1.0)]"),
    (COARSE, [(0, 1), (2, 2)], "bounds must be 2 pairs (lo, hi) with lo < hi, got [(0.0, 1.0), (2.0, 2.0)]"),
    (COARSE, [(1, 0), (0, 1)], "bounds must be 2 pairs (lo, hi) with lo < hi, got [(1.0, 0.0), (0.0, 1.0)]"),
])
def test_optimal_gains_refuse_grids_and_bounds_that_do_not_fit_the_parameters_before_any_work(monkeypatch, grids,
                                                                                               bounds, message):
    """The count of parameters, the bounds as read, and what is wrong with them; nothing is evaluated."""
    points = _analytic_objective(monkeypatch, lambda x, y: 0.5)
    with pytest.raises(FlycasError) as e:
        design.optimise_gains(ORBIT, Controller(), PD, grids, bounds=bounds, backend=VM)
    assert str(e.value) == message and points == []


def test_optimal_gains_refuse_empty_grids_without_starts(monkeypatch):
    """Nothing to start from: refused with the reason (it was an AttributeError on None); a start of one's own is
    enough."""
    _analytic_objective(monkeypatch, lambda x, y: (x - 1) ** 2 + (y - 2) ** 2)
    _analytic_objective(monkeypatch, lambda x, y: 0.5, "spectral_radius")
    with pytest.raises(FlycasError) as e:
        design.optimise_gains(ORBIT, Controller(), PD, ([], []), check_points=0, backend=VM)
    assert str(e.value) == "optimise_gains needs a grid point or a start: every grid is empty and no starts are given"
    opt = design.optimise_gains(ORBIT, Controller(), PD, ([], []), starts=[(0.0, 0.0)], check_points=0, backend=VM)
    assert opt.gains == pytest.approx((1.0, 2.0), abs=1e-4)


# --- largest_stabilising_latency against a known minimum over the gains -----------------------------------------------
def _latency_optimiser(monkeypatch, rho_of_latency):
    """design.optimise_gains becomes one whose minimum over the gains at latency L is rho_of_latency(L), at gains
    (10 + L, -L); its calls are recorded (keywords without defaults: what the scan passes is what it gets)."""
    calls = []

    def optimise(orbit, controller, names, grids, objective=None, n_starts=None, check_points=None, backend=None):
        assert len(calls) < 60, "the bisection does not stop"
        L = controller.latency_beats
        calls.append(dict(orbit=orbit, controller=controller, names=names, grids=grids, objective=objective,
                          n_starts=n_starts, check_points=check_points, backend=backend))
        return types.SimpleNamespace(rho=rho_of_latency(L), gains=(10.0 + L, -L))

    monkeypatch.setattr(design, "optimise_gains", optimise)
    return calls


def _quarter_slope(L):
    """min rho = 0.5 + (L - 0.5) / 4: exactly 1 at L = 2.5 (dyadic: every bisection point is exact)."""
    return 0.5 + (L - 0.5) / 4


def test_largest_stabilising_latency_bisects_between_the_last_stabilisable_scan_point_and_the_next(monkeypatch):
    """Scan 0, 1, 2, 3 (min rho 0.375 ... 1.125) and bisect [2, 3] to 1/8 beat: 2.5 (rho exactly 1: not
    stabilisable) -> 2.25 -> 2.375, where the bracket is 1/8 wide: L* = 2.375 beats = 9.5 ms at a period of 4 ms,
    rho 0.96875 below and 1 above.  Each step asks the optimiser for the objective given, its three starts and no
    random check, with the controller at that latency (its other parameters kept)."""
    calls = _latency_optimiser(monkeypatch, _quarter_slope)
    grids = (np.linspace(0, 1, 3), np.linspace(0, 2, 3))
    base = Controller(gain_velocity_x=-3.0, roll_actuator=ROLL)
    lim = design.largest_stabilising_latency(ORBIT, base, list(PD), grids, [0, 1, 2, 3], tolerance=0.125,
                                             objective="lateral", backend=VM)
    samples = [[0.0, 0.375], [1.0, 0.625], [2.0, 0.875], [2.25, 0.9375], [2.375, 0.96875], [2.5, 1.0], [3.0, 1.125]]
    assert lim == LatencyLimit(2.375, 9.5, 0.96875, 1.0, (12.375, -2.375), PD, samples, 0.125)
    assert [c["controller"].latency_beats for c in calls] == [0, 1, 2, 3, 2.5, 2.25, 2.375]
    for c in calls:
        assert c["controller"] == base.with_values(controller_latency_beats=c["controller"].latency_beats)
        assert (c["orbit"], c["names"], c["grids"], c["objective"], c["n_starts"], c["check_points"],
                c["backend"]) == (ORBIT, PD, grids, "lateral", 3, 0, VM)
    d = json.loads(json.dumps(lim.to_dict()))
    assert d == {"latency_beats": 2.375, "latency_ms": 9.5, "rho_below": 0.96875, "rho_above": 1.0,
                 "gains_below": [12.375, -2.375], "names": list(PD), "samples": samples, "tolerance_beats": 0.125}


def test_largest_stabilising_latency_to_the_default_tolerance_and_a_boundary_on_the_scan(monkeypatch):
    """By default the objective is max |mu| and the tolerance 1e-3 beat: ten halvings of [2, 3] leave L* within
    1e-3 below 2.5.  A scan point at rho = 1 exactly (L = 2.5) is not stabilisable: the bisection runs below it.  A
    bracket of one tolerance is not bisected."""
    calls = _latency_optimiser(monkeypatch, _quarter_slope)
    lim = design.largest_stabilising_latency(ORBIT, Controller(), PD, COARSE, [2.0, 3.0], backend=VM)
    print(f"L* = {lim.latency_beats} beats from {len(lim.samples)} samples")
    assert 2.5 - 1e-3 <= lim.latency_beats < 2.5 and len(lim.samples) == 12 and lim.tolerance_beats == 1e-3
    above = min(L for L, r in lim.samples if r >= 1.0)
    assert above - lim.latency_beats <= 1e-3 and lim.rho_below < 1.0 <= lim.rho_above == _quarter_slope(above)
    assert {c["objective"] for c in calls} == {"max"}
    lim = design.largest_stabilising_latency(ORBIT, Controller(), PD, COARSE, [1.0, 2.5], tolerance=0.75, backend=VM)
    assert (lim.latency_beats, lim.rho_below, lim.rho_above) == (1.75, 0.8125, 1.0)
    # a bracket no wider than the tolerance is not bisected: the scan's own neighbours
    lim = design.largest_stabilising_latency(ORBIT, Controller(), PD, COARSE, [0, 1, 2, 3], tolerance=1.0, backend=VM)
    assert (lim.latency_beats, lim.rho_below, lim.rho_above, len(lim.samples)) == (2.0, 0.875, 1.125, 4)


@pytest.mark.parametrize("rho, message", [
    (1.5, "no latency of the scan is stabilisable with these gains"),
    (0.5, "every latency of the scan up to 3.0 beats is stabilisable: extend the scan"),
])
def test_largest_stabilising_latency_refuses_a_scan_that_does_not_bracket_it(monkeypatch, rho, message):
    """Nothing stabilisable, or everything up to the scan's last latency (named): no bracket to bisect."""
    _latency_optimiser(monkeypatch, lambda L: rho)
    with pytest.raises(FlycasError) as e:
        design.largest_stabilising_latency(ORBIT, Controller(), PD, COARSE, [0, 1, 2, 3], backend=VM)
    assert str(e.value) == message


def test_gain_optimum_to_dict_writes_every_reported_field():
    """A GainOptimum built by hand: to_dict has the documented fields (the starts and local optima stay out), the
    names and gains as lists and the controller's own dictionary."""
    c = Controller(gain_pitch=0.5, gain_pitch_rate=9.0)
    opt = GainOptimum(PD, (0.5, 9.0), 0.8, 0.98, "itae", 123, 0.81, c, "by hand", [[0.0, 1.0]], [[0.5, 9.0, 0.8]])
    assert opt.to_dict() == {"names": list(PD), "gains": [0.5, 9.0], "rho": 0.8, "max_abs_multiplier": 0.98,
                             "objective": "itae", "evaluations": 123, "check_min": 0.81, "method": "by hand",
                             "controller": c.to_dict()}
