"""Figures of the control study: stability regions, the latency limit, recovery from a perturbation, the pause.

Every function returns the figure and never calls ``plt.show()``; ``axes`` (where taken) lets a caller draw into its
own axes.  Data come from :mod:`flycas.control.design`, :mod:`flycas.control.simulation` and
:mod:`flycas.control.pause` (or the JSON the benchmark writes: the same keys).
"""

from __future__ import annotations

import numpy as np

__all__ = ["stability_regions_figure", "latency_figure", "recovery_figure", "pause_figure"]


def _plt():
    import matplotlib.pyplot as plt

    return plt


def stability_regions_figure(maps: dict, x_label: str = "$K_\\theta$ (deg/deg)",
                             y_label: str = "$K_\\omega$ (deg ms/deg)"):
    """One panel per (case, latency): max |mu| of the closed loop over two gains, the region max |mu| < 1 filled.

    ``maps`` : {case: {latency: (x_values, y_values, rho[len(x), len(y)])}}.
    """
    plt = _plt()
    cases = list(maps)
    lat = sorted({L for c in cases for L in maps[c]})
    fig, axes = plt.subplots(len(cases), len(lat), figsize=(2.6 * len(lat), 2.4 * len(cases)), squeeze=False,
                             constrained_layout=True)
    for i, case in enumerate(cases):
        for j, L in enumerate(lat):
            ax = axes[i, j]
            if L not in maps[case]:
                ax.set_visible(False)
                continue
            x, y, rho = (np.asarray(v, float) for v in maps[case][L])
            X, Y = np.meshgrid(x, y, indexing="ij")
            ax.contourf(X, Y, rho, levels=[0, 1.0], colors=["tab:green"], alpha=0.5)
            cs = ax.contour(X, Y, rho, levels=[0.9, 1.0, 1.1], colors=["0.5", "k", "0.5"], linewidths=[0.6, 1.2, 0.6])
            ax.clabel(cs, fmt="%.1f", fontsize=6)
            ax.set_title(f"{case}, L = {L:g} beat{'s' if L != 1 else ''}", fontsize=8)
            if i == len(cases) - 1:
                ax.set_xlabel(x_label, fontsize=8)
            if j == 0:
                ax.set_ylabel(y_label, fontsize=8)
            ax.tick_params(labelsize=7)
    return fig


def latency_figure(limits: dict, period_ms: float = 4.0, ax=None, ylabel: str = "min over gains of max $|\\mu|$"):
    """min over the gains of max |mu| against the latency, one curve per case; ``limits``:
    {case: [[L, rho], ...]} (the samples of :class:`~flycas.control.design.LatencyLimit`)."""
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.4, 3.2), constrained_layout=True)
    else:
        fig = ax.figure
    for case, samples in limits.items():
        s = np.asarray(sorted(samples), float)
        ax.plot(s[:, 0], s[:, 1], ".-", label=case)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("latency L (wing beats)")
    ax.set_ylabel(ylabel)
    sec = ax.secondary_xaxis("top", functions=(lambda b: b * period_ms, lambda m: m / period_ms))
    sec.set_xlabel("latency (ms)")
    ax.legend(fontsize=8)
    return fig


def recovery_figure(panels: dict, band_deg: float | None = None, reference_ms=(29.0, 8.0), xlim=(0.0, 150.0),
                    ylim=(-25.0, 25.0), ylabel: str = "$\\theta_b - \\theta_b^*$ (deg)",
                    reference_label: str = "Whitehead et al. 2015"):
    """Pitch (or, with ``ylabel``, any angle's) deviation after a perturbation against time: one panel per case, one
    curve per controller; ``panels``: {case: {label: (t_ms, dev_deg)}}.  ``reference_ms`` (mean, sd) shades a
    measured correction time (default Whitehead et al.'s 29 +- 8 ms for pitch, named by ``reference_label``);
    ``band_deg`` draws the recovery band."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.8 * len(panels), 3.4), constrained_layout=True, squeeze=False)
    for ax, (case, curves) in zip(axes[0], panels.items()):
        if reference_ms is not None:
            m, sd = reference_ms
            ax.axvspan(m - sd, m + sd, color="0.88", label=f"{reference_label}: {m:g} $\\pm$ {sd:g} ms")
        for label, (t, dev) in curves.items():
            ax.plot(t, dev, lw=1, label=label)
        if band_deg is not None:
            for sgn in (1, -1):
                ax.axhline(sgn * band_deg, color="k", lw=0.6, ls="--")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_title(case, fontsize=9)
        ax.set_xlabel("time after the perturbation (ms)")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=6.5)
    return fig


def pause_figure(responses: dict, hinge_scan: dict | None = None):
    """Left: d theta_b / du of a pause against its phase relative to the body oscillation chi, with the orbit's pitch
    rate at the pause (dashed, right axis); ``responses``: {label: PauseResponse.to_dict()}.  Right (if given): a pause at
    the front-most reversal against the body-wing phase delay Delta Phi over the hinge height (``hinge_scan`` of
    :func:`~flycas.control.pause.reversal_pause_vs_phase_delay`)."""
    plt = _plt()
    n = 2 if hinge_scan else 1
    fig, axes = plt.subplots(1, n, figsize=(5.6 * n, 3.8), constrained_layout=True, squeeze=False)
    ax = axes[0, 0]
    ax2 = ax.twinx()
    for k, (label, r) in enumerate(responses.items()):
        chi = np.asarray(r["relative_phase_deg"])
        o = np.argsort(chi)
        line, = ax.plot(chi[o], np.asarray(r["dtheta_deg_per_ms"])[o], ".-", label=f"{label}: pitch change")
        ax2.plot(chi[o], np.asarray(r["pitch_rate_deg_per_ms"])[o], "--", color=line.get_color(), lw=0.8)
        rev = (90.0 + r["body_phase_deg"]) % 360
        ax.axvline(rev, color=line.get_color(), lw=0.6, ls=":")
    for v in (90, 270):
        ax.axvline(v, color="k", lw=0.8)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("pause phase relative to the body oscillation $\\chi$ (deg)")
    ax.set_ylabel("$d\\theta_b/du$, one beat (deg/ms of pause)")
    ax2.set_ylabel("pitch rate at the pause (deg/ms, dashed)")
    ax.set_xlim(0, 360)
    ax.set_xticks(range(0, 361, 90))
    ax.legend(fontsize=7, loc="upper center")
    if hinge_scan:
        ax = axes[0, 1]
        d = np.asarray(hinge_scan["delta_phi_deg"])
        o = np.argsort(d)
        ax.plot(d[o], np.asarray(hinge_scan["dtheta_deg_per_ms"])[o], "o-", ms=3, label="pause at the front reversal")
        ax.axvline(90, color="k", lw=0.8)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("body-wing phase delay $\\Delta\\Phi$ (deg; h varied)")
        ax.set_ylabel("$d\\theta_b/du$ (deg per ms of pause)")
        ax.legend(fontsize=7)
    return fig
