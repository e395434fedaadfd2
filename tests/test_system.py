"""The square periodic system's numeric interface (:mod:`flycas.periodic.system`) on small solved orbits.

What the solvers and the continuation rely on besides F itself: the chord iteration's residual and given matrix
(the exact F whatever the matrix; the matrix placed in dF/du's sparsity), FJ's Jacobian mapped into the Newton
Jacobian's nonzeros (against the Newton Jacobian and central differences of F), the unknown vector rebuilt from its
y-space point (with the running sums of an integral condition), the inputs' copies and round trips, and the sizes
the inputs are checked against.  The eigen extension's twist and gauge reference are judged by the analytic
Neimark-Sacker curve of tests/test_continuation.py, which the scan runs with this file.
"""

import json
import math
import pickle

import casadi as ca
import numpy as np
import pytest

from flycas.periodic import Collocation, MultipleShooting, Newton, PeriodicODE, PoincarePhase, solve_periodic
from flycas.periodic.system import INPUT_NAMES, SystemInputs

BACKEND = "vm"


def _vdp(state_scale=None, param_scale=None) -> PeriodicODE:
    """Van der Pol, x'' - mu (1 - x^2) x' + x = 0, with the mean of x^2 as an average (an integral condition)."""
    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
    g = ca.Function("avg", [x, mu], [x[0] ** 2])
    return PeriodicODE.autonomous(f, ["x", "y"], ["mu"], averages=g, average_names=["x2"], state_scale=state_scale,
                                  param_scale=param_scale)


def _guess(n=48):
    t = 2 * np.pi * np.arange(n) / n
    return np.c_[2 * np.cos(t), -2 * np.sin(t)]


@pytest.fixture(scope="module", params=["shooting", "collocation"])
def solved(request):
    """Van der Pol at mu = 1 on both transcriptions (coarse: the interface, not the accuracy, is under test)."""
    tr = MultipleShooting(12, 6) if request.param == "shooting" else Collocation(16, 3, adapt=False)
    sol = solve_periodic(_vdp(), {"mu": 1.0}, guess=_guess(), period=6.66, transcription=tr, solver=Newton(),
                         backend=BACKEND)
    assert sol.success, sol.message
    return sol


@pytest.fixture(scope="module")
def with_free():
    """mu free with the mean of x^2 as its condition: a system with globals and running sums (ni > 0); mu's unknown
    scaled by 10 (the unknown is mu / 10), so that a scale applied the wrong way shows."""
    sol = solve_periodic(_vdp(param_scale=[10.0]), {"mu": 1.0}, guess=_guess(), period=6.66,
                         transcription=MultipleShooting(12, 6),
                         solver=Newton(), free=["mu"], conditions={"x2": 2.0}, backend=BACKEND)
    assert sol.success, sol.message
    return sol


def _dense(fn_out):
    return np.asarray(ca.DM(fn_out).full(), dtype=float)


# --- the chord iteration's functions ---------------------------------------------------------------------------
def test_the_chord_residual_is_the_exact_F_whatever_the_given_matrix(solved):
    """F_given_jac(u, inputs, J_nz) = F(u, inputs) at the solution and off it, for any J_nz (the matrix only steers
    the iteration: the root is F's)."""
    system, inputs = solved.system, solved.inputs
    residual, jac = system.given_jacobian_fns()
    assert residual.name_in() == [*INPUT_NAMES, "J_nz"] and jac.name_out() == ["jac", "F"]
    rng = np.random.default_rng(1)
    nnz = system.jacobian_sparsity.nnz()
    for u in (solved.unknowns, solved.unknowns + 1e-3 * rng.standard_normal(system.nu)):
        F = _dense(system.residual_fn()(u, *inputs.args())).ravel()
        for jnz in (np.zeros(nnz), rng.standard_normal(nnz)):
            assert np.array_equal(_dense(residual(u, *inputs.args(), jnz)).ravel(), F)
            J, F2 = jac(u, *inputs.args(), jnz)
            assert np.array_equal(_dense(F2).ravel(), F)
            assert J.sparsity() == system.jacobian_sparsity and np.array_equal(np.asarray(J.nonzeros()), jnz)


def test_the_newton_jacobian_is_dF_du_by_central_differences(solved):
    """newton_jacobian's first output against central differences of F (step 1e-6 on unknowns of order 1:
    truncation ~1e-12 x F''' and round-off ~1e-16 / 1e-6, so 1e-7 relative to the largest entry)."""
    system, inputs, u = solved.system, solved.inputs, solved.unknowns
    J, F = system.newton_jacobian()(u, *inputs.args())
    J = _dense(J)
    assert J.shape == (system.nu, system.nu)
    assert np.array_equal(_dense(F).ravel(), _dense(system.residual_fn()(u, *inputs.args())).ravel())
    h, fd = 1e-6, np.empty_like(J)
    for k in range(system.nu):
        e = np.zeros(system.nu)
        e[k] = h
        fd[:, k] = (_dense(system.residual_fn()(u + e, *inputs.args())).ravel()
                    - _dense(system.residual_fn()(u - e, *inputs.args())).ravel()) / (2 * h)
    assert np.max(np.abs(J - fd)) <= 1e-7 * np.max(np.abs(J)), np.max(np.abs(J - fd))


def test_FJ_nonzeros_map_onto_the_newton_jacobian(solved, with_free):
    """jacobian_nz_from_fj(FJ's Jacobian nonzeros) are newton_jacobian's nonzeros, entry for entry (the chord
    iteration reuses the solution's FJ instead of evaluating dF/du again); a second call uses the cached map."""
    for sol in (solved, with_free):
        system, inputs, u = sol.system, sol.inputs, sol.unknowns
        e = np.zeros(system.ode.n_p)
        _, Jaug, _ = system.FJ(u, *inputs.args(), e)
        assert Jaug.size1() == system.nu and Jaug.size2() >= system.nu
        want = np.asarray(system.newton_jacobian()(u, *inputs.args())[0].nonzeros())
        for _ in range(2):
            got = system.jacobian_nz_from_fj(np.asarray(Jaug.nonzeros()))
            assert got.shape == want.shape
            assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want)), np.max(np.abs(got - want))


def test_every_newton_entry_is_one_of_FJs_once(solved, with_free):
    """Each nonzero of dF/du's sparsity is mapped to its own entry of FJ's Jacobian (the chord iteration reads dF/du
    from FJ: distinct entries, none missing), for both transcriptions, with and without globals."""
    for sol in (solved, with_free):
        system = sol.system
        nnz_fj = system.FJ.sparsity_out(1).nnz()
        marked = np.arange(1, nnz_fj + 1, dtype=float)  # every FJ entry distinct and non-zero
        got = system.jacobian_nz_from_fj(marked)
        assert len(got) == system.jacobian_sparsity.nnz() and np.all(got > 0)
        assert len(np.unique(got)) == len(got)


# --- unknowns, y-space points, inputs ---------------------------------------------------------------------------
def test_the_unknowns_are_rebuilt_from_their_y_space_point(solved, with_free):
    """from_y(y_of(u)) = u: the globals copied to every interval and the running sums of the integral condition
    recomputed from the states (with_free has mu free and the mean of x^2 as its condition)."""
    for sol in (solved, with_free):
        system, u = sol.system, np.asarray(sol.unknowns, dtype=float)
        y = system.y_of(u)
        assert len(y) == system.nw + system.ng
        back = system.from_y(y, sol.inputs)
        assert back.shape == u.shape
        assert np.max(np.abs(back - u)) <= 1e-9 * max(1.0, np.max(np.abs(u))), np.max(np.abs(back - u))
    system = with_free.system
    assert system.ni > 0 and system.ng == 2  # the period and mu
    w, Ts, z = system.split(with_free.unknowns)
    assert Ts * with_free.inputs.T_scale == pytest.approx(with_free.period, rel=1e-12)
    assert z[0] == pytest.approx(with_free.params["mu"], rel=1e-12)


def test_inputs_replace_copies_every_field_but_the_named_ones(solved):
    """replace(**kw) changes exactly the named fields and keeps the others (the same arrays)."""
    inputs = solved.inputs
    mesh = np.linspace(0.0, 1.0, len(inputs.mesh)) ** 1.5
    new = inputs.replace(mesh=mesh, T_scale=2.5)
    assert isinstance(new, SystemInputs) and new is not inputs
    assert np.array_equal(new.mesh, mesh) and new.T_scale == 2.5
    for name in ("p", "target", "ref", "qref", "tangent", "predictor"):
        assert getattr(new, name) is getattr(inputs, name), name
    assert inputs.T_scale != 2.5 and not np.array_equal(inputs.mesh, mesh)  # the original is untouched
    with pytest.raises(TypeError):
        inputs.replace(mesh_=mesh)


def test_inputs_round_trip_through_json_and_pickle(solved):
    """to_dict is JSON (lists and a float) and from_dict restores every field exactly; pickling too."""
    inputs = solved.inputs.replace(T_scale=np.float64(1.25))
    d = json.loads(json.dumps(inputs.to_dict()))
    assert set(d) == {"p", "target", "ref", "qref", "T_scale", "tangent", "predictor", "mesh"}
    assert type(d["T_scale"]) is float and d["T_scale"] == 1.25
    assert all(isinstance(d[k], list) for k in d if k != "T_scale")
    back = SystemInputs.from_dict(d)
    for a, b in zip(back.args(), inputs.args()):
        assert np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    assert type(back.T_scale) is float and all(isinstance(v, np.ndarray) for v in back.args() if v is not back.T_scale)
    assert back.args()[0].dtype == float
    again = pickle.loads(pickle.dumps(inputs))
    assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(again.args(), inputs.args()))


def test_inputs_are_floats_in_and_out_whatever_the_dtype_given():
    """Integer arrays (a hand-written file, a caller's np.arange) come back from from_dict and go out of to_dict
    as floats: the system's Functions take float inputs, and a JSON file reads the same whichever way it was
    written."""
    ints = SystemInputs(np.array([1]), np.array([2, 3]), np.zeros(0, dtype=int), np.zeros(0, dtype=int), 1,
                        np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.arange(3))
    d = ints.to_dict()
    assert all(type(x) is float for k, v in d.items() if k != "T_scale" for x in v) and type(d["T_scale"]) is float
    back = SystemInputs.from_dict({"p": [1], "target": [2, 3], "ref": [], "qref": [], "T_scale": 1, "tangent": [],
                                   "predictor": [], "mesh": [0, 1, 2]})
    assert all(v.dtype == np.float64 for v in back.args() if isinstance(v, np.ndarray))
    assert type(back.T_scale) is float and np.array_equal(back.mesh, [0.0, 1.0, 2.0])


def test_inputs_of_the_wrong_size_are_refused_naming_the_input(solved):
    """system.inputs checks each input's size against the system and names the input, its size and the size
    expected."""
    system, good = solved.system, solved.inputs
    ok = system.inputs(good.p, good.target, good.ref, good.qref, good.T_scale, good.tangent, good.predictor, good.mesh)
    assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(ok.args(), good.args()))
    with pytest.raises(AssertionError, match=rf"system input p: 2 values for {system.ode.n_p}"):
        system.inputs([1.0, 2.0], good.target, good.ref, mesh=good.mesh)
    with pytest.raises(AssertionError, match=rf"system input mesh: 3 values for {system.N + 1}"):
        system.inputs(good.p, good.target, good.ref, mesh=[0.0, 0.5, 1.0])
    with pytest.raises(AssertionError, match=rf"system input target: 1 values for {len(system.cond_names)}"):
        system.inputs(good.p, [1.0], good.ref, mesh=good.mesh)
    with pytest.raises(AssertionError, match=rf"system input ref: 2 values for {system.n_ref}"):
        system.inputs(good.p, good.target, [1.0, 2.0], mesh=good.mesh)
    uniform = system.inputs(good.p, good.target, good.ref)
    assert np.allclose(uniform.mesh, np.linspace(0.0, 1.0, system.N + 1), rtol=0, atol=1e-15)


def test_an_orbit_system_has_no_eigen_reference(solved):
    """eigen_reference is empty for a system without the eigen extension (its gauge has nothing to refer to)."""
    assert solved.system.extension is None and solved.system.eigen_reference(solved.w).size == 0
    assert solved.system.n_qref == 0 and math.isfinite(solved.residual)


def test_a_forced_orbit_has_no_phase_reference():
    """A forced orbit's phase is fixed by the forcing: no phase condition, an empty phase reference (the input
    the system expects has size 0), and the orbit of x' = -x + cos(2 pi t) is the analytic one."""
    x, t, p = ca.SX.sym("x"), ca.SX.sym("t"), ca.SX.sym("p", 0)
    ode = PeriodicODE.forced(ca.Function("lin", [x, t, p], [-x + ca.cos(2 * math.pi * t)]), 1.0)
    sol = solve_periodic(ode, {}, transcription=MultipleShooting(10, 10), solver=Newton(), backend=BACKEND)
    assert sol.success, sol.message
    system = sol.system
    assert system.phase is None and system.n_ref == 0
    ref = system.phase_reference(sol.w, sol.param_vector, 1.0, sol.inputs.mesh)
    assert isinstance(ref, np.ndarray) and ref.shape == (0,)
    w = 2 * math.pi  # x(t) = (cos w t + w sin w t) / (1 + w^2)
    assert abs(sol.x0[0] - 1 / (1 + w ** 2)) <= 1e-6


# --- the Poincare phase condition -------------------------------------------------------------------------------
@pytest.mark.parametrize("state_scale", [None, (2.0, 5.0)], ids=["unscaled", "scaled"])
def test_a_poincare_phase_starts_the_orbit_on_the_reference_section(state_scale):
    """PoincarePhase: (x(0) - x_r) . f(x_r) = 0 in scaled states, x_r the reference orbit's x(0).  Solved again
    from a guess a tenth of a period later with that orbit as reference, the orbit starts on the section through
    the reference's start, which the discrete orbit crosses there and nowhere near: at x_r itself, to the solves'
    tolerance (1e-7 for Newton's 1e-10 residual); with state scales (2, 5) too, so that a scale applied the wrong
    way moves the section."""
    ode, tr = _vdp(state_scale), MultipleShooting(12, 6)
    # a reference start off the axes: x . f(x) = mu (1 - x^2) y^2 is not 0 there, so the section through x_r does
    # not also pass through the origin (as it does for a start on the x-axis, where x_r . f(x_r) = 0)
    ref = solve_periodic(ode, {"mu": 1.0}, guess=np.roll(_guess(), -5, axis=0), period=6.66, transcription=tr,
                         solver=Newton(), phase=PoincarePhase(), backend=BACKEND)
    assert ref.success, ref.message
    xr = ref.evaluate([0.0])[0]
    assert abs(xr[1]) > 0.5 and abs(abs(xr[0]) - 1) > 0.2, xr
    later = ref.evaluate(np.arange(48) / 48 + 0.1)
    sol = solve_periodic(ode, {"mu": 1.0}, guess=later, period=ref.period, transcription=tr, solver=Newton(),
                         phase=PoincarePhase(), reference=ref, backend=BACKEND)
    assert sol.success, sol.message
    x0 = sol.evaluate([0.0])[0]
    assert np.max(np.abs(later[0] - xr)) > 0.5  # the guess starts far from the section
    assert np.max(np.abs(x0 - xr)) <= 1e-7, (x0, xr)
