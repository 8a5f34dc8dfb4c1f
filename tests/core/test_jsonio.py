"""rodlaw.core.jsonio: every document is strict JSON, whatever numbers the results hold."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rodlaw.core import json_ready, json_text

_leaf = st.one_of(st.none(), st.booleans(), st.integers(), st.text(max_size=5),
                  st.floats(allow_nan=True, allow_infinity=True),
                  st.floats(allow_nan=True, allow_infinity=True).map(np.float64),
                  st.integers(-2**31, 2**31 - 1).map(np.int64))
_tree = st.recursive(_leaf, lambda kids: st.one_of(
    st.lists(kids, max_size=4), st.tuples(kids, kids),
    st.dictionaries(st.text(max_size=4), kids, max_size=4)),
    max_leaves=20)


def _strict(text: str) -> object:
    def refuse(name: str) -> float:
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@given(_tree)
def test_any_nesting_gives_strict_json_with_the_finite_numbers_kept(obj: object) -> None:
    back = _strict(json_text(obj))

    def same(a: object, b: object) -> None:
        if isinstance(a, dict):
            assert isinstance(b, dict) and list(b) == [str(k) for k in a]
            for (_, va), vb in zip(a.items(), b.values(), strict=True):
                same(va, vb)
        elif isinstance(a, list | tuple):
            assert isinstance(b, list) and len(a) == len(b)
            for va, vb in zip(a, b, strict=True):
                same(va, vb)
        elif isinstance(a, float | np.floating) and not math.isfinite(a):
            assert b is None
        else:
            assert b == a

    same(obj, back)


def test_arrays_paths_and_complex_numbers() -> None:
    obj = {"a": np.array([[1.0, np.nan], [np.inf, 2.0]]), "p": Path("x") / "y",
           "c": 1 + 2j, "b": np.bool_(True), 3: 0}
    assert json_ready(obj) == {"a": [[1.0, None], [None, 2.0]], "p": str(Path("x") / "y"),
                               "c": [1.0, 2.0], "b": True, "3": 0}


def test_finite_false_keeps_nan_for_formats_that_read_it_back() -> None:
    out = json_ready({"r": np.float64(np.nan), "s": [np.inf]}, finite=False)
    assert math.isnan(out["r"]) and out["s"] == [math.inf]
    with pytest.raises(ValueError, match="not strict JSON"):
        _strict(json.dumps(out))
