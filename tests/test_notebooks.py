"""Every notebook runs top to bottom in quick mode (FLYCAS_QUICK=1) without a cell error, from an empty directory
(shipped problems and data by name: a notebook copied out of the checkout runs as it is)."""

import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((pathlib.Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_all_eight_notebooks_present():
    assert [p.name for p in NOTEBOOKS] == ["01_model.ipynb", "02_stability.ipynb", "03_hinge_sweep.ipynb",
                                           "04_optimal_hinge.ipynb", "05_reduced_model.ipynb", "06_speed.ipynb",
                                           "07_continuation.ipynb", "08_control.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes_in_quick_mode(path, monkeypatch, tmp_path):
    monkeypatch.setenv("FLYCAS_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not any(o.get("output_type") == "error" for o in outputs)
