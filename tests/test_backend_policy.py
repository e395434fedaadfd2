"""When flycas compiles (the 'auto' backend never waits; 'c' and 'vm' force) and a compile cache that is safe under
concurrency (one build per library per machine, the checksum record before the library, CPU-keyed native builds)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import casadi as ca
import numpy as np
import pytest

from flycas import backend as codegen
from flycas.backend import compile_function

needs_cc = pytest.mark.skipif(not codegen.compiler_available(), reason="no C compiler")


def _fn(tag: float, name: str = "flycas_policy_test"):
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.cos(x) * tag + x[0] * x[1] * x[2]])


@pytest.fixture
def cold(tmp_path, monkeypatch):
    """An empty cache of this test's own, the default backend policy (no FLYCAS_BACKEND), notices on, nothing
    remembered from earlier tests; afterwards the background builds this test started are waited for."""
    monkeypatch.setenv("FLYCAS_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("FLYCAS_BACKEND", raising=False)
    monkeypatch.delenv("FLYCAS_QUIET", raising=False)
    monkeypatch.delenv("FLYCAS_BUILD_LOCK_TIMEOUT_S", raising=False)
    codegen.forget_loaded()
    yield tmp_path
    assert codegen.wait_for_background_builds(timeout=300)
    codegen.forget_loaded()


def _builds(cache) -> list[dict]:
    log = cache / "builds.jsonl"
    return [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []


# --- item 3: a first answer without a wait ---------------------------------------------------------------------
def test_backend_names_and_the_workload_rule(monkeypatch):
    monkeypatch.delenv("FLYCAS_BACKEND", raising=False)
    want = "auto" if codegen.compiler_available() else "vm"
    assert codegen.resolve_backend(None) == want
    assert codegen.resolve_backend("auto") == "auto"
    # a workload rule depends on the workload only: 'c' from the break-even up, 'vm' below, a given backend wins
    if codegen.compiler_available():
        assert codegen.backend_for_workload(None, 99, 100) == "vm"
        assert codegen.backend_for_workload(None, 100, 100) == "c"
        assert codegen.backend_for_workload("auto", 1000, 100) == "c"
    assert codegen.backend_for_workload("vm", 1e9, 1) == "vm"
    assert codegen.backend_for_workload("c", 0, 100) == "c"
    monkeypatch.setenv("FLYCAS_BACKEND", "vm")
    assert codegen.backend_for_workload(None, 1e9, 1) == "vm"
    with pytest.raises(ValueError, match="backend"):
        codegen.resolve_backend("fast")


@needs_cc
def test_no_wait_gives_the_vm_now_and_the_library_later(cold, capsys):
    f = _fn(1.75)
    before = codegen.build_stats()
    g = compile_function(f, wait=False)
    assert g is f  # the VM Function itself, at once
    st = codegen.build_stats()
    assert st["compiles"] == before["compiles"] and st["deferred"] == before["deferred"] + 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err  # the choice in one line
    assert "flycas_policy_test runs on the CasADi virtual machine" in err[0] and "background" in err[0]
    assert "backend='c' compiles first" in err[0]
    # asked again while the build runs: still the VM, not announced twice, no second build started
    assert compile_function(f, wait=False) is f and capsys.readouterr().err == ""
    assert codegen.wait_for_background_builds(timeout=300)
    lib = codegen.library_path(codegen.generate_source([f]))
    assert codegen._entry_ok(lib)
    assert [b["origin"] for b in _builds(cold)] == ["background"]
    # the next request (a later run, or later in this one) is served from the cache: no compiler, no notice
    h = compile_function(f, wait=False)
    assert h.class_name() == "External" and codegen.build_stats()["compiles"] == before["compiles"]
    assert capsys.readouterr().err == ""
    x = np.array([0.4, -0.2, 1.3])
    assert np.allclose(np.asarray(h(x)), np.asarray(f(x)), rtol=1e-15)


_VDP = """
import casadi as ca
from flycas.periodic import PeriodicODE, solve_periodic, MultipleShooting, Newton
x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
f = ca.Function("vdp_policy", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
ode = PeriodicODE.autonomous(f, state_names=["x", "y"], param_names=["mu"])
"""


def _vdp(backend):
    ns = {}
    exec(_VDP, ns)
    from flycas.periodic import MultipleShooting, Newton, solve_periodic

    return solve_periodic(ns["ode"], params={"mu": 1.0}, guess=[2.0, 0.0], period=6.5,
                          transcription=MultipleShooting(10, 4), solver=Newton(), backend=backend)


_LATER = _VDP + """
import json, sys
from flycas import backend
sol = solve_periodic(ode, params={"mu": 1.0}, guess=[2.0, 0.0], period=6.5, transcription=MultipleShooting(10, 4),
                     solver=Newton(), backend=None if sys.argv[1] == "default" else sys.argv[1])
backend.wait_for_background_builds(300)
print(json.dumps({"success": bool(sol.success), "period": sol.period, "backend": sol.backend,
                  **backend.build_stats()}))
"""


def _later_run(cache, backend):
    env = {k: v for k, v in os.environ.items() if k not in ("FLYCAS_BACKEND", "FLYCAS_QUIET")}
    r = subprocess.run([sys.executable, "-c", _LATER, backend], env=dict(env, FLYCAS_CACHE_DIR=str(cache)),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1]), r.stderr


@needs_cc
def test_solve_on_an_empty_cache_does_not_compile_and_says_so(cold, capsys):
    """The default solve on an empty cache runs on the VM with no compile in the foreground (the right-hand side's
    build is left to the background, announced in one line); a later process finds the right-hand side compiled
    and leaves the system Functions to the background in their turn; 'c' compiles first, 'vm' never."""
    before = codegen.build_stats()["compiles"]
    ref = _vdp("vm")
    assert capsys.readouterr().err == "" and not any(cold.glob("*.so"))  # 'vm': nothing compiled, nothing started
    sol = _vdp(None)
    assert sol.success and sol.backend == "auto" and codegen.build_stats()["compiles"] == before
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vdp_policy_phase runs on the CasADi virtual machine" in err[0], err
    assert abs(sol.period - ref.period) <= 1e-12 * ref.period
    assert np.max(np.abs(sol.multipliers - ref.multipliers)) <= 1e-12
    assert codegen.wait_for_background_builds(timeout=300)
    assert len(_builds(cold)) == 1  # the right-hand side
    # a later process: the right-hand side from the cache, the system Functions left to the background
    out, err = _later_run(cold, "default")
    assert out["success"] and out["compiles"] == 0 and out["deferred"] >= 2
    assert "vdp_policy_phase runs on" not in err and "newton_jac runs on the CasADi virtual machine" in err
    assert abs(out["period"] - ref.period) <= 1e-12 * ref.period
    # backend='c' then finds everything compiled; every library was compiled once, in the background
    out, err = _later_run(cold, "c")
    assert out["success"] and out["backend"] == "c" and out["compiles"] == 0 and "compiling" not in err
    assert abs(out["period"] - ref.period) <= 1e-12 * ref.period
    builds = _builds(cold)
    assert all(b["origin"] == "background" for b in builds) and len(builds) >= 3
    assert len({b["library"] for b in builds}) == len(builds)


@needs_cc
def test_auto_right_hand_side_is_picked_up_once_built(cold):
    """phase_rhs('auto') does not remember the VM Function it gave while the build ran: once the library is in
    the cache, the same ODE's next request returns the compiled one."""
    ns = {}
    exec(_VDP, ns)
    ode = ns["ode"]
    assert ode.phase_rhs("auto").is_a("SXFunction")
    assert codegen.wait_for_background_builds(timeout=300)
    f = ode.phase_rhs("auto")
    assert f.class_name() == "External" and ode.phase_rhs("auto") is f


# --- item 4: a cache safe under concurrency --------------------------------------------------------------------
_RACE = _VDP + """
import json, sys
from flycas import backend
sol = solve_periodic(ode, params={"mu": 1.0}, guess=[2.0, 0.0], period=6.5, transcription=MultipleShooting(10, 4),
                     solver=Newton(), backend="c")
print(json.dumps({"success": bool(sol.success), "period": sol.period, **backend.build_stats()}))
"""


@needs_cc
def test_four_processes_on_a_cold_cache_compile_each_library_once(tmp_path):
    env = dict(os.environ, FLYCAS_CACHE_DIR=str(tmp_path), FLYCAS_BACKEND="c", FLYCAS_QUIET="1")
    procs = [subprocess.Popen([sys.executable, "-c", _RACE], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
        outs.append(json.loads(out.strip().splitlines()[-1]))
    assert all(o["success"] for o in outs)
    assert len({o["period"] for o in outs}) == 1  # the same libraries, the same numbers to the bit
    libs = sorted(tmp_path.glob("*.so"))
    builds = _builds(tmp_path)
    assert len(libs) >= 3
    assert sorted(b["library"] for b in builds) == sorted(p.name for p in libs)  # each library compiled once
    assert sum(o["compiles"] for o in outs) == len(libs)
    assert sum(o["hits"] for o in outs) >= 3 * len(libs)  # the others waited and loaded the published library
    assert all(codegen._entry_ok(p) for p in libs)


@needs_cc
def test_the_record_is_written_before_the_library(cold, monkeypatch):
    order = []
    real = os.replace

    def spy(src, dst):
        order.append(os.path.basename(str(dst)))
        return real(src, dst)

    monkeypatch.setattr(codegen.os, "replace", spy)
    compile_function(_fn(2.25))
    published = [n for n in order if n.startswith("flycas-")]
    assert len(published) == 2 and published[0].endswith(".json") and published[1].endswith(".so"), order


@needs_cc
def test_a_reader_waits_for_a_publication_in_progress_instead_of_rebuilding(cold):
    """A library half published (its new record there, the library not yet renamed into place) while its builder
    holds the lock: a reader waits for the lock and loads what the builder publishes -- it neither deletes nor
    rebuilds anything."""
    f = _fn(-0.5)
    compile_function(f)
    lib = codegen.library_path(codegen.generate_source([f]))
    good = lib.read_bytes()
    lib.unlink()  # the state between the two renames: record present, library missing
    codegen.forget_loaded()
    holder = codegen._BuildLock(lib)
    assert holder.try_acquire()
    before = codegen.build_stats()
    got = {}
    reader = threading.Thread(target=lambda: got.setdefault("f", compile_function(f)))
    reader.start()
    time.sleep(0.5)
    assert reader.is_alive()  # waiting for the lock, not compiling
    tmp = lib.with_name("publishing.tmp")
    tmp.write_bytes(good)
    os.replace(tmp, lib)
    holder.release()
    reader.join(60)
    st = codegen.build_stats()
    assert st["compiles"] == before["compiles"] and st["rebuilds"] == before["rebuilds"]
    assert st["lock_waits"] == before["lock_waits"] + 1 and st["hits"] == before["hits"] + 1
    assert got["f"].class_name() == "External"


_HOLD = """
import pathlib, sys, time
from flycas.backend import _BuildLock
lock = _BuildLock(pathlib.Path(sys.argv[1]))
assert lock.try_acquire()
print("locked", flush=True)
time.sleep(float(sys.argv[2]))
"""


@needs_cc
def test_a_dead_holder_never_blocks_and_a_hung_one_times_out(cold, monkeypatch, capsys):
    f, g = _fn(0.125, "flycas_dead_holder"), _fn(0.375, "flycas_hung_holder")
    # the holder is killed: its lock file stays, the kernel released the lock, the build proceeds at once
    lib = codegen.library_path(codegen.generate_source([f]))
    lock = lib.with_suffix(".lock")
    p = subprocess.Popen([sys.executable, "-c", _HOLD, str(lib), "600"], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "locked"
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    assert lock.exists()
    before = codegen.build_stats()
    assert compile_function(f).class_name() == "External"
    assert codegen.build_stats()["lock_waits"] == before["lock_waits"]
    # a holder alive but stuck past the timeout: presumed hung, the library is built here (announced)
    monkeypatch.setenv("FLYCAS_BUILD_LOCK_TIMEOUT_S", "1")
    lib = codegen.library_path(codegen.generate_source([g]))
    p = subprocess.Popen([sys.executable, "-c", _HOLD, str(lib), "600"], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "locked"
        capsys.readouterr()
        t0 = time.monotonic()
        h = compile_function(g)
        waited = time.monotonic() - t0
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    err = capsys.readouterr().err
    assert h.class_name() == "External" and waited >= 1.0
    assert f"pid {p.pid}" in err and "presumed hung" in err
    st = codegen.build_stats()
    assert st["compiles"] == before["compiles"] + 2 and st["lock_waits"] == before["lock_waits"] + 1


def test_native_builds_are_keyed_by_the_cpu(tmp_path, monkeypatch):
    monkeypatch.setenv("FLYCAS_CACHE_DIR", str(tmp_path))
    src = codegen.generate_source([_fn(1.0)])
    native, plain = codegen.CompilerSettings(march_native=True), codegen.CompilerSettings(march_native=False)
    cpu = {"name": "cpu A"}
    monkeypatch.setattr(codegen, "native_target", lambda exe: cpu["name"])
    a_native, a_plain = codegen.library_path(src, native), codegen.library_path(src, plain)
    cpu["name"] = "cpu B"
    assert codegen.library_path(src, native) != a_native  # another CPU: another library
    assert codegen.library_path(src, plain) == a_plain  # portable builds do not depend on the CPU


@needs_cc
def test_native_target_describes_this_cpu():
    exe = codegen.CompilerSettings().executable()
    text = codegen.native_target(exe)
    assert text.split(":")[0] in ("gcc-target", "clang-target", "cpu") and len(text) > 20
    if text.startswith("gcc-target"):
        assert "-march=" in text and "[enabled]" in text


def test_bench_cold_scripts_are_the_readme_examples():
    """``flycas bench`` times the README's periodic-orbit examples on an empty cache: they are the README's blocks."""
    import pathlib

    from flycas import bench

    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert "```python\n" + bench._README_VDP + "```" in readme
    assert "```python\n" + bench._README_HOPF + "```" in readme
