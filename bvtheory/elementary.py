"""Elementary functions of our own: the same bits on every CPU.

A learned controller is the end of hundreds of hill-climbing steps, each comparing returns of
nearby weight vectors; a difference of one ulp in one exponential grows into a different
controller (docs/learning.md, "What is portable bit for bit"). Vector math libraries (glibc's
libmvec, SVML inside NumPy) and glibc's own libm pick a different implementation per
instruction set (SSE, AVX2, FMA, AVX-512), and those implementations round differently. So every
elementary function that feeds a learned result is ours:

* ``bvtheory/elementary.h``: exp, log, log1p, sin, cos, tan, atan, atan2, tanh and erf in C, each
  a fixed sequence of IEEE-754 operations (range reduction and a polynomial, branch-free), which
  the generated roll-out kernels of :mod:`bvtheory.simd` call; :func:`header` returns its text.
  Compiled without FMA contraction and without fast-math, a lane computes the same bits at any
  vector width and on any instruction set (tested: SSE4.2 and AVX2 builds, scalar and 2-, 4-wide
  loops, bit for bit). Accuracy: benchmarks/elementary.json (``python -m benchmarks.elementary``),
  at most a few ulp (docs/elementary.md).
* :func:`atan2` here: the header's atan2 written with NumPy's element-wise IEEE operations, the
  same operations in the same order, so it gives the header's bits (tested on a million
  arguments and every special value). The start-pose sampler (:mod:`bvtheory.sampling`) uses it
  instead of ``np.arctan2``, which NumPy dispatches to SVML on AVX-512 and to glibc (FMA or not)
  elsewhere.
* :func:`norm` and :func:`fsum_rows`: sums whose result does not depend on the order of the
  additions (``math.fsum``: correctly rounded), for the learner's step lengths and the mean
  return, instead of ``np.linalg.norm`` (a BLAS dot product, whose kernel and summation order
  OpenBLAS picks per CPU) and ``ndarray.sum``.

Examples
--------
>>> import numpy as np
>>> float(atan2(np.array(1.0), np.array(-1.0))) == 3 * np.pi / 4
True
>>> "bv_exp" in header()
True
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import numpy as np

#: The C header.
HEADER_PATH = Path(__file__).with_name("elementary.h")
#: The header's functions: name -> (C name, number of arguments). "sin_fast", "cos_fast" and
#: "tan_fast" are the branch-free forms the kernels' vector loops call, exact for |x| < 2^26
#: (:data:`TRIG_FAST`); "sin", "cos" and "tan" are right for every double.
FUNCTIONS: dict[str, tuple[str, int]] = {
    "exp": ("bv_exp", 1), "log": ("bv_log", 1), "log1p": ("bv_log1p", 1), "sin": ("bv_sin", 1),
    "cos": ("bv_cos", 1), "tan": ("bv_tan", 1), "atan": ("bv_atan", 1), "tanh": ("bv_tanh", 1),
    "erf": ("bv_erf", 1), "atan2": ("bv_atan2", 2),
    "sin_fast": ("bv_sin_fast", 1), "cos_fast": ("bv_cos_fast", 1), "tan_fast": ("bv_tan_fast", 1),
}
#: Below this |x| the fast forms of sin, cos and tan are the full ones (bit for bit).
TRIG_FAST = 2.0**26


@functools.lru_cache(maxsize=1)
def header() -> str:
    """The text of ``bvtheory/elementary.h``."""
    return HEADER_PATH.read_text()


# The constants of the header's atan2 (same hex literals).
_TAN_PI_8 = float.fromhex("0x1.a827999fcef32p-2")
_TAN_3PI_8 = float.fromhex("0x1.3504f333f9de6p+1")
_PI_HI, _PI_LO = float.fromhex("0x1.921fb54442d18p+1"), float.fromhex("0x1.1a62633145c07p-53")
_PI34_HI, _PI34_LO = float.fromhex("0x1.2d97c7f3321d2p+1"), float.fromhex("0x1.a79394c9e8a0ap-54")
_PIO2_HI, _PIO2_LO = float.fromhex("0x1.921fb54442d18p+0"), float.fromhex("0x1.1a62633145c07p-54")
_PIO4_HI, _PIO4_LO = float.fromhex("0x1.921fb54442d18p-1"), float.fromhex("0x1.1a62633145c07p-55")


@functools.cache
def _polynomial(name: str) -> tuple[tuple[tuple[str, ...], ...], str]:
    """The statements of the header's ``bv_poly_<name>`` (Estrin's scheme, generated): each
    ``double v = a * b;`` or ``double v = a + b * c;`` as a tuple of its operands, and the name
    returned. :func:`atan2` runs them with NumPy, so the two can never disagree."""
    text = header()
    body = text[text.index(f"double bv_poly_{name}(double z) {{"):]
    body = body[body.index("{") + 1:body.index("}")]
    steps: list[tuple[str, ...]] = []
    result = ""
    for line in body.strip().splitlines():
        line = line.strip().rstrip(";")
        if line.startswith("return "):
            result = line[len("return "):]
            continue
        target, expr = line[len("double "):].split(" = ")
        if " + " in expr:
            a, rest = expr.split(" + ")
            b, c = rest.split(" * ")
            steps.append((target, a, b, c))
        else:
            b, c = expr.split(" * ")
            steps.append((target, b, c))
    return tuple(steps), result


def _run_polynomial(name: str, z: np.ndarray) -> np.ndarray:
    steps, result = _polynomial(name)
    env: dict[str, Any] = {"z": z}

    def val(term: str) -> Any:
        return env[term] if term in env else float.fromhex(term)

    for st in steps:
        env[st[0]] = val(st[1]) * val(st[2]) if len(st) == 3 else val(st[1]) + val(st[2]) * val(st[3])
    return np.asarray(val(result), dtype=np.float64)


def atan2(y: Any, x: Any) -> np.ndarray:
    """atan2(y, x) element-wise, bit for bit the header's ``bv_atan2`` (see the header for the
    algorithm: three regions of |y|/|x|, a fitted polynomial, pi - base in hi + lo for x < 0).

    Parameters
    ----------
    y, x : array_like
        Broadcast together; converted to float64.

    Returns
    -------
    ndarray of float64
        In [-pi, pi], with C99's special values (atan2(+-0, -0) = +-pi, atan2(inf, inf) = pi/4, NaN
        in, NaN out), within 1.4 ulp of the exact value (benchmarks/elementary.json).
    """
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    y, x = np.broadcast_arrays(y, x)
    with np.errstate(all="ignore"):
        a, b = np.abs(y), np.abs(x)
        big = np.where(a > b, a, b)
        scale = np.where(big > 2.0**1000, 2.0**-60, np.where(big < 2.0**-900, 2.0**200, 1.0))
        a = a * scale
        b = b * scale
        r1 = a <= _TAN_PI_8 * b
        r3 = a > _TAN_3PI_8 * b
        num = np.where(r1, a, np.where(r3, -b, a - b))
        den = np.where(r1, b, np.where(r3, a, a + b))
        t = num / den
        z = t * t
        p = (t * z) * _run_polynomial("atan", z)
        neg = np.signbit(x)
        bh = np.where(r1, 0.0, np.where(r3, _PIO2_HI, _PIO4_HI))
        bl = np.where(r1, 0.0, np.where(r3, _PIO2_LO, _PIO4_LO))
        nh = np.where(r1, _PI_HI, np.where(r3, _PIO2_HI, _PI34_HI))
        nl = np.where(r1, _PI_LO, np.where(r3, _PIO2_LO, _PI34_LO))
        sg = np.where(neg, -1.0, 1.0)
        res = np.where(neg, nh, bh) + (sg * t + (sg * p + np.where(neg, nl, bl)))
        res = np.where(a == 0.0, np.where(neg, _PI_HI, 0.0), res)
        res = np.where((a == np.inf) & (b == np.inf), np.where(neg, _PI34_HI, _PIO4_HI), res)
        res = np.copysign(res, y)
        return np.where(np.isnan(x) | np.isnan(y), x + y, res)


def norm(v: Any) -> float:
    """The Euclidean norm of the vector ``v``: sqrt of the correctly rounded sum of the squares
    (``math.fsum``), the same bits on every machine.

    >>> norm([3.0, 4.0])
    5.0
    """
    a = np.asarray(v, dtype=np.float64).ravel()
    return math.sqrt(math.fsum((a * a).tolist()))


def fsum_rows(a: Any) -> np.ndarray:
    """The correctly rounded sum of every row of the 2-D array ``a`` (``math.fsum``): the same
    bits on every machine and for any order of the entries.

    >>> fsum_rows([[0.1, 0.2, 0.3], [1e16, 1.0, -1e16]]).tolist()    # summed left to right: 0.6000000000000001, 0.0
    [0.6, 1.0]
    """
    m = np.asarray(a, dtype=np.float64)
    if m.ndim != 2:
        raise ValueError(f"`a` must be a 2-D array, got shape {m.shape}")
    return np.array([math.fsum(row) for row in m.tolist()], dtype=np.float64)
