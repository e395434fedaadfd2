"""Build the notebooks from the cell lists below (source of truth) and optionally execute them.

    python notebooks/build_notebooks.py            # write the .ipynb files (no outputs)
    python notebooks/build_notebooks.py --execute  # and execute them in place (full resolution unless FLYCAS_QUICK=1)
    python notebooks/build_notebooks.py --execute 03_hinge_sweep.ipynb   # only some
"""

import pathlib
import sys

import nbformat

HERE = pathlib.Path(__file__).resolve().parent

SETUP = """import os
import numpy as np
import matplotlib.pyplot as plt
QUICK = os.environ.get("FLYCAS_QUICK", "") not in ("", "0")   # coarse grids for the test suite
print("quick mode" if QUICK else "full resolution")"""

NOTEBOOKS = {
    "01_model.ipynb": [
        ("md", """# 1. The model fly: kinematics, forces over a wing beat, tethered lift

The fly of Noest & Wang (2018): a body ellipsoid and two ellipsoidal wings on ball joints, the wing angles
prescribed by eqs 2.17-2.19 (with the pitch-phase sign of `docs/MODEL.md`), quasi-steady blade-element lift and drag
with added mass. Everything is a CasADi graph; here we evaluate it."""),
        ("code", SETUP),
        ("code", """from flycas import FlyParams, FlyModel, ModelOptions, tethered_force
import casadi as ca
from flycas.kinematics import wing_angles
from flycas.params import ParamView
params = FlyParams()
t = ca.SX.sym("t")
angles = ca.Function("angles", [t], list(wing_angles(t, ParamView(ca.DM(params.to_vector())))))
ts = np.linspace(0, params.period, 400)
phi, theta, psi = (np.degrees(np.asarray(a).ravel()) for a in angles.map(len(ts))(ts.reshape(1, -1)))
fig, ax = plt.subplots(figsize=(5, 3))
ax.plot(ts / params.period, phi, label="stroke $\\\\phi$"); ax.plot(ts / params.period, psi, label="wing pitch $\\\\psi$")
ax.set_xlabel("time (wing beats)"); ax.set_ylabel("angle (deg)"); ax.legend(); plt.show()"""),
        ("md", """The wing pitch reverses 17.6° of phase *before* the stroke reverses (ψ = 90° at ωt = 72.4°, the stroke
reverses at 90°): the wing pitches in advance of stroke reversal, as the paper's text says."""),
        ("code", """res = tethered_force(params, n_time=400 if QUICK else 2000)
print("tethered fly at 70 deg: mean aerodynamic force / weight =", res.mean_force_over_weight)
for amp in (50, 60, 70, 80, 90):
    print(amp, "deg:", round(tethered_force(params.with_values(stroke_amplitude_deg=amp), n_time=400).mean_force_over_weight[2], 4))"""),
        ("md", """The base case (70°) supports 0.986 of its weight: near hover, as the paper states. The force is vertical to
round-off by the left-right and fore-aft symmetry of the stroke."""),
        ("code", """model = FlyModel.build(ModelOptions())
from flycas.model import rest_state
x_rest = rest_state()
n = 400
loads = model.body_loads.map(n)(np.tile(x_rest.reshape(-1, 1), (1, n)), ts.reshape(1, -1),
                                np.tile(params.to_vector().reshape(-1, 1), (1, n)), np.zeros((3, n)), np.zeros((3, n)))
F = np.asarray(loads[model.body_loads.name_out().index("F_aero")])
weight = params.total_mass * params.aerodynamics.gravity
fig, ax = plt.subplots(figsize=(5, 3))
ax.plot(ts / params.period, F[0] / weight, label="horizontal"); ax.plot(ts / params.period, F[2] / weight, label="vertical")
ax.set_xlabel("time (wing beats)"); ax.set_ylabel("aerodynamic force / weight"); ax.legend(); plt.show()"""),
    ],
    "02_stability.ipynb": [
        ("md", """# 2. Periodic flight and its stability (figure 2a-c), and the lateral modes

Periodic orbits are solved as boundary value problems (multiple shooting, IPOPT or Newton); the Floquet multipliers
come from the exact interval Jacobians by a periodic Schur decomposition (SLICOT)."""),
        ("code", SETUP),
        ("code", """from flycas.orbit import PeriodicProblem, Condition, solve_orbit
from flycas.stability3d import full_model_multipliers
from flycas import FlyParams, simulate
hover = solve_orbit(PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),)))
ascend = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=75)))
descend = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=55)))
for name, o in (("hover", hover), ("ascend", ascend), ("descend", descend)):
    print(f"{name:8s} amplitude {o.params.get('stroke_amplitude_deg'):6.2f} deg  v_z {o.mean_vz:+.4f} m/s  "
          f"max|mu| {o.max_abs_multiplier:.4f}  paper's alpha {max(abs(o.paper_alpha)):.4f}  stable {o.stable}")"""),
        ("md", """Paper: α = 1.06 (hover), 1.11 (ascend), 0.95 (descend), with α = exp(μ − 1) (their eq. 2.20). flycas:
1.072, 1.117, 0.982 — the same qualitative result: hovering and ascending flight are unstable, descending flight can
be stable. The leading multipliers are a complex pair: the instability is an oscillation that grows."""),
        ("code", """from flycas.figures import make_figure
for name in ("2a", "2b", "2c"):
    fig = make_figure(name, quick=QUICK)
plt.show()"""),
        ("code", """full = full_model_multipliers(hover)
print("3-D multipliers at the hover orbit (9 minimal coordinates):")
for m in full.multipliers:
    print(f"  {m.real:+.6f} {m.imag:+.6f}i   |mu| = {abs(m):.6f}")"""),
        ("md", """The four longitudinal multipliers reappear among the nine of the full 3-D model. The heading mode is neutral
(a multiplier exactly 1); the lateral modes include a weakly unstable oscillatory pair — not reported in the paper.
The descending flight that is stable in the longitudinal plane is not stable in 3-D:"""),
        ("code", """from flycas.model import long_to_full
print("descend, 3-D multipliers:", np.round(full_model_multipliers(descend).multipliers, 4))
s = descend.s0
x = np.asarray(long_to_full([0, 0, s[2], s[0], s[1], s[3]])).ravel()
x[10] += 1e-6                                   # a tiny roll-rate perturbation
sim = simulate(descend.params, beats=40, x0=x, kind="3d", samples_per_beat=1, rtol=1e-12, atol=1e-15)
lateral = np.linalg.norm(sim.states[:, [4, 10, 12]], axis=1)
print("growth per beat of the lateral deviation:", np.exp(np.polyfit(np.arange(20, 41), np.log(lateral[20:41]), 1)[0]))
fig, ax = plt.subplots(figsize=(5, 3)); ax.semilogy(lateral / lateral[0], "o-", ms=3)
ax.set_xlabel("wing beats"); ax.set_ylabel("lateral deviation (relative)"); ax.set_title("descending flight, 3-D"); plt.show()"""),
    ],
    "03_hinge_sweep.ipynb": [
        ("md", """# 3. The (stroke amplitude × hinge position) map: figures 2d-e and 3a-b

A sweep of periodic orbits along continuation chains, with the stability boundary located exactly."""),
        ("code", SETUP),
        ("code", """from flycas.sweep import SweepSpec, run_sweep
from flycas.problems import load_problem
from flycas import plots
if QUICK:
    spec = SweepSpec(axes=(("stroke_amplitude_deg", (60.0, 70.0, 80.0)), ("hinge_height_mm", tuple(np.linspace(-2, 8, 11)))))
else:
    spec = load_problem("fig2d").sweep_spec()
res = run_sweep(spec, workers=1 if QUICK else 2, progress=False)
ds = res.to_dataset()
print(f"{res.data['success'].size} points, {res.n_failed} failed, {res.wall_time_s:.1f} s")"""),
        ("code", """plots.fig2d(ds); plots.fig2e(ds); plots.fig3a(ds); plots.fig3b(ds); plt.show()"""),
        ("code", """h = ds.hinge_height_mm.values
for a in ds.stroke_amplitude_deg.values[:: (1 if QUICK else 4)]:
    row = ds.sel(stroke_amplitude_deg=a)
    print(f"{a:5.1f} deg: max v_z at h = {h[np.argmax(row.mean_vz.values)]:.2f} mm, min A_b at h = {h[np.argmin(row.A_b_deg.values)]:.2f} mm")
stable_climb = int(((ds.mean_vz >= 0) & (ds.max_abs_multiplier < 1)).sum())
print("stable points with v_z >= 0:", stable_climb)"""),
        ("md", """As in the paper: no hovering or climbing flight is stable for any hinge height in [−2, 8] mm; the climb is
fastest near h ≈ 0.75–1 mm at every amplitude (the paper: 1 mm), the body oscillation is smallest near 0.5 mm
(paper: 0.5 mm) and the phase ΔΦ jumps by about 180° there."""),
    ],
    "04_optimal_hinge.ipynb": [
        ("md", """# 4. The direct NLP for the optimal hinge position (figure 4c) and a joint design optimisation

One NLP: unknowns the periodic orbit and h; constraints the dynamics and periodicity; objective the mean climb."""),
        ("code", SETUP),
        ("code", """from flycas.optimize import optimize_hinge, optimize_design, continue_optimum
best = optimize_hinge(sensitivities=("stroke_amplitude_deg",))
print(f"h* = {best.h_star_mm:.4f} mm, v_z* = {best.mean_vz:+.4f} m/s, max|mu| = {best.orbit.max_abs_multiplier:.4f}, "
      f"{best.iterations} IPOPT iterations in {best.solve_time_s:.2f} s")
print(best.sensitivities)"""),
        ("code", """amps = [60.0, 75.0, 90.0] if QUICK else [50.0, 60.0, 70.0, 80.0, 90.0, 100.0]
curve = continue_optimum("stroke_amplitude_deg", amps)
for a, r in zip(amps, curve):
    print(f"{a:5.1f} deg: h* = {r.h_star_mm:.4f} mm, v_z* = {r.mean_vz:+.4f} m/s")
from flycas.figures import make_figure
make_figure("4c", quick=QUICK); plt.show()"""),
        ("md", """h* rises slightly with the amplitude (0.76 mm at 50°, 0.94 mm at 100°): nearly, not exactly, independent of it.
Beyond the paper, the wing-pitch amplitude and phase can be optimised together with h:"""),
        ("code", """joint = optimize_design(design=("hinge_height_mm", "wing_pitch_amplitude_deg", "wing_pitch_phase_deg"),
                        bounds={"wing_pitch_amplitude_deg": (20, 70), "wing_pitch_phase_deg": (45, 100)})
print(joint.design, f"v_z = {joint.mean_vz:+.4f} m/s ({joint.mean_vz - best.mean_vz:+.4f} m/s over h alone)", joint.message)"""),
        ("md", """## Design for stability (issue 30)

The fastest ascent is unstable. How does each multiplier move with the design? Exact gradients (left and right
eigenvectors of the monodromy and its total derivative along the orbit; per user unit):"""),
        ("code", """from flycas import orbit_multiplier_sensitivities
from flycas.orbit import solve_orbit, PeriodicProblem
from flycas.params import FlyParams
fast = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=80, hinge_height_mm=0.8479)))
s = orbit_multiplier_sensitivities(fast, ["hinge_height_mm", "wing_pitch_amplitude_deg", "wing_pitch_phase_deg"])
for j, name in enumerate(s.parameters):
    print(f"{name:26s} d max|mu| = {s.dmax_abs[j]:+.5f} per unit;  d|mu| of each:", np.round(s.dabs[:, j], 5))"""),
        ("md", """With the smooth stability constraint max|mu| <= rho in the same NLP, the fastest stable ascent over h alone at
80° (problem file `stable_ascent`), and the Pareto fronts of `benchmarks/stability_design_study.py` (committed in
`docs/data/stability_design_study.json`; results page, "Design for stability"):"""),
        ("code", """from flycas.optimize import optimize_design
if not QUICK:
    stable = optimize_design(fast.params, ("hinge_height_mm",), radius=1.0)
    print(f"h = {stable.h_star_mm:.6f} mm, v_z = {stable.mean_vz:+.6f} m/s (v_z* = {fast.mean_vz:+.6f}), "
          f"max|mu| = {stable.spectral_radius:.10f}, active: {stable.active}, {stable.iterations} iterations, "
          f"{stable.solve_time_s:.1f} s")
import json
from flycas.problems import shipped_data
data = json.loads(shipped_data("stability_design_study.json").read_text())
fig, ax = plt.subplots(figsize=(5, 3.2))
for name, label in (("front_wing", "h, wing pitch"), ("front_surface", "+ attached surface")):
    pts = data[name]["points"]
    ax.plot([p["spectral_radius"] for p in pts], [p["mean_vz"] for p in pts], "o-", ms=3, label=label)
ax.axvline(1.0, color="0.6", ls=":"); ax.invert_xaxis()
ax.set_xlabel("max |mu| <= rho"); ax.set_ylabel("fastest mean climb (m/s)"); ax.legend(); plt.show()"""),
    ],
    "05_reduced_model.ipynb": [
        ("md", """# 5. The reduced two-mass model: anti-resonance and h* (figures 3c-e, 4a, 4b, 4d)"""),
        ("code", SETUP),
        ("code", """from flycas.reduced import h_star_formula, scan_hinge
from flycas import FlyParams
print(f"h* from eq. 3.11: {h_star_formula(FlyParams()):.4f} mm")
s = scan_hinge(h_mm=np.linspace(-1, 3, 21 if QUICK else 81))
print(f"A_b minimum at h = {s.h_min_amplitude_mm:.4f} mm (phase there {s.phase_at_min_deg:.1f} deg); "
      f"Delta Phi = 90 deg at h = {s.h_phase_90_mm:.4f} mm")"""),
        ("code", """from flycas.figures import make_figure
for name in ("3d", "3e", "4a", "4b", "4d"):
    make_figure(name, quick=QUICK)
plt.show()"""),
        ("md", """The reduced model puts the A_b minimum at 0.60 mm and the 90° phase crossing at 0.74 mm, bracketing
eq. 3.11's 0.61 mm; the paper reads 0.5 mm from its simulation. For light wings the anti-resonance follows
h* ∝ m_t/m_w (figure 4d); the full model's climb optimum does not — it grows much more slowly with the mass
ratio, because drag and the body's own inertia, which the limit of eqs 3.9-3.10 drops, take over."""),
    ],
    "06_speed.ipynb": [
        ("md", """# 6. Speed: code generation and the benchmark ratios"""),
        ("code", SETUP),
        ("code", """from flycas.bench import run_benchmarks
res = run_benchmarks(repeat=1 if QUICK else 5, sweep=not QUICK, log=print)"""),
        ("code", """labels = ["NumPy", "CasADi VM", "compiled C"]
vals = [res["rhs_numpy_s"], res["rhs_vm_batched_s"], res["rhs_c_batched_s"]]
fig, ax = plt.subplots(figsize=(5, 3))
ax.bar(labels, np.array(vals) * 1e6); ax.set_yscale("log"); ax.set_ylabel("one RHS evaluation (µs)")
ax.set_title(f"C vs NumPy x{res['rhs_speedup_c_vs_numpy']:.0f}, C vs VM x{res['rhs_speedup_c_vs_vm']:.1f}")
plt.show()
print(res["targets"])"""),
    ],
    "07_continuation.ipynb": [
        ("md", """# 7. Continuation and bifurcations of periodic orbits; the stability boundary as one curve

`flycas.periodic.continuation` follows a branch of periodic orbits by pseudo-arclength (through folds), locates
folds, period doublings, Neimark–Sacker points and branch points on the way (Brent's method in the arclength, the
orbit re-solved at every trial), switches onto the period-2 branch at a period doubling, and continues any of the
first three in a second parameter as a curve (`continue_bifurcation`, on the orbit extended by its Floquet
eigenfunction). First on problems with known answers, then on the fly."""),
        ("code", SETUP),
        ("code", """import math, casadi as ca
from flycas.periodic import (PeriodicODE, solve_periodic, Collocation, Newton, continuation, continue_bifurcation,
                             switch_period_doubling)
# subcritical Hopf normal form r' = mu r + nu r^3 - r^5, theta' = 2 pi, in Cartesian coordinates
x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
g = p[0] + p[1] * (x[0]**2 + x[1]**2) - (x[0]**2 + x[1]**2)**2
hopf = PeriodicODE.autonomous(ca.Function("hopf", [x, p], [ca.vertcat(g * x[0] - 2 * math.pi * x[1],
                                                                      2 * math.pi * x[0] + g * x[1])]),
                              ["x", "y"], ["mu", "nu"])
t = 2 * np.pi * np.arange(64) / 64
r0 = math.sqrt((1 + math.sqrt(3)) / 2)
sol = solve_periodic(hopf, {"mu": 0.5, "nu": 1.0}, guess=np.c_[r0 * np.cos(t), r0 * np.sin(t)], period=1.0,
                     transcription=Collocation(20, 4), solver=Newton(), backend="vm")
br = continuation(hopf, sol, "mu", stop=-1.0, max_steps=200)
print(br.message)
for b in br.bifurcations:
    print(f"{b.kind}: mu = {b.value:.15f} (exact -1/4: error {b.value + 0.25:.1e}), r^2 = {np.sum(b.solution.x0**2):.12f}")
mu = br.values("mu"); r2 = [np.sum(q.x0**2) for q in br.points]
fig, ax = plt.subplots(figsize=(4.5, 3))
ax.plot(mu, r2, ".-", ms=3); m = np.linspace(-0.25, 0.5, 200)
ax.plot(m, (1 + np.sqrt(1 + 4 * m)) / 2, "k:", lw=0.8); ax.plot(m[m < 0], (1 - np.sqrt(1 + 4 * m[m < 0])) / 2, "k:", lw=0.8)
ax.set_xlabel("mu"); ax.set_ylabel("r^2"); ax.set_title("through the fold, down to the Hopf point"); plt.show()"""),
        ("md", """The branch comes down the stable outer cycles, turns at the fold μ = −1/4 (located to round-off: λ(s) is
extremal there, so an arclength error δ moves μ by δ² only), climbs the unstable inner cycles and ends where they
shrink onto the equilibrium (the Hopf point μ = 0). Continued in (μ, ν), the fold follows μ = −ν²/4 exactly:"""),
        ("code", """curve = continue_bifurcation(hopf, br.bifurcations[0], "nu", stop=2.0, max_steps=50)
err = max(abs(q.params["mu"] + q.params["nu"]**2 / 4) for q in curve.points)
print(curve.message, f"; max |mu + nu^2/4| = {err:.1e}")"""),
        ("md", """## The Rössler cascade: period doubling and branch switching"""),
        ("code", """from scipy.integrate import solve_ivp
x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 3)
ross = PeriodicODE.autonomous(ca.Function("rossler", [x, p], [ca.vertcat(-x[1] - x[2], x[0] + p[0] * x[1],
                                                                         p[1] + x[2] * (x[0] - p[2]))]),
                              ["x", "y", "z"], ["a", "b", "c"])
sim = solve_ivp(lambda t, y: [-y[1] - y[2], y[0] + 0.2 * y[1], 0.2 + y[2] * (y[0] - 2.5)], (0, 300), [1, 1, 0],
                rtol=1e-10, atol=1e-12, dense_output=True)
sol = solve_periodic(ross, {"a": 0.2, "b": 0.2, "c": 2.5}, guess=sim.sol(250 + np.arange(128) * 5.749 / 128).T,
                     period=5.749, transcription=Collocation(40, 4), solver=Newton(), backend="vm")
one = continuation(ross, sol, "c", stop=3.0)
pd = one.bifurcations[0]
print(f"{pd.kind} at c = {pd.value:.12f}, critical multiplier {pd.critical[0]:.12f}, period {pd.period:.9f}")
two = switch_period_doubling(ross, pd, stop=4.0 if not QUICK else 3.5, max_steps=100)
print(two.message)
for b in two.bifurcations:
    print(f"on the period-2 branch: {b.kind} at c = {b.value:.10f} (period {b.period:.6f})")
fig, ax = plt.subplots(figsize=(4.5, 3))
ax.plot(one.values("c"), one.periods, label="period 1"); ax.plot(two.values("c"), two.periods / 2, label="period 2 (T/2)")
ax.set_xlabel("c"); ax.set_ylabel("period"); ax.legend(); plt.show()"""),
        ("md", """## The fly: the stability boundary of figure 2(d) as a continued Neimark–Sacker curve

Along the hinge height at 70°, the fly's orbit changes stability where a complex pair of multipliers crosses the
unit circle (Neimark–Sacker). `problems/stability_boundary.toml` finds it and continues it over stroke amplitudes
50–100°; `docs/data/stability_boundary.nc` holds the committed result (`python benchmarks/stability_boundary.py`:
about a minute)."""),
        ("code", """import flycas
from flycas import diagrams, plots
from flycas.branches import load
from flycas.problems import shipped_data
from flycas.sweep import load as load_sweep
if QUICK:   # the row at 70 deg near the boundary only
    start = flycas.PeriodicProblem(flycas.FlyParams().with_values(stroke_amplitude_deg=70.0, hinge_height_mm=2.0))
    res = flycas.continue_orbit(start, parameter="hinge_height_mm", stop=3.0)
else:       # the problem file continue_h: from -2 mm
    res = flycas.continue_orbit("continue_h", parameter="hinge_height_mm", stop=8.0, max_steps=300)
print(res.message)
for b in res.located:
    print(f"{b['kind']:16s} h = {b['value']:.10f} mm, |critical mu| = {abs(complex(*b['critical'][0])):.12f}")
diagrams.bifurcation_diagram(res); plt.show()"""),
        ("code", """if QUICK:
    cont = load(shipped_data("stability_boundary.nc"))
else:
    cont = flycas.continue_orbit("stability_boundary", parameter="hinge_height_mm", stop=8.0,
                                 max_steps=300).to_dataset()
sweep = load_sweep(shipped_data("fig2d.nc"))
fig = plots.fig2d(sweep, curve=cont); plt.show()
h, a = cont.curve_hinge_height_mm.values, cont.curve_stroke_amplitude_deg.values
print("curve leaves h = 8 mm at about", round(float(np.interp(8.0, h, a)), 2), "deg; h at 100 deg:", round(float(h[-1]), 3), "mm")
print("max | |mu_critical| - 1 | on the curve:", float(abs(cont.curve_critical_modulus - 1).max()))"""),
        ("md", """The continued curve passes through all 15 crossings the sweep located row by row (to 2e-8 mm, the sweep's own
Brent tolerance; re-located at 1e-12 they agree to 2e-11 mm), with |μ| = 1 to 1e-11 on every point. Beyond 85°
it leaves the paper's hinge range at about 87° and steepens (h ≈ 9.5 mm at 90°, 25 mm at 100°): the sweep's grid
has no crossing there because the boundary lies above h = 8 mm, i.e. no hinge height in [−2, 8] mm gives stable
flight at those amplitudes. The argument θ of the critical pair peaks near 57° (20.7°) and falls to 4.6° at 100°.

The 70° row also has a symmetry-breaking branch point at h = −0.3467 mm (a real multiplier through +1 without a
turning point: the orbits are invariant under a half-period shift combined with the fore-aft reflection) followed
by a second Neimark–Sacker point at −0.3445 mm — a stable window 2.2 µm wide that a 0.25 mm grid cannot see."""),
    ],
    "08_control.ipynb": [
        ("md", """# 8. Controlled flight: pitch feedback with a sensing delay (issue 15)

Hovering and ascending flight of the model fly are unstable for every hinge height (notebook 2). Real flies fly by
feedback. Here a discrete controller senses the body pitch and pitch rate once per wing beat and, after a latency of
L wing beats, shifts the stroke mean angle -- smoothly within a beat. The closed loop is a periodic map of the fly's
state, the controller's memory and its delay line; its Floquet multipliers come from the exact sensitivities of the
actuated beat map (`flycas.control`). The full-resolution numbers are in `docs/data/control_study.json`
(`benchmarks/control_study.py`); here the same computations run on coarse grids in quick mode."""),
        ("code", SETUP),
        ("code", """from flycas.problems import load_problem
from flycas.orbit import solve_orbit
from flycas.control import Controller, controlled_orbit, simulate_closed_loop, recovery
from flycas.control import plots as cplots
prob = load_problem("controlled_ascent")
ascent = solve_orbit(prob.periodic_problem(), prob.transcription, prob.solver)
hover_prob = load_problem("controlled_hover")
hover = solve_orbit(hover_prob.periodic_problem(), hover_prob.transcription, hover_prob.solver)
co = controlled_orbit(ascent, prob.controller)
print("controller:", {k: v for k, v in prob.controller.to_dict().items() if v})
print("open loop:   max|mu| =", round(co.open_loop_max_abs_multiplier, 5), co.open_loop_multipliers.round(5))
print("closed loop: max|mu| =", round(co.max_abs_multiplier, 5), co.multipliers.round(5))
zero = controlled_orbit(ascent, Controller(latency_beats=2))
print("zero gains, L = 2: |closed - open| =", np.max(np.abs(zero.multipliers[:4] - ascent.multipliers)),
      "; the other", len(zero.multipliers) - 4, "multipliers are zeros:", np.max(np.abs(zero.multipliers[4:])))"""),
        ("md", """The largest closed-loop multiplier of the shipped controllers is the *heave mode*: a real multiplier whose
eigenvector is almost pure vertical speed, which pitch feedback hardly moves. The other modes decay much faster.

## Stability regions in the (pitch gain, pitch-rate gain) plane, L = 0 ... 3 beats"""),
        ("code", """from flycas.control.design import stability_region, largest_stabilising_latency, optimise_gains
NAMES = ("controller_gain_pitch", "controller_gain_pitch_rate")
n = 31 if QUICK else 121
maps = {}
for case, o in (("hover, h = 1 mm", hover), ("ascent, 80 deg, h*", ascent)):
    maps[case] = {}
    for L in (0, 1, 2, 3):
        c = Controller(latency_beats=L)
        seed = optimise_gains(o, c, NAMES, (np.linspace(-1, 4, 6), np.linspace(-10, 60, 8)), objective="max",
                              check_points=0).gains
        b = stability_region(o, c, NAMES[0], (-1, 4), NAMES[1], (-10, 60), n=n, seed=seed)
        maps[case][L] = (b["x_grid"], b["y_grid"], b["rho"])
        print(f"{case:20s} L = {L}: K_theta in {np.round(b['x'], 3) if b['x'] else None} deg/deg, "
              f"K_omega in {np.round(b['y'], 2) if b['y'] else None} deg ms/deg")
fig = cplots.stability_regions_figure(maps); plt.show()"""),
        ("md", """The region shrinks with the latency, and faster for the fastest ascent than for hover.

## The largest latency at which some gains stabilise"""),
        ("code", """grids = (np.linspace(-1, 4, 6 if QUICK else 26), np.linspace(-10, 60, 8 if QUICK else 36))
scan = np.arange(0, 8.01, 1.0 if QUICK else 0.5)
limits = {}
for case, o in (("hover, h = 1 mm", hover), ("ascent, 80 deg, h*", ascent)):
    lim = largest_stabilising_latency(o, Controller(), NAMES, grids, scan, tolerance=0.02 if QUICK else 1e-3)
    limits[case] = lim.samples
    print(f"{case}: L* = {lim.latency_beats:.3f} beats = {lim.latency_ms:.2f} ms")
fig = cplots.latency_figure(limits, period_ms=ascent.params.period); plt.show()"""),
        ("md", """## The multipliers against the nonlinear closed loop

A 0.01° pitch perturbation, simulated beat by beat with CVODES on the nonlinear model and the controller in the
loop, grows or decays at ln max|μ| per beat."""),
        ("code", """for gains in ((0.41, 19.5), (0.2, 5.0)):
    c = Controller(latency_beats=1, gain_pitch=gains[0], gain_pitch_rate=gains[1])
    closed = controlled_orbit(ascent, c)
    sim = simulate_closed_loop(ascent, c, beats=30, pitch_deg=0.01, samples_per_beat=1)
    order = int(np.sum(np.abs(closed.multipliers) > 0.05))
    print(f"K = {gains}: ln max|mu| = {np.log(closed.max_abs_multiplier):+.6f}, fitted from the simulation "
          f"{sim.fitted_rate(3, None, order):+.6f}")"""),
        ("md", """## Recovery from a 20° pitch perturbation

Whitehead et al. (J. Exp. Biol. 2015) found that fruit flies correct pitch deflections of up to 40° in 29 ± 8 ms,
starting 10 ± 2 ms after the perturbation. Here: the time until the pitch stays within 10 % of the perturbation."""),
        ("code", """curves = {}
for name, o, c in (("hover, shipped L = 1", hover, hover_prob.controller), ("ascent, shipped L = 1", ascent, prob.controller)):
    r = recovery(o, c, pitch_deg=20.0, beats=30 if QUICK else 60)
    curves.setdefault(name.split(",")[0], {})[name] = (r.simulation.t, r.simulation.pitch_deviation_deg)
    print(f"{name}: recovered in {r.recovery_time_ms:.1f} ms, actuator moving after {r.response_time_ms:.1f} ms, "
          f"peak stroke shift {r.peak_command:.2f} deg")
fig = cplots.recovery_figure(curves, band_deg=2.0); plt.show()"""),
        ("md", """## The section-4 pause

A brief pause of the wings (the lost time given back within the beat), centred at a phase of the wing beat. The
pause's phase relative to the body oscillation is χ = x_p + arg Θ₁: the body oscillation's own phase at the pause
(for a pause at the front-most reversal, χ = ΔΦ). Is the pitch change largest at χ = 90°?"""),
        ("code", """from flycas.control.pause import pause_phase_response
responses = {}
for case, o in (("hover", hover), ("ascent", ascent)):
    r = pause_phase_response(o, np.arange(0, 360, 30.0 if QUICK else 5.0))
    responses[case] = r.to_dict()
    print(f"{case}: Delta Phi = {r.delta_phi_deg:.1f} deg; largest |dtheta/du| at chi = {r.peak(0)['relative_phase_deg']:.1f} deg "
          f"({r.peak(0)['dtheta_deg_per_ms']:+.3f} deg per ms of pause)")
fig = cplots.pause_figure(responses); plt.show()"""),
        ("md", """## In 3-D: roll and yaw feedback

Pitch feedback stabilises the longitudinal modes, but the 3-D model has lateral ones: the 55° descent is stable in
pitch yet rolls over (a real lateral multiplier 1.08), and hovering is weakly unstable laterally too. Flies correct
roll with a left/right stroke-amplitude asymmetry (Beatus, Guckenheimer & Cohen 2015): a PD law on the roll angle
and roll rate through the `stroke_amplitude_difference` actuator, with the same latency and timing as the pitch
controller, closes the loop in 3-D. The neutral heading multiplier (turning the whole flight about the vertical) is
reported apart; "stable in 3-D" means every other multiplier inside the unit circle."""),
        ("code", """from flycas.control import controlled_orbit_3d, simulate_closed_loop_3d, roll_recovery
from flycas.control.design import stability_map
dprob = load_problem("controlled_descent_3d")
descent = solve_orbit(dprob.periodic_problem(), dprob.transcription, dprob.solver)
d3 = controlled_orbit_3d(descent, dprob.controller)
print("open loop in 3-D:  ", d3.open_loop_multipliers_3d.round(5))
print("closed loop in 3-D:", [f"{m:.5f} ({lab})" for m, lab in zip(d3.multipliers, d3.modes) if lab != "zero"])
print("heading (apart):", d3.heading_multiplier, "; max|mu| =", round(d3.max_abs_multiplier, 5), "->",
      "stable" if d3.stable else "unstable")
h3 = controlled_orbit_3d(hover, load_problem("controlled_hover_3d").controller)
print("hover with pitch + roll feedback: max|mu| =", round(h3.max_abs_multiplier, 5), "(lateral",
      round(h3.max_abs("lateral"), 5), ")")"""),
        ("md", """The lateral stability region in the (roll gain, roll-rate gain) plane for L = 0 … 3 beats; the roll gains act on
the lateral modes only (they decouple exactly from the longitudinal ones)."""),
        ("code", """ROLL = ("controller_gain_roll", "controller_gain_roll_rate")
n3 = 15 if QUICK else 81
xs, ys = np.linspace(-1, 6, n3), np.linspace(-20, 80, n3)
maps3 = {"descent, 55 deg": {}}
for L in (0, 1, 2, 3):
    c = dprob.controller.with_values(controller_latency_beats=L)
    maps3["descent, 55 deg"][L] = (xs, ys, stability_map(descent, c, ROLL[0], xs, ROLL[1], ys, objective="lateral"))
fig = cplots.stability_regions_figure(maps3, x_label="$K_\\phi$ (deg/deg)", y_label="$K_p$ (deg ms/deg)"); plt.show()"""),
        ("md", """The multipliers against the nonlinear closed loop in 3-D (CVODES on the quaternion model, beat by beat), and the
recovery from a 30° roll at the fly's latency of about 5 ms (1.25 beats), against Beatus et al.'s 30 ± 7 ms, with the
roll gains that `benchmarks/control3d_study.py` found fastest at that latency (min ITAE of the linearised roll
response; its results ship as `control3d_study.json`). The shipped gains, chosen for L = 1, are shown beside them."""),
        ("code", """sim = simulate_closed_loop_3d(descent, dprob.controller, beats=30, roll_deg=0.01, samples_per_beat=1)
lateral = [m for m, lab in zip(d3.multipliers, d3.modes) if lab == "lateral"]
print(f"lateral ln max|mu| = {np.log(max(abs(m) for m in lateral)):+.6f}; fitted from the simulation "
      f"{sim.fitted_rate(3, None, int(np.sum(np.abs(lateral) > 0.05))):+.6f}")
import json
from flycas.problems import shipped_data
fast = json.loads(shipped_data("control3d_study.json").read_text())["roll_recovery"]["descent, 55 deg, h = 1 mm"]
fast = fast["fastest"]["controller"]
L5 = 5.0 / descent.params.period
curves = {}
for label, c5 in (("study's fastest", dprob.controller.with_values(
                      controller_latency_beats=L5, controller_gain_roll=fast["controller_gain_roll"],
                      controller_gain_roll_rate=fast["controller_gain_roll_rate"])),
                  ("shipped (L = 1)", dprob.controller.with_values(controller_latency_beats=L5))):
    r = roll_recovery(descent, c5, roll_deg=30.0, beats=30 if QUICK else 100)
    lat = controlled_orbit_3d(descent, c5).max_abs("lateral")
    tag = f"{r.recovery_time_ms:.1f} ms" if np.isfinite(r.recovery_time_ms) else "not recovered"
    print(f"{label} gains K = ({c5.gain_roll:.4g}, {c5.gain_roll_rate:.4g}) at L = {c5.latency_beats:g} beats: lateral "
          f"max|mu| {lat:.5f}; 30 deg roll -> 10 % band: {tag}, peak amplitude difference {r.peak_commands_deg[1]:.1f} deg")
    curves[f"{label}: {tag}"] = (r.simulation.t, r.simulation.roll_deviation_deg)
fig = cplots.recovery_figure({"descent, 55 deg, 30 deg roll": curves},
                             band_deg=3.0, reference_ms=(30.0, 7.0), reference_label="Beatus et al. 2015",
                             ylabel="$\\phi_b - \\phi_b^*$ (deg)", xlim=(0, 400), ylim=(-35, 35)); plt.show()"""),
        ("md", """## The full-resolution study

`benchmarks/control_study.py` computes all of the above on fine grids, the optimal gains, and the pause at the
front reversal over the hinge height; its results:"""),
        ("code", """import json, pathlib
from flycas.problems import shipped_data
path = shipped_data("control_study.json")
if path.is_file():
    d = json.loads(path.read_text())
    for case, lim in d["largest_stabilising_latency"].items():
        print(f"{case}: largest stabilising latency {lim['latency_beats']:.3f} beats = {lim['latency_ms']:.2f} ms")
    for case, rows in d["recovery_20deg"].items():
        for label, r in rows.items():
            print(f"{case}, {label}: recovery {r['recovery_time_ms']:.1f} ms, peak command {r['peak_command']:.1f} deg")
else:
    print("run benchmarks/control_study.py to produce", path)
path3 = pathlib.Path("..") / "docs" / "data" / "control3d_study.json"
if path3.is_file():
    d3j = json.loads(path3.read_text())
    for case, lim in d3j["largest_stabilising_roll_latency"].items():
        print(f"{case}: largest stabilising roll latency {lim['latency_beats']:.3f} beats = {lim['latency_ms']:.2f} ms")
    for case, rows in d3j["roll_recovery"].items():
        for label, r in rows.items():
            times = {k: round(v["recovery_time_ms"], 1) for k, v in r["perturbations"].items()}
            print(f"{case}, {label} roll gains: recovery (ms) from 30/60/100 deg rolls: {times}")
else:
    print("run benchmarks/control3d_study.py to produce", path3)"""),
    ],
}


def build(only=None):
    paths = []
    for name, cells in NOTEBOOKS.items():
        if only and name not in only:
            continue
        nb = nbformat.v4.new_notebook()
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
        nb.cells = [nbformat.v4.new_markdown_cell(src) if kind == "md" else nbformat.v4.new_code_cell(src)
                    for kind, src in cells]
        path = HERE / name
        nbformat.write(nb, path)
        paths.append(path)
    return paths


def execute(path, timeout=1800):
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
    return nb


if __name__ == "__main__":
    only = [a for a in sys.argv[1:] if a.endswith(".ipynb")]
    for p in build(only):
        print(p)
        if "--execute" in sys.argv:
            nbformat.write(execute(p), p)
