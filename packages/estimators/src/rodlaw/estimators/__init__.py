"""rodlaw.estimators: constitutive-law estimators, pluggable through pluggy.

Each estimator is a scikit-learn regressor from curvature to moment with model selection by
cross-validation grouped by load case and the one-standard-error rule, a confidence band, and
``to_law()`` giving a :class:`rodlaw.rod.Law` for the forward rod. Built in: ``"sinusoidal"``
(the paper's basis), ``"polynomial"`` (Legendre/Chebyshev), ``"spline"`` and ``"ridge"``;
third-party distributions add more through the entry-point group ``rodlaw.estimators`` and the
``rodlaw_register_estimators(register)`` hook. Plugins load once, on first use of
:func:`available` or :func:`create`, never at import.
"""

from .base import from_samples
from .hookspecs import hookimpl, hookspec
from .law import FittedLaw
from .output_error import OddPolynomialLaw, OutputErrorFit, fit_output_error
from .polynomial import PolynomialEstimator
from .registry import (
    ENTRY_POINT_GROUP,
    DuplicateEstimatorError,
    EstimatorInfo,
    PluginFailure,
    PluginLoadError,
    PluginWarning,
    UnknownEstimatorError,
    available,
    create,
    load_plugins,
    plugin_errors,
    register_plugin,
)
from .ridge import RidgeEstimator
from .sinusoidal import SinusoidalEstimator
from .spline import SplineEstimator
from .warnings import EstimatorWarning, ExtrapolationError, ExtrapolationWarning, NotMonotoneWarning

__all__ = [
    "ENTRY_POINT_GROUP",
    "DuplicateEstimatorError",
    "EstimatorInfo",
    "EstimatorWarning",
    "ExtrapolationError",
    "ExtrapolationWarning",
    "FittedLaw",
    "NotMonotoneWarning",
    "OddPolynomialLaw",
    "OutputErrorFit",
    "PluginFailure",
    "PluginLoadError",
    "PluginWarning",
    "PolynomialEstimator",
    "RidgeEstimator",
    "SinusoidalEstimator",
    "SplineEstimator",
    "UnknownEstimatorError",
    "available",
    "create",
    "fit_output_error",
    "from_samples",
    "hookimpl",
    "hookspec",
    "load_plugins",
    "plugin_errors",
    "register_plugin",
]
