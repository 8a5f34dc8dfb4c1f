"""The study's output folder: metrics.json, report.md, VTK files, charts and renders.

The folder is built in a temporary sibling (``.<name>.partial-*``) and renamed into place only
when every file is written, so a failed run leaves a previous result untouched and no partial
folder behind. Fixed names (DESIGN.md): ``metrics.json``, ``report.md``, ``law.png``,
``centerline-<i>.png``, ``lattice-<calibration|validation>-<i>.vtu`` and ``.png``,
``rod-<estimator>-<i>.vtu``; loads are numbered from 1 in scene order.

Charts: importing matplotlib and drawing the two charts take about as long as the rest of a
study without renders, so a helper process (:class:`ChartWorker`, a fresh interpreter running
``from rodlaw.study.report import serve; serve()``) is started when the study starts, imports
matplotlib on another core while the study computes, and draws the charts from plain data
(numpy arrays; the fitted laws as dense tables, :class:`TabulatedFit`). It reads one pickled
job list on stdin and answers one JSON line on stdout; its failure is the study's failure.
Where no helper can be started (or ``RODLAW_CHARTS_IN_PROCESS=1``) the charts are drawn in
this process.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import pickle
import queue
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._output import json_ready, json_text

__all__ = ["STIFFNESS_TARGET", "VALIDATION_TARGET", "ChartWorker", "Staging", "TabulatedFit",
           "centerline_jobs", "draw", "law_job", "render_report", "serve", "tabulate",
           "write_outputs"]

log = logging.getLogger("rodlaw.study")

#: Targets of the paper scene (issue 6): stiffness at zero within 0.5% of EI_interior, and
#: validation centerline RMS error <= 0.2% of L.
STIFFNESS_TARGET = 5e-3
VALIDATION_TARGET = 2e-3


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _swap_into_place(tmp: Path, final: Path) -> None:
    """Rename the finished folder onto ``final`` (moving a previous one aside first)."""
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
        old.rmdir()
        os.rename(final, old)
        try:
            os.rename(tmp, final)
        except BaseException:
            os.rename(old, final)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, final)


class Staging:
    """The temporary folder beside ``final`` that becomes ``final`` when complete.

    Parameters
    ----------
    final : Path
        The output folder; its parent is created if needed.
    """

    def __init__(self, final: Path) -> None:
        self.final = Path(final)
        parent = self.final.parent if str(self.final.parent) else Path(".")
        parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.partial-", dir=parent))
        os.chmod(self.tmp, 0o777 & ~_umask())  # mkdtemp makes it private

    def commit(self) -> list[str]:
        """Rename the folder onto ``final``; returns the names of its files."""
        files = sorted(p.name for p in self.tmp.iterdir())
        _swap_into_place(self.tmp, self.final)
        return files

    def discard(self) -> None:
        """Remove the temporary folder (a failed run)."""
        shutil.rmtree(self.tmp, ignore_errors=True)


def write_outputs(state: dict[str, Any], staging: Staging, *, render: bool, timer: Any,
                  progress: Callable[[str], None], t_start: float,
                  charts: ChartWorker | None = None) -> tuple[list[str], dict[str, Any]]:
    """Write the output files of a study into ``staging`` and move it into place.

    Parameters
    ----------
    state : dict
        What :func:`rodlaw.study.pipeline._compute` returned.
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
        metrics = _write_all(state, staging.tmp, render=render, timer=timer, t_start=t_start,
                             charts=charts)
        files = staging.commit()
    except BaseException:
        staging.discard()
        raise
    return files, metrics


def _write_all(state: dict[str, Any], tmp: Path, *, render: bool, timer: Any,
               t_start: float, charts: ChartWorker) -> dict[str, Any]:
    from rodlaw.viz import write_vtk

    metrics = state["metrics"]
    names = list(state["predictions"])  # the fitted estimators (a failed fit has none)
    with timer("vtk"):
        for i, eq in enumerate(state["calibration"]):
            write_vtk(eq, tmp / f"lattice-calibration-{i + 1}.vtu")
        for i, eq in enumerate(state["validation"]):
            write_vtk(eq, tmp / f"lattice-validation-{i + 1}.vtu")
        for name in names:
            for i, sol in enumerate(state["predictions"][name]):
                if sol is not None:
                    write_vtk(sol, tmp / f"rod-{_safe(name)}-{i + 1}.vtu")
    with timer("charts"):
        if not state.get("law_chart_submitted"):
            charts.submit([law_job(state, tmp)])
        charts.submit(centerline_jobs(state, tmp))  # drawn by the helper while this renders
    if render:
        with timer("renders"):
            _renders(state, tmp)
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


def law_job(state: dict[str, Any], tmp: Path) -> tuple[str, dict[str, Any]]:
    """The law chart as plain data (needs ``scene``, ``inverses``, ``estimators``, ``primary``).
    """
    scene = state["scene"]
    primary = state["primary"]
    axis_name = "a2" if primary == "bend2" else "a1"
    samples = {f"calibration {i + 1}": (np.asarray(inv.axes[primary].kappa, dtype=float),
                                         np.asarray(inv.axes[primary].moment, dtype=float))
               for i, inv in enumerate(state["inverses"]) if primary in inv.axes}
    ests = {name: by_axis[primary] for name, by_axis in state["estimators"].items()}
    ks = np.concatenate([k for k, _ in samples.values()])
    doms = np.array([np.ravel(e.domain_)[:2] for e in ests.values()], dtype=float)
    lo, hi = min(ks.min(), doms[:, 0].min()), max(ks.max(), doms[:, 1].max())
    pad = 0.5 * max(hi - lo, 1e-12)  # the chart extends 0.15 of the width on each side
    tables = {name: tabulate(est, lo - pad, hi + pad) for name, est in ests.items()}
    return ("law", {
        "samples": samples, "estimators": tables, "path": str((tmp / "law.png").resolve()),
        "title": f"{scene.name}: bending law about {axis_name}, estimated from "
                 f"{len(samples)} calibration shape(s)"})


def centerline_jobs(state: dict[str, Any], tmp: Path) -> list[tuple[str, dict[str, Any]]]:
    """One centerline chart per validation load, as plain data."""
    scene = state["scene"]
    jobs: list[tuple[str, dict[str, Any]]] = []
    for i, veq in enumerate(state["validation"]):
        rods = {name: (np.asarray(sol.s), np.asarray(sol.positions))
                for name, sols in state["predictions"].items()
                if (sol := sols[i]) is not None}
        base = state["metrics"]["validation"][i]["best_uniform"]
        usol = state["uniform"][i]
        if usol is not None:
            rods[f"uniform EI={base['EI']:.5g} (best)"] = (np.asarray(usol.s),
                                                            np.asarray(usol.positions))
        if not rods:
            continue  # every prediction failed: the tables say why
        s, c = veq.centerline()
        jobs.append(("centerline", {
            "lattice_stations": (np.asarray(s), np.asarray(c)), "rod_solutions": rods,
            "path": str((tmp / f"centerline-{i + 1}.png").resolve()),
            "title": f"{scene.name}: validation load {i + 1}, lattice (dots) against the rod "
                     "predictions"}))
    return jobs


def _renders(state: dict[str, Any], tmp: Path) -> None:
    from rodlaw.viz import render_png

    scene = state["scene"]
    view = "side" if scene.planar else "iso"
    selected = state["metrics"]["selected"]["estimator"]  # None: every candidate excluded
    for i, eq in enumerate(state["calibration"]):
        render_png(eq, tmp / f"lattice-calibration-{i + 1}.png", view=view,
                   title=f"calibration load {i + 1}")
    for i, eq in enumerate(state["validation"]):
        sol = state["predictions"][selected][i] if selected is not None else None
        render_png(eq, tmp / f"lattice-validation-{i + 1}.png", view=view, rod=sol,
                   title=f"validation load {i + 1}" + (f" with the {selected} prediction"
                                                       if sol is not None else ""))


# ----------------------------------------------------------------------------- report.md
def _g(v: Any, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _short(chosen: str) -> str:
    """``"n_terms=3"`` of ``"n_terms=3 by CV (...) + 1-SE rule"``."""
    return chosen.split(" by ", 1)[0]


def _pct(v: Any) -> str:
    return "n/a" if v is None else f"{100 * v:+.3f}%"


def _load_text(ld: dict[str, Any]) -> str:
    return (f"force {ld['force']}, moment {ld['moment']}, "
            f"{'follower' if ld.get('follower') else 'dead'}")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _cell(text: Any) -> str:
    """Text for a markdown table cell (no line breaks or pipes)."""
    return " ".join(str(text).split()).replace("|", "/")


def _selection_summary(sel: dict[str, Any]) -> list[str]:
    """The summary's selection bullet."""
    excluded = [c["estimator"] for c in sel.get("candidates", []) if c.get("excluded")]
    if sel["estimator"] is None:
        return ["- **No estimator selected: every candidate was excluded** (see Selection "
                "below), so the study failed."]
    text = (f"- **Selected estimator: {sel['estimator']}** ({_short(sel['chosen'])}), by "
            f"{sel['by']}.")
    if excluded:
        text += (f" Excluded from the selection: {', '.join(excluded)} (see Selection "
                 "below).")
    return [text]


def _selection_table(sel: dict[str, Any]) -> list[str]:
    """The candidate table of the selection, with the rule and the reasons for exclusion."""
    lines = [f"Rule: {sel['by']}, among the estimators that are not excluded. Excluded: a fit "
             "or a validation prediction that failed, a stiffness at zero curvature <= 0, or a "
             "law that is not monotone inside its fitted range unless the calibration samples "
             "show that maximum (a kink).", ""]
    rows = []
    for c in sel.get("candidates", []):
        mark = " (selected)" if c["estimator"] == sel["estimator"] else ""
        rows.append([c["estimator"] + mark, _short(c["chosen"]) if c.get("chosen") else "n/a",
                     _g(c.get("score"), 4), _cell(c["excluded"]) if c.get("excluded")
                     else "no"])
    lines += _table(["candidate", "basis chosen", "score", "excluded (why)"], rows)
    if sel["estimator"] is None:
        lines += ["", "**Every candidate was excluded: no law is selected.**"]
    return [*lines, ""]


def render_report(metrics: dict[str, Any], *, rendered: bool = True) -> str:
    """The markdown report of a study from its metrics (the reader opens this first).

    Parameters
    ----------
    metrics : dict
        The content of ``metrics.json``.
    rendered : bool
        Whether the lattice renders (PNG) exist.

    Returns
    -------
    str
        Markdown text referring to the figures by their file names.
    """
    sc = metrics["scene"]
    lat = sc["lattice"]
    ref = metrics["reference"]
    ests = metrics["estimators"]
    sel = metrics["selected"]
    L = lat["cells"] * lat["spacing"]
    ei = ref["EI_interior"]
    lines: list[str] = [f"# rodlaw study: {sc['name']}", ""]

    # summary
    worst_val = max((r["centerline_rms_error"] for e in ests.values() for r in e["validation"]
                     if r.get("centerline_rms_error") is not None), default=None)
    best_uni = [v["best_uniform"]["centerline_rms_error"] for v in metrics["validation"]
                if v["best_uniform"]["centerline_rms_error"] is not None]
    worst_k = max(abs(e["relative_to_EI_interior"]) for e in ests.values())
    lines += [
        f"A {lat['cells']}-cell lattice of {lat['section'][0]}x{lat['section'][1]} nodes "
        f"(L = {L:g}) was solved under {len(sc['calibration'])} calibration load(s); the "
        f"measured shapes were inverted into moment-curvature samples and "
        f"{len(ests)} estimator(s) fitted a law. The {metrics['model']} rod model "
        f"({', '.join(metrics['models'])}) with each law then predicted the lattice under "
        f"{len(sc['validation'])} validation load(s).",
        "",
        *_selection_summary(sel),
        f"- Stiffness at zero curvature: every estimator within {100 * worst_k:.3f}% of the "
        f"lattice's homogenized EI_interior = {ei:.6g} (target 0.5%: "
        f"{'met' if worst_k <= STIFFNESS_TARGET else 'missed'}).",
    ]
    if worst_val is not None:
        lines.append(
            f"- Validation centerline RMS error: at most {100 * worst_val:.4f}% of L over all "
            f"estimators and loads (target 0.2% of L: "
            f"{'met' if worst_val <= VALIDATION_TARGET else 'missed'}); the best uniform "
            f"(linear) law does {', '.join(f'{100 * b:.4f}%' for b in best_uni)} of L.")
    failures = metrics.get("failures") or []
    if not metrics["converged"]:
        lines.append("- **The study failed**" + (":" if failures else ": see the validation "
                                                 "tables."))
        lines += [f"  - {why}" for why in failures]
    elif any(r.get("centerline_rms_error") is None for e in ests.values()
             for r in e["validation"]):
        lines.append("- Some rod predictions of estimators that were not selected failed "
                     "(see the validation tables); they are excluded from the selection.")
    lines += ["", "## Scene", ""]
    stiff = lat["stiffness"]
    stiff_text = (", ".join(f"{k} {v:g}" for k, v in stiff.items()) if isinstance(stiff, dict)
                  else f"{stiff:g} (every spring)")
    meas = sc["measurement"]
    lines += _table(["item", "value"], [
        ["name / source", f"{sc['name']} / {metrics.get('scene_source', '')}"],
        ["lattice", f"{lat['cells']} cells, section {lat['section'][0]}x{lat['section'][1]}, "
                    f"spacing {lat['spacing']:g}, L = {L:g}"],
        ["spring stiffness", stiff_text + (" with a per-cell profile" if lat.get("profile")
                                           else "")],
        *[[f"calibration {i + 1}", _load_text(ld)] for i, ld in enumerate(sc["calibration"])],
        *[[f"validation {i + 1}", _load_text(ld)] for i, ld in enumerate(sc["validation"])],
        ["measurement", f"centerline{' and section frames' if meas['frames'] else ''}"
                        + (f" at {meas['stations']} stations" if meas.get("stations") else
                           " at every station")
                        + f", noise std {meas['noise']:g} per coordinate, seed {meas['seed']}"],
        ["estimators", ", ".join(sc["estimators"]["use"])
         + (" (odd laws)" if sc["estimators"].get("odd") else "")
         + (f"; samples within {sc['estimators']['clamp_cells']} cell(s) of the clamp left "
            "out of the fits" if sc["estimators"].get("clamp_cells") else "")],
        ["rod model", f"{metrics['model']} ({', '.join(metrics['models'])})"],
        ["versions", ", ".join(f"{k} {v}" for k, v in metrics.get("versions", {}).items())],
    ])
    lines += ["", "## Stiffness references (measured on the lattice)", "",
              f"Bending about {ref.get('axis', 'a2')} under a small pure tip moment "
              "(DESIGN.md): the interior section law is the homogenized bending stiffness; the "
              "tip-based values include the clamp's boundary layer.", ""]
    lines += _table(["reference", "EI"], [
        ["EI_interior (section moment / section curvature)", f"{ref['EI_interior']:.6g}"],
        ["EI_tip_deflection = M L^2 / (2 delta)", f"{ref['EI_tip_deflection']:.6g}"],
        ["EI_tip_rotation = M L / theta", f"{ref['EI_tip_rotation']:.6g}"]])
    lines += ["", "## The estimated law", "", "![law](law.png)", "",
              "Samples of each calibration shape, each estimator's law with its confidence "
              "band (dashed: the linear extension beyond the fitted range), and below, the "
              "deviation from a straight line through the samples.", ""]
    rows = []
    for name, e in ests.items():
        rows.append([name + (" (selected)" if name == sel["estimator"] else ""),
                     _short(e["chosen"]), _g(e["stiffness_at_zero"], 6),
                     _pct(e["relative_to_EI_interior"]), _g(e["law_rms_residual"], 3),
                     _g(e.get("section_law_rms_error"), 3), _g(e.get("cv_error"), 3)])
    lines += _table(["estimator", "basis chosen", "stiffness at 0", "vs EI_interior",
                     "law RMS residual", "section-law RMS error", "CV error"], rows)
    lines += ["", "How each basis was chosen:", ""]
    lines += [f"- {name}: {e['chosen']}" for name, e in ests.items()]
    lines += ["", "The section-law error compares each law with the lattice's own section "
              "moments at its section-frame curvatures (interior cuts): the ground truth of "
              "the law.", ""]
    lines += ["## Selection", "", *_selection_table(sel)]

    lines += ["## Validation", ""]
    for i, base in enumerate(metrics["validation"]):
        bu, hom = base["best_uniform"], base["homogenized"]
        lines += [f"### Validation load {i + 1}: {_load_text(base)}", ""]
        if base.get("failed"):
            lat_sum = base["lattice"]
            lines += [f"**This validation failed**: {base['failed']}. No centerline error is "
                      "reported: this lattice is not a reference the rod model can be compared "
                      "with.", "",
                      f"Lattice: converged {lat_sum['converged']}, stable "
                      f"{'not assessed' if lat_sum['stable'] is None else lat_sum['stable']}, "
                      f"centerline stretch {_pct(lat_sum.get('centerline_stretch'))} of L; tip "
                      f"displacement ({', '.join(f'{v:.6g}' for v in lat_sum['tip_displacement'])}"
                      ").", ""]
            if rendered:
                lines += [f"![lattice, validation load {i + 1}]"
                          f"(lattice-validation-{i + 1}.png)", ""]
            continue
        if any(e["validation"][i].get("converged", True) for e in ests.values()) or \
                bu["centerline_rms_error"] is not None:
            lines += [f"![centerline {i + 1}](centerline-{i + 1}.png)", ""]
        if rendered:
            lines += [f"![lattice, validation load {i + 1}](lattice-validation-{i + 1}.png)",
                      ""]
        rows = []
        for name, e in ests.items():
            r = e["validation"][i]
            if not r.get("converged", True):
                rows.append([name, "failed", "", "", "", "",
                             _cell(r.get("failed") or r.get("error", ""))])
                continue
            ext = r.get("extrapolated")
            rng = r.get("kappa_range", {})
            ext_text = "no" if not ext else (
                f"yes, by {100 * r.get('extrapolation_beyond', 0.0):.2g}%: curvature " + "; ".join(
                    f"{a} [{v[0]:.4g}, {v[1]:.4g}] vs fitted [{r['fitted_range'][a][0]:.4g}, "
                    f"{r['fitted_range'][a][1]:.4g}]" for a, v in rng.items()))
            rows.append([name, f"{100 * r['centerline_rms_error']:.4f}%",
                         f"{100 * r['centerline_max_error']:.4f}%",
                         f"{100 * r['tip_error']:.4f}%", _g(r.get("ratio_to_best_uniform"), 3),
                         r.get("model", ""), ext_text])
        oe = metrics.get("output_error") or {}
        if oe.get("run"):
            r = oe["validation"][i]
            label = (f"output-error ({oe['family']}, EI(0) = {oe['stiffness_at_zero']:.6g}, "
                     "fitted through the forward solver)")
            if r.get("converged"):
                rows.append([label, f"{100 * r['centerline_rms_error']:.4f}%",
                             f"{100 * r['centerline_max_error']:.4f}%", "",
                             _g(r.get("ratio_to_best_uniform"), 3), base["model"], ""])
            else:
                rows.append([label, "failed", "", "", "", "",
                             _cell(r.get("failed") or r.get("error", ""))])
        if bu["centerline_rms_error"] is None:
            rows.append(["uniform laws (best and homogenized)", "failed", "", "", "", "",
                         _cell(bu.get("error", ""))])
        else:
            rows.append([f"uniform EI = {bu['EI']:.6g} (best, fitted to this lattice)",
                         f"{100 * bu['centerline_rms_error']:.4f}%",
                         f"{100 * bu['centerline_max_error']:.4f}%", "", "1", base["model"], ""])
            rows.append([f"uniform EI_interior = {hom['EI']:.6g} (homogenized)",
                         f"{100 * hom['centerline_rms_error']:.4f}%",
                         f"{100 * hom['centerline_max_error']:.4f}%", "", "", base["model"],
                         ""])
        lines += _table(["law", "RMS error / L", "max error / L", "tip error / L",
                         "x best uniform", "model", "extrapolated"], rows)
        ratios = [e["validation"][i].get("ratio_to_best_uniform") for e in ests.values()]
        ratios = [r for r in ratios if r is not None]
        if ratios:
            lines += ["", f"How close to the best a uniform law can do: the best linear law "
                      f"(EI = {bu['EI']:.6g}, found by a 1-D minimization of this very error "
                      f"against the validation lattice, {bu['evaluations']} solves) reaches "
                      f"{100 * bu['centerline_rms_error']:.4f}% of L; the estimated laws reach "
                      f"{min(ratios):.3g} to {max(ratios):.3g} times that, without seeing the "
                      "validation lattice. Extrapolated laws continue linearly beyond the "
                      "calibrated curvature range."]
        lat_sum = base["lattice"]
        lines += ["", f"Lattice: converged {lat_sum['converged']}, stable "
                  f"{'not assessed' if lat_sum['stable'] is None else lat_sum['stable']}, "
                  f"centerline stretch {_pct(lat_sum.get('centerline_stretch'))} of L, "
                  f"{lat_sum['iterations']} Newton iterations in {lat_sum['load_steps']} load "
                  f"step(s); tip displacement "
                  f"({', '.join(f'{v:.6g}' for v in lat_sum['tip_displacement'])}).", ""]

    oe = metrics.get("output_error") or {}
    if oe:
        lines += ["## Output-error estimation", ""]
        if oe.get("run"):
            lines += [
                f"The {oe['family']} law family fitted by minimizing the calibration "
                "centerlines' misfit through the forward rod solver (no curvature, no "
                "differentiation of the data): parameters "
                f"{', '.join(f'{v:.6g}' for v in oe['params'])}, EI(0) = "
                f"{oe['stiffness_at_zero']:.6g} ({100 * oe['relative_to_EI_interior']:+.3f}% "
                f"of EI_interior), calibration misfit RMS "
                f"{100 * oe['calibration_centerline_rms_error']:.4f}% of L, {oe['nfev']} "
                f"forward evaluations, {oe['seconds']:.3g} s, "
                + ("converged." if oe["success"] else f"NOT converged: {oe['message']}."),
                "Its validation errors are in the tables above."]
        else:
            lines += [f"Not run: {oe.get('note', '')}."]
        lines += [""]

    gt = metrics.get("ground_truth") or {}
    if gt:
        lines += ["## Ground truth: the inverse against the lattice's sections", "",
                  "The paper could only compare shapes; here the inverse's curvature and moment "
                  "samples (interpolated to the cut midpoints) are compared with the lattice's "
                  "section-frame curvature and section-resultant moment.", ""]
        lines += _table(["quantity", "RMS error (all cuts)",
                         f"RMS error (interior, {gt['interior_margin_cells']} cuts left out at "
                         "each end)"],
                        [["curvature (1/length)", _g(gt["curvature_rms_error"], 3),
                          _g(gt["curvature_rms_error_interior"], 3)],
                         ["moment (force x length)", _g(gt["moment_rms_error"], 3),
                          _g(gt["moment_rms_error_interior"], 3)]])
        worst = max(gt["cases"], key=lambda c: c["curvature_max_error"])
        lines += ["", f"The largest curvature difference, {worst['curvature_max_error']:.3g}, "
                  f"is at s = {worst['curvature_max_error_at']:g}: near the clamp the centerline "
                  "and the section frames disagree (the clamp's boundary layer), which the "
                  "centerline-only inverse cannot see.", ""]
    if rendered:
        lines += ["## Calibration shapes", ""]
        lines += [f"![lattice, calibration load {i + 1}](lattice-calibration-{i + 1}.png)"
                  for i in range(len(sc["calibration"]))]
        lines.append("")
    tor = metrics.get("torsion")
    notes = list(metrics.get("warnings", []))
    if tor and tor.get("note"):
        notes.append(tor["note"])
    if notes:
        lines += ["## Notes and warnings", ""] + [f"- {n}" for n in notes] + [""]
    tim = metrics.get("timings", {})
    lines += ["## Timings (seconds, in this process from the start of run_study; the "
              "interpreter's start and imports before it are not included)", ""]
    lines += _table(["step", "seconds"], [[k, f"{v:.3f}"] for k, v in tim.items()])
    lines += ["", "## Files", "",
              "`metrics.json` (every number above), `law.png`, `centerline-<i>.png`, "
              "`lattice-<calibration|validation>-<i>.vtu`"
              + (" and `.png`" if rendered else "")
              + " (deformed lattices, strain per spring), `rod-<estimator>-<i>.vtu` (the "
              "predicted centerlines); open the VTK files in ParaView.", ""]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- chart helper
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


def draw(jobs: Sequence[tuple[str, dict[str, Any]]]) -> list[str]:
    """Draw chart jobs ``("law" | "centerline", kwargs of law_chart / centerline_chart)``."""
    from rodlaw.viz import centerline_chart, law_chart

    written = []
    for kind, kwargs in jobs:
        fn = law_chart if kind == "law" else centerline_chart
        fig = fn(**kwargs)
        with contextlib.suppress(Exception):
            fig.clear()
        written.append(str(kwargs["path"]))
    return written


def _warm_up() -> None:
    """Import what the charts use and draw a small figure with text (loads the fonts)."""
    import io

    import scipy.interpolate  # noqa: F401  (centerline_chart)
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


def serve() -> None:  # pragma: no cover - runs in the helper process
    """The helper process: import matplotlib, read the jobs, draw them, report in JSON."""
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
            files += draw(jobs)
            drawing += time.perf_counter() - t0
        reply = {"ok": True, "files": files, "import_seconds": ready,
                 "draw_seconds": drawing}
    except BaseException as exc:  # reported to the study, which raises
        reply = {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                 "traceback": traceback.format_exc()}
    sys.stdout.write(json.dumps(reply) + "\n")
    sys.stdout.flush()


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
                [sys.executable, "-c", "from rodlaw.study.report import serve; serve()"],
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
