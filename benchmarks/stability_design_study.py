"""Issue 30: design for stability -- the fastest ascent against its stability margin, open and closed loop.

    python benchmarks/stability_design_study.py            # docs/data/stability_design_study.json and
                                                           # docs/figures/stability_design_pareto.png (~1 h loaded)
    python benchmarks/stability_design_study.py --resume   # continue: every NLP is checkpointed in the JSON file
    python benchmarks/stability_design_study.py --quick    # radius steps of 0.06 instead of 0.02

Every number is an NLP of :func:`flycas.optimize.optimize_design` (IPOPT, exact gradients; the stability constraint
max|mu| <= rho by the smooth Schur-Cohn conditions of :mod:`flycas.periodic.stability_constraints`), on the default
shooting mesh (20 x 8), and every optimum is re-evaluated independently: its orbit's multipliers by periodic Schur
(open loop) or :func:`flycas.control.controlled_orbit` (closed loop), and the CVODES periodicity check.

Studies (at 80 deg stroke amplitude unless said):

1. ``front_wing``: max mean v_z over (h, wing-pitch amplitude, wing-pitch phase) s.t. max|mu| <= rho, rho from the
   unconstrained optimum's spectral radius down in steps of 0.02 (and 1), traced by continuation in rho (each NLP
   from the previous optimum) until no design within the bounds reaches rho; then the smallest radius reachable
   (the 'min_radius' NLP from the front's last point).
   Bounds: h in [-2, 8] mm (the paper's), amplitude [30, 70] deg, phase [70, 110] deg -- below 70 deg of phase the
   wing's geometric angle of attack exceeds 90 deg in mid-stroke (it moves trailing edge first, outside the force
   coefficients' data: :func:`flycas.plausibility.check_plausibility`).
2. ``front_surface``: the same with an attached isotropic surface added, its linear-drag length K in [0, 1000] mm and
   height z_s in [-2, 10] mm as two more design variables.
3. ``closed_loop``: the fastest ascent with closed-loop max|mu| <= 0.95 at latency 1 and 2 beats, the hinge height and
   the PD gains (K_theta, K_omega) chosen together; if no design reaches 0.95, the smallest radius reachable
   ('min_radius' over the same variables).  Against the shipped controller (0.67, 8.8) at h*.
4. ``hover``: the least unstable hover -- min max|mu| over h in [-2, 8] mm with the stroke amplitude free and
   mean v_z = 0, from the best point of a scan of hovers over h (41 points, the independent view) -- and ``single_changes``: from the fastest ascent at h*, the fastest stable ascent (rho = 1) when
   one design parameter alone may change, for each of h, the wing-pitch amplitude and phase, the stroke mean angle,
   the wing mass and an attached surface's K at z_s = 5 mm; the cost in speed of each (where no value of the
   parameter is stable: the smallest radius it reaches, from the best point of a 21-point scan).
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
MAX_ITER = 150  # IPOPT iterations per NLP (every NLP of the study shares the builds of its structure)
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


def nlp(ck, key, *args, **kw):
    """One NLP of optimize_design (checkpointed under ``key``), recorded with its independent checks."""
    d = ck.get(key)
    if d is None:
        t = time.perf_counter()
        r = optimize_design(*args, max_iter=MAX_ITER, **kw)
        d = record(r, kw.get("radius"), {"wall_s": time.perf_counter() - t,
                                         "controller": None if r.controller is None else r.controller.to_dict()})
        ck.put(key, d)
    return d


def scan(ck, key, params, name, values, model=None, hover=False):
    """Orbits (or hovers: stroke amplitude trimmed for mean v_z = 0) along one parameter, by continuation; their
    spectral radii by periodic Schur -- the independent view of what the NLPs should find."""
    from flycas.orbit import Condition

    d = ck.get(key)
    if d is not None:
        return d
    rows, prev = [], None
    for v in values:
        prob = PeriodicProblem(params=params.with_values(**{name: float(v)}), model=model or ModelOptions(),
                               free=("stroke_amplitude_deg",) if hover else (),
                               conditions=(Condition("mean_vz", 0.0),) if hover else ())
        o = solve_orbit(prob, solver="newton", guess=prev)
        if not o.success:
            o = solve_orbit(prob)
        rows.append({"value": float(v), "success": bool(o.success), "max_abs_multiplier": float(o.max_abs_multiplier),
                     "mean_vz": float(o.mean_vz), "stroke_amplitude_deg": float(o.params.get("stroke_amplitude_deg")),
                     "multipliers": [[float(m.real), float(m.imag)] for m in o.multipliers],
                     "params": o.params.to_dict()})
        prev = o if o.success else prev
    ck.put(key, rows)
    return rows


def front(ck, name, params, design, bounds, step, model=None, alternatives=()):
    """A Pareto front by continuation in rho: from the unconstrained optimum's spectral radius down in steps of
    ``step`` (rho = 1 included), each NLP warm-started from the previous optimum, until an NLP fails (no design
    within the bounds has max|mu| <= rho, or IPOPT stops); then the smallest radius by 'min_radius' from the last
    point of the front (a short path: from far away L-BFGS crawls along the constraint).  Where the continuation jumps
    (the branch from the unconstrained optimum ends), the NLP is restarted from ``alternatives`` ((label, FlyParams)
    of designs known to reach the radius) and the fastest result continues the front: a front of several branches."""
    kw = {"model": model} if model is not None else {}
    top = nlp(ck, f"{name}/unconstrained", params, design, bounds, **kw)
    top = dict(top, rho=None)
    log(f"{name}: unconstrained v_z {top['mean_vz']:.6f} m/s, max|mu| {top['open_loop_max_abs_multiplier']:.6f}, "
        f"{top['design']} ({top['solve_time_s']:.1f} s)")
    r0 = top["open_loop_max_abs_multiplier"]
    radii = [round(r0 - step * k, 6) for k in range(1, int((r0 - 0.5) / step) + 1)]
    if r0 > 1.0:
        radii = sorted(set(radii) | {1.0}, reverse=True)
    def continuous(prev, d, drop):
        """No jump: a step of rho costs about as much speed as the last one did.  IPOPT leaves the branch for a far,
        slower local optimum where the branch ends (on the wing front near rho = 1.01: v_z 0.478 -> -1.66 m/s)."""
        return d["success"] and prev["mean_vz"] - d["mean_vz"] <= 0.02 + 3.0 * max(drop, 0.0)

    points, prev, drop, branch = [], top, 0.0, "from the unconstrained optimum"
    for rho in radii:
        d = dict(nlp(ck, f"{name}/rho/{rho:.6f}", params_of(prev), design, bounds, radius=rho, **kw), branch=branch)
        if not continuous(prev, d, drop):
            # the branch ends: restart from designs known to be stable (another branch of the front)
            log(f"  {name} rho {rho:.6f}: the branch ends ({d['message'][:50]}; v_z {prev['mean_vz']:.4f} -> "
                f"{d['mean_vz']:.4f}); restarting from {len(alternatives)} other start(s)")
            cands = [d] + [dict(nlp(ck, f"{name}/rho/{rho:.6f}/start{i}", a, design, bounds, radius=rho, **kw),
                                branch=f"restart from {label}") for i, (label, a) in enumerate(alternatives)]
            good = [c for c in cands if c["success"]]
            if not good:
                d = cands[-1]
                log(f"  {name} rho {rho:.6f}: no start reaches it; halving the step from {prev['rho']}")
                # the front's steep end: smaller steps of rho from its last point (three halvings)
                last = prev
                for k in range(1, 4):
                    r2 = round(last["rho"] - (last["rho"] - rho) / 2 ** k, 6) if last["rho"] else None
                    if r2 is None or r2 >= last["rho"]:
                        break
                    e = dict(nlp(ck, f"{name}/rho/{r2:.6f}", params_of(last), design, bounds, radius=r2, **kw),
                             branch=branch)
                    log(f"  {name} rho {r2:.6f}: {e['success']} v_z {e['mean_vz']:.6f}, max|mu| "
                        f"{e['spectral_radius']:.10f}, {e['iterations']} it, {e['solve_time_s']:.1f} s")
                    if e["success"] and e["spectral_radius"] <= r2 + 1e-8:
                        points.append(e)
                        last = e
                prev = last
                break
            d = max(good, key=lambda c: c["mean_vz"])
            branch = d["branch"]
            drop = 0.0
        else:
            drop = prev["mean_vz"] - d["mean_vz"]
        log(f"  {name} rho {rho:.6f}: {d['success']} v_z {d['mean_vz']:.6f}, max|mu| {d['spectral_radius']:.10f}, "
            f"active {d['active']}, {d['iterations']} it, {d['solve_time_s']:.1f} s; {d['design']} ({d['branch']})")
        points.append(d)
        prev = d
    low = nlp(ck, f"{name}/min_radius", params_of(prev), design, bounds, objective="min_radius", **kw)
    log(f"{name}: smallest radius {low['spectral_radius']:.8f} ({low['message'][:50]}) at {low['design']}, "
        f"v_z {low['mean_vz']:.6f} ({low['solve_time_s']:.1f} s)")
    return {"unconstrained": top, "min_radius": low, "radii": radii[:len(points) + 1], "points": points,
            "failed": None if len(points) == len(radii) else d}


def stable_starts(ck, *keys):
    """(label, FlyParams) of the stable optima computed so far (alternative starts for the fronts)."""
    out = []
    for k in keys:
        d = ck.get(k)
        if d and d.get("success") and d.get("spectral_radius", 2.0) <= 1.0 + 1e-8:
            out.append((k, params_of(d)))
    return out


def closed_loop(ck, params_hstar, vz_star):
    """The co-design at latency 1 and 2: rho = 0.95 over (h, K_theta, K_omega) from the shipped controller at h*;
    the heave multiplier along h (open loop; pitch feedback hardly moves it) and the smallest closed-loop radius from
    the h where it is lowest."""
    out = {}
    heave = scan(ck, "closed_loop/heave_scan", params_hstar, "hinge_height_mm", np.linspace(-2.0, 8.0, 41))
    out["heave_scan"] = heave
    design = ("hinge_height_mm",) + GAINS
    bounds = {"hinge_height_mm": (-2.0, 8.0), **GAIN_BOUNDS}
    for L in (1, 2):
        ctl = SHIPPED.with_values(controller_latency_beats=float(L))
        base = solve_orbit(PeriodicProblem(params=params_hstar))
        shipped = controlled_orbit(base, ctl)
        out[f"shipped_L{L}"] = {"max_abs_multiplier": float(shipped.max_abs_multiplier),
                                "multipliers": [[float(m.real), float(m.imag)] for m in shipped.multipliers],
                                "mean_vz": float(base.mean_vz)}
        log(f"closed loop L={L}: shipped controller at h*: max|mu| {shipped.max_abs_multiplier:.6f}")
        d = nlp(ck, f"closed_loop/L{L}/rho0.95", params_hstar, design, bounds, radius=0.95, controller=ctl)
        log(f"  L={L}, rho 0.95: {d['success']} {d['message'][:90]}; v_z {d['mean_vz']:.6f}, closed-loop max|mu| "
            f"{d['spectral_radius']:.8f}, {d['design']} ({d['iterations']} it, {d['solve_time_s']:.1f} s)")
        out[f"L{L}/rho0.95"] = d
        if not d["success"]:
            ok = [r for r in heave if r["success"]]
            # the open loop's real multiplier nearest 0.98 whose mode pitch feedback cannot reach
            best = min(ok, key=lambda r: _heave(r))
            m = nlp(ck, f"closed_loop/L{L}/min_radius", params_of(best), design, bounds, objective="min_radius",
                    controller=ctl)
            log(f"  L={L}, smallest closed-loop radius {m['spectral_radius']:.8f} at {m['design']}, v_z "
                f"{m['mean_vz']:.6f} ({m['message'][:60]}; {m['iterations']} it, {m['solve_time_s']:.1f} s)")
            out[f"L{L}/min_radius"] = m
    return out


def _heave(row) -> float:
    """The heave multiplier of an orbit: its real multiplier nearest 0.98 (module docstring of
    flycas.control.design: the mode pitch feedback hardly moves)."""
    real = [a for a, b in row["multipliers"] if b == 0.0]
    return min(real, key=lambda a: abs(a - 0.98)) if real else float("inf")


def hover_and_single(ck, params_hstar, vz_star):
    out = {}
    hov = scan(ck, "hover/scan", FlyParams().with_values(stroke_amplitude_deg=71.1), "hinge_height_mm",
               np.linspace(-2.0, 8.0, 41), hover=True)
    ok = [r for r in hov if r["success"]]
    best = min(ok, key=lambda r: r["max_abs_multiplier"])
    log(f"hover scan: smallest max|mu| {best['max_abs_multiplier']:.6f} at h {best['value']:.2f} mm "
        f"({len(ok)} of {len(hov)} hovers converged)")
    d = nlp(ck, "hover/min_radius", params_of(best), ("hinge_height_mm", "stroke_amplitude_deg"),
            {"hinge_height_mm": (-2.0, 8.0), "stroke_amplitude_deg": (50.0, 100.0)}, objective="min_radius",
            conditions={"mean_vz": 0.0})
    log(f"least unstable hover: max|mu| {d['spectral_radius']:.8f} at {d['design']}, v_z {d['mean_vz']:.2e} "
        f"({d['message'][:60]}; {d['iterations']} it, {d['solve_time_s']:.1f} s)")
    # a second start at the negative hinge heights where the 70-degree orbit has a stable window 2 um wide
    # (results page, "Continuation checks"), finer than the scan's 0.25 mm
    near = min(ok, key=lambda r: abs(r["value"] + 0.25))
    d2 = nlp(ck, "hover/min_radius/negative_h", params_of(near), ("hinge_height_mm", "stroke_amplitude_deg"),
             {"hinge_height_mm": (-2.0, 8.0), "stroke_amplitude_deg": (50.0, 100.0)}, objective="min_radius",
             conditions={"mean_vz": 0.0})
    log(f"hover from h = {near['value']:.2f} mm: max|mu| {d2['spectral_radius']:.8f} at {d2['design']} "
        f"({d2['message'][:60]}; {d2['iterations']} it, {d2['solve_time_s']:.1f} s)")
    out["hover_scan"], out["hover"], out["hover_negative_h"] = hov, d, d2
    single = {}
    for name, b in SINGLE.items():
        model = SURFACE_MODEL if name.startswith("surface") else None
        p = params_hstar.with_values(surface_height_mm=5.0) if model else params_hstar
        kw = {"model": model} if model else {}
        s = nlp(ck, f"single/{name}", p, (name,), {name: b}, radius=1.0, **kw)
        s = dict(s, cost_m_s=float(vz_star - s["mean_vz"]))
        if not s["success"]:
            sc = scan(ck, f"single/{name}/scan", p, name, np.linspace(b[0], b[1], 21), model)
            okr = [r for r in sc if r["success"]]
            bestr = min(okr, key=lambda r: r["max_abs_multiplier"])
            s["scan"] = sc
            s["min_radius"] = nlp(ck, f"single/{name}/min_radius", params_of(bestr), (name,), {name: b},
                                  objective="min_radius", **kw)
        extra = "" if s["success"] else f"; smallest radius {s['min_radius']['spectral_radius']:.6f}"
        log(f"single change {name}: {s['success']} v_z {s['mean_vz']:.6f} (cost {s['cost_m_s']:+.6f} m/s), "
            f"{s['design']}, max|mu| {s['spectral_radius']:.8f}{extra}")
        single[name] = s
    out["single_changes"] = single
    return out


def window(ck, params_hstar):
    """The stable window in h of the single-change optimum (80 deg, nominal wing pitch), resolved by a fine scan of
    orbits (independent of the NLP): where max|mu| < 1, and how wide."""
    s = ck.get("single/hinge_height_mm")
    if not s or not s["success"]:
        return None
    h = s["design"]["hinge_height_mm"]
    rows = scan(ck, "window/scan", params_hstar, "hinge_height_mm", np.linspace(h - 0.06, h + 0.02, 81))
    stable = [r["value"] for r in rows if r["success"] and r["max_abs_multiplier"] < 1.0]
    out = {"h_nlp": h, "scan": rows, "stable_from": min(stable) if stable else None,
           "stable_to": max(stable) if stable else None, "spacing_mm": 0.001}
    log(f"stable window at 80 deg: h from {out['stable_from']} to {out['stable_to']} mm (NLP optimum {h:.6f} mm)")
    return out


def checks(ck):
    """The acceptance checks' measured figures (the tests assert them; here they are printed for the results page)."""
    import math
    import sys

    d = ck.get("checks")
    if d is not None:
        return d
    sys.path.insert(0, str(ROOT))
    from flycas.orbit import Newton
    from flycas.periodic import Collocation, MultipleShooting, solve_periodic
    from flycas.periodic.multiplier_sensitivity import multiplier_sensitivities
    from flycas.periodic.stability_constraints import inside_circle
    from tests.test_continuation import circle, hopf_ode
    from tests.test_stability_constraints import _random_matrices, forced_oscillator

    out = {}
    # 1. the Hopf normal form's closed-form gradients
    mu, nu = 0.3, 1.0
    R = (nu + math.sqrt(nu * nu + 4 * mu)) / 2
    sol = solve_periodic(hopf_ode(), {"mu": mu, "nu": nu}, guess=1.02 * circle(math.sqrt(R)), period=1.05,
                         transcription=Collocation(20, 4), solver=Newton(), backend="vm")
    s = multiplier_sensitivities(sol, ["mu", "nu"])
    q = math.sqrt(nu * nu + 4 * mu)
    m2 = math.exp(mu + 3 * nu * R - 5 * R * R)
    exact = np.array([m2 * (1 + (3 * nu - 10 * R) / q), m2 * (3 * R + (3 * nu - 10 * R) * (1 + nu / q) / 2)])
    out["hopf_relative_error"] = float(np.max(np.abs(s.dmu[1 - sol.trivial_index] - exact) / np.abs(exact)))
    # 2. the fly: central differences of re-solved orbits (ascent at 75 deg, 12 x 6 mesh as in the tests)
    o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=75.0)),
                    MultipleShooting(12, 6), Newton(), check=False)
    sol = o.solution
    pars = ("hinge_height", "stroke_amplitude", "wing_mass")
    t = time.perf_counter()
    s = multiplier_sensitivities(sol, pars)
    out["fly_gradient_time_s"] = time.perf_counter() - t
    worst = 0.0
    for j, par in enumerate(pars):
        k = sol.ode.param_names.index(par)
        v = sol.param_vector[k]
        f = {}
        for m in (-2, -1, 1, 2):
            pv = sol.param_vector.copy()
            pv[k] = v + m * 2e-4 * abs(v)
            f[m] = solve_periodic(sol.ode, pv, guess=sol, transcription=sol.transcription, solver=Newton(),
                                  backend=sol.backend).multipliers
        dd = 2e-4 * abs(v)
        d1, d2 = (f[1] - f[-1]) / (2 * dd), (f[2] - f[-2]) / (4 * dd)
        fd = (4 * d1 - d2) / 3
        worst = max(worst, float(np.max(np.abs(s.dmu[:, j] - fd)) / np.max(np.abs(s.dmu[:, j]))))
    out["fly_fd_relative_error"] = worst
    # 3. equivalence on random matrices
    for n in (4, 9):
        rng = np.random.default_rng(n)
        ok = tot = 0
        closest = 1.0
        for A, rho in _random_matrices(n, 200, rng):
            sr = np.max(np.abs(np.linalg.eigvals(A)))
            if abs(sr - rho) <= 1e-9 * rho:
                continue
            tot += 1
            ok += int(bool(inside_circle(A, rho)) == bool(sr < rho))
            closest = min(closest, float(abs(sr / rho - 1)))
        out[f"equivalence_{n}"] = {"agree": ok, "of": tot, "closest_relative_gap": closest}
    # 4. the forced oscillator's analytic boundary
    from flycas.periodic.design_nlp import optimize_periodic

    rho = 0.5
    c_star = -math.log(rho) / (2 * math.pi)
    r = optimize_periodic(forced_oscillator(), {"zeta": 0.3, "omega0": 0.8}, ["zeta", "omega0"],
                          {"zeta": (0.01, 0.9), "omega0": (0.5, 2.0)}, "mean_x2", radius=rho,
                          transcription=Collocation(20, 4))
    out["oscillator"] = {"zeta_w0_minus_c_star": r.design["zeta"] * r.design["omega0"] - c_star,
                         "w0_minus_1": r.design["omega0"] - 1.0, "spectral_radius_minus_rho": r.spectral_radius - rho,
                         "iterations": r.iterations, "solve_time_s": r.solve_time_s}
    ck.put("checks", out)
    return out


def tables(data) -> str:
    """The results page's tables (markdown), from the checkpoint data."""
    out = []
    for name, title in (("front_wing", "over (h, wing-pitch amplitude, phase)"),
                        ("front_surface", "with an attached surface (K, z_s) added")):
        f = data.get(name)
        if not f:
            continue
        keys = list(f["unconstrained"]["design"])
        head = "| rho | max\\|mu\\| (periodic Schur) | active | mean v_z (m/s) | " + " | ".join(keys) + \
            " | IPOPT it | solve (s) |"
        out += [f"**Pareto front {title}** (80 deg)", "", head, "|" + "---|" * (7 + len(keys) - 1)]
        rows = [dict(f["unconstrained"], rho=None)] + f["points"] + [dict(f["min_radius"], rho="min")]
        for r in rows:
            rho = "none" if r["rho"] is None else ("min" if r["rho"] == "min" else f"{r['rho']:.6f}")
            act = "" if r["rho"] is None else ("yes" if r["active"] else "no")
            sr = r["spectral_radius"] if r["rho"] is not None else r["open_loop_max_abs_multiplier"]
            vals = " | ".join(f"{r['design'][k]:.4f}" for k in keys)
            out.append(f"| {rho} | {sr:.10f} | {act} | {r['mean_vz']:+.6f} | {vals} | {r['iterations']} | "
                       f"{r['solve_time_s']:.1f} |")
        if f.get("failed"):
            out.append(f"\nNext radius {f['failed']['rho']:.6f}: {f['failed']['message']}")
        out.append("")
    return "\n".join(out)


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
        axes[0].plot([top["open_loop_max_abs_multiplier"]] + rho, [top["mean_vz"]] + vz, "o-", color=color,
                     label=label, ms=4)
        # the smallest radius: a converged NLP is a point of the front; an unconverged one (IPOPT's iteration limit)
        # is drawn hollow and unjoined: an iterate, not an optimum
        axes[0].plot([low["spectral_radius"]], [low["mean_vz"]], "o", color=color, ms=6,
                     mfc=color if low["success"] else "none",
                     label=f"min radius ({'converged' if low['success'] else 'not converged'})")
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
    ap.add_argument("--only", default=None, help="checks, front_wing, front_surface, closed_loop, hover or window")
    args = ap.parse_args()
    ck = Checkpoint(OUT, args.resume)
    step = 0.06 if args.quick else 0.02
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
    if args.only in (None, "checks"):
        log(f"checks: {checks(ck)}")
    if args.only in (None, "hover"):
        ck.put("hover_single", hover_and_single(ck, p_hstar, hstar["mean_vz"]))
    if args.only in (None, "hover", "window"):
        ck.put("window", window(ck, p_hstar))
    if args.only in (None, "front_wing"):
        ck.put("front_wing", front(ck, "wing", p_hstar, WING, WING_BOUNDS, step,
                                   alternatives=stable_starts(ck, "single/hinge_height_mm")))
    if args.only in (None, "front_surface"):
        wing_stable = [(f"wing front rho {p['rho']:.6f}", params_of(p).with_values(surface_height_mm=5.0))
                       for p in (ck.get("front_wing") or {}).get("points", []) if p["rho"] == 1.0]
        ck.put("front_surface", front(ck, "surface", p_hstar.with_values(surface_height_mm=5.0), WING + SURFACE,
                                      {**WING_BOUNDS, **SURFACE_BOUNDS}, step, SURFACE_MODEL,
                                      alternatives=wing_stable + [(lab, p.with_values(surface_height_mm=5.0)) for
                                                                  lab, p in stable_starts(ck, "single/hinge_height_mm",
                                                                                          "single/surface_stokes_length_mm")]))
    if args.only in (None, "closed_loop"):
        ck.put("closed_loop", closed_loop(ck, p_hstar, hstar["mean_vz"]))
    figure(ck.data, FIG)
    log(tables(ck.data))
    ck.put("wall_time_s", time.perf_counter() - t0)
    log(f"done in {time.perf_counter() - t0:.0f} s; {OUT.relative_to(ROOT)}, {FIG.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
