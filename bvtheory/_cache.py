"""The bounded in-memory caches of built steps and roll-out kernels, with one key scheme.

A step or kernel depends on a vehicle only through its *structure*: the stimulus and the
connection's :attr:`~bvtheory.Connection.structure_key` (kind, centres, template), never the
parameter values, which are numeric inputs. So every key starts with :func:`structure_of` (or a
:class:`~bvtheory.Model`, which is hashable) followed by what was built ("fast", "em",
"running", the method, dt, ...). Each cache holds at most ``maxsize`` entries and drops the
least recently used one beyond that, so a long session that tries many structures does not
grow without bound (a dropped kernel is rebuilt, or loaded from the disk cache of
:mod:`bvtheory.compiled`, on its next use).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")


def structure_of(vehicle: Any) -> tuple:
    """The part of a vehicle a compiled function depends on: (stimulus, connection structure)."""
    return (vehicle.stimulus, vehicle.connection.structure_key)


class BoundedCache:
    """A thread-safe least-recently-used map ``key -> built object`` of at most ``maxsize``."""

    def __init__(self, maxsize: int):
        self.maxsize = maxsize
        self._data: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.RLock()

    def get(self, key: Hashable, build: Callable[[], T]) -> T:
        """The cached value of ``key``, built with ``build()`` on a miss."""
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                return self._data[key]  # type: ignore[no-any-return]
            value = build()
            self._data[key] = value
            while len(self._data) > self.maxsize:
                self._data.popitem(last=False)
            return value

    def keys(self) -> list[Hashable]:
        with self._lock:
            return list(self._data)

    def clear(self) -> None:
        with self._lock:
            self._data.clear()

    def __len__(self) -> int:
        return len(self._data)
