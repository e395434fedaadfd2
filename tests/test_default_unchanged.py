"""Issue 18 keeps the paper's model bit for bit: the default structure (paper kinematics, Wang's coefficients, no
body aerodynamics) gives exactly the numbers flycas gave before (tests/data/main_reference.json, written at commit
08ce804 by benchmarks/main_reference.py), and switching body drag on with a zero coefficient changes nothing.

Issue 16 then changed two *numerical* defaults on purpose (the span quadrature: 32 midpoint points -> 24 points of
the split rule, and the mesh 20 x 10 -> 20 x 8; see docs/MODEL.md and benchmarks/quadrature_convergence.py).  The
reference is therefore compared with the model built with the pre-issue-16 quadrature, ``OLD_QUADRATURE``: the
physics must not have moved by a single bit."""

import json

import numpy as np
import pytest

from flycas.body_aero import BodyAero, Surface
from flycas.model import FlyModel, ModelOptions
from flycas.orbit import Condition, MultipleShooting, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.free_flight import tethered_force

from .conftest import DATA

REF = json.loads((DATA / "main_reference.json").read_text())
OLD_QUADRATURE = ModelOptions(n_span=32, span_rule="midpoint")


@pytest.fixture(scope="module")
def old_model():
    return FlyModel.build(OLD_QUADRATURE)


def test_reference_was_computed_before_issue_18():
    assert REF["commit"].startswith("08ce804")


def test_right_hand_sides_and_powers_are_bit_for_bit(old_model):
    p = FlyParams()
    for row in REF["rhs"]:
        x = np.array(row["x"])
        assert [float(v) for v in old_model.eval_rhs(x, row["t"], p)] == row["dx"]
        assert float(old_model.joint_power(x, row["t"], p.to_vector())) == row["joint_power"]
        assert float(old_model.power(x, row["t"], p.to_vector())) == row["power"]


def test_longitudinal_right_hand_side_agrees_to_round_off(old_model):
    """Issue 16 builds the longitudinal model from the mirror-symmetric 3-D equations (one wing, not two), which
    reorders floating-point operations: equal to a few units in the last place, not bit for bit."""
    y = REF["rhs_long"]
    dy = np.array(old_model.eval_rhs_long(y["y"], y["t"], FlyParams()), dtype=float).ravel()
    assert np.max(np.abs(dy - y["dy"])) <= 8 * np.finfo(float).eps * np.max(np.abs(y["dy"]))


def test_tethered_force_is_bit_for_bit():
    force = tethered_force(FlyParams(), n_time=500, options=OLD_QUADRATURE).mean_force
    assert [float(v) for v in force] == REF["tethered_force"]


def test_hover_orbit_agrees_to_round_off():
    """Issue 16 rebuilt the discrete residual (one per-interval parameter matrix, compiled Jacobians), which reorders
    floating-point operations, so the IPOPT solution agrees to round-off, not bit for bit: both stop at a discrete
    residual r ~ 5e-16 (measured), and two points with residual <= r lie within 2 ||J^-1|| r ~ 5e-13 of each other
    (||J^-1||_2 ~ 520 measured for this 120-unknown system); the multipliers inherit this through the monodromy."""
    o = solve_orbit(PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),),
                                    model=OLD_QUADRATURE), MultipleShooting(20, 10), backend="vm")
    ref = REF["hover_vm"]
    assert o.success and o.solution.residual <= 1e-15
    assert abs(o.params.get("stroke_amplitude_deg") - ref["stroke_amplitude_deg"]) <= 1e-12
    assert np.max(np.abs(np.asarray(o.s0) - ref["s0"])) <= 1e-12
    assert np.max(np.abs(np.array([[m.real, m.imag] for m in o.multipliers]) - ref["multipliers"])) <= 1e-12
    for name in ("A_b_deg", "delta_phi_deg", "mean_vx", "mean_vz"):
        assert abs(getattr(o, name) - ref[name]) <= 1e-12, name


@pytest.mark.parametrize("body", [BodyAero(drag=True), BodyAero(surface=Surface("isotropic"))],
                         ids=["body_drag", "surface"])
def test_body_aerodynamics_with_zero_coefficients_changes_nothing(body):
    """Structure on, coefficients 0 (the defaults): the same right-hand side to round-off."""
    on = FlyModel.build(ModelOptions(n_span=8, body=body))
    off = FlyModel.build(ModelOptions(n_span=8))
    p = FlyParams().with_values(surface_height_mm=3.0)
    for row in REF["rhs"]:
        x = np.array(row["x"])
        a, b = on.eval_rhs(x, row["t"], p), off.eval_rhs(x, row["t"], p)
        assert np.max(np.abs(a - b)) <= 1e-15 * max(1.0, np.max(np.abs(b)))
