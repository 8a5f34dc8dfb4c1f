"""Moved: the bench is :mod:`rodlaw.bench` (the rodlaw-bench distribution).

This name stays importable for old code: its attributes (``run_bench``, ``BENCHES``, the
family modules ``rodlaw.study.bench.rod`` ...) are looked up in :mod:`rodlaw.bench` when first
used. rodlaw-study does not depend on rodlaw-bench: without it, using one raises
ModuleNotFoundError saying what to install.
"""

from __future__ import annotations

import importlib
from typing import Any

_MISSING = "rodlaw.study.bench moved to rodlaw.bench: pip install rodlaw-bench"


def _bench() -> Any:
    try:
        return importlib.import_module("rodlaw.bench")
    except ModuleNotFoundError as exc:
        if exc.name not in ("rodlaw.bench", "rodlaw"):
            raise
        raise ModuleNotFoundError(_MISSING, name="rodlaw.bench") from None


def __getattr__(name: str) -> Any:
    if name.startswith("__"):
        raise AttributeError(name)
    bench = _bench()
    if hasattr(bench, name):
        return getattr(bench, name)
    try:
        return importlib.import_module(f"rodlaw.bench.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"rodlaw.bench.{name}":
            raise
        raise AttributeError(f"module 'rodlaw.bench' has no attribute {name!r}") from None


def __dir__() -> list[str]:
    return sorted(getattr(_bench(), "__all__", ()))
