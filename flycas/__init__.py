"""flycas: flight dynamics of a model fly (Noest & Wang, J. Fluid Mech. 2018) written symbolically in CasADi.

Public API
----------
FlyParams, Morphology, WingKinematics, Aerodynamics   parameters (model fly defaults)
FlyModel, ModelOptions                                 the symbolic model, exported casadi Functions
simulate, tethered_force                               forward flight and the tethered fly
"""

__version__ = "0.1.0"

from .errors import FlycasError  # noqa: E402
from .params import Aerodynamics, FlyParams, Morphology, WingKinematics, symbolic_vector  # noqa: E402
from .model import FlyModel, ModelOptions  # noqa: E402
from .simulate import simulate, tethered_force  # noqa: E402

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
]
