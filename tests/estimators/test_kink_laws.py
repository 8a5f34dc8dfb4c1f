"""Kinks in the estimators: a softening law with a maximum inside the sampled range.

Synthetic samples imitate a lattice's interior sections (no rod solve): 4 load cases, 31
stations each on [0, 30], the curvature linear in s from the clamp to zero at the tip, reaching
0.3, 0.6, 0.9 and 1.2 times the peak's curvature k0 = 0.1 (the rising branch up to the peak and
a little past it), the moment the law's. Laws (closed forms of their maximum):

* cubic ``Q = EI (k - k^3 / (3 k0^2))``: peak ``2 EI k0 / 3`` at ``k0``;
* Gaussian ``Q = EI k exp(-k^2 / (2 k0^2))``: peak ``EI k0 exp(-1/2)`` at ``k0``.

The fitted law's limit moment (:func:`rodlaw.rod.limit_moment`) must be within 2% of the truth
and its curvature within 2% (clean and slightly noisy moments); law_check accepts the laws
(the samples show the maximum) and still excludes them against samples that never reach it.
Stiffening laws ``EI (k + b k^3)`` are recovered within 0.5% of the moment range.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rodlaw.estimators import fit_named, law_check
from rodlaw.rod import LawSamples, limit_moment

EI, K0, L = 1.25, 0.1, 30.0
LAWS = {
    "cubic": (lambda k: EI * (k - k**3 / (3 * K0**2)), 2 * EI * K0 / 3),
    "gauss": (lambda k: EI * k * np.exp(-0.5 * (k / K0) ** 2), EI * K0 * np.exp(-0.5)),
}
FAMILIES = ["sinusoidal", "polynomial", "spline", "ridge", "tensor", "typed"]
#: Measured |limit-moment error| (fraction of the true peak), clean / noise 0.2% of EI k0:
#: sinusoidal 7e-9 / 3.8e-3 (cubic), 5e-10 / 6e-6 (gauss); polynomial 7e-16 / 1.5e-4,
#: 2.5e-6 / 2.3e-3; spline 2e-16 / 1.5e-4, 1.3e-7 / 4.4e-4; ridge 2e-15 / 1.0e-3,
#: 2e-15 / 7.2e-4; tensor 7e-16 / 1.5e-4, 1.8e-3 / 2.3e-3; typed (one type, its shape g)
#: 6.7e-4 / 8.2e-4, 4.7e-4 / 2.8e-3 (the estimator's end-station rule, not the shape).
TOL = 0.02


def _samples(law, top: float = 1.2, noise: float = 0.0, seed: int = 0, n_cases: int = 4,
             n: int = 31) -> list[LawSamples]:
    s = np.linspace(0.0, L, n)
    w = np.full(n, L / (n - 1))
    w[[0, -1]] /= 2
    rng = np.random.default_rng(seed)
    out = []
    for c in range(n_cases):
        k = top * K0 * (c + 1) / n_cases * (1 - s / L)
        q = law(k) + noise * EI * K0 * rng.standard_normal(n)
        out.append(LawSamples(s=s.copy(), kappa=k, moment=q, weight=w.copy()))
    return out


def _law(name: str, items: list[LawSamples]):
    opts = {"cell_types": ("A",) * 30} if name == "typed" else {}
    rep = fit_named(name, items, **opts)
    with warnings.catch_warnings():  # a kinked law warns that it is not monotone
        warnings.simplefilter("ignore")
        law = rep.estimator.to_law()
    return rep, law


@pytest.mark.parametrize("noise", [0.0, 0.002], ids=["clean", "noisy"])
@pytest.mark.parametrize("law_name", list(LAWS))
@pytest.mark.parametrize("family", FAMILIES)
def test_the_fitted_law_carries_the_true_limit_moment(family, law_name, noise) -> None:
    truth, peak = LAWS[law_name]
    items = _samples(truth, noise=noise)
    rep, law = _law(family, items)
    lim = limit_moment(law, (-1.2 * K0, 1.2 * K0))
    assert lim is not None, f"{family}: the fitted law has no maximum ({rep.chosen})"
    assert abs(lim.positive / peak - 1) <= TOL
    assert abs(lim.kappa_positive / K0 - 1) <= TOL
    assert abs(lim.negative / peak + 1) <= TOL  # odd fits: the mirror branch as well
    excluded, check = law_check(law, rep, items)
    assert excluded == [] and check["monotone"] is False and check["kink_in_data"] is True


@pytest.mark.parametrize("family", FAMILIES)
def test_a_maximum_the_samples_do_not_reach_is_still_excluded(family) -> None:
    truth, _ = LAWS["cubic"]
    rep, law = _law(family, _samples(truth))
    # the same law judged against samples that stop at 0.8 k0 (before the maximum) ...
    short = _samples(truth, top=0.8)
    excluded, check = law_check(law, rep, short)
    assert check["kink_in_data"] is False and any("kink" in why for why in excluded)
    # ... and against samples that go past it but keep rising (no maximum in the data)
    rising = _samples(lambda k: EI * k, top=1.2)
    excluded, check = law_check(law, rep, rising)
    assert check["kink_in_data"] is False and excluded


STIFF_FAMILIES = ["sinusoidal", "polynomial", "spline", "ridge", "tensor", "typed"]


@pytest.mark.parametrize("b", [0.5, 2.0])
@pytest.mark.parametrize("family", STIFF_FAMILIES)
def test_stiffening_laws_within_half_a_percent(family, b) -> None:
    # Q = EI (k + b k^3 / kmax^2), samples up to kmax = 0.1; the error over the sampled range
    # of each cell (a law along s: its section law at the cell midpoint), relative to the
    # moment range on [0, kmax]
    kmax = 0.1

    def truth(k):
        return EI * (k + b * k**3 / kmax**2)

    items = _samples(truth, top=kmax / K0)
    _, law = _law(family, items)
    span = float(np.ptp(truth(np.linspace(0, kmax, 401))))
    if getattr(law, "homogeneous", True):
        g = np.linspace(0.0, kmax, 401)
        err = float(np.max(np.abs(law.moment(g) - truth(g))))
    else:
        s = np.concatenate([it.s for it in items])
        k = np.concatenate([it.kappa for it in items])
        err = 0.0
        for j in range(len(law.pieces())):
            a, c = law.pieces()[j].start, law.pieces()[j].end
            g = np.linspace(0.0, float(np.max(k[(s >= a) & (s <= c)])), 101)
            mid = np.full(g.size, 0.5 * (a + c))
            err = max(err, float(np.max(np.abs(law.moment(g, mid) - truth(g)))))
    assert err <= 5e-3 * span


@pytest.mark.parametrize("noise", [0.0, 0.002], ids=["clean", "noisy"])
def test_typed_cells_with_a_shared_kink_take_their_weakest_type(noise) -> None:
    # psi(kappa, s) = EI c_type(s) g(kappa), g the cubic shape; two types (0.8, 1.2), samples
    # strictly inside the cells (each measures its own cell) and at both ends. The law's limit
    # is that of the softer type, 2 EI 0.8 k0 / 3 at k0, at a cell of that type
    c = np.random.default_rng(7).choice([0.8, 1.2], 30)
    types = tuple(np.where(c > 1, "G", "A"))
    s = np.r_[0.0, np.arange(30) + 0.5, L]
    cs = c[np.clip(np.floor(s).astype(int), 0, 29)]
    w = np.ones(s.size)
    w[[0, -1]] = 0.5
    rng = np.random.default_rng(1)
    items = []
    for top in (0.3, 0.6, 0.9, 1.15):
        k = top * K0 * (1 - s / L)
        q = EI * cs * (k - k**3 / (3 * K0**2)) + noise * EI * K0 * rng.standard_normal(s.size)
        items.append(LawSamples(s=s.copy(), kappa=k, moment=q, weight=w.copy()))
    rep = fit_named("typed", items, cell_types=types)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        law = rep.estimator.to_law()
    lim = limit_moment(law, (-1.2 * K0, 1.2 * K0))
    assert abs(lim.positive / (2 * EI * 0.8 * K0 / 3) - 1) <= TOL  # measured 2e-16 / 6.6e-4
    assert abs(lim.kappa_positive / K0 - 1) <= TOL
    assert types[int(lim.s_positive)] == "A"
    excluded, check = law_check(law, rep, items)
    assert excluded == [] and check["kink_in_data"] is True
