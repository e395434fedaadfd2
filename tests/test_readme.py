"""Every shell and Python block of README.md runs verbatim, from an empty directory, with the installed flycas.

A block is marked by the HTML comment before it, ``<!-- readme-test: expect "TEXT" -->``: it must exit with status 0
and print TEXT.  An unmarked ``bash``/``python`` block is an error of this test (so no block escapes it); blocks
without a language (the command synopsis, the layer picture) are not code.  The first block's ``pip install`` lines
are run by ``.ci/run`` on a fresh machine; here their ``&&`` tail runs (the test command itself is skipped).  The
blocks of *First steps* run in a venv that holds only what that first command, ``pip install .``, installs
(tests/core_only.py): they may need no extra.
"""

import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
FENCE = re.compile(r"(?:<!-- readme-test: expect \"(?P<expect>[^\"]*)\" -->\n)?```(?P<lang>[a-z]*)\n(?P<body>.*?)```",
                   re.S)


def _blocks():
    out = []
    for k, m in enumerate(FENCE.finditer(README.read_text())):
        if m.group("lang") in ("bash", "python"):
            out.append((k, m.group("lang"), m.group("body"), m.group("expect")))
    return out


BLOCKS = _blocks()


def _first_steps() -> set[int]:
    """The fence indices of the blocks of the README's '## First steps' section."""
    text = README.read_text()
    start = text.index("\n## First steps")
    end = text.index("\n## ", start + 5)
    return {k for k, m in enumerate(FENCE.finditer(text)) if start < m.start() < end and m.group("lang")}


FIRST_STEPS = _first_steps()


@pytest.fixture(scope="module")
def core_bin(tmp_path_factory):
    """The bin directory of a venv with what `pip install .` installs, and nothing else (tests/core_only.py)."""
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    from core_only import core_venv

    return core_venv(tmp_path_factory.mktemp("core") / "venv", README.parent / "pyproject.toml")


def _env():
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PATH"] = str(pathlib.Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.pop("FLYCAS_QUICK", None)  # quick mode only where the README says so
    return env


def _install_block_tail(body: str) -> str:
    """The README's first block: its pip installs are .ci/run's job; the commands after && run here."""
    lines = []
    for line in body.splitlines():
        cmd = line.split("&&", 1)[1].strip() if line.startswith("pip install") and "&&" in line else line
        if cmd.startswith("pip install") or "pytest" in cmd:
            continue
        lines.append(cmd)
    return "\n".join(lines)


def test_every_code_block_is_marked():
    unmarked = [body.splitlines()[0] for k, lang, body, expect in BLOCKS[1:] if expect is None]
    assert not unmarked, f"README blocks without a readme-test marker: {unmarked}"
    assert len(BLOCKS) >= 8


def test_first_steps_are_found():
    assert len(FIRST_STEPS) >= 3 and all(k in {b[0] for b in BLOCKS} for k in FIRST_STEPS)


@pytest.mark.parametrize("k,lang,body,expect", BLOCKS, ids=[f"{lang}-{k}" for k, lang, _, _ in BLOCKS])
def test_readme_block_runs_verbatim(tmp_path, k, lang, body, expect, request):
    env = _env()
    python = sys.executable
    if k in FIRST_STEPS:  # the README's first command, `pip install .`, is all that First steps may need
        core = request.getfixturevalue("core_bin")
        env["PATH"] = str(core) + os.pathsep + env["PATH"]
        python = str(core / "python")
    if k == BLOCKS[0][0]:
        body, expect = _install_block_tail(body), "h* ="
    if lang == "bash":
        cmd = ["bash", "-e", "-c", body]
    else:
        (tmp_path / "block.py").write_text(body)
        cmd = [python, "block.py"]
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert expect in r.stdout + r.stderr, (expect, r.stdout[-2000:])
    if "demo_dask.nc" in body:  # the cluster started the README's way gives the numbers of a local run
        from flycas.problems import load_problem
        from flycas.sweep import load, run_sweep

        local = run_sweep(load_problem("demo_sweep").sweep_spec(), progress=False)
        ds = load(tmp_path / "demo_dask.nc")
        for key in ("mean_vz", "max_abs_multiplier", "A_b_deg"):
            assert np.array_equal(ds[key].values, local.data[key], equal_nan=True), key
