"""
The flight animated: body and wings over a wing beat
=====================================================

The hovering orbit of the first example drawn in 3-D: the body ellipsoid, both wings as their planform ellipses
(leading edge dark, tips marked red for the right wing and blue for the left) and the body's path, at 16 instants
of one wing beat.  This is ``flycas orbit hover --out hover.json`` followed by ``flycas animate hover.json --out
fly.gif`` (``--out fly.mp4`` with ``pip install 'flycas[video]'``); :func:`flycas.animation.animate` is the same in
Python and returns the matplotlib animation.
"""

import pathlib
import tempfile

from flycas import solve_orbit
from flycas.animation import animate
from flycas.problems import load_problem

prob = load_problem("hover")
orbit = solve_orbit(prob.periodic_problem(), prob.transcription, prob.solver, backend="vm")
fly = animate(orbit, beats=1, frames_per_beat=16, fps=8, elev=15, azim=-60,
              out=pathlib.Path(tempfile.mkdtemp()) / "fly.gif")
print(f"{len(fly.trajectory.t)} frames written to {fly.path.name}; the body moves "
      f"{orbit.mean_vz * orbit.period:+.2e} mm per beat (a hover)")
anim = fly.animation  # shown below, frame by frame
