"""The ``rodlaw`` console script.

It imports the command line inside a guard: a Ctrl-C while numpy and the rest load is an
exit 130 with one line on stderr (and the JSON object under ``--json``), never a traceback.
Once :func:`rodlaw.study.cli.main` runs, it handles interrupts itself.
"""

from __future__ import annotations

import sys

__all__ = ["run"]

_MESSAGE = "interrupted (Ctrl-C) while starting; nothing was done"


def run() -> None:
    """Start ``rodlaw``: exits with the command's exit code."""
    try:
        from .cli import main
    except KeyboardInterrupt:
        if "--json" in sys.argv[1:] and sys.stdout is not None:
            sys.stdout.write('{"error": "' + _MESSAGE + '", "parameter": null, '
                             '"interrupted": true}\n')
            sys.stdout.flush()
        if sys.stderr is not None:
            sys.stderr.write(f"error: {_MESSAGE}\n")
        raise SystemExit(130) from None
    raise SystemExit(main())
