"""The README's ```python blocks run (each in a fresh namespace, in a temporary directory).

A block whose first line is ``# readme-test: skip <reason>`` is not run (for long runs only; the
reason is required).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
SKIP = re.compile(r"#\s*readme-test:\s*skip\b\s*(.*)")


def blocks() -> list[tuple[int, str]]:
    """(line number, code) of every ```python block of the README."""
    text = README.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 2, m.group(1)) for m in FENCE.finditer(text)]


def test_readme_has_python_blocks() -> None:
    assert len(blocks()) >= 3


@pytest.mark.parametrize(("line", "code"), blocks(), ids=[f"line{n}" for n, _ in blocks()])
def test_readme_block_runs(line: int, code: str, tmp_path: Path,
                           monkeypatch: pytest.MonkeyPatch) -> None:
    first = code.lstrip().splitlines()[0] if code.strip() else ""
    skip = SKIP.match(first)
    if skip:
        assert skip.group(1).strip(), f"README line {line}: say why the block is skipped"
        pytest.skip(f"README line {line}: {skip.group(1).strip()}")
    monkeypatch.chdir(tmp_path)  # blocks that write files (eq.save) write here
    exec(compile(code, f"README.md:{line}", "exec"), {"__name__": "__readme__"})
