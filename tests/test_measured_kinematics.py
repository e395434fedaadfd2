"""Measured wing kinematics (flycas.measured_kinematics): file round trip, the stated interpolation error, the
paper's hover from a file sampled from the paper's waveform, validation, and caching by content."""

import math
import os
import pathlib

import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.kinematics_families import FourierKinematics, paper_waveform_samples, paper_waveforms
from flycas.measured_kinematics import (load_measured_kinematics, parse_measured_kinematics,
                                        write_kinematics_file)
from flycas.model import ModelOptions
from flycas.orbit import Condition, MultipleShooting, PeriodicProblem, solve_orbit
from flycas.params import FlyParams

HOVER = dict(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))


def test_file_round_trip_reproduces_the_coefficients(tmp_path):
    rng = np.random.default_rng(2)
    series = {"stroke": tuple(rng.uniform(-0.3, 0.3, 10)), "deviation": tuple(rng.uniform(-0.3, 0.3, 4)),
              "wing_pitch": tuple(rng.uniform(-0.3, 0.3, 14))}
    p = FlyParams().with_values(stroke_amplitude_deg=65, stroke_mean_deg=4, deviation_amplitude_deg=7,
                                deviation_mean_deg=-2, wing_pitch_amplitude_deg=45, frequency_hz=190)
    p = p.with_waveforms(**series)
    fam = FourierKinematics((5, 2, 7))
    for n_samples in (15, 40):  # the minimum 2n + 1 for the highest order, and oversampled
        path = write_kinematics_file(tmp_path / f"k{n_samples}.csv", p, fam, n_samples)
        mk = load_measured_kinematics(path, order=7)
        assert mk.frequency_hz == pytest.approx(190.0, rel=1e-15)
        q = mk.params()
        # the file holds the angles; written back as mean + amplitude x series they are the same functions
        x = np.linspace(0, 2 * math.pi, 200)
        for angle, mean_name, amp_name in (("stroke", "stroke_mean_deg", "stroke_amplitude_deg"),
                                           ("deviation", "deviation_mean_deg", "deviation_amplitude_deg"),
                                           ("wing_pitch", "wing_pitch_mean_deg", "wing_pitch_amplitude_deg")):
            def curve(params):
                c = np.zeros(14)
                c[: len(getattr(params.waveform, angle))] = getattr(params.waveform, angle)
                k = np.arange(1, 8)
                return params.get(mean_name) + params.get(amp_name) * (np.cos(np.outer(x, k)) @ c[0::2]
                                                                       + np.sin(np.outer(x, k)) @ c[1::2])
            assert np.max(np.abs(curve(q) - curve(p))) <= 1e-11
        # and the coefficients themselves, rescaled by the amplitudes
        for angle, amp_name in (("stroke", "stroke_amplitude_deg"), ("wing_pitch", "wing_pitch_amplitude_deg")):
            got = np.array(getattr(q.waveform, angle)) * q.get(amp_name)
            want = np.zeros_like(got)
            want[: len(series[angle])] = np.array(series[angle]) * p.get(amp_name)
            assert np.max(np.abs(got - want)) <= 1e-11


@pytest.mark.parametrize("n_samples", [12, 16, 24, 32, 64])
def test_stated_interpolation_error_bounds_the_true_error(tmp_path, n_samples):
    p = FlyParams()
    mk = load_measured_kinematics(write_kinematics_file(tmp_path / "paper.csv", p, None, n_samples))
    q = mk.params()
    x = 2 * math.pi * np.arange(4096) / 4096
    exact = paper_waveform_samples(p, x)
    k = np.arange(1, max(mk.orders) + 1)
    for j, (angle, mean, amp) in enumerate((("stroke", p.kinematics.stroke_mean, p.kinematics.stroke_amplitude),
                                            ("wing_pitch", p.kinematics.wing_pitch_mean,
                                             p.kinematics.wing_pitch_amplitude))):
        c = np.array(getattr(q.waveform, angle))
        kk = k[: len(c) // 2]
        fit = math.radians(mk.means_deg[2 * j]) + math.radians(mk.amplitudes_deg[2 * j]) * (
            np.cos(np.outer(x, kk)) @ c[0::2] + np.sin(np.outer(x, kk)) @ c[1::2])
        true = np.degrees(np.max(np.abs(fit - (mean + amp * exact[2 * j]))))
        stated = mk.errors["interpolation_deg"][2 * j]
        assert true <= stated, (angle, true, stated)
        assert stated <= 1e3 * max(true, 1e-12)  # an estimate, not a vacuous bound


def test_measured_paper_waveform_gives_the_papers_hover(tmp_path):
    opts = ModelOptions(n_span=12)
    mesh = MultipleShooting(16, 8)
    paper = solve_orbit(PeriodicProblem(model=opts, **HOVER), mesh, backend="vm")
    mk = load_measured_kinematics(write_kinematics_file(tmp_path / "paper.csv", FlyParams(), None, 48))
    eps = max(mk.errors["relative_rate"])  # the interpolant's stated accuracy (relative rate error)
    assert eps < 1e-4
    o = solve_orbit(PeriodicProblem(params=mk.params(), model=ModelOptions(n_span=12, kinematics=mk.family), **HOVER),
                    mesh, backend="vm")
    assert o.success, o.message
    amp0 = paper.params.get("stroke_amplitude_deg")
    assert abs(o.params.get("stroke_amplitude_deg") - amp0) <= eps * amp0


def test_bad_files_name_the_problem(tmp_path):
    good = "phase,stroke_deg,deviation_deg,wing_pitch_deg\n" + "".join(
        f"{k / 8},{70 * math.sin(2 * math.pi * k / 8)},0,{90 + 50 * math.cos(2 * math.pi * k / 8)}\n" for k in range(8))
    assert parse_measured_kinematics(good).orders == (3, 0, 3)
    cases = [
        (good.replace("stroke_deg", "stroke"), "columns"),
        (good.replace("0.125,", "0.9,", 1), "increase"),
        ("phase,stroke_deg,deviation_deg,wing_pitch_deg\n0,1,0,90\n0.5,2,0,90\n", "at least 3"),
        ("# speed = 3\n" + good, "unknown setting"),
        (good + "x,1,2,3\n", "not a row of numbers"),
        ("t_ms,stroke_deg,deviation_deg,wing_pitch_deg\n0,1,0,90\n1,2,0,91\n3,2,0,91\n", "not equispaced"),
    ]
    for text, word in cases:
        with pytest.raises(FlycasError, match=word):
            parse_measured_kinematics(text)
    with pytest.raises(FlycasError, match="needs at least"):
        parse_measured_kinematics(good, order=4)
    with pytest.raises(FlycasError, match="cannot read"):
        load_measured_kinematics(tmp_path / "missing.csv")


def test_fits_are_cached_by_content_not_by_name(tmp_path):
    p = FlyParams()
    a = write_kinematics_file(tmp_path / "a.csv", p, None, 20)
    b = tmp_path / "b.csv"
    b.write_text(a.read_text())
    ka, kb = load_measured_kinematics(a), load_measured_kinematics(b)
    assert ka.sha256 == kb.sha256 and ka.waveforms == kb.waveforms and ka.source != kb.source
    write_kinematics_file(a, p.with_values(stroke_amplitude_deg=60), None, 20)  # same name, new content
    kc = load_measured_kinematics(a)
    assert kc.sha256 != ka.sha256 and kc.amplitudes_deg[0] == pytest.approx(60.0, rel=1e-12)
    # a Fourier family is reproduced by a file of t_ms samples as well
    w = paper_waveforms(p, (3, 0, 3))
    q = p.with_waveforms(stroke=w.stroke, wing_pitch=w.wing_pitch)
    text = write_kinematics_file(tmp_path / "f.csv", q, FourierKinematics((3, 0, 3)), 7).read_text()
    rows = [r.split(",") for r in text.splitlines()[3:]]
    t_text = "t_ms,stroke_deg,deviation_deg,wing_pitch_deg\n" + "".join(
        f"{float(r[0]) * 4.0!r},{r[1]},{r[2]},{r[3]}\n" for r in rows)
    kt = parse_measured_kinematics(t_text)
    assert kt.frequency_hz == pytest.approx(250.0, rel=1e-12)
    assert np.allclose(np.array(kt.waveforms.stroke) * kt.amplitudes_deg[0],
                       np.array(w.stroke) * 70.0, atol=1e-11)


def test_period_ms_header_sets_the_frequency_and_the_phases_of_unevenly_timed_samples():
    """``# period_ms = T`` with samples at uneven times t_ms: the frequency is 1000 / T Hz and each sample sits at
    the phase t / T.  The angles are written from known trigonometric polynomials of x = 2 pi t / T (order <= 3,
    fitted exactly by order 3 from 15 samples): the fitted means and amplitudes are the polynomials' own, and the
    same samples given by their phases (or with ``# frequency_hz = 1000 / T``) give the same fit."""
    T = 4.2  # ms
    rng = np.random.default_rng(32)
    x = 2 * math.pi * (np.arange(15) + rng.uniform(-0.3, 0.3, 15)) / 15
    x[0] = 0.0
    stroke, deviation, pitch = 10 + 60 * np.cos(x), 5 * np.sin(2 * x), 90 + 45 * np.sin(x - 0.3)

    def table(times):
        return "".join(",".join(repr(float(v)) for v in row) + "\n" for row in zip(times, stroke, deviation, pitch))

    rows = table(T * x / (2 * math.pi))
    mk = parse_measured_kinematics(f"# period_ms = {T}\nt_ms,stroke_deg,deviation_deg,wing_pitch_deg\n" + rows,
                                   order=3)
    assert mk.frequency_hz == pytest.approx(1e3 / T, rel=1e-15)
    assert mk.means_deg == pytest.approx((10.0, 0.0, 90.0), abs=1e-10)
    assert mk.amplitudes_deg == pytest.approx((60.0, 5.0, 45.0), rel=1e-10)
    by_phase = parse_measured_kinematics("phase,stroke_deg,deviation_deg,wing_pitch_deg\n" + table(x / (2 * math.pi)),
                                         order=3)
    by_freq = parse_measured_kinematics(f"# frequency_hz = {1e3 / T!r}\nt_ms,stroke_deg,deviation_deg,"
                                        "wing_pitch_deg\n" + rows, order=3)
    assert by_freq.frequency_hz == pytest.approx(mk.frequency_hz, rel=1e-15)
    for other in (by_phase, by_freq):
        for angle in ("stroke", "deviation", "wing_pitch"):
            assert np.allclose(getattr(mk.waveforms, angle), getattr(other.waveforms, angle), rtol=0, atol=1e-10)


def _angles_file(stroke, deviation, pitch, n=16, header=""):
    """A phase table of n equispaced samples of the three angle functions of x = 2 pi phase [deg]."""
    x = 2 * math.pi * np.arange(n) / n
    rows = "".join(f"{k / n!r},{float(stroke(v))!r},{float(deviation(v))!r},{float(pitch(v))!r}\n"
                   for k, v in enumerate(x))
    return header + "phase,stroke_deg,deviation_deg,wing_pitch_deg\n" + rows


def test_params_carry_the_files_frequency_onto_the_given_base():
    """``MeasuredKinematics.params(base)``: the measured frequency replaces the base's when the file states one and
    is the base's own otherwise; every parameter the file does not measure is the base's (a non-default body mass
    survives); a measured angle outside the model's range is refused naming the file."""
    base = FlyParams().with_values(body_mass_mg=1.25 * FlyParams().get("body_mass_mg"), frequency_hz=180.0)
    stated = parse_measured_kinematics(_angles_file(lambda x: 60 * np.cos(x), lambda x: 0 * x,
                                                    lambda x: 90 + 40 * np.sin(x), header="# frequency_hz = 215\n"),
                                       source="stated.csv")
    q = stated.params(base)
    assert q.get("frequency_hz") == 215.0
    assert q.get("body_mass_mg") == base.get("body_mass_mg")
    assert q.get("stroke_amplitude_deg") == pytest.approx(60.0, rel=1e-12)
    assert stated.params().get("body_mass_mg") == FlyParams().get("body_mass_mg")
    bare = parse_measured_kinematics(_angles_file(lambda x: 60 * np.cos(x), lambda x: 0 * x,
                                                  lambda x: 90 + 40 * np.sin(x)))
    assert bare.frequency_hz is None and bare.params(base).get("frequency_hz") == 180.0
    wild = parse_measured_kinematics(_angles_file(lambda x: 60 * np.cos(x), lambda x: 0 * x,
                                                  lambda x: 90 + 400 * np.sin(x)), source="wild.csv")
    with pytest.raises(FlycasError, match=r"wild\.csv: .*wing_pitch_amplitude_deg.*outside the model's parameter"):
        wild.params()


def test_order_and_sample_count_checks_sit_at_their_documented_ends(tmp_path):
    """``order`` is an integer >= 0 (0 keeps the means only; True, -1 and 1.5 are refused naming the source), and
    ``write_kinematics_file`` writes ``n_samples`` >= 3 rows (3 accepted, 2 and 3.0 refused), 64 by default."""
    text = _angles_file(lambda x: 60 * np.cos(x), lambda x: 5 * np.sin(x), lambda x: 90 + 40 * np.sin(x))
    zero = parse_measured_kinematics(text, order=0)
    assert zero.orders == (0, 0, 0) and zero.means_deg == pytest.approx((0.0, 0.0, 90.0), abs=1e-12)
    for bad in (-1, True, 1.5):
        with pytest.raises(FlycasError, match=r"my\.csv: order = .*expected an integer >= 0"):
            parse_measured_kinematics(text, source="my.csv", order=bad)
    p = FlyParams()
    assert len(write_kinematics_file(tmp_path / "three.csv", p, None, 3).read_text().splitlines()) == 3 + 3
    assert len(write_kinematics_file(tmp_path / "default.csv", p).read_text().splitlines()) == 64 + 3
    for bad in (2, 3.0):
        with pytest.raises(FlycasError, match=r"n_samples = .*expected an integer >= 3"):
            write_kinematics_file(tmp_path / "bad.csv", p, None, bad)


def test_a_file_in_radians_is_told_apart_by_the_extent_of_its_angles():
    """The radians hint warns when every angle stays within +-pi (|mean| + amplitude <= pi for each angle) while
    the stroke moves, naming the file; a degree file whose pitch reaches 3.2 deg (mean 0.1, amplitude 3.1: beyond
    pi, though |mean| - amplitude is not) does not warn."""
    import warnings

    with pytest.warns(UserWarning, match=r"rad\.csv: every angle lies within .*looks like radians"):
        parse_measured_kinematics(_angles_file(lambda x: 1.2 * np.cos(x), lambda x: 0 * x,
                                               lambda x: 1.57 + 0.8 * np.sin(x)), source="rad.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parse_measured_kinematics(_angles_file(lambda x: 3.1 * np.cos(x), lambda x: 0 * x,
                                               lambda x: 0.1 + 3.1 * np.sin(x)), source="deg.csv")


# --- the interpolant's extrema, its order at the ends, the stated error (issue 32: owner tests of the scan) ---

HEADER = "phase,stroke_deg,deviation_deg,wing_pitch_deg\n"


def _rows(*columns):
    """CSV rows of the given columns (full precision)."""
    return "".join(",".join(repr(float(v)) for v in row) + "\n" for row in zip(*columns))


def _fft_half_range(samples, n_fine=2 ** 16):
    """(min, max) of the order-(N-1)//2 trigonometric least-squares fit of N equispaced samples, computed
    independently of the module: the fit is the DFT truncated to |k| <= (N-1)//2 (its columns are orthogonal on an
    equispaced grid), evaluated on a fine grid by a zero-padded inverse FFT and refined by SciPy's bounded Brent
    search on the series itself."""
    from scipy.optimize import minimize_scalar

    N = len(samples)
    n = (N - 1) // 2
    spec = np.fft.rfft(samples) / N
    spec[n + 1:] = 0.0
    fine = np.fft.irfft(spec * n_fine, n_fine)
    k = np.arange(1, n + 1)

    def series(x):
        return spec[0].real + 2 * np.sum(spec[1:n + 1].real * np.cos(k * x) - spec[1:n + 1].imag * np.sin(k * x))

    h = 2 * math.pi / n_fine
    out = []
    for sign in (1.0, -1.0):  # the min, then the max
        i = int(np.argmin(sign * fine))
        res = minimize_scalar(lambda x: sign * series(x), bounds=(i * h - h, i * h + h), method="bounded",
                              options={"xatol": 1e-13})
        out.append(sign * res.fun)
    return out[0], out[1]


def test_amplitude_is_the_half_range_of_the_interpolant_wherever_its_extremes_lie():
    """The amplitude A = (max - min) / 2 of the fitted series, against NumPy's FFT of the same samples refined by
    SciPy: a stroke whose sharp peak lies inside the first radian, off every grid point (the extremes are
    refined, not read off a grid), and noisy 128-sample strokes (order 63, many nearly equal ripple peaks near the
    top, so the global one must be found).  1e-9 deg is far above the round-off of a series of 60 deg terms."""
    N = 11
    x = 2 * math.pi * np.arange(N) / N
    peak = sum(60 * np.cos(k * (x - 0.5)) / k for k in range(1, 6))  # order 5: a sawtooth-like peak at x = 0.5
    mk = parse_measured_kinematics(HEADER + _rows(x / (2 * math.pi), peak, 0 * x, 90 + 0 * x))
    lo, hi = _fft_half_range(peak)
    assert mk.orders == (5, 0, 0)
    assert mk.amplitudes_deg[0] == pytest.approx(0.5 * (hi - lo), rel=0, abs=1e-9)
    assert mk.amplitudes_deg[1:] == (0.0, 0.0)
    rng = np.random.default_rng(1)
    N = 128
    x = 2 * math.pi * np.arange(N) / N
    for _ in range(6):  # (on a 256-point seed grid instead of 64 n, the 6th of these finds the wrong ripple)
        stroke = 60 * np.cos(x - 0.3) + rng.normal(0.0, 0.5, N)
        mk = parse_measured_kinematics(HEADER + _rows(x / (2 * math.pi), stroke, 0 * x, 90 + 40 * np.sin(x)))
        lo, hi = _fft_half_range(stroke)
        assert mk.orders[0] == 63
        assert mk.amplitudes_deg[0] == pytest.approx(0.5 * (hi - lo), rel=0, abs=1e-9)
        assert mk.means_deg[0] == pytest.approx(float(np.mean(stroke)), rel=0, abs=1e-12)


def test_three_samples_determine_a_first_order_sinusoid_and_two_are_refused():
    """The smallest table, 3 samples, interpolates a sinusoid exactly (order n = (N - 1) // 2 = 1): its mean,
    amplitude and phase (cos, sin) = (cos 0.3, sin 0.3) for 60 cos(x - 0.3) to round-off; two samples (by phase or
    by time) are refused naming the count."""
    x = 2 * math.pi * np.arange(3) / 3
    mk = parse_measured_kinematics(HEADER + _rows(x / (2 * math.pi), 10 + 60 * np.cos(x - 0.3), 5 * np.sin(x),
                                                  90 + 40 * np.sin(x)))
    assert mk.orders == (1, 1, 1) and mk.n_samples == 3
    assert mk.means_deg == pytest.approx((10.0, 0.0, 90.0), abs=1e-12)
    assert mk.amplitudes_deg == pytest.approx((60.0, 5.0, 40.0), rel=1e-13)
    assert mk.waveforms.stroke == pytest.approx((math.cos(0.3), math.sin(0.3)), abs=1e-14)
    assert mk.waveforms.wing_pitch == pytest.approx((0.0, 1.0), abs=1e-14)
    for text in (HEADER + "0,1,0,90\n0.5,2,0,91\n",
                 "# frequency_hz = 250\nt_ms,stroke_deg,deviation_deg,wing_pitch_deg\n0,1,0,90\n2,2,0,91\n",
                 "t_ms,stroke_deg,deviation_deg,wing_pitch_deg\n0,1,0,90\n2,2,0,91\n"):
        with pytest.raises(FlycasError, match="2 samples: expected at least 3"):
            parse_measured_kinematics(text)


def test_order_zero_states_zero_amplitudes_and_empty_series():
    """``order = 0`` keeps only the means: every amplitude is 0 and every series empty (the constant family)."""
    # a table of its own: fits are memoised on the text, and one another test fits at order 0 would be a cache hit
    text = _angles_file(lambda x: 55 * np.cos(x), lambda x: 7 * np.sin(x), lambda x: 85 + 45 * np.sin(x))
    zero = parse_measured_kinematics(text, order=0)
    assert zero.means_deg == pytest.approx((0.0, 0.0, 85.0), abs=1e-12)
    assert zero.amplitudes_deg == (0.0, 0.0, 0.0)
    assert zero.waveforms.stroke == zero.waveforms.deviation == zero.waveforms.wing_pitch == ()


def _geometric_tail(c_n, r, n, p):
    """2 sum_{m >= 1} (n + m)^p c_n r^m in closed form (the series of the stated error, p = 0, 1, 2)."""
    s0 = r / (1 - r)
    s1 = r / (1 - r) ** 2
    s2 = r * (1 + r) / (1 - r) ** 3
    return 2 * c_n * (n ** 2 * s0 + 2 * n * s1 + s2 if p == 2 else n * s0 + s1 if p == 1 else s0)


@pytest.mark.parametrize("n", [4, 6])
def test_stated_error_is_the_geometric_tail_of_the_upper_half_of_the_spectrum(n):
    """The documented estimate on a spectrum with a known answer: 2n + 1 samples of series whose harmonic
    magnitudes are exactly C r^k on the upper half k > n/2 (and off that line below it) state
    2 sum_{m >= 1} (n + m)^j c_n r^m w^j for the angle (j = 0), the rate (j = 1) and the acceleration (j = 2),
    summed here in closed form, with r = 0.5 and 0.25, and r = 0.95 clamped to TAIL_RATIO_MAX = 0.9 (c_n stays the
    measured last magnitude).  w = 2 pi f = 2 pi 0.2 rad/ms from ``# frequency_hz = 200``."""
    from flycas.measured_kinematics import TAIL_RATIO_MAX

    assert TAIL_RATIO_MAX == 0.9
    N = 2 * n + 1
    x = 2 * math.pi * np.arange(N) / N
    cases = ((30.0, 0.5), (8.0, 0.25), (20.0, 0.95))  # (C, r) for stroke, deviation, wing pitch
    columns = []
    for j, (C, r) in enumerate(cases):
        mags = C * r ** np.arange(1, n + 1)
        mags[: n // 2] *= 3.0 + j  # the lower half off the geometric line: it must not enter the estimate
        columns.append(sum(m * np.cos(k * x + 0.7 * k) for k, m in enumerate(mags, start=1)))
    mk = parse_measured_kinematics("# frequency_hz = 200\n" + HEADER + _rows(x / (2 * math.pi), *columns))
    assert mk.orders == (n, n, n)
    w = 2 * math.pi * 0.2
    for j, (C, r) in enumerate(cases):
        c_n = C * r ** n
        r_used = min(r, 0.9)
        for key, p in (("interpolation_deg", 0), ("rate_deg_ms", 1), ("acceleration_deg_ms2", 2)):
            assert mk.errors[key][j] == pytest.approx(_geometric_tail(c_n, r_used, n, p) * w ** p,
                                                      rel=1e-9, abs=0), (key, j)


def test_exactly_represented_series_state_the_documented_round_off_floor():
    """A series the samples represent exactly (orders 1 and 2 fitted at order (N - 1) // 2) has no tail; its stated
    error is the documented floor 10 eps N max|angle| of the fit, per angle: it grows with the sample count N and
    scales with that angle's size (a 0.02 deg deviation states 0.02 / 60 of the 60 deg stroke's)."""
    eps = np.finfo(float).eps
    for N in (9, 16, 64):
        x = 2 * math.pi * np.arange(N) / N
        columns = (60 * np.cos(x - 0.3), 0.02 * np.sin(x), 90 + 40 * np.sin(2 * x))
        mk = parse_measured_kinematics("# frequency_hz = 250\n" + HEADER + _rows(x / (2 * math.pi), *columns))
        for j, col in enumerate(columns):
            floor = 10 * eps * N * float(np.max(np.abs(col)))
            assert mk.errors["interpolation_deg"][j] == pytest.approx(floor, rel=1e-12, abs=0)  # ~1e-15 deg


# --- the beat: where it starts, its repeated endpoint, more than one beat ---

def _beat(x):
    """Three angle functions of x = 2 pi phase [deg] (orders 3, 2, 1)."""
    return 60 * np.cos(x) + 10 * np.sin(3 * x), 5 * np.sin(2 * x), 90 + 40 * np.sin(x - 0.2)


def _same_fit(a, b):
    assert a.orders == b.orders and a.n_samples == b.n_samples
    assert a.means_deg == pytest.approx(b.means_deg, abs=1e-11)
    assert a.amplitudes_deg == pytest.approx(b.amplitudes_deg, abs=1e-11)
    for angle in ("stroke", "deviation", "wing_pitch"):
        assert np.allclose(getattr(a.waveforms, angle), getattr(b.waveforms, angle), rtol=0, atol=1e-12)


def test_a_beat_may_start_at_any_phase_or_time():
    """Phases are angles x = 2 pi phase: one beat sampled from phase 0.25 to 1.1875 is the same periodic function
    as the same samples wrapped into [0, 1); times are counted from the first sample (phase 0 there), so a t_ms
    column starting at 7.3 ms fits what the same column starting at 0 fits."""
    n = 16
    ph = 0.25 + np.arange(n) / n
    wrapped = np.sort(ph % 1.0)
    _same_fit(parse_measured_kinematics(HEADER + _rows(ph, *_beat(2 * math.pi * ph)), order=3),
              parse_measured_kinematics(HEADER + _rows(wrapped, *_beat(2 * math.pi * wrapped)), order=3))
    t = 4.0 * np.arange(n) / n  # ms, one 4 ms beat
    t_header = "# frequency_hz = 250\nt_ms,stroke_deg,deviation_deg,wing_pitch_deg\n"
    at0 = parse_measured_kinematics(t_header + _rows(t, *_beat(2 * math.pi * t / 4.0)), order=3)
    late = parse_measured_kinematics(t_header + _rows(t + 7.3, *_beat(2 * math.pi * t / 4.0)), order=3)
    _same_fit(at0, late)
    assert at0.amplitudes_deg[1] == pytest.approx(5.0, rel=1e-12)


def test_a_sample_repeating_the_first_one_beat_later_is_dropped():
    """A table closed at phase 1 (or at t = T with the period known) has one sample too many: it is dropped, so
    the fit is that of the open table -- the same sample count, orders and coefficients -- even when the last row
    is not an exact copy of the first (measured data), from a start at phase 0 or at phase 0.5."""
    n = 12
    for start in (0.0, 0.5):
        ph = start + np.arange(n + 1) / n
        cols = [np.array(c) for c in _beat(2 * math.pi * ph)]
        closed = [c.copy() for c in cols]
        closed[0][-1] += 0.3  # the repeated sample, measured again
        open_fit = parse_measured_kinematics(HEADER + _rows(ph[:-1], *(c[:-1] for c in cols)))
        _same_fit(parse_measured_kinematics(HEADER + _rows(ph, *closed)), open_fit)
        assert open_fit.n_samples == n and open_fit.orders == (5, 5, 5)
    t = 3.0 * np.arange(n + 1) / n
    closed_t = parse_measured_kinematics("# period_ms = 3\nt_ms,stroke_deg,deviation_deg,wing_pitch_deg\n"
                                         + _rows(t, *_beat(2 * math.pi * t / 3.0)))
    open_t = parse_measured_kinematics("# period_ms = 3\nt_ms,stroke_deg,deviation_deg,wing_pitch_deg\n"
                                       + _rows(t[:-1], *(c[:-1] for c in _beat(2 * math.pi * t / 3.0))))
    _same_fit(closed_t, open_t)


def test_more_than_one_beat_is_refused_stating_the_span():
    """Samples spanning more than one beat are refused with the span they cover in beats (last minus first
    phase, here 1.875 from a start at phase 0.5) and the allowed range of phases; a span of 1 + 1e-6 is not a
    repeated endpoint (the tolerance is 1e-9) and is refused too."""
    ph = 0.5 + np.arange(31) / 16  # two beats' worth of samples, 16 a beat, last at 2.375
    with pytest.raises(FlycasError, match=r"span 1\.875 wing beats.*phases in \[0, 1\)"):
        parse_measured_kinematics(HEADER + _rows(ph, *_beat(2 * math.pi * ph)))
    ph = np.append(np.arange(8) / 8, 1.0 + 1e-6)
    with pytest.raises(FlycasError, match=r"span 1 wing beats"):
        parse_measured_kinematics(HEADER + _rows(ph, *_beat(2 * math.pi * ph)))


# --- settings lines and the table's layout: each refusal names what is wrong ---

def test_frequency_settings_are_read_and_refusals_name_line_key_and_value():
    """``# key = value`` settings: spaces around the key are optional; ``period_ms = 0.8`` is 1250 Hz (a midge's
    beat); both settings at once are refused naming both; a value that is not a number, or not a positive finite
    number, is refused naming its line, the key and the value."""
    body = HEADER + _rows(np.arange(5) / 5, *_beat(2 * math.pi * np.arange(5) / 5))
    assert parse_measured_kinematics("#frequency_hz=190\n" + body).frequency_hz == 190.0
    assert parse_measured_kinematics("# period_ms = 0.8\n" + body).frequency_hz == pytest.approx(1250.0, rel=1e-15)
    with pytest.raises(FlycasError, match="frequency_hz or period_ms, not both"):
        parse_measured_kinematics("# frequency_hz = 250\n# period_ms = 4\n" + body)
    with pytest.raises(FlycasError, match=r"^line 2: frequency_hz = 'fast' is not a number"):
        parse_measured_kinematics("# measured wing beat\n# frequency_hz = fast\n" + body)
    for key, value in (("frequency_hz", "0"), ("frequency_hz", "-250"), ("period_ms", "inf"), ("period_ms", "nan"),
                       ("period_ms", "0.0")):
        with pytest.raises(FlycasError, match=rf"^line 2: {key} = .*{value}.*: expected a positive number"):
            parse_measured_kinematics(f"\n# {key} = {value}\n" + body)


def test_table_layout_errors_name_the_line_and_the_columns():
    """Line numbers count every line from 1 (comments and blank lines included); blank lines and comments between
    rows are skipped, not the end of the table; a row with too few values names its line and both counts; a
    missing, an unknown, a doubled or an absent time column is refused listing the expected columns (and the
    unknown one); a header without rows and a non-finite value are refused."""
    x = 2 * math.pi * np.arange(8) / 8
    rows = _rows(x / (2 * math.pi), *_beat(x)).splitlines(keepends=True)
    spaced = "# frequency_hz = 250\n\n" + HEADER + "".join(rows[:4]) + "\n# (camera 2)\n" + "".join(rows[4:])
    assert parse_measured_kinematics(spaced).n_samples == 8
    with pytest.raises(FlycasError, match=r"^line 5: 3 values for 4 columns"):
        parse_measured_kinematics("# frequency_hz = 250\n\n" + HEADER + rows[0] + "0.5,1,2\n")
    expected = "stroke_deg, deviation_deg, wing_pitch_deg"
    for header, unknown in (("phase,stroke_deg,deviation_deg", None),
                            ("phase,stroke_deg,deviation_deg,wing_pitch_deg,temperature", "temperature"),
                            ("phase,t_ms,stroke_deg,deviation_deg,wing_pitch_deg", None),
                            ("stroke_deg,deviation_deg,wing_pitch_deg", None)):
        width = len(header.split(","))
        table = header + "\n" + "".join(",".join(["0.1"] * width) + "\n" for _ in range(4))
        with pytest.raises(FlycasError, match="expected one of 'phase' or 't_ms' and " + expected) as info:
            parse_measured_kinematics(table)
        assert (f"unknown {unknown!r}" in str(info.value)) == (unknown is not None)
    with pytest.raises(FlycasError, match=r"no data: expected a header line .*wing_pitch_deg\) and rows"):
        parse_measured_kinematics("# frequency_hz = 250\n" + HEADER)
    with pytest.raises(FlycasError, match="non-finite value"):
        parse_measured_kinematics(HEADER + "".join(rows[:3]) + "0.5,nan,0,90\n")


def test_time_and_phase_columns_must_increase_and_times_be_equispaced_without_a_period():
    """A t_ms column must increase strictly (a decreasing or a repeated time is refused naming t_ms, even when
    the frequency is given), phases likewise; without a period or a frequency the times must be equispaced to
    1e-9 relative (T = N dt is then exact): a 2e-8 relative jitter is refused with the remedy, the two settings."""
    cols = _beat(2 * math.pi * np.arange(6) / 6)
    t_header = "t_ms,stroke_deg,deviation_deg,wing_pitch_deg\n"
    for times, setting in (([0.0, -0.5, -1.0, -1.5, -2.0, -2.5], ""), ([0.0, 0.5, 0.5, 1.5, 2.0, 2.5], ""),
                           ([0.0, 0.5, 0.5, 1.5, 2.0, 2.5], "# frequency_hz = 300\n")):
        with pytest.raises(FlycasError, match="t_ms must increase strictly"):
            parse_measured_kinematics(setting + t_header + _rows(times, *cols))
    with pytest.raises(FlycasError, match="phases must increase strictly"):
        parse_measured_kinematics(HEADER + _rows([0.0, 0.1, 0.1, 0.5, 0.6, 0.7], *cols))
    times = 0.25 * np.arange(6)
    times[3] += 0.25 * 2e-8
    with pytest.raises(FlycasError, match=r"not equispaced: .*# period_ms = .*# frequency_hz = "):
        parse_measured_kinematics(t_header + _rows(times, *cols))
    assert parse_measured_kinematics(t_header + _rows(0.25 * np.arange(6), *cols)).frequency_hz == \
        pytest.approx(1e3 / 1.5, rel=1e-12)


def test_radians_hint_for_small_strokes_and_a_full_half_turn_points_at_the_caller():
    """The radians hint also catches a small stroke in radians (0.6 rad = 34 deg) and a wing pitch spanning
    exactly [0, pi] (a half turn, the extreme a radians file reaches: |mean| + amplitude = pi to round-off); the
    warning is attributed to the caller's line (this file), not to flycas (asserted outside a mutmut scan, whose
    trampolines add stack frames), and states the remedy."""
    for stroke, pitch in ((lambda x: 0.6 * np.cos(x), lambda x: 1.57 + 0.8 * np.sin(x)),
                          (lambda x: 1.0 * np.cos(x), lambda x: math.pi / 2 + math.pi / 2 * np.sin(x))):
        with pytest.warns(UserWarning, match=r"looks like radians.*multiply by 180/pi") as record:
            parse_measured_kinematics(_angles_file(stroke, lambda x: 0 * x, pitch), source="rad.csv")
        if "MUTANT_UNDER_TEST" not in os.environ:  # mutmut's trampolines add stack frames: outside a scan only
            assert [pathlib.Path(w.filename).name for w in record] == [pathlib.Path(__file__).name]


def test_the_default_source_names_the_text_in_messages():
    """Without a ``source`` the fit is named ``<kinematics>`` (the documented default), in the result and in a
    refusal."""
    text = _angles_file(lambda x: 60 * np.cos(x), lambda x: 0 * x, lambda x: 90 + 40 * np.sin(x))
    assert parse_measured_kinematics(text).source == "<kinematics>"
    with pytest.raises(FlycasError, match=r"^<kinematics>: order = -1"):
        parse_measured_kinematics(text, order=-1)
