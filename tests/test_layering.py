"""The import arrows between the rodlaw packages, and no private name crossing a module.

Each package may import only the rodlaw packages below it (README "Layout"): core imports none;
lattice and rod import core only (and never each other); estimators adds rod; viz adds lattice
and rod; study adds estimators and viz; bench may import all. No module imports a private
(underscore) name from another module, nor a private module of another package: what crosses a
module boundary is public API.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "lattice": {"core"},
    "rod": {"core"},
    "estimators": {"core", "rod"},
    "viz": {"core", "lattice", "rod"},
    "study": {"core", "lattice", "rod", "estimators", "viz"},
    "bench": {"core", "lattice", "rod", "estimators", "viz", "study"},
}


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / "packages" / package / "src" / "rodlaw" / package).rglob("*.py"))


def _absolute(module: Path, node: ast.ImportFrom) -> str:
    """The absolute dotted name a (possibly relative) ``from ... import`` refers to."""
    if node.level == 0:
        return node.module or ""
    rel = module.relative_to(module.parents[len(module.parents) - 1])
    parts = list(rel.with_suffix("").parts)
    parts = parts[len(parts) - 1 - parts[::-1].index("rodlaw"):]  # rodlaw.<package>...
    package = parts if module.name == "__init__.py" else parts[:-1]
    if module.name == "__init__.py":
        package = parts[:-1]
    base = package[: len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: Path) -> list[tuple[int, str, str | None]]:
    """(line, imported module, imported name or None) of every import in ``module``."""
    tree = ast.parse(module.read_text(encoding="utf-8"), filename=str(module))
    out: list[tuple[int, str, str | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, node)
            out += [(node.lineno, base, a.name) for a in node.names]
    return out


def _package_of(dotted: str) -> str | None:
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "rodlaw" else None


def _private(part: str) -> bool:
    return part.startswith("_") and not (part.startswith("__") and part.endswith("__"))


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_each_package_imports_only_the_packages_below_it(package: str) -> None:
    bad = []
    for module in _modules(package):
        for line, target, _ in _imports(module):
            other = _package_of(target)
            if other is not None and other != package and other not in ALLOWED[package]:
                bad.append(f"{module.relative_to(ROOT)}:{line} imports {target}")
    assert not bad, f"rodlaw-{package} may import only {sorted(ALLOWED[package])}:\n" + \
        "\n".join(bad)


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_no_private_name_crosses_a_module(package: str) -> None:
    bad = []
    for module in _modules(package):
        for line, target, name in _imports(module):
            other = _package_of(target)
            if other is None:
                continue
            parts = target.split(".")
            if other != package and any(_private(p) for p in parts[2:]):
                bad.append(f"{module.relative_to(ROOT)}:{line} imports the private module "
                           f"{target}")
            if name is not None and _private(name):
                bad.append(f"{module.relative_to(ROOT)}:{line} imports the private name "
                           f"{name} from {target}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)
