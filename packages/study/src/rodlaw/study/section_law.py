"""A fitted law against the lattice's own nonlinear section law (the ground truth).

``reference.section_law_curve`` (:func:`rodlaw.lattice.section_law_curve`) is the interior
section moment against the section-frame curvature, traced by pure tip moments up to the
lattice's first limit point. Every estimator's law is scored against it
(:func:`against_curve`: the law's limit moment and its RMS error over the fitted range), by
the study and by ``rodlaw bench nonlinear`` alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["against_curve", "kink_range"]


def kink_range(law: Any, lo: float, hi: float) -> tuple[float, float]:
    """The curvature range where a law's limit moment is looked for (1 / length).

    Its fitted range ``[lo, hi]``, widened to where a kink just beyond the data continues it
    (``natural`` of :class:`rodlaw.estimators.law.FittedLaw`, which keeps a maximum just
    beyond its data; a law along s: the widest of its sections').
    """
    parts = [law, *getattr(law, "laws", ())]
    base = getattr(law, "base", None)
    if base is not None:
        parts.append(base)
    ranges = [tuple(p.natural) for p in parts if hasattr(p, "natural")]
    return (min([lo, *(r[0] for r in ranges)]), max([hi, *(r[1] for r in ranges)]))


def against_curve(law: Any, fitted: Sequence[float], kappa: Any, moment: Any, *, cells: int,
                  spacing: float, margin: int) -> dict[str, float | None]:
    """A law against the lattice's section-law curve.

    Parameters
    ----------
    law : Law
        A homogeneous law, or a law along s (:func:`rodlaw.rod.is_field_law`).
    fitted : (float, float)
        The law's fitted curvature range (1 / length).
    kappa, moment : array_like of shape (n,)
        The curve (``reference.section_law_curve``; 1 / length, force x length).
    cells, spacing, margin : int, float, int
        The lattice's cells and spacing (length units), and the curve's interior margin: a
        law along s is averaged over the midpoints of the cells ``margin .. cells - margin - 1``
        (the cuts the curve averages).

    Returns
    -------
    dict
        ``limit_moment`` (the law's first maximum of the moment on :func:`kink_range`, force x
        length; None: monotone there) with ``limit_curvature``, and ``law_error_vs_curve``
        (RMS over the curve points inside the fitted range of the law's moment minus the
        curve's, over the curve's moment range there, 0 included; None with fewer than two
        such points).
    """
    from rodlaw.rod import is_field_law, limit_moment

    lo, hi = float(fitted[0]), float(fitted[1])
    lm = limit_moment(law, kink_range(law, lo, hi))
    out: dict[str, float | None] = {"limit_moment": None, "limit_curvature": None,
                                    "law_error_vs_curve": None}
    if lm is not None and lm.positive is not None:
        out.update(limit_moment=float(lm.positive), limit_curvature=float(lm.kappa_positive))
    k, m = np.asarray(kappa, dtype=float), np.asarray(moment, dtype=float)
    inside = (k >= max(lo, 0.0)) & (k <= hi)
    if np.count_nonzero(inside) < 2:
        return out
    k, m = k[inside], m[inside]
    if is_field_law(law):
        s = (np.arange(margin, cells - margin) + 0.5) * spacing
        pred = np.mean([np.asarray(law.moment(k, np.full(k.shape, si)), float) for si in s],
                       axis=0)
    else:
        pred = np.asarray(law.moment(k), dtype=float)
    span = float(np.ptp(np.concatenate([[0.0], m])))
    out["law_error_vs_curve"] = (float(np.sqrt(np.mean((pred - m) ** 2))) / span
                                 if span > 0 else None)
    return out
