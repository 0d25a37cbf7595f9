r"""Controllers of both readings: a policy (S_L, S_R) -> (v_L, v_R).

A *policy* sets the two wheel speeds from the two sensor readings. The vehicle's model
(:mod:`bvtheory.model`) turns them into (v, omega) = ((v_L + v_R)/2, (v_R - v_L)/d), the same
eq. 2 that drives vehicle 3a. Vehicle 3a's connection F(s) is the special case
v_L = F(S_L), v_R = F(S_R): :class:`Wiring` of F, same-side; the same F crossed,
v_L = F(S_R), v_R = F(S_L), is the crossed wiring. Braitenberg's four linear vehicles are
wirings of a linear F (:func:`wiring`):

====== =============== ===================== ============================
name   wiring          F                     behaviour near a source
====== =============== ===================== ============================
``2a`` same-side       k (s - c), excitatory turns away ("fear")
``2b`` crossed         k (s - c), excitatory turns towards ("aggression")
``3a`` same-side       k (c - s), inhibitory turns towards, stops ("love")
``3b`` crossed         k (c - s), inhibitory turns away (rest: saddles)
====== =============== ===================== ============================

Each wheel stops where its sensor reads c, so every one of the four rests where both sensors
read c; where they rest and circle on the inverse-square stimulus, and which of those poses
attract, is derived by hand in ``docs/controllers.md`` (and tested against
:func:`bvtheory.attractor`).

Like a :class:`~bvtheory.Connection`, every policy is a sympy *template*, here a pair
(v_L, v_R) in the reading symbols :data:`S_L` and :data:`S_R` and a tuple of parameter symbols,
plus the parameter values; :attr:`Policy.structure_key` names everything but the values, so
vehicles that differ only in the values share compiled roll-outs. Kinds (a registry,
:data:`POLICIES`, keyed by the JSON ``"type"``):

* :class:`Wiring`, ``"wiring"``: a connection F wired same-side or crossed;
* :class:`ExprPolicy`, ``"policy-expr"``: two expressions in ``s_l`` and ``s_r``;
* :class:`bvtheory.NetworkPolicy`, ``"network"``: a feed-forward network of both readings
  (from ONNX, from an MLP JSON with two inputs and two outputs, from a Stable-Baselines3 model
  file), see :mod:`bvtheory.network`.

:func:`load_controller` (also ``bv.load_connection``) reads any controller file, connection or
policy, recognised by its content.

Examples
--------
>>> P = wiring("3b", k=1.0, c=3.0)
>>> P([[2.0, 2.5]]).tolist()           # v_L = 3 - S_R, v_R = 3 - S_L
[[0.5, 1.0]]
>>> P.jacobian([2.0, 2.5]).tolist()    # d(v_L, v_R) / d(S_L, S_R)
[[0.0, -1.0], [-1.0, 0.0]]
"""

from __future__ import annotations

import functools
import json
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import sympy as sp

from ._validate import real_array, shown
from .connection import (
    CONNECTIONS,
    FILE_READERS,
    S_SYM,
    SNIFF_BYTES,
    Connection,
    Linear,
    _check_fields,
    _finite,
    connection_from_dict,
    is_trial,
)
from .expressions import exact_str, numpy_modules, parse, to_casadi
from .files import atomic_write_text

#: The reading symbols of every policy template: the left and the right sensor's reading.
S_L = sp.Symbol("s_l", real=True)
S_R = sp.Symbol("s_r", real=True)
READINGS = (S_L, S_R)


def _readings(value: Any, name: str = "readings") -> np.ndarray:
    """Readings of shape (..., 2) (S_L, S_R) as floats; anything else is refused with its shape."""
    a = np.asarray(value)
    a = a.astype(float, copy=False) if a.dtype.kind in "fiu" else real_array(name, a)
    if a.ndim == 0 or a.shape[-1] != 2:
        raise ValueError(f"`{name}` must have shape (..., 2): the readings (S_L, S_R), got shape {a.shape}")
    return a


@dataclass(frozen=True)
class PolicyEnclosure:
    """Sound interval bounds of a policy over boxes of readings (:meth:`Policy.enclose`).

    Attributes
    ----------
    lo, hi : ndarray, shape (B, 2)
        lo <= (v_L, v_R) <= hi for every reading in the box.
    jac_lo, jac_hi : ndarray, shape (B, 2, 2)
        Bounds of d v_i / d s_j (i: the wheel L, R; j: the reading S_L, S_R) over the box. A
        policy with kinks (ReLU, Clip) is bounded by every one-sided derivative there.
    """

    lo: np.ndarray
    hi: np.ndarray
    jac_lo: np.ndarray
    jac_hi: np.ndarray


class Policy(ABC):
    """Base class: wheel speeds (v_L, v_R) of the readings (S_L, S_R), a sympy template and values.

    Subclasses set :attr:`kind` (the JSON ``"type"``), implement :attr:`params`,
    :meth:`template`, :meth:`to_dict` and :meth:`from_dict`, and are immutable. That is all the
    model, the roll-outs (every backend), :func:`bvtheory.simulate`, :func:`bvtheory.basins`,
    :func:`bvtheory.attractor`, :func:`bvtheory.check` and the learner's return need. A kind whose
    template holds opaque function nodes (a network) also implements :meth:`enclose`, and may
    override the numeric forms (:meth:`__call__`, :meth:`jacobian`, :meth:`casadi`) with faster ones.
    """

    kind: ClassVar[str] = ""

    # --------------------------------------------------------------- the contract
    @property
    @abstractmethod
    def params(self) -> np.ndarray:
        """Parameter values, shape (n_params,) (read-only)."""

    @abstractmethod
    def template(self, p: Sequence[sp.Symbol]) -> tuple[sp.Expr, sp.Expr]:
        """(v_L, v_R) as sympy expressions in :data:`S_L`, :data:`S_R` and the parameter symbols ``p``."""

    @abstractmethod
    def to_dict(self) -> dict:
        """JSON-safe dict with ``"type"`` that :func:`policy_from_dict` rebuilds exactly."""

    @classmethod
    def from_dict(cls, data: dict) -> Policy:
        """Rebuild from :meth:`to_dict` output; on :class:`Policy` itself any kind by its ``"type"``."""
        if cls is Policy:
            return policy_from_dict(data)
        raise NotImplementedError(f"{cls.__name__} must implement from_dict")

    @property
    def domain(self) -> tuple[float, float] | None:
        """The readings (s_min, s_max), on both sensors, where the policy is defined; None for all."""
        return None

    def enclose(self, box: Any) -> PolicyEnclosure | None:
        """Sound enclosures of (v_L, v_R) and their Jacobian over boxes of readings (for developers).

        ``box`` is (2, 2), ``[[S_L lo, S_L hi], [S_R lo, S_R hi]]``, or (B, 2, 2) for B boxes.
        None (the default): the template is a plain sympy expression that an interval evaluator
        bounds itself. A kind whose template holds opaque nodes (a network) returns a
        :class:`PolicyEnclosure`, rounding covered.
        """
        return None

    def with_params(self, params: Sequence[float] | np.ndarray) -> Policy:
        """The same kind of policy with other parameter values."""
        raise NotImplementedError(f"{type(self).__name__} has no free parameters")

    @property
    def structure_key(self) -> tuple:
        """Hashable key of everything but the parameter values (shared compiled functions)."""
        vl, vr = self.template(self.param_symbols)
        return (self.kind, sp.srepr(vl), sp.srepr(vr))

    # --------------------------------------------------------------- derived forms
    @property
    def n_params(self) -> int:
        return int(self.params.size)

    @functools.cached_property
    def param_symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(f"w_{i}", real=True) for i in range(self.n_params))

    @functools.cached_property
    def expr(self) -> tuple[sp.Expr, sp.Expr]:
        """(v_L, v_R) with the parameter values substituted."""
        subs = {p: sp.Float(float(v)) for p, v in zip(self.param_symbols, self.params)}
        vl, vr = self.template(self.param_symbols)
        return vl.xreplace(subs), vr.xreplace(subs)

    @functools.cached_property
    def _np(self) -> tuple[Callable, Callable]:
        vl, vr = self.expr
        jac = [sp.diff(v, s) for v in (vl, vr) for s in READINGS]
        mods = numpy_modules(vl, vr)
        return (sp.lambdify(READINGS, [vl, vr], mods, cse=True), sp.lambdify(READINGS, jac, mods, cse=True))

    def __call__(self, readings: Any) -> np.ndarray:
        """(v_L, v_R) at readings of shape (..., 2) (S_L, S_R); returns (..., 2).

        What a Gymnasium agent does with an observation: ``env.step(P(obs))``."""
        r = _readings(readings)
        out = self._np[0](r[..., 0], r[..., 1])
        return np.stack([np.broadcast_to(np.asarray(c, float), r.shape[:-1]) for c in out], axis=-1)

    def jacobian(self, readings: Any) -> np.ndarray:
        """d (v_L, v_R) / d (S_L, S_R) at readings (..., 2); returns (..., 2, 2), row = wheel."""
        r = _readings(readings)
        out = self._np[1](r[..., 0], r[..., 1])
        flat = np.stack([np.broadcast_to(np.asarray(c, float), r.shape[:-1]) for c in out], axis=-1)
        return flat.reshape(*r.shape[:-1], 2, 2)

    def casadi(self, s_l: Any, s_r: Any, p: Any = None) -> tuple[Any, Any]:
        """(v_L, v_R) as CasADi expressions of the readings; with ``p`` (n_params CasADi entries)
        the parameters are symbolic, otherwise the values are used."""
        if p is None:
            vl, vr = self.expr
            mapping: dict = {S_L: s_l, S_R: s_r}
        else:
            vl, vr = self.template(self.param_symbols)
            mapping = {S_L: s_l, S_R: s_r, **{sym: p[i] for i, sym in enumerate(self.param_symbols)}}
        return to_casadi(vl, mapping), to_casadi(vr, mapping)

    # --------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON to ``path`` atomically; returns the path."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Policy) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(json.dumps(self.to_dict(), sort_keys=True))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.to_dict()})"


# ------------------------------------------------------------------------ kinds


class Wiring(Policy):
    """A connection F wired to the wheels: same-side v_L = F(S_L), v_R = F(S_R) (vehicle 3a's
    wiring, and exactly the model of ``Vehicle(S, F)``), or crossed v_L = F(S_R), v_R = F(S_L).

    Parameters
    ----------
    connection : Connection
        F; its parameters are the policy's.
    crossed : bool
        False: each sensor drives the wheel on its own side; True: the opposite wheel.

    Examples
    --------
    >>> import bvtheory as bv
    >>> P = Wiring(bv.linear(s0=3.0), crossed=True)
    >>> P([1.0, 2.0]).tolist()
    [1.0, 2.0]
    """

    kind = "wiring"

    def __init__(self, connection: Connection, crossed: bool = False):
        if not isinstance(connection, Connection):
            raise TypeError(f"`connection` must be a Connection (e.g. bv.linear(s0=3.0)), got "
                            f"{type(connection).__name__}")
        if not isinstance(crossed, bool):
            raise ValueError(f"`crossed` must be True or False, got {shown(crossed)}")
        self._F, self._crossed = connection, crossed

    @property
    def connection(self) -> Connection:
        return self._F

    @property
    def crossed(self) -> bool:
        return self._crossed

    @property
    def params(self) -> np.ndarray:
        return self._F.params

    @functools.cached_property
    def param_symbols(self) -> tuple[sp.Symbol, ...]:
        return self._F.param_symbols

    def template(self, p: Sequence[sp.Symbol]) -> tuple[sp.Expr, sp.Expr]:
        F = self._F.template(p)
        on_l, on_r = F.xreplace({S_SYM: S_L}), F.xreplace({S_SYM: S_R})
        return (on_r, on_l) if self._crossed else (on_l, on_r)

    @property
    def structure_key(self) -> tuple:
        return (self.kind, self._crossed, self._F.structure_key)

    @property
    def domain(self) -> tuple[float, float] | None:
        return self._F.domain

    def with_params(self, params: Sequence[float] | np.ndarray) -> Wiring:
        return Wiring(self._F.with_params(params), self._crossed)

    def __call__(self, readings: Any) -> np.ndarray:
        r = _readings(readings)
        out = self._F(r)
        return out[..., ::-1] if self._crossed else out

    def jacobian(self, readings: Any) -> np.ndarray:
        r = _readings(readings)
        d = self._F.derivative(r)
        J = np.zeros((*r.shape[:-1], 2, 2))
        if self._crossed:
            J[..., 0, 1], J[..., 1, 0] = d[..., 1], d[..., 0]
        else:
            J[..., 0, 0], J[..., 1, 1] = d[..., 0], d[..., 1]
        return J

    def casadi(self, s_l: Any, s_r: Any, p: Any = None) -> tuple[Any, Any]:
        vl, vr = self._F.casadi(s_l, p), self._F.casadi(s_r, p)
        return (vr, vl) if self._crossed else (vl, vr)

    def enclose(self, box: Any) -> PolicyEnclosure | None:
        """From F's own enclosures (:meth:`Connection.enclose`) where F has them (a table, a
        network), else None (F's expression is bounded by the interval evaluator)."""
        b = _boxes(box)
        lo, hi = np.empty((b.shape[0], 2)), np.empty((b.shape[0], 2))
        jl, jh = np.zeros((b.shape[0], 2, 2)), np.zeros((b.shape[0], 2, 2))
        for k in range(b.shape[0]):
            for j in range(2):        # reading j (S_L, S_R) drives wheel i
                i = 1 - j if self._crossed else j
                f = self._F.enclose(float(b[k, j, 0]), float(b[k, j, 1]), 0)
                g = self._F.enclose(float(b[k, j, 0]), float(b[k, j, 1]), 1)
                if f is None or g is None:
                    return None
                lo[k, i], hi[k, i] = f[0], f[1]
                jl[k, i, j], jh[k, i, j] = g[0], g[1]
        return PolicyEnclosure(lo, hi, jl, jh)

    def to_dict(self) -> dict:
        return {"type": "wiring", "connection": self._F.to_dict(), "crossed": self._crossed}

    @classmethod
    def from_dict(cls, data: dict) -> Wiring:
        _check_fields(data, "wiring", {"connection", "crossed"})
        if not isinstance(data["crossed"], bool):
            raise ValueError(f"wiring field 'crossed' must be true or false, got {shown(data['crossed'])}")
        return cls(connection_from_dict(data["connection"]), data["crossed"])


def _boxes(box: Any) -> np.ndarray:
    """Boxes of readings as (B, 2, 2) floats, lo <= hi (a single (2, 2) box becomes B = 1)."""
    b = np.array(real_array("box", box), dtype=float)
    if b.shape == (2, 2):
        b = b[None]
    if b.ndim != 3 or b.shape[1:] != (2, 2):
        raise ValueError(f"`box` must have shape (2, 2) [[S_L lo, S_L hi], [S_R lo, S_R hi]] or (B, 2, 2), got "
                         f"shape {b.shape}")
    if not np.all(np.isfinite(b)) or np.any(b[..., 0] > b[..., 1]):
        raise ValueError("`box` must hold finite bounds with lo <= hi for each reading")
    return b


#: Braitenberg's linear vehicles: name -> (crossed, excitatory).
WIRINGS: dict[str, tuple[bool, bool]] = {"2a": (False, True), "2b": (True, True), "3a": (False, False),
                                         "3b": (True, False)}


def wiring(name: str, *, k: float = 1.0, c: float) -> Wiring:
    """Braitenberg's vehicle ``name`` (2a, 2b, 3a, 3b) with a linear F of gain ``k`` > 0 that
    stops each wheel where its sensor reads ``c``: excitatory F = k (s - c) (2a, 2b),
    inhibitory F = k (c - s) (3a, 3b), same-side (a) or crossed (b); see the module table.

    ``wiring("3a", k=k, c=c)`` is vehicle 3a with ``bv.linear(s0=c, k=k)``: the same model, term
    for term.

    Examples
    --------
    >>> P = wiring("2b", k=2.0, c=0.0)
    >>> P([1.0, 3.0]).tolist()             # v_L = 2 S_R, v_R = 2 S_L
    [6.0, 2.0]
    """
    if not isinstance(name, str) or name not in WIRINGS:
        raise ValueError(f"`name` must be one of {sorted(WIRINGS)} (Braitenberg's linear vehicles), got "
                         f"{shown(name)}")
    k = _finite("k", k, positive=True)
    crossed, excitatory = WIRINGS[name]
    return Wiring(Linear(_finite("c", c), -k if excitatory else k), crossed)


class ExprPolicy(Policy):
    """(v_L, v_R) given as two expressions in ``s_l`` and ``s_r`` (text parsed without ``eval``).

    Examples
    --------
    >>> P = ExprPolicy("3 - s_r", "3 - s_l + 0.1*(s_r - s_l)")
    >>> P([[2.0, 2.5]]).round(12).tolist()
    [[0.5, 1.05]]
    """

    kind = "policy-expr"

    def __init__(self, v_l: str | sp.Expr, v_r: str | sp.Expr):
        self._exprs = (parse(v_l, ("s_l", "s_r"), argname="v_l"), parse(v_r, ("s_l", "s_r"), argname="v_r"))
        self._texts = tuple(e if isinstance(e, str) else exact_str(x) for e, x in zip((v_l, v_r), self._exprs))

    @property
    def params(self) -> np.ndarray:
        return np.empty(0)

    def template(self, p: Sequence[sp.Symbol]) -> tuple[sp.Expr, sp.Expr]:
        return self._exprs

    def to_dict(self) -> dict:
        return {"type": "policy-expr", "v_l": self._texts[0], "v_r": self._texts[1]}

    @classmethod
    def from_dict(cls, data: dict) -> ExprPolicy:
        _check_fields(data, "policy-expr", {"v_l", "v_r"})
        for k in ("v_l", "v_r"):
            if not isinstance(data[k], str):
                raise ValueError(f"policy-expr field {k!r} must be a string")
        return cls(data["v_l"], data["v_r"])


#: Policy kinds by JSON ``"type"``; :mod:`bvtheory.network` adds ``"network"``.
POLICIES: dict[str, type[Policy]] = {"wiring": Wiring, "policy-expr": ExprPolicy}


def register_policy(cls: type[Policy]) -> type[Policy]:
    """Class decorator: make ``cls`` loadable by :func:`load_controller` under ``cls.kind``."""
    if not cls.kind or cls.kind in CONNECTIONS:
        raise ValueError(f"{cls.__name__}.kind must be a non-empty string that no connection kind uses")
    POLICIES[cls.kind] = cls
    return cls


#: Converters of connection dicts that describe a policy (an ``"mlp"`` with two inputs and two
#: outputs): ``(type, test(data) -> bool, build(data) -> Policy)``; :mod:`bvtheory.network` adds one.
DICT_CONVERTERS: list[tuple[str, Callable[[dict], bool], Callable[[dict], Policy]]] = []


def policy_from_dict(data: Any) -> Policy:
    """Rebuild a policy from its dict; an unknown ``"type"`` is an error, not a guess."""
    if not isinstance(data, dict):
        raise ValueError(f"policy data must be a JSON object, got {type(data).__name__}")
    kind = data.get("type")
    for name, test, build in DICT_CONVERTERS:
        if kind == name and test(data):
            return build(data)
    if not isinstance(kind, str) or kind not in POLICIES:
        raise ValueError(f"policy field 'type' is {shown(kind)}; known types: {sorted(POLICIES)}")
    return POLICIES[kind].from_dict(data)


def controller_from_dict(data: Any) -> Connection | Policy:
    """A connection or a policy from its dict, by ``"type"`` (both registries)."""
    if isinstance(data, dict):
        kind = data.get("type")
        if kind in POLICIES or any(kind == name and test(data) for name, test, _ in DICT_CONVERTERS):
            return policy_from_dict(data)
        if kind not in CONNECTIONS and isinstance(kind, str):
            raise ValueError(f"controller field 'type' is {shown(kind)}; known types: "
                             f"{sorted(CONNECTIONS)} (connections), {sorted(POLICIES)} (policies)")
    return connection_from_dict(data)


def as_policy(controller: Connection | Policy) -> Policy:
    """The controller as a policy: a connection F becomes its same-side :class:`Wiring`."""
    if isinstance(controller, Policy):
        return controller
    if isinstance(controller, Connection):
        return Wiring(controller)
    raise TypeError(f"`controller` must be a Connection or a Policy, got {type(controller).__name__}")


# ------------------------------------------------------------------------ files

#: Readers of policy files that are not JSON, tried before the connection readers
#: (:data:`bvtheory.connection.FILE_READERS`): (what, ``sniff(head bytes) -> bool``, ``read(path)``).
#: :mod:`bvtheory.network` adds ONNX and Stable-Baselines3 model files.
POLICY_READERS: list[tuple[str, Callable[[bytes], bool], Callable[[Path], Policy]]] = []


def register_policy_reader(what: str, sniff: Callable[[bytes], bool], read: Callable[[Path], Policy]) -> None:
    """Make :func:`load_controller` read files for which ``sniff(first bytes)`` is true with ``read``."""
    POLICY_READERS.append((what, sniff, read))


def load_controller(path: str | Path) -> Connection | Policy:
    """Read a controller file of any supported format, recognised by its content (not its name).

    Connections (:class:`~bvtheory.Connection`): JSON of any kind, a ``bvlearn`` trial file, a
    table (CSV, ``.npy``, ``.npz``), a PyTorch ``state_dict`` ``.npz`` of a 1-in, 1-out network.
    Policies (:class:`Policy`): JSON of any policy kind, an MLP JSON with two inputs and two
    outputs, an ONNX model, a Stable-Baselines3 model file (``model.save(...)``'s ``.zip``). This
    is ``bv.load_connection``.

    Raises
    ------
    ValueError
        Naming the file and what was expected, for an unreadable file, a file of none of these
        formats, or invalid content.
    """
    from .connection import load_connection as load_connection_file

    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read connection file {shown(str(p))}: {exc.strerror}") from None
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    head = raw[:SNIFF_BYTES]
    if head.lstrip()[:1] in (b"{", b"["):
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            return load_connection_file(p)          # its message says where the JSON breaks
        inner = data["connection"] if is_trial(data) else data
        try:
            return controller_from_dict(inner)
        except ValueError as exc:
            raise ValueError(f"connection file {shown(str(p))}: {exc}") from None
    for _what, sniff, read in POLICY_READERS:
        if sniff(head):
            try:
                return read(p)
            except ValueError as exc:
                raise ValueError(f"connection file {shown(str(p))}: {exc}") from None
    try:
        return load_connection_file(p)
    except ValueError as exc:
        if "none of the known formats" in str(exc):
            extra = ", ".join(w for w, _, _ in POLICY_READERS)
            raise ValueError(f"{exc}, {extra}") from None
        raise


def readers() -> list[str]:
    """Every file format :func:`load_controller` reads besides JSON, in words."""
    return [w for w, _, _ in POLICY_READERS] + [w for w, _, _ in FILE_READERS]
