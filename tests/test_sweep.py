"""Parameter sweeps: agreement with single solves, executors, kill-and-resume, failures, checkpoints, files."""

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flycas.orbit import Newton, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.sweep import CheckpointError, SweepSpec, chains_of, load, read_checkpoint, run_sweep

SMALL = SweepSpec(axes=(("stroke_amplitude_deg", (65.0, 75.0)), ("hinge_height_mm", (0.0, 0.5, 1.0, 1.5, 2.5))))

SMALL_TOML = """kind = "sweep"
[sweep]
locate_boundary = false
[[sweep.axis]]
name = "stroke_amplitude_deg"
values = [60.0, 65.0, 70.0, 75.0, 80.0, 85.0]
[[sweep.axis]]
name = "hinge_height_mm"
start = -1.0
stop = 3.0
num = 9
"""


@pytest.fixture(scope="module")
def small():
    return run_sweep(SMALL, progress=False)


def test_sweep_matches_single_orbit_solves(small):
    assert small.n_failed == 0
    for i, a in enumerate(SMALL.axes[0][1]):
        for j, h in enumerate(SMALL.axes[1][1]):
            o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=a,
                                                                           hinge_height_mm=h)), solver=Newton())
            assert o.success
            assert abs(small.data["mean_vz"][i, j] - o.mean_vz) <= 1e-8
            assert abs(small.data["max_abs_multiplier"][i, j] - o.max_abs_multiplier) <= 1e-8
            assert abs(small.data["A_b_deg"][i, j] - o.A_b_deg) <= 1e-8
            assert np.max(np.abs(small.multipliers[i, j] - o.multipliers)) <= 1e-8


def test_stability_boundary_located(small):
    cr = small.crossings
    assert cr, "expected max|mu| = 1 crossings in this grid"
    for c in cr:
        assert abs(c["max_abs_multiplier"] - 1.0) <= 1e-6
        # on this grid the boundary is the Neimark-Sacker curve (a complex pair; tests/test_continuation.py)
        assert c["type"] == "complex pair", c
        row = list(SMALL.axes[0][1]).index(c["outer"])
        mu = small.data["max_abs_multiplier"][row]
        h = np.asarray(SMALL.axes[1][1])
        j = np.searchsorted(h, c["value"])
        assert (mu[j - 1] - 1) * (mu[j] - 1) < 0  # it lies between the grid points that bracket it


def test_executors_give_identical_results(small, tmp_path):
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing as mp

    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        pool = run_sweep(SMALL, executor=ex, progress=False)
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        dask = run_sweep(SMALL, executor=client.get_executor(), progress=False)
    for other in (pool, dask):
        for k in small.data:
            if k == "wall_time_s":  # the one quantity that depends on the machine's load
                continue
            assert np.array_equal(small.data[k], other.data[k], equal_nan=True), k
        assert np.array_equal(small.multipliers, other.multipliers, equal_nan=True)
        assert small.crossings == other.crossings


def test_results_file_is_cf_compliant(small, tmp_path):
    """CF-1.10: a Conventions attribute; units and long_name on every variable and coordinate (UDUNITS strings);
    success as a flag variable; every dimension a coordinate."""
    import netCDF4

    out = tmp_path / "cf.nc"
    small.save(out)
    with netCDF4.Dataset(out) as nc:
        assert nc.getncattr("Conventions") == "CF-1.10"
        assert nc.getncattr("title") and nc.getncattr("source").startswith("flycas")
        for name, var in nc.variables.items():
            attrs = var.ncattrs()
            assert "long_name" in attrs, name
            if var.dtype != str and name != "success":
                assert "units" in attrs, name
        for dim in nc.dimensions:
            assert dim in nc.variables, f"dimension {dim} has no coordinate variable"
        flag = nc.variables["success"]
        assert list(flag.getncattr("flag_values")) == [0, 1]
        assert flag.getncattr("flag_meanings").split() == ["failed", "converged"]
        assert "units" not in flag.ncattrs()  # a flag variable carries no units (CF 3.5)
        allowed_units = {"mm", "deg", "m/s", "1", "s", "Hz", "mg", "kg/m^3", "m/s^2"}
        for name, var in nc.variables.items():
            if "units" in var.ncattrs():
                assert var.getncattr("units") in allowed_units, (name, var.getncattr("units"))


def test_a_script_without_a_main_guard_gets_a_clear_error(tmp_path):
    """workers=2 starts processes by spawn, which re-imports the script: without the guard they fail to start;
    the user is told why, and no checkpoint is left behind (nothing was computed)."""
    script = tmp_path / "noguard.py"
    script.write_text("from flycas.sweep import SweepSpec, run_sweep\n"
                      "spec = SweepSpec(axes=(('hinge_height_mm', (0.5, 1.0, 1.5)),), locate_boundary=False)\n"
                      "run_sweep(spec, out='x.nc', workers=2, progress=False)\n")
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0
    assert "FlycasError" in r.stderr and "__main__" in r.stderr
    assert not (tmp_path / "x.nc.checkpoint.jsonl").exists() and not (tmp_path / "x.nc").exists()


def test_threaded_dask_workers_are_safe_and_say_so(small):
    """CasADi/IPOPT are not thread-safe: a worker with 2 threads runs one chain at a time (same numbers) and the
    user is told to start workers with one thread."""
    from dask.distributed import Client, LocalCluster

    messages = []
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        res = run_sweep(SMALL, executor=client, progress=False, log=messages.append)
    assert any("--nthreads 1" in m for m in messages), messages
    for k in ("mean_vz", "max_abs_multiplier", "A_b_deg"):
        assert np.array_equal(res.data[k], small.data[k], equal_nan=True), k


def test_results_file_is_self_describing(small, tmp_path):
    out = tmp_path / "s.nc"
    small.save(out)
    ds = load(out)
    assert ds["mean_vz"].dims == ("stroke_amplitude_deg", "hinge_height_mm")
    assert ds["hinge_height_mm"].attrs["units"] == "mm" and ds["mean_vz"].attrs["units"] == "m/s"
    assert ds.attrs["flycas_version"] and json.loads(ds.attrs["fixed_params"])["wing_mass_mg"] == 3.6e-3
    assert ds["success"].dtype == bool
    assert np.allclose(ds["mean_vz"].values, small.data["mean_vz"])
    mu = ds["multipliers_real"].values + 1j * ds["multipliers_imag"].values
    assert np.allclose(mu, small.multipliers)


def test_failures_are_marked_and_do_not_stop_the_sweep():
    # without air there is no lift and no periodic flight: IPOPT/Newton fail there; the sweep still completes
    spec = SweepSpec(axes=(("air_density_kg_m3", (0.0, 0.8, 1.293)),), params=FlyParams(), max_halvings=1,
                     locate_boundary=False)
    res = run_sweep(spec, progress=False)
    assert res.data["success"].tolist() == [False, True, True]
    assert res.n_failed == 1


def _run_cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "flycas", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_sigkill_and_resume_loses_and_duplicates_nothing(tmp_path):
    prob = tmp_path / "s.toml"
    prob.write_text(SMALL_TOML)
    ref = tmp_path / "ref.nc"
    r = _run_cli("sweep", str(prob), "--out", str(ref), "--quiet")
    assert r.wait(timeout=600) == 0, r.stderr.read()
    ref_ds = load(ref)
    rng = np.random.default_rng(40)
    resumed = 0
    for trial in range(3):
        out = tmp_path / f"k{trial}.nc"
        ckpt = tmp_path / f"k{trial}.nc.checkpoint.jsonl"
        p = _run_cli("sweep", str(prob), "--out", str(out), "--quiet")
        # wait until at least one chain is checkpointed, then a random extra moment, then SIGKILL
        t0 = time.time()
        while time.time() - t0 < 300:
            if ckpt.exists() and len(ckpt.read_text().splitlines()) >= 2:
                break
            time.sleep(0.02)
        time.sleep(rng.uniform(0, 0.5))
        p.send_signal(signal.SIGKILL)
        p.wait()
        if out.exists():  # it finished before the kill: nothing to resume
            continue
        resumed += 1
        assert ckpt.exists()
        r = _run_cli("sweep", str(prob), "--out", str(out), "--quiet", "--resume")
        assert r.wait(timeout=600) == 0, r.stderr.read()
        ds = load(out)
        assert not ckpt.exists()
        for k in ("success", "mean_vz", "max_abs_multiplier", "A_b_deg", "delta_phi_deg", "multipliers_real"):
            assert np.array_equal(ds[k].values, ref_ds[k].values, equal_nan=True), k
    assert resumed >= 1, "no kill happened before the sweep finished: the test tested nothing"


def test_existing_checkpoint_without_resume_is_refused(tmp_path):
    out = tmp_path / "x.nc"
    (tmp_path / "x.nc.checkpoint.jsonl").write_text("{}\n")
    with pytest.raises(ValueError, match="--resume") as err:
        run_sweep(SMALL, out=out, progress=False)
    assert "resume=True" in str(err.value)  # the Python spelling too: run_sweep(..., resume=True)


def test_corrupt_checkpoint_detected(tmp_path):
    spec = SweepSpec(axes=(("stroke_amplitude_deg", (65.0, 75.0)), ("hinge_height_mm", (0.5, 1.0))),
                     locate_boundary=False)
    out = tmp_path / "c.nc"
    run_sweep(spec, out=out, progress=False)
    # make a checkpoint by hand from a completed run: header + two chains, then damage the middle line
    from flycas.sweep import _header, _line, chains_of, code_identity, run_chain, sweep_backend

    lines = [_line(_header(spec, code_identity(sweep_backend(spec))))]
    for c in chains_of(spec):
        lines.append(_line(run_chain(spec.to_dict(), c)))
    ck = tmp_path / "c2.nc.checkpoint.jsonl"
    ck.write_text("".join(lines))
    assert len(read_checkpoint(ck, spec)) == 2
    # a torn last line (killed writer): dropped with a warning, the chain is recomputed
    ck.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])
    with pytest.warns(UserWarning, match="incomplete"):
        assert len(read_checkpoint(ck, spec)) == 1
    # a damaged line in the middle: refused
    # valid JSON, one digit changed: only the checksum can tell
    bad = re.sub(r'("mean_vz": -?)(\d)', lambda m: m.group(1) + str((int(m.group(2)) + 1) % 10), lines[1], count=1)
    assert bad != lines[1] and json.loads(bad)
    ck.write_text(lines[0] + bad + lines[2])
    with pytest.raises(CheckpointError, match="corrupt"):
        read_checkpoint(ck, spec)
    # a checkpoint of another sweep: refused
    other = SweepSpec(axes=(("stroke_amplitude_deg", (66.0, 75.0)), ("hinge_height_mm", (0.5, 1.0))))
    ck.write_text("".join(lines))
    with pytest.raises(CheckpointError, match="different sweep"):
        read_checkpoint(ck, other)


def test_lock_refuses_a_second_writer(tmp_path):
    out = tmp_path / "l.nc"
    lock = tmp_path / "l.nc.lock"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock.write_text(str(sleeper.pid))
        with pytest.raises(ValueError, match="another sweep"):
            run_sweep(SMALL, out=out, progress=False)
    finally:
        sleeper.kill()
        sleeper.wait()
    # a stale lock (its owner is gone) is taken over
    spec = SweepSpec(axes=(("hinge_height_mm", (0.9, 1.0)),), locate_boundary=False)
    run_sweep(spec, out=out, progress=False)
    assert out.exists() and not lock.exists()


def test_cli_plot(tmp_path, small):
    out = tmp_path / "s.nc"
    small.save(out)
    for fig in ("2d", "2e", "3a", "3b"):
        png = tmp_path / f"f{fig}.png"
        r = subprocess.run([sys.executable, "-m", "flycas", "plot", str(out), "--figure", fig, "--out", str(png)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert png.stat().st_size > 10000


def test_cli_sweep_on_a_dask_scheduler(tmp_path):
    """`flycas sweep --scheduler ADDRESS` runs the chains on a real Dask cluster; same numbers as in-process."""
    from dask.distributed import LocalCluster

    prob = tmp_path / "s.toml"
    prob.write_text(SMALL_TOML.replace("values = [60.0, 65.0, 70.0, 75.0, 80.0, 85.0]", "values = [65.0, 75.0]"))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      host="127.0.0.1") as cluster:
        out = tmp_path / "d.nc"
        r = _run_cli("sweep", str(prob), "--out", str(out), "--quiet", "--scheduler", cluster.scheduler_address)
        assert r.wait(timeout=600) == 0, r.stderr.read()
    ref = tmp_path / "r.nc"
    r = _run_cli("sweep", str(prob), "--out", str(ref), "--quiet")
    assert r.wait(timeout=600) == 0, r.stderr.read()
    a, b = load(out), load(ref)
    for k in ("success", "mean_vz", "max_abs_multiplier", "A_b_deg", "multipliers_real", "multipliers_imag"):
        assert np.array_equal(a[k].values, b[k].values, equal_nan=True), k


def test_plausibility_is_reported_once_per_message_not_per_orbit(tmp_path):
    """Three orbits at 95 deg (the wings overlap at reversal): one PlausibilityWarning for the chain in library use,
    one line for the logger -- not one Python warning per orbit from every worker."""
    import warnings

    from flycas.errors import PlausibilityWarning

    spec = SweepSpec(axes=(("stroke_amplitude_deg", (95.0,)), ("hinge_height_mm", (0.0, 1.0, 2.0))),
                     locate_boundary=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = run_sweep(spec, workers=1, progress=False)
    assert res.n_failed == 0
    plaus = [w for w in caught if issubclass(w.category, PlausibilityWarning)]
    assert len(plaus) == 1 and "95.0" in str(plaus[0].message), [str(w.message) for w in caught]
    lines = []
    run_sweep(spec, workers=1, progress=False, log=lines.append)
    assert [m for m in lines if "plausibility" in m] == [f"flycas: plausibility: {plaus[0].message}"]


def test_every_orbit_on_the_warm_sweep_path_is_within_newtons_tolerance():
    """Issue 25's acceptance rule on the fly's warm path: along a chain (a cold solve, then Newton from each
    neighbour's tangent predictor with the neighbour's Jacobian first) every accepted orbit's measured scaled
    residual is at most Newton's default tolerance 1e-12, which each solution records."""
    from flycas.sweep import _Solver

    chain = chains_of(SMALL)[0]
    solver = _Solver(SMALL, chain)
    values = SMALL.axes[-1][1]
    orbit = solver.solve(values[0], None, cold=True)
    seen = [orbit]
    for v_prev, v in zip(values, values[1:]):
        orbit = solver.continue_to(v_prev, v, orbit, 0)
        seen.append(orbit)
    assert solver.stats["jacobian_previous"] >= 1  # the chord path was taken
    for o in seen:
        assert o.success and o.solution.tol == 1e-12 and o.solution.residual <= 1e-12, o.message


def test_the_checkpoint_identity_is_every_field_of_the_spec(tmp_path):
    """A checkpoint belongs to one sweep: changing any field of its spec -- a fixed parameter, the transcription, the
    controller (added, or one gain changed), the backend, the model, the Floquet method, the continuation and
    boundary settings -- not only an axis, makes it a different sweep, refused (before anything is computed); the
    same spec rebuilt from its dictionary reads it."""
    import dataclasses

    from flycas.control import Controller
    from flycas.model import ModelOptions
    from flycas.orbit import Collocation, MultipleShooting
    from flycas.params import FlyParams
    from flycas.sweep import _header, _line, code_identity, sweep_backend

    base = SweepSpec(axes=(("hinge_height_mm", (0.5, 1.0)),), locate_boundary=False,
                     controller=Controller(gain_pitch=0.3))
    ck = tmp_path / "s.nc.checkpoint.jsonl"
    ck.write_text(_line(_header(base, code_identity(sweep_backend(base)))))
    assert read_checkpoint(ck, SweepSpec.from_dict(base.to_dict())) == {}
    changes = {
        "fixed parameter": dict(params=FlyParams().with_values(wing_pitch_phase_deg=72.5)),
        "transcription intervals": dict(transcription=MultipleShooting(24, 8)),
        "transcription method": dict(transcription=Collocation()),
        "controller gain": dict(controller=Controller(gain_pitch=0.31)),
        "controller latency": dict(controller=Controller(gain_pitch=0.3, latency_beats=1.25)),
        "no controller": dict(controller=None),
        "backend": dict(backend="vm"),
        "model": dict(model=ModelOptions(n_span=12)),
        "floquet method": dict(floquet_method="product"),
        "max halvings": dict(max_halvings=2),
        "locate boundary": dict(locate_boundary=True),
        "boundary xtol": dict(boundary_xtol=1e-6),
    }
    assert {f.name for f in dataclasses.fields(SweepSpec)} - {"axes"} == {
        k for c in changes.values() for k in c}, "a field of SweepSpec is not tried"
    for what, change in changes.items():
        other = dataclasses.replace(base, **change)
        with pytest.raises(CheckpointError, match="different sweep"):
            read_checkpoint(ck, other)
        if what == "fixed parameter":  # and run_sweep refuses to resume it
            with pytest.raises(CheckpointError, match="different sweep"):
                run_sweep(other, out=tmp_path / "s.nc", resume=True, progress=False)


# --- Ctrl-C in one process: what arrives is an interrupt, and only finished chains are saved --------------------
TINY = SweepSpec(axes=(("stroke_amplitude_deg", (65.0, 75.0)), ("hinge_height_mm", (0.5, 1.0))),
                 locate_boundary=False)


def _interrupting(monkeypatch, at_chain: int, how: str):
    """Make the serial sweep's chain ``at_chain`` meet a Ctrl-C: ``wrapped`` raises it as a C extension's callback
    delivers it (SystemError from KeyboardInterrupt, after the handler set the stop); ``swallowed`` lets the chain
    finish with the stop set, as when IPOPT catches the interrupt and returns a failed point."""
    import flycas.sweep as sweep_mod

    real = sweep_mod._chain_points

    def chain_points(spec_dict, chain, stop, backend):
        if chain.id != at_chain:
            return real(spec_dict, chain, stop, backend)
        if how == "wrapped":
            stop.set()
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as err:
                raise SystemError("<function DM.__array__> returned a result with an exception set") from err
        res = real(spec_dict, chain, stop, backend)
        stop.set()
        return res

    monkeypatch.setattr(sweep_mod, "_chain_points", chain_points)


@pytest.mark.parametrize("how", ["wrapped", "swallowed"])
def test_an_interrupt_saves_the_finished_chains_only_and_resumes(monkeypatch, tmp_path, how):
    out = tmp_path / "s.nc"
    ckpt = tmp_path / "s.nc.checkpoint.jsonl"
    first = chains_of(TINY)[0].id
    second = chains_of(TINY)[1].id
    _interrupting(monkeypatch, second, how)
    with pytest.raises(KeyboardInterrupt, match=r"1 of 2 chains are saved.*--resume"):
        run_sweep(TINY, out=out, progress=False)
    saved = read_checkpoint(ckpt, TINY)
    assert list(saved) == [first], saved  # the interrupted chain is not among the results
    monkeypatch.undo()
    res = run_sweep(TINY, out=out, progress=False, resume=True)
    assert res.n_failed == 0 and not ckpt.exists() and out.exists()


def test_an_engine_error_without_a_stop_is_not_called_an_interrupt(monkeypatch, tmp_path):
    import flycas.sweep as sweep_mod

    def broken(spec_dict, chain, stop, backend):
        raise SystemError("a genuine failure")

    monkeypatch.setattr(sweep_mod, "_chain_points", broken)
    with pytest.raises(BaseException) as err:  # BaseException: a KeyboardInterrupt here must fail, not end, the run
        run_sweep(TINY, out=tmp_path / "s.nc", progress=False)
    assert type(err.value) is SystemError and "genuine" in str(err.value), repr(err.value)
