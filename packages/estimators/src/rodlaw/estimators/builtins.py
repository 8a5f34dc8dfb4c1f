"""rodlaw's built-in estimators, registered as a plugin through the public hook.

The registry registers this module first (source ``"built-in"``), through the same
:func:`~rodlaw.estimators.hookspecs.rodlaw_register_estimators` hook that third-party
plugins implement. The estimator modules are imported when the hook runs, not when
this module is imported, so importing the registry stays cheap.
"""

from __future__ import annotations

from rodlaw.estimators.hookspecs import RegisterEstimator, hookimpl

__all__ = ["PLUGIN_NAME", "rodlaw_register_estimators"]

PLUGIN_NAME = "built-in"
"""Plugin name (and source) of the built-in estimators in the registry."""


@hookimpl
def rodlaw_register_estimators(register: RegisterEstimator) -> None:
    """Register ``sinusoidal``, ``polynomial``, ``spline``, ``ridge`` (homogeneous laws
    Q(kappa)) and ``stiffness-field``, ``typed``, ``tensor`` (laws psi(kappa, s) that vary
    along s: X = (kappa, s))."""
    from rodlaw.estimators.polynomial import PolynomialEstimator
    from rodlaw.estimators.ridge import RidgeEstimator
    from rodlaw.estimators.sinusoidal import SinusoidalEstimator
    from rodlaw.estimators.spline import SplineEstimator
    from rodlaw.estimators.stiffness_field import StiffnessFieldEstimator
    from rodlaw.estimators.tensor import TensorLawEstimator
    from rodlaw.estimators.typed import TypedStiffnessEstimator

    register("sinusoidal", SinusoidalEstimator,
             description="sinusoidal-basis expansion (the paper's), basis scaled to the data")
    register("polynomial", PolynomialEstimator,
             description="orthogonal polynomial basis (Legendre/Chebyshev) on the scaled domain")
    register("spline", SplineEstimator,
             description="regression/smoothing spline with knots chosen from the data")
    register("ridge", RidgeEstimator,
             description="rich basis with the ridge penalty chosen by cross-validation")
    register("stiffness-field", StiffnessFieldEstimator,
             description="per-cell stiffness field EI(s) x kappa, roughness penalty chosen by "
                         "grouped CV + 1-SE (X = kappa, s)")
    register("typed", TypedStiffnessEstimator,
             description="one stiffness per cell type (a sequence), pooled over the cells of "
                         "each type (X = kappa, s)")
    register("tensor", TensorLawEstimator,
             description="general psi(kappa, s): B-splines in s times odd Legendre in kappa, "
                         "sizes by grouped CV + 1-SE (X = kappa, s)")
