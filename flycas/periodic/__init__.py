"""flycas.periodic: periodic orbits of any CasADi ODE -- autonomous or forced -- and their Floquet multipliers.

A general engine that knows nothing of flies (the fly in :mod:`flycas.orbit` is one client of it).  A problem
(:class:`PeriodicODE`: what), a transcription (:class:`MultipleShooting`, :class:`Collocation`: how to discretise)
and a solver (:class:`Newton`, :class:`Ipopt`: how to solve) are independent, and every combination works::

    from flycas.periodic import PeriodicODE, solve_periodic, Collocation, Newton
    ode = PeriodicODE.autonomous(f, state_names=["x", "y"], param_names=["mu"])    # f: (x, p) -> dx/dt
    sol = solve_periodic(ode, params={"mu": 1.0}, guess=[2.0, 0.0], period=6.5,
                         transcription=Collocation(40, 4), solver=Newton())
    sol.success, sol.period, sol.x0, sol.multipliers, sol.sample(100)

Branches and bifurcations (pseudo-arclength continuation through folds; fold, period-doubling and Neimark-Sacker
points located to the arclength tolerance; period-2 branches; two-parameter curves of bifurcations)::

    from flycas.periodic import continuation, continue_bifurcation, switch_period_doubling
    branch = continuation(ode, sol, parameter="mu", stop=3.0, max_steps=200)
    branch.points, branch.bifurcations                      # PeriodicSolutions; Bifurcation(kind, value, ...)
    curve = continue_bifurcation(ode, branch.bifurcations[0], "nu", stop=1.0)    # the bifurcation in (mu, nu)

Modules: :mod:`~flycas.periodic.ode` (the ODE definition), :mod:`~flycas.periodic.transcription` (the interface of a
transcription), :mod:`~flycas.periodic.shooting`, :mod:`~flycas.periodic.collocation`, :mod:`~flycas.periodic.conditions`
(phase conditions, free parameters, extra conditions), :mod:`~flycas.periodic.system` (the square system),
:mod:`~flycas.periodic.solvers`, :mod:`~flycas.periodic.solve`, :mod:`~flycas.periodic.floquet` (multipliers by
periodic Schur decomposition), :mod:`~flycas.periodic.diagnostics` (Liouville's identity),
:mod:`~flycas.periodic.continuation` (pseudo-arclength continuation), :mod:`~flycas.periodic.bifurcation` (test
functions), :mod:`~flycas.periodic.variational` (the orbit with its Floquet eigenfunction), :mod:`~flycas.periodic.curves`
(two-parameter curves, branch switching), :mod:`~flycas.periodic.session` (warm starts), :mod:`~flycas.periodic.guards`
(degenerate solutions), :mod:`~flycas.periodic.accuracy` (error estimates), :mod:`~flycas.periodic.mesh` (mesh
adaptation), :mod:`~flycas.periodic.events` (detection of bifurcations).
"""

from .bifurcation import Bifurcation
from .collocation import Collocation
from .continuation import Branch, ContinuationOptions, continuation
from .curves import continue_bifurcation, doubled_ode, switch_period_doubling
from .conditions import IntegralPhase, PoincarePhase, with_entries
from .diagnostics import LiouvilleCheck, liouville_check
from .floquet import FloquetResult, monodromy, multipliers
from .ode import PeriodicODE
from .shooting import MultipleShooting
from .solve import PeriodicSolution, solution_from_unknowns, solve_periodic, transcription_from
from .solvers import Ipopt, Newton, solver_from
from .system import PeriodicSystem, discretisation, periodic_system
from .variational import eigen_ode, jordan_ode

__all__ = [
    "PeriodicODE",
    "solve_periodic",
    "PeriodicSolution",
    "MultipleShooting",
    "Collocation",
    "Newton",
    "Ipopt",
    "IntegralPhase",
    "PoincarePhase",
    "FloquetResult",
    "multipliers",
    "monodromy",
    "liouville_check",
    "LiouvilleCheck",
    "PeriodicSystem",
    "periodic_system",
    "discretisation",
    "transcription_from",
    "solution_from_unknowns",
    "solver_from",
    "with_entries",
    "continuation",
    "Branch",
    "ContinuationOptions",
    "Bifurcation",
    "continue_bifurcation",
    "switch_period_doubling",
    "doubled_ode",
    "eigen_ode",
    "jordan_ode",
]
