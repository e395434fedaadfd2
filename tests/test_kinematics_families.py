"""Wing-kinematics families (flycas.kinematics_families): the Fourier family against independent NumPy series,
its coefficients as parameters, and the Fourier fit of the paper's waveform reproducing the paper's hover orbit to
the fit's accuracy."""

import math

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.kinematics import wing_angles, wing_motion
from flycas.kinematics_families import (FourierKinematics, PaperKinematics, check_compatible, fourier_fit_error,
                                        kinematics_from, paper_waveforms)
from flycas.model import ModelOptions
from flycas.orbit import Condition, MultipleShooting, PeriodicProblem, solve_orbit
from flycas.params import FlyParams, ParamView, symbolic_vector

HOVER = dict(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
FAST = ModelOptions(n_span=12)
MESH = MultipleShooting(16, 8)


def _angles(family, params, ts):
    t = ca.SX.sym("t")
    f = ca.Function("a", [t], list(family.angles(t, ParamView(ca.DM(params.to_vector())))))
    return np.array([[float(v) for v in f(tk)] for tk in ts])


def test_fourier_family_is_the_series_it_says():
    rng = np.random.default_rng(1)
    coefs = {a: tuple(rng.uniform(-0.5, 0.5, 2 * n)) for a, n in (("stroke", 4), ("deviation", 2), ("wing_pitch", 7))}
    p = FlyParams().with_values(stroke_amplitude_deg=60, deviation_amplitude_deg=10, deviation_mean_deg=3,
                                wing_pitch_amplitude_deg=40).with_waveforms(**coefs)
    ts = rng.uniform(0, 8, 7)
    got = _angles(FourierKinematics((4, 2, 7)), p, ts)
    k = p.kinematics
    w = k.omega
    means = (k.stroke_mean, k.deviation_mean, k.wing_pitch_mean)
    amps = (k.stroke_amplitude, k.deviation_amplitude, k.wing_pitch_amplitude)
    for j, angle in enumerate(("stroke", "deviation", "wing_pitch")):
        c = np.array(coefs[angle]).reshape(-1, 2)
        h = np.arange(1, len(c) + 1)
        want = means[j] + amps[j] * (np.cos(np.outer(w * ts, h)) @ c[:, 0] + np.sin(np.outer(w * ts, h)) @ c[:, 1])
        assert np.allclose(got[:, j], want, rtol=0, atol=1e-14)


def test_paper_family_is_eqs_2_17_to_2_19():
    p = FlyParams()
    t = ca.SX.sym("t")
    P = ParamView(ca.DM(p.to_vector()))
    a = ca.Function("a", [t], list(PaperKinematics().angles(t, P)))
    b = ca.Function("b", [t], list(wing_angles(t, P)))
    for tk in (0.1, 1.3, 2.9):
        assert [float(v) for v in a(tk)] == [float(v) for v in b(tk)]


def test_exact_derivatives_through_the_graph():
    """wing_motion differentiates any family by AD: its rates match finite differences of the angles."""
    w = paper_waveforms(FlyParams(), (5, 2, 9))
    p = FlyParams().with_values(deviation_amplitude_deg=8).with_waveforms(stroke=w.stroke, deviation=w.deviation,
                                                                          wing_pitch=w.wing_pitch)
    fam = FourierKinematics((5, 2, 9))
    t = ca.SX.sym("t")
    m = wing_motion(t, ParamView(ca.DM(p.to_vector())), "right", fam.angles)
    f = ca.Function("f", [t], [m.d, m.d_dot, m.d_ddot])
    for tk in (0.37, 2.1):
        h = 1e-4
        d_p, d_m = (np.asarray(f(tk + s * h)[0]).ravel() for s in (1, -1))
        dd_p, dd_m = (np.asarray(f(tk + s * h)[1]).ravel() for s in (1, -1))
        d, d1, d2 = (np.asarray(v).ravel() for v in f(tk))
        assert np.allclose(d1, (d_p - d_m) / (2 * h), rtol=1e-6, atol=1e-9)
        assert np.allclose(d2, (dd_p - dd_m) / (2 * h), rtol=1e-6, atol=1e-8)


def test_fit_of_the_paper_waveform_converges_and_has_its_symmetries():
    p = FlyParams()
    errs = [fourier_fit_error(p, paper_waveforms(p, (n, 0, 2 * n - 1)))["angle"] for n in (3, 6, 12)]
    for j in (0, 2):
        assert errs[0][j] > errs[1][j] > errs[2][j]
    w = paper_waveforms(p, (8, 0, 8))
    # asin(K sin x)/asin K is odd with half-wave symmetry: only sin of odd harmonics; its peak is 1
    assert np.max(np.abs(w.stroke[0::2])) <= 1e-14 and np.max(np.abs(w.stroke[3::4])) <= 1e-14
    peak = sum(b * math.sin(k * math.pi / 2) for k, b in enumerate(w.stroke[1::2], start=1))
    assert abs(peak - 1.0) <= fourier_fit_error(p, w)["angle"][0] / p.kinematics.stroke_amplitude


def test_fourier_fit_reproduces_the_paper_orbit_to_the_fits_accuracy():
    base = solve_orbit(PeriodicProblem(model=FAST, **HOVER), MESH, backend="vm")
    assert base.success
    diffs = []
    for orders in ((5, 0, 9), (15, 0, 29)):
        w = paper_waveforms(FlyParams(), orders)
        acc = fourier_fit_error(FlyParams(), w)
        eps = float(np.max(acc["relative_rate"]))  # the fit's accuracy: relative error of the wing's rates
        p = FlyParams().with_waveforms(stroke=w.stroke, wing_pitch=w.wing_pitch)
        o = solve_orbit(PeriodicProblem(params=p, model=ModelOptions(n_span=12, kinematics=FourierKinematics(orders)),
                                        **HOVER), MESH, backend="vm")
        assert o.success, o.message
        amp, amp0 = o.params.get("stroke_amplitude_deg"), base.params.get("stroke_amplitude_deg")
        # lift ~ (rate)^2: a relative rate error eps changes the trimmed amplitude by at most ~eps relative
        assert abs(amp - amp0) <= eps * amp0, (orders, amp - amp0, eps)
        assert abs(o.max_abs_multiplier - base.max_abs_multiplier) <= eps
        assert np.max(np.abs(o.s0 - base.s0) / np.array([0.1, 0.1, 0.1, 0.02])) <= eps
        diffs.append(abs(amp - amp0))
    assert diffs[1] < 1e-3 * diffs[0]  # and the orbit converges with the order


def test_waveform_coefficients_are_trimmable_parameters():
    w = paper_waveforms(FlyParams(), (5, 0, 9))
    p = FlyParams().with_waveforms(stroke=w.stroke, wing_pitch=w.wing_pitch)
    opts = ModelOptions(n_span=12, kinematics=FourierKinematics((5, 0, 9)))
    o = solve_orbit(PeriodicProblem(params=p, free=("stroke_sin1",), conditions=(Condition("mean_vz", 0.0),),
                                    model=opts), MESH, backend="vm")
    assert o.success, o.message
    assert abs(o.mean_vz) <= 1e-10 and o.params.get("stroke_sin1") > w.stroke[1]  # more first harmonic to hover
    pv, z = symbolic_vector(p, ["wing_pitch_cos3", "stroke_sin1"])
    # the layout: the base parameters (the pitch hinge's among them), the stroke's coefficients, then the pitch's
    n_base = len(FlyParams().to_vector())
    assert ca.jacobian(pv, z).nnz() == 2 and p.index("wing_pitch_cos3") == n_base + len(w.stroke) + 4


def test_families_reject_mismatched_parameters():
    with pytest.raises(FlycasError, match="orders"):
        check_compatible(FourierKinematics((2, 0, 2)), FlyParams())
    with pytest.raises(FlycasError, match="orders"):
        PeriodicProblem(params=FlyParams().with_waveforms(stroke=(0.0, 1.0)))  # paper family, coefficients given
    with pytest.raises(FlycasError, match="orders"):
        FourierKinematics((1, -1, 0))
    with pytest.raises(ValueError, match="stroke_sin3"):
        FlyParams().with_waveforms(stroke=(0.0, 1.0)).with_values(stroke_sin3=0.1)
    assert kinematics_from({"family": "fourier", "orders": [3, 0, 1]}) == FourierKinematics((3, 0, 1))
    assert math.isfinite(FlyParams().with_waveforms(stroke=(0.0, 1.0)).get("stroke_sin1"))


def test_waveform_coefficients_are_sweepable_and_optimisable():
    from flycas.optimize import optimize_design
    from flycas.sweep import SweepSpec, run_sweep

    w = paper_waveforms(FlyParams(), (3, 0, 5))
    p = FlyParams().with_waveforms(stroke=w.stroke, wing_pitch=w.wing_pitch)
    opts = ModelOptions(n_span=12, kinematics=FourierKinematics((3, 0, 5)))
    b1 = p.get("stroke_sin1")
    spec = SweepSpec(axes=(("stroke_sin1", (b1, b1 + 0.02)),), params=p, model=opts, transcription=MESH,
                     backend="vm", locate_boundary=False)
    res = run_sweep(spec, workers=1, progress=False)
    assert all(res.data["success"]) and res.data["mean_vz"][1] > res.data["mean_vz"][0]
    # more first harmonic, more lift: the fastest climb within bounds is at the upper bound
    r = optimize_design(p, design=("stroke_sin1",), bounds={"stroke_sin1": (b1 - 0.01, b1 + 0.01)},
                        objective="max_vz", transcription=MESH, backend="vm", model=opts)
    assert r.success, r.message
    assert r.design["stroke_sin1"] == pytest.approx(b1 + 0.01, abs=1e-7)


@pytest.mark.parametrize("N", [1, 2])
def test_deviation_with_a_nonzero_phase_is_eq_2_18(N):
    """theta(t) = theta_0 + theta_m cos(N 2 pi f t + delta_theta) (seed eq. 2.18, docs/MODEL.md) at a deviation phase
    of 37 deg, evaluated here in NumPy from the user values (deg, Hz, t in ms), against the CasADi model's angle
    (flycas.kinematics and the paper family) and the NumPy samples of the normalised waveform; and the Fourier series
    of cos(N x + delta) is cos(delta) cos(N x) - sin(delta) sin(N x): exactly two coefficients."""
    from flycas.kinematics_families import paper_waveform_samples

    user = dict(deviation_amplitude_deg=12.0, deviation_mean_deg=-3.0, deviation_phase_deg=37.0,
                deviation_harmonic_N=N, frequency_hz=210.0)
    p = FlyParams().with_values(**user)
    ts = np.linspace(0.0, 1e3 / 210.0, 11)[:-1] + 0.037  # ms, over one beat
    want = np.radians(-3.0 + 12.0 * np.cos(N * 2 * math.pi * 210.0 * ts * 1e-3 + math.radians(37.0)))
    t = ca.SX.sym("t")
    eqs = ca.Function("theta", [t], [wing_angles(t, ParamView(ca.DM(p.to_vector())))[1]])
    for got in (_angles(PaperKinematics(), p, ts)[:, 1], np.array([float(eqs(tk)) for tk in ts])):
        assert np.allclose(got, want, rtol=0, atol=1e-14), np.max(np.abs(got - want))
    row = paper_waveform_samples(p, 2 * math.pi * 210.0 * ts * 1e-3)[1]
    assert np.allclose(math.radians(-3.0) + math.radians(12.0) * row, want, rtol=0, atol=1e-14)
    series = np.array(paper_waveforms(p, (3, 2, 3)).deviation).reshape(-1, 2)  # (cos k x, sin k x) rows
    exact = np.zeros_like(series)
    exact[N - 1] = (math.cos(math.radians(37.0)), -math.sin(math.radians(37.0)))
    assert np.allclose(series, exact, rtol=0, atol=1e-13), series


@pytest.mark.parametrize("deviation_deg, n_grid", [(0.0, 8192), (8.0, 8192), (8.0, 8191)])
def test_fit_error_rates_are_the_finite_differences_of_the_difference(deviation_deg, n_grid):
    """``fourier_fit_error``'s four outputs against an independent route: the series and the paper's normalised
    waveforms evaluated pointwise at x and x +- h, +- 2h (h = 2 pi / 2^13, fourth-order central differences: their
    truncation error (k h)^4 / 30 is below 1e-7 for harmonics k <= 50 and their rounding, 64 eps / (12 h^2), below
    1e-8; at h = 2 pi / 2^16 the rounding alone reaches 1e-7 and shows), on the function's own grid.  With a zero deviation amplitude the deviation's relative rate is 0 by definition
    (no rate to divide by); a non-zero amplitude with an order-0 deviation series gives relative rate 1 exactly.  An odd
    grid (8191) gives the same: the spectral derivatives keep all n_grid samples (no Nyquist term to drop)."""
    from flycas.kinematics_families import paper_waveform_samples

    p = FlyParams().with_values(deviation_amplitude_deg=deviation_deg)
    w = paper_waveforms(p, (6, 0, 11))
    # n_grid = 8192 is the default: the spectral derivatives' aliasing is then below 1e-7 relative
    got = fourier_fit_error(p, w, n_grid=n_grid)
    k = p.kinematics
    amps = np.array([k.stroke_amplitude, k.deviation_amplitude, k.wing_pitch_amplitude])
    x = 2 * math.pi * np.arange(n_grid) / n_grid
    h = 2 * math.pi / 2 ** 13

    def series(angle, xs):
        c = np.asarray(getattr(w, angle), dtype=float)
        return sum(c[2 * j] * np.cos((j + 1) * xs) + c[2 * j + 1] * np.sin((j + 1) * xs) for j in range(len(c) // 2)) \
            + 0 * xs

    def diff(xs):
        exact = paper_waveform_samples(p, xs)
        return np.array([series(a, xs) for a in ("stroke", "deviation", "wing_pitch")]) - exact

    f = {s: diff(x + s * h) for s in (-2, -1, 0, 1, 2)}
    e = {s: paper_waveform_samples(p, x + s * h) for s in (-2, -1, 1, 2)}
    d1 = (-f[2] + 8 * f[1] - 8 * f[-1] + f[-2]) / (12 * h)
    d2 = (-f[2] + 16 * f[1] - 30 * f[0] + 16 * f[-1] - f[-2]) / (12 * h * h)
    peak = amps * k.omega * np.max(np.abs((-e[2] + 8 * e[1] - 8 * e[-1] + e[-2]) / (12 * h)), axis=1)
    want = {"angle": amps * np.max(np.abs(f[0]), axis=1),
            "rate": amps * k.omega * np.max(np.abs(d1), axis=1),
            "acceleration": amps * k.omega ** 2 * np.max(np.abs(d2), axis=1)}
    want["relative_rate"] = np.where(peak > 0, want["rate"] / np.where(peak > 0, peak, 1.0), 0.0)
    for key in ("angle", "rate", "acceleration", "relative_rate"):
        assert np.allclose(got[key], want[key], rtol=1e-6, atol=1e-15), (key, got[key], want[key])
    if deviation_deg:
        assert got["relative_rate"][1] == pytest.approx(1.0, rel=1e-12)
    else:
        assert got["relative_rate"][1] == 0.0


# --- how a family is named: kinematics_from's contract -----------------------------------------------------------
def test_kinematics_from_builds_the_family_from_a_name_a_dict_or_an_object():
    """None, 'paper' and a dict without 'family' are the paper family; a dict written by ``asdict`` rebuilds its
    family, a Fourier dict without orders has FourierKinematics' default orders (1, 0, 1); a family object of
    another module (flycas.control's actuated kinematics) passes through as itself."""
    from dataclasses import asdict

    from flycas.control.actuators import ActuatedKinematics

    for spec in (None, "paper", {}, {"family": "paper"}, asdict(PaperKinematics())):
        assert kinematics_from(spec) == PaperKinematics(), spec
    fam = FourierKinematics((3, 0, 2))
    assert kinematics_from(asdict(fam)) == fam and kinematics_from(fam) is fam
    assert kinematics_from({"family": "fourier"}) == FourierKinematics() and FourierKinematics().orders == (1, 0, 1)
    actuated = ActuatedKinematics(base=FourierKinematics((2, 0, 1)), actuator="stroke_amplitude")
    assert kinematics_from(actuated) is actuated


def test_kinematics_from_rejects_what_it_cannot_read_and_names_it():
    """An unknown family name, options given to the paper family, or a value that is neither a name, a dict nor a
    family object (one missing any of angles / orders / coefficient_names / family) is a FlycasError naming it and
    what is expected."""
    with pytest.raises(FlycasError) as e:
        kinematics_from({"family": "bogus"})
    assert "'bogus'" in str(e.value) and "paper, fourier" in str(e.value)
    with pytest.raises(FlycasError) as e:
        kinematics_from({"family": "paper", "orders": (1, 0, 1)})
    assert "takes no options" in str(e.value) and "['orders']" in str(e.value)

    class Partial:  # a family object without coefficient_names
        family, orders = "mine", (0, 0, 0)

        def angles(self, t, P):
            return wing_angles(t, P)

    for spec in (3.5, "fourier", Partial()):
        with pytest.raises(FlycasError) as e:
            kinematics_from(spec)
        assert str(e.value).startswith(f"kinematics = {spec!r}:") and "expected 'paper'" in str(e.value)


# --- FourierKinematics' orders ------------------------------------------------------------------------------------
def test_fourier_orders_are_three_integers_in_0_to_1000():
    """The documented range [0, 1000] is closed at both ends; anything else (wrong count, floats, bools, a string,
    bytes that iterate as integers, a negative or too high order) is a FlycasError that quotes the value, the range
    and what each of the three orders is."""
    assert FourierKinematics((1000, 0, 0)).orders == (1000, 0, 0)
    for bad in ((1001, 0, 0), (0, 0, -1), (1, 0), (1, 0, 1, 0), (1.0, 0, 1), (True, 0, 1), "101", b"\x01\x00\x01"):
        with pytest.raises(FlycasError) as e:
            FourierKinematics(bad)
        msg = str(e.value)
        assert f"orders = {bad!r}" in msg and "[0, 1000]" in msg and "(stroke, deviation, wing pitch)" in msg, msg


def test_fourier_orders_are_stored_as_a_tuple_of_python_ints():
    """Orders given as a list or NumPy integers are stored as a tuple of ints: the family equals and hashes like
    the one built from the tuple (model options are cache keys) and serialises to JSON (problem files, checkpoints)."""
    import json
    from dataclasses import asdict

    fam = FourierKinematics([3, np.int64(0), np.int32(1)])
    assert type(fam.orders) is tuple and all(type(n) is int for n in fam.orders)
    assert fam == FourierKinematics((3, 0, 1)) and hash(fam) == hash(FourierKinematics((3, 0, 1)))
    assert json.loads(json.dumps(asdict(fam))) == {"orders": [3, 0, 1], "family": "fourier"}


# --- evaluating a family --------------------------------------------------------------------------------------------
def test_fourier_family_evaluates_at_numeric_times_and_order_zero_is_the_mean():
    """angles(t, P) at numeric times (t = 0 included) with numeric parameters equals the symbolic graph evaluated
    there; an angle of order 0 is its mean at every time (no NaN at t = 0)."""
    p = FlyParams().with_values(deviation_mean_deg=4.0, deviation_amplitude_deg=9.0).with_waveforms(
        stroke=(0.1, 0.9, 0.0, -0.05), wing_pitch=(0.2, 0.7, 0.03, 0.0, -0.01, 0.02))
    fam = FourierKinematics((2, 0, 3))
    ts = (0.0, 0.7, 3.1)
    P = ParamView(ca.DM(p.to_vector()))
    got = np.array([[float(v) for v in fam.angles(tk, P)] for tk in ts])
    assert np.allclose(got, _angles(fam, p, ts), rtol=0, atol=1e-15)
    assert np.all(got[:, 1] == p.kinematics.deviation_mean)


def test_waveform_samples_are_double_precision_whatever_the_phases_dtype():
    """Phases given as float32 (or integers) are evaluated in double precision: the samples equal those at the same
    phases as float64, bit for bit, not a float32 evaluation (errors ~1e-7)."""
    from flycas.kinematics_families import paper_waveform_samples

    p = FlyParams().with_values(deviation_amplitude_deg=5.0, deviation_phase_deg=20.0)
    x32 = np.linspace(0.0, 2 * math.pi, 37, dtype=np.float32)
    want = paper_waveform_samples(p, x32.astype(np.float64))
    got = paper_waveform_samples(p, x32)
    assert got.dtype == np.float64 and np.array_equal(got, want)
    assert np.array_equal(paper_waveform_samples(p, [0, 1, 2]), paper_waveform_samples(p, np.array([0.0, 1.0, 2.0])))


# --- the FFT of the paper's waveforms: the order limit ------------------------------------------------------------
def test_paper_waveforms_on_a_coarse_fft_obey_the_aliasing_law():
    """With n_fft = N = 64 samples, harmonics up to N/2 - 1 = 31 are allowed, and each is the true coefficient plus
    its aliases: cos_k(N) = a_k + a_{N-k} + a_{N+k}, sin_k(N) = b_k - b_{N-k} + b_{N+k} (cos((N-k) x_j) = cos(k x_j),
    sin((N-k) x_j) = -sin(k x_j) at x_j = 2 pi j / N), the true ones from the default 8192 samples; the next aliases
    (2N - k >= 97) are below 1e-25 for the model fly (decay ~exp(-0.6 k)), so only rounding (1e-15) is left."""
    p = FlyParams()
    N, n = 64, 31
    coarse = paper_waveforms(p, (n, 0, n), n_fft=N)
    fine = paper_waveforms(p, (N + n, 0, N + n))
    for angle in ("stroke", "wing_pitch"):
        a, b = np.array(getattr(fine, angle)).reshape(-1, 2).T  # a[k - 1] = a_k
        k = np.arange(1, n + 1)
        want = np.column_stack([a[k - 1] + a[N - k - 1] + a[N + k - 1], b[k - 1] - b[N - k - 1] + b[N + k - 1]])
        got = np.array(getattr(coarse, angle)).reshape(-1, 2)
        assert np.max(np.abs(got - want)) <= 1e-15, (angle, np.max(np.abs(got - want)))
    # the law is not met trivially: the pitch's aliases (tanh's harmonics decay slowest) are far above rounding
    assert np.max(np.abs(np.array(coarse.wing_pitch) - np.array(fine.wing_pitch[:2 * n]))) > 1e-10


def test_paper_waveforms_refuse_the_nyquist_harmonic_and_name_the_n_fft_that_works():
    """Order N/2 on N samples (the Nyquist harmonic: its sine is lost) is a FlycasError naming the order, the series
    and the least n_fft that works: that one works, one below it does not."""
    import re

    p = FlyParams()
    for orders, angle in (((32, 0, 0), "stroke"), ((0, 0, 32), "wing_pitch")):
        with pytest.raises(FlycasError) as e:
            paper_waveforms(p, orders, n_fft=64)
        m = re.search(rf"order 32 of the {angle} series needs n_fft >= (\d+)$", str(e.value))
        assert m, str(e.value)
        least = int(m.group(1))
        paper_waveforms(p, orders, n_fft=least)
        with pytest.raises(FlycasError):
            paper_waveforms(p, orders, n_fft=least - 1)


# --- check_compatible's message ---------------------------------------------------------------------------------
def test_incompatible_parameters_message_names_both_orders_and_the_remedy():
    """check_compatible is silent on matching orders; otherwise its message starts with the caller's context
    (none by default), names the family's orders and the parameters' orders, and the functions that build
    matching parameters."""
    import re

    fam = FourierKinematics((2, 0, 2))
    w = paper_waveforms(FlyParams(), fam.orders)
    assert check_compatible(fam, FlyParams().with_waveforms(stroke=w.stroke, wing_pitch=w.wing_pitch)) is None
    for where in ("", "sweep point 3: "):
        with pytest.raises(FlycasError) as e:
            # the default context is no prefix at all
            check_compatible(fam, FlyParams(), where) if where else check_compatible(fam, FlyParams())
        msg = str(e.value)
        assert msg.startswith(f"{where}the fourier kinematics family reads waveform series of orders (2, 0, 2)"), msg
        assert "the parameters carry (0, 0, 0)" in msg
        assert re.search(r"\bFlyParams\.with_waveforms\b", msg) and \
            re.search(r"\bflycas\.kinematics_families\.paper_waveforms\b", msg), msg
