"""The chart helper: the study's charts drawn in a helper process from plain data.

Importing matplotlib and drawing the two charts take about as long as the rest of a study
without renders, so a helper process (:class:`ChartWorker`, a fresh interpreter running
``from rodlaw.study.chart_helper import serve; serve()``) is started when the study starts,
imports matplotlib on another core while the study computes, and draws the charts from plain
data (numpy arrays; the fitted laws as dense tables, :class:`TabulatedFit`; the jobs of
:func:`law_job` and :func:`centerline_jobs`). It reads one pickled job list on stdin and
answers one JSON line on stdout; its failure is the study's failure. Where no helper can be
started (or ``RODLAW_CHARTS_IN_PROCESS=1``) the charts are drawn in this process.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import pickle
import queue
import subprocess
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PSI_HEATMAP_ESTIMATORS", "ChartWorker", "TabulatedField", "TabulatedFit",
           "centerline_job", "centerline_jobs", "draw", "heatmap_job", "law_job", "profile_job",
           "serve", "tabulate", "tabulate_field"]

log = logging.getLogger("rodlaw.study")

_BAND_LEVEL = 0.95
_GRID = 2001
_TIMEOUT = 300.0
#: The estimators whose law psi(kappa, s) the study draws as a heat map, ``psi-heatmap.png``
#: (the general one: a law both nonlinear and non-homogeneous; the separable laws' EI(s) is
#: their stiffness-profile chart), when the scene fits one.
PSI_HEATMAP_ESTIMATORS = ("tensor",)
_FIELD_GRID = (241, 161)  # nodes of the tabulated psi(kappa, s) along s and along kappa


@dataclass(frozen=True)
class TabulatedFit:
    """A fitted estimator as the law chart sees it, tabulated on a dense curvature grid.

    Attributes
    ----------
    kappa : ndarray of shape (m,)
        Increasing curvature grid (1/length), wider than the chart.
    moment : ndarray of shape (m,)
        ``est.predict(kappa)`` (force x length).
    lower, upper : ndarray of shape (m,) or None
        ``est.predict_band(kappa, 0.95)``; None when the estimator gives no band.
    domain_ : (float, float)
        The fitted range.
    selection_ : str
        How the complexity was chosen (shown in the legend).
    """

    kappa: np.ndarray
    moment: np.ndarray
    lower: np.ndarray | None
    upper: np.ndarray | None
    domain_: tuple[float, float]
    selection_: str

    def predict(self, kappa: Any) -> np.ndarray:
        """Moment at ``kappa`` (linear interpolation in the table)."""
        return np.interp(np.asarray(kappa, dtype=float), self.kappa, self.moment)

    def predict_band(self, kappa: Any, level: float = _BAND_LEVEL
                     ) -> tuple[np.ndarray, np.ndarray]:
        """The 95% band at ``kappa`` (the only level tabulated)."""
        if self.lower is None or self.upper is None:
            raise ValueError("this estimator gives no confidence band")
        if abs(level - _BAND_LEVEL) > 1e-12:
            raise ValueError(f"only the {_BAND_LEVEL:g} band is tabulated, got level={level}")
        k = np.asarray(kappa, dtype=float)
        return np.interp(k, self.kappa, self.lower), np.interp(k, self.kappa, self.upper)


def tabulate(est: Any, lo: float, hi: float) -> TabulatedFit:
    """Tabulate a fitted one-column estimator on ``[lo, hi]`` (include the chart's margins)."""
    k = np.linspace(lo, hi, _GRID)
    q = np.asarray(est.predict(k), dtype=float)
    d = np.ravel(np.asarray(est.domain_, dtype=float))
    outside = (k < d[0]) | (k > d[1])
    if outside.any() and callable(getattr(est, "to_law", None)):  # as the rod continues it
        with warnings.catch_warnings():  # (a kink just beyond the data is kept by the law)
            warnings.simplefilter("ignore")
            try:
                law = est.to_law(warn=False)
                q = np.where(outside, np.asarray(law.moment(k), dtype=float), q)
            except (ValueError, TypeError, RuntimeError):
                pass
    lower = upper = None
    if callable(getattr(est, "predict_band", None)):
        try:
            lower, upper = (np.asarray(b, dtype=float) for b in est.predict_band(k, level=0.95))
        except ValueError:
            lower = upper = None
    return TabulatedFit(k, q, lower, upper, (float(d[0]), float(d[1])),
                        str(getattr(est, "selection_", "")))


@dataclass(frozen=True)
class TabulatedField:
    """A law along s as the heat map sees it: psi(kappa, s) tabulated on a grid.

    Attributes
    ----------
    kappa : ndarray of shape (m,)
        Increasing curvatures (1/length).
    s : ndarray of shape (n,)
        Increasing arc lengths (length).
    table : ndarray of shape (m, n)
        ``psi(kappa_i, s_j)`` (force x length).
    """

    kappa: np.ndarray
    s: np.ndarray
    table: np.ndarray
    homogeneous = False  # a law along s (rodlaw.rod.is_field_law)

    def moment(self, kappa: Any, s: Any) -> np.ndarray:
        """psi at ``(kappa, s)`` (bilinear in the table, clamped to it), shape of the inputs
        broadcast."""
        k, sv = np.broadcast_arrays(np.asarray(kappa, dtype=float), np.asarray(s, dtype=float))
        i = np.clip(np.searchsorted(self.kappa, k, side="right") - 1, 0, self.kappa.size - 2)
        j = np.clip(np.searchsorted(self.s, sv, side="right") - 1, 0, self.s.size - 2)
        u = np.clip((k - self.kappa[i]) / (self.kappa[i + 1] - self.kappa[i]), 0.0, 1.0)
        v = np.clip((sv - self.s[j]) / (self.s[j + 1] - self.s[j]), 0.0, 1.0)
        t = self.table
        return ((1 - u) * ((1 - v) * t[i, j] + v * t[i, j + 1])
                + u * ((1 - v) * t[i + 1, j] + v * t[i + 1, j + 1]))


def tabulate_field(est: Any, s_range: tuple[float, float], kappa_range: tuple[float, float],
                   nodes: tuple[int, int] = _FIELD_GRID) -> TabulatedField:
    """Tabulate a fitted estimator of X = (kappa, s) on a grid of ``nodes`` (along s, along
    kappa) over the two ranges."""
    s = np.linspace(*s_range, nodes[0])
    k = np.linspace(*kappa_range, nodes[1])
    kk, ss = np.meshgrid(k, s, indexing="ij")
    q = np.asarray(est.predict(np.column_stack([kk.ravel(), ss.ravel()])), dtype=float)
    return TabulatedField(k, s, q.reshape(kk.shape))


def draw(jobs: Sequence[tuple[str, dict[str, Any]]], *, clear: bool = True) -> list[str]:
    """Draw chart jobs ``("law" | "centerline" | "profile" | "heatmap", kwargs of law_chart /
    centerline_chart / stiffness_profile_chart / law_heatmap_chart)``.

    ``clear`` frees each figure at once (the helper process, which exits after its few charts,
    skips it: 0.02 s a chart).
    """
    from rodlaw.viz import (
        centerline_chart,
        law_chart,
        law_heatmap_chart,
        stiffness_profile_chart,
    )

    charts = {"law": law_chart, "centerline": centerline_chart,
              "profile": stiffness_profile_chart, "heatmap": law_heatmap_chart}
    written = []
    for kind, kwargs in jobs:
        fn = charts[kind]
        fig = fn(**kwargs)
        if clear:
            with contextlib.suppress(Exception):
                fig.clear()
        written.append(str(kwargs["path"]))
    return written


def _warm_up() -> None:
    """Import what the charts use and draw a small figure with text (loads the fonts).

    Not scipy: the study's rod predictions are solved at the lattice's stations, so the
    centerline chart compares them station by station without interpolating
    (:func:`rodlaw.viz.centerline_error`); scipy.interpolate, about as slow to import as
    matplotlib, loads only for a chart that needs it.
    """
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    import rodlaw.viz.charts  # noqa: F401

    fig = Figure(figsize=(2, 2), dpi=50, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1], label=r"$\kappa$ warm-up")
    ax.legend()
    ax.set_xlabel("x")
    fig.savefig(io.BytesIO(), format="png")


def _draw_batch(jobs: Sequence[tuple[str, dict[str, Any]]],
                children: list[tuple[int, int, str]]) -> list[str]:  # pragma: no cover
    """Draw a batch of chart jobs in the helper: the first here, each other one in a forked
    child (matplotlib already loaded), which the batches that follow do not wait for.

    The study sends its last charts (one per validation load) as one batch after the
    validation, then waits for them: drawn side by side on the cores the study no longer
    uses. Without ``os.fork`` (or for one job) all are drawn here. The children's files and
    failures are collected by :func:`_reap`.
    """
    jobs = list(jobs)
    if len(jobs) < 2 or not hasattr(os, "fork") or (os.cpu_count() or 1) < 2:
        return draw(jobs, clear=False)
    for job in jobs[1:]:
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: draw, report a failure on the pipe, exit at once
            os.close(read)
            code = 0
            try:
                draw([job], clear=False)
            except BaseException as exc:
                os.write(write, (f"{type(exc).__name__}: {exc}\n"
                                 f"{traceback.format_exc()}").encode("utf-8", "replace"))
                code = 1
            os.close(write)
            os._exit(code)
        os.close(write)
        children.append((pid, read, str(job[1]["path"])))
    return draw(jobs[:1], clear=False)


def _reap(children: list[tuple[int, int, str]]) -> list[str]:  # pragma: no cover
    """Wait for the forked chart children; their files, or RuntimeError naming a failure."""
    files, errors = [], []
    for pid, read, path in children:
        with os.fdopen(read, "rb") as fh:
            message = fh.read().decode("utf-8", "replace")
        _, status = os.waitpid(pid, 0)
        if status == 0:
            files.append(path)
        else:
            errors.append(message or f"{path}: the drawing process ended with status {status}")
    children.clear()
    if errors:
        raise RuntimeError("; ".join(errors))
    return files


def serve(*, exit_process: bool = True) -> None:  # pragma: no cover - the helper process
    """The helper process: import matplotlib, read the jobs, draw them, report in JSON.

    With ``exit_process`` it then ends the process at once (``os._exit``): the charts are
    written and closed, the reply flushed, and the interpreter's teardown with matplotlib
    loaded (0.1 s) would only delay the study, which waits for the helper to exit.
    """
    start = time.perf_counter()
    try:
        _warm_up()  # matplotlib, fonts and the first draw, while the study computes
        ready = time.perf_counter() - start
        files: list[str] = []
        children: list[tuple[int, int, str]] = []
        drawing = 0.0
        while True:  # one pickled job list per message, until the study closes stdin
            try:
                jobs = pickle.load(sys.stdin.buffer)
            except EOFError:
                break
            t0 = time.perf_counter()
            files += _draw_batch(jobs, children)
            drawing += time.perf_counter() - t0
        t0 = time.perf_counter()
        files += _reap(children)
        drawing += time.perf_counter() - t0
        reply = {"ok": True, "files": files, "import_seconds": ready,
                 "draw_seconds": drawing}
    except BaseException as exc:  # reported to the study, which raises
        reply = {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                 "traceback": traceback.format_exc()}
    sys.stdout.write(json.dumps(reply) + "\n")
    sys.stdout.flush()
    if exit_process:
        sys.stderr.flush()
        os._exit(0)


class ChartWorker:
    """The helper process (started at once), or in-process drawing when it cannot start."""

    def __init__(self, enabled: bool = True) -> None:
        self.proc: subprocess.Popen[bytes] | None = None
        self.info: dict[str, Any] = {"process": False}
        self._files: list[str] = []
        self._writer: threading.Thread | None = None
        if not enabled or os.environ.get("RODLAW_CHARTS_IN_PROCESS"):
            return
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", "from rodlaw.study.chart_helper import serve; serve()"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            self.info["process"] = True
        except OSError as exc:
            log.info("charts drawn in this process (no helper process: %s)", exc)

    def submit(self, jobs: list[tuple[str, dict[str, Any]]]) -> None:
        """Send jobs to the helper, which draws them as they come (without one: draw now)."""
        if self.proc is None:
            self._files += draw(jobs)
            return
        if self._writer is None:  # one writer thread: the helper may still be importing
            stdin = self.proc.stdin
            assert stdin is not None
            self._queue: queue.Queue[bytes | None] = queue.Queue()

            def write() -> None:
                try:
                    while (data := self._queue.get()) is not None:
                        stdin.write(data)
                        stdin.flush()
                    stdin.close()
                except OSError as exc:  # the helper died: its reply (or exit code) says why
                    log.debug("chart helper stdin: %s", exc)

            self._writer = threading.Thread(target=write, name="rodlaw-charts", daemon=True)
            self._writer.start()
        self._queue.put(pickle.dumps(jobs))

    def wait(self) -> list[str]:
        """Wait for the helper's charts; raises RuntimeError if drawing failed."""
        if self.proc is None:
            return self._files
        proc, self.proc = self.proc, None
        if self._writer is not None:
            self._queue.put(None)  # the writer closes stdin: the helper finishes
            self._writer.join(timeout=_TIMEOUT)
            proc.stdin = None  # closed by the writer thread
        try:
            out, err = proc.communicate(timeout=_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise RuntimeError(f"the chart helper process took longer than {_TIMEOUT:g} s"
                               ) from None
        try:
            reply = json.loads(out.decode("utf-8", "replace").strip().splitlines()[-1])
        except (IndexError, ValueError):
            reply = {"ok": False, "error": f"exit code {proc.returncode}",
                     "traceback": err.decode("utf-8", "replace")[-4000:]}
        if not reply.get("ok"):
            raise RuntimeError(f"drawing the charts failed: {reply.get('error')}\n"
                               f"{reply.get('traceback', '')}")
        self.info.update({k: reply[k] for k in ("import_seconds", "draw_seconds")})
        return list(reply["files"])

    def close(self) -> None:
        """Stop the helper if it is still running (e.g. the study failed)."""
        if self.proc is None:
            return
        proc, self.proc = self.proc, None
        with contextlib.suppress(OSError):
            proc.kill()
        if self._writer is not None:
            self._queue.put(None)
            self._writer.join(timeout=10)
            proc.stdin = None  # owned by the writer thread
        with contextlib.suppress(Exception):
            proc.communicate(timeout=10)


# ----------------------------------------------------------------------------- jobs
def law_job(cal: Any, estimators: dict[str, Any], tmp: Path) -> tuple[str, dict[str, Any]]:
    """The law chart as plain data (a :class:`~rodlaw.study.pipeline.Calibration` and the
    fitted estimators by name and axis, ``Fits.estimators``: known before the selection, so
    the chart can be drawn while the study selects and validates)."""
    primary = cal.primary
    axis_name = "a2" if primary == "bend2" else "a1"
    samples = {f"calibration {i + 1}": (np.asarray(inv.axes[primary].kappa, dtype=float),
                                         np.asarray(inv.axes[primary].moment, dtype=float))
               for i, inv in enumerate(cal.inverses) if primary in inv.axes}
    # a law along s (X = (kappa, s)) has no single curve: the stiffness-profile chart shows it
    ests = {name: by_axis[primary] for name, by_axis in estimators.items()
            if tuple(getattr(by_axis[primary], "columns", ())) != ("kappa", "s")}
    ks = np.concatenate([k for k, _ in samples.values()])
    doms = np.array([np.ravel(e.domain_)[:2] for e in ests.values()] or [[ks.min(), ks.max()]],
                    dtype=float)
    lo, hi = min(ks.min(), doms[:, 0].min()), max(ks.max(), doms[:, 1].max())
    pad = 0.5 * max(hi - lo, 1e-12)  # the chart extends 0.15 of the width on each side
    tables = {name: tabulate(est, lo - pad, hi + pad) for name, est in ests.items()}
    job: dict[str, Any] = {
        "samples": samples, "estimators": tables, "path": str((tmp / "law.png").resolve()),
        "title": f"{cal.scene.name}: bending law about {axis_name}, estimated from "
                 f"{len(samples)} calibration shape(s)"}
    curve = cal.reference.get("section_law_curve") or {}
    if len(curve.get("kappa") or []) >= 2:  # a nonlinear lattice: its own section law
        job["reference_curve"] = (np.asarray(curve["kappa"], dtype=float),
                                  np.asarray(curve["moment"], dtype=float))
        job["reference_label"] = ("lattice's interior section law" + (
            f" (limit moment {curve['limit_moment']:.4g})" if curve.get("limit_moment")
            else ""))
    return ("law", job)


def centerline_jobs(study: Any, tmp: Path, skip: Collection[int] = ()
                    ) -> list[tuple[str, dict[str, Any]]]:
    """One centerline chart per validation load (but the loads ``skip``), as plain data."""
    val = study.validation
    jobs = [centerline_job(study.scene.name, i, sc, {n: p[i] for n, p in val.predictions.items()},
                           val.baselines[i]["best_uniform"]["EI"], val.uniform[i], tmp)
            for i, sc in enumerate(val.centerlines) if i not in skip]
    return [job for job in jobs if job is not None]


def centerline_job(scene_name: str, i: int, sc: tuple[np.ndarray, np.ndarray],
                   predictions: Mapping[str, Any], best_ei: float, uniform: Any, tmp: Path
                   ) -> tuple[str, dict[str, Any]] | None:
    """The centerline chart of validation load ``i`` (0-based) as plain data: the lattice's
    centerline ``sc = (s, points)``, each estimator's prediction (None: failed), and the best
    uniform law's (EI ``best_ei``, its prediction ``uniform`` or None). Known as soon as that
    load is validated (:func:`~rodlaw.study.pipeline.validate`'s ``on_load``). None: every
    prediction failed (the tables say why)."""
    s, c = sc
    rods = {name: (np.asarray(sol.s), np.asarray(sol.positions))
            for name, sol in predictions.items() if sol is not None}
    if uniform is not None:
        rods[f"uniform EI={best_ei:.5g} (best)"] = (np.asarray(uniform.s),
                                                     np.asarray(uniform.positions))
    if not rods:
        return None
    return ("centerline", {
        "lattice_stations": (np.asarray(s), np.asarray(c)), "rod_solutions": rods,
        "path": str((tmp / f"centerline-{i + 1}.png").resolve()),
        "title": f"{scene_name}: validation load {i + 1}, lattice (dots) against "
                 "the rod predictions"})


def profile_job(study: Any, tmp: Path) -> tuple[str, dict[str, Any]] | None:
    """The chart of EI(s), ``stiffness-profile.png``, as plain data: each estimator's
    ``stiffness_profile`` against the reference ``EI_interior_homogeneous * profile`` (the
    homogeneous lattice's interior section law times each cell's factor; and the lattice's
    section law per cut where the metrics have it, with the spread of the calibration loads'
    secants as error bars). None: the scene's lattice does not vary
    along s (no ``reference.profile``) or no estimator has a profile."""
    metrics = study.metrics
    ref = metrics.get("reference", {})
    profiles = {name: e["stiffness_profile"] for name, e in metrics["estimators"].items()
                if e.get("stiffness_profile")}
    if ref.get("profile") is None or not profiles:
        return None
    factors = np.asarray(ref["profile"], dtype=float)
    edges = np.linspace(0.0, float(study.calibration.length), factors.size + 1)
    ei = float(ref.get("EI_interior_homogeneous", ref["EI_interior"]))
    reference = {"s": 0.5 * (edges[:-1] + edges[1:]), "EI": ei * factors}
    section_law = _per_cut(ref.get("section_law_per_cut"))
    return ("profile", {
        "profiles": profiles, "reference": reference, "section_law": section_law,
        "selected": metrics.get("selected", {}).get("estimator"),
        "path": str((tmp / "stiffness-profile.png").resolve()),
        "title": f"{study.scene.name}: EI(s) per estimator (bands shaded) against the "
                 f"homogeneous lattice's EI_interior = {ei:.5g} x the profile (dashed)"
                 + ("; dots: the lattice's section law per cut" if section_law else "")})


def _per_cut(cuts: dict[str, Any] | None) -> dict[str, np.ndarray] | None:
    """The section law per cut as the EI(s) chart draws it: the cuts that some calibration
    load bends (a finite EI_cut), with the spread of their loads' secants where it is finite.
    None: not in the metrics, or no cut is bent."""
    if not cuts:
        return None
    s = np.asarray(cuts["s"], dtype=float)
    ei = np.asarray([np.nan if v is None else v for v in cuts["EI"]], dtype=float)
    ok = np.isfinite(ei)
    if not np.any(ok):
        return None
    out = {"s": s[ok], "EI": ei[ok]}
    spread = cuts.get("spread")
    if spread is not None:
        band = np.asarray([[np.nan if v is None else v for v in row] for row in spread],
                          dtype=float)[ok]
        if band.shape == (int(np.sum(ok)), 2) and np.all(np.isfinite(band)):
            out["band"] = band
    return out


def heatmap_job(cal: Any, estimators: dict[str, Any], tmp: Path
                ) -> tuple[str, dict[str, Any]] | None:
    """The heat map of psi(kappa, s), ``psi-heatmap.png``, as plain data (a
    :class:`~rodlaw.study.pipeline.Calibration` and the fitted estimators, as
    :func:`law_job`: like the law chart, it can be drawn while the study selects): the first fitted
    estimator of :data:`PSI_HEATMAP_ESTIMATORS` (the tensor law), tabulated over the rod and
    its fitted curvature range (10% beyond it on each side), relative to the homogeneous
    linear law of the lattice's interior section law (``EI_interior_homogeneous`` where the
    lattice varies along s, else ``EI_interior``), with the calibration samples it was fitted
    on (weight > 0). None: the scene fits none of them."""
    name = next((n for n in PSI_HEATMAP_ESTIMATORS if n in estimators), None)
    if name is None:
        return None
    est = estimators[name][cal.primary]
    ref = cal.reference
    ei = float(ref.get("EI_interior_homogeneous", ref["EI_interior"]))
    lo, hi = (float(v) for v in np.ravel(np.asarray(est.domain_, dtype=float))[:2])
    pad = 0.1 * max(hi - lo, 1e-12)
    s_range, k_range = (0.0, float(cal.length)), (lo - pad, hi + pad)
    loads = cal.sample_loads.get(cal.primary) or [
        i for i, inv in enumerate(cal.inverses) if cal.primary in inv.axes]
    samples = {}
    for i, smp in zip(loads, cal.samples[cal.primary], strict=True):
        keep = np.asarray(smp.weight, dtype=float) > 0
        if np.any(keep):
            samples[f"calibration {i + 1}"] = (np.asarray(smp.kappa, dtype=float)[keep],
                                               np.asarray(smp.s, dtype=float)[keep])
    axis_name = "a2" if cal.primary == "bend2" else "a1"
    return ("heatmap", {
        "law": tabulate_field(est, s_range, k_range), "s_range": s_range,
        "kappa_range": k_range, "reference": ei, "samples": samples or None,
        "fitted_range": (lo, hi), "path": str((tmp / "psi-heatmap.png").resolve()),
        "title": f"{cal.scene.name}: the {name} law psi(kappa, s) about {axis_name} "
                 f"({getattr(est, 'complexity_', '')}) relative to the homogeneous linear law "
                 f"EI_ref kappa, EI_ref = {ei:.5g} (the lattice's interior section law); "
                 "points: the calibration samples"})
