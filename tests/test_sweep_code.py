"""Sweep checkpoints know their code: a resume across another flycas version, edited model/engine sources or
another backend is refused with a message naming both codes, or recomputed when the user says so."""

import concurrent.futures as cf
import json
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

import flycas
from flycas import sweep as S
from flycas.sweep import CodeChangedError, SweepSpec, run_sweep

TINY = SweepSpec(axes=(("hinge_height_mm", (0.9, 1.0)),), locate_boundary=False)
TINY_TOML = """kind = "sweep"
[sweep]
locate_boundary = false
[[sweep.axis]]
name = "hinge_height_mm"
values = [0.9, 1.0]
"""
OTHER = {"flycas_version": "0.1.9", "code_sha256": "5eed" * 16, "backend": "c"}


def _checkpoint(path: pathlib.Path, spec, header_code, chain_code):
    """A checkpoint as a sweep writes it, with the code records given."""
    lines = [S._line(S._header(spec, header_code))]
    for c in S.chains_of(spec):
        res = S.run_chain(spec.to_dict(), c)
        res["code"] = chain_code
        lines.append(S._line(res))
    path.write_text("".join(lines))


def test_code_identity_follows_the_sources_that_compute_the_numbers(tmp_path):
    root = pathlib.Path(S.__file__).resolve().parent
    copy = tmp_path / "flycas"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("__pycache__", "problem_files"))
    assert S.sources_digest(copy) == S.code_identity("c")["code_sha256"]
    code = S.code_identity("vm")
    assert code["flycas_version"] == flycas.__version__ and code["backend"] == "vm"
    (copy / "cli.py").write_text((copy / "cli.py").read_text() + "\n# a front end edited\n")
    assert S.sources_digest(copy) == code["code_sha256"]  # front ends do not change the numbers
    (copy / "model.py").write_text((copy / "model.py").read_text() + "\n# the model edited\n")
    assert S.sources_digest(copy) != code["code_sha256"]
    edited = S.sources_digest(copy)
    (copy / "periodic" / "floquet.py").write_text((copy / "periodic" / "floquet.py").read_text() + "\n#\n")
    assert S.sources_digest(copy) != edited  # the engine too


def test_a_checkpoint_of_other_code_is_refused_naming_both_or_recomputed(tmp_path):
    ref = run_sweep(TINY, progress=False)
    out = tmp_path / "t.nc"
    ckpt = tmp_path / "t.nc.checkpoint.jsonl"
    now = S.code_identity(S.sweep_backend(TINY))
    _checkpoint(ckpt, TINY, OTHER, OTHER)
    with pytest.raises(CodeChangedError) as err:
        run_sweep(TINY, out=out, resume=True, progress=False)
    msg = str(err.value)
    for part in ("flycas 0.1.9", "5eed5eed5eed", f"flycas {flycas.__version__}", now["code_sha256"][:12],
                 "--if-code-changed recompute", "on_code_change='recompute'"):
        assert part in msg, (part, msg)
    assert err.value.then == OTHER and err.value.now == now
    assert ckpt.exists() and not out.exists()  # nothing was touched
    # the user's choice: discard the old chains and compute again, said in one message
    said = []
    res = run_sweep(TINY, out=out, resume=True, progress=False, log=said.append, on_code_change="recompute")
    assert any("flycas 0.1.9" in m and "computed again" in m for m in said), said
    assert out.exists() and not ckpt.exists()
    for k in ("mean_vz", "max_abs_multiplier", "A_b_deg"):
        assert np.array_equal(res.data[k], ref.data[k], equal_nan=True), k
    with pytest.raises(ValueError, match="on_code_change"):
        run_sweep(TINY, progress=False, on_code_change="merge")


def test_a_chain_of_other_code_or_an_unrecorded_code_is_refused(tmp_path):
    now = S.code_identity(S.sweep_backend(TINY))
    ckpt = tmp_path / "m.nc.checkpoint.jsonl"
    _checkpoint(ckpt, TINY, now, OTHER)  # a header of this code, chains of another
    with pytest.raises(CodeChangedError, match="0.1.9"):
        S.read_checkpoint(ckpt, TINY)
    _checkpoint(ckpt, TINY, OTHER, now)  # and the other way round: the header alone decides too
    with pytest.raises(CodeChangedError, match="0.1.9"):
        S.read_checkpoint(ckpt, TINY)
    _checkpoint(ckpt, TINY, now, now)
    assert len(S.read_checkpoint(ckpt, TINY)) == 1
    # another backend is other code too (C and the VM agree to round-off, not bit for bit)
    with pytest.raises(CodeChangedError, match="backend vm"):
        S.read_checkpoint(ckpt, TINY, dict(now, backend="vm"))
    # a checkpoint from before flycas recorded its code
    text = ckpt.read_text().splitlines(keepends=True)
    head = json.loads(text[0])["data"]
    del head["code"]
    head["flycas_sweep_checkpoint"] = 1
    ckpt.write_text(S._line(head) + "".join(text[1:]))
    with pytest.raises(CodeChangedError, match="unknown flycas version"):
        S.read_checkpoint(ckpt, TINY)


class _OtherWorkers(cf.Executor):
    """An executor whose workers run other code (their chains say so)."""

    def submit(self, fn, *args, **kwargs):
        fut = cf.Future()
        res = fn(*args, **kwargs)
        res["code"] = OTHER
        fut.set_result(res)
        return fut


def test_a_worker_running_other_code_is_refused():
    with pytest.raises(ValueError, match="every worker must run the same flycas") as err:
        run_sweep(TINY, executor=_OtherWorkers(), progress=False)
    assert "flycas 0.1.9" in str(err.value) and f"flycas {flycas.__version__}" in str(err.value)


def test_cli_refuses_with_exit_2_and_recomputes_on_request(tmp_path):
    prob = tmp_path / "t.toml"
    prob.write_text(TINY_TOML)
    out = tmp_path / "t.nc"
    from flycas.problems import load_problem

    spec = load_problem(str(prob)).sweep_spec()
    _checkpoint(tmp_path / "t.nc.checkpoint.jsonl", spec, OTHER, OTHER)
    cmd = [sys.executable, "-m", "flycas", "sweep", str(prob), "--out", str(out), "--quiet", "--resume"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "flycas 0.1.9" in lines[0] and f"flycas {flycas.__version__}" in lines[0], lines
    r = subprocess.run(cmd + ["--if-code-changed", "recompute"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "computed again" in r.stderr and out.exists()


def test_the_sweep_backend_is_decided_by_the_grid(monkeypatch):
    from flycas import backend

    monkeypatch.delenv("FLYCAS_BACKEND", raising=False)
    if not backend.compiler_available():
        pytest.skip("no C compiler")
    big = SweepSpec(axes=(("stroke_amplitude_deg", tuple(np.linspace(60, 80, 10))),
                          ("hinge_height_mm", tuple(np.linspace(0, 2, S.COMPILE_FIRST_POINTS // 10)))))
    small = SweepSpec(axes=(("hinge_height_mm", tuple(np.linspace(0, 2, S.COMPILE_FIRST_POINTS - 1))),))
    assert S.sweep_backend(big) == "c" and S.sweep_backend(small) == "vm"
    assert S.sweep_backend(SweepSpec(axes=small.axes, backend="c")) == "c"


def test_the_refusal_names_both_codes_and_both_remedies(tmp_path):
    """A checkpoint of other code is refused with a message a user can act on: what wrote it (or that it predates
    code records), what runs now, why resuming is refused, and the two ways on -- the CLI's and Python's spelling
    of 'recompute', or the old code."""
    now = S.code_identity("vm")
    for then, who in [(OTHER, "flycas 0.1.9 (sources 5eed5eed5eed, backend c)"),
                      (None, "an unknown flycas version (a checkpoint from before flycas recorded its code)")]:
        ckpt = tmp_path / "c.jsonl"
        header = S._header(TINY, now)
        if then is None:
            del header["code"]
        else:
            header["code"] = then
        ckpt.write_text(S._line(header))
        with pytest.raises(CodeChangedError) as err:
            S.read_checkpoint(ckpt, TINY, code=now)
        assert str(err.value) == (
            f"{ckpt}: the checkpoint was written by {who}, but this is flycas {flycas.__version__} (sources "
            f"{now['code_sha256'][:12]}, backend vm): resuming would mix chains computed by two codes. Compute the "
            "sweep again with this code (CLI: --resume --if-code-changed recompute; Python: run_sweep(..., "
            "resume=True, on_code_change='recompute')), or resume with the code that wrote it")


def test_a_stray_file_in_a_bytecode_cache_is_not_source(tmp_path):
    """Only the package's own sources identify its code: a ``.py`` left in ``__pycache__`` (by a tool, not by
    Python) does not change the digest, an edited source in a subpackage does."""
    (tmp_path / "periodic").mkdir()
    (tmp_path / "model.py").write_text("x = 1\n")
    (tmp_path / "periodic" / "floquet.py").write_text("y = 2\n")
    digest = S.sources_digest(tmp_path)
    (tmp_path / "periodic" / "__pycache__").mkdir()
    (tmp_path / "periodic" / "__pycache__" / "stale.py").write_text("z = 3\n")
    assert S.sources_digest(tmp_path) == digest
    (tmp_path / "periodic" / "floquet.py").write_text("y = 3\n")
    assert S.sources_digest(tmp_path) != digest
