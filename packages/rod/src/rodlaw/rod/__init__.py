"""rodlaw.rod: the static Kirchhoff rod, forward (loads to shape) and inverse (shape to samples).

Forward: :func:`solve_forward` picks the smallest model the tip wrench needs (planar about a2
or a1, or 3-D) and the cheapest formulation that applies (closed-form elastica, shooting from
the free end, or Chebyshev collocation for laws that are not invertible); the result says
which. Inverse: :func:`invert_shape` turns a measured centerline (and section frames) under
known tip loads into curvature-moment samples per deformation mode (:class:`LawSamples`).
"""

from ._checks import vector3
from .collocation import CollocationError, solve_collocation
from .elastica import elastica_shape, elastica_tip
from .inverse import InverseResult, LawSamples, invert_shape
from .laws import Law, LinearLaw, NotInvertibleError, TabulatedLaw, check_law
from .planar import PlanarSolution, RodWarning, ShootingError, solve_planar
from .rod import Rod, RodSolution, planar_model, solve_forward
from .spatial import SpatialSolution, solve_spatial

__all__ = [
    "CollocationError",
    "InverseResult",
    "Law",
    "LawSamples",
    "LinearLaw",
    "NotInvertibleError",
    "PlanarSolution",
    "Rod",
    "RodSolution",
    "RodWarning",
    "ShootingError",
    "SpatialSolution",
    "TabulatedLaw",
    "check_law",
    "elastica_shape",
    "elastica_tip",
    "invert_shape",
    "planar_model",
    "solve_collocation",
    "solve_forward",
    "solve_planar",
    "solve_spatial",
    "vector3",
]
