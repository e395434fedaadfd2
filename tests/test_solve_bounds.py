"""Bounds on free parameters and the period (``solve_periodic(bounds=...)``): IPOPT enforces them on every
interval's copy of the unknown, in the unknowns' scaled units; a solution of either solver outside them is reported
as failed, naming the bound; bad bounds are refused naming the key.

Van der Pol with mu free and the period as its condition: T(mu) increases with mu (T(1) = 6.663, T(2) = 7.630), so
T = 7 needs a mu in (1, 2), and bounds below 1 exclude it.
"""

import casadi as ca
import numpy as np
import pytest

from flycas.errors import FlycasError
from flycas.periodic import Ipopt, MultipleShooting, Newton, PeriodicODE, solve_periodic

BACKEND = "vm"
TR = MultipleShooting(16, 8)


def _vdp(param_scale=None) -> PeriodicODE:
    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    f = ca.Function("vdp", [x, mu], [ca.vertcat(x[1], mu * (1 - x[0] ** 2) * x[1] - x[0])])
    return PeriodicODE.autonomous(f, ["x", "y"], ["mu"], param_scale=param_scale)


def _solve(ode, solver, bounds, conditions=None, free=("mu",)):
    return solve_periodic(ode, {"mu": 1.0}, guess=[2.0, 0.0], period=6.66, transcription=TR, solver=solver,
                          free=list(free), conditions={"period": 7.0} if conditions is None else conditions,
                          bounds=bounds, backend=BACKEND)


@pytest.fixture(scope="module")
def free_mu():
    """The unbounded solution, the reference for the bounded ones."""
    sol = _solve(_vdp(), Newton(), None)
    assert sol.success and 1.0 < sol.params["mu"] < 2.0 and abs(sol.period - 7.0) <= 1e-9, sol.message
    return sol


@pytest.mark.parametrize("param_scale", [None, [10.0]], ids=["unscaled", "mu scaled by 10"])
def test_bounds_that_contain_the_solution_let_ipopt_find_it(free_mu, param_scale):
    """Tight bounds (mu* -+ 0.02) around the solution, in physical units whatever the parameter's scale: IPOPT
    meets the condition inside them, at the unbounded solution (to its tolerance)."""
    mu = free_mu.params["mu"]
    sol = _solve(_vdp(param_scale), Ipopt(), {"mu": (mu - 0.02, mu + 0.02), "period": (6.5, 7.5)})
    assert sol.success, sol.message
    assert abs(sol.params["mu"] - mu) <= 1e-6 and abs(sol.period - 7.0) <= 1e-7


@pytest.mark.parametrize("solver", [Newton(), Ipopt()], ids=["newton", "ipopt"])
def test_a_solution_outside_its_bounds_is_a_failure_naming_the_bound(solver):
    """mu in (0.5, 1): Newton finds the orbit outside the bound and the check afterwards fails it, naming mu and the
    bound; IPOPT, held inside the bound, cannot meet the condition and says the problem is infeasible."""
    sol = _solve(_vdp(), solver, {"mu": (0.5, 1.0)})
    assert not sol.success
    if isinstance(solver, Ipopt):
        assert sol.params["mu"] <= 1.0 + 1e-8 and sol.status == "Infeasible_Problem_Detected", sol.message
    else:
        assert sol.params["mu"] > 1.0 and "mu" in sol.message and "bound" in sol.message, sol.message


def test_the_period_bound_applies_to_an_autonomous_orbit(free_mu):
    """bounds on 'period' (7.5, 8.0) exclude T = 7: the solution is not a success (the period is bounded on every
    interval's copy; IPOPT cannot reach the condition inside)."""
    sol = _solve(_vdp(), Ipopt(), {"period": (7.5, 8.0)})
    assert not sol.success and sol.period >= 7.5 - 1e-8, (sol.period, sol.message)


@pytest.mark.parametrize("bounds, free, message", [
    ({"mu": (2.0, 1.0)}, ("mu",), r"bounds\['mu'\] = \(2.0, 1.0\): expected lo < hi"),
    ({"mu": (1.0, 1.0)}, ("mu",), r"bounds\['mu'\] = \(1.0, 1.0\): expected lo < hi"),
    ({"mu": (0.5, 2.0)}, (), r"bounds given for 'mu', which is not free \(free: none\)"),
])
def test_bad_bounds_are_refused_naming_the_key(bounds, free, message):
    """lo >= hi, or a bound on a parameter that is not free, is refused before the solve."""
    with pytest.raises(FlycasError, match=message):
        _solve(_vdp(), Ipopt(), bounds, conditions={} if not free else None, free=free)


def test_a_forced_period_cannot_be_bounded():
    """A forced orbit's period is the forcing's, not an unknown: a bound on it is refused."""
    x, t, p = ca.SX.sym("x"), ca.SX.sym("t"), ca.SX.sym("p", 0)
    ode = PeriodicODE.forced(ca.Function("lin", [x, t, p], [-x + ca.cos(2 * np.pi * t)]), 1.0)
    with pytest.raises(FlycasError, match="the period of a forced ODE is not an unknown"):
        solve_periodic(ode, {}, transcription=TR, solver=Ipopt(), bounds={"period": (0.5, 2.0)}, backend=BACKEND)
