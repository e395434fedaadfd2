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
:mod:`~flycas.periodic.orbit_continuation` (pseudo-arclength continuation), :mod:`~flycas.periodic.bifurcation` (test
functions), :mod:`~flycas.periodic.variational` (the orbit with its Floquet eigenfunction), :mod:`~flycas.periodic.curves`
(two-parameter curves, branch switching), :mod:`~flycas.periodic.session` (warm starts), :mod:`~flycas.periodic.guards`
(degenerate solutions), :mod:`~flycas.periodic.accuracy` (error estimates), :mod:`~flycas.periodic.mesh` (mesh
adaptation), :mod:`~flycas.periodic.events` (detection of bifurcations).

Equilibria, where AUTO, MatCont and BifurcationKit.jl start a study: their continuation with folds and Hopf points
(located to the Newton tolerance, with the first Lyapunov coefficient), and the branch of cycles born at a Hopf
point::

    from flycas.periodic import solve_equilibrium, continue_equilibria, cycles_from_hopf
    eq = solve_equilibrium(ode, {"a": 1.0, "b": 1.5}, guess=[1.0, 1.5])
    branch = continue_equilibria(ode, eq, "b", stop=3.0)          # EquilibriumBranch
    branch.hopf_points[0].value, branch.hopf_points[0].l1         # HopfPoint: 2.0, -0.5 (supercritical)
    cycles = cycles_from_hopf(ode, branch.hopf_points[0], stop=2.5)   # a Branch of PeriodicSolutions

Modules: :mod:`~flycas.periodic.equilibrium` (solve and the stability record),
:mod:`~flycas.periodic.equilibrium_forms` (exact derivatives of f), :mod:`~flycas.periodic.equilibrium_continuation`
(the branch, detection by counting eigenvalues), :mod:`~flycas.periodic.hopf` (Hopf points, the first Lyapunov
coefficient, the bialternate product), :mod:`~flycas.periodic.equilibrium_fold` (folds),
:mod:`~flycas.periodic.hopf_cycles` (branch switching at a Hopf point), :mod:`~flycas.periodic.examples` (Lorenz,
Brusselator, AUTO's finite-difference Brusselator).

Stability as a design goal (multiplier gradients; the largest mean of an average with max|mu| <= rho)::

    from flycas.periodic import multiplier_sensitivities, optimize_periodic
    s = multiplier_sensitivities(sol, ["mu"])                 # s.dmu, s.dabs (d|mu|), s.dmax_abs, s.clusters
    best = optimize_periodic(ode, params, ["mu"], {"mu": (0.0, 2.0)}, "mean_x2", radius=0.9)

Modules: :mod:`~flycas.periodic.multiplier_sensitivity` (exact d mu / d p),
:mod:`~flycas.periodic.stability_constraints` (max|mu| < rho as smooth inequalities),
:mod:`~flycas.periodic.design_nlp` (design NLPs with a stability constraint).
"""

from .bifurcation import Bifurcation
from .collocation import Collocation
from .orbit_continuation import Branch, ContinuationOptions, continuation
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
from .equilibrium import Equilibrium, solve_equilibrium
from .equilibrium_continuation import EquilibriumBranch, EquilibriumEvent, continue_equilibria
from .equilibrium_fold import FoldPoint, locate_fold
from .hopf import HopfPoint, locate_hopf, locate_hopf_from_orbit
from .hopf_cycles import cycle_from_hopf, cycles_from_hopf, hopf_cycle_guess
from .multiplier_sensitivity import MultiplierSensitivity, multiplier_sensitivities
from .stability_constraints import inside_circle, schur_conditions, stability_margins
from .design_nlp import PeriodicDesign, optimize_periodic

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
    "solve_equilibrium",
    "Equilibrium",
    "continue_equilibria",
    "EquilibriumBranch",
    "EquilibriumEvent",
    "locate_hopf",
    "locate_hopf_from_orbit",
    "HopfPoint",
    "locate_fold",
    "FoldPoint",
    "cycles_from_hopf",
    "cycle_from_hopf",
    "hopf_cycle_guess",
    "multiplier_sensitivities",
    "MultiplierSensitivity",
    "schur_conditions",
    "stability_margins",
    "inside_circle",
    "optimize_periodic",
    "PeriodicDesign",
]
