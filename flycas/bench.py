"""Benchmarks, measured in one run and reported with their floors (``flycas bench``, ``benchmarks/bench.py``).

Every timing is the median of ``repeat`` runs and is reported beside a *floor*: the number of right-hand-side (and
RHS-Jacobian) evaluations the computation needs times the measured cost of one -- what the same work would cost
with no overhead at all.  Keys of ``flycas bench --json``:

``rhs_longitudinal_c_us``
    One longitudinal right-hand side (the orbit engine's phase RHS) in C, per evaluation, batched with
    ``Function.map`` on CasADi matrices (the arithmetic, without the NumPy <-> CasADi conversion of a call from
    Python, which ``rhs_c_call_s`` includes); ``rhs_jacobian_c_us`` its full Jacobian; ``rhs_instructions`` the
    CasADi instruction count.  The NumPy baseline (:mod:`flycas.baselines.fly_numpy`) and the VM alongside.
``warm_orbit_s``
    ``solve_orbit`` at h = 1.05 mm from the orbit at h = 1 mm (Newton from the neighbour's tangent predictor and
    factorisation): the solve, the multipliers, the mean speeds, A_b and Delta Phi, without the independent
    periodicity check (``warm_orbit_checked_s`` with it) and without the error estimate (computed when read:
    ``error_estimate_s``: the engine's Richardson estimate of the time mesh; ``orbit_error_estimate_s``: the fly's,
    all discretisations, :mod:`flycas.accuracy`); ``warm_orbit_phases_s`` its breakdown.
``orbit_phases_cold_s``
    One orbit solve in a fresh process with an empty compile cache, by phase: import, graph build, compile,
    solve, multipliers, error estimate, periodicity check.
``cold_main_job_s``
    The README's main job (``flycas optimize problems/optimal_hinge.toml``) as a fresh process with an empty
    compile cache, with the default backend ('auto': nothing is waited for, :mod:`flycas.backend`).
``cold_vdp_s``, ``cold_hopf_continuation_s``
    The README's first periodic-orbit example (Van der Pol, one solve) and its continuation example (the Hopf
    normal form through its fold), each as a fresh process (whole process: start-up, import, solve) with an empty
    compile cache and the default backend; ``cold_vdp_compile_first_s`` the first with ``FLYCAS_BACKEND=c`` (what
    the default was before 'auto'; only with ``compile_first=True``, it takes about a minute).
``compile_3d_s``
    Until the compiled 3-D right-hand side (with its Jacobian) is usable, in a fresh process with an empty cache
    (the -O0 first build; ``compile_3d_optimised_s`` the optimised build that replaces it in the background).
``orbit_speedup_vs_scipy_same_rhs``
    An orbit from rest: flycas against SciPy single shooting (``solve_ivp`` DOP853 + ``root``) calling the same
    compiled right-hand side.
``sweep_fig2d_s``
    The ``problems/fig2d.toml`` sweep (861 orbits with multipliers and the boundary located) on ``workers``
    processes (``--no-sweep`` skips it).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from typing import Callable

import numpy as np

__all__ = ["run_benchmarks"]


def _median_time(fn: Callable[[], object], repeat: int, number: int = 1) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def _scipy_orbit(f_phase, params, s_guess, rtol=1e-11):
    """Single shooting with solve_ivp (DOP853) + scipy.optimize.root (hybr, finite-difference Jacobian) on the
    compiled phase right-hand side f(s, tau, p, T) (dx/dtau; divided by T for physical time)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import root

    pv = params.to_vector()
    T = params.period
    nfev = [0]

    def rhs(t, s):
        nfev[0] += 1
        return np.asarray(f_phase(s, t / T, pv, T)[0]).ravel() / T

    def residual(s):
        return solve_ivp(rhs, (0.0, T), s, method="DOP853", rtol=rtol, atol=rtol * 1e-2).y[:, -1] - s

    sol = root(residual, s_guess, method="hybr", options={"xtol": 1e-12})
    return sol.x, float(np.max(np.abs(residual(sol.x)))), int(sol.nfev), nfev[0]


def _numpy_period_time(params, s, rtol=1e-11) -> tuple[float, int]:
    """Wall time and RHS evaluations of one period of DOP853 on the NumPy model (longitudinal, via the 3-D RHS)."""
    from scipy.integrate import solve_ivp

    from .baselines import fly_numpy

    pd = params.to_dict()

    def rhs(t, y):
        th = y[2]
        c, sn = math.cos(th), math.sin(th)
        v_b = np.array([c * y[3] - sn * y[4], 0.0, sn * y[3] + c * y[4]])
        x = np.concatenate([[y[0], 0.0, y[1]], v_b, [math.cos(th / 2), 0.0, math.sin(th / 2), 0.0], [0.0, y[5], 0.0]])
        dx = fly_numpy.rhs3d(x, t, pd, n_span=32)
        a_b = dx[3:6] + np.cross(x[10:13], v_b)
        return np.array([y[3], y[4], y[5], c * a_b[0] + sn * a_b[2], -sn * a_b[0] + c * a_b[2], dx[11]])

    y0 = np.array([0.0, 0.0, s[2], s[0], s[1], s[3]])
    t0 = time.perf_counter()
    r = solve_ivp(rhs, (0.0, params.period), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    return time.perf_counter() - t0, int(r.nfev)


_PHASES_SCRIPT = r"""
import json, sys, time
t0 = time.perf_counter()
import flycas.orbit as O
from flycas.model import ModelOptions
from flycas.phase import fly_ode
from flycas.periodic import discretisation, periodic_system
t1 = time.perf_counter()
ode = fly_ode(ModelOptions()); ode.phase_rhs("vm")
tr = O.MultipleShooting()
t2 = time.perf_counter()
ode.phase_rhs("c")
t3 = time.perf_counter()
sysm = periodic_system(ode, tr, "c", (), (), None)
sysm.residual_fn(); sysm.newton_jacobian(); sysm.jacobian_at_solution()
from flycas.periodic.shooting import MultipleShooting
periodic_system(ode, MultipleShooting(tr.intervals, 2 * tr.steps), "c", (), (), None).sensitivities_fn()
t4 = time.perf_counter()
o = O.solve_orbit(O.PeriodicProblem(), tr, O.Newton(), check=False, backend="c")
t5 = time.perf_counter()
o.solution.error_estimate
O.periodicity_check(o.s0, o.params, ModelOptions(), "c")
t6 = time.perf_counter()
ph = o.solution.phases
print(json.dumps({"import": t1 - t0, "graph_build": t2 - t1, "compile_rhs": t3 - t2, "compile_newton": t4 - t3,
                  "solve": ph.get("solve", 0.0), "multipliers": ph.get("multipliers", 0.0),
                  "error_estimate": ph.get("error_estimate", 0.0), "orbit_total": t5 - t4,
                  "periodicity_check": t6 - t5 - ph.get("error_estimate", 0.0), "success": bool(o.success)}))
"""

_COMPILE3D_SCRIPT = r"""
import json, time
from flycas.model import ModelOptions
from flycas.phase import simulation_rhs
t0 = time.perf_counter(); simulation_rhs(ModelOptions(), "3d", "vm"); t1 = time.perf_counter()
simulation_rhs(ModelOptions(), "3d", "c"); t2 = time.perf_counter()
print(json.dumps({"graph_build": t1 - t0, "compile": t2 - t1}))
"""


_README_VDP = """import casadi as ca
from flycas.periodic import PeriodicODE, solve_periodic, Collocation, Newton

x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
ode = PeriodicODE.autonomous(f, state_names=["x", "y"], param_names=["mu"])

sol = solve_periodic(ode, params={"mu": 1.0}, guess=[2.0, 0.0], period=6.5,
                     transcription=Collocation(40, 4), solver=Newton())
print(sol.success, f"T = {sol.period:.8f}")                 # True T = 6.66328686
print("multipliers:", sol.multipliers, "trivial one:", sol.trivial_index)   # 1 and 8.597e-4
print("stable:", sol.stable, "orbit samples:", sol.sample(100).shape)       # (100, 2) at uniform phase
print("estimated error of T:", f"{sol.error_estimate['period']:.1e}")      # against a refined mesh
"""
"""The README's Van der Pol example, verbatim (``tests/test_backend_policy.py`` checks that it is)."""

_README_HOPF = """import math
import casadi as ca
import numpy as np
from flycas.periodic import PeriodicODE, solve_periodic, continuation, Collocation, Newton

x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)                      # p = (mu, nu)
r2 = x[0] ** 2 + x[1] ** 2
g = p[0] + p[1] * r2 - r2 ** 2
f = ca.Function("hopf", [x, p], [ca.vertcat(g * x[0] - 2 * math.pi * x[1], 2 * math.pi * x[0] + g * x[1])])
ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu", "nu"])

r0 = math.sqrt((1 + math.sqrt(3)) / 2)                           # the outer cycle at mu = 0.5
theta = 2 * np.pi * np.arange(64) / 64
sol = solve_periodic(ode, {"mu": 0.5, "nu": 1.0}, guess=np.c_[r0 * np.cos(theta), r0 * np.sin(theta)], period=1.1,
                     transcription=Collocation(20, 4), solver=Newton())
branch = continuation(ode, sol, parameter="mu", stop=-1.0, max_steps=200)
for b in branch.bifurcations:
    print(f"{b.kind} at mu = {b.value:.8f}")                     # fold at mu = -0.25000000
print(len(branch.points), "points; the last has r^2 =", round(float(np.sum(branch.points[-1].x0 ** 2)), 6))
"""
"""The README's continuation example, verbatim."""


def _fresh_process(script: str, env_extra: dict, default_backend: bool = False) -> tuple[float, str]:
    env = dict(os.environ, **env_extra)
    if default_backend:
        env.pop("FLYCAS_BACKEND", None)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True)
    return time.perf_counter() - t0, out.stdout.strip().splitlines()[-1]


def _cold_run(script: str, env_extra: dict | None = None) -> float:
    """Whole-process seconds of ``script`` in a fresh process with an empty compile cache and the default backend
    (unless ``env_extra`` sets one); the background builds it leaves are waited for before the cache is removed."""
    with tempfile.TemporaryDirectory() as cache:
        seconds, _ = _fresh_process(script, {"FLYCAS_CACHE_DIR": cache, "FLYCAS_QUIET": "1", **(env_extra or {})},
                                    default_backend=not env_extra or "FLYCAS_BACKEND" not in env_extra)
        _wait_for_builds(cache)
        return seconds


def _wait_for_builds(cache: str, timeout: float = 600.0) -> None:
    """Wait until no background build is left in the cache ``cache`` (each holds its source file until it ends)."""
    import pathlib

    deadline = time.monotonic() + timeout
    while any(pathlib.Path(cache).glob(".flycas-src-*")) and time.monotonic() < deadline:
        time.sleep(0.2)


def _rhs_costs(f_c, f_vm, ode, pv, repeat):
    """Per-evaluation times of the compiled RHS and its Jacobian, batched on CasADi matrices."""
    import casadi as ca

    nb = 1000
    S = ca.DM(np.tile(np.array([0.05, -0.02, 0.1, 0.01]).reshape(-1, 1), (1, nb)))
    TT = ca.DM(np.linspace(0, 1, nb).reshape(1, -1))
    PP = ca.DM(np.tile(pv.reshape(-1, 1), (1, nb)))
    TP = ca.DM(np.full((1, nb), ode.period_of(pv)))
    out = {}
    for name, f in (("c", f_c), ("vm", f_vm)):
        m = f.map(nb)
        out[f"rhs_{name}_batched_s"] = _median_time(lambda m=m: m(S, TT, PP, TP), repeat) / nb
    J = f_c.jacobian().map(nb)
    z4, z2 = ca.DM.zeros(4, nb), ca.DM.zeros(2, nb)
    out["rhs_jacobian_c_s"] = _median_time(lambda: J(S, TT, PP, TP, z4, z2), repeat) / nb
    return out


def run_benchmarks(repeat: int = 5, sweep: bool = True, workers: int = 2, log=print, fresh: bool = True,
                   quick: bool = False, compile_first: bool = False) -> dict:
    """Run all benchmarks; return a dict of timings, floors and ratios (the keys of ``flycas bench --json``).

    ``fresh`` runs the measurements that need fresh processes with empty compile caches (cold main job, the
    phases of a cold orbit solve, the 3-D compile, the README's periodic-orbit examples; about a minute;
    ``compile_first`` adds the Van der Pol example with ``FLYCAS_BACKEND=c``, another minute).  ``quick``: one
    repetition, no fresh
    processes, the NumPy-model estimate skipped, and a 3 x 6 sweep instead of fig 2d's 21 x 41 -- a check that
    everything runs (seconds), not a measurement.
    """
    if quick:
        repeat, fresh = 1, False
    from .backend import compiler_available
    from .errors import PlausibilityWarning
    from .baselines import fly_numpy
    from .model import ModelOptions
    from .orbit import Ipopt, Newton, PeriodicProblem, solve_orbit
    from .params import FlyParams
    from .phase import fly_ode
    from .states import long_to_full, long_to_poincare

    out: dict = {"repeat": repeat, "quick": quick, "c_available": compiler_available(), "floors": {}}
    floors = out["floors"]
    params = FlyParams()
    pv = params.to_vector()
    y = np.array([0.0, 0.0, 0.1, 0.05, -0.02, 0.01])
    t = 0.7
    # --- 1. RHS ---------------------------------------------------------------------------------------------
    ode = fly_ode(ModelOptions())
    f_vm = ode.phase_rhs("vm")
    f_c = ode.phase_rhs("c") if out["c_available"] else f_vm
    s = long_to_poincare(y)
    tau = t * params.kinematics.frequency
    T = params.period
    x13 = np.asarray(long_to_full(y)).ravel()
    pd = params.to_dict()
    t_np = _median_time(lambda: fly_numpy.rhs3d(x13, t, pd, n_span=32), repeat, 3)
    t_vm_call = _median_time(lambda: f_vm(s, tau, pv, T), repeat, 200)
    t_c_call = _median_time(lambda: f_c(s, tau, pv, T), repeat, 200)
    costs = _rhs_costs(f_c, f_vm, ode, pv, repeat)
    t_c, t_vm, t_jac = costs["rhs_c_batched_s"], costs["rhs_vm_batched_s"], costs["rhs_jacobian_c_s"]
    n_instr = int(f_vm.n_instructions())
    out.update(costs)
    out.update({
        "rhs_longitudinal_c_us": t_c * 1e6, "rhs_jacobian_c_us": t_jac * 1e6,
        "rhs_numpy_s": t_np, "rhs_vm_call_s": t_vm_call, "rhs_c_call_s": t_c_call,
        "rhs_instructions": n_instr, "rhs_jacobian_instructions": int(f_vm.jacobian().n_instructions()),
        "rhs_nodes": int(f_vm.n_nodes()),
        "rhs_c_ns_per_instruction": t_c / n_instr * 1e9, "rhs_vm_ns_per_instruction": t_vm / n_instr * 1e9,
        "rhs_speedup_c_vs_vm": t_vm / t_c, "rhs_speedup_c_vs_vm_per_call": t_vm_call / t_c_call,
        "rhs_speedup_c_vs_numpy": t_np / t_c, "rhs_speedup_c_vs_numpy_per_call": t_np / t_c_call,
    })
    floors["rhs_longitudinal_c_us"] = "itself: the unit every other floor is counted in"
    log(f"RHS: C {t_c * 1e6:.3f} us, its Jacobian {t_jac * 1e6:.2f} us (batched); VM {t_vm * 1e6:.2f} us; NumPy "
        f"{t_np * 1e6:.0f} us; per call from Python C {t_c_call * 1e6:.1f} us; {n_instr} instructions, "
        f"{out['rhs_c_ns_per_instruction']:.2f} ns/instruction in C")
    # --- 2. orbit solves --------------------------------------------------------------------------------------
    from .periodic import MultipleShooting

    tr = MultipleShooting()
    N, M = tr.intervals, tr.steps
    n_rk = 4 * N * M  # RHS evaluations of one residual
    # compiled code as a sweep runs it, whatever the cache holds (the default 'auto' would take the VM for what is
    # not compiled yet: flycas.backend)
    bk = "c" if out["c_available"] else "vm"
    base = solve_orbit(PeriodicProblem(), tr, Newton(), direction="hinge_height_mm", backend=bk)
    near = PeriodicProblem(params=params.with_values(hinge_height_mm=1.05))
    for check, key in ((False, "warm_orbit_s"), (True, "warm_orbit_checked_s")):
        ts = []
        solve_orbit(near, tr, Newton(), guess=base, check=check, backend=bk)  # warm-up
        for _ in range(max(4 * repeat + 1, 5)):  # ~10 ms each: many repeats for a steady median
            t0 = time.perf_counter()
            ow = solve_orbit(near, tr, Newton(), guess=base, check=check, backend=bk)
            ts.append(time.perf_counter() - t0)
        out[key] = statistics.median(ts)
    sol = ow.solution
    ev = sol.evaluations
    out["warm_orbit_phases_s"] = dict(sol.phases)
    out["warm_orbit_evaluations"] = dict(ev)
    t0 = time.perf_counter()
    est = sol.error_estimate
    out["error_estimate_s"] = time.perf_counter() - t0
    out["warm_orbit_error_estimate"] = est
    t0 = time.perf_counter()  # the fly's estimate, all discretisations (flycas.accuracy): lazy, not in the solve
    ow.error_estimate  # noqa: B018
    out["orbit_error_estimate_s"] = time.perf_counter() - t0
    # The least RHS work any warm Newton solve with multipliers does: the residual at the predictor (to see that it
    # is converged), the system Jacobian at the solution (its blocks are the Floquet factors; forward
    # sensitivities cost one RHS and one RHS Jacobian per RK4 stage) and the dense samples for A_b.
    n_F, n_J = 3 * n_rk, n_rk
    floor_warm = n_F * t_c + n_J * t_jac
    floors["warm_orbit_s"] = {"rhs": n_F, "rhs_jacobians": n_J, "seconds": floor_warm,
                              "note": "one residual, one system Jacobian, the dense samples"}
    floors["error_estimate_s"] = {"rhs": 4 * n_rk, "rhs_jacobians": 2 * n_rk,
                                  "seconds": 4 * n_rk * t_c + 2 * n_rk * t_jac}
    log(f"warm orbit (Newton from the neighbour, with multipliers): {out['warm_orbit_s'] * 1e3:.1f}"
        f" ms ({out['warm_orbit_checked_s'] * 1e3:.1f} ms with the periodicity check); floor {n_F} RHS + {n_J} "
        f"Jacobians = {floor_warm * 1e3:.1f} ms; evaluations {ev}; its error estimate "
        f"{out['error_estimate_s'] * 1e3:.1f} ms more ({est['multipliers']:.1e} on the multipliers); with the span "
        f"quadrature (flycas.accuracy) {out['orbit_error_estimate_s']:.2f} s, when asked for")
    hover_trim = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(_hover(),))
    solve_orbit(hover_trim, backend=bk)
    cold = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        solve_orbit(hover_trim, solver=Ipopt(), backend=bk)
        cold.append(time.perf_counter() - t0)
    out["cold_trim_s"] = statistics.median(cold)
    # orbit from rest: flycas (Newton from a forward sweep) vs SciPy shooting on the same compiled RHS
    fl = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        oc = solve_orbit(PeriodicProblem(), tr, Newton(), backend=bk)
        fl.append(time.perf_counter() - t0)
    flycas_cold = statistics.median(fl)
    sp_times = []
    for _ in range(max(1, repeat // 2)):
        t0 = time.perf_counter()
        s_sp, scipy_res, nfev, n_rhs = _scipy_orbit(f_c, params, np.zeros(4))
        sp_times.append(time.perf_counter() - t0)
    out["scipy_orbit_s"] = statistics.median(sp_times)
    out["scipy_orbit_residual"] = scipy_res
    out["scipy_orbit_residual_evaluations"] = nfev
    out["scipy_orbit_rhs_evaluations"] = n_rhs
    floors["scipy_orbit_s"] = {"rhs": n_rhs, "seconds": n_rhs * t_c}
    # CasADi's Newton from rest: a residual and a Jacobian per iteration (and one more to see convergence), the
    # Jacobian at the solution
    n_jac = max(oc.iterations, 0) + 2
    floors["flycas_orbit_s"] = {"rhs": 2 * n_jac * n_rk, "rhs_jacobians": n_jac * n_rk,
                                "seconds": n_jac * n_rk * (2 * t_c + t_jac)}
    # the same SciPy shooting on the NumPy model (what a user without CasADi would run): one period is timed,
    # the whole solve is that times the number of residual evaluations the root finder needed above
    t_period = float("nan") if quick else _numpy_period_time(params, oc.s0)[0]
    out["scipy_numpy_period_s"] = t_period
    out["scipy_numpy_orbit_estimate_s"] = t_period * (nfev + 1)
    out["flycas_orbit_s"] = flycas_cold
    out["flycas_orbit_residual"] = oc.periodicity_residual
    out["orbit_agreement"] = float(np.max(np.abs(s_sp - oc.s0)))
    out["orbit_speedup_vs_scipy"] = out["scipy_orbit_s"] / flycas_cold
    out["orbit_speedup_vs_scipy_same_rhs"] = out["orbit_speedup_vs_scipy"]
    out["orbit_speedup_vs_scipy_numpy_estimate"] = out["scipy_numpy_orbit_estimate_s"] / flycas_cold
    log(f"cold hover trim (IPOPT): {out['cold_trim_s'] * 1e3:.0f} ms; orbit from rest: flycas "
        f"{flycas_cold * 1e3:.0f} ms vs SciPy shooting on the same compiled RHS {out['scipy_orbit_s']:.2f} s "
        f"({n_rhs} RHS calls, floor {n_rhs * t_c * 1e3:.1f} ms): x{out['orbit_speedup_vs_scipy']:.0f}"
        + ("" if not np.isfinite(out["scipy_numpy_orbit_estimate_s"]) else
           f"; NumPy model estimate {out['scipy_numpy_orbit_estimate_s']:.0f} s "
           f"(x{out['orbit_speedup_vs_scipy_numpy_estimate']:.0f})"))
    # --- 3. fresh processes, empty caches ---------------------------------------------------------------------
    if out["c_available"] and fresh:
        with tempfile.TemporaryDirectory() as cache:
            env = {"FLYCAS_CACHE_DIR": cache, "FLYCAS_QUIET": "1"}
            _, line = _fresh_process(_PHASES_SCRIPT, env)
            out["orbit_phases_cold_s"] = json.loads(line)
        with tempfile.TemporaryDirectory() as cache:
            env = {"FLYCAS_CACHE_DIR": cache, "FLYCAS_QUIET": "1"}
            problem = os.path.join(os.path.dirname(__file__), "problem_files", "optimal_hinge.toml")
            t0 = time.perf_counter()
            env_main = dict(os.environ, **env)
            env_main.pop("FLYCAS_BACKEND", None)  # the default, as a user runs it
            subprocess.run([sys.executable, "-m", "flycas", "optimize", problem], capture_output=True, check=True,
                           env=env_main)
            out["cold_main_job_s"] = time.perf_counter() - t0
            _wait_for_builds(cache)
        out["cold_vdp_s"] = _cold_run(_README_VDP)
        out["cold_hopf_continuation_s"] = _cold_run(_README_HOPF)
        if compile_first:
            out["cold_vdp_compile_first_s"] = _cold_run(_README_VDP, {"FLYCAS_BACKEND": "c"})
        with tempfile.TemporaryDirectory() as cache:
            env = {"FLYCAS_CACHE_DIR": cache, "FLYCAS_QUIET": "1", "FLYCAS_FAST_FIRST": "1"}
            _, line = _fresh_process(_COMPILE3D_SCRIPT, env)
            d = json.loads(line)
            out["compile_3d_s"] = d["compile"]
            out["graph_build_3d_s"] = d["graph_build"]
        out["compile_3d_optimised_s"] = _optimised_3d_compile()
        ph = out["orbit_phases_cold_s"]
        floors["cold_main_job_s"] = {"seconds": ph["import"] + ph["graph_build"],
                                     "note": "import + graph build in a fresh process (the default backend 'auto' "
                                             "compiles nothing in the foreground)"}
        floors["compile_3d_s"] = {"seconds": out["compile_3d_s"], "note": "the -O0 build itself"}
        log(f"fresh process, empty cache: one orbit {json.dumps({k: round(v, 3) for k, v in ph.items() if k != 'success'})}"
            f"; main job {out['cold_main_job_s']:.1f} s; 3-D RHS usable after {out['compile_3d_s']:.1f} s "
            f"(-O0; optimised build {out['compile_3d_optimised_s']:.1f} s in the background); README examples, "
            f"whole process: Van der Pol {out['cold_vdp_s']:.1f} s"
            + (f" ({out['cold_vdp_compile_first_s']:.1f} s compiling first)" if compile_first else "")
            + f", Hopf continuation {out['cold_hopf_continuation_s']:.1f} s")
    # --- 4. the fig2d sweep ---------------------------------------------------------------------------------
    if sweep:
        from .problems import load_problem
        from .sweep import SweepSpec, run_sweep

        spec = load_problem("fig2d").sweep_spec()
        if quick:
            spec = SweepSpec(axes=(("stroke_amplitude_deg", (60.0, 70.0, 80.0)),
                                   ("hinge_height_mm", tuple(np.linspace(-1.0, 4.0, 6)))), locate_boundary=False)
        out["sweep_problem"] = "3 x 6 (quick)" if quick else "fig2d"
        t0 = time.perf_counter()
        with warnings.catch_warnings():  # a timing: the grid's plausibility notes (amplitudes >= 90 deg) are not news
            warnings.simplefilter("ignore", PlausibilityWarning)
            r = run_sweep(spec, workers=workers, progress=False)
        out["sweep_fig2d_s"] = time.perf_counter() - t0
        out["sweep_fig2d_points"] = int(r.data["success"].size)
        out["sweep_fig2d_failed"] = r.n_failed
        out["sweep_fig2d_points_per_s"] = out["sweep_fig2d_points"] / out["sweep_fig2d_s"]
        st = r.stats
        n_rk_s = 4 * spec.transcription.intervals * spec.transcription.steps
        # per orbit solve at least the warm floor above: one residual, the Jacobian at the solution, the samples
        n_F, n_J = 3 * st.get("solves", 0) * n_rk_s, st.get("solves", 0) * n_rk_s
        floor = (n_F * t_c + n_J * t_jac) / max(workers, 1)
        floors["sweep_fig2d_s"] = {"rhs": int(n_F), "rhs_jacobians": int(n_J), "seconds": floor,
                                   "note": f"divided by {workers} workers; without the periodicity checks"}
        out["sweep_fig2d_stats"] = st
        log(f"{out['sweep_problem']} sweep ({out['sweep_fig2d_points']} points, {workers} workers): {out['sweep_fig2d_s']:.1f} s, "
            f"{r.n_failed} failed, {st.get('solves', 0)} solves; floor {floor:.2f} s")
    out["targets"] = {
        "rhs_longitudinal_c_le_1us": out["rhs_longitudinal_c_us"] <= 1.0,
        "warm_orbit_le_10ms": out["warm_orbit_s"] <= 0.010,
        "rhs_c_vs_vm_ge_3": out["rhs_speedup_c_vs_vm"] >= 3,
        "rhs_c_vs_numpy_ge_50": out["rhs_speedup_c_vs_numpy"] >= 50,
        "cold_trim_le_1s": out["cold_trim_s"] <= 1.0,
    }
    if "cold_main_job_s" in out:
        out["targets"]["cold_main_job_le_10s"] = out["cold_main_job_s"] <= 10.0
        out["targets"]["cold_vdp_le_2s"] = out["cold_vdp_s"] <= 2.0
        out["targets"]["cold_hopf_continuation_le_5s"] = out["cold_hopf_continuation_s"] <= 5.0
        out["targets"]["compile_3d_le_15s"] = out["compile_3d_s"] <= 15.0
    if "sweep_fig2d_s" in out and not quick:
        out["targets"]["sweep_fig2d_le_10s"] = out["sweep_fig2d_s"] <= 10.0
    return out


def _hover():
    from .orbit import Condition

    return Condition("mean_vz", 0.0)


def _optimised_3d_compile() -> float:
    """Wall time of the optimised (default -O level) build of the 3-D right-hand side with its Jacobian."""
    from .backend import CompilerSettings, build_library, generate_source
    from .model import ModelOptions
    from .phase import simulation_rhs

    g = simulation_rhs(ModelOptions(), "3d", "vm")
    source = generate_source([g], True)
    import pathlib

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        build_library(source, pathlib.Path(tmp) / "lib.so", CompilerSettings())
        return time.perf_counter() - t0
