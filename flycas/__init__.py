"""flycas: flight dynamics of a model fly (Noest & Wang, J. Fluid Mech. 2018) written symbolically in CasADi.

Public API
----------
FlyParams, Morphology, WingKinematics, Aerodynamics   parameters (model fly defaults)
FlyModel, ModelOptions                                 the symbolic model, exported casadi Functions
simulate, tethered_force, perturbation_experiment      forward flight, the tethered fly, figure 2(a-c)
PeriodicProblem, Condition, MultipleShooting,
Collocation, Ipopt, Newton, solve_orbit, PeriodicOrbit periodic orbits, trim and Floquet multipliers
full_model_multipliers                                 3-D (lateral) multipliers at a longitudinal orbit
optimize_hinge, optimize_design, continue_optimum      direct NLPs over design parameters
continue_orbit                                         branches of periodic flight and their bifurcations
SweepSpec, run_sweep                                   parameter sweeps (any executor, resumable)
ReducedModel, h_star_formula, scan_hinge               the two-mass model of section 3.2
compile_function, export_c                             C code generation
PaperKinematics, FourierKinematics,
load_measured_kinematics                               wing-kinematics families (issue 18)
WangCoefficients, DickinsonCoefficients,
ExpressionCoefficients                                 force-coefficient models
BodyAero, Surface                                      body drag and attached surfaces
scale_params, check_plausibility                       geometric scaling, validity warnings
orbit_multiplier_sensitivities, pareto_front           multiplier gradients; design for stability (issue 30)
"""

from .version import __version__  # noqa: E402
from .errors import FlycasError  # noqa: E402
from .params import Aerodynamics, FlyParams, Morphology, WingKinematics, symbolic_vector  # noqa: E402
from .model import FlyModel, ModelOptions  # noqa: E402
from .free_flight import perturbation_experiment, simulate, tethered_force  # noqa: E402
from .orbit import (Collocation, Condition, Ipopt, MultipleShooting, Newton, PeriodicOrbit,  # noqa: E402
                    PeriodicProblem, solve_orbit)
from .stability3d import full_model_multipliers  # noqa: E402
from .optimize import continue_optimum, optimize_design, optimize_hinge, pareto_front  # noqa: E402
from .sweep import SweepSpec, run_sweep  # noqa: E402
from .continuing import continue_orbit  # noqa: E402
from .reduced import ReducedModel, h_star_formula, scan_hinge  # noqa: E402
from .backend import compile_function  # noqa: E402
from .export import export_c  # noqa: E402
from .kinematics_families import FourierKinematics, PaperKinematics  # noqa: E402
from .measured_kinematics import load_measured_kinematics  # noqa: E402
from .coefficients import DickinsonCoefficients, ExpressionCoefficients, WangCoefficients  # noqa: E402
from .body_aero import BodyAero, Surface  # noqa: E402
from .scaling import scale_params  # noqa: E402
from .plausibility import check_plausibility  # noqa: E402
from .stability_design import orbit_multiplier_sensitivities  # noqa: E402

__all__ = [
    "__version__",
    "FlycasError",
    "FlyParams",
    "Morphology",
    "WingKinematics",
    "Aerodynamics",
    "symbolic_vector",
    "FlyModel",
    "ModelOptions",
    "simulate",
    "tethered_force",
    "perturbation_experiment",
    "PeriodicProblem",
    "Condition",
    "MultipleShooting",
    "Collocation",
    "Ipopt",
    "Newton",
    "PeriodicOrbit",
    "solve_orbit",
    "full_model_multipliers",
    "optimize_hinge",
    "optimize_design",
    "continue_optimum",
    "continue_orbit",
    "SweepSpec",
    "run_sweep",
    "ReducedModel",
    "h_star_formula",
    "scan_hinge",
    "compile_function",
    "export_c",
    "PaperKinematics",
    "FourierKinematics",
    "load_measured_kinematics",
    "WangCoefficients",
    "DickinsonCoefficients",
    "ExpressionCoefficients",
    "BodyAero",
    "Surface",
    "scale_params",
    "check_plausibility",
    "orbit_multiplier_sensitivities",
    "pareto_front",
]
