"""The wheel is complete: built from the source tree, installed into a fresh virtual environment outside it, and
run from an empty directory (shipped problem files by name, figures, the benchmarks with their sweep).

The fresh environment gets flycas from the wheel only; its dependencies (casadi, numpy, ...) come from the
environment running the tests, added to the end of its path (so that the test needs no downloads), and the test
checks that flycas itself is imported from the new environment.
"""

import os
import pathlib
import subprocess
import sys
import sysconfig
import venv

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    base = tmp_path_factory.mktemp("wheel")
    dist = base / "dist"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                        str(dist), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    wheel = next(dist.glob("flycas-*.whl"))
    env_dir = base / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # the dependencies from this environment, after the new one's own site-packages
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (pathlib.Path(site) / "zz_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    empty = base / "empty"
    empty.mkdir()
    return env_dir, empty


def _run(installed, *args, quick=False):
    env_dir, empty = installed
    env = dict(os.environ, MPLBACKEND="Agg", PATH=str(env_dir / "bin") + os.pathsep + os.environ["PATH"])
    env.pop("PYTHONPATH", None)
    env.pop("FLYCAS_QUICK", None)
    if quick:
        env["FLYCAS_QUICK"] = "1"
    return subprocess.run([str(env_dir / "bin" / "flycas"), *args], cwd=empty, env=env, capture_output=True,
                          text=True, timeout=900)


def test_flycas_is_imported_from_the_wheel(installed):
    env_dir, empty = installed
    r = subprocess.run([str(env_dir / "bin" / "python"), "-c", "import flycas, flycas.problems as p; "
                        "print(flycas.__file__); print(sorted(p.shipped_problems()))"], cwd=empty,
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ""})
    assert r.returncode == 0, r.stderr
    path, names = r.stdout.splitlines()
    assert path.startswith(str(env_dir)) and str(ROOT) not in path
    for name in ("fig2d", "hover", "optimal_hinge", "demo_sweep", "nominal"):
        assert name in names


def test_the_wheel_ships_the_committed_data_and_the_kinematics_example(installed):
    """docs/data (flycas/data) and the measured-kinematics CSV beside its problem file are in the wheel: the
    examples and notebooks read them by name from any directory."""
    env_dir, empty = installed
    code = ("import flycas.problems as p; print(p.shipped_data('fig2d.nc')); "
            "print(p.load_problem('hover_measured').model.kinematics.orders)")
    r = subprocess.run([str(env_dir / "bin" / "python"), "-c", code], cwd=empty, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": ""})
    assert r.returncode == 0, r.stderr
    path, orders = r.stdout.splitlines()
    assert path.startswith(str(env_dir)) and orders == "(7, 0, 7)"


def test_orbit_by_a_shipped_problem_name(installed):
    r = _run(installed, "orbit", "hover")
    assert r.returncode == 0, r.stderr
    assert "stroke_amplitude_deg = 71.1095 deg (solved)" in r.stdout


def test_figure_2d_without_a_results_file(installed):
    r = _run(installed, "figure", "2d", quick=True)
    assert r.returncode == 0, r.stderr
    assert (installed[1] / "fig2d.png").stat().st_size > 10000


def test_bench_quick_includes_its_sweep(installed):
    r = _run(installed, "bench", "--quick", "--json")
    assert r.returncode == 0, r.stderr
    import json

    d = json.loads(r.stdout)
    assert d["sweep_fig2d_points"] == 18 and d["sweep_fig2d_failed"] == 0
