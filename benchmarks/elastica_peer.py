"""Compatibility wrapper: the PyElastica peer now lives in :mod:`rodlaw.study.bench.elastica`.

Everything is re-exported, so ``sys.path.insert(0, "benchmarks"); import elastica_peer`` (as
``scripts/install-peers.sh`` does for the numba warm-up) and loading this file by path keep
working. Usage::

    .venv/bin/python benchmarks/elastica_peer.py [--n 50 100 200] [--cap 60] [--json FILE]
"""

from __future__ import annotations

from rodlaw.study.bench.elastica import (
    DEFAULT_RADIUS_FRACTION,
    available,
    compare_with_rodlaw,
    elastica_cantilever,
    jsonable,
    main,
    reference_tip,
    rod_parameters,
    sweep,
)

__all__ = [
    "DEFAULT_RADIUS_FRACTION",
    "available",
    "compare_with_rodlaw",
    "elastica_cantilever",
    "jsonable",
    "main",
    "reference_tip",
    "rod_parameters",
    "sweep",
]

if __name__ == "__main__":
    raise SystemExit(main())
