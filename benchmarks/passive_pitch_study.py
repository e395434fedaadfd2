"""Issue 29: wing pitch as a degree of freedom -- the studies of docs/results.md, "Passive wing pitch".

    python benchmarks/passive_pitch_study.py      # writes docs/data/passive_pitch_study.json and
                                                  # docs/figures/passive_pitch_*.png (compiled backend; ~10-20 min)

1. Bergou, Xu & Wang's (2007) question for the paper's fly: the mean power about the pitch axis of the
   prescribed-pitch hover, split into aerodynamic (of which added mass), inertial and gravitational parts.
2. The passive hinge (torsional spring, rest angle psi_0) that reproduces the paper's 53 deg pitch amplitude in hover:
   the stiffness k_53 (a root of amplitude(k) = 53 deg along hover trims), the rest angle that hovers without drift
   (trimmed with mean v_x = 0 as a second condition), the phase of the pitch against the stroke, the stroke
   amplitude needed to hover -- and the same along a sweep of k.
3. Stability: the multipliers (longitudinal and 3-D, labelled) of the passive hover against the prescribed hover at
   the same mean lift (both hover: mean lift = weight).
4. The hinge height of fastest climb (design NLP) with passive wings against prescribed ones.
5. The power: prescribed hover vs passive hover at k_53 vs the passive hinge of least hover power (design NLP
   'min_power_hover' over k and the stroke amplitude, checked by hover trims either side).

Every orbit is checked by the independent CVODES periodicity test (``success``); the key numbers are recomputed on a
mesh twice as fine and the difference is reported as their discretisation error.
"""

import json
import math
import pathlib
import sys
import time

import numpy as np
from scipy.optimize import brentq

from flycas.energetics import orbit_pitch_energetics
from flycas.model import FlyModel, ModelOptions
from flycas.optimize import optimize_design
from flycas.branches import ContinuationSpec, run_continuation
from flycas.orbit import (PITCH_TRANSCRIPTION, Condition, Ipopt, MultipleShooting, Newton, PeriodicProblem,
                          orbit_from_solution, solve_orbit)
from flycas.params import FlyParams
from flycas.pitch_analysis import (mode_labels, mode_labels_3d, pitch_fractions, pitch_natural_frequency_hz,
                                   pitch_response)
from flycas.stability3d import full_model_multipliers
from flycas.states import long_to_full

ROOT = pathlib.Path(__file__).resolve().parents[1]
PRESCRIBED = ModelOptions()
PASSIVE = ModelOptions(wing_pitch="passive")
MESH = PITCH_TRANSCRIPTION            # 64 x 8 RK4 steps
FINE = MultipleShooting(128, 8)
HOVER = (("stroke_amplitude_deg",), (Condition("mean_vz", 0.0),))
PAPER_AMPLITUDE_DEG = FlyParams().get("wing_pitch_amplitude_deg")


def log(*a):
    print(*a, flush=True)


def cplx(mu):
    return [[float(m.real), float(m.imag)] for m in mu]


def hover(params, model, tr=MESH, guess=None):
    """The hover trim (stroke amplitude free, mean v_z = 0): Newton from the guess, IPOPT if that fails."""
    prob = PeriodicProblem(params, *HOVER, model)
    o = solve_orbit(prob, tr, Newton(), guess=guess)
    if not o.success:
        o = solve_orbit(prob, tr, Ipopt(), guess=guess)
    if not o.success:
        raise RuntimeError(f"hover trim failed at {params.to_dict()}: {o.message}")
    return o


def summary(o, three_d=True):
    e = o.energetics
    d = {"success": bool(o.success), "periodicity_residual": o.periodicity_residual,
         "stroke_amplitude_deg": o.params.get("stroke_amplitude_deg"),
         "hinge_height_mm": o.params.get("hinge_height_mm"), "mean_vx": o.mean_vx, "mean_vz": o.mean_vz,
         "mean_pitch_deg": o.mean_pitch_deg, "A_b_deg": o.A_b_deg, "delta_phi_deg": o.delta_phi_deg,
         "multipliers": cplx(o.multipliers), "max_abs_multiplier": o.max_abs_multiplier,
         "mean_joint_power_mW": e["mean_joint_power_mW"],
         "mean_positive_joint_power_mW": e["mean_positive_joint_power_mW"],
         "mean_aero_power_mW": e["mean_aero_power_mW"], "transcription": o.transcription}
    if o.pitch_state:
        d["multiplier_modes"] = list(mode_labels(o))
        d["wing_pitch"] = pitch_response(o)
        d["wing_pitch_stiffness_uNmm_rad"] = o.params.get("wing_pitch_stiffness_uNmm_rad")
        d["wing_pitch_rest_deg"] = o.params.get("wing_pitch_rest_deg")
        d["pitch_natural_frequency_hz"] = pitch_natural_frequency_hz(o.params)
    d["pitch_energetics"] = orbit_pitch_energetics(o)
    if three_d:
        r = full_model_multipliers(o, intervals=o.transcription["intervals"], steps=o.transcription["steps"])
        d["multipliers_3d"] = cplx(r.multipliers)
        d["multipliers_3d_modes"] = list(mode_labels_3d(r))
        heading = int(np.argmin(np.abs(r.multipliers - 1.0)))
        d["max_abs_multiplier_3d"] = float(max(abs(m) for i, m in enumerate(r.multipliers) if i != heading))
    return d


def bergou(o_presc):
    """The prescribed hover's pitch-axis power, mean and over the beat (Bergou, Xu & Wang 2007)."""
    e = orbit_pitch_energetics(o_presc)
    model = FlyModel.build(o_presc.model_options)
    pv = o_presc.params.to_vector()
    X = np.array([np.asarray(long_to_full(y)).ravel() for y in o_presc.states])
    n = len(o_presc.t)
    P = np.asarray(model.pitch_power.map(n)(X.T, o_presc.t.reshape(1, -1), np.tile(pv.reshape(-1, 1), (1, n))))
    series = {k: P[i].tolist() for i, k in enumerate(model.pitch_power.name_out())}
    series["t_ms"] = o_presc.t.tolist()
    return e, series


def k_branch(start, stop):
    """The passive hover continued in k from the orbit ``start`` to ``stop`` (pseudo-arclength, stroke amplitude
    trimmed; :mod:`flycas.branches`), as checked orbits."""
    spec = ContinuationSpec("wing_pitch_stiffness_uNmm_rad", stop, start.params, free=HOVER[0], conditions=HOVER[1],
                            max_steps=300, transcription=MESH, model=PASSIVE)
    res = run_continuation(spec)
    log(f"  continuation to k = {stop}: {res.message}")
    prob = PeriodicProblem(start.params, *HOVER, PASSIVE)
    return [orbit_from_solution(prob, sol) for sol in res.branch.points], res.message


def k_row(o):
    r = pitch_response(o)
    pe = orbit_pitch_energetics(o)
    frac = pitch_fractions(o)
    pitch_mu = o.multipliers[np.argsort(frac)[-2:]]  # the two modes most on (psi, psi_dot)
    return {"k": o.params.get("wing_pitch_stiffness_uNmm_rad"), "success": bool(o.success),
            "periodicity_residual": o.periodicity_residual,
            "stroke_amplitude_deg": o.params.get("stroke_amplitude_deg"),
            "psi_amplitude_deg": r["psi_amplitude_deg"], "rotation_lead_deg": r["rotation_lead_deg"],
            "delta_psi_deg": r["delta_psi_deg"], "max_abs_multiplier": o.max_abs_multiplier,
            "max_abs_pitch_multiplier": float(max(abs(m) for m in pitch_mu)),
            "pitch_fraction_of_pitch_modes": float(min(np.sort(frac)[-2:])),
            "mean_joint_power_mW": o.energetics["mean_joint_power_mW"],
            "mean_positive_joint_power_mW": o.energetics["mean_positive_joint_power_mW"],
            "mean_pitch_aero_power_mW": pe["mean_pitch_aero_power_mW"],
            "natural_frequency_hz": pitch_natural_frequency_hz(o.params), "plausibility": list(o.plausibility)}


def k_for_amplitude(target_deg, bracket, start, tr):
    """The stiffness whose passive hover pitches with amplitude ``target_deg`` (Brent's method on hover trims)."""
    cache = {"orbit": start}

    def f(k):
        o = hover(cache["orbit"].params.with_values(wing_pitch_stiffness_uNmm_rad=float(k)), PASSIVE, tr,
                  guess=cache["orbit"])
        cache["orbit"] = o
        return pitch_response(o)["psi_amplitude_deg"] - target_deg

    k = brentq(f, *bracket, xtol=1e-10, rtol=1e-12)
    o = hover(cache["orbit"].params.with_values(wing_pitch_stiffness_uNmm_rad=float(k)), PASSIVE, tr,
              guess=cache["orbit"])
    return k, o


def climb_optimum(params, model, tr):
    r = optimize_design(params, ("hinge_height_mm",), objective="max_vz", transcription=tr, model=model)
    return {"success": r.success, "message": r.message, "h_star_mm": r.h_star_mm, "mean_vz": r.mean_vz,
            "max_abs_multiplier": r.orbit.max_abs_multiplier, "multipliers": cplx(r.orbit.multipliers),
            "stroke_amplitude_deg": params.get("stroke_amplitude_deg"), "transcription": tr.describe()
            if hasattr(tr, "describe") else str(tr)}


def figures(out, k_rows, series, o_presc, o53):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flycas.plots import save

    figdir = ROOT / "docs" / "figures"
    # 1. pitch waveforms over the beat
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    T = o_presc.params.period
    model = FlyModel.build(PRESCRIBED)
    tt = np.linspace(0, T, 401)
    ang = np.array([[float(v) for v in model.wing_angles(t, o_presc.params.to_vector())] for t in tt])
    ax.plot(tt / T, np.degrees(ang[:, 2]), "k-", label="prescribed (eq. 2.19)")
    ax.plot(o53.t / T, np.degrees(o53.states[:, 6]), "C0-",
            label=f"passive, k = {out['passive_53']['k_uNmm_rad']:.3f} uN mm/rad")
    ax2 = ax.twinx()
    ax2.plot(tt / T, np.degrees(ang[:, 0]), "0.6", ls="--", lw=0.8)
    ax2.set_ylabel("stroke angle phi [deg] (dashed)", color="0.4")
    ax.set_xlabel("t / T")
    ax.set_ylabel("wing pitch psi [deg]")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title("Hover: prescribed and passive wing pitch (53 deg amplitude)", fontsize=9)
    save(fig, figdir / "passive_pitch_waveforms.png")
    # 2. Bergou's power split over the beat
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    t = np.asarray(series["t_ms"]) / T
    for key, lab, st in (("P_pitch", "hinge (total)", "k-"), ("P_pitch_aero", "aerodynamic", "C0-"),
                         ("P_pitch_added_mass", "of which added mass", "C0:"), ("P_pitch_inertial", "inertial", "C3-")):
        ax.plot(t, 1e3 * np.asarray(series[key]), st, label=lab)
    ax.axhline(0, color="0.7", lw=0.6)
    ax.set_xlabel("t / T")
    ax.set_ylabel("pitch-axis power [uW] (both wings)")
    ax.legend(fontsize=8)
    ax.set_title("Prescribed-pitch hover: power the hinges deliver about the pitch axis", fontsize=9)
    save(fig, figdir / "passive_pitch_power.png")
    # 3. along the stiffness
    k = np.array([r["k"] for r in k_rows])
    fig, axs = plt.subplots(2, 2, figsize=(8, 5.6), sharex=True)
    axs[0, 0].semilogx(k, [r["stroke_amplitude_deg"] for r in k_rows], "o-")
    axs[0, 0].axhline(out["prescribed_hover"]["stroke_amplitude_deg"], color="k", ls=":", lw=0.8)
    axs[0, 0].set_ylabel("stroke amplitude to hover [deg]")
    axs[0, 1].semilogx(k, [r["psi_amplitude_deg"] for r in k_rows], "o-", label="amplitude")
    axs[0, 1].semilogx(k, [r["rotation_lead_deg"] for r in k_rows], "s-", label="rotation lead")
    axs[0, 1].axhline(PAPER_AMPLITUDE_DEG, color="k", ls=":", lw=0.8)
    axs[0, 1].axhline(90 - FlyParams().get("wing_pitch_phase_deg"), color="0.5", ls=":", lw=0.8)
    axs[0, 1].set_ylabel("wing pitch [deg]")
    axs[0, 1].legend(fontsize=8)
    axs[1, 0].semilogx(k, [r["max_abs_multiplier"] for r in k_rows], "o-", label="max |mu|")
    axs[1, 0].semilogx(k, [r["max_abs_pitch_multiplier"] for r in k_rows], "s-", label="wing-pitch modes")
    axs[1, 0].axhline(out["prescribed_hover"]["max_abs_multiplier"], color="k", ls=":", lw=0.8)
    axs[1, 0].axhline(1.0, color="r", lw=0.6)
    axs[1, 0].set_ylabel("|multiplier|")
    axs[1, 0].legend(fontsize=8)
    axs[1, 1].semilogx(k, [1e3 * r["mean_joint_power_mW"] for r in k_rows], "o-", label="with elastic storage")
    axs[1, 1].semilogx(k, [1e3 * r["mean_positive_joint_power_mW"] for r in k_rows], "s-", label="without")
    axs[1, 1].axhline(1e3 * out["prescribed_hover"]["mean_joint_power_mW"], color="k", ls=":", lw=0.8)
    axs[1, 1].set_ylabel("mean hover power [uW]")
    axs[1, 1].legend(fontsize=8)
    for a in axs[1]:
        a.set_xlabel("hinge stiffness k [uN mm/rad]")
    fig.suptitle("Passive wing pitch: hover against the hinge stiffness (dotted: prescribed pitch)", fontsize=9)
    save(fig, figdir / "passive_pitch_stiffness.png")


def main(quick: bool = False):
    start = time.perf_counter()
    out = {"mesh": MESH.describe() if hasattr(MESH, "describe") else str(MESH)}
    # 1. Bergou's question: the prescribed hover (and on the fine mesh, the error estimate)
    log("1. prescribed-pitch hover and its pitch-axis power")
    o_presc = hover(FlyParams(), PRESCRIBED, MESH)
    o_presc_fine = hover(FlyParams(), PRESCRIBED, FINE, guess=o_presc)
    out["prescribed_hover"] = summary(o_presc)
    e, series = bergou(o_presc)
    e_fine = orbit_pitch_energetics(o_presc_fine)
    out["bergou"] = {"mean": e, "fine_mesh_difference": {k: e_fine[k] - e[k] for k in e},
                     "mean_aero_power_mW": o_presc.energetics["mean_aero_power_mW"]}
    log(json.dumps(out["bergou"], indent=1))
    # 2. the passive hover along k, and the k of the paper's 53 deg amplitude
    log("2. passive hover along the hinge stiffness")
    p6 = FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=6.0, stroke_amplitude_deg=86.0)
    o6 = hover(p6, PASSIVE)
    down, msg_down = k_branch(o6, 1.5 if quick else 1.2)
    up, msg_up = k_branch(o6, 12.0 if quick else 40.0)
    orbits = sorted([o for o in down + up if o.success], key=lambda o: o.params.get("wing_pitch_stiffness_uNmm_rad"))
    rows = [k_row(o) for o in orbits]
    out["k_branch"] = {"rows": rows, "message_down": msg_down, "message_up": msg_up,
                       "failed_points": len(down) + len(up) - len(orbits)}
    amps = np.array([r["psi_amplitude_deg"] for r in rows])
    cross = np.flatnonzero((amps[:-1] - PAPER_AMPLITUDE_DEG) * (amps[1:] - PAPER_AMPLITUDE_DEG) <= 0)
    if not len(cross):
        raise RuntimeError(f"no passive hover with pitch amplitude {PAPER_AMPLITUDE_DEG} deg along k in "
                           f"[{rows[0]['k']:.3g}, {rows[-1]['k']:.3g}]: amplitudes {amps.min():.2f} .. "
                           f"{amps.max():.2f}")
    i = int(cross[0])
    bracket = (rows[i]["k"], rows[i + 1]["k"])
    o6 = orbits[i]
    k53, o53 = k_for_amplitude(PAPER_AMPLITUDE_DEG, bracket, o6, MESH)
    k53_fine, o53_fine = k_for_amplitude(PAPER_AMPLITUDE_DEG, bracket, o53, FINE)
    out["passive_53"] = {"k_uNmm_rad": k53, "k_fine_mesh_uNmm_rad": k53_fine, "k_error_estimate": k53_fine - k53,
                         "plausibility": list(o53.plausibility),
                         "stroke_amplitude_fine_mesh_deg": o53_fine.params.get("stroke_amplitude_deg"),
                         **summary(o53)}
    log(json.dumps({k: v for k, v in out["passive_53"].items() if not isinstance(v, (list, dict))}, indent=1))
    # the rest angle: trimmed with mean v_x = 0 as well, from 85 deg
    prob = PeriodicProblem(o53.params.with_values(wing_pitch_rest_deg=85.0), ("stroke_amplitude_deg",
                                                                              "wing_pitch_rest_deg"),
                           (Condition("mean_vz", 0.0), Condition("mean_vx", 0.0)), PASSIVE)
    o_rest = solve_orbit(prob, MESH, Ipopt(), guess=o53)
    out["rest_angle_trim"] = {"success": o_rest.success, "message": o_rest.message,
                              "wing_pitch_rest_deg": o_rest.params.get("wing_pitch_rest_deg"),
                              "stroke_amplitude_deg": o_rest.params.get("stroke_amplitude_deg"),
                              "mean_vx": o_rest.mean_vx, "mean_vz": o_rest.mean_vz}
    drift = []
    for rest in (80.0, 85.0, 95.0, 100.0):
        o = solve_orbit(PeriodicProblem(o53.params.with_values(wing_pitch_rest_deg=rest), model=PASSIVE), MESH,
                        Newton(), guess=o53)
        drift.append({"wing_pitch_rest_deg": rest, "success": o.success, "mean_vx": o.mean_vx, "mean_vz": o.mean_vz,
                      "mean_pitch_deg": o.mean_pitch_deg})
    out["rest_angle_drift"] = drift
    log(json.dumps(out["rest_angle_trim"]), json.dumps(drift))
    # 4. fastest climb's hinge height
    log("4. the hinge height of fastest climb")
    a70 = FlyParams().get("stroke_amplitude_deg")
    amp_p, amp_53 = o_presc.params.get("stroke_amplitude_deg"), o53.params.get("stroke_amplitude_deg")
    out["fastest_climb"] = {
        "prescribed_70deg": climb_optimum(FlyParams(), PRESCRIBED, MESH),
        "prescribed_at_its_hover_amplitude": climb_optimum(FlyParams().with_values(stroke_amplitude_deg=amp_p),
                                                           PRESCRIBED, MESH),
        "passive_k53_70deg": climb_optimum(o53.params.with_values(stroke_amplitude_deg=a70), PASSIVE, MESH),
        "passive_k53_at_its_hover_amplitude": climb_optimum(o53.params, PASSIVE, MESH),
        "passive_k53_at_its_hover_amplitude_fine_mesh": climb_optimum(o53.params, PASSIVE, FINE),
    }
    log(json.dumps({k: {q: v[q] for q in ("success", "h_star_mm", "mean_vz", "max_abs_multiplier")}
                    for k, v in out["fastest_climb"].items()}, indent=1))
    # 5. power: the passive hinge of least hover power
    log("5. the passive hinge of least hover power")
    r = optimize_design(o53.params, ("stroke_amplitude_deg", "wing_pitch_stiffness_uNmm_rad"),
                        {"stroke_amplitude_deg": (40.0, 150.0), "wing_pitch_stiffness_uNmm_rad": (0.5, 100.0)},
                        objective="min_power_hover", transcription=MESH, model=PASSIVE)
    kmin = r.design["wing_pitch_stiffness_uNmm_rad"]
    sides = []
    for f in (0.95, 1.05):
        o = hover(r.orbit.params.with_values(wing_pitch_stiffness_uNmm_rad=kmin * f), PASSIVE, guess=r.orbit)
        sides.append({"k": kmin * f, "mean_joint_power_mW": o.energetics["mean_joint_power_mW"],
                      "stroke_amplitude_deg": o.params.get("stroke_amplitude_deg")})
    out["least_power"] = {"success": r.success, "message": r.message, "design": r.design,
                          "mean_joint_power_mW": r.objective_value, "check_either_side": sides,
                          **{k: v for k, v in summary(r.orbit, three_d=False).items() if k != "pitch_energetics"}}
    log(json.dumps({k: v for k, v in out["least_power"].items() if not isinstance(v, (list,))}, indent=1,
                   default=str))
    amp_min = r.orbit.params.get("stroke_amplitude_deg")
    out["fastest_climb"]["passive_least_power_hinge_at_its_hover_amplitude"] = climb_optimum(r.orbit.params, PASSIVE,
                                                                                             MESH)
    out["fastest_climb"]["prescribed_at_that_amplitude"] = climb_optimum(
        FlyParams().with_values(stroke_amplitude_deg=amp_min), PRESCRIBED, MESH)
    log(json.dumps({k: {q: v[q] for q in ("success", "h_star_mm", "mean_vz", "max_abs_multiplier")}
                    for k, v in out["fastest_climb"].items()}, indent=1))
    out["wall_time_s"] = time.perf_counter() - start
    (ROOT / "docs" / "data").mkdir(parents=True, exist_ok=True)
    (ROOT / "docs" / "data" / "passive_pitch_study.json").write_text(json.dumps(out, indent=1, default=str))
    figures(out, rows, series, o_presc, o53)
    log(f"done in {out['wall_time_s']:.0f} s")
    return out


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
