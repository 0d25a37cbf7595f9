"""Compiled CasADi functions (placeholder: the performance work replaces this with JIT
compilation cached on disk). Every hot-path CasADi Function goes through :func:`compile`."""

from __future__ import annotations

from typing import Any


def compile(f: Any) -> Any:  # noqa: A001 - the verb is the point
    """Return a function equivalent to CasADi Function ``f``, compiled where possible."""
    return f
