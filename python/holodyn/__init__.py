"""holodyn: manipulators on known surfaces — dynamics, constraint-space models
and the adaptive hybrid position/force law of S.-S. You (1996), computed in Rust.

>>> import holodyn as hd
>>> arm = hd.robots.puma560()
>>> arm.mass_matrix([0, 0.3, -0.2, 0, 0.4, 0]).shape
(6, 6)
"""

from ._holodyn import (
    ConvergenceError,
    HolodynError,
    Model,
    SingularError,
    Simulation,
    __version__,
)
from . import robots

__all__ = [
    "Model",
    "Simulation",
    "robots",
    "HolodynError",
    "SingularError",
    "ConvergenceError",
    "__version__",
]
