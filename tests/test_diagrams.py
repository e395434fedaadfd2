"""Bifurcation diagrams and sweep maps (flycas.diagrams, `flycas plot`): read back from the figures' artists.

A branch's stable (solid) and unstable (dashed) pieces must change exactly at the located bifurcations where the
stability changes -- the x ranges of the plotted line segments are compared with the bifurcation values of the
file; a controller map is coloured by max|mu| and its stable region is outlined by the contour max|mu| = 1.
"""

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402

from flycas import diagrams, plots  # noqa: E402
from flycas.cli import main  # noqa: E402
from flycas.problems import shipped_data  # noqa: E402


def _capture(monkeypatch):
    """Make plots.save (what `flycas plot` saves with) keep the figure it saved, open for reading."""
    figs = []
    original = plots.save

    def save(fig, path):
        figs.append(fig)
        original(fig, path)

    monkeypatch.setattr(plots, "save", save)
    monkeypatch.setattr("flycas.cli._close", lambda fig: None)
    return figs


def _pieces(fig):
    """[(style, x array)] of the branch's lines in the order drawn."""
    out = []
    for line in fig.axes[0].get_lines():
        gid = line.get_gid() or ""
        if gid.startswith("branch-"):
            out.append((gid, np.asarray(line.get_xdata(), float), line.get_linestyle()))
    return out


@pytest.fixture(scope="module")
def continue_h_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("branch") / "b.nc"
    assert main(["continue", "continue_h", "--out", str(path), "--quiet"]) == 0
    return path


def test_branch_plot_changes_style_exactly_at_the_located_bifurcations(continue_h_file, tmp_path, monkeypatch):
    figs = _capture(monkeypatch)
    out = tmp_path / "b.png"
    assert main(["plot", str(continue_h_file), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fig = figs[-1]
    ds = xr.load_dataset(continue_h_file)
    name = ds.attrs["continued_parameter"]
    changes = ds["bifurcation_changes_stability"].values.astype(bool) & ds["bifurcation_located"].values.astype(bool)
    located = np.sort(ds[f"bifurcation_{name}"].values[changes])
    assert len(located) >= 2  # continue_h: the branch point and two Neimark-Sacker points
    pieces = _pieces(fig)
    assert pieces and not any(g == "branch-unresolved" for g, _, _ in pieces)
    styles = {"branch-stable": "-", "branch-unstable": "--"}
    for gid, x, ls in pieces:
        assert ls == styles[gid], (gid, ls)
    # consecutive pieces meet at a located bifurcation and alternate between stable and unstable
    joints = []
    for (g1, x1, _), (g2, x2, _) in zip(pieces, pieces[1:]):
        assert x1[-1] == x2[0] and g1 != g2
        joints.append(x1[-1])
    np.testing.assert_allclose(np.sort(joints), located, rtol=0, atol=1e-12)
    # every branch point drawn inside a piece has that piece's stability
    x, stable = ds[name].values, ds["stable"].values.astype(bool)
    for gid, xs, _ in pieces:
        lo, hi = min(xs[0], xs[-1]), max(xs[0], xs[-1])
        inside = (x > lo) & (x < hi)
        assert np.all(stable[inside] == (gid == "branch-stable")), (gid, lo, hi)
    # every bifurcation is marked, by kind
    kinds = {line.get_gid() for line in fig.axes[0].get_lines() if (line.get_gid() or "").startswith("special-")}
    assert kinds == {"special-branch_point", "special-neimark_sacker"}
    plt.close(fig)


def test_branch_plot_of_another_quantity_and_wrong_options(continue_h_file, tmp_path, capsys):
    out = tmp_path / "p.png"
    assert main(["plot", str(continue_h_file), "--y", "mean_vz", "--out", str(out)]) == 0
    assert out.is_file()
    assert main(["plot", str(continue_h_file), "--y", "nonsense", "--out", str(tmp_path / "q.png")]) == 2
    assert "not a variable along the branch" in capsys.readouterr().err
    assert main(["plot", str(continue_h_file), "--var", "mean_vz"]) == 2


def test_controller_map_shows_max_mu_with_the_stable_outline_at_one(tmp_path, monkeypatch):
    figs = _capture(monkeypatch)
    src = shipped_data("controlled_ascent_map.nc")
    out = tmp_path / "map.png"
    assert main(["plot", str(src), "--out", str(out)]) == 0
    fig = figs[-1]
    ax = fig.axes[0]
    ds = xr.load_dataset(src)
    sets = {getattr(c, "get_gid", lambda: None)(): c for c in ax.collections}
    assert "stability-boundary" in sets, sets
    np.testing.assert_array_equal(sets["stability-boundary"].levels, [1.0])
    # the colour is max|mu|: the filled contours span its range, and the colourbar says so
    cmap = sets["map"]
    mu = ds["max_abs_multiplier"].values
    assert cmap.levels[0] <= np.nanmin(mu) and cmap.levels[-1] >= np.nanmax(mu)
    assert cmap.levels[-1] - cmap.levels[0] < 1.0  # not mean v_z's scale, not a constant
    colourbar = fig.axes[1]
    assert "max |μ|" in colourbar.get_ylabel()
    # user units on every axis: the actuator's unit, not 'A'
    assert "deg" in ax.get_xlabel() and " A " not in f" {ax.get_xlabel()} " and "beats" in ax.get_ylabel()
    plt.close(fig)


def test_any_sweep_variable_maps_and_a_wrong_one_is_bad_input(tmp_path, monkeypatch, capsys):
    figs = _capture(monkeypatch)
    src = shipped_data("fig2d.nc")
    assert main(["plot", str(src), "--var", "A_b_deg", "--out", str(tmp_path / "a.png")]) == 0
    assert "(deg)" in figs[-1].axes[1].get_ylabel()
    assert main(["plot", str(src), "--var", "nope", "--out", str(tmp_path / "b.png")]) == 2
    assert "not a variable of this sweep" in capsys.readouterr().err
    # with the continued curve over the map
    assert main(["plot", str(src), "--curve", str(shipped_data("stability_boundary.nc")),
                 "--out", str(tmp_path / "c.png")]) == 0
    gids = {line.get_gid() for line in figs[-1].axes[0].get_lines()}
    assert "curve-neimark_sacker" in gids
    plt.close("all")


def test_one_axis_sweep_map_shades_the_stable_points():
    h = np.linspace(0, 4, 9)
    mu = 1.1 - 0.05 * h
    ds = xr.Dataset({"max_abs_multiplier": (("hinge_height_mm",), mu, {"units": "1"}),
                     "mean_vz": (("hinge_height_mm",), -h, {"units": "m/s"}),
                     "success": (("hinge_height_mm",), np.ones(9, bool))},
                    coords={"hinge_height_mm": ("hinge_height_mm", h, {"units": "mm"})})
    fig = diagrams.sweep_map(ds)
    spans = [p for p in fig.axes[0].patches if p.get_gid() == "stable-region"]
    assert len(spans) == 1
    x0 = spans[0].get_x()
    assert x0 == h[mu < 1][0]
    plt.close(fig)


def _curve(stable, special):
    x = np.arange(len(stable), dtype=float)
    return diagrams.Curve("p", "", "q", "", x, x ** 2, np.array(stable, bool), tuple(special))


def test_segments_split_at_located_points_and_never_guess():
    sp = diagrams.SpecialPoint
    # a located change inside (1, 2); a change between 3 and 4 that was only bracketed, not located
    c = _curve([True, True, False, False, True, True], [sp("neimark_sacker", "NS", 1.5, 2.25, 1, True, True),
                                                       sp("neimark_sacker", "NS", 3.5, 12.25, 3, False, True)])
    segs = diagrams.segments(c)
    assert [s["stable"] for s in segs] == [True, False, None, True]
    assert segs[0]["x"][-1] == 1.5 == segs[1]["x"][0]
    np.testing.assert_array_equal(segs[2]["x"], [3.0, 4.0])
    # two changes between the same two points (same stability at both ends): three pieces
    c = _curve([False, False, False], [sp("branch_point", "BP", 1.2, 1.44, 1, True, True),
                                       sp("neimark_sacker", "NS", 1.7, 2.89, 1, True, True)])
    assert [(s["stable"], s["x"][0], s["x"][-1]) for s in diagrams.segments(c)] == \
        [(False, 0.0, 1.2), (True, 1.2, 1.7), (False, 1.7, 2.0)]
    # a point that does not change the stability does not split
    c = _curve([True, True, True], [sp("fold", "LP", 1.0, 1.0, 0, True, False)])
    assert len(diagrams.segments(c)) == 1


@pytest.fixture(scope="module")
def hopf_branch():
    """The subcritical Hopf normal form of the README: the outer stable cycle folds at mu = -1/4 into the inner
    unstable one."""
    import casadi as ca

    from flycas.periodic import Collocation, Newton, PeriodicODE, continuation, solve_periodic

    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    r2 = x[0] ** 2 + x[1] ** 2
    g = p[0] + p[1] * r2 - r2 ** 2
    f = ca.Function("hopf", [x, p], [ca.vertcat(g * x[0] - 2 * math.pi * x[1], 2 * math.pi * x[0] + g * x[1])])
    ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu", "nu"])
    r0 = math.sqrt((1 + math.sqrt(3)) / 2)
    th = 2 * np.pi * np.arange(64) / 64
    sol = solve_periodic(ode, {"mu": 0.5, "nu": 1.0}, guess=np.c_[r0 * np.cos(th), r0 * np.sin(th)], period=1.1,
                         transcription=Collocation(20, 4), solver=Newton())
    return continuation(ode, sol, parameter="mu", stop=-1.0, max_steps=200)


def test_engine_branch_diagram_splits_at_the_fold(hopf_branch):
    folds = [b for b in hopf_branch.bifurcations if b.kind == "fold"]
    assert len(folds) == 1 and abs(folds[0].value + 0.25) < 1e-8
    assert [b.kind for b in hopf_branch.bifurcations] == ["fold"]  # unfiltered: nothing else at the fold either
    fig = diagrams.bifurcation_diagram(hopf_branch, y="amplitude:x")
    pieces = _pieces(fig)
    assert [g for g, _, _ in pieces] == ["branch-stable", "branch-unstable"]
    assert pieces[0][1][-1] == folds[0].value == pieces[1][1][0]
    # y = the orbit's amplitude in x: r at the fold, r^2 = nu/2 = 1/2
    ys = fig.axes[0].get_lines()[0].get_ydata()
    assert abs(ys[-1] - math.sqrt(0.5)) < 1e-3
    assert fig.axes[0].get_xlabel() == "mu"
    plt.close(fig)
    fig = diagrams.multiplier_diagram(hopf_branch)
    circle = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "unit-circle"][0]
    np.testing.assert_allclose(np.hypot(circle.get_xdata(), circle.get_ydata()), 1.0, atol=1e-12)
    plt.close(fig)


def test_an_adapter_can_be_registered_for_another_kind_of_branch():
    class Equilibria:  # a stand-in for a branch of equilibria
        pass

    def adapt(src, y=None):
        return diagrams.Curve("mu", "", "x", "", [0.0, 1.0, 2.0], [0.0, 1.0, 1.5], [True, True, False],
                              (diagrams.SpecialPoint("hopf", "HB", 1.5, 1.2, 1, True, True),), label="equilibria")

    diagrams.register_adapter(lambda s: isinstance(s, Equilibria), adapt)
    fig = diagrams.bifurcation_diagram(Equilibria())
    assert [g for g, _, _ in _pieces(fig)] == ["branch-stable", "branch-unstable"]
    plt.close(fig)
