"""The 3x3 stiffness matrix at small curvature (rodlaw.estimators.stiffness_matrix).

* Synthetic samples from a known K (load groups whose curvature is affine along s, as under a
  tip force and moment): exact recovery without noise; with noise, the bands cover the truth
  at about their level over many seeds, for K and for the couplings.
* The general (non-symmetric) fit recovers a non-symmetric K.
* Loud failures: no twist -> the message names a3 and a twisting load; bad input.
* On errors correlated within a load case the per-sample OLS band is far too narrow and the
  delete-one-group jackknife is not.
* max_curvature keeps exactly the samples with |kappa| <= max_curvature.
* The real pipeline: a 2x3 lattice under three small 3-D loads, inverted with frames: K's
  diagonal against the lattice's interior section law and tip twist, couplings below 1%.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from rodlaw.estimators import (
    EstimatorWarning,
    StiffnessMatrixFit,
    fit_stiffness_matrix,
    stiffness_matrix_from_inverses,
)

K_TRUE = np.array([[1.2, 0.01, 0.0], [0.01, 2.1, 0.0], [0.0, 0.0, 0.9]])
SYM = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]  # the 6 unknowns of a symmetric K


def samples(k: np.ndarray, *, groups: int = 6, per: int = 15, noise: float = 0.0,
            group_error: float = 0.0, seed: int = 0
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Curvature (n, 3), moment (n, 3) and group labels (n,) of ``groups`` load cases.

    Each load case's curvature is affine along s (kappa0 + t v, t in [0, 1]: a tip moment plus
    a tip force), of size ~1e-3. ``noise``: i.i.d. Gaussian moment noise per component.
    ``group_error``: a random symmetric stiffness error per load case (relative, times the
    mean diagonal), the same for all samples of the case (errors correlated within a case).
    """
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, per)
    k0 = 1e-3 * rng.normal(size=(groups, 3))
    v = 1e-3 * rng.normal(size=(groups, 3))
    kappa = (k0[:, None, :] + t[None, :, None] * v[:, None, :])  # (groups, per, 3)
    dk = rng.normal(size=(groups, 3, 3))
    dk = group_error * np.mean(np.diag(k)) * (dk + np.swapaxes(dk, 1, 2)) / 2
    q = np.einsum("ij,gnj->gni", k, kappa) + np.einsum("gij,gnj->gni", dk, kappa)
    q += noise * rng.normal(size=q.shape)
    labels = np.repeat(np.arange(groups), per)
    return kappa.reshape(-1, 3), q.reshape(-1, 3), labels


def covered(fit: StiffnessMatrixFit, k: np.ndarray) -> np.ndarray:
    """Whether each entry's band contains the true entry (3, 3)."""
    return (fit.band[..., 0] <= k) & (k <= fit.band[..., 1])


# ----------------------------------------------------------------------------- recovery


def test_exact_recovery_without_noise() -> None:
    kappa, q, g = samples(K_TRUE)
    fit = fit_stiffness_matrix(kappa, q, groups=g)
    scale = np.abs(K_TRUE).max()
    assert np.abs(fit.K - K_TRUE).max() <= 1e-12 * scale
    assert np.array_equal(fit.K, fit.K.T) and fit.symmetric
    assert fit.band_kind == "jackknife" and fit.n_groups == 6 and fit.dof == 5
    assert fit.n_samples == fit.n_samples_given == 90
    # every replicate is exact too: zero-width bands, zero residual
    assert fit.std_error.max() <= 1e-12 * scale
    assert fit.residual_rms <= 1e-12 * scale * 1e-3
    # couplings: closed form c_ij = K_ij / sqrt(K_ii K_jj), diagonal 1
    d = np.sqrt(np.diag(K_TRUE))
    expected = K_TRUE / np.outer(d, d)
    assert np.abs(fit.couplings - expected).max() <= 1e-12
    assert np.all(np.diag(fit.couplings) == 1.0)
    assert np.all(fit.coupling_band[np.arange(3), np.arange(3)] == 1.0)
    assert fit.names == ("K11", "K22", "K33", "K12", "K13", "K23")


def test_noisy_samples_are_covered_by_the_bands_at_about_their_level() -> None:
    """i.i.d. moment noise (~1% of the moments), 6 load cases, 200 seeds: the 95% jackknife
    bands of each unknown and of c12 cover the truth in 88-99.5% of the seeds, and errors
    beyond the 99% quantile are about as rare as they should be."""
    seeds = range(200)
    hits = np.zeros((len(seeds), 6))
    c_hits = np.zeros(len(seeds))
    z = np.zeros((len(seeds), 6))
    c12 = K_TRUE[0, 1] / np.sqrt(K_TRUE[0, 0] * K_TRUE[1, 1])
    for r, seed in enumerate(seeds):
        kappa, q, g = samples(K_TRUE, noise=2e-5, seed=seed)
        fit = fit_stiffness_matrix(kappa, q, groups=g)
        assert fit.band_kind == "jackknife"
        cov = covered(fit, K_TRUE)
        hits[r] = [cov[i, j] for i, j in SYM]
        z[r] = [(fit.K[i, j] - K_TRUE[i, j]) / fit.std_error[i, j] for i, j in SYM]
        lo, hi = fit.coupling_band[0, 1]
        c_hits[r] = lo <= c12 <= hi
        assert fit.coupling_band[0, 1] == pytest.approx(fit.coupling_band[1, 0], abs=0.0)
    coverage = hits.mean(axis=0)
    assert np.all((coverage >= 0.88) & (coverage <= 0.995)), coverage
    assert 0.88 <= c_hits.mean() <= 0.995
    # errors in standard errors: beyond t_5 at 99% (4.03) in about 1% of the 1200 entries
    assert np.mean(np.abs(z) > 4.03) <= 0.03


def test_couplings_and_their_band_from_the_replicates() -> None:
    """The coupling band is the jackknife of c over the delete-one-group refits (an
    independent computation here)."""
    from scipy import stats

    kappa, q, g = samples(K_TRUE, noise=2e-5, seed=3)
    fit = fit_stiffness_matrix(kappa, q, groups=g)
    reps = []
    for leave in range(6):
        keep = g != leave
        reps.append(fit_stiffness_matrix(kappa[keep], q[keep]).K)
    reps = np.array(reps)
    c = reps[:, 0, 1] / np.sqrt(reps[:, 0, 0] * reps[:, 1, 1])
    se = np.sqrt(5 / 6 * np.sum((c - c.mean()) ** 2))
    t = stats.t.ppf(0.975, 5)
    c_full = fit.K[0, 1] / np.sqrt(fit.K[0, 0] * fit.K[1, 1])
    assert fit.couplings[0, 1] == pytest.approx(c_full, rel=1e-12)
    assert fit.coupling_std_error[0, 1] == pytest.approx(se, rel=1e-9)
    assert fit.coupling_band[0, 1] == pytest.approx([c_full - t * se, c_full + t * se],
                                                    rel=1e-9)
    # and the entries' standard errors are the jackknife of K
    k_se = np.sqrt(5 / 6 * np.sum((reps - reps.mean(axis=0)) ** 2, axis=0))
    assert fit.std_error == pytest.approx(k_se, rel=1e-9)


def test_general_fit_recovers_a_nonsymmetric_matrix() -> None:
    k = K_TRUE.copy()
    k[0, 1], k[1, 0], k[2, 0] = 0.05, -0.03, 0.02
    kappa, q, g = samples(k, groups=8)
    fit = fit_stiffness_matrix(kappa, q, groups=g, symmetric=False)
    assert not fit.symmetric and len(fit.names) == 9
    assert np.abs(fit.K - k).max() <= 1e-12 * np.abs(k).max()
    # with noise the truth lies within a few standard errors of every entry
    kappa, q, g = samples(k, groups=8, noise=2e-5, seed=1)
    fit = fit_stiffness_matrix(kappa, q, groups=g, symmetric=False)
    assert np.all(np.abs(fit.K - k) <= 5 * fit.std_error)
    assert fit.K[0, 1] - fit.K[1, 0] > 5 * np.hypot(fit.std_error[0, 1], fit.std_error[1, 0])
    # the general fit's residual is the noise; the symmetric fit of the same samples misses
    # the antisymmetric part (~4e-5 of a ~1e-3 moment) and its residual is well above it
    assert fit.residual_rms == pytest.approx(2e-5, rel=0.15)
    sym = fit_stiffness_matrix(kappa, q, groups=g)
    assert sym.residual_rms > 1.5 * fit.residual_rms


def test_weights_equal_repeating_samples() -> None:
    kappa, q, _ = samples(K_TRUE, noise=2e-5, seed=4)
    w = np.ones(len(q))
    w[:15] = 2.0
    fit = fit_stiffness_matrix(kappa, q, sample_weight=w)
    twice = fit_stiffness_matrix(np.vstack([kappa, kappa[:15]]), np.vstack([q, q[:15]]))
    assert fit.K == pytest.approx(twice.K, rel=1e-10, abs=1e-12)
    # zero weight leaves a sample out
    w0 = np.ones(len(q))
    w0[:15] = 0.0
    fit0 = fit_stiffness_matrix(kappa, q, sample_weight=w0)
    assert fit0.n_samples == 75
    assert fit0.K == pytest.approx(fit_stiffness_matrix(kappa[15:], q[15:]).K, rel=1e-10)


# ----------------------------------------------------------------------------- the bands


def test_jackknife_is_wider_than_ols_on_correlated_errors() -> None:
    """A stiffness error per load case (2% of the mean stiffness; every sample of the case
    shares it) is correlated along the case: the OLS band, which counts 15 independent samples
    per case, is several times too narrow and misses the truth most of the time; the
    delete-one-group jackknife covers it at about its level."""
    ols_hits, jack_hits, ratios = [], [], []
    for seed in range(100):
        kappa, q, g = samples(K_TRUE, group_error=0.02, noise=1e-6, seed=seed)
        jack = fit_stiffness_matrix(kappa, q, groups=g)
        ols = fit_stiffness_matrix(kappa, q)
        assert jack.band_kind == "jackknife" and ols.band_kind == "ols"
        assert "no groups given" in ols.band_note
        assert np.array_equal(jack.K, ols.K)  # the same fit, different bands
        ratios.append([jack.std_error[i, j] / ols.std_error[i, j] for i, j in SYM])
        ols_hits.append([covered(ols, K_TRUE)[i, j] for i, j in SYM])
        jack_hits.append([covered(jack, K_TRUE)[i, j] for i, j in SYM])
    assert np.median(ratios) > 2.0
    assert np.mean(ols_hits) < 0.6
    assert np.mean(jack_hits) > 0.85


def test_fewer_than_three_groups_use_ols_and_say_so() -> None:
    kappa, q, g = samples(K_TRUE, groups=2, noise=2e-5)
    fit = fit_stiffness_matrix(kappa, q, groups=g)
    assert fit.band_kind == "ols" and fit.n_groups == 2 and fit.dof == 3 * 30 - 6
    assert "2 group(s), fewer than the 3" in fit.band_note


def test_jackknife_needs_each_direction_in_two_load_cases() -> None:
    """Only load case 0 twists: without it the twist is not excited, so the jackknife is not
    defined; the fit falls back to OLS and warns."""
    kappa, q, g = samples(K_TRUE, groups=4, noise=2e-5)
    kappa[g != 0, 2] = 0.0
    q = kappa @ K_TRUE.T
    with pytest.warns(EstimatorWarning, match="jackknife is not defined"):
        fit = fit_stiffness_matrix(kappa, q, groups=g)
    assert fit.band_kind == "ols"
    assert "without load case 0" in fit.band_note and "a3 (twist)" in fit.band_note


# ----------------------------------------------------------------------------- failures


def test_missing_twist_names_a3_and_a_twisting_load() -> None:
    kappa, q, g = samples(K_TRUE)
    kappa[:, 2] = 0.0
    q = kappa @ K_TRUE.T
    with pytest.raises(ValueError, match=r"do not excite a3 \(twist\)") as info:
        fit_stiffness_matrix(kappa, q, groups=g)
    assert "twisting moment" in str(info.value) and "max_condition" in str(info.value)
    # a trace of twist (round-off of a planar solve) is no better
    kappa[:, 2] = 1e-12 * np.random.default_rng(1).normal(size=len(kappa))
    with pytest.raises(ValueError, match=r"a3 \(twist\).*twisting moment"):
        fit_stiffness_matrix(kappa, kappa @ K_TRUE.T)


def test_missing_bending_axis_and_a_locked_combination_are_named() -> None:
    kappa, _, _ = samples(K_TRUE)
    only_twist_a2 = kappa.copy()
    only_twist_a2[:, 0] = 0.0
    with pytest.raises(ValueError, match=r"do not excite a1 \(bending about a1\).*tip force "
                                         r"along global z"):
        fit_stiffness_matrix(only_twist_a2, only_twist_a2 @ K_TRUE.T)
    locked = kappa.copy()
    locked[:, 1] = locked[:, 0]  # kappa1 = kappa2 at every sample
    with pytest.raises(ValueError, match=r"the combination .*a1 .*a2 .*independently"):
        fit_stiffness_matrix(locked, locked @ K_TRUE.T)
    with pytest.raises(ValueError, match="curvature is zero at every sample"):
        fit_stiffness_matrix(np.zeros((10, 3)), np.zeros((10, 3)))


def test_the_condition_limit_is_a_knob() -> None:
    kappa, _, _ = samples(K_TRUE)
    kappa[:, 2] *= 1e-3  # twist excited at 1e-3 of the bending: condition ~1e6..1e7
    fit = fit_stiffness_matrix(kappa, kappa @ K_TRUE.T)
    assert 1e5 < fit.condition_number < 1e8
    assert abs(fit.K[2, 2] - 0.9) <= 1e-9
    with pytest.raises(ValueError, match=r"a3 \(twist\).*max_condition = 1e\+05"):
        fit_stiffness_matrix(kappa, kappa @ K_TRUE.T, max_condition=1e5)


@pytest.mark.parametrize(("change", "match"), [
    (lambda k, q: (k[:, :2], q[:, :2], {}), r"curvature must have shape \(n, 3\)"),
    (lambda k, q: (k, q[:-1], {}), "moment must have the shape of curvature"),
    (lambda k, q: (np.where(np.arange(len(k))[:, None] == 3, np.nan, k), q, {}),
     "curvature has 1 sample.*non-finite.*row 3"),
    (lambda k, q: (k, np.where(q > 0, np.inf, q), {}), "moment has .* non-finite"),
    (lambda k, q: (k, q, {"sample_weight": -np.ones(len(k))}), "sample_weight must be >= 0"),
    (lambda k, q: (k, q, {"sample_weight": np.ones(3)}), r"sample_weight must have shape"),
    (lambda k, q: (k, q, {"groups": np.zeros(3)}), r"groups must have shape"),
    (lambda k, q: (k, q, {"level": 1.0}), r"level must be in \(0, 1\)"),
    (lambda k, q: (k, q, {"max_curvature": -1.0}), "max_curvature must be a finite number > 0"),
    (lambda k, q: (k, q, {"max_condition": 0.5}), "max_condition must be a finite number > 1"),
    (lambda k, q: (k, q, {"max_condition": np.inf}), "max_condition must be a finite number"),
    (lambda k, q: (k[:5], q[:5], {}), "too few samples: 5 of 5 .* fewer than the 6 unknowns"),
    (lambda k, q: (k[:8], q[:8], {"symmetric": False}), "fewer than the 9 unknowns of a "
                                                        "general K"),
    (lambda k, q: (k, -q, {}), r"diagonal that is not positive \(K11 = -1\.2, K22 = -2\.1, "
                               r"K33 = -0\.9\)"),
])
def test_bad_input_is_refused_with_the_parameter_named(change, match: str) -> None:
    kappa, q, _ = samples(K_TRUE)
    k, m, kw = change(kappa, q)
    with pytest.raises(ValueError, match=match):
        fit_stiffness_matrix(k, m, **kw)


# ----------------------------------------------------------------------------- linear range


def test_max_curvature_keeps_exactly_the_small_curvature_samples() -> None:
    """Beyond |kappa| = 2e-3 the samples follow a law 30% stiffer: with max_curvature = 2e-3
    the fit uses exactly the samples with |kappa| <= 2e-3 (the one on the bound included) and
    recovers K exactly; without it K is biased."""
    kappa, _, g = samples(K_TRUE, groups=8)
    bound = 2e-3
    norm = np.linalg.norm(kappa, axis=1)
    kappa[0] *= bound / norm[0]  # one sample exactly on the bound
    norm = np.linalg.norm(kappa, axis=1)
    small = norm <= bound
    q = kappa @ K_TRUE.T
    q[~small] *= 1.3
    assert 20 < small.sum() < len(q) - 20
    fit = fit_stiffness_matrix(kappa, q, groups=g, max_curvature=bound)
    assert fit.n_samples == int(small.sum()) and fit.max_curvature == bound
    assert np.abs(fit.K - K_TRUE).max() <= 1e-12 * 2.1
    assert fit.n_groups == len(np.unique(g[small]))
    biased = fit_stiffness_matrix(kappa, q, groups=g)
    assert biased.n_samples == len(q)
    assert np.abs(biased.K - K_TRUE).max() > 0.05
    with pytest.raises(ValueError, match=r"too few samples: \d of 120 samples have positive "
                                         r"weight and \|kappa\| <= max_curvature = 0\.0003.*"
                                         "raise max_curvature"):
        fit_stiffness_matrix(kappa, q, max_curvature=3e-4)


# ----------------------------------------------------------------------------- output


def test_to_dict_is_json_ready_with_the_design_shape() -> None:
    kappa, q, g = samples(K_TRUE, noise=2e-5)
    d = fit_stiffness_matrix(kappa, q, groups=g, max_curvature=1.0).to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert np.array(back["K"]).shape == (3, 3) and np.array(back["band"]).shape == (3, 3, 2)
    assert np.array(back["coupling_band"]).shape == (3, 3, 2)
    assert type(back["K"][0][0]) is float and type(d["K"][0][0]) is float
    assert type(d["condition_number"]) is float and type(d["n_samples"]) is int
    assert back["band_kind"] == "jackknife" and back["n_groups"] == 6
    assert back["max_curvature"] == 1.0 and back["symmetric"] is True


def test_from_inverses_stacks_load_cases_and_drops_the_clamp_layer() -> None:
    kappa, q, g = samples(K_TRUE, groups=4, per=11, noise=2e-5)
    s = np.linspace(0.0, 10.0, 11)
    invs = [SimpleNamespace(curvature=kappa[g == i], moment=q[g == i], s=s, model="frames")
            for i in range(4)]
    fit = stiffness_matrix_from_inverses(invs, s_min=2.0, s_max=9.0)
    keep = np.tile((s >= 2.0) & (s <= 9.0), 4)
    direct = fit_stiffness_matrix(kappa[keep], q[keep], groups=g[keep])
    assert fit.n_samples == 4 * 8 == direct.n_samples and fit.n_groups == 4
    assert np.array_equal(fit.K, direct.K) and np.array_equal(fit.band, direct.band)
    with pytest.raises(ValueError, match="groups is set by stiffness_matrix_from_inverses"):
        stiffness_matrix_from_inverses(invs, groups=g)
    with pytest.raises(ValueError, match="s_min must be a finite number >= 0"):
        stiffness_matrix_from_inverses(invs, s_min=-1.0)
    # inverses without frames: the missing twist says to measure frames
    flat = [SimpleNamespace(curvature=np.c_[kappa[g == i][:, :2], np.zeros(11)],
                            moment=q[g == i], s=s, model="planar") for i in range(4)]
    with pytest.raises(ValueError, match=r"a3 \(twist\).*without section frames.*frames="):
        stiffness_matrix_from_inverses(flat)
    with pytest.raises(ValueError, match=r"inverses\[0\] must have curvature"):
        stiffness_matrix_from_inverses([SimpleNamespace(curvature=kappa)])


# ----------------------------------------------------------------------------- the lattice


def lattice_gj(lattice, torque: float, margin: int) -> float:
    """GJ = T / (twist rate) of the lattice under a pure tip torque, from the rotation between
    two interior section frames (away from the clamp and tip boundary layers)."""
    from rodlaw.lattice import TipLoad, rotation_vector, solve_static

    eq = solve_static(lattice, TipLoad(moment=(torque, 0.0, 0.0)))
    assert eq.converged
    rot = eq.section_frames().rotations
    cells = lattice.cells
    phi = rotation_vector(rot[cells - margin] @ rot[margin].T)
    return torque * (cells - 2 * margin) * lattice.spacing / phi[0]


def test_lattice_2x3_stiffness_matrix_is_diagonal_with_the_section_law() -> None:
    """A 2x3 lattice (16 cells) under three small 3-D dead loads (twist with a shear along y,
    twist with a shear along z, a moment about both bending axes), measured with frames and
    inverted: K11 (about a1 = y, the 3-node direction) and K22 differ by ~2.9x and match the
    interior section law within 0.1%, K33 the interior tip-torque GJ within 0.1%, and every
    coupling and its band lies within 1% (the 4 clamp and 4 tip cells left out: their
    boundary layers reach ~10%)."""
    lattice_mod = pytest.importorskip("rodlaw.lattice")
    from rodlaw.rod import invert_shape

    cells, margin = 16, 4
    lat = lattice_mod.Lattice.cantilever(cells=cells, section=(2, 3))
    loads = [((0.0, 2e-4, 0.0), (0.003, 0.0, 0.0)),
             ((0.0, 0.0, 2e-4), (-0.002, 0.0, 0.0)),
             ((0.0, 0.0, 0.0), (0.0, 0.003, 0.002))]
    inverses = []
    for force, moment in loads:
        eq = lattice_mod.solve_static(lat, lattice_mod.TipLoad(force=force, moment=moment))
        assert eq.converged
        s, points = eq.centerline()
        frames = np.asarray(eq.section_frames().directors)
        inverses.append(invert_shape(np.asarray(points), force=force, moment=moment,
                                     frames=frames, s=np.asarray(s)))
    fit = stiffness_matrix_from_inverses(inverses, s_min=margin * lat.spacing,
                                         s_max=(cells - margin) * lat.spacing)
    assert fit.band_kind == "jackknife" and fit.n_groups == 3
    assert fit.n_samples == 3 * (cells - 2 * margin + 1)
    ref1 = lattice_mod.stiffness_references(lat, axis="a1")["EI_interior"]
    ref2 = lattice_mod.stiffness_references(lat, axis="a2")["EI_interior"]
    gj = lattice_gj(lat, 0.004, margin)
    k = fit.K
    assert k[0, 0] / k[1, 1] > 2.5  # the 2x3 section: stiffer about a1
    assert k[0, 0] == pytest.approx(ref1, rel=1e-3)
    assert k[1, 1] == pytest.approx(ref2, rel=1e-3)
    assert k[2, 2] == pytest.approx(gj, rel=1e-3)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert np.all(np.abs(fit.coupling_band[i, j]) < 0.01), (i, j, fit.coupling_band[i, j])
        lo, hi = fit.band[i, j]
        assert lo < 0.0 < hi  # no coupling is resolved
    for i in range(3):
        lo, hi = fit.band[i, i]
        assert 0 < hi - lo < 0.01 * k[i, i]
