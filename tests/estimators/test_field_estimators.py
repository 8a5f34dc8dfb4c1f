"""Estimators of laws that vary along s: the per-cell stiffness field and the typed law.

Synthetic samples from a known per-cell field (no rod solve): the moment of a cantilever
loaded at its tip, q(s) = M + F (L - s), at the 31 stations s = 0, 1, ..., 30 of 30 cells, and
the curvature a station measures: a turning angle, the hat-weighted mean of q(s) / EI(s) over
the two half-cells around it, by numerical quadrature (``station_curvature``; the end stations
see their cell), an independent formulation of the estimators' edge rule
(rodlaw.estimators.cells). The field is the issue's random two-type lattice:
``default_rng(7).choice([0.7, 1.3], 30) * 1.25``.
"""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.estimators import (
    StiffnessFieldEstimator,
    TensorLawEstimator,
    TypedStiffnessEstimator,
    fit_named,
    from_samples,
    law_check,
)
from rodlaw.rod import LawSamples

M, L = 30, 30.0
EI_TRUE = np.random.default_rng(7).choice([0.7, 1.3], M) * 1.25
TYPES = tuple(np.where(EI_TRUE > 1.25, "G", "A"))
STATIONS = np.linspace(0.0, L, M + 1)
# tip loads (shear F, moment M_tip) in the calibration: tip shear, pure moment, combined
LOADS = [(0.004, 0.0), (0.0, 0.05), (0.002, -0.02)]


def station_curvature(ei: np.ndarray, force: float, moment: float, d: float = 0.0
                      ) -> np.ndarray:
    """What a turning angle at each station measures: the hat-weighted mean of the curvature
    ``g^-1(q(s) / EI(s))``, ``g^-1(m) = m + d m^3``, over the two half-cells around it
    (numerical quadrature, 2000 points per cell); the end stations see their cell's value."""
    h = L / M
    u = (np.arange(2000) + 0.5) / 2000  # midpoint rule on each cell

    def curv(q: np.ndarray, j: int) -> np.ndarray:
        return q / ei[j] + d * (q / ei[j]) ** 3

    out = np.empty(M + 1)
    for i in range(M + 1):
        acc = 0.0
        for j, hat in ((i - 1, u), (i, 1 - u)):  # left cell: hat rises; right cell: it falls
            if 0 <= j < M:
                acc += np.mean(hat * curv(moment + force * (L - (j + u) * h), j))
        out[i] = acc
    out[0] = curv(np.array(moment + force * L), 0)
    out[M] = curv(np.array(moment), M - 1)
    return out


def samples(ei: np.ndarray, loads=LOADS, noise: float = 0.0, seed: int = 0, d: float = 0.0
            ) -> list[LawSamples]:
    """One LawSamples per load; ``noise``: std of the curvature noise (1/length)."""
    rng = np.random.default_rng(seed)
    w = np.r_[0.5, np.ones(M - 1), 0.5]
    out = []
    for force, moment in loads:
        q = moment + force * (L - STATIONS)
        kappa = station_curvature(ei, force, moment, d) + noise * rng.standard_normal(q.size)
        out.append(LawSamples(STATIONS.copy(), kappa, q, w.copy()))
    return out


def fit(est, items):
    X, y, w, groups, s = from_samples(items)
    return est.fit(np.column_stack([X, s]), y, sample_weight=w, groups=groups)


def rel_rms(est, truth) -> float:
    return float(np.sqrt(np.mean((np.asarray(est.stiffness_profile_["EI"]) / truth - 1) ** 2)))


def test_per_cell_field_is_recovered_from_three_loads_noise_free() -> None:
    est = fit(StiffnessFieldEstimator(), samples(EI_TRUE))
    assert rel_rms(est, EI_TRUE) < 0.01
    prof = est.stiffness_profile_
    np.testing.assert_allclose(prof["s"], STATIONS[:-1] + 0.5)
    assert len(prof["band"]) == M and all(prof["identified"])
    assert est.identifiability_["rank"] == M and est.identifiability_["not_identified"] == []
    assert 1 < est.identifiability_["condition_number"] < 1e3
    assert 0 < est.n_effective_parameters_ <= M + 1e-9
    assert "grouped by load case" in est.selection_ and "1-SE" in est.selection_
    assert est.cubic_ is None  # a linear law: no nonlinearity invented


def test_cubic_correction_is_kept_only_when_the_law_is_nonlinear() -> None:
    # stiffening normalized law g^-1(m) = m - 40 m^3 (|m| <= 0.06: up to 14% below linear)
    items = samples(EI_TRUE, d=-40.0, noise=1e-6)
    est = fit(StiffnessFieldEstimator(), items)
    assert est.cubic_ == pytest.approx(-40.0, rel=0.05)
    assert "cubic correction" in est.selection_
    assert rel_rms(est, EI_TRUE) < 0.01
    law = est.to_law()  # SeparableLaw(PiecewiseField, g): equals predict inside the cells
    mid = STATIONS[:-1] + 0.5
    kappa = np.linspace(-0.05, 0.05, M)
    np.testing.assert_allclose(law.moment(kappa, mid), est.predict(np.column_stack([kappa,
                                                                                     mid])),
                               rtol=1e-9, atol=1e-15)
    # the linear samples with the same noise keep the linear law
    lin = fit(StiffnessFieldEstimator(), samples(EI_TRUE, noise=1e-6))
    assert lin.cubic_ is None and "linear law kept" in lin.selection_


def test_bands_cover_the_true_field_with_noise() -> None:
    # curvature noise 0.3% of the largest curvature; nominal 95% band; measured mean coverage
    # 0.88 over 10 seeds (Bayesian bands under-cover a rough field a little): assert >= 0.75
    cover, rms = [], []
    for seed in range(5):
        est = fit(StiffnessFieldEstimator(), samples(EI_TRUE, noise=0.003 * 0.04, seed=seed))
        band = np.asarray(est.stiffness_profile_["band"])
        cover.append(np.mean((band[:, 0] <= EI_TRUE) & (EI_TRUE <= band[:, 1])))
        rms.append(rel_rms(est, EI_TRUE))
    assert np.mean(cover) >= 0.75
    assert np.mean(rms) < 0.03


def test_typed_estimator_recovers_the_types_from_one_tip_shear() -> None:
    est = fit(TypedStiffnessEstimator(cell_types=TYPES), samples(EI_TRUE, loads=LOADS[:1],
                                                                   noise=1e-5))
    assert set(est.types_) == {"A", "G"}
    for t, ei in (("A", 0.875), ("G", 1.625)):
        assert est.type_stiffness_[t] == pytest.approx(ei, rel=0.01)
        lo, hi = est.type_band_[t]
        assert lo <= ei <= hi
    assert est.n_parameters_ == 2 and "typed" in est.selection_
    assert est.identifiability_["rank"] == 2
    assert est.identifiability_["condition_number"] < 10


def test_typed_estimator_picks_the_homogeneous_law_when_the_types_do_not_differ() -> None:
    est = fit(TypedStiffnessEstimator(cell_types=TYPES), samples(np.full(M, 1.25),
                                                                   noise=2e-5))
    assert est.selection_.startswith("homogeneous")
    np.testing.assert_allclose(est.stiffness_profile_["EI"], 1.25, rtol=0.01)


def test_homogeneous_field_is_nearly_constant_and_cv_picks_the_smooth_end() -> None:
    truth = np.full(M, 1.25)
    est = fit(StiffnessFieldEstimator(), samples(truth, noise=2e-5, seed=3))
    ei = np.asarray(est.stiffness_profile_["EI"])
    assert np.max(np.abs(ei / 1.25 - 1)) < 0.02
    assert est.n_effective_parameters_ < 4  # a (nearly) linear compliance: the smooth end
    assert est.cubic_ is None
    assert est.alpha_ >= 1.0
    alphas = est.cv_results_["alpha"]
    assert est.cv_results_["chosen"][np.flatnonzero(alphas == est.alpha_)[0]]


def test_one_tip_shear_does_not_identify_the_cells_near_the_free_end() -> None:
    est = fit(StiffnessFieldEstimator(), samples(EI_TRUE, loads=LOADS[:1], noise=1e-5))
    ident = est.identifiability_
    assert {M - 3, M - 2, M - 1} <= set(ident["not_identified"])
    assert not set(range(10)) & set(ident["not_identified"])  # the clamp half is identified
    assert np.isfinite(ident["condition_number"]) and ident["condition_number"] > 10
    assert "pure tip moment" in ident["advice"]
    band = np.asarray(est.stiffness_profile_["band"])
    factor = band[:, 1] / band[:, 0]
    assert factor[-1] >= 4.0 and factor[-1] > 10 * factor[0]
    assert not est.stiffness_profile_["identified"][-1]
    # three loads with a pure moment identify every cell
    assert fit(StiffnessFieldEstimator(), samples(EI_TRUE)).identifiability_[
        "not_identified"] == []


def test_to_law_round_trip() -> None:
    est = fit(StiffnessFieldEstimator(), samples(EI_TRUE))
    law = est.to_law()
    kappa = np.linspace(-0.05, 0.05, M)
    mid = STATIONS[:-1] + 0.5
    np.testing.assert_allclose(law.moment(kappa, mid), est.predict(np.column_stack([kappa,
                                                                                     mid])),
                               rtol=1e-12)
    # at the samples (stations): predict = the harmonic mean of the law's two adjacent cells
    X, _, _, _, s = from_samples(samples(EI_TRUE))
    cells = np.clip(np.rint(s).astype(int), 0, M)
    left = law.stiffness(0.0 * s, s, interval=np.clip(cells - 1, 0, M - 1))
    right = law.stiffness(0.0 * s, s, interval=np.clip(cells, 0, M - 1))
    ei_edge = 2.0 / (1.0 / left + 1.0 / right)
    np.testing.assert_allclose(ei_edge * X, est.predict(np.column_stack([X, s])), rtol=1e-12)


def test_fit_named_passes_kappa_and_s_and_reports_the_median_stiffness() -> None:
    for name, opts in (("stiffness-field", {}), ("typed", {"cell_types": TYPES})):
        rep = fit_named(name, samples(EI_TRUE), **opts)
        assert rep.estimator.n_features_in_ == 2
        ei = np.asarray(rep.estimator.stiffness_profile_["EI"])
        assert rep.stiffness_at_zero == pytest.approx(float(np.median(ei)))
        assert rep.law_rms_residual < 1e-3


def test_invalid_inputs_are_clear_errors() -> None:
    X = np.column_stack([np.linspace(0.01, 0.02, 10), np.linspace(0, 9, 10), np.ones(10)])
    with pytest.raises(ValueError, match="shape \\(n, 2\\)"):
        StiffnessFieldEstimator().fit(X, np.linspace(1, 2, 10))
    with pytest.raises(ValueError, match="arc lengths >= 0"):
        StiffnessFieldEstimator().fit(X[:, :2] - [0, 5], np.linspace(1, 2, 10))
    with pytest.raises(ValueError, match="one label per cell"):
        fit(TypedStiffnessEstimator(cell_types=TYPES, n_cells=10), samples(EI_TRUE))
    with pytest.raises(ValueError, match="identify_tol"):
        fit(StiffnessFieldEstimator(identify_tol=2.0), samples(EI_TRUE))


# ------------------------------------------------------------------------- tensor psi(kappa, s)
def smooth_samples(beta: float, noise: float = 0.0, seed: int = 0) -> list[LawSamples]:
    """psi = EI(s) (kappa + beta kappa^3) with EI(s) = 1.25 (1 + 0.3 s / L), at the stations
    (a smooth field: point values), solved for kappa by Newton."""
    rng = np.random.default_rng(seed)
    ei = 1.25 * (1 + 0.3 * STATIONS / L)
    out = []
    for force, moment in LOADS:
        q = moment + force * (L - STATIONS)
        k = q / ei
        for _ in range(40):
            k = k - (ei * (k + beta * k**3) - q) / (ei * (1 + 3 * beta * k**2))
        out.append(LawSamples(STATIONS.copy(), k + noise * rng.standard_normal(k.size), q,
                              np.ones(k.size)))
    return out


def test_tensor_law_picks_a_linear_field_for_a_linear_law() -> None:
    est = fit(TensorLawEstimator(), smooth_samples(0.0, noise=1e-6))
    assert est.n_kappa_ == 1  # no nonlinearity invented
    mid = np.asarray(est.stiffness_profile_["s"])
    np.testing.assert_allclose(est.stiffness_profile_["EI"], 1.25 * (1 + 0.3 * mid / L),
                               rtol=0.01)
    assert "1-SE" in est.selection_ and est.identifiability_["rank"] == est.n_parameters_


def test_tensor_law_recovers_a_nonlinear_non_homogeneous_law() -> None:
    items = smooth_samples(50.0, noise=1e-6)
    est = fit(TensorLawEstimator(), items)
    assert est.n_kappa_ >= 2 and est.n_s_ >= 2
    kappa = np.linspace(-0.06, 0.06, 13)
    for s_ in (0.0, 10.0, 25.0):
        truth = 1.25 * (1 + 0.3 * s_ / L) * (kappa + 50.0 * kappa**3)
        pred = est.predict(np.column_stack([kappa, np.full(kappa.size, s_)]))
        assert np.max(np.abs(pred - truth)) < 0.01 * np.max(np.abs(truth))
    law = est.to_law()  # per cell, psi at the cell midpoint
    mid = np.asarray(est.stiffness_profile_["s"])
    k = np.linspace(-0.05, 0.05, mid.size)
    np.testing.assert_allclose(law.moment(k, mid), est.predict(np.column_stack([k, mid])),
                               rtol=1e-10, atol=1e-15)


def test_law_check_accepts_the_field_laws() -> None:
    for name, opts, items in (("stiffness-field", {}, samples(EI_TRUE)),
                              ("typed", {"cell_types": TYPES}, samples(EI_TRUE)),
                              ("tensor", {}, smooth_samples(50.0, noise=1e-6))):
        rep = fit_named(name, items, **opts)
        excluded, entry = law_check(rep.estimator.to_law(), rep, items)
        assert excluded == [] and entry["monotone"] is True
