"""fit_output_error_field: per-cell EI through the forward solver with exact sensitivities."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.estimators import (
    FieldOutputErrorFit,
    OutputErrorConvergenceError,
    fit_output_error_field,
)
from rodlaw.rod import LinearLaw, PiecewiseLaw, Rod, solve_forward

L = 10.0
LOADS = [((0.0, 0.03, 0.0), (0.0, 0.0, 0.0)), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.2)),
         ((-0.01, 0.02, 0.0), (0.0, 0.0, -0.1))]
S = np.linspace(0.0, L, 21)


def _shapes(ei, noise=0.0, seed=0, loads=LOADS):
    law = PiecewiseLaw.linear(np.linspace(0.0, L, ei.size + 1), ei)
    rod = Rod(L, (law, law), LinearLaw(1.0))
    rng = np.random.default_rng(seed)
    out = []
    for force, moment in loads:
        p = solve_forward(rod, force, moment, stations=S, rtol=1e-11, atol=1e-14).positions
        p[1:] += noise * rng.standard_normal(p[1:].shape)
        out.append((S, p))
    return out


def test_noise_free_recovery_of_ten_cells():
    ei = np.random.default_rng(5).choice([0.7, 1.3], 10)
    fit = fit_output_error_field(_shapes(ei), LOADS, n_cells=10, length=L, penalty=0.0)
    assert isinstance(fit, FieldOutputErrorFit)
    # the shapes to near the forward solvers' tolerance, the stiffnesses with them
    assert np.all(fit.centerline_rms <= 1e-9)
    assert np.sqrt(np.mean((fit.stiffness / ei - 1) ** 2)) <= 1e-6
    assert fit.penalty_rule == "given"
    law = fit.to_law()
    assert np.allclose([lw.EI for lw in law.laws], fit.stiffness)
    assert np.isfinite(fit.condition_number) and fit.condition_number > 1


def test_noisy_bands_cover_the_truth():
    ei = np.random.default_rng(5).choice([0.7, 1.3], 10)
    noise = 1e-3
    fit = fit_output_error_field(_shapes(ei, noise, seed=1), LOADS, n_cells=10, length=L,
                                 penalty=1e-8)
    covered = np.mean((fit.band[:, 0] <= ei) & (ei <= fit.band[:, 1]))
    assert covered >= 0.7  # nominal 95 % bands (2 sd)
    # the residual variance estimates the noise (per coordinate, over L^2) to a factor 2
    assert 0.25 <= fit.residual_variance / (noise / L) ** 2 <= 4.0
    assert np.all(fit.band[:, 0] < fit.stiffness) and np.all(fit.stiffness < fit.band[:, 1])


def test_leave_one_load_out_prefers_smoother_on_a_homogeneous_truth():
    candidates = [1e-8, 1e-2]
    flat = fit_output_error_field(_shapes(np.ones(8), 1e-3, seed=2), LOADS, n_cells=8,
                                  length=L, penalties=candidates)
    rough = fit_output_error_field(_shapes(np.random.default_rng(5).choice([0.7, 1.3], 8),
                                           1e-3, seed=2), LOADS, n_cells=8, length=L,
                                   penalties=candidates)
    assert flat.penalty_rule == rough.penalty_rule == "leave-one-load-out"
    assert flat.penalty == max(candidates)
    assert rough.penalty == min(candidates)
    assert len(flat.penalty_scores) == 2 and "standard error" in flat.penalty_reason


def test_two_loads_use_gcv():
    fit = fit_output_error_field(_shapes(np.ones(4), 1e-3, seed=3, loads=LOADS[:2]), LOADS[:2],
                                 n_cells=4, length=L, penalties=[1e-8, 1e-2])
    assert fit.penalty_rule == "gcv"


def test_non_convergence_raises():
    ei = np.random.default_rng(5).choice([0.7, 1.3], 6)
    with pytest.raises(OutputErrorConvergenceError, match="max_iter"):
        fit_output_error_field(_shapes(ei), LOADS, n_cells=6, length=L, penalty=0.0, max_iter=1)


def test_bad_input_raises():
    shapes = _shapes(np.ones(4))
    with pytest.raises(ValueError, match="x-y plane"):
        fit_output_error_field(shapes, [((0, 0, 0.1), (0, 0, 0))] * 3, n_cells=4, length=L)
    with pytest.raises(ValueError, match="n_cells"):
        fit_output_error_field(shapes, LOADS, n_cells=0, length=L)
    with pytest.raises(ValueError, match="penalty"):
        fit_output_error_field(shapes, LOADS, n_cells=4, length=L, penalty="gcv")


# --------------------------------------------------------------------------- typed cells
def test_typed_cells_are_recovered_and_chosen_with_few_parameters():
    labels = "ABCABBCAAC"  # three types on ten cells; the truth is typed
    factor = {"A": 0.8, "B": 1.0, "C": 1.3}
    ei = np.array([factor[c] for c in labels])
    fit = fit_output_error_field(_shapes(ei, 1e-4, seed=3), LOADS, n_cells=10, length=L,
                                 cell_types=labels)
    assert fit.model in ("typed", "typed+clamp")
    assert fit.cell_types == tuple(labels)
    assert fit.effective_parameters <= 4.0 + 1e-9  # 3 types (+ the clamp's own)
    # tied: every cell of a letter has the same EI (the clamp cell may be free)
    for c in factor:
        cells = [i for i, v in enumerate(labels) if v == c and (i or fit.model == "typed")]
        assert np.ptp(fit.stiffness[cells]) <= 1e-12 * fit.stiffness[cells[0]]
    assert np.sqrt(np.mean((fit.stiffness / ei - 1) ** 2)) <= 5e-3
    assert "one EI per type" in fit.penalty_reason
    # the typed fit alone, as the study refits the chosen model
    alone = fit_output_error_field(_shapes(ei, 1e-4, seed=3), LOADS, n_cells=10, length=L,
                                   cell_types=labels, model=fit.model)
    assert np.allclose(alone.stiffness, fit.stiffness, rtol=1e-6)


def test_typed_cells_are_not_chosen_where_the_truth_is_not_typed():
    labels = "ABABABABAB"  # alternate labels on a smooth gradient: no type explains it
    ei = np.linspace(1.6, 0.6, 10)
    fit = fit_output_error_field(_shapes(ei, 1e-4, seed=4), LOADS, n_cells=10, length=L,
                                 cell_types=labels)
    assert fit.model == "per-cell"
    assert fit.cell_types is None
    assert "one EI per cell" in fit.penalty_reason


@pytest.mark.parametrize(("kw", "match"), [
    ({"model": "typed"}, "needs cell_types"),
    ({"model": "cells"}, "model must be"),
    ({"cell_types": "AB"}, "one label per cell"),
    ({"cell_types": "A" * 10, "model": "typed+clamp"}, "needs cell_types"),
])
def test_typed_cells_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        fit_output_error_field(_shapes(np.ones(10)), LOADS, n_cells=10, length=L, **kw)


def test_typed_with_one_label_is_the_uniform_fit():
    """A sequence of one letter (a library's homopolymer): ``model="typed"`` fits one EI."""
    fit = fit_output_error_field(_shapes(np.full(10, 1.3)), LOADS, n_cells=10, length=L,
                                 cell_types="A" * 10, model="typed")
    assert fit.model == "typed" and fit.effective_parameters == pytest.approx(1.0)
    np.testing.assert_allclose(fit.stiffness, 1.3, rtol=1e-6)
