"""Every reproduced panel of the paper, computed on demand (``flycas figure NAME``).

Panels: 2a-2c (perturbation experiments), 2d, 2e, 3a, 3b (the amplitude x hinge sweep; from a results file with
``--from``, else computed), 3d, 3e (reduced model), 4a, 4b (reduced vs full forces and torque), 4c (h* against the
stroke amplitude), 4d (h* against m_t/m_w).  ``FLYCAS_QUICK=1`` (or ``quick=True``) uses coarse grids.
"""

from __future__ import annotations

import math
import os

import numpy as np

from . import plots
from .errors import FlycasError

__all__ = ["FIGURES", "make_figure", "quick_mode"]

FIGURES = ("2a", "2b", "2c", "2d", "2e", "3a", "3b", "3d", "3e", "4a", "4b", "4c", "4d")


def quick_mode() -> bool:
    return os.environ.get("FLYCAS_QUICK", "") not in ("", "0")


def _perturbation(name: str, quick: bool):
    from .orbit import Condition, PeriodicProblem, solve_orbit
    from .params import FlyParams
    from .free_flight import perturbation_experiment

    if name == "2b":
        prob = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
        dev, label = 0.1, "hovering"
    elif name == "2a":
        prob = PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=75.0))
        dev, label = 0.1, "ascending (75°)"
    else:
        prob = PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=55.0))
        dev, label = 20.0, "descending (55°)"
    orbit = solve_orbit(prob)
    exp = perturbation_experiment(orbit, dev, beats=15 if quick else 40)
    fig, ax = plots._axes(None, (4.2, 3.0))
    sim = exp.simulation
    ax.plot(sim.t / orbit.period, np.degrees(sim.states[:, 2]), lw=0.8, label="perturbed")
    ax.plot(np.arange(len(exp.pitch_deviation_per_beat)), exp.pitch_deviation_per_beat + math.degrees(orbit.s0[2]),
            "o", ms=2.5, label="once per beat")
    ax.axhline(math.degrees(orbit.s0[2]), color="0.5", lw=0.6, ls=":", label="periodic orbit")
    ax.set_xlabel("time (wing beats)")
    ax.set_ylabel("body pitch $\\theta_b$ (deg)")
    ax.set_title(f"Fig. 2({name[1]}): {label}, max|μ| = {orbit.max_abs_multiplier:.3f}")
    ax.legend(fontsize=7)
    return fig


def _sweep_dataset(from_file, quick: bool):
    from .sweep import SweepSpec, load, run_sweep

    if from_file:
        return load(from_file)
    if quick:
        spec = SweepSpec(axes=(("stroke_amplitude_deg", (60.0, 70.0, 80.0, 90.0)),
                               ("hinge_height_mm", tuple(np.linspace(-2, 8, 11)))), locate_boundary=False)
    else:
        from .problems import load_problem

        spec = load_problem("fig2d").sweep_spec()
    return run_sweep(spec, workers=1 if quick else 2, progress=False).to_dataset()


def _reduced_panel(name: str, quick: bool):
    from .params import FlyParams
    from .reduced import h_star_formula, scan_hinge

    hs = np.linspace(-1, 3, 21 if quick else 81)
    fig, ax = plots._axes(None)
    for amp in ((50.0, 90.0) if quick else (50.0, 60.0, 70.0, 80.0, 90.0)):
        s = scan_hinge(FlyParams().with_values(stroke_amplitude_deg=amp), hs, n_time=1024 if quick else 4096)
        ax.plot(hs, s.A_b_deg if name == "3d" else s.delta_phi_deg, lw=1, label=f"{amp:g}°")
    ax.axvline(h_star_formula(FlyParams()), color="0.4", ls="--", lw=0.8, label="h* (eq. 3.11)")
    ax.set_xlabel("hinge height h (mm)")
    if name == "3d":
        ax.set_ylabel("body oscillation $A_b$ (deg)")
        ax.set_title("Fig. 3(d): reduced model, amplitude")
    else:
        ax.axhline(90, color="0.5", lw=0.6, ls=":")
        ax.set_ylabel("phase $\\Delta\\Phi$ (deg)")
        ax.set_title("Fig. 3(e): reduced model, phase")
    ax.legend(fontsize=7, title="$\\phi_m$", title_fontsize=7)
    return fig


def _comparison_panel(name: str):
    from .orbit import PeriodicProblem, solve_orbit
    from .reduced import comparison_with_full_model

    orbit = solve_orbit(PeriodicProblem())
    c = comparison_with_full_model(orbit)
    t = c["t"] / orbit.period
    fig, ax = plots._axes(None)
    if name == "4a":
        for k, col in (("F_x", "tab:blue"), ("F_z", "tab:orange")):
            ax.plot(t, c["full"][k], "-", color=col, label=f"{k}, full model")
            ax.plot(t, c["reduced"][k], "--", color=col, label=f"{k}, reduced")
        ax.set_ylabel("force on the body (mN)")
        ax.set_title("Fig. 4(a): instantaneous forces, h = 1 mm")
    else:
        ax.plot(t, c["full"]["tau_y"], "-", label="full model")
        ax.plot(t, c["reduced"]["tau_y"], "--", label="reduced")
        ax.set_ylabel("pitch torque $\\tau_y$ (mN mm)")
        ax.set_title("Fig. 4(b): instantaneous torque, h = 1 mm")
    ax.set_xlabel("time (wing beats)")
    ax.legend(fontsize=7)
    return fig


def _hstar_panel(name: str, quick: bool):
    from .optimize import continue_optimum, optimize_hinge
    from .params import FlyParams
    from .reduced import h_star_formula, scan_hinge

    fig, ax = plots._axes(None)
    if name == "4c":
        amps = [60.0, 75.0, 90.0] if quick else list(np.arange(50.0, 100.1, 5.0))
        full = continue_optimum("stroke_amplitude_deg", amps)
        red = [scan_hinge(FlyParams().with_values(stroke_amplitude_deg=a), np.linspace(0, 1.5, 16),
                          n_time=1024).h_min_amplitude_mm for a in amps]
        ax.plot(amps, [r.h_star_mm for r in full], "o-", label="full model: max climb (NLP)")
        ax.plot(amps, red, "s--", label="reduced model: min $A_b$")
        ax.axhline(h_star_formula(FlyParams()), color="0.4", ls=":", label="eq. 3.11")
        ax.set_xlabel("stroke amplitude $\\phi_m$ (deg)")
        ax.set_title("Fig. 4(c): h* vs stroke amplitude")
    else:
        mws = [0.0072, 0.0036, 0.0018] if quick else [0.0144, 0.0072, 0.0036, 0.0018, 0.00072, 0.00036]
        ratios, form, red, full = [], [], [], []
        for mw in mws:
            p = FlyParams().with_values(wing_mass_mg=mw)
            hs = h_star_formula(p)
            ratios.append(p.total_mass / mw)
            form.append(hs)
            red.append(scan_hinge(p, np.linspace(0.3 * hs, 1.7 * hs, 15), lift_to_drag=math.inf,
                                  n_time=1024).h_min_amplitude_mm)
            full.append(optimize_hinge(p).h_star_mm)
        ax.loglog(ratios, form, "k-", label="eq. 3.11, $(m_t/2m_w)(g/\\omega^2)$")
        ax.loglog(ratios, red, "s--", label="reduced model (no drag): min $A_b$")
        ax.loglog(ratios, full, "o-", label="full model: max climb (NLP)")
        from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

        for axis in (ax.xaxis, ax.yaxis):  # plain numbers (0.5, 1, 2), not 5x10^-1
            axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(ScalarFormatter())
            axis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("mass ratio $m_t/m_w$")
        ax.set_title("Fig. 4(d): h* vs mass ratio")
    ax.set_ylabel("h* (mm)")
    ax.legend(fontsize=7)
    return fig


def make_figure(name: str, from_file=None, quick: bool | None = None, curve=None):
    """Compute and draw one panel; returns the matplotlib Figure.  ``curve`` (2d only): a ``flycas continue --out``
    file of the stability boundary, drawn as a continued curve."""
    if name not in FIGURES:
        raise FlycasError(f"figure {name!r}: expected one of {', '.join(FIGURES)}")
    quick = quick_mode() if quick is None else quick
    if name in ("2a", "2b", "2c"):
        return _perturbation(name, quick)
    if name in plots.SWEEP_FIGURES:
        extra = {}
        if curve is not None:
            from .branches import load as load_continuation

            extra["curve"] = load_continuation(curve)
        return plots.SWEEP_FIGURES[name](_sweep_dataset(from_file, quick), title=plots.PAPER_TITLES[name],
                                         reference_h=1.0, **extra)
    if from_file:
        raise FlycasError(f"figure {name} is computed, not read: --from applies to 2d, 2e, 3a, 3b")
    if name in ("3d", "3e"):
        return _reduced_panel(name, quick)
    if name in ("4a", "4b"):
        return _comparison_panel(name)
    return _hstar_panel(name, quick)
