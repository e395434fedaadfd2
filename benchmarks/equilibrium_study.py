"""Equilibria and their bifurcations: the located points against exact values, and the wall times of a study
from an equilibrium to the branch of cycles born at its Hopf point.

    python benchmarks/equilibrium_study.py            # the table and the times (about a minute on a quiet machine)

The table: Lorenz (sigma = 10, beta = 8/3; rho_H = sigma (sigma + beta + 3) / (sigma - beta - 1)), the Brusselator
(a = 1, 2: b_H = 1 + a^2), AUTO's finite-difference Brusselator ``brf`` with 8 interior points (16 states; L_H from
the compact scheme's exact eigenvalues, :func:`flycas.periodic.examples.brusselator_fd_hopf`), the saddle-node
x' = mu - x^2 (mu_F = 0), a two-variable fold pair (mu_F = +-sqrt(2) / 6), a transcritical branch point (mu = 0) and
a neutral saddle (mu = 0).  The times: each stage of the Brusselator studies (2 and 16 states) -- the equilibrium,
its branch with the Hopf point located, the cycles from the Hopf point -- the first run of each (CasADi graphs
built, nothing compiled: backend 'vm') and the median of three repeats; with the machine's load average, since the
stages are short and the machine shared.
"""

from __future__ import annotations

import math
import os
import statistics
import time

import casadi as ca
import numpy as np

from flycas.periodic import (Collocation, PeriodicODE, continue_equilibria, cycles_from_hopf, solve_equilibrium)
from flycas.periodic.examples import brusselator, brusselator_fd, brusselator_fd_hopf, lorenz


def _ode(name, fn, n_x, names, params):
    x, p = ca.SX.sym("x", n_x), ca.SX.sym("p", len(params))
    return PeriodicODE.autonomous(ca.Function(name, [x, p], [fn(x, p)]), names, params)


def table() -> list[tuple]:
    rows = []
    s, b = 10.0, 8.0 / 3.0
    ode = lorenz()
    c = math.sqrt(b * 4.0)
    br = continue_equilibria(ode, solve_equilibrium(ode, {"rho": 5.0}, [c, c, 4.0]), "rho", stop=30.0)
    for e in br.events():
        rows.append(("Lorenz", e.kind, e.value, s * (s + b + 3) / (s - b - 1), e.point.l1))
    for a in (1.0, 2.0):
        ode = brusselator()
        br = continue_equilibria(ode, solve_equilibrium(ode, {"a": a, "b": 1.0}, [a, 1.0 / a]), "b", stop=7.0)
        for e in br.events():
            rows.append((f"Brusselator a = {a:g}", e.kind, e.value, 1 + a * a, e.point.l1))
    ode = brusselator_fd(8)
    br = continue_equilibria(ode, solve_equilibrium(ode, {"L": 0.4}, np.r_[np.full(8, 2.0), np.full(8, 2.725)]),
                             "L", stop=0.8)
    for e in br.events():
        rows.append(("brf, 16 states", e.kind, e.value, brusselator_fd_hopf(8), e.point.l1))
    ode = _ode("saddle_node", lambda x, p: p[0] - x[0] ** 2, 1, ["x"], ["mu"])
    br = continue_equilibria(ode, solve_equilibrium(ode, {"mu": 1.0}, [1.0]), "mu", bounds=(-1, 2), direction=-1)
    rows += [("x' = mu - x^2", e.kind, e.value, 0.0, None) for e in br.events()]
    ode = _ode("folds", lambda x, p: ca.vertcat(p[0] + x[0] - x[0] ** 3 / 3 - x[1], x[0] - 2 * x[1]), 2,
               ["x", "y"], ["mu"])
    br = continue_equilibria(ode, solve_equilibrium(ode, {"mu": -8 / 3 + 1}, [-2.0, -1.0]), "mu", bounds=(-2, 2),
                             max_steps=300)
    rows += [("two-variable folds", e.kind, e.value, math.copysign(math.sqrt(2) / 6, e.value), None)
             for e in br.events()]
    ode = _ode("transcritical", lambda x, p: ca.vertcat(p[0] * x[0] - x[0] ** 2, -x[1]), 2, ["x", "y"], ["mu"])
    br = continue_equilibria(ode, solve_equilibrium(ode, {"mu": -1.0}, [0.0, 0.0]), "mu", stop=1.0)
    rows += [("transcritical", e.kind, e.value, 0.0, None) for e in br.events()]
    ode = _ode("duffing", lambda x, p: ca.vertcat(x[1], x[0] - x[0] ** 3 + p[0] * x[1]), 2, ["x", "y"], ["mu"])
    br = continue_equilibria(ode, solve_equilibrium(ode, {"mu": -0.5}, [0.0, 0.0]), "mu", stop=0.5,
                             detect=("hopf", "neutral_saddle"))
    rows += [("saddle of x'' = x - x^3 + mu x'", e.kind, e.value, 0.0, None) for e in br.events()]
    return rows


def study(ode, params, guess, parameter, stop, cycles_kw) -> dict:
    out = {}
    t0 = time.perf_counter()
    eq = solve_equilibrium(ode, params, guess)
    t1 = time.perf_counter()
    br = continue_equilibria(ode, eq, parameter, stop=stop)
    t2 = time.perf_counter()
    cyc = cycles_from_hopf(ode, br.hopf_points[0], backend="vm", **cycles_kw)
    t3 = time.perf_counter()
    assert eq.success and br.success and cyc.success, (eq.message, br.message, cyc.message)
    out.update(equilibrium=t1 - t0, branch=t2 - t1, cycles=t3 - t2, total=t3 - t0, n_cycles=len(cyc.points),
               n_branch=len(br.points))
    return out


def main():
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'system':34s} {'kind':15s} {'flycas':>20s} {'exact':>20s} {'error':>9s} {'l1':>11s}")
    for system, kind, got, want, l1 in table():
        l1s = "" if l1 is None else f"{l1:+.5g}"
        print(f"{system:34s} {kind:15s} {got:20.15f} {want:20.15f} {abs(got - want):9.1e} {l1s:>11s}")
    cases = [("Brusselator (2 states), b 1.5 -> 3, cycles to b = 2.5", brusselator(), {"a": 1.0, "b": 1.5},
              [1.2, 1.2], "b", 3.0, {"stop": 2.5, "transcription": Collocation(40, 4)}),
             ("brf (16 states), L 0.4 -> 0.8, 10 cycle steps", brusselator_fd(8), {"L": 0.4},
              np.r_[np.full(8, 2.0), np.full(8, 2.725)], "L", 0.8,
              {"max_steps": 10, "transcription": Collocation(20, 4)})]
    print()
    print(f"{'study':55s} {'run':6s} {'equilibrium':>11s} {'branch':>8s} {'cycles':>8s} {'total':>8s}  points")
    for name, ode, params, guess, par, stop, kw in cases:
        first = study(ode, params, guess, par, stop, kw)
        reps = [study(ode, params, guess, par, stop, kw) for _ in range(3)]
        for label, r in (("first", first), ("median", {k: statistics.median(x[k] for x in reps) for k in first})):
            print(f"{name:55s} {label:6s} {r['equilibrium']:10.3f}s {r['branch']:7.3f}s {r['cycles']:7.2f}s "
                  f"{r['total']:7.2f}s  {int(r['n_branch'])} + {int(r['n_cycles'])}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
