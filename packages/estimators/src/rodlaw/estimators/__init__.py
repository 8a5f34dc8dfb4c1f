"""rodlaw.estimators: constitutive-law estimators, pluggable through pluggy.

Each estimator is a scikit-learn regressor from curvature to moment with model selection by
cross-validation grouped by load case and the one-standard-error rule, a confidence band, and
``to_law()`` giving a :class:`rodlaw.rod.Law` for the forward rod. Built in: ``"sinusoidal"``
(the paper's basis), ``"polynomial"`` (Legendre/Chebyshev), ``"spline"`` and ``"ridge"``;
third-party distributions add more through the entry-point group ``rodlaw.estimators`` and the
``rodlaw_register_estimators(register)`` hook. Plugins load once, on first use of
:func:`available` or :func:`create`, never at import.

:func:`fit_named` and :func:`select` are the one fit-and-select service every command uses
(:mod:`rodlaw.estimators.service`: the defaults and the selection rules).

Nothing heavy is imported with the package: each name loads its module on first use, so
importing the registry does not load scikit-learn.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "from_samples": "base",
    "hookimpl": "hookspecs",
    "hookspec": "hookspecs",
    "FittedLaw": "law",
    "OddPolynomialLaw": "output_error",
    "OutputErrorFit": "output_error",
    "fit_output_error": "output_error",
    "FieldOutputErrorFit": "output_error_field",
    "OutputErrorConvergenceError": "output_error_field",
    "fit_output_error_field": "output_error_field",
    "PolynomialEstimator": "polynomial",
    "ENTRY_POINT_GROUP": "registry",
    "DuplicateEstimatorError": "registry",
    "EstimatorInfo": "registry",
    "PluginFailure": "registry",
    "PluginLoadError": "registry",
    "PluginWarning": "registry",
    "UnknownEstimatorError": "registry",
    "available": "registry",
    "create": "registry",
    "load_plugins": "registry",
    "plugin_errors": "registry",
    "register_plugin": "registry",
    "RidgeEstimator": "ridge",
    "SinusoidalEstimator": "sinusoidal",
    "SplineEstimator": "spline",
    "StiffnessFieldEstimator": "stiffness_field",
    "TensorLawEstimator": "tensor",
    "TypedStiffnessEstimator": "typed",
    "MAX_DESIGN_CONDITION": "stiffness_matrix",
    "MIN_JACKKNIFE_GROUPS": "stiffness_matrix",
    "StiffnessMatrixFit": "stiffness_matrix",
    "fit_stiffness_matrix": "stiffness_matrix",
    "stiffness_matrix_from_inverses": "stiffness_matrix",
    "CandidateLoad": "shape_identifiability",
    "ShapeIdentifiability": "shape_identifiability",
    "default_candidate_loads": "shape_identifiability",
    "identifiability_from_shapes": "shape_identifiability",
    "EstimatorWarning": "warnings",
    "ExtrapolationError": "warnings",
    "ExtrapolationWarning": "warnings",
    "NotMonotoneWarning": "warnings",
    "DEFAULT_CANDIDATES": "service",
    "DEFAULT_ODD": "service",
    "DEFAULT_RULE": "service",
    "FIELD_CANDIDATES": "service",
    "RULES": "service",
    "SCENE_CANDIDATES": "service",
    "SHARED_CV_RULE": "service",
    "shared_cv_scores": "service",
    "FitReport": "service",
    "fit_named": "service",
    "law_check": "service",
    "select": "service",
    "stiffness_at_zero": "service",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        value = getattr(module, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'rodlaw.estimators' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
