"""Measured wing kinematics (flycas.measured_kinematics): file round trip, the stated interpolation error, the
paper's hover from a file sampled from the paper's waveform, validation, and caching by content."""

import math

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
