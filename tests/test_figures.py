"""Every `flycas figure` panel draws a non-empty image (quick mode: coarse grids)."""

import subprocess
import sys

import pytest

from flycas.figures import FIGURES, make_figure
from flycas.plots import save


@pytest.mark.parametrize("name", FIGURES)
def test_every_figure_draws(tmp_path, name):
    fig = make_figure(name, quick=True)
    ax = fig.axes[0]
    assert ax.get_xlabel() and ax.get_ylabel() and ax.get_title()
    path = tmp_path / f"fig{name}.png"
    save(fig, path)
    assert path.stat().st_size > 10000


def test_cli_figure_pdf_and_bad_name(tmp_path):
    out = tmp_path / "f.pdf"
    r = subprocess.run([sys.executable, "-m", "flycas", "figure", "3e", "--out", str(out)], capture_output=True,
                       text=True, timeout=600, env={**__import__("os").environ, "FLYCAS_QUICK": "1"})
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:4] == b"%PDF"
    r = subprocess.run([sys.executable, "-m", "flycas", "figure", "5z"], capture_output=True, text=True)
    assert r.returncode == 2 and "5z" in r.stderr
