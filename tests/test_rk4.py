"""The one RK4 module (issue 27 item 6): the step's order, the step grids, and the 3-D map on the orbit's own mesh."""

import math

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.periodic import MultipleShooting, PeriodicODE, multipliers, rk4
from flycas.periodic.shooting import ShootingDiscretisation


def _forced_linear():
    """dx/dtau = a x + cos(2 pi tau) (phase time, one parameter a): x(tau) in closed form."""
    x, tau, a = ca.SX.sym("x"), ca.SX.sym("tau"), ca.SX.sym("a")
    return ca.Function("f", [x, tau, a], [a * x + ca.cos(2 * math.pi * tau)], ["x", "tau", "a"], ["dx"])


def _exact(a, x0, t0, t1):
    """x(t1) from x(t0) = x0: the particular solution A cos + B sin plus the homogeneous decay."""
    w = 2 * math.pi
    A, B = -a / (a * a + w * w), w / (a * a + w * w)

    def xp(t):
        return A * math.cos(w * t) + B * math.sin(w * t)

    return xp(t1) + (x0 - xp(t0)) * math.exp(a * (t1 - t0))


def test_chain_is_fourth_order_on_a_non_uniform_grid():
    """Error of a chain of steps over [0.3, 1.3] on a non-uniform periodic grid tau_j = g(j / n) (g smooth): doubling
    n divides it by 2^4 (the ratios of two refinements within 5 % of 16)."""
    f = _forced_linear()
    step = rk4.state_step(f)
    errs = []
    for n in (20, 40, 80):
        s = np.linspace(0, 1, n + 1)
        mesh = s + 0.1 * np.sin(2 * math.pi * s) / (2 * math.pi)
        mesh[0], mesh[-1] = 0.0, 1.0
        taus, hs, _ = rk4.span_steps(rk4.step_points(mesh, 1), 0.3, 1.0)
        X = rk4.chain(step, len(taus))(0.5, taus.reshape(1, -1), hs.reshape(1, -1), -1.5)
        x_end = float(X[0, -1])
        errs.append(abs(x_end - _exact(-1.5, 0.5, 0.3, 1.3)))
    r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
    print(f"RK4 chain errors {errs}, ratios {r1:.3f}, {r2:.3f}")
    assert abs(r2 - 16) <= 0.05 * 16 and abs(r1 - 16) <= 0.05 * 16


def test_span_steps_keep_the_grid_and_split_at_the_breaks():
    grid = rk4.step_points([0.0, 0.3, 1.0], 2)  # 0, 0.15, 0.3, 0.65
    assert np.allclose(grid, [0.0, 0.15, 0.3, 0.65])
    taus, hs, at = rk4.span_steps(grid, 0.2, 1.0, breaks=[0.7])
    assert np.allclose(taus, [0.2, 0.3, 0.65, 0.7, 1.0, 1.15])
    assert np.allclose(taus + hs, [0.3, 0.65, 0.7, 1.0, 1.15, 1.2])
    assert at == [3]
    # a span on grid points and a break on a grid point: nothing is split
    taus, hs, at = rk4.span_steps(grid, 0.15, 1.0, breaks=[0.65])
    assert np.allclose(taus, [0.15, 0.3, 0.65, 1.0]) and at == [2]
    taus, hs, _ = rk4.span_steps(grid, 0.0, 0.4)
    assert np.allclose(taus, [0.0, 0.15, 0.3]) and np.isclose(hs.sum(), 0.4)
    with pytest.raises(FlycasError, match="outside the span"):
        rk4.span_steps(grid, 0.2, 1.0, breaks=[1.5])


def test_transcription_grid_of_shooting_is_its_own_step_grid():
    from flycas.phase import fly_ode

    mesh = (0.0, 0.1, 0.35, 0.5, 0.8, 1.0)
    tr = MultipleShooting(5, 3, mesh)
    d = ShootingDiscretisation(fly_ode(), tr, "vm")
    for obj in (tr, tr.describe()):
        grid, note = rk4.transcription_grid(obj)
        assert np.array_equal(grid, d.dense_tau) and "non-uniform" in note
    assert len(rk4.transcription_grid({"type": "Collocation", "intervals": 30, "degree": 4})[0]) == 30 * 7


# --- the 3-D multipliers of an orbit on the mesh it was solved on -------------------------------------------------
@pytest.fixture(scope="module")
def descent_on_a_mesh():
    from flycas.orbit import PeriodicProblem, solve_orbit
    from flycas.params import FlyParams

    N = 16
    k = np.arange(N + 1)
    mesh = k / N + 0.025 * np.sin(2 * math.pi * k / N)
    mesh[0], mesh[-1] = 0.0, 1.0
    o = solve_orbit(PeriodicProblem(params=FlyParams().with_values(stroke_amplitude_deg=55.0)),
                    MultipleShooting(N, 8, tuple(mesh)))
    assert o.success
    return o


def _engine_3d_multipliers(orbit):
    """The 3-D Poincare map on the orbit's mesh assembled independently: the minimal-coordinate 3-D model as a
    forced PeriodicODE of the engine (dz/dt = (dz/dtau) / T), its MultipleShooting discretisation on that mesh (its
    own interval and interval-Jacobian Functions, evaluated by Function.map) and the explicit monodromy product."""
    from flycas.params import param_index
    from flycas.stability3d import minimal_rhs
    from flycas.states import poincare_to_minimal

    g = minimal_rhs(orbit.model_options, "vm")
    z, t, p = ca.SX.sym("z", 9), ca.SX.sym("t"), ca.SX.sym("p", g.size1_in(2))
    T = 1.0 / p[param_index("frequency_hz")]
    f = ca.Function("f9", [z, t, p], [g(z, t / T, p) / T])
    period = ca.Function("T", [p], [T])
    ode = PeriodicODE.forced(f, period, [f"z{i}" for i in range(9)], [f"p{i}" for i in range(g.size1_in(2))])
    tr = MultipleShooting(orbit.transcription["intervals"], orbit.transcription["steps"],
                          tuple(orbit.transcription["mesh"]))
    d = tr.discretise(ode, "vm")
    pv, Tv = orbit.params.to_vector(), orbit.params.period
    zs = [poincare_to_minimal(orbit.s0)]
    for k in range(d.N):
        zs.append(np.asarray(d.interval(zs[-1], d.mesh[k], d.dtau[k], pv, Tv)[0]).ravel())
    w = np.concatenate(zs[:-1]) / np.tile(ode.state_scale, d.N)  # the shooting unknowns (scaled starts)
    J = np.asarray(d.interval_jacobians(w, pv, Tv))
    return multipliers([J[:, 9 * k:9 * (k + 1)] for k in range(d.N)], "product").multipliers


def test_3d_multipliers_are_those_of_the_3d_map_on_the_orbits_mesh(descent_on_a_mesh):
    """full_model_multipliers of an orbit solved on a non-uniform mesh = the 3-D map on that mesh assembled by the
    engine's shooting (<= 1e-10); a fixed uniform 20 x 10 map (the former default) differs by far more; and the
    orbit's own (longitudinal) multipliers are among the 3-D ones, to round-off (the symmetric restriction of the
    3-D map is the orbit's discrete map)."""
    from flycas.stability3d import full_model_multipliers

    o = descent_on_a_mesh
    mu = full_model_multipliers(o, backend="vm").multipliers
    nu = _engine_3d_multipliers(o)
    gap = max(np.min(np.abs(nu - m)) for m in mu)
    uniform = full_model_multipliers(o, 20, 10, backend="vm").multipliers
    gap_uniform = max(np.min(np.abs(uniform - m)) for m in mu)
    gap_long = max(np.min(np.abs(mu - m)) for m in o.multipliers)
    print(f"3-D multipliers on the orbit's mesh vs the engine-assembled 3-D map there: {gap:.1e}; vs a uniform "
          f"20 x 10 map: {gap_uniform:.1e}; orbit's multipliers among the 3-D ones: {gap_long:.1e}")
    assert gap <= 1e-10
    assert gap_uniform > 1e-9
    assert gap_long <= 1e-12
    assert np.sum(np.abs(mu - 1.0) <= 1e-9) == 1
