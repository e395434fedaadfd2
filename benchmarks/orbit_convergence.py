"""Periodic orbit of the model fly (h = 1 mm, 70 deg): multipliers under mesh refinement, both transcriptions.

Reference: shooting with 40 x 20 RK4 steps.  Also times a cold-start hover trim and a warm-started solve.
Run:  python benchmarks/orbit_convergence.py
"""

from __future__ import annotations

import sys
import time

import numpy as np

from flycas.orbit import Collocation, Condition, MultipleShooting, Newton, PeriodicProblem, solve_orbit


def main() -> int:
    prob = PeriodicProblem()
    ref = solve_orbit(prob, MultipleShooting(40, 20), Newton())
    print("reference multipliers (shooting 40 x 20):", np.round(ref.multipliers, 10))
    print(f"{'transcription':<34} {'max |mu - mu_ref|':>18} {'periodicity':>12} {'solve [s]':>10}")
    for tr in [MultipleShooting(20, 3), MultipleShooting(20, 5), MultipleShooting(20, 10), MultipleShooting(40, 10),
               Collocation(20, 4), Collocation(40, 4), Collocation(80, 4), Collocation(160, 4),
               Collocation(40, 3, "radau"), Collocation(80, 3, "radau")]:
        o = solve_orbit(prob, tr, Newton(), guess=ref.s0)
        err = np.max(np.abs(o.multipliers - ref.multipliers))
        print(f"{str(tr):<34} {err:18.2e} {o.periodicity_residual:12.2e} {o.solve_time_s:10.3f}")
    hover = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
    t0 = time.perf_counter()
    h = solve_orbit(hover)
    cold = time.perf_counter() - t0
    warm = [solve_orbit(hover, guess=h, solver=Newton()).solve_time_s for _ in range(5)]
    print(f"cold hover trim (IPOPT, incl. graph construction): {cold:.3f} s, solver time {h.solve_time_s:.3f} s")
    print(f"warm-started hover solve (Newton), median of 5: {np.median(warm) * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
