"""Issue 16: the fast defaults against a high-accuracy reference, and the pieces that make them fast.

* The defaults (shooting 20 x 8, split span rule with 24 points, one wing evaluated by mirror symmetry) against a
  reference with a fine mesh (80 x 20 RK4 steps) and a 200-point span quadrature: multipliers and mean speeds
  within 1e-6 over the fig. 2(d) grid corners and the three canonical flights, the hover amplitude within 1e-6 deg.
* The mirror-symmetric longitudinal RHS equals the 3-D graph on symmetric states to round-off.
* Warm starts: from the tangent predictor CasADi's Newton (KINSOL, iterating with the previous solution's Jacobian)
  finds the same orbit as from a cold start; the Floquet factors read off the system Jacobian equal the separately
  computed interval Jacobians; the tangent column is the derivative along the direction (finite differences, test
  only); the compiled chain-rule Jacobian of the fly equals CasADi's AD.
* The Richardson error estimate is of the size of the actual error.
"""

import numpy as np
import pytest

from flycas.model import FlyModel, ModelOptions
from flycas.orbit import Condition, MultipleShooting, Newton, PeriodicProblem, solve_orbit
from flycas.params import FlyParams
from flycas.problems import load_problem

from .conftest import random_params

REF_MESH = MultipleShooting(80, 20)
REF_MODEL = ModelOptions(n_span=200)
TOL = 1e-6

CORNERS = [(50.0, -2.0), (50.0, 8.0), (100.0, -2.0), (100.0, 8.0)]


def _mu_error(a, b) -> float:
    """Largest distance between the multipliers of two orbits, matched by nearest distance."""
    return max(float(np.min(np.abs(b.multipliers - m))) for m in a.multipliers)


def _compare(default, ref):
    return {"multipliers": _mu_error(default, ref), "mean_vx": abs(default.mean_vx - ref.mean_vx),
            "mean_vz": abs(default.mean_vz - ref.mean_vz)}


def _reference(problem, guess):
    """The same problem on the reference mesh and quadrature (VM: no compile of the 200-point model)."""
    prob = PeriodicProblem(params=problem.params, free=problem.free, conditions=problem.conditions, model=REF_MODEL)
    return solve_orbit(prob, REF_MESH, Newton(), guess=guess.s0, check=False, backend="vm", error_estimate=False)


@pytest.mark.parametrize("amplitude,h", CORNERS, ids=[f"{a:g}deg_{h:g}mm" for a, h in CORNERS])
def test_fig2d_corners_against_fine_reference(amplitude, h):
    spec = load_problem("fig2d").sweep_spec()
    prm = spec.params.with_values(stroke_amplitude_deg=amplitude, hinge_height_mm=h)
    prob = PeriodicProblem(params=prm, model=spec.model)
    o = solve_orbit(prob, spec.transcription, Newton())
    assert o.success, o.message
    err = _compare(o, _reference(prob, o))
    assert max(err.values()) <= TOL, err
    est = o.error_estimate  # the per-solve estimate is reported and of the order of the actual error or above
    assert est is not None and est["multipliers"] <= TOL


@pytest.mark.parametrize("name", ["hover", "ascend", "descend"])
def test_canonical_flights_against_fine_reference(name):
    problem = load_problem(name)
    pp = problem.periodic_problem()
    o = solve_orbit(pp, problem.transcription, problem.solver)
    assert o.success, o.message
    ref = _reference(pp, o)
    assert ref.success, ref.message
    err = _compare(o, ref)
    assert max(err.values()) <= TOL, err
    for free in pp.free:  # the hover amplitude [deg]
        assert abs(o.params.get(free) - ref.params.get(free)) <= 1e-6, (o.params.get(free), ref.params.get(free))


def test_mirror_longitudinal_rhs_equals_3d_graph_on_symmetric_states():
    """rhs_long (one wing, mirror image for the other, 3x3 system) == the 3-D graph (both wings, 6x6) restricted to
    symmetric states, to round-off, for random states, times and parameters."""
    model = FlyModel.build(ModelOptions())
    rng = np.random.default_rng(16)
    worst = 0.0
    for _ in range(40):
        prm = random_params(rng).with_values(deviation_amplitude_deg=rng.uniform(0, 15))
        y = rng.normal(size=6) * np.array([1.0, 1.0, 0.5, 0.5, 0.5, 0.05])
        t = rng.uniform(0, 8)
        a = np.asarray(model.rhs_long(y, t, prm.to_vector())).ravel()
        b = np.asarray(model.rhs_long_3d(y, t, prm.to_vector())).ravel()
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    assert worst <= 1e-13, worst
    assert model.rhs_long.n_instructions() < 0.6 * model.rhs_long_3d.n_instructions()


def test_split_rule_handles_the_kink_where_the_midpoint_rule_cannot():
    """Over a wing beat of the tethered fly (the kink near the hinge all stroke long) the split rule with 24 points
    is more accurate than the midpoint rule with 64, against the 200-point split rule."""
    from flycas.model import long_to_full

    from .test_aero import _beat_loads

    xs = np.asarray(long_to_full([0, 0, 0, 0, 0, 0.0])).ravel()
    prm = FlyParams()
    F_ref = _beat_loads(200, xs, prm)
    scale = np.max(np.linalg.norm(F_ref, axis=0))
    e_split = np.max(np.linalg.norm(_beat_loads(24, xs, prm) - F_ref, axis=0)) / scale
    e_mid = np.max(np.linalg.norm(_beat_loads(64, xs, prm, rule="midpoint") - F_ref, axis=0)) / scale
    assert e_split <= 1e-6 and e_split < 0.5 * e_mid, (e_split, e_mid)


@pytest.fixture(scope="module")
def chain():
    """Two orbits 0.25 mm apart on a continuation in h: the second from the first's tangent predictor."""
    tr = MultipleShooting()
    p = FlyParams().with_values(stroke_amplitude_deg=75.0)
    o0 = solve_orbit(PeriodicProblem(params=p), tr, Newton(), direction="hinge_height_mm")
    p1 = p.with_values(hinge_height_mm=1.25)
    warm = solve_orbit(PeriodicProblem(params=p1), tr, Newton(), guess=o0, direction="hinge_height_mm")
    cold = solve_orbit(PeriodicProblem(params=p1), tr, Newton())
    return o0, warm, cold


def test_warm_start_finds_the_cold_start_orbit(chain):
    o0, warm, cold = chain
    assert warm.success and cold.success
    assert warm.solution.evaluations["FJ"] == 1  # the system Jacobian once, at the solution
    # ... and no other: KINSOL iterated with the previous solution's Jacobian
    assert warm.solution.evaluations["solver_jacobian"] == "previous"
    # Two points with residuals r_w, r_c (infinity norm, scaled unknowns) lie within ||J^-1||_2 sqrt(n) (r_w + r_c)
    # of each other (measured: ||J^-1||_2 ~ 1.4e3, r_w ~ 4e-13, bound ~ 5e-9; the actual distance ~ 3e-12, since the
    # last Newton step overshoots the tolerance).  The state scales are O(1) and s0, mean v_z and the multipliers
    # have O(1)--O(10) derivatives with respect to the scaled unknowns: 10 x the bound for those.
    J = warm.solution.tangent.J
    J = J.toarray() if hasattr(J, "toarray") else np.asarray(J)
    bound = np.linalg.norm(np.linalg.inv(J), 2) * np.sqrt(J.shape[0]) * (warm.solution.residual + cold.solution.residual)
    assert max(warm.solution.residual, cold.solution.residual) <= Newton().tol  # both converged to the tolerance
    assert np.max(np.abs(warm.s0 - cold.s0)) <= 10 * bound
    assert _mu_error(warm, cold) <= 10 * bound and abs(warm.mean_vz - cold.mean_vz) <= 10 * bound


def test_tangent_predictor_is_second_order_accurate(chain):
    """The first-order predictor u + ds du/ds misses the solution by O(ds^2): halving the step quarters it."""
    o0, warm, _ = chain
    t0 = o0.solution.tangent
    half = solve_orbit(PeriodicProblem(params=o0.params.with_values(hinge_height_mm=1.125)), MultipleShooting(),
                       Newton(), guess=o0, check=False, error_estimate=False)
    errs = [np.max(np.abs(t0.predictor(o.params.to_vector()) - o.solution.tangent.u)) for o in (warm, half)]
    assert 3.0 <= errs[0] / errs[1] <= 5.5, errs


def test_floquet_factors_from_the_system_jacobian_equal_interval_jacobians(chain):
    _, warm, _ = chain
    sol = warm.solution
    from flycas.periodic import discretisation

    disc = discretisation(sol.ode, sol.transcription, sol.backend)
    J = np.asarray(disc.interval_jacobians(sol.w, sol.param_vector, sol.period))
    for k, Jk in enumerate(sol.factors):
        assert np.allclose(Jk, J[:, 4 * k:4 * (k + 1)], rtol=1e-12, atol=1e-14)


def test_tangent_is_the_derivative_along_the_direction(chain):
    """du/ds from the factorised Jacobian against a central difference of two solves (test only)."""
    o0, _, _ = chain
    fac = o0.solution.tangent
    tr = MultipleShooting()
    d = 1e-4
    ws = []
    for h in (1.0 - d, 1.0 + d):
        o = solve_orbit(PeriodicProblem(params=o0.params.with_values(hinge_height_mm=h)), tr, Newton(),
                        guess=o0.s0, error_estimate=False, check=False)
        ws.append(o.solution.w)
    fd = (ws[1] - ws[0]) / (2 * d)
    assert np.max(np.abs(fac.tangent[:len(fd)] - fd)) <= 1e-6 * max(1.0, np.max(np.abs(fd)))


def test_richardson_estimate_is_the_size_of_the_actual_error():
    """At the model fly's orbit the estimate is within a factor 30 of the error against the fine reference, and
    never far below it."""
    prob = PeriodicProblem()
    o = solve_orbit(prob, MultipleShooting(), Newton())
    ref = solve_orbit(prob, REF_MESH, Newton(), guess=o.s0, check=False, error_estimate=False)
    actual = _mu_error(o, ref)
    est = o.error_estimate["multipliers"]
    assert actual / 3 <= est <= 30 * max(actual, 1e-12), (est, actual)
    vz = o.error_estimate["averages"]["mean_vz"]
    assert abs(o.mean_vz - ref.mean_vz) / 3 <= vz <= 30 * max(abs(o.mean_vz - ref.mean_vz), 1e-12)


def test_hover_trim_reuses_nothing_it_should_not():
    """A free-parameter solve (hover trim) from a neighbouring trim: the tangent predictor moves the free
    amplitude as well, and the result equals a cold trim."""
    hover = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
    a = solve_orbit(hover, direction="hinge_height_mm")
    moved = PeriodicProblem(params=FlyParams().with_values(hinge_height_mm=1.1), free=hover.free,
                            conditions=hover.conditions)
    warm = solve_orbit(moved, solver=Newton(), guess=a, direction="hinge_height_mm")
    cold = solve_orbit(moved)
    assert warm.success and cold.success
    amp = "stroke_amplitude_deg"
    assert abs(warm.params.get(amp) - cold.params.get(amp)) <= 1e-9


def test_compiled_chain_rule_jacobian_of_the_fly_is_casadis_ad_jacobian():
    """The hover trim's system Jacobian (free amplitude, a mean-speed condition, the hinge-height column) as the
    solves evaluate it -- compiled C, the intervals' RK4 steps differentiated by hand with the compiled RHS
    Jacobian -- against CasADi's AD of the whole residual on the virtual machine: equal to round-off (1e-12
    relative: the same partial derivatives summed in another order)."""
    hover = PeriodicProblem(free=("stroke_amplitude_deg",), conditions=(Condition("mean_vz", 0.0),))
    sol = solve_orbit(hover, solver=Newton(), direction="hinge_height_mm").solution
    tan, system = sol.tangent, sol.system
    args = (tan.u + 1e-3 * np.sin(np.arange(system.nu)), *sol.inputs.args(), tan.direction)
    chain, ad = system.jacobian_at_solution()(*args), system.FJ_ad(*args)
    for name, a, b in zip(("F", "J", "q"), chain, ad):
        a, b = a.full(), b.full()
        assert np.max(np.abs(a - b)) <= 1e-12 * (1.0 + np.max(np.abs(b))), name
    assert np.any(chain[1].full()[:, -1])
