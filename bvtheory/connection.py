"""The sensor-motor connection F(s) (paper, section 2 and eq. 4).

A connection maps a sensor reading s >= 0 to a wheel speed. Every connection is a sympy
*template* in the real symbol ``s`` and a tuple of parameter symbols, plus the parameter
values. The template with parameters left symbolic is what the numeric backends compile, so a
learner that changes the weights reuses one compiled function; :attr:`Connection.expr` is the
template with the values substituted.

Kinds (a registry, :data:`CONNECTIONS`, keyed by the JSON ``"type"``):

* :class:`RBF`, ``"rbf"``: F(s) = sum_i w_i exp(-(s - c_i)^2 / (2 width^2)) with centres c_i
  equidistant on [0, s_max] (eq. 4). Default width: the centre spacing, the narrowest width at
  which neighbouring kernels still overlap enough (at half spacing each is exp(-1/8) = 0.88 of
  its peak) for F to be smooth between centres; the paper does not give one.
* :class:`Linear`, ``"linear"``: F(s) = k (s0 - s), the classical hand-tuned connection.
* :class:`ExprConnection`, ``"expr"``: any expression of ``s`` (parsed without ``eval``).
* :class:`Monotone`, ``"monotone"``: F(s) = sum_i c_i (Phi_i(s*) - Phi_i(s)) with c_i > 0 and
  Phi_i Gaussian CDFs: positive below s*, zero at s*, strictly decreasing, for every value of its
  free real parameters (valid by construction; see the class).

Examples
--------
>>> F = linear(s0=3.0, k=2.0)
>>> float(F(1.0)), float(F.derivative(1.0))
(4.0, -2.0)
"""

from __future__ import annotations

import functools
import json
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import sympy as sp

from ._validate import real_array, shown
from .expressions import exact_str, numpy_modules, parse, to_casadi
from .files import atomic_write_text

S_SYM = sp.Symbol("s", real=True)

#: Paper, section 3: S(0) = g0 = 4 is the top of the stimulus range the RBF centres cover.
DEFAULT_S_MAX = 4.0


class Connection(ABC):
    """Base class: a function F(s) given by a sympy template and parameter values.

    Subclasses set :attr:`kind` (the JSON ``"type"``), implement :meth:`template`,
    :meth:`to_dict` and :meth:`from_dict`, and are immutable.
    """

    kind: ClassVar[str] = ""

    # --------------------------------------------------------------- the contract
    @property
    @abstractmethod
    def params(self) -> np.ndarray:
        """Parameter values, shape (n_params,) (read-only)."""

    @abstractmethod
    def template(self, p: Sequence[sp.Symbol]) -> sp.Expr:
        """F as a sympy expression in :data:`S_SYM` and the parameter symbols ``p``."""

    @abstractmethod
    def to_dict(self) -> dict:
        """JSON-safe dict with ``"type"`` that :func:`connection_from_dict` rebuilds exactly."""

    @classmethod
    def from_dict(cls, data: dict) -> Connection:
        """Rebuild from :meth:`to_dict` output, validating every field. On :class:`Connection`
        itself: any kind, by its ``"type"`` (:func:`connection_from_dict`); never None."""
        if cls is Connection:
            return connection_from_dict(data)
        raise NotImplementedError(f"{cls.__name__} must implement from_dict")

    @property
    def domain(self) -> tuple[float, float] | None:
        """The readings (s_min, s_max) on which F is defined, or None for every real s. A
        connection with a domain (a table) is NaN outside it and refuses to extrapolate:
        :func:`bvtheory.check` fails (i)-(iii) naming the readings it does not cover."""
        return None

    def enclose(self, a: float, b: float, derivative: int) -> tuple[float, float, float | None, float | None] | None:
        """The interval backend of :func:`bvtheory.intervals.prove_sign` (for developers).

        None (the default): the prover bounds :attr:`expr` itself (mpmath intervals on the sympy
        tree). A connection whose expression that prover cannot bound (a table, a neural network)
        returns ``(lo, hi, s_min, s_max)`` instead: sound bounds lo <= g(s) <= hi for all s in
        [a, b], g = F (``derivative=0``) or F' (1), with a <= b (a == b: one point), and points of
        [a, b] near which the lower and the upper bound are attained, or None (the prover then
        tries only midpoints as counterexamples). It raises ValueError where g is not a real
        number somewhere on [a, b] (outside :attr:`domain`). That is all a new kind implements for
        the sign proofs of conditions (i) and (iii) to work.
        """
        return None

    def with_params(self, params: Sequence[float] | np.ndarray) -> Connection:
        """The same kind of connection with other parameter values."""
        raise NotImplementedError(f"{type(self).__name__} has no free parameters")

    @property
    def structure_key(self) -> tuple:
        """Hashable key of everything but the parameter values: connections with equal keys
        share compiled numeric functions."""
        return (self.kind, sp.srepr(self.template(self.param_symbols)))

    # --------------------------------------------------------------- derived forms
    @property
    def n_params(self) -> int:
        return int(self.params.size)

    @functools.cached_property
    def param_symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"w_{i}", real=True) for i in range(self.n_params))

    @functools.cached_property
    def expr(self) -> sp.Expr:
        """F(s) as a sympy expression in :data:`S_SYM` with the parameter values substituted."""
        subs = {p: sp.Float(float(v)) for p, v in zip(self.param_symbols, self.params)}
        return self.template(self.param_symbols).xreplace(subs)

    @functools.cached_property
    def _np(self) -> tuple[Callable, Callable, Callable]:
        """(F, F', F'') NumPy callables lambdified from :attr:`expr`, each built on first use."""
        mods = numpy_modules(self.expr)          # scipy's erf for the Monotone family
        cache: dict[int, Callable] = {}

        def order(k: int) -> Callable:
            def f(s: Any) -> Any:
                if k not in cache:
                    cache[k] = sp.lambdify(S_SYM, sp.diff(self.expr, S_SYM, k) if k else self.expr, mods,
                                           cse=True)
                return cache[k](s)
            return f

        return order(0), order(1), order(2)

    def __call__(self, s: Any) -> np.ndarray:
        """F(s), NumPy-vectorised."""
        s = _readings(s)
        return np.broadcast_to(self._np[0](s), s.shape).astype(float)

    def derivative(self, s: Any, order: int = 1) -> np.ndarray:
        """F'(s) (``order=1``) or F''(s) (``order=2``), NumPy-vectorised."""
        if order not in (1, 2):
            raise ValueError(f"`order` must be 1 or 2, got {shown(order)}")
        s = _readings(s)
        return np.broadcast_to(self._np[order](s), s.shape).astype(float)

    def casadi(self, s: Any, p: Any = None) -> Any:
        """F as a CasADi expression of ``s``; with ``p`` (a CasADi vector of n_params) the
        parameters are symbolic, otherwise the values are used."""
        if p is None:
            return to_casadi(self.expr, {S_SYM: s})
        mapping = {S_SYM: s, **{sym: p[i] for i, sym in enumerate(self.param_symbols)}}
        return to_casadi(self.template(self.param_symbols), mapping)

    # --------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON to ``path`` atomically; returns the path."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Connection) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(json.dumps(self.to_dict(), sort_keys=True))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.to_dict()})"


# ------------------------------------------------------------------------ validation helpers


def _readings(s: Any) -> np.ndarray:
    """Readings s as floats (a complex or non-numeric s is refused, never cast)."""
    a = np.asarray(s)
    return a.astype(float, copy=False) if a.dtype.kind in "fiu" else real_array("s", a)


def _finite_array(name: str, value: Any, *, min_len: int = 1) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise ValueError(f"`{name}` must be a list of numbers, got {shown(value):.80}")
    a = np.array(real_array(name, value))
    if a.ndim != 1 or a.size < min_len:
        raise ValueError(f"`{name}` must be a 1-D list of at least {min_len} number(s), got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"`{name}` must be finite; entry {bad[0]} is {a[bad[0]]}")
    a.setflags(write=False)
    return a


def _finite(name: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"`{name}` must be a number, got {shown(value):.80}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"`{name}` must be a finite number{' > 0' if positive else ''}, got {shown(value)}")
    return v


def _check_fields(data: Any, kind: str, required: set[str],
                  optional: frozenset[str] | set[str] = frozenset()) -> None:
    if not isinstance(data, dict):
        raise ValueError(f"connection data must be a JSON object, got {type(data).__name__}")
    if data.get("type") != kind:
        raise ValueError(f"connection field 'type' must be {shown(kind)}, got {shown(data.get('type'))}")
    missing = required - set(data)
    if missing:
        raise ValueError(f"{kind} connection is missing field(s) {sorted(missing)}")
    unknown = set(data) - required - set(optional) - {"type"}
    if unknown:
        raise ValueError(f"{kind} connection has unknown field(s) {sorted(unknown)}")


# ------------------------------------------------------------------------ kinds


class RBF(Connection):
    """Gaussian radial-basis-function network F(s) = sum_i w_i phi_i(s) (paper, eq. 4).

    Parameters
    ----------
    weights : sequence of float, shape (N,)
        The weights w_i.
    s_max : float
        Top of the stimulus range; centres are ``linspace(0, s_max, N)``. The paper puts them on
        [0, S(0)], so use the stimulus's peak (4 for the paper's stimuli).
    width : float, optional
        Kernel width (standard deviation) in stimulus units; default the centre spacing
        ``s_max / (N - 1)`` (``s_max`` for N = 1).
    centres : sequence of float, optional
        Explicit strictly increasing centres, overriding ``s_max``.

    Examples
    --------
    >>> F = RBF([3.0, 2.0, 1.0, 0.0, -1.0], s_max=4.0)
    >>> F.centres.tolist(), F.width
    ([0.0, 1.0, 2.0, 3.0, 4.0], 1.0)
    """

    kind = "rbf"

    def __init__(self, weights: Sequence[float] | np.ndarray, s_max: float = DEFAULT_S_MAX,
                 width: float | None = None, centres: Sequence[float] | np.ndarray | None = None):
        w = _finite_array("weights", weights)
        if centres is None:
            s_max = _finite("s_max", s_max, positive=True)
            c = np.linspace(0.0, s_max, w.size)
        else:
            c = _finite_array("centres", centres)
            if c.size != w.size:
                raise ValueError(f"`centres` has {c.size} entries but `weights` has {w.size}")
            if np.any(np.diff(c) <= 0):
                i = int(np.flatnonzero(np.diff(c) <= 0)[0])
                raise ValueError(f"`centres` must be strictly increasing; entries {i} and {i + 1} are "
                                 f"{c[i]} and {c[i + 1]}")
        c.setflags(write=False)
        if width is None:
            width = float(c[1] - c[0]) if c.size > 1 else float(max(abs(c[0]), 1.0))
        self._w, self._c = w, c
        self._width = _finite("width", width, positive=True)

    @property
    def params(self) -> np.ndarray:
        return self._w

    @property
    def weights(self) -> np.ndarray:
        return self._w

    @property
    def centres(self) -> np.ndarray:
        return self._c

    @property
    def width(self) -> float:
        return self._width

    @property
    def s_max(self) -> float:
        return float(self._c[-1])

    @property
    def equidistant(self) -> bool:
        """True when the centres are equally spaced (to 1e-12 relative)."""
        d = np.diff(self._c)
        return bool(d.size == 0 or np.allclose(d, d[0], rtol=1e-12, atol=0))

    def template(self, p: Sequence[sp.Symbol]) -> sp.Expr:
        inv = sp.Float(1.0 / (2.0 * self._width**2))
        return sp.Add(*(p[i] * sp.exp(-inv * (S_SYM - sp.Float(float(c))) ** 2)
                        for i, c in enumerate(self._c)))

    @property
    def structure_key(self) -> tuple:
        return (self.kind, tuple(self._c.tolist()), self._width)

    def with_params(self, params: Sequence[float] | np.ndarray) -> RBF:
        return RBF(params, centres=self._c, width=self._width)

    @functools.cached_property
    def _np(self) -> tuple[Callable, Callable, Callable]:
        """(F, F', F'') of eq. 4 in closed form on :meth:`basis` (the lambdified sympy form gives
        the same numbers, tested, but its symbolic derivatives cost ~0.5 s per network):
        phi_i' = -u_i phi_i / w and phi_i'' = (u_i^2 - 1) phi_i / w^2 with u_i = (s - c_i)/w."""
        w, c, width = self._w, self._c, self._width

        def f(s: Any) -> Any:
            return self.basis(s) @ w

        def df(s: Any) -> Any:
            u = (np.asarray(s, float)[..., None] - c) / width
            return (self.basis(s) * (-u / width)) @ w

        def d2f(s: Any) -> Any:
            u = (np.asarray(s, float)[..., None] - c) / width
            return (self.basis(s) * ((u**2 - 1) / width**2)) @ w

        return f, df, d2f

    def basis(self, s: Any) -> np.ndarray:
        """The kernel values phi_i(s): shape (..., N)."""
        s = np.asarray(s, float)[..., None]
        return np.exp(-((s - self._c) ** 2) / (2.0 * self._width**2))

    def to_dict(self) -> dict:
        return {"type": "rbf", "weights": self._w.tolist(), "centres": self._c.tolist(),
                "width": self._width}

    @classmethod
    def from_dict(cls, data: dict) -> RBF:
        _check_fields(data, "rbf", {"weights", "centres", "width"})
        return cls(data["weights"], centres=data["centres"], width=data["width"])


class Linear(Connection):
    """F(s) = k (s0 - s): zero at ``s0``, slope ``-k`` (decreasing for k > 0).

    Examples
    --------
    >>> F = linear(s0=4.0)
    >>> float(F(4.0))
    0.0
    """

    kind = "linear"

    def __init__(self, s0: float, k: float = 1.0):
        self.s0 = _finite("s0", s0)
        self.k = _finite("k", k)

    @property
    def params(self) -> np.ndarray:
        return np.empty(0)

    def template(self, p: Sequence[sp.Symbol]) -> sp.Expr:
        return sp.Float(self.k) * (sp.Float(self.s0) - S_SYM)

    def to_dict(self) -> dict:
        return {"type": "linear", "s0": self.s0, "k": self.k}

    @classmethod
    def from_dict(cls, data: dict) -> Linear:
        _check_fields(data, "linear", {"s0"}, {"k"})
        return cls(_finite("s0", data["s0"]), _finite("k", data.get("k", 1.0)))


class ExprConnection(Connection):
    """F(s) given by an expression in ``s`` (text is parsed without ``eval``).

    Examples
    --------
    >>> F = Connection.from_expr("2*tanh(3 - s)")
    >>> round(float(F(3.0)), 12) + 0.0   # + 0.0 turns -0.0 into 0.0
    0.0
    """

    kind = "expr"

    def __init__(self, expr: str | sp.Expr):
        self._expr = parse(expr, ("s",), argname="expr")
        self._text = expr if isinstance(expr, str) else exact_str(self._expr)

    @property
    def params(self) -> np.ndarray:
        return np.empty(0)

    def template(self, p: Sequence[sp.Symbol]) -> sp.Expr:
        return self._expr

    def to_dict(self) -> dict:
        return {"type": "expr", "expr": self._text}

    @classmethod
    def from_dict(cls, data: dict) -> ExprConnection:
        _check_fields(data, "expr", {"expr"})
        if not isinstance(data["expr"], str):
            raise ValueError("connection field 'expr' must be a string")
        return cls(data["expr"])


def _from_expr(expr: str | sp.Expr) -> Connection:
    return ExprConnection(expr)


Connection.from_expr = staticmethod(_from_expr)  # type: ignore[attr-defined]


def linear(s0: float, k: float = 1.0) -> Linear:
    """F(s) = k (s0 - s). See :class:`Linear`."""
    return Linear(s0, k)


#: Connection kinds by JSON ``"type"``. Other modules (for example ``learn``) add theirs with
#: :func:`register_connection`.
CONNECTIONS: dict[str, type[Connection]] = {"rbf": RBF, "linear": Linear, "expr": ExprConnection}


def register_connection(cls: type[Connection]) -> type[Connection]:
    """Class decorator: make ``cls`` loadable by :func:`load_connection` under ``cls.kind``."""
    if not cls.kind:
        raise ValueError(f"{cls.__name__}.kind must be a non-empty string")
    CONNECTIONS[cls.kind] = cls
    return cls


def connection_from_dict(data: Any) -> Connection:
    """Rebuild a connection from its dict; unknown ``"type"`` is an error, not a guess."""
    if not isinstance(data, dict):
        raise ValueError(f"connection data must be a JSON object, got {type(data).__name__}")
    kind = data.get("type")
    if not isinstance(kind, str) or kind not in CONNECTIONS:
        hint = ""
        if "connection" in data:
            hint = " (this looks like a trial or vehicle file: its connection is the field 'connection'; " \
                   "bv.load_connection reads such files)"
        raise ValueError(f"connection field 'type' is {shown(kind)}; known types: {sorted(CONNECTIONS)}{hint}")
    out = CONNECTIONS[kind].from_dict(data)
    if not isinstance(out, Connection):  # a registered kind whose from_dict forgot to return
        raise ValueError(f"{CONNECTIONS[kind].__name__}.from_dict returned {type(out).__name__}, not a Connection")
    return out


#: Readers of connection files that are not JSON, tried in order by :func:`load_connection`:
#: (what the format is, in words; ``sniff(head bytes) -> bool``; ``read(path) -> Connection``).
#: :mod:`bvtheory.tabulated` and :mod:`bvtheory.mlp` add theirs (NPY, NPZ, CSV) with
#: :func:`register_reader`.
FILE_READERS: list[tuple[str, Callable[[bytes], bool], Callable[[Path], Connection]]] = []
#: Bytes of a file's start that the readers' ``sniff`` sees.
SNIFF_BYTES = 512


def register_reader(what: str, sniff: Callable[[bytes], bool], read: Callable[[Path], Connection]) -> None:
    """Make :func:`load_connection` read files for which ``sniff(first bytes)`` is true with ``read``."""
    FILE_READERS.append((what, sniff, read))


def is_trial(data: Any) -> bool:
    """True for the dict of a ``bvlearn`` trial file (``results/<stimulus>/reward-<r>/trial-<k>.json``):
    it holds the learned ``"connection"``, the ``"stimulus"`` name and the ``"vehicle"`` geometry."""
    return isinstance(data, dict) and "type" not in data and isinstance(data.get("connection"), dict) \
        and isinstance(data.get("stimulus"), str) and isinstance(data.get("vehicle"), dict)


def load_connection(path: str | Path) -> Connection:
    """Read a connection file of any supported format, recognised by its content (not its name).

    * JSON ``{"type": ...}``: any kind of :data:`CONNECTIONS` (rbf, linear, monotone, expr,
      table, mlp), as :meth:`Connection.save` writes it;
    * a ``bvlearn`` trial file (JSON with ``"connection"``, ``"stimulus"``, ``"vehicle"``): its
      learned connection (the command line also takes the trial's stimulus and geometry);
    * a table (:class:`bvtheory.Tabulated`): CSV with the header row ``s,F``, ``.npy`` of an
      (n, 2) array, ``.npz`` with arrays ``s`` and ``F``;
    * a PyTorch ``state_dict`` saved as ``.npz`` (:meth:`bvtheory.MLP.from_state_dict`).

    Raises
    ------
    ValueError
        Naming the file and what was expected, for an unreadable file, a file of none of these
        formats, or invalid content.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read connection file {shown(str(p))}: {exc.strerror}") from None
    if raw.startswith(b"\xef\xbb\xbf"):    # a UTF-8 byte-order mark (spreadsheet exports write one)
        raw = raw[3:]
    head = raw[:SNIFF_BYTES]
    if head.lstrip()[:1] in (b"{", b"["):
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            where = f": {exc.msg} at line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else ""
            raise ValueError(f"connection file {shown(str(p))} is not valid JSON{where}") from None
        try:
            return connection_from_dict(data["connection"] if is_trial(data) else data)
        except ValueError as exc:
            raise ValueError(f"connection file {shown(str(p))}: {exc}") from None
    for _what, sniff, read in FILE_READERS:
        if sniff(head):
            try:
                return read(p)
            except ValueError as exc:
                raise ValueError(f"connection file {shown(str(p))}: {exc}") from None
    kinds = ", ".join(["JSON with a 'type' (" + "/".join(sorted(CONNECTIONS)) + ")", "a bvlearn trial file",
                       *(w for w, _, _ in FILE_READERS)])
    raise ValueError(f"connection file {shown(str(p))} is in none of the known formats; expected {kinds}")


# ------------------------------------------------------------------------ valid by construction

#: Positivity maps c = pos(u) of the Monotone family: name -> sympy function of a real u.
#: softplus is written (u + |u|)/2 + log(1 + exp(-|u|)) so that it neither overflows for large u
#: nor loses the tail for very negative u; it grows linearly, so a gradient step on u moves c by
#: about the same amount wherever c is large (exp multiplies c instead).
POSITIVE_MAPS: dict[str, Callable[[sp.Expr], sp.Expr]] = {
    "softplus": lambda u: (u + sp.Abs(u)) / 2 + sp.log(1 + sp.exp(-sp.Abs(u))),
    "exp": sp.exp,
}
#: Default range of a learned zero s* as fractions of ``s_max``: s* = lo + (hi - lo) sigmoid(v).
#: The lower end is bv.check's S0_FRACTION (condition (ii): the zero crossing must lie where the
#: stimulus is at least 3/4 of its peak), so every member of the family passes (ii) as well; the
#: upper end is the peak itself, which sigmoid(v) approaches but never reaches.
DEFAULT_S_STAR_RANGE = (0.75, 1.0)


def _sigmoid(v: sp.Expr) -> sp.Expr:
    return 1 / (1 + sp.exp(-v))


@register_connection
class Monotone(Connection):
    r"""F(s) valid by construction: positive below s*, zero at s*, strictly decreasing.

    .. math::

        F(s) = \sum_{i=1}^N c_i\, b_i(s), \qquad c_i = \mathrm{pos}(u_i) > 0, \qquad
        b_i(s) = \int_s^{s^*} \phi_i(t)\, dt
               = \tfrac12\Big[\mathrm{erf}\tfrac{s^* - c_i'}{\sqrt2\, w}
                 - \mathrm{erf}\tfrac{s - c_i'}{\sqrt2\, w}\Big],

    with phi_i the normalised Gaussian density of centre c'_i and width w (so b_i is a difference
    of Gaussian CDFs, 0 <= b_i < 1 on [0, s*]). Then b_i(s*) = 0, b_i > 0 for s < s*, and
    b_i' = -phi_i < 0, hence for EVERY real u (and v):

    * F(s*) = 0 (paper, condition (ii) at s*);
    * F(s) > 0 for s < s* (condition (i) where the vehicle has not arrived);
    * F'(s) = -sum_i c_i phi_i(s) < 0 for all s (condition (iii)).

    The free parameters are real and unconstrained, so any learner's step (gradient, CMA-ES,
    random search) stays in the family; learning decides only the shape. (In floating point a
    c_i can underflow to 0 for u_i below about -745; F' < 0 then still holds while any c_i > 0.
    F(s*) is 0 to rounding, about 1e-15 x sum c_i: sympy folds the erf constants.)

    The zero s* is either fixed (``s_star``, default ``s_max`` = S(source), the paper's
    F(S(0)) = 0) or learned (``s_star_range=(lo, hi)``): s* = lo + (hi - lo) sigmoid(v) with v
    one more parameter, appended after the u's. The two-sensor model has no rest point when
    s* = S(source) (both sensors cannot read the peak at once), which is why the learned form
    exists; see :data:`DEFAULT_S_STAR_RANGE` and the README for the comparison.

    Parameters
    ----------
    u : sequence of float, shape (N,)
        Free parameters of the coefficients c_i = pos(u_i).
    s_max : float
        Top of the stimulus range; centres ``linspace(0, s_max, N)``.
    width : float, optional
        Kernel width w; default the centre spacing (as :class:`RBF`).
    centres : sequence of float, optional
        Explicit strictly increasing centres, overriding ``s_max``.
    positive : {"softplus", "exp"}
        The map pos (see :data:`POSITIVE_MAPS`).
    s_star : float, optional
        Fixed zero; default ``s_max`` (the last centre). Not with ``s_star_range``.
    s_star_range : (float, float), optional
        lo < hi: learn s* in (lo, hi).
    v : float
        The free parameter of a learned s* (0 gives the midpoint of the range).

    Examples
    --------
    >>> F = Monotone([0.0, 1.0, -1.0, 0.5, 0.0], s_max=4.0)
    >>> abs(float(F(4.0))) < 1e-14, bool(F(0.0) > F(2.0) > 0), bool((F.derivative([0, 2, 4, 6]) < 0).all())
    (True, True, True)
    >>> G = Monotone([0.0] * 5, s_max=4.0, s_star_range=(3.0, 4.0), v=0.0)
    >>> G.s_star, G.n_params, abs(float(G(3.5))) < 1e-15
    (3.5, 6, True)
    """

    kind = "monotone"

    def __init__(self, u: Sequence[float] | np.ndarray, s_max: float = DEFAULT_S_MAX,
                 width: float | None = None, centres: Sequence[float] | np.ndarray | None = None, *,
                 positive: str = "softplus", s_star: float | None = None,
                 s_star_range: Sequence[float] | None = None, v: float = 0.0):
        base = RBF(u, s_max=s_max, width=width, centres=centres)  # same centre/width rules and checks
        self._u, self._c, self._width = base.weights, base.centres, base.width
        # the top of the range: s_max as given (one kernel sits at 0), else the last centre
        self._s_max = _finite("s_max", s_max, positive=True) if centres is None else float(self._c[-1])
        if not isinstance(positive, str) or positive not in POSITIVE_MAPS:
            raise ValueError(f"`positive` must be one of {sorted(POSITIVE_MAPS)}, got {shown(positive)}")
        self._positive = positive
        if s_star_range is not None:
            if s_star is not None:
                raise ValueError("give `s_star` (a fixed zero) or `s_star_range` (a learned one), not both")
            rng = _finite_array("s_star_range", s_star_range, min_len=2)
            if rng.size != 2 or not rng[0] < rng[1]:
                raise ValueError(f"`s_star_range` must be two numbers lo < hi, got {rng.tolist()}")
            self._range: tuple[float, float] | None = (float(rng[0]), float(rng[1]))
            self._v = _finite("v", v)
            self._fixed = None
        else:
            if v != 0.0:
                raise ValueError("`v` is the parameter of a learned s*; it needs `s_star_range`")
            self._range, self._v = None, 0.0
            self._fixed = self.s_max if s_star is None else _finite("s_star", s_star)
        p = np.concatenate([self._u, [self._v]]) if self._range else self._u.copy()
        p.setflags(write=False)
        self._p = p

    # ------------------------------------------------------------------ values
    @property
    def params(self) -> np.ndarray:
        """(u_1..u_N) for a fixed s*, (u_1..u_N, v) for a learned one."""
        return self._p

    @property
    def u(self) -> np.ndarray:
        return self._u

    @property
    def v(self) -> float | None:
        return self._v if self._range else None

    @property
    def centres(self) -> np.ndarray:
        return self._c

    @property
    def width(self) -> float:
        return self._width

    @property
    def s_max(self) -> float:
        return self._s_max

    @property
    def positive(self) -> str:
        return self._positive

    @property
    def s_star_range(self) -> tuple[float, float] | None:
        return self._range

    @property
    def learned_s_star(self) -> bool:
        return self._range is not None

    @property
    def s_star(self) -> float:
        """The zero of F: fixed, or lo + (hi - lo) sigmoid(v)."""
        if self._range is None:
            assert self._fixed is not None
            return self._fixed
        lo, hi = self._range
        return lo + (hi - lo) * float(0.5 * (1.0 + math.tanh(self._v / 2.0)))

    @property
    def coefficients(self) -> np.ndarray:
        """c_i = pos(u_i) > 0, shape (N,)."""
        if self._positive == "exp":
            return np.exp(self._u)
        return np.logaddexp(0.0, self._u)

    # ------------------------------------------------------------------ the template
    def template(self, p: Sequence[sp.Symbol]) -> sp.Expr:
        pos = POSITIVE_MAPS[self._positive]
        k = sp.Float(1.0 / (math.sqrt(2.0) * self._width))
        if self._range is None:
            s_star: sp.Expr = sp.Float(self.s_star)
        else:
            lo, hi = self._range
            s_star = sp.Float(lo) + sp.Float(hi - lo) * _sigmoid(p[len(self._c)])
        half = sp.Rational(1, 2)
        return sp.Add(*(pos(p[i]) * half * (sp.erf(k * (s_star - sp.Float(float(c))))
                                            - sp.erf(k * (S_SYM - sp.Float(float(c)))))
                        for i, c in enumerate(self._c)))

    @property
    def structure_key(self) -> tuple:
        return (self.kind, tuple(self._c.tolist()), self._width, self._positive, self._range, self._fixed)

    def with_params(self, params: Sequence[float] | np.ndarray) -> Monotone:
        p = _finite_array("params", params)
        n = self._c.size
        if p.size != self.n_params:
            raise ValueError(f"`params` must have {self.n_params} entries, got {p.size}")
        kw: dict[str, Any] = {"s_star_range": self._range, "v": float(p[n])} if self._range else \
            {"s_star": self._fixed}
        if self._c.size == 1:  # keep s_max (a single centre does not determine it)
            return Monotone(p[:n], s_max=self._s_max, width=self._width, positive=self._positive, **kw)
        return Monotone(p[:n], centres=self._c, width=self._width, positive=self._positive, **kw)

    def basis(self, s: Any) -> np.ndarray:
        """The basis functions b_i(s), shape (..., N) (> 0 below s*, 0 at s*)."""
        from scipy.special import erf

        s = np.asarray(s, float)[..., None]
        k = 1.0 / (math.sqrt(2.0) * self._width)
        return 0.5 * (erf(k * (self.s_star - self._c)) - erf(k * (s - self._c)))

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        d: dict[str, Any] = {"type": "monotone", "u": self._u.tolist(), "centres": self._c.tolist(),
                             "width": self._width, "positive": self._positive}
        if self._range is None:
            d["s_star"] = self._fixed
        else:
            d["s_star_range"] = list(self._range)
            d["v"] = self._v
        return d

    @classmethod
    def from_dict(cls, data: dict) -> Monotone:
        _check_fields(data, "monotone", {"u", "centres", "width", "positive"}, {"s_star", "s_star_range", "v"})
        if not isinstance(data["positive"], str):
            raise ValueError("connection field 'positive' must be a string")
        if "s_star_range" in data:
            if "s_star" in data:
                raise ValueError("monotone connection has both 's_star' and 's_star_range'")
            if "v" not in data:
                raise ValueError("monotone connection with 's_star_range' is missing field 'v'")
            return cls(data["u"], centres=data["centres"], width=_finite("width", data["width"]),
                       positive=data["positive"], s_star_range=data["s_star_range"], v=_finite("v", data["v"]))
        if "v" in data:
            raise ValueError("monotone connection field 'v' needs 's_star_range'")
        if "s_star" not in data:
            raise ValueError("monotone connection is missing field 's_star' (or 's_star_range' and 'v')")
        return cls(data["u"], centres=data["centres"], width=_finite("width", data["width"]),
                   positive=data["positive"], s_star=_finite("s_star", data["s_star"]))


#: Headings scanned by :func:`two_sensor_rest_limit` for non-radial stimuli.
REST_LIMIT_ANGLES = 360


def two_sensor_rest_limit(stimulus: Any, delta: float) -> float:
    """The highest zero s* at which the two-sensor vehicle still has a rest pose near the source.

    A rest pose needs both sensors, delta apart, to read s*. For a radial stimulus that is
    possible iff s* <= S(delta/2 from the source) (the chord of length delta centred on the
    source); for others the midpoint is kept at the source and the best of
    :data:`REST_LIMIT_ANGLES` chord directions is taken (exact for stimuli symmetric about
    their source, a lower bound otherwise).

    Examples
    --------
    >>> import bvtheory as bv
    >>> round(two_sensor_rest_limit(bv.inverse_square(), 0.2), 6)  # 4 / (1 + 0.25 * 0.1**2)
    3.990025
    """
    delta = _finite("delta", delta, positive=True)
    x0, y0 = stimulus.source
    a = np.linspace(0.0, np.pi, 1 if stimulus.is_radial else REST_LIMIT_ANGLES, endpoint=False)
    dx, dy = delta / 2 * np.cos(a), delta / 2 * np.sin(a)
    lo = np.minimum(stimulus.value(x0 + dx, y0 + dy), stimulus.value(x0 - dx, y0 - dy))
    return float(np.max(lo))


def monotone(n: int = 10, s_max: float = DEFAULT_S_MAX, *, learn_s_star: bool = True,
             u: Sequence[float] | np.ndarray | None = None, **kwargs: Any) -> Monotone:
    """A :class:`Monotone` connection with ``n`` kernels on [0, s_max] (u = 0 unless given);
    ``learn_s_star`` learns s* in :data:`DEFAULT_S_STAR_RANGE` x s_max, else s* = s_max.

    Examples
    --------
    >>> F = monotone(5)
    >>> F.n_params, F.s_star
    (6, 3.5)
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"`n` must be an integer >= 1, got {shown(n)}")
    u = np.zeros(int(n)) if u is None else u
    if learn_s_star and "s_star_range" not in kwargs and "s_star" not in kwargs:
        s_max = _finite("s_max", s_max, positive=True)
        kwargs["s_star_range"] = (DEFAULT_S_STAR_RANGE[0] * s_max, DEFAULT_S_STAR_RANGE[1] * s_max)
    return Monotone(u, s_max=s_max, **kwargs)


def monotone_for(stimulus: Any, delta: float, n: int = 10, *, s0_fraction: float = DEFAULT_S_STAR_RANGE[0],
                 **kwargs: Any) -> Monotone:
    """The Monotone family for a vehicle: centres on [0, S(source)], s* learned in
    (s0_fraction S(source), :func:`two_sensor_rest_limit`), so the two-sensor vehicle always has a
    rest set (an s* above the limit leaves it without one: it reaches the source, circles it and,
    once heading straight out, leaves along a ray on which both sensors read the same).

    Examples
    --------
    >>> import bvtheory as bv
    >>> F = monotone_for(bv.inverse_square(), 0.2, 8)
    >>> [round(x, 6) for x in F.s_star_range]
    [3.0, 3.990025]
    """
    peak = float(stimulus.peak)
    hi = two_sensor_rest_limit(stimulus, delta)
    lo = _finite("s0_fraction", s0_fraction, positive=True) * peak
    if not lo < hi:
        raise ValueError(f"`s0_fraction` x S(source) = {lo:g} must be below the two-sensor rest limit {hi:g}")
    return monotone(n, peak, s_star_range=(lo, hi), **kwargs)
