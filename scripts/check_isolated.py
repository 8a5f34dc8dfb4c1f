"""Install each rodlaw package alone into a clean venv and run its own tests there.

Each package gets a fresh virtual environment under ``.cache/isolated/<name>``
holding only the package, the rodlaw packages it declares, their declared
dependencies, and the root dev group (pytest, hypothesis). Its tests
(``tests/<name>``) then run there, so an undeclared import fails here even
when the shared ``.venv`` happens to have it. A package's ``test`` extra (in
its pyproject's optional dependencies) names what only its tests need, e.g.
another rodlaw package whose objects the tests feed it; those are installed
too. uv's package cache keeps this quick.

Usage: python scripts/check_isolated.py [PACKAGE ...]
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
UV = Path(sys.executable).parent / "uv"


def _dist(requirement: str) -> str:
    dist = requirement.split(";")[0].split("[")[0].strip()
    for sep in "<>=!~ ":
        dist = dist.split(sep)[0]
    return dist


def _meta(name: str) -> dict:
    return tomllib.loads((ROOT / "packages" / name / "pyproject.toml").read_text())["project"]


def local_requirements(name: str, seen: set[str] | None = None) -> list[str]:
    """The package and, recursively, the rodlaw packages it depends on."""
    seen = set() if seen is None else seen
    if name in seen:
        return []
    seen.add(name)
    out = [name]
    for dep in _meta(name).get("dependencies", []):
        if _dist(dep).startswith("rodlaw-"):
            out += local_requirements(_dist(dep).removeprefix("rodlaw-"), seen)
    return out


def test_requirements(name: str, seen: set[str]) -> tuple[list[str], list[str]]:
    """(local rodlaw packages, other requirements) of the package's ``test`` extra."""
    local, other = [], []
    for dep in _meta(name).get("optional-dependencies", {}).get("test", []):
        if _dist(dep).startswith("rodlaw-"):
            local += local_requirements(_dist(dep).removeprefix("rodlaw-"), seen)
        else:
            other.append(dep)
    return local, other


def check(name: str) -> int:
    venv = ROOT / ".cache" / "isolated" / name
    py = venv / "bin" / "python"
    subprocess.run([str(UV), "venv", "--quiet", "--clear", "--python", sys.executable,
                    str(venv)], check=True, cwd=ROOT)
    seen: set[str] = set()
    names = local_requirements(name, seen)
    extra_local, extra_other = test_requirements(name, seen)
    pkgs = [str(ROOT / "packages" / p) for p in names + extra_local]
    subprocess.run([str(UV), "pip", "install", "--quiet", "--python", str(py),
                    "--reinstall", *pkgs, *extra_other, "--group", "dev"], check=True, cwd=ROOT)
    tests = ROOT / "tests" / name
    also = f" (+ test extra: {', '.join(extra_local + extra_other)})" if (
        extra_local or extra_other) else ""
    print(f"== {name}: tests/{name} with only rodlaw-{name} and its declared dependencies{also}",
          flush=True)
    return subprocess.run([str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tests)],
                          cwd=ROOT).returncode


def main(names: list[str]) -> int:
    failed = [n for n in names if check(n) != 0]
    if failed:
        print(f"isolated package tests failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or ["lattice", "rod", "estimators", "viz", "study", "bench"]))
