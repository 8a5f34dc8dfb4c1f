"""rodlaw.viz: not implemented yet (an empty shell; see packages/viz/README.md)."""

__all__: list[str] = []
