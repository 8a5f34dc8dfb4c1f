"""The doctests of every module of packages/*/src run (``>>>`` examples in docstrings).

The same as ``pytest --doctest-modules packages/*/src`` (the root pyproject sets the option
flags), but collected by the suite: only modules whose text holds ``>>>`` are imported, so it
stays fast. Mark an example that cannot run here with ``# doctest: +SKIP``.
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def modules() -> list[str]:
    """Dotted names of the package modules with doctest examples."""
    names = []
    for path in sorted(ROOT.glob("packages/*/src/rodlaw/**/*.py")):
        if ">>>" not in path.read_text(encoding="utf-8"):
            continue
        src = next(p for p in path.parents if p.name == "src")
        parts = path.relative_to(src).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def test_some_modules_have_doctests() -> None:
    assert "rodlaw.lattice" in modules() and "rodlaw.rod.inverse.clamp" in modules()


@pytest.mark.parametrize("name", modules())
def test_doctests_pass(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as exc:  # an optional dependency of that package
        if exc.name and not exc.name.startswith("rodlaw"):
            pytest.skip(f"{name} needs {exc.name}")
        raise
    monkeypatch.chdir(tmp_path)  # examples that write files write here
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(optionflags=FLAGS)
    tests = [t for t in finder.find(module, name) if t.examples]
    assert tests, f"{name} mentions >>> but has no doctest the finder sees"
    for test in tests:
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} doctest example(s) of {name} failed (above)"
