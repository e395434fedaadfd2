"""Machine-generated mutants, one module at a time, judged by that module's owner tests alone (issue 32).

Usage::

    pip install -e '.[mutation]'                       # mutmut, pinned
    python benchmarks/mutation_scan.py flycas/measured_kinematics.py
    python benchmarks/mutation_scan.py --list           # the module -> owner tests map
    python benchmarks/mutation_scan.py MODULE... --json scan.json --survivors survivors.txt

The mutants are written by `mutmut <https://mutmut.readthedocs.io>`_ (3.x), not by us: operators, comparisons,
constants, string literals, arguments, return values.  For each module the script copies the repository's tracked
files into a scratch directory, configures mutmut there (``[tool.mutmut]``: that module only, its owner tests of
:data:`OWNERS` only, pytest without xdist) and runs ``mutmut run``; the working tree is never touched.  mutmut runs
each mutant against the owner tests that execute the mutated function (a fork of a process that has collected
them once), so a scan of a module takes minutes, not hours.

A module listed in :data:`SCOPES` is judged on the functions named there (the part of it issue 32 names: the
unit handling of ``params.py``, the checkpoint identity of ``sweep.py``, the exit paths of ``cli.py``); ``--whole``
scans all of it.

The report per module: mutants, killed, survived, timeouts, mutants in code no owner test executes ("no tests"),
and the score ``killed / (mutants - equivalent)`` where *equivalent* are the survivors listed in
:data:`EQUIVALENT` with their reasons.  Every other survivor counts against the score, those judged not worth a
test with their reasons in :data:`UNTESTED`.  Each survivor is printed
with its diff (``--survivors``) and tagged by what it changes:

``message``
    only a string literal inside an error, a warning or a notice (the text a user reads);
``literal``
    only a string literal elsewhere (a key, a name, a format);
``code``
    anything else (an operator, a number, a condition, an argument): a test is missing or the code is dead.

The hand-written catalogue ``benchmarks/mutation.py`` stays: it holds the physics mutants a tool cannot write
(a wrong sign convention, a missing term) and must stay at 100 %.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

OWNERS: dict[str, tuple[str, ...]] = {
    # module: the test files that own it (the tests a maintainer runs first after editing it)
    "flycas/periodic/orbit_continuation.py": ("tests/test_continuation.py", "tests/test_edges.py"),
    "flycas/periodic/bifurcation.py": ("tests/test_continuation.py", "tests/test_edges.py"),
    "flycas/periodic/events.py": ("tests/test_continuation.py", "tests/test_edges.py"),
    "flycas/periodic/curves.py": ("tests/test_continuation.py", "tests/test_edges.py"),
    "flycas/periodic/floquet.py": ("tests/test_floquet.py",),
    "flycas/periodic/diagnostics.py": ("tests/test_reliability.py", "tests/test_floquet.py"),
    "flycas/periodic/tangent.py": ("tests/test_results_data.py", "tests/test_periodic.py"),
    "flycas/periodic/solve.py": ("tests/test_periodic.py", "tests/test_edges.py"),
    "flycas/periodic/system.py": ("tests/test_periodic.py", "tests/test_layering.py"),
    "flycas/control/beat_map.py": ("tests/test_control.py", "tests/test_control3d.py"),
    "flycas/control/controller.py": ("tests/test_control.py",),
    "flycas/energetics.py": ("tests/test_energetics.py",),
    "flycas/measured_kinematics.py": ("tests/test_measured_kinematics.py",),
    "flycas/kinematics_families.py": ("tests/test_kinematics_families.py",),
    "flycas/params.py": ("tests/test_params.py",),
    "flycas/sweep.py": ("tests/test_sweep.py", "tests/test_sweep_code.py"),
    "flycas/cli.py": ("tests/test_cli.py",),
    "flycas/schema.py": ("tests/test_problems.py", "tests/test_equilibrium_problems.py"),
}

SCOPES: dict[str, tuple[str, ...]] = {
    # module: the part of it the scan judges by default (mutmut mutant-name patterns, fnmatch); issue 32 names the
    # unit table of params.py, the checkpoint identity of sweep.py and the exit paths of cli.py, not the whole files.
    # ``--whole`` scans every function.  (mutmut mutates functions only: the literal table SPECS itself is judged by
    # tests/test_params.py's literal internal values and by benchmarks/mutation.py.)
    "flycas/params.py": ("flycas.params.xǁParamSpecǁ*", "flycas.params.x__to_user__*", "flycas.params.x__s__*",
                         "flycas.params.x__default__*", "flycas.params.xǁFlyParamsǁto_dict__*",
                         "flycas.params.xǁFlyParamsǁfrom_dict__*", "flycas.params.xǁFlyParamsǁwith_values__*",
                         "flycas.params.xǁFlyParamsǁget__*"),
    "flycas/sweep.py": ("flycas.sweep.x_sources_digest__*", "flycas.sweep.x__source_digest__*",
                        "flycas.sweep.x_code_identity__*", "flycas.sweep.x__describe_code__*",
                        "flycas.sweep.xǁSweepSpecǁto_dict__*", "flycas.sweep.xǁSweepSpecǁfrom_dict__*",
                        "flycas.sweep.xǁSweepSpecǁdigest__*", "flycas.sweep.x__line__*", "flycas.sweep.x__parse_line__*",
                        "flycas.sweep.x__header__*", "flycas.sweep.x__code_changed__*",
                        "flycas.sweep.x_read_checkpoint__*"),
    "flycas/cli.py": ("flycas.cli.x_main__*", "flycas.cli.x__caused_by_interrupt__*", "flycas.cli.x__check_out__*",
                      "flycas.cli.x__load_kind__*", "flycas.cli.x__one_line_warning__*"),
}

EQUIVALENT: dict[str, str] = {
    # mutmut's mutant name: why no test can tell it from the original (it is left out of the score)
    # flycas/kinematics_families.py
    "flycas.kinematics_families.x_fourier_fit_error__mutmut_21":
        "rfft(exact) without axis=1: NumPy's default axis=-1 is axis 1 of the (3, n_grid) samples",
    "flycas.kinematics_families.x_fourier_fit_error__mutmut_32":
        "irfft(..., n=n_grid) without axis=1: the default axis=-1 is axis 1 of the (3, n_grid // 2 + 1) spectrum",
    "flycas.kinematics_families.x_fourier_fit_error__mutmut_43":
        "irfft(..., n=n_grid) without axis=1: the default axis=-1 is axis 1 of the (3, n_grid // 2 + 1) spectrum",
    "flycas.kinematics_families.x_paper_waveforms__mutmut_16":
        "rfft(samples) without axis=1: the default axis=-1 is axis 1 of the (3, n_fft) samples",
    "flycas.kinematics_families.x_fourier_fit_error__mutmut_78":
        "reshape(-2, 2) for reshape(-1, 2): NumPy (2.x) infers a negative dimension whatever its value, the shape is "
        "the same (n, 2)",
    "flycas.kinematics_families.x_fourier_fit_error__mutmut_95":
        "'if len(c) or True' for an empty series: c has shape (0, 2), so c[:, 0] @ cs + c[:, 1] @ sn is an (n_grid,) "
        "array of zeros, the value of 0 * x",
    "flycas.kinematics_families.x_fourier_fit_error__mutmut_103":
        "'if len(c) or True' for an empty series: the products over the empty harmonic axis are (n_grid,) zeros, the "
        "value of 0 * x",
    "flycas.kinematics_families.x_fourier_fit_error__mutmut_115":
        "'if len(c) or True' for an empty series: the products over the empty harmonic axis are (n_grid,) zeros, the "
        "value of 0 * x",
    "flycas.kinematics_families.x_paper_waveforms__mutmut_30":
        "n > n_fft / 2 - 1 for n > n_fft // 2 - 1: n is an int (FourierKinematics checks it), and for n_fft = 2m + 1 "
        "both read n >= m",
    "flycas.kinematics_families.x_paper_waveforms__mutmut_1":
        "default n_fft 8193 for 8192: the order limit n_fft // 2 - 1 is 4095 for both, and harmonic k's coefficients "
        "differ by rounding (1e-16) and by its aliases n_fft - k >= 4097 (the model fly's decay ~exp(-0.6 k): nil)",
    "flycas.kinematics_families.xǁFourierKinematicsǁangles__mutmut_27":
        "'if n or True' for order 0: fourier_series of no coefficients is 0, so mean + amp * 0 = mean, as mean + 0 * wt "
        "(CasADi folds both products to 0: same value and sparsity)",
    "flycas.kinematics_families.xǁFourierKinematicsǁangles__mutmut_34":
        "mean - 0 * wt for mean + 0 * wt: CasADi folds 0 * wt to 0 (same value and sparsity, numeric or symbolic t)",
}

UNTESTED: dict[str, str] = {
    # mutmut's mutant name: why it survives and is not worth a test (it still counts against the score)
    # flycas/kinematics_families.py
    "flycas.kinematics_families.xǁFourierKinematicsǁ__post_init____mutmut_19":
        "'XX' around '(stroke, deviation, wing pitch)': the test asserts that the message says what each order is; "
        "its exact ends are wording",
}

MUTMUT_CONFIG = """
[tool.mutmut]
source_paths = ["flycas"]
only_mutate = ["{module}"]
pytest_add_cli_args = ["-o", "addopts=", "-p", "no:xdist", "-q", "-x"]
pytest_add_cli_args_test_selection = {tests}
also_copy = {also_copy}
process_isolation = "forkserver"
forkserver_warmup = "import"
preload_modules_file = "mutmut_preload.txt"
"""

PRELOAD = "numpy\nscipy.sparse\nscipy.sparse.linalg\nscipy.linalg\nscipy.optimize\nscipy.integrate\ncasadi\npytest\n"
"""Imported by mutmut's fork server before it forks a mutant's run: third-party modules only.  Not flycas: a run
forked from a process that has run flycas code inherits its in-memory caches (``functools.lru_cache`` of a fit, a
discretisation), so a mutant of a cached function would never execute and would 'survive' -- mutmut's default
(fork from the process that ran the stats) does exactly that."""

_MESSAGE_LINE = re.compile(r"raise |FlycasError\(|warn\(|_notify\(|print\(|log\.\w+\(|message|reason|note")
_STRING = re.compile(r"""(?:[rbuf]{0,2})("([^"\\]|\\.)*"|'([^'\\]|\\.)*')""")


def _data_paths() -> list[str]:
    """What mutmut must copy besides the package's Python files: the package's data directories (mutmut copies
    only ``.py`` files of ``source_paths``) and the repository files the tests read."""
    files = subprocess.run(["git", "ls-files", "flycas"], cwd=ROOT, check=True, capture_output=True, text=True)
    data = sorted({"/".join(f.split("/")[:2]) for f in files.stdout.split() if not f.endswith(".py")})
    return data + ["docs", "problems", "README.md", "benchmarks", "notebooks"]


def _tracked_copy(dest: pathlib.Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True).stdout
    for rel in files.decode().split("\0"):
        if not rel:
            continue
        src = ROOT / rel
        if not (src.is_symlink() or src.is_file()):
            continue  # tracked but deleted in the working tree
        (dest / rel).parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():  # docs/notebooks -> ../notebooks: kept a link, as mutmut copies the tree
            (dest / rel).symlink_to(src.readlink())
        else:
            shutil.copy2(src, dest / rel)


def classify(diff: str) -> str:
    """'message', 'literal' or 'code' (module docstring) for a mutant's unified diff."""
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    if len(minus) != len(plus) or not minus:
        return "code"
    for a, b in zip(minus, plus):
        if _STRING.sub('""', a) != _STRING.sub('""', b):
            return "code"
    return "message" if any(_MESSAGE_LINE.search(a) for a in minus) else "literal"


_REPORT = r"""
import json, sys
from pathlib import Path
from mutmut.mutation.diff_apply import get_diff_for_mutant
from mutmut.stats import status_by_exit_code
meta = json.loads(Path(sys.argv[1]).read_text())
out = {}
for name, code in meta["exit_code_by_key"].items():
    status = status_by_exit_code[code]
    out[name] = {"status": status, "diff": get_diff_for_mutant(name, path=sys.argv[2]) if status != "killed" else ""}
print(json.dumps(out))
"""


def scan(module: str, max_children: int, log: pathlib.Path | None = None, whole: bool = False) -> dict:
    """Run mutmut on ``module`` with its owner tests in a scratch copy; the per-mutant verdicts and the counts.
    Only the functions of :data:`SCOPES` when the module has one, unless ``whole``."""
    scope = () if whole else SCOPES.get(module, ())
    if module not in OWNERS:
        raise SystemExit(f"module {module!r} has no owner tests in OWNERS (benchmarks/mutation_scan.py)")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="flycas-scan-") as tmp:
        work = pathlib.Path(tmp)
        _tracked_copy(work)
        with open(work / "pyproject.toml", "a") as fh:
            fh.write(MUTMUT_CONFIG.format(module=module, tests=json.dumps(list(OWNERS[module])),
                                          also_copy=json.dumps(_data_paths())))
        (work / "mutmut_preload.txt").write_text(PRELOAD)
        env_cache = work / ".flycas-cache"
        env = {**os.environ, "FLYCAS_CACHE_DIR": str(env_cache), "MPLBACKEND": "Agg"}
        r = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(max_children), *scope],
                           cwd=work, env=env, capture_output=True, text=True)
        if log is not None:
            log.write_text(r.stdout[-20000:] + "\n" + r.stderr[-20000:])
        meta = work / "mutants" / (module + ".meta")
        if r.returncode != 0 or not meta.exists():
            tail = (r.stdout + r.stderr).strip().splitlines()[-5:]
            return {"module": module, "error": " | ".join(tail), "seconds": time.perf_counter() - t0}
        rep = subprocess.run([sys.executable, "-c", _REPORT, str(meta), str(work / "mutants" / module)], cwd=work,
                             env=env, capture_output=True, text=True, check=True)
        mutants = json.loads(rep.stdout)
    if scope:
        mutants = {k: m for k, m in mutants.items() if any(fnmatch.fnmatchcase(k, pat) for pat in scope)}
    for name, m in mutants.items():
        if m["status"] == "survived":
            m["kind"] = "equivalent" if name in EQUIVALENT else classify(m["diff"])
            if name in EQUIVALENT or name in UNTESTED:
                m["reason"] = EQUIVALENT.get(name) or UNTESTED[name]
    counts: dict[str, int] = {}
    for m in mutants.values():
        key = m["status"] if m["status"] != "survived" else f"survived:{m['kind']}"
        counts[key] = counts.get(key, 0) + 1
    n_eq = counts.get("survived:equivalent", 0)
    score = counts.get("killed", 0) / max(len(mutants) - n_eq, 1)
    return {"module": module + (" (scoped)" if scope else ""), "tests": list(OWNERS[module]),
            "mutants": len(mutants), "counts": counts,
            "score": score, "seconds": time.perf_counter() - t0, "verdicts": mutants}


def table(rows: list[dict]) -> str:
    head = ("| module | owner tests | mutants | killed | survived (code / literal / message) | timeout | "
            "no tests | equivalent | score |\n|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"| `{r['module']}` | — | error: {r['error'][:80]} | | | | | | |")
            continue
        c = r["counts"]
        surv = [c.get(f"survived:{k}", 0) for k in ("code", "literal", "message")]
        lines.append(f"| `{r['module']}` | {', '.join(pathlib.Path(t).name for t in r['tests'])} | {r['mutants']} | "
                     f"{c.get('killed', 0)} | {sum(surv)} ({surv[0]} / {surv[1]} / {surv[2]}) | "
                     f"{c.get('timeout', 0)} | {c.get('no tests', 0)} | {c.get('survived:equivalent', 0)} | "
                     f"{100 * r['score']:.0f} % |")
    return "\n".join(lines)


def _write(rows: list[dict], json_path: str | None, survivors_path: str | None) -> None:
    if json_path:
        pathlib.Path(json_path).write_text(json.dumps(rows, indent=1))
    if survivors_path:
        with open(survivors_path, "w") as fh:
            for r in rows:
                for name, m in sorted(r.get("verdicts", {}).items()):
                    if m["status"] != "killed":
                        why = f"\nreason: {m['reason']}" if m.get("reason") else ""
                        fh.write(f"## {name}: {m['status']} {m.get('kind', '')}{why}\n{m['diff']}\n\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", help="modules to scan (paths as in OWNERS; default: all)")
    ap.add_argument("--list", action="store_true", help="print the module -> owner tests map and exit")
    ap.add_argument("--max-children", type=int, default=2, help="parallel mutant runs (default 2)")
    ap.add_argument("--json", help="write every verdict (with the survivors' diffs) to this file")
    ap.add_argument("--survivors", help="write the survivors' diffs, by kind, to this text file")
    ap.add_argument("--log-dir", help="keep mutmut's output per module in this directory")
    ap.add_argument("--whole", action="store_true", help="every function of the modules, not their SCOPES")
    args = ap.parse_args(argv)
    if args.list:
        for mod, tests in OWNERS.items():
            print(f"{mod:42s} {' '.join(tests)}")
        return 0
    try:
        import mutmut  # noqa: F401
    except ImportError:
        print("mutation_scan: mutmut is not installed (pip install -e '.[mutation]')", file=sys.stderr)
        return 2
    modules = args.modules or list(OWNERS)
    unknown = [m for m in modules if m not in OWNERS]
    if unknown:
        print(f"mutation_scan: no owner tests for {unknown} (see --list)", file=sys.stderr)
        return 2
    rows = []
    for mod in modules:
        log = pathlib.Path(args.log_dir) / (mod.replace("/", "_") + ".log") if args.log_dir else None
        if log is not None:
            log.parent.mkdir(parents=True, exist_ok=True)
        r = scan(mod, args.max_children, log, whole=args.whole)
        rows.append(r)
        print(f"{mod}: " + (f"error {r['error']}" if "error" in r else
                            f"{r['counts'].get('killed', 0)} of {r['mutants']} killed, score {100 * r['score']:.0f} %"
                            f" ({r['seconds']:.0f} s)"), flush=True)
        _write(rows, args.json, args.survivors)  # after every module: an interrupted scan keeps what it finished
    print()
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
