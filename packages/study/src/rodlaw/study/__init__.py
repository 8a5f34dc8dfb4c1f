"""rodlaw.study: scenes, the validation pipeline and the ``rodlaw`` command.

>>> from rodlaw.study import load_scene, run_study
>>> scene = load_scene("paper")                  # a built-in name or a TOML path
>>> result = run_study(scene, out="rodlaw-out/paper", render=False)   # doctest: +SKIP
>>> result.metrics["estimators"]["sinusoidal"]["stiffness_at_zero"]    # doctest: +SKIP

The steps, as functions over frozen dataclasses::

    cal = calibrate(scene)                  # Calibration: equilibria, measured shapes, inverses
    fits = fit(cal, scene)                  # Fits: every estimator's FitReport and law
    val = validate(fits, scene)             # Validation: predictions against the lattice
    truth = ground_truth(cal, fits)         # GroundTruth: the inverse against the sections
    metrics = to_metrics(cal, fits, val, truth)   # metrics.json, with the selection

Importing the package stays light (numpy and the standard library): the lattice, rod,
estimators and viz packages are imported by the steps that use them.
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module that defines it, imported on first use (PEP 562), so that the
#: ``rodlaw`` command's entry point (``rodlaw.study._entry``) starts before numpy loads and a
#: Ctrl-C while it starts is an exit 130, not a traceback.
_LAZY = {
    "Calibration": "pipeline",
    "CalibrationShapeError": "pipeline",
    "Fits": "pipeline",
    "GroundTruth": "pipeline",
    "LatticeSpec": "scene",
    "Library": "library",
    "LibraryError": "library",
    "PooledTypes": "library",
    "LoadSpec": "scene",
    "Measured": "pipeline",
    "MeasurementSpec": "scene",
    "Scene": "scene",
    "SceneError": "scene",
    "Study": "pipeline",
    "StudyConvergenceError": "pipeline",
    "StudyResult": "pipeline",
    "Timer": "pipeline",
    "Validation": "pipeline",
    "calibrate": "pipeline",
    "compute_study": "pipeline",
    "fit": "pipeline",
    "ground_truth": "pipeline",
    "load_library": "library",
    "load_scene": "scene",
    "pool_fits": "library",
    "pool_joint": "library",
    "pool_types": "library",
    "predict_holdout": "library",
    "run_sequence": "library",
    "main": "cli",
    "run_study": "pipeline",
    "select_estimator": "pipeline",
    "to_metrics": "pipeline",
    "validate": "pipeline",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
