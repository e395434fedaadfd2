import math

import casadi as ca
import numpy as np
import pytest

from flycas.params import (DESIGN_PARAMETERS, PARAM_NAMES, Aerodynamics, FlyParams, Morphology, WingKinematics,
                           param_index, symbolic_vector)


def test_defaults_are_the_model_fly():
    p = FlyParams()
    d = p.to_dict()
    assert d["hinge_height_mm"] == 1.0 and d["stroke_amplitude_deg"] == 70.0
    assert d["wing_pitch_phase_deg"] == 72.4 and d["frequency_hz"] == 250.0
    assert p.kinematics.frequency == pytest.approx(0.25)  # 1/ms
    assert p.aerodynamics.air_density == pytest.approx(1.293e-3)  # mg/mm^3
    assert p.aerodynamics.gravity == pytest.approx(9.81e-3)  # mm/ms^2
    assert p.total_mass == pytest.approx(1.1 + 2 * 3.6e-3)
    assert p.kinematics.stroke_amplitude == pytest.approx(math.radians(70))


def test_vector_round_trip_and_names():
    p = FlyParams().with_values(hinge_height_mm=2.5, stroke_amplitude_deg=81.0, deviation_harmonic_N=2)
    v = p.to_vector()
    assert v.shape == (len(PARAM_NAMES),)
    assert v[param_index("hinge_height_mm")] == 2.5
    q = FlyParams.from_vector(v)
    assert q == p
    assert FlyParams.from_dict(p.to_dict()) == p
    assert p.get("stroke_amplitude_deg") == pytest.approx(81.0)


def test_required_design_parameters_can_be_symbolic():
    need = ["hinge_height_mm", "stroke_amplitude_deg", "wing_pitch_amplitude_deg", "wing_pitch_phase_deg",
            "frequency_hz", "wing_mass_mg", "body_mass_mg", "stroke_shape_K", "wing_pitch_shape_C"]
    assert set(need) <= set(DESIGN_PARAMETERS)
    pv, z = symbolic_vector(FlyParams(), need)
    assert z.numel() == len(need)
    dep = ca.jacobian(pv, z)
    assert dep.nnz() == len(need)  # each free symbol sits in exactly its own slot
    f = ca.Function("f", [z], [pv])
    vals = np.arange(1, len(need) + 1, dtype=float)
    out = np.asarray(f(vals)).ravel()
    for k, name in enumerate(need):
        assert out[param_index(name)] == vals[k]
    assert out[param_index("hinge_lateral_mm")] == pytest.approx(0.36)


BAD = [
    ({"body_mass_mg": 0.0}, "body_mass_mg"),
    ({"wing_mass_mg": -1e-3}, "wing_mass_mg"),
    ({"wing_span_mm": -2.0}, "wing_span_mm"),
    ({"body_length_mm": 0.0}, "body_length_mm"),
    ({"stroke_shape_K": 0.0}, "stroke_shape_K"),
    ({"stroke_shape_K": 1.0}, "stroke_shape_K"),
    ({"wing_pitch_shape_C": 0.0}, "wing_pitch_shape_C"),
    ({"wing_pitch_shape_C": -1.0}, "wing_pitch_shape_C"),
    ({"deviation_harmonic_N": 3}, "deviation_harmonic_N"),
    ({"deviation_harmonic_N": 1.5}, "deviation_harmonic_N"),
    ({"hinge_height_mm": float("nan")}, "hinge_height_mm"),
    ({"frequency_hz": float("inf")}, "frequency_hz"),
    ({"stroke_amplitude_deg": 0.0}, "stroke_amplitude_deg"),
    ({"air_density_kg_m3": -1.0}, "air_density_kg_m3"),
    ({"hinge_height_mm": "one"}, "hinge_height_mm"),
    ({"hinge_height_mm": True}, "hinge_height_mm"),
    ({"wing_chord_mm": 3.0}, "wing_chord_mm"),
    ({"drag_B": 2.0}, "drag_B"),
    ({"hinge_heigth_mm": 1.0}, "hinge_height_mm"),  # misspelt: the suggestion names the right key
]


@pytest.mark.parametrize("values,needle", BAD)
def test_bad_parameters_raise_naming_the_field(values, needle):
    with pytest.raises(ValueError) as err:
        FlyParams().with_values(**values)
    assert needle in str(err.value)


def test_range_in_message():
    with pytest.raises(ValueError, match=r"stroke_shape_K = 1\.5 is outside the allowed range \(0, 1\)"):
        FlyParams().with_values(stroke_shape_K=1.5)


def test_dataclasses_validate_internal_values():
    with pytest.raises(ValueError, match="body_mass_mg"):
        Morphology(body_mass=-1.0)
    with pytest.raises(ValueError, match="stroke_shape_K"):
        WingKinematics(stroke_shape_K=2.0)
    with pytest.raises(ValueError, match="C_T"):
        Aerodynamics(C_T=float("nan"))
    with pytest.raises(ValueError, match="entries"):
        FlyParams.from_vector(np.zeros(3))


def test_frozen():
    p = FlyParams()
    with pytest.raises(Exception):
        p.morphology.hinge_height = 3.0  # type: ignore[misc]


# issue 32: every user-unit conversion of the unit table against the literal internal value
_SI = {  # user unit -> (its value in SI, exponents of (kg, m, s)); angles in rad
    "mm": (1e-3, (0, 1, 0)), "mg": (1e-6, (1, 0, 0)), "deg": (math.pi / 180, (0, 0, 0)), "1": (1.0, (0, 0, 0)),
    "Hz": (1.0, (0, 0, -1)), "kg/m^3": (1.0, (1, -3, 0)), "m/s^2": (1.0, (0, 1, -2)), "Pa s": (1.0, (1, -1, -1)),
    "mm^2": (1e-6, (0, 2, 0)), "uN mm/rad": (1e-9, (1, 2, -2)), "uN mm ms/rad": (1e-12, (1, 2, -1)),
}


def _internal_si(exponents):
    """The SI value of the internal unit mg^a mm^b ms^c (docs/MODEL.md, "Units"; angles in rad)."""
    a, b, c = exponents
    return 1e-6 ** a * 1e-3 ** b * 1e-3 ** c


def test_every_unit_conversion_gives_the_literal_internal_value():
    """For every parameter of the unit table, a user value lands in the parameter vector (what the model computes
    with) as value x (the user unit in SI) / (the internal unit mg^a mm^b ms^c in SI), the factor derived here from
    the unit's name, not read from the table: 1 deg -> pi/180 rad, 1 Hz -> 1e-3 per ms, 1 kg/m^3 -> 1e-3 mg/mm^3,
    1 m/s^2 -> 1e-3 mm/ms^2, 1 uN mm/rad -> 1e-3 mg mm^2/(ms^2 rad), ...  Zero defaults are replaced by a nonzero
    value, so that a wrong scale cannot hide behind 0; the user value reads back unchanged."""
    from flycas.params import SPECS

    assert {sp.unit for sp in SPECS} <= set(_SI), {sp.unit for sp in SPECS} - set(_SI)
    for sp in SPECS:
        value = sp.default if sp.default != 0.0 else 0.5 * min(1.0, sp.hi)
        p = FlyParams().with_values(**{sp.name: value})
        si, dims = _SI[sp.unit]
        expected = value * si / _internal_si(dims)
        got = float(p.to_vector()[param_index(sp.name)])
        assert got == pytest.approx(expected, rel=1e-14, abs=0.0), (sp.name, got, expected)
        assert getattr(getattr(p, sp.group), sp.field) == got and p.get(sp.name) == pytest.approx(value, rel=1e-14)
    # the literal values MODEL.md names
    assert FlyParams().with_values(frequency_hz=1.0).kinematics.frequency == 1e-3
    assert FlyParams().with_values(stroke_mean_deg=1.0).kinematics.stroke_mean == math.pi / 180


# --- the unit handling of one parameter (ParamSpec): ranges, units, validation messages ------------------------
def _spec(**kw):
    from flycas.params import ParamSpec

    base = dict(name="x_mm", group="morphology", field="x", unit="mm", scale=1.0, default=0.5)
    return ParamSpec(**{**base, **kw})


@pytest.mark.parametrize("kw, text", [
    (dict(lo=0.0, hi=1.0), "[0, 1]"),
    (dict(lo=0.0, hi=1.0, lo_open=True), "(0, 1]"),
    (dict(lo=0.0, hi=1.0, hi_open=True), "[0, 1)"),
    (dict(lo=0.0, hi=1.0, lo_open=True, hi_open=True), "(0, 1)"),
    (dict(), "(-inf, inf)"),
    (dict(lo=-2.5), "[-2.5, inf)"),
    (dict(hi=1e-7), "(-inf, 1e-07]"),
    (dict(integer_set=(1, 2)), "one of {1, 2}"),
])
def test_a_range_is_written_in_interval_notation(kw, text):
    """Closed ends in brackets, open and infinite ends in parentheses, a finite set as a set: the notation every
    message and ``flycas params`` print."""
    assert _spec(**kw).range_text() == text


def test_each_user_unit_names_its_internal_unit():
    """The internal unit of each user unit, as docs/MODEL.md's unit table gives it (mm, mg, ms, rad); a unit
    already internal is its own internal unit, and only a dimensionless parameter has no unit in messages."""
    from flycas.params import SPECS

    expected = {"deg": "rad", "Hz": "1/ms", "kg/m^3": "mg/mm^3", "m/s^2": "mm/ms^2", "uN mm/rad": "mg mm^2/(ms^2 rad)",
                "uN mm ms/rad": "mg mm^2/(ms rad)", "mm": "mm", "mg": "mg", "1": "1", "mm^2": "mm^2", "Pa s": "Pa s"}
    for sp in SPECS:
        assert sp.internal_unit == expected[sp.unit], sp.name
        assert sp.unit_text == ("" if sp.unit == "1" else " " + sp.unit)
    # the unit's SI factor over the internal unit's is the table's scale (deg and Hz here; all of them above)
    assert _spec(unit="deg").internal_unit == "rad" and _spec(unit="1").unit_text == ""


def test_every_rejection_names_the_parameter_its_value_the_range_and_the_unit():
    """The four ways a value is refused, each message with the place, the name, the value as given (all its
    digits), the allowed range and the unit -- what a user needs to correct the input."""
    sp = _spec(lo=0.0, hi=180.0, lo_open=True, unit="deg", scale=math.pi / 180)
    cases = [("one", "cfg: x_mm = 'one': expected a number in (0, 180] deg"),
             (True, "cfg: x_mm = True: expected a number in (0, 180] deg"),
             (float("nan"), "cfg: x_mm = nan is not finite; allowed range (0, 180] deg"),
             (180.0000018, "cfg: x_mm = 180.0000018 deg is outside the allowed range (0, 180] deg"),
             (0.0, "cfg: x_mm = 0 deg is outside the allowed range (0, 180] deg"),
             (-1e-300, "cfg: x_mm = -1e-300 deg is outside the allowed range (0, 180] deg")]
    for value, message in cases:
        with pytest.raises(ValueError) as err:
            sp.check(value, where="cfg: ")
        assert str(err.value) == message
    assert sp.check(180.0) == 180.0 and sp.check(np.float32(1.5)) == 1.5 and sp.check(np.int64(3)) == 3.0
    assert type(sp.check(np.int64(3))) is float
    n = _spec(integer_set=(1, 2), unit="1")
    assert n.check(2) == 2.0
    with pytest.raises(ValueError) as err:
        n.check(3, where="cfg: ")
    assert str(err.value) == "cfg: x_mm = 3: must be one of {1, 2}"
    # the closed end is accepted, the open one refused, at exactly the end value
    assert _spec(lo=0.0, hi=1.0).check(0.0) == 0.0 and _spec(lo=0.0, hi=1.0).check(1.0) == 1.0
    with pytest.raises(ValueError) as err:
        _spec(lo=0.0, hi=1.0, hi_open=True).check(1.0)
    assert str(err.value) == "x_mm = 1 mm is outside the allowed range [0, 1) mm"  # no place given: none printed


def test_where_prefixes_every_message_of_a_parameter_set():
    """``from_dict(values, where)`` (a problem file's section) puts the place before the name in each message."""
    for values, tail in [({"hinge_height_mm": 99.0}, "hinge_height_mm = 99 mm is outside"),
                         ({"hinge_heigth_mm": 1.0}, "unknown parameter 'hinge_heigth_mm'; did you mean"),
                         ({"stroke_cos1": "a"}, "stroke_cos1 = 'a': expected a number")]:
        with pytest.raises(ValueError) as err:
            FlyParams.from_dict(values, where="fly.toml [params]: ")
        assert str(err.value).startswith("fly.toml [params]: " + tail), str(err.value)


def test_user_values_read_back_exactly_and_integers_stay_integers():
    """A user value with up to 12 decimals reads back as that decimal (70 deg as 70.0, not 69.99999999999999),
    and any value's round trip user -> internal -> user -> internal is exact; the deviation harmonic is an int in
    ``to_dict`` (JSON ``2``, not ``2.0``)."""
    rng = np.random.default_rng(32)
    for name in ("stroke_amplitude_deg", "wing_pitch_phase_deg", "frequency_hz", "hinge_height_mm"):
        sp = next(s for s in __import__("flycas.params", fromlist=["SPECS"]).SPECS if s.name == name)
        for v in np.round(rng.uniform(max(sp.lo, -50.0) + 1, min(sp.hi, 400.0) - 1, 20), 6):
            p = FlyParams().with_values(**{name: float(v)})
            assert p.get(name) == float(v) and p.to_dict()[name] == float(v), (name, v)
        v = float(rng.uniform(10, 80)) + 1e-13  # beyond 12 decimals: not rounded, but exact through the scale
        p = FlyParams().with_values(**{name: v})
        assert FlyParams().with_values(**{name: p.get(name)}).to_vector().tolist() == p.to_vector().tolist()
    d = FlyParams().with_values(deviation_harmonic_N=2).to_dict()
    assert type(d["deviation_harmonic_N"]) is int and d["deviation_harmonic_N"] == 2
    assert all(type(v) is float for k, v in d.items() if k != "deviation_harmonic_N")
    w = FlyParams.from_dict({"stroke_sin2": 0.25})
    assert w.get("stroke_sin2") == 0.25 and w.get("stroke_cos1") == 0.0 and w.waveform.orders == (2, 0, 0)
    assert {k: v for k, v in w.to_dict().items() if k.startswith("stroke_") and k[-1].isdigit()} == {
        "stroke_cos1": 0.0, "stroke_sin1": 0.0, "stroke_cos2": 0.0, "stroke_sin2": 0.25}


def test_a_message_without_a_place_starts_with_the_name():
    for build in (lambda: FlyParams().with_values(stroke_shape_K=1.5),
                  lambda: FlyParams.from_dict({"stroke_shape_K": 1.5})):
        with pytest.raises(ValueError) as err:
            build()
        assert str(err.value).startswith("stroke_shape_K = 1.5 is outside"), str(err.value)


def test_coefficients_and_named_parameters_mix_in_one_call():
    """A waveform coefficient does not end the list: the parameters named after it are set too; a coefficient
    beyond the series' order is refused with the place and the remedy."""
    p = FlyParams.from_dict({"stroke_cos1": 0.0})
    q = p.with_values(stroke_cos1=0.2, hinge_height_mm=2.0, stroke_sin1=-0.1)
    assert (q.get("stroke_cos1"), q.get("hinge_height_mm"), q.get("stroke_sin1")) == (0.2, 2.0, -0.1)
    with pytest.raises(ValueError) as err:
        FlyParams().with_values(_where="f.toml: ", stroke_cos1=0.1)
    assert str(err.value).startswith("f.toml: stroke_cos1: the stroke series has order 0") and \
        "FlyParams.with_waveforms" in str(err.value)
