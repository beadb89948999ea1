"""Errors raised while a simulation runs (bad input raises ``ValueError`` instead)."""


class DivergenceError(RuntimeError):
    """A solve failed or a field became non-finite; the message says where and what to change."""
