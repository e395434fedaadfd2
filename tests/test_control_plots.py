"""The control study's figures (flycas.control.plots) show what their docstrings say, styled as specified.

Hand-made inputs of a few points; every check reads the figure objects (axes, lines, contour sets, patches,
legends), so a changed colour, size, label or data transformation fails a test.
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import same_color  # noqa: E402
from matplotlib.layout_engine import ConstrainedLayoutEngine  # noqa: E402
from matplotlib.legend import Legend  # noqa: E402

from flycas.control.plots import latency_figure, pause_figure, recovery_figure, stability_regions_figure  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _constrained(fig):
    return isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)


def _tick_size(axis):
    return axis.get_major_ticks()[0].label1.get_fontsize()


def _legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def _legend_size(ax):
    return {t.get_fontsize() for t in ax.get_legend().get_texts()}


# --- stability_regions_figure ---------------------------------------------------------------------------------------

X6, Y5 = np.arange(6.0), np.arange(5.0)


def _rho(x=X6, y=Y5):
    """max |mu| linear in both gains (0.4 .. 1.4): the contours are straight lines, exact under marching squares."""
    return 0.4 + 0.12 * np.asarray(x)[:, None] + 0.1 * np.asarray(y)[None, :]


def _maps():
    """Two cases; the latencies 1, 2, 4 given out of order; (A, 4) and (B, 1) missing."""
    g = (X6.tolist(), Y5.tolist(), _rho().tolist())
    return {"A": {2: g, 1: g}, "B": {4: g, 2: g}}


def test_stability_grid_layout_titles_and_hidden_panels():
    """One row per case, one column per latency (sorted); the missing (case, latency) panels are hidden; titles say
    'beat' for L = 1 and 'beats' otherwise; figure 2.6 x 2.4 in per panel, constrained layout."""
    fig = stability_regions_figure(_maps())
    assert np.allclose(fig.get_size_inches(), (2.6 * 3, 2.4 * 2))
    assert _constrained(fig)
    assert len(fig.axes) == 6
    ax = np.asarray(fig.axes).reshape(2, 3)
    assert ax[0, 2].get_visible() is False and ax[1, 0].get_visible() is False
    assert not ax[0, 2].collections and not ax[1, 0].collections
    titles = {(i, j): ax[i, j].get_title() for i in range(2) for j in range(3) if ax[i, j].get_visible()}
    assert titles == {(0, 0): "A, L = 1 beat", (0, 1): "A, L = 2 beats", (1, 1): "B, L = 2 beats",
                      (1, 2): "B, L = 4 beats"}
    for (i, j) in titles:
        a = ax[i, j]
        assert a.get_visible() is True
        assert a.title.get_fontsize() == 8
        assert _tick_size(a.xaxis) == 7 and _tick_size(a.yaxis) == 7
        assert len(a.collections) == 2


def test_stability_axis_labels_last_row_first_column_and_defaults():
    """The gain labels (default K_theta, K_omega) appear only on the last row (x) and the first column (y), size 8."""
    fig = stability_regions_figure(_maps())
    ax = np.asarray(fig.axes).reshape(2, 3)
    xl = "$K_\\theta$ (deg/deg)"
    yl = "$K_\\omega$ (deg ms/deg)"
    assert [a.get_xlabel() for a in ax[0]] == ["", "", ""]
    assert [a.get_xlabel() for a in ax[1, 1:]] == [xl, xl]
    assert [a.get_ylabel() for a in ax[:, 1:].ravel()] == ["", "", "", ""]
    assert ax[0, 0].get_ylabel() == yl
    for a in (ax[1, 1], ax[1, 2]):
        assert a.xaxis.label.get_fontsize() == 8
    assert ax[0, 0].yaxis.label.get_fontsize() == 8


def test_stability_custom_labels_one_panel():
    """A single case and latency: one panel (squeeze off), both labels given by the caller; L = 0.5 -> 'beats'."""
    fig = stability_regions_figure({"only": {0.5: (X6, Y5, _rho())}}, x_label="gx", y_label="gy")
    assert len(fig.axes) == 1
    a = fig.axes[0]
    assert a.get_title() == "only, L = 0.5 beats"
    assert a.get_xlabel() == "gx" and a.get_ylabel() == "gy"
    assert np.allclose(fig.get_size_inches(), (2.6, 2.4))


def test_stability_region_and_contours():
    """The region max|mu| in [0, 1] filled green (alpha 0.5); contours at 0.9, 1, 1.1 (grey, black, grey; widths 0.6,
    1.2, 0.6) on the (x, y) grid indexed ij, labelled '%.1f' in size 6."""
    fig = stability_regions_figure({"A": {1: (X6, Y5, _rho())}})
    a = fig.axes[0]
    cf, cs = a.collections
    assert list(cf.levels) == [0.0, 1.0]
    assert len(cf.get_facecolor()) == 1
    assert same_color(cf.get_facecolor()[0][:3], "tab:green")
    assert cf.get_alpha() == 0.5 and cf.get_facecolor()[0][3] == 0.5
    verts = np.vstack([p.vertices for p in cf.get_paths()])
    assert len(verts) > 3
    assert np.all(0.4 + 0.12 * verts[:, 0] + 0.1 * verts[:, 1] <= 1.0 + 1e-9)
    assert np.isclose(verts[:, 0].min(), 0) and np.isclose(verts[:, 1].min(), 0)
    inside = [(4.5, 0.2), (0.5, 3.9), (2.0, 2.0)]  # max|mu| 0.96, 0.85, 0.84
    outside = [(4.0, 3.0), (3.0, 3.0)]  # 1.18, 1.06
    assert all(any(p.contains_point(q) for p in cf.get_paths()) for q in inside)
    assert not any(p.contains_point(q) for p in cf.get_paths() for q in outside)
    assert list(cs.levels) == [0.9, 1.0, 1.1]
    ec = cs.get_edgecolor()
    assert same_color(ec, ["0.5", "k", "0.5"])
    assert list(cs.get_linewidths()) == [0.6, 1.2, 0.6]
    for level, path in zip(cs.levels, cs.get_paths()):
        v = path.vertices
        assert len(v) >= 2
        assert np.allclose(0.4 + 0.12 * v[:, 0] + 0.1 * v[:, 1], level)
    labels = [t.get_text() for t in a.texts]
    assert sorted(labels) == ["0.9", "1.0", "1.1"]
    assert {t.get_fontsize() for t in a.texts} == {6}


def test_stability_missing_value_is_a_gap():
    """A grid point without a value (None, as JSON null) becomes NaN (a gap), not an error: inputs go through float."""
    rho = _rho().tolist()
    rho[5][4] = None
    fig = stability_regions_figure({"A": {2: (X6.tolist(), Y5.tolist(), rho)}})
    a = fig.axes[0]
    assert a.get_title() == "A, L = 2 beats"
    assert list(a.collections[1].levels) == [0.9, 1.0, 1.1]


# --- latency_figure -------------------------------------------------------------------------------------------------

LIMITS = {"hover": [[2, 1.1], [0, 0.5], [1.5, 0.95], [1, 0.8]], "ascent": [[1, 0.7], [0.5, 0.6]]}


def test_latency_curves_sorted_and_styled():
    """One '.-' curve per case (its label), samples sorted by L; the limit max|mu| = 1 black (lw 0.8); axis labels,
    legend size 8; own figure 4.4 x 3.2 in, constrained layout."""
    fig = latency_figure(LIMITS)
    assert np.allclose(fig.get_size_inches(), (4.4, 3.2))
    assert _constrained(fig)
    ax = fig.axes[0]
    assert len(fig.axes) == 1
    hover, ascent, one = ax.lines
    assert np.allclose(hover.get_xydata(), [[0, 0.5], [1, 0.8], [1.5, 0.95], [2, 1.1]])
    assert np.allclose(ascent.get_xydata(), [[0.5, 0.6], [1, 0.7]])
    for ln, name in ((hover, "hover"), (ascent, "ascent")):
        assert ln.get_marker() == "." and ln.get_linestyle() == "-"
        assert ln.get_label() == name
    assert not same_color(hover.get_color(), ascent.get_color())
    assert np.allclose(one.get_ydata(), [1.0, 1.0])
    assert same_color(one.get_color(), "k") and one.get_linewidth() == 0.8
    assert ax.get_xlabel() == "latency L (wing beats)"
    assert ax.get_ylabel() == "min over gains of max $|\\mu|$"
    assert _legend_texts(ax) == ["hover", "ascent"]
    assert _legend_size(ax) == {8}


@pytest.mark.parametrize("period", [None, 5.0])
def test_latency_secondary_axis_in_ms(period):
    """The top axis shows the latency in ms: b -> b * period_ms (default 4 ms), both ways."""
    fig = latency_figure(LIMITS) if period is None else latency_figure(LIMITS, period_ms=period)
    p = 4.0 if period is None else period
    ax = fig.axes[0]
    (sec,) = ax.child_axes
    assert sec.get_xlabel() == "latency (ms)"
    assert sec.xaxis.get_label_position() == "top" and sec.xaxis.get_ticks_position() == "top"
    fig.canvas.draw()
    assert np.allclose(sec.get_xlim(), np.asarray(ax.get_xlim()) * p)
    scale = sec.xaxis.get_transform()  # the secondary scale: ms -> beats, and back
    assert np.allclose(scale.transform(np.array([0.0, 8.0, 10.0])), [0.0, 8.0 / p, 10.0 / p])
    assert np.allclose(scale.inverted().transform(np.array([1.0, 2.5])), [p, 2.5 * p])
    for b in (0.0, 1.0, 1.7):
        assert np.isclose(sec.transData.transform([[b * p, 0.0]])[0, 0], ax.transData.transform([[b, 0.0]])[0, 0])
    assert sec.get_window_extent().y0 >= ax.get_window_extent().y1 - 1


def test_latency_into_given_axes():
    """With ``ax`` the curves go into that axes and its figure is returned (no new figure); ``ylabel`` is used."""
    fig0, ax = plt.subplots(figsize=(3.0, 2.0))
    fig = latency_figure({"c": [[1, 0.9], [0, 0.4]]}, ax=ax, ylabel="rho")
    assert fig is fig0
    assert fig.axes[0] is ax and len(ax.lines) == 2
    assert np.allclose(ax.lines[0].get_xydata(), [[0, 0.4], [1, 0.9]])
    assert ax.get_ylabel() == "rho"
    assert np.allclose(fig.get_size_inches(), (3.0, 2.0))


# --- recovery_figure ------------------------------------------------------------------------------------------------

PANELS = {"hover": {"K1": ([0.0, 10.0, 20.0], [5.0, 2.0, 1.0])},
          "ascent": {"K1": ([0.0, 10.0, 20.0], [-4.0, -1.0, 0.5]), "K2": ([0.0, 30.0], [3.0, 0.0])}}


def test_recovery_panels_curves_and_defaults():
    """One panel per case (title size 9), one curve per controller (lw 1); the default reference band 29 +- 8 ms
    (grey 0.88, labelled Whitehead et al. 2015), no recovery band, zero line, default limits and labels; 4.8 x 3.4 in
    per panel, constrained layout."""
    fig = recovery_figure(PANELS)
    assert np.allclose(fig.get_size_inches(), (4.8 * 2, 3.4))
    assert _constrained(fig)
    assert len(fig.axes) == 2
    for ax, (case, curves) in zip(fig.axes, PANELS.items()):
        assert ax.get_title() == case and ax.title.get_fontsize() == 9
        assert ax.get_xlabel() == "time after the perturbation (ms)"
        assert ax.get_ylabel() == "$\\theta_b - \\theta_b^*$ (deg)"
        assert ax.get_xlim() == (0.0, 150.0) and ax.get_ylim() == (-25.0, 25.0)
        *lines, zero = ax.lines
        assert len(lines) == len(curves)
        for ln, (label, (t, dev)) in zip(lines, curves.items()):
            assert np.allclose(ln.get_xydata(), np.column_stack([t, dev]))
            assert ln.get_linewidth() == 1.0 and ln.get_label() == label
        assert np.allclose(zero.get_ydata(), [0, 0])
        assert same_color(zero.get_color(), "k") and zero.get_linewidth() == 0.5
        (span,) = ax.patches
        assert np.isclose(span.get_x(), 21.0) and np.isclose(span.get_width(), 16.0)
        assert same_color(span.get_facecolor(), "0.88")
        ref = "Whitehead et al. 2015: 29 $\\pm$ 8 ms"
        assert _legend_texts(ax) == [ref, *curves]
        assert _legend_size(ax) == {6.5}


def test_recovery_band_reference_and_limits_given():
    """``band_deg`` draws dashed black lines (lw 0.6) at +-band_deg; ``reference_ms`` / ``reference_label`` set the
    shaded band and its legend entry; ``xlim``, ``ylim``, ``ylabel`` are applied."""
    fig = recovery_figure({"one": {"K": ([0.0, 50.0], [10.0, 0.0])}}, band_deg=2.5, reference_ms=(40.0, 5.0),
                          xlim=(0.0, 220.0), ylim=(-5.0, 12.0), ylabel="dev", reference_label="ref")
    assert np.allclose(fig.get_size_inches(), (4.8, 3.4))
    (ax,) = fig.axes
    curve, up, down, zero = ax.lines
    for ln, y in ((up, 2.5), (down, -2.5)):
        assert np.allclose(ln.get_ydata(), [y, y])
        assert same_color(ln.get_color(), "k") and ln.get_linewidth() == 0.6 and ln.get_linestyle() == "--"
    assert np.allclose(zero.get_ydata(), [0, 0])
    (span,) = ax.patches
    assert np.isclose(span.get_x(), 35.0) and np.isclose(span.get_width(), 10.0)
    assert _legend_texts(ax) == ["ref: 40 $\\pm$ 5 ms", "K"]
    assert ax.get_xlim() == (0.0, 220.0) and ax.get_ylim() == (-5.0, 12.0)
    assert ax.get_ylabel() == "dev"


def test_recovery_without_reference():
    """``reference_ms=None``: no shaded band and no reference entry in the legend."""
    fig = recovery_figure({"one": {"K": ([0.0, 50.0], [10.0, 0.0])}}, reference_ms=None)
    (ax,) = fig.axes
    assert len(ax.patches) == 0
    assert _legend_texts(ax) == ["K"]
    assert len(ax.lines) == 2


# --- pause_figure ---------------------------------------------------------------------------------------------------

RESP = {"hover": {"relative_phase_deg": [200.0, 10.0, 100.0, 358.0], "dtheta_deg_per_ms": [2.0, 0.0, 1.0, 3.0],
                  "pitch_rate_deg_per_ms": [-2.0, 0.5, -1.0, -3.0], "body_phase_deg": 300.0},
        "ascent": {"relative_phase_deg": [90.0, 45.0, 180.0], "dtheta_deg_per_ms": [0.2, 0.1, 0.3],
                   "pitch_rate_deg_per_ms": [0.02, 0.01, 0.03], "body_phase_deg": 10.0}}
HINGE = {"delta_phi_deg": [120.0, 60.0, 90.0], "dtheta_deg_per_ms": [-0.5, 0.5, 0.1]}


def _twin(fig):
    (tw,) = [a for a in fig.axes if a.yaxis.get_label_position() == "right"]
    return tw


def test_pause_left_panel():
    """Left panel: d theta/du against chi (sorted by chi, '.-', labelled 'label: pitch change'); the pitch rate dashed
    (lw 0.8, same colour) on a twin right axis; the reversal (dotted, lw 0.6) at (90 + body phase) % 360; black lines
    at chi = 90, 270 and 0; x from 0 to 360 with ticks every 90 deg; legend size 7 at the upper centre."""
    fig = pause_figure(RESP)
    assert np.allclose(fig.get_size_inches(), (5.6, 3.8))
    assert _constrained(fig)
    assert len(fig.axes) == 2
    ax, tw = fig.axes[0], _twin(fig)
    assert tw is fig.axes[1] and tw.get_shared_x_axes().joined(ax, tw)
    h, hrev, a, arev, v90, v270, zero = ax.lines
    assert np.allclose(h.get_xydata(), [[10, 0], [100, 1], [200, 2], [358, 3]])
    assert np.allclose(a.get_xydata(), [[45, 0.1], [90, 0.2], [180, 0.3]])
    assert h.get_label() == "hover: pitch change" and a.get_label() == "ascent: pitch change"
    assert not same_color(h.get_color(), a.get_color())
    for ln in (h, a):
        assert ln.get_marker() == "." and ln.get_linestyle() == "-"
    for rev, ln, x in ((hrev, h, 30.0), (arev, a, 100.0)):
        assert np.allclose(rev.get_xdata(), [x, x])
        assert same_color(rev.get_color(), ln.get_color())
        assert rev.get_linewidth() == 0.6 and rev.get_linestyle() == ":"
    for ln, x in ((v90, 90), (v270, 270)):
        assert np.allclose(ln.get_xdata(), [x, x])
        assert same_color(ln.get_color(), "k") and ln.get_linewidth() == 0.8
    assert np.allclose(zero.get_ydata(), [0, 0])
    assert same_color(zero.get_color(), "k") and zero.get_linewidth() == 0.5
    hr, ar = tw.lines
    assert np.allclose(hr.get_xydata(), [[10, 0.5], [100, -1], [200, -2], [358, -3]])
    assert np.allclose(ar.get_xydata(), [[45, 0.01], [90, 0.02], [180, 0.03]])
    for r, ln in ((hr, h), (ar, a)):
        assert r.get_linestyle() == "--" and r.get_linewidth() == 0.8
        assert same_color(r.get_color(), ln.get_color())
    assert ax.get_xlabel() == "pause phase relative to the body oscillation $\\chi$ (deg)"
    assert ax.get_ylabel() == "$d\\theta_b/du$, one beat (deg/ms of pause)"
    assert tw.get_ylabel() == "pitch rate at the pause (deg/ms, dashed)"
    assert ax.get_xlim() == (0.0, 360.0)
    assert list(ax.get_xticks()) == [0, 90, 180, 270, 360]
    assert _legend_texts(ax) == ["hover: pitch change", "ascent: pitch change"]
    assert _legend_size(ax) == {7}
    assert ax.get_legend()._loc == Legend.codes["upper center"]
    assert tw.get_legend() is None


def test_pause_hinge_scan_panel():
    """With ``hinge_scan`` a right panel: d theta/du against Delta Phi (sorted, 'o-', ms 3, labelled), black lines at
    Delta Phi = 90 and 0, its labels, legend size 7; the figure twice as wide."""
    fig = pause_figure(RESP, HINGE)
    assert np.allclose(fig.get_size_inches(), (11.2, 3.8))
    assert _constrained(fig)
    assert len(fig.axes) == 3
    left, right, tw = fig.axes
    assert _twin(fig) is tw and tw.get_shared_x_axes().joined(left, tw)
    assert len(left.lines) == 7 and len(tw.lines) == 2
    curve, v90, zero = right.lines
    assert np.allclose(curve.get_xydata(), [[60, 0.5], [90, 0.1], [120, -0.5]])
    assert curve.get_marker() == "o" and curve.get_linestyle() == "-" and curve.get_markersize() == 3
    assert curve.get_label() == "pause at the front reversal"
    assert np.allclose(v90.get_xdata(), [90, 90])
    assert same_color(v90.get_color(), "k") and v90.get_linewidth() == 0.8
    assert np.allclose(zero.get_ydata(), [0, 0])
    assert same_color(zero.get_color(), "k") and zero.get_linewidth() == 0.5
    assert right.get_xlabel() == "body-wing phase delay $\\Delta\\Phi$ (deg; h varied)"
    assert right.get_ylabel() == "$d\\theta_b/du$ (deg per ms of pause)"
    assert _legend_texts(right) == ["pause at the front reversal"]
    assert _legend_size(right) == {7}


def test_pause_without_hinge_scan_has_one_panel():
    """An empty ``hinge_scan`` is like none: only the left panel (and its twin axis)."""
    fig = pause_figure({"h": RESP["hover"]}, {})
    assert len(fig.axes) == 2
    assert np.allclose(fig.get_size_inches(), (5.6, 3.8))
    assert len(fig.axes[0].lines) == 5
