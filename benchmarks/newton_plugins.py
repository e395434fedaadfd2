"""KINSOL or CasADi's Newton, cold and warm (flycas.periodic.solvers.Newton; 'auto' is CasADi's Newton, with a
chord iteration on the previous solution's Jacobian from a warm start).

Three measurements, A/B interleaved so that a drifting machine does not bias the ratios:

1. cold starts (a forward sweep of one period from rest) of the model fly over a 3 x 5 grid of (stroke amplitude,
   hinge height): does the solve converge, and how long does it take, with KINSOL and with CasADi's 'newton';
2. warm starts (the tangent predictor of a neighbour 0.05 mm away in h): time of the solve;
3. the size at which KINSOL's dense LU stops paying: warm solves of the Van der Pol orbit (mu = 1) on collocation
   meshes of growing size, both plugins.

Run: ``python benchmarks/newton_plugins.py`` (about a minute).  The README's performance section quotes its output.
"""

from __future__ import annotations

import itertools
import statistics
import time
import warnings

import casadi as ca
import numpy as np

from flycas.orbit import MultipleShooting, Newton, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.periodic import Collocation, PeriodicODE, solve_periodic


def _timed(fn, repeat=1):
    ts, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def cold_starts():
    print("1. cold starts of the model fly (forward sweep from rest), shooting 20 x 8")
    print(f"{'amp deg':>8} {'h mm':>6} | {'kinsol':>24} | {'newton':>24}")
    wins = {"kinsol": 0, "newton": 0}
    for amp, h in itertools.product((50.0, 70.0, 90.0), (-2.0, 0.0, 2.0, 4.0, 8.0)):
        prob = PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=amp, hinge_height_mm=h))
        row = []
        for plugin in ("kinsol", "newton"):
            dt, o = _timed(lambda: solve_orbit(prob, MultipleShooting(), Newton(plugin=plugin), check=False,
                                               error_estimate=False))
            wins[plugin] += bool(o.success)
            row.append(f"{'ok' if o.success else o.status[:14]:>14} {dt * 1e3:7.0f} ms")
        print(f"{amp:8.1f} {h:6.1f} | {row[0]:>24} | {row[1]:>24}")
    print(f"   converged: kinsol {wins['kinsol']}/15, newton {wins['newton']}/15")


def warm_starts(repeat=15):
    print("2. warm starts of the model fly (tangent predictor from h = 1 mm to 1.05 mm), shooting 20 x 8")
    base = solve_orbit(PeriodicProblem(), MultipleShooting(), Newton(plugin="newton"), direction="hinge_height_mm")
    near = PeriodicProblem(params=FlyParams().with_values(hinge_height_mm=1.05))
    ts = {"kinsol": [], "newton": []}
    for _ in range(repeat):
        for plugin in ts:
            dt, o = _timed(lambda: solve_orbit(near, MultipleShooting(), Newton(plugin=plugin), guess=base,
                                               check=False))
            assert o.success, o.message
            ts[plugin].append(dt)
    med = {k: statistics.median(v) for k, v in ts.items()}
    print(f"   kinsol {med['kinsol'] * 1e3:.1f} ms, newton {med['newton'] * 1e3:.1f} ms "
          f"(ratio newton / kinsol {med['newton'] / med['kinsol']:.2f})")


def size_scan(repeat=5):
    print("3. warm Van der Pol solves (mu = 1, from the solution at mu = 0.99) on collocation meshes, degree 4")
    x, p = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp", [x, p], [ca.vertcat(x[1], p * (1 - x[0] ** 2) * x[1] - x[0])])
    ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu"])
    print(f"{'intervals':>10} {'unknowns':>9} | {'kinsol ms':>10} {'newton ms':>10}")
    for n in (10, 20, 40, 80, 160):
        tr = Collocation(n, 4)
        base = solve_periodic(ode, {"mu": 0.99}, guess=[2.0, 0.0], period=6.6, transcription=tr,
                              solver=Newton(plugin="newton"), backend="vm", direction={"mu": 1.0})
        row = {}
        for plugin in ("kinsol", "newton"):
            dt, s = _timed(lambda: solve_periodic(ode, {"mu": 1.0}, guess=base, transcription=tr,
                                                  solver=Newton(plugin=plugin), backend="vm"), repeat)
            assert s.success, s.message
            row[plugin] = dt
        nu = len(base.tangent.u)
        print(f"{n:10d} {nu:9d} | {row['kinsol'] * 1e3:10.1f} {row['newton'] * 1e3:10.1f}")


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    cold_starts()
    warm_starts()
    size_scan()
