"""rodlaw.study: scenes, the validation pipeline and the ``rodlaw`` command.

>>> from rodlaw.study import load_scene, run_study
>>> scene = load_scene("paper")                  # a built-in name or a TOML path
>>> result = run_study(scene, out="rodlaw-out/paper", render=False)   # doctest: +SKIP
>>> result.metrics["estimators"]["sinusoidal"]["stiffness_at_zero"]    # doctest: +SKIP

Importing the package stays light (numpy and the standard library): the lattice, rod,
estimators and viz packages are imported by the steps that use them.
"""

from __future__ import annotations

from .cli import main
from .pipeline import CalibrationShapeError, StudyConvergenceError, StudyResult, run_study
from .scene import LatticeSpec, LoadSpec, MeasurementSpec, Scene, SceneError, load_scene

__all__ = [
    "CalibrationShapeError",
    "LatticeSpec",
    "LoadSpec",
    "MeasurementSpec",
    "Scene",
    "SceneError",
    "StudyConvergenceError",
    "StudyResult",
    "load_scene",
    "main",
    "run_study",
]
