"""Charts of rodlaw results with matplotlib's object-oriented API and the Agg canvas.

* :func:`law_chart`: the estimated constitutive law, moment against curvature: the samples of
  each load case, each fitted estimator's curve (solid on its fitted range ``domain_``, dashed
  on the linear extension beyond it) with its confidence band, the true law when known, and
  beneath it the deviation of everything from a reference (the true law, else a straight-line
  fit of the samples), where the estimators' differences are visible.
* :func:`centerline_chart`: the paper's last figure: lattice stations as dots, each rod
  prediction as a curve in the bending plane, an optional band, and beneath it the centerline
  error along s, ``e_i = |c_i - r(s_i)| / L`` (DESIGN.md), with RMS and max in the legend.
* :func:`law_heatmap_chart`: a law along s, psi(kappa, s), as a heat map over (s, kappa): its
  relative deviation from a homogeneous linear law, the calibration samples overlaid.
* :func:`speed_accuracy_chart`: wall time against error, log-log, one series per method, the
  Pareto front marked; :func:`pareto_front` is its vectorized non-dominance mask.

Every chart function returns the :class:`matplotlib.figure.Figure` (a figure of its own with an
Agg canvas: no pyplot, no global state) and, when ``path`` is given, also writes it there as
PNG, SVG or PDF (chosen by the extension) whole or not at all: the image goes to a temporary
file in the same folder, which is then renamed onto ``path``. The pixel size of a PNG is
``figsize * dpi``. Colours are the Okabe-Ito palette (colour-blind safe), extended by Paul Tol's
"muted" colours for more than seven series, and series are told apart by marker as well.
"""

from __future__ import annotations

import logging
import math
import os
import textwrap
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import Formatter, ScalarFormatter

from rodlaw.core import atomic_file

from .shapes import centerline_error
from .shapes import curve_at as _positions_at
from .shapes import curve_of as _curve
from .shapes import stations_of as _stations

__all__ = ["centerline_chart", "centerline_error", "law_chart", "law_heatmap_chart",
           "pareto_front", "save_figure", "speed_accuracy_chart", "stiffness_profile_chart"]

log = logging.getLogger("rodlaw.viz")

# Okabe-Ito without yellow (poor contrast on white), then Paul Tol's muted palette.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#882255",
           "#332288", "#999933", "#44AA99", "#AA4499", "#DDCC77", "#117733", "#CC6677")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h", "*", "p")
FORMATS = (".png", ".svg", ".pdf")
_SAMPLE_COLOUR = "0.3"
_TRUTH_COLOUR = "black"


# --------------------------------------------------------------------------- figures and files
def _figure(figsize: tuple[float, float], dpi: float) -> Figure:
    """A figure with its own Agg canvas and constrained ("tight") layout."""
    w, h = _pair(figsize, "figsize")
    if not (np.isfinite(dpi) and dpi > 0):
        raise ValueError(f"dpi must be a positive number, got {dpi!r}")
    fig = Figure(figsize=(w, h), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _pair(value: Any, name: str) -> tuple[float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be two positive numbers (width, height in inches), "
                         f"got {value!r}")
    return float(arr[0]), float(arr[1])


def _check_path(path: str | os.PathLike[str]) -> Path:
    """The output path, checked before anything is drawn (ValueError naming it if unusable)."""
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise ValueError(f"path {str(p)!r}: unsupported extension {p.suffix!r}; use one of "
                         f"{', '.join(FORMATS)}")
    if p.is_dir():
        raise ValueError(f"path {str(p)!r} is a folder, not a file")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"path {str(p)!r}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"path {str(p)!r}: folder {str(folder)!r} is not writable")
    return p


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: float = 150) -> Path:
    """Write ``fig`` to ``path`` atomically (temporary file in the same folder, then rename).

    The format follows the suffix (.png, .svg, .pdf). A missing or unwritable folder is a
    ValueError naming the path; on any failure no partial file is left.
    """
    return _save(fig, path, dpi)


def _save(fig: Figure, path: str | os.PathLike[str], dpi: float) -> Path:
    """Write ``fig`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    p = _check_path(path)
    try:
        with atomic_file(p) as tmp, open(tmp, "wb") as fh:
            fig.savefig(fh, format=p.suffix[1:].lower(), dpi=dpi)
    except OSError as exc:
        raise ValueError(f"path {str(p)!r} could not be written: {exc}") from exc
    log.info("wrote %s", p)
    return p


def _finish(fig: Figure, path: str | os.PathLike[str] | None, dpi: float) -> Figure:
    if path is not None:
        _save(fig, path, dpi)
    return fig


def _style(ax: Any) -> None:
    ax.grid(True, which="major", color="0.88", linewidth=0.8)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)


def _colour(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


class _SciFormatter(ScalarFormatter):
    """``ticklabel_format(style="sci", scilimits=limits, useMathText=True)``, tick labels as text.

    The offset (``x10^-3``) stays mathtext. A tick label would be ``$\\mathdefault{0.05}$``,
    which mathtext draws in the text font, as the plain label looks; parsing one per label
    took a sixth of the law chart's drawing time.
    """

    _HEAD, _TAIL = "$\\mathdefault{", "}$"

    def __init__(self, limits: tuple[int, int]) -> None:
        super().__init__(useMathText=True)
        self.set_scientific(True)
        self.set_powerlimits(limits)

    def __call__(self, x: float, pos: int | None = None) -> str:
        label = super().__call__(x, pos)
        inner = label[len(self._HEAD):-len(self._TAIL)]
        if label.startswith(self._HEAD) and label.endswith(self._TAIL) and not any(
                c in inner for c in "$\\{}^_"):
            return inner
        return label  # anything else stays as matplotlib made it


# --------------------------------------------------------------------------- Pareto front
def pareto_front(times: Any, errors: Any) -> np.ndarray:
    """Mask of the points that no other point dominates (faster and more accurate).

    Point i is dominated when another point j has ``times[j] <= times[i]`` and
    ``errors[j] <= errors[i]`` with at least one of the two strict: nothing is gained by
    choosing i over j. Ties: points with the same time and the same error do not
    dominate each other (all of them are on the front when one is); a point with the
    same time as another but a larger error (or the same error and a longer time) is
    dominated. A single point is on the front. O(n log n): one lexicographic sort and a
    running minimum, no loop over points.

    Parameters
    ----------
    times : array_like of shape (n,)
        Cost of each point (e.g. seconds); smaller is better.
    errors : array_like of shape (n,)
        Error of each point; smaller is better.

    Returns
    -------
    ndarray of bool, shape (n,)
        True where the point is on the Pareto front.

    Raises
    ------
    ValueError
        If the inputs are not 1-D of the same length or hold NaN.

    Examples
    --------
    >>> pareto_front([1.0, 2.0, 3.0, 2.0], [3.0, 1.0, 0.5, 2.0]).tolist()
    [True, True, True, False]
    """
    t = np.asarray(times, dtype=float)
    e = np.asarray(errors, dtype=float)
    if t.ndim != 1 or e.ndim != 1 or t.shape != e.shape:
        raise ValueError(f"times and errors must be 1-D arrays of the same length, got shapes "
                         f"{t.shape} and {e.shape}")
    if np.isnan(t).any() or np.isnan(e).any():
        raise ValueError("times and errors must not hold NaN")
    n = t.size
    if n == 0:
        return np.zeros(0, dtype=bool)
    order = np.lexsort((e, t))  # by time, then by error
    ts, es = t[order], e[order]
    new = np.ones(n, dtype=bool)
    new[1:] = (ts[1:] != ts[:-1]) | (es[1:] != es[:-1])
    start = np.maximum.accumulate(np.where(new, np.arange(n), 0))  # first index of the tie group
    running = np.minimum.accumulate(es)
    # smallest error among the points strictly before this point's tie group (lexicographically):
    # all faster points and the equally fast, more accurate ones
    before = np.where(start > 0, running[np.maximum(start - 1, 0)], np.inf)
    mask = np.empty(n, dtype=bool)
    mask[order] = (start == 0) | (before > es)
    return mask


# --------------------------------------------------------------------------- law chart
def _is_pair(obj: Any) -> bool:
    """A (kappa, moment) pair: two 1-D numeric arrays (not LawSamples)."""
    if hasattr(obj, "kappa") or isinstance(obj, str | bytes | Mapping):
        return False
    if not (isinstance(obj, Sequence | np.ndarray) and len(obj) == 2):
        return False
    try:
        return all(np.ndim(np.asarray(x, dtype=float)) == 1 for x in obj)
    except (TypeError, ValueError):
        return False


def _one_case(obj: Any, where: str, second: str = "moment") -> tuple[np.ndarray, np.ndarray]:
    """(kappa, ``second``) of one load case: a LawSamples (attributes ``kappa`` and ``second``)
    or a pair of 1-D arrays; ``second`` is ``"moment"`` (law charts) or ``"s"`` (heat maps)."""
    if hasattr(obj, "kappa") and hasattr(obj, second):
        k, v = obj.kappa, getattr(obj, second)
    elif _is_pair(obj):
        k, v = obj
    else:
        raise ValueError(f"{where} must be a LawSamples or a (kappa, {second}) pair of 1-D "
                         f"arrays, got {type(obj).__name__}")
    k, v = np.asarray(k, dtype=float), np.asarray(v, dtype=float)
    if k.ndim != 1 or k.shape != v.shape:
        raise ValueError(f"{where}: kappa and {second} must be 1-D arrays of the same length, "
                         f"got shapes {k.shape} and {v.shape}")
    if k.size == 0:
        raise ValueError(f"{where} is empty (no samples)")
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(v))):
        raise ValueError(f"{where}: kappa and {second} must be finite")
    return k, v


def _sample_cases(samples: Any, second: str, empty_hint: str = ""
                  ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, kappa, ``second``) per load case from a LawSamples, a (kappa, ``second``) pair,
    or a sequence or mapping of them (see `_one_case`)."""
    if isinstance(samples, Mapping):
        items = [(str(k), v, f"samples[{k!r}]") for k, v in samples.items()]
    elif hasattr(samples, "kappa") or _is_pair(samples):
        items = [("samples", samples, "samples")]
    elif isinstance(samples, Sequence) and not isinstance(samples, str | bytes):
        items = [(f"load case {i + 1}", v, f"samples[{i}]") for i, v in enumerate(samples)]
    else:
        raise ValueError(f"samples must be a LawSamples, a (kappa, {second}) pair, or a sequence "
                         f"or mapping of them, got {type(samples).__name__}")
    if not items:
        raise ValueError(f"samples is empty (no load case){empty_hint}")
    return [(label, *_one_case(v, where, second)) for label, v, where in items]


def _law_cases(samples: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, kappa, moment) per load case."""
    if samples is None:
        raise ValueError("samples is empty (None)")
    return _sample_cases(samples, "moment")


def _default_name(est: Any) -> str:
    name = getattr(est, "name", None)
    if isinstance(name, str) and name:
        return name
    cls = type(est).__name__
    return (cls[: -len("Estimator")] if cls.endswith("Estimator") and cls != "Estimator"
            else cls).lower()


def _estimators(estimators: Any) -> list[tuple[str, Any]]:
    if estimators is None:
        return []
    if isinstance(estimators, Mapping):
        items = [(str(k), v) for k, v in estimators.items()]
    elif callable(getattr(estimators, "predict", None)):
        items = [(_default_name(estimators), estimators)]
    elif isinstance(estimators, Sequence) and not isinstance(estimators, str | bytes):
        items = [(_default_name(e), e) for e in estimators]
    else:
        raise ValueError("estimators must be a fitted estimator, a sequence of them or a mapping "
                         f"name -> estimator, got {type(estimators).__name__}")
    seen: dict[str, int] = {}
    out = []
    for name, est in items:
        if not callable(getattr(est, "predict", None)):
            raise ValueError(f"estimators[{name!r}] has no predict method "
                             f"({type(est).__name__})")
        seen[name] = seen.get(name, 0) + 1
        out.append((name if seen[name] == 1 else f"{name} #{seen[name]}", est))
    return out


def _complexity_text(est: Any) -> str:
    """The chosen complexity as the estimator states it (``selection_``), else ``complexity_``."""
    sel = getattr(est, "selection_", None)
    if isinstance(sel, str) and " by " in sel:
        return sel.split(" by ", 1)[0]
    c = getattr(est, "complexity_", None)
    if c is None:
        return ""
    return f"complexity={c:.3g}" if isinstance(c, float) else f"complexity={c}"


def _domain(est: Any, name: str, default: tuple[float, float]) -> tuple[float, float]:
    d = getattr(est, "domain_", None)
    if d is None:
        return default
    arr = np.asarray(d, dtype=float)
    if arr.shape != (2,):
        raise ValueError(f"estimators[{name!r}] was fitted on {arr.shape[0]} columns of X: the "
                         "law chart needs a one-column fit (moment against curvature)")
    return float(arr[0]), float(arr[1])


def _truth(true_law: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    if true_law is None:
        return None
    if callable(getattr(true_law, "moment", None)):
        return lambda k: np.asarray(true_law.moment(k), dtype=float)
    if callable(true_law):
        return lambda k: np.asarray(true_law(k), dtype=float)
    raise ValueError("true_law must be a Law (with moment(kappa)) or a callable kappa -> moment, "
                     f"got {type(true_law).__name__}")


def _predict(est: Any, name: str, k: np.ndarray) -> np.ndarray:
    try:
        q = np.asarray(est.predict(k), dtype=float).reshape(-1)
    except Exception as exc:  # not fitted, wrong input: say which estimator
        raise ValueError(f"estimators[{name!r}] could not predict (is it fitted?): {exc}") from exc
    if q.shape != k.shape:
        raise ValueError(f"estimators[{name!r}].predict returned shape {q.shape} for {k.shape}")
    return q


def _band(est: Any, name: str, k: np.ndarray, level: float
          ) -> tuple[np.ndarray, np.ndarray] | None:
    if not callable(getattr(est, "predict_band", None)):
        log.warning("law_chart: %s has no predict_band: no band drawn", name)
        return None
    try:
        lo, up = est.predict_band(k, level=level)
    except ValueError as exc:
        log.warning("law_chart: no band for %s: %s", name, exc)
        return None
    return np.asarray(lo, dtype=float), np.asarray(up, dtype=float)


def _reference(truth: Callable[[np.ndarray], np.ndarray] | None, k: np.ndarray, q: np.ndarray
               ) -> tuple[Callable[[np.ndarray], np.ndarray], str]:
    """What the deviation panel subtracts: the true law, else the samples' least-squares line."""
    if truth is not None:
        return truth, r"$q - q_\mathrm{true}$"
    a = np.column_stack([np.ones_like(k), k])
    coef = np.linalg.lstsq(a, q, rcond=None)[0]
    return (lambda x: coef[0] + coef[1] * np.asarray(x, dtype=float)), r"$q - $ line fit"


def _limits(y: np.ndarray, pad: float = 0.06) -> tuple[float, float]:
    """Axis limits around finite values y, padded by ``pad`` of their range."""
    y = y[np.isfinite(y)]
    lo, hi = float(y.min()), float(y.max())
    span = hi - lo
    if span <= 1e-12 * max(abs(lo), abs(hi), 1e-300):
        span = max(abs(hi), 1e-12)
    return lo - pad * span, hi + pad * span


def _reference_curve(panels: Any, extent: list[list[np.ndarray]], curve: Any, label: str,
                     lo: float) -> Any:
    """Draw a traced reference law on each panel (and its odd mirror where the chart shows
    negative curvatures); returns the legend handle."""
    k, q = (np.asarray(v, dtype=float).ravel() for v in curve)
    if k.shape != q.shape or k.size < 2 or not (np.all(np.isfinite(k))
                                                 and np.all(np.isfinite(q))):
        raise ValueError("reference_curve must be two finite arrays of the same length >= 2")
    if lo < 0 and k.min() >= 0:  # an odd law: its mirror image too
        k, q = np.concatenate([-k[::-1], k]), np.concatenate([-q[::-1], q])
    h = None
    for p, (a, off) in enumerate(panels):
        y = q - off(k)
        h = a.plot(k, y, color=_TRUTH_COLOUR, lw=1.1, marker=".", ms=3, zorder=5,
                   gid="reference-curve", label=label)[0]
        extent[p].append(y)
    return h


def law_chart(samples: Any, estimators: Any = None, *, true_law: Any = None, band: bool = True,
              level: float = 0.95, extend: float = 0.15, deviation: bool = True,
              reference_curve: Any = None, reference_label: str = "reference",
              path: str | os.PathLike[str] | None = None, title: str | None = None,
              xlabel: str = r"curvature $\kappa$ (1/length)",
              ylabel: str = r"moment $q$ (force$\cdot$length)",
              figsize: tuple[float, float] = (7.0, 6.0), dpi: float = 150) -> Figure:
    """Moment against curvature: samples, fitted laws with confidence bands, the true law.

    The upper axes show the samples of each load case (hollow markers, one marker per case),
    each estimator's curve (solid on its fitted range ``domain_``; dashed beyond it, where
    the estimators continue linearly, over ``extend`` of the plotted width on each side),
    its pointwise confidence band ``est.predict_band(kappa, level)`` shaded in the same
    colour, and the true law (black dotted) when known. The legend gives each estimator's
    name and chosen complexity (its ``selection_``, e.g. ``n_terms=3``). The lower axes
    (``deviation=True``) show the same curves, bands and samples minus a reference: the true
    law when known, else the least-squares straight line through the samples; for a nearly
    linear law the curves overlap above and differ visibly here.

    Parameters
    ----------
    samples : LawSamples, (kappa, moment) pair, or a sequence or mapping of them
        Curvature (1/length) and moment (force x length) samples; each element of a sequence
        is a load case (labelled "load case i"), a mapping gives the labels. A pair of two
        1-D arrays is one load case.
    estimators : fitted estimator, sequence or mapping name -> estimator, optional
        One-column fits (``predict``; ``predict_band``, ``domain_`` and ``selection_`` or
        ``complexity_`` are used when present). Names default to the class name without
        "Estimator", lower case.
    true_law : Law or callable, optional
        The true law (``moment(kappa)`` or a callable kappa -> moment).
    reference_curve : (kappa, moment) pair of arrays of shape (n,), optional
        A reference traced at points (e.g. a lattice's own section law, ``gid``
        "reference-curve"), drawn as a black line with dots over its own range (and its
        mirror image for kappa < 0 where the chart extends there), labelled
        ``reference_label``; not used as the deviation panel's reference.
    band : bool, default True
        Shade each estimator's confidence band (estimators without one, or without residual
        degrees of freedom, are drawn without and logged).
    level : float, default 0.95
        Confidence level of the bands, in (0, 1).
    extend : float, default 0.15
        How far beyond the data and fitted ranges the curves go, as a fraction of their width.
    deviation : bool, default True
        Add the lower axes with the deviation from the reference.
    path : str or PathLike, optional
        Write the chart there (.png, .svg or .pdf), atomically.
    title, xlabel, ylabel : str, optional
        Texts of the chart (the defaults name the lattice's units).
    figsize : (float, float), default (7, 6)
        Inches; a PNG is ``figsize * dpi`` pixels.
    dpi : float, default 150

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` is the law, ``fig.axes[1]`` the deviation panel. Artists carry gids:
        lines "estimator", "extension" and "true-law", PolyCollections "band", PathCollections
        "samples".

    Raises
    ------
    ValueError
        Empty or mismatched samples, an unfitted or multi-column estimator, a bad option, or
        an unusable ``path`` (checked before drawing).
    """
    if path is not None:
        _check_path(path)
    if not (isinstance(level, int | float) and 0 < level < 1):
        raise ValueError(f"level must be a number in (0, 1), got {level!r}")
    if not (isinstance(extend, int | float) and 0 <= extend <= 10):
        raise ValueError(f"extend must be a number in [0, 10], got {extend!r}")
    cases = _law_cases(samples)
    ests = _estimators(estimators)
    truth = _truth(true_law)
    k_all = np.concatenate([k for _, k, _ in cases])
    q_all = np.concatenate([q for _, _, q in cases])
    data_lo, data_hi = float(k_all.min()), float(k_all.max())
    domains = [_domain(est, name, (data_lo, data_hi)) for name, est in ests]
    lo = min([data_lo] + [d[0] for d in domains])
    hi = max([data_hi] + [d[1] for d in domains])
    width = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.1
    lo, hi = lo - extend * width, hi + extend * width
    ref, ref_label = _reference(truth, k_all, q_all)

    fig = _figure(figsize, dpi)
    if deviation:
        ax, axd = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (3.0, 1.25)})
        panels = ((ax, lambda k: 0.0), (axd, ref))
    else:
        ax, axd = fig.subplots(1, 1), None
        panels = ((ax, lambda k: 0.0),)
    handles: list[Any] = []
    # y values that set each panel's limits: samples, curves and bands inside the fitted
    # ranges (a band beyond them can be far wider and is clipped rather than shown whole)
    extent: list[list[np.ndarray]] = [[] for _ in panels]

    for i, (label, k, q) in enumerate(cases):
        for p, (a, off) in enumerate(panels):
            extent[p].append(q - off(k))
            h = a.scatter(k, q - off(k), s=22, marker=MARKERS[i % len(MARKERS)],
                          facecolors="none", edgecolors=_SAMPLE_COLOUR, linewidths=0.9,
                          zorder=3, gid="samples", label=label)
        handles.append(h)
    any_band = any_ext = False
    for j, ((name, est), (d_lo, d_hi)) in enumerate(zip(ests, domains, strict=True)):
        colour = _colour(j)
        inside = np.linspace(d_lo, d_hi, 300) if d_hi > d_lo else np.array([d_lo])
        left = np.linspace(lo, d_lo, 40) if lo < d_lo else np.empty(0)
        right = np.linspace(d_hi, hi, 40) if hi > d_hi else np.empty(0)
        q_in = _predict(est, name, inside)
        ext_k = np.concatenate([left, [np.nan], right])
        ext_ok = np.isfinite(ext_k)
        ext_q = np.full(ext_k.shape, np.nan)
        if ext_ok.any():
            ext_q[ext_ok] = _predict(est, name, ext_k[ext_ok])
        full = np.unique(np.concatenate([left, inside, right]))
        bnd = _band(est, name, full, level) if band else None
        text = _complexity_text(est)
        in_full = (full >= d_lo) & (full <= d_hi)
        for p, (a, off) in enumerate(panels):
            line = a.plot(inside, q_in - off(inside), color=colour, lw=1.8, zorder=4,
                          gid="estimator", label=f"{name}: {text}" if text else name)[0]
            extent[p].append(q_in - off(inside))
            if ext_ok.any():
                a.plot(ext_k, ext_q - off(ext_k), color=colour, lw=1.4, ls="--", zorder=4,
                       gid="extension", label="_extension")
                extent[p].append(ext_q[ext_ok] - off(ext_k[ext_ok]))
            if bnd is not None:
                extent[p] += [bnd[0][in_full] - off(full[in_full]),
                              bnd[1][in_full] - off(full[in_full])]
                a.fill_between(full, bnd[0] - off(full), bnd[1] - off(full), color=colour,
                               alpha=0.18, lw=0, zorder=2, gid="band", label="_band")
        handles.append(line)
        any_ext |= bool(ext_ok.any())
        any_band |= bnd is not None
    if truth is not None:
        kk = np.linspace(lo, hi, 400)
        qt = truth(kk)
        if qt.shape != kk.shape or not np.all(np.isfinite(qt)):
            raise ValueError("true_law must return finite moments of the same shape as kappa")
        for p, (a, off) in enumerate(panels):
            h = a.plot(kk, qt - off(kk), color=_TRUTH_COLOUR, lw=1.4, ls=":", zorder=5,
                       gid="true-law", label="true law")[0]
            extent[p].append(qt - off(kk))
        handles.append(h)
    if reference_curve is not None:
        handles.append(_reference_curve(panels, extent, reference_curve, reference_label, lo))
    if any_ext:
        handles.append(Line2D([], [], color="0.45", lw=1.4, ls="--",
                              label="extension beyond the fitted range"))
    if any_band:
        handles.append(Patch(color="0.45", alpha=0.25, lw=0,
                             label=f"{100 * level:g}% confidence band"))

    ax.set_xlim(lo, hi)
    for (a, _), ys in zip(panels, extent, strict=True):
        a.set_ylim(*_limits(np.concatenate([np.ravel(y) for y in ys])))
    ax.set_ylabel(ylabel)
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    if title:
        ax.set_title(title)
    for a in (ax, axd):
        if a is not None:
            _style(a)
            for axis in (a.xaxis, a.yaxis):
                axis.set_major_formatter(_SciFormatter((-3, 4)))
    if axd is not None:
        axd.axhline(0.0, color="0.5", lw=0.8, zorder=1)
        axd.set_ylabel(ref_label)
        axd.set_xlabel(xlabel)
    else:
        ax.set_xlabel(xlabel)
    return _finish(fig, path, dpi)


# --------------------------------------------------------------------------- centerline chart
def _rods(rod_solutions: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    if rod_solutions is None:
        raise ValueError("rod_solutions is empty (None)")
    if isinstance(rod_solutions, Mapping):
        items = [(str(k), v, f"rod_solutions[{k!r}]") for k, v in rod_solutions.items()]
    elif hasattr(rod_solutions, "positions") or (
            isinstance(rod_solutions, Sequence) and len(rod_solutions) == 2
            and np.ndim(rod_solutions[0]) == 1 and np.ndim(rod_solutions[1]) == 2):
        items = [("rod prediction", rod_solutions, "rod_solutions")]
    elif isinstance(rod_solutions, Sequence):
        items = [(f"rod {i + 1}", v, f"rod_solutions[{i}]") for i, v in enumerate(rod_solutions)]
    else:
        raise ValueError("rod_solutions must be a RodSolution, a sequence or a mapping of them, "
                         f"got {type(rod_solutions).__name__}")
    if not items:
        raise ValueError("rod_solutions is empty (no rod solution)")
    return [(label, *_curve(v, where)) for label, v, where in items]


_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
_AXIS = "xyz"


def _plane(plane: str, clouds: list[np.ndarray]) -> tuple[int, int]:
    """Indices of the (horizontal, vertical) global axes of the drawing plane."""
    if plane != "auto":
        if plane not in _PLANES:
            raise ValueError(f"plane must be 'auto' or one of {sorted(_PLANES)}, got {plane!r}")
        return _PLANES[plane]
    allp = np.vstack(clouds)
    spread = np.ptp(allp, axis=0)
    return 0, (1 if spread[1] >= spread[2] else 2)


def _band_curves(band: Any, axes: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The two bounding curves of the band in plane coordinates, each (m, 2)."""
    if isinstance(band, np.ndarray) and band.ndim == 3:
        arr = np.asarray(band, dtype=float)
        if arr.shape[1] != 2 or arr.shape[2] not in (2, 3) or arr.shape[0] < 2:
            raise ValueError(f"band as an array must have shape (n, 2, 2) (plane coordinates) "
                             f"or (n, 2, 3) (global), got {arr.shape}")
        if arr.shape[2] == 3:
            arr = arr[:, :, list(axes)]
        if not np.all(np.isfinite(arr)):
            raise ValueError("band must be finite")
        return arr[:, 0, :], arr[:, 1, :]
    if isinstance(band, Sequence) and len(band) == 2:
        curves = [_curve(b, f"band[{i}]")[1][:, list(axes)] for i, b in enumerate(band)]
        return curves[0], curves[1]
    raise ValueError("band must be two rod solutions (the bounding predictions) or an array of "
                     f"shape (n, 2, 2), got {type(band).__name__}")


def centerline_chart(lattice_stations: Any, rod_solutions: Any, *, band: Any = None,
                     band_label: str = "band of the law's uncertainty", plane: str = "auto",
                     equal_aspect: bool = False, inset: bool = True,
                     path: str | os.PathLike[str] | None = None,
                     title: str | None = None, figsize: tuple[float, float] = (7.0, 6.0),
                     dpi: float = 150) -> Figure:
    """Lattice centerline against rod predictions, and the error along s beneath.

    The upper axes show the lattice stations (black dots) and each rod prediction (a curve,
    one colour each) in the bending plane: x (along the undeformed rod) against y or z,
    whichever the shapes spread over more (``plane="auto"``; a 3-D shape is projected and
    logged), with a magnified view of the tip (``inset``). An optional band is shaded between
    two bounding curves. The lower axes show, per rod prediction, ``e_i = |c_i - r(s_i)| / L``
    at each station (3-D distance, see :func:`centerline_error`), with its RMS and max over
    the stations in the legend; a band of two rod solutions is also shown there as its
    half-width about the first prediction, ``max_k |r_k(s_i) - r(s_i)| / L`` (shaded from 0):
    an error inside it is within the law's uncertainty.

    Parameters
    ----------
    lattice_stations : Equilibrium, (s, points) pair, or points of shape (n, 3)
        The lattice centerline (``eq.centerline()``); without s the stations are taken as
        equally spaced over the (first) rod's length.
    rod_solutions : RodSolution, (s, positions) pair, or a sequence or mapping of them
        The predictions; a mapping gives the labels (e.g. estimator names).
    band : two RodSolutions, or ndarray of shape (n, 2, 2) or (n, 2, 3), optional
        The band around the prediction: two rod solutions bounding it (e.g. solved with the
        law's band edges), or an envelope where ``band[:, 0]`` and ``band[:, 1]`` are the two
        bounding curves, in plane coordinates (horizontal, vertical) for (n, 2, 2) or global
        x, y, z for (n, 2, 3). The area between the curves is shaded (and, for two rod
        solutions, their half-width drawn in the error panel).
    band_label : str
        Legend text of the band.
    plane : {"auto", "xy", "xz", "yz"}
        Plane of the upper axes.
    equal_aspect : bool, default False
        Same scale on both axes of the upper plot (true shape; the deflection of a long rod
        then looks small).
    inset : bool, default True
        Add a magnified true-scale view around the tip (where the shapes differ most) in the
        corner the shapes leave free, with the zoom indicated.
    path : str or PathLike, optional
        Write the chart there (.png, .svg or .pdf), atomically.
    title : str, optional
    figsize : (float, float), default (7, 6)
        Inches; a PNG is ``figsize * dpi`` pixels.
    dpi : float, default 150

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` is the centerline plot, ``fig.axes[1]`` the error panel (the tip view
        is ``fig.axes[0].child_axes[0]``). Artists carry gids: "stations", "rod" (upper
        lines), "band" (PolyCollections), "error" (lower lines).

    Raises
    ------
    ValueError
        Empty or mismatched inputs, rod solutions that do not cover the stations, a bad
        plane or band, or an unusable ``path`` (checked before drawing).
    """
    if path is not None:
        _check_path(path)
    s, pts = _stations(lattice_stations)
    rods = _rods(rod_solutions)
    if s is None:
        s_rod0 = rods[0][1]
        s = np.linspace(s_rod0[0], s_rod0[-1], pts.shape[0])
    length = float(s[-1])
    errors = [centerline_error((s, pts), (sr, p), length=length,
                               name=f"rod_solutions[{lab!r}]")[1] for lab, sr, p in rods]
    clouds = [pts] + [p for _, _, p in rods]
    axes = _plane(plane, clouds)
    normal = 3 - axes[0] - axes[1]
    off_plane = float(np.ptp(np.vstack(clouds)[:, normal]))
    projected = off_plane > 1e-6 * length
    if projected:
        log.info("centerline_chart: 3-D shapes drawn projected on the %s-%s plane (spread %.3g "
                 "along %s); the error panel is 3-D", _AXIS[axes[0]], _AXIS[axes[1]], off_plane,
                 _AXIS[normal])
    bcurves = _band_curves(band, axes) if band is not None else None

    spread = _band_spread(band, s, rods[0], length) if band is not None else None

    fig = _figure(figsize, dpi)
    ax, axe = fig.subplots(2, 1, gridspec_kw={"height_ratios": (1.6, 1.0),
                                              **_panel_margins(fig, title, gap=0.8)})
    _draw_shapes(ax, pts, rods, bcurves, axes, band_label)
    if projected:
        ax.set_xlabel(f"{ax.get_xlabel()}   [3-D shapes projected on the "
                      f"{_AXIS[axes[0]]}-{_AXIS[axes[1]]} plane]")
    if equal_aspect:
        ax.set_aspect("equal", adjustable="datalim")
    if inset:
        _tip_inset(ax, pts, rods, bcurves, axes, length)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    if title:
        ax.set_title(title)
    _draw_errors(axe, s, rods, errors, spread)
    for a in (ax, axe):
        _style(a)
    return _finish(fig, path, dpi)


def _panel_margins(fig: Figure, title: str | None, gap: float) -> dict[str, float]:
    """Fixed margins (inches) for the two stacked panels of :func:`centerline_chart`, instead
    of the constrained layout (which lays the text out twice and makes the chart 1.5x slower
    to draw): room for the tick labels and axis labels, the title's lines above, and ``gap``
    between the panels for the upper x label and the lower panel's offset text. Turns the
    figure's layout engine off; returns the grid's keywords (fractions of the figure)."""
    w, h = fig.get_size_inches()
    lines = title.count("\n") + 1 if title else 0
    left, right, bottom = 0.85, 0.2, 0.55
    top = 0.12 + 0.25 * lines
    fig.set_layout_engine("none")
    avg = max(h - top - bottom - gap, 0.2 * h) / 2.0  # the mean panel height
    return {"left": left / w, "right": 1.0 - right / w, "bottom": bottom / h,
            "top": 1.0 - top / h, "hspace": gap / avg}


def _band_spread(band: Any, s: np.ndarray, rod: tuple[str, np.ndarray, np.ndarray],
                 length: float) -> np.ndarray | None:
    """Half-width of a band of two rod solutions about the first prediction, at s, over L."""
    if isinstance(band, np.ndarray):
        return None  # an envelope has no arc length: nothing to draw along s
    _, s0, p0 = rod
    r0 = _positions_at(s0, p0, s, "rod_solutions[0]")
    edges = [_curve(b, f"band[{i}]") for i, b in enumerate(band)]
    dist = [np.linalg.norm(_positions_at(se, pe, s, f"band[{i}]") - r0, axis=1)
            for i, (se, pe) in enumerate(edges)]
    return np.maximum(dist[0], dist[1]) / length


def _draw_shapes(ax: Any, pts: np.ndarray, rods: list[tuple[str, np.ndarray, np.ndarray]],
                 bcurves: tuple[np.ndarray, np.ndarray] | None, axes: tuple[int, int],
                 band_label: str) -> None:
    h, v = axes
    if bcurves is not None:
        poly = np.vstack([bcurves[0], bcurves[1][::-1]])
        ax.add_collection(PolyCollection([poly], facecolors="0.55", alpha=0.35, linewidths=0,
                                         zorder=1, gid="band", label=band_label))
    for j, (label, _, p) in enumerate(rods):
        ax.plot(p[:, h], p[:, v], color=_colour(j), lw=1.8, zorder=3, gid="rod", label=label)
    ax.plot(pts[:, h], pts[:, v], ls="none", marker="o", ms=4.5, color="black", zorder=4,
            gid="stations", label="lattice stations")
    ax.autoscale_view()
    ax.set_xlabel(f"{_AXIS[h]} (length)")
    ax.set_ylabel(f"{_AXIS[v]} (length)")


def _tip_inset(ax: Any, pts: np.ndarray, rods: list[tuple[str, np.ndarray, np.ndarray]],
               bcurves: tuple[np.ndarray, np.ndarray] | None, axes: tuple[int, int],
               length: float) -> None:
    """A magnified view around the tip (where the shapes differ most), opposite the bending."""
    tips = [pts[-1, list(axes)]] + [p[-1, list(axes)] for _, _, p in rods]
    if bcurves is not None:
        tips += [bcurves[0][-1], bcurves[1][-1]]
    tips_arr = np.array(tips)
    centre = tips_arr.mean(axis=0)
    half = max(1.5 * float(np.ptp(tips_arr, axis=0).max()), 0.01 * length)
    ins = ax.inset_axes(_free_box(ax, [pts] + [p for _, _, p in rods], axes))
    _draw_shapes(ins, pts, rods, bcurves, axes, "_band")
    ins.set_xlim(centre[0] - half, centre[0] + half)
    ins.set_ylim(centre[1] - half, centre[1] + half)
    ins.set_aspect("equal", adjustable="box")
    ins.set_xlabel("")
    ins.set_ylabel("")
    ins.tick_params(labelsize=6)
    ins.set_gid("tip-inset")
    ax.indicate_inset_zoom(ins, edgecolor="0.4")


# candidate places of the tip view (axes fraction: x0, y0, width, height); the legend is upper left
_INSET_BOXES = ((0.64, 0.05, 0.34, 0.36), (0.64, 0.60, 0.34, 0.36), (0.36, 0.05, 0.34, 0.36),
                (0.64, 0.32, 0.34, 0.36), (0.36, 0.60, 0.34, 0.36))


def _free_box(ax: Any, clouds: list[np.ndarray], axes: tuple[int, int]) -> list[float]:
    """The candidate inset box that covers the fewest points of the shapes (first if tied)."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    pts = np.vstack([c[:, list(axes)] for c in clouds])
    u = (pts[:, 0] - x0) / (x1 - x0)
    v = (pts[:, 1] - y0) / (y1 - y0)
    pad = 0.03
    counts = [int(np.sum((u > bx - pad) & (u < bx + w + pad) & (v > by - pad)
                         & (v < by + h + pad))) for bx, by, w, h in _INSET_BOXES]
    return list(_INSET_BOXES[int(np.argmin(counts))])


def _draw_errors(axe: Any, s: np.ndarray, rods: list[tuple[str, np.ndarray, np.ndarray]],
                 errors: list[np.ndarray], spread: np.ndarray | None) -> None:
    if spread is not None:
        axe.fill_between(s, 0.0, spread, color="0.55", alpha=0.3, lw=0, zorder=1, gid="band",
                         label=f"band half-width about {rods[0][0]}")
    for j, ((label, _, _), e) in enumerate(zip(rods, errors, strict=True)):
        rms, mx = float(np.sqrt(np.mean(e * e))), float(np.max(e))
        axe.plot(s, e, color=_colour(j), lw=1.2, marker=MARKERS[j % len(MARKERS)], ms=3.5,
                 gid="error", label=f"{label}: RMS {rms:.2e}, max {mx:.2e}")
    axe.set_xlabel("arc length $s$ (length)")
    axe.set_ylabel(r"error $|c_i - r(s_i)|\,/\,L$")
    axe.set_xlim(s[0], s[-1])
    top = max([float(e.max()) for e in errors] + ([float(spread.max())] if spread is not None
                                                   else []))
    axe.set_ylim(0.0, 1.12 * top if top > 0 else 1e-12)
    axe.yaxis.set_major_formatter(_SciFormatter((-2, 3)))
    axe.legend(loc="best", fontsize=8, framealpha=0.9)


# --------------------------------------------------------------------------- speed vs accuracy
def _value(row: Mapping[str, Any], key: str, i: int, name: str) -> Any:
    if key not in row:
        raise ValueError(f"{name} {key!r} is not a key of rows[{i}] (keys: "
                         f"{', '.join(map(str, row))})")
    return row[key]


def _text(row: Mapping[str, Any], key: Any, i: int, name: str) -> str:
    if callable(key):
        return str(key(row))
    if isinstance(key, str):
        return str(_value(row, key, i, name))
    if isinstance(key, Sequence):
        return ", ".join(str(_value(row, k, i, name)) for k in key)
    raise ValueError(f"{name} must be a key, a sequence of keys or a callable, got {key!r}")


def _times(row: Mapping[str, Any], key: Any, i: int) -> tuple[float, float, float]:
    """(median, min, max) time of a row."""
    if isinstance(key, str):
        v = _value(row, key, i, "time_key")
        if np.ndim(v) == 0:
            t = float(v)
            return t, t, t
        arr = np.asarray(v, dtype=float).ravel()
        if arr.size == 0:
            raise ValueError(f"rows[{i}][{key!r}] is empty (no times)")
        return float(np.median(arr)), float(arr.min()), float(arr.max())
    if isinstance(key, Sequence) and len(key) == 3:
        med, lo, hi = (float(_value(row, k, i, "time_key")) for k in key)
        return med, lo, hi
    raise ValueError("time_key must be a key (a list of times or one time per row) or three keys "
                     f"(median, min, max), got {key!r}")


def _table(rows: Any, time_key: Any, error_key: str, label_key: Any, group_key: Any,
           annotate_key: str | None) -> dict[str, Any]:
    if isinstance(rows, Mapping) or not isinstance(rows, Sequence):
        raise ValueError(f"rows must be a sequence of mappings, got {type(rows).__name__}")
    if len(rows) == 0:
        raise ValueError("rows is empty (nothing to chart)")
    t = np.empty((len(rows), 3))
    err = np.empty(len(rows))
    labels, groups, notes = [], [], []
    for i, row in enumerate(rows):
        if not isinstance(row, Mapping):
            raise ValueError(f"rows[{i}] must be a mapping, got {type(row).__name__}")
        t[i] = _times(row, time_key, i)
        e = _value(row, error_key, i, "error_key")
        try:
            err[i] = float(e)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"rows[{i}][{error_key!r}] is not a number: {e!r}") from exc
        labels.append(_text(row, label_key, i, "label_key"))
        groups.append(None if group_key is None else _text(row, group_key, i, "group_key"))
        if annotate_key is None:
            notes.append(None)
        else:
            a = _value(row, annotate_key, i, "annotate_key")
            notes.append(f"{a:.0e}" if isinstance(a, float) else str(a))
    ok = np.all(np.isfinite(t), axis=1) & np.all(t > 0, axis=1) & ~np.isnan(err) & (err < np.inf)
    ok &= t[:, 1] <= t[:, 0]
    ok &= t[:, 0] <= t[:, 2]
    if not ok.any():
        raise ValueError("rows: no row has a positive finite time and a finite error")
    if not ok.all():
        log.warning("speed_accuracy_chart: %d row(s) without a positive finite time or a finite "
                    "error not drawn: %s", (~ok).sum(), np.flatnonzero(~ok).tolist())
    return {"t": t, "err": err, "labels": labels, "groups": groups, "notes": notes, "ok": ok}


def _wrap(text: str, width: int = 32) -> str:
    """A legend entry broken into lines of at most ``width`` characters."""
    return textwrap.fill(text, width) if len(text) > width else text


def _log_limits(lo: float, hi: float, right: float = 0.08) -> tuple[float, float]:
    """Log-axis limits around [lo, hi]: 5% of the span below, ``right`` above (in decades)."""
    span = max(float(np.log10(hi / lo)), 0.5)
    return lo / 10 ** (0.05 * span), hi * 10 ** (right * span)


class _MinorLogFormatter(Formatter):
    """Labels of minor log ticks on short axes only, and only a few, so they never crowd.

    Spanning under one decade: the multiples 2, 3 and 5 are labelled; under 1.5 decades:
    2 and 5; wider: none (the decades are labelled by the major ticks).
    """

    def __call__(self, x: float, pos: int | None = None) -> str:
        lo, hi = sorted(self.axis.get_view_interval()) if self.axis is not None else (0, 0)
        if not (x > 0 and lo > 0):
            return ""
        decades = np.log10(hi / lo)
        keep = (2, 3, 5) if decades < 1.0 else (2, 5) if decades < 1.5 else ()
        exp = int(np.floor(np.log10(x) + 1e-9))
        mant = round(x / 10.0**exp)
        if mant not in keep or abs(x / 10.0**exp - mant) > 1e-6:
            return ""
        return f"${mant}\\times10^{{{exp}}}$"


def _unique(values: list[Any]) -> list[Any]:
    return list(dict.fromkeys(values))


def _clusters(t: np.ndarray, e: np.ndarray, notes: list[str | None], tol: tuple[float, float]
              ) -> list[tuple[tuple[float, float], str]]:
    """Annotations of a series, one per run of consecutive points that coincide on the chart.

    Points closer than ``tol`` (decades of time, decades of error) to the first point of
    their run share one label "first..last".
    """
    out: list[tuple[tuple[float, float], str]] = []
    run: list[int] = []
    for i in range(len(notes) + 1):
        close = (i < len(notes) and bool(run)
                 and abs(np.log10(t[i] / t[run[0]])) < tol[0]
                 and abs(np.log10(e[i] / e[run[0]])) < tol[1])
        if run and not close:
            texts = [notes[j] for j in run if notes[j] is not None]
            if texts:
                label = texts[0] if len(texts) == 1 else f"{texts[0]}..{texts[-1]}"
                out.append(((float(t[run[-1]]), float(e[run[-1]])), label))
            run = []
        if i < len(notes):
            run.append(i)
    return out


def speed_accuracy_chart(rows: Sequence[Mapping[str, Any]], *, error_key: str,
                         time_key: str | Sequence[str] = "times",
                         label_key: str | Sequence[str] | Callable[[Mapping[str, Any]], Any]
                         = "method",
                         group_key: str | Sequence[str] | Callable[[Mapping[str, Any]], Any]
                         | None = None, annotate_key: str | None = None, connect: bool = True,
                         path: str | os.PathLike[str] | None = None, title: str | None = None,
                         xlabel: str = "wall time per run (s): median, bars min-max",
                         ylabel: str | None = None, figsize: tuple[float, float] = (8.0, 5.0),
                         dpi: float = 150) -> Figure:
    """Time against error, log-log, one series per method, the Pareto front marked.

    Each row is one measurement: its time (median with a min-max bar) and its error. Rows
    with the same label (``label_key``, e.g. the method) form a series (one colour; without
    ``group_key`` also one marker), drawn in row order and joined by a thin line when
    ``connect`` (a sweep over an accuracy knob). ``group_key`` (e.g. the test case) splits
    the rows into problems: each group gets its own marker (colour stays the method) and its
    own Pareto front, since points of different problems do not compete. Points on a front
    (:func:`pareto_front` of median time and error) are ringed in black and joined by a grey
    staircase. An error of 0 is drawn at the bottom of the axes (a tenth of the smallest
    positive error) as a downward triangle; rows whose time is not positive and finite or whose
    error is NaN or infinite are left out, logged, and counted in a note on the chart.

    Parameters
    ----------
    rows : sequence of mapping
        The measurements (e.g. a benchmark's JSON rows).
    error_key : str
        Key of the error (dimensionless or in the row's units; smaller is better).
    time_key : str or (str, str, str), default "times"
        Key of a list of repeat times (s) (median, min and max are taken), or of a single
        time; or three keys of the median, min and max times.
    label_key : str, sequence of str or callable, default "method"
        The series of a row: a key, several keys (joined by ", ") or ``f(row) -> label``.
    group_key : str, sequence of str or callable, optional
        The problem of a row (separate markers and Pareto fronts), as ``label_key``.
    annotate_key : str, optional
        Write this value next to each point (e.g. the tolerance "rtol").
    connect : bool, default True
        Join the points of a series in row order.
    path : str or PathLike, optional
        Write the chart there (.png, .svg or .pdf), atomically.
    title, xlabel, ylabel : str, optional
        Texts (``ylabel`` defaults to ``error_key``).
    figsize : (float, float), default (8, 5)
        Inches; a PNG is ``figsize * dpi`` pixels.
    dpi : float, default 150

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` holds the chart. Artists carry gids: each series' data line "series",
        the front rings (one PathCollection) "pareto", the staircases "pareto-step", zero
        errors "zero-error".

    Raises
    ------
    ValueError
        Empty rows, a key missing from a row (the message lists the row's keys), a non-numeric
        error, no drawable row, or an unusable ``path`` (checked before drawing).
    """
    if path is not None:
        _check_path(path)
    tab = _table(rows, time_key, error_key, label_key, group_key, annotate_key)
    ok, t, err = tab["ok"], tab["t"], tab["err"]
    idx = np.flatnonzero(ok)
    positive = err[idx] > 0
    floor = 0.1 * float(err[idx][positive].min()) if positive.any() else 1e-16
    shown = np.where(err > 0, err, floor)
    labels = [tab["labels"][i] for i in idx]
    groups = [tab["groups"][i] for i in idx]
    label_order, group_order = _unique(labels), _unique(groups)
    grouped = group_key is not None

    # labels of points closer than 5% of the axes' spans (in decades) are merged
    tol = (0.05 * max(float(np.log10(t[idx, 2].max() / t[idx, 1].min())), 0.5),
           0.05 * max(float(np.log10(shown[idx].max() / shown[idx].min())), 0.5))
    fig = _figure(figsize, dpi)
    ax = fig.subplots(1, 1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_formatter(_MinorLogFormatter())
    # limits from the data (padded in decades), fixed before drawing: no autoscaling to a
    # single value (one row, or equal values) and room for the point labels
    ax.set_xlim(*_log_limits(t[idx, 1].min(), t[idx, 2].max(), right=0.12))
    ax.set_ylim(*_log_limits(shown[idx].min(), shown[idx].max(), right=0.08))
    ax.autoscale(False)
    series_handles, group_handles = [], []
    lab_arr, grp_arr = np.array(labels, dtype=object), np.array(groups, dtype=object)
    for li, label in enumerate(label_order):
        colour = _colour(li)
        for gi, group in enumerate(group_order):
            sel = idx[(lab_arr == label) & (grp_arr == group)]
            if sel.size == 0:
                continue
            marker = MARKERS[(gi if grouped else li) % len(MARKERS)]
            med, lo, hi = t[sel, 0], t[sel, 1], t[sel, 2]
            cont = ax.errorbar(med, shown[sel], xerr=np.vstack([med - lo, hi - med]),
                               fmt=marker + ("-" if connect else ""), color=colour, ms=6,
                               lw=0.9, elinewidth=0.9, capsize=2.5, mfc=colour, mec="white",
                               mew=0.6, zorder=3)
            cont[0].set_gid("series")
            cont[0].set_label(f"{label} ({group})" if grouped else label)
            notes = [tab["notes"][i] for i in sel]
            for (x, y), text in _clusters(t[sel, 0], shown[sel], notes, tol):
                ax.annotate(text, (x, y), xytext=(4, 4), textcoords="offset points",
                            fontsize=6.5, color=colour)
        series_handles.append(Line2D([], [], color=colour, marker=MARKERS[0 if grouped else li],
                                     mec="white", lw=0.9, label=_wrap(label)))
    front = np.zeros(len(rows), dtype=bool)
    for gi, group in enumerate(group_order):
        sel = idx[grp_arr == group]
        on = sel[pareto_front(t[sel, 0], err[sel])]
        front[on] = True
        order = on[np.argsort(t[on, 0], kind="stable")]
        ax.plot(t[order, 0], shown[order], color="0.35", lw=1.0, ls="--", drawstyle="steps-post",
                zorder=2, gid="pareto-step", label="_pareto-step")
        if grouped:
            group_handles.append(Line2D([], [], ls="none", marker=MARKERS[gi % len(MARKERS)],
                                        color="0.35", label=_wrap(str(group))))
    ax.scatter(t[front, 0], shown[front], s=150, facecolors="none", edgecolors="black",
               linewidths=1.3, zorder=4, gid="pareto", label="Pareto front")
    pareto_handle = Line2D([], [], ls="--", color="0.35", marker="o", ms=10, mfc="none",
                           mec="black", label="Pareto front")
    zero = ok & (err <= 0)
    if zero.any():
        ax.scatter(t[zero, 0], shown[zero], marker="v", s=40, color="black", zorder=5,
                   gid="zero-error", label="error 0")
        series_handles.append(Line2D([], [], ls="none", marker="v", color="black",
                                     label=f"error 0 (drawn at {floor:.0e})"))
    if not ok.all():
        ax.text(0.01, 0.01, f"{(~ok).sum()} row(s) without a finite time or error not shown",
                transform=ax.transAxes, fontsize=7, color="0.4", va="bottom")
    fig.legend(handles=[*series_handles, pareto_handle], loc="outside right upper", fontsize=8,
               title=label_key if isinstance(label_key, str) else None, title_fontsize=8)
    if grouped:
        fig.legend(handles=group_handles, loc="outside right lower", fontsize=8,
                   title=group_key if isinstance(group_key, str) else None, title_fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel if ylabel is not None else error_key)
    if title:
        ax.set_title(title)
    _style(ax)
    ax.grid(True, which="minor", color="0.95", linewidth=0.5)
    return _finish(fig, path, dpi)


# --------------------------------------------------------------------------- EI(s)
def _profile_arrays(entry: Any, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(s, EI, band or None)`` of one stiffness profile, checked."""
    if isinstance(entry, Mapping):
        s, ei, band = entry.get("s"), entry.get("EI"), entry.get("band")
    elif isinstance(entry, Sequence) and len(entry) in (2, 3):
        s, ei, band = entry[0], entry[1], entry[2] if len(entry) == 3 else None
    else:
        raise ValueError(f"{name} must be a mapping {{'s', 'EI', 'band'}} or a pair (s, EI), "
                         f"got {type(entry).__name__}")
    s_arr, ei_arr = np.asarray(s, dtype=float), np.asarray(ei, dtype=float)
    if s_arr.ndim != 1 or s_arr.size < 1 or s_arr.shape != ei_arr.shape:
        raise ValueError(f"{name}: s and EI must be 1-D arrays of the same length >= 1, got "
                         f"shapes {s_arr.shape} and {ei_arr.shape}")
    if not (np.all(np.isfinite(s_arr)) and np.all(np.isfinite(ei_arr))):
        raise ValueError(f"{name}: s and EI must be finite")
    if s_arr.size > 1 and not np.all(np.diff(s_arr) > 0):
        raise ValueError(f"{name}: s must be strictly increasing (cell midpoints)")
    if band is None:
        return s_arr, ei_arr, None
    b = np.asarray(band, dtype=float)
    if b.shape != (s_arr.size, 2) or np.any(np.isnan(b)) or np.any(b[:, 0] > b[:, 1]):
        raise ValueError(f"{name}: band must be [[lo, hi], ...] with lo <= hi, one pair per "
                         f"cell ({s_arr.size}), got shape {b.shape}")
    return s_arr, ei_arr, b


def _cell_edges(s: np.ndarray) -> np.ndarray:
    """Cell edges around midpoints ``s`` (equal cells from 0 when there is one midpoint)."""
    if s.size == 1:
        return np.array([0.0, 2.0 * s[0]]) if s[0] > 0 else np.array([s[0] - 0.5, s[0] + 0.5])
    inner = 0.5 * (s[:-1] + s[1:])
    return np.concatenate([[s[0] - (inner[0] - s[0])], inner, [s[-1] + (s[-1] - inner[-1])]])


def _steps(s: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A piecewise-constant value per cell as a polyline over the cell edges."""
    e = _cell_edges(s)
    return np.repeat(e, 2)[1:-1], np.repeat(v, 2)


def stiffness_profile_chart(profiles: Mapping[str, Any], *, reference: Any = None,
                            section_law: Any = None, selected: str | None = None,
                            path: str | os.PathLike[str] | None = None,
                            title: str | None = None,
                            xlabel: str = "arc length $s$ (length)",
                            ylabel: str = r"bending stiffness $EI$ (force$\cdot$length$^2$)",
                            figsize: tuple[float, float] = (7.0, 4.5),
                            dpi: float = 150) -> Figure:
    """Bending stiffness along the rod, EI(s): each estimator's per-cell EI with its band.

    Each profile is drawn as a step line (one value per cell, constant over the cell) with its
    band shaded in the same colour; a band of zero width (a homogeneous law's ``[EI, EI]``) is
    not shaded. The reference (e.g. the interior section law times the lattice's profile) is a
    black dashed step line, the lattice's own section law per cut (EI_cut at each cut) grey
    dots, with its spread over the loads as error bars when given (``section_law["band"]``).
    The vertical range covers the EI values and the references with a margin; wider bands
    (cells the data do not identify) and error bars are clipped at the axes, and the chart
    says so of the bands.

    Parameters
    ----------
    profiles : mapping of str to mapping or pair
        Per estimator, ``{"s": cell midpoints (length), "EI": per cell (force x length^2),
        "band": [[lo, hi], ...] (optional)}``, or ``(s, EI)`` / ``(s, EI, band)``.
    reference : mapping or pair, optional
        The reference profile, same form (its band is ignored).
    section_law : mapping or pair, optional
        The section law per cut, ``{"s": cut positions, "EI": ..., "band": [[lo, hi], ...]
        (optional: its spread, drawn as error bars)}`` or ``(s, EI)`` / ``(s, EI, band)``.
    selected : str, optional
        The selected estimator's name (drawn thicker, marked in the legend).
    path : str or PathLike, optional
        Write the chart there (.png, .svg or .pdf), atomically (checked before drawing).
    title, xlabel, ylabel : str, optional
    figsize : (float, float), default (7, 4.5)
        Inches.
    dpi : float, default 150

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` the chart; artists carry gids "profile", "band", "reference",
        "section_law", "section_law_spread".

    Raises
    ------
    ValueError
        No profile, profiles whose s, EI or band are of wrong shapes, not finite or not
        increasing, or an unusable ``path``.
    """
    if path is not None:
        _check_path(path)
    if not isinstance(profiles, Mapping) or not profiles:
        raise ValueError("profiles must be a non-empty mapping name -> {'s', 'EI', 'band'}")
    data = {str(n): _profile_arrays(p, f"profiles[{n!r}]") for n, p in profiles.items()}
    ref = _profile_arrays(reference, "reference")[:2] if reference is not None else None
    cuts = _profile_arrays(section_law, "section_law") if section_law is not None else None
    fig = _figure(figsize, dpi)
    ax = fig.subplots()
    values = [ei for _, ei, _ in data.values()] + [r[1] for r in (ref, cuts) if r is not None]
    lo, hi = float(min(v.min() for v in values)), float(max(v.max() for v in values))
    pad = 0.15 * max(hi - lo, 0.05 * max(abs(hi), abs(lo), 1e-300))
    ylo, yhi = lo - pad, hi + pad
    clipped = False
    for i, (name, (s, ei, band)) in enumerate(data.items()):
        colour = _colour(i)
        x, y = _steps(s, ei)
        wide = name == selected
        ax.plot(x, y, color=colour, lw=2.2 if wide else 1.3, gid="profile", zorder=3,
                label=_wrap(name + (" (selected)" if wide else "")))
        if band is not None and np.any(band[:, 1] > band[:, 0]):
            bx, blo = _steps(s, band[:, 0])
            _, bhi = _steps(s, band[:, 1])
            ax.fill_between(bx, np.clip(blo, ylo, yhi), np.clip(bhi, ylo, yhi), color=colour,
                            alpha=0.15, lw=0, gid="band", zorder=1)
            clipped |= bool(np.any(band[:, 0] < ylo) or np.any(band[:, 1] > yhi))
    if ref is not None:
        x, y = _steps(*ref)
        ax.plot(x, y, color=_TRUTH_COLOUR, ls="--", lw=1.2, gid="reference", zorder=4,
                label="reference")
    if cuts is not None:
        ax.plot(cuts[0], cuts[1], ls="none", marker=".", color="0.45", gid="section_law",
                zorder=4, label="section law per cut")
        if cuts[2] is not None and np.any(cuts[2][:, 1] > cuts[2][:, 0]):
            err = np.maximum([cuts[1] - cuts[2][:, 0], cuts[2][:, 1] - cuts[1]], 0.0)
            spread = ax.errorbar(cuts[0], cuts[1], yerr=err, fmt="none", ecolor="0.45",
                                 elinewidth=0.7, capsize=1.5, zorder=4)
            for art in (*spread.lines[1], *spread.lines[2]):  # caps and bars
                art.set_gid("section_law_spread")
    ax.set_ylim(ylo, yhi)
    if clipped:
        ax.text(0.01, 0.01, "bands wider than the axes are clipped (cells the data do not "
                "identify)", transform=ax.transAxes, fontsize=7, color="0.4", va="bottom")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        fig.suptitle(_wrap(title, 90), fontsize=10)
    _style(ax)
    n_entries = len(data) + (ref is not None) + (cuts is not None)
    fig.legend(loc="outside lower center", fontsize=8, ncols=min(4, n_entries))
    return _finish(fig, path, dpi)


# --------------------------------------------------------------------------- psi(kappa, s)
def _range(value: Any, name: str, unit: str) -> tuple[float, float]:
    """Two finite increasing numbers ``(lo, hi)``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.full(0, np.nan)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or not arr[1] > arr[0]:
        raise ValueError(f"{name} must be two finite numbers (lo, hi) with lo < hi ({unit}), "
                         f"got {value!r}")
    return float(arr[0]), float(arr[1])


def _psi_evaluator(law: Any) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``psi(kappa, s)`` of a fitted estimator of X = (kappa, s) (``predict``), a law
    (``moment(kappa, s)``; a homogeneous one ``moment(kappa)``) or a callable
    ``psi(kappa, s)``, vectorized over flat arrays."""
    if callable(getattr(law, "predict", None)):
        return lambda k, s: law.predict(np.column_stack([k, s]))
    if callable(getattr(law, "moment", None)):
        if getattr(law, "homogeneous", True) is False:
            return lambda k, s: law.moment(k, s)
        return lambda k, s: law.moment(k)
    if callable(law):
        return lambda k, s: law(k, s)
    raise ValueError("law must be a fitted estimator of X = (kappa, s) (predict), a law "
                     "(moment(kappa, s), or moment(kappa) for a homogeneous one) or a callable "
                     f"psi(kappa, s), got {type(law).__name__}")


def _heat_samples(samples: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, kappa, s) per load case: LawSamples (``kappa``, ``s``), (kappa, s) pairs, or a
    sequence or mapping of them."""
    return _sample_cases(samples, "s", "; pass None for no samples")


def law_heatmap_chart(law: Any, s_range: Any, kappa_range: Any,
                      path: str | os.PathLike[str] | None = None, *,
                      reference: float | None = None, samples: Any = None,
                      fitted_range: Any = None, resolution: tuple[int, int] = (240, 160),
                      title: str | None = None,
                      xlabel: str = "arc length $s$ (length)",
                      ylabel: str = r"curvature $\kappa$ (1/length)",
                      figsize: tuple[float, float] = (7.0, 4.5), dpi: float = 150) -> Figure:
    r"""A law along s, psi(kappa, s), as a heat map over arc length (x) and curvature (y).

    With a ``reference`` stiffness the colour is the relative deviation from the homogeneous
    linear law, ``psi(kappa, s) / (EI_ref kappa) - 1`` in percent (at ``kappa = 0`` its limit,
    the secant at a curvature ``1e-6`` of the range): a law that varies only along s shows
    vertical stripes (its stiffness profile / EI_ref - 1), a nonlinear homogeneous one
    horizontal bands, symmetric about ``kappa = 0`` for an odd law. Without one the colour is
    psi itself. Either way the colormap is diverging (blue below, red above zero, white at
    zero) with limits symmetric about zero. The calibration samples are overlaid as points,
    so the chart shows where the law is supported by data and where it is extrapolated; the
    fitted curvature range, when given, is marked by dashed lines.

    Parameters
    ----------
    law : fitted estimator, field law or callable
        ``predict(X)`` with X of shape (n, 2), columns (kappa, s) (an estimator of
        :mod:`rodlaw.estimators`, e.g. the tensor estimator); a law with ``moment(kappa, s)``
        (:class:`rodlaw.rod.PiecewiseLaw`, :class:`rodlaw.rod.SeparableLaw`; a homogeneous
        law's ``moment(kappa)``); or a callable ``psi(kappa, s)`` of two arrays of shape (n,).
        It returns the moment (force x length), shape (n,).
    s_range : (float, float)
        Arc lengths shown, ``lo < hi`` (length).
    kappa_range : (float, float)
        Curvatures shown, ``lo < hi`` (1/length).
    path : str or PathLike, optional
        Write the chart there (.png, .svg or .pdf), atomically (checked before drawing).
    reference : float, optional
        ``EI_ref > 0`` (force x length^2), e.g. the homogeneous lattice's interior section law:
        show the relative deviation from ``EI_ref kappa``. None: show psi.
    samples : LawSamples, (kappa, s) pair, or a sequence or mapping of them, optional
        The (kappa, s) where the law was calibrated, one marker per load case (a mapping gives
        the labels).
    fitted_range : (float, float), optional
        The curvature range the law was fitted on (e.g. an estimator's ``domain_``).
    resolution : (int, int), default (240, 160)
        Cells of the map along s and along kappa, each >= 2.
    title, xlabel, ylabel : str, optional
    figsize : (float, float) in inches, default (7, 4.5)
    dpi : float, default 150

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` the map (artists with gids "heatmap", "samples", "fitted_range"),
        ``fig.axes[1]`` its colorbar.

    Raises
    ------
    ValueError
        A ``law`` of none of the forms above or whose values are not finite or not of shape
        (n,); ``s_range``, ``kappa_range`` or ``fitted_range`` not two finite increasing
        numbers; ``reference`` not a positive number; ``resolution`` not two integers >= 2;
        bad ``samples``; an unusable ``path``.
    """
    if path is not None:
        _check_path(path)
    s_lo, s_hi = _range(s_range, "s_range", "arc length")
    k_lo, k_hi = _range(kappa_range, "kappa_range", "1/length")
    fit_rng = (_range(fitted_range, "fitted_range", "1/length") if fitted_range is not None
               else None)
    ref: float | None = None
    if reference is not None:
        try:
            ref = float(reference)
        except (TypeError, ValueError):
            ref = math.nan
        if not (math.isfinite(ref) and ref > 0):
            raise ValueError(f"reference must be a positive number EI_ref (force x length^2) or "
                             f"None, got {reference!r}")
    res = np.asarray(resolution)
    if (res.shape != (2,) or not np.issubdtype(res.dtype, np.integer)
            or np.any(res < 2)):
        raise ValueError(f"resolution must be two integers >= 2 (cells along s, along kappa), "
                         f"got {resolution!r}")
    cases = _heat_samples(samples) if samples is not None else []
    psi = _psi_evaluator(law)
    n_s, n_k = int(res[0]), int(res[1])
    s_edges, k_edges = np.linspace(s_lo, s_hi, n_s + 1), np.linspace(k_lo, k_hi, n_k + 1)
    s_mid, k_mid = 0.5 * (s_edges[:-1] + s_edges[1:]), 0.5 * (k_edges[:-1] + k_edges[1:])
    if ref is not None:  # a secant at kappa = 0: its limit psi'(0, s), odd or not
        tiny = 1e-6 * max(abs(k_lo), abs(k_hi))
        k_mid = np.where(np.abs(k_mid) < tiny, tiny, k_mid)
    kk, ss = np.meshgrid(k_mid, s_mid, indexing="ij")  # (n_k, n_s): rows kappa, columns s
    try:
        values = np.asarray(psi(kk.ravel(), ss.ravel()), dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"law could not be evaluated on the grid (s in [{s_lo:g}, {s_hi:g}], "
                         f"kappa in [{k_lo:g}, {k_hi:g}]): {exc}") from exc
    if values.shape != (kk.size,) or not np.all(np.isfinite(values)):
        raise ValueError(f"law must return finite moments of shape ({kk.size},) on the grid, "
                         f"got shape {values.shape}"
                         + ("" if values.shape != (kk.size,) else " with non-finite values"))
    grid = values.reshape(kk.shape)
    if ref is not None:
        grid = 100.0 * (grid / (ref * kk) - 1.0)
        label = (r"$\psi(\kappa, s) / (EI_{ref}\,\kappa) - 1$ (%), "
                 f"$EI_{{ref}}$ = {ref:.5g}")
    else:
        label = r"moment $\psi(\kappa, s)$ (force$\cdot$length)"
    top = float(np.max(np.abs(grid)))
    lim = top if top > 0 else 1.0
    if ref is not None:
        lim = max(lim, 0.1)  # a map within 0.1% of the reference stays pale
    fig = _figure(figsize, dpi)
    # fixed margins (inches) instead of the constrained layout, which would double the time
    # of drawing this chart (its colorbar): room for the title, labels, colorbar and legend
    n_entries = len(cases) + (fit_rng is not None)
    wrapped = _wrap(title, 90) if title else ""
    w_in, h_in = fig.get_size_inches()
    top = 0.12 + (0.2 * (wrapped.count("\n") + 1) + 0.1 if title else 0.0)
    bottom = 0.55 + (0.22 * math.ceil(n_entries / 4) + 0.1 if n_entries else 0.0)
    left, right, bar_w = 0.8, 1.15, 0.15
    fig.set_layout_engine("none")
    height = max(h_in - top - bottom, 0.2 * h_in) / h_in
    ax = fig.add_axes((left / w_in, bottom / h_in, (w_in - left - right) / w_in, height))
    cax = fig.add_axes(((w_in - right + 0.12) / w_in, bottom / h_in, bar_w / w_in, height))
    mesh = ax.imshow(grid, cmap="RdBu_r", vmin=-lim, vmax=lim, origin="lower",
                     extent=(s_lo, s_hi, k_lo, k_hi), aspect="auto", interpolation="nearest",
                     gid="heatmap")  # a uniform grid: an image (a mesh draws 10x slower)
    bar = fig.colorbar(mesh, cax=cax)
    bar.set_label(label, fontsize=8)
    bar.ax.tick_params(labelsize=8)
    for i, (name, k, s) in enumerate(cases):
        ax.plot(s, k, ls="none", marker=MARKERS[i % len(MARKERS)], ms=3.0, mfc="none",
                mec="0.15", mew=0.6, alpha=0.8, gid="samples", label=_wrap(name))
    if fit_rng is not None:
        for j, v in enumerate(fit_rng):
            ax.axhline(v, color="0.2", ls="--", lw=0.9, gid="fitted_range",
                       label="fitted range" if j == 0 else None)
    ax.set_xlim(s_lo, s_hi)
    ax.set_ylim(k_lo, k_hi)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        fig.suptitle(wrapped, fontsize=10, y=1.0 - 0.08 / h_in, va="top")
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    if n_entries:
        fig.legend(loc="lower center", bbox_to_anchor=(0.5, 0.04 / h_in), fontsize=8,
                   ncols=min(4, n_entries), frameon=True)
    return _finish(fig, path, dpi)
