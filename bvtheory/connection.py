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

from ._io import atomic_write_text
from .expressions import exact_str, parse, to_casadi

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
    @abstractmethod
    def from_dict(cls, data: dict) -> Connection:
        """Rebuild from :meth:`to_dict` output, validating every field."""

    def with_params(self, params: Sequence[float]) -> Connection:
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
        f = sp.lambdify(S_SYM, self.expr, "numpy", cse=True)
        df = sp.lambdify(S_SYM, sp.diff(self.expr, S_SYM), "numpy", cse=True)
        d2f = sp.lambdify(S_SYM, sp.diff(self.expr, S_SYM, 2), "numpy", cse=True)
        return f, df, d2f

    def __call__(self, s: Any) -> np.ndarray:
        """F(s), NumPy-vectorised."""
        s = np.asarray(s, float)
        return np.broadcast_to(self._np[0](s), s.shape).astype(float)

    def derivative(self, s: Any, order: int = 1) -> np.ndarray:
        """F'(s) (``order=1``) or F''(s) (``order=2``), NumPy-vectorised."""
        if order not in (1, 2):
            raise ValueError(f"`order` must be 1 or 2, got {order!r}")
        s = np.asarray(s, float)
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


def _finite_array(name: str, value: Any, *, min_len: int = 1) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a list of numbers, got {value!r:.80}") from None
    if a.ndim != 1 or a.size < min_len:
        raise ValueError(f"`{name}` must be a 1-D list of at least {min_len} number(s), got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"`{name}` must be finite; entry {bad[0]} is {a[bad[0]]}")
    a.setflags(write=False)
    return a


def _finite(name: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"`{name}` must be a number, got {value!r:.80}")
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"`{name}` must be a finite number{' > 0' if positive else ''}, got {value!r}")
    return v


def _check_fields(data: Any, kind: str, required: set[str],
                  optional: frozenset[str] | set[str] = frozenset()) -> None:
    if not isinstance(data, dict):
        raise ValueError(f"connection data must be a JSON object, got {type(data).__name__}")
    if data.get("type") != kind:
        raise ValueError(f"connection field 'type' must be {kind!r}, got {data.get('type')!r}")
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

    def with_params(self, params: Sequence[float]) -> RBF:
        return RBF(params, centres=self._c, width=self._width)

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
    if kind not in CONNECTIONS:
        raise ValueError(f"connection field 'type' is {kind!r}; known types: {sorted(CONNECTIONS)}")
    return CONNECTIONS[kind].from_dict(data)


def load_connection(path: str | Path) -> Connection:
    """Read a connection JSON file written by :meth:`Connection.save` (validated)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"cannot read connection file {str(p)!r}: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"connection file {str(p)!r} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    try:
        return connection_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"connection file {str(p)!r}: {exc}") from None
