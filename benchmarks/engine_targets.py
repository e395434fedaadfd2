"""The engine's speed targets of issue 27, as whole processes on an empty compile cache.

Usage::

    python benchmarks/engine_targets.py                 # every case, a table on stdout
    python benchmarks/engine_targets.py --case brf11    # one case (prints one JSON line)
    python benchmarks/engine_targets.py --json out.json
    python benchmarks/engine_targets.py --case vdp100 --base /path/to/old/venv/bin/python --pairs 5
                                                        # before and after, alternating, medians and their ratio

Cases (each in a fresh process with ``FLYCAS_CACHE_DIR`` an empty directory, so that any compile is paid):

``vdp_readme``
    The README's Van der Pol block (``solve_periodic`` of Van der Pol at mu = 1, collocation 40 x 4, Newton),
    copied from README.md at run time.
``hopf_readme``
    The README's Hopf-normal-form continuation block (mu from 0.5 through the fold at -1/4 to -1).
``brf11``
    AUTO's finite-difference Brusselator ``brf`` (16 states; :func:`flycas.periodic.examples.brusselator_fd`): the
    cycle near its first Hopf point (settled by SciPy's Radau), then 10 continuation steps in L (11 points).
``vdp100``
    Van der Pol, collocation 40 x 4, continued in mu from 1 to 10 with the step capped at 0.1 (about 100 points;
    the figures include the count).

Before the timings the measured package's bytecode is compiled (``compileall``), as ``pip install`` does for an
installed wheel: an editable checkout under ``PYTHONDONTWRITEBYTECODE=1`` would otherwise compile every module from
source in every process (about 0.3 s each time), a cost no installed user pays.

Each case reports its whole-process wall time and the time of its engine calls (``solve_s``,
``continuation_s``).  The same script measures an older checkout (run it with that checkout's Python): the
example ODE file is loaded from this checkout when the older package lacks it, and the README's error-estimate
line is skipped when the engine has no error estimate.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASES = ("vdp_readme", "hopf_readme", "brf11", "vdp100")


def _readme_block(marker: str) -> str:
    """The python block following the README's ``readme-test`` marker that expects ``marker``."""
    text = (ROOT / "README.md").read_text()
    i = text.index(f'expect "{marker}"')
    block = text[text.index("```python\n", i) + len("```python\n"):]
    return block[:block.index("```")]


def _examples():
    try:
        from flycas.periodic import examples
    except ImportError:  # an older checkout: this checkout's file, its relative imports resolved in the old package
        import importlib.util

        spec = importlib.util.spec_from_file_location("flycas.periodic.examples",
                                                      ROOT / "flycas" / "periodic" / "examples.py")
        examples = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(examples)
    return examples


def _timed_exec(code: str) -> dict:
    t0 = time.perf_counter()
    exec(compile(code, "<README>", "exec"), {"__name__": "__main__"})
    return {"solve_s": time.perf_counter() - t0}


def case_vdp_readme() -> dict:
    import importlib.util

    code = _readme_block("True T = 6.66328686")
    if importlib.util.find_spec("flycas.periodic.accuracy") is None:
        code = "\n".join(ln for ln in code.splitlines() if "error_estimate" not in ln)
    return _timed_exec(code)


def case_hopf_readme() -> dict:
    return _timed_exec(_readme_block("fold at mu = -0.25000000"))


def case_brf11() -> dict:
    import numpy as np
    from scipy.integrate import solve_ivp

    from flycas.periodic import Collocation, ContinuationOptions, Newton, continuation, solve_periodic

    ex = _examples()
    ode = ex.brusselator_fd(8)
    L = 1.05 * ex.brusselator_fd_hopf(8)
    p = [2.0, 5.45, 0.008, 0.004, L]
    import casadi as ca

    U = ca.SX.sym("U", 16)
    fj = ca.Function("fj", [U], [ode.f(U, p), ca.jacobian(ode.f(U, p), U)])

    def rhs(t, u):
        return np.asarray(fj(u)[0]).ravel()

    def jac(t, u):
        return np.asarray(fj(u)[1])

    eq = np.r_[np.full(8, 2.0), np.full(8, 5.45 / 2.0)]
    u0 = eq + 0.05 * np.r_[np.sin(np.pi * np.arange(1, 9) / 9), np.zeros(8)]
    settle = solve_ivp(rhs, (0, 300), u0, method="Radau", jac=jac, rtol=1e-10, atol=1e-12)
    u1 = settle.y[:, -1]
    # the period from successive upward crossings of u1's mean
    s = solve_ivp(rhs, (0, 40), u1, method="Radau", jac=jac, rtol=1e-10, atol=1e-12, dense_output=True)
    tt = np.linspace(0, 40, 40001)
    y = s.sol(tt)[0] - np.mean(s.sol(tt)[0])
    up = tt[1:][(y[:-1] < 0) & (y[1:] >= 0)]
    T = float(np.mean(np.diff(up)))
    tau = np.linspace(0, T, 64, endpoint=False)
    guess = s.sol(tau).T
    t0 = time.perf_counter()
    sol = solve_periodic(ode, dict(zip(ode.param_names, p)), guess=guess, period=T,
                         transcription=Collocation(20, 4), solver=Newton())
    t1 = time.perf_counter()
    br = continuation(ode, sol, "L", stop=10.0, max_steps=10, options=ContinuationOptions(step=0.05, max_step=0.05))
    t2 = time.perf_counter()
    return {"solve_s": t1 - t0, "continuation_s": t2 - t1, "points": len(br.points), "success": bool(sol.success),
            "period": float(sol.period)}


def case_vdp100() -> dict:
    import casadi as ca

    from flycas.periodic import Collocation, ContinuationOptions, Newton, PeriodicODE, continuation, solve_periodic

    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
    ode = PeriodicODE.autonomous(f, state_names=["x", "y"], param_names=["mu"])
    t0 = time.perf_counter()
    sol = solve_periodic(ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.5, transcription=Collocation(40, 4),
                         solver=Newton())
    t1 = time.perf_counter()
    br = continuation(ode, sol, "mu", stop=10.0, max_steps=300,
                      options=ContinuationOptions(step=0.1, max_step=0.1))
    t2 = time.perf_counter()
    return {"solve_s": t1 - t0, "continuation_s": t2 - t1, "points": len(br.points),
            "last_mu": float(br.points[-1].params["mu"]), "status": br.status}


def precompile(python: str = sys.executable) -> None:
    """Compile the bytecode of the flycas that ``python`` imports (module docstring: as ``pip install`` does)."""
    subprocess.run([python, "-c", "import compileall, os, flycas; "
                    "compileall.compile_dir(os.path.dirname(flycas.__file__), quiet=1)"],
                   check=True, capture_output=True, cwd=tempfile.gettempdir())


def paired(name: str, base: str, pairs: int) -> dict:
    """``name`` run ``pairs`` times with ``base``'s Python and with this one, alternating (so that a drift of the
    machine's speed affects both alike): the median whole-process times and their ratio."""
    import statistics

    precompile(base)
    precompile()
    before, after = [], []
    for _ in range(pairs):
        before.append(run_case(name, base)["process_s"])
        after.append(run_case(name)["process_s"])
    b, a = statistics.median(before), statistics.median(after)
    return {"case": name, "before_s": before, "after_s": after, "before_median_s": b, "after_median_s": a,
            "speedup": b / a}


def run_case(name: str, python: str = sys.executable) -> dict:
    """``name`` in a fresh process of ``python`` with an empty compile cache: its figures and whole wall time."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, FLYCAS_CACHE_DIR=cache, MPLBACKEND="Agg")
        t0 = time.perf_counter()
        r = subprocess.run([python, str(pathlib.Path(__file__).resolve()), "--case", name], env=env,
                           capture_output=True, text=True, cwd=tempfile.gettempdir())
        wall = time.perf_counter() - t0
    if r.returncode != 0:
        return {"case": name, "error": (r.stderr.strip().splitlines() or ["?"])[-1], "process_s": wall}
    out = json.loads([ln for ln in r.stdout.splitlines() if ln.startswith("{")][-1])
    out.update(case=name, process_s=wall)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=CASES, help="run one case in this process (prints one JSON line)")
    ap.add_argument("--json", help="write the figures to this file")
    ap.add_argument("--base", help="the Python of an older checkout: run --case with it and with this one, paired")
    ap.add_argument("--pairs", type=int, default=5, help="pairs with --base (default 5)")
    args = ap.parse_args(argv)
    if args.base:
        if not args.case:
            ap.error("--base needs --case")
        r = paired(args.case, args.base, args.pairs)
        print(f"{r['case']}: before median {r['before_median_s']:.2f} s {r['before_s']}, after median "
              f"{r['after_median_s']:.2f} s {r['after_s']}: x {r['speedup']:.2f}")
        return 0
    if args.case:
        figures = globals()[f"case_{args.case}"]()
        print(json.dumps(figures))
        return 0
    precompile()
    rows = [run_case(c) for c in CASES]
    for r in rows:
        extra = {k: v for k, v in r.items() if k not in ("case", "process_s")}
        print(f"{r['case']:<12} whole process {r['process_s']:7.2f} s   " +
              "  ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in extra.items()))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
