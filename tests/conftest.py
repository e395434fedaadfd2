"""Shared fixtures: models are memoised per structure, so fixtures are cheap after the first use."""

import json
import os
import pathlib

import numpy as np
import pytest

# The suite checks numbers with compiled code, as a sweep or a benchmark runs them: backend 'c' compiles first
# (flycas.backend); the tests of the default 'auto' policy set their own environment.
os.environ.setdefault("FLYCAS_BACKEND", "c")

from flycas.model import FlyModel, ModelOptions
from flycas.params import FlyParams

# A copy of shared/design/reference_rhs.json (an independent implementation of docs/MODEL.md), kept with the tests.
DATA = pathlib.Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def rigid_model():
    """The multibody model without external loads (aerodynamics off)."""
    return FlyModel.build(ModelOptions(aero=False))


@pytest.fixture(scope="session")
def model():
    """The full model with default options."""
    return FlyModel.build(ModelOptions())


@pytest.fixture(scope="session")
def params():
    return FlyParams()


@pytest.fixture(scope="session")
def reference_rhs():
    return json.loads((DATA / "reference_rhs.json").read_text())


def random_state(rng, scale_v=0.3, scale_w=0.05, planar=False):
    """A random 13-state: random position, velocity, orientation and angular velocity."""
    x = np.zeros(13)
    x[0:3] = rng.normal(size=3)
    x[3:6] = scale_v * rng.normal(size=3)
    q = rng.normal(size=4)
    x[6:10] = q / np.linalg.norm(q)
    x[10:13] = scale_w * rng.normal(size=3)
    if planar:
        th = rng.uniform(-1, 1)
        x[1] = x[4] = x[10] = x[12] = 0.0
        x[6:10] = [np.cos(th / 2), 0, np.sin(th / 2), 0]
    return x


def random_params(rng):
    """A random valid parameter set around the model fly."""
    return FlyParams().with_values(
        hinge_height_mm=rng.uniform(-2, 8),
        stroke_amplitude_deg=rng.uniform(40, 100),
        wing_pitch_amplitude_deg=rng.uniform(20, 70),
        wing_pitch_phase_deg=rng.uniform(40, 100),
        stroke_shape_K=rng.uniform(0.1, 0.95),
        wing_pitch_shape_C=rng.uniform(0.5, 4),
        deviation_amplitude_deg=rng.uniform(0, 15),
        deviation_phase_deg=rng.uniform(-180, 180),
        deviation_harmonic_N=int(rng.integers(1, 3)),
        wing_mass_mg=rng.uniform(1e-3, 2e-2),
        body_mass_mg=rng.uniform(0.5, 2.0),
        frequency_hz=rng.uniform(150, 300),
        wing_com_chord_mm=rng.uniform(-0.2, 0.4),
    )


@pytest.fixture(autouse=True)
def _close_figures():
    """Figures drawn by a test are closed after it (pyplot keeps them alive otherwise)."""
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")
