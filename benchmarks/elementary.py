"""The portable elementary functions (bvtheory/elementary.h): their polynomials, their accuracy.

Usage::

    python -m benchmarks.elementary            # accuracy against mpmath -> benchmarks/elementary.json
    python -m benchmarks.elementary --quick    # fewer points (a few seconds)
    python -m benchmarks.elementary --fit      # print the header's fitted polynomials

**The polynomials** (``--fit``): each is the Chebyshev interpolant (``mpmath.chebyfit``, 256-bit
arithmetic) of a smooth auxiliary function on the reduced interval of its elementary function,
converted to the monomial basis and rounded to double: ``(exp(r) - 1 - r) / r^2`` on
``|r| <= ln2/2``; ``(sin r - r) / r^3`` and ``(cos r - 1 + r^2/2) / r^4`` in ``z = r^2`` on
``|r| <= pi/4``; ``(atan t - t) / t^3`` in ``z = t^2`` on ``|t| <= tan(pi/8)``;
``(2 atanh s - 2 s) / s^3`` in ``z = s^2`` on ``|s| <= (sqrt2 - 1)/(sqrt2 + 1)`` (log);
``(tanh x - x) / x^3`` in ``z = x^2`` on ``|x| <= 0.55``; ``erf(x)/x - 1`` in ``z = x^2`` on
``|x| <= 1``; ``erfc(x) exp(x^2)`` on ``[1, 3]`` in ``u = x - 2``; and ``erfc(1/t) exp(1/t^2) / t``
on ``t in [1/8, 3/8]`` in ``u = 8 (t - 1/4)`` (erf for ``3 <= |x| < 6``). The intervals carry a
margin of 1e-4 where a reduction can land a rounding beyond its bound. The output is exactly
the block between the ``BEGIN``/``END FITTED POLYNOMIALS`` lines of the header
(``tests/test_elementary.py`` compares them), so the coefficients are generated, not typed. Each
polynomial is evaluated by Estrin's scheme (:func:`_estrin`).

**The accuracy** (default): every function of the header, evaluated by the compiled header
(:func:`bvtheory.simd.evaluate`) on random arguments drawn uniformly and log-uniformly
over its whole range (table ``RANGES``: every binade from the smallest subnormal up to the
overflow threshold, both signs) and on chosen hard cases (the doubles nearest to multiples of
pi/2 for sin, cos and tan, and the double closest to one, 6381956970095103 * 2^797, where
Payne and Hanek's reduction must carry 61 more bits; the boundaries of every reduction interval
and region), against
mpmath at 200 bits. The error of a result y against the exact value v is |y - v| / ulp(v), ulp(v)
= 2^(floor(log2 |v|) - 52) (2^-1074 for subnormal v), computed in mpmath; the table gives the
maximum over all points and where it was attained. Special values (NaN, infinities, signed zeros,
the overflow and underflow thresholds) are checked against C99 Annex F in the tests, not here.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
#: Reference precision (bits) of mpmath.
REFERENCE_PREC = 200
#: Margin of the fitting intervals beyond their reduction bound (see the module docstring).
MARGIN = "1.0001"


# ------------------------------------------------------------------------ the fits


def _fits() -> dict[str, tuple[str, Callable[[Any], Any], Any, Any, int, bool]]:
    """name -> (what is fitted, function of the fitting variable, a, b, coefficients, centred)."""
    import mpmath as mp

    def at0(f: Callable[[Any], Any], value: Any) -> Callable[[Any], Any]:
        # the quotients cancel catastrophically near 0: there the limit is exact to < 1e-40
        return lambda z: value if abs(z) < mp.mpf("1e-40") else f(z)

    M = mp.mpf(MARGIN)
    rt = mp.sqrt
    return {
        "exp": ("(exp(r) - 1 - r) / r^2", at0(lambda r: (mp.expm1(r) - r) / (r * r), mp.mpf(1) / 2),
                -mp.log(2) / 2 * M, mp.log(2) / 2 * M, 10, False),
        "sin": ("(sin r - r) / r^3, z = r^2", at0(lambda z: (mp.sin(rt(z)) - rt(z)) / (z * rt(z)), mp.mpf(-1) / 6),
                0, (mp.pi / 4) ** 2 * M, 6, False),
        "cos": ("(cos r - 1 + r^2/2) / r^4, z = r^2", at0(lambda z: (mp.cos(rt(z)) - 1 + z / 2) / (z * z),
                                                          mp.mpf(1) / 24), 0, (mp.pi / 4) ** 2 * M, 6, False),
        "atan": ("(atan t - t) / t^3, z = t^2", at0(lambda z: (mp.atan(rt(z)) - rt(z)) / (z * rt(z)), mp.mpf(-1) / 3),
                 0, mp.tan(mp.pi / 8) ** 2 * M, 11, False),
        "log": ("(2 atanh s - 2 s) / s^3, z = s^2", at0(lambda z: (2 * mp.atanh(rt(z)) - 2 * rt(z)) / (z * rt(z)),
                                                        mp.mpf(2) / 3),
                0, ((rt(2) - 1) / (rt(2) + 1)) ** 2 * M, 7, False),
        "tanh": ("(tanh x - x) / x^3, z = x^2", at0(lambda z: (mp.tanh(rt(z)) - rt(z)) / (z * rt(z)), mp.mpf(-1) / 3),
                 0, mp.mpf("0.55") ** 2 * M, 11, False),
        "erf_small": ("erf(x) / x - 1, z = x^2", at0(lambda z: mp.erf(rt(z)) / rt(z) - 1, 2 / rt(mp.pi) - 1),
                      0, M, 12, False),
        "erfc_mid": ("erfc(x) exp(x^2), u = x - 2", lambda x: mp.erfc(x) * mp.exp(x * x), 1, 3, 20, True),
        "erfc_far": ("erfc(1/t) exp(1/t^2) / t, u = 8 (t - 1/4)",
                     lambda t: mp.erfc(1 / t) * mp.exp(1 / (t * t)) / t, mp.mpf("0.125"), mp.mpf("0.375"), 12, True),
    }


def _estrin(name: str, coef: list[float]) -> list[str]:
    """C of sum_i coef[i] z^i by Estrin's scheme (pairs c_2j + z c_2j+1, then pairs of those with
    z^2, z^4, ...): the same operations as Horner's rule, but a dependency chain of about
    2 log2(n) operations instead of 2n, which is what bounds a vectorised loop's speed here."""
    powers = ["z", "z2", "z4", "z8", "z16"]
    lines = [f"BV_INLINE double bv_poly_{name}(double z) {{"]
    terms = [c.hex() for c in coef]
    level = 0
    while len(terms) > 1:
        if level:
            lines.append(f"  double {powers[level]} = {powers[level - 1]} * {powers[level - 1]};")
        nxt = []
        for j in range(0, len(terms), 2):
            if j + 1 < len(terms):
                var = f"{'abcde'[level]}{j // 2}"
                lines.append(f"  double {var} = {terms[j]} + {powers[level]} * {terms[j + 1]};")
                nxt.append(var)
            else:
                nxt.append(terms[j])
        terms = nxt
        level += 1
    lines.append(f"  return {terms[0]};")
    lines.append("}")
    return lines


def fitted_block() -> str:
    """The C of every fitted polynomial, as the header holds it between its BEGIN/END lines."""
    import mpmath as mp

    lines = []
    with mp.workprec(256):
        for name, (what, f, a, b, n, centred) in _fits().items():
            a, b = mp.mpf(a), mp.mpf(b)
            if centred:
                c, h = (a + b) / 2, (b - a) / 2
                coef, err = mp.chebyfit(lambda u, c=c, h=h, f=f: f(c + h * u), [-1, 1], n, error=True)
                where = f"[{float(a):.6g}, {float(b):.6g}] mapped to u in [-1, 1]"
            else:
                coef, err = mp.chebyfit(f, [a, b], n, error=True)
                where = f"[{float(a):.6g}, {float(b):.6g}]"
            lines.append(f"/* {name}: {what} on {where}, degree {n - 1}, fit error {float(err):.1e} */")
            lines += _estrin(name, [float(v) for v in coef][::-1])
    return "\n".join(lines)


# ------------------------------------------------------------------------ the accuracy


def _ulp_error(y: float, exact: Any) -> float:
    import mpmath as mp

    if math.isnan(y) or math.isinf(y):
        return math.inf if not (mp.isinf(exact) and (y > 0) == (exact > 0)) else 0.0
    if exact == 0:
        return 0.0 if y == 0 else math.inf
    e = int(mp.floor(mp.log(abs(exact), 2)))
    ulp = mp.ldexp(1, max(e - 52, -1074))
    return float(abs(mp.mpf(y) - exact) / ulp)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float, n: int, signs: bool = True) -> np.ndarray:
    x = np.exp(rng.uniform(np.log(lo), np.log(hi), n))
    return x * rng.choice([-1.0, 1.0], n) if signs else x


#: The references, name -> mpmath function.
def _references() -> dict[str, Callable[..., Any]]:
    import mpmath as mp

    return {"exp": mp.exp, "log": mp.log, "log1p": mp.log1p, "sin": mp.sin, "cos": mp.cos, "tan": mp.tan,
            "atan": mp.atan, "tanh": mp.tanh, "erf": mp.erf, "atan2": mp.atan2}


def _arguments(n: int, rng: np.random.Generator) -> dict[str, tuple[np.ndarray, ...]]:
    """The test arguments of every function (module docstring): uniform, log-uniform, hard cases."""
    import mpmath as mp

    lu = _log_uniform
    tiny = 5e-324
    pio2 = [float(mp.mpf(int(k)) * mp.pi / 2) for k in
            np.unique(np.concatenate([np.arange(1, 200), rng.integers(1, 2**26, max(n // 10, 20))]))]
    hard_trig = np.array([v for x in pio2 for v in (x, np.nextafter(x, 0.0), np.nextafter(x, np.inf))])
    hard_trig = np.concatenate([hard_trig, -hard_trig, [np.pi / 4, np.nextafter(np.pi / 4, 4.0)]])
    bounds = np.array([0.55, 1.0, 3.0, 6.0, 0.41421356237309503, 2.414213562373095, 0.34657359027997264,
                       1.4142135623730951, 0.7071067811865476])
    near = np.concatenate([bounds, np.nextafter(bounds, 0.0), np.nextafter(bounds, np.inf)])
    near = np.concatenate([near, -near])
    args = {
        "exp": (np.concatenate([rng.uniform(-745.1, 709.78, n), rng.uniform(-1.0, 1.0, n),
                                lu(rng, tiny, 709.0, n), near]),),
        "log": (np.concatenate([np.exp(rng.uniform(-744.0, 709.0, n)), rng.uniform(0.5, 2.0, n),
                                lu(rng, tiny, 2.2e-308, max(n // 10, 10), signs=False), np.abs(near)]),),
        "log1p": (np.concatenate([rng.uniform(-1.0, 1.0, n), lu(rng, tiny, 1e308, n, signs=False),
                                  -lu(rng, tiny, 0.9999, n, signs=False), near[np.abs(near) < 1.0]]),),
        "atan": (np.concatenate([rng.uniform(-3.0, 3.0, n), lu(rng, tiny, 1e308, n), near]),),
        "tanh": (np.concatenate([rng.uniform(-3.0, 3.0, n), lu(rng, tiny, 40.0, n), near]),),
        "erf": (np.concatenate([rng.uniform(-7.0, 7.0, n), lu(rng, tiny, 7.0, n), near]),),
        "atan2": (np.concatenate([rng.uniform(-10.0, 10.0, n), lu(rng, tiny, 1e308, n)]),
                  np.concatenate([rng.uniform(-10.0, 10.0, n), lu(rng, tiny, 1e308, n)])),
    }
    worst = [6381956970095103 * 2.0**797, 2.0**26, np.nextafter(2.0**26, 0.0), 1e22, 1.7976931348623157e308]
    for f in ("sin", "cos", "tan"):
        args[f] = (np.concatenate([rng.uniform(-10.0, 10.0, n), lu(rng, tiny, 2.0**26, n), rng.uniform(-1e8, 1e8, n),
                                   lu(rng, 2.0**26, 1.7e308, n), hard_trig, worst, np.negative(worst)]),)
    return args


#: Where each function is accurate (the ranges the arguments above cover).
RANGES = {
    "exp": "all doubles (results from subnormal to overflow)", "log": "all positive doubles, subnormal included",
    "log1p": "(-1, max double]", "sin": "all doubles", "cos": "all doubles", "tan": "all doubles",
    "atan": "all doubles", "tanh": "all doubles", "erf": "all doubles",
    "atan2": "all pairs of doubles",
}


def accuracy(n: int, seed: int = 0) -> dict:
    """Max ulp error of every function of the header against mpmath (module docstring)."""
    import mpmath as mp

    from bvtheory import simd

    rng = np.random.default_rng(seed)
    refs = _references()
    rows = {}
    with mp.workprec(REFERENCE_PREC):
        for name, args in _arguments(n, rng).items():
            t = time.perf_counter()
            ours = simd.evaluate(name, *args)
            errs = np.array([_ulp_error(float(y), refs[name](*(mp.mpf(float(a[i])) for a in args)))
                             for i, y in enumerate(ours)])
            i = int(np.argmax(errs))
            rows[name] = {"max_ulp": float(errs[i]), "at": [float(a[i]) for a in args], "points": int(errs.size),
                          "mean_ulp": float(errs.mean()), "range": RANGES[name],
                          "seconds": time.perf_counter() - t}
    return rows


def table(rows: dict) -> str:
    lines = ["| function | max error (ulp) | at | mean (ulp) | points | accurate on |", "|---|---|---|---|---|---|"]
    for name, r in rows.items():
        at = ", ".join(f"{v:.17g}" for v in r["at"])
        lines.append(f"| {name} | {r['max_ulp']:.2f} | {at} | {r['mean_ulp']:.3f} | {r['points']} | {r['range']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.elementary", description=__doc__.split("\n")[0])
    p.add_argument("--fit", action="store_true", help="print the header's fitted polynomials and exit")
    p.add_argument("--quick", action="store_true", help="2,000 random points per kind instead of 20,000")
    p.add_argument("--out", default=str(HERE / "elementary.json"), help="results file")
    args = p.parse_args(argv)
    if args.fit:
        print(fitted_block())
        return 0
    n = 2_000 if args.quick else 20_000
    t = time.perf_counter()
    rows = accuracy(n)
    import mpmath as mp

    out = {"command": "python -m benchmarks.elementary" + (" --quick" if args.quick else ""),
           "reference": f"mpmath {mp.__version__} at {REFERENCE_PREC} bits", "random_points_per_kind": n,
           "error": "|y - v| / ulp(v), ulp(v) = 2^(floor(log2|v|) - 52), 2^-1074 for subnormal v",
           "functions": rows, "seconds": time.perf_counter() - t, "loadavg": list(os.getloadavg())}
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(table(rows))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
