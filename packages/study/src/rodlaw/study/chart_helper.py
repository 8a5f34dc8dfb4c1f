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
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ChartWorker", "TabulatedFit", "centerline_jobs", "draw", "law_job", "profile_job",
           "serve", "tabulate"]

log = logging.getLogger("rodlaw.study")

_BAND_LEVEL = 0.95
_GRID = 2001
_TIMEOUT = 300.0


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
    lower = upper = None
    if callable(getattr(est, "predict_band", None)):
        try:
            lower, upper = (np.asarray(b, dtype=float) for b in est.predict_band(k, level=0.95))
        except ValueError:
            lower = upper = None
    d = np.ravel(np.asarray(est.domain_, dtype=float))
    return TabulatedFit(k, q, lower, upper, (float(d[0]), float(d[1])),
                        str(getattr(est, "selection_", "")))


def draw(jobs: Sequence[tuple[str, dict[str, Any]]], *, clear: bool = True) -> list[str]:
    """Draw chart jobs ``("law" | "centerline" | "profile", kwargs of law_chart /
    centerline_chart / stiffness_profile_chart)``.

    ``clear`` frees each figure at once (the helper process, which exits after its few charts,
    skips it: 0.02 s a chart).
    """
    from rodlaw.viz import centerline_chart, law_chart, stiffness_profile_chart

    charts = {"law": law_chart, "centerline": centerline_chart,
              "profile": stiffness_profile_chart}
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
        drawing = 0.0
        while True:  # one pickled job list per message, until the study closes stdin
            try:
                jobs = pickle.load(sys.stdin.buffer)
            except EOFError:
                break
            t0 = time.perf_counter()
            files += draw(jobs, clear=False)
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
def law_job(cal: Any, fits: Any, tmp: Path) -> tuple[str, dict[str, Any]]:
    """The law chart as plain data (a :class:`~rodlaw.study.pipeline.Calibration` and its
    :class:`~rodlaw.study.pipeline.Fits`)."""
    primary = cal.primary
    axis_name = "a2" if primary == "bend2" else "a1"
    samples = {f"calibration {i + 1}": (np.asarray(inv.axes[primary].kappa, dtype=float),
                                         np.asarray(inv.axes[primary].moment, dtype=float))
               for i, inv in enumerate(cal.inverses) if primary in inv.axes}
    # a law along s (X = (kappa, s)) has no single curve: the stiffness-profile chart shows it
    ests = {name: by_axis[primary] for name, by_axis in fits.estimators.items()
            if tuple(getattr(by_axis[primary], "columns", ())) != ("kappa", "s")}
    ks = np.concatenate([k for k, _ in samples.values()])
    doms = np.array([np.ravel(e.domain_)[:2] for e in ests.values()] or [[ks.min(), ks.max()]],
                    dtype=float)
    lo, hi = min(ks.min(), doms[:, 0].min()), max(ks.max(), doms[:, 1].max())
    pad = 0.5 * max(hi - lo, 1e-12)  # the chart extends 0.15 of the width on each side
    tables = {name: tabulate(est, lo - pad, hi + pad) for name, est in ests.items()}
    return ("law", {
        "samples": samples, "estimators": tables, "path": str((tmp / "law.png").resolve()),
        "title": f"{cal.scene.name}: bending law about {axis_name}, estimated from "
                 f"{len(samples)} calibration shape(s)"})


def centerline_jobs(study: Any, tmp: Path) -> list[tuple[str, dict[str, Any]]]:
    """One centerline chart per validation load, as plain data."""
    val = study.validation
    jobs: list[tuple[str, dict[str, Any]]] = []
    for i, (s, c) in enumerate(val.centerlines):
        rods = {name: (np.asarray(sol.s), np.asarray(sol.positions))
                for name, sols in val.predictions.items()
                if (sol := sols[i]) is not None}
        base = study.metrics["validation"][i]["best_uniform"]
        usol = val.uniform[i]
        if usol is not None:
            rods[f"uniform EI={base['EI']:.5g} (best)"] = (np.asarray(usol.s),
                                                            np.asarray(usol.positions))
        if not rods:
            continue  # every prediction failed: the tables say why
        jobs.append(("centerline", {
            "lattice_stations": (np.asarray(s), np.asarray(c)), "rod_solutions": rods,
            "path": str((tmp / f"centerline-{i + 1}.png").resolve()),
            "title": f"{study.scene.name}: validation load {i + 1}, lattice (dots) against "
                     "the rod predictions"}))
    return jobs


def profile_job(study: Any, tmp: Path) -> tuple[str, dict[str, Any]] | None:
    """The chart of EI(s), ``stiffness-profile.png``, as plain data: each estimator's
    ``stiffness_profile`` against the reference ``EI_interior_homogeneous * profile`` (the
    homogeneous lattice's interior section law times each cell's factor; and the lattice's
    section law per cut where the metrics have it). None: the scene's lattice does not vary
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
    cuts = ref.get("section_law_per_cut")
    return ("profile", {
        "profiles": profiles, "reference": reference,
        "section_law": ({"s": cuts["s"], "EI": cuts["EI"]} if cuts else None),
        "selected": metrics.get("selected", {}).get("estimator"),
        "path": str((tmp / "stiffness-profile.png").resolve()),
        "title": f"{study.scene.name}: EI(s) per estimator (bands shaded) against the "
                 f"homogeneous lattice's EI_interior = {ei:.5g} x the profile (dashed)"})
