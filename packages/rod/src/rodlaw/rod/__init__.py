"""rodlaw.rod: not implemented yet (an empty shell; see packages/rod/README.md)."""

__all__: list[str] = []
