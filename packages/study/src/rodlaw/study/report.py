"""The study's output folder: metrics.json, report.md, the measured shapes, VTK files, charts
and renders.

The folder is staged (:class:`~rodlaw.study.staging.Staging`: built beside its final place and
renamed into it whole, so a failed run leaves a previous result untouched). Fixed names
(DESIGN.md): ``metrics.json``, ``report.md`` (:func:`~rodlaw.study.report_md.render_report`),
``shape-calibration-<i>.csv`` (each measured calibration centerline, columns s, x, y, z: the
file ``rodlaw estimate`` reads), ``law.png``, ``centerline-<i>.png`` (drawn by the chart helper,
:mod:`rodlaw.study.chart_helper`), ``lattice-<calibration|validation>-<i>.vtu`` and ``.png``,
``rod-<estimator>-<i>.vtu``, ``stiffness-profile.png`` (EI(s) of each estimator, for a
lattice with a ``profile`` or ``sequence``), and ``psi-heatmap.png`` (the tensor law
psi(kappa, s), for a scene that fits it); loads are numbered from 1 in scene order.

This module writes them (:class:`StudyOutput`, :func:`write_outputs`) and re-exports the names
of the three modules it was split into.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable, Collection
from pathlib import Path
from typing import Any

import numpy as np

from rodlaw.core import json_ready, json_text

from .chart_helper import (
    ChartWorker,
    TabulatedFit,
    centerline_job,
    centerline_jobs,
    draw,
    heatmap_job,
    law_job,
    profile_job,
    serve,
    tabulate,
)
from .report_md import STIFFNESS_TARGET, VALIDATION_TARGET, render_report
from .staging import Staging

__all__ = ["STIFFNESS_TARGET", "VALIDATION_TARGET", "ChartWorker", "Staging", "StudyOutput",
           "TabulatedFit", "centerline_jobs", "draw", "law_job", "profile_job", "render_report",
           "serve", "tabulate", "write_outputs"]

log = logging.getLogger("rodlaw.study")


def _law_jobs(cal: Any, estimators: dict[str, Any], tmp: Path
              ) -> list[tuple[str, dict[str, Any]]]:
    """The law chart, and the heat map of psi(kappa, s) where the scene fits the tensor law:
    both need only the calibration and the fitted estimators (``Fits.estimators``)."""
    heatmap = heatmap_job(cal, estimators, tmp)
    return [law_job(cal, estimators, tmp), *([heatmap] if heatmap is not None else [])]


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


class StudyOutput:
    """The output of one study: the chart helper (started at once, so it imports matplotlib
    while the study computes) and the staging folder; a context manager that discards the
    staging folder when the study fails and closes the helper either way.

    Parameters
    ----------
    render : bool
        Also render the lattices to PNG.
    """

    def __init__(self, *, render: bool) -> None:
        self.render = bool(render)
        self.charts = ChartWorker()
        self.staging: Staging | None = None
        self.law_chart_submitted = False
        self.centerlines_submitted: set[int] = set()  # validation loads charted already

    @property
    def final(self) -> Path:
        """The output folder (after :meth:`stage`)."""
        assert self.staging is not None, "stage() the output folder first"
        return self.staging.final

    def __enter__(self) -> StudyOutput:
        return self

    def __exit__(self, kind: Any, *_: Any) -> None:
        try:
            if kind is not None and self.staging is not None:
                self.staging.discard()
        finally:
            self.charts.close()

    def stage(self, final: Path) -> None:
        """Start the temporary folder beside ``final`` (checked by the caller)."""
        self.staging = Staging(final)

    def law_chart(self, cal: Any, estimators: dict[str, Any]) -> None:
        """Submit the law chart (and the heat map of psi(kappa, s)) to the helper, if one runs
        (else they are drawn on writing): ``estimators`` as ``Fits.estimators``, given as
        soon as they are fitted (:func:`~rodlaw.study.pipeline.fit`'s ``on_fitted``)."""
        if self.charts.info["process"] and self.staging is not None:
            self.charts.submit(_law_jobs(cal, estimators, self.staging.tmp))
            self.law_chart_submitted = True

    def centerline_chart(self, scene_name: str, i: int, sc: tuple[np.ndarray, np.ndarray],
                         predictions: dict[str, Any], best_ei: float, uniform: Any) -> None:
        """Submit the centerline chart of validation load ``i`` to the helper, if one runs
        (else drawn on writing), as soon as that load is validated (the arguments of
        :func:`~rodlaw.study.chart_helper.centerline_job`; the pipeline's ``on_load``)."""
        if self.charts.info["process"] and self.staging is not None:
            job = centerline_job(scene_name, i, sc, predictions, best_ei, uniform,
                                 self.staging.tmp)
            if job is not None:
                self.charts.submit([job])
            self.centerlines_submitted.add(i)

    def write(self, study: Any, *, timer: Any, progress: Callable[[str], None],
              t_start: float) -> tuple[list[str], dict[str, Any]]:
        """:func:`write_outputs` into the staging folder, and move it into place."""
        assert self.staging is not None, "stage() the output folder first"
        return write_outputs(study, self.staging, render=self.render, timer=timer,
                             progress=progress, t_start=t_start, charts=self.charts,
                             law_chart_submitted=self.law_chart_submitted,
                             centerlines_submitted=frozenset(self.centerlines_submitted))


def write_outputs(study: Any, staging: Staging, *, render: bool, timer: Any,
                  progress: Callable[[str], None], t_start: float,
                  charts: ChartWorker | None = None, law_chart_submitted: bool = False,
                  centerlines_submitted: Collection[int] = ()
                  ) -> tuple[list[str], dict[str, Any]]:
    """Write the output files of a study into ``staging`` and move it into place.

    Parameters
    ----------
    study : rodlaw.study.pipeline.Study
        Every step's result and the metrics.
    staging : Staging
        The temporary folder (the law chart may already be in it); discarded on failure.
    render : bool
        Also render the lattices to PNG.
    timer : callable
        The study's step timer (``with timer("step"): ...``).
    progress : callable
        Progress messages.
    t_start : float
        ``time.perf_counter()`` at the start of the study (for the total).
    charts : ChartWorker, optional
        The chart helper started with the study (default: draw in this process).
    law_chart_submitted : bool
        The law chart was submitted already (while the study validated).
    centerlines_submitted : collection of int
        The validation loads whose centerline chart was submitted already.

    Returns
    -------
    files : list of str
        Names of the files written.
    metrics : dict
        The metrics as written to ``metrics.json`` (NaN as None).
    """
    charts = charts if charts is not None else ChartWorker(enabled=False)
    try:
        progress(f"[6/6] writing {staging.final}: VTK, charts"
                 + (", renders" if render else " (no renders)") + ", metrics, report")
        metrics = _write_all(study, staging.tmp, render=render, timer=timer, t_start=t_start,
                             charts=charts, law_chart_submitted=law_chart_submitted,
                             centerlines_submitted=centerlines_submitted)
        files = staging.commit()
    except BaseException:
        staging.discard()
        raise
    return files, metrics


def _write_all(study: Any, tmp: Path, *, render: bool, timer: Any, t_start: float,
               charts: ChartWorker, law_chart_submitted: bool,
               centerlines_submitted: Collection[int]) -> dict[str, Any]:
    from rodlaw.viz import write_shape_csv, write_vtk

    metrics = study.metrics
    cal, val = study.calibration, study.validation
    with timer("vtk"):
        for i, m in enumerate(cal.measured):
            write_shape_csv(tmp / f"shape-calibration-{i + 1}.csv", m.s, m.points)
        for i, eq in enumerate(cal.equilibria):
            write_vtk(eq, tmp / f"lattice-calibration-{i + 1}.vtu")
        for i, eq in enumerate(val.equilibria):
            write_vtk(eq, tmp / f"lattice-validation-{i + 1}.vtu")
        for name, sols in val.predictions.items():  # the fitted estimators only
            for i, sol in enumerate(sols):
                if sol is not None:
                    write_vtk(sol, tmp / f"rod-{_safe(name)}-{i + 1}.vtu")
    with timer("charts"):
        if not law_chart_submitted:
            charts.submit(_law_jobs(cal, study.fits.estimators, tmp))
        charts.submit(centerline_jobs(study, tmp, skip=centerlines_submitted))  # drawn by
        # the helper while this renders
        profile = profile_job(study, tmp)  # EI(s): a lattice that varies along s only
        if profile is not None:
            charts.submit([profile])
    if render:
        with timer("renders"):
            _renders(study, tmp)
    with timer("charts"):
        charts.wait()
    timings = dict(timer.seconds)
    timings["total"] = time.perf_counter() - t_start
    metrics["timings"] = {k: float(v) for k, v in timings.items()}
    metrics["charts"] = dict(charts.info)
    metrics["rendered"] = bool(render)
    clean = json_ready(metrics)
    (tmp / "metrics.json").write_text(json_text(clean, indent=1) + "\n", encoding="utf-8")
    (tmp / "report.md").write_text(render_report(clean, rendered=render), encoding="utf-8")
    return clean


def _renders(study: Any, tmp: Path) -> None:
    from rodlaw.viz import render_png

    view = "side" if study.scene.planar else "iso"
    selected = study.metrics["selected"]["estimator"]  # None: every candidate excluded
    for i, eq in enumerate(study.calibration.equilibria):
        render_png(eq, tmp / f"lattice-calibration-{i + 1}.png", view=view,
                   title=f"calibration load {i + 1}")
    for i, eq in enumerate(study.validation.equilibria):
        sols = study.validation.predictions_of(selected) if selected is not None else None
        sol = sols[i] if sols else None
        render_png(eq, tmp / f"lattice-validation-{i + 1}.png", view=view, rod=sol,
                   title=f"validation load {i + 1}" + (f" with the {selected} prediction"
                                                       if sol is not None else ""))
