"""Plausibility of a parameter set or an orbit for the quasi-steady model: warnings, never errors.

The model treats the two wings as independent quasi-steady plates with attached-flow force coefficients.  That
reading fails, and :func:`check_plausibility` warns (a :class:`PlausibilityWarning`, and the messages returned),
when

* **the wings overlap at stroke reversal**: the stroke angle reaches +-90 deg (stroke amplitude phi_0 +- phi_m
  >= 90 deg), where the mirror-image wings meet in the body's symmetry plane -- a clap and fling, with wing-wing
  interaction the model does not have;
* **the wing pitches beyond 90 deg**: during the translational part of a half-stroke (|phi'| above half its
  maximum) the geometric angle of attack -- psi on the forward stroke, 180 deg - psi on the backward stroke
  (docs/MODEL.md conventions) -- exceeds 90 deg, i.e. the wing moves trailing edge first, or psi leaves [0, 180] deg
  (the wing turns past horizontal);
* **the pitch axis lies outside the wing**: the wing pitches about the line through its hinge along the span,
  which crosses the planform only if the chordwise offset of the wing's centre from the hinge, s_y
  (``wing_com_chord_mm``), is at most half the chord; beyond that the axis runs ahead of the leading edge (or, for
  s_y < -chord/2, behind the trailing edge), a hinge no wing has;
* **the Reynolds number is far from the coefficients' data**: Re (:func:`flycas.scaling.dimensionless_numbers`)
  is below a tenth of, or above ten times, the range the coefficient model states (``reynolds_range``).

The angles are sampled at :data:`N_SAMPLES` instants of one beat from the model's own kinematics family.
"""

from __future__ import annotations

import functools
import warnings

import casadi as ca
import numpy as np

from .errors import PlausibilityWarning
from .kinematics_families import kinematics_from
from .params import SPECS, FlyParams, ParamView
from .scaling import dimensionless_numbers

__all__ = ["PlausibilityWarning", "check_plausibility", "N_SAMPLES", "REYNOLDS_FACTOR", "overlap_limit_deg"]

N_SAMPLES = 720
"""Samples of one wing beat for the angle checks."""

REYNOLDS_FACTOR = 10.0
"""Re more than this factor outside the coefficient model's range counts as 'far from' it."""


@functools.lru_cache(maxsize=16)
def _angles_and_rate(kinematics, n: int):
    """(f, used): f the (phi, theta, psi, dphi/dt) of the family at n times, (t[1, n], p[n_p, n]) -> 4 x (1, n);
    used the indices of the parameters they depend on (structurally)."""
    family = kinematics_from(kinematics)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", len(SPECS) + 2 * sum(family.orders))
    phi, theta, psi = family.angles(t, ParamView(p))
    outs = [phi, theta, psi, ca.jacobian(phi, t)]
    used = np.flatnonzero(np.diff(ca.jacobian(ca.vertcat(*outs), p).sparsity().get_ccs()[0]))
    return ca.Function("angles_rate", [t, p], outs).map(n), tuple(int(i) for i in used)


@functools.lru_cache(maxsize=256)
def _angle_samples(kinematics, n: int, used_values: tuple[float, ...], T: float):
    """(phi, psi, dphi/dt) at n instants of one beat of period T [rad, rad, rad/ms], for the parameter values
    ``used_values`` of the entries the angles depend on -- cached: along a sweep of the hinge position or the body
    the wing motion, and so the samples, stay the same."""
    f, used = _angles_and_rate(kinematics, n)
    p = np.zeros(f.size1_in(1))
    p[list(used)] = used_values
    ts = T * np.arange(n) / n
    phi, _, psi, dphi = (np.asarray(v).ravel() for v in f(ts.reshape(1, -1), np.tile(p.reshape(-1, 1), (1, n))))
    for v in (phi, psi, dphi):
        v.flags.writeable = False
    return phi, psi, dphi


def overlap_limit_deg() -> float:
    """The stroke angle at which the mirror-image wings meet (the span along the body's fore-aft axis)."""
    return 90.0


def check_plausibility(params: FlyParams, options=None, warn: bool = True) -> list[str]:
    """Messages (and :class:`PlausibilityWarning` warnings when ``warn``) for the checks of the module docstring.

    Parameters
    ----------
    params : FlyParams
    options : ModelOptions, optional
        The model structure (its kinematics family and coefficient model); default the paper's.
    warn : issue the warnings (default); the messages are returned either way.
    """
    from .model import ModelOptions

    options = ModelOptions() if options is None else options
    messages = []
    T = params.period
    n = N_SAMPLES
    used = _angles_and_rate(options.kinematics, n)[1]
    pv = params.to_vector()
    phi, psi, dphi = _angle_samples(options.kinematics, n, tuple(float(pv[i]) for i in used), float(T))
    phi_d, psi_d = np.degrees(phi), np.degrees(psi)
    limit = overlap_limit_deg()
    if np.max(phi_d) >= limit or np.min(phi_d) <= -limit:
        messages.append(f"stroke angle reaches {np.max(phi_d):.1f} / {np.min(phi_d):.1f} deg: beyond +-{limit:g} deg "
                        "the mirror-image wings overlap at stroke reversal (clap and fling), which the model of "
                        "independent quasi-steady wings does not describe")
    translating = np.abs(dphi) >= 0.5 * np.max(np.abs(dphi)) if np.max(np.abs(dphi)) > 0 else np.zeros(n, bool)
    aoa = np.where(dphi > 0, psi_d, 180.0 - psi_d)
    if np.any(translating) and np.max(aoa[translating]) > 90.0:
        messages.append(f"geometric angle of attack reaches {np.max(aoa[translating]):.1f} deg in mid-stroke: the "
                        "wing pitches beyond 90 deg and moves trailing edge first, outside the coefficients' data")
    if np.min(psi_d) < 0.0 or np.max(psi_d) > 180.0:
        messages.append(f"wing pitch spans [{np.min(psi_d):.1f}, {np.max(psi_d):.1f}] deg, beyond [0, 180] deg: the "
                        "wing turns past horizontal")
    s_y, half = params.morphology.wing_com_chord, params.morphology.wing_chord / 2
    if abs(s_y) > half * (1 + 1e-12):
        where = "ahead of the leading edge" if s_y > 0 else "behind the trailing edge"
        messages.append(f"the wing's pitch axis (through the hinge along the span) lies {abs(s_y) - half:.3g} mm "
                        f"{where}: wing_com_chord_mm = {s_y:.4g} mm exceeds half the chord, wing_chord_mm / 2 = "
                        f"{half:.4g} mm")
    re = dimensionless_numbers(params)["reynolds"]
    lo, hi = options.coefficients.reynolds_range
    if re < lo / REYNOLDS_FACTOR or re > hi * REYNOLDS_FACTOR:
        messages.append(f"Reynolds number {re:.3g} is far from the {options.coefficients.model} coefficients' range "
                        f"[{lo:g}, {hi:g}] (more than a factor {REYNOLDS_FACTOR:g} outside)")
    if warn:
        for msg in messages:
            warnings.warn(msg, PlausibilityWarning, stacklevel=2)
    return messages

