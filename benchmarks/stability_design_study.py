"""Issue 30: design for stability -- the fastest ascent against its stability margin, open and closed loop.

    python benchmarks/stability_design_study.py            # docs/data/stability_design_study.json and
                                                           # docs/figures/stability_design_pareto.png (~1 h loaded)
    python benchmarks/stability_design_study.py --resume   # continue: every NLP is checkpointed in the JSON file
    python benchmarks/stability_design_study.py --quick    # three radii per front (a few minutes)

Every number is an NLP of :func:`flycas.optimize.optimize_design` (IPOPT, exact gradients; the stability constraint
max|mu| <= rho by the smooth Schur-Cohn conditions of :mod:`flycas.periodic.stability_constraints`), on the default
shooting mesh (20 x 8), and every optimum is re-evaluated independently: its orbit's multipliers by periodic Schur
(open loop) or :func:`flycas.control.controlled_orbit` (closed loop), and the CVODES periodicity check.

Studies (at 80 deg stroke amplitude unless said):

1. ``front_wing``: max mean v_z over (h, wing-pitch amplitude, wing-pitch phase) s.t. max|mu| <= rho, rho from the
   unconstrained optimum's spectral radius down to the smallest reachable (the 'min_radius' NLP), traced by
   continuation in rho from both ends (a point reached from both must agree: one front, not two local ones).
   Bounds: h in [-2, 8] mm (the paper's), amplitude [30, 70] deg, phase [70, 110] deg -- below 70 deg of phase the
   wing's geometric angle of attack exceeds 90 deg in mid-stroke (it moves trailing edge first, outside the force
   coefficients' data: :func:`flycas.plausibility.check_plausibility`).
2. ``front_surface``: the same with an attached isotropic surface added, its linear-drag length K in [0, 1000] mm and
   height z_s in [-2, 10] mm as two more design variables.
3. ``closed_loop``: the fastest ascent with closed-loop max|mu| <= 0.95 at latency 1 and 2 beats, the hinge height and
   the PD gains (K_theta, K_omega) chosen together; if no design reaches 0.95, the smallest radius reachable
   ('min_radius' over the same variables).  Against the shipped controller (0.67, 8.8) at h*.
4. ``hover``: the least unstable hover -- min max|mu| over h in [-2, 8] mm with the stroke amplitude free and
   mean v_z = 0 -- and ``single_changes``: from the fastest ascent at h*, the fastest stable ascent (rho = 1) when
   one design parameter alone may change, for each of h, the wing-pitch amplitude and phase, the stroke mean angle,
   the wing mass and an attached surface's K at z_s = 5 mm; the cost in speed of each.
"""

import argparse
import json
import pathlib
import time

import numpy as np

from flycas.body_aero import BodyAero, Surface
from flycas.control import Controller, controlled_orbit
from flycas.model import ModelOptions
from flycas.optimize import optimize_design
from flycas.orbit import solve_orbit, PeriodicProblem
from flycas.params import FlyParams

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "data" / "stability_design_study.json"
FIG = ROOT / "docs" / "figures" / "stability_design_pareto.png"

WING = ("hinge_height_mm", "wing_pitch_amplitude_deg", "wing_pitch_phase_deg")
WING_BOUNDS = {"hinge_height_mm": (-2.0, 8.0), "wing_pitch_amplitude_deg": (30.0, 70.0),
               "wing_pitch_phase_deg": (70.0, 110.0)}
SURFACE = ("surface_stokes_length_mm", "surface_height_mm")
SURFACE_BOUNDS = {"surface_stokes_length_mm": (0.0, 1000.0), "surface_height_mm": (-2.0, 10.0)}
SURFACE_MODEL = ModelOptions(body=BodyAero(surface=Surface("isotropic")))
GAINS = ("controller_gain_pitch", "controller_gain_pitch_rate")
GAIN_BOUNDS = {"controller_gain_pitch": (-2.0, 4.0), "controller_gain_pitch_rate": (-20.0, 60.0)}
SHIPPED = Controller(gain_pitch=0.67, gain_pitch_rate=8.8)  # problems/controlled_ascent.toml
SINGLE = {  # parameter: bounds for the single-change study (user units)
    "hinge_height_mm": (-2.0, 8.0),
    "wing_pitch_amplitude_deg": (30.0, 70.0),
    "wing_pitch_phase_deg": (70.0, 110.0),
    "stroke_mean_deg": (-30.0, 30.0),
    "wing_mass_mg": (0.5e-3, 20e-3),
    "surface_stokes_length_mm": (0.0, 1000.0),
}


def log(*a):
    print(*a, flush=True)


def record(r, rho=None, extra=None) -> dict:
    """A DesignResult as plain data (with its independent checks)."""
    o = r.orbit
    d = {"rho": rho, "success": bool(r.success), "message": r.message, "design": dict(r.design),
         "mean_vz": float(o.mean_vz), "mean_vx": float(o.mean_vx), "spectral_radius": float(r.spectral_radius),
         "open_loop_max_abs_multiplier": float(o.max_abs_multiplier), "active": bool(r.active),
         "radius": None if r.radius is None else float(r.radius),
         "multipliers": [[float(m.real), float(m.imag)] for m in o.multipliers],
         "periodicity_residual": float(o.periodicity_residual), "orbit_success": bool(o.success),
         "iterations": int(r.iterations), "solve_time_s": float(r.solve_time_s),
         "plausibility": list(o.plausibility), "params": o.params.to_dict()}
    if r.closed_loop_multipliers is not None:
        d["closed_loop_multipliers"] = [[float(m.real), float(m.imag)] for m in r.closed_loop_multipliers]
    d.update(extra or {})
    return d


class Checkpoint:
    """The results file, rewritten after every NLP; with --resume, finished entries are reused."""

    def __init__(self, path, resume):
        self.path = path
        self.data = json.loads(path.read_text()) if resume and path.exists() else {}

    def get(self, key):
        return self.data.get(key)

    def put(self, key, value):
        self.data[key] = value
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.data, indent=1))
        tmp.replace(self.path)


def params_of(d) -> FlyParams:
    return FlyParams.from_dict(d["params"])


def front(ck, name, params, design, bounds, n_radii, model=None):
    """A Pareto front by continuation in rho from the unconstrained optimum down and from the min-radius design up."""
    kw = {"model": model} if model is not None else {}
    top = ck.get(f"{name}/unconstrained")
    if top is None:
        t = time.perf_counter()
        r = optimize_design(params, design, bounds, **kw)
        top = record(r, extra={"wall_s": time.perf_counter() - t})
        ck.put(f"{name}/unconstrained", top)
    log(f"{name}: unconstrained v_z {top['mean_vz']:.6f} m/s, max|mu| {top['open_loop_max_abs_multiplier']:.6f}, "
        f"{top['design']} ({top['solve_time_s']:.1f} s)")
    low = ck.get(f"{name}/min_radius")
    if low is None:
        t = time.perf_counter()
        r = optimize_design(params_of(top), design, bounds, objective="min_radius", **kw)
        low = record(r, extra={"wall_s": time.perf_counter() - t})
        ck.put(f"{name}/min_radius", low)
    log(f"{name}: smallest radius {low['spectral_radius']:.8f} at {low['design']}, v_z {low['mean_vz']:.6f} "
        f"({low['message']}; {low['solve_time_s']:.1f} s)")
    r_hi, r_lo = top["open_loop_max_abs_multiplier"], low["spectral_radius"]
    radii = list(np.linspace(r_hi, r_lo, n_radii + 2)[1:-1])
    if r_lo < 1.0 < r_hi:
        radii = sorted(set(np.round(radii, 6)) | {1.0}, reverse=True)
    radii = [float(v) for v in radii]
    down, prev = {}, None
    for rho in radii:
        key = f"{name}/down/{rho:.6f}"
        d = ck.get(key)
        if d is None:
            start = params_of(top if prev is None else prev)
            guess = solve_orbit(PeriodicProblem(params=start, model=model or ModelOptions()), solver="newton",
                                check=False)
            t = time.perf_counter()
            r = optimize_design(start, design, bounds, radius=rho, guess=guess, **kw)
            d = record(r, rho, {"wall_s": time.perf_counter() - t})
            ck.put(key, d)
        log(f"  {name} down rho {rho:.6f}: v_z {d['mean_vz']:.6f}, max|mu| {d['spectral_radius']:.10f}, "
            f"active {d['active']}, {d['iterations']} it, {d['solve_time_s']:.1f} s; {d['message'][:60]}")
        down[rho] = d
        if not d["success"]:
            break
        prev = d
    up, prev = {}, low
    for rho in reversed(radii):
        if rho in down and down[rho]["success"] and prev is not low:
            break  # joined the downward branch
        key = f"{name}/up/{rho:.6f}"
        d = ck.get(key)
        if d is None:
            start = params_of(prev)
            guess = solve_orbit(PeriodicProblem(params=start, model=model or ModelOptions()), solver="newton",
                                check=False)
            t = time.perf_counter()
            r = optimize_design(start, design, bounds, radius=rho, guess=guess, **kw)
            d = record(r, rho, {"wall_s": time.perf_counter() - t})
            ck.put(key, d)
        log(f"  {name} up rho {rho:.6f}: v_z {d['mean_vz']:.6f}, max|mu| {d['spectral_radius']:.10f}, "
            f"active {d['active']}, {d['iterations']} it, {d['solve_time_s']:.1f} s")
        up[rho] = d
        if not d["success"]:
            break
        prev = d
    points = []
    for rho in radii:
        cands = [x for x in (down.get(rho), up.get(rho)) if x is not None and x["success"]]
        if cands:
            best = max(cands, key=lambda x: x["mean_vz"])
            best = dict(best, branches=len(cands),
                        branch_spread=float(max(x["mean_vz"] for x in cands) - min(x["mean_vz"] for x in cands)))
            points.append(best)
    return {"unconstrained": top, "min_radius": low, "radii": radii, "points": points}


def closed_loop(ck, params_hstar, vz_star):
    out = {}
    for L in (1, 2):
        ctl = SHIPPED.with_values(controller_latency_beats=float(L))
        base = solve_orbit(PeriodicProblem(params=params_hstar))
        shipped = controlled_orbit(base, ctl)
        out[f"shipped_L{L}"] = {"max_abs_multiplier": float(shipped.max_abs_multiplier),
                                "multipliers": [[float(m.real), float(m.imag)] for m in shipped.multipliers],
                                "mean_vz": float(base.mean_vz)}
        log(f"closed loop L={L}: shipped controller at h*: max|mu| {shipped.max_abs_multiplier:.6f}")
        design = ("hinge_height_mm",) + GAINS
        bounds = {"hinge_height_mm": (-2.0, 8.0), **GAIN_BOUNDS}
        key = f"closed_loop/L{L}/rho0.95"
        d = ck.get(key)
        if d is None:
            t = time.perf_counter()
            r = optimize_design(params_hstar, design, bounds, radius=0.95, controller=ctl, guess=base)
            d = record(r, 0.95, {"wall_s": time.perf_counter() - t,
                                 "controller": None if r.controller is None else r.controller.to_dict()})
            ck.put(key, d)
        log(f"  L={L}, rho 0.95: {d['success']} {d['message'][:90]}; v_z {d['mean_vz']:.6f}, closed-loop max|mu| "
            f"{d['spectral_radius']:.8f}, {d['design']} ({d['solve_time_s']:.1f} s)")
        out[f"L{L}/rho0.95"] = d
        key = f"closed_loop/L{L}/min_radius"
        m = ck.get(key)
        if m is None:
            t = time.perf_counter()
            r = optimize_design(params_hstar, design, bounds, objective="min_radius", controller=ctl, guess=base)
            m = record(r, None, {"wall_s": time.perf_counter() - t,
                                 "controller": None if r.controller is None else r.controller.to_dict()})
            ck.put(key, m)
        log(f"  L={L}, smallest closed-loop radius {m['spectral_radius']:.8f} at {m['design']}, v_z "
            f"{m['mean_vz']:.6f} ({m['message'][:60]}; {m['solve_time_s']:.1f} s)")
        out[f"L{L}/min_radius"] = m
    return out


def hover_and_single(ck, params_hstar, vz_star):
    out = {}
    d = ck.get("hover/min_radius")
    if d is None:
        p = FlyParams().with_values(hinge_height_mm=1.0, stroke_amplitude_deg=71.1)
        t = time.perf_counter()
        r = optimize_design(p, ("hinge_height_mm", "stroke_amplitude_deg"),
                            {"hinge_height_mm": (-2.0, 8.0), "stroke_amplitude_deg": (50.0, 100.0)},
                            objective="min_radius", conditions={"mean_vz": 0.0})
        d = record(r, None, {"wall_s": time.perf_counter() - t})
        ck.put("hover/min_radius", d)
    log(f"least unstable hover: max|mu| {d['spectral_radius']:.8f} at {d['design']}, v_z {d['mean_vz']:.2e} "
        f"({d['message'][:60]}; {d['solve_time_s']:.1f} s)")
    out["hover"] = d
    single = {}
    for name, b in SINGLE.items():
        key = f"single/{name}"
        s = ck.get(key)
        if s is None:
            model = SURFACE_MODEL if name.startswith("surface") else None
            p = params_hstar.with_values(surface_height_mm=5.0) if model else params_hstar
            kw = {"model": model} if model else {}
            t = time.perf_counter()
            r = optimize_design(p, (name,), {name: b}, radius=1.0, **kw)
            s = record(r, 1.0, {"wall_s": time.perf_counter() - t, "cost_m_s": float(vz_star - r.orbit.mean_vz)})
            if not r.success:
                r2 = optimize_design(p, (name,), {name: b}, objective="min_radius", **kw)
                s["min_radius"] = record(r2)
            ck.put(key, s)
        extra = "" if s["success"] else f"; smallest radius {s['min_radius']['spectral_radius']:.6f}"
        log(f"single change {name}: {s['success']} v_z {s['mean_vz']:.6f} (cost {vz_star - s['mean_vz']:+.6f} m/s), "
            f"{s['design']}, max|mu| {s['spectral_radius']:.8f}{extra}")
        single[name] = s
    out["single_changes"] = single
    return out


def figure(data, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.5, 3.8))
    for name, label, color in (("front_wing", "h, wing pitch", "C0"), ("front_surface", "+ surface", "C1")):
        f = data.get(name)
        if not f:
            continue
        pts = f["points"]
        rho = [p["spectral_radius"] for p in pts]
        vz = [p["mean_vz"] for p in pts]
        top, low = f["unconstrained"], f["min_radius"]
        axes[0].plot([top["open_loop_max_abs_multiplier"]] + rho + [low["spectral_radius"]],
                     [top["mean_vz"]] + vz + [low["mean_vz"]], "o-", color=color, label=label, ms=4)
        axes[1].plot(rho, [p["design"]["hinge_height_mm"] for p in pts], "o-", color=color, ms=4,
                     label=f"h ({label})")
    for ax in axes:
        ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
        ax.set_xlabel("spectral radius rho (max |mu| <= rho)")
        ax.invert_xaxis()
        ax.legend(fontsize=8)
    axes[0].set_ylabel("fastest mean climb v_z (m/s)")
    axes[1].set_ylabel("hinge height h (mm)")
    fig.suptitle("80 deg stroke amplitude: the price in climb speed of a stability margin", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default=None, help="front_wing, front_surface, closed_loop or hover")
    args = ap.parse_args()
    ck = Checkpoint(OUT, args.resume)
    n = 3 if args.quick else 10
    t0 = time.perf_counter()
    p80 = FlyParams().with_values(stroke_amplitude_deg=80.0)
    hstar = ck.get("h_star")
    if hstar is None:
        r = optimize_design(p80)
        hstar = {"h_star_mm": r.h_star_mm, "mean_vz": r.mean_vz, "max_abs_multiplier": r.orbit.max_abs_multiplier}
        ck.put("h_star", hstar)
    p_hstar = p80.with_values(hinge_height_mm=hstar["h_star_mm"])
    log(f"fastest ascent at 80 deg over h alone: h* {hstar['h_star_mm']:.6f} mm, v_z* {hstar['mean_vz']:.6f} m/s, "
        f"max|mu| {hstar['max_abs_multiplier']:.6f}")
    if args.only in (None, "front_wing"):
        ck.put("front_wing", front(ck, "wing", p80.with_values(hinge_height_mm=hstar["h_star_mm"]), WING,
                                   WING_BOUNDS, n))
    if args.only in (None, "front_surface"):
        ck.put("front_surface", front(ck, "surface", p_hstar.with_values(surface_height_mm=5.0), WING + SURFACE,
                                      {**WING_BOUNDS, **SURFACE_BOUNDS}, n, SURFACE_MODEL))
    if args.only in (None, "closed_loop"):
        ck.put("closed_loop", closed_loop(ck, p_hstar, hstar["mean_vz"]))
    if args.only in (None, "hover"):
        ck.put("hover_single", hover_and_single(ck, p_hstar, hstar["mean_vz"]))
    figure(ck.data, FIG)
    ck.put("wall_time_s", time.perf_counter() - t0)
    log(f"done in {time.perf_counter() - t0:.0f} s; {OUT.relative_to(ROOT)}, {FIG.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
