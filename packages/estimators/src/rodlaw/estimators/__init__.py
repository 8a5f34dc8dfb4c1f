"""rodlaw.estimators: not implemented yet (an empty shell; see packages/estimators/README.md)."""

__all__: list[str] = []
