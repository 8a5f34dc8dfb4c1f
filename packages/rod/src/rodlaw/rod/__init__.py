"""rodlaw.rod: the static Kirchhoff rod (partial: laws, the planar forward solver, the elastica).

Not implemented yet (issue 3 continues): the 3-D forward solver, the second (BVP/energy)
formulation, the inverse (``invert_shape``) and ``rodlaw rod``.
"""

from .elastica import elastica_shape, elastica_tip
from .laws import Law, LinearLaw, NotInvertibleError, TabulatedLaw, check_law
from .planar import PlanarSolution, RodWarning, solve_planar
from .rod import Rod, RodSolution, solve_forward

__all__ = [
    "Law",
    "LinearLaw",
    "NotInvertibleError",
    "PlanarSolution",
    "Rod",
    "RodSolution",
    "RodWarning",
    "TabulatedLaw",
    "check_law",
    "elastica_shape",
    "elastica_tip",
    "solve_forward",
    "solve_planar",
]
