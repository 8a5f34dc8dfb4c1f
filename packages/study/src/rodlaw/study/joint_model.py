"""The per-type law of a sequence library as a linear model of each cell's log EI.

A library's joint fit (:func:`rodlaw.study.library.pool_joint`) writes each cell's bending
stiffness as ``log EI_i = sum_k A_ik theta_k``: the cell's type (one letter, or a letter pair
with dinucleotide steps) and, as the data demand, two effects of the lattice that a per-type
Kirchhoff law cannot carry:

* ``"types"``: one parameter per type, ``A`` the cells' 0/1 labels;
* ``"clamp"``: also the clamp cell's own factor (its boundary layer is stiffer than the same
  type elsewhere: measured +1.6 % on the 2x2 lattice);
* ``"context"``: also one factor per pair of different neighbouring types, half of it on each
  of the two cells of that interface (a cell next to a stiffer one is held by it: measured
  +0.03 to +0.65 % per interface on the ACGT library).

:func:`choose_model` keeps the fewest parameters whose leave-one-sequence-out calibration
shape error is within one (paired) standard error of the smallest, the rule of the study's
other selections. The leave-one-out refits are one Gauss-Newton step from the optimum
(:func:`leave_one_out_scores`), so the scores cost no forward solve.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["JOINT_MODELS", "apply_terms", "choose_model", "context_key", "design",
           "leave_one_out_scores"]

#: The models of the joint fit, fewest parameters first.
JOINT_MODELS = ("types", "clamp", "context")


def context_key(a: str, b: str) -> str:
    """The name of the interface between two different types: ``"A-C"`` (sorted)."""
    x, y = sorted((a, b))
    return f"{x}-{y}"


def _pairs(cell_types: Sequence[Sequence[str]]) -> list[str]:
    """The interfaces of different neighbouring types that the sequences hold, sorted."""
    return sorted({context_key(s[i], s[i + 1]) for s in cell_types for i in range(len(s) - 1)
                   if s[i] != s[i + 1]})


def design(cell_types: Sequence[Sequence[str]], types: Sequence[str], model: str
           ) -> tuple[list[np.ndarray], list[str]]:
    """Each sequence's map ``A`` (cells x parameters) from the parameters to its cells' log EI.

    Parameters
    ----------
    cell_types : sequence of sequence of str
        Per sequence, the type of each cell, clamp first.
    types : sequence of str
        The types with a parameter (the first ``len(types)`` columns).
    model : {"types", "clamp", "context"}

    Returns
    -------
    maps : list of ndarray
        One ``(cells, parameters)`` array per sequence.
    columns : list of str
        The parameters: the types, then ``"clamp"``, then the interfaces (:func:`context_key`).

    Raises
    ------
    ValueError
        An unknown model, or a cell type without a parameter.
    """
    if model not in JOINT_MODELS:
        raise ValueError(f"model must be one of {', '.join(map(repr, JOINT_MODELS))}, got "
                         f"{model!r}")
    columns = list(types) + (["clamp"] if model != "types" else [])
    columns += _pairs(cell_types) if model == "context" else []
    index = {c: k for k, c in enumerate(columns)}
    maps = []
    for seq in cell_types:
        missing = sorted(set(seq) - set(types))
        if missing:
            raise ValueError(f"type(s) {', '.join(map(repr, missing))} have no parameter")
        m = len(seq)
        A = np.zeros((m, len(columns)))
        A[np.arange(m), [index[c] for c in seq]] = 1.0
        if model != "types":
            A[0, index["clamp"]] += 1.0
        if model == "context":
            for i in range(m - 1):
                if seq[i] != seq[i + 1]:
                    k = index[context_key(seq[i], seq[i + 1])]
                    A[i, k] += 0.5
                    A[i + 1, k] += 0.5
        maps.append(A)
    return maps, columns


def apply_terms(cell_types: Sequence[str], stiffness: Sequence[float],
                terms: Mapping[str, Any] | None) -> np.ndarray:
    """EI per cell: its type's EI times the clamp's and the interfaces' factors.

    Parameters
    ----------
    cell_types : sequence of str
        The type of each cell, clamp first.
    stiffness : sequence of float
        The pooled EI of each cell's type (force x length^2), same length.
    terms : mapping or None
        :attr:`rodlaw.study.library.PooledTypes.terms`: ``clamp`` ``{"factor"}`` and
        ``context`` ``{"A-C": {"factor"}}`` (absent or None: no such effect; an interface the
        table has no factor for counts as 1).

    Returns
    -------
    ndarray of shape (cells,)
    """
    ei = np.array(stiffness, dtype=float)
    terms = terms or {}
    clamp = terms.get("clamp")
    if clamp and ei.size:
        ei[0] *= float(clamp["factor"])
    context = terms.get("context") or {}
    for i in range(len(cell_types) - 1):
        a, b = cell_types[i], cell_types[i + 1]
        if a != b and context_key(a, b) in context:
            half = math.sqrt(float(context[context_key(a, b)]["factor"]))
            ei[i] *= half
            ei[i + 1] *= half
    return ei


def leave_one_out_scores(G: np.ndarray, b: np.ndarray, residuals: Sequence[np.ndarray],
                         jacobians: Sequence[np.ndarray]) -> np.ndarray:
    """Each sequence's calibration misfit when it is left out of the joint fit.

    The refit without sequence j is one Gauss-Newton step from the optimum,
    ``delta_j = (G - G_j)^-1 (b - b_j)``, and its residual is predicted linearly,
    ``r_j + J_j delta_j``.

    Parameters
    ----------
    G, b : ndarray of shape (n, p, p), (n, p)
        Per sequence, the normal equations at the optimum (``G_j = J_j^T J_j``,
        ``b_j = -J_j^T r_j``).
    residuals, jacobians : sequence of ndarray
        Per sequence, the residual vector (fractions of L) and its Jacobian in the
        parameters.

    Returns
    -------
    ndarray of shape (n,)
        Mean squared residual of each sequence left out (NaN where the rest does not
        determine the parameters).
    """
    Gs, bs = G.sum(axis=0), b.sum(axis=0)
    out = np.full(len(residuals), np.nan)
    for j, (r, J) in enumerate(zip(residuals, jacobians, strict=True)):
        try:
            delta = np.linalg.solve(Gs - G[j], bs - b[j])
        except np.linalg.LinAlgError:
            continue
        pred = r + J @ delta
        out[j] = float(pred @ pred) / max(pred.size, 1)
    return out


def choose_model(scores: Mapping[str, np.ndarray], sizes: Mapping[str, int]
                 ) -> tuple[str, dict[str, dict[str, Any]]]:
    """The fewest parameters within one paired standard error of the best score.

    Parameters
    ----------
    scores : mapping of str to ndarray of shape (n,)
        Per model, each sequence's left-out mean squared misfit
        (:func:`leave_one_out_scores`); a model may be missing (not fitted).
    sizes : mapping of str to int
        Parameters of each model.

    Returns
    -------
    chosen : str
    table : dict
        Per model: ``rms`` (sqrt of the mean left-out misfit, fraction of L), ``se`` (the
        paired standard error of the mean misfit's difference from the best), ``parameters``,
        ``within_one_se``.

    Raises
    ------
    ValueError
        No model with a finite score.
    """
    finite = {k: v for k, v in scores.items() if np.all(np.isfinite(v)) and v.size}
    if not finite:
        raise ValueError("no joint model could be scored (every leave-one-out refit is "
                         "undetermined): pool more sequences")
    best = min(finite, key=lambda k: float(np.mean(finite[k])))
    table: dict[str, dict[str, Any]] = {}
    for name, v in finite.items():
        d = v - finite[best]
        se = float(np.std(d, ddof=1) / math.sqrt(d.size)) if d.size > 1 else 0.0
        within = bool(np.mean(v) <= np.mean(finite[best]) + se)
        table[name] = {"rms": math.sqrt(float(np.mean(v))), "se": se,
                       "parameters": int(sizes[name]), "within_one_se": within}
    chosen = min((k for k in table if table[k]["within_one_se"]),
                 key=lambda k: (table[k]["parameters"], JOINT_MODELS.index(k)))
    return chosen, table
