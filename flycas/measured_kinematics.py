"""Measured wing kinematics: a time series of the three wing angles over one beat -> a Fourier family.

File format (CSV text; ``#`` lines are comments, one ``# key = value`` line may give the frequency)::

    # frequency_hz = 250
    phase, stroke_deg, deviation_deg, wing_pitch_deg
    0.000, 0.0, 0.0, 77.3
    0.015625, ...

``phase`` is the fraction of the beat in [0, 1) (or give ``t_ms``, time in ms, with ``# frequency_hz`` or
``# period_ms``; without either, equispaced samples are taken to cover exactly one period, T = n dt).  Angles are
degrees in the conventions of docs/MODEL.md (stroke forward positive, deviation up, wing pitch 90 = vertical wing).
Samples need not be equispaced; a sample at phase 1 repeating phase 0 is dropped.

The interpolant
---------------
Each angle is fitted by least squares with a trigonometric polynomial of order n (default the largest the samples
determine, n = (N - 1) // 2, which interpolates N equispaced samples exactly):
angle(x) = c_0 + sum_k a_k cos(k x) + b_k sin(k x), x = 2 pi phase.  It is periodic and infinitely smooth, so its
first and second derivatives -- the wing's angular velocity and acceleration -- exist everywhere.  It is returned as
the Fourier kinematics family (:class:`flycas.kinematics_families.FourierKinematics`): mean c_0, amplitude A =
(max - min)/2 of the interpolant (extrema refined by Newton's method), and dimensionless coefficients
(a_k, b_k)/A; an angle whose amplitude is below 1e-12 rad is constant.  The coefficients are parameters, so a
measured wing beat can be trimmed, swept and optimised like the paper's.

Stated error
------------
:attr:`MeasuredKinematics.errors` gives, per angle, the largest residual at the samples and an *estimate* of the
interpolation error between them: the amplitudes of the upper half of the resolved spectrum are fitted by a
geometric decay C r^k and the unresolved tail is summed, 2 sum_{k > n} k^j C r^k, for the angle (j = 0), the rate
(j = 1, times w) and the acceleration (j = 2, times w^2) (``_tail_estimate``).  For the paper's waveforms it
exceeds the true error by factors 1-6 (tested from 12 to 96 samples); for a flat, noise-like spectrum r is clamped
to 0.9, and a lower ``order`` (smoothing) is the remedy.

Caching is by content: fits are memoised on the file's text and the order, never on its name.
"""

from __future__ import annotations

import functools
import hashlib
import io
import math
import pathlib
from dataclasses import dataclass, field

import numpy as np

from .errors import FlycasError
from .kinematics_families import FourierKinematics
from .params import WAVEFORM_ANGLES, FlyParams, Waveforms

__all__ = ["MeasuredKinematics", "load_measured_kinematics", "parse_measured_kinematics", "write_kinematics_file",
           "ANGLE_COLUMNS", "CONSTANT_AMPLITUDE"]

ANGLE_COLUMNS = ("stroke_deg", "deviation_deg", "wing_pitch_deg")
"""The angle columns of a kinematics file, in the order of :data:`flycas.params.WAVEFORM_ANGLES`."""

CONSTANT_AMPLITUDE = 1e-12
"""An angle whose interpolant's half range is below this [rad] is taken as constant (amplitude 0)."""

_PARAM_OF = {"stroke": ("stroke_mean_deg", "stroke_amplitude_deg"),
             "deviation": ("deviation_mean_deg", "deviation_amplitude_deg"),
             "wing_pitch": ("wing_pitch_mean_deg", "wing_pitch_amplitude_deg")}


@dataclass(frozen=True)
class MeasuredKinematics:
    """A measured wing beat as a Fourier family (module docstring).

    Attributes
    ----------
    source : str
        Where it was read from (for messages only; never a cache key).
    sha256 : str
        Digest of the file's text.
    frequency_hz : float or None
        Wing-beat frequency given by the file (None if it gave phases only).
    orders : (int, int, int)
        Orders of the fitted series (stroke, deviation, wing pitch).
    means_deg, amplitudes_deg : (3,) tuples
        Mean c_0 and half range A of each fitted angle [deg].
    waveforms : Waveforms
        The dimensionless coefficients (a_k, b_k) / A.
    errors : dict
        Per angle (tuples in the order stroke, deviation, wing pitch): ``residual_deg`` (max at the samples),
        ``interpolation_deg``, ``rate_deg_ms`` and ``acceleration_deg_ms2`` (estimated sup-norm errors between
        samples, the last two need the frequency: with phases only they are per unit w, i.e. w = 1 rad/ms),
        ``relative_rate`` (rate error over the largest rate).
    n_samples : int
    """

    source: str
    sha256: str
    frequency_hz: float | None
    orders: tuple[int, int, int]
    means_deg: tuple[float, float, float]
    amplitudes_deg: tuple[float, float, float]
    waveforms: Waveforms
    errors: dict = field(compare=False)
    n_samples: int = 0

    @property
    def family(self) -> FourierKinematics:
        """The kinematics family of the model (structure: the orders)."""
        return FourierKinematics(orders=self.orders)

    def params(self, base: FlyParams | None = None) -> FlyParams:
        """``base`` (default the model fly) with the measured means, amplitudes, coefficients and frequency."""
        base = FlyParams() if base is None else base
        values = {}
        for angle, mean, amp in zip(WAVEFORM_ANGLES, self.means_deg, self.amplitudes_deg):
            m_name, a_name = _PARAM_OF[angle]
            values[m_name], values[a_name] = mean, amp
        if self.frequency_hz is not None:
            values["frequency_hz"] = self.frequency_hz
        try:
            p = base.with_values(_where=f"{self.source}: ", **values)
        except ValueError as err:
            raise FlycasError(f"{err} (a measured angle outside the model's parameter range)") from None
        return p.with_waveforms(stroke=self.waveforms.stroke, deviation=self.waveforms.deviation,
                                wing_pitch=self.waveforms.wing_pitch)


def load_measured_kinematics(path, order: int | None = None) -> MeasuredKinematics:
    """Read and fit a kinematics file (module docstring); ``order`` caps the series' order (smoothing)."""
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise FlycasError(f"{path}: cannot read the kinematics file ({err})") from None
    return parse_measured_kinematics(text, source=str(path), order=order)


def parse_measured_kinematics(text: str, source: str = "<kinematics>", order: int | None = None) -> MeasuredKinematics:
    """Fit the kinematics given as the text of a file (module docstring)."""
    if order is not None and (not isinstance(order, int) or isinstance(order, bool) or order < 0):
        raise FlycasError(f"{source}: order = {order!r}: expected an integer >= 0")
    fit = _fit(text, order)
    _radians_hint(source, dict(fit)["means_deg"], dict(fit)["amplitudes_deg"])
    try:
        fit = dict(fit)
        return MeasuredKinematics(source=source, **fit)
    except ValueError as err:
        raise FlycasError(f"{source}: {err}") from None


def _radians_hint(source: str, means_deg, amplitudes_deg) -> None:
    """Warn when every angle of a file stays within +-pi while the wings move: the file is almost surely in
    radians (a wing pitch near 90 deg, a stroke of tens of degrees, never fit within +-3.2 deg)."""
    extent = max(abs(m) + a for m, a in zip(means_deg, amplitudes_deg))
    if amplitudes_deg[0] > 0.05 and extent <= math.pi + 1e-9:
        import warnings

        warnings.warn(f"{source}: every angle lies within +-{extent:.3g} deg -- the file looks like radians; the "
                      "angle columns are degrees (stroke_deg, deviation_deg, wing_pitch_deg): multiply by 180/pi",
                      UserWarning, stacklevel=3)


@functools.lru_cache(maxsize=32)
def _fit(text: str, order: int | None):
    """The fit of a file's text (memoised on the content and the order); raises FlycasError."""
    sha = hashlib.sha256(text.encode()).hexdigest()
    phase, angles, freq = _read_table(text)
    x = 2 * math.pi * phase
    N = len(phase)
    n_max = (N - 1) // 2
    n = n_max if order is None else int(order)
    if n > n_max:
        raise FlycasError(f"order {n} needs at least {2 * n + 1} samples, the file has {N}")
    w = 2 * math.pi * (freq * 1e-3 if freq is not None else 1.0 / (2 * math.pi))  # rad/ms (1 if no frequency)
    kk = np.arange(1, n + 1)
    A = np.hstack([np.ones((N, 1)), np.cos(np.outer(x, kk)), np.sin(np.outer(x, kk))])
    coef, *_ = np.linalg.lstsq(A, angles.T, rcond=None)  # (1 + 2n, 3), degrees
    resid = np.max(np.abs(A @ coef - angles.T), axis=0)
    orders, means, amps, series = [], [], [], {}
    err = {k: [] for k in ("residual_deg", "interpolation_deg", "rate_deg_ms", "acceleration_deg_ms2",
                           "relative_rate")}
    for j, angle in enumerate(WAVEFORM_ANGLES):
        c0, a, b = coef[0, j], coef[1:n + 1, j], coef[n + 1:, j]
        lo, hi = _extrema(a, b)
        amp = 0.5 * (hi - lo)
        amp_rad = math.radians(amp)
        tail = [t * w ** p for p, t in enumerate(_tail_estimate(np.hypot(a, b), N, float(np.max(np.abs(angles[j])))))]
        peak_rate = float(np.max(np.abs(_series(kk * b, -kk * a, np.linspace(0, 2 * math.pi, 4096,
                                                                            endpoint=False))))) * w if n else 0.0
        err["residual_deg"].append(float(resid[j]))
        err["interpolation_deg"].append(tail[0])
        err["rate_deg_ms"].append(tail[1])
        err["acceleration_deg_ms2"].append(tail[2])
        err["relative_rate"].append(tail[1] / peak_rate if peak_rate > 0 else 0.0)
        means.append(float(c0))
        if amp_rad < CONSTANT_AMPLITUDE:
            orders.append(0)
            amps.append(0.0)
            series[angle] = ()
        else:
            orders.append(n)
            amps.append(float(amp))
            series[angle] = tuple(float(v) for pair in zip(a / amp, b / amp) for v in pair)
    return (("sha256", sha), ("frequency_hz", freq), ("orders", tuple(orders)), ("means_deg", tuple(means)),
            ("amplitudes_deg", tuple(amps)), ("waveforms", Waveforms(**series)),
            ("errors", {k: tuple(v) for k, v in err.items()}), ("n_samples", N))


TAIL_RATIO_MAX = 0.9
"""Largest per-harmonic decay ratio the tail estimate assumes (a flat, noise-like spectrum is clamped to it)."""


def _tail_estimate(mag: np.ndarray, n_samples: int, scale: float) -> tuple[float, float, float]:
    """Estimated sup-norm interpolation error of a fitted series and of its first two x-derivatives.

    The amplitudes |c_k| of the upper half of the resolved spectrum (k > n/2, non-negligible ones) are fitted by
    |c_k| ~ C r^k; the unresolved tail is then bounded by 2 sum_{m >= 1} (n + m)^j C r^(n+m) (the factor 2 for
    aliasing), with r clamped to :data:`TAIL_RATIO_MAX`, and floored at the round-off of the fit,
    10 eps N max|angle|."""
    n = len(mag)
    floor = float(10 * np.finfo(float).eps * n_samples * max(scale, 1e-300))
    if n == 0:
        return floor, floor, floor
    k = np.arange(1, n + 1)
    sel = (k > n / 2) & (mag > 1e-13 * max(float(mag.max()), 1e-300))
    if sel.sum() >= 2:
        slope, icpt = np.polyfit(k[sel], np.log(mag[sel]), 1)
        r = min(math.exp(slope), TAIL_RATIO_MAX)
        c_n = max(math.exp(icpt + slope * n), float(mag[-1]))
    else:
        r, c_n = TAIL_RATIO_MAX, float(mag[-1])
    m = np.arange(1, 400)
    geo = c_n * r ** m
    return tuple(float(max(2 * float(np.sum((n + m) ** p * geo)), floor)) for p in range(3))


def _series(a, b, x):
    k = np.arange(1, len(a) + 1)
    return np.cos(np.outer(x, k)) @ a + np.sin(np.outer(x, k)) @ b


def _extrema(a, b) -> tuple[float, float]:
    """(min, max) of sum a_k cos kx + b_k sin kx: a fine grid, then Newton on the derivative."""
    n = len(a)
    if n == 0:
        return 0.0, 0.0
    k = np.arange(1, n + 1)
    x = np.linspace(0, 2 * math.pi, max(64 * n, 256), endpoint=False)
    f = _series(a, b, x)
    out = []
    for i0 in (int(np.argmin(f)), int(np.argmax(f))):
        xi = x[i0]
        for _ in range(8):  # Newton on f'(x) = 0
            d1 = float(np.sum(-k * a * np.sin(k * xi) + k * b * np.cos(k * xi)))
            d2 = float(np.sum(-k * k * a * np.cos(k * xi) - k * k * b * np.sin(k * xi)))
            if d2 == 0:
                break
            step = d1 / d2
            if abs(step) > math.pi / (4 * n):  # stay in the grid cell's neighbourhood
                break
            xi -= step
        out.append(float(_series(a, b, np.array([xi]))[0]))
    return min(out[0], float(np.min(f))), max(out[1], float(np.max(f)))


def _read_table(text: str):
    """(phase (N,), angles (3, N) in degrees, frequency_hz or None) from a kinematics file's text."""
    meta = {}
    rows = []
    header = None
    for lineno, raw in enumerate(io.StringIO(text), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            if "=" in body:
                key, _, val = body.partition("=")
                meta[key.strip()] = (val.strip(), lineno)
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header = cells
            continue
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise FlycasError(f"line {lineno}: {line!r} is not a row of numbers") from None
        if len(rows[-1]) != len(header):
            raise FlycasError(f"line {lineno}: {len(rows[-1])} values for {len(header)} columns {header}")
    if header is None or not rows:
        raise FlycasError("no data: expected a header line (phase or t_ms, stroke_deg, deviation_deg, "
                          "wing_pitch_deg) and rows of numbers")
    time_cols = [c for c in header if c in ("phase", "t_ms")]
    missing = [c for c in ANGLE_COLUMNS if c not in header]
    unknown = [c for c in header if c not in ANGLE_COLUMNS + ("phase", "t_ms")]
    if len(time_cols) != 1 or missing or unknown:
        raise FlycasError(f"columns {header}: expected one of 'phase' or 't_ms' and {', '.join(ANGLE_COLUMNS)}"
                          + (f"; unknown {unknown[0]!r}" if unknown else ""))
    data = np.array(rows, dtype=float)
    if not np.all(np.isfinite(data)):
        raise FlycasError("the table contains a non-finite value")
    freq = None
    for key in meta:
        if key not in ("frequency_hz", "period_ms"):
            raise FlycasError(f"line {meta[key][1]}: unknown setting {key!r} (frequency_hz, period_ms)")
    if "frequency_hz" in meta and "period_ms" in meta:
        raise FlycasError("give frequency_hz or period_ms, not both")
    for key, conv in (("frequency_hz", lambda v: v), ("period_ms", lambda v: 1e3 / v)):
        if key in meta:
            try:
                v = float(meta[key][0])
            except ValueError:
                raise FlycasError(f"line {meta[key][1]}: {key} = {meta[key][0]!r} is not a number") from None
            if not (math.isfinite(v) and v > 0):
                raise FlycasError(f"line {meta[key][1]}: {key} = {v!r}: expected a positive number")
            freq = conv(v)
    tcol = data[:, header.index(time_cols[0])]
    if time_cols[0] == "phase":
        phase = tcol
    else:
        dt = np.diff(tcol)
        if np.any(dt <= 0):
            raise FlycasError("t_ms must increase strictly")
        if freq is None:
            if not np.allclose(dt, dt[0], rtol=1e-9, atol=0):
                raise FlycasError("t_ms samples are not equispaced: give the period (# period_ms = ...) or the "
                                  "frequency (# frequency_hz = ...)")
            freq = 1e3 / (len(tcol) * dt[0])
        phase = (tcol - tcol[0]) * freq * 1e-3
    if np.any(np.diff(phase) <= 0):
        raise FlycasError("phases must increase strictly")
    if phase[-1] - phase[0] >= 1.0:
        if abs(phase[-1] - phase[0] - 1.0) <= 1e-9 and len(phase) > 1:  # endpoint repeats the start
            data, phase = data[:-1], phase[:-1]
        else:
            raise FlycasError(f"the samples span {phase[-1] - phase[0]:.6g} wing beats; expected one beat "
                              "(phases in [0, 1))")
    angles = np.vstack([data[:, header.index(c)] for c in ANGLE_COLUMNS])
    if len(phase) < 3:
        raise FlycasError(f"{len(phase)} samples: expected at least 3")
    return phase, angles, freq


def write_kinematics_file(path, params: FlyParams, kinematics=None, n_samples: int = 64) -> pathlib.Path:
    """Write the wing angles of ``params`` under a kinematics family at ``n_samples`` equispaced phases.

    The angles are evaluated in NumPy from the family's definition (eqs 2.17-2.19, or the Fourier series), not
    by the CasADi graph; with ``n_samples >= 2 n + 1`` a Fourier family of order n is reproduced exactly by
    :func:`load_measured_kinematics` (to round-off).
    """
    from .kinematics_families import kinematics_from, paper_waveform_samples

    family = kinematics_from(kinematics)
    if not isinstance(n_samples, int) or n_samples < 3:
        raise FlycasError(f"n_samples = {n_samples!r}: expected an integer >= 3")
    phase = np.arange(n_samples) / n_samples
    x = 2 * math.pi * phase
    k = params.kinematics
    means = np.array([k.stroke_mean, k.deviation_mean, k.wing_pitch_mean])
    amps = np.array([k.stroke_amplitude, k.deviation_amplitude, k.wing_pitch_amplitude])
    if family.family == "paper":
        shapes = paper_waveform_samples(params, x)
    else:
        shapes = np.vstack([_series(np.asarray(getattr(params.waveform, a)[0::2]),
                                    np.asarray(getattr(params.waveform, a)[1::2]), x)
                            for a in WAVEFORM_ANGLES])
    angles = np.degrees(means[:, None] + amps[:, None] * shapes)
    lines = ["# wing kinematics written by flycas (one beat, equispaced phases; angles in degrees)",
             f"# frequency_hz = {repr(params.get('frequency_hz'))}",
             "phase," + ",".join(ANGLE_COLUMNS)]
    lines += [",".join(repr(float(v)) for v in (ph, *angles[:, i])) for i, ph in enumerate(phase)]
    path = pathlib.Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path
