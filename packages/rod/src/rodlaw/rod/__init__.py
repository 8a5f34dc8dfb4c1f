"""rodlaw.rod: the static Kirchhoff rod, forward (loads to shape) and inverse (shape to samples).

The layout follows the two directions:

``rodlaw.rod.forward``
    :func:`solve_forward` picks the smallest model the tip wrench needs (planar about a2 or
    a1, or 3-D) and the cheapest formulation that applies (closed-form elastica, shooting
    from the free end, or Chebyshev collocation for laws that are not invertible); the
    result says which.
``rodlaw.rod.inverse``
    :func:`invert_shape` turns a measured centerline (and section frames) under known tip
    loads into curvature-moment samples per deformation mode (:class:`LawSamples`), with the
    curvature methods of one static table (``rodlaw.rod.inverse.curvature.METHODS``);
    :func:`clamp_frame` first moves a shape given in any frame into the clamp frame.
shared (this level)
    the laws (``laws``; laws that vary along s in ``fields``), their limit moment (the first
    maximum of a kinkable law, ``limits``), their fast scalar inverses (``fastlaw``) and the
    input checks and warning class (``_checks``).

Every public name is importable from ``rodlaw.rod`` itself.
"""

from ._checks import RodWarning, vector3
from .fields import (
    FieldPiece,
    PiecewiseField,
    PiecewiseLaw,
    SeparableLaw,
    SplineField,
    is_field_law,
)
from .forward import (
    CollocationError,
    MomentLimitError,
    PlanarSolution,
    Rod,
    RodSolution,
    SensitivitySolution,
    ShootingError,
    SpatialSolution,
    elastica_shape,
    elastica_tip,
    planar_model,
    planar_sensitivity,
    solve_collocation,
    solve_forward,
    solve_planar,
    solve_spatial,
)
from .inverse import (
    ClampFrame,
    InverseResult,
    LawSamples,
    TangentEstimate,
    clamp_frame,
    estimate_clamp_tangent,
    invert_shape,
    rotation_to_x,
)
from .laws import Law, LinearLaw, NotInvertibleError, TabulatedLaw, check_law
from .limits import LimitMoment, limit_moment, section_limits

__all__ = [
    "ClampFrame",
    "CollocationError",
    "FieldPiece",
    "InverseResult",
    "Law",
    "LawSamples",
    "LimitMoment",
    "LinearLaw",
    "MomentLimitError",
    "NotInvertibleError",
    "PiecewiseField",
    "PiecewiseLaw",
    "PlanarSolution",
    "Rod",
    "RodSolution",
    "RodWarning",
    "SensitivitySolution",
    "SeparableLaw",
    "ShootingError",
    "SpatialSolution",
    "SplineField",
    "TabulatedLaw",
    "TangentEstimate",
    "check_law",
    "clamp_frame",
    "elastica_shape",
    "elastica_tip",
    "estimate_clamp_tangent",
    "invert_shape",
    "is_field_law",
    "limit_moment",
    "planar_model",
    "planar_sensitivity",
    "rotation_to_x",
    "section_limits",
    "solve_collocation",
    "solve_forward",
    "solve_planar",
    "solve_spatial",
    "vector3",
]
