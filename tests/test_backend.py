"""C code generation: compiled == VM, the compile cache (hit, corruption, rebuild), fall-back, and the exported C."""

import subprocess

import casadi as ca
import numpy as np
import pytest

from flycas import backend as codegen
from flycas.backend import CodegenWarning, CompilerSettings, compile_function
from flycas.export import export_c
from flycas.model import FlyModel, ModelOptions
from flycas.orbit import Condition, Newton, PeriodicProblem, solve_orbit
from flycas.phase import fly_ode, simulation_rhs
from flycas.params import FlyParams

from .conftest import random_params, random_state

needs_cc = pytest.mark.skipif(not codegen.compiler_available(), reason="no C compiler")


def _small_function(tag: float):
    x = ca.SX.sym("x", 3)
    return ca.Function("flycas_test_small", [x], [ca.sin(x) * tag + ca.dot(x, x)])


@needs_cc
def test_compiled_phase_rhs_and_jacobian_match_vm():
    ode = fly_ode(ModelOptions())
    f_vm, f_c = ode.phase_rhs("vm"), ode.phase_rhs("c")
    assert f_c.is_a("External")
    J_vm, J_c = f_vm.jacobian(), f_c.jacobian()
    rng = np.random.default_rng(30)
    for _ in range(10):
        prm = random_params(rng)
        s, tau = rng.normal(size=4) * [0.2, 0.2, 0.3, 0.02], rng.uniform(0, 1)
        T = prm.period
        for a, b in zip(f_vm(s, tau, prm.to_vector(), T), f_c(s, tau, prm.to_vector(), T)):
            a, b = np.asarray(a), np.asarray(b)
            assert np.linalg.norm(a - b) <= 1e-12 * np.linalg.norm(a)
        outs_vm = J_vm(s, tau, prm.to_vector(), T, 0, 0)
        outs_c = J_c(s, tau, prm.to_vector(), T, 0, 0)
        for a, b in zip(outs_vm, outs_c):
            a, b = np.asarray(a), np.asarray(b)
            assert np.linalg.norm(a - b) <= 1e-12 * max(np.linalg.norm(a), 1e-300)


@needs_cc
def test_compiled_3d_rhs_matches_vm():
    g_vm, g_c = simulation_rhs(ModelOptions(), "3d", "vm"), simulation_rhs(ModelOptions(), "3d", "c")
    rng = np.random.default_rng(31)
    for _ in range(10):
        prm, x = random_params(rng), random_state(rng)
        pa = np.concatenate([prm.to_vector(), [0.3]])
        a, b = np.asarray(g_vm(x, 0.4, pa)), np.asarray(g_c(x, 0.4, pa))
        assert np.linalg.norm(a - b) <= 1e-12 * np.linalg.norm(a)


@needs_cc
def test_orbit_with_c_backend_matches_vm():
    prob = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
    a = solve_orbit(prob, solver=Newton(), backend="vm")
    b = solve_orbit(prob, solver=Newton(), backend="c")
    assert a.success and b.success and b.backend == "c"
    assert np.max(np.abs(a.s0 - b.s0)) <= 1e-12 * np.max(np.abs(a.s0))
    assert np.max(np.abs(a.multipliers - b.multipliers)) <= 1e-12
    assert abs(a.params.get("stroke_amplitude_deg") - b.params.get("stroke_amplitude_deg")) <= 1e-10


@needs_cc
def test_cache_hit_corruption_and_rebuild(tmp_path, monkeypatch):
    monkeypatch.setenv("FLYCAS_CACHE_DIR", str(tmp_path))
    f = _small_function(1.2345)
    before = codegen.build_stats()
    g = compile_function(f)
    assert codegen.build_stats()["compiles"] == before["compiles"] + 1
    lib = codegen.library_path(codegen.generate_source([f]))
    assert lib.exists() and lib.parent == tmp_path
    x = np.array([0.1, -0.4, 2.0])
    want = np.asarray(f(x))
    assert np.allclose(np.asarray(g(x)), want, rtol=1e-15)
    # a second request in a fresh process state is served from disk: no compiler call
    codegen.forget_loaded()
    compile_function(f)
    assert codegen.build_stats()["compiles"] == before["compiles"] + 1
    # corrupt the library (a new file at its path, as another process or a disk error would leave it; the
    # library mapped by this process keeps its old inode): detected by its checksum and rebuilt
    codegen.forget_loaded()
    lib.unlink()
    lib.write_bytes(b"not a shared library")
    g2 = compile_function(f)
    st = codegen.build_stats()
    assert st["compiles"] == before["compiles"] + 2 and st["rebuilds"] >= before["rebuilds"] + 1
    assert np.allclose(np.asarray(g2(x)), want, rtol=1e-15)


@needs_cc
def test_same_name_different_bodies_get_their_own_libraries(tmp_path, monkeypatch):
    """The cache is keyed by the generated source, not the Function's name: two Functions called alike, with
    different bodies, compiled in one process, each give their own results."""
    monkeypatch.setenv("FLYCAS_CACHE_DIR", str(tmp_path))
    f1, f2 = _small_function(1.5), _small_function(-0.25)
    assert f1.name() == f2.name()
    g1, g2 = compile_function(f1), compile_function(f2)
    x = np.array([0.3, -1.1, 0.7])
    assert np.allclose(np.asarray(g1(x)), np.asarray(f1(x)), rtol=1e-15)
    assert np.allclose(np.asarray(g2(x)), np.asarray(f2(x)), rtol=1e-15)
    assert not np.allclose(np.asarray(g1(x)), np.asarray(g2(x)))
    assert len(list(tmp_path.glob("*.so"))) == 2


def test_fallback_when_compiler_is_missing(tmp_path, monkeypatch):
    monkeypatch.setenv("FLYCAS_CACHE_DIR", str(tmp_path))
    f = _small_function(2.5)
    with pytest.warns(CodegenWarning, match="virtual machine"):
        g = compile_function(f, settings=CompilerSettings(compiler="/nonexistent/flycas-cc"))
    assert g is f
    assert not any(tmp_path.glob("*.so"))


def test_backend_names_validated():
    with pytest.raises(ValueError, match="backend"):
        codegen.resolve_backend("gpu")


_UNITS_C = r"""#include <stdio.h>
#include "flycas_dynamics.h"
#include "flycas_params.h"
int main(void) {
  double x[13] = {0, 0, 0, 0.1, 0.0, -0.05, 0.9950041652780258, 0, 0.09983341664682815, 0, 0, 0.02, 0};
  double t = 0.7, p[FLYCAS_N_PARAMS] = FLYCAS_DEFAULT_PARAMS, dx[13], J[169];
  p[FLYCAS_P_FREQUENCY] = 180 * FLYCAS_UNIT_FREQUENCY;                /* 180 Hz */
  p[FLYCAS_P_STROKE_AMPLITUDE] = 80 * FLYCAS_UNIT_STROKE_AMPLITUDE;    /* 80 deg */
  const double *arg[3] = {x, &t, p};
  double *res[1] = {dx}, *jres[1] = {J};
  casadi_int iw[4096]; double w[200000];
  if (flycas_rhs(arg, res, iw, w, 0) || flycas_rhs_jac(arg, jres, iw, w, 0)) return 1;
  for (int i = 0; i < 13; ++i) printf("%.17g\n", dx[i]);
  for (int i = 0; i < 169; ++i) printf("%.17g\n", J[i]);
  return 0;
}
"""


@needs_cc
def test_exported_c_compiles_and_matches_python(tmp_path):
    files = export_c(tmp_path, n_span=4)
    assert all(f.exists() for f in files)
    header = (tmp_path / "flycas_dynamics.h").read_text()
    assert "flycas_rhs(" in header and "flycas_rk4_step(" in header and "flycas_rhs_jac(" in header
    params_h = (tmp_path / "flycas_params.h").read_text()
    # macros are named by internal fields (no unit suffix that would not hold), each commented with its unit
    assert "_DEG " not in params_h and "_HZ " not in params_h and "_KG_M3" not in params_h
    assert "#define FLYCAS_P_FREQUENCY 22  /* [1/ms]" in params_h and "FLYCAS_UNIT_STROKE_AMPLITUDE" in params_h
    exe = tmp_path / "example"
    subprocess.run(["cc", "-O0", str(tmp_path / "example.c"), str(tmp_path / "flycas_dynamics.c"), "-lm", "-o",
                    str(exe)], check=True, capture_output=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    got = np.array([float(v) for v in out])
    x = np.array([0, 0, 0, 0.1, 0.0, -0.05, 0.9950041652780258, 0, 0.09983341664682815, 0, 0, 0.02, 0])
    model = FlyModel.build(ModelOptions(n_span=4))
    want = np.asarray(model.rhs(x, 0.7, FlyParams().to_vector())).ravel()
    assert np.allclose(got, want, rtol=1e-14, atol=1e-17)
    # user units through the header's factors: 180 Hz and 80 deg are what flycas means by them
    (tmp_path / "units.c").write_text(_UNITS_C)
    exe2 = tmp_path / "units"
    subprocess.run(["cc", "-O0", str(tmp_path / "units.c"), str(tmp_path / "flycas_dynamics.c"), "-lm", "-o",
                    str(exe2)], check=True, capture_output=True)
    vals = np.array([float(v) for v in subprocess.run([str(exe2)], check=True, capture_output=True,
                                                      text=True).stdout.split()])
    pv = FlyParams().with_values(frequency_hz=180, stroke_amplitude_deg=80).to_vector()
    assert np.allclose(vals[:13], np.asarray(model.rhs(x, 0.7, pv)).ravel(), rtol=1e-13, atol=1e-17)
    xs = ca.SX.sym("x", 13)
    Jf = ca.Function("J", [xs], [ca.jacobian(model.rhs(xs, 0.7, pv), xs)])
    assert np.allclose(vals[13:].reshape(13, 13, order="F"), np.asarray(Jf(x)), rtol=1e-12, atol=1e-14)


def test_bench_reports_the_required_keys(monkeypatch):
    """The benchmark runs end to end, its fresh-process measurements included (no timing is asserted: speed targets
    live in benchmarks/).  The optimised 3-D build alone is left out (a stub): it is one more ``build_library`` call
    with the default settings, which the compile tests above run, and the longest part of the section."""
    import flycas.bench as bench

    monkeypatch.setattr(bench, "_optimised_3d_compile", lambda: 0.0)
    res = bench.run_benchmarks(repeat=1, sweep=False, log=lambda *a: None)
    for k in ("rhs_speedup_c_vs_vm", "rhs_speedup_c_vs_numpy", "orbit_speedup_vs_scipy", "warm_orbit_s",
              "cold_trim_s", "rhs_instructions", "targets", "rhs_longitudinal_c_us", "warm_orbit_phases_s",
              "orbit_speedup_vs_scipy_same_rhs", "floors"):
        assert k in res
    assert {"warm_orbit_s", "scipy_orbit_s", "flycas_orbit_s"} <= set(res["floors"])
    assert res["orbit_agreement"] <= 1e-8  # flycas and the SciPy baseline find the same orbit
    if res["c_available"]:  # the fresh processes: the cold main job, the README examples, the 3-D compile
        for k in ("cold_main_job_s", "cold_vdp_s", "cold_hopf_continuation_s", "compile_3d_s", "graph_build_3d_s"):
            assert res[k] > 0, k
        assert res["orbit_phases_cold_s"]["success"] is True
        assert {"cold_main_job_s", "compile_3d_s"} <= set(res["floors"])
        assert {"cold_main_job_le_10s", "cold_vdp_le_2s", "cold_hopf_continuation_le_5s",
                "compile_3d_le_15s"} <= set(res["targets"])


@needs_cc
def test_compile_notice_fast_first_build_and_linking(tmp_path, monkeypatch, capsys):
    """A build announces itself on stderr; a fast-first build loads the -O0 library at once and the optimised one
    appears in the cache from a background process; a Function calling a compiled one links against its library."""
    monkeypatch.setenv("FLYCAS_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("FLYCAS_QUIET", raising=False)
    f = _small_function(3.75)
    g = compile_function(f, fast_first=True)
    err = capsys.readouterr().err
    assert "flycas: compiling flycas_test_small to C" in err and "-O0" in err and "background" in err
    x = np.array([0.3, 0.1, -1.0])
    assert np.allclose(np.asarray(g(x)), np.asarray(f(x)), rtol=1e-15)
    lib = codegen.library_path(codegen.generate_source([f]))  # the optimised library (default settings)
    assert codegen.wait_for_background_builds(timeout=300)
    assert codegen._entry_ok(lib)
    codegen.forget_loaded()
    before = codegen.build_stats()["compiles"]
    h = compile_function(f, fast_first=True)  # now served by the optimised library: no build, no notice
    assert codegen.build_stats()["compiles"] == before and "compiling" not in capsys.readouterr().err
    assert codegen.library_of(h) == lib
    # an MX Function that calls the compiled one, compiled against its library
    y = ca.MX.sym("y", 3)
    outer = ca.Function("flycas_test_outer", [y], [2 * h(y) + 1])
    k = compile_function(outer, with_jacobian=False, link=(codegen.library_of(h),))
    assert k.class_name() == "External"
    assert np.allclose(np.asarray(k(x)), 2 * np.asarray(f(x)) + 1, rtol=1e-15)
