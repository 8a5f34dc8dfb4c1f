"""Model selection: cross-validation folds, the one-standard-error rule, closed-form CV.

Stations on one deformed shape are correlated (they share one load case and one
reconstruction), so held-out data must not be scattered stations of a shape the
model was trained on. The folds are therefore

* **grouped by load case** when ``groups`` holds two or more load cases
  (leave-one-load-case-out when there are at most ``cv`` of them, else
  :class:`~sklearn.model_selection.GroupKFold`);
* **contiguous blocks of stations along s** when there is a single load case
  (``s`` given), or, with neither ``groups`` nor ``s``, contiguous blocks in
  sample order (the samples are taken to be stations in order along s).

The chosen scheme is returned as text (estimators keep it in ``cv_scheme_`` and
``cv_results_["scheme"]`` and log it). Among candidates ordered from simplest
to richest the **one-standard-error rule** picks the simplest whose mean CV error
is within one standard error of the best, with standard error = the spread
(sample standard deviation) of the per-fold errors / sqrt(number of folds).

For models linear in their parameters, :func:`holdout_residuals` gives the
held-out residuals of every fold in closed form (no refit), and :func:`gcv_score`
the generalized cross-validation score.
"""

from __future__ import annotations

import logging
import numbers
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Folds",
    "fold_summary",
    "gcv_score",
    "holdout_residuals",
    "is_partition",
    "make_folds",
    "one_se_rule",
]

log = logging.getLogger(__name__)

Split = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Folds:
    """Cross-validation folds over the samples that take part in the fit.

    Attributes
    ----------
    splits : list of (train, test) index arrays
        Indices into the fitted samples (those with positive weight).
    scheme : str
        How the folds were made, in words (e.g. ``"grouped by load case (4 load
        cases, 4 folds)"``).
    """

    splits: list[Split]
    scheme: str


def _remap(splits: Iterable[Any], keep: np.ndarray) -> list[Split]:
    """Map splits over all samples to indices over the kept (positive-weight) samples."""
    new_index = np.cumsum(keep) - 1
    out: list[Split] = []
    for pair in splits:
        try:
            train, test = pair
        except (TypeError, ValueError) as exc:
            raise ValueError("cv must be an int >= 2, a splitter with a split method, or an "
                             "iterable of (train, test) index arrays") from exc
        train = np.asarray(train, dtype=np.intp).ravel()
        test = np.asarray(test, dtype=np.intp).ravel()
        both = np.concatenate([train, test])
        if both.size and (both.min() < 0 or both.max() >= keep.size):
            raise ValueError(f"cv splits must index the {keep.size} samples (0..{keep.size - 1})")
        train, test = new_index[train[keep[train]]], new_index[test[keep[test]]]
        if train.size and test.size:
            out.append((train, test))
    return out


def make_folds(n: int, *, cv: Any = 5, groups: np.ndarray | None = None,
               s: np.ndarray | None = None, keep: np.ndarray | None = None,
               X: np.ndarray | None = None, y: np.ndarray | None = None,
               groups_all: np.ndarray | None = None) -> Folds:
    """Cross-validation folds for ``n`` samples, grouped by load case or in blocks along s.

    Parameters
    ----------
    n : int
        Number of fitted samples (those with positive weight).
    cv : int, splitter or iterable of (train, test), default 5
        Number of folds (>= 2), or a scikit-learn splitter (``split(X, y, groups)``
        over *all* samples), or explicit (train, test) index arrays over all samples.
    groups : ndarray of shape (n,), optional
        Load-case id of each fitted sample.
    s : ndarray of shape (n,), optional
        Arc length of each fitted sample (length units), for contiguous blocks.
    keep : ndarray of bool, shape (n_all,), optional
        Which of all samples are fitted (positive weight); default all.
    X, y, groups_all : ndarray, optional
        All samples, passed to a splitter's ``split``.

    Returns
    -------
    Folds
    """
    if keep is None:
        keep = np.ones(n, dtype=bool)
    if isinstance(cv, numbers.Integral) and not isinstance(cv, bool):
        if cv < 2:
            raise ValueError(f"cv must be an integer >= 2 (number of folds), got {cv}")
        n_groups = 0 if groups is None else np.unique(groups).size
        if n_groups >= 2:
            # scikit-learn's model_selection costs about 0.15 s to import: only where used
            from sklearn.model_selection import GroupKFold, LeaveOneGroupOut

            k = min(int(cv), n_groups)
            splitter = LeaveOneGroupOut() if k == n_groups else GroupKFold(n_splits=k)
            splits = [(np.asarray(tr), np.asarray(te))
                      for tr, te in splitter.split(np.zeros(n), groups=groups)]
            scheme = f"grouped by load case ({n_groups} load cases, {k} folds)"
        else:
            k = min(int(cv), n)
            if k < 2:
                raise ValueError(f"cross-validation needs at least 2 samples, got n_samples={n}")
            order = np.argsort(s, kind="stable") if s is not None else np.arange(n)
            blocks = np.array_split(order, k)
            splits = [(np.sort(np.concatenate(blocks[:i] + blocks[i + 1:])), np.sort(b))
                      for i, b in enumerate(blocks)]
            where = ("contiguous blocks of stations along s (a single load case"
                     if s is not None else
                     "contiguous blocks in sample order (no groups or s given: the samples are "
                     "taken as stations in order along s")
            scheme = f"{where}, {k} folds)"
    elif hasattr(cv, "split"):
        splits = _remap(cv.split(X, y, groups_all), keep)
        scheme = f"{type(cv).__name__} splits ({len(splits)} folds)"
    else:
        splits = _remap(cv, keep)
        scheme = f"user-supplied splits ({len(splits)} folds)"
    if not splits:
        raise ValueError("cv gave no fold with both training and test samples of positive weight")
    return Folds(splits, scheme)


def fold_summary(fold_errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean CV error and its standard error per candidate.

    Parameters
    ----------
    fold_errors : ndarray of shape (n_candidates, n_folds)
        Error of each candidate on each fold; a fold that is NaN for every
        candidate (nothing to score) is left out; ``inf`` marks a candidate that
        could not be fitted on that fold.

    Returns
    -------
    mean, se : ndarray of shape (n_candidates,)
        Mean over the scored folds, and standard error = sample standard
        deviation over those folds / sqrt(number of folds) (``inf`` for a
        candidate with an infeasible fold).
    """
    e = np.asarray(fold_errors, dtype=float)
    scored = ~np.all(np.isnan(e), axis=0)
    e = e[:, scored]
    k = e.shape[1]
    if k == 0:
        nan = np.full(e.shape[0], np.nan)
        return nan, nan
    feasible = np.all(np.isfinite(e), axis=1)
    safe = np.where(feasible[:, None], e, 0.0)
    mean = np.where(feasible, safe.mean(axis=1), np.inf)
    spread = safe.std(axis=1, ddof=1) if k > 1 else np.zeros(e.shape[0])
    se = np.where(feasible, spread / np.sqrt(k), np.inf)
    return mean, se


def one_se_rule(mean: np.ndarray, se: np.ndarray, *, one_se: bool = True,
                floor: float = 0.0) -> int:
    """Index of the simplest adequate candidate.

    Parameters
    ----------
    mean, se : ndarray of shape (n_candidates,)
        Mean CV error and its standard error, candidates ordered from simplest to
        richest.
    one_se : bool, default True
        False picks the candidate with the smallest mean error instead.
    floor : float, default 0
        Errors up to ``floor`` count as equal (rounding level), so the simplest
        candidate that reaches it wins.

    Returns
    -------
    int
        The first candidate whose mean is at most ``max(mean[best] + se[best], floor)``
        (``max(mean[best], floor)`` without ``one_se``).
    """
    mean = np.asarray(mean, dtype=float)
    finite = np.isfinite(mean)
    if not finite.any():
        raise ValueError("no candidate model could be fitted on every cross-validation fold: "
                         "give more samples (or more load cases), or fewer folds (cv)")
    best = int(np.argmin(np.where(finite, mean, np.inf)))
    threshold = mean[best]
    if one_se and np.isfinite(se[best]):
        threshold += se[best]
    threshold = max(threshold, floor)
    return int(np.flatnonzero(finite & (mean <= threshold))[0])


def is_partition(splits: list[Split], n: int) -> bool:
    """True if every split's train set is the complement of its test set among ``n`` samples."""
    for train, test in splits:
        if train.size + test.size != n:
            return False
        mark = np.zeros(n, dtype=bool)
        mark[train] = True
        if mark[test].any() or mark.sum() != train.size:
            return False
    return True


def holdout_residuals(A: np.ndarray, w: np.ndarray, residual: np.ndarray,
                      m_inv: np.ndarray, test: np.ndarray) -> np.ndarray:
    """Held-out residuals of one fold of a (penalized) linear least-squares fit, no refit.

    For the fit ``c = M^-1 A^T W y`` with ``M = A^T W A + lambda P``, leaving out
    the test rows T gives residuals ``e_T = (I - A_T M^-1 A_T^T W_T)^-1 r_T``
    where ``r`` are the residuals of the full fit (exact; zero weights allowed).

    Parameters
    ----------
    A : ndarray of shape (n, p)
        Design matrix.
    w : ndarray of shape (n,)
        Sample weights.
    residual : ndarray of shape (n,)
        ``y - A c`` of the fit on all rows.
    m_inv : ndarray of shape (p, p)
        ``M^-1``.
    test : ndarray of int
        The held-out rows.

    Returns
    -------
    ndarray of shape (len(test),)
        ``y_T - A_T c_{-T}``.
    """
    a_t = A[test]
    s = a_t @ m_inv @ a_t.T
    lhs = np.eye(test.size) - s * w[test][None, :]
    return np.linalg.solve(lhs, residual[test])


def gcv_score(rss: float, n_eff: float, dof: float) -> float:
    """Generalized cross-validation score ``(rss / n) / (1 - dof / n)^2``.

    Parameters
    ----------
    rss : float
        Weighted residual sum of squares.
    n_eff : float
        Number of samples (sum of frequency weights).
    dof : float
        Effective degrees of freedom (trace of the hat matrix).
    """
    if dof >= n_eff:
        return float("inf")
    return float(rss / n_eff / (1.0 - dof / n_eff) ** 2)
