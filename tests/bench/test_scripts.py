"""The bench's scripts that are not sweeps: ``rodlaw.bench.startup`` and ``rodlaw.bench.renders``.

They replace the former ``benchmarks/bench_study.py`` and ``benchmarks/bench_viz.py``; the
measurements themselves take minutes (``make bench``), so only their wiring is tested here.
"""

from __future__ import annotations

import pytest

from rodlaw.bench import renders, startup


def test_a_case_is_the_median_and_its_target() -> None:
    row = startup.case("x", [3.0, 1.0, 2.0], 2.5, code="c")
    assert (row["median_s"], row["min_s"], row["max_s"], row["repeats"]) == (2.0, 1.0, 3.0, 3)
    assert row["meets_target"] is True and row["code"] == "c"
    assert startup.case("x", [3.0, 1.0, 2.0], 1.5)["meets_target"] is False
    assert startup.case("x", [1.0], None)["meets_target"] is None


@pytest.mark.parametrize("module", [startup, renders])
def test_usage_names_the_module(module: object, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        module.main(["--help"])  # type: ignore[attr-defined]
    assert exc.value.code == 0
    assert f"python -m {module.__name__}" in capsys.readouterr().out  # type: ignore[attr-defined]
