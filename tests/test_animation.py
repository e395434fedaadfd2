"""The flight animation (flycas.animation, `flycas animate`): frames decoded from the written GIF / MP4, the wing tips
found by their marker colours, and compared with the wing tip computed here, independently, from the paper's
kinematics (eqs 2.17-2.19, docs/MODEL.md) and the body's pose at that frame's time.

A 3-D state with a body roll draws the wings asymmetric (the two tips at different heights, each where it should
be); the longitudinal orbit's symmetric state draws them as mirror images.
"""

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from flycas import PeriodicProblem, solve_orbit  # noqa: E402
from flycas.animation import TIP_COLOURS, Trajectory, animate  # noqa: E402
from flycas.cli import main  # noqa: E402
from flycas.states import long_to_full  # noqa: E402


@pytest.fixture(scope="module")
def orbit():
    o = solve_orbit(PeriodicProblem())
    assert o.success
    return o


def _quat_matrix(q):
    q0, q1, q2, q3 = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[q0 ** 2 + q1 ** 2 - q2 ** 2 - q3 ** 2, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
                     [2 * (q1 * q2 + q0 * q3), q0 ** 2 - q1 ** 2 + q2 ** 2 - q3 ** 2, 2 * (q2 * q3 - q0 * q1)],
                     [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 ** 2 - q1 ** 2 - q2 ** 2 + q3 ** 2]])


def _tip(params, t, x, side):
    """The wing tip in the lab [mm] at time t [ms] for the 3-D state x: eqs 2.17-2.19 and the wing axes of
    docs/MODEL.md, written out here."""
    P = params.to_dict()
    d = math.radians
    w = 2 * math.pi * P["frequency_hz"] * 1e-3
    K, C = P["stroke_shape_K"], P["wing_pitch_shape_C"]
    phi = d(P["stroke_mean_deg"]) + d(P["stroke_amplitude_deg"]) * math.asin(K * math.sin(w * t)) / math.asin(K)
    th = d(P["deviation_mean_deg"]) + d(P["deviation_amplitude_deg"]) * math.cos(
        P["deviation_harmonic_N"] * w * t + d(P["deviation_phase_deg"]))
    psi = d(P["wing_pitch_mean_deg"]) + d(P["wing_pitch_amplitude_deg"]) * math.tanh(
        C * math.sin(w * t - d(P["wing_pitch_phase_deg"]))) / math.tanh(C)
    e_h = np.array([math.cos(phi), math.sin(phi), 0.0])
    s = np.array([math.cos(th) * math.sin(phi), -math.cos(th) * math.cos(phi), math.sin(th)])
    c = -math.cos(psi) * e_h - math.sin(psi) * np.cross(s, e_h)
    y_sign = -1.0
    if side == "left":
        s, c, y_sign = s * [1, -1, 1], c * [1, -1, 1], 1.0
    hinge = np.array([0.0, y_sign * P["hinge_lateral_mm"], P["hinge_height_mm"]])
    tip_body = hinge + (P["wing_com_span_mm"] + P["wing_span_mm"] / 2) * s + P["wing_com_chord_mm"] * c
    return x[0:3] + _quat_matrix(x[6:10]) @ tip_body


def _found(rgb, side, loose=False):
    """(column, row) centroid of the pixels of a wing tip's marker colour."""
    img = rgb.astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    hi, lo = (150, 110) if loose else (190, 80)
    mask = (r > hi) & (g < lo) & (b < lo) if side == "right" else (b > hi) & (g < lo) & (r < lo)
    rows, cols = np.nonzero(mask)
    assert len(rows) >= 3, f"no {side} tip marker in the frame"
    return np.array([cols.mean(), rows.mean()])


def _gif_frames(path):
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB")))
    return out


def test_gif_frames_show_the_wing_tips_where_the_kinematics_put_them(orbit, tmp_path):
    out = tmp_path / "fly.gif"
    anim = animate(orbit, out=out, beats=1, frames_per_beat=8, fps=8, elev=20.0, azim=-60.0, dpi=100)
    frames = _gif_frames(out)
    traj = anim.trajectory
    assert len(frames) == len(traj.t) == 9
    assert frames[0].shape[:2] == (round(anim.figure.bbox.height), round(anim.figure.bbox.width))
    # the drawn body pose is the orbit's state at the frame's time (the frames fall on the orbit's samples)
    T = orbit.period
    for k, t in enumerate(traj.t):
        j = int(np.argmin(np.abs(orbit.t - (t % T))))
        if abs(orbit.t[j] - t) < 1e-9:
            np.testing.assert_allclose(traj.X[k], np.asarray(long_to_full(orbit.states[j])).ravel(), atol=1e-12)
    for k in (0, 2, 3, 5, 7):
        for side in ("right", "left"):
            want = anim.project(_tip(orbit.params, traj.t[k], traj.X[k], side))[0]
            got = _found(frames[k], side)
            assert np.linalg.norm(got - want) < 1.5, (k, side, got, want)
    # the stroke moves the tip: over the beat the drawn tip travels (not a still picture)
    xs = [_found(f, "right")[0] for f in frames]
    assert max(xs) - min(xs) > 20


def test_a_rolled_3d_state_draws_asymmetric_wings(orbit, tmp_path):
    # the orbit's 3-D states with the body rolled by 25 deg about its own x axis: x_B stays, the wings tilt
    n = 5
    t = orbit.period * np.arange(n) / 4
    X = np.array([np.asarray(long_to_full(np.array([np.interp(tt, orbit.t, orbit.states[:, j]) for j in range(6)])))
                  .ravel() for tt in t])
    a = math.radians(25.0)
    roll = np.array([math.cos(a / 2), math.sin(a / 2), 0.0, 0.0])
    for x in X:  # q <- q * q_roll (the roll in body axes)
        q = x[6:10].copy()
        x[6:10] = [q[0] * roll[0] - q[1] * roll[1], q[0] * roll[1] + q[1] * roll[0],
                   q[2] * roll[0] + q[3] * roll[1], q[3] * roll[0] - q[2] * roll[1]]
    traj = Trajectory(t, X, orbit.params, orbit.model_options, kind="3d")
    rolled = animate(traj, out=tmp_path / "rolled.gif", frames_per_beat=4, elev=0.0, azim=0.0, dpi=100)
    level = animate(orbit, out=tmp_path / "level.gif", beats=1, frames_per_beat=4, elev=0.0, azim=0.0, dpi=100)
    for anim, path, asymmetric in ((rolled, tmp_path / "rolled.gif", True), (level, tmp_path / "level.gif", False)):
        frames = _gif_frames(path)
        for k in (1, 3):
            tips = {}
            for side in ("right", "left"):
                want = anim.project(_tip(orbit.params, anim.trajectory.t[k], anim.trajectory.X[k], side))[0]
                tips[side] = _found(frames[k], side)
                assert np.linalg.norm(tips[side] - want) < 1.5, (asymmetric, k, side, tips[side], want)
            dz = abs(tips["right"][1] - tips["left"][1])
            assert (dz > 10) if asymmetric else (dz < 1.0), (asymmetric, k, dz)


def test_mp4_and_the_command_line(orbit, tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg", reason="the video extra is not installed")
    import imageio_ffmpeg

    path = tmp_path / "orbit.json"
    orbit.save(path)
    out = tmp_path / "fly.mp4"
    assert main(["animate", str(path), "--out", str(out), "--beats", "1", "--frames-per-beat", "6",
                 "--elev", "20", "--azim", "-60", "--dpi", "100"]) == 0
    assert "7 frames" in capsys.readouterr().out
    gen = imageio_ffmpeg.read_frames(str(out))
    meta = next(gen)
    frames = [np.frombuffer(f, np.uint8).reshape(meta["size"][1], meta["size"][0], 3) for f in gen]
    assert len(frames) == 7
    anim = animate(path, beats=1, frames_per_beat=6, elev=20.0, azim=-60.0, dpi=100)
    for k in (1, 4):
        want = anim.project(_tip(anim.trajectory.params, anim.trajectory.t[k], anim.trajectory.X[k], "right"))[0]
        assert np.linalg.norm(_found(frames[k], "right", loose=True) - want) < 2.5
    assert main(["animate", str(path), "--out", str(tmp_path / "x.avi")]) == 2
    assert "ending in .gif or .mp4" in capsys.readouterr().err
    assert TIP_COLOURS["right"] == (1.0, 0.0, 0.0)
