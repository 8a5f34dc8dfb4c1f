"""rodlaw.study: the ``rodlaw`` command (scenes and the validation pipeline arrive with issue 6).

Implemented so far: :func:`rodlaw.study.cli.main` with the ``lattice`` command.
"""

from .cli import main

__all__ = ["main"]
