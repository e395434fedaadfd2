"""Issue 29: wing pitch as a degree of freedom -- the studies of docs/results.md, "Passive wing pitch".

    python benchmarks/passive_pitch_study.py           # writes docs/data/passive_pitch_study.json and
                                                       # docs/figures/passive_pitch_*.png (compiled backend)
    python benchmarks/passive_pitch_study.py --report  # the results page's tables from that file
    python benchmarks/passive_pitch_study.py --figures # the figures again from that file (two orbits re-solved)
    python benchmarks/passive_pitch_study.py --refine  # its k rows again by trims chained in k, then the figures
    python benchmarks/passive_pitch_study.py --first-harmonic  # the hinge matching the paper's first harmonic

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
BRANCH_MESH = PITCH_TRANSCRIPTION     # 64 x 8 RK4 steps: the continuation along k (every point checked)
MESH = MultipleShooting(96, 8)        # the reported orbits: at stroke amplitudes above 90 deg 64 x 8 misses the
FINE = MultipleShooting(192, 8)       # 1e-7 periodicity check; the fine mesh's difference is the error estimate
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
    P = [np.asarray(v).ravel() for v in
         model.pitch_power.map(n)(X.T, o_presc.t.reshape(1, -1), np.tile(pv.reshape(-1, 1), (1, n)))]
    series = {k: P[i].tolist() for i, k in enumerate(model.pitch_power.name_out())}
    series["t_ms"] = o_presc.t.tolist()
    return e, series


def k_branch(start, stop):
    """The passive hover continued in k from the orbit ``start`` to ``stop`` (pseudo-arclength, stroke amplitude
    trimmed; :mod:`flycas.branches`), as checked orbits."""
    spec = ContinuationSpec("wing_pitch_stiffness_uNmm_rad", stop, start.params, free=HOVER[0], conditions=HOVER[1],
                            max_steps=300, transcription=BRANCH_MESH, model=PASSIVE)
    res = run_continuation(spec)
    log(f"  continuation to k = {stop}: {res.message}")
    prob = PeriodicProblem(start.params, *HOVER, PASSIVE)
    # (the bifurcations by hand: ContinuationResult.to_dict raises if a free parameter left its range on the branch)
    bifs = [{"kind": b.kind, "k": b.solution.params["wing_pitch_stiffness"] / 1e-3,
             "stroke_amplitude_deg": math.degrees(b.solution.params["stroke_amplitude"]),
             "critical": cplx(b.critical), "multipliers": cplx(b.multipliers)}
            for b in (res.branch.bifurcations if res.branch is not None else [])]
    orbits = []
    for sol in res.branch.points:
        try:
            orbits.append(orbit_from_solution(prob, sol))
        except ValueError as err:  # a point whose trimmed amplitude left its range: not an orbit of the model
            log(f"  skipped a branch point: {err}")
    return orbits, res.message, bifs


def k_grid(branch, n):
    """Hover trims on MESH at n stiffnesses log-spaced over the branch's range, each warm-started from the nearest
    branch point (the branch's own mesh misses the periodicity check at stroke amplitudes above ~95 deg)."""
    ks = np.geomspace(branch[0].params.get("wing_pitch_stiffness_uNmm_rad"),
                      branch[-1].params.get("wing_pitch_stiffness_uNmm_rad"), n)
    kb = np.array([o.params.get("wing_pitch_stiffness_uNmm_rad") for o in branch])
    out = []
    for k in ks:
        near = branch[int(np.argmin(np.abs(np.log(kb / k))))]
        try:
            out.append(hover(near.params.with_values(wing_pitch_stiffness_uNmm_rad=float(k)), PASSIVE, MESH,
                             guess=near.s0))
        except RuntimeError as err:
            log(f"  k = {k:.4g}: {str(err)[-200:]}")
    return out


def k_row(o):
    r = pitch_response(o)
    pe = orbit_pitch_energetics(o)
    frac = pitch_fractions(o)
    pitch_mu = o.multipliers[np.argsort(frac)[-2:]]  # the two modes most on (psi, psi_dot)
    return {"k": o.params.get("wing_pitch_stiffness_uNmm_rad"), "success": bool(o.success),
            "periodicity_residual": o.periodicity_residual,
            "stroke_amplitude_deg": o.params.get("stroke_amplitude_deg"),
            "psi_amplitude_deg": r["psi_amplitude_deg"], "rotation_lead_deg": r["rotation_lead_deg"],
            "psi_first_harmonic_deg": r["psi_first_harmonic_deg"],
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
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    for a in axs.ravel():
        a.set_xticks([2, 3, 5, 10, 20, 40])
        a.xaxis.set_major_formatter(ScalarFormatter())
        a.xaxis.set_minor_formatter(NullFormatter())
        a.axvline(out["passive_53"]["k_uNmm_rad"], color="0.6", lw=0.6, ls="--")
    for a in axs[1]:
        a.set_xlabel("hinge stiffness k [uN mm/rad] (dashed: k_53)")
    fig.suptitle("Passive wing pitch: hover against the hinge stiffness (dotted: prescribed pitch)", fontsize=9)
    save(fig, figdir / "passive_pitch_stiffness.png")


def main(quick: bool = False):
    start = time.perf_counter()
    out = {"mesh": MESH.describe(), "fine_mesh": FINE.describe(), "branch_mesh": BRANCH_MESH.describe()}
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
    o6 = hover(p6, PASSIVE, BRANCH_MESH)
    down, msg_down, bifs_down = k_branch(o6, 2.0)
    up, msg_up, bifs_up = k_branch(o6, 12.0 if quick else 40.0)
    bifs = bifs_down + bifs_up
    branch = sorted(down + up, key=lambda o: o.params.get("wing_pitch_stiffness_uNmm_rad"))
    out["k_branch"] = {"message_down": msg_down, "message_up": msg_up,
                       "failed_on_branch_mesh": sum(not o.success for o in branch)}
    orbits = k_grid(branch, 8 if quick else 36)
    rows = [k_row(o) for o in orbits]
    out["k_branch"]["rows"] = rows
    amps = np.array([r["psi_amplitude_deg"] for r in rows])
    cross = np.flatnonzero((amps[:-1] - PAPER_AMPLITUDE_DEG) * (amps[1:] - PAPER_AMPLITUDE_DEG) <= 0)
    if not len(cross):
        raise RuntimeError(f"no passive hover with pitch amplitude {PAPER_AMPLITUDE_DEG} deg along k in "
                           f"[{rows[0]['k']:.3g}, {rows[-1]['k']:.3g}]: amplitudes {amps.min():.2f} .. "
                           f"{amps.max():.2f}")
    i = int(cross[0])
    bracket = (rows[i]["k"], rows[i + 1]["k"])
    o6 = hover(orbits[i].params, PASSIVE, MESH, guess=orbits[i].s0)
    out["k_branch"]["bifurcations"] = bifs
    k53, o53 = k_for_amplitude(PAPER_AMPLITUDE_DEG, bracket, o6, MESH)
    k53_fine, o53_fine = k_for_amplitude(PAPER_AMPLITUDE_DEG, bracket, o53, FINE)
    out["passive_53"] = {"k_uNmm_rad": k53, "k_fine_mesh_uNmm_rad": k53_fine, "k_error_estimate": k53_fine - k53,
                         "plausibility": list(o53.plausibility),
                         "stroke_amplitude_fine_mesh_deg": o53_fine.params.get("stroke_amplitude_deg"),
                         **summary(o53)}
    log(json.dumps({k: v for k, v in out["passive_53"].items() if not isinstance(v, (list, dict))}, indent=1))
    first_harmonic_match(out)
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


def _mu(pairs, n=None):
    return ", ".join(f"{a:.5f}{b:+.5f}i" if abs(b) > 5e-6 else f"{a:.5f}" for a, b in pairs[:n])


def report(out=None) -> str:
    """The results page's tables (Markdown) from docs/data/passive_pitch_study.json (``--report``)."""
    if out is None:
        out = json.loads((ROOT / "docs" / "data" / "passive_pitch_study.json").read_text())
    uw = 1e3
    b, bm = out["bergou"]["mean"], out["bergou"]["fine_mesh_difference"]
    ph, p53, lp = out["prescribed_hover"], out["passive_53"], out["least_power"]
    lines = ["| mean power about the pitch axes (both wings), prescribed-pitch hover | uW | fine-mesh difference |",
             "|---|---|---|"]
    for key, lab in (("mean_pitch_power_mW", "hinges, total (P_psi = Q_psi psi_dot)"),
                     ("mean_pitch_aero_power_mW", "aerodynamic (lift, drag, added mass)"),
                     ("mean_pitch_added_mass_power_mW", "of which added mass"),
                     ("mean_pitch_inertial_power_mW", "inertial (the wing's own inertia)"),
                     ("mean_pitch_gravity_power_mW", "gravity"),
                     ("mean_positive_pitch_power_mW", "positive part of P_psi (no elastic storage)"),
                     ("mean_stroke_power_mW", "stroke actuators, for comparison")):
        lines.append(f"| {lab} | {uw * b[key]:+.4f} | {uw * bm[key]:.1e} |")
    lines.append(f"| the fly's mean aerodynamic power, for comparison | {uw * out['bergou']['mean_aero_power_mW']:.4f} | |")
    lines += ["", "| hover | prescribed pitch | passive, k_53 | passive, least power |", "|---|---|---|---|"]
    rows = [
        ("hinge stiffness k [uN mm/rad]", "—", f"{p53['k_uNmm_rad']:.4f} (fine mesh {p53['k_fine_mesh_uNmm_rad']:.4f})",
         f"{lp['design']['wing_pitch_stiffness_uNmm_rad']:.4f}"),
        ("hinge natural frequency [Hz]", "—", f"{p53['pitch_natural_frequency_hz']:.1f}",
         f"{lp['pitch_natural_frequency_hz']:.1f}"),
        ("rest angle psi_0 [deg]", "—", f"{p53['wing_pitch_rest_deg']:.1f}", f"{lp['wing_pitch_rest_deg']:.1f}"),
        ("stroke amplitude to hover [deg]", f"{ph['stroke_amplitude_deg']:.4f}",
         f"{p53['stroke_amplitude_deg']:.4f} (fine {p53['stroke_amplitude_fine_mesh_deg']:.4f})",
         f"{lp['stroke_amplitude_deg']:.4f}"),
        ("pitch amplitude (half peak-to-peak) [deg]", f"{FlyParams().get('wing_pitch_amplitude_deg'):.1f} (prescribed)",
         f"{p53['wing_pitch']['psi_amplitude_deg']:.4f}", f"{lp['wing_pitch']['psi_amplitude_deg']:.4f}"),
        ("mean pitch [deg]", "90.0 (prescribed)", f"{p53['wing_pitch']['psi_mean_deg']:.4f}",
         f"{lp['wing_pitch']['psi_mean_deg']:.4f}"),
        ("delta_psi of the first harmonic [deg]", f"{FlyParams().get('wing_pitch_phase_deg'):.1f} (prescribed)",
         f"{p53['wing_pitch']['delta_psi_deg']:.3f}", f"{lp['wing_pitch']['delta_psi_deg']:.3f}"),
        ("rotation leads the stroke reversal by [deg]", f"{90 - FlyParams().get('wing_pitch_phase_deg'):.1f}",
         f"{p53['wing_pitch']['rotation_lead_deg']:.3f}", f"{lp['wing_pitch']['rotation_lead_deg']:.3f}"),
        ("longitudinal multipliers", _mu(ph["multipliers"]), _mu(p53["multipliers"]), _mu(lp["multipliers"])),
        ("max abs multiplier", f"{ph['max_abs_multiplier']:.5f}", f"{p53['max_abs_multiplier']:.5f}",
         f"{lp['max_abs_multiplier']:.5f}"),
        ("3-D: max abs multiplier (heading excluded)", f"{ph['max_abs_multiplier_3d']:.5f}",
         f"{p53['max_abs_multiplier_3d']:.5f}", "—"),
        ("mean joint power [uW] (with / without elastic storage)",
         f"{uw * ph['mean_joint_power_mW']:.4f} / {uw * ph['mean_positive_joint_power_mW']:.4f}",
         f"{uw * p53['mean_joint_power_mW']:.4f} / {uw * p53['mean_positive_joint_power_mW']:.4f}",
         f"{uw * lp['mean_joint_power_mW']:.4f} / {uw * lp['mean_positive_joint_power_mW']:.4f}"),
        ("periodicity residual (CVODES)", f"{ph['periodicity_residual']:.1e}", f"{p53['periodicity_residual']:.1e}",
         f"{lp['periodicity_residual']:.1e}"),
    ]
    lines += [f"| {' | '.join(r)} |" for r in rows]
    fh = out.get("passive_first_harmonic")
    if fh is not None:
        w = fh["wing_pitch"]
        lines += ["", f"passive hover whose pitch has the paper's first harmonic (2|Psi_1| = "
                      f"{fh['paper_first_harmonic_deg']:.4f} deg): k = {fh['k_uNmm_rad']:.4f} uN mm/rad "
                      f"({fh['pitch_natural_frequency_hz']:.1f} Hz), stroke amplitude {fh['stroke_amplitude_deg']:.4f} "
                      f"deg (fine mesh {fh['stroke_amplitude_fine_mesh_deg']:.4f}), pitch amplitude "
                      f"{w['psi_amplitude_deg']:.4f} deg, rotation leads by {w['rotation_lead_deg']:.3f} deg, max abs "
                      f"multiplier {fh['max_abs_multiplier']:.5f} (3-D, heading excluded, "
                      f"{fh['max_abs_multiplier_3d']:.5f}), mean joint power {uw * fh['mean_joint_power_mW']:.4f} uW "
                      f"/ {uw * fh['mean_positive_joint_power_mW']:.4f} uW without elastic storage"]
    lines += ["", "3-D multipliers of the passive hover at k_53: " + ", ".join(
        f"{_mu([m])} ({lab})" for m, lab in zip(p53["multipliers_3d"], p53["multipliers_3d_modes"])),
        "", "| fastest climb (design NLP over h) | stroke amplitude [deg] | h* [mm] | v_z* [m/s] | max abs mu |",
        "|---|---|---|---|---|"]
    for key, c in out["fastest_climb"].items():
        lines.append(f"| {key.replace('_', ' ')} | {c['stroke_amplitude_deg']:.4f} | {c['h_star_mm']:.4f} | "
                     f"{c['mean_vz']:+.5f} | {c['max_abs_multiplier']:.5f}"
                     + (" |" if c["success"] else f" (FAILED: {c['message'].split(';')[0]}) |"))
    lines += ["", f"rest angle trimmed with mean v_x = 0: {out['rest_angle_trim']}",
              f"drift with other rest angles: {out['rest_angle_drift']}",
              f"least-power check either side: {lp['check_either_side']}",
              f"k branch: {len(out['k_branch']['rows'])} orbits; {out['k_branch']['message_down']}; "
              f"{out['k_branch']['message_up']}; bifurcations {out['k_branch'].get('bifurcations')}",
              f"wall time {out['wall_time_s']:.0f} s"]
    return "\n".join(lines)


def paper_first_harmonic_deg() -> float:
    """2 |Psi_1| of the paper's prescribed psi(t) (eq 2.19) [deg], from 720 uniform samples (spectral)."""
    prm = FlyParams()
    model = FlyModel.build(PRESCRIBED)
    ts = np.arange(720) * prm.period / 720
    psi = np.array([float(model.wing_angles(t, prm.to_vector())[2]) for t in ts])
    return math.degrees(2 * abs(np.mean(psi * np.exp(-2j * np.pi * np.arange(720) / 720))))


def first_harmonic_match(out=None):
    """The passive hinge whose hover pitch has the paper's first harmonic 2|Psi_1| (a second reading of 'the paper's
    pitch amplitude': the peak amplitude of a waveform distorted by harmonics is not the same thing); added to
    docs/data/passive_pitch_study.json (``--first-harmonic``)."""
    path = ROOT / "docs" / "data" / "passive_pitch_study.json"
    save = out is None
    out = json.loads(path.read_text()) if out is None else out
    target = paper_first_harmonic_deg()
    rows = out["k_branch"]["rows"]
    h = np.array([r["psi_first_harmonic_deg"] for r in rows])
    i = int(np.flatnonzero((h[:-1] - target) * (h[1:] - target) <= 0)[0])
    cache = {"orbit": hover(FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=rows[i]["k"],
                                                    stroke_amplitude_deg=rows[i]["stroke_amplitude_deg"]),
                            PASSIVE, MESH)}

    def f(k):
        o = hover(cache["orbit"].params.with_values(wing_pitch_stiffness_uNmm_rad=float(k)), PASSIVE, MESH,
                  guess=cache["orbit"])
        cache["orbit"] = o
        return pitch_response(o)["psi_first_harmonic_deg"] - target

    k = brentq(f, rows[i]["k"], rows[i + 1]["k"], xtol=1e-10, rtol=1e-12)
    o = hover(cache["orbit"].params.with_values(wing_pitch_stiffness_uNmm_rad=float(k)), PASSIVE, MESH,
              guess=cache["orbit"])
    fine = hover(o.params, PASSIVE, FINE, guess=o.s0)
    out["passive_first_harmonic"] = {"paper_first_harmonic_deg": target, "k_uNmm_rad": k,
                                     "stroke_amplitude_fine_mesh_deg": fine.params.get("stroke_amplitude_deg"),
                                     "plausibility": list(o.plausibility), **summary(o)}
    if save:
        path.write_text(json.dumps(out, indent=1, default=str))
    log(json.dumps({q: v for q, v in out["passive_first_harmonic"].items() if not isinstance(v, (list, dict))},
                   indent=1))
    return out


def refine_rows():
    """Recompute the k rows of docs/data/passive_pitch_study.json by a chain of hover trims on MESH (steps of
    ~9 %, each from the previous orbit), then redraw: the cheap repair when the branch's mesh missed points."""
    path = ROOT / "docs" / "data" / "passive_pitch_study.json"
    out = json.loads(path.read_text())
    ks = np.geomspace(2.0, 40.0, 36)
    start = hover(FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=6.0, stroke_amplitude_deg=86.0), PASSIVE,
                  MESH)
    orbits = []
    for part in ([k for k in ks if k <= 6.0][::-1], [k for k in ks if k > 6.0]):
        prev = start
        chain = []
        for k in part:
            prm = prev.params.with_values(wing_pitch_stiffness_uNmm_rad=float(k))
            try:
                prev = hover(prm, PASSIVE, MESH, guess=prev)
            except RuntimeError:
                try:  # the stroke amplitude grows with k: past ~120 deg the pitch reversals need the fine mesh
                    prev = hover(prm, PASSIVE, FINE, guess=prev.s0)
                except RuntimeError as err:
                    log(f"  the chain stops at k = {k:.4g}: {str(err)[-160:]}")
                    out["k_branch"]["rows_stop"] = f"k = {k:.4g}: {str(err)[-160:]}"
                    break
            chain.append(prev)
        orbits += chain
    orbits.sort(key=lambda o: o.params.get("wing_pitch_stiffness_uNmm_rad"))
    out["k_branch"]["rows"] = [k_row(o) for o in orbits]
    out["k_branch"]["rows_from"] = "hover trims chained in k on MESH (benchmarks/passive_pitch_study.py --refine)"
    path.write_text(json.dumps(out, indent=1, default=str))
    redraw()


def redraw():
    """The figures again from docs/data/passive_pitch_study.json, re-solving only the two hover orbits they show."""
    out = json.loads((ROOT / "docs" / "data" / "passive_pitch_study.json").read_text())
    o_presc = hover(FlyParams(), PRESCRIBED, MESH)
    p53 = FlyParams().with_values(wing_pitch_stiffness_uNmm_rad=out["passive_53"]["k_uNmm_rad"],
                                  stroke_amplitude_deg=out["passive_53"]["stroke_amplitude_deg"])
    o53 = hover(p53, PASSIVE, MESH)
    figures(out, out["k_branch"]["rows"], bergou(o_presc)[1], o_presc, o53)


if __name__ == "__main__":
    if "--report" in sys.argv:
        print(report())
    elif "--figures" in sys.argv:
        redraw()
    elif "--refine" in sys.argv:
        refine_rows()
    elif "--first-harmonic" in sys.argv:
        first_harmonic_match()
    else:
        main(quick="--quick" in sys.argv)
