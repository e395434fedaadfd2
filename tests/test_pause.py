"""The pause actuator's experiments (flycas.control.pause, the seed paper's section 4), against independent routes.

The pitch change per ms of pause is checked against central differences of one beat integrated by CVODES on the
nonlinear actuated model, started from the orbit's own state carried to the beat's start by CVODES (not by the
linearisation's RK4 fixed point); the body phase against the discrete Fourier transform of the orbit's uniform
samples; the peak finder against a sinusoid whose extremes are known.
"""

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from flycas.control import pause
from flycas.control.actuators import ActuatedKinematics, input_values
from flycas.control.beat_map import actuated_options
from flycas.control.pause import (PauseResponse, body_phase_deg, pause_phase_response,
                                  reversal_pause_vs_phase_delay)
from flycas.control.simulation import beat_integrator
from flycas.errors import FlycasError
from flycas.kinematics_families import FourierKinematics
from flycas.model import ModelOptions
from flycas.states import poincare_to_long
from tests.test_control import VM, ascent  # noqa: F401  (the module-scoped orbit fixture)


def _uniform(orbit):
    """The orbit's uniform samples over one period without the end point: (tau, states)."""
    T = orbit.params.period
    dt = np.diff(orbit.t)
    assert np.allclose(dt, dt[0], rtol=1e-12) and orbit.t[0] == 0.0 and orbit.t[-1] + dt[0] == pytest.approx(T)
    return orbit.t / T, orbit.states


def test_body_phase_is_the_phase_of_the_first_harmonic_of_the_pitch(ascent):
    """arg Theta_1 against the DFT of the orbit's 160 uniform samples of theta_b: both are spectrally accurate
    quadratures of the same integral of a smooth periodic function, so they agree to round-off (1e-9 deg)."""
    tau, S = _uniform(ascent)
    dft = math.degrees(np.angle(np.mean(S[:, 2] * np.exp(-2j * np.pi * tau))))
    arg = body_phase_deg(ascent)
    print(f"arg Theta_1 = {arg:.12f} deg, DFT {dft:.12f} deg")
    assert abs(arg - dft) < 1e-9
    # the module's claim: a pause at the front-most reversal (x_p = 90 deg) has chi = Delta Phi, the paper's
    # body-wing phase delay arg Theta_1 - arg Phi_1 (the stroke is sine-like: arg Phi_1 = -90 deg)
    assert abs((90.0 + arg) % 360.0 - ascent.delta_phi_deg) < 1e-9


def test_body_phase_refuses_an_orbit_without_its_solution(ascent):
    with pytest.raises(FlycasError, match="^body_phase_deg needs a solved orbit"):
        body_phase_deg(dataclasses.replace(ascent, solution=None))


def test_pitch_rate_at_a_phase_is_the_orbits_omega_y(ascent):
    """At the orbit's own sample phases the interpolated pitch rate is the sample omega_y (deg/ms), to round-off."""
    tau, S = _uniform(ascent)
    i = np.array([0, 5, 17, 33, 80, 159])
    got = pause._pitch_rate_at(ascent, 360.0 * tau[i])
    assert np.max(np.abs(got - np.degrees(S[i, 5]))) < 1e-9 * np.max(np.abs(np.degrees(S[:, 5])))


def _fd_pitch_change_deg_per_ms(orbit, phase_deg, half_width_deg, h=1e-3):
    """d theta_b(end of beat)/du [deg/ms] of a pause held over one beat that starts half a beat before the pause
    centre, by central differences of CVODES (rtol 1e-12) on the nonlinear actuated model.  The beat's start state
    is the orbit's s0 carried to tau_a by the same integrator at rest."""
    kin = ActuatedKinematics(orbit.model_options.kinematics, "pause")
    opts = actuated_options(orbit.model_options, kin)
    pv, T = orbit.params.to_vector(), orbit.params.period
    tau_a = (phase_deg / 360.0 - 0.5) % 1.0
    xp, hw = math.radians(phase_deg), math.radians(half_width_deg)
    y0 = poincare_to_long(orbit.s0)
    if tau_a > 0:
        carry = beat_integrator(opts, (tau_a,), 1e-12, 1e-14, VM)
        y0 = np.asarray(carry(x0=y0, p=np.concatenate([pv, input_values(0.0, 0.0, 0.0, xp, hw), [0.0]]))["xf"]).ravel()
    F = beat_integrator(opts, (1.0,), 1e-12, 1e-14, VM)

    def theta_end(u):
        p = np.concatenate([pv, input_values(u, u, tau_a, xp, hw), [tau_a * T]])
        return float(np.asarray(F(x0=y0, p=p)["xf"]).ravel()[2])

    return math.degrees((theta_end(h) - theta_end(-h)) / (2 * h))


@pytest.mark.parametrize("phase_deg, half_width_deg", [(200.0, 20.0), (350.0, None)])
def test_pitch_change_per_ms_of_pause_matches_central_differences_of_the_nonlinear_beat(ascent, phase_deg,
                                                                                      half_width_deg):
    """pause_phase_response's d theta_b/du against the CVODES central difference.  Tolerance 2e-6 deg/ms, 1e-6 of the
    response's amplitude (~1.9 deg/ms): the difference h^2 |d^3 theta/du^3| of the central difference (h = 1e-3 ms)
    is ~1e-7 deg/ms; the linearisation is the exact derivative of the RK4 beat, whose error at 800 steps is ~1e-7
    relative for half-widths >= 20 deg (the pause's bump is C^3: 1.1e-5 at 400 steps for 20 deg), about the RK4
    fixed point, 5e-9 m/s from the orbit's s0 carried by CVODES; measured: 2e-7 to 8e-7 deg/ms at five phases.
    ``None`` uses the default half-width, 30 deg."""
    kw = {} if half_width_deg is None else {"half_width_deg": half_width_deg}
    r = pause_phase_response(ascent, [phase_deg], steps=800, backend=VM, **kw)
    fd = _fd_pitch_change_deg_per_ms(ascent, phase_deg, 30.0 if half_width_deg is None else half_width_deg)
    got = float(r.dtheta_deg_per_ms[0])
    print(f"pause at {phase_deg} deg: d theta/du = {got:.9f} deg/ms, CVODES {fd:.9f} (difference {got - fd:.1e})")
    assert abs(fd) > 0.05
    assert abs(got - fd) <= 2e-6
    # the response's other fields: the phases, the relative phase chi = x_p + arg Theta_1 wrapped to [0, 360)
    arg = body_phase_deg(ascent)
    assert r.pause_phase_deg.tolist() == [phase_deg]
    assert r.relative_phase_deg[0] == pytest.approx((phase_deg + arg) % 360.0, abs=1e-12)
    assert 0.0 <= r.relative_phase_deg[0] < 360.0
    assert r.body_phase_deg == arg and r.delta_phi_deg == ascent.delta_phi_deg
    assert r.half_width_deg == (30.0 if half_width_deg is None else half_width_deg)
    assert r.pitch_rate_deg_per_ms[0] == pytest.approx(float(pause._pitch_rate_at(ascent, [phase_deg])[0]), rel=1e-12)


def test_default_phases_are_every_10_deg_and_the_options_reach_every_beat(ascent, monkeypatch):
    """Without phases the pause centre takes 0, 10, ..., 350 deg; the half-width, steps and backend given reach the
    linearisation of each beat (the linearisation is replaced by a recorder: no beat is integrated)."""
    calls = []

    def record(orbit, phase_deg, half_width_deg, steps, backend):
        calls.append((phase_deg, half_width_deg, steps, backend))
        return np.array([0.0, 0.0, math.radians(phase_deg / 100.0), 0.0])

    monkeypatch.setattr(pause, "_response", record)
    r = pause_phase_response(ascent, half_width_deg=12.5, steps=77, backend="c")
    assert [c[0] for c in calls] == [10.0 * k for k in range(36)]
    assert {c[1:] for c in calls} == {(12.5, 77, "c")}
    # the pitch entry (index 2 of the Poincare state) in deg per ms
    assert np.allclose(r.dtheta_deg_per_ms, np.arange(0.0, 360.0, 10.0) / 100.0, rtol=1e-13, atol=0)
    # chi wraps into [0, 360): arg Theta_1 = -8.1 deg puts the pause at 0 deg at chi = 351.9 deg
    arg = body_phase_deg(ascent)
    assert r.relative_phase_deg[0] == pytest.approx(360.0 + arg, abs=1e-12)
    assert np.allclose(r.relative_phase_deg, np.mod(10.0 * np.arange(36) + arg, 360.0), rtol=0, atol=1e-12)
    # phases given as integers are held as floats (deg)
    assert pause_phase_response(ascent, [90, 270]).pause_phase_deg.dtype == np.float64


def test_response_refuses_an_unsolved_orbit(ascent):
    with pytest.raises(FlycasError, match="^pause_phase_response needs a solved orbit$"):
        pause_phase_response(dataclasses.replace(ascent, success=False), [90.0])


def test_the_beat_starts_half_a_beat_before_the_pause(ascent, monkeypatch):
    """_response's beat: the pause actuator on the orbit's kinematics, tau_a = x_p/360 - 1/2 (mod 1), the pause's centre
    and half-width in rad, the orbit's backend unless one is given; it returns B0 + B1 (u_{k-1} = u_k = u)."""
    seen = {}

    class Lin:
        B0, B1 = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.5, 0.25, 0.125, 0.0625])

    def fake(s0, params, model, kin, **kw):
        seen.update(kw, s0=s0, kin=kin)
        return Lin

    monkeypatch.setattr(pause, "linearise_beat", fake)
    out = pause._response(ascent, 45.0, 15.0, 33, None)
    assert np.array_equal(out, Lin.B0 + Lin.B1)
    assert seen["actuation_phase"] == pytest.approx(0.625, abs=1e-15)
    assert seen["pause_phase"] == pytest.approx(math.pi / 4, rel=1e-15)
    assert seen["pause_half_width"] == pytest.approx(math.pi / 12, rel=1e-15)
    assert (seen["steps"], seen["backend"]) == (33, ascent.backend)
    assert (seen["kin"].actuator, seen["kin"].base) == ("pause", ascent.model_options.kinematics)
    assert np.array_equal(seen["s0"], ascent.s0)
    pause._response(ascent, 270.0, 15.0, 33, "c")
    assert seen["actuation_phase"] == pytest.approx(0.25, abs=1e-15) and seen["backend"] == "c"
    # the orbit's own kinematics family is the one actuated (here a Fourier family, not the paper's default)
    fourier = FourierKinematics(orders=(1, 0, 1))
    other = SimpleNamespace(model_options=ModelOptions(kinematics=fourier), s0=ascent.s0, params=ascent.params,
                            backend="vm")
    pause._response(other, 90.0, 15.0, 33, None)
    assert seen["kin"].base == fourier and seen["backend"] == "vm"


def _sinusoid_response(n=36, rotate=7):
    """d theta/du = 0.5 + 2 cos(chi - 40 deg) at n phases chi, stored in the rotated order pause_phase_response
    produces (chi = x_p + arg Theta_1 wraps, so the array does not start at its smallest chi)."""
    chi = (np.arange(n) * 360.0 / n + 3.0 + rotate * 360.0 / n) % 360.0
    y = 0.5 + 2.0 * np.cos(np.radians(chi - 40.0))
    rate = np.sin(np.radians(chi))
    return PauseResponse(chi - 3.0, chi, y, rate, 3.0, 81.0, 30.0, extra={"case": "test"})


def test_peak_finds_the_extremes_of_a_known_response():
    """Largest |.|, largest positive and largest negative of 0.5 + 2 cos(chi - 40 deg) from 36 samples: at 40 deg
    (2.5) and 220 deg (-1.5).  The periodic cubic spline's error at 10 deg spacing is ~(h^4/384) max|f''''| = 4e-5;
    the fine grid's step is 0.01 deg; the location of an extreme moves by ~sqrt(error / |f''|) ~ 0.3 deg at most."""
    r = _sinusoid_response()
    for sign, chi, value in ((0, 40.0, 2.5), (+1, 40.0, 2.5), (-1, 220.0, -1.5)):
        p = r.peak(sign)
        print(sign, p)
        assert set(p) == {"relative_phase_deg", "dtheta_deg_per_ms"}
        assert abs(p["relative_phase_deg"] - chi) < 0.3 and abs(p["dtheta_deg_per_ms"] - value) < 1e-4
    # a response larger in magnitude where it is negative: largest |.| is the negative extreme
    neg = dataclasses.replace(r, dtheta_deg_per_ms=-r.dtheta_deg_per_ms)
    assert abs(neg.peak(0)["relative_phase_deg"] - 40.0) < 0.3 and neg.peak(0)["dtheta_deg_per_ms"] < -2.49
    assert abs(neg.peak(+1)["relative_phase_deg"] - 220.0) < 0.3
    assert neg.peak() == neg.peak(0)  # the default is the largest |.|


def test_to_dict_holds_every_field_the_peaks_and_the_extras_as_json():
    r = _sinusoid_response(n=12, rotate=3)
    d = json.loads(json.dumps(r.to_dict()))
    assert d["pause_phase_deg"] == r.pause_phase_deg.tolist()
    assert d["relative_phase_deg"] == r.relative_phase_deg.tolist()
    assert d["dtheta_deg_per_ms"] == r.dtheta_deg_per_ms.tolist()
    assert d["pitch_rate_deg_per_ms"] == r.pitch_rate_deg_per_ms.tolist()
    assert (d["body_phase_deg"], d["delta_phi_deg"], d["half_width_deg"], d["case"]) == (3.0, 81.0, 30.0, "test")
    assert d["peak_abs"] == r.peak(0) and d["peak_positive"] == r.peak(+1) and d["peak_negative"] == r.peak(-1)
    assert d["peak_negative"]["dtheta_deg_per_ms"] < 0 < d["peak_positive"]["dtheta_deg_per_ms"]
    assert len(d) == 11
    # the largest |.| where the response is negative: peak_abs is the negative extreme, not the positive one
    neg = dataclasses.replace(r, dtheta_deg_per_ms=-r.dtheta_deg_per_ms).to_dict()
    assert neg["peak_abs"] == neg["peak_negative"] != neg["peak_positive"]


class _Failed:
    success = False


def test_reversal_pause_over_orbits_skips_the_failed_and_reports_each_orbit(ascent):
    """A pause at a given phase on each solved orbit: the orbit's hinge height, Delta Phi, A_b, chi, the pitch rate
    there, and d theta/du -- the last against the CVODES central difference (tolerance as above)."""
    out = reversal_pause_vs_phase_delay([_Failed(), ascent], half_width_deg=25.0, pause_phase_deg=120.0, steps=800,
                                        backend=VM)
    assert set(out) == {"hinge_height_mm", "delta_phi_deg", "A_b_deg", "relative_phase_deg", "dtheta_deg_per_ms",
                        "pitch_rate_deg_per_ms"}
    assert all(len(v) == 1 for v in out.values())
    assert out["hinge_height_mm"] == [0.8479]
    assert out["delta_phi_deg"] == [ascent.delta_phi_deg] and out["A_b_deg"] == [ascent.A_b_deg]
    assert out["relative_phase_deg"][0] == pytest.approx((120.0 + body_phase_deg(ascent)) % 360.0, abs=1e-12)
    assert out["pitch_rate_deg_per_ms"][0] == pytest.approx(float(pause._pitch_rate_at(ascent, [120.0])[0]), rel=1e-12)
    fd = _fd_pitch_change_deg_per_ms(ascent, 120.0, 25.0)
    assert abs(out["dtheta_deg_per_ms"][0] - fd) <= 2e-6


def test_reversal_pause_defaults_to_the_front_reversal_and_30_deg(ascent, monkeypatch):
    """The defaults: the pause at x_p = 90 deg (the front-most reversal), half-width 30 deg; chi = 90 + arg Theta_1
    wrapped to [0, 360) (here arg Theta_1 = -8.1 deg: no wrap needed, so one orbit with a shifted phase checks it)."""
    calls = []
    monkeypatch.setattr(pause, "_response", lambda o, x, w, steps, backend: calls.append((x, w, steps, backend))
                        or np.zeros(4))
    monkeypatch.setattr(pause, "body_phase_deg", lambda o: 300.0)
    out = reversal_pause_vs_phase_delay([ascent])
    assert calls == [(90.0, 30.0, pause.DEFAULT_STEPS, None)]
    assert out["relative_phase_deg"] == [30.0]
    reversal_pause_vs_phase_delay([ascent], half_width_deg=12.0, pause_phase_deg=100.0, steps=50, backend="vm")
    assert calls[-1] == (100.0, 12.0, 50, "vm")
