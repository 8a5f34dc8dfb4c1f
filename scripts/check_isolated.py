"""Install each rodlaw package alone into a clean venv and run its own tests there.

Each package gets a fresh virtual environment under ``.cache/isolated/<name>``
holding only the package, the rodlaw packages it declares, their declared
dependencies, and the root dev group (pytest, hypothesis). Its tests
(``tests/<name>``) then run there, so an undeclared import fails here even
when the shared ``.venv`` happens to have it. uv's package cache keeps this quick.

Usage: python scripts/check_isolated.py [PACKAGE ...]
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
UV = Path(sys.executable).parent / "uv"


def local_requirements(name: str, seen: set[str] | None = None) -> list[str]:
    """The package and, recursively, the rodlaw packages it depends on."""
    seen = set() if seen is None else seen
    if name in seen:
        return []
    seen.add(name)
    meta = tomllib.loads((ROOT / "packages" / name / "pyproject.toml").read_text())
    out = [name]
    for dep in meta["project"].get("dependencies", []):
        dist = dep.split(";")[0].split("[")[0].strip()
        for sep in "<>=!~ ":
            dist = dist.split(sep)[0]
        if dist.startswith("rodlaw-"):
            out += local_requirements(dist.removeprefix("rodlaw-"), seen)
    return out


def check(name: str) -> int:
    venv = ROOT / ".cache" / "isolated" / name
    py = venv / "bin" / "python"
    subprocess.run([str(UV), "venv", "--quiet", "--clear", "--python", sys.executable,
                    str(venv)], check=True, cwd=ROOT)
    pkgs = [str(ROOT / "packages" / p) for p in local_requirements(name)]
    subprocess.run([str(UV), "pip", "install", "--quiet", "--python", str(py),
                    "--reinstall", *pkgs, "--group", "dev"], check=True, cwd=ROOT)
    tests = ROOT / "tests" / name
    print(f"== {name}: tests/{name} with only rodlaw-{name} and its declared dependencies",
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
    sys.exit(main(sys.argv[1:] or ["lattice", "rod", "estimators", "viz", "study"]))
