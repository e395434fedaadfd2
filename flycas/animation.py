"""The flight animated: the body ellipsoid and both wings in 3-D over one or more wing beats, with the body's path.

:func:`animate` draws any trajectory of the fly -- a longitudinal :class:`~flycas.orbit.PeriodicOrbit` (repeated
over ``beats``, advanced by its mean speeds each beat), a 3-D :class:`~flycas.free_flight.SimulationResult`, or a
trajectory file written by ``flycas orbit --out`` / ``flycas simulate --out`` -- and writes it with matplotlib's
animation writers: GIF through Pillow (a matplotlib dependency), MP4 through ffmpeg (on the PATH, or the binary of
the ``imageio-ffmpeg`` wheel: ``pip install 'flycas[video]'``).  No encoder of our own.

What is drawn at time t, in the lab frame (docs/MODEL.md): the body ellipsoid, semi-axes (width/2, width/2,
length/2) along (x_B, y_B, z_B), at r_lab with the rotation R(q) of the 3-D state; each wing as its planform ellipse
in the (s_hat, c_hat) plane, centred s_x s_hat + s_y c_hat from its hinge (0, -/+ hinge_lateral, h), semi-axes
span/2 and chord/2, the axes from the wing angles of the model's kinematics family at t (:mod:`flycas.kinematics`:
the same formulas the dynamics use); each wing tip (the centre + (span/2) s_hat) as a marker, red for the right wing
and blue for the left, and the leading edge as a darker line.  A longitudinal orbit's 3-D state is its symmetric
embedding (:func:`flycas.states.long_to_full`); a 3-D state with roll or yaw shows the wings asymmetric in the lab.
"""

from __future__ import annotations

import functools
import json
import pathlib
import shutil
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .errors import FlycasError, MissingDependencyError
from .model import ModelOptions
from .params import FlyParams, ParamView, SPECS
from .states import STATE_NAMES, long_to_full

__all__ = ["animate", "FlightAnimation", "trajectory", "Trajectory", "wing_outlines", "wing_axes_function", "TIP_COLOURS"]

TIP_COLOURS = {"right": (1.0, 0.0, 0.0), "left": (0.0, 0.0, 1.0)}
"""Marker colours of the right and left wing tips (pure red and blue: the animation test finds them in frames)."""


@dataclass(frozen=True)
class Trajectory:
    """A trajectory of the fly to draw: t (n,) [ms], X (n, 13) 3-D states, the parameters and model options."""

    t: np.ndarray
    X: np.ndarray
    params: FlyParams
    options: ModelOptions = field(default_factory=ModelOptions)
    kind: str = "3d"


def _rotmat(q) -> np.ndarray:
    q = np.asarray(q, dtype=float) / np.linalg.norm(q)
    q0, q1, q2, q3 = q
    return np.array([[1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
                     [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)],
                     [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)]])


def trajectory(source, beats: int = 1, frames_per_beat: int = 24) -> Trajectory:
    """The :class:`Trajectory` of a source, sampled at ``frames_per_beat`` uniform times per wing beat.

    source : a PeriodicOrbit (longitudinal; repeated ``beats`` times, each beat advanced by the orbit's mean speeds
        times the period), a SimulationResult (its own time span; ``beats`` is ignored), a Trajectory, or the path
        of a JSON file written by ``flycas orbit --out`` or ``flycas simulate --out``.
    """
    from .orbit import PeriodicOrbit
    from .free_flight import SimulationResult

    if isinstance(beats, bool) or not isinstance(beats, (int, np.integer)) or beats < 1:
        raise FlycasError(f"beats = {beats!r}: expected an integer >= 1")
    if isinstance(frames_per_beat, bool) or not isinstance(frames_per_beat, (int, np.integer)) or \
            not 2 <= frames_per_beat <= 1000:
        raise FlycasError(f"frames_per_beat = {frames_per_beat!r}: expected an integer in [2, 1000]")
    if isinstance(source, (str, pathlib.Path)):
        source = _load(source)
    if isinstance(source, PeriodicOrbit):
        T = source.period
        t_s, Y = np.asarray(source.t, float), np.asarray(source.states, float)
        if not (np.all(np.isfinite(Y)) and len(t_s) >= 2):
            raise FlycasError("the orbit has no samples to draw (a failed orbit?)")
        shift = np.array([source.mean_vx * T, source.mean_vz * T])  # m/s x ms = mm per beat
        times = T * np.arange(beats * frames_per_beat + 1) / frames_per_beat
        X = np.empty((len(times), 13))
        for i, tt in enumerate(times):
            k, tau = divmod(tt, T)
            if abs(tau - T) < 1e-12 * T:
                k, tau = k + 1, 0.0
            y = np.array([np.interp(tau, t_s, Y[:, j]) for j in range(6)])
            y[:2] += k * shift
            X[i] = np.asarray(long_to_full(y)).ravel()
        return Trajectory(times, X, source.params, source.model_options, "longitudinal")
    if isinstance(source, SimulationResult):
        return Trajectory(np.asarray(source.t, float), np.asarray(source.full_states, float), source.params,
                          source.options, source.kind)
    if isinstance(source, Trajectory):
        return source
    raise FlycasError(f"cannot animate a {type(source).__name__}: expected a PeriodicOrbit, a SimulationResult, a "
                      "Trajectory or an orbit / trajectory JSON file")


def _load(path):
    from .orbit import PeriodicOrbit

    p = pathlib.Path(path)
    if not p.is_file():
        raise FlycasError(f"{path}: no such file")
    try:
        d = json.loads(p.read_text())
    except (ValueError, UnicodeDecodeError):
        raise FlycasError(f"{path}: not a JSON file") from None
    if isinstance(d, dict) and d.get("state_names") == list(STATE_NAMES) and "states" in d:
        X = np.asarray(d["states"], float)
        return Trajectory(np.asarray(d["t"], float), X, FlyParams.from_dict(d["params"]),
                          ModelOptions(**d.get("model", {})), d.get("kind", "3d"))
    return PeriodicOrbit.load(p)


@functools.lru_cache(maxsize=8)
def wing_axes_function(options: ModelOptions) -> ca.Function:
    """(t, p) -> (s_right, c_right, s_left, c_left): the wing axes in body components (flycas.kinematics)."""
    from .kinematics import wing_axes
    from .kinematics_families import kinematics_from

    family = kinematics_from(options.kinematics)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", len(SPECS) + 2 * sum(family.orders))
    phi, theta, psi = family.angles(t, ParamView(p))
    outs = []
    for side in ("right", "left"):
        s, c, _ = wing_axes(phi, theta, psi, side)
        outs += [s, c]
    return ca.Function("flycas_wing_axes", [t, p], outs)


def wing_outlines(traj: Trajectory, i: int, n: int = 48) -> dict[str, Any]:
    """The lab-frame geometry drawn at sample ``i``: {'body': (3, nu, nv) surface, 'right'/'left': {'outline':
    (n, 3), 'leading': (m, 3), 'tip': (3,), 'hinge': (3,)}, 'r': (3,)}, lengths in mm."""
    P = traj.params
    x = traj.X[i]
    r, R = x[0:3], _rotmat(x[6:10])
    f = wing_axes_function(traj.options)
    axes = [np.asarray(v).ravel() for v in f(traj.t[i], P.to_vector())]
    m = P.morphology
    a, b = m.wing_span / 2, m.wing_chord / 2
    out: dict[str, Any] = {"r": r}
    th = np.linspace(0, 2 * np.pi, n)
    for k, side in enumerate(("right", "left")):
        s, c = axes[2 * k], axes[2 * k + 1]
        hinge = np.array([0.0, (-1.0 if side == "right" else 1.0) * m.hinge_lateral, m.hinge_height])
        centre = hinge + m.wing_com_span * s + m.wing_com_chord * c
        ring = centre[None, :] + a * np.cos(th)[:, None] * s[None, :] + b * np.sin(th)[:, None] * c[None, :]
        half = np.linspace(np.pi, 2 * np.pi, n // 2)  # c points to the trailing edge: the leading half has sin <= 0
        lead = centre[None, :] + a * np.cos(half)[:, None] * s[None, :] + b * np.sin(half)[:, None] * c[None, :]
        tip = centre + a * s
        to_lab = lambda v: r + v @ R.T  # noqa: E731
        out[side] = {"outline": to_lab(ring), "leading": to_lab(lead), "tip": to_lab(tip), "hinge": to_lab(hinge)}
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
    ell = np.stack([m.body_width / 2 * np.cos(u) * np.sin(v), m.body_width / 2 * np.sin(u) * np.sin(v),
                    m.body_length / 2 * np.cos(v)])
    out["body"] = r[:, None, None] + np.einsum("ij,jkl->ikl", R, ell)
    return out


@dataclass
class FlightAnimation:
    """An animation of the fly: ``figure``, ``axes`` (3-D), ``animation`` (matplotlib FuncAnimation), the drawn
    ``trajectory``, ``draw(i)`` (set the artists to frame i), and ``path`` (the file written, or None)."""

    figure: Any
    axes: Any
    animation: Any
    trajectory: Trajectory
    draw: Any
    path: pathlib.Path | None = None

    def project(self, points) -> np.ndarray:
        """Lab points (k, 3) [mm] -> figure pixels (k, 2), origin at the top left (as an image's rows and
        columns: column, row), through the axes' current projection."""
        from mpl_toolkits.mplot3d import proj3d

        pts = np.atleast_2d(np.asarray(points, float))
        self.figure.canvas.draw()
        xs, ys, _ = proj3d.proj_transform(pts[:, 0], pts[:, 1], pts[:, 2], self.axes.get_proj())
        disp = self.axes.transData.transform(np.column_stack([xs, ys]))
        h = self.figure.bbox.height
        return np.column_stack([disp[:, 0], h - disp[:, 1]])


def _gif_writer(fps: int):
    """matplotlib's PillowWriter with one palette for the whole GIF: the adaptive palette of all frames together
    (no dithering) plus the exact tip colours.  Per-frame adaptive palettes (Pillow's default) flicker from frame to
    frame and may merge a small marker into a neighbouring colour; a global one keeps every frame's colours."""
    from matplotlib import animation as manim
    from PIL import Image

    class GlobalPaletteWriter(manim.PillowWriter):
        def finish(self):
            frames = [im.convert("RGB") for im in self._frames]
            w, h = frames[0].size
            step = max(1, len(frames) // 16)  # the palette from at most 16 frames side by side
            sample = frames[::step]
            mosaic = Image.new("RGB", (w * len(sample), h))
            for k, im in enumerate(sample):
                mosaic.paste(im, (k * w, 0))
            pal = mosaic.quantize(colors=250, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
            colours = pal.getpalette()[: 3 * 250]
            for rgb in list(TIP_COLOURS.values()) + [(1.0, 1.0, 1.0), (0.0, 0.0, 0.0)]:
                colours += [int(round(255 * v)) for v in rgb]
            palette = Image.new("P", (1, 1))
            palette.putpalette(colours + [0] * (768 - len(colours)))
            out = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in frames]
            out[0].save(self.outfile, save_all=True, append_images=out[1:], duration=int(1000 / self.fps), loop=0,
                        optimize=False)

    return GlobalPaletteWriter(fps=fps)


def _writer(path: pathlib.Path, fps: int):
    from matplotlib import animation as manim

    suffix = path.suffix.lower()
    if suffix == ".gif":
        return _gif_writer(fps)
    if suffix == ".mp4":
        import matplotlib

        exe = shutil.which("ffmpeg")
        if exe is None:
            try:
                import imageio_ffmpeg
            except ImportError:
                raise MissingDependencyError("an MP4 animation", "imageio-ffmpeg", "video",
                                             "or put ffmpeg on the PATH; GIF needs nothing more") from None
            exe = imageio_ffmpeg.get_ffmpeg_exe()
        matplotlib.rcParams["animation.ffmpeg_path"] = exe
        return manim.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    raise FlycasError(f"--out {path}: expected a file name ending in .gif or .mp4")


def animate(source, out=None, beats: int = 1, frames_per_beat: int = 24, fps: int = 12, elev: float = 15.0,
            azim: float = -60.0, size: tuple[float, float] = (5.0, 4.2), dpi: int = 80, path: bool = True,
            title: str | None = None) -> FlightAnimation:
    """Animate the fly's flight (module docstring) and write it to ``out`` (.gif or .mp4) if given.

    Parameters
    ----------
    source : a PeriodicOrbit, a SimulationResult, a :class:`Trajectory`, or an orbit / trajectory JSON file
    out : the file to write (``.gif``: Pillow; ``.mp4``: ffmpeg), or None
    beats : wing beats drawn for an orbit (a simulation has its own length)
    frames_per_beat : frames per wing beat (frames at uniform times from the first sample)
    fps : frames per second of the written file
    elev, azim : the camera's elevation and azimuth [deg] (matplotlib's 3-D view; elev = 0, azim = -90 looks along
        +y at the fly's left side, elev = 0, azim = 0 at its front); the projection is orthographic
    size, dpi : figure size [inch] and resolution
    path : draw the body's path (the whole path faint, the part flown so far solid)
    title : a title (default: what is drawn, with the time of the frame)

    Returns
    -------
    FlightAnimation
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation as manim
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if out is not None:
        out = pathlib.Path(out)
        if out.suffix.lower() not in (".gif", ".mp4"):
            raise FlycasError(f"--out {out}: expected a file name ending in .gif or .mp4")
        if not out.parent.exists():
            raise FlycasError(f"--out {out}: directory {out.parent} does not exist")
    for name, v, lo, hi in (("fps", fps, 1, 120), ("dpi", dpi, 20, 600)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
            raise FlycasError(f"{name} = {v!r}: expected an integer in [{lo}, {hi}]")
    for name, v in (("elev", elev), ("azim", azim)):
        if not np.isfinite(v):
            raise FlycasError(f"{name} = {v!r}: expected a finite angle in deg")
    traj = trajectory(source, beats, frames_per_beat)
    if traj.kind != "longitudinal":  # a simulation: resample at frames_per_beat per beat
        T = traj.params.period
        n = int(round((traj.t[-1] - traj.t[0]) / T * frames_per_beat))
        times = traj.t[0] + T * np.arange(n + 1) / frames_per_beat
        times = times[times <= traj.t[-1] + 1e-12]
        X = np.column_stack([np.interp(times, traj.t, traj.X[:, j]) for j in range(13)])
        traj = Trajectory(times, X, traj.params, traj.options, traj.kind)
    geo = [wing_outlines(traj, i) for i in range(len(traj.t))]
    fig = plt.figure(figsize=size, dpi=dpi)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    ax.set_proj_type("ortho")
    ax.view_init(elev=elev, azim=azim)
    pts = np.concatenate([np.concatenate([g["right"]["outline"], g["left"]["outline"],
                                          g["body"].reshape(3, -1).T]) for g in geo])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(hi - lo) / 2 * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("X (mm)")
    ax.set_ylabel("Y (mm)")
    ax.set_zlabel("Z (mm)")
    ax.tick_params(labelsize=6)
    R = np.array([g["r"] for g in geo])
    if path:
        ax.plot(R[:, 0], R[:, 1], R[:, 2], "-", color="0.75", lw=0.8, zorder=1)
    trail = ax.plot([], [], [], "-", color="0.35", lw=1.0, zorder=2)[0]
    wing_patches, leads, tips = {}, {}, {}
    for side in ("right", "left"):
        poly = Poly3DCollection([geo[0][side]["outline"]], facecolor=(0.65, 0.8, 0.95, 0.55),
                                edgecolor=(0.3, 0.4, 0.55), lw=0.6, zorder=4)
        ax.add_collection3d(poly)
        wing_patches[side] = poly
        leads[side] = ax.plot([], [], [], "-", color=(0.1, 0.15, 0.3), lw=1.4, zorder=5)[0]
        tips[side] = ax.plot([], [], [], "o", ms=4, color=TIP_COLOURS[side], mec=TIP_COLOURS[side], zorder=7,
                             gid=f"tip-{side}")[0]
    body = {"art": None}
    label = title or ("periodic orbit" if traj.kind == "longitudinal" else "3-D trajectory")
    heading = ax.set_title("", fontsize=8)

    def draw(i):
        g = geo[i]
        if body["art"] is not None:
            body["art"].remove()
        B = g["body"]
        body["art"] = ax.plot_surface(B[0], B[1], B[2], color=(0.78, 0.66, 0.45), linewidth=0, antialiased=False,
                                      shade=True, zorder=3)
        for side in ("right", "left"):
            wing_patches[side].set_verts([g[side]["outline"]])
            ld = g[side]["leading"]
            leads[side].set_data_3d(ld[:, 0], ld[:, 1], ld[:, 2])
            tp = g[side]["tip"]
            tips[side].set_data_3d([tp[0]], [tp[1]], [tp[2]])
        trail.set_data_3d(R[: i + 1, 0], R[: i + 1, 1], R[: i + 1, 2])
        T = traj.params.period
        heading.set_text(f"{label}: t = {traj.t[i]:.3f} ms ({(traj.t[i] - traj.t[0]) / T:.2f} beats)")
        return [trail, heading, body["art"], *wing_patches.values(), *leads.values(), *tips.values()]

    draw(0)
    anim = manim.FuncAnimation(fig, draw, frames=len(traj.t), interval=1000 / fps, blit=False)
    result = FlightAnimation(fig, ax, anim, traj, draw)
    if out is not None:
        writer = _writer(out, fps)
        anim.save(str(out), writer=writer, dpi=dpi)
        result.path = out
    return result
