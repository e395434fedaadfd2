"""Issue 25's edge cases with their figures printed: degenerate Van der Pol starts, relaxation oscillations
(mu = 10, 100), the error estimate's calibration, a branch towards a homoclinic orbit, coincident events, a trimmed
Duffing branch and a canard explosion.

Run: ``python benchmarks/edge_cases.py`` from the repository (a few minutes; the canard branch at 150 x 6 is most of
it).  The ODEs and the independent SciPy references are those of ``tests/test_edges.py``, imported from there, so the
figures are the tests' own computations.
"""

import math
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
import test_edges as te  # noqa: E402

from flycas.periodic import (Collocation, ContinuationOptions, MultipleShooting, Newton,  # noqa: E402
                             continuation, solve_periodic)

KW = dict(solver=Newton(), backend=te.BACKEND)


def degenerate() -> None:
    print("Van der Pol mu = 1: degenerate starts")
    for tr in (Collocation(40, 4), MultipleShooting(20, 8)):
        for guess, T in (([2, 0], 3.0), ([2, 0], 4.0), ([2, 0], 13.0), ([2, 0], 20.0), ([0, 0], 6.5)):
            s = solve_periodic(te.vdp(), {"mu": 1.0}, guess=guess, period=T, transcription=tr, **KW)
            print(f"  {type(tr).__name__:16s} guess {guess} T0 {T:4.1f}: success={s.success} status={s.status!r} "
                  f"T = {s.period:.10g}")


def _relaxation_line(mu: float, sol, ref) -> str:
    T_ref, x_ref, y_ref = ref
    x, y = te.peak(sol)
    h, est = np.diff(sol.mesh), sol.error_estimate
    return (f"mu = {mu:g}: success={sol.success} T = {sol.period:.12g} (SciPy {T_ref:.12g}, relative error "
            f"{abs(sol.period - T_ref) / T_ref:.1e}); peak error x {abs(x - x_ref):.1e}, y {abs(y - y_ref):.1e}; "
            f"estimate {est['max']:.1e}; N = {len(h)}, intervals {h.min():.3e} ... {h.max():.3e} of the period")


def relaxation() -> None:
    print("Van der Pol relaxation oscillations (Lienard form) from a circle of radius 2, tol 1e-8")
    for mu in (10.0, 100.0):
        ref = te.scipy_cycle(mu)
        kw = dict(KW, guess=te.circle(2.0), period=(3 - 2 * math.log(2)) * mu,
                  transcription=Collocation(80, 4, tol=1e-8))
        if mu == 100.0:
            cold = solve_periodic(te.lienard(mu), {"mu": mu}, **kw)
            print(f"  mu = 100 from the circle itself: success={cold.success} status={cold.status!r}")
            kw["start"] = "simulate"
        sol = solve_periodic(te.lienard(mu), {"mu": mu}, **kw)
        print("  " + _relaxation_line(mu, sol, ref))
        if mu == 10.0:
            uni = solve_periodic(te.lienard(mu), {"mu": mu}, guess=sol, **KW,
                                 transcription=Collocation(sol.transcription.intervals, 4, adapt=False))
            print("  uniform mesh, same N: " + _relaxation_line(mu, uni, ref))
    mu = 10.0
    ode = te.lienard(mu)
    sol = solve_periodic(ode, {"mu": mu}, guess=te.circle(2.0), period=(3 - 2 * math.log(2)) * mu,
                         transcription=Collocation(40, 3), **KW)
    fine = solve_periodic(ode, {"mu": mu}, guess=sol, transcription=Collocation(160, 6, adapt=True), **KW)
    est = sol.error_estimate
    actual_T = abs(sol.period - fine.period)
    actual_x = float(np.max(np.abs(sol.evaluate(sol.mesh[:-1]) - fine.evaluate(sol.mesh[:-1]))))
    print(f"  calibration, Collocation(40, 3) against 160 x 6: period {est['period']:.2e} estimated, {actual_T:.2e} "
          f"actual; states {est['states']:.2e} estimated, {actual_x:.2e} actual")


def branches() -> None:
    ode, mu0 = te.snic(), 1.5
    sol = solve_periodic(ode, {"mu": mu0}, guess=te.circle(1.0, 128), period=2 * math.pi / math.sqrt(mu0 ** 2 - 1),
                         transcription=Collocation(40, 4), **KW)
    br = continuation(ode, sol, "mu", stop=0.5, max_steps=400, options=ContinuationOptions(max_step=1.0))
    T = br.periods
    print(f"SNIC: status {br.status}, {len(br.points)} points, T {T[0]:.4g} -> {T[-1]:.4g} (monotone: "
          f"{bool(np.all(np.diff(T) > 0))}), bifurcations {br.bifurcations}, limit mu = {br.homoclinic['value']:.10f}")

    for tr in (Collocation(20, 4), MultipleShooting(20, 8)):
        s = solve_periodic(te.coincident(), {"lam": -0.3}, guess=te.circle(1.0, extra=4), period=1.0,
                           transcription=tr, **KW)
        b = continuation(te.coincident(), s, "lam", stop=0.3, max_steps=50,
                         options=ContinuationOptions(step=0.2, max_step=0.5))
        print(f"coincident events, {type(tr).__name__}: {[x.kind for x in b.bifurcations]}, Neimark-Sacker at "
              f"lam = {b.bifurcations[0].value:.1e} (exact 0)")

    trim = dict(free=("F",), conditions={"mean_x2": 1.125})
    o = te.forced_duffing()
    s = solve_periodic(o, {"omega": 1.2, "F": 1.0, "lam": 0.0}, transcription=Collocation(30, 4), **KW, **trim)
    b = continuation(o, s, "omega", stop=2.8, max_steps=300, **trim)
    print(f"trimmed Duffing: {len(b.points)} points, bifurcations {[x.kind for x in b.bifurcations]}, "
          f"{len(b.notes)} notes")
    o = te.forced_duffing(with_z=True)
    s = solve_periodic(o, {"omega": 1.4, "F": 1.0, "lam": -0.3}, transcription=Collocation(30, 4), **KW, **trim)
    b = continuation(o, s, "lam", stop=0.3, max_steps=100, **trim)
    print(f"trimmed Duffing with z: {[(x.kind, f'{x.value:.1e}') for x in b.bifurcations]}")

    ode, I0 = te.fitzhugh_nagumo(), 0.34
    guess, T0 = te.fhn_relaxation_cycle(I0)
    sol = solve_periodic(ode, {"I": I0}, guess=guess, period=T0, transcription=Collocation(150, 6), **KW)
    br = continuation(ode, sol, "I", stop=0.2, max_steps=40)
    amp = [float(np.ptp(p.sample(64)[:, 0])) for p in br.points]
    liouville = max(p.liouville()["error"] for p in br.points)
    smallest = min(abs(p.nontrivial_multipliers[0]) for p in br.points)
    period = max(abs(te.fhn_period_scipy(p.params["I"], list(p.x0), p.period) - p.period) / p.period
                 for p in (br.points[0], br.points[5]))
    print(f"FitzHugh-Nagumo canard: {len(br.points)} points, amplitude {max(amp):.3f} -> {min(amp):.3f}, events "
          f"{[b.kind for b in br.bifurcations]}, Liouville {liouville:.1e}, smallest multiplier {smallest:.1e}, "
          f"period against SciPy {period:.1e}")


if __name__ == "__main__":
    degenerate()
    relaxation()
    branches()
