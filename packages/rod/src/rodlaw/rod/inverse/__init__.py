"""The inverse rod model: a measured shape under known tip loads to law samples.

:func:`~rodlaw.rod.inverse.shape.invert_shape` turns a centerline (and section frames) into
curvature-moment samples per deformation mode; the curvature comes from one of the methods of
the static table :data:`rodlaw.rod.inverse.curvature.METHODS` (regularized fits on the chord
angles, and the paper's filters of :mod:`.filtering`). :mod:`.clamp` puts a shape given in any
frame into the clamp frame the inverse expects.
"""

from .clamp import ClampFrame, TangentEstimate, clamp_frame, estimate_clamp_tangent, rotation_to_x
from .shape import InverseResult, LawSamples, invert_shape

__all__ = [
    "ClampFrame",
    "InverseResult",
    "LawSamples",
    "TangentEstimate",
    "clamp_frame",
    "estimate_clamp_tangent",
    "invert_shape",
    "rotation_to_x",
]
