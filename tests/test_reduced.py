"""The reduced two-mass model (section 3.2.2)."""

import json
import math
import subprocess
import sys

import numpy as np

from flycas.params import FlyParams
from flycas.reduced import ReducedModel, h_star_formula, scan_hinge

ROT = FlyParams().with_values(wing_com_chord_mm=0.0)  # s_y = 0 for the rotating-stroke limit


def test_h_star_formula_for_the_model_fly():
    assert round(h_star_formula(FlyParams()), 2) == 0.61
    # it is (m_t / 2 m_w) g / w^2 and independent of the stroke amplitude
    assert h_star_formula(FlyParams().with_values(stroke_amplitude_deg=90)) == h_star_formula(FlyParams())


def test_torque_parts_sum_to_total():
    m = ReducedModel(FlyParams().with_values(hinge_height_mm=1.7))
    f = m.forces()
    assert np.allclose(f["tau_I"] + f["tau_L"] + f["tau_D"], f["tau_y"], rtol=0, atol=1e-14)


def test_inertial_and_lift_torques_cancel_at_h_star_in_rotating_limit():
    prm = ROT.with_values(hinge_height_mm=h_star_formula(ROT))
    f = ReducedModel(prm, rotating_stroke=True).forces(np.linspace(0, 4, 997))
    scale = np.max(np.abs(f["tau_L"]))
    assert scale > 0
    assert np.max(np.abs(f["tau_I"] + f["tau_L"])) <= 1e-13 * scale
    # and they do not cancel elsewhere
    g = ReducedModel(prm.with_values(hinge_height_mm=1.0), rotating_stroke=True).forces(np.linspace(0, 4, 97))
    assert np.max(np.abs(g["tau_I"] + g["tau_L"])) > 0.1 * scale


def test_rotating_limit_without_drag_flips_phase_at_h_star():
    hs = h_star_formula(ROT)
    below = ReducedModel(ROT.with_values(hinge_height_mm=hs - 0.2), lift_to_drag=math.inf, rotating_stroke=True)
    above = ReducedModel(ROT.with_values(hinge_height_mm=hs + 0.2), lift_to_drag=math.inf, rotating_stroke=True)
    at = ReducedModel(ROT.with_values(hinge_height_mm=hs), lift_to_drag=math.inf, rotating_stroke=True)
    A_b, P_b = below.body_oscillation()
    A_a, P_a = above.body_oscillation()
    A_0, _ = at.body_oscillation()
    assert abs(P_b) <= 1e-9 and abs(abs(P_a) - 180) <= 1e-9  # exactly in phase / antiphase with sin(wt)
    assert A_0 <= 1e-12 * max(A_b, A_a)
    # theta is a pure sine: all higher harmonics vanish in this limit
    th = below.pitch_response()["theta"]
    spec = np.abs(np.fft.rfft(th))
    assert np.max(spec[2:]) <= 1e-12 * spec[1]


def test_phase_rises_through_90_near_amplitude_minimum():
    s = scan_hinge(h_mm=np.linspace(-1, 3, 41))
    assert s.h_phase_90_mm is not None
    assert abs(s.h_phase_90_mm - s.h_min_amplitude_mm) < 0.3
    i = np.searchsorted(s.h_mm, s.h_phase_90_mm)
    assert s.delta_phi_deg[i - 1] < 90 < s.delta_phi_deg[i]  # rising
    assert 0.4 < s.h_min_amplitude_mm < 0.8


def test_anti_resonance_approaches_mass_ratio_scaling_for_light_wings():
    """Over a decade of m_t/m_w (300 -> 3000) the anti-resonance h approaches h* = (m_t/2m_w) g/w^2 (figure 4d).

    Without drag the A_b minimum is the anti-resonance; it sits a fixed ~0.15 mm (from s_y) above h*, so the
    ratio to h* falls towards 1 as h* grows.  With the paper's drag (r_L/D = 1.2) the 90-degree phase crossing does
    the same.  (The A_b minimum with drag does not: for light wings the drag torque, also proportional to h,
    dominates the small inertial torque -- reported in the notes.)
    """
    no_drag, phase90 = [], []
    for mw in (0.0036, 0.0018, 0.00072, 0.00036):
        prm = FlyParams().with_values(wing_mass_mg=mw)
        hs = h_star_formula(prm)
        hh = np.linspace(0.5 * hs, 1.7 * hs, 25)
        no_drag.append(scan_hinge(prm, h_mm=hh, lift_to_drag=math.inf, n_time=2048).h_min_amplitude_mm / hs)
        phase90.append(scan_hinge(prm, h_mm=hh, n_time=2048).h_phase_90_mm / hs)
    for r in (no_drag, phase90):
        assert all(r[i + 1] < r[i] for i in range(len(r) - 1)), r
        assert 1.0 < r[-1] < 1.03, r


def test_cli_reduced_json():
    r = subprocess.run([sys.executable, "-m", "flycas", "reduced", "--json", "--n-h", "41", "--h-min", "-1",
                        "--h-max", "3"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert round(d["h_star_formula_mm"], 2) == 0.61
    assert 0.4 < d["h_min_amplitude_mm"] < 0.8 and "phase_at_min_deg" in d
