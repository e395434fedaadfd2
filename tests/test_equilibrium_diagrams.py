"""The bifurcation diagram of a branch of equilibria joined to the cycles born at its Hopf point
(flycas.diagrams.equilibrium_diagram and the EquilibriumBranch adapter), read back from the figure's artists."""

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from flycas import diagrams  # noqa: E402
from flycas.periodic import (Collocation, ContinuationOptions, continue_equilibria, cycles_from_hopf,  # noqa: E402
                             solve_equilibrium)
from flycas.periodic.examples import brusselator  # noqa: E402


@pytest.fixture(scope="module")
def study():
    ode = brusselator()
    eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, [1.0, 1.5])
    branch = continue_equilibria(ode, eq, "b", stop=2.6)
    cycles = cycles_from_hopf(ode, branch.hopf_points[0], stop=2.3, transcription=Collocation(20, 4), backend="vm",
                              options=ContinuationOptions(step=0.2, max_step=0.5))
    assert cycles.success, cycles.message
    return branch, cycles


def _lines(ax, gid):
    return [ln for ln in ax.get_lines() if ln.get_gid() == gid]


def test_the_equilibria_change_from_solid_to_dashed_exactly_at_the_hopf_point(study):
    branch, cycles = study
    fig = diagrams.equilibrium_diagram(branch, [cycles])
    ax = fig.axes[0]
    hp = branch.hopf_points[0]
    black = [ln for ln in ax.get_lines() if ln.get_color() == "k" and len(ln.get_xdata()) > 1]
    (stable,) = [ln for ln in black if ln.get_gid() == "branch-stable"]
    (unstable,) = [ln for ln in black if ln.get_gid() == "branch-unstable"]
    assert stable.get_linestyle() == "-" and unstable.get_linestyle() == "--"
    assert max(stable.get_xdata()) == hp.value == min(unstable.get_xdata())
    (mark,) = _lines(ax, "special-hopf")
    assert mark.get_xdata()[0] == hp.value
    assert mark.get_ydata()[0] == pytest.approx(np.linalg.norm(hp.x), rel=1e-14)   # |x*| = sqrt(a^2 + (b/a)^2)
    assert any(t.get_text() == "HB" for t in ax.texts)
    # the cycles (stable: a supercritical point) start at the Hopf point, their L2 norm growing from |x*|
    cyc = [ln for ln in ax.get_lines() if ln.get_color() == "C0" and len(ln.get_xdata()) > 1]
    assert cyc and all(ln.get_gid() == "branch-stable" for ln in cyc)
    x0, y0 = cyc[0].get_xdata()[0], cyc[0].get_ydata()[0]
    assert x0 == hp.value and y0 == pytest.approx(math.hypot(1.0, 2.0), rel=1e-12)
    assert max(cyc[-1].get_xdata()) == 2.3
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == len(set(labels)) and "cycles" in labels and "equilibria" in labels
    plt.close(fig)


def test_a_state_draws_the_cycles_maximum_and_minimum(study):
    branch, cycles = study
    fig = diagrams.equilibrium_diagram(branch, [cycles], y="u")
    ax = fig.axes[0]
    cyc = [ln for ln in ax.get_lines() if ln.get_color() == "C0" and len(ln.get_xdata()) > 1]
    ends = sorted(float(ln.get_ydata()[-1]) for ln in cyc)
    X = cycles.points[-1].sample(200)[:, 0]
    assert ends[0] == pytest.approx(X.min(), abs=1e-3) and ends[-1] == pytest.approx(X.max(), abs=1e-3)
    assert all(ln.get_ydata()[0] == pytest.approx(1.0, abs=1e-12) for ln in cyc)     # u* = a at the Hopf point
    assert ax.get_ylabel() == "u"
    plt.close(fig)
    with pytest.raises(Exception, match="expected 'norm'"):
        diagrams.equilibrium_diagram(branch, [cycles], y="w")


def test_the_adapter_marks_unlocated_events_hollow():
    from .test_equilibria import _two_events

    ode = _two_events()
    eq = solve_equilibrium(ode, {"mu": 0.0}, [0.0, 0.0, 0.0])
    big = ContinuationOptions(step=0.45, min_step=0.45, max_step=0.45)
    branch = continue_equilibria(ode, eq, "mu", stop=2.0, options=big)
    curve = diagrams.as_curve(branch)
    (sp,) = curve.special
    assert not sp.located and sp.label == "?" and branch.bifurcations[0].bracket[0] < sp.x < 1.35
    fig = diagrams.bifurcation_diagram(branch)
    (mark,) = _lines(fig.axes[0], "special-unknown")
    assert mark.get_markerfacecolor() == "w"
    plt.close(fig)
