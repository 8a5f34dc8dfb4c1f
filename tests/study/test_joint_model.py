"""The joint model of a library's per-type law (rodlaw.study.joint_model): designs, factors,
leave-one-sequence-out scores and the choice among the models."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.study.joint_model import (
    JOINT_MODELS,
    apply_terms,
    choose_model,
    context_key,
    design,
    leave_one_out_scores,
)

SEQS = [list("AACGA"), list("CCGGA"), list("GAAAC")]
TYPES = ["A", "C", "G"]


def test_designs_of_the_three_models() -> None:
    maps, cols = design(SEQS, TYPES, "types")
    assert cols == TYPES
    np.testing.assert_array_equal(maps[0], [[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1],
                                            [1, 0, 0]])
    maps, cols = design(SEQS, TYPES, "clamp")
    assert cols == [*TYPES, "clamp"]
    assert all(T[0, 3] == 1 and T[1:, 3].sum() == 0 for T in maps)
    maps, cols = design(SEQS, TYPES, "context")
    assert cols == [*TYPES, "clamp", "A-C", "A-G", "C-G"]
    # AACGA: interfaces A-C (cells 1, 2), C-G (2, 3), A-G (3, 4), half on each side
    T = maps[0]
    np.testing.assert_array_equal(T[:, 4], [0, 0.5, 0.5, 0, 0])
    np.testing.assert_array_equal(T[:, 6], [0, 0, 0.5, 0.5, 0])
    np.testing.assert_array_equal(T[:, 5], [0, 0, 0, 0.5, 0.5])
    assert context_key("G", "A") == "A-G"
    with pytest.raises(ValueError, match="model must be one of"):
        design(SEQS, TYPES, "neighbours")
    with pytest.raises(ValueError, match="'G' have no parameter"):
        design(SEQS, ["A", "C"], "types")


def test_apply_terms_is_the_design_in_log_ei() -> None:
    rng = np.random.default_rng(2)
    maps, cols = design(SEQS, TYPES, "context")
    theta = rng.normal(0.0, 0.1, len(cols)) + np.r_[np.log([0.9, 1.1, 1.3]), np.zeros(4)]
    ei = dict(zip(TYPES, np.exp(theta[:3]), strict=True))
    terms = {"clamp": {"factor": float(np.exp(theta[3]))},
             "context": {c: {"factor": float(np.exp(v))} for c, v in zip(cols[4:], theta[4:],
                                                                         strict=True)}}
    for seq, T in zip(SEQS, maps, strict=True):
        np.testing.assert_allclose(apply_terms(seq, [ei[c] for c in seq], terms),
                                   np.exp(T @ theta), rtol=1e-13)
    assert np.array_equal(apply_terms(SEQS[0], [1.0] * 5, None), np.ones(5))


def test_leave_one_out_is_exact_for_a_linear_model() -> None:
    """For residuals linear in the parameters the one-step refit is the exact refit."""
    rng = np.random.default_rng(5)
    n, p = 7, 3
    Js = [rng.normal(size=(6, p)) for _ in range(n)]
    ys = [rng.normal(size=6) for _ in range(n)]
    A, y = np.vstack(Js), np.concatenate(ys)
    theta = np.linalg.lstsq(A, y, rcond=None)[0]
    R = [J @ theta - yj for J, yj in zip(Js, ys, strict=True)]
    G = np.array([J.T @ J for J in Js])
    b = np.array([-J.T @ r for J, r in zip(Js, R, strict=True)])
    scores = leave_one_out_scores(G, b, R, Js)
    for j in range(n):
        rest = [k for k in range(n) if k != j]
        t = np.linalg.lstsq(np.vstack([Js[k] for k in rest]),
                            np.concatenate([ys[k] for k in rest]), rcond=None)[0]
        r = Js[j] @ t - ys[j]
        assert scores[j] == pytest.approx(float(r @ r) / r.size, rel=1e-10)


def test_choose_model_takes_the_fewest_parameters_within_one_paired_se() -> None:
    base = np.array([1.0, 2.0, 1.5, 1.2])
    sizes = {"types": 4, "clamp": 5, "context": 11}
    # clamp a clear improvement on every sequence, context within noise of it
    scores = {"types": base, "clamp": base * 0.5,
              "context": base * 0.5 + np.array([-0.01, 0.01, -0.01, 0.005])}
    chosen, table = choose_model(scores, sizes)
    assert chosen == "clamp" and table["clamp"]["within_one_se"]
    assert not table["types"]["within_one_se"]
    assert table["types"]["rms"] == pytest.approx(np.sqrt(base.mean()))
    # context better on every sequence: its paired SE is small, it is chosen
    scores["context"] = base * 0.4
    assert choose_model(scores, sizes)[0] == "context"
    with pytest.raises(ValueError, match="no joint model could be scored"):
        choose_model({"types": np.array([np.nan])}, sizes)
    assert JOINT_MODELS == ("types", "clamp", "context")
