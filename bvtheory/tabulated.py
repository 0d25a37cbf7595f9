r"""F(s) given by a table of samples: a measurement on a robot, or another tool's output.

:class:`Tabulated` interpolates samples (s_k, F_k), s_0 < ... < s_{n-1}, either

* ``kind="pchip"`` (default): the piecewise cubic Hermite interpolant with scipy's
  :class:`~scipy.interpolate.PchipInterpolator` slopes (Fritsch-Carlson: the slope at a sample
  is 0 where the data turn, a weighted harmonic mean of the neighbouring secants otherwise), so
  a monotone table gives a monotone F and F is C^1; or
* ``kind="linear"``: the piecewise linear interpolant (C^0; F' jumps at the samples).

On piece k, with t = s - s_k, F(s) = c0 + t (c1 + t (c2 + t c3)) with the coefficients
computed once in floating point; that polynomial is *the* F everywhere: in :attr:`expr` (a sympy
``Piecewise``, so the generated model, CasADi's ``if_else`` chain, the exact gradient and the
lambdified NumPy forms all use it) and in the proofs.

**Proofs of (i) and (iii)** (:meth:`Tabulated.enclose`, the interval backend of
:func:`bvtheory.intervals.prove_sign`): on each piece the extrema of the cubic over a box are at
the box's ends or at the real roots of its derivative quadratic c1 + 2 c2 t + 3 c3 t^2; those of
the quadratic at the ends or its vertex -c2 / (3 c3). Endpoints, roots and vertex are enclosed in
mpmath interval arithmetic at :data:`TABLE_PREC` bits (the roots through a sound interval
square root), and the polynomial is evaluated on those enclosures, so the bound is the exact
range of the piece up to ~2^-100 relative, not a sampled one. A failed claim comes with the
point where the piece attains its worst value, checked by an interval evaluation there.

**No extrapolation**: F is NaN outside [s_0, s_{n-1}] (:attr:`Tabulated.domain`);
:func:`bvtheory.check` fails (i)-(iii) with the readings the table does not cover, and
:func:`bvtheory.simulate` raises naming them.

Files: CSV with a header row ``s,F`` (comma-separated), ``.npy`` of an (n, 2) array,
``.npz`` with arrays ``s`` and ``F``, JSON ``{"type": "table", "s": [...], "F": [...],
"kind": "pchip"}`` (:meth:`Tabulated.save`); :func:`bvtheory.load_connection` reads them all.

Examples
--------
>>> import numpy as np
>>> F = Tabulated([0.0, 1.0, 2.0, 4.0], [3.0, 2.0, 1.0, -1.0])
>>> float(F(1.5)), F.domain
(1.5, (0.0, 4.0))
>>> bool(np.isnan(F(5.0)))
True
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp
from mpmath import iv

from ._validate import real_array, shown
from .connection import S_SYM, Connection, _check_fields, _finite_array, register_connection, register_reader

#: Interpolation kinds.
KINDS = ("pchip", "linear")
#: Precision (bits) of the interval evaluation of the pieces: coefficients and endpoints
#: (doubles) are exact in it, and the roots of the derivative quadratic are enclosed to ~2^-110.
TABLE_PREC = 113
#: Most samples a table may have (the CasADi form is a chain of one if_else per piece, so a
#: roll-out step costs O(n); far above any measured table).
MAX_SAMPLES = 10_000
#: Magic bytes of NumPy's .npy and of a zip archive (.npz).
NPY_MAGIC = b"\x93NUMPY"
ZIP_MAGIC = b"PK\x03\x04"


def _coefficients(s: np.ndarray, F: np.ndarray, kind: str) -> np.ndarray:
    """Piece coefficients (n - 1, 4): (c0, c1, c2, c3) of c0 + c1 t + c2 t^2 + c3 t^3, t = s - s_k."""
    if kind == "linear" or s.size == 2:
        slope = np.diff(F) / np.diff(s)
        return np.column_stack([F[:-1], slope, np.zeros_like(slope), np.zeros_like(slope)])
    from scipy.interpolate import PchipInterpolator

    c = PchipInterpolator(s, F, extrapolate=False).c      # (4, n - 1), highest power first
    return np.ascontiguousarray(c[::-1].T)


@register_connection
class Tabulated(Connection):
    """F(s) interpolated from samples (see the module docstring): JSON ``"type": "table"``.

    Parameters
    ----------
    s : sequence of float, shape (n,), n >= 2
        Readings, strictly increasing (stimulus units).
    F : sequence of float, shape (n,)
        F at those readings (wheel-speed units).
    kind : {"pchip", "linear"}
        Shape-preserving piecewise cubic (scipy's PCHIP) or piecewise linear interpolation.
        (The argument is named as in ``scipy.interpolate.interp1d``; the connection's own
        :attr:`kind` stays the JSON type ``"table"``, the interpolation is :attr:`interpolation`.)

    Examples
    --------
    >>> F = Tabulated([0.0, 2.0, 4.0], [2.0, 1.0, -1.0], kind="linear")
    >>> float(F.derivative(3.0)), F.interpolation
    (-1.0, 'linear')
    """

    kind = "table"
    #: What :meth:`enclose` does (it goes into the proofs' certificates).
    enclosure_method = ("exact extrema of each piece (ends, roots of the derivative quadratic, vertex) in "
                        f"mpmath intervals at {TABLE_PREC} bits")

    def __init__(self, s: Sequence[float] | np.ndarray, F: Sequence[float] | np.ndarray, kind: str = "pchip"):
        x = _finite_array("s", s, min_len=2)
        y = _finite_array("F", F, min_len=2)
        if x.size != y.size:
            raise ValueError(f"`s` has {x.size} entries but `F` has {y.size}; give one F per reading")
        if x.size > MAX_SAMPLES:
            raise ValueError(f"a table may have at most {MAX_SAMPLES} samples, got {x.size}")
        bad = np.flatnonzero(np.diff(x) <= 0)
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"`s` must be strictly increasing; entries {i} and {i + 1} are {shown(x[i])} and "
                             f"{shown(x[i + 1])} (sort the table and merge repeated readings)")
        if not isinstance(kind, str) or kind not in KINDS:
            raise ValueError(f"`kind` must be one of {list(KINDS)}, got {shown(kind)}")
        with np.errstate(all="ignore"):
            steep = np.flatnonzero(~np.isfinite(np.diff(y) / np.diff(x)))
        if steep.size:   # readings so close that the slope between them overflows (scipy would say "dydx")
            i = int(steep[0])
            raise ValueError(f"`s`: entries {i} and {i + 1} ({x[i]:.6g} and {x[i + 1]:.6g}) are so close that the "
                             "slope of F between them is not a finite number; merge them")
        self._s, self._F, self._kind = x, y, kind
        with np.errstate(all="ignore"):
            c = _coefficients(x, y, kind)
        bad = np.flatnonzero(~np.all(np.isfinite(c), axis=1))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"`s`: the piece between entries {i} and {i + 1} ({x[i]:.6g} and {x[i + 1]:.6g}) has "
                             "coefficients that are not finite numbers (readings too close for this F); merge them or "
                             "use kind='linear'")
        c.setflags(write=False)
        self._coef = c

    # ------------------------------------------------------------------ values
    @property
    def params(self) -> np.ndarray:
        return np.empty(0)

    @property
    def s(self) -> np.ndarray:
        """The readings, shape (n,)."""
        return self._s

    @property
    def values(self) -> np.ndarray:
        """F at the readings, shape (n,)."""
        return self._F

    @property
    def interpolation(self) -> str:
        """"pchip" or "linear"."""
        return self._kind

    @property
    def coefficients(self) -> np.ndarray:
        """(n - 1, 4): piece k is c0 + c1 t + c2 t^2 + c3 t^3 with t = s - s_k on [s_k, s_{k+1}]."""
        return self._coef

    @property
    def domain(self) -> tuple[float, float]:
        return float(self._s[0]), float(self._s[-1])

    @functools.cached_property
    def slopes(self) -> np.ndarray:
        """F' at the readings, shape (n,): PCHIP's slopes d_k (scipy's choice, floats: the piece
        coefficients' c1, and scipy's derivative at the last sample), or for ``kind="linear"`` the slope of the
        piece to the right of each sample (the last: to its left). The basin prover encloses the
        exact Hermite interpolant of (s_k, F_k, d_k) (:mod:`bvtheory.proofs._connection_enclosures`)."""
        if self._kind == "linear" or self._s.size == 2:
            m = np.diff(self._F) / np.diff(self._s)
            return np.append(m, m[-1])
        from scipy.interpolate import PchipInterpolator

        last = float(PchipInterpolator(self._s, self._F, extrapolate=False)(self._s[-1], nu=1))
        return np.append(self._coef[:, 1], last)

    def template(self, p: Sequence[sp.Symbol]) -> sp.Expr:
        pieces: list[tuple[sp.Expr, Any]] = [(sp.nan, S_SYM < sp.Float(float(self._s[0])))]
        for k, (c0, c1, c2, c3) in enumerate(self._coef):
            t = S_SYM - sp.Float(float(self._s[k]))
            poly = sp.Float(float(c0)) + t * (sp.Float(float(c1)) + t * (sp.Float(float(c2))
                                                                     + t * sp.Float(float(c3))))
            pieces.append((poly, S_SYM <= sp.Float(float(self._s[k + 1]))))
        pieces.append((sp.nan, sp.true))
        return sp.Piecewise(*pieces, evaluate=False)

    @property
    def structure_key(self) -> tuple:
        return (self.kind, self._kind, self._s.tobytes(), self._F.tobytes())

    @functools.cached_property
    def _np(self) -> tuple[Callable, Callable, Callable]:
        """(F, F', F'') by locating the piece (searchsorted) and Horner's rule on it: the same
        polynomial as :attr:`expr`, NaN outside the table."""
        x, c = self._s, self._coef

        def piece(s: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            s = np.asarray(s, float)
            k = np.clip(np.searchsorted(x, s, side="left") - 1, 0, c.shape[0] - 1)
            inside = (s >= x[0]) & (s <= x[-1])
            return k, s - x[k], inside

        def f(s: Any) -> Any:
            k, t, inside = piece(s)
            v = c[k, 0] + t * (c[k, 1] + t * (c[k, 2] + t * c[k, 3]))
            return np.where(inside, v, np.nan)

        def df(s: Any) -> Any:
            k, t, inside = piece(s)
            return np.where(inside, c[k, 1] + t * (2 * c[k, 2] + t * 3 * c[k, 3]), np.nan)

        def d2f(s: Any) -> Any:
            k, t, inside = piece(s)
            return np.where(inside, 2 * c[k, 2] + 6 * c[k, 3] * t, np.nan)

        return f, df, d2f

    def resample(self, s: Sequence[float] | np.ndarray, kind: str | None = None) -> Tabulated:
        """The table of this F at other readings ``s`` (inside :attr:`domain`)."""
        return Tabulated(s, self(np.asarray(s, float)), self._kind if kind is None else kind)

    @classmethod
    def sample(cls, connection: Connection, s: Sequence[float] | np.ndarray, kind: str = "pchip") -> Tabulated:
        """The table of any connection at readings ``s``.

        >>> import bvtheory as bv
        >>> Tabulated.sample(bv.linear(3.0), [0.0, 1.0, 4.0]).values.tolist()
        [3.0, 2.0, -1.0]
        """
        x = np.asarray(s, float)
        return cls(x, connection(x), kind)

    # ------------------------------------------------------------------ the proofs
    def enclose(self, a: float, b: float, derivative: int) -> tuple[float, float, float | None, float | None]:
        """Sound bounds of F (``derivative=0``) or F' (1) on [a, b] from the exact extrema of each
        piece (see the module docstring), with the points where they are attained.

        >>> F = Tabulated([0.0, 1.0, 2.0], [1.0, 0.0, 1.0], kind="linear")
        >>> F.enclose(0.0, 2.0, 0)
        (0.0, 1.0, 1.0, 0.0)
        """
        lo_s, hi_s = self.domain
        if a < lo_s or b > hi_s:
            raise ValueError(f"F is tabulated on [{lo_s:g}, {hi_s:g}] only; [{a:g}, {b:g}] leaves it")
        x, c = self._s, self._coef
        # every piece that meets [a, b] (both neighbours of a sample a or b sits on)
        k0 = max(int(np.searchsorted(x, a, side="left")) - 1, 0)
        k1 = min(int(np.searchsorted(x, b, side="right")) - 1, c.shape[0] - 1)
        best_lo, best_hi = math.inf, -math.inf
        at_lo: float | None = None
        at_hi: float | None = None
        old = iv.prec
        iv.prec = TABLE_PREC
        try:
            for k in range(k0, k1 + 1):
                xa, xb = max(float(a), float(x[k])), min(float(b), float(x[k + 1]))
                if xa > xb:
                    continue
                for v, where in _piece_extrema(c[k], float(x[k]), xa, xb, derivative):
                    lo_v, hi_v = _outward(v.a, -1), _outward(v.b, +1)
                    if lo_v < best_lo:
                        best_lo, at_lo = lo_v, where
                    if hi_v > best_hi:
                        best_hi, at_hi = hi_v, where
        finally:
            iv.prec = old
        return best_lo, best_hi, at_lo, at_hi

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        return {"type": "table", "s": self._s.tolist(), "F": self._F.tolist(), "kind": self._kind}

    @classmethod
    def from_dict(cls, data: dict) -> Tabulated:
        _check_fields(data, "table", {"s", "F"}, {"kind"})
        kind = data.get("kind", "pchip")
        return cls(data["s"], data["F"], kind)

    def __reduce__(self) -> tuple:   # the samples only (the cached NumPy forms are closures)
        return (type(self), (self._s, self._F, self._kind))

    @classmethod
    def from_csv(cls, path: str | Path, kind: str = "pchip") -> Tabulated:
        """Read a CSV table: a header row ``s,F``, then one ``reading,value`` row per sample."""
        text = Path(path).read_text(encoding="utf-8-sig")     # tolerates a byte-order mark
        rows = [(k, ln.strip()) for k, ln in enumerate(text.splitlines(), 1)
                if ln.strip() and not ln.lstrip().startswith("#")]
        if not rows or [h.strip() for h in rows[0][1].split(",")] != ["s", "F"]:
            first = rows[0][1] if rows else ""
            raise ValueError(f"a CSV table needs the header row 's,F' (comma-separated), got {first[:60]!r}")
        if len(rows) < 3:
            raise ValueError(f"a CSV table needs at least two rows 'reading,value' after the header 's,F', got "
                             f"{len(rows) - 1}")
        values = []
        for k, row in rows[1:]:
            cells = [c.strip() for c in row.split(",")]
            try:
                if len(cells) != 2:
                    raise ValueError
                values.append((float(cells[0]), float(cells[1])))
            except ValueError:
                raise ValueError(f"a CSV table needs two numbers per row after the header 's,F'; line {k} is "
                                 f"{row[:60]!r}") from None
        arr = np.array(values)
        return cls(arr[:, 0], arr[:, 1], kind)

    @classmethod
    def from_array(cls, array: Any, kind: str = "pchip") -> Tabulated:
        """From an (n, 2) array of rows (s, F) (what a ``.npy`` table file holds)."""
        a = np.asarray(array)
        if a.ndim != 2 or a.shape[1] != 2:
            raise ValueError(f"a table array must have shape (n, 2) (columns s, F), got {a.shape}")
        a = real_array("table", a)   # complex, boolean, string entries refused, not cast
        return cls(a[:, 0], a[:, 1], kind)

    def save_csv(self, path: str | Path) -> Path:
        """Write the samples as CSV with the header ``s,F`` (17 significant digits: exact)."""
        from .files import atomic_write_text

        rows = "".join(f"{shown(a)},{shown(b)}\n" for a, b in zip(self._s.tolist(), self._F.tolist()))
        return atomic_write_text(path, "s,F\n" + rows)


def _outward(x: Any, direction: int) -> float:
    """The double next to the mpmath number ``x`` in ``direction`` (-1 down, +1 up); ``x`` itself
    when it is a double (so an exact 0 stays 0: a touching zero is a counterexample)."""
    f = float(x)
    if direction < 0:
        return f if iv.mpf(f).a <= x else math.nextafter(f, -math.inf)
    return f if iv.mpf(f).b >= x else math.nextafter(f, math.inf)


def _piece_extrema(coef: np.ndarray, x0: float, xa: float, xb: float, derivative: int) -> list[tuple[Any, float]]:
    """Interval enclosures of g on [xa, xb] at every candidate extremum, with its location; g is
    the piece's cubic (``derivative=0``) or its derivative quadratic (1), t = s - x0."""
    c0, c1, c2, c3 = (iv.mpf(float(v)) for v in coef)
    x0i = iv.mpf(x0)
    ta, tb = iv.mpf(xa) - x0i, iv.mpf(xb) - x0i

    def cubic(t: Any) -> Any:
        return c0 + t * (c1 + t * (c2 + t * c3))

    def quad(t: Any) -> Any:
        return c1 + t * (2 * c2 + t * (3 * c3))

    g = cubic if derivative == 0 else quad
    out = [(g(ta), xa), (g(tb), xb)]
    # interior critical points: roots of g' (g' = quad for the cubic, linear for the quadratic)
    if derivative == 0:
        if float(coef[3]) != 0.0:
            disc = c2 * c2 - 3 * c1 * c3            # quad(t) = 3 c3 t^2 + 2 c2 t + c1
            if disc.b >= 0:
                root = iv.sqrt(iv.mpf([max(disc.a, 0), disc.b]))
                roots = [(-c2 + root) / (3 * c3), (-c2 - root) / (3 * c3)]
            else:
                roots = []
        elif float(coef[2]) != 0.0:
            roots = [-c1 / (2 * c2)]
        else:
            roots = []
    else:
        roots = [-c2 / (3 * c3)] if float(coef[3]) != 0.0 else []
    for r in roots:
        lo, hi = max(r.a, ta.a), min(r.b, tb.b)
        if lo <= hi:                                  # the critical point may lie in the box
            t = iv.mpf([lo, hi])
            out.append((g(t), x0 + float(t.mid)))
    return out


def _is_npy(head: bytes) -> bool:
    return head.startswith(NPY_MAGIC)


def _read_npy(path: Path) -> Connection:
    try:
        a = np.load(path, allow_pickle=False)
    except ValueError as exc:
        raise ValueError(f"not a plain NumPy array ({exc}); save the table with np.save(path, array)") from None
    return Tabulated.from_array(a)


def _is_csv(head: bytes) -> bool:
    try:
        text = head.decode("utf-8", errors="strict")
    except UnicodeDecodeError:
        text = head[:-4].decode("utf-8", errors="ignore")   # the cut may split a character
    text = text.lstrip("\ufeff")
    first = next((ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")
    return [h.strip() for h in first.split(",")] == ["s", "F"]


def _read_csv(path: Path) -> Connection:
    return Tabulated.from_csv(path)


register_reader(".npy table: an (n, 2) array of rows (s, F)", _is_npy, _read_npy)
register_reader("CSV table with the header row 's,F'", _is_csv, _read_csv)
