"""Mutation testing: does the test suite notice when the physics, the numerics or the files are wrong?

Each mutant is one small, physically meaningful change to one line of flycas (a sign, a factor, a harmonic, a
dropped term, a check removed).  For each, this script copies the source tree to a temporary directory, applies the
change, and runs the tests that should catch it (``pytest -x``) against the copy.  A mutant is *killed* when those
tests fail; one that survives is a missing test (or an equivalent mutant, listed with the reason in
``EQUIVALENT``).  The unmutated tree is run first: every listed test must pass on it.

    python benchmarks/mutation.py               # all mutants, the kill table and the rate
    python benchmarks/mutation.py -k harmonic   # only mutants whose name contains the text
    python benchmarks/mutation.py --list        # the mutants, without running anything

Not part of CI (it runs the relevant tests once per mutant: minutes).  Run it before resolving an issue that touches
the physics, the numerics, the result files or the input validation, and keep the rate at 100 %.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

ROOT = pathlib.Path(__file__).resolve().parents[1]
COPY = ("flycas", "tests", "problems", "pyproject.toml", "README.md", "docs", "notebooks")


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


T_ORBIT = "tests/test_orbit.py"
T_PER = "tests/test_periodic.py"
T_POLICY = "tests/test_backend_policy.py"
T_EQ = "tests/test_equilibria.py"

T_EDGE = "tests/test_edges.py"
T_DATA = "tests/test_results_data.py"
T_MEAS = "tests/test_measured_kinematics.py"
# issue 32, fly-side gap classes
T32_FRACTIONAL = "tests/test_control.py::test_fractional_latency_equals_the_delay_line_written_out_in_phase_0_beats"
T32_DEVIATION = "tests/test_kinematics_families.py::test_deviation_with_a_nonzero_phase_is_eq_2_18"
T32_JSON = "tests/test_cli.py::test_a_failed_solve_exits_1_on_every_json_path"
T32_IDENTITY = "tests/test_sweep.py::test_the_checkpoint_identity_is_every_field_of_the_spec"
T32_RANGES = "tests/test_problems.py::test_every_range_end_is_open_or_closed_as_documented"
_DIGEST = "return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()"

MUTANTS = [
    # --- reported quantities of an orbit ------------------------------------------------------------------
    Mutant("A_b from the second harmonic", "flycas/orbit.py",
           "Th = np.sum(weights * theta * np.exp(-2j * np.pi * tau))",
           "Th = np.sum(weights * theta * np.exp(-4j * np.pi * tau))",
           (f"{T_ORBIT}::test_body_oscillation_of_a_synthetic_signal",)),
    Mutant("Delta Phi with its sign flipped", "flycas/orbit.py", "dphi = math.degrees(np.angle(Th) - np.angle(Ph))",
           "dphi = math.degrees(np.angle(Ph) - np.angle(Th))",
           (f"{T_ORBIT}::test_body_oscillation_of_a_synthetic_signal",)),
    Mutant("A_b without the factor 2", "flycas/orbit.py", "return 2.0 * abs(Th), dphi", "return abs(Th), dphi",
           (f"{T_ORBIT}::test_body_oscillation_of_a_synthetic_signal",)),
    Mutant("paper's alpha = exp(mu)", "flycas/orbit.py", "return np.exp(np.asarray(mu, dtype=complex) - 1.0)",
           "return np.exp(np.asarray(mu, dtype=complex))", ("tests/test_floquet.py::test_paper_alpha",)),
    Mutant("positions integrated from v_z for x", "flycas/orbit.py",
           "x = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 0] + S[:-1, 0]))])",
           "x = np.concatenate([[0.0], np.cumsum(np.diff(tt) * 0.5 * (S[1:, 1] + S[:-1, 1]))])",
           (f"{T_ORBIT}::test_orbit_positions_integrate_the_velocities",)),
    # --- input validation ----------------------------------------------------------------------------------
    Mutant("unknown key in a known section ignored", "flycas/schema.py", "        if key not in schema:\n",
           "        if key not in schema and False:\n",
           ("tests/test_problems.py::test_misspelt_key_through_the_cli_exit_2",)),
    Mutant("open upper range end accepted", "flycas/params.py",
           "bad_hi = v > self.hi or (self.hi_open and v == self.hi)", "bad_hi = v > self.hi",
           ("tests/test_params.py",)),
    Mutant("chord may exceed the span", "flycas/params.py", "        if self.wing_chord > self.wing_span:",
           "        if self.wing_chord > 10 * self.wing_span:", ("tests/test_params.py", "tests/test_reliability.py")),
    # --- the compile cache ----------------------------------------------------------------------------------
    Mutant("compiled library looked up by name", "flycas/backend.py",
           "parts = [source, exe,", "parts = [source[:200], exe,",
           ("tests/test_backend.py::test_same_name_different_bodies_get_their_own_libraries",)),
    # --- when to compile, and the cache under concurrency (issue 27 items 3, 4) -------------------------------
    Mutant("'auto' waits for the compiler", "flycas/backend.py", "if not wait and not _entry_ok(lib):",
           "if False:", (f"{T_POLICY}::test_no_wait_gives_the_vm_now_and_the_library_later",)),
    Mutant("'auto' right-hand side on the VM remembered", "flycas/periodic/ode.py",
           'if backend == "c" or f.class_name() == "External":', "if True:",
           (f"{T_POLICY}::test_auto_right_hand_side_is_picked_up_once_built",)),
    Mutant("'auto' system Functions compiled first", "flycas/periodic/system.py",
           'link=(lib,), wait=self.disc.backend == "c")', "link=(lib,), wait=True)",
           (f"{T_POLICY}::test_solve_on_an_empty_cache_does_not_compile_and_says_so",)),
    Mutant("workload break-even off by one", "flycas/backend.py",
           'return "c" if solves >= break_even_solves else "vm"', 'return "c" if solves > break_even_solves else "vm"',
           (f"{T_POLICY}::test_backend_names_and_the_workload_rule",)),
    Mutant("build lock shared, not exclusive", "flycas/backend.py", "fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)",
           "fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)",
           (f"{T_POLICY}::test_four_processes_on_a_cold_cache_compile_each_library_once",)),
    Mutant("library published before its checksum record", "flycas/backend.py",
           '        os.replace(tmp_meta, lib.with_suffix(".json"))  # the record first ...\n'
           "        os.replace(out, lib)  # ... then the library: a reader never sees a library without its record\n",
           "        os.replace(out, lib)\n        os.replace(tmp_meta, lib.with_suffix(\".json\"))\n",
           (f"{T_POLICY}::test_the_record_is_written_before_the_library",)),
    Mutant("reader rebuilds without waiting for the lock", "flycas/backend.py",
           "    held = lock.try_acquire()\n    if not held:\n", "    held = True\n    if not held:\n",
           (f"{T_POLICY}::test_a_reader_waits_for_a_publication_in_progress_instead_of_rebuilding",)),
    Mutant("native builds not keyed by the CPU", "flycas/backend.py",
           "    if settings.march_native:\n        parts.append(native_target(exe))\n", "",
           (f"{T_POLICY}::test_native_builds_are_keyed_by_the_cpu",)),
    # --- dynamics ---------------------------------------------------------------------------------------------
    Mutant("joint couple loses d x F_c", "flycas/dynamics.py",
           "tau_c = J_w @ beta_w + gyro - ld.torque + cross(ws.motion.d, F_c)",
           "tau_c = J_w @ beta_w + gyro - ld.torque",
           ("tests/test_dynamics.py::test_joint_loads_of_the_elimination_match_the_full_system",)),
    Mutant("moment of the joint force r x tau (the seed's typo)", "flycas/dynamics.py",
           "        A[3:6, iF:iF + 3] = skew(r_b)\n", "        A[3:6, it:it + 3] = skew(r_b)\n",
           ("tests/test_dynamics.py::test_elimination_matches_full_linear_system",)),
    Mutant("transport term w x w_r dropped", "flycas/dynamics.py",
           "eps = cross(bs.w, m.omega_r) + m.omega_r_dot", "eps = m.omega_r_dot",
           ("tests/test_dynamics.py::test_work_energy_theorem",)),
    Mutant("gravity sign", "flycas/dynamics.py", "return R.T @ ca.vertcat(0, 0, -P.gravity)",
           "return R.T @ ca.vertcat(0, 0, P.gravity)", ("tests/test_dynamics.py::test_linear_momentum_rate_is_weight",)),
    Mutant("wing inertia ellipsoid axes swapped", "flycas/dynamics.py",
           "return ca.diag(ca.vertcat(b * b + c * c, a * a + c * c, a * a + b * b)) * (mass / 5.0)",
           "return ca.diag(ca.vertcat(a * a + c * c, b * b + c * c, a * a + b * b)) * (mass / 5.0)",
           ("tests/test_dynamics.py::test_independent_numpy_implementation_rigid",)),
    # --- kinematics and aerodynamics ----------------------------------------------------------------------------
    Mutant("the seed's +delta_psi", "flycas/kinematics.py", "ca.sin(wt - P.wing_pitch_phase)",
           "ca.sin(wt + P.wing_pitch_phase)", ("tests/test_kinematics.py", "tests/test_aero.py")),
    Mutant("drag coefficient A + B cos 2 alpha", "flycas/coefficients.py",
           "(P.drag_A * q2 - P.drag_B * (u_c * u_c - u_n * u_n))", "(P.drag_A * q2 + P.drag_B * (u_c * u_c - u_n * u_n))",
           ("tests/test_aero.py", "tests/test_coefficients.py")),
    Mutant("rotational lift sign", "flycas/aero.py", "k_rot = 0.5 * rho * P.C_R * w_s", "k_rot = -0.5 * rho * P.C_R * w_s",
           ("tests/test_aero.py",)),
    Mutant("added mass m33 without 1/E", "flycas/aero.py", "m33 = 4.0 / 3.0 * math.pi * rho * a * b * b / E",
           "m33 = 4.0 / 3.0 * math.pi * rho * a * b * b", ("tests/test_aero.py",)),
    # --- the periodic-orbit engine -------------------------------------------------------------------------------
    Mutant("RK4 weights 1-2-2-1 -> 1-1-1-1", "flycas/periodic/rk4.py",
           "return tuple(h / 6 * (a + 2 * b + 2 * c + d) for a, b, c, d in zip(*parts))",
           "return tuple(h / 4 * (a + b + c + d) for a, b, c, d in zip(*parts))",
           (f"{T_PER}::test_measured_convergence_order",)),
    Mutant("collocation end value from the last point", "flycas/periodic/collocation.py",
           "end = end + self.D[j + 1] * Z[j + 1]", "end = end + self.D[j] * Z[j + 1]",
           (f"{T_PER}::test_forced_oscillator_every_transcription_and_solver",)),
    Mutant("collocation quadrature weights doubled", "flycas/periodic/collocation.py",
           "dq = dq + self.B[j] * h * qj", "dq = dq + 2 * self.B[j] * h * qj",
           (f"{T_PER}::test_forced_oscillator_every_transcription_and_solver",)),
    Mutant("averages not divided by the period", "flycas/periodic/shooting.py",
           '[ca.sum2(dqs) / T], names, ["mean"]', '[ca.sum2(dqs)], names, ["mean"]',
           (f"{T_PER}::test_discretisation_averages_are_the_solutions_and_exact",)),
    Mutant("averages not divided by the period (collocation)", "flycas/periodic/collocation.py",
           'self.averages_m = ca.Function("averages_m", wpT, [ca.sum2(dqs) / Tn], names, ["mean"])',
           'self.averages_m = ca.Function("averages_m", wpT, [ca.sum2(dqs)], names, ["mean"])',
           (f"{T_PER}::test_discretisation_averages_are_the_solutions_and_exact",)),
    Mutant("trivial multiplier by closeness to 1 only", "flycas/periodic/floquet.py",
           "return int(cand[int(np.argmax(align))])", "return int(cand[0])",
           ("tests/test_floquet.py::test_trivial_multiplier_identified_by_its_eigenvector",)),
    Mutant("Floquet factors multiplied in the wrong order", "flycas/periodic/floquet.py", "        M = J @ M\n",
           "        M = M @ J\n", ("tests/test_floquet.py",)),
    Mutant("periodic Schur factors reversed", "flycas/periodic/floquet.py", "A[:, :, j] = factors[p - 1 - j]",
           "A[:, :, j] = factors[j]", ("tests/test_floquet.py::test_periodic_schur_resolves_multipliers_spanning_e_pm_30",)),
    Mutant("period unknown not scaled back", "flycas/periodic/system.py",
           "(Gm[0, :] * Tscale if self.autonomous", "(Gm[0, :] if self.autonomous",
           (f"{T_PER}::test_van_der_pol_every_transcription_and_solver",)),
    Mutant("free parameter copies not tied together", "flycas/periodic/system.py",
           "eqs = [r] + ([ca.reshape(Gm[:, 1:] - Gm[:, :-1], -1, 1)] if self.ng else [])",
           "eqs = [r] + ([ca.reshape(Gm[:, 1:] - Gm[:, 1:], -1, 1)] if self.ng else [])",
           (f"{T_PER}::test_trim_of_a_free_parameter_by_an_average",)),
    Mutant("RK4 sensitivities: stage 2 seeded with a whole step", "flycas/periodic/rk4.py",
           "s2 = rates(tuple(a + h / 2 * k for a, k in zip(y, s1[0])), tau + h / 2)",
           "s2 = rates(tuple(a + (h if i == 1 else h / 2) * k for i, (a, k) in enumerate(zip(y, s1[0]))), tau + h / 2)",
           (f"{T_PER}::test_chain_rule_jacobian_is_casadis_ad_jacobian",)),
    Mutant("RK4 sensitivities: the period direction dropped", "flycas/periodic/shooting.py",
           "fD = ca.mtimes(ca.horzcat(fp, fT), D)", "fD = ca.mtimes(ca.horzcat(fp, 0 * fT), D)",
           (f"{T_PER}::test_chain_rule_jacobian_is_casadis_ad_jacobian",)),
    Mutant("chain rule without the state scale", "flycas/periodic/system.py",
           "ca.vec(dY_dw * ca.repmat(scale_row, ny, 1))", "ca.vec(dY_dw)",
           ("tests/test_accuracy.py::test_compiled_chain_rule_jacobian_of_the_fly_is_casadis_ad_jacobian",)),
    Mutant("warm solve iterates with half the previous Jacobian", "flycas/periodic/session.py",
           "self._jnz = system.jacobian_nz_from_fj(self.nz)",
           "self._jnz = 0.5 * system.jacobian_nz_from_fj(self.nz)",
           ("tests/test_accuracy.py::test_warm_start_finds_the_cold_start_orbit",)),
    Mutant("accepted without the solver's verdict and the degeneracy guards", "flycas/periodic/solve.py",
           "success = converged and within and not problems",
           "success = within and not problems", (f"{T_PER}::test_failed_solve_is_a_result_not_an_exception",
                                                  f"{T_EDGE}::test_a_solver_reporting_failure_is_not_accepted_however_small_the_residual")),
    # --- continuation and bifurcations ----------------------------------------------------------------------------
    Mutant("period-doubling test function det(M - I)", "flycas/periodic/bifurcation.py",
           "out[PERIOD_DOUBLING] = float(np.prod(np.real((mu + 1.0) / (1.0 + np.abs(mu)))) if len(mu) else 1.0)",
           "out[PERIOD_DOUBLING] = float(np.prod(np.real((mu - 1.0) / (1.0 + np.abs(mu)))) if len(mu) else 1.0)",
           ("tests/test_continuation.py::test_rossler_first_period_doubling",)),
    # the located Neimark-Sacker test is the critical pair's |mu|^2 - 1 (detection is by counting, issue 25)
    Mutant("Neimark-Sacker test on |mu| instead of |mu|^2 - 1", "flycas/periodic/bifurcation.py",
           "    return float(abs(m) ** 2 - 1.0)",
           "    return float(abs(m) ** 2)",
           ("tests/test_continuation.py::test_fly_neimark_sacker_at_70deg_agrees_with_the_sweep",)),
    Mutant("period-doubling critical multiplier nearest +1", "flycas/periodic/bifurcation.py",
           "c = cand[np.argsort(np.abs(cand + 1.0))[:1]]", "c = cand[np.argsort(np.abs(cand - 1.0))[:1]]",
           ("tests/test_continuation.py::test_rossler_first_period_doubling",)),
    # --- beyond the paper's fly ----------------------------------------------------------------------------------------
    Mutant("Dickinson lift fit offset 7.20 deg -> +7.20 deg", "flycas/coefficients.py",
           "C_L = 0.225 + 1.58 * ca.sin(2.13 * alpha - 7.20 * _DEG)",
           "C_L = 0.225 + 1.58 * ca.sin(2.13 * alpha + 7.20 * _DEG)",
           ("tests/test_coefficients.py::test_revolving_wing_gives_the_models_coefficients",)),
    Mutant("body drag pushes instead of drags", "flycas/body_aero.py",
           "return -0.5 * P.air_density * P.body_drag_coefficient * area_speed * v",
           "return 0.5 * P.air_density * P.body_drag_coefficient * area_speed * v",
           ("tests/test_body_aero.py::test_tethered_body_in_a_stream_gets_the_drag_the_coefficient_says",)),
    Mutant("surface moment about the wrong point", "flycas/body_aero.py",
           "    return F, cross(r, F)\n", "    return F, cross(F, r)\n",
           ("tests/test_body_aero.py::test_surface_drag_and_moment",)),
    Mutant("Froude law exponent -1/2 -> -1/3", "flycas/scaling.py",
           'FREQUENCY_LAWS = {"froude": -0.5,', 'FREQUENCY_LAWS = {"froude": -1.0 / 3.0,',
           ("tests/test_scaling.py::test_froude_scaled_insect_has_the_same_dynamics",)),
    Mutant("mean pitch from the pitch rate", "flycas/energetics.py",
           "return math.degrees(float(np.asarray(weights, float) @ np.asarray(S, float)[:, 2]))",
           "return math.degrees(float(np.asarray(weights, float) @ np.asarray(S, float)[:, 3]))",
           (f"{T_ORBIT}::test_mean_pitch_against_an_independent_simulation",)),
    # --- the fly's orbit layer and result files --------------------------------------------------------------------
    Mutant("periodicity check not required for success", "flycas/orbit.py",
           "success = bool(ok and finite and (not check or residual <= PERIODICITY_TOL))",
           "success = bool(ok and finite)", (f"{T_ORBIT}::test_success_requires_the_independent_periodicity_check",)),
    Mutant("3-D Euler rates in physical, not phase, time", "flycas/stability3d.py",
           "angles = T * euler_rates(phi, theta, z[6:9])", "angles = euler_rates(phi, theta, z[6:9])",
           (f"{T_ORBIT}::test_longitudinal_multipliers_are_a_subset_of_3d",)),
    Mutant("sweep multipliers stored as their conjugates", "flycas/sweep.py",
           '"multipliers": [[float(m.real), float(m.imag)] for m in mu],',
           '"multipliers": [[float(m.real), -float(m.imag)] for m in mu],',
           ("tests/test_sweep.py::test_sweep_matches_single_orbit_solves",)),
    Mutant("checkpoint header's code not compared", "flycas/sweep.py",
           '    if header.get("code") != code:\n        raise _code_changed(path, header.get("code"), code)\n', "",
           ("tests/test_sweep_code.py::test_a_chain_of_other_code_or_an_unrecorded_code_is_refused",)),
    Mutant("checkpoint chains' code not compared", "flycas/sweep.py",
           '        if d.get("code") != code:\n            raise _code_changed(path, d.get("code"), code)\n', "",
           ("tests/test_sweep_code.py::test_a_chain_of_other_code_or_an_unrecorded_code_is_refused",)),
    Mutant("code digest without the model", "flycas/sweep.py",
           '_NOT_NUMERIC = frozenset({"cli.py",', '_NOT_NUMERIC = frozenset({"model.py", "cli.py",',
           ("tests/test_sweep_code.py::test_code_identity_follows_the_sources_that_compute_the_numbers",)),
    Mutant("a worker's code not checked", "flycas/sweep.py", 'if res.get("code") != code:  # a worker', "if False:  #",
           ("tests/test_sweep_code.py::test_a_worker_running_other_code_is_refused",)),
    Mutant("sweep backend by ten times the grid", "flycas/sweep.py",
           "backend_for_workload(spec_.backend, int(np.prod(spec_.shape)),",
           "backend_for_workload(spec_.backend, 10 * int(np.prod(spec_.shape)),",
           ("tests/test_sweep_code.py::test_the_sweep_backend_is_decided_by_the_grid",)),
    Mutant("checkpoint checksum not verified", "flycas/sweep.py",
           "        if hashlib.sha256(body.encode()).hexdigest() != d[\"sha256\"]:\n            return None\n",
           "", ("tests/test_sweep.py::test_corrupt_checkpoint_detected",)),
    Mutant("JSON writes not atomic (no rename)", "flycas/io.py",
           "            fh.flush()\n            os.fsync(fh.fileno())\n        os.replace(tmp, path)\n",
           "            fh.flush()\n            os.fsync(fh.fileno())\n        os.replace(tmp, str(path) + '.partial')\n", ("tests/test_orbit.py::test_orbit_json_round_trip",)),
    Mutant("reduced model h* without the mass ratio", "flycas/reduced.py",
           "return m.total_mass / (2.0 * m.wing_mass) * params.aerodynamics.gravity / w ** 2",
           "return params.aerodynamics.gravity / w ** 2", ("tests/test_reduced.py",)),
    # --- control (issue 15) ---------------------------------------------------------------------------------
    Mutant("actuator smooth step only C1 (cubic)", "flycas/control/actuators.py",
           "return s ** 3 * (10 - 15 * s + 6 * s ** 2)", "return s * s * (3 - 2 * s)",
           ("tests/test_control.py::test_wing_angles_and_two_derivatives_are_continuous_across_beats",)),
    Mutant("delay line does not shift", "flycas/control/closed_loop.py",
           "M[Y(i + 1), Y(i)] = np.eye(ny)", "M[Y(i + 1), Y(i + 1)] = np.eye(ny)",
           ("tests/test_control.py::test_latency_L_matrix_equals_latency_0_matrix_with_explicit_delay_states",)),
    Mutant("command enters the beat without its within-beat effect B1", "flycas/control/closed_loop.py",
           "M[S, :] += B1 @ R_u", "M[S, :] += 0.0 * (B1 @ R_u)",
           ("tests/test_control.py::test_closed_loop_rate_matches_the_nonlinear_simulation",)),
    # --- one RK4 (issue 27 item 6) and control in 3-D (issue 31) --------------------------------------------------
    Mutant("RK4 with Simpson's weights swapped", "flycas/periodic/rk4.py",
           "return tuple(h / 6 * (a + 2 * b + 2 * c + d) for a, b, c, d in zip(*parts))",
           "return tuple(h / 6 * (a + 2 * b + c + 2 * d) for a, b, c, d in zip(*parts))",
           ("tests/test_rk4.py::test_chain_is_fourth_order_on_a_non_uniform_grid",)),
    Mutant("span steps not split at the breaks", "flycas/periodic/rk4.py",
           "        marks.append(float(near[0]) if len(near) else min(max(b, start), stop))\n",
           "        marks.append(float(near[0]) if len(near) else stop)\n",
           ("tests/test_rk4.py::test_span_steps_keep_the_grid_and_split_at_the_breaks",)),
    Mutant("shooting grid with a fixed 10 steps per interval", "flycas/periodic/rk4.py",
           "            M = int(d[\"steps\"])\n", "            M = 10\n",
           ("tests/test_rk4.py::test_transcription_grid_of_shooting_is_its_own_step_grid",)),
    Mutant("3-D map on a uniform mesh, not the orbit's", "flycas/stability3d.py",
           "mesh = np.asarray(tr[\"mesh\"], dtype=float) if tr.get(\"mesh\") is not None else np.linspace(0.0, 1.0, N + 1)",
           "mesh = np.linspace(0.0, 1.0, N + 1)",
           ("tests/test_rk4.py::test_3d_multipliers_are_those_of_the_3d_map_on_the_orbits_mesh",)),
    Mutant("heading-frame velocity without the frame's rotation", "flycas/stability3d.py",
           "_d_heading_frame(phi, theta, angles[0], angles[1]), v_b)", "0 * _d_heading_frame(phi, theta, angles[0], angles[1]), v_b)",
           ("tests/test_rk4.py::test_3d_multipliers_are_those_of_the_3d_map_on_the_orbits_mesh",)),
    Mutant("roll rate from the Euler angles with the wrong sign", "flycas/states.py",
           "return ca.vertcat(p + a * ca.tan(theta), q * ca.cos(phi) - r * ca.sin(phi), a / ca.cos(theta))",
           "return ca.vertcat(p - a * ca.tan(theta), q * ca.cos(phi) - r * ca.sin(phi), a / ca.cos(theta))",
           (f"{T_ORBIT}::test_lateral_multiplier_confirmed_by_3d_simulation",
            "tests/test_control3d.py::test_euler_rates_are_the_quaternion_kinematics")),
    Mutant("both wings get the right wing's angles", "flycas/dynamics.py",
           "return lambda t, P: side_angles(t, P, side)", "return lambda t, P: side_angles(t, P, \"right\")",
           ("tests/test_control3d.py::test_3d_actuated_model_with_symmetric_commands_is_the_longitudinal_actuated_model",)),
    Mutant("difference actuator moves both wings alike", "flycas/control/actuators3d.py",
           '_SIGN = {"right": 1.0, "left": -1.0}', '_SIGN = {"right": 1.0, "left": 1.0}',
           ("tests/test_control3d.py::test_difference_actuators_set_right_minus_left_and_are_smooth_across_beats",)),
    Mutant("roll angle and roll-rate gains swapped", "flycas/control/controller.py",
           "K[row, angle], K[row, rate], KI[row, angle] = gains[c]",
           "K[row, rate], K[row, angle], KI[row, angle] = gains[c]",
           ("tests/test_control3d.py::test_roll_gains_need_a_roll_actuator_and_names_are_checked",)),
    Mutant("sensed roll is the roll rate", "flycas/control/beat_map3d.py",
           "SENSED_INDEX_3D = (4, 7, 0, 3, 6, 5, 8)", "SENSED_INDEX_3D = (4, 7, 0, 6, 3, 5, 8)",
           ("tests/test_control3d.py::test_roll_gains_need_a_roll_actuator_and_names_are_checked",)),
    Mutant("heading not reported apart", "flycas/control/closed_loop3d.py",
           "cands = [i for i in lateral if abs(w[i] - 1.0) <= HEADING_TOL]", "cands = []",
           ("tests/test_control3d.py::test_zero_gains_give_the_open_loop_3d_multipliers_plus_zeros",)),
    Mutant("modes labelled the wrong way round", "flycas/control/closed_loop3d.py",
           'labels.append("longitudinal" if v[sym].sum() > v[~sym].sum() else "lateral")',
           'labels.append("longitudinal" if v[sym].sum() < v[~sym].sum() else "lateral")',
           ("tests/test_control3d.py::test_symmetric_actuation_reproduces_the_longitudinal_closed_loop",)),
    Mutant("3-D simulation's integral term without the current measurement", "flycas/control/simulation3d.py",
           "u_ch = law.K @ y_delayed + law.K_I @ (E + T * y_delayed)", "u_ch = law.K @ y_delayed + law.K_I @ E",
           ("tests/test_control3d.py::test_closed_loop_3d_rate_matches_the_nonlinear_simulation",)),
    Mutant("3-D beat map's yaw command column from the roll command", "flycas/control/beat_map3d.py",
           "A=J_end[:, :9].copy(), B0=J_end[:, 9:12].copy(), B1=J_end[:, 12:15].copy(),",
           "A=J_end[:, :9].copy(), B0=J_end[:, [9, 10, 10]].copy(), B1=J_end[:, 12:15].copy(),",
           ("tests/test_control3d.py::test_3d_actuator_sensitivities_match_central_differences_of_the_nonlinear_beat",)),
    Mutant("integral gain without the period in the command", "flycas/control/closed_loop.py",
           "K_eff = K + period * K_I  # u_k = K_eff y_{k-d} + K_I E_k", "K_eff = K  # u_k = K_eff y_{k-d} + K_I E_k",
           ("tests/test_control.py::test_latency_L_equals_a_latency_0_controller_behind_L_delay_states",)),
    Mutant("tethered weight without the wings", "flycas/free_flight.py",
           "weight = params.total_mass * params.aerodynamics.gravity",
           "weight = params.morphology.body_mass * params.aerodynamics.gravity", ("tests/test_simulate.py",)),
    Mutant("tethered force over half a beat", "flycas/free_flight.py",
           'return TetheredResult(F.mean(axis=1), float(weight), int(n_time), params)',
           'return TetheredResult(F[:, : n_time // 2].mean(axis=1), float(weight), int(n_time), params)',
           ("tests/test_simulate.py::test_tethered_force_against_an_independent_blade_element_sum",)),
    Mutant("per-beat mean speed from the wrong position", "flycas/free_flight.py",
           "        return self._per_beat_mean(2)\n", "        return self._per_beat_mean(1)\n",
           ("tests/test_simulate.py::test_per_beat_mean_speeds_and_pitch_of_a_simulation",)),
    # --- wing pitch as a degree of freedom (issue 29) ----------------------------------------------------------
    Mutant("pitch row without the COM's offset inertia", "flycas/wing_pitch.py",
           "D = ca.dot(e, J_w @ e) + ca.dot(u, Mu)", "D = ca.dot(e, J_w @ e)",
           ("tests/test_wing_pitch.py::test_elimination_matches_the_full_32_by_32_system",)),
    Mutant("hinge spring pushing away from its rest angle", "flycas/wing_pitch.py",
           "Q = -P.wing_pitch_stiffness * (psi - psi_ref)", "Q = P.wing_pitch_stiffness * (psi - psi_ref)",
           ("tests/test_wing_pitch.py::test_linear_natural_frequency",)),
    Mutant("damper on the absolute pitch rate in the driven joint", "flycas/wing_pitch.py",
           "- P.wing_pitch_damping * (psi_dot - psi_ref_dot)", "- P.wing_pitch_damping * psi_dot",
           ("tests/test_wing_pitch.py::test_work_energy_balance_at_every_instant",)),
    Mutant("longitudinal pitch column of one wing", "flycas/wing_pitch.py",
           "ca.horzcat(A[rows, rows], 2 * C[rows])", "ca.horzcat(A[rows, rows], C[rows])",
           ("tests/test_wing_pitch.py::test_longitudinal_model_is_the_symmetric_restriction",)),
    Mutant("pitch-axis gravity torque with its sign flipped", "flycas/wing_pitch.py",
           '"Q_gravity": -ca.dot(axis, cross(d, P.wing_mass * g))',
           '"Q_gravity": ca.dot(axis, cross(d, P.wing_mass * g))',
           ("tests/test_wing_pitch_orbits.py::test_prescribed_pitch_torque_split_is_the_full_systems_couple",)),
    Mutant("added-mass pitch torque without the rotational added inertia", "flycas/wing_pitch.py",
           "-ca.dot(axis, tau0 - J_add @ beta_w + cross(d, F0 - M_add @ a_w))",
           "-ca.dot(axis, tau0 + cross(d, F0 - M_add @ a_w))",
           ("tests/test_wing_pitch.py::test_added_mass_part_of_the_pitch_torque",)),
    Mutant("wing rates without the pitch state's own motion", "flycas/kinematics.py",
           "return _ddt(expr, t) + ca.jacobian(expr, psi) * psi_dot + ca.jacobian(expr, psi_dot) * psi_ddot",
           "return _ddt(expr, t) + ca.jacobian(expr, psi_dot) * psi_ddot",
           ("tests/test_wing_pitch.py::test_passive_joint_recovers_the_prescribed_model",)),
    Mutant("driven spring's rest angle frozen in time", "flycas/wing_pitch.py",
           "return psi, ca.jacobian(psi, t)", "return psi, 0 * t",
           ("tests/test_wing_pitch.py::test_work_energy_balance_at_every_instant",)),
    Mutant("left wing's pitch state from the right's rate", "flycas/states.py",
           "y[5], 0 * th, y[6], y[7], y[6], y[7])", "y[5], 0 * th, y[6], y[7], y[6], -y[7])",
           ("tests/test_wing_pitch.py::test_longitudinal_model_is_the_symmetric_restriction",)),
    Mutant("pitch inertia without the parallel-axis term", "flycas/pitch_analysis.py",
           "I_pitch = m.wing_mass * (b * b + t * t) / 5 + m.wing_mass * m.wing_com_chord ** 2",
           "I_pitch = m.wing_mass * (b * b + t * t) / 5",
           ("tests/test_wing_pitch.py::test_linear_natural_frequency",)),
    Mutant("pitch phase with its sign flipped", "flycas/pitch_analysis.py",
           "d = math.degrees(np.angle(_first_harmonic(np.asarray(phi, float))) - np.angle(_first_harmonic(",
           "d = -math.degrees(np.angle(_first_harmonic(np.asarray(phi, float))) - np.angle(_first_harmonic(",
           ("tests/test_wing_pitch.py::test_pitch_phase_of_the_papers_waveform_is_its_phase_parameter",)),
    Mutant("pitch modes labelled the wrong way round", "flycas/pitch_analysis.py",
           "return tuple(PITCH_MODE if f > threshold else BODY_MODE for f in pitch_fractions(orbit))",
           "return tuple(PITCH_MODE if f < threshold else BODY_MODE for f in pitch_fractions(orbit))",
           ("tests/test_wing_pitch_orbits.py::test_pitch_modes_are_labelled_and_3d_contains_the_longitudinal",)),
    Mutant("3-D map with the wings' pitch frozen", "flycas/stability3d.py",
           "[ca.vertcat(dv_h, angles, dx[10:13], dx[13:])]", "[ca.vertcat(dv_h, angles, dx[10:13], 0 * dx[13:])]",
           ("tests/test_wing_pitch_orbits.py::test_pitch_modes_are_labelled_and_3d_contains_the_longitudinal",)),
    Mutant("pitch-axis aerodynamic power from the added mass alone", "flycas/energetics.py",
           '"mean_pitch_aero_power_mW": float(w @ aero),', '"mean_pitch_aero_power_mW": float(w @ added),',
           ("tests/test_wing_pitch_orbits.py::test_pitch_response_and_energetics_of_the_passive_orbit",)),
    Mutant("hinge parameters accepted with the pitch prescribed", "flycas/problems.py",
           'if hinge and joint == "prescribed":', 'if hinge and joint == "never":',
           ("tests/test_wing_pitch.py::test_problem_file_errors_name_the_key",)),
    Mutant("orbit mirror without the pitch's mirror image", "flycas/symmetry.py",
           "np.r_[np.zeros(4), np.pi, 0.0]", "np.zeros(6)",
           ("tests/test_wing_pitch_orbits.py::test_fore_aft_symmetry_with_the_pitch_state",)),
    Mutant("passive hinge's symmetry judged by the prescribed pitch", "flycas/symmetry.py",
           "    f = _reference_axes_function(options) if options.pitch_state else wing_axes_function(options)",
           "    f = wing_axes_function(options)",
           ("tests/test_wing_pitch_orbits.py::test_fore_aft_symmetry_with_the_pitch_state",)),
    # --- error estimates of every discretisation; positive parts of the power (issue 25, item 6) -------------
    Mutant("span-quadrature estimate refines nothing", "flycas/accuracy.py",
           "span_model = dataclasses.replace(model, n_span=2 * model.n_span)",
           "span_model = dataclasses.replace(model, n_span=model.n_span)",
           ("tests/test_error_estimate.py::test_dickinson_hover_amplitude_and_multipliers_estimated_with_the_span_rule",)),
    Mutant("estimate totals without the span quadrature", "flycas/accuracy.py",
           'TOTAL_OF = ("time_mesh", "span_quadrature")', 'TOTAL_OF = ("time_mesh",)',
           ("tests/test_error_estimate.py::test_dickinson_hover_amplitude_and_multipliers_estimated_with_the_span_rule",)),
    Mutant("time-mesh estimate without Richardson's factor", "flycas/accuracy.py",
           "1.0 / (1.0 - 2.0 ** (-tr.order))", "1.0", (
               "tests/test_error_estimate.py::test_time_mesh_contribution_is_the_engines_richardson_estimate",)),
    Mutant("chord-Newton step with the wrong sign", "flycas/accuracy.py", "u = u - at.lu.solve(r)",
           "u = u + at.lu.solve(r)",
           ("tests/test_error_estimate.py::test_refinements_land_on_full_solves_of_the_refined_problems",)),
    Mutant("sign smoothing not sharpened", "flycas/accuracy.py",
           "coefficients=dataclasses.replace(coef, delta=0.5 * delta))",
           "coefficients=dataclasses.replace(coef, delta=delta))",
           ("tests/test_error_estimate.py::test_refinements_land_on_full_solves_of_the_refined_problems",)),
    Mutant("multiplier errors by the farthest match", "flycas/accuracy.py",
           'out["multiplier_errors"] = [factor * float(np.min(np.abs(mu_f - m))) for m in ref_mu]',
           'out["multiplier_errors"] = [factor * float(np.max(np.abs(mu_f - m))) for m in ref_mu]',
           ("tests/test_error_estimate.py::test_dickinson_hover_amplitude_and_multipliers_estimated_with_the_span_rule",)),
    Mutant("positive part: interpolant's constant doubled", "flycas/energetics.py", "    a[0] = c[0]\n",
           "    a[0] = 2.0 * c[0]\n",
           ("tests/test_energetics.py::test_mean_positive_part_of_trigonometric_polynomials_is_exact",)),
    Mutant("positive part integrated over the negative arcs", "flycas/energetics.py", "        if not rising:\n",
           "        if rising:\n",
           ("tests/test_energetics.py::test_mean_positive_part_of_trigonometric_polynomials_is_exact",)),
    Mutant("positive parts by the sum over the samples", "flycas/energetics.py",
           "    return mean_positive_part(joint), mean_positive_part(inertial)",
           "    return float(w @ np.maximum(joint, 0.0)), float(w @ np.maximum(inertial, 0.0))",
           ("tests/test_energetics.py::test_mean_positive_joint_power_converges_with_the_orbit",)),
    Mutant("collocation's positive parts from its Gauss points", "flycas/orbit.py",
           "uniform=lambda: sol.sample(2 * len(tau)))", "uniform=None)",
           ("tests/test_energetics.py::test_positive_part_of_a_collocation_orbit_is_resampled_uniformly",)),
    # --- issue 25: the engine at the edges ------------------------------------------------------------------
    Mutant("acceptance trusts the solver's flag", "flycas/periodic/solvers.py",
           "return bool(np.isfinite(residual) and residual <= tol)", "return bool(np.isfinite(residual))",
           (f"{T_EDGE}::test_a_solver_claiming_success_is_checked_by_the_measured_residual",)),
    Mutant("no guard against T -> 0", "flycas/periodic/guards.py",
           "return bool(not T > PERIOD_FLOOR * abs(T_guess))", "return False",
           (f"{T_EDGE}::test_degenerate_van_der_pol_starts_are_the_orbit_or_a_named_failure",)),
    Mutant("equilibria accepted as orbits", "flycas/periodic/guards.py",
           "    if a <= EQUILIBRIUM_AMPLITUDE:\n        return True", "    if False:\n        return True",
           (f"{T_EDGE}::test_the_equilibrium_guard_has_an_absolute_floor",)),
    Mutant("k-fold covers not noticed", "flycas/periodic/guards.py",
           "        if float(np.max(np.abs(Y - X))) <= COVER_TOL * a:", "        if False:",
           (f"{T_EDGE}::test_degenerate_van_der_pol_starts_are_the_orbit_or_a_named_failure",)),
    Mutant("trivial multiplier not deflated", "flycas/periodic/floquet.py",
           "    D = list(Jt[:, 1:, 1:])", "    D = list(F[:, 1:, 1:])",
           (f"{T_PER}::test_stuart_landau_analytic_orbit_and_multipliers",)),
    Mutant("Neimark-Sacker crossings not counted", "flycas/periodic/events.py",
           "    if n_complex:\n        out.events.append(bf.NEIMARK_SACKER)", "    if False:\n        out.events.append(bf.NEIMARK_SACKER)",
           (f"{T_EDGE}::test_neimark_sacker_found_when_another_pair_turns_complex_in_the_same_step",)),
    Mutant("branch point from the fixed-parameter monodromy", "flycas/periodic/orbit_continuation.py",
           "tests = bf.indicators(sol, self.fold_component(t), bp)", "tests = bf.indicators(sol, self.fold_component(t))",
           (f"{T_EDGE}::test_trimmed_branch_has_no_false_branch_points",)),
    Mutant("bordered determinant's sign ignored", "flycas/periodic/orbit_continuation.py",
           "bp = ev.bordered_determinant(at.lu) * (1.0 if float(np.dot(b, t)) >= 0 else -1.0)", "bp = 1.0",
           (f"{T_EDGE}::test_trimmed_branch_still_finds_a_true_branch_point",)),
    Mutant("an unlocated event dropped", "flycas/periodic/orbit_continuation.py",
           'events.append((b.sigma, "unlocated", (kind, why), b))', "pass",
           (f"{T_EDGE}::test_a_failed_location_leaves_an_unlocated_event",)),
    Mutant("the mesh never follows the orbit", "flycas/periodic/mesh.py",
           "    return equidistribute(disc.mesh, rho, disc.N if N_new is None else int(N_new)), quality",
           "    return np.linspace(0.0, 1.0, (disc.N if N_new is None else int(N_new)) + 1), quality",
           (f"{T_EDGE}::test_relaxation_mu10_from_a_circle_meets_its_tolerance",)),
    Mutant("collocation state estimate compares the solution with itself", "flycas/periodic/accuracy.py",
           "Wf = np.asarray(w_f).reshape(fine.intervals, d + 1, ode.ns)[::2, 0, :]",
           "Wf = Wc",
           (f"{T_EDGE}::test_relaxation_error_estimate_is_the_size_of_the_actual_error",)),
    Mutant("no homoclinic end", "flycas/periodic/orbit_continuation.py",
           "    if not sol.period > track.options.homoclinic_period_ratio * T_min:\n        return None",
           "    if True:\n        return None",
           (f"{T_EDGE}::test_branch_towards_a_homoclinic_orbit_ends_there_with_its_limit",)),
    Mutant("a beat's phase may be a whole beat", "flycas/control/beat_map.py",
           "        if not 0.0 <= v < 1.0:\n            raise FlycasError(f\"{name} = {v!r}: expected a fraction of a beat",
           "        if not 0.0 <= v <= 1.0:\n            raise FlycasError(f\"{name} = {v!r}: expected a fraction of a beat",
           ("tests/test_control3d.py::test_beat_phases_outside_a_beat_are_refused_before_any_work",)),
    Mutant("a chord iteration trusted on CasADi's word", "flycas/periodic/solvers.py",
           "                ok = accept(float(np.max(np.abs(F))) if F.size else 0.0, solver.tol)",
           "                ok = True",
           (f"{T_EDGE}::test_canard_explosion_planar_counts_and_liouville",)),
    Mutant("a landing left at the chord's tolerance", "flycas/periodic/orbit_continuation.py",
           "        got = track.correct(y, a.inputs.replace(tangent=border, predictor=y), a.at, polish=True)",
           "        got = track.correct(y, a.inputs.replace(tangent=border, predictor=y), a.at)",
           ("tests/test_continuation.py::test_fold_curve_of_the_hopf_normal_form_is_analytic",)),
    Mutant("KINSOL's iteration count not enforced", "flycas/periodic/solvers.py",
           "        if success and its > solver.max_iter:", "        if False:",
           (f"{T_EDGE}::test_max_iter_limits_the_iterations_of_both_plugins",)),
    Mutant("CasADi's warnings not captured", "flycas/periodic/solvers.py",
           "    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), np.errstate(all=\"ignore\"):",
           "    with np.errstate(all=\"ignore\"):",
           (f"{T_EDGE}::test_casadi_warnings_do_not_flood_stderr_and_are_logged_once_each",)),
    # --- issue 27: results are data, warm starts by content --------------------------------------------------
    Mutant("warm start by object identity", "flycas/periodic/tangent.py",
           "return self.system_digest == system.digest and (mesh is None or np.array_equal(self.mesh, mesh))",
           "return False",
           (f"{T_DATA}::test_autonomous_chain_takes_the_warm_path_every_step_also_after_the_caches_are_gone",)),
    Mutant("pickled solutions lose their estimate", "flycas/periodic/solve.py",
           '            state["_estimate"] = self._estimate', '            state["_estimate_wanted"] = False',
           (f"{T_DATA}::test_solution_pickles_with_its_estimate_and_warm_record",)),
    # --- issue 28: diagrams, user units, animation, reports ---------------------------------------------------
    Mutant("branch diagram: stability not toggled at a located bifurcation", "flycas/diagrams.py",
           "                state = not state\n", "                state = state\n",
           ("tests/test_diagrams.py::test_segments_split_at_located_points_and_never_guess",)),
    Mutant("branch diagram split at bracketed (unlocated) points too", "flycas/diagrams.py",
           "if sp.located and sp.changes_stability and 0 <= sp.index < n - 1:",
           "if sp.changes_stability and 0 <= sp.index < n - 1:",
           ("tests/test_diagrams.py::test_segments_split_at_located_points_and_never_guess",)),
    Mutant("sweep map: stability outline off max|mu| = 1", "flycas/diagrams.py",
           'cs = ax.contour(xv, yv, mu, levels=[1.0], colors="w", linewidths=1.6)',
           'cs = ax.contour(xv, yv, mu, levels=[1.02], colors="w", linewidths=1.6)',
           ("tests/test_diagrams.py::test_controller_map_shows_max_mu_with_the_stable_outline_at_one",)),
    Mutant("controller map coloured by the climb speed", "flycas/diagrams.py",
           'return "max_abs_multiplier" if any(d.startswith("controller_")',
           'return "mean_vz" if any(d.startswith("controller_")',
           ("tests/test_diagrams.py::test_controller_map_shows_max_mu_with_the_stable_outline_at_one",)),
    Mutant("continuation message in internal units", "flycas/branches.py",
           'return f"{name} = {_user(sp.field, internal):.{digits}g}{sp.unit_text}"',
           'return f"{name} = {internal:.{digits}g}{sp.unit_text}"',
           ("tests/test_fly_continuation.py::test_user_message_is_built_from_the_status_and_the_end_point",)),
    Mutant("animation: wing tip at the chord's semi-axis", "flycas/animation.py",
           "        tip = centre + a * s\n", "        tip = centre + b * s\n",
           ("tests/test_animation.py::test_gif_frames_show_the_wing_tips_where_the_kinematics_put_them",)),
    Mutant("animation: wings frozen at the first frame's phase", "flycas/animation.py",
           "axes = [np.asarray(v).ravel() for v in f(traj.t[i], P.to_vector())]",
           "axes = [np.asarray(v).ravel() for v in f(traj.t[0], P.to_vector())]",
           ("tests/test_animation.py::test_gif_frames_show_the_wing_tips_where_the_kinematics_put_them",)),
    Mutant("symmetry: v_x not mirrored", "flycas/symmetry.py",
           "_R = np.array([-1.0, 1.0, -1.0, -1.0])", "_R = np.array([1.0, 1.0, -1.0, -1.0])",
           ("tests/test_reports.py::test_orbit_report_names_the_model_the_header_changes_and_the_symmetry",)),
    Mutant("result files 0600 whatever the umask", "flycas/io.py",
           "os.fchmod(fd, _mode_for(path))", "os.fchmod(fd, 0o600)",
           ("tests/test_reports.py::test_json_files_follow_the_umask",)),
    Mutant("pitch axis checked against the full chord", "flycas/plausibility.py",
           "if abs(s_y) > half * (1 + 1e-12):", "if abs(s_y) > 2 * half * (1 + 1e-12):",
           ("tests/test_reports.py::test_a_pitch_axis_outside_the_wing_is_a_plausibility_warning",)),
    Mutant("radians hint only below 1 deg", "flycas/measured_kinematics.py",
           "extent <= math.pi + 1e-9", "extent <= 1.0",
           ("tests/test_reports.py::test_measured_kinematics_example_ships_and_radians_get_a_hint",)),
    # --- equilibria, Hopf points, folds and the cycles born at Hopf points (issue 26) --------------------------
    Mutant("l1 without the factor 2 on B(q, h11)", "flycas/periodic/hopf.py",
           "2 * (w @ fm.B_complex(x, p, q, h11))", "(w @ fm.B_complex(x, p, q, h11))",
           (f"{T_EQ}::test_brusselator_first_lyapunov_coefficient_against_the_planar_formula",)),
    Mutant("h20 with the resolvent's sign flipped", "flycas/periodic/hopf.py",
           "h20 = np.linalg.solve(2j * omega * np.eye(n) - A, fm.B_complex(x, p, q, q))",
           "h20 = np.linalg.solve(A - 2j * omega * np.eye(n), fm.B_complex(x, p, q, q))",
           (f"{T_EQ}::test_brusselator_first_lyapunov_coefficient_against_the_planar_formula",)),
    Mutant("Hopf defining system of a real pair", "flycas/periodic/hopf.py",
           "(Aqr + om * qi) / om_ref", "(Aqr - om * qi) / om_ref",
           (f"{T_EQ}::test_first_lyapunov_coefficient_of_the_hopf_normal_form",)),
    Mutant("transversality without the equilibrium's drift", "flycas/periodic/hopf.py",
           "dAq = fm.Jp_complex(x, p, q, e) + fm.B_complex(x, p, q, x_lam)", "dAq = fm.Jp_complex(x, p, q, e)",
           (f"{T_EQ}::test_first_lyapunov_coefficient_from_the_amplitudes_of_computed_cycles",)),
    Mutant("a real pair +-kappa taken for a Hopf pair", "flycas/periodic/hopf.py",
           "if prod > 0 and a.imag != 0:", "if prod != 0:", (f"{T_EQ}::test_a_neutral_saddle_is_not_a_hopf_point",)),
    Mutant("bialternate product with a sign flipped", "flycas/periodic/hopf.py",
           "out[i, j] = -A[p, s]", "out[i, j] = A[p, s]",
           (f"{T_EQ}::test_bialternate_determinant_is_the_product_of_eigenvalue_sums",)),
    Mutant("every eigenvalue in the right half plane counted as real", "flycas/periodic/equilibrium.py",
           "return int(np.sum(pos & (lam.imag == 0))), int(np.sum(pos & (lam.imag != 0)))",
           "return int(np.sum(pos)), 0",
           (f"{T_EQ}::test_lorenz_nontrivial_equilibria_lose_stability_at_the_subcritical_hopf_point",)),
    Mutant("equilibrium accepted on the solver's word", "flycas/periodic/equilibrium.py",
           "    elif residual > tol:\n", "    elif False:\n",
           (f"{T_EQ}::test_equilibrium_of_the_brusselator_with_its_spectrum_and_result_discipline",)),
    Mutant("fold test on the wrong sign", "flycas/periodic/equilibrium_continuation.py",
           "fold_change = a.t_lambda * b.t_lambda < 0", "fold_change = a.t_lambda * b.t_lambda > 0",
           (f"{T_EQ}::test_folds_of_equilibria_located_with_the_branch_passing_through_them",)),
    Mutant("tangent bordered by the parameter, not by the previous tangent", "flycas/periodic/equilibrium_continuation.py",
           "M = np.vstack([J, border[None, :]])", "M = np.vstack([J, np.eye(self.n + 1)[-1:]])",
           (f"{T_EQ}::test_folds_of_equilibria_located_with_the_branch_passing_through_them",)),
    Mutant("two events in one step accepted as one", "flycas/periodic/equilibrium_continuation.py",
           '    return None, f"{counts}: more than one crossing in one step"', "    return None, \"\"",
           (f"{T_EQ}::test_two_events_in_one_step_are_separated_or_kept_unlocated",)),
    Mutant("fold's normal-form coefficient a without the 1/2", "flycas/periodic/equilibrium_fold.py",
           "a = 0.5 * float(w @ np.asarray(fm.B(x, p, q, q), dtype=float).ravel())",
           "a = float(w @ np.asarray(fm.B(x, p, q, q), dtype=float).ravel())",
           (f"{T_EQ}::test_saddle_node_normal_form",)),
    Mutant("first cycle on the side without cycles", "flycas/periodic/hopf_cycles.py",
           "dlam = -hopf.c1.real * z * z / hopf.alpha_prime", "dlam = hopf.c1.real * z * z / hopf.alpha_prime",
           (f"{T_EQ}::test_brusselator_supercritical_hopf_and_the_cycle_branch_from_it",)),
    Mutant("first cycle ten times the requested amplitude", "flycas/periodic/hopf_cycles.py",
           "z = amplitude / (math.sqrt(2.0) * float(np.linalg.norm(hopf.q / s)))",
           "z = 10 * amplitude / (math.sqrt(2.0) * float(np.linalg.norm(hopf.q / s)))",
           (f"{T_EQ}::test_finite_difference_brusselator_hopf_point_and_branch_switching_without_a_guess",)),
    Mutant("expressions may call any function", "flycas/ode_expressions.py",
           "        if name not in FUNCTIONS:\n            raise bad(f\"the function {name!r}\")\n", "",
           ("tests/test_equilibrium_problems.py::test_expressions_that_are_not_arithmetic_are_refused",)),
    Mutant("equilibria drawn stable where they are not", "flycas/diagrams.py",
           "return Curve(branch.parameter, \"\", qname, \"\", x, yy, branch.stable, tuple(special), None, label=\"equilibria\")",
           "return Curve(branch.parameter, \"\", qname, \"\", x, yy, ~branch.stable, tuple(special), None, label=\"equilibria\")",
           ("tests/test_equilibrium_diagrams.py::test_the_equilibria_change_from_solid_to_dashed_exactly_at_the_hopf_point",)),
    # --- issue 30: multiplier gradients, smooth stability constraints, design for stability ------------------
    Mutant("bilinear map with (1 + s) for (1 - s)", "flycas/periodic/stability_constraints.py",
           "poly = P.polymul(P.polypow([1.0, 1.0], k), P.polypow([1.0, -1.0], n - k))",
           "poly = P.polymul(P.polypow([1.0, 1.0], k), P.polypow([1.0, 1.0], n - k))",
           ("tests/test_stability_constraints.py::test_conditions_hold_exactly_inside_the_circle_on_random_matrices",)),
    Mutant("Hurwitz matrix shifted by one coefficient", "flycas/periodic/stability_constraints.py",
           "return [_determinant([[coef(2 * (j + 1) - (i + 1)) for j in range(k)] for i in range(k)]) for k in orders]",
           "return [_determinant([[coef(2 * (j + 1) - (i + 2)) for j in range(k)] for i in range(k)]) for k in orders]",
           ("tests/test_stability_constraints.py::test_conditions_hold_exactly_inside_the_circle_on_random_matrices",)),
    Mutant("Lienard-Chipart minors of the wrong parity", "flycas/periodic/stability_constraints.py",
           "return list(range(n - 1, 1, -2))", "return list(range(n - 2, 1, -2))",
           ("tests/test_stability_constraints.py::test_conditions_hold_exactly_inside_the_circle_on_random_matrices",)),
    Mutant("deflation by (z + lambda)", "flycas/periodic/stability_constraints.py",
           "b[k - 1] = c[k] + lam * b[k]", "b[k - 1] = c[k] - lam * b[k]",
           ("tests/test_stability_constraints.py::test_deflation_removes_the_trivial_multiplier",)),
    Mutant("multiplier gradient without the left-right normalisation's phase", "flycas/periodic/multiplier_sensitivity.py",
           "dmu[i] = np.array([W[:, i].conj() @ dMs[j] @ V[:, i] for j in range(k)]) / whv[i]",
           "dmu[i] = np.array([W[:, i].conj() @ dMs[j] @ V[:, i] for j in range(k)]) / np.abs(whv[i])",
           ("tests/test_multiplier_sensitivity.py::test_fly_gradients_match_central_differences_of_re_solved_orbits",)),
    Mutant("the orbit held fixed when p moves (no implicit derivative)", "flycas/periodic/multiplier_sensitivity.py",
           "cols.append(-lu.solve(np.asarray(S[:, nu].todense()).ravel()))",
           "cols.append(0.0 * lu.solve(np.asarray(S[:, nu].todense()).ravel()))",
           ("tests/test_multiplier_sensitivity.py::test_hopf_normal_form_gradients_are_the_closed_form",)),
    Mutant("d|mu| without the conjugate", "flycas/periodic/multiplier_sensitivity.py",
           "dabs = np.real(np.conj(mu)[:, None] * dmu) / absmu[:, None]",
           "dabs = np.real(mu[:, None] * dmu) / absmu[:, None]",
           ("tests/test_multiplier_sensitivity.py::test_fly_gradients_match_central_differences_of_re_solved_orbits",)),
    Mutant("stability constraint at rho = 1 whatever the radius", "flycas/periodic/design_nlp.py",
           "rho = rho_x[0] if self.minimize_radius else rho_p[0]", "rho = rho_x[0] if self.minimize_radius else 1.0",
           ("tests/test_stability_constraints.py::test_stability_constrained_optimum_lies_on_the_analytic_boundary",)),
    Mutant("closed loop's commands swapped (u_k for u_(k-1))", "flycas/stability_design.py",
           'INPUTS = ("actuator_previous", "actuator_current")', 'INPUTS = ("actuator_current", "actuator_previous")',
           ("tests/test_stability_design.py::test_closed_loop_expression_is_flycas_control_on_the_orbits_own_steps",)),
    Mutant("closed loop's bilinear term without the gains' linear part", "flycas/stability_design.py",
           "G = np.column_stack([M(np.eye(nl)[a], np.eye(nk)[j]) - c - E[:, a] - F[:, j]",
           "G = np.column_stack([M(np.eye(nl)[a], np.eye(nk)[j]) - c - E[:, a]",
           ("tests/test_stability_design.py::test_closed_loop_expression_is_flycas_control_on_the_orbits_own_steps",)),
    Mutant("the fly's NLP ignores its radius", "flycas/optimize.py",
           "rho=1.0 if radius is None else float(radius), aux=[target_power]", "rho=1.0, aux=[target_power]",
           ("tests/test_stability_design.py::test_pareto_front_points_are_converged_orbits_on_or_inside_their_radius",)),
    # issue 32, fly-side gap classes
    Mutant("fractional latency: sensing offset frac(L) for frac(-L)", "flycas/control/controller.py",
           "offset = (-latency) % 1.0", "offset = latency % 1.0", (T32_FRACTIONAL,)),
    Mutant("fractional latency: previous command's effect on the sensed state dropped", "flycas/control/closed_loop.py",
           "M[Y(1), U] = G0", "M[Y(1), U] = 0.0 * G0", (T32_FRACTIONAL,)),
    Mutant("closed-loop pause simulated at the default centre and width", "flycas/control/simulation.py",
           "return input_values(a, b, law.actuation_phase, law.pause_phase, law.pause_half_width)",
           "return input_values(a, b, law.actuation_phase)",
           ("tests/test_control.py::test_pause_in_closed_loop_is_the_delay_line_with_a_pause",)),
    Mutant("mean positive joint power of |P| for max(P, 0)", "flycas/energetics.py",
           "return mean_positive_part(joint), mean_positive_part(inertial)",
           "return mean_positive_part(np.abs(joint)), mean_positive_part(inertial)",
           ("tests/test_energetics.py::"
            "test_mean_positive_joint_power_is_the_trapezoid_rule_of_max_p_0_within_its_kink_bound",)),
    Mutant("unit scale: wing-pitch damping 1e-6 for 1e-3 per uN mm ms/rad", "flycas/params.py",
           '"uN mm ms/rad", 1e-3, 0.0', '"uN mm ms/rad", 1e-6, 0.0',
           ("tests/test_params.py::test_every_unit_conversion_gives_the_literal_internal_value",)),
    Mutant("measured kinematics: # period_ms read as a frequency", "flycas/measured_kinematics.py",
           '("period_ms", lambda v: 1e3 / v)', '("period_ms", lambda v: v)',
           ("tests/test_measured_kinematics.py::"
            "test_period_ms_header_sets_the_frequency_and_the_phases_of_unevenly_timed_samples",)),
    Mutant("deviation phase subtracted (model)", "flycas/kinematics.py",
           "ca.cos(P.deviation_harmonic_N * wt + P.deviation_phase)",
           "ca.cos(P.deviation_harmonic_N * wt - P.deviation_phase)", (T32_DEVIATION,)),
    Mutant("deviation phase subtracted (paper waveform samples)", "flycas/kinematics_families.py",
           "np.cos(k.deviation_harmonic_N * x + k.deviation_phase),",
           "np.cos(k.deviation_harmonic_N * x - k.deviation_phase),", (T32_DEVIATION,)),
    Mutant("optimize --json exits 0 on a failed solve", "flycas/cli.py",
           "        _print_json(d)\n        return EXIT_OK if res.success else EXIT_FAILED\n",
           "        _print_json(d)\n        return EXIT_OK\n", (f"{T32_JSON}[optimize]",)),
    Mutant("orbit exits 0 on a failed solve", "flycas/cli.py",
           "    return EXIT_OK if orbit.success else EXIT_FAILED", "    return EXIT_OK", (f"{T32_JSON}[orbit]",)),
    Mutant("sweep exits 0 with failed points", "flycas/cli.py",
           "    return EXIT_OK if res.n_failed == 0 else EXIT_FAILED", "    return EXIT_OK", (f"{T32_JSON}[sweep]",)),
    Mutant("continue exits 0 on a failed branch", "flycas/cli.py",
           "changes))\n    return EXIT_OK if res.success else EXIT_FAILED", "changes))\n    return EXIT_OK",
           (f"{T32_JSON}[continue]",)),
    Mutant("continue (equilibrium) exits 0 on a failed branch", "flycas/cli.py",
           "    return EXIT_OK if study.success else EXIT_FAILED", "    return EXIT_OK",
           (f"{T32_JSON}[continue equilibrium]",)),
    Mutant("simulate exits 0 on a failed integration", "flycas/cli.py",
           's")\n    return EXIT_OK if res.success else EXIT_FAILED', 's")\n    return EXIT_OK',
           ("tests/test_cli.py::test_a_failed_free_flight_exits_1_with_json",)),
    Mutant("infeasible NLP without a radius formats rho = None (the bug issue 32 found)", "flycas/optimize.py",
           "        message += (f\" (no design within the bounds has max|mu| <= {rho:g})\" if stable_nlp else\n",
           "        message += (f\" (no design within the bounds has max|mu| <= {rho:g})\" if True else\n",
           (f"{T32_JSON}[optimize]",)),
    Mutant("sweep checkpoint identity without the fixed parameters", "flycas/sweep.py", _DIGEST,
           _DIGEST.replace("self.to_dict()", '{k: v for k, v in self.to_dict().items() if k != "params"}'),
           (T32_IDENTITY,)),
    Mutant("sweep checkpoint identity without the transcription", "flycas/sweep.py", _DIGEST,
           _DIGEST.replace("self.to_dict()", '{k: v for k, v in self.to_dict().items() if k != "transcription"}'),
           (T32_IDENTITY,)),
    Mutant("sweep checkpoint identity without the controller", "flycas/sweep.py", _DIGEST,
           _DIGEST.replace("self.to_dict()", '{k: v for k, v in self.to_dict().items() if k != "controller"}'),
           (T32_IDENTITY,)),
    Mutant("problem-file open lower end accepted", "flycas/problems.py",
           "ok = (v > lo if open_lo else v >= lo) and v <= hi", "ok = v >= lo and v <= hi",
           (T32_RANGES, "tests/test_problems.py::test_open_range_ends_through_a_problem_file")),
    Mutant("equilibrium-file open lower end accepted", "flycas/equilibrium_problems.py",
           "ok = math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi",
           "ok = math.isfinite(v) and v >= lo and v <= hi", (T32_RANGES,)),
    Mutant("parameter open lower end accepted", "flycas/params.py",
           "bad_lo = v < self.lo or (self.lo_open and v == self.lo)", "bad_lo = v < self.lo", (T32_RANGES,)),
    # issue 32, survivors of benchmarks/mutation_scan.py (mutmut) on flycas/measured_kinematics.py
    Mutant("measured frequency not carried into the parameters", "flycas/measured_kinematics.py",
           "        if self.frequency_hz is not None:\n", "        if self.frequency_hz is None:\n",
           (f"{T_MEAS}::test_params_carry_the_files_frequency_onto_the_given_base",)),
    Mutant("measured kinematics onto the default fly, not the given base", "flycas/measured_kinematics.py",
           "base = FlyParams() if base is None else base\n        values = {}",
           "base = FlyParams()\n        values = {}",
           (f"{T_MEAS}::test_params_carry_the_files_frequency_onto_the_given_base",)),
    Mutant("order 0 refused", "flycas/measured_kinematics.py", "isinstance(order, bool) or order < 0)",
           "isinstance(order, bool) or order <= 0)",
           (f"{T_MEAS}::test_order_and_sample_count_checks_sit_at_their_documented_ends",)),
    Mutant("three samples refused", "flycas/measured_kinematics.py", "or n_samples < 3:", "or n_samples < 4:",
           (f"{T_MEAS}::test_order_and_sample_count_checks_sit_at_their_documented_ends",)),
    Mutant("radians hint from |mean| - amplitude", "flycas/measured_kinematics.py",
           "extent = max(abs(m) + a for m, a", "extent = max(abs(m) - a for m, a",
           (f"{T_MEAS}::test_a_file_in_radians_is_told_apart_by_the_extent_of_its_angles",)),
    # the permutation parity of the bordered determinant (rewritten on lists this session)
    Mutant("bordered determinant's permutation parity always even", "flycas/periodic/events.py",
           "return 1.0 if (len(perm) - cycles) % 2 == 0 else -1.0", "return 1.0",
           ("tests/test_continuation.py::test_bordered_determinant_is_the_sign_and_geometric_mean_of_det",)),
    # issue 32, survivors of the scan on flycas/kinematics_families.py (fourier_fit_error's rates untested)
    Mutant("Fourier fit's acceleration error with the wrong sign of the exact waveform's", "flycas/kinematics_families.py",
           "d2 = np.fft.irfft(F * (-(kk ** 2))", "d2 = np.fft.irfft(F * (kk ** 2)",
           ("tests/test_kinematics_families.py::test_fit_error_rates_are_the_finite_differences_of_the_difference",)),
    Mutant("Fourier fit's relative rate 1 where the waveform does not move", "flycas/kinematics_families.py",
           'out["rate"][row] / peak if peak > 0 else 0.0', 'out["rate"][row] / peak if peak > 0 else 1.0',
           ("tests/test_kinematics_families.py::test_fit_error_rates_are_the_finite_differences_of_the_difference",)),
    # issue 32, engine gap classes
    # (continuation options and stop conditions; bifurcation tests in unusual configurations; names end in "[i32e]")
    Mutant("continuation ignores the upper bound [i32e]", "flycas/periodic/orbit_continuation.py",
           "for v in (lo, hi):", "for v in (lo,):",
           ("tests/test_continuation.py::test_bounds_end_the_branch_at_the_bound",)),
    Mutant("continuation ignores the lower bound [i32e]", "flycas/periodic/orbit_continuation.py",
           "for v in (lo, hi):", "for v in (hi,):",
           ("tests/test_continuation.py::test_bounds_end_the_branch_at_the_bound",)),
    Mutant("continuation steps grow past max_step [i32e]", "flycas/periodic/orbit_continuation.py",
           "ds = min(ds * opts.grow, opts.max_step)", "ds = ds * opts.grow",
           ("tests/test_continuation.py::test_steps_grow_by_grow_after_fast_steps_up_to_max_step",)),
    Mutant("continuation grows by 1.5 whatever grow [i32e]", "flycas/periodic/orbit_continuation.py",
           "ds = min(ds * opts.grow, opts.max_step)", "ds = min(ds * 1.5, opts.max_step)",
           ("tests/test_continuation.py::test_steps_grow_by_grow_after_fast_steps_up_to_max_step",)),
    Mutant("continuation's fast step is 3 iterations whatever fast_iter [i32e]", "flycas/periodic/orbit_continuation.py",
           "if b.iterations <= opts.fast_iter:", "if b.iterations <= 3:",
           ("tests/test_continuation.py::test_steps_grow_by_grow_after_fast_steps_up_to_max_step",)),
    Mutant("continuation halves a rejected step whatever shrink [i32e]", "flycas/periodic/orbit_continuation.py",
           "ds = max(ds * opts.shrink, opts.min_step)", "ds = max(ds * 0.5, opts.min_step)",
           ("tests/test_continuation.py::test_rejected_steps_shrink_by_shrink_down_to_min_step",)),
    Mutant("continuation's tangent angle limit fixed at 20 deg [i32e]", "flycas/periodic/orbit_continuation.py",
           "cos_max = math.cos(math.radians(opts.max_angle_deg))", "cos_max = math.cos(math.radians(20.0))",
           ("tests/test_continuation.py::test_rejected_steps_shrink_by_shrink_down_to_min_step",)),
    Mutant("continuation fails at the first step instead of min_step [i32e]", "flycas/periodic/orbit_continuation.py",
           "if ds <= opts.min_step * (1 + 1e-12):", "if ds <= opts.step * (1 + 1e-12):",
           ("tests/test_continuation.py::test_rejected_steps_shrink_by_shrink_down_to_min_step",)),
    Mutant("continuation's user values tested with the wrong sign [i32e]", "flycas/periodic/orbit_continuation.py",
           "if (za[k] - v) * (zb[k] - v) < 0 or (zb[k] == v and za[k] != v):",
           "if (za[k] - v) * (zb[k] - v) > 0 or (zb[k] == v and za[k] != v):",
           ("tests/test_continuation.py::test_user_values_are_landed_on_exactly",)),
    Mutant("continuation ignores direction [i32e]", "flycas/periodic/orbit_continuation.py",
           "pt = oriented(pt, direction * np.sign(track.fold_component(pt.t)))",
           "pt = oriented(pt, np.sign(track.fold_component(pt.t)))",
           ("tests/test_continuation.py::test_bounds_end_the_branch_at_the_bound",)),
    Mutant("continuation reports every kind whatever detect [i32e]", "flycas/periodic/orbit_continuation.py",
           "if payload in detect:", "if True:",
           ("tests/test_continuation.py::test_detect_restricts_the_reported_kinds",)),
    Mutant("a branch point reported at every fold [i32e]", "flycas/periodic/events.py",
           "out.events.append(bf.FOLD)", "out.events += [bf.FOLD, bf.BRANCH_POINT]",
           ("tests/test_continuation.py::test_hopf_fold_located_at_minus_a_quarter",)),
    Mutant("Neimark-Sacker detected by its product's sign [i32e]", "flycas/periodic/events.py",
           "out.events.append(bf.NEIMARK_SACKER)",
           "out.events.append(bf.NEIMARK_SACKER)\n    elif changed(bf.NEIMARK_SACKER):\n        "
           "out.events.append(bf.NEIMARK_SACKER)",
           ("tests/test_edges.py::test_a_pair_splitting_inside_the_unit_circle_is_no_neimark_sacker_point",)),
    Mutant("sign rule counts a pair turning real as Neimark-Sacker [i32e]", "flycas/periodic/bifurcation.py",
           'if kind == NEIMARK_SACKER and a["n_complex"] != b["n_complex"]:', "if False:",
           ("tests/test_edges.py::test_a_pair_splitting_inside_the_unit_circle_is_no_neimark_sacker_point",)),
    Mutant("trivial multiplier by the real part of the alignment [i32e]", "flycas/periodic/floquet.py",
           "align = [abs(np.vdot(V[:, i], d))", "align = [np.real(np.vdot(V[:, i], d))",
           ("tests/test_floquet.py::test_trivial_multiplier_identified_whatever_the_eigenvectors_phase_and_scale",)),
    Mutant("trivial multiplier alignment not normalised by the eigenvector [i32e]", "flycas/periodic/floquet.py",
           "/ max(np.linalg.norm(V[:, i]) * np.linalg.norm(d), 1e-300)", "/ max(np.linalg.norm(d), 1e-300)",
           ("tests/test_floquet.py::test_trivial_multiplier_identified_whatever_the_eigenvectors_phase_and_scale",)),
    Mutant("Liouville check's error absolute [i32e]", "flycas/periodic/diagnostics.py",
           "abs(prod - ref) / abs(ref)", "abs(prod - ref)",
           ("tests/test_periodic.py::test_liouville_checks_flag_a_one_percent_corruption_of_a_strongly_contracting_orbit",)),
    Mutant("own-quadrature Liouville error absolute [i32e]", "flycas/periodic/solve.py",
           '"error": abs(logp - integral)', '"error": abs(np.exp(logp) - np.exp(integral))',
           ("tests/test_periodic.py::test_liouville_checks_flag_a_one_percent_corruption_of_a_strongly_contracting_orbit",)),
    Mutant("doubled shooting problem with twice the steps per interval [i32e]", "flycas/periodic/curves.py",
           "return MultipleShooting(2 * tr.intervals, tr.steps, mesh)",
           "return MultipleShooting(2 * tr.intervals, 2 * tr.steps, mesh)",
           ("tests/test_continuation.py::test_rossler_period_doubling_and_branch_switching_on_multiple_shooting",)),
    Mutant("eigen extension twisted the other way [i32e]", "flycas/periodic/system.py",
           "c, s = ca.cos(theta), ca.sin(theta)", "c, s = ca.cos(theta), -ca.sin(theta)",
           ("tests/test_continuation.py::test_neimark_sacker_point_and_curve_of_a_small_model_are_analytic",)),
    Mutant("homoclinic end at 1000 T_min whatever homoclinic_period_ratio [i32e]",
           "flycas/periodic/orbit_continuation.py",
           "if not sol.period > track.options.homoclinic_period_ratio * T_min:", "if not sol.period > 1e3 * T_min:",
           ("tests/test_edges.py::test_homoclinic_period_ratio_ends_the_branch_where_the_period_first_exceeds_it",)),
    Mutant("deflation bases normalised by the first flow vector's length [i32e]", "flycas/periodic/floquet.py",
           "U = V / np.linalg.norm(V, axis=1, keepdims=True)", "U = V / np.linalg.norm(V[0])",
           ("tests/test_floquet.py::test_autonomous_multipliers_whatever_the_flow_vectors_scale",)),
    Mutant("trivial eigenvector the flow vector as given [i32e]", "flycas/periodic/floquet.py",
           "V[:, trivial] = flow[0] / np.linalg.norm(flow[0])", "V[:, trivial] = flow[0]",
           ("tests/test_floquet.py::test_autonomous_multipliers_whatever_the_flow_vectors_scale",)),
    Mutant("a chain finished after Ctrl-C is saved", "flycas/sweep.py",
           "    if stop is not None and stop.is_set():\n        # Ctrl-C reached", "    if False:\n        # Ctrl-C reached",
           ("tests/test_sweep.py::test_an_interrupt_saves_the_finished_chains_only_and_resumes[swallowed]",)),
    Mutant("a wrapped Ctrl-C in a sweep is an engine failure", "flycas/sweep.py",
           "if not isinstance(err, KeyboardInterrupt) and not stop.is_set():",
           "if not isinstance(err, KeyboardInterrupt):",
           ("tests/test_sweep.py::test_an_interrupt_saves_the_finished_chains_only_and_resumes[wrapped]",)),
    Mutant("every engine error in a sweep is an interrupt", "flycas/sweep.py",
           "if not isinstance(err, KeyboardInterrupt) and not stop.is_set():",
           "if False:",
           ("tests/test_sweep.py::test_an_engine_error_without_a_stop_is_not_called_an_interrupt",)),
    Mutant("a wrapped Ctrl-C is exit 1", "flycas/cli.py",
           "        if _caused_by_interrupt(err):\n", "        if False:\n",
           ("tests/test_cli.py::test_an_interrupt_wrapped_by_a_c_extension_is_exit_130",)),
    # issue 32, flycas/kinematics_families.py (the scan's gaps closed by owner tests)
    Mutant("the Nyquist harmonic allowed in the paper waveforms' FFT [scankf]", "flycas/kinematics_families.py",
           "if n > n_fft // 2 - 1:", "if n > n_fft // 2:",
           ("tests/test_kinematics_families.py::test_paper_waveforms_refuse_the_nyquist_harmonic_and_name_the_n_fft_that_works",)),
    Mutant("fit error's spectral rate on an odd grid drops a sample [scankf]", "flycas/kinematics_families.py",
           "d1 = np.fft.irfft(F * (1j * kk), n=n_grid, axis=1)", "d1 = np.fft.irfft(F * (1j * kk), axis=1)",
           ("tests/test_kinematics_families.py::test_fit_error_rates_are_the_finite_differences_of_the_difference[8.0-8191]",)),
    Mutant("family objects of other modules (flycas.control) rejected [scankf]", "flycas/kinematics_families.py",
           'if all(hasattr(spec, a) for a in ("angles", "orders", "coefficient_names", "family")):',
           'if False:',
           ("tests/test_kinematics_families.py::test_kinematics_from_builds_the_family_from_a_name_a_dict_or_an_object",)),
]
EQUIVALENT: dict[str, str] = {
    "trivial multiplier not deflated": (
        "the deflated blocks decide nothing a test can see: a planar orbit's nontrivial multiplier is det M / "
        "mu_trivial (the blocks unused), and for n > 2 the set whose product matches the exact det M is taken, so a "
        "wrong deflated set loses to the undeflated periodic-Schur set whenever that one is resolved -- as on every "
        "test problem; a problem where only the deflated set is resolved is a missing test (issue 32)"),
}
"""Mutants shown to be equivalent (name -> why no test can tell them apart)."""


def _copy_tree(dst: pathlib.Path) -> None:
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dst / name, symlinks=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "_build", ".ipynb_checkpoints"))
        elif src.exists():
            shutil.copy2(src, dst / name)


def _run(tree: pathlib.Path, tests, timeout: float) -> tuple[int, float, str]:
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    t0 = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider", *tests], cwd=tree,
                           env=env, capture_output=True, text=True, timeout=timeout)
        code, out = r.returncode, r.stdout + r.stderr
    except subprocess.TimeoutExpired:
        code, out = -1, "timeout"
    return code, time.perf_counter() - t0, out


def _apply(tree: pathlib.Path, m: Mutant) -> None:
    path = tree / m.path
    text = path.read_text()
    n = text.count(m.old)
    if n != 1:
        raise SystemExit(f"mutant {m.name!r}: the text to replace occurs {n} times in {m.path} (expected once)")
    path.write_text(text.replace(m.old, m.new))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", default="", help="only mutants whose name contains this text")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=900, help="seconds per mutant (default 900)")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if args.k.lower() in m.name.lower()]
    if args.list:
        for m in chosen:
            print(f"{m.name:50s} {m.path:32s} {' '.join(m.tests)}")
        return 0
    if not chosen:
        print(f"no mutant matches {args.k!r}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="flycas-mutants-") as tmp:
        base = pathlib.Path(tmp) / "base"
        base.mkdir()
        _copy_tree(base)
        for m in chosen:  # every mutant must apply, and its tests must pass on the unmutated tree
            if (base / m.path).read_text().count(m.old) != 1:
                raise SystemExit(f"mutant {m.name!r}: its text does not occur exactly once in {m.path}")
        tests = sorted({t for m in chosen for t in m.tests})
        code, dt, out = _run(base, tests, args.timeout * 2)
        if code != 0:
            print(out[-3000:])
            print(f"the unmutated tree fails the selected tests (exit {code}): fix that first", file=sys.stderr)
            return 1
        print(f"baseline: {len(tests)} test selections pass on the unmutated tree ({dt:.0f} s)\n")
        rows, killed = [], 0
        for m in chosen:
            tree = pathlib.Path(tmp) / "mutant"
            if tree.exists():
                shutil.rmtree(tree)
            tree.mkdir()
            _copy_tree(tree)
            _apply(tree, m)
            code, dt, _ = _run(tree, m.tests, args.timeout)
            # pytest exit 1: tests failed (killed); 0: passed (survived); anything else (collection error, timeout)
            # says nothing about the tests and is reported as an error
            verdict = ("killed" if code == 1 else "ERROR" if code not in (0, 5) else
                       "EQUIVALENT" if m.name in EQUIVALENT else "SURVIVED")
            killed += verdict == "killed"
            rows.append((m.name, m.path, verdict, dt))
            print(f"{verdict:10s} {dt:6.1f} s  {m.name}  ({m.path})", flush=True)
    n_eq = sum(r[2] == "EQUIVALENT" for r in rows)
    rate = 100.0 * killed / max(1, len(rows) - n_eq)
    print(f"\n{killed} of {len(rows) - n_eq} non-equivalent mutants killed: {rate:.0f} %"
          + (f" ({n_eq} equivalent: " + "; ".join(f"{k}: {v}" for k, v in EQUIVALENT.items()) + ")" if n_eq else ""))
    return 0 if killed == len(rows) - n_eq else 1


if __name__ == "__main__":
    sys.exit(main())
