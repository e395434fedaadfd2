"""Machine-generated mutants, one module at a time, judged by that module's owner tests alone (issue 32).

Usage::

    pip install -e '.[mutation]'                       # mutmut, pinned
    python benchmarks/mutation_scan.py flycas/measured_kinematics.py
    python benchmarks/mutation_scan.py --list           # the module -> owner tests map
    python benchmarks/mutation_scan.py MODULE... --json scan.json --survivors survivors.txt
    python benchmarks/mutation_scan.py flycas/periodic/orbit_continuation.py --sample 150 --seed 1 --save-meta oc.meta
    python benchmarks/mutation_scan.py flycas/periodic/orbit_continuation.py --sample 150 --seed 1 --resume oc.meta
    python benchmarks/mutation_scan.py MODULE --rerun NAME... --tests tests/test_new.py   # survivors vs new tests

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

mutmut runs a mutant against the tests it saw call the mutated function; a module-scoped fixture (a branch built
once, checked by ten tests) runs inside the first test that uses it, so the others are not attributed to the
functions it called.  Every survivor and every mutant without tests is therefore run once more against all the owner
tests (:func:`_rerun`; ``--no-rerun`` skips it), and a kill there counts ("on the rerun" in the report).

``--sample N`` judges N mutants drawn at random from a module's (scoped) mutants: for the modules whose owner tests
run continuations (a surviving mutant costs minutes) a complete scan takes hours on two cores, and the score of a
random sample estimates the module's score with a 95 % interval (Wilson), printed with it.  A sampled row says so.

The hand-written catalogue ``benchmarks/mutation.py`` stays: it holds the physics mutants a tool cannot write
(a wrong sign convention, a missing term) and must stay at 100 %.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import fnmatch
import json
import math
import os
import pathlib
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

OWNERS: dict[str, tuple[str, ...]] = {
    # module: the test files that own it (the tests a maintainer runs first after editing it)
    "flycas/periodic/orbit_continuation.py": ("tests/test_continuation_options.py", "tests/test_landing.py",
                                              "tests/test_branch_data.py",
                                              "tests/test_continuation.py", "tests/test_edges.py"),
    # the test functions and the counting, on given multipliers (the branches of test_continuation.py and
    # test_edges.py exercise them too, at a minute per surviving mutant)
    "flycas/periodic/bifurcation.py": ("tests/test_bifurcation_functions.py",),
    "flycas/periodic/events.py": ("tests/test_bifurcation_functions.py",),
    "flycas/periodic/curves.py": ("tests/test_continuation.py", "tests/test_edges.py"),
    "flycas/periodic/floquet.py": ("tests/test_floquet.py",),
    "flycas/periodic/diagnostics.py": ("tests/test_periodic.py",),  # liouville_check, PeriodicSolution.liouville
    "flycas/periodic/tangent.py": ("tests/test_results_data.py", "tests/test_periodic.py"),
    "flycas/periodic/solve.py": ("tests/test_solve_rules.py", "tests/test_solution_data.py",
                                 "tests/test_solve_bounds.py", "tests/test_periodic.py", "tests/test_edges.py"),
    # the chord functions, the unknowns' rebuild, the inputs, the Poincare section (test_system.py); the eigen and
    # Jordan extensions on the analytic Neimark-Sacker and fold curves, with and without state scales (node ids: two
    # tests of test_continuation.py, a few seconds)
    "flycas/periodic/system.py": ("tests/test_system.py", "tests/test_periodic.py",
                                  "tests/test_continuation.py::"
                                  "test_neimark_sacker_point_and_curve_of_a_small_model_are_analytic",
                                  "tests/test_continuation.py::"
                                  "test_fold_curve_of_a_non_isochronous_normal_form_is_analytic"),
    "flycas/control/beat_map.py": ("tests/test_control.py", "tests/test_control3d.py"),
    "flycas/control/controller.py": ("tests/test_control.py",),
    # the augmented matrix against hand-built matrices and the law stepped directly, the orbit plumbing on one coarse
    # orbit (seconds); the cross-checks against the nonlinear fly are test_control.py's and test_control3d.py's
    # (a minute and more per surviving mutant)
    "flycas/control/closed_loop.py": ("tests/test_closed_loop.py",),
    "flycas/control/pause.py": ("tests/test_pause.py",),
    # the nonlinear closed loop's bookkeeping on a stand-in plant, its refusals and failures, against the closed-loop
    # matrix and the orbit (seconds)
    "flycas/control/simulation.py": ("tests/test_control_simulation.py",),
    "flycas/control/simulation3d.py": ("tests/test_control_simulation.py",),
    "flycas/control/plots.py": ("tests/test_control_plots.py",),  # the figures' artists against their inputs
    # the 3-D actuators, beat map and closed loop on hand-made inputs and against the longitudinal ones and laws
    # stepped by hand (test_control3d_units.py); the physics cross-checks are test_control3d.py's
    **dict.fromkeys(["flycas/control/actuators3d.py", "flycas/control/beat_map3d.py", "flycas/control/closed_loop3d.py"],
                    ("tests/test_control3d_units.py", "tests/test_control3d.py")),
    # the measures, maps, regions, optimiser and latency bisection on hand-made beat maps and objectives, and on the
    # ascent fixture against eigenvalues, modal responses and brute-force grids (seconds)
    "flycas/control/design.py": ("tests/test_control_design.py",),
    "flycas/control/actuators.py": ("tests/test_actuators.py", "tests/test_control.py", "tests/test_control3d.py"),
    "flycas/energetics.py": ("tests/test_energetics.py",),
    "flycas/measured_kinematics.py": ("tests/test_measured_kinematics.py",),
    "flycas/kinematics_families.py": ("tests/test_kinematics_families.py",),
    "flycas/params.py": ("tests/test_params.py",),
    # the checkpoint identity (SCOPES), on hand-made checkpoints: no orbit solved (test_sweep.py and
    # test_sweep_code.py run real sweeps, 40 s and more, at minutes per surviving mutant)
    "flycas/sweep.py": ("tests/test_sweep_identity.py",),
    "flycas/cli.py": ("tests/test_cli_exits.py",),  # the exit paths (SCOPES); the commands are test_cli.py's
    "flycas/schema.py": ("tests/test_schema.py", "tests/test_problems.py", "tests/test_equilibrium_problems.py"),
}

_SLOW_EDGES = (
    "tests/test_edges.py::test_canard_explosion_planar_counts_and_liouville",  # 72 s
    "tests/test_edges.py::test_relaxation_mu100_by_simulation_meets_its_tolerance",  # 23 s
    "tests/test_edges.py::test_relaxation_mu10_from_a_circle_meets_its_tolerance",  # a 15 s fixture
    "tests/test_edges.py::test_relaxation_error_estimate_is_the_size_of_the_actual_error",  # the same fixture
)
_SLOW_FLY = (
    # the model fly's Neimark-Sacker point and curve (a 6 s fixture and 4 s): the engine on the fly, which the small
    # models of the same file cover
    "tests/test_continuation.py::test_fly_neimark_sacker_at_70deg_agrees_with_the_sweep",
    "tests/test_continuation.py::test_fly_neimark_sacker_curve_through_sweep_crossings",
)

LEFT_OUT: dict[str, tuple[str, ...]] = {
    # module: owner tests (pytest node ids) the scan deselects because one run of them costs more than a minute;
    # a survivor is run against every remaining owner test, so leaving tests out can only lower the score (the
    # module's row is then a lower bound, marked "lower bound" in the report)
    **{m: _SLOW_EDGES + (_SLOW_FLY if m != "flycas/periodic/solve.py" else ())
       for m in ("flycas/periodic/orbit_continuation.py", "flycas/periodic/curves.py", "flycas/periodic/solve.py")},
}

SCOPES: dict[str, tuple[str, ...]] = {
    # module: the part of it the scan judges by default (mutmut mutant-name patterns, fnmatch); issue 32 names the
    # unit table of params.py, the checkpoint identity of sweep.py and the exit paths of cli.py, not the whole files.
    # ``--whole`` scans every function.  mutmut mutates functions and switches a mutant on per test run, after the
    # package is imported: the literal table SPECS, and ``_s`` and ``_default`` which build it and the dataclass
    # defaults at import, are out of its reach -- they are judged by tests/test_params.py's literal internal values
    # and by benchmarks/mutation.py.
    "flycas/params.py": ("flycas.params.xǁParamSpecǁ*", "flycas.params.x__to_user__*",
                         "flycas.params.xǁFlyParamsǁto_dict__*",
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
    # flycas/control/controller.py: all but ``_c``, which builds the table CONTROLLER_SPECS at import (out of mutmut's
    # reach, like params.py's ``_s``); the table's ranges and defaults are judged by tests/test_control.py
    # (test_controller_refuses_what_it_cannot_act_on_and_says_the_remedy, test_documented_ranges_are_closed_where_the_
    # docstring_says) and benchmarks/mutation.py
    "flycas/control/controller.py": ("flycas.control.controller.xǁControllerǁ*", "flycas.control.controller.x__timing__*",
                                     "flycas.control.controller.x_controller_spec__*",
                                     "flycas.control.controller.x_is_controller_parameter__*"),
}

EQUIVALENT: dict[str, str] = {
    # mutmut's mutant name: why no test can tell it from the original (it is left out of the score)
    # flycas/sweep.py
    "flycas.sweep.x_sources_digest__mutmut_19": "another separator between a path and its bytes: the digest is "
    "only ever compared with digests of the same function, and any unambiguous framing identifies the sources",
    "flycas.sweep.x_sources_digest__mutmut_20": "another separator after a file's bytes (as __mutmut_19)",
    # flycas/params.py
    "flycas.params.x__to_user__mutmut_4": "rounding also for scale 1.0 (skipped only for a scale of 2.0, which no "
    "parameter has): a rounded scale-1 value is kept only when it equals the value, so the result is the same",
    "flycas.params.xǁFlyParamsǁfrom_dict__mutmut_21": "Waveforms.zeros((0, 0, 0)) also without coefficients: it is "
    "the default Waveforms() (empty series), so FlyParams(waveform=Waveforms.zeros(orders)) == FlyParams()",
    "flycas.params.xǁFlyParamsǁwith_values__mutmut_33": "dataclasses.replace(group) with no changes also for an "
    "unchanged group: an equal frozen copy (validated again), so the FlyParams compare equal",
    "flycas.params.xǁFlyParamsǁwith_values__mutmut_47": "waveform.replaced({}) also without coefficients: it returns "
    "an equal Waveforms (no series changed)",
    # flycas/cli.py
    "flycas.cli.x_main__mutmut_19": "getattr(args, 'command') without a default: the subparsers' dest='command' is "
    "always set (None without a subcommand), so the default is never used",
    # flycas/measured_kinematics.py
    "flycas.measured_kinematics.x__extrema__mutmut_4":
        "n == 0 returning (1, 0): the amplitude 0.5 (0 - 1) < 0 is below CONSTANT_AMPLITUDE, so _fit takes the "
        "constant branch (order 0, amplitude 0, empty series) exactly as for (0, 0)",
    "flycas.measured_kinematics.x__extrema__mutmut_48":
        "a 9th Newton step: Newton starts within one seed-grid cell (pi / (32 n)) of the stationary point and has "
        "converged to round-off in 8 steps, where f is stationary",
    "flycas.measured_kinematics.x__extrema__mutmut_83":
        "the step guard never binds (below): a first Newton step is at most one seed-grid cell, 0.051 / n measured on"
        " 6000 random, square-wave and flat-spectrum series of orders 1-69, against pi / (4 n) = 0.785 / n",
    "flycas.measured_kinematics.x__extrema__mutmut_84":
        "the step guard pi / (4 n) made pi (4 n), looser: it never binds (a first Newton step is at most one "
        "seed-grid cell, <= 0.051 / n on 6000 random series of orders 1-69), so neither does the looser one",
    "flycas.measured_kinematics.x__extrema__mutmut_85":
        "the step guard pi / (4 n) made pi n / 4 (no tighter for n >= 1): it never binds (a first Newton step is at "
        "most one seed-grid cell, <= 0.051 / n on 6000 random series)",
    "flycas.measured_kinematics.x__extrema__mutmut_86":
        "the step guard pi / (4 n) made pi / (5 n) = 0.63 / n: a Newton step is at most one seed-grid cell, <= 0.051 "
        "/ n (6000 random, square-wave and flat-spectrum series of orders 1-69), so it never binds",
    "flycas.measured_kinematics.x__extrema__mutmut_87":
        "the guard's break made a return: the guard never binds (a Newton step is at most one seed-grid cell, <= "
        "0.051 / n on 6000 random series, against pi / (4 n)), so the return is never reached",
    "flycas.measured_kinematics.x__radians_hint__mutmut_17":
        "warnings.warn(msg, None) warns with the default category, UserWarning",
    "flycas.measured_kinematics.x__radians_hint__mutmut_20":
        "warnings.warn(msg, stacklevel=3) warns with the default category, UserWarning",
    "flycas.measured_kinematics.x__read_table__mutmut_73":
        "np.array(rows, dtype=None): every cell went through float(), so NumPy infers float64 anyway",
    "flycas.measured_kinematics.x__read_table__mutmut_75":
        "np.array(rows): every cell went through float(), so NumPy infers float64 anyway",
    "flycas.measured_kinematics.x__read_table__mutmut_193":
        "len(phase) >= 1 for > 1: the branch is reached only when phase[-1] - phase[0] >= 1, which needs at least 2 "
        "samples",
    "flycas.measured_kinematics.x__tail_estimate__mutmut_76":
        "400 tail terms instead of 399: the added term is <= (n + 400)^2 0.9^399 / (n + 1)^2 < 3e-14 of the sum (r is"
        " clamped to <= 0.9), below the sum's round-off",
    "flycas.measured_kinematics.x__tail_estimate__mutmut_94":
        "a 4th tail term in the tuple: _fit reads only the first three (angle, rate, acceleration)",
    "flycas.measured_kinematics.x_parse_measured_kinematics__mutmut_33":
        "the message of a ValueError MeasuredKinematics(...) cannot raise: a frozen dataclass without validation, "
        "every field built by _fit (whose own errors are FlycasError raised outside this try)",
    # flycas/energetics.py
    **dict.fromkeys([f"flycas.energetics.x_{f}__mutmut_{i}" for f, ii in (
        ("orbit_energetics", (3, 5, 7, 9, 11, 13)), ("pitch_energetics", (3, 5, 7, 9, 11, 13)),
        ("is_uniform", (3, 5, 7, 9)), ("mean_pitch_deg", (4, 6, 8, 10)), ("mean_positive_part", (3, 5)),
        ("_positive_means", (21, 23))) for i in ii],
        "np.asarray without dtype=float: the samples are real arrays, and every consumer (the CasADi call, @, "
        "np.allclose, np.fft) converts integers to float64 itself"),
    **dict.fromkeys(["flycas.energetics.x_orbit_energetics__mutmut_32",
                     "flycas.energetics.x_pitch_energetics__mutmut_31",
                     "flycas.energetics.x__positive_means__mutmut_38"],
                    "reshape(-1) for reshape(1, -1): CasADi transposes a 1-D phase vector to the mapped function's "
                    "1 x n input itself"),
    **dict.fromkeys([f"flycas.energetics.x_{f}__mutmut_{i}" for f, ii in (
        ("orbit_energetics", (36, 46)), ("pitch_energetics", (35, 45)), ("_positive_means", (43, 61))) for i in ii],
        "reshape with -2 for -1: numpy reads any negative dimension as the inferred one, the same shape"),
    "flycas.energetics.x_orbit_energetics__mutmut_60": (
        "_positive_means(None, ...): its first parameter f is never used (it maps its own power function)"),
    "flycas.energetics.x_orbit_energetics__mutmut_64": (
        "_positive_means(..., S=None, ...): its parameter S is never used (the resampled states come from uniform)"),
    "flycas.energetics.x_mean_positive_part__mutmut_15": "float('NAN') is NaN: Python parses it case-insensitively",
    **dict.fromkeys([f"flycas.energetics.x_mean_positive_part__mutmut_{i}" for i in (47, 49, 50)],
                    "the spectrum's allocated length: np.fft.irfft(x, m) crops or zero-pads x to m // 2 + 1 "
                    "entries, and the n // 2 + 1 coefficients fit in every variant"),
    "flycas.energetics.x_mean_positive_part__mutmut_86": (
        "grid >= 0 for grid > 0: differs only where a grid value is exactly 0, and the root taken is then that "
        "grid point either way (an end of the adjacent bracket)"),
    "flycas.energetics.x_mean_positive_part__mutmut_113": (
        "(flo == 0 and fhi == 0) or same-sign: with one end exactly 0 and opposite signs brentq returns that end "
        "(scipy returns a bracket end where f is exactly 0), the root the round-off branch takes"),
    **dict.fromkeys([f"flycas.energetics.x_mean_positive_part__mutmut_{i}" for i in (118, 121)],
                    ">= for > in the sign comparison: reached only when flo != 0 and fhi != 0 (the first two "
                    "clauses short-circuit), where they agree"),
    **dict.fromkeys([f"flycas.energetics.x_mean_positive_part__mutmut_{i}" for i in (61, 63)],
                    "irfft(spectrum) without its length: the default 2 (len - 1) = 2 (m // 2) is m, m = 8 n even"),
    "flycas.energetics.x_mean_positive_part__mutmut_137": (
        "brentq's default xtol 2e-12 for 1e-15: the arc integral is stationary at a root (p = 0 there), so a root "
        "off by 2e-12 moves it by ~ |p'| 4e-24, below round-off"),
    "flycas.energetics.x_mean_positive_part__mutmut_153": (
        "roots[i - 1] for roots[i + 1]: each rising root then integrates the negative arc before it (the first or "
        "the last one adding the mean), and c_0 + sum |negative arcs| = sum positive arcs: the same integral"),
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
    # flycas/periodic/floquet.py
    **dict.fromkeys(["flycas.periodic.floquet.x_multipliers__mutmut_7", "flycas.periodic.floquet.x_multipliers__mutmut_9",
                     "flycas.periodic.floquet.x_trivial_index__mutmut_5", "flycas.periodic.floquet.x_trivial_index__mutmut_7",
                     "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_7",
                     "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_9",
                     "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_15",
                     "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_17"],
                    "np.asarray without dtype=float: real factors and flows are real arrays, and every consumer "
                    "(matmul with the float identity, slogdet, eig, the float copy for SLICOT, division by a norm) "
                    "promotes integers to float64 itself"),
    "flycas.periodic.floquet.x_trivial_index__mutmut_30": (
        "|v.d| / (|v| / |d|) for |v.d| / (|v| |d|): every candidate's alignment is multiplied by the same |d|^2 > 0, so "
        "the argmax is the same (the 1e-300 floor binds only for a zero eigenvector or flow)"),
    "flycas.periodic.floquet.x__householders__mutmut_13": (
        "U[:, 0] += 1 (u = v + e_1): the reflection's first column is -v / |v| and its complement another orthonormal "
        "basis; a_k keeps its sign (both ends flip), the blocks D_k are similar (same multipliers) and |c_k|_2 is "
        "basis-independent; the trivial eigenvector is set from the flow itself"),
    "flycas.periodic.floquet.x__householders__mutmut_24": "einsum with upper-case labels: the same contraction",
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_12": (
        "shape[1] for shape[0]: the same for square factors; non-square ones fail in the same matmul either way"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_61": (
        "no transpose of Q_{k+1}: a Householder reflection is symmetric (the identity too)"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_109": (
        "the deflated multipliers also computed for n = 2: the planar branch then overwrites nontriv and log_nt"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_170": "complex(x, ) is complex(x, 0.0)",
    **dict.fromkeys([f"flycas.periodic.floquet.x_autonomous_multipliers__mutmut_{i}" for i in (185, 187, 230, 232)],
                    "the nontrivial multipliers without dtype=complex: np.r_ with the complex trivial multiplier makes "
                    "the array complex"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_189": (
        "sign_det / copysign(1, x) for sign_det * copysign(1, x): dividing by +-1 is multiplying by it"),
    **dict.fromkeys([f"flycas.periodic.floquet.x__schur_eigenvalues__mutmut_{i}" for i in (76, 78)],
                    "np.triu of a float 0/1 mask instead of a boolean one: np.where reads nonzero as True"),
    # flycas/periodic/bifurcation.py
    **dict.fromkeys([f"flycas.periodic.bifurcation.x_{f}__mutmut_{i}" for f, i in (
        ("indicators", 14), ("indicators", 23), ("ns_test", 15), ("critical_multipliers", 36))],
        "float('NAN') is NaN: Python parses it case-insensitively"),
    **dict.fromkeys([f"flycas.periodic.bifurcation.x_indicators__mutmut_{i}" for i in (27, 42, 64)],
                    "the product also for no multipliers: np.prod of an empty array is 1.0, the value given"),
    **dict.fromkeys(["flycas.periodic.bifurcation.x__split__mutmut_3", "flycas.periodic.bifurcation.x__split__mutmut_5"],
                    "np.asarray(mu) without dtype=complex: a real array's .imag is zeros, and every test value is the "
                    "same for real or complex storage"),
    "flycas.periodic.bifurcation.x_indicators__mutmut_56": (
        "imag >= 0 for imag > 0 among non-real multipliers: a non-real one has |Im| > REAL_TOL (1 + |mu|) > 0"),
    "flycas.periodic.bifurcation.x_ns_test__mutmut_6": (
        "imag >= 0 for imag > 0 among non-real multipliers: a non-real one has |Im| > REAL_TOL (1 + |mu|) > 0"),
    "flycas.periodic.bifurcation.x_critical_multipliers__mutmut_26": (
        "imag >= 0 for imag > 0 among non-real multipliers: a non-real one has |Im| > REAL_TOL (1 + |mu|) > 0"),
    # flycas/periodic/events.py
    **dict.fromkeys(["flycas.periodic.events.x_bordered_determinant__mutmut_3",
                     "flycas.periodic.events.x_bordered_determinant__mutmut_5"],
                    "np.asarray(U.diagonal()) without dtype=float: SuperLU's diagonal is float64 already"),
    "flycas.periodic.events.x_bordered_determinant__mutmut_19": (
        "parity / parity for parity * parity: dividing by +-1 is multiplying by it"),
    **dict.fromkeys(["flycas.periodic.events.x__parity__mutmut_11", "flycas.periodic.events.x__parity__mutmut_22"],
                    "n + c for n - c (or c counted down): the parity of n + c is the parity of n - c"),
    "flycas.periodic.events.x_bordered_determinant__mutmut_18": (
        "dividing by prod sign(d) = +-1 (no zero pivot reaches it) is multiplying by it"),
    **dict.fromkeys([f"flycas.periodic.events.x_crossings__mutmut_{i}" for i in (3, 5, 7, 9)],
                    "np.asarray without dtype=complex: a real array's .imag is 0 and every comparison is the same"),
    "flycas.periodic.events.x_crossings__mutmut_112": (
        "|mu_b| >= 1 for > 1 at a crossing: a crossing has (|mu_a| - 1)(|mu_b| - 1) < 0, so |mu_b| != 1"),
    "flycas.periodic.events.x_crossings__mutmut_50": (
        "imag > 0 for >= 0 for a non-real mu_a (|Im| > REAL_TOL (1 + |mu|) > 0); a real one passes by _real"),
    "flycas.periodic.events.x_crossings__mutmut_81": (
        "Re > 0 for Re >= 0 for a real multiplier crossing the circle: Re = 0 would be mu = 0, inside it"),
    "flycas.periodic.events.x_crossings__mutmut_92": (
        "imag <= 0 for imag < 0 for a non-real multiplier: its imaginary part is nonzero"),
    # flycas/control/beat_map.py (the functions the first scans did not reach)
    **dict.fromkeys(["flycas.control.beat_map.x_beat_steps__mutmut_3", "flycas.control.beat_map.x_beat_steps__mutmut_5"],
                    "a break at the beat's own start (theta_m = 0): rk4.span_steps splits nothing there and reports it "
                    "at step 0, so n1 = 0 and the steps are those without a break"),
    **dict.fromkeys([f"flycas.control.beat_map.x_checked_beat__mutmut_{i}" for i in (9, 11, 29, 31)],
                    "np.asarray / np.array without dtype=float of phases and pause values that are Python or NumPy "
                    "floats already: float64 either way"),
    # flycas/periodic/tangent.py
    **dict.fromkeys(["flycas.periodic.tangent.xǁBranchTangentǁstep_along__mutmut_5",
                     "flycas.periodic.tangent.xǁBranchTangentǁstep_along__mutmut_7"],
                    "np.asarray(p_new) without dtype=float: the difference with the float array p is float64"),
    # flycas/periodic/diagnostics.py
    **dict.fromkeys([f"flycas.periodic.diagnostics.x_{f}__mutmut_{i}" for f, ii in (
        ("liouville_check", (13, 14, 16, 17, 22, 23, 25, 26, 56, 57)),
        ("trace_integral", (11, 12, 14, 15, 20, 21, 23, 24, 32, 33))) for i in ii],
        "the display name of a CasADi symbol, function or integrator: expressions refer to symbols by identity, "
        "and the name is never read"),
    "flycas.periodic.diagnostics.x_trace_integral__mutmut_62": (
        "np.reshape(tau, None) keeps the 1-D array; CasADi transposes a vector to the mapped function's 1 x n input"),
    **dict.fromkeys(["flycas.periodic.diagnostics.x_trace_integral__mutmut_67",
                     "flycas.periodic.diagnostics.x_trace_integral__mutmut_77"],
                    "reshape with -2 for -1: numpy reads any negative dimension as the inferred one, the same shape"),
    **dict.fromkeys([f"flycas.periodic.floquet.x__schur_eigenvalues__mutmut_{i}" for i in (101, 103)],
                    "a lower-case option letter for SLICOT MB03WD: Fortran compares them with LSAME, case-insensitive"),
    **dict.fromkeys([f"flycas.periodic.floquet.x__schur_eigenvalues__mutmut_{i}" for i in (11, 54)],
                    "order='f' for order='F': numpy reads the order letter case-insensitively"),
    **dict.fromkeys([f"flycas.periodic.floquet.x__schur_eigenvalues__mutmut_{i}" for i in (7, 9, 50, 52)],
                    "a C-ordered array for SLICOT: slycot's f2py wrappers copy it into Fortran order"),
    **dict.fromkeys([f"flycas.periodic.floquet.x__schur_eigenvalues__mutmut_{i}" for i in (107, 109)],
                    "np.asarray(w) without dtype=complex: MB03WD's eigenvalues come back complex already"),
    **dict.fromkeys(["flycas.periodic.floquet.x__schur_eigenvalues__mutmut_3", "flycas.periodic.floquet.x_monodromy__mutmut_3"],
                    "shape[1] for shape[0]: the factors are square (multipliers() refuses any other)"),
    "flycas.periodic.floquet.x__schur_eigenvalues__mutmut_47": (
        "MB03VY with ILO = 2: its orthogonal factors Q are passed to MB03WD with COMPZ = 'N', which does not "
        "reference them"),
    "flycas.periodic.floquet.x__schur_eigenvalues__mutmut_64": (
        "p >= 1 for p > 1: with one factor H[:, :, 1:] is empty and the assignment a no-op"),
    # flycas/control/controller.py
    **dict.fromkeys([f"flycas.control.controller.x__timing__mutmut_{i}" for i in (18, 19, 21, 22)],
                    "the sensing offset's clamp (at 1 + 1e-12 or 2 - 1e-12 for 1 - 1e-12; its body setting None or 1.0 "
                    "for 0.0): the clamp never binds, mutated or not. After the "
                    "snap of L to an integer within 1e-12, offset = frac(-L) is 0.0 for an integer L, n - L <= 0.5 "
                    "for L < n = round(L), and fl(1 - f) with f = L - n > 1e-12 for L > n, which monotone rounding "
                    "keeps <= fl(1 - 1e-12)"),
    **dict.fromkeys([f"flycas.control.controller.xǁControllerǁlaw__mutmut_{i}" for i in (17, 23, 24, 25, 26)],
                    "the pause's centre and half-width of a law whose actuator is not the pause: read by nothing (the "
                    "actuated families read them for 'pause' only, actuators.py; checked_beat checks them for 'pause' "
                    "only; the simulations use pause_limits_ms's range for 'pause' only)"),
    # flycas/control/beat_map.py
    "flycas.control.beat_map.x_linearise_beat__mutmut_58":
        "carry_to's step map built with n1 = 1 instead of 0: only the unused s_mid output changes (step_map returns "
        "s_end, output 0; carry_to calls it with at least one step)",
    "flycas.control.beat_map.x_linearise_beat__mutmut_59":
        "carry_to's step map at actuation phase 1.0 instead of 0.0: the actuator is at rest (u = 0, 0), so the command "
        "u_prev + (u_cur - u_prev) step(s) is 0 at every phase and the pause's warp t - 0 b is t: the phase is unread",
    # flycas/periodic/system.py
    **dict.fromkeys([f"flycas.periodic.system.xǁSystemInputsǁto_dict__mutmut_{i}" for i in (1, 5, 6, 7)],
                    "T_scale through np.asarray(v, dtype=float).tolist() instead of float(v): for a scalar that is "
                    "the same Python float"),
    "flycas.periodic.system.xǁPeriodicSystemǁ__init____mutmut_133": "a CasADi symbol's display name ('qref')",
    **dict.fromkeys([f"flycas.periodic.system.xǁPeriodicSystemǁ_chain_rule__mutmut_{i}"
                     for i in (55, 72, 139, 143, 149, 158)],
                    "a CasADi symbol's or Function's display name in the chain rule's graph"),
    "flycas.periodic.system.xǁPeriodicSystemǁ__init____mutmut_221": (
        "the running sums' Function built also when there are none (ni = 0): unknowns() calls it only if ni"),
    "flycas.periodic.system.xǁPeriodicSystemǁfrom_y__mutmut_5": (
        "y without dtype=float: it is only sliced, and unknowns() converts w, the period and z to float itself"),
    "flycas.periodic.system.xǁPeriodicSystemǁjacobian_nz_from_fj__mutmut_53": (
        "FJ's nonzeros without dtype=float: they come from a CasADi DM (float64), and are only indexed"),
    "flycas.periodic.system.xǁPeriodicSystemǁphase_reference__mutmut_92": (
        "the time argument 1.0 for 0.0 of f in the Poincare reference: a phase condition exists only for an "
        "autonomous ODE (periodic_system drops it for a forced one), whose f does not read t"),
    "flycas.periodic.system.xǁPeriodicSystemǁ_equations__mutmut_79": (
        "ca.reshape(..., -2, 1) for (..., -1, 1): CasADi infers any negative dimension (the same 12 x 1 from 3 x 4)"),
    # flycas/periodic/curves.py
    **dict.fromkeys(["flycas.periodic.curves.x_switch_period_doubling__mutmut_110",
                     "flycas.periodic.curves.x_continue_bifurcation__mutmut_134"],
                    "the period scale of a forced ODE (2 T or 2.0 for 1.0): a forced system has no period unknown, "
                    "and T_scale is read only for autonomous ones (Track.period, the system's globals, the Jordan "
                    "start)"),
    "flycas.periodic.curves.x_switch_period_doubling__mutmut_155": (
        "np.asarray(sol.w) without dtype=float: a solution's w is a float64 array already"),
    "flycas.periodic.curves.x_switch_period_doubling__mutmut_279": (
        "the secant orientation multiplied by its norm instead of divided: Track.point reads only the sign of "
        "orient . W t"),
    "flycas.periodic.curves.x__propagate__mutmut_5": (
        "v0 without dtype=complex: the eigen start's eigenvector is complex already, and the switch's real v0 "
        "propagates to the same real values (of which it takes the real part)"),
    "flycas.periodic.curves.x_continue_bifurcation__mutmut_277": "detect=() dropped: run_track's default is ()",
    # flycas/periodic/orbit_continuation.py
    "flycas.periodic.orbit_continuation.xǁTrackǁremeshed__mutmut_61": (
        "weights / t for weights * t in the inputs of remeshed's first from_y: that call only rebuilds the unknowns, "
        "whose running sums (the integral conditions) do not involve the tangent row; the inputs the corrector "
        "uses are built again afterwards, unchanged"),
    "flycas.periodic.orbit_continuation.x__homoclinic__mutmut_142": (
        "<= 1e-10 for < 1e-10 on the equilibrium's residual: they differ only at exactly 1e-10"),
    # flycas/periodic/solve.py
    "flycas.periodic.solve.xǁPeriodicSolutionǁ__getstate____mutmut_8": (
        "(wanted and not computed) or success for (wanted and not computed and success): the two differ only for a "
        "solution whose success was revoked after its estimate was wanted (accuracy not reached, a rejected cover), "
        "whose estimate is then computed when it is pickled instead of when first asked for -- the same values"),
    "flycas.periodic.solve.x_solve_on_mesh__mutmut_162": "_bounds_arrays(None, ...): its ode argument is never read",
    "flycas.periodic.solve.x_solve_on_mesh__mutmut_176": (
        "the guess's amplitude computed for a forced orbit too: finish reads it only for autonomous ones (the "
        "equilibrium guard)"),
    "flycas.periodic.solve.x_adaptive_solve__mutmut_57": (
        "err < tol for err <= tol: they differ only for an estimate exactly equal to the tolerance"),
    "flycas.periodic.solve.x_adaptive_solve__mutmut_142": (
        "the refinement's solve without the previous period scale: its default is the start's period, and the scale "
        "only scales the period unknown (T = T_scale T_s) -- the same orbit, residual and acceptance"),
    "flycas.periodic.solve.x_solution_from_unknowns__mutmut_68": "float('NAN') is float('nan')",
    # flycas/schema.py
    **dict.fromkeys([f"flycas.schema.x_validate_table__mutmut_{i}" for i in (14, 15, 17)],
                    "get_close_matches' n = 1 dropped or 2, or cutoff = 0.6 dropped (its default): only close[0], the "
                    "best match, is read, and it is the same for every n >= 1"),
    # flycas/sweep.py
    **dict.fromkeys(["flycas.sweep.x__line__mutmut_7", "flycas.sweep.x__line__mutmut_14",
                     "flycas.sweep.x__parse_line__mutmut_9"],
                    "json.dumps without allow_nan=True: True is json.dumps's default (the allow_nan=False mutants are "
                    "killed by the NaN of a failed point)"),
    "flycas.sweep.x_read_checkpoint__mutmut_60": (
        "break for continue after the warning about a torn line: it is reached only for the last line (if last), "
        "where the loop ends either way"),
    **dict.fromkeys([f"flycas.sweep.xǁSweepSpecǁdigest__mutmut_{i}" for i in (3, 5, 6)],
                    "the spec's digest of unsorted keys: every dict of to_dict is built in an order fixed by the code "
                    "(SPECS, CONTROLLER_SPECS, dataclass fields, describe(); no field holds a user-ordered mapping), so "
                    "equal specs give equal digests and different ones different digests: the same identity. Sorting "
                    "would matter only between two releases that order a table differently, whose checkpoints are "
                    "refused either way (as a different sweep, or as other code)"),
    # flycas/control/closed_loop.py
    **dict.fromkeys(["flycas.control.closed_loop.x_augmented_matrix__mutmut_4",
                     "flycas.control.closed_loop.x_augmented_matrix__mutmut_6",
                     "flycas.control.closed_loop.x_closed_loop_matrix__mutmut_39",
                     "flycas.control.closed_loop.x_closed_loop_matrix__mutmut_41"],
                    "np.asarray without dtype=float: no input array is modified or kept; each enters the float64 "
                    "arrays M, R_u and K_eff by assignment, @ or +, which convert integer or boolean entries themselves "
                    "(closed_loop_matrix's K goes through augmented_matrix's own conversion)"),
    "flycas.control.closed_loop.x_augmented_matrix__mutmut_8":
        "n = A.shape[1] for A.shape[0]: the same for a square A; a non-square A fails in M[S, S] = A either way",
    **dict.fromkeys(["flycas.control.closed_loop.x_augmented_matrix__mutmut_24",
                     "flycas.control.closed_loop.x_augmented_matrix__mutmut_26"],
                    "slice(None, n) and slice(n) are slice(0, n)"),
    "flycas.control.closed_loop.x_augmented_matrix__mutmut_30":
        "slice(N - m, None) for slice(N - m, N): M and R_u have N rows and columns, so both end at N",
    "flycas.control.closed_loop.x_augmented_matrix__mutmut_56":
        "R_u[:, n + j] = K_I[:, c] for +=: column n + j of R_u is zero before (R_u[:, S] fills columns < n, "
        "R_u[:, Y(d)] columns >= n + nE) and each integrator j is written once",
    **dict.fromkeys(["flycas.control.closed_loop.x_augmented_matrix__mutmut_72",
                     "flycas.control.closed_loop.x_augmented_matrix__mutmut_76"],
                    "= for += in integrator row n + j: the row is zero there before (only its diagonal, column n + j, "
                    "is set, outside S and Y(d)) and each integrator j is written once"),
    **dict.fromkeys(["flycas.control.closed_loop.x_controlled_orbit__mutmut_42",
                     "flycas.control.closed_loop.x_controlled_orbit__mutmut_48"],
                    "np.nan - 0j is complex(nan, 0.0), the value of np.nan + 0j (0.0 - 0.0 = +0.0)"),
    "flycas.control.closed_loop.x_controlled_orbit__mutmut_52": "float('NAN') is NaN: Python parses it case-insensitively",
    "flycas.control.closed_loop.x_orbit_grid__mutmut_7":
        "transcription_grid without DEFAULT_STEPS: its own default steps_per_period is 200, DEFAULT_STEPS",
    "flycas.control.closed_loop.x_solve_controlled_orbit__mutmut_5":
        "transcription None instead of MultipleShooting(): solve_orbit's default is MultipleShooting() for a fly "
        "without a wing-pitch state (transcription_from(None)); with one, controlled_orbit refuses the orbit either way",
    **dict.fromkeys(["flycas.control.closed_loop.x_solve_controlled_orbit__mutmut_24",
                     "flycas.control.closed_loop.x_solve_controlled_orbit__mutmut_28"],
                    "controlled_orbit without the backend: it defaults to the orbit's backend, which is the one "
                    "solve_orbit was given (resolve_backend: the name given, or default_backend() for None), so "
                    "backend or orbit.backend names the same backend"),
    # flycas/control/simulation.py
    "flycas.control.simulation.x_simulate_closed_loop__mutmut_238":
        "the reference's x advanced by y_ref[0] + y0_ref[0] for y_ref[0] - y0_ref[0]: y0_ref is poincare_to_long of a "
        "Poincare state, whose x and z are 0",
    # flycas/control/actuators3d.py
    "flycas.control.actuators3d.xǁActuatedKinematics3Dǁside_angles__mutmut_5":
        "u_prev = v[0:4] for v[0:3]: the fourth entry (the current pitch command) is never read, zip stops at u_cur's "
        "three",
    # flycas/control/beat_map3d.py
    "flycas.control.beat_map3d.x_linearise_beat_3d__mutmut_205":
        "G1 = C J_mid[:, 12:16] for J_mid[:, 12:15]: J_mid has 15 columns (9 states, 6 commands), the slice ends there",
    # flycas/control/design.py
    "flycas.control.design.x_linear_pitch_itae__mutmut_28": "float('INF') is inf: Python parses it case-insensitively",
    # flycas/control/plots.py
    **dict.fromkeys(["flycas.control.plots.x_stability_regions_figure__mutmut_94",
                     "flycas.control.plots.x_stability_regions_figure__mutmut_97"],
                    "the contour labels' format '%.1f' dropped or written '%.1F': the labels of the fixed levels "
                    "0.9, 1.0, 1.1 read the same"),
    # flycas/control/pause.py
    **dict.fromkeys(["flycas.control.pause.x__response__mutmut_10", "flycas.control.pause.x__response__mutmut_13"],
                    "tau_a = (x_p/360 + 0.5) mod 1 or (x_p/360 - 1.5) mod 1 for (x_p/360 - 0.5) mod 1: the same "
                    "phase to round-off (the shifts differ by whole beats)"),
    **dict.fromkeys(["flycas.control.pause.xǁPauseResponseǁto_dict__mutmut_27",
                     "flycas.control.pause.xǁPauseResponseǁto_dict__mutmut_32"],
                    "peak(+2) and peak(-2) for peak(+1) and peak(-1): the sign only scales the score whose argmax is "
                    "taken, and the value returned is the interpolant's, unscaled"),
}

UNTESTED: dict[str, str] = {
    # mutmut's mutant name: why it survives and is not worth a test (it still counts against the score)
    # flycas/params.py
    "flycas.params.x__to_user__mutmut_11": "rounding to 13 decimals instead of 12: the same for every value whose "
    "conversion error is below 5e-14 (all user values below ~400 in degrees or Hz); only a value with a 13th "
    "decimal beyond that would tell, and the exactness check returns the unrounded value then anyway",
    # flycas/measured_kinematics.py
    "flycas.measured_kinematics.x__extrema__mutmut_18":
        "a seed grid closed at 2 pi (spacing 1/M larger): Newton refines the same extremum unless two maxima agree to"
        " within that shift's grid error; the noisy-stroke test catches a 16x coarser grid (mutmut_30)",
    "flycas.measured_kinematics.x__extrema__mutmut_22":
        "a seed grid closed at 2 pi (spacing 1/M larger): Newton refines the same extremum unless two maxima agree to"
        " within that shift's grid error; the noisy-stroke test catches a 16x coarser grid (mutmut_30)",
    "flycas.measured_kinematics.x__extrema__mutmut_33":
        "a seed grid closed at 2 pi (spacing 1/M larger): Newton refines the same extremum unless two maxima agree to"
        " within that shift's grid error; the noisy-stroke test catches a 16x coarser grid (mutmut_30)",
    "flycas.measured_kinematics.x__extrema__mutmut_25":
        "a seed grid over 1.5 periods (cells 1.5x wider): Newton refines the same extremum unless two maxima agree to"
        " within the grid's error; the noisy-stroke test catches a 16x coarser grid (mutmut_30)",
    "flycas.measured_kinematics.x__extrema__mutmut_31":
        "a finer seed grid (65 n points): it can only find the global extremum more reliably; no test can ask for a "
        "worse one",
    "flycas.measured_kinematics.x__extrema__mutmut_32":
        "a finer seed grid (257 points at low order): it can only find the global extremum more reliably",
    "flycas.measured_kinematics.x__radians_hint__mutmut_11":
        "the hint's stroke threshold at its own boundary: a fitted amplitude of exactly 0.05 deg (to the last bit) --"
        " a heuristic's edge",
    "flycas.measured_kinematics.x__radians_hint__mutmut_13":
        "the hint's extent test at its own boundary: |mean| + amplitude equal to pi + 1e-9 to the last bit (the "
        "half-turn test sits on pi itself)",
    "flycas.measured_kinematics.x__radians_hint__mutmut_22":
        "pure wording: the remedy 'multiply by 180/pi' and the columns are asserted, the mutant only wraps the text "
        "in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_21":
        "a setting line with two '=' (rpartition): refused either way, as 'not a number' or as an unknown setting; "
        "only the quoted text differs",
    "flycas.measured_kinematics.x__read_table__mutmut_191":
        "the repeated-endpoint tolerance at its own boundary: a span of exactly 1 + 1e-9 to the last bit",
    "flycas.measured_kinematics.x__read_table__mutmut_194":
        "a two-row table at phases 0 and 1: refused either way (one sample left after the endpoint vs a span of one "
        "beat); only the message differs",
    "flycas.measured_kinematics.x__tail_estimate__mutmut_29":
        "the spectrum's noise threshold at its own boundary: a harmonic of exactly 1e-13 times the largest",
    "flycas.measured_kinematics.x__tail_estimate__mutmut_37":
        "the noise threshold made absolute below 1 deg: differs only for harmonics under 1e-13 deg, far beneath any "
        "measurement and the round-off floor",
    "flycas.measured_kinematics.x__read_table__mutmut_139":
        "pure wording: the asserted 't_ms must increase strictly' is kept, only wrapped in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_155":
        "pure wording: the remedy (# period_ms, # frequency_hz) is asserted; the mutant only wraps text in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_157":
        "pure wording: the remedy (# period_ms, # frequency_hz) is asserted; the mutant only wraps text in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_175":
        "pure wording: the asserted 'phases must increase strictly' is kept, only wrapped in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_205":
        "pure wording: the asserted range 'phases in [0, 1)' is kept, only wrapped in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_40":
        "pure wording: the expected columns of the 'no data' message are asserted; the mutant only wraps text in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_42":
        "pure wording: the expected columns of the 'no data' message are asserted; the mutant only wraps text in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_70":
        "pure wording: 'XXXX' appended to a columns message without an unknown column (the expected columns are "
        "asserted)",
    "flycas.measured_kinematics.x__read_table__mutmut_80":
        "pure wording: the asserted 'non-finite value' is kept, only wrapped in XX",
    "flycas.measured_kinematics.x__read_table__mutmut_98":
        "pure wording: the asserted 'frequency_hz or period_ms, not both' is kept, only wrapped in XX",
    "flycas.measured_kinematics.x__radians_hint__mutmut_21":
        "the warning's stacklevel (the caller's line it is attributed to): asserted by the owner test outside a "
        "scan only, since mutmut's trampolines add stack frames",
    "flycas.measured_kinematics.x__radians_hint__mutmut_24":
        "the warning's stacklevel (the caller's line it is attributed to): asserted by the owner test outside a "
        "scan only, since mutmut's trampolines add stack frames",
    "flycas.measured_kinematics.x_write_kinematics_file__mutmut_57":
        "the wording of the file's first comment line (upper case): comments are skipped when the file is read",
    # flycas/energetics.py
    "flycas.energetics.x_orbit_energetics__mutmut_117": (
        "speed >= HOVER_SPEED: differs only at a mean speed of exactly 1e-9 m/s (the threshold's closedness)"),
    "flycas.energetics.x_mean_positive_part__mutmut_41": (
        "bracketing grid 9 n for 8 n: either grid misses some root pairs closer than its spacing (on random 16- "
        "and 64-sample signals each is the more accurate once); a resolution choice, not a contract"),
    **dict.fromkeys([f"flycas.energetics.x_mean_positive_part__mutmut_{i}" for i in (115, 117)],
                    "flo == 1.0 or fhi == 1.0 for == 0.0: differs only when the interpolant is exactly 1.0 at a "
                    "bracket end beside a sign change"),
    "flycas.energetics.x_mean_positive_part__mutmut_127": (
        "< for <= between |flo| and |fhi| in the round-off branch: differs only when they are exactly equal"),
    # flycas/kinematics_families.py
    "flycas.kinematics_families.xǁFourierKinematicsǁ__post_init____mutmut_19":
        "'XX' around '(stroke, deviation, wing pitch)': the test asserts that the message says what each order is; "
        "its exact ends are wording",
    # flycas/periodic/floquet.py
    "flycas.periodic.floquet.x__householders__mutmut_26": (
        "nu > 1e-30 for >= 1e-30: differs only for |v / |v| - e_1|^2 exactly 1e-30, where the reflection and the "
        "identity agree to 1e-15 in the first column"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_66": (
        "errstate(divide=None) around log |a_k|: a RuntimeWarning only for an a_k exactly 0, a factor mapping the flow "
        "exactly orthogonal to the next flow vector"),
    **dict.fromkeys([f"flycas.periodic.floquet.x__schur_eigenvalues__mutmut_{i}" for i in (63, 65, 70, 80)],
                    "the defensive zeroing of the reflector data below the Hessenberg / triangular parts before MB03WD: "
                    "with NaN or 1.0 there (mutants 70, 80) every multiplier of every test is the same, so MB03WD does "
                    "not read them; kept because its documentation does not promise it"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_136": (
        "the undeflated eigenvalues by periodic Schur when 'product' was asked: at least as accurate, only the "
        "documented method (and cost) differs"),
    **dict.fromkeys([f"flycas.periodic.floquet.x_autonomous_multipliers__mutmut_{i}" for i in (154, 155, 161)],
                    "the width of the window (1e-3 relative to max(1, |prod a_k|)) in which an undeflated eigenvalue "
                    "is taken as the trivial multiplier: closed or open, relative to |mu_d| or to 2 -- a boundary "
                    "between two documented, both acceptable, answers (the eigenvalue or prod a_k)"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_164": (
        "imaginary part <= 1e-12 for < 1e-12: an eigenvalue with |Im| exactly 1e-12"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_165": (
        "the trivial multiplier's imaginary part dropped up to 1: an eigenvalue of a real M nearest the real prod a_k "
        "within 1e-3 is complex only where a complex pair sits within 1e-3 of 1 (a 1:1 resonance)"),
    **dict.fromkeys([f"flycas.periodic.floquet.x_autonomous_multipliers__mutmut_{i}" for i in (198, 199, 204)],
                    "np.delete(full, k) or full[argsort(|full - mu_d|)[1:]]: the same multipliers (k is the argmin, "
                    "argsort's first) in another order, sorted afterwards -- except at a tie, two eigenvalues "
                    "equidistant from prod a_k"),
    **dict.fromkeys([f"flycas.periodic.floquet.x_autonomous_multipliers__mutmut_{i}" for i in (206, 208, 209)],
                    "the undeflated set when no eigenvalue lies within 1e-3 of prod a_k (a flow the factors do not "
                    "follow): it is used only if it matches det M better than the deflated set, which the tested "
                    "case (the flow 3e-3 off) does not"),
    **dict.fromkeys([f"flycas.periodic.floquet.x_autonomous_multipliers__mutmut_{i}" for i in (223, 224, 227)],
                    "which of two sets is taken by the determinant test: where both are resolved they agree to "
                    "round-off, and a case where only the deflated one is (the FitzHugh-Nagumo orbit of the module "
                    "docstring) is a solve, not an owner test"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_180": (
        "errstate(over=None) around the planar exponential: a RuntimeWarning before the monodromy's own overflow "
        "warning and the FloatingPointError that follows either way"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_233": (
        "errstate(divide=None) around log |rest|: a RuntimeWarning only for an exactly zero multiplier in the "
        "undeflated set when that set is taken"),
    "flycas.periodic.floquet.x_autonomous_multipliers__mutmut_115": (
        "the deflated blocks by periodic Schur when 'product' was asked: at least as accurate, only the documented "
        "method (and cost) differs"),
    # flycas/control/controller.py
    "flycas.control.controller.x__timing__mutmut_5":
        "the integer snap at |L - n| = 1e-12 exactly (< for <=): a latency of exactly 1e-12 beats to the last bit",
    "flycas.control.controller.x__timing__mutmut_17":
        "the offset clamp closed (>=): binds only for a latency within one ulp of 1 (1.1e-16) above n + 1e-12",
    "flycas.control.controller.x__timing__mutmut_23":
        "the actuation phase's wrap closed (>=): differs only when frac(tau_m + L) is fl(1 - 1e-12) to the last bit "
        "(the wrap itself is tested: 284.4 deg + 0.21 beats)",
    "flycas.control.controller.xǁControllerǁfrom_dict__mutmut_68":
        "the 3-D gains applied before the others instead of after: the same controller from every valid section; "
        "of a section with two errors (a 3-D gain's and another value's) the other one is reported first",
    # flycas/control/beat_map.py
    **dict.fromkeys([f"flycas.control.beat_map.x_carry_to__mutmut_{i}" for i in (3, 5)],
                    "np.asarray(s0) without dtype=float: the same float64 array for every caller's state (the "
                    "orbit's s0); only an integer s0 at tau_a = 0 would come back with an int dtype"),
    "flycas.control.beat_map.x_linearise_beat__mutmut_87":
        "seven Newton iterations allowed instead of six: differs only for a fixed point Newton reaches in exactly "
        "seven (on the orbit's own grid the carried state is already the fixed point, on a 20-step grid Newton "
        "meets the tolerance from a residual of 2e-4 well within six; the iteration limit itself is tested)",
    "flycas.control.beat_map.x_linearise_beat__mutmut_112":
        "Newton never stopping early ('and' for 'or'): six iterations and the recomputation at the last iterate give "
        "the same fixed point to round-off (steps of ~1e-16 after convergence; a non-finite beat is NaN either way) "
        "at six beat evaluations instead of one to three: cost only",
    "flycas.control.beat_map.x_linearise_beat__mutmut_113":
        "Newton's stopping test open (<): differs only for a residual of exactly FIXED_POINT_TOL to the last bit",
    # flycas/control/closed_loop.py
    **dict.fromkeys(["flycas.control.closed_loop.x_closed_loop_matrix__mutmut_4",
                     "flycas.control.closed_loop.x_closed_loop_matrix__mutmut_8"],
                    "the timing check's round-off tolerance closed (>= 1e-12): differs only for a linearisation whose "
                    "phase or offset is off by exactly 1e-12 to the last bit (each refusal alone, and acceptance at "
                    "5.6e-17, are tested)"),
    "flycas.control.closed_loop.x_controlled_orbit__mutmut_91":
        "stable for max |mu| <= 1: differs only for a closed-loop spectral radius of exactly 1.0 to the last bit "
        "(both verdicts, 0.983 and 1.010, are tested)",
    **dict.fromkeys(["flycas.control.closed_loop.x_controlled_orbit__mutmut_2",
                     "flycas.control.closed_loop.x_controlled_orbit__mutmut_8",
                     "flycas.control.closed_loop.x_controlled_orbit__mutmut_10"],
                    "pure wording: the asserted parts (needs the open-loop orbit, got a ControlledOrbit; wing pitch "
                    "prescribed ... (flycas.wing_pitch) are not implemented) are kept, only wrapped in XX"),
    # flycas/periodic/system.py
    **dict.fromkeys([f"flycas.periodic.system.xǁPeriodicSystemǁeigen_reference__mutmut_{i}" for i in (17, 22)],
                    "the eigen extension's gauge reference raveled in C order: the gauge condition is then another "
                    "linear functional, which still fixes the eigenfunction's free complex phase; the curve (its "
                    "parameters, theta, the multipliers) is the same, only the unreported phase of v differs"),
    "flycas.periodic.system.xǁPeriodicSystemǁ_contributions__mutmut_88": (
        "the Jordan vector's orthogonality to the flow weighted by the scales the other way: another choice of the "
        "free multiple of the flow in q; the fold curve (parameters, period, multipliers) is the same"),
    "flycas.periodic.system.xǁPeriodicSystemǁphase_reference__mutmut_61": (
        "the integral phase row's normaliser summed over all points at once: a positive constant factor on one "
        "equation, whose solution is unchanged (only the residual's weighting of that row differs)"),
    "flycas.periodic.system.xǁPeriodicSystemǁjacobian_nz_from_fj__mutmut_44": (
        "the default index for a Newton entry FJ lacks: every Newton entry is one of FJ's (both from the same "
        "graph; test_every_newton_entry_is_one_of_FJs_once), so the default is never taken"),
    # flycas/periodic/curves.py
    **dict.fromkeys(["flycas.periodic.curves.x_switch_period_doubling__mutmut_140",
                     "flycas.periodic.curves.x_continue_bifurcation__mutmut_52"],
                    "the conditions of a curve or a switch with free parameters: no tested curve or switch has free "
                    "parameters (the small models have no averages to condition on)"),
    **dict.fromkeys([f"flycas.periodic.curves.x_switch_period_doubling__mutmut_{i}" for i in (263, 272)],
                    "the guard against a corrector that returned to the period-1 orbit: on the hyperplane at distance "
                    "amplitude along the antiperiodic phi no period-1 orbit lies (its phi-component is 0), so no "
                    "tested switch reaches it"),
    "flycas.periodic.curves.x__eigen_start__mutmut_22": (
        "argmin(None) = 0: the eigenvector of the largest multiplier, which at the tested Neimark-Sacker point is a "
        "critical one"),
    "flycas.periodic.curves.x_continue_bifurcation__mutmut_11": "pure wording of the branch-point refusal",
    "flycas.periodic.curves.x_switch_period_doubling__mutmut_1": (
        "the default step budget 101 for 100: test_the_step_budgets_default_to_100_steps asserts it by "
        "inspect.signature, which under mutmut sees the trampoline's original signature; a run of 100 steps to see "
        "it is not an owner test"),
    # flycas/periodic/orbit_continuation.py
    "flycas.periodic.orbit_continuation.xǁTrackǁcorrect__mutmut_37": (
        "a corrector that took no Newton iteration counted as one: the step control treats both alike (the growth "
        "threshold fast_iter is at least 1 by default), and no tested predictor is a solution already"),
    "flycas.periodic.orbit_continuation.xǁTrackǁcorrect__mutmut_51": (
        "the label of the captured CasADi output in the DEBUG log lines"),
    **dict.fromkeys(["flycas.periodic.orbit_continuation.xǁTrackǁcorrect__mutmut_90",
                     "flycas.periodic.orbit_continuation.xǁTrackǁcorrect__mutmut_111"],
                    "the corrector's checks of a Jacobian that cannot be evaluated or factorised at a point the "
                    "solver accepted (and after the polishing step): no small model produces one"),
    "flycas.periodic.orbit_continuation.xǁTrackǁsolution__mutmut_51": (
        "the point's averages recomputed from its orbit instead of taken from the solve: they agree to round-off "
        "on every tested branch (test_landing's condition holds to 1e-9 either way); only the cost differs"),
    "flycas.periodic.orbit_continuation.xǁTrackǁsnap__mutmut_3": (
        "nT - k for nT + k: the same for k = 0, the continued parameter; k = 1 only for a curve's second parameter "
        "landed on through the fallback, which no curve test reaches"),
    "flycas.periodic.orbit_continuation.xǁTrackǁsnap__mutmut_27": (
        "the snap skipped: Brent's method lands within one ulp of the value on the tested branches (measured "
        "2.2e-16 on test_landing's), so the snap changes nothing a tolerance could see"),
    "flycas.periodic.orbit_continuation.x__homoclinic__mutmut_14": (
        "1024 samples over 1023/1025 of the period instead of all of it: the slowest of nearly the same phases, "
        "from which Newton finds the same equilibrium"),
    "flycas.periodic.orbit_continuation.x__homoclinic__mutmut_26": (
        "the speeds multiplied by the state scales instead of divided: every tested homoclinic branch has unit "
        "scales"),
    **dict.fromkeys(["flycas.periodic.orbit_continuation.x_run_track__mutmut_111",
                     "flycas.periodic.orbit_continuation.x_run_track__mutmut_116"],
                    "a classification of the multipliers still ambiguous at the minimum step: no tested branch has "
                    "one"),
    "flycas.periodic.orbit_continuation.x_make_branch__mutmut_33": (
        "the theta of a user point on a Neimark-Sacker curve: no tested curve has user values"),
    # flycas/periodic/solve.py
    "flycas.periodic.solve.x_finish__mutmut_112": (
        "the wording of the result of a solver that reports success at a non-finite point or at one where the "
        "Jacobian cannot be evaluated: Newton and IPOPT report failure first on every problem we could build"),
    "flycas.periodic.solve.x__minimal_period__mutmut_46": (
        "the k-fold cover's re-solve keeps a mesh the user gave (meant for k traversals) instead of the uniform one: "
        "only with a given mesh and a guess that converges to a cover, and it converges to the same orbit (a mesh "
        "only places the intervals)"),
    # flycas/control/simulation.py
    "flycas.control.simulation.x_prony_rate__mutmut_39": (
        "lstsq without rcond=None: the same fit under NumPy >= 2.0, whose default is None's cutoff; under NumPy 1.x "
        "(pyproject allows >= 1.24) a FutureWarning and the old cutoff, which differ only for a rank-deficient fit"),
    # flycas/control/simulation3d.py
    "flycas.control.simulation3d.x_simulate_closed_loop_3d__mutmut_184": (
        "the pause's lower limit (exclusive, pause_limits_ms) made inclusive: differs only for a command exactly at "
        "the limit, which a law's floating-point sum does not produce on purpose"),
    # flycas/control/pause.py
    "flycas.control.pause.x__pitch_rate_at__mutmut_8": (
        "the slice S[:, 3:5] for S[:, 3:4] differs only for an orbit with the wing-pitch state (6 Poincare columns); "
        "the beat map of the pause's experiments is the 4-state longitudinal one"),
    **dict.fromkeys(["flycas.control.pause.xǁPauseResponseǁpeak__mutmut_15",
                     "flycas.control.pause.xǁPauseResponseǁpeak__mutmut_16"],
                    "the peak's refinement grid of 36000 phases made 36001, or spaced by 1/36001: the peak moves by "
                    "at most one grid step (0.01 deg), far below the cubic interpolant's own accuracy"),
}

MUTMUT_CONFIG = """
[tool.mutmut]
source_paths = ["flycas"]
only_mutate = ["{module}"]
pytest_add_cli_args = ["-o", "addopts=", "-p", "no:xdist", "-q", "-x"{deselect}]
pytest_add_cli_args_test_selection = {tests}
also_copy = {also_copy}
process_isolation = "forkserver"
forkserver_warmup = "import"
preload_modules_file = "mutmut_preload.txt"
timeout_constant = 20.0
"""
# timeout_constant: mutmut stops a mutant's run after (estimated test time + timeout_constant) x 30 CPU seconds, the
# estimate being the tests' own durations without their fixtures; with its default 1 s a survivor whose tests share
# an expensive module fixture (a sweep, a branch) was stopped as a "timeout" before it could survive.  20 s lets
# it finish and get its verdict.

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


def _dotted(module: str) -> str:
    """'flycas/periodic/floquet.py' -> 'flycas.periodic.floquet' (the prefix of its mutants' names)."""
    return module[:-3].replace("/", ".")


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
    if code is None:  # not run (outside the scope, the --only names or the sample)
        continue
    status = status_by_exit_code[code]
    out[name] = {"status": status, "diff": get_diff_for_mutant(name, path=sys.argv[2]) if status != "killed" else ""}
print(json.dumps(out))
"""


_GENERATE = r"""
import json, sys
from pathlib import Path
import mutmut.__main__ as m
m.set_mutant_under_test("mutant_generation")
Path("mutants").mkdir(exist_ok=True)
m.copy_src_dir(); m.copy_also_copy_files(); m.setup_source_paths(); m.store_lines_covered_by_tests()
m.create_mutants(1)
print(json.dumps(sorted(json.loads(Path(sys.argv[1]).read_text())["exit_code_by_key"])))
"""


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (95 % for z = 1.96) of a binomial proportion k / n: the range of a module's score
    that a random sample of n of its mutants, k of them killed, is consistent with (Wilson, J. Am. Stat. Assoc. 22,
    209, 1927; it keeps its coverage near 0 and 1, where the normal approximation's does not)."""
    if n <= 0:
        return 0.0, 1.0
    p, d = k / n, 1 + z * z / n
    centre, half = (p + z * z / (2 * n)) / d, z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


RERUN_TIMEOUT_S = 1800.0
"""Wall-clock limit of one rerun of a survivor against all its owner tests (:func:`_rerun`) [s]."""


def _rerun(module: str, mutants_dir: pathlib.Path, env: dict, verdicts: dict, workers: int = 1,
           tests: tuple[str, ...] | None = None) -> None:
    """Run every survivor and every mutant without tests once more, against all of the module's owner tests (in
    place: a kill on this rerun becomes status 'killed' with ``"rerun": "killed"``), except those listed as
    equivalent.

    mutmut runs a mutant against the tests it saw call the mutated function while it collected its statistics.  A
    module-scoped fixture runs inside the first test that uses it, so the tests that use its result later are not
    attributed to the functions it called: a mutant of such a function (a branch built once and checked by ten
    tests) was judged by one test, or by none ("no tests").  The rerun runs pytest on the owner tests with the
    mutant switched on by mutmut's own ``MUTANT_UNDER_TEST``, after one clean run that must pass (else an
    environment fault would count as kills, and nothing is rerun).  ``workers`` pytest processes at a time;
    ``tests``: these test files or node ids instead of all the owner tests."""
    todo = [n for n, m in verdicts.items() if m["status"] in ("survived", "no tests") and n not in EQUIVALENT]
    if not todo:
        return
    deselect = [a for t in LEFT_OUT.get(module, ()) for a in ("--deselect", t)]
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-p", "no:xdist", "-o", "addopts=",
           *(OWNERS[module] if tests is None else tests), *deselect]

    def run(name: str) -> str:
        try:
            r = subprocess.run(cmd, cwd=mutants_dir, env={**env, "MUTANT_UNDER_TEST": name}, capture_output=True,
                               text=True, timeout=RERUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return "timeout"
        return {0: "survived", 1: "killed", 2: "killed"}.get(r.returncode, f"pytest exit {r.returncode}")

    clean = run("")
    if clean != "survived":
        for n in todo:
            verdicts[n]["rerun"] = f"not rerun: the clean run of the owner tests gave {clean!r}"
        return
    # threads only wait for the pytest processes (CasADi runs in those, one per process)
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        for n, got in zip(todo, pool.map(run, todo)):
            verdicts[n]["rerun"] = got
            if got == "killed":
                verdicts[n].update(status="killed", diff="")


def _resumed(resume: pathlib.Path, generated: str, sample: tuple[str, ...]) -> tuple[dict, tuple[str, ...]]:
    """Split a sample into the mutants an earlier run's record ``resume`` (mutmut's ``.meta``) judged killed -- as
    verdicts -- and the rest, still to run.  The record must name exactly the mutants generated now (``generated``:
    their JSON list): another mutant set means other code, whose mutant names mean other mutations."""
    try:
        recorded = json.loads(resume.read_text())["exit_code_by_key"]
    except (OSError, ValueError, KeyError) as e:
        raise SystemExit(f"mutation_scan: --resume {resume}: not a mutmut record ({e})")
    if sorted(recorded) != sorted(json.loads(generated)):
        raise SystemExit(f"mutation_scan: --resume {resume}: its mutants are not the ones generated from the code now "
                         "(the module changed since that run)")
    kept = {n: {"status": "killed", "diff": "", "resumed": "killed"} for n in sample if recorded[n] == 1}
    return kept, tuple(n for n in sample if n not in kept)


def _save_record(meta: pathlib.Path, dest: pathlib.Path, kept: dict) -> None:
    """Copy mutmut's record ``meta`` to ``dest``, with the kills ``kept`` from a resumed record written in (so a
    run resumed from ``dest`` again keeps them too)."""
    record = json.loads(meta.read_text())
    record["exit_code_by_key"].update({n: 1 for n in kept})
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(json.dumps(record))


def _prepare(work: pathlib.Path, module: str) -> dict:
    """The scratch copy in ``work`` for scanning ``module``: the tracked files, mutmut's configuration (that module,
    its owner tests, the slowest left out) and its preload list; returns the environment its runs use."""
    _tracked_copy(work)
    with open(work / "pyproject.toml", "a") as fh:
        deselect = "".join(f', "--deselect", {json.dumps(t)}' for t in LEFT_OUT.get(module, ()))
        fh.write(MUTMUT_CONFIG.format(module=module, tests=json.dumps(list(OWNERS[module])),
                                      also_copy=json.dumps(_data_paths()), deselect=deselect))
    (work / "mutmut_preload.txt").write_text(PRELOAD)
    return {**os.environ, "FLYCAS_CACHE_DIR": str(work / ".flycas-cache"), "MPLBACKEND": "Agg"}


def _generated(work: pathlib.Path, module: str, env: dict) -> tuple[list[str] | None, str]:
    """mutmut's own generation of the module's mutants in the scratch copy (their names are deterministic for the
    module's code): (their names, their JSON list), or (None, the error)."""
    gen = subprocess.run([sys.executable, "-c", _GENERATE, str(work / "mutants" / (module + ".meta"))],
                         cwd=work, env=env, capture_output=True, text=True)
    if gen.returncode != 0:
        return None, "mutant generation: " + gen.stderr.strip().splitlines()[-1]
    listing = gen.stdout.strip().splitlines()[-1]
    return json.loads(listing), listing


def scan(module: str, max_children: int, log: pathlib.Path | None = None, whole: bool = False,
         only: tuple[str, ...] = (), sample: int = 0, seed: int = 0, rerun: bool = True,
         resume: pathlib.Path | None = None, save_meta: pathlib.Path | None = None) -> dict:
    """Run mutmut on ``module`` with its owner tests in a scratch copy; the per-mutant verdicts and the counts.
    Only the functions of :data:`SCOPES` when the module has one, unless ``whole``; only the mutants named by the
    patterns ``only`` if given (a recheck of an earlier scan's survivors on the current tests); only ``sample``
    mutants drawn at random (``random.Random(seed)``, uniformly, without replacement) from those if ``sample`` --
    the score is then an estimate with its 95 % interval (:func:`wilson`).  ``rerun``: every survivor and every
    mutant without tests is run again against all the owner tests (:func:`_rerun`).

    ``resume``: mutmut's record (``.meta``) of an earlier, stopped run of the same sample on the same code; the
    sample's mutants it records as killed keep that verdict (``"resumed": "killed"``: a kill stands as long as the
    code is the same and the owner tests have only grown) and only the others are run.  ``save_meta``: where to
    copy this run's record, also when the run is interrupted (the scratch directory is deleted)."""
    scope = tuple(only) if only else () if whole else SCOPES.get(module, ())
    if module not in OWNERS:
        raise SystemExit(f"module {module!r} has no owner tests in OWNERS (benchmarks/mutation_scan.py)")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="flycas-scan-") as tmp:
        work = pathlib.Path(tmp)
        env = _prepare(work, module)
        population, kept = None, {}
        if sample:
            # mutmut's own generation, then a random draw
            generated, listing = _generated(work, module, env)
            if generated is None:
                return {"module": module, "error": listing, "seconds": time.perf_counter() - t0}
            names = [n for n in generated if not scope or any(fnmatch.fnmatchcase(n, pat) for pat in scope)]
            population = len(names)
            scope = tuple(sorted(random.Random(seed).sample(names, min(sample, len(names)))))
            if resume is not None:
                kept, scope = _resumed(resume, listing, scope)
        meta = work / "mutants" / (module + ".meta")
        if scope or not sample:  # (a resumed sample may have nothing left to run)
            try:
                r = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(max_children),
                                    *scope], cwd=work, env=env, capture_output=True, text=True)
            finally:
                if save_meta is not None and meta.exists():
                    _save_record(meta, save_meta, kept)
            if log is not None:
                log.write_text(r.stdout[-20000:] + "\n" + r.stderr[-20000:])
            if r.returncode != 0 or not meta.exists():
                tail = (r.stdout + r.stderr).strip().splitlines()[-5:]
                return {"module": module, "error": " | ".join(tail), "seconds": time.perf_counter() - t0}
            rep = subprocess.run([sys.executable, "-c", _REPORT, str(meta), str(work / "mutants" / module)],
                                 cwd=work, env=env, capture_output=True, text=True, check=True)
            mutants = json.loads(rep.stdout)
            if scope:
                mutants = {k: m for k, m in mutants.items() if any(fnmatch.fnmatchcase(k, pat) for pat in scope)}
        else:
            mutants = {}
        if rerun:
            _rerun(module, work / "mutants", env, mutants, workers=max_children)
        if sample:
            mutants.update(kept)
    for name, m in mutants.items():
        if m["status"] == "survived":
            m["kind"] = "equivalent" if name in EQUIVALENT else classify(m["diff"])
            if name in EQUIVALENT or name in UNTESTED:
                m["reason"] = EQUIVALENT.get(name) or UNTESTED[name]
    counts: dict[str, int] = {}
    for m in mutants.values():
        key = m["status"] if m["status"] != "survived" else f"survived:{m['kind']}"
        counts[key] = counts.get(key, 0) + 1
    n_rerun = sum(m.get("rerun") == "killed" for m in mutants.values())
    if n_rerun:
        counts["rerun"] = n_rerun
    if kept:
        counts["resumed"] = len(kept)
    n_eq = counts.get("survived:equivalent", 0)
    score = counts.get("killed", 0) / max(len(mutants) - n_eq, 1)
    label = module + (f" (random sample of {len(mutants)} of {population}, seed {seed})" if population is not None
                      else " (scoped)" if scope else "") + (" (lower bound: slowest owner tests left out)"
                                                            if module in LEFT_OUT else "")
    out = {"module": label, "tests": list(OWNERS[module]), "left_out": list(LEFT_OUT.get(module, ())),
           "mutants": len(mutants), "counts": counts,
           "score": score, "seconds": time.perf_counter() - t0, "verdicts": mutants}
    if population is not None:
        out.update(population=population, seed=seed,
                   interval=wilson(counts.get("killed", 0), len(mutants) - n_eq))
    return out


def rerun_named(module: str, names: tuple[str, ...], tests: tuple[str, ...] | None, workers: int) -> dict:
    """Only the rerun (:func:`_rerun`) of the named mutants against ``tests`` (default: all the owner tests), in a
    scratch copy with mutmut's mutants generated: the way to judge the survivors of an earlier scan of the same code
    by tests written since, without mutmut's statistics and clean run.  Every name counts as a survivor before it."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="flycas-scan-") as tmp:
        work = pathlib.Path(tmp)
        env = _prepare(work, module)
        generated, error = _generated(work, module, env)
        if generated is None:
            return {"module": module, "error": error, "seconds": time.perf_counter() - t0}
        unknown = [n for n in names if n not in set(generated)]
        if unknown:
            return {"module": module, "error": f"not mutants of the code now: {unknown}",
                    "seconds": time.perf_counter() - t0}
        verdicts = {n: {"status": "survived", "diff": ""} for n in names}
        _rerun(module, work / "mutants", env, verdicts, workers, tests)
    killed = sum(m["status"] == "killed" for m in verdicts.values())
    return {"module": module, "tests": list(tests or OWNERS[module]), "mutants": len(names), "killed": killed,
            "seconds": time.perf_counter() - t0, "verdicts": verdicts}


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
                     f"{c.get('killed', 0)}" + (f" ({c['rerun']} on the rerun)" if c.get("rerun") else "") +
                     (f" ({c['resumed']} from the resumed record)" if c.get("resumed") else "") +
                     f" | {sum(surv)} ({surv[0]} / {surv[1]} / {surv[2]}) | "
                     f"{c.get('timeout', 0)} | {c.get('no tests', 0)} | {c.get('survived:equivalent', 0)} | "
                     f"{100 * r['score']:.0f} %" + (" (95 %: {:.0f}-{:.0f} %)".format(*(100 * x for x in r["interval"]))
                                                     if "interval" in r else "") + " |")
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
    ap.add_argument("--only", nargs="+", default=(), metavar="NAME",
                    help="only these mutants (mutmut names or fnmatch patterns): recheck survivors of a scan of "
                         "the same code after new tests; the module's score is then the earlier scan's kills plus "
                         "these")
    ap.add_argument("--sample", type=int, default=0, metavar="N",
                    help="judge N mutants drawn at random from each module's (scoped) mutants: its score is then an "
                         "estimate with a 95 %% interval (for a module whose full scan takes hours)")
    ap.add_argument("--seed", type=int, default=0, help="the random draw of --sample (default 0)")
    ap.add_argument("--resume", type=pathlib.Path, metavar="META",
                    help="with --sample and one module: mutmut's record of a stopped run of the same sample (see "
                         "--save-meta); the mutants it judged killed keep that verdict, the rest are run")
    ap.add_argument("--save-meta", type=pathlib.Path, metavar="META",
                    help="with one module: copy mutmut's record of this run here, also when it is interrupted (for "
                         "--resume)")
    ap.add_argument("--rerun", nargs="+", default=(), metavar="NAME",
                    help="with one module: only rerun these mutants (full mutmut names) against --tests (default: "
                         "all the owner tests) -- survivors of an earlier scan of the same code, after new tests")
    ap.add_argument("--tests", nargs="+", default=None, metavar="TEST",
                    help="with --rerun: the test files or node ids to run")
    ap.add_argument("--no-rerun", action="store_true",
                    help="do not run survivors again against all owner tests (mutmut runs only the tests it saw "
                         "call the mutated function, which misses tests that use a shared fixture)")
    args = ap.parse_args(argv)
    if args.sample < 0 or (args.sample and args.only):
        print("mutation_scan: --sample N needs N >= 1 and no --only", file=sys.stderr)
        return 2
    if (args.resume or args.save_meta) and len(args.modules) != 1 or args.resume and not args.sample:
        print("mutation_scan: --resume needs --sample, and --resume and --save-meta one module", file=sys.stderr)
        return 2
    if (args.rerun or args.tests) and (len(args.modules) != 1 or not args.rerun or args.sample or args.only):
        print("mutation_scan: --rerun needs one module and no --sample or --only; --tests needs --rerun",
              file=sys.stderr)
        return 2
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
    if args.rerun:
        r = rerun_named(modules[0], tuple(args.rerun), None if args.tests is None else tuple(args.tests),
                        args.max_children)
        if "error" in r:
            print(f"mutation_scan: {r['error']}", file=sys.stderr)
            return 1
        for name, m in sorted(r["verdicts"].items()):
            print(f"{name}: {m.get('rerun', 'not rerun (equivalent)')}")
        print(f"{modules[0]}: {r['killed']} of {r['mutants']} killed on the rerun ({r['seconds']:.0f} s)")
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps(r, indent=1))
        return 0
    rows = []
    for mod in modules:
        log = pathlib.Path(args.log_dir) / (mod.replace("/", "_") + ".log") if args.log_dir else None
        if log is not None:
            log.parent.mkdir(parents=True, exist_ok=True)
        only = tuple(n for n in args.only if n.startswith(_dotted(mod) + "."))
        if args.only and not only:
            continue
        r = scan(mod, args.max_children, log, whole=args.whole, only=only, sample=args.sample, seed=args.seed,
                 rerun=not args.no_rerun, resume=args.resume, save_meta=args.save_meta)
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
