"""The bench's outputs: the CSV, one chart per family, the summary, the baseline comparison.

* ``bench.csv``: every row (:data:`~rodlaw.bench.core.COLUMNS`).
* ``<family>.png``: time against error, log-log, one series per method, a Pareto front per
  case (:func:`rodlaw.viz.speed_accuracy_chart`); ``scaling.png``: time and peak memory
  against springs with the fitted exponents.
* ``summary.md``: per family and case, the fastest point that meets each of a few error
  budgets (decades spanning the case's errors), the peers' time ratios and answer
  differences, the scaling exponents, what was skipped or failed and why, and the change
  against the baseline.

:func:`compare` matches rows by (family, method, case, knob, value). Accuracy: every bench
error is relative to its quantity's scale (``/ L``, ``/ range``), and errors below
:data:`ACCURACY_FLOOR` are at the round-off level, where CPUs and BLAS builds differ (a
noise-free Tikhonov inverse's 4.8e-9 on one machine is 9.1e-9 on another): they are compared
as equal. Above the floor a row is *worse* when its error grew beyond ``rtol`` relative
(``new > max(base, floor) * (1 + rtol) + atol``), *better* when it shrank as much; time changes
are reported as ratios, advisory only.
"""

from __future__ import annotations

import logging
import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .core import key, ok_rows, write_csv_atomic, write_text_atomic

__all__ = ["ACCURACY_ATOL", "ACCURACY_FLOOR", "ACCURACY_RTOL", "FAMILY_FLOORS", "best_points",
           "budgets", "compare", "write_report"]

log = logging.getLogger("rodlaw.bench")

#: An error is worse than the baseline's beyond ``max(base, FLOOR) * (1 + RTOL) + ATOL``.
ACCURACY_RTOL, ACCURACY_ATOL = 0.5, 1e-13
#: Relative errors below this are round-off and machine-dependent: compared as equal.
ACCURACY_FLOOR = 1e-8
#: Families whose floor is higher. A noise-free inverse's automatic regularization rules
#: (REML, GCV, L-curve) pick their parameter on a criterion that is flat without noise, so
#: the error they reach (1e-9 to 5e-7 of the curvature range) follows round-off: measured
#: between OpenBLAS kernels on one CPU, by factors of up to 11.
FAMILY_FLOORS = {"inverse": 1e-6}


# ----------------------------------------------------------------------------- analysis
def _errors(rows: Sequence[Mapping[str, Any]]) -> list[float]:
    return [float(r["error"]) for r in rows
            if isinstance(r.get("error"), float | int) and math.isfinite(r["error"])]


def budgets(rows: Sequence[Mapping[str, Any]], most: int = 4) -> list[float]:
    """Up to ``most`` decades spanning the rows' positive errors, largest first."""
    errs = [e for e in _errors(rows) if e > 0]
    if not errs:
        return []
    hi = math.floor(math.log10(max(errs)))
    lo = math.ceil(math.log10(min(errs)))
    if lo > hi:
        return [10.0 ** hi]
    decades = list(range(hi, lo - 1, -1))
    if len(decades) > most:  # evenly spread, both ends kept
        step = (len(decades) - 1) / (most - 1)
        decades = [decades[round(i * step)] for i in range(most)]
    return [10.0 ** d for d in decades]


def best_points(rows: Sequence[Mapping[str, Any]], limits: Sequence[float]
                ) -> list[dict[str, Any]]:
    """Per case and budget, the fastest measured row whose error is within the budget."""
    measured = [r for r in ok_rows(rows) if r.get("error") is not None
                and math.isfinite(float(r["error"]))]
    out = []
    for case in dict.fromkeys(str(r.get("case") or "") for r in measured):
        here = [r for r in measured if str(r.get("case") or "") == case]
        for b in limits:
            fit = [r for r in here if float(r["error"]) <= b]
            best = min(fit, key=lambda r: float(r["seconds_median"])) if fit else None
            out.append({"case": case, "budget": b, "row": best})
    return out


def compare(new: Sequence[Mapping[str, Any]], base: Sequence[Mapping[str, Any]], *,
            rtol: float = ACCURACY_RTOL, atol: float = ACCURACY_ATOL,
            floor: float = ACCURACY_FLOOR,
            family_floors: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The change of ``new`` against ``base`` (rows matched by :func:`~.core.key`).

    Errors are compared above ``floor`` only: two errors both below it are equal, and an
    error below it is never worse or better than one that stays within ``rtol`` of the floor.
    ``family_floors`` (default :data:`FAMILY_FLOORS`) raises the floor of some families.

    Returns
    -------
    dict
        ``matched`` (count), ``worse`` and ``better`` (lists of ``{"key", "base", "new"}``
        errors), ``missing`` (keys of measured baseline rows not measured now), ``new``
        (keys measured now only), ``time_ratio_median`` (median of new / base median times,
        advisory), ``time_ratios`` (per key).
    """
    def index(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, ...], Mapping[str, Any]]:
        return {key(r): r for r in rows if r.get("status") == "ok"}

    floors = dict(FAMILY_FLOORS if family_floors is None else family_floors)
    a, b = index(base), index(new)
    worse, better, ratios = [], [], {}
    for k in a.keys() & b.keys():
        ea, eb = a[k].get("error"), b[k].get("error")
        if isinstance(ea, float | int) and isinstance(eb, float | int) \
                and math.isfinite(ea) and math.isfinite(eb):
            entry = {"key": " | ".join(x for x in k if x), "base": float(ea), "new": float(eb)}
            lo = max(floor, floors.get(str(k[0]), floor))
            fa, fb = max(float(ea), lo), max(float(eb), lo)
            if fb > fa * (1 + rtol) + atol:
                worse.append(entry)
            elif fa > fb * (1 + rtol) + atol:
                better.append(entry)
        ta, tb = a[k].get("seconds_median"), b[k].get("seconds_median")
        if isinstance(ta, float | int) and isinstance(tb, float | int) and ta > 0 and tb > 0:
            ratios[" | ".join(x for x in k if x)] = tb / ta
    return {
        "matched": len(a.keys() & b.keys()),
        "worse": sorted(worse, key=lambda e: e["key"]),
        "better": sorted(better, key=lambda e: e["key"]),
        "missing": sorted(" | ".join(x for x in k if x) for k in a.keys() - b.keys()),
        "new": sorted(" | ".join(x for x in k if x) for k in b.keys() - a.keys()),
        "time_ratio_median": statistics.median(ratios.values()) if ratios else None,
        "time_ratios": ratios,
        "rtol": rtol, "atol": atol, "floor": floor, "family_floors": floors,
    }


# ----------------------------------------------------------------------------- output
def _label(r: Mapping[str, Any]) -> str:
    """``method knob=value``; a row skipped before any point (no value) names the knob only."""
    if not r.get("knob"):
        return str(r["method"])
    value = r.get("value")
    return f"{r['method']} {r['knob']}" + ("" if value in (None, "") else f"={value}")


def _charts(rows: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    from rodlaw.viz import speed_accuracy_chart

    paths = []
    families = dict.fromkeys(str(r.get("family")) for r in rows)
    for fam in families:
        here = [r for r in rows if r.get("family") == fam]
        if fam == "scaling":
            from .scaling import chart

            measured = ok_rows(here)
            if measured:
                paths.append(chart(measured, out / "scaling.png"))
            continue
        if fam == "stability":
            from .stability import chart as stability_chart
            from .stability import field_chart, is_field_row, write_field_map_csv, write_map_csv

            plain = [r for r in here if not is_field_row(r)]
            if any(r.get("knob") == "noise" for r in plain):
                write_map_csv(plain, out / "stability.csv")
                paths.append(stability_chart(plain, out / "stability.png"))
            if any(is_field_row(r) for r in here):
                write_field_map_csv(here, out / "stability-fields.csv")
                paths.append(field_chart(here, out / "stability-fields.png"))
            continue
        if fam == "nonlinear":
            from .nonlinear import chart as nonlinear_chart

            if any(not str(r.get("case") or "").startswith("map: ") for r in ok_rows(here)):
                paths.append(nonlinear_chart(here, out / "nonlinear.png"))
            continue
        measured = [r for r in ok_rows(here) if r.get("error") is not None]
        if not measured:
            continue
        measures = sorted({str(r.get("error_measure") or "error") for r in measured})
        fig = speed_accuracy_chart(
            measured, error_key="error",
            time_key=("seconds_median", "seconds_min", "seconds_max"), label_key="method",
            group_key="case" if len({r.get("case") for r in measured}) > 1 else None,
            annotate_key="value", path=out / f"{fam}.png",
            title=f"rodlaw bench: {fam}", ylabel="; ".join(measures)[:120])
        fig.clear()
        paths.append(out / f"{fam}.png")
    return paths


def _fmt_e(x: Any) -> str:
    return "" if x is None else f"{float(x):.3g}"


def _fmt_t(r: Mapping[str, Any]) -> str:
    return (f"{r['seconds_median']:.3g} s [{r['seconds_min']:.3g}-{r['seconds_max']:.3g}, "
            f"n={r['repeats']}]")


def _summary(rows: Sequence[Mapping[str, Any]], quick: bool, seconds: float,
             comparison: Mapping[str, Any] | None, charts: Sequence[Path]) -> str:
    lines = ["# rodlaw bench" + (" (quick)" if quick else ""), "",
             f"{len(rows)} rows in {seconds:.1f} s; times are medians with the min-max spread "
             "and the number of repeats; errors are described per family. Files: "
             "`bench.csv`, " + ", ".join(f"`{p.name}`" for p in charts) + ".", ""]
    families = dict.fromkeys(str(r.get("family")) for r in rows)
    for fam in families:
        here = [r for r in rows if r.get("family") == fam]
        lines += [f"## {fam}", ""]
        measures = sorted({str(r.get("error_measure")) for r in here if r.get("error_measure")})
        refs = sorted({str(r.get("reference")) for r in here if r.get("reference")})
        if measures:
            lines += ["Error: " + "; ".join(measures) + ".", ""]
        if refs:
            lines += ["Reference: " + "; ".join(refs) + ".", ""]
        if fam == "scaling":
            lines += _scaling_lines(here)
        elif fam == "peers":
            lines += _peer_lines(here)
        elif fam == "stability":
            from .stability import field_summary_lines, summary_lines

            lines += summary_lines(here) + field_summary_lines(here)
        elif fam == "nonlinear":
            from .nonlinear import summary_lines as nonlinear_lines

            lines += nonlinear_lines(here)
        else:
            table = []
            for case in dict.fromkeys(str(r.get("case") or "") for r in here):
                sub = [r for r in here if str(r.get("case") or "") == case]
                for bp in best_points(sub, budgets(sub)):  # decades spanning the case's errors
                    r = bp["row"]
                    table.append(f"| {bp['case']} | {bp['budget']:.0e} | "
                                 + (f"{_label(r)} | {_fmt_t(r)} | {_fmt_e(r['error'])} |"
                                    if r else "none | | |"))
            if table:
                lines += ["Fastest point within each error budget (decades spanning each "
                          "case's errors):", "",
                          "| case | budget | fastest | time | error |", "|---|---|---|---|---|",
                          *table, ""]
        odd = [r for r in here if r.get("status") != "ok"]
        if odd:
            lines += ["Skipped or failed:", ""]
            lines += [f"- {r.get('status')}: {_label(r)}"
                      + (f" ({r['case']})" if r.get("case") else "") + f": {r.get('note', '')}"
                      for r in odd]
            lines.append("")
    if comparison is not None:
        lines += _comparison_lines(comparison)
    return "\n".join(lines) + "\n"


def _scaling_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    from .scaling import fit_exponent

    measured = ok_rows(rows)
    lines = ["| springs | time | peak memory |", "|---|---|---|"]
    lines += [f"| {r.get('springs')} | {_fmt_t(r)} | "
              f"{_fmt_e(r.get('peak_mb'))} MB |" for r in measured]
    if len(measured) >= 2:
        fit = fit_exponent(measured)
        lines += ["", "Fitted exponents (least squares in log-log): "
                  + ", ".join(f"{k} {v:.3g}" for k, v in fit.items()
                              if isinstance(v, float | int)), ""]
    return [*lines, ""]


def _peer_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    measured = ok_rows(rows)
    lines = ["| case | method | time | error | note |", "|---|---|---|---|---|"]
    lines += [f"| {r.get('case')} | {_label(r)} | {_fmt_t(r)} | {_fmt_e(r.get('error'))} | "
              f"{r.get('note') or ''} |" for r in measured]
    return [*lines, ""]


def _comparison_lines(c: Mapping[str, Any]) -> list[str]:
    lines = ["## Against the baseline", "",
             f"{c['matched']} rows matched. Accuracy (checked; worse means the error grew by "
             f"more than {c['rtol']:.0%} + {c['atol']:g}; errors below {c.get('floor', 0):g} "
             f"({', '.join(f'{k} {v:g}' for k, v in (c.get('family_floors') or {}).items())}) "
             f"are round-off, machine-dependent, and compared as equal): "
             f"{len(c['worse'])} worse, {len(c['better'])} better."]
    if c.get("time_ratio_median") is not None:
        lines.append(f"Time (advisory, machines differ): the median ratio now / baseline is "
                     f"{c['time_ratio_median']:.2f}.")
    lines.append("")
    for what in ("worse", "better"):
        for e in c[what]:
            lines.append(f"- {what}: {e['key']}: error {e['base']:.3g} -> {e['new']:.3g}")
    if c["missing"]:
        lines.append(f"- not measured now: {len(c['missing'])} baseline rows "
                     f"(e.g. {c['missing'][0]})")
    if c["new"]:
        lines.append(f"- new rows (not in the baseline): {len(c['new'])}")
    return [*lines, ""]


def comparison_text(c: Mapping[str, Any]) -> str:
    """A few lines for the terminal."""
    return "\n".join(_comparison_lines(c)[2:]).strip()


def write_report(rows: Sequence[dict[str, Any]], out: Path, *, quick: bool,
                 comparison: Mapping[str, Any] | None, seconds: float) -> Any:
    """Write ``bench.csv``, the charts and ``summary.md`` into ``out``; a BenchResult."""
    from . import BenchResult

    out.mkdir(parents=True, exist_ok=True)
    csv = write_csv_atomic(out / "bench.csv", rows)
    charts = _charts(rows, out)
    text = _summary(rows, quick, seconds, comparison, charts)
    summary = write_text_atomic(out / "summary.md", text)
    return BenchResult(rows=list(rows), out=out, csv=csv, summary=summary, charts=charts,
                       comparison=dict(comparison) if comparison is not None else None,
                       seconds=seconds)
