"""The forward rod model: tip loads to shape.

:func:`~rodlaw.rod.forward.rod.solve_forward` (the dispatcher, with :class:`Rod`) picks the
smallest model and the cheapest formulation; the formulations are the closed-form elastica
(:mod:`.elastica`), shooting from the free end in the plane (:mod:`.planar`) and in 3-D
(:mod:`.spatial`), and Chebyshev collocation (:mod:`.collocation`). Shared pieces (laws, their
fast inverses, input checks) live one level up in :mod:`rodlaw.rod`.
"""

from .collocation import CollocationError, MomentLimitError, solve_collocation
from .elastica import elastica_shape, elastica_tip
from .planar import PlanarSolution, ShootingError, solve_planar
from .rod import Rod, RodSolution, planar_model, solve_forward
from .sensitivity import SensitivitySolution, planar_sensitivity
from .spatial import SpatialSolution, solve_spatial

__all__ = [
    "CollocationError",
    "MomentLimitError",
    "PlanarSolution",
    "Rod",
    "RodSolution",
    "SensitivitySolution",
    "ShootingError",
    "SpatialSolution",
    "elastica_shape",
    "elastica_tip",
    "planar_model",
    "planar_sensitivity",
    "solve_collocation",
    "solve_forward",
    "solve_planar",
    "solve_spatial",
]
