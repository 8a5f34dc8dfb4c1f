"""``report.md``: the study's markdown report, from its metrics alone."""

from __future__ import annotations

from typing import Any

__all__ = ["STIFFNESS_TARGET", "VALIDATION_TARGET", "render_report"]

#: Targets of the paper scene (issue 6): stiffness at zero within 0.5% of EI_interior, and
#: validation centerline RMS error <= 0.2% of L.
STIFFNESS_TARGET = 5e-3
VALIDATION_TARGET = 2e-3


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


def _boundary_layers(est: dict[str, Any]) -> str:
    """"; samples within 2 cell(s) of the clamp and 1 of the tip left out of the fits"."""
    ends = []
    if est.get("clamp_cells"):
        ends.append(f"{est['clamp_cells']} cell(s) of the clamp")
    if est.get("tip_cells"):
        ends.append(f"{est['tip_cells']} {'of' if ends else 'cell(s) of'} the tip")
    return f"; samples within {' and '.join(ends)} left out of the fits" if ends else ""


def _profile_text(lat: dict[str, Any]) -> str:
    """How the scene's per-cell stiffness factors were given (empty for a homogeneous one)."""
    factors = lat.get("resolved_profile")
    if not factors:
        return ""
    span = f"factors {min(factors):.3g} to {max(factors):.3g}"
    if lat.get("sequence"):
        types = ", ".join(f"{k} {v:g}" for k, v in (lat.get("types") or {}).items())
        return f" with the per-cell profile of the sequence {lat['sequence']} ({types})"
    return f" with a per-cell profile ({span})"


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


#: The rule name of the selection by predicted shape (rodlaw.estimators.service.SHAPE_RULE;
#: the report reads metrics only, so it is not imported) and the fewest loads it needs.
_SHAPE_RULE, _MIN_SHAPE_LOADS = "loo-shape-1se", 3
#: The rule of fewer loads (rodlaw.estimators.service.SHARED_CV_RULE).
_SHARED_CV_RULE = "shared-cv-1se"


def _selection_table(sel: dict[str, Any], n_calibration: int | None = None) -> list[str]:
    """The candidate table of the selection, with the rule and the reasons for exclusion
    (``n_calibration``: the number of calibration loads, to say why the shape rule was not
    used)."""
    if sel.get("rule") in (_SHAPE_RULE, _SHARED_CV_RULE):
        return _shape_selection_table(sel, n_calibration)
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
    if sel.get("rule_note"):  # enough loads, but the shape rule could not be used
        lines += ["", f"{sel['rule_note'][0].upper()}{sel['rule_note'][1:]}; the rule above "
                  f"({sel.get('rule')}) was used."]
    elif n_calibration is not None and n_calibration < _MIN_SHAPE_LOADS:
        lines += ["", f"The selection by predicted shape (leave-one-load-out, rule "
                  f"{_SHAPE_RULE}) needs at least {_MIN_SHAPE_LOADS} calibration loads; this "
                  f"scene has {n_calibration}, so the rule above ({sel.get('rule')}) was used."]
    return [*lines, ""]


def _shape_selection_table(sel: dict[str, Any], n_calibration: int | None = None
                           ) -> list[str]:
    """The candidate table of a selection by scores with a standard error (leave-one-load-out
    shape error, or CV error on shared folds), and why the winner won."""
    by_shape = sel.get("rule") == _SHAPE_RULE
    lines = [f"Rule ({sel.get('rule')}): {sel['by']}, among the estimators that are not "
             "excluded. Excluded: a fit, a held-out or a validation prediction that failed, a "
             "stiffness at zero curvature <= 0, or a law that is not monotone inside its "
             "fitted range unless the calibration samples show that maximum (a kink). "
             + ("Scores in units of L." if by_shape else
                f"Folds: {sel.get('scheme') or 'shared'}; scores relative to the RMS moment."),
             ""]
    if not by_shape and n_calibration is not None and n_calibration < _MIN_SHAPE_LOADS:
        lines += [f"The selection by predicted shape (leave-one-load-out, rule {_SHAPE_RULE}) "
                  f"needs at least {_MIN_SHAPE_LOADS} calibration loads; this scene has "
                  f"{n_calibration}. From fewer loads a variation along s and a nonlinearity "
                  "in curvature are told apart only by the folds along s, so the rule leans "
                  "to the fewest effective parameters.", ""]
    rows = []
    for c in sel.get("candidates", []):
        mark = " (selected)" if c["estimator"] == sel["estimator"] else ""
        rows.append([c["estimator"] + mark, _short(c["chosen"]) if c.get("chosen") else "n/a",
                     _g(c.get("score"), 4), _g(c.get("score_std_error"), 3),
                     _g(c.get("effective_parameters"), 3),
                     "yes" if c.get("within_one_se") else "no",
                     _cell(c["excluded"]) if c.get("excluded") else "no"])
    lines += _table(["candidate", "basis chosen", "leave-one-load-out shape error" if by_shape
                     else "CV error on shared folds", "standard error",
                     "effective parameters", "within 1 SE of the best", "excluded (why)"], rows)
    if sel["estimator"] is None:
        lines += ["", "**Every candidate was excluded: no law is selected.**"]
    elif sel.get("why"):
        lines += ["", f"Why {sel['estimator']}: {sel['why']}."]
    if sel.get("rule_note"):
        lines += ["", f"{sel['rule_note'][0].upper()}{sel['rule_note'][1:]}."]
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
    lines = [f"# rodlaw study: {metrics['scene']['name']}", ""]
    for section in (_summary_section, _scene_section, _law_section, _nonlinear_section,
                    _axes_section, _profile_section, _validation_section,
                    _output_error_section, _ground_truth_section, _closing_section):
        lines += section(metrics, rendered)
    return "\n".join(lines)


def _summary_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """The summary: what was run, the selection, the targets."""
    sc = metrics["scene"]
    lat = sc["lattice"]
    ref = metrics["reference"]
    ests = metrics["estimators"]
    sel = metrics["selected"]
    L = lat["cells"] * lat["spacing"]
    ei = ref["EI_interior"]
    lines: list[str] = []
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
    return lines


def _scene_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """The scene table."""
    sc = metrics["scene"]
    lat = sc["lattice"]
    L = lat["cells"] * lat["spacing"]
    lines: list[str] = []
    lines += ["", "## Scene", ""]
    stiff = lat["stiffness"]
    stiff_text = (", ".join(f"{k} {v:g}" for k, v in stiff.items()) if isinstance(stiff, dict)
                  else f"{stiff:g} (every spring)")
    meas = sc["measurement"]
    lines += _table(["item", "value"], [
        ["name / source", f"{sc['name']} / {metrics.get('scene_source', '')}"],
        ["lattice", f"{lat['cells']} cells, section {lat['section'][0]}x{lat['section'][1]}, "
                    f"spacing {lat['spacing']:g}, L = {L:g}"],
        ["spring stiffness", stiff_text + _profile_text(lat)],
        *[[f"calibration {i + 1}", _load_text(ld)] for i, ld in enumerate(sc["calibration"])],
        *[[f"validation {i + 1}", _load_text(ld)] for i, ld in enumerate(sc["validation"])],
        ["measurement", f"centerline{' and section frames' if meas['frames'] else ''}"
                        + (f" at {meas['stations']} stations" if meas.get("stations") else
                           " at every station")
                        + f", noise std {meas['noise']:g} per coordinate, seed {meas['seed']}"],
        ["estimators", ", ".join(sc["estimators"]["use"])
         + (" (odd laws)" if sc["estimators"].get("odd") else "")
         + _boundary_layers(sc["estimators"])],
        ["rod model", f"{metrics['model']} ({', '.join(metrics['models'])})"],
        ["versions", ", ".join(f"{k} {v}" for k, v in metrics.get("versions", {}).items())],
    ])
    return lines


def _law_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """The stiffness references, the estimated laws and the selection."""
    ref = metrics["reference"]
    ests = metrics["estimators"]
    sel = metrics["selected"]
    lines: list[str] = []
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
              "band (dashed: its extension beyond the fitted range, linear or through a kink "
              "just beyond it), and below, the deviation from a straight line through the "
              "samples.", ""]
    along_s = [name for name, e in ests.items() if "identifiability" in e]
    if along_s:  # no single curve q(kappa): the EI(s) chart shows them
        lines += [f"Laws that vary along s ({', '.join(along_s)}) are not drawn in this chart "
                  "(one curve per cell): their stiffness along s is in the next section; "
                  "their stiffness at 0 below is the median over the identified cells.", ""]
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
    lines += ["## Selection", "", *_selection_table(sel, len(metrics.get("calibration", [])))]

    return lines


def _nonlinear_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """A nonlinear lattice: its own section law (traced by tip moments) and each law against
    it (the limit moment, the RMS error over the fitted range)."""
    curve = (metrics.get("reference") or {}).get("section_law_curve")
    if not curve:
        return []
    k = curve.get("kappa") or []
    q = curve.get("moment") or []
    lim = curve.get("limit_moment")
    lines = ["## The lattice's own nonlinear law", "",
             f"The interior section law traced by pure tip moments "
             f"({len(k)} points up to curvature {max(k, default=0.0):.4g} and moment "
             f"{max(q, default=0.0):.4g}; the black line of the law chart): "
             + (f"a limit point at moment **{lim:.6g}** (curvature "
                f"{curve.get('limit_curvature', float('nan')):.4g}); past it the lattice "
                "localizes, and no load beyond it has an equilibrium."
                if lim is not None else "no limit point up to the largest load's moment.")
             + (f" {_cell(curve['note'])}" if curve.get("note", "").startswith("the trace")
                else ""), ""]
    rows = []
    for name, e in metrics["estimators"].items():
        lm = e.get("limit_moment")
        rel = (f" ({100 * (lm / lim - 1):+.2f}%)" if lm is not None and lim else "")
        err = e.get("law_error_vs_curve")
        rows.append([name, f"{100 * err:.3f}%" if err is not None else "",
                     (f"{lm:.6g}{rel}" if lm is not None else "none in range")])
    lines += _table(["law", "RMS error vs the section law / moment range",
                     "limit moment (vs the lattice's)"], rows)
    return [*lines, ""]


def _axes_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """3-D: each estimator's law per axis against the lattice's references, the family each
    axis chose, and the 3x3 stiffness matrix at small curvature with its couplings."""
    ref_axes = (metrics.get("reference") or {}).get("axes")
    ests = metrics["estimators"]
    fitted = [e for e in ests.values() if len(e.get("axes") or {}) > 1]
    if not ref_axes or not fitted:
        return []
    axes = [a for a in ("bend1", "bend2", "twist") if any(a in e["axes"] for e in fitted)]
    lines = ["## One law per axis (3-D)", "",
             "Each axis's law is fitted to that axis's samples (section-frame curvature or "
             "twist rate against the body moment), with its own cross-validation; the "
             "stiffness at zero curvature against the lattice's interior section law under a "
             "small pure tip moment about that axis (bend1: a1, bend2: a2, twist: a3, GJ):", ""]
    rows = [["reference (lattice, interior)"]
            + [_g(ref_axes[a]["EI_interior"], 6) if a in ref_axes else "" for a in axes]]
    for name, e in ests.items():
        if len(e.get("axes") or {}) < 2:
            continue
        cells = []
        for a in axes:
            info = e["axes"].get(a)
            if info is None:
                cells.append("linear GJ (see torsion)" if a == "twist" else "")
                continue
            k0 = info["stiffness_at_zero"]
            rel = k0 / ref_axes[a]["EI_interior"] - 1 if a in ref_axes else None
            cells.append(f"{_g(k0, 6)} ({100 * rel:+.3f}%)" if rel is not None else _g(k0, 6))
        rows.append([name, *cells])
    lines += _table(["law", *axes], rows)
    per_axis = metrics.get("per_axis") or {}
    if per_axis.get("axes"):
        lines += ["", "Chosen per axis (cross-validation on folds shared by the homogeneous "
                  "families, one standard error toward fewer parameters): "
                  + "; ".join(f"{a}: {v['estimator']}" for a, v in per_axis["axes"].items())
                  + ". " + _cell(per_axis.get("note", "")).capitalize() + "."]
    km = metrics.get("stiffness_matrix")
    if km and km.get("K") is not None:
        k, band, c = km["K"], km["band"], km["couplings"]
        names = ["bend1", "bend2", "twist"]
        lines += ["", f"The 3x3 stiffness matrix at small curvature, `q = K kappa`, fitted "
                  f"to the interior samples (s in [{km['s_range'][0]:g}, "
                  f"{km['s_range'][1]:g}]) of every calibration load ({km['band_kind']} "
                  "bands):", ""]
        lines += _table(["K", *names], [
            [names[i]] + [f"{_g(k[i][j], 5)} [{_g(band[i][j][0], 4)}, {_g(band[i][j][1], 4)}]"
                          for j in range(3)] for i in range(3)])
        lines += ["", "Couplings K_ij / sqrt(K_ii K_jj): "
                  + ", ".join(f"{names[i]}-{names[j]} {c[i][j]:.2g} "
                              f"[{km['coupling_band'][i][j][0]:.2g}, "
                              f"{km['coupling_band'][i][j][1]:.2g}]"
                              for i in range(3) for j in range(i + 1, 3)) + "."]
    elif km:
        lines += ["", f"The 3x3 stiffness matrix: {_cell(km.get('note', ''))}."]
    return [*lines, ""]


def _profile_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """EI(s): the stiffness-profile chart, the per-cell error, the identifiability advice (a
    lattice that varies along s only); then the heat map of psi(kappa, s) (a scene that fits
    the tensor law, :func:`_heatmap_lines`)."""
    ests, ref = metrics["estimators"], metrics["reference"]
    if not _has_profile_chart(metrics):
        return _heatmap_lines(metrics)
    lines = ["", "## Bending stiffness along s", "",
             "![stiffness profile](stiffness-profile.png)", "",
             "Each estimator's EI per cell with its band (homogeneous laws: their stiffness at "
             "zero at every cell) against the reference: the homogeneous lattice's interior "
             "section law (EI = "
             f"{_g(ref.get('EI_interior_homogeneous', ref['EI_interior']), 6)}) times each "
             "cell's stiffness factor. From centerlines alone a band can be wide: it says how "
             "much of EI(s) the calibration loads identify."
             + (" Grey dots: the lattice's own section law per cut (section moment over "
                "section-frame curvature, least squares over the calibration loads; error "
                "bars: the spread of the loads), a reference, not the target: what counts is "
                "the predicted centerline." if ref.get("section_law_per_cut") else ""), ""]
    rows = []
    for name, e in ests.items():
        prof = e.get("stiffness_profile")
        if not prof:
            continue
        err = prof.get("error_vs_reference") or {}
        ident = prof.get("identified")
        rows.append([name, *(("n/a" if err.get(k) is None else f"{100 * err[k]:.2f}%")
                             for k in ("rms_relative", "rms_relative_interior",
                                       "max_relative")),
                     f"{sum(ident)} of {len(ident)}" if ident is not None else "",
                     _g(e.get("n_effective_parameters"), 3)])
    margin = next((p["error_vs_reference"]["interior_margin_cells"] for e in ests.values()
                   if (p := e.get("stiffness_profile")) and p.get("error_vs_reference")), None)
    lines += _table(["estimator", "EI RMS error vs reference",
                     f"interior cells{f' (without {margin} at each end)' if margin else ''}",
                     "max error", "cells identified", "effective parameters"], rows)
    advice = [(name, e["identifiability"].get("advice")) for name, e in ests.items()
              if isinstance(e.get("identifiability"), dict)
              and e["identifiability"].get("advice")]
    if advice:
        lines += ["", "Identifiability (what the calibration loads determine)"
                  + (" in the samples' design (q = EI kappa per cell; what the centerlines "
                     "themselves determine is below)" if _has_shapes(ests) else "") + ":", ""]
        lines += [f"- {name}: {text}" for name, text in advice]
    lines += _shape_identifiability_lines(ests)
    return [*lines, "", *_heatmap_lines(metrics)]


def _has_shapes(ests: dict[str, Any]) -> bool:
    return any(isinstance(e.get("identifiability"), dict)
               and isinstance(e["identifiability"].get("shapes"), dict) for e in ests.values())


def _shape_identifiability_lines(ests: dict[str, Any]) -> list[str]:
    """What the centerlines themselves identify (``identifiability.shapes``): a table and each
    estimator's advice (the extra loads that would identify more)."""
    shapes = {name: sh for name, e in ests.items()
              if isinstance(e.get("identifiability"), dict)
              and isinstance(sh := e["identifiability"].get("shapes"), dict)}
    if not shapes:
        return []
    lines = ["", "Identifiability from the shapes: the exact sensitivities of the calibration "
             "centerlines to each cell's log stiffness at the fitted law, linearized; sigma = "
             "max(measurement noise, the fitted rod's RMS residual on its own calibration "
             "centerlines). A direction (or cell) is identified when its band lies within the "
             "identify factor; the stiffness profile's band above is the wider of this band "
             "and the estimator's own. Typed laws are assessed in their own parameters (one "
             "stiffness per type), the others per cell.", ""]
    rows = []
    for name, sh in shapes.items():
        if not sh.get("run"):
            rows.append([name, "not assessed", "", "", "", "", _cell(sh.get("note", ""))])
            continue
        ident = sh["identified"]
        best = next((c for c in sh.get("candidates", []) if c["name"] == sh["best_candidate"]),
                    None)
        extra = ("none assessed" if best is None else
                 f"{best['name']}: {best['n_identified']} directions, "
                 f"{best['n_cells_identified']} cells")
        what = ("per cell" if sh["parameterization"] == "cells"
                else f"per type ({', '.join(sh['labels'])})")
        rows.append([name, what, f"{sh['n_identified']} of {sh['n_parameters']}",
                     _g(sh["condition_number"], 3), _g(sh["sigma_over_L"], 3),
                     f"{sum(ident)} of {len(ident)}", extra])
    lines += _table(["estimator", "parameters", "directions identified", "condition number",
                     "sigma / L", "cells identified", "best extra load"], rows)
    lines += ["", "What the shapes identify, and the loads that would identify the rest:", ""]
    lines += [f"- {name}: {sh['advice']}" for name, sh in shapes.items()
              if sh.get("run") and sh.get("advice")]
    return lines


def _has_profile_chart(metrics: dict[str, Any]) -> bool:
    """``stiffness-profile.png`` is written: the lattice varies along s and some estimator has
    a stiffness profile (:func:`rodlaw.study.chart_helper.profile_job`)."""
    return metrics["reference"].get("profile") is not None and any(
        e.get("stiffness_profile") for e in metrics["estimators"].values())


def _heatmap_estimator(metrics: dict[str, Any]) -> str | None:
    """The estimator drawn in ``psi-heatmap.png`` (None: none is fitted;
    :func:`rodlaw.study.chart_helper.heatmap_job`)."""
    from .chart_helper import PSI_HEATMAP_ESTIMATORS

    return next((n for n in PSI_HEATMAP_ESTIMATORS if n in metrics["estimators"]), None)


def _heatmap_lines(metrics: dict[str, Any]) -> list[str]:
    """The heat map of the general law psi(kappa, s) (a scene that fits it)."""
    name = _heatmap_estimator(metrics)
    if name is None:
        return []
    e = metrics["estimators"][name]
    return ["", f"## The law psi(kappa, s) of the {name} estimator", "",
            "![psi(kappa, s)](psi-heatmap.png)", "",
            f"The {name} law ({_short(e['chosen'])}) over arc length and curvature, as its "
            "relative deviation from the homogeneous linear law EI_ref kappa (EI_ref the "
            "lattice's interior section law): vertical stripes are variation along s, "
            "horizontal bands nonlinearity in kappa. Points: the calibration samples it was "
            "fitted on (where the law is supported); dashed: its fitted curvature range, "
            "beyond which it continues linearly.", ""]


def _validation_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """One subsection per validation load."""
    lines = ["## Validation", ""]
    for i, base in enumerate(metrics["validation"]):
        lines += _validation_load(metrics, rendered, i, base)
    return lines


def _validation_load(metrics: dict[str, Any], rendered: bool, i: int,
                     base: dict[str, Any]) -> list[str]:
    """Validation load ``i``: its charts, the table of the laws, the lattice."""
    ests = metrics["estimators"]
    lines: list[str] = []
    bu = base["best_uniform"]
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
        return lines
    beyond = base.get("beyond_limit")
    if beyond:
        agree = beyond.get("agree") or []
        lines += [f"**Beyond the lattice's limit load**: {_cell(beyond['lattice']['note'])}. "
                  "A law agrees when its rod reports that the load asks more moment than the "
                  "law can carry; one that predicts an equilibrium (or fails otherwise) "
                  "disagrees and is excluded from the selection. Agree: "
                  + (", ".join(agree) or "none") + ".", ""]
        rows = [[name, "yes" if r.get("beyond_limit") else "no",
                 _g(r.get("limit_moment")), _g(r.get("demanded_moment")),
                 _cell(r.get("error") or "")]
                for name, e in ests.items() for r in [e["validation"][i]]]
        return lines + _table(["law", "agrees", "law's limit moment", "demanded",
                               "what the rod said"], rows) + [""]
    if any(e["validation"][i].get("converged", True) for e in ests.values()) or \
            bu["centerline_rms_error"] is not None:
        lines += [f"![centerline {i + 1}](centerline-{i + 1}.png)", ""]
    if rendered:
        lines += [f"![lattice, validation load {i + 1}](lattice-validation-{i + 1}.png)",
                  ""]
    rows = _validation_rows(metrics, i, base)
    lines += _table(["law", "RMS error / L", "max error / L", "tip error / L",
                     "x best uniform", "model", "extrapolated"], rows)
    turns = [(name, e["validation"][i]) for name, e in ests.items()
             if e["validation"][i].get("tip_rotation_error") is not None]
    if turns and base.get("tip_rotation_angle"):
        lines += ["", f"Tip section: the lattice's turns by {base['tip_rotation_angle']:.4g} rad "
                  "(its shear angle included, which an unshearable rod does not have); each "
                  "law's tip section differs from it by "
                  + ", ".join(f"{name} {r['tip_rotation_error']:.3g} rad "
                              f"({100 * r['tip_rotation_relative']:.3g}% of the angle)"
                              for name, r in turns) + "."]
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
    return lines


def _validation_rows(metrics: dict[str, Any], i: int, base: dict[str, Any]
                     ) -> list[list[str]]:
    """The rows of validation load ``i``'s table: each law, output error, uniform laws."""
    ests = metrics["estimators"]
    bu, hom = base["best_uniform"], base["homogenized"]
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
        rows.append(_output_law_row(
            f"output-error ({oe['family']}, EI(0) = {oe['stiffness_at_zero']:.6g}, fitted "
            "through the forward solver)", oe["validation"][i], base["model"]))
    oef = metrics.get("output_error_field") or {}
    if oef.get("run") and oef.get("validation"):
        rows.append(_output_law_row(
            f"output-error-field ({oef['description']}, {oef['effective_parameters']:.3g} "
            "effective "
            "parameters, fitted through the forward solver)", oef["validation"][i],
            base["model"]))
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
    return rows


def _output_law_row(label: str, r: dict[str, Any], model: str) -> list[str]:
    """A validation table row of a law fitted to the centerlines (output-error)."""
    if not r.get("converged"):
        return [label, "failed", "", "", "", "", _cell(r.get("failed") or r.get("error", ""))]
    return [label, f"{100 * r['centerline_rms_error']:.4f}%",
            f"{100 * r['centerline_max_error']:.4f}%", "", _g(r.get("ratio_to_best_uniform"), 3),
            model, ""]


def _output_error_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """The output-error estimation."""
    lines: list[str] = []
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
    oef = metrics.get("output_error_field") or {}
    if oef:
        lines += ["### One stiffness per cell, fitted to the centerlines", ""]
        if oef.get("run"):
            err = (oef["stiffness_profile"].get("error_vs_reference") or {})
            lines += [
                f"Each cell's EI fitted to all calibration centerlines at once through the "
                f"forward solver with exact sensitivities (rodlaw.estimators."
                f"fit_output_error_field): {oef['description']}, roughness penalty "
                f"{oef['penalty']:.3g}, chosen by "
                f"{oef['penalty_rule']} ({_cell(oef['penalty_reason'])}), "
                f"{oef['effective_parameters']:.3g} effective parameters, condition number "
                f"of the centerline Jacobian {oef['condition_number']:.3g}, "
                f"{len(oef['unidentified_cells'])} cell(s) not identified, "
                f"{oef['seconds']:.3g} s."
                + (f" Per-cell EI against the reference: {100 * err['rms_relative']:.2f}% RMS "
                   f"({100 * err['rms_relative_interior']:.2f}% over the interior cells)."
                   if err else ""),
                "A candidate of the selection by shape; its validation errors are in the "
                "tables above."]
        else:
            lines += [f"Not run: {oef.get('note', '')}."]
        lines += [""]
    return lines


def _ground_truth_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """The inverse against the lattice's sections."""
    lines: list[str] = []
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
    return lines


def _closing_section(metrics: dict[str, Any], rendered: bool) -> list[str]:
    """Calibration renders, notes, timings and the files."""
    sc = metrics["scene"]
    lines: list[str] = []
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
              "`metrics.json` (every number above), `shape-calibration-<i>.csv` (each "
              "measured calibration centerline: s, x, y, z, as `rodlaw estimate --shape` "
              "reads it), `law.png`, `centerline-<i>.png`, "
              + ("`stiffness-profile.png` (EI(s)), " if _has_profile_chart(metrics) else "")
              + ("`psi-heatmap.png` (psi(kappa, s)), " if _heatmap_estimator(metrics) else "")
              + "`lattice-<calibration|validation>-<i>.vtu`"
              + (" and `.png`" if rendered else "")
              + " (deformed lattices, strain per spring), `rod-<estimator>-<i>.vtu` (the "
              "predicted centerlines); open the VTK files in ParaView.", ""]
    return lines
