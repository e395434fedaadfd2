"""Families of prescribed wing kinematics: the paper's waveforms (eqs 2.17-2.19) and truncated Fourier series.

A family maps (t, p) to the three wing angles (stroke phi, deviation theta, wing pitch psi) as CasADi expressions;
:func:`flycas.kinematics.wing_motion` differentiates them exactly (AD in t), so every family is exactly
differentiable in the graph.  A family is a *structural* model option (:class:`flycas.model.ModelOptions`
``kinematics``); its numbers are parameters (:mod:`flycas.params`), so they can be trimmed, swept and optimised.

Families
--------
:class:`PaperKinematics` (the default)
    Eqs 2.17-2.19 with the docs/MODEL.md sign of delta_psi (:func:`flycas.kinematics.wing_angles`).
:class:`FourierKinematics` (orders n_phi, n_theta, n_psi)
    Each angle is its mean plus its amplitude times a truncated Fourier series of the wing-beat phase::

        phi(t)   = phi_0   + phi_m   sum_{k=1}^{n_phi}   [stroke_cos_k cos(k w t) + stroke_sin_k sin(k w t)]
        theta(t) = theta_0 + theta_m sum_{k=1}^{n_theta} [deviation_cos_k cos(k w t) + ...]
        psi(t)   = psi_0   + psi_m   sum_{k=1}^{n_psi}   [wing_pitch_cos_k cos(k w t) + ...]

    with w = 2 pi f and the means/amplitudes of the paper's parameters (``stroke_mean_deg``,
    ``stroke_amplitude_deg``, ...), so trimming the stroke amplitude means the same for every family.  The
    dimensionless coefficients are the waveform parameters of :class:`flycas.params.Waveforms`; the paper's shape
    parameters (K, C, N, delta_theta, delta_psi) are not used.  Measured kinematics
    (:mod:`flycas.measured_kinematics`) are a Fourier family whose coefficients come from a file.

:func:`paper_waveforms` gives the Fourier coefficients of the paper's normalised waveforms (by FFT, independent of
the CasADi code), and :func:`fourier_fit_error` the sup-norm error of truncating them -- the accuracy to which a
Fourier family reproduces the paper family.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca
import numpy as np

from .errors import FlycasError
from .kinematics import wing_angles
from .params import WAVEFORM_ANGLES, FlyParams, ParamView, Waveforms, coefficient_names

__all__ = ["PaperKinematics", "FourierKinematics", "FAMILIES", "kinematics_from", "fourier_series",
           "paper_waveforms", "paper_waveform_samples", "fourier_fit_error", "check_compatible"]


@dataclass(frozen=True)
class PaperKinematics:
    """The paper's wing kinematics, eqs 2.17-2.19 (docs/MODEL.md sign of delta_psi).  No waveform coefficients."""

    family: str = field(default="paper", init=False)

    @property
    def orders(self) -> tuple[int, int, int]:
        return (0, 0, 0)

    def angles(self, t, P: ParamView):
        """(phi, theta, psi) [rad] at time t [ms]: :func:`flycas.kinematics.wing_angles`."""
        return wing_angles(t, P)

    def coefficient_names(self) -> tuple[str, ...]:
        return ()


@dataclass(frozen=True)
class FourierKinematics:
    """Truncated Fourier series of any order per angle (module docstring).

    Parameters
    ----------
    orders : (int, int, int)
        Harmonic orders (n_phi, n_theta, n_psi) >= 0; an angle of order 0 is constant at its mean.
    """

    orders: tuple[int, int, int] = (1, 0, 1)
    family: str = field(default="fourier", init=False)

    def __post_init__(self) -> None:
        orders = tuple(self.orders) if not isinstance(self.orders, (str, bytes)) else ()
        if len(orders) != 3 or not all(isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 0 <= n <= 1000
                                       for n in orders):
            raise FlycasError(f"Fourier kinematics orders = {self.orders!r}: expected three integers in [0, 1000] "
                              "(stroke, deviation, wing pitch)")
        object.__setattr__(self, "orders", tuple(int(n) for n in orders))

    def coefficient_names(self) -> tuple[str, ...]:
        """Names of the waveform coefficients this family reads, in parameter-vector order."""
        return sum((coefficient_names(a, n) for a, n in zip(WAVEFORM_ANGLES, self.orders)), ())

    def angles(self, t, P: ParamView):
        """(phi, theta, psi) [rad] at time t [ms] (module docstring)."""
        wt = P.omega * t
        offset = 0
        out = []
        means = (P.stroke_mean, P.deviation_mean, P.wing_pitch_mean)
        amps = (P.stroke_amplitude, P.deviation_amplitude, P.wing_pitch_amplitude)
        for n, mean, amp in zip(self.orders, means, amps):
            coefs = P.waveform_coefficients(offset, 2 * n)
            offset += 2 * n
            out.append(mean + amp * fourier_series(wt, coefs) if n else mean + 0 * wt)
        return tuple(out)


FAMILIES = {"paper": PaperKinematics, "fourier": FourierKinematics}
"""The kinematics families by name."""


def kinematics_from(spec: Any):
    """A kinematics family from a family object, a name ('paper'), or a dict (as written by ``asdict``)."""
    if isinstance(spec, (PaperKinematics, FourierKinematics)):
        return spec
    if all(hasattr(spec, a) for a in ("angles", "orders", "coefficient_names", "family")):
        return spec  # any other family object (e.g. flycas.control's actuated kinematics)
    if spec is None or spec == "paper":
        return PaperKinematics()
    if isinstance(spec, Mapping):
        d = dict(spec)
        name = d.pop("family", "paper")
        if name not in FAMILIES:
            raise FlycasError(f"kinematics family {name!r}: expected one of {', '.join(FAMILIES)}")
        if name == "fourier":
            return FourierKinematics(orders=tuple(d.pop("orders", (1, 0, 1))))
        if d:
            raise FlycasError(f"kinematics family 'paper' takes no options, got {sorted(d)}")
        return PaperKinematics()
    raise FlycasError(f"kinematics = {spec!r}: expected 'paper', a family object or a dict")


def fourier_series(x, coefs):
    """sum_{k=1}^{n} (coefs[2k-2] cos(k x) + coefs[2k-1] sin(k x)) for a symbolic or numeric x.

    cos(kx), sin(kx) by the angle-addition recurrence from cos x, sin x (rounding error grows like k eps).
    """
    n = len(coefs) // 2
    c1, s1 = ca.cos(x), ca.sin(x)
    ck, sk = c1, s1
    total = 0
    for k in range(n):
        if k:
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
        total = total + coefs[2 * k] * ck + coefs[2 * k + 1] * sk
    return total


# --- the paper's waveforms as Fourier series (NumPy; independent of the CasADi graph) ---------------------------
def paper_waveform_samples(params: FlyParams, phase: np.ndarray) -> np.ndarray:
    """The paper's *normalised* waveforms at wing-beat phases x = w t [rad], shape (3, len(x)).

    Rows: asin(K sin x)/asin K, cos(N x + delta_theta), tanh(C sin(x - delta_psi))/tanh C (eqs 2.17-2.19 without
    means and amplitudes), so that angle = mean + amplitude * row.
    """
    k = params.kinematics
    x = np.asarray(phase, dtype=float)
    K, C = k.stroke_shape_K, k.wing_pitch_shape_C
    return np.vstack([np.arcsin(K * np.sin(x)) / np.arcsin(K),
                      np.cos(k.deviation_harmonic_N * x + k.deviation_phase),
                      np.tanh(C * np.sin(x - k.wing_pitch_phase)) / np.tanh(C)])


def paper_waveforms(params: FlyParams, orders, n_fft: int = 8192) -> Waveforms:
    """Fourier coefficients (truncated at ``orders``) of the paper's normalised waveforms at ``params``.

    The coefficients are those of the true Fourier series, by FFT of ``n_fft`` equispaced samples (their aliasing
    error is of the size of the harmonics beyond n_fft/2, negligible: for the model fly the k-th harmonic decays
    like exp(-0.6 k)).  The deviation series is that of cos(N x + delta_theta) (N, delta_theta of ``params``); it
    only matters with a non-zero deviation amplitude.
    """
    orders = FourierKinematics(orders=tuple(orders)).orders
    x = 2 * math.pi * np.arange(n_fft) / n_fft
    F = np.fft.rfft(paper_waveform_samples(params, x), axis=1) / n_fft
    series = {}
    for row, (angle, n) in enumerate(zip(WAVEFORM_ANGLES, orders)):
        if n > n_fft // 2 - 1:
            raise FlycasError(f"order {n} of the {angle} series needs n_fft >= {2 * n + 2}")
        c = []
        for k in range(1, n + 1):
            c += [2 * F[row, k].real, -2 * F[row, k].imag]
        series[angle] = tuple(float(v) for v in c)
    return Waveforms(**series)


def fourier_fit_error(params: FlyParams, waveforms: Waveforms, n_grid: int = 8192) -> dict[str, np.ndarray]:
    """Sup-norm error of a Fourier family against the paper's waveforms, per angle (phi, theta, psi).

    Returns ``{"angle": (3,) rad, "rate": (3,) rad/ms, "acceleration": (3,) rad/ms^2, "relative_rate": (3,)}``:
    max over one beat of |family - paper| for the angle and its first two time derivatives (amplitude included),
    on an ``n_grid`` grid; ``relative_rate`` divides the rate error by the paper's largest rate (0 where that is
    0).  This is the accuracy to which the Fourier family reproduces the paper's wing motion.
    """
    k = params.kinematics
    w = k.omega
    x = 2 * math.pi * np.arange(n_grid) / n_grid
    exact = paper_waveform_samples(params, x)
    amps = np.array([k.stroke_amplitude, k.deviation_amplitude, k.wing_pitch_amplitude])
    # derivatives of the exact waveforms spectrally (they are smooth and periodic), of the series analytically
    F = np.fft.rfft(exact, axis=1)
    kk = np.arange(F.shape[1])
    d1 = np.fft.irfft(F * (1j * kk), n=n_grid, axis=1)
    d2 = np.fft.irfft(F * (-(kk ** 2)), n=n_grid, axis=1)
    out = {"angle": np.zeros(3), "rate": np.zeros(3), "acceleration": np.zeros(3), "relative_rate": np.zeros(3)}
    for row, angle in enumerate(WAVEFORM_ANGLES):
        c = np.asarray(getattr(waveforms, angle)).reshape(-1, 2)
        hk = np.arange(1, len(c) + 1)[:, None]
        cs, sn = np.cos(hk * x), np.sin(hk * x)
        s0 = c[:, 0] @ cs + c[:, 1] @ sn if len(c) else 0 * x
        s1 = (hk[:, 0] * c[:, 1]) @ cs - (hk[:, 0] * c[:, 0]) @ sn if len(c) else 0 * x
        s2 = -(hk[:, 0] ** 2 * c[:, 0]) @ cs - (hk[:, 0] ** 2 * c[:, 1]) @ sn if len(c) else 0 * x
        out["angle"][row] = amps[row] * np.max(np.abs(s0 - exact[row]))
        out["rate"][row] = amps[row] * w * np.max(np.abs(s1 - d1[row]))
        out["acceleration"][row] = amps[row] * w * w * np.max(np.abs(s2 - d2[row]))
        peak = amps[row] * w * np.max(np.abs(d1[row]))
        out["relative_rate"][row] = out["rate"][row] / peak if peak > 0 else 0.0
    return out


def check_compatible(kinematics, params: FlyParams, where: str = "") -> None:
    """Raise FlycasError unless ``params`` carries exactly the waveform coefficients the family reads."""
    fam = kinematics_from(kinematics)
    if tuple(params.waveform.orders) != tuple(fam.orders):
        raise FlycasError(
            f"{where}the {fam.family} kinematics family reads waveform series of orders {fam.orders} (stroke, "
            f"deviation, wing pitch), the parameters carry {params.waveform.orders}; build the parameters with "
            "FlyParams.with_waveforms (e.g. flycas.kinematics_families.paper_waveforms) or choose matching orders")
