"""A virtual environment with what ``pip install .`` alone installs (for tests/test_readme.py's First steps).

:func:`core_venv` makes a fresh venv (no pip, seconds) whose site-packages holds symlinks to the installed files of
flycas and of the closure of its *core* dependencies only -- ``[project] dependencies`` of pyproject.toml, followed
through each installed distribution's own requirements without extras -- and a ``flycas`` command.  A README block
run with that venv first on the PATH finds dask, pytest, sphinx, imageio-ffmpeg, ... missing, as on a machine where
only the README's first command ran.
"""

import importlib.metadata as md
import os
import pathlib
import re
import subprocess
import sys
import sysconfig
import tomllib

_NAME = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def core_distributions(pyproject) -> set[str]:
    """flycas and the closure of its core requirements over the installed distributions (normalised names)."""
    with open(pyproject, "rb") as fh:
        core = tomllib.load(fh)["project"]["dependencies"]
    todo = ["flycas"] + [_NAME.match(r).group(1) for r in core]
    seen: set[str] = set()
    while todo:
        name = _norm(todo.pop())
        if name in seen:
            continue
        seen.add(name)
        if name == "flycas":
            continue  # its installed metadata may predate pyproject.toml: the file is the truth
        try:
            reqs = md.requires(name) or []
        except md.PackageNotFoundError:
            continue
        for r in reqs:
            if re.search(r"extra\s*==", r):
                continue
            todo.append(_NAME.match(r).group(1))
    return seen


def core_venv(where, pyproject) -> pathlib.Path:
    """Make the venv under ``where``; return its bin directory."""
    where = pathlib.Path(where)
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(where)], check=True)
    purelib = pathlib.Path(sysconfig.get_paths(vars={"base": str(where), "platbase": str(where)})["purelib"])
    here = pathlib.Path(sysconfig.get_paths()["purelib"])
    allowed = core_distributions(pyproject)
    for dist in md.distributions():
        if _norm(dist.metadata["Name"]) not in allowed:
            continue
        tops = {pathlib.PurePath(str(f)).parts[0] for f in (dist.files or []) if not str(f).startswith("..")}
        for top in tops:
            src = here / top
            dst = purelib / top
            if src.exists() and not dst.exists():
                os.symlink(src, dst)
    bin_dir = where / "bin"
    script = bin_dir / "flycas"
    # as pip writes console scripts: the guard matters, worker processes started by 'spawn' import this file again
    script.write_text(f"#!{bin_dir / 'python'}\nimport sys\nfrom flycas.cli import main\n"
                      "if __name__ == '__main__':\n    sys.exit(main())\n")
    script.chmod(0o755)
    return bin_dir
