"""Owner tests of the 3-D control's three modules, unit by unit: flycas.control.actuators3d (the wings' angles
against the base family shifted by hand and the longitudinal pause), flycas.control.beat_map3d (the linearised 3-D
beat map against the longitudinal one on the same RK4 grid, the Newton polish, the pitch check) and
flycas.control.closed_loop3d (the augmented matrix against the law stepped by hand, the mode labels on hand-made
and on real eigenvectors, the heading, the results' fields and the plumbing, with spies where only a branch is
checked).

Cheap by design: the 55 deg descent of tests/test_control3d.py (its fixture), every beat map on a uniform 40-step
RK4 grid with the CasADi VM backend (nothing is compiled), small hand-made matrices where a function needs only
matrices.  The cross-checks against the nonlinear fly are tests/test_control3d.py's."""

import dataclasses
import json
import math

import casadi as ca
import numpy as np
import pytest

from flycas.control import ActuatedKinematics3D, Controller, closed_loop3d, controlled_orbit
from flycas.control import beat_map as beat_map_long
from flycas.control import beat_map3d
from flycas.control.actuators import ActuatedKinematics, input_values
from flycas.control.actuators3d import INPUT_NAMES_3D, input_values_3d
from flycas.control.beat_map import beat_steps, linearise_beat, uniform_grid
from flycas.control.beat_map3d import (BeatLinearisation3D, actuated_options_3d, beat_function_3d,
                                       linearise_beat_3d, state_map_3d)
from flycas.control.closed_loop import ControlledOrbit, orbit_grid
from flycas.control.closed_loop3d import (ClosedLoop3D, ControlledOrbit3D, _longitudinal_entries, attach_controller,
                                          closed_loop_3d, closed_loop_matrix_3d, closed_loop_state_names_3d,
                                          controlled_orbit_3d, mode_labels, orbit_linearisation_3d)
from flycas.control.controller import ControlLaw3D
from flycas.errors import FlycasError
from flycas.kinematics_families import FourierKinematics, PaperKinematics
from flycas.model import ModelOptions
from flycas.params import PARAM_NAMES, FlyParams, ParamView
from flycas.states import MINIMAL_3D_NAMES, poincare_to_minimal
from tests.test_closed_loop import _step_delayed_law
from tests.test_control3d import ROLL, _match, descent  # noqa: F401  (descent: the module-scoped orbit fixture)

VM = "vm"
GRID = uniform_grid(40)
WPD, SMD = "wing_pitch_difference", "stroke_mean_difference"
SYM = [0, 2, 4, 7]        # (v_x, v_z, theta_b, omega_y) in z, written out from MINIMAL_3D_NAMES
LAT = [1, 3, 5, 6, 8]     # (v_y, phi_b, psi_b, omega_x, omega_z)
PSI = 5
SENSED_Z = [4, 7, 0, 3, 6, 5, 8]  # theta_b, omega_y, v_x, phi_b, omega_x, psi_b, omega_z in z
# tau_a = 0.3 is a point of the 40-step grid, the sensing instant 0.3 + 0.4625 = 0.7625 is not (30.5 steps): the beat
# has 41 steps.  The default pause (centre 90 deg, half-width 30 deg) straddles tau_a = 0.3 (108 deg).
TAU, OFFSET = 0.3, 0.4625
GAINS_3D = dict(gain_pitch=0.3, gain_pitch_rate=8.0, gain_pitch_integral=0.002, gain_roll=1.0, gain_roll_rate=10.0,
                gain_roll_integral=0.02, gain_yaw_rate=5.0)
C_FREE = Controller(latency_beats=1, roll_actuator=ROLL, yaw_actuator=WPD, **GAINS_3D)
C_HELD = C_FREE.with_values(controller_gain_yaw=0.5)


@pytest.fixture(scope="module")
def orbit(descent):
    """The descent without its (seconds-long, lazily computed) error estimate, so that to_dict stays cheap."""
    return dataclasses.replace(descent, error_estimate_from=None)


@pytest.fixture(scope="module")
def pair(descent):
    """The 3-D linearisation (pitch actuator stroke_amplitude) and the longitudinal one of the same actuator, at
    tau_a = 0.3, theta_m = 0.4625 on the same uniform 40-step grid (VM)."""
    m, p = descent.model_options, descent.params
    lin3 = linearise_beat_3d(descent.s0, p, m, ActuatedKinematics3D(m.kinematics, "stroke_amplitude", ROLL, WPD),
                             TAU, OFFSET, grid=GRID, backend=VM)
    long = linearise_beat(descent.s0, p, m, ActuatedKinematics(m.kinematics, "stroke_amplitude"), TAU, OFFSET,
                          backend=VM, grid=GRID)
    return lin3, long


@pytest.fixture(scope="module")
def free(orbit):
    """PID on pitch, roll and yaw rate at L = 1 (the heading neutral), 40 RK4 steps, VM."""
    return controlled_orbit_3d(orbit, C_FREE, steps=40, backend=VM)


@pytest.fixture(scope="module")
def held(orbit):
    """As ``free`` with yaw-angle feedback (the heading held)."""
    return controlled_orbit_3d(orbit, C_HELD, steps=40, backend=VM)


# --- actuators3d --------------------------------------------------------------------------------------------------
def _wing(fam, vec, t, side=None):
    """(phi, theta, psi) [rad] of one wing of ``fam`` (``side`` None: its ``angles``) at t [ms], parameters vec."""
    P = ParamView(ca.DM(np.asarray(vec, dtype=float)))
    out = fam.angles(t, P) if side is None else fam.side_angles(t, P, side)
    return np.array([float(a) for a in out])


def _shifted_vector(shifts):
    """FlyParams()'s vector with internal fields shifted by hand (rad; the vector holds internal units)."""
    v = FlyParams().to_vector()
    for fld, d in shifts.items():
        v[PARAM_NAMES.index(f"{fld}_deg")] += d
    return v


def test_input_values_3d_orders_the_nine_inputs_and_refuses_other_lengths():
    """The nine inputs in the order of INPUT_NAMES_3D (commands previous then current, in (pitch, roll, yaw), tau_a,
    the pause's centre and half-width, by default 90 and 30 deg), as floats; 2 or 4 commands are refused, naming
    both counts."""
    assert INPUT_NAMES_3D == ("pitch_previous", "roll_previous", "yaw_previous", "pitch_current", "roll_current",
                              "yaw_current", "actuation_phase", "pause_phase", "pause_half_width")
    v = input_values_3d(np.array([1, 2, 3]), (4, 5, 6), 0.25, 1.5, 0.2)
    assert v == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.25, 1.5, 0.2] and all(type(x) is float for x in v)
    assert input_values_3d((0, 0, 0), (0, 0, 0), 0)[7:] == [math.pi / 2, math.pi / 6]
    with pytest.raises(FlycasError, match=r"expected 3 entries \(pitch, roll, yaw\), got 2 and 3"):
        input_values_3d((1, 2), (1, 2, 3), 0.0)
    with pytest.raises(FlycasError, match=r"expected 3 entries \(pitch, roll, yaw\), got 3 and 4"):
        input_values_3d((1, 2, 3), (1, 2, 3, 4), 0.0)


def test_family_wraps_its_base_and_refuses_actuated_bases_and_unknown_names():
    """The base may be given by name ('paper'); a given family is kept; the coefficients are the base's followed by
    the nine inputs; an actuated base (longitudinal or 3-D) is refused, and an unknown actuator name of each channel
    is refused naming the channel, the name and the closest valid one."""
    assert ActuatedKinematics3D(base="paper").base == PaperKinematics()
    fourier = FourierKinematics(orders=(2, 0, 1))
    fam = ActuatedKinematics3D(fourier)
    assert fam.base == fourier and fam.orders == (2, 0, 1)
    assert fam.coefficient_names() == tuple(fourier.coefficient_names()) + INPUT_NAMES_3D
    assert len(fam.coefficient_names()) == 6 + 9
    for base in (ActuatedKinematics(), ActuatedKinematics3D()):
        with pytest.raises(FlycasError, match="^an actuated kinematics family cannot be actuated again$"):
            ActuatedKinematics3D(base)
    cases = ((dict(pitch="stroke_meen"), "pitch actuator 'stroke_meen'", "stroke_mean"),
             (dict(roll="stroke_amplitude_diference"), "roll actuator 'stroke_amplitude_diference'", ROLL),
             (dict(yaw="wing_pitch_diff"), "yaw actuator 'wing_pitch_diff'", WPD),
             (dict(roll=WPD), f"roll actuator '{WPD}'", ROLL))  # a yaw actuator is not a roll actuator
    for kw, what, hint in cases:
        with pytest.raises(FlycasError) as err:
            ActuatedKinematics3D(**kw)
        assert str(err.value).startswith(f"unknown {what}") and repr(hint) in str(err.value)


@pytest.mark.parametrize("pitch, yaw, fields", [
    ("stroke_amplitude", WPD, ("stroke_amplitude", "stroke_amplitude", "wing_pitch_mean")),
    ("wing_pitch_mean", WPD, ("wing_pitch_mean", "stroke_amplitude", "wing_pitch_mean")),
    ("stroke_mean", SMD, ("stroke_mean", "stroke_amplitude", "stroke_mean")),
])
def test_channels_on_one_field_add_at_both_ends_of_the_beat(pitch, yaw, fields):
    """At the start of the beat (s = f t - tau_a = 0, sigma = 0) the commands are the previous ones, at its end
    (s = 1, sigma(1) = 1) the current ones; each wing is then the base family with its fields shifted by hand: the
    pitch actuator's by u_pitch on both wings, the roll and yaw fields by +u/2 on the right wing and -u/2 on the left
    -- added where two channels share a field (stroke amplitude: pitch and roll; wing pitch or stroke mean: pitch
    and yaw).  tau_a = 0.2 and distinct commands per channel and beat end; ``angles`` is the right wing.  Both sides
    evaluate the same trigonometric expressions in double precision: equal to 1e-12 rad."""
    fam = ActuatedKinematics3D(PaperKinematics(), pitch, ROLL, yaw)
    prev, cur, tau = (0.03, -0.08, 0.05), (-0.06, 0.1, -0.04), 0.2
    T = FlyParams().period
    vec = np.concatenate([FlyParams().to_vector(), input_values_3d(prev, cur, tau)])
    base = PaperKinematics()
    worst = 0.0
    for t, u in ((tau * T, prev), ((tau + 1.0) * T, cur)):
        for side, sign in (("right", 1.0), ("left", -1.0)):
            shifts = {}
            for fld, d in zip(fields, (u[0], sign * u[1] / 2, sign * u[2] / 2)):
                shifts[fld] = shifts.get(fld, 0.0) + d
            want = _wing(base, _shifted_vector(shifts), t)
            worst = max(worst, float(np.max(np.abs(_wing(fam, vec, t, side) - want))))
            if side == "right":
                worst = max(worst, float(np.max(np.abs(_wing(fam, vec, t) - want))))
    assert worst <= 1e-12
    # not trivially equal: the commands move the wings by more than 1e-3 rad
    assert np.max(np.abs(_wing(fam, vec, T * (tau + 1.0), "left") - _wing(base, FlyParams().to_vector(),
                                                                             T * (tau + 1.0)))) > 1e-3


@pytest.mark.parametrize("roll_yaw", [(0.0, 0.0), (0.12, -0.07)], ids=["symmetric", "constant-asymmetry"])
def test_pause_pitch_actuator_is_the_longitudinal_pause_on_each_wing(roll_yaw):
    """Pitch actuator 'pause' (0.1 -> 0.25 ms, tau_a = 0.25, centre 180 deg, half-width 30 deg: the bump at 90 deg
    into the beat): with zero roll and yaw commands both wings are the longitudinal ActuatedKinematics(base,
    'pause'); with constant roll and yaw commands (previous = current) each wing is the longitudinal pause on the
    base shifted by +-u/2 (stroke amplitude, wing pitch) by hand.  At s = 0.1 .. 0.6 into the beat, the bump's
    inside (0.2, 0.3) included, where the pause moves the wings by more than 1e-3 rad; same formulas in double
    precision: 1e-12 rad."""
    u_r, u_y = roll_yaw
    tau, x_p, w = 0.25, math.pi, math.pi / 6
    fam = ActuatedKinematics3D(PaperKinematics(), "pause", ROLL, WPD)
    ref = ActuatedKinematics(PaperKinematics(), "pause")
    T = FlyParams().period
    vec = np.concatenate([FlyParams().to_vector(), input_values_3d((0.1, u_r, u_y), (0.25, u_r, u_y), tau, x_p, w)])
    moved, worst = 0.0, 0.0
    for s in (0.1, 0.2, 0.3, 0.6):
        t = (tau + s) * T
        for side, sign in (("right", 1.0), ("left", -1.0)):
            shifted = _shifted_vector({"stroke_amplitude": sign * u_r / 2, "wing_pitch_mean": sign * u_y / 2})
            want = _wing(ref, np.concatenate([shifted, input_values(0.1, 0.25, tau, x_p, w)]), t)
            worst = max(worst, float(np.max(np.abs(_wing(fam, vec, t, side) - want))))
            moved = max(moved, float(np.max(np.abs(want - _wing(PaperKinematics(), shifted, t)))))
    assert worst <= 1e-12 and moved > 1e-3


# --- beat_map3d ---------------------------------------------------------------------------------------------------
def test_actuated_options_3d_wraps_the_models_own_family_only():
    """The 3-D actuated options are the model's with the family wrapped (everything else kept); a wrapper of another
    family is refused."""
    model = dataclasses.replace(ModelOptions(), kinematics=FourierKinematics(orders=(1, 0, 1)))
    kin = ActuatedKinematics3D(model.kinematics, "wing_pitch_mean", ROLL, SMD)
    opts = actuated_options_3d(model, kin)
    assert opts.kinematics is kin and opts == dataclasses.replace(model, kinematics=kin)
    with pytest.raises(FlycasError, match="^the actuated family must wrap the model's own kinematics family$"):
        actuated_options_3d(ModelOptions(), kin)


def test_3d_linearisation_contains_the_longitudinal_one_and_the_heading(pair):
    """On the same grid and timing, the symmetric block of the 3-D map is the longitudinal beat map (docs/MODEL.md:
    the same RK4 steps of the same dynamics on symmetric states): the section state, A, the pitch column of B0, B1,
    the sensed (theta_b, omega_y, v_x) rows of H, G0, G1 and the set point, to 1e-9 relative (both fixed points
    are polished by Newton to 1e-11 or better, and A, B are O(1) .. O(100)); the mirror symmetry decouples them from
    the lateral block exactly (1e-12 of the largest entry); psi is cyclic: A e_psi = e_psi (the ``heading``), and
    the open-loop multipliers (sorted by decreasing modulus) hold 1 and the longitudinal ones."""
    lin3, long = pair
    S, L, ix = SYM, LAT, np.ix_
    assert lin3.A.shape == (9, 9) and lin3.B0.shape == lin3.B1.shape == (9, 3)
    assert lin3.H.shape == (7, 9) and lin3.G0.shape == lin3.G1.shape == (7, 3) and lin3.y_sensed.shape == (7,)

    def close(a, b):
        return np.max(np.abs(np.asarray(a) - np.asarray(b))) <= 1e-9 * max(1.0, np.max(np.abs(b)))

    sensed = [2, 3, 0]  # theta_b, omega_y, v_x in the Poincare state
    assert close(lin3.z_section[S], long.s_section) and close(lin3.A[ix(S, S)], long.A)
    assert close(lin3.B0[S, 0], long.B0) and close(lin3.B1[S, 0], long.B1)
    assert close(lin3.H[ix([0, 1, 2], S)], long.H[sensed]) and close(lin3.y_sensed[:3], long.s_sensed[sensed])
    assert close(lin3.G0[:3, 0], long.G0[sensed]) and close(lin3.G1[:3, 0], long.G1[sensed])
    assert np.max(np.abs(long.G1)) > 1e-3 and np.max(np.abs(long.H - np.eye(4))) > 1e-3  # sensed inside the beat
    for M, rows, cols in ((lin3.A, L, S), (lin3.A, S, L), (lin3.B0, L, [0]), (lin3.B0, S, [1, 2]),
                          (lin3.B1, L, [0]), (lin3.B1, S, [1, 2]), (lin3.H, [3, 4, 5, 6], S), (lin3.H, [0, 1, 2], L),
                          (lin3.G1, [3, 4, 5, 6], [0]), (lin3.G1, [0, 1, 2], [1, 2])):
        assert np.max(np.abs(M[ix(rows, cols)])) <= 1e-12 * np.max(np.abs(M))
    assert np.max(np.abs(lin3.z_section[L])) == 0.0 and np.max(np.abs(lin3.y_sensed[3:])) <= 1e-15
    assert np.max(np.abs(lin3.B1[ix(L, [1, 2])])) > 1e-4  # the roll and yaw actuators act laterally
    e = lin3.heading
    assert MINIMAL_3D_NAMES[PSI] == "psi_b" and np.array_equal(e, np.eye(9)[PSI])
    assert np.max(np.abs(lin3.A @ e - e)) <= 1e-13
    mu = lin3.open_loop_multipliers
    assert len(mu) == 9 and np.all(np.diff(np.abs(mu)) <= 1e-15)
    assert _match(np.sort_complex(np.linalg.eigvals(lin3.A)), mu) <= 1e-15
    assert np.min(np.abs(mu - 1.0)) <= 1e-12 and _match(long.open_loop_multipliers, mu) <= 1e-9
    assert (lin3.actuation_phase, lin3.sensing_offset, lin3.steps) == (TAU, OFFSET, 41)
    assert lin3.period == 1e3 / 250.0  # the default f = 250 Hz: T = 4 ms
    assert lin3.actuators == ("stroke_amplitude", ROLL, WPD)
    assert lin3.fixed_point_residual <= beat_map3d.FIXED_POINT_TOL


def test_newton_polishes_the_carried_state_into_the_grids_fixed_point(pair, descent, monkeypatch):
    """The orbit's state carried to tau_a on a coarser grid than the orbit's own is not the coarse map's fixed point
    (|P(z) - z| > 1e-9, RK4's 40-step error); Newton makes it one: P(z_section) - z_section within FIXED_POINT_TOL
    = 1e-12, by the beat map without sensitivities (state_map_3d).  With the polish switched off (the tolerance
    1 m/s, so the first residual passes) the section state is the carried state itself: the longitudinal beat map's
    carried state (its tolerance switched off alike), with the same residual, to round-off (1e-13).  The backend
    asked for is the one every model of the map is built with (spied)."""
    lin3, _ = pair
    m, p = descent.model_options, descent.params
    kin = ActuatedKinematics3D(m.kinematics, "stroke_amplitude", ROLL, WPD)
    opts = actuated_options_3d(m, kin)
    taus, hs, _ = beat_steps(GRID, TAU, OFFSET)
    pause = [math.pi / 2, math.pi / 6]
    end = np.asarray(state_map_3d(opts, len(taus), VM)(lin3.z_section, p.to_vector(), np.zeros(6), TAU, pause, taus,
                                                       hs)[0]).ravel()
    assert np.max(np.abs(end - lin3.z_section)) <= 1e-12
    monkeypatch.setattr(beat_map3d, "FIXED_POINT_TOL", 1.0)
    monkeypatch.setattr(beat_map_long, "FIXED_POINT_TOL", 1.0)
    backends = _spy_backends(monkeypatch)
    raw3 = linearise_beat_3d(descent.s0, p, m, kin, TAU, OFFSET, grid=GRID, backend=VM)
    assert len(backends) >= 3 and set(backends) == {VM}  # resolved, the carry and the beat function built
    raw = linearise_beat(descent.s0, p, m, ActuatedKinematics(m.kinematics, "stroke_amplitude"), TAU, OFFSET,
                         backend=VM, grid=GRID)
    print(f"carried state: |P(z) - z| = {raw3.fixed_point_residual:.2e}; polished {lin3.fixed_point_residual:.1e}")
    assert raw3.fixed_point_residual > 1e-9
    assert abs(raw3.fixed_point_residual - raw.fixed_point_residual) <= 1e-13
    assert np.max(np.abs(raw3.z_section[SYM] - raw.s_section)) <= 1e-13
    assert np.max(np.abs(raw3.z_section[SYM] - lin3.z_section[SYM])) > 1e-9  # the polish moved it


def test_unconverged_newton_reports_the_map_at_the_state_it_returns(pair, descent, monkeypatch):
    """Newton halved (np.linalg.solve's step x 1/2) does not reach 1e-12 in its 8 steps: the linearisation returned
    is then the one at its z_section -- the residual max |P(z) - z| and A = dP/dz by state_map_3d at that state (to
    round-off), not at the state before the last step (whose residual is twice as large)."""
    m, p = descent.model_options, descent.params
    kin = ActuatedKinematics3D(m.kinematics, "stroke_amplitude", ROLL, WPD)
    solve = np.linalg.solve
    monkeypatch.setattr(np.linalg, "solve", lambda A, b: 0.5 * solve(A, b))
    lin = linearise_beat_3d(descent.s0, p, m, kin, TAU, OFFSET, grid=GRID, backend=VM)
    taus, hs, _ = beat_steps(GRID, TAU, OFFSET)
    end, J = (np.asarray(v) for v in state_map_3d(actuated_options_3d(m, kin), len(taus), VM)(
        lin.z_section, p.to_vector(), np.zeros(6), TAU, [math.pi / 2, math.pi / 6], taus, hs))
    residual = float(np.max(np.abs(end.ravel() - lin.z_section)))
    print(f"halved Newton after 8 steps: |P(z) - z| = {residual:.2e}, reported {lin.fixed_point_residual:.2e}")
    assert residual > 1e-11 and abs(lin.fixed_point_residual - residual) <= 1e-3 * residual
    assert np.max(np.abs(lin.A - J)) <= 1e-12 * np.max(np.abs(J))


def _spy_backends(monkeypatch):
    """The backends the 3-D beat map resolves and builds its right-hand sides with (spied; built with VM)."""
    import flycas.backend

    seen = []
    beat_function_3d.cache_clear()  # built anew, with the spied right-hand side
    state_map_3d.cache_clear()
    resolve, rhs = flycas.backend.resolve_backend, beat_map3d.minimal_rhs
    monkeypatch.setattr(flycas.backend, "resolve_backend", lambda b=None: seen.append(b) or resolve(b))
    monkeypatch.setattr(beat_map3d, "minimal_rhs", lambda options, b: seen.append(b) or rhs(options, VM))
    return seen


def test_pitch_check_sees_the_pitch_at_the_section_end_and_sensing(pair, descent, monkeypatch):
    """The 3-D map refuses pitches near the Tait-Bryan singularity: it checks theta_b at the section, at the beat's
    end (equal: a fixed point) and at the sensing instant (spied), and with the limit lowered to 1e-3 deg the refusal
    says where and the largest of the three in deg."""
    import flycas.stability3d as stability3d

    lin3, _ = pair
    seen = []
    real = beat_map3d.check_pitch

    def spy(thetas, where=""):
        seen.extend(float(v) for v in thetas)
        return real(thetas, where)

    monkeypatch.setattr(beat_map3d, "check_pitch", spy)
    monkeypatch.setattr(stability3d, "MAX_PITCH_DEG", 1e-3)
    m = descent.model_options
    with pytest.raises(FlycasError) as err:
        linearise_beat_3d(descent.s0, descent.params, m, ActuatedKinematics3D(m.kinematics, "stroke_amplitude", ROLL,
                                                                              WPD), TAU, OFFSET, grid=GRID, backend=VM)
    want = sorted([lin3.z_section[4], lin3.z_section[4], lin3.y_sensed[0]])
    assert len(seen) == 3 and np.max(np.abs(np.sort(seen) - want)) <= 1e-12
    assert abs(lin3.z_section[4] - lin3.y_sensed[0]) > 1e-3 and abs(lin3.y_sensed[0]) > 1e-3
    worst = math.degrees(max(abs(v) for v in want))
    assert str(err.value).startswith(f"the 3-D beat map: the body pitch reaches {worst:.1f} deg")


def test_pause_is_checked_for_the_pause_actuator_only_and_the_default_grid(descent, monkeypatch):
    """The pause pitch actuator's bump must lie inside the beat: the default pause (90 +- 30 deg) straddles
    tau_a = 0.3 (108 deg) and is refused before any work, naming the phases (the other pitch actuators ignore the
    pause: the ``pair`` fixture linearises at that tau_a).  Without a grid the map takes DEFAULT_STEPS uniform steps
    (lowered to 20 here); at theta_m = 0 the sensed quantities are the section state's own coordinates, H = C (the
    unit rows of theta_b, omega_y, v_x, phi_b, omega_x, psi_b, omega_z), G0 = G1 = 0, exactly."""
    m, p = descent.model_options, descent.params
    with pytest.raises(FlycasError, match=r"the pause \(centre 90 deg, half-width 30 deg of wing phase\) straddles "
                                          r"the actuation phase 108 deg"):
        linearise_beat_3d(descent.s0, p, m, ActuatedKinematics3D(m.kinematics, "pause"), TAU, 0.0, backend=VM)
    monkeypatch.setattr(beat_map3d, "DEFAULT_STEPS", 20)
    backends = _spy_backends(monkeypatch)
    lin = linearise_beat_3d(descent.s0, p, m, ActuatedKinematics3D(m.kinematics), backend=VM)
    assert len(backends) >= 2 and set(backends) == {VM}  # resolved, and the beat function built
    assert lin.steps == 20 and (lin.actuation_phase, lin.sensing_offset) == (0.0, 0.0)
    assert np.array_equal(lin.H, np.eye(9)[SENSED_Z]) and not np.any(lin.G0) and not np.any(lin.G1)
    assert np.array_equal(lin.y_sensed, lin.z_section[SENSED_Z])


def test_beat_function_3d_is_the_state_map_with_its_sensitivities(descent):
    """beat_function_3d's end state and its d/dz0 block are state_map_3d's for the same steps and inputs; its
    mid-beat state is state_map_3d's after the first n1 steps (n1 = 0: z0 itself, d z_mid/d(z0, u) = [I 0]), from
    an asymmetric state with nonzero commands.  One RK4 chain evaluated twice: 1e-13."""
    m = descent.model_options
    opts = actuated_options_3d(m, ActuatedKinematics3D(m.kinematics))
    taus, hs, n1 = beat_steps(uniform_grid(16), 0.25, 0.4)
    assert (len(taus), n1) == (17, 7)  # the sensing instant 0.65 splits the 11th step of 16 (10.4)
    z0 = poincare_to_minimal(descent.s0) + np.array([0.0, 0.02, 0.0, 0.05, 0.0, 0.3, -0.01, 0.0, 0.02])
    pb, u, pause = descent.params.to_vector(), np.array([0.02, -0.03, 0.04, 0.01, 0.05, -0.02]), [math.pi / 2, 0.5]
    end, mid, J_end, J_mid = (np.asarray(v) for v in beat_function_3d(opts, len(taus), n1, VM)(
        z0, pb, u, 0.25, pause, taus, hs))
    assert J_end.shape == J_mid.shape == (9, 15)
    for n, (z, J) in ((len(taus), (end, J_end)), (n1, (mid, J_mid))):
        z_ref, J_ref = (np.asarray(v) for v in state_map_3d(opts, n, VM)(z0, pb, u, 0.25, pause, taus[:n], hs[:n]))
        assert np.max(np.abs(z.ravel() - z_ref.ravel())) <= 1e-13
        assert np.max(np.abs(J[:, :9] - J_ref)) <= 1e-13 * np.max(np.abs(J_ref))
    _, mid0, _, J0 = (np.asarray(v) for v in beat_function_3d(opts, len(taus), 0, VM)(
        z0, pb, u, 0.25, pause, taus, hs))
    assert np.array_equal(mid0.ravel(), z0) and np.array_equal(J0, np.eye(9, 15))


# --- closed_loop3d: the augmented state and matrix -------------------------------------------------------------------
def test_state_names_and_longitudinal_entries_of_a_full_law():
    """L = 2 with pitch, roll and yaw actuators and the pitch and roll integrals: (z, the two integrals, the seven
    sensed quantities at k-1 then k-2, the three commands); the longitudinal entries are the symmetric coordinates,
    the pitch integral, the sensed theta_b, omega_y, v_x and the pitch command (written out)."""
    law = Controller(latency_beats=2, roll_actuator=ROLL, yaw_actuator=WPD, gain_pitch_integral=0.01,
                     gain_roll_integral=-0.02, gain_yaw_rate=1.0).law_3d()
    sensed = ["theta_b", "omega_y", "v_x", "phi_b", "omega_x", "psi_b", "omega_z"]
    names = (["v_x", "v_y", "v_z", "phi_b", "theta_b", "psi_b", "omega_x", "omega_y", "omega_z",
              "integral_theta_b", "integral_phi_b"] + [f"{q}[k-1]" for q in sensed] + [f"{q}[k-2]" for q in sensed]
             + ["u_pitch[k-1]", "u_roll[k-1]", "u_yaw[k-1]"])
    assert closed_loop_state_names_3d(law) == names
    t, f = True, False
    delay = [t, t, t, f, f, f, f]
    sym = [t, f, t, f, t, f, f, t, f] + [t, f] + delay + delay + [t, f, f]
    assert _longitudinal_entries(law).tolist() == sym
    no_delay = Controller(latency_beats=0, gain_pitch=0.2).law_3d()
    assert closed_loop_state_names_3d(no_delay) == list(MINIMAL_3D_NAMES) + ["u_pitch[k-1]"]
    assert _longitudinal_entries(no_delay).tolist() == [t, f, t, f, t, f, f, t, f, t]


def _random_lin(rng, tau, offset, period=4.5):
    """A hand-made BeatLinearisation3D: random A, B0, B1, H, G0, G1 at the given timing."""
    A, B0, B1 = rng.normal(size=(9, 9)) / 3, rng.normal(size=(9, 3)), rng.normal(size=(9, 3))
    H, G0, G1 = rng.normal(size=(7, 9)), rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    return BeatLinearisation3D(A, B0, B1, H, G0, G1, np.zeros(9), np.zeros(7), tau, offset, period, 40, 0.0,
                               ("stroke_mean", ROLL, WPD))


def _hand_matrix(lin, law):
    """The closed-loop matrix column by column: each unit augmented state stepped one beat by the law written out
    (tests.test_closed_loop._step_delayed_law) on the channels the law drives and the quantities it senses."""
    ch, se = list(law.channels), list(law.sensed)
    A, B0, B1 = lin.A, lin.B0[:, ch], lin.B1[:, ch]
    H, G0, G1 = lin.H[se], lin.G0[se][:, ch], lin.G1[se][:, ch]
    ny, m, d = len(se), len(ch), law.delay
    integ = [c for c in range(ny) if np.any(law.K_I[:, c] != 0.0)]
    N = 9 + len(integ) + ny * d + m
    cols = []
    for j in range(N):
        x = np.eye(N)[j]
        E = np.zeros(ny)
        E[integ] = x[9:9 + len(integ)]
        queue = [x[9 + len(integ) + ny * i: 9 + len(integ) + ny * (i + 1)] for i in range(d)]
        s, E, queue, u = _step_delayed_law(A, B0, B1, H, G0, G1, law.K, law.K_I, d, lin.period, x[:9], E, queue,
                                           x[N - m:])
        cols.append(np.concatenate([s, E[integ], *queue, u]))
    return np.array(cols).T


@pytest.mark.parametrize("latency, three", [(0, "roll"), (1.5, "yaw"), (2.25, "both")])
def test_closed_loop_matrix_3d_is_the_law_stepped_by_hand(latency, three):
    """On random matrices (so that G0, G1 and every block matter) at the law's timing: L = 0 (sensed at the section,
    pitch and roll with integrators), L = 1.5 (pitch and yaw, d = 2, theta_m = 0.5), L = 2.25 (all three channels,
    d = 3): the matrix is the law stepped by hand on each unit augmented state, to 1e-12 relative (the same sums in
    another order), and its size is that of the state's names."""
    kw = dict(gain_pitch=0.4, gain_pitch_rate=3.0, gain_velocity_x=-2.0, gain_pitch_integral=0.01)
    if three in ("roll", "both"):
        kw.update(roll_actuator=ROLL, gain_roll=0.7, gain_roll_rate=6.0, gain_roll_integral=0.03)
    if three in ("yaw", "both"):
        kw.update(yaw_actuator=SMD, gain_yaw=0.3, gain_yaw_rate=4.0, gain_yaw_integral=0.02)
    law = Controller(latency_beats=latency, **kw).law_3d()
    lin = _random_lin(np.random.default_rng(int(4 * latency)), law.actuation_phase, law.sensing_offset)
    M = closed_loop_matrix_3d(lin, law)
    want = _hand_matrix(lin, law)
    assert M.shape == want.shape == (len(closed_loop_state_names_3d(law)),) * 2
    assert np.max(np.abs(M - want)) <= 1e-12 * np.max(np.abs(want))


def test_closed_loop_matrix_3d_of_the_descent_at_one_beat_of_latency(free):
    """The descent's own linearisation at L = 1 (sensed at the section: H = C, G = 0) with the PID laws of all
    three channels: the matrix is the law stepped by hand (1e-12 relative)."""
    law, lin = C_FREE.law_3d(), free.linearisation_3d
    assert np.array_equal(lin.H, np.eye(9)[SENSED_Z]) and not np.any(lin.G1)
    want = _hand_matrix(lin, law)
    assert np.max(np.abs(closed_loop_matrix_3d(lin, law) - want)) <= 1e-12 * np.max(np.abs(want))


def test_closed_loop_matrix_3d_refuses_a_linearisation_at_other_timing():
    """The law at L = 1.5 (tau_a 0.5, theta_m 0.5): a linearisation at another actuation phase or sensing offset (each
    alone) is refused naming both timings; one off by 4e-13 (another way of computing a phase) is accepted."""
    law = Controller(latency_beats=1.5, gain_pitch=0.2).law_3d()
    rng = np.random.default_rng(3)
    with pytest.raises(FlycasError, match=r"at actuation phase 0\.25 / sensing offset 0\.5, the law needs 0\.5 / 0\.5"):
        closed_loop_matrix_3d(_random_lin(rng, 0.25, 0.5), law)
    with pytest.raises(FlycasError, match=r"at actuation phase 0\.5 / sensing offset 0\.75, the law needs 0\.5 / 0\.5"):
        closed_loop_matrix_3d(_random_lin(rng, 0.5, 0.75), law)
    assert closed_loop_matrix_3d(_random_lin(rng, 0.5 + 4e-13, 0.5 - 4e-13), law).shape == (9 + 3 * 2 + 1,) * 2


# --- closed_loop3d: the modes ----------------------------------------------------------------------------------------
def _hand_modes():
    """Six hand-made eigenpairs on the augmented state of a law without delay or integrators, channels pitch, roll,
    yaw: 9 coordinates then u_pitch, u_roll, u_yaw (entry 9 longitudinal, 10 and 11 lateral)."""
    V = np.zeros((12, 6), complex)
    V[5, 0] = 1.0                                        # mu = 0: a zero, whatever it holds
    V[0, 1], V[[1, 3, 6], 1] = 0.8, 0.35j                # squared share: longitudinal (0.64 vs 0.37), |.| share not
    V[2, 2], V[[3, 6], 2] = 0.5, -0.38                   # squared share: lateral (0.25 vs 0.29), cubed share not
    V[5, 3], V[9, 3], V[10, 3] = 0.4, 0.5, 0.77          # lateral; psi is all of the state part: share 1
    V[5, 4], V[3, 4] = 0.7, 0.714                        # lateral; psi share 0.7 of the state part
    V[5, 5], V[8, 5] = 0.9j, 0.436                       # lateral, psi share 0.9, but 1 + 1e-6 is not neutral
    w = np.array([0.0, 0.9, 0.8, 1.0, 1.0, 1.0 + 1e-6])
    return w, V


def test_mode_labels_follow_the_eigenvectors_squared_share_and_the_heading():
    """Each multiplier is 'zero' (|mu| < 1e-6), else 'longitudinal' or 'lateral' by the larger squared share of its
    eigenvector on the longitudinal entries; without yaw-angle feedback the neutral heading is the lateral
    multiplier 1 (within 1e-8) whose eigenvector has the largest share of psi in its state part (|V_psi| / |V[:9]|),
    with yaw-angle feedback the lateral mode with the largest such share is labelled 'heading' and none is neutral;
    without a multiplier 1 there is no neutral one."""
    w, V = _hand_modes()
    free_law = Controller(latency_beats=0, roll_actuator=ROLL, yaw_actuator=WPD, gain_yaw_rate=1.0).law_3d()
    held_law = Controller(latency_beats=0, roll_actuator=ROLL, yaw_actuator=WPD, gain_yaw=1.0).law_3d()
    assert not free_law.senses_heading and held_law.senses_heading
    labels, neutral = mode_labels(w, V, free_law)
    assert labels == ["zero", "longitudinal", "lateral", "heading", "lateral", "lateral"] and neutral == 3
    labels, neutral = mode_labels(w, V, held_law)
    assert labels == ["zero", "longitudinal", "lateral", "heading", "lateral", "lateral"] and neutral is None
    labels, neutral = mode_labels(w * 0.5, V, free_law)  # no multiplier 1
    assert labels == ["zero", "longitudinal", "lateral", "lateral", "lateral", "lateral"] and neutral is None
    labels, neutral = mode_labels(w[:3], V[:, :3], held_law)  # held, but the heading's mode is not among these
    assert labels == ["zero", "longitudinal", "heading"] and neutral is None


def _longitudinal_names(names):
    """The augmented entries that are longitudinal, by name (the module docstring's rule, written out)."""
    sym = ("v_x", "v_z", "theta_b", "omega_y")
    return np.array([n in sym or n == "integral_theta_b" or n.split("[")[0] in sym or n == "u_pitch[k-1]"
                     for n in names])


@pytest.mark.parametrize("which", ["free", "held"])
def test_closed_loop_3d_of_the_descent_modes_heading_and_order(free, held, which):
    """The closed loop of the descent (all three PID laws at L = 1): its matrix is the law's, its multipliers and
    the neutral heading (yaw-rate feedback only: 1 to 1e-12, reported apart) are the matrix's eigenvalues, each
    column an eigenvector (|M v - mu v| <= 1e-10), sorted by decreasing modulus with the positive imaginary part of
    a pair first; every label agrees with where the eigenvector lives (the decoupling is exact: the other part's
    squared share below 1e-16), 'zero' exactly for |mu| < 1e-6; with yaw-angle feedback one mode is 'heading' and
    none is neutral.  max_abs per label is the largest |mu| of the label."""
    c = C_FREE if which == "free" else C_HELD
    co = free if which == "free" else held
    law = c.law_3d()
    cl = closed_loop_3d(co.linearisation_3d, law)
    M = _hand_matrix(co.linearisation_3d, law)
    assert np.max(np.abs(cl.matrix - M)) <= 1e-12 * np.max(np.abs(M))
    assert cl.state_names == closed_loop_state_names_3d(law) and len(cl.state_names) == len(M)
    mu = cl.multipliers
    everything = np.append(mu, [] if cl.heading_multiplier is None else [cl.heading_multiplier])
    assert len(everything) == len(M) and _match(everything, np.linalg.eigvals(M)) <= 1e-10
    assert np.max(np.abs(M @ cl.eigenvectors - cl.eigenvectors * mu)) <= 1e-10
    assert np.all(np.diff(np.abs(mu)) <= 1e-15)
    pairs = [i for i in range(len(mu) - 1) if abs(mu[i].imag) > 1e-9 and np.abs(mu[i]) == np.abs(mu[i + 1])]
    assert pairs and all(mu[i].imag > 0 > mu[i + 1].imag for i in pairs)
    sym = _longitudinal_names(cl.state_names)
    for m, lab, v in zip(mu, cl.modes, cl.eigenvectors.T):
        p = np.abs(v) ** 2 / np.sum(np.abs(v) ** 2)
        assert (lab == "zero") == (abs(m) < 1e-6)
        if lab == "longitudinal":
            assert p[~sym].sum() <= 1e-16
        elif lab in ("lateral", "heading"):
            assert p[sym].sum() <= 1e-16
    assert cl.modes.count("longitudinal") > 0 and cl.modes.count("lateral") > 0
    if which == "free":
        assert abs(cl.heading_multiplier - 1.0) <= 1e-12 and "heading" not in cl.modes
    else:
        assert cl.heading_multiplier is None and cl.modes.count("heading") == 1
        h = cl.modes.index("heading")
        share = [abs(v[PSI]) / np.linalg.norm(v[:9]) for v, lab in zip(cl.eigenvectors.T, cl.modes)
                 if lab in ("lateral", "heading")]
        assert abs(cl.eigenvectors[PSI, h]) / np.linalg.norm(cl.eigenvectors[:9, h]) == max(share)
    for lab in ("longitudinal", "lateral", "zero"):
        assert cl.max_abs(lab) == max(abs(m) for m, x in zip(mu, cl.modes) if x == lab)
        assert co.max_abs(lab) == pytest.approx(cl.max_abs(lab), rel=1e-12)
    assert cl.max_abs("heading" if which == "free" else "nothing") == 0.0


def test_result_classes_verdicts_on_hand_made_multipliers(free):
    """max_abs_multiplier is the largest |mu| (0 without multipliers), stable means it is below 1 (1 itself is not
    stable); max_abs(label) over that label's multipliers (0 if none), on ClosedLoop3D and ControlledOrbit3D; the
    3-D open loop is stable below 1 only (NaN: not stable)."""
    mu = np.array([0.5, -0.9, 0.3j, 0.0])
    modes = ["longitudinal", "lateral", "lateral", "zero"]
    cl = ClosedLoop3D(mu, np.eye(4), modes, None, ["a", "b", "c", "d"], np.eye(4))
    assert cl.max_abs_multiplier == 0.9 and cl.stable is True
    assert (cl.max_abs("lateral"), cl.max_abs("longitudinal"), cl.max_abs("heading")) == (0.9, 0.5, 0.0)
    assert ClosedLoop3D(np.array([1.0]), np.eye(1), ["lateral"], None, ["a"], np.eye(1)).stable is False
    empty = ClosedLoop3D(np.zeros(0), np.zeros((0, 0)), [], 1.0, [], np.zeros((0, 0)))
    assert empty.max_abs_multiplier == 0.0 and empty.stable is True
    co = dataclasses.replace(free, multipliers=mu, modes=modes)
    assert (co.max_abs("lateral"), co.max_abs("zero"), co.max_abs("heading")) == (0.9, 0.0, 0.0)
    for value, stable in ((float("nan"), False), (0.999, True), (1.0, False)):
        assert dataclasses.replace(free, open_loop_max_abs_multiplier_3d=value).open_loop_stable_3d is stable


# --- closed_loop3d: the orbit plumbing -------------------------------------------------------------------------------
def test_orbit_linearisation_3d_asks_for_the_orbit_the_family_the_timing_and_the_grid(orbit, monkeypatch):
    """orbit_linearisation_3d linearises about the orbit's own state, parameters and model, the controller's 3-D
    family on the orbit's kinematics (the defaults for channels it does not drive), at the law's tau_a, theta_m
    (L = 1.25: 0.25 and 0.75), the pause's centre and half-width in rad (or the defaults 90 and 30 deg for another
    pitch actuator), on the orbit's grid or a uniform one, with the backend asked for or else the orbit's (spied);
    an orbit of another kinematics family gets that family wrapped."""
    calls = []
    monkeypatch.setattr(closed_loop3d, "_cached_linearisation_3d", lambda *a: calls.append(a) or "lin")
    pause = Controller(actuator="pause", latency_beats=1.25, pause_phase_deg=120.0, pause_width_deg=20.0,
                       roll_actuator=ROLL, yaw_actuator=SMD)
    assert orbit_linearisation_3d(orbit, pause, steps=12, backend=VM) == "lin"
    orbit_linearisation_3d(orbit, Controller(latency_beats=1))
    fourier = dataclasses.replace(orbit, model={**orbit.model, "kinematics": {"family": "fourier"}})
    orbit_linearisation_3d(fourier, Controller(latency_beats=1, yaw_actuator=SMD), steps=12)
    assert calls.pop()[4] == ActuatedKinematics3D(FourierKinematics(), "stroke_mean", ROLL, SMD)
    (s0, pvec, orders, model, kin, tau, offset, grid, backend, pz), (*_, grid2, backend2, pz2) = calls
    kin_model = orbit.model_options.kinematics
    assert s0 == tuple(orbit.s0) and pvec == tuple(orbit.params.to_vector()) and orders == (0, 0, 0)
    assert model == orbit.model_options
    assert kin == ActuatedKinematics3D(kin_model, "pause", ROLL, SMD)
    assert calls[1][4] == ActuatedKinematics3D(kin_model, "stroke_mean", ROLL, WPD)
    assert (tau, offset) == (0.25, 0.75) and calls[1][5:7] == (0.0, 0.0)
    assert grid == tuple(np.arange(12) / 12) and grid2 == tuple(orbit_grid(orbit)) and len(grid2) > 40
    assert (backend, backend2) == (VM, orbit.backend)
    assert pz == pytest.approx((math.radians(120.0), math.radians(20.0)), rel=1e-15)
    assert pz2 == pytest.approx((math.pi / 2, math.pi / 6), rel=1e-15)


def _diagonal_lin(eigs, period=4.0):
    """A hand-made linearisation at tau_a = theta_m = 0 with a diagonal A (psi_b's entry the heading's 1), the actuators
    without effect, sensed at the section."""
    z = np.zeros
    return BeatLinearisation3D(np.diag(eigs), z((9, 3)), z((9, 3)), np.eye(9)[SENSED_Z], z((7, 3)), z((7, 3)),
                               z(9), z(7), 0.0, 0.0, period, 40, 0.0, ("stroke_mean", ROLL, WPD))


@pytest.mark.parametrize("eigs, open_max", [
    ([0.5, 0.3, -0.4, 0.95, 0.2, 1.0, -0.97, 0.6, 0.1], 0.97),   # stable in 3-D: the heading's 1 left out
    ([0.5, 0.3, -0.4, 1.2, 0.2, 1.0, -0.97, 0.6, 0.1], 1.2),     # a lateral 1.2: unstable
])
def test_controlled_orbit_3d_reports_the_open_and_closed_loop_without_the_heading(orbit, monkeypatch, eigs, open_max):
    """With a hand-made linearisation whose actuators do nothing (spied in place of orbit_linearisation_3d, which
    is asked with the orbit, the controller, the steps and the backend given), the closed loop is the open loop and
    the delay line's zeros: the 3-D open loop's multipliers are A's, its max |mu| and verdict leave the heading's 1
    out (not the multiplier nearest -1, nor the largest); the closed loop's are the other eigenvalues of A and the
    zeros, its heading 1 reported apart; the longitudinal open loop is the orbit's own."""
    lin = _diagonal_lin(eigs)
    asked = []
    monkeypatch.setattr(closed_loop3d, "orbit_linearisation_3d", lambda *a: asked.append(a) or lin)
    c = Controller(latency_beats=1, roll_actuator=ROLL, gain_roll=0.5, gain_pitch=0.1)
    co = controlled_orbit_3d(orbit, c, steps=17, backend=VM)
    assert asked == [(orbit, c, 17, VM)]
    assert co.linearisation_3d is lin and co.controller == c and co.success
    assert _match(co.open_loop_multipliers_3d, eigs) == 0.0 and co.open_loop_max_abs_multiplier_3d == open_max
    assert co.open_loop_stable_3d is (open_max < 1.0)
    assert np.array_equal(co.open_loop_multipliers, orbit.multipliers)
    assert co.open_loop_max_abs_multiplier == np.max(np.abs(orbit.multipliers)) and co.open_loop_stable is True
    names = closed_loop_state_names_3d(c.law_3d())
    n_zero = len(names) - 9
    others = [e for e in eigs if e != 1.0]
    assert co.closed_loop_state_names == names and len(co.multipliers) == len(names) - 1
    assert _match(co.multipliers, others + [0.0] * n_zero) <= 1e-14 and co.heading_multiplier == 1.0
    assert co.max_abs_multiplier == open_max and co.stable is (open_max < 1.0)
    assert co.modes.count("zero") == n_zero and co.modes.count("longitudinal") == 4 and "heading" not in co.modes
    assert co.eigenvectors.shape == (len(names), len(names) - 1)
    assert np.max(np.abs(closed_loop_matrix_3d(lin, c.law_3d()) @ co.eigenvectors - co.eigenvectors * co.multipliers)
                  ) <= 1e-14


def test_controlled_orbit_3d_refuses_a_3d_result_and_fails_with_a_failed_orbit(orbit, free):
    """A ControlledOrbit3D is refused (it needs the open-loop orbit); a failed orbit (even one carrying a stable
    verdict) gives a failed result without linearisation: never stable, one NaN + 0j multiplier per augmented entry,
    NaN eigenvectors and max |mu|, the state names and the open loop kept (NaN max |mu| without open-loop
    multipliers)."""
    with pytest.raises(FlycasError, match="^controlled_orbit_3d needs the open-loop orbit, got a ControlledOrbit3D$"):
        controlled_orbit_3d(free, C_FREE)
    failed = controlled_orbit_3d(dataclasses.replace(orbit, success=False, stable=True), C_HELD, backend=VM)
    names = closed_loop_state_names_3d(C_HELD.law_3d())
    n = len(names)
    assert isinstance(failed, ControlledOrbit3D) and not failed.success and failed.stable is False
    assert failed.linearisation_3d is None and failed.controller == C_HELD and failed.closed_loop_state_names == names
    assert failed.multipliers.shape == (n,) and np.all(np.isnan(failed.multipliers.real))
    assert np.all(failed.multipliers.imag == 0.0) and failed.eigenvectors.shape == (n, n)
    assert np.all(np.isnan(failed.eigenvectors.real)) and np.all(failed.eigenvectors.imag == 0.0)
    assert math.isnan(failed.max_abs_multiplier) and failed.modes == [] and failed.heading_multiplier is None
    assert np.array_equal(failed.open_loop_multipliers, orbit.multipliers)
    assert failed.open_loop_max_abs_multiplier == np.max(np.abs(orbit.multipliers))
    none = controlled_orbit_3d(dataclasses.replace(orbit, success=False, multipliers=np.zeros(0, complex)), C_FREE)
    assert math.isnan(none.open_loop_max_abs_multiplier) and len(none.open_loop_multipliers) == 0


def test_controlled_orbit_3d_of_a_longitudinal_result_uses_its_open_loop(orbit, free):
    """A longitudinal ControlledOrbit is accepted: its orbit is used, the open loop is the orbit's own multipliers
    (not the longitudinal closed loop's), and the 3-D closed loop is the one of the open-loop orbit (to
    round-off: the same linearisation)."""
    long = controlled_orbit(orbit, Controller(latency_beats=1, gain_pitch=0.3), steps=40, backend=VM)
    assert not np.allclose(np.sort_complex(long.multipliers[:4]), np.sort_complex(orbit.multipliers))
    co = controlled_orbit_3d(long, C_FREE, steps=40, backend=VM)
    assert np.array_equal(co.open_loop_multipliers, orbit.multipliers)
    assert co.open_loop_max_abs_multiplier == np.max(np.abs(orbit.multipliers))
    assert _match(co.multipliers, free.multipliers) <= 1e-12


def test_to_dict_holds_the_3d_closed_loop_open_loops_and_sensitivities(orbit, free, held):
    """The file keys of a 3-D result (JSON-ready): the controller, closed_loop '3d', the state names and modes, the
    heading multiplier as [re, im] (None when held), the longitudinal and the 3-D open loops with their verdicts
    (the descent: longitudinally stable, laterally unstable), and per channel driven the actuator, its B0 and B1
    columns over the 9 coordinates and the linearisation's timing; a pitch-only controller in 3-D writes the pitch
    channel only; without a linearisation (a loaded result) no sensitivities."""
    d = json.loads(json.dumps(free.to_dict()))
    lin = free.linearisation_3d
    assert d["controller"] == C_FREE.to_dict() and d["closed_loop"] == "3d"
    assert d["closed_loop_state_names"] == free.closed_loop_state_names and d["multiplier_modes"] == free.modes
    assert d["multipliers"] == [[m.real, m.imag] for m in free.multipliers]
    assert d["heading_multiplier"] == [pytest.approx(1.0, abs=1e-12), pytest.approx(0.0, abs=1e-12)]
    assert d["open_loop_multipliers"] == [[m.real, m.imag] for m in orbit.multipliers]
    assert d["open_loop_max_abs_multiplier"] == np.max(np.abs(orbit.multipliers)) and d["open_loop_stable"] is True
    assert d["open_loop_multipliers_3d"] == [[m.real, m.imag] for m in lin.open_loop_multipliers]
    assert d["open_loop_max_abs_multiplier_3d"] == pytest.approx(1.0817, abs=1e-3)
    assert d["open_loop_stable_3d"] is False
    sens = d["actuator_sensitivity"]
    assert sens["channels"] == ["pitch", "roll", "yaw"] and sens["actuators"] == ["stroke_mean", ROLL, WPD]
    assert sens["B0"] == lin.B0.T.tolist() and sens["B1"] == lin.B1.T.tolist() and len(sens["B1"][1]) == 9
    assert sens["state_names"] == ["v_x", "v_y", "v_z", "phi_b", "theta_b", "psi_b", "omega_x", "omega_y", "omega_z"]
    assert (sens["actuation_phase"], sens["sensing_offset"], sens["steps"]) == (0.0, 0.0, 40)
    assert 0.0 <= sens["fixed_point_residual"] <= 1e-12
    assert held.to_dict()["heading_multiplier"] is None
    pitch_only = attach_controller(orbit, Controller(latency_beats=1, gain_pitch=0.3), full_3d=True, steps=40,
                                   backend=VM).to_dict()["actuator_sensitivity"]
    assert pitch_only["channels"] == ["pitch"] and pitch_only["actuators"] == ["stroke_mean"]
    assert pitch_only["B1"] == [lin.B1[:, 0].tolist()]
    assert "actuator_sensitivity" not in dataclasses.replace(free, linearisation_3d=None).to_dict()


def test_attach_controller_picks_the_3d_or_the_longitudinal_closed_loop(orbit, monkeypatch):
    """A 3-D controller, or any with full_3d, gets the closed loop in 3-D, a longitudinal one without full_3d (the
    default) the longitudinal closed loop; steps and backend are passed on (spied)."""
    calls = []
    monkeypatch.setattr(closed_loop3d, "controlled_orbit_3d", lambda o, c, **kw: calls.append(("3d", o, c, kw)))
    monkeypatch.setattr(closed_loop3d, "controlled_orbit", lambda o, c, **kw: calls.append(("long", o, c, kw)))
    pitch, roll = Controller(gain_pitch=0.2), Controller(roll_actuator=ROLL)
    attach_controller(orbit, pitch)
    attach_controller(orbit, pitch, False, 9, VM)
    attach_controller(orbit, pitch, full_3d=True, steps=12, backend=VM)
    attach_controller(orbit, roll, steps=7, backend="c")
    assert [(k, o is orbit, c, kw) for k, o, c, kw in calls] == [
        ("long", True, pitch, dict(steps=None, backend=None)), ("long", True, pitch, dict(steps=9, backend=VM)),
        ("3d", True, pitch, dict(steps=12, backend=VM)), ("3d", True, roll, dict(steps=7, backend="c"))]
