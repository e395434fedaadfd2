"""Issue 31: control in 3-D -- roll stability regions over latency, the largest stabilising roll latency, recovery
from large roll perturbations at the fly's latency, all modes at once, and the roll-gain x latency sweep.

    python benchmarks/control3d_study.py          # writes docs/data/control3d_study.json,
                                                  # docs/data/controlled_descent_roll_map.nc and
                                                  # docs/figures/control3d_*.png (compiled backend; ~15-30 min)
    python benchmarks/control3d_study.py --quick  # coarse grids, nothing written
    python benchmarks/control3d_study.py --only=all_modes,shipped   # recompute sections, keep the rest of the JSON

Cases: hover at h = 1 mm (stroke amplitude trimmed for zero mean climb; unstable in pitch and, weakly, laterally) and
the 55 deg descent at h = 1 mm (stable in pitch, a real lateral multiplier 1.08: it rolls over).  Roll feedback: PD
on the roll angle and roll rate (K_phi [deg/deg], K_p [deg ms/deg]) through the left/right stroke-amplitude
difference; yaw feedback through the wing-pitch (or stroke-mean) difference; pitch feedback through the stroke mean.
The symmetric and the lateral modes decouple exactly, so the roll and yaw gains act on the lateral modes only
(objective 'lateral': their spectral radius, the neutral heading aside) and the pitch gains on the symmetric ones.
"""

import json
import pathlib
import sys
import time

import numpy as np

from flycas.control import Controller, controlled_orbit, controlled_orbit_3d, roll_recovery
from flycas.control import plots
from flycas.errors import FlycasError
from flycas.control.design import (lateral_radius, largest_stabilising_latency, linear_roll_itae, optimise_gains,
                                   spectral_radius, stability_region)
from flycas.orbit import Condition, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.plots import save
from flycas.problems import load_problem
from flycas.stability3d import full_model_multipliers
from flycas.sweep import run_sweep

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROLL = ("controller_gain_roll", "controller_gain_roll_rate")
PITCH = ("controller_gain_pitch", "controller_gain_pitch_rate", "controller_gain_velocity_x")
LATENCIES = (0, 1, 2, 3)
FLY_LATENCY_MS = 5.0          # Beatus, Guckenheimer & Cohen 2015: the roll controller's latency, about 5 ms
BEATUS_MS = (30.0, 7.0)       # ... and its correction time, 30 +- 7 ms, for perturbations up to 100 deg
ROLLS_DEG = (30.0, 60.0, 100.0)
ROLL_BOX = ((0.0, 3.0), (0.0, 40.0))  # K_phi, K_p: larger gains ask for amplitude differences of many tens of deg


def log(*a):
    print(*a, flush=True)


def mu_list(mu):
    return [[float(m.real), float(m.imag)] for m in mu]


def closed_loop_summary(co) -> dict:
    return {"multipliers": mu_list(co.multipliers), "modes": list(co.modes),
            "heading_multiplier": None if co.heading_multiplier is None else mu_list([co.heading_multiplier])[0],
            "max_abs_multiplier": co.max_abs_multiplier, "max_abs_lateral": co.max_abs("lateral"),
            "max_abs_longitudinal": co.max_abs("longitudinal"), "stable": bool(co.stable),
            "controller": co.controller.to_dict()}


def fmt(mu):
    return ", ".join(f"{m.real:.5f}{m.imag:+.5f}i" if abs(m.imag) > 1e-9 else f"{m.real:.5f}" for m in mu)


def global_gains(o, c, names, bounds, objective: str, quick: bool, seed: int = 0):
    """min of ``objective`` over the gains ``names`` within ``bounds``: SciPy's differential evolution (the spectral
    radius is flat along modes the gains cannot move and has kinks, where a local method stalls), then Nelder-Mead
    from its result (:func:`flycas.control.design.optimise_gains`, which also checks the optimum on random points)."""
    from scipy.optimize import differential_evolution

    f = {"max": spectral_radius, "lateral": lateral_radius}[objective]

    def g(z):
        return f(o, c.with_values(**dict(zip(names, (float(v) for v in z)))))

    de = differential_evolution(g, bounds, seed=seed, maxiter=30 if quick else 200, popsize=10 if quick else 20,
                                tol=0.0, atol=0.0, polish=False, init="sobol")
    return optimise_gains(o, c, names, tuple(np.array([lo]) for lo, _ in bounds), objective=objective, n_starts=1,
                          check_points=0 if quick else 100, starts=[tuple(de.x)], bounds=bounds)


def best_pitch_gains(o, quick: bool):
    """min over (K_theta, K_omega, K_v) at L = 1 of the longitudinal max|mu|: the better of :func:`global_gains` and a
    scan over K_v with (K_theta, K_omega) optimised at each and all three refined from the three best (hovering, the
    minimum lies in a narrow valley of K_v that the population of differential evolution can miss)."""
    c = Controller(latency_beats=1)
    bounds = [(-1.0, 4.0), (-10.0, 60.0), (-100.0, 100.0)]
    de = global_gains(o, c, PITCH, bounds, "max", quick)
    scan = []
    for kv in np.linspace(-60.0, 60.0, 7 if quick else 25):
        r = optimise_gains(o, c.with_values(controller_gain_velocity_x=float(kv)), PITCH[:2],
                           (np.linspace(-1, 4, 6 if quick else 11), np.linspace(-10, 60, 8 if quick else 15)),
                           objective="max", check_points=0)
        scan.append((r.rho, tuple(r.gains) + (float(kv),)))
    scan.sort()
    sc = optimise_gains(o, c, PITCH, tuple(np.array([lo]) for lo, _ in bounds), objective="max", n_starts=1,
                        check_points=0 if quick else 100, starts=[z for _, z in scan[:3]], bounds=bounds)
    return de if de.rho <= sc.rho else sc


def main(quick: bool = False, only=()):
    start = time.perf_counter()

    def want(section):
        return not only or section in only

    out = {"controllers": "roll: PD on roll angle and roll rate through the stroke-amplitude difference; pitch: PD + "
                          "forward speed through the stroke mean; yaw: yaw rate (and angle) through the wing-pitch or "
                          "stroke-mean difference; sensed at the Poincare section"}
    cases = {
        "hover, h = 1 mm": solve_orbit(PeriodicProblem(free=("stroke_amplitude_deg",),
                                                       conditions=(Condition("mean_vz", 0.0),))),
        "descent, 55 deg, h = 1 mm": solve_orbit(PeriodicProblem(params=FlyParams().with_values(
            stroke_amplitude_deg=55.0))),
    }
    T = FlyParams().period
    fly_L = FLY_LATENCY_MS / T
    out["period_ms"] = T
    out["fly_latency_beats"] = fly_L
    base = Controller(roll_actuator="stroke_amplitude_difference")
    grids = (np.linspace(-1.0, 4.0, 11 if quick else 21), np.linspace(-10.0, 50.0, 13 if quick else 31))
    # 0. the open loop in 3-D, and the cost of the 3-D linearisation
    if want("open_loop"):
        out["open_loop"] = {}
        for case, o in cases.items():
            t0 = time.perf_counter()
            mu3 = full_model_multipliers(o).multipliers
            t_full = time.perf_counter() - t0
            t0 = time.perf_counter()
            co = controlled_orbit_3d(o, base.with_values(controller_latency_beats=1.25))
            t_lin = time.perf_counter() - t0
            out["open_loop"][case] = {"stroke_amplitude_deg": o.params.get("stroke_amplitude_deg"),
                                      "multipliers": mu_list(o.multipliers), "multipliers_3d": mu_list(mu3),
                                      "max_abs_3d_heading_aside": co.open_loop_max_abs_multiplier_3d,
                                      "full_model_multipliers_s": t_full, "linearisation_3d_s": t_lin}
            log(f"{case}: amplitude {o.params.get('stroke_amplitude_deg'):.4f} deg; longitudinal {fmt(o.multipliers)}; "
                f"3-D {fmt(mu3)} (max |mu| {co.open_loop_max_abs_multiplier_3d:.5f} heading aside; {t_full:.1f} s; "
                f"a 3-D beat linearisation at a fractional latency {t_lin:.1f} s)")
    # 1. best roll gains and the lateral stability region over (K_phi, K_p), L = 0..3
    if want("regions"):
        n = 15 if quick else 101
        maps, regions, best = {}, {}, {}
        for case, o in cases.items():
            maps[case], regions[case], best[case] = {}, {}, {}
            for L in LATENCIES:
                t0 = time.perf_counter()
                c = base.with_values(controller_latency_beats=L)
                r = optimise_gains(o, c, ROLL, grids, objective="lateral", n_starts=3, check_points=0 if quick else 50)
                best[case][str(L)] = r.to_dict()
                b = stability_region(o, c, ROLL[0], (-1.0, 4.0), ROLL[1], (-10.0, 50.0), n=n,
                                     seed=r.gains if r.rho < 1 else None, objective="lateral")
                rho, xs, ys = b.pop("rho"), b.pop("x_grid"), b.pop("y_grid")
                maps[case][L] = (xs, ys, rho)
                regions[case][str(L)] = b
                log(f"  {case}, L = {L}: best roll gains K = {np.round(r.gains, 4)}, lateral max|mu| {r.rho:.5f} (check "
                    f"{r.check_min:.5f}); stable region K_phi {b['x']}, K_p {b['y']} (resolution {b['dx']:.3g}, "
                    f"{b['dy']:.3g}; grid grown {b['expanded']}x, touches its edge: {b['touches_edge']}; "
                    f"{time.perf_counter() - t0:.0f} s)")
        out["best_roll_gains"] = best
        out["roll_regions"] = regions
    # 2. the largest stabilising roll latency (PD roll gains; the lateral modes)
    if want("latency"):
        limits, curves_latency = {}, {}
        scan = np.concatenate([np.arange(0.0, 4.0, 1.0 if quick else 0.5), np.arange(4.0, 20.01, 2.0 if quick else 1.0)])
        for case, o in cases.items():
            t0 = time.perf_counter()
            top = optimise_gains(o, base.with_values(controller_latency_beats=float(scan[-1])), ROLL, grids,
                                 objective="lateral", check_points=0)
            if top.rho < 1.0:  # stabilisable at the largest latency flycas accepts: nothing to bisect
                log(f"  largest stabilising roll latency, {case}: beyond {scan[-1]:g} beats (the largest latency accepted): "
                    f"lateral max|mu| {top.rho:.6f} at K = {np.round(top.gains, 4)} there")
                out.setdefault("roll_latency_beyond_scan", {})[case] = top.to_dict()
                # the curve at whole beats (one linearisation serves them all: the same actuation phase)
                samples = [[float(L), float(optimise_gains(o, base.with_values(controller_latency_beats=float(L)), ROLL,
                                                           grids, objective="lateral", check_points=0).rho)]
                           for L in range(0, int(scan[-1]) + 1, 4 if quick else 1)]
                out["roll_latency_beyond_scan"][case]["samples"] = samples
                curves_latency[case] = samples
                continue
            try:
                lim = largest_stabilising_latency(o, base, ROLL, grids, scan, tolerance=2e-2 if quick else 1e-3,
                                                  objective="lateral")
            except FlycasError as err:  # e.g. every latency of the scan up to the largest allowed (20 beats) stabilisable
                log(f"  largest stabilising roll latency, {case}: {err}")
                continue
            limits[case] = lim
            curves_latency[case] = lim.samples
            log(f"  largest stabilising roll latency, {case}: {lim.latency_beats:.4f} beats = {lim.latency_ms:.3f} ms "
                f"(min lateral max|mu| {lim.rho_below:.6f} below, {lim.rho_above:.6f} above; gains "
                f"{np.round(lim.gains_below, 4)}; {time.perf_counter() - t0:.0f} s)")
        out["largest_stabilising_roll_latency"] = {c: v.to_dict() for c, v in limits.items()}
    # 3. recovery from 30, 60, 100 deg rolls at the fly's latency (5 ms = 1.25 beats): the best gains (min lateral
    if want("recovery"):
        #    max|mu|) and the fastest (min ITAE of the linearised roll response, within ROLL_BOX); hover's pitch is
        #    controlled by its best pitch gains at that latency (a large roll excites it nonlinearly)
        rec, curves = {}, {}
        for case, o in cases.items():
            cL = base.with_values(controller_latency_beats=fly_L)
            pitch_opt = optimise_gains(o, Controller(latency_beats=fly_L), PITCH[:2],
                                       (np.linspace(-1, 4, 11), np.linspace(-10, 60, 15)), objective="max",
                                       check_points=0)
            if o.max_abs_multiplier >= 1.0:  # the longitudinal loop needs pitch feedback
                cL = cL.with_values(**dict(zip(PITCH[:2], pitch_opt.gains)))
            variants = {
                "best": optimise_gains(o, cL, ROLL, grids, objective="lateral", check_points=0).controller,
                "fastest": optimise_gains(o, cL, ROLL, (np.linspace(*ROLL_BOX[0], 7 if quick else 13),
                                                        np.linspace(*ROLL_BOX[1], 7 if quick else 13)),
                                          objective="roll_itae", n_starts=4, check_points=0, bounds=ROLL_BOX).controller,
            }
            rec[case] = {}
            for label, c in variants.items():
                co = controlled_orbit_3d(o, c)
                rec[case][label] = {"controller": c.to_dict(), "closed_loop": closed_loop_summary(co),
                                    "linear_roll_itae": linear_roll_itae(o, c), "perturbations": {}}
                for roll in ROLLS_DEG:
                    t0 = time.perf_counter()
                    rr = roll_recovery(o, c, roll_deg=roll, beats=40 if quick else 100)
                    d = rr.to_dict()
                    d["wall_time_s"] = time.perf_counter() - t0
                    rec[case][label]["perturbations"][str(roll)] = d
                    tag = f"{rr.recovery_time_ms:.0f} ms" if np.isfinite(rr.recovery_time_ms) else "not recovered"
                    sim = rr.simulation
                    curves.setdefault(f"{case}, {label} gains", {})[f"{roll:g} deg: {tag}"] = (
                        sim.t, sim.roll_deviation_deg / roll)
                    log(f"  roll recovery, {case}, {label} gains K = ({c.gain_roll:.4g}, {c.gain_roll_rate:.4g}) at L = "
                        f"{fly_L:g} (lateral max|mu| {co.max_abs('lateral'):.5f}): {roll:g} deg -> 10 % band in "
                        f"{rr.recovery_time_ms:.1f} ms (Beatus et al. {BEATUS_MS[0]:g} +- {BEATUS_MS[1]:g} ms); peak roll "
                        f"{rr.peak_roll_deg:.1f} deg, peak amplitude difference {rr.peak_commands_deg[1]:.1f} deg, "
                        f"{sim.message} ({d['wall_time_s']:.0f} s)")
        out["roll_recovery"] = rec
    # 4. all modes at once at L = 1: pitch (K_theta, K_omega, K_v) for the symmetric modes, roll + yaw for the lateral
    if want("all_modes"):
        #    ones (the two sets decouple exactly; the joint spectral radius is checked on the combined controller)
        allm = {}
        for case, o in cases.items():
            t0 = time.perf_counter()
            p = best_pitch_gains(o, quick)
            allm[case] = {"pitch": p.to_dict()}
            for yaw in ("wing_pitch_difference", "stroke_mean_difference"):
                c = Controller(latency_beats=1, roll_actuator="stroke_amplitude_difference", yaw_actuator=yaw)
                names = ROLL + ("controller_gain_yaw_rate",)
                lat = global_gains(o, c, names, [(-1.0, 4.0), (-10.0, 50.0), (-40.0, 40.0)], "lateral", quick)
                joint = lat.controller.with_values(**dict(zip(PITCH, p.gains)))
                co = controlled_orbit_3d(o, joint)
                allm[case][yaw] = {"lateral": lat.to_dict(), "joint": closed_loop_summary(co)}
                log(f"  all modes at L = 1, {case}, yaw via {yaw}: pitch K = {np.round(p.gains, 4)} (longitudinal "
                    f"{p.rho:.5f}), roll/yaw K = {np.round(lat.gains, 4)} (lateral {lat.rho:.5f}) -> every mode but the "
                    f"heading: max|mu| {co.max_abs_multiplier:.5f}, {'stable' if co.stable else 'UNSTABLE'} "
                    f"({time.perf_counter() - t0:.0f} s)")
        out["all_modes_L1"] = allm
    # 5. the shipped 3-D controllers, and a longitudinal controller in 3-D (what pitch feedback leaves open)
    if want("shipped"):
        shipped = {}
        for name in ("controlled_descent_3d", "controlled_hover_3d", "controlled_hover"):
            prob = load_problem(name)
            o = solve_orbit(prob.periodic_problem(), prob.transcription)
            co = controlled_orbit_3d(o, prob.controller)
            shipped[name] = closed_loop_summary(co)
            shipped[name]["open_loop_max_abs_3d"] = co.open_loop_max_abs_multiplier_3d
            log(f"  {name}: closed loop in 3-D {fmt(m for m, lab in zip(co.multipliers, co.modes) if lab != 'zero')}; "
                f"heading {co.heading_multiplier}; max|mu| {co.max_abs_multiplier:.5f} -> "
                f"{'stable' if co.stable else 'unstable'} (open loop {co.open_loop_max_abs_multiplier_3d:.5f})")
        out["shipped"] = shipped
    # 6. the shipped roll-gain x latency sweep
    if want("sweep"):
        t0 = time.perf_counter()
        prob = load_problem("controlled_descent_roll_map")
        nc = ROOT / "docs" / "data" / "controlled_descent_roll_map.nc"
        res = run_sweep(prob.sweep_spec(), out=None if quick else nc, progress=False, resume=not quick)
        out["sweep_controlled_descent_roll_map"] = {"points": int(res.data["success"].size), "failed": res.n_failed,
                                                    "crossings": res.crossings, "wall_time_s": time.perf_counter() - t0}
        log(f"  sweep controlled_descent_roll_map: {res.data['success'].size} points, {res.n_failed} failed, crossings "
            + "; ".join(f"L={c['outer']:g}: K_phi={c['value']:.4f}" for c in res.crossings)
            + f" ({time.perf_counter() - t0:.0f} s)")
    out["wall_time_s"] = time.perf_counter() - start
    if not quick:
        path = ROOT / "docs" / "data" / "control3d_study.json"
        if only and path.is_file():  # recompute some sections: the others are kept from the last full run
            old = json.loads(path.read_text())
            old.update(out)
            old.setdefault("recomputed_sections", {}).update({k: out["wall_time_s"] for k in only})
            out = old
        path.write_text(json.dumps(out, indent=1, default=float))
        figs = ROOT / "docs" / "figures"
        if want("regions"):
            save(plots.stability_regions_figure(maps, x_label="$K_\\phi$ (deg/deg)", y_label="$K_p$ (deg ms/deg)"),
                 figs / "control3d_roll_regions.png")
        if want("latency"):
            save(plots.latency_figure(curves_latency,
                                      ylabel="min over roll gains of lateral max $|\\mu|$"),
                 figs / "control3d_latency.png")
        if want("recovery"):
            save(plots.recovery_figure(curves, band_deg=0.1, reference_ms=BEATUS_MS, xlim=(0.0, 400.0),
                                       ylim=(-1.2, 1.2), ylabel="$(\\phi_b - \\phi_b^*)$ / initial roll",
                                       reference_label="Beatus et al. 2015"), figs / "control3d_roll_recovery.png")
    log(f"done in {out['wall_time_s']:.0f} s")
    return out


SECTIONS = ("open_loop", "regions", "latency", "recovery", "all_modes", "shipped", "sweep")

if __name__ == "__main__":
    chosen = tuple(a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--only="))
    chosen = tuple(x for c in chosen for x in c.split(","))
    bad = [c for c in chosen if c not in SECTIONS]
    if bad:
        sys.exit(f"--only: unknown section {bad[0]!r} (sections: {', '.join(SECTIONS)})")
    main(quick="--quick" in sys.argv, only=chosen)
