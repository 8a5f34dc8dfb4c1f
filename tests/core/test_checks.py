"""rodlaw.core.checks.vector3: the one 3-vector check, its message and its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rodlaw.core import vector3


@pytest.mark.parametrize("value", [(1, 2, 3), [1.0, 2.0, 3.0], np.array([1, 2, 3]),
                                   (np.float32(1), 2, np.int64(3))])
def test_accepts_three_finite_numbers(value: object) -> None:
    out = vector3(value, "force")
    assert out.dtype == float and out.shape == (3,)
    np.testing.assert_array_equal(out, [1.0, 2.0, 3.0])


def test_returns_a_copy() -> None:
    src = np.zeros(3)
    vector3(src, "force")[0] = 1.0
    assert src[0] == 0.0


@pytest.mark.parametrize("value", [(1, 2), (1, 2, 3, 4), [[1, 2, 3]], "1,2,3", b"abc",
                                   (True, 0, 0), ("1", "2", "3"), (math.nan, 0, 0),
                                   (0, math.inf, 0), None, {"x": 1}, (1, None, 3)])
def test_refuses_anything_else_naming_the_parameter(value: object) -> None:
    with pytest.raises(ValueError, match=r"^moment must be 3 finite numbers \(x, y, z\)"):
        vector3(value, "moment")


def test_max_norm_without_overflow_and_a_custom_error() -> None:
    class SceneError(ValueError):
        pass

    assert vector3((1e200, 0, 0), "force", max_norm=1e300)[0] == 1e200
    with pytest.raises(SceneError, match=r"force must have magnitude at most 1e\+100 "
                                         r"\(larger loads overflow\), got \|force\| = 1\.41e\+300"):
        vector3((1e300, 1e300, 0), "force", max_norm=1e100, why="larger loads overflow",
                error=SceneError)
