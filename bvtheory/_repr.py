"""Compact ``repr`` for result dataclasses that hold arrays.

A dataclass's default repr prints every array in full (NumPy abbreviates only above 1000
numbers), so ``print(bv.attractor(veh))`` filled a screen with a rest curve's 200 points. Here an
array of more than :data:`MAX_INLINE` numbers is shown by shape and range instead.

>>> import numpy as np
>>> from dataclasses import dataclass
>>> @dataclass
... class R:
...     x: np.ndarray
...     name: str
...     __repr__ = compact_repr
>>> R(np.linspace(0.0, 1.0, 50), "a")
R(x=<array (50,) in [0, 1]>, name='a')
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

#: Arrays with at most this many numbers are printed as NumPy prints them.
MAX_INLINE = 8


def _short(v: Any) -> str:
    if isinstance(v, np.ndarray) and v.size > MAX_INLINE:
        if v.dtype.kind in "fiu":
            finite = v[np.isfinite(v)] if v.dtype.kind == "f" else v
            rng = f" in [{finite.min():.6g}, {finite.max():.6g}]" if finite.size else " (no finite values)"
        else:
            rng = ""
        return f"<array {v.shape}{rng}>"
    if isinstance(v, tuple) and any(isinstance(e, np.ndarray) and e.size > MAX_INLINE for e in v):
        return f"<{len(v)} arrays: {', '.join(str(getattr(e, 'shape', '?')) for e in v)}>"
    return repr(v)


def compact_repr(self: Any) -> str:
    """``Name(field=value, ...)`` over the fields shown by the dataclass repr, big arrays short."""
    parts = [f"{f.name}={_short(getattr(self, f.name))}" for f in dataclasses.fields(self) if f.repr]
    return f"{type(self).__name__}({', '.join(parts)})"
