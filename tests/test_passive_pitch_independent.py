"""Acceptance (issue 29): an independent second implementation of the passive-pitch wing on a tethered body agrees
with flycas on the periodic pitch response to <= 1e-6 rad.

``tests/independent/passive_pitch.py`` was written by another engineer from docs/MODEL.md ("Wing pitch as a degree
of freedom", its section "Independent implementation") and tests/independent/fly_numpy.py alone, without flycas's
model code: a NumPy/SciPy integration of the single wing's rotational equation about its pitch axis.  Both sides
use the same span rule (flycas's ``span_rule = "midpoint"`` with 24 points, the independent ``n_span = 24``), so
the comparison tests the dynamics, not the quadrature; each side is periodic to better than 1e-8 rad.
"""

import numpy as np
import pytest

from flycas.model import ModelOptions
from flycas.params import FlyParams
from flycas.pitch_analysis import tethered_pitch_response

from .independent.passive_pitch import tethered_periodic_pitch

N_SPAN = 24
CASES = {
    "defaults": (FlyParams(), True, True),
    "stiff_damped_deviation": (FlyParams().with_values(
        wing_pitch_stiffness_uNmm_rad=8.0, wing_pitch_rest_deg=80.0, wing_pitch_damping_uNmm_ms_rad=0.3,
        deviation_amplitude_deg=10.0, deviation_phase_deg=30.0, stroke_amplitude_deg=80.0), True, True),
    "no_added_mass": (FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=4.0, wing_pitch_rest_deg=95.0),
                      True, False),
    "no_aero_damped": (FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=5.0, wing_pitch_rest_deg=100.0,
                                               wing_pitch_damping_uNmm_ms_rad=1.0), False, False),
}


@pytest.mark.parametrize("case", list(CASES))
def test_tethered_periodic_pitch_matches_the_independent_implementation(case):
    params, aero, added_mass = CASES[case]
    times = np.arange(40) * params.period / 40
    options = ModelOptions(n_span=N_SPAN, span_rule="midpoint", aero=aero, added_mass=added_mass,
                           wing_pitch="passive")
    ours = tethered_pitch_response(params, options, times_ms=times)
    assert ours.success, ours.message
    theirs = tethered_periodic_pitch(params.to_dict(), times, aero=aero, added_mass=added_mass, n_span=N_SPAN)
    assert theirs["periodicity_residual"] <= 1e-7
    assert np.allclose(theirs["t_ms"], times, rtol=0, atol=1e-12)
    assert theirs["period_ms"] == pytest.approx(params.period, rel=1e-14)
    err = np.max(np.abs(np.asarray(theirs["psi"]) - ours.psi))
    err_rate = np.max(np.abs(np.asarray(theirs["psi_dot"]) - ours.psi_dot))
    print(f"{case}: max |psi - psi_indep| = {err:.2e} rad, max |psi_dot - psi_dot_indep| = {err_rate:.2e} rad/ms; "
          f"psi in [{np.degrees(ours.psi.min()):.2f}, {np.degrees(ours.psi.max()):.2f}] deg")
    assert np.ptp(ours.psi) > 0.2  # a real response, not a wing at rest
    assert err <= 1e-6
    # the rate: 1e-6 rad at the response's harmonics (up to ~10 x 2 pi f = 16 rad/ms) is 1.6e-5 rad/ms
    assert err_rate <= 1e-5
