"""Owner tests of the nonlinear closed loop simulated beat by beat: flycas/control/simulation.py (longitudinal) and
flycas/control/simulation3d.py (3-D).

Three kinds of check, each against something computed here:

* exact arithmetic on hand-made data: ``prony_rate`` on sequences of known linear recurrences and matrix powers,
  ``recovery_time`` on series whose crossing is worked out by hand, ``_wrap`` on angles whose image is known, the
  result records' ``to_dict`` and properties, ``recovery`` / ``roll_recovery`` on a hand-made simulation;
* the loop's bookkeeping on a stand-in plant (the CVODES beat integrator monkeypatched by :class:`LinearPlant`, whose
  state moves linearly in time): the commands against the documented law written out as one sum, the sample times,
  the states, sections and reference, the parameters handed to the integrator, the refusals and every failure path;
* the physics, on the real integrator: small perturbations against the linear closed-loop matrix, the reference
  against the orbit itself, the heading invariance of the 3-D loop, and recoveries.

Orbits: the ``ascent`` fixture of tests/test_control.py (open-loop unstable, 80 deg) and the ``descent`` fixture of
tests/test_control3d.py (laterally unstable, 55 deg); every beat map and integrator on the CasADi VM (backend 'vm').
"""

import dataclasses
import json
import math
import time

import numpy as np
import pytest

from flycas.control import Controller, closed_loop_matrix, orbit_linearisation, simulation, simulation3d
from flycas.control.actuators import input_values, pause_limits_ms
from flycas.control.actuators3d import input_values_3d
from flycas.control.beat_map import actuated_options
from flycas.control.beat_map3d import SENSED_NAMES_3D, actuated_options_3d
from flycas.control.closed_loop import closed_loop_state_names
from flycas.control.closed_loop3d import closed_loop_matrix_3d, closed_loop_state_names_3d, orbit_linearisation_3d
from flycas.control.simulation import (ClosedLoopSimulation, RecoveryResult, beat_integrator, prony_rate, recovery,
                                       recovery_time, simulate_closed_loop)
from flycas.control.simulation3d import (MINIMAL_SCALE, ClosedLoopSimulation3D, RollRecovery, _wrap,
                                         beat_integrator_3d, roll_recovery, simulate_closed_loop_3d)
from flycas.errors import FlycasError
from flycas.phase import STATE_SCALE
from flycas.states import (LONG_STATE_NAMES, MINIMAL_3D_NAMES, POINCARE_NAMES, full_to_minimal, minimal_to_full,
                           poincare_to_long)
from tests.test_control import ascent  # noqa: F401  (module-scoped fixture: the 80 deg ascent at h*)
from tests.test_control3d import ROLL, descent  # noqa: F401  (module-scoped fixture: the 55 deg descent)

VM = "vm"
YAW = "wing_pitch_difference"
GAINS = dict(gain_pitch=0.35, gain_pitch_rate=10.0, gain_pitch_integral=0.02, gain_velocity_x=-5.0)
GAINS_3D = dict(GAINS, roll_actuator=ROLL, gain_roll=1.0, gain_roll_rate=10.0, gain_roll_integral=0.02,
                yaw_actuator=YAW, gain_yaw=0.5, gain_yaw_rate=5.0, gain_yaw_integral=0.01)
# the sensed quantities (theta_b, omega_y, v_x) in the longitudinal state y and in the Poincare state s, by name
SENSED_LONG = [LONG_STATE_NAMES.index(n) for n in ("theta_b", "omega_y", "v_x")]
SENSED_POINCARE = [POINCARE_NAMES.index(n) for n in ("theta_b", "omega_y", "v_x")]


# --- prony_rate -------------------------------------------------------------------------------------------------------
def _iterates(M, x0, n):
    """x_k = M^k x_0, k = 0..n."""
    X = [np.asarray(x0, dtype=float)]
    for _ in range(n):
        X.append(M @ X[-1])
    return np.array(X)


def test_prony_rate_of_a_damped_oscillation_is_ln_of_its_root_modulus():
    """x_k = r^k cos(k w + 0.3) obeys x_{k+2} = 2 r cos(w) x_{k+1} - r^2 x_k, roots r e^{+-iw}: the order-2 fit of the
    1-D series returns ln r (0.93), growing (r = 1.07) or decaying, to round-off (1e-12: a 2 x 2 least-squares solve
    of exact data).  A first-order fit is not exact (the test is not of a degenerate series)."""
    k = np.arange(12)
    for r, w in ((0.93, 0.7), (1.07, 2.1)):
        x = r ** k * np.cos(w * k + 0.3)
        rate = prony_rate(x, 2)
        print(f"r = {r}: fitted {rate:+.15f}, ln r = {math.log(r):+.15f}")
        assert abs(rate - math.log(r)) <= 1e-12
        assert abs(prony_rate(x, 1) - math.log(r)) > 1e-3


def test_prony_rate_of_matrix_powers_shares_the_recurrence_across_channels():
    """The iterates x_k = A^k x_0 of a 3 x 3 map with eigenvalues 0.8 e^{+-0.9i} and -0.95 (the largest modulus a real
    negative one: it needs |root|, not the real part): every channel obeys the characteristic recurrence, and the
    order-3 fit over the three channels returns ln 0.95 to round-off (1e-11)."""
    S = np.array([[1.0, 0.4, -0.3], [0.2, 1.0, 0.5], [-0.1, 0.3, 1.0]])
    J = np.zeros((3, 3))
    J[:2, :2] = 0.8 * np.array([[math.cos(0.9), -math.sin(0.9)], [math.sin(0.9), math.cos(0.9)]])
    J[2, 2] = -0.95
    X = _iterates(S @ J @ np.linalg.inv(S), [1.0, -0.5, 0.25], 13)
    rate = prony_rate(X, 3)
    print(f"3 channels: fitted {rate:+.15f}, ln 0.95 = {math.log(0.95):+.15f}")
    assert abs(rate - math.log(0.95)) <= 1e-11
    assert abs(prony_rate(X[:, 0], 3) - math.log(0.95)) <= 1e-9  # one channel alone holds the recurrence too


def test_prony_rate_needs_two_n_plus_two_samples_and_says_so():
    """An order-n fit needs 2n + 2 samples: exactly that many are accepted (a 1-D sequence of the recurrence
    x_{k+2} = x_{k+1} - 0.5 x_k, roots |1 +- i| / 2 = 2^-1/2), one fewer is refused naming both numbers."""
    x = [1.0, 0.3]
    for _ in range(4):
        x.append(x[-1] - 0.5 * x[-2])
    assert abs(prony_rate(np.array(x), 2) - math.log(0.5 ** 0.5)) <= 1e-12
    with pytest.raises(FlycasError) as e:
        prony_rate(np.array(x[:5]), 2)
    assert str(e.value) == "need at least 6 beats for an order-2 fit, have 5"
    with pytest.raises(FlycasError) as e:
        prony_rate(np.zeros((9, 4)), 4)
    assert str(e.value) == "need at least 10 beats for an order-4 fit, have 9"


# --- the result records, on hand-made data ------------------------------------------------------------------------
def _linear_sequence(lam, n, dim):
    """n iterates of a dim x dim map with eigenvalues lam (similar to diag(lam) by a fixed well-conditioned S)."""
    S = np.eye(dim) + 0.3 * np.sin(np.arange(dim * dim).reshape(dim, dim) + 1.0)
    return _iterates(S @ np.diag(lam) @ np.linalg.inv(S), np.cos(np.arange(dim) + 0.5), n - 1)


def _sim(**kw):
    """A hand-made ClosedLoopSimulation (fields not given: small fixed arrays)."""
    base = dict(t=np.array([0.0, 2.0, 4.0]), states=np.zeros((3, 6)), reference=np.zeros((3, 6)),
                section=np.zeros((2, 4)), section_reference=np.zeros(4), commands=np.zeros(1),
                measurements=np.zeros((1, 3)), controller=Controller(), period=4.0, success=True, message="ok",
                wall_time_s=0.25)
    base.update(kw)
    return ClosedLoopSimulation(**base)


def _sim3d(**kw):
    base = dict(t=np.array([0.0, 2.0, 4.0]), minimal=np.zeros((3, 9)), reference=np.zeros((3, 9)),
                section=np.zeros((2, 9)), section_reference=np.zeros(9), commands=np.zeros((1, 3)),
                measurements=np.zeros((1, 3)), controller=Controller(roll_actuator=ROLL), period=4.0, success=True,
                message="ok", wall_time_s=0.25)
    base.update(kw)
    return ClosedLoopSimulation3D(**base)


def test_fitted_rate_uses_the_scaled_section_deviations_of_the_beats_asked_for():
    """section = reference + STATE_SCALE x (iterates of a 4 x 4 map with eigenvalues 0.3, 0.2, -0.1, 0.05) on beats
    2..13, garbage before and after: fitted_rate(2, 14) is ln 0.3 to round-off (1e-9), with the default order 4 (an
    order-5 fit of these data is not exact: -0.954 instead of -1.204)."""
    X = _linear_sequence([0.3, 0.2, -0.1, 0.05], 12, 4)
    ref = np.array([0.4, -0.2, 0.1, 0.003])
    rng = np.random.default_rng(1)
    section = np.vstack([rng.normal(size=(2, 4)), ref + STATE_SCALE * X, rng.normal(size=(3, 4))])
    sim = _sim(section=section, section_reference=ref)
    assert np.allclose(sim.section_deviation[2:14], X, rtol=0, atol=1e-12)
    rate = sim.fitted_rate(2, 14)
    print(f"fitted {rate:.12f}, ln 0.3 = {math.log(0.3):.12f}")
    assert abs(rate - math.log(0.3)) <= 1e-9
    assert abs(sim.fitted_rate(2, 14, 3) - math.log(0.3)) > 1e-3  # the order is passed on
    sim.section[14:] = ref + STATE_SCALE * _linear_sequence([0.3, 0.2, -0.1, 0.05], 15, 4)[12:]
    assert abs(sim.fitted_rate(2) - math.log(0.3)) <= 1e-9  # stop=None: to the end


def test_closed_loop_simulation_properties_and_file_keys():
    """pitch_deviation_deg, pitch_deviation_per_beat_deg and every key of to_dict against math.degrees of the
    differences; success is a Python bool, the record JSON-ready."""
    rng = np.random.default_rng(2)
    states, ref = rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    section, sref = rng.normal(size=(3, 4)), rng.normal(size=4)
    c = Controller(gain_pitch=0.5, latency_beats=2)
    sim = _sim(t=np.array([0.0, 1.0, 2.0, 3.0, 4.0]), states=states, reference=ref, section=section,
               section_reference=sref, commands=np.array([0.0, -0.02]), controller=c, success=np.bool_(True),
               message="beat 1: something", wall_time_s=0.125, period=4.0)
    pitch = [math.degrees(a - b) for a, b in zip(states[:, 2], ref[:, 2])]
    per_beat = [math.degrees(a - sref[2]) for a in section[:, 2]]
    assert sim.pitch_deviation_deg == pytest.approx(pitch, rel=1e-15)
    assert sim.pitch_deviation_per_beat_deg == pytest.approx(per_beat, rel=1e-15)
    d = sim.to_dict()
    assert set(d) == {"success", "message", "controller", "period_ms", "t_ms", "pitch_deviation_deg",
                      "pitch_deviation_per_beat_deg", "commands", "wall_time_s"}
    assert d["success"] is True and d["message"] == "beat 1: something" and d["controller"] == c.to_dict()
    assert d["period_ms"] == 4.0 and d["t_ms"] == [0.0, 1.0, 2.0, 3.0, 4.0] and d["wall_time_s"] == 0.125
    assert d["pitch_deviation_deg"] == pytest.approx(pitch, rel=1e-15)
    assert d["pitch_deviation_per_beat_deg"] == pytest.approx(per_beat, rel=1e-15)
    assert d["commands"] == [0.0, -0.02]
    json.dumps(d)
    assert _sim(success=False).to_dict()["success"] is False


def test_wrap_maps_angles_into_the_half_open_interval():
    """_wrap: (-pi, pi], pi itself kept and -pi sent to pi; other angles against atan2(sin, cos) (exact to 1e-14:
    one subtraction of multiples of 2 pi)."""
    assert _wrap(0.0) == 0.0 and _wrap(math.pi) == math.pi and _wrap(-math.pi) == math.pi
    assert _wrap(1.5 * math.pi) == pytest.approx(-0.5 * math.pi, abs=1e-14)
    assert _wrap(-1.5 * math.pi) == pytest.approx(0.5 * math.pi, abs=1e-14)
    assert _wrap(2 * math.pi + 0.1) == pytest.approx(0.1, abs=1e-14)
    assert _wrap(-0.1) == pytest.approx(-0.1, abs=1e-15) and _wrap(3.0) == 3.0
    for a in np.linspace(-20.0, 20.0, 81):
        assert _wrap(a) == pytest.approx(math.atan2(math.sin(a), math.cos(a)), abs=1e-13)
        assert -math.pi < _wrap(a) <= math.pi


def test_3d_section_deviation_wraps_the_yaw_and_fitted_rate_leaves_the_heading_out_unless_asked():
    """Hand-made 3-D sections: the lateral channels (v_y, phi_b, omega_x, omega_z) iterate a 4 x 4 map with
    eigenvalues 0.3, 0.2, -0.1, 0.05; the heading psi_b one of its own, 0.9 (coupled to them); the longitudinal
    channels are noise.  The reference heading is 180 deg - 3 deg, so the raw psi of the sections jumps by 2 pi:
    section_deviation wraps it back.  fitted_rate: ln 0.3 without the heading (default order 4), ln 0.9 with it
    (order 5), to round-off (1e-9)."""
    lat = _linear_sequence([0.3, 0.2, -0.1, 0.05], 14, 4)
    psi = np.zeros(14)
    psi[0] = 1.0
    for k in range(13):
        psi[k + 1] = 0.9 * psi[k] + 0.5 * lat[k, 0] - 0.2 * lat[k, 2]
    dev = np.random.default_rng(3).normal(size=(14, 9))
    dev[:, [1, 3, 6, 8]] = lat
    dev[:, 5] = psi
    ref = np.array([0.4, 0.0, -0.2, 0.0, 0.1, math.pi - 0.05, 0.0, 0.003, 0.0])
    section = ref + MINIMAL_SCALE * dev
    section[:, 5] = [_wrap(a) for a in section[:, 5]]  # Tait-Bryan yaw as the simulation stores it
    assert np.any(np.abs(section[:, 5] - ref[5]) > math.pi)  # the raw difference does jump
    sim = _sim3d(section=section, section_reference=ref)
    assert np.allclose(sim.section_deviation, dev, rtol=0, atol=1e-12)
    assert abs(sim.fitted_rate(0) - math.log(0.3)) <= 1e-9
    assert abs(sim.fitted_rate(0, None, 5, heading=True) - math.log(0.9)) <= 1e-9
    assert abs(sim.fitted_rate(0, 12) - math.log(0.3)) <= 1e-9
    assert abs(sim.fitted_rate(0, None, 3) - math.log(0.3)) > 1e-3


def test_3d_simulation_roll_deviation_and_file_keys():
    """roll_deviation_deg = degrees(phi_b - phi_b*) and every key of to_dict (the commands as nested lists)."""
    rng = np.random.default_rng(4)
    z, ref = rng.normal(size=(4, 9)), rng.normal(size=(4, 9))
    cmd = np.array([[0.0, 0.01, -0.02], [0.03, 0.0, 0.5]])
    c = Controller(roll_actuator=ROLL, gain_roll=1.5)
    sim = _sim3d(t=np.array([0.0, 1.0, 2.0, 3.0]), minimal=z, reference=ref, commands=cmd, controller=c,
                 success=np.bool_(True), message="m", wall_time_s=0.5, period=5.0)
    roll = [math.degrees(a - b) for a, b in zip(z[:, 3], ref[:, 3])]
    assert sim.roll_deviation_deg == pytest.approx(roll, rel=1e-15)
    d = sim.to_dict()
    assert set(d) == {"success", "message", "controller", "period_ms", "t_ms", "roll_deviation_deg", "commands",
                      "wall_time_s"}
    assert d["success"] is True and d["message"] == "m" and d["controller"] == c.to_dict()
    assert d["period_ms"] == 5.0 and d["t_ms"] == [0.0, 1.0, 2.0, 3.0] and d["wall_time_s"] == 0.5
    assert d["roll_deviation_deg"] == pytest.approx(roll, rel=1e-15)
    assert d["commands"] == [[0.0, 0.01, -0.02], [0.03, 0.0, 0.5]]
    json.dumps(d)


# --- recovery_time ------------------------------------------------------------------------------------------------
def test_recovery_time_interpolates_the_last_crossing_into_the_band():
    """Non-uniform times; |deviation| >= 1 last at t = 2 (|-2.5|), 0.5 at t = 3.5: the crossing of 1 is at
    2 + 1.5 (2.5 - 1) / (2.5 - 0.5) = 3.125 (by hand).  A value equal to the band counts as outside: a series ending
    on the band has not recovered (nan), one that touches it earlier recovers at that sample.  Never outside: 0."""
    t = np.array([0.0, 0.5, 2.0, 3.5, 4.0, 7.0])
    assert recovery_time(t, [5.0, -3.0, -2.5, 0.5, -0.2, 0.1], 1.0) == pytest.approx(3.125, abs=1e-15)
    assert recovery_time(t, [0.9, -0.5, 0.2, 0.0, 0.1, -0.99], 1.0) == 0.0
    assert math.isnan(recovery_time(t, [0.0, 0.1, 0.2, 0.3, 0.4, -1.5], 1.0))
    assert math.isnan(recovery_time(t, [2.0, 0.5, 0.3, 0.2, 0.1, 1.0], 1.0))
    assert recovery_time(t, [2.0, 0.5, 1.0, 0.5, 0.2, 0.1], 1.0) == pytest.approx(2.0, abs=1e-15)
    # |-3| >= 2 last at t = 4, then 1/3 at t = 7: 4 + 3 (3 - 2) / (3 - 1/3) = 4 + 9/8
    assert recovery_time(t, [9.0, 0.0, 0.0, 0.0, -3.0, 1.0 / 3.0], 2.0) == pytest.approx(5.125, abs=1e-14)


# --- recovery and roll_recovery on a hand-made simulation ----------------------------------------------------------
PITCH_SERIES = [-5.0, 3.0, -2.5, 0.5, 0.2, 0.1]     # deg; recovers into |dev| < 1 at t = 3.125 (see above)
T_SERIES = np.array([0.0, 0.5, 2.0, 3.5, 4.0, 7.0])


def _fake_simulation(monkeypatch, module, name, sim):
    """Replace ``module.name`` (the simulation recovery calls) by one that records its arguments, returns ``sim``."""
    calls = []

    def fake(orbit, controller, **kw):
        calls.append((orbit, controller, kw))
        return sim

    monkeypatch.setattr(module, name, fake)
    return calls


def _assert_hand_made_recovery(r):
    """The recovery of the hand-made series (both kinds): a -5 deg perturbation held as a float, the band 1 deg, the
    recovery at 3.125 ms (by hand), the response d T = 2 x 4 ms."""
    assert type(r.perturbation_deg) is float and r.perturbation_deg == -5.0
    assert r.threshold_deg == pytest.approx(1.0, rel=1e-15)
    assert r.recovery_time_ms == pytest.approx(3.125, abs=1e-12)
    assert r.response_time_ms == 8.0


def test_recovery_reads_band_response_and_peak_from_the_simulation(monkeypatch):
    """recovery on a hand-made simulation (pitch deviation PITCH_SERIES at T_SERIES, period 4 ms): the band is
    |pitch_deg| x threshold_fraction (5 x 0.2 = 1 deg), the recovery time that of the hand computation, 3.125 ms;
    the response time d T = 2 x 4 ms for L = 1.25; the peak command max |u| in the actuator's user unit (deg:
    0.03 rad = 1.71887 deg; ms for the pause).  The arguments are passed on; the defaults are 20 deg, 10 %, 40 beats
    of 20 samples, rtol 1e-10, atol 1e-12."""
    ref = np.zeros((6, 6))
    ref[:, 2] = np.linspace(0.0, 0.1, 6)
    states = ref.copy()
    states[:, 2] += np.radians(PITCH_SERIES)
    sim = _sim(t=T_SERIES, states=states, reference=ref, commands=np.array([0.0, 0.0, 0.01, -0.03, 0.02]))
    calls = _fake_simulation(monkeypatch, simulation, "simulate_closed_loop", sim)
    orbit, c = object(), Controller(latency_beats=1.25)
    r = recovery(orbit, c, pitch_deg=-5, threshold_fraction=0.2, beats=5, samples_per_beat=3, backend="x",
                 rtol=1e-6, atol=1e-8)
    assert calls == [(orbit, c, dict(beats=5, pitch_deg=-5, samples_per_beat=3, backend="x", rtol=1e-6, atol=1e-8))]
    _assert_hand_made_recovery(r)
    assert r.peak_command == pytest.approx(math.degrees(0.03), rel=1e-14)
    assert r.simulation is sim
    pause = recovery(orbit, Controller(actuator="pause", latency_beats=3), pitch_deg=4.0)
    assert pause.peak_command == pytest.approx(0.03, rel=1e-15) and pause.response_time_ms == 12.0
    assert calls[-1][2] == dict(beats=40, pitch_deg=4.0, samples_per_beat=20, backend=None, rtol=1e-10, atol=1e-12)
    assert recovery(orbit, c).threshold_deg == pytest.approx(2.0, rel=1e-15)  # 20 deg x 10 %


def test_recovery_of_a_failed_or_empty_simulation_is_nan_with_no_peak(monkeypatch):
    """A failed simulation has no recovery time even when its samples recover (nan); no command, peak 0."""
    ref = np.zeros((6, 6))
    states = ref.copy()
    states[:, 2] = np.radians(PITCH_SERIES)
    sim = _sim(t=T_SERIES, states=states, reference=ref, commands=np.zeros(0), success=False, message="beat 0: x")
    _fake_simulation(monkeypatch, simulation, "simulate_closed_loop", sim)
    r = recovery(object(), Controller(), pitch_deg=5.0, threshold_fraction=0.2)
    assert math.isnan(r.recovery_time_ms) and r.peak_command == 0.0
    d = r.to_dict()
    assert d["success"] is False and d["message"] == "beat 0: x"


def test_recovery_result_file_keys():
    """RecoveryResult.to_dict: its five numbers and the simulation's verdict (a Python bool) and message."""
    sim = _sim(success=np.bool_(True), message="ok")
    d = RecoveryResult(20.0, 2.0, 31.5, 4.0, 1.25, sim).to_dict()
    assert d == {"perturbation_deg": 20.0, "threshold_deg": 2.0, "recovery_time_ms": 31.5, "response_time_ms": 4.0,
                 "peak_command": 1.25, "success": True, "message": "ok"}
    assert d["success"] is True
    json.dumps(d)


def test_roll_recovery_reads_band_response_and_peaks_from_the_simulation(monkeypatch):
    """roll_recovery on a hand-made 3-D simulation: roll deviation PITCH_SERIES (band 5 x 0.2 = 1 deg, recovery at
    3.125 ms by hand), response d T = 2 x 4 ms (L = 1.25), peak roll 5 deg (|-5|), peak commands per channel: pitch in
    the actuator's unit (deg, or ms for the pause), roll and yaw in deg; the arguments passed on, the defaults 30 deg,
    10 %, 40 beats of 20 samples, rtol 1e-10, atol 1e-12."""
    ref = np.zeros((6, 9))
    ref[:, 3] = np.linspace(0.0, 0.1, 6)
    z = ref.copy()
    z[:, 3] += np.radians(PITCH_SERIES)
    cmd = np.array([[0.0, 0.0, 0.0], [0.01, -0.04, 0.002], [-0.02, 0.03, -0.001]])
    sim = _sim3d(t=T_SERIES, minimal=z, reference=ref, commands=cmd)
    calls = _fake_simulation(monkeypatch, simulation3d, "simulate_closed_loop_3d", sim)
    orbit, c = object(), Controller(latency_beats=1.25, roll_actuator=ROLL)
    r = roll_recovery(orbit, c, roll_deg=-5, threshold_fraction=0.2, beats=5, samples_per_beat=3, backend="x",
                      rtol=1e-6, atol=1e-8)
    assert calls == [(orbit, c, dict(beats=5, roll_deg=-5, samples_per_beat=3, backend="x", rtol=1e-6, atol=1e-8))]
    _assert_hand_made_recovery(r)
    assert r.peak_roll_deg == pytest.approx(5.0, rel=1e-14)
    assert r.peak_commands_deg == pytest.approx((math.degrees(0.02), math.degrees(0.04), math.degrees(0.002)),
                                                rel=1e-14)
    assert r.simulation is sim
    pause = roll_recovery(orbit, Controller(actuator="pause", roll_actuator=ROLL), roll_deg=4.0)
    assert pause.peak_commands_deg == pytest.approx((0.02, math.degrees(0.04), math.degrees(0.002)), rel=1e-14)
    assert pause.response_time_ms == 4.0
    assert calls[-1][2] == dict(beats=40, roll_deg=4.0, samples_per_beat=20, backend=None, rtol=1e-10, atol=1e-12)
    assert roll_recovery(orbit, c).threshold_deg == pytest.approx(3.0, rel=1e-15)  # 30 deg x 10 %
    failed = dataclasses.replace(sim, success=False, commands=np.zeros((0, 3)), message="beat 0: y")
    _fake_simulation(monkeypatch, simulation3d, "simulate_closed_loop_3d", failed)
    r = roll_recovery(orbit, c, roll_deg=5.0, threshold_fraction=0.2)
    assert math.isnan(r.recovery_time_ms) and r.peak_commands_deg == (0.0, 0.0, 0.0)
    assert r.peak_roll_deg == pytest.approx(5.0, rel=1e-14)


def test_roll_recovery_file_keys():
    sim = _sim3d(success=np.bool_(False), message="beat 3: non-finite state")
    d = RollRecovery(30.0, 3.0, float("nan"), 4.0, 31.0, (0.5, 2.0, 0.0), sim).to_dict()
    assert set(d) == {"perturbation_deg", "threshold_deg", "recovery_time_ms", "response_time_ms", "peak_roll_deg",
                      "peak_commands_deg", "success", "message"}
    assert (d["perturbation_deg"], d["threshold_deg"], d["response_time_ms"], d["peak_roll_deg"]) == (30.0, 3.0, 4.0,
                                                                                                      31.0)
    assert math.isnan(d["recovery_time_ms"]) and d["peak_commands_deg"] == [0.5, 2.0, 0.0]
    assert d["success"] is False and d["message"] == "beat 3: non-finite state"


# --- the loop's bookkeeping on a stand-in plant ---------------------------------------------------------------------
class LinearPlant:
    """Stands in for the CVODES beat integrator: from x0 the state moves linearly in time, x0 + s w at the beat's
    phases s of ``grid`` (3-D: in the minimal coordinates behind the 13-state vector).  Records every call (x0, p);
    ``fail = (n, 'raise' | 'nan')`` makes call n raise a RuntimeError or return one NaN entry."""

    FIRST_LINE = "CVODES: " + "x" * 300

    def __init__(self, grid, w, three_d=False, fail=None):
        self.grid, self.w, self.three_d, self.fail, self.calls = np.array(grid), np.asarray(w), three_d, fail, []

    def __call__(self, x0, p):
        x0 = np.asarray(x0, dtype=float).ravel()
        self.calls.append((x0.copy(), np.asarray(p, dtype=float).copy()))
        n = len(self.calls) - 1
        if self.fail == (n, "raise"):
            raise RuntimeError(self.FIRST_LINE + "\nsecond line")
        if self.three_d:
            z = full_to_minimal(x0)
            out = np.column_stack([minimal_to_full(z + s * self.w) for s in self.grid])
        else:
            out = np.column_stack([x0 + s * self.w for s in self.grid])
        if self.fail == (n, "nan"):
            out[3, -1] = np.nan
        return {"xf": out}


def _install_plant(monkeypatch, module, w, three_d=False, fail=None, lin=None):
    """Monkeypatch ``module``'s beat integrator by a LinearPlant and its linearisation by a recording spy that answers
    with the orbit's own-grid VM linearisation (or ``lin``); returns the records."""
    rec = {}
    name = "orbit_linearisation_3d" if three_d else "orbit_linearisation"
    real = orbit_linearisation_3d if three_d else orbit_linearisation  # the real ones (module's may be a spy)

    def factory(options, grid, rtol, atol, backend, kind="longitudinal"):
        rec.update(options=options, grid=grid, rtol=rtol, atol=atol, backend=backend, kind=kind,
                   plant=LinearPlant(grid, w, three_d, fail))
        return rec["plant"]

    def spy(orbit, controller, steps, backend):
        rec.update(lin_args=(orbit, controller, steps, backend))
        return lin if lin is not None else real(orbit, controller, backend=VM)

    monkeypatch.setattr(module, "beat_integrator", factory)
    monkeypatch.setattr(module, name, spy)
    return rec


def _documented_law(K, K_I, delay, T, sensed_at, beats):
    """The commands of the modules' law, u_k = K y_{k-d} + K_I (E_k + T y_{k-d}), E_{k+1} = E_k + T y_{k-d}, with
    E summed out: u_k = K y_{k-d} + K_I T sum_{i <= k} y_{i-d}, and y_j = 0 for j < 0 (at rest before the
    perturbation); y_j = sensed_at(j), the deviations sensed in beat j."""
    K, K_I = np.atleast_2d(K), np.atleast_2d(K_I)
    ys = [sensed_at(k - delay) if k >= delay else np.zeros(K.shape[1]) for k in range(beats)]
    return np.array([K @ ys[k] + K_I @ (T * np.sum(ys[:k + 1], axis=0)) for k in range(beats)]), np.array(ys)


def _integrator_p(pv, law, T, input_fn):
    """p = [params; inputs(u_{k-1}, u_k, tau_a, pause centre, half-width); t0 = tau_a T] (beat_integrator's
    docstring) as a function of the two commands."""
    def p(a, b):
        return np.concatenate([pv, input_fn(a, b, law.actuation_phase, law.pause_phase, law.pause_half_width),
                               [law.actuation_phase * T]])
    return p


def _assert_calls(calls, p, u, starts, reference_start, state_of):
    """The integrator's calls, in order: beat 0, the reference (once, at rest), beats 1, 2, ...: x0 (through
    ``state_of``) the plant's state at the start of each beat, p with that beat's commands u_{k-1} -> u_k."""
    assert len(calls) == len(u) + 1
    assert state_of(calls[1][0]) == pytest.approx(reference_start, rel=1e-12, abs=1e-15)
    assert np.array_equal(calls[1][1], p(0.0 * u[0], 0.0 * u[0]))
    for k, (x0, pk) in enumerate([calls[0]] + calls[2:]):
        assert state_of(x0) == pytest.approx(starts[k], rel=1e-12, abs=1e-14)
        assert pk == pytest.approx(p(u[k - 1] if k else 0.0 * u[0], u[k]), rel=1e-12, abs=1e-15)


def _failure_message(beat, kind):
    """The loop's message for the stand-in plant's failure ``kind`` at ``beat`` (the first line cut at 200)."""
    return (f"beat {beat}: integration failed: {LinearPlant.FIRST_LINE[:200]}" if kind == "raise" else
            f"beat {beat}: non-finite state")


def _assert_count_refusals(simulate, bad_values):
    """beats and samples_per_beat that are not integers >= 1: refused naming the argument and its value."""
    for bad in bad_values:
        with pytest.raises(FlycasError) as e:
            simulate(beats=bad)
        assert str(e.value) == f"beats = {bad!r}: expected an integer >= 1"
        with pytest.raises(FlycasError) as e:
            simulate(beats=1, samples_per_beat=bad)
        assert str(e.value) == f"samples_per_beat = {bad!r}: expected an integer >= 1"


def _grid(samples, offset):
    """The documented output phases of a beat: k / samples, k = 1..samples, and the sensing offset when nonzero."""
    return sorted({k / samples for k in range(1, samples + 1)} | ({offset} if offset > 0 else set()))


W_LONG = np.array([0.02, -0.03, 0.004, 0.003, -0.002, 0.0005])   # the stand-in's drift per beat (x, z, theta, ...)
DEV = np.array([0.002, -0.001, 0.003, 0.0004])                    # a Poincare deviation (v_x, v_z, theta_b, omega_y)


@pytest.mark.parametrize("latency", [0.0, 1.0, 1.25, 2.5])
def test_loop_bookkeeping_on_a_linear_plant(ascent, monkeypatch, latency):
    """On the stand-in plant (state y0 + s w, s the time in beats from the perturbation) every output is known in
    closed form: the commands are the documented law on y_j = C y(j + theta_m) - y_set, the set point the
    linearisation's sensed state (d = 0, 1, 2, 3: L = 0, 1, 1.25, 2.5; theta_m = 0, 0, 0.75, 0.5); the measurements
    y_k; the times (k + phase) T on the documented grid; the states; the sections; the reference (the plant from the
    orbit's state, positions advancing beat by beat, the rest periodic); and the integrator's calls: x0 and
    p = [params; u_{k-1}, u_k, tau_a, pause; tau_a T], the reference once at rest.  Exact up to round-off (1e-12)."""
    c = Controller(latency_beats=latency, **GAINS)
    law = c.law()
    rec = _install_plant(monkeypatch, simulation, W_LONG)
    beats, spb, pitch = 6, 3, 0.3
    t_start = time.perf_counter()
    sim = simulate_closed_loop(ascent, c, beats=beats, pitch_deg=pitch, deviation=list(DEV), samples_per_beat=spb,
                               rtol=1e-9, atol=1e-12, backend=VM, steps=40)
    elapsed = time.perf_counter() - t_start
    lin = orbit_linearisation(ascent, c, backend=VM)
    T, theta_m = ascent.params.period, law.sensing_offset
    assert T == pytest.approx(1e3 / ascent.params.get("frequency_hz"), rel=1e-15)
    grid = _grid(spb, theta_m)
    assert sim.success and sim.message == "ok" and 0.0 <= sim.wall_time_s <= elapsed
    assert rec["grid"] == tuple(grid) and (rec["rtol"], rec["atol"], rec["backend"], rec["kind"]) == (1e-9, 1e-12, VM,
                                                                                                    "longitudinal")
    assert rec["lin_args"] == (ascent, c, 40, VM)
    assert rec["options"] == actuated_options(ascent.model_options, c.kinematics(ascent.model_options.kinematics))
    y0_ref = poincare_to_long(lin.s_section)
    y0 = y0_ref + poincare_to_long(DEV)
    y0[2] += math.radians(pitch)
    y_set = lin.s_sensed[SENSED_POINCARE]

    def sensed_at(j):
        return (y0 + (j + theta_m) * W_LONG)[SENSED_LONG] - y_set

    u, _ = _documented_law(law.K, [[law.K_I, 0.0, 0.0]], law.delay, T, sensed_at, beats)
    u = u.ravel()
    print(f"L = {latency}: commands {np.array2string(u, precision=4)}")
    assert np.count_nonzero(u[:law.delay]) == 0 and np.all(u[law.delay:] != 0.0)
    assert sim.commands == pytest.approx(u, rel=1e-12, abs=1e-15)
    assert sim.measurements == pytest.approx(np.array([sensed_at(k) for k in range(beats)]), rel=1e-12, abs=1e-15)
    times = [0.0] + [(k + g) * T for k in range(beats) for g in grid]
    assert sim.t == pytest.approx(times, rel=1e-15, abs=0)
    phases = [0.0] + [k + g for k in range(beats) for g in grid]
    assert sim.states == pytest.approx(np.array([y0 + s * W_LONG for s in phases]), rel=1e-12, abs=1e-15)
    advance = np.r_[W_LONG[:2], np.zeros(4)]
    ref = [y0_ref] + [y0_ref + g * W_LONG + k * advance for k in range(beats) for g in grid]
    assert sim.reference == pytest.approx(np.array(ref), rel=1e-12, abs=1e-15)
    sections = np.array([y0 + k * W_LONG for k in range(beats + 1)])[:, [3, 4, 2, 5]]
    assert sim.section == pytest.approx(sections, rel=1e-12, abs=1e-15)
    assert np.array_equal(sim.section_reference, lin.s_section) and sim.samples_per_beat == spb
    assert sim.period == T and sim.controller is c
    _assert_calls(rec["plant"].calls, _integrator_p(ascent.params.to_vector(), law, T, input_values), u,
                  [y0 + k * W_LONG for k in range(beats)], y0_ref, lambda x: x)


def test_loop_defaults_and_integer_types(ascent, monkeypatch):
    """The defaults (30 beats of 20 samples, no perturbation, rtol 1e-11, atol 1e-13, the orbit's backend and grid)
    and NumPy integers for beats and samples_per_beat; an unperturbed start is the orbit's state."""
    rec = _install_plant(monkeypatch, simulation, W_LONG)
    c = Controller(**GAINS)
    sim = simulate_closed_loop(ascent, c)
    assert len(sim.t) == 30 * 20 + 1 and sim.t[-1] == pytest.approx(30 * ascent.params.period, rel=1e-15)
    assert (rec["rtol"], rec["atol"], rec["backend"]) == (1e-11, 1e-13, ascent.backend)
    assert rec["lin_args"] == (ascent, c, None, ascent.backend)
    lin = orbit_linearisation(ascent, c, backend=VM)
    assert np.array_equal(sim.section[0], lin.s_section) and sim.samples_per_beat == 20
    one = simulate_closed_loop(ascent, c, beats=np.int64(1), samples_per_beat=np.int64(1), backend=VM)
    assert one.success and len(one.t) == 2 and one.commands.shape == (1,) and one.measurements.shape == (1, 3)
    assert type(one.samples_per_beat) is int and rec["grid"] == (1.0,)


def test_loop_refusals_name_the_argument_and_its_value(ascent):
    """A failed orbit, beats or samples_per_beat that are not integers >= 1, a deviation of the wrong length: each
    refused before any beat, naming the argument and the value."""
    c = Controller(**GAINS)
    with pytest.raises(FlycasError) as e:
        simulate_closed_loop(dataclasses.replace(ascent, success=False), c, backend=VM)
    assert str(e.value) == "simulate_closed_loop needs a solved orbit (orbit.success is False)"
    _assert_count_refusals(lambda **kw: simulate_closed_loop(ascent, c, backend=VM, **kw), (0, -2, 2.0, "3"))
    with pytest.raises(FlycasError) as e:
        simulate_closed_loop(ascent, c, beats=1, deviation=[0.0, 0.1, 0.2], backend=VM)
    assert str(e.value) == "deviation: expected 4 entries (v_x, v_z, theta_b, omega_y), got 3"


def _pause_limits(frequency_hz, half_width):
    """pause_limits_ms's docstring: u 2 pi f b' < 1 with max b' = 315 / (256 w) and min b' = -4 / (3 pi)."""
    f = frequency_hz * 1e-3  # 1/ms
    return -1.0 / (2 * math.pi * f * 4 / (3 * math.pi)), half_width * 256 / 315 / (2 * math.pi * f)


def _pause_message(k, u, lo, hi):
    return (f"beat {k}: the pause command {u:.4g} ms left the range ({lo:.4g}, {hi:.4g}) ms in which the wing motion "
            "stays monotonic")


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_pause_command_leaving_its_monotonic_range_stops_the_loop(ascent, monkeypatch, sign):
    """The pause actuator (centre 270 deg, half-width 40 deg) on the stand-in plant drifting in pitch (up or down):
    the documented law's commands grow until one leaves the range (lo, hi) of the docstring of pause_limits_ms,
    computed here; the loop stops before that beat: success False, the message with the beat, the command and the
    range; the beats before it kept.  The pause's centre and half-width reach the integrator in rad."""
    c = Controller(actuator="pause", latency_beats=1, pause_phase_deg=270.0, pause_width_deg=40.0, gain_pitch=0.02,
                   gain_pitch_rate=0.5, gain_pitch_integral=0.002)
    law = c.law()
    w = sign * np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.002])
    rec = _install_plant(monkeypatch, simulation, w)
    lo, hi = _pause_limits(ascent.params.get("frequency_hz"), 2 * math.pi / 9)
    assert (lo, hi) == pytest.approx(pause_limits_ms(ascent.params.get("frequency_hz"), 2 * math.pi / 9), rel=1e-15)
    sim = simulate_closed_loop(ascent, c, beats=40, samples_per_beat=1, backend=VM)
    lin = orbit_linearisation(ascent, c, backend=VM)
    y0 = poincare_to_long(lin.s_section)

    def sensed_at(j):
        return (y0 + j * w)[SENSED_LONG] - lin.s_sensed[SENSED_POINCARE]

    u = _documented_law(law.K, [[law.K_I, 0.0, 0.0]], 1, ascent.params.period, sensed_at, 40)[0].ravel()
    k = int(np.flatnonzero((u <= lo) | (u >= hi))[0])
    print(f"sign {sign:+}: range ({lo:.4f}, {hi:.4f}) ms, command {u[k]:.4f} ms at beat {k}")
    assert 2 <= k < 39
    assert not sim.success and sim.message == _pause_message(k, u[k], lo, hi)
    assert sim.commands == pytest.approx(u[:k], rel=1e-12, abs=1e-15)
    assert len(sim.section) == k + 1 and len(sim.t) == k + 1 and sim.measurements.shape == (k, 3)
    assert rec["plant"].calls[1][1][-4:-1] == pytest.approx([0.0, 1.5 * math.pi, 2 * math.pi / 9], rel=1e-15)


def test_pause_command_out_of_range_in_the_first_beat_fails_before_integrating(ascent):
    """Latency 0: the first command is the user-unit law on the perturbation, (K_theta + T K_I) x pitch =
    (0.1 + 4 x 0.01) ms/deg x 5 deg = 0.7 ms above the range's upper end 0.361 ms (40 deg half-width; -20 deg: -2.8 ms
    below its lower end, -1.5 ms): the loop fails at beat 0 with nothing integrated; recovery reports nan, no peak."""
    c = Controller(actuator="pause", latency_beats=0, pause_phase_deg=270.0, pause_width_deg=40.0, gain_pitch=0.1,
                   gain_pitch_integral=0.01)
    lo, hi = _pause_limits(ascent.params.get("frequency_hz"), 2 * math.pi / 9)
    for pitch in (5.0, -20.0):
        sim = simulate_closed_loop(ascent, c, beats=3, pitch_deg=pitch, samples_per_beat=1, backend=VM)
        u0 = (0.1 + ascent.params.period * 0.01) * pitch
        assert not sim.success and sim.message == _pause_message(0, u0, lo, hi)
        assert sim.commands.shape == (0,) and sim.measurements.shape == (0, 3) and list(sim.t) == [0.0]
        assert sim.states.shape == (1, 6) and sim.section.shape == (1, 4)
    r = recovery(ascent, c, pitch_deg=5.0, beats=3, samples_per_beat=1, backend=VM)
    assert math.isnan(r.recovery_time_ms) and r.peak_command == 0.0 and r.to_dict()["success"] is False


@pytest.mark.parametrize("call, beat, kind, n_calls", [(0, 0, "raise", 1), (1, 0, "raise", 2), (3, 2, "raise", 4),
                                                       (0, 0, "nan", 2), (2, 1, "nan", 3)])
def test_integration_failure_and_non_finite_state_stop_the_loop(ascent, monkeypatch, call, beat, kind, n_calls):
    """The integrator raising (on the perturbed run, or on the reference's one integration in beat 0) or returning a
    single NaN: success False, 'beat k: integration failed: ' with the error's first line cut at 200 characters, or
    'beat k: non-finite state'; the beats before k kept (calls: beat 0, the reference, beat 1, beat 2, ...; the
    reference is integrated before the perturbed beat 0 is checked)."""
    rec = _install_plant(monkeypatch, simulation, W_LONG, fail=(call, kind))
    sim = simulate_closed_loop(ascent, Controller(**GAINS), beats=4, pitch_deg=0.1, samples_per_beat=2, backend=VM)
    assert not sim.success and sim.message == _failure_message(beat, kind)
    assert len(sim.commands) == beat and len(sim.section) == beat + 1 and len(sim.t) == 1 + 2 * beat
    assert len(rec["plant"].calls) == n_calls
    assert np.all(np.isfinite(sim.states))


# --- the 3-D loop's bookkeeping ---------------------------------------------------------------------------------
W_3D = np.array([0.003, -0.002, 0.001, 0.01, -0.004, 0.006, 0.0005, -0.0003, 0.0004])   # per beat, minimal coords
DEV_3D = np.array([4.0, 0.002, -0.001, 0.0, 0.003, -0.02, 0.0004, -0.0002, 0.0003])    # v_x + 4 m/s: beyond pi
SENSED_MINIMAL = [MINIMAL_3D_NAMES.index(n) for n in SENSED_NAMES_3D]


@pytest.mark.parametrize("latency", [0.0, 1.0, 1.25, 3.0])
def test_3d_loop_bookkeeping_on_a_linear_plant(descent, monkeypatch, latency):
    """The 3-D loop on the stand-in plant (minimal coordinates z0 + s w): the three channels' commands against the
    documented law (d = 0, 1, 2, 3), the seven sensed quantities y_j = z(j + theta_m) - y_set at their places in z (a
    4 m/s forward-speed deviation used as it is: only the yaw is taken modulo 2 pi), the times, coordinates,
    sections, the reference (periodic), the integrator's calls and the kind '3d'; exact to round-off (1e-12)."""
    c = Controller(latency_beats=latency, **GAINS_3D)
    law = c.law_3d()
    rec = _install_plant(monkeypatch, simulation3d, W_3D, three_d=True)
    beats, spb, roll = 5, 2, 0.5
    t_start = time.perf_counter()
    sim = simulate_closed_loop_3d(descent, c, beats=beats, roll_deg=roll, deviation=DEV_3D, samples_per_beat=spb,
                                  rtol=1e-9, atol=1e-12, backend=VM, steps=30)
    elapsed = time.perf_counter() - t_start
    lin = orbit_linearisation_3d(descent, c, backend=VM)
    T, theta_m = descent.params.period, law.sensing_offset
    grid = _grid(spb, theta_m)
    assert sim.success and sim.message == "ok" and 0.0 <= sim.wall_time_s <= elapsed
    assert (rec["grid"], rec["rtol"], rec["atol"], rec["backend"], rec["kind"]) == (tuple(grid), 1e-9, 1e-12, VM, "3d")
    assert rec["options"] == actuated_options_3d(descent.model_options,
                                                 c.kinematics_3d(descent.model_options.kinematics))
    assert rec["lin_args"] == (descent, c, 30, VM)
    z_ref = lin.z_section
    z0 = z_ref + DEV_3D
    z0[MINIMAL_3D_NAMES.index("phi_b")] += math.radians(roll)
    sensed = [SENSED_MINIMAL[j] for j in law.sensed]

    def sensed_at(j):
        return (z0 + (j + theta_m) * W_3D)[sensed] - lin.y_sensed[list(law.sensed)]

    u_ch, _ = _documented_law(law.K, law.K_I, law.delay, T, sensed_at, beats)
    u = np.zeros((beats, 3))
    u[:, list(law.channels)] = u_ch
    print(f"L = {latency}: commands (pitch, roll, yaw)\n{np.array2string(u, precision=4)}")
    assert law.channels == (0, 1, 2) and np.all(u[law.delay:] != 0.0) and np.count_nonzero(u[:law.delay]) == 0
    assert sim.commands == pytest.approx(u, rel=1e-12, abs=1e-15)
    assert sim.measurements == pytest.approx(np.array([sensed_at(k) for k in range(beats)]), rel=1e-12, abs=1e-15)
    assert sim.t == pytest.approx([0.0] + [(k + g) * T for k in range(beats) for g in grid], rel=1e-15, abs=0)
    phases = [0.0] + [k + g for k in range(beats) for g in grid]
    assert sim.minimal == pytest.approx(np.array([z0 + s * W_3D for s in phases]), rel=1e-12, abs=1e-14)
    ref = [z_ref] + [z_ref + g * W_3D for _ in range(beats) for g in grid]
    assert sim.reference == pytest.approx(np.array(ref), rel=1e-12, abs=1e-14)
    assert sim.section == pytest.approx(np.array([z0 + k * W_3D for k in range(beats + 1)]), rel=1e-12, abs=1e-14)
    assert np.array_equal(sim.section_reference, z_ref) and sim.samples_per_beat == spb and sim.period == T
    _assert_calls(rec["plant"].calls, _integrator_p(descent.params.to_vector(), law, T, input_values_3d), u,
                  [z0 + k * W_3D for k in range(beats)], z_ref, full_to_minimal)


def test_3d_loop_defaults_refusals_and_failures(descent, monkeypatch):
    """The 3-D defaults (30 beats of 20 samples, rtol 1e-11, atol 1e-13, the orbit's backend, no perturbation);
    the refusals of simulate_closed_loop_3d (a failed orbit, beats, samples_per_beat, a deviation not of 9 entries),
    each naming the argument and its value; an integration failure (first line cut at 200 characters) and a
    non-finite state stop the loop at that beat."""
    c = Controller(latency_beats=1, roll_actuator=ROLL, gain_roll=1.0, gain_roll_rate=10.0)
    rec = _install_plant(monkeypatch, simulation3d, W_3D, three_d=True)
    sim = simulate_closed_loop_3d(descent, c)
    assert len(sim.t) == 30 * 20 + 1 and (rec["rtol"], rec["atol"], rec["backend"]) == (1e-11, 1e-13, descent.backend)
    assert rec["lin_args"] == (descent, c, None, descent.backend)
    lin = orbit_linearisation_3d(descent, c, backend=VM)
    assert np.array_equal(sim.section[0], lin.z_section) and sim.commands.shape == (30, 3)
    assert sim.measurements.shape == (30, 5)  # theta_b, omega_y, v_x, phi_b, omega_x
    one = simulate_closed_loop_3d(descent, c, beats=np.int64(1), samples_per_beat=np.int64(1), backend=VM)
    assert one.success and len(one.t) == 2 and type(one.samples_per_beat) is int
    with pytest.raises(FlycasError) as e:
        simulate_closed_loop_3d(dataclasses.replace(descent, success=False), c, backend=VM)
    assert str(e.value) == "simulate_closed_loop_3d needs a solved orbit (orbit.success is False)"
    _assert_count_refusals(lambda **kw: simulate_closed_loop_3d(descent, c, backend=VM, **kw), (0, 1.0, None))
    with pytest.raises(FlycasError) as e:
        simulate_closed_loop_3d(descent, c, beats=1, deviation=np.zeros(4), backend=VM)
    assert str(e.value) == "deviation: expected 9 entries (v_x, v_y, v_z, phi_b, theta_b, ...), got 4"
    for call, beat, kind in ((1, 0, "raise"), (3, 2, "raise"), (2, 1, "nan")):
        rec = _install_plant(monkeypatch, simulation3d, W_3D, three_d=True, fail=(call, kind))
        sim = simulate_closed_loop_3d(descent, c, beats=4, roll_deg=0.1, samples_per_beat=2, backend=VM)
        assert not sim.success and sim.message == _failure_message(beat, kind) and len(rec["plant"].calls) == call + 1
        assert sim.commands.shape == (beat, 3) and len(sim.section) == beat + 1 and len(sim.t) == 1 + 2 * beat


def test_3d_pause_command_leaving_its_range_stops_the_loop(descent, monkeypatch):
    """The pause (centre 270 deg, half-width 40 deg) on the pitch channel of the 3-D loop, on the stand-in plant
    drifting in pitch and roll: the loop stops at the first beat whose pitch command leaves the range of
    pause_limits_ms's docstring; the roll command (rad) is outside that range from beat 1 on and does not count; the
    pause's centre and half-width reach the integrator in rad.  (The linearisation is the stroke-mean one at the same
    timing: at rest the actuators do not move the wings, and the stand-in plant ignores the model.)"""
    c = Controller(actuator="pause", latency_beats=0, roll_actuator=ROLL, gain_pitch=0.02, gain_pitch_rate=0.5,
                   gain_roll=20.0, pause_phase_deg=270.0, pause_width_deg=40.0)
    law = c.law_3d()
    lin = orbit_linearisation_3d(descent, Controller(latency_beats=0, roll_actuator=ROLL), backend=VM)
    w = np.zeros(9)
    w[MINIMAL_3D_NAMES.index("theta_b")], w[MINIMAL_3D_NAMES.index("phi_b")] = 0.02, 0.03
    rec = _install_plant(monkeypatch, simulation3d, w, three_d=True, lin=lin)
    sim = simulate_closed_loop_3d(descent, c, beats=40, samples_per_beat=1, backend=VM)
    lo, hi = _pause_limits(descent.params.get("frequency_hz"), 2 * math.pi / 9)
    sensed = [SENSED_MINIMAL[j] for j in law.sensed]

    def sensed_at(j):
        return (lin.z_section + j * w)[sensed] - lin.y_sensed[list(law.sensed)]

    u = _documented_law(law.K, law.K_I, 0, descent.params.period, sensed_at, 40)[0]
    k = int(np.flatnonzero((u[:, 0] <= lo) | (u[:, 0] >= hi))[0])
    print(f"3-D pause: range ({lo:.4f}, {hi:.4f}) ms, pitch command {u[k, 0]:.4f} ms at beat {k}; roll {u[1, 1]:.3f}")
    assert 3 <= k < 39 and u[1, 1] >= hi  # the roll command is outside the pause's range from beat 1 on
    assert not sim.success and sim.message == _pause_message(k, u[k, 0], lo, hi)
    assert sim.commands[:, [0, 1]] == pytest.approx(u[:k], rel=1e-12, abs=1e-15) and len(sim.section) == k + 1
    assert rec["plant"].calls[1][1][-4:-1] == pytest.approx([0.0, 1.5 * math.pi, 2 * math.pi / 9], rel=1e-15)


def test_beat_integrator_3d_is_the_shared_integrator_of_kind_3d(descent):
    """beat_integrator_3d hands its arguments, in order, to beat_integrator with kind '3d': the same cached CVODES
    object (lru_cache keys on the arguments), which maps the 13-state vector to the states at the grid's phases."""
    opts = actuated_options_3d(descent.model_options, Controller().kinematics_3d(descent.model_options.kinematics))
    F = beat_integrator_3d(opts, (0.5, 1.0), 1e-9, 1e-11, VM)
    assert F is beat_integrator(opts, (0.5, 1.0), 1e-9, 1e-11, VM, "3d")
    assert F is not beat_integrator(opts, (0.5, 1.0), 1e-11, 1e-9, VM, "3d")
    assert F.size1_in(0) == 13 and F.size_out(0) == (13, 2)


# --- the physics: the real integrator ------------------------------------------------------------------------------
def _assert_linear(plus, minus, expected, label, tol=1e-5):
    """The half-difference of the +- runs (sections, commands, measurements) against the linear closed loop's,
    within ``tol`` of the largest expected value of each."""
    for what, want in expected.items():
        got = (getattr(plus, what) - getattr(minus, what)) / 2
        err = np.max(np.abs(got - want)) / np.max(np.abs(want))
        print(f"{label}{what}: relative mismatch {err:.1e}")
        assert err <= tol


def _assert_brackets(t, dev, rec, band):
    """rec lies after the last sample outside the band (|dev| >= band) and before the next one, which is inside, as
    every later sample is (recovery_time's docstring)."""
    after = t > rec
    i = int(np.flatnonzero(~after)[-1])
    assert dev[i] >= band > dev[i + 1] and np.all(dev[after] < band)


def _predicted(M, names, dev, angle_index, angle_deg, beats=8):
    """x_k = M^k x_0, k = 0..beats, of a linear closed loop (state ``names``) from the plant deviation ``dev`` with
    ``angle_deg`` added to its entry ``angle_index`` (the pitch or the roll perturbation), the rest at rest."""
    x = np.zeros(len(names))
    x[:len(dev)] = dev
    x[angle_index] += math.radians(angle_deg)
    return _iterates(M, x, beats)


@pytest.fixture(scope="module")
def linear_runs(ascent):
    """+- a small perturbation (pitch 0.01 deg and a Poincare deviation of 1e-4) of the L = 1.25 loop with every gain
    nonzero (d = 2, theta_m = 0.75, tau_a = 0.25), 8 beats, CVODES at rtol 1e-12."""
    c = Controller(latency_beats=1.25, **GAINS)
    dev, pitch = 0.05 * DEV, 0.01
    runs = [simulate_closed_loop(ascent, c, beats=8, pitch_deg=s * pitch, deviation=s * dev, samples_per_beat=2,
                                 rtol=1e-12, atol=1e-14, backend=VM) for s in (1.0, -1.0)]
    return c, dev, pitch, runs


def test_small_perturbations_follow_the_closed_loop_matrix(ascent, linear_runs):
    """The half-difference of the +- runs (second-order terms cancel) against x_k = M^k x_0 of the linear closed loop
    (closed_loop_matrix on the same linearisation): the sections ds_k, the commands u_k and the sensed deviations
    y_k, beat by beat, within 1e-5 of their largest value.  The measured mismatch, ~1e-7, is the RK4 beat map's
    derivative against CVODES at rtol 1e-12 (and the CVODES noise, 3e-12 on deviations of 4e-5); the third-order
    terms are (1e-4)^2 relative.  The sign of every term of the law changes the commands by percent."""
    c, dev, pitch, (plus, minus) = linear_runs
    law = c.law()
    assert plus.success and minus.success
    names = closed_loop_state_names(law)
    X = _predicted(closed_loop_matrix(orbit_linearisation(ascent, c, backend=VM), law), names, dev, 2, pitch)
    y1 = names.index("theta_b[k-1]")
    _assert_linear(plus, minus, dict(section=X[:, :4], commands=X[1:, names.index("u[k-1]")],
                                     measurements=X[1:, y1:y1 + 3]), "")
    assert np.abs(X[1:3, -1]).max() == 0.0 and np.abs(X[3:, -1]).min() > 1e-7  # the commands start at beat d = 2
    assert not plus.commands[:2].any() and not minus.commands[:2].any()


def test_reference_is_the_orbit_itself(ascent, linear_runs):
    """The unperturbed reference at the simulation's times against the orbit's own samples (RK4, 160 per beat) from
    its actuation phase 0.25 on: positions advanced by the orbit's mean speed x T each beat (within 1e-5 mm: the
    mean speed is a quadrature of the samples, 1.3e-6 mm off the displacement), the rest periodic within 1e-7 (the
    orbit's RK4 against CVODES, 4e-9 measured)."""
    ref = linear_runs[3][0].reference
    t = linear_runs[3][0].t
    n, T = len(ascent.t), ascent.params.period
    advance = np.r_[ascent.mean_vx * T, ascent.mean_vz * T, np.zeros(4)]
    orbit = np.vstack([ascent.states + j * advance for j in range(10)])
    i0 = n // 4
    want = orbit[[i0 + int(round(tk / T * n)) for tk in t]] - np.r_[orbit[i0, :2], np.zeros(4)]
    err = np.max(np.abs(ref - want), axis=0)
    print(f"reference - orbit: positions {err[:2].max():.1e} mm, the rest {err[2:].max():.1e}")
    assert np.all(err[:2] <= 1e-5) and np.all(err[2:] <= 1e-7)
    assert np.max(np.abs(ref[-1, :2] - ref[0, :2])) > 1.0  # the positions do move (12.9 mm up over 8 beats)


@pytest.fixture(scope="module")
def linear_runs_3d(descent):
    """+- a small 3-D perturbation (roll 0.01 deg and 1e-4 of every minimal coordinate) of the L = 1.25 loop driving
    pitch, roll and yaw with every gain nonzero, 8 beats, CVODES at rtol 1e-12."""
    c = Controller(latency_beats=1.25, **GAINS_3D)
    dev = 1e-4 * np.array([2.0, 1.0, -1.0, 0.0, 1.0, 2.0, 0.3, -0.2, 0.1])
    runs = [simulate_closed_loop_3d(descent, c, beats=8, roll_deg=s * 0.01, deviation=s * dev, samples_per_beat=2,
                                    rtol=1e-12, atol=1e-14, backend=VM) for s in (1.0, -1.0)]
    return c, dev, 0.01, runs


def test_small_3d_perturbations_follow_the_3d_closed_loop_matrix(descent, linear_runs_3d):
    """The half-difference of the +- runs against x_k = M^k x_0 of closed_loop_matrix_3d: the nine minimal
    coordinates at every section, the three channels' commands and the seven sensed quantities, within 1e-5 of
    their largest value (measured ~3e-7: the RK4 map's derivative against CVODES on the quaternion model)."""
    c, dev, roll, (plus, minus) = linear_runs_3d
    law = c.law_3d()
    assert plus.success and minus.success
    names = closed_loop_state_names_3d(law)
    X = _predicted(closed_loop_matrix_3d(orbit_linearisation_3d(descent, c, backend=VM), law), names, dev, 3, roll)
    y1, u1 = names.index("theta_b[k-1]"), names.index("u_pitch[k-1]")
    _assert_linear(plus, minus, dict(section=X[:, :9], commands=X[1:, u1:u1 + 3], measurements=X[1:, y1:y1 + 7]),
                   "3-D ")
    assert np.abs(X[3:, u1:u1 + 3]).min() > 1e-8  # every channel acts


def test_3d_reference_is_the_symmetric_orbit(descent, linear_runs_3d):
    """The 3-D reference is the longitudinal orbit in minimal coordinates: v_x, v_z, theta_b, omega_y the orbit's
    samples from its actuation phase 0.25 on (within 1e-7: RK4 against CVODES, 4e-9 measured), the lateral
    coordinates zero (1e-12: the mirror symmetry keeps them at round-off)."""
    sim = linear_runs_3d[3][0]
    n, T = len(descent.t), descent.params.period
    orbit = np.vstack([descent.states] * 10)
    idx = [n // 4 + int(round(tk / T * n)) for tk in sim.t]
    want = np.zeros((len(idx), 9))
    want[:, [MINIMAL_3D_NAMES.index(q) for q in POINCARE_NAMES]] = orbit[idx][:, [LONG_STATE_NAMES.index(q)
                                                                                  for q in POINCARE_NAMES]]
    err = np.max(np.abs(sim.reference - want), axis=0)
    print(f"3-D reference - orbit: {np.array2string(err, precision=1)}")
    assert np.all(err <= 1e-7) and np.all(err[[1, 3, 5, 6, 8]] <= 1e-12)


def test_3d_loop_is_invariant_under_a_turn_of_the_whole_flight(descent, monkeypatch):
    """Heading invariance (docs: the dynamics do not feel psi): the loop about the orbit turned by 177 deg (its section
    and set point turned, the fly started 6 deg past the turned heading, i.e. across +-180 deg) against the loop
    about the orbit itself, with yaw-angle feedback: the commands and every coordinate but psi agree to the
    integrators' tolerance (1e-8; two CVODES runs of a rotated problem), psi is turned by 177 deg modulo 360 --
    only if the sensed yaw deviation is taken in (-180, 180]."""
    c = Controller(latency_beats=0, **GAINS_3D)
    lin = orbit_linearisation_3d(descent, c, backend=VM)
    turn = math.pi - math.radians(3.0)
    i_psi = MINIMAL_3D_NAMES.index("psi_b")
    turned = dataclasses.replace(lin, z_section=lin.z_section + turn * (np.arange(9) == i_psi),
                                 y_sensed=lin.y_sensed + turn * (np.arange(7) == SENSED_NAMES_3D.index("psi_b")))
    dev = np.zeros(9)
    dev[i_psi], dev[MINIMAL_3D_NAMES.index("omega_z")] = math.radians(6.0), 1e-3
    kw = dict(beats=3, roll_deg=2.0, deviation=dev, samples_per_beat=1, backend=VM)
    plain = simulate_closed_loop_3d(descent, c, **kw)
    monkeypatch.setattr(simulation3d, "orbit_linearisation_3d", lambda *a, **k: turned)
    rot = simulate_closed_loop_3d(descent, c, **kw)
    assert plain.success and rot.success
    assert np.any(rot.minimal[:, i_psi] < 0) and np.all(plain.minimal[:, i_psi] > 0)  # it did cross 180 deg
    other = [i for i in range(9) if i != i_psi]
    psi_gap = np.array([_wrap(a - b - turn) for a, b in zip(rot.minimal[:, i_psi], plain.minimal[:, i_psi])])
    du = np.max(np.abs(rot.commands - plain.commands))
    dz = np.max(np.abs(rot.minimal[:, other] - plain.minimal[:, other]))
    print(f"turned by 177 deg: commands differ by {du:.1e} rad (of {np.max(np.abs(plain.commands)):.3f}), "
          f"coordinates {dz:.1e}, psi - turn {np.max(np.abs(psi_gap)):.1e}")
    assert du <= 1e-8 and dz <= 1e-8 and np.max(np.abs(psi_gap)) <= 1e-8
    assert np.max(np.abs(rot.section_deviation - plain.section_deviation)) <= 1e-6  # 1e-8 / MINIMAL_SCALE
    assert np.max(np.abs(plain.commands[:, 2])) > 1e-3  # the yaw channel acts


def test_recovery_after_a_pitch_perturbation(ascent):
    """A 5 deg pitch perturbation, L = 1, K = (1.0, 12): the recovery time brackets the samples -- |deviation| >= the
    band (30 % of 5 deg) at the sample before it and below the band at every sample after it; the response time is
    d T = 4 ms, the first nonzero command being that of beat d = 1; the peak command is max |u| in deg; a simulation
    too short to recover gives nan."""
    c = Controller(latency_beats=1, gain_pitch=1.0, gain_pitch_rate=12.0)
    r = recovery(ascent, c, pitch_deg=5.0, threshold_fraction=0.3, beats=12, samples_per_beat=2, backend=VM)
    sim = r.simulation
    dev = np.abs(sim.pitch_deviation_deg)
    print(f"recovery: {r.recovery_time_ms:.3f} ms, response {r.response_time_ms} ms, peak {r.peak_command:.3f} deg")
    assert sim.success and r.threshold_deg == pytest.approx(1.5, rel=1e-15)
    assert 4 * ascent.params.period < r.recovery_time_ms < sim.t[-1]
    _assert_brackets(sim.t, dev, r.recovery_time_ms, 1.5)
    first = int(np.flatnonzero(sim.commands)[0])
    assert r.response_time_ms == first * ascent.params.period == 4.0
    assert r.peak_command == pytest.approx(math.degrees(np.max(np.abs(sim.commands))), rel=1e-14)
    d = r.to_dict()
    assert d["success"] is True and d["message"] == "ok" and d["recovery_time_ms"] == r.recovery_time_ms
    assert math.isnan(recovery(ascent, c, pitch_deg=5.0, beats=2, samples_per_beat=2, backend=VM).recovery_time_ms)


def test_roll_recovery_after_a_roll(descent):
    """A 10 deg roll, L = 0, K = (2, 15) on the stroke-amplitude difference: the recovery time brackets the samples
    of |roll deviation| (band 3 deg), the response time is 0 (the first command already acts), the peak roll is the
    largest |deviation| (at least the initial 10 deg) and the peak commands are max |u| per channel in deg (pitch and
    yaw not driven: 0)."""
    c = Controller(latency_beats=0, roll_actuator=ROLL, gain_roll=2.0, gain_roll_rate=15.0)
    r = roll_recovery(descent, c, roll_deg=10.0, threshold_fraction=0.3, beats=12, samples_per_beat=2, backend=VM)
    sim = r.simulation
    dev = np.abs(np.degrees(sim.minimal[:, 3] - sim.reference[:, 3]))
    print(f"roll recovery: {r.recovery_time_ms:.3f} ms, peak roll {r.peak_roll_deg:.3f} deg, commands "
          f"{r.peak_commands_deg}")
    assert sim.success and dev[0] == pytest.approx(10.0, rel=1e-12) and r.threshold_deg == pytest.approx(3.0)
    assert 0 < r.recovery_time_ms < sim.t[-1]
    _assert_brackets(sim.t, dev, r.recovery_time_ms, 3.0)
    assert r.response_time_ms == 0.0 and np.all(sim.commands[0, 1] != 0.0)
    assert r.peak_roll_deg == pytest.approx(np.max(dev), rel=1e-14) and r.peak_roll_deg >= 10.0
    assert r.peak_commands_deg == pytest.approx((0.0, math.degrees(np.max(np.abs(sim.commands[:, 1]))), 0.0),
                                                rel=1e-14, abs=0)
    d = r.to_dict()
    assert d["success"] is True and d["peak_commands_deg"] == list(r.peak_commands_deg)
    json.dumps(d)
