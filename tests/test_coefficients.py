"""Force-coefficient models (flycas.coefficients): the published fits, the sign laws and the tethered fly, each model.

The independent check is a wing revolving at constant rate and fixed angle of attack (the robofly experiment):
there the blade-element forces must be 1/2 rho Omega^2 C(alpha) int c(xi) (r_c + xi)^2 dxi with the planform's
moments int c = pi a b, int c xi^2 = pi a^3 b / 4, written here from the formulas, not from the code under test.
"""

import math

import casadi as ca
import numpy as np
import pytest

from flycas.aero import blade_element_loads
from flycas.coefficients import (DickinsonCoefficients, ExpressionCoefficients, WangCoefficients, coefficients_from,
                                 parse_alpha_expression)
from flycas.errors import FlycasError
from flycas.model import ModelOptions
from flycas.params import FlyParams, ParamView
from flycas.free_flight import tethered_force

MODELS = {"wang": WangCoefficients(), "dickinson": DickinsonCoefficients(),
          "expression": ExpressionCoefficients(lift="1.8*sin(2*alpha)", drag="1.9 - 1.5*cos(2*alpha)")}


def published(name, alpha, prm=FlyParams()):
    """(C_L, C_D) at the acute angle alpha [rad], from the formulas as published / given."""
    a = prm.aerodynamics
    if name == "wang":
        return a.C_T * math.sin(2 * alpha), a.drag_A - a.drag_B * math.cos(2 * alpha)
    if name == "dickinson":  # Dickinson, Lehmann & Sane (1999), alpha in degrees inside the brackets
        d = math.degrees(alpha)
        return (0.225 + 1.58 * math.sin(math.radians(2.13 * d - 7.20)),
                1.92 - 1.55 * math.cos(math.radians(2.04 * d - 9.82)))
    return 1.8 * math.sin(2 * alpha), 1.9 - 1.5 * math.cos(2 * alpha)


def loads(v, w, s, c, model, prm=None, n_span=8):
    prm = FlyParams() if prm is None else prm
    s, c = np.asarray(s, float), np.asarray(c, float)
    # the midpoint rule in t is exact here (no element at rest on the span: the integrands are trigonometric
    # polynomials of low degree in t), which lets the closed forms be checked to round-off
    F, T = blade_element_loads(ca.DM(v), ca.DM(w), ca.DM(s), ca.DM(c), ca.DM(np.cross(s, c)),
                               ParamView(ca.DM(prm.to_vector())), n_span, 1e-6, model, rule="midpoint")
    return np.asarray(F).ravel(), np.asarray(T).ravel()


def revolving(alpha, omega=0.3, r_c=1.5):
    """Span along -y with its COM at r_c from the z axis, revolving at omega about +z: every element moves along +x,
    leading edge first, raised by alpha."""
    s = np.array([0.0, -1.0, 0.0])
    c = np.array([-math.cos(alpha), 0.0, -math.sin(alpha)])
    return omega * r_c * np.array([1.0, 0, 0]), np.array([0, 0, omega]), s, c


@pytest.mark.parametrize("name", list(MODELS))
def test_revolving_wing_gives_the_models_coefficients(name):
    prm = FlyParams()
    rho, a, b = prm.aerodynamics.air_density, 1.0, 0.5
    omega, r_c = 0.3, 1.5
    moment = r_c ** 2 * math.pi * a * b + math.pi * a ** 3 * b / 4
    q = 0.5 * rho * omega ** 2 * moment
    # Wang's closed form is exact; the tabulated models deviate by <= 2 exp(-2 sin(15 deg) / delta) in 15-75 deg
    tol = 1e-12 if name == "wang" else 4 * math.exp(-2 * math.sin(math.radians(15)) / 0.05)
    for alpha_deg in (15, 30, 45, 60, 75):
        alpha = math.radians(alpha_deg)
        F, _ = loads(*revolving(alpha, omega, r_c), MODELS[name])
        C_L, C_D = published(name, alpha)
        assert F[2] == pytest.approx(q * C_L, rel=tol)   # lift up for a raised leading edge
        assert F[0] == pytest.approx(-q * C_D, rel=tol)  # drag opposes the motion
        assert abs(F[1]) <= 1e-14 * np.linalg.norm(F)


@pytest.mark.parametrize("name", list(MODELS))
def test_sign_laws(name):
    model = MODELS[name]
    rng = np.random.default_rng(11)
    v, w, s, c = revolving(math.radians(30))
    F, T = loads(v, w, s, c, model)
    # negative angle of attack mirrors the lift, keeps the drag
    vm, wm, sm, cm = revolving(math.radians(-30))
    Fm, _ = loads(vm, wm, sm, cm, model)
    assert Fm[2] == pytest.approx(-F[2], rel=1e-12) and Fm[0] == pytest.approx(F[0], rel=1e-12)
    # flat-plate symmetries: flipping chord or span changes nothing
    for _ in range(5):
        s = rng.normal(size=3)
        s /= np.linalg.norm(s)
        c = np.cross(rng.normal(size=3), s)
        c /= np.linalg.norm(c)
        v, w = rng.normal(size=3), 0.2 * rng.normal(size=3)
        F, T = loads(v, w, s, c, model)
        for s2, c2 in ((s, -c), (-s, c)):
            F2, T2 = loads(v, w, s2, c2, model)
            assert np.allclose(F2, F, rtol=1e-12, atol=1e-16) and np.allclose(T2, T, rtol=1e-12, atol=1e-16)
        # without rotation the translational force does negative work: drag opposes u, lift is perpendicular
        F0, _ = loads(v, np.zeros(3), s, c, model)
        v_perp = v - v.dot(s) * s
        assert F0.dot(v_perp) < 0


def test_expression_with_wangs_formulas_is_wangs_model_away_from_the_ends():
    expr = ExpressionCoefficients()  # C_T sin 2a, A - B cos 2a by default, with the parameters
    prm = FlyParams().with_values(C_T=1.3, drag_A=1.6, drag_B=0.8)  # the parameters stay live in the expressions
    rng = np.random.default_rng(12)
    for alpha in rng.uniform(math.radians(15), math.radians(75), 8):
        F_w, _ = loads(*revolving(alpha), WangCoefficients(), prm)
        F_e, _ = loads(*revolving(alpha), expr, prm)
        assert np.allclose(F_e, F_w, rtol=4 * math.exp(-2 * math.sin(math.radians(15)) / 0.05), atol=0)


@pytest.mark.parametrize("name", list(MODELS))
def test_tethered_fly_each_model(name):
    opts = ModelOptions(n_span=8, coefficients=MODELS[name])
    res = tethered_force(FlyParams(), n_time=200, options=opts)
    F = res.mean_force
    assert abs(F[0]) <= 1e-9 * abs(F[2]) and abs(F[1]) <= 1e-9 * abs(F[2])  # symmetric stroke: vertical
    assert 0.5 < res.mean_force_over_weight[2] < 2.0
    more = tethered_force(FlyParams().with_values(stroke_amplitude_deg=85), n_time=200, options=opts)
    assert more.mean_force[2] > F[2]


def test_expression_parser_is_safe_and_names_the_problem():
    a = ca.SX.sym("alpha")
    f = ca.Function("f", [a], [parse_alpha_expression("2*sin(alpha)**2 - abs(-alpha) + pi", {"alpha": a,
                                                                                              "pi": math.pi})])
    assert float(f(0.3)) == pytest.approx(2 * math.sin(0.3) ** 2 - 0.3 + math.pi, rel=1e-15)
    for bad, word in [("__import__('os')", "not allowed"), ("alpha.real", "not allowed"), ("beta", "unknown name"),
                      ("sin(alpha", "not a valid"), ("", "non-empty"), ("lambda: 1", "not allowed")]:
        with pytest.raises(FlycasError, match=word):
            ExpressionCoefficients(lift=bad)


def test_models_round_trip_through_dicts_and_reject_bad_options():
    from dataclasses import asdict

    for m in MODELS.values():
        assert coefficients_from(asdict(m)) == m
    assert ModelOptions(coefficients="dickinson").coefficients == DickinsonCoefficients()
    with pytest.raises(FlycasError, match="coefficient model 'nope'"):
        coefficients_from("nope")
    with pytest.raises(FlycasError, match="delta"):
        DickinsonCoefficients(delta=0.0)
