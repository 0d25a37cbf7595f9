r"""F(s) given by a small fully connected neural network (a learned policy, say from PPO).

:class:`MLP` is s -> z_1 = W_1 s + b_1 -> h_1 = sigma_1(z_1) -> ... -> F = sigma_L(z_L), each
W_l of shape (out, in) as PyTorch's ``nn.Linear`` stores it (the first layer's in = 1, the last
layer's out = 1), activations from :data:`ACTIVATIONS`: ``tanh``, ``sigmoid``, ``relu``,
``softplus`` (log(1 + e^z), PyTorch's beta = 1; PyTorch switches to z above its threshold 20,
which changes F by less than 2.1e-9), ``identity``.

**In the model** the network is one sympy function node ``mlp_<digest>(s, w_0, ..., w_{n-1})``
of the reading and the weights (derivative nodes ``mlp_<digest>_d1``, ``_d2``; the digest names
the shapes and activations): the generated model, the continuous model's F' and the
Jacobian's F'' stay small whatever the network's size, NumPy evaluates the nodes by forward
passes (value, first and second derivative propagated through the layers) and CasADi by the
network written as matrix products (:meth:`MLP.casadi`; derivatives by CasADi's algorithmic
differentiation), so :func:`bvtheory.simulate`, the analysis and the exact gradient work. The
weights are constants of the model by default (a network to verify: ``n_params`` = 0, the
fastest roll-outs); with ``MLP(layers, trainable=True)`` they are the connection's parameters
(:attr:`MLP.weights`: per layer W row-major, then b), one compiled model serves every weight
vector, and ``learn.returns``' exact gradient of the return with respect to them works as for
an RBF.

**Proofs of (i) and (iii)** (:meth:`MLP.enclose`, the interval backend of
:func:`bvtheory.intervals.prove_sign`) by interval bound propagation in forward mode: a box of
readings [a, b] and the derivative ds/ds = 1 are pushed through the layers as pairs (interval
of z, interval of dz/ds), affine layers in midpoint-radius form, activations by their monotone
bounds (value) and the bounds of their slope over the value interval (derivative: tanh' and
sigmoid' are even and fall with |z|, softplus' is the increasing sigmoid, relu' is the step
{0} / {1} / [0, 1] as the interval lies below, above or across 0: every one-sided derivative,
sound at the kink). F is additionally bounded by the mean-value form F(m) + F'([a, b]) ([a, b] -
m) and the narrower bound kept. Floating-point rounding is covered outward: each dot product's
radius gets Higham's gamma_{n+2} (|W| |c| + |b|), activation values are widened by
:data:`ACT_REL` relative (NumPy's tanh, exp and log1p are accurate to a few ulps), every final
sum and product is moved one ulp outward. :func:`bvtheory.intervals.prove_sign` bisects the
readings as for any connection and returns a counterexample (an interval evaluation at a point
entirely on the wrong side) when a claim fails.

**Files.** JSON (:meth:`MLP.save`)::

    {"type": "mlp", "layers": [{"weights": [[...], ...], "bias": [...], "activation": "tanh"}, ...]}

with all three fields in every layer (``"identity"`` for a linear layer: a missing activation is
refused, not guessed) and real numbers only (complex, string or boolean entries are refused).

and a PyTorch ``state_dict`` saved as ``.npz`` of plain arrays (:meth:`MLP.from_state_dict`):
keys ``<prefix><i>.weight`` and ``<prefix><i>.bias`` as ``torch.nn.Sequential`` names its
``nn.Linear`` modules (``0.weight``, ``0.bias``, ``2.weight``, ...; any common prefix, e.g.
``net.``), layers in the order of i, plus an optional array ``activations`` of strings, one per
Linear layer. Without it: ``tanh`` after every hidden layer and ``identity`` after the last
(:data:`DEFAULT_HIDDEN_ACTIVATION`, the default of Stable-Baselines3's MLP policies). Save it with::

    np.savez("F.npz", **{k: v.detach().numpy() for k, v in net.state_dict().items()},
             activations=np.array(["tanh", "tanh", "identity"]))

Examples
--------
>>> F = MLP([{"weights": [[-1.0], [1.0]], "bias": [3.0, 0.0], "activation": "tanh"},
...          {"weights": [[1.0, -0.5]], "bias": [0.0], "activation": "identity"}])
>>> round(float(F(1.0)), 12), F.shape     # tanh(2) - tanh(1) / 2
(0.583230502098, (1, 2, 1))
"""

from __future__ import annotations

import functools
import hashlib
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from ._validate import real_array, shown
from .connection import S_SYM, Connection, _check_fields, register_connection, register_reader

#: Activation after every hidden layer of a state_dict without an ``activations`` array (the
#: last layer gets ``identity``): Stable-Baselines3's MLP policies use tanh.
DEFAULT_HIDDEN_ACTIVATION = "tanh"
#: Relative widening of activation values and slopes in the interval propagation: 2^-50 is 8
#: ulps, above the error of NumPy's tanh, exp, log1p (glibc: below 1-2 ulps).
ACT_REL = 2.0**-50
#: Absolute widening (covers underflow to subnormals in products and activations).
ACT_ABS = 2.0**-1000
#: Unit round-off of doubles.
_U = 2.0**-53
#: Largest network accepted (parameters); the proofs stay interactive far beyond a 2 x 64 net.
MAX_PARAMS = 1_000_000


# ------------------------------------------------------------------------ activations


def _sigmoid(z: np.ndarray) -> np.ndarray:
    from scipy.special import expit

    return expit(z)


def _even_slope(slope: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray, np.ndarray], tuple]:
    """Slope bounds of an activation whose slope is even and falls with |z| (tanh, sigmoid)."""

    def bounds(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        far = np.maximum(np.abs(lo), np.abs(hi))
        near = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
        return slope(far), slope(near)

    return bounds


def _increasing(f: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray, np.ndarray], tuple]:
    return lambda lo, hi: (f(lo), f(hi))


@dataclass(frozen=True)
class Activation:
    """One activation: values and derivatives (NumPy), the CasADi form, interval bounds.

    ``d1(z, y)``, ``d2(z, y)`` take the pre-activation z and the value y = f(z);
    ``value_bounds(lo, hi)`` and ``slope_bounds(lo, hi)`` bound f and f' over [lo, hi]
    elementwise (before the rounding widening)."""

    name: str
    f: Callable[[np.ndarray], np.ndarray]
    d1: Callable[[np.ndarray, np.ndarray], np.ndarray]
    d2: Callable[[np.ndarray, np.ndarray], np.ndarray]
    casadi: Callable[[Any], Any]
    value_bounds: Callable[[np.ndarray, np.ndarray], tuple]
    slope_bounds: Callable[[np.ndarray, np.ndarray], tuple]


def _ca(name: str) -> Callable[[Any], Any]:
    def f(z: Any) -> Any:
        import casadi as ca

        if name == "tanh":
            return ca.tanh(z)
        if name == "sigmoid":
            return 1 / (1 + ca.exp(-z))
        if name == "relu":
            return ca.fmax(z, 0)
        if name == "softplus":   # log(1 + e^z) without overflow: max(z, 0) + log1p(e^-|z|)
            return ca.fmax(z, 0) + ca.log1p(ca.exp(-ca.fabs(z)))
        return z

    return f


def _sech2(z: np.ndarray) -> np.ndarray:
    """tanh'(z) = 4 / (e^z + e^-z)^2, accurate to a few ulps relative for every z (1 - tanh(z)^2
    loses all relative accuracy for large |z|: the bounds need relative accuracy). The interval
    bounds use this form and sigmoid' = sigmoid(z) sigmoid(-z) for the same reason."""
    a = np.abs(z)
    with np.errstate(over="ignore"):
        e = np.exp(-a)
        return 4.0 * e * e / (1.0 + e * e) ** 2


def _tanh_d1(z: np.ndarray, y: np.ndarray) -> np.ndarray:
    return 1.0 - y * y


#: Activations by the names the JSON and the state_dict's ``activations`` use.
ACTIVATIONS: dict[str, Activation] = {
    "tanh": Activation("tanh", np.tanh, _tanh_d1, lambda z, y: -2.0 * y * (1.0 - y * y), _ca("tanh"),
                       _increasing(np.tanh), _even_slope(_sech2)),
    "sigmoid": Activation("sigmoid", _sigmoid, lambda z, y: y * (1.0 - y), lambda z, y: y * (1.0 - y) * (1.0 - 2.0 * y),
                          _ca("sigmoid"), _increasing(_sigmoid),
                          _even_slope(lambda z: _sigmoid(z) * _sigmoid(-z))),
    "relu": Activation("relu", lambda z: np.maximum(z, 0.0), lambda z, y: (z > 0).astype(float),
                       lambda z, y: np.zeros_like(z), _ca("relu"), _increasing(lambda z: np.maximum(z, 0.0)),
                       lambda lo, hi: ((lo > 0).astype(float), (hi >= 0).astype(float))),
    "softplus": Activation("softplus", lambda z: np.logaddexp(0.0, z), lambda z, y: _sigmoid(z),
                           lambda z, y: _sigmoid(z) * (1.0 - _sigmoid(z)), _ca("softplus"),
                           _increasing(lambda z: np.logaddexp(0.0, z)), _increasing(_sigmoid)),
    "identity": Activation("identity", lambda z: z, lambda z, y: np.ones_like(z), lambda z, y: np.zeros_like(z),
                           _ca("identity"), lambda lo, hi: (lo, hi),
                           lambda lo, hi: (np.ones_like(lo), np.ones_like(hi))),
}


# ------------------------------------------------------------------------ sound interval helpers


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -np.inf)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, np.inf)


def _widen(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward by :data:`ACT_REL` relative and :data:`ACT_ABS` absolute (an activation's rounding)."""
    return lo - (np.abs(lo) * ACT_REL + ACT_ABS), hi + (np.abs(hi) * ACT_REL + ACT_ABS)


def _affine(W: np.ndarray, absW: np.ndarray, b: np.ndarray | None, lo: np.ndarray,
            hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sound enclosure of W x + b for x in [lo, hi] (midpoint-radius, rounding covered)."""
    c = 0.5 * (lo + hi)
    r = _up(np.maximum(hi - c, c - lo))                    # [c - r, c + r] contains [lo, hi]
    n = W.shape[1] + 2
    gamma = n * _U / (1.0 - n * _U)
    zc = W @ c + (0.0 if b is None else b)
    rounding = gamma * (absW @ np.abs(c) + (0.0 if b is None else np.abs(b)))
    zr = (absW @ r + rounding) * (1.0 + 2.0 * gamma) + ACT_ABS * n
    return _down(zc - zr), _up(zc + zr)


#: Absolute widening of the activations' second-derivative bounds (their polynomial in the value
#: y, |y| <= 1, is evaluated in floats: a few ulps of numbers below 4).
ACT2_ABS = 2.0**-44


def _affine_cols(W: np.ndarray, absW: np.ndarray, b: np.ndarray | None, lo: np.ndarray,
                 hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_affine` on columns: x in [lo, hi] of shape (in, m), result (out, m)."""
    return _affine(W, absW, None if b is None else b[:, None], lo, hi)


def _poly_range(g: Any, roots: Sequence[float], ylo: np.ndarray, yhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of the polynomial g over [ylo, yhi] from its ends and its critical points ``roots``
    (enclosed: each root is tried with its two neighbouring floats), widened by ACT2_ABS."""
    vals = [g(ylo), g(yhi)]
    lo, hi = np.minimum(*vals), np.maximum(*vals)
    for r in roots:
        inside = (ylo <= np.nextafter(r, np.inf)) & (yhi >= np.nextafter(r, -np.inf))
        for x in (np.nextafter(r, -np.inf), r, np.nextafter(r, np.inf)):
            v = g(np.full_like(ylo, x))
            lo, hi = np.where(inside, np.minimum(lo, v), lo), np.where(inside, np.maximum(hi, v), hi)
    return lo - ACT2_ABS, hi + ACT2_ABS


def _curvature_bounds(act: str, zl: np.ndarray, zh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of sigma''(z) over [zl, zh] for the smooth activations (see :meth:`MLP.enclose_batch`)."""
    A = ACTIVATIONS[act]
    if act == "softplus":                 # softplus'' = sigmoid' (even, falling with |z|)
        return _widen(*ACTIVATIONS["sigmoid"].slope_bounds(zl, zh))
    ylo, yhi = _widen(*A.value_bounds(zl, zh))
    if act == "tanh":
        ylo, yhi = np.maximum(ylo, -1.0), np.minimum(yhi, 1.0)
        return _poly_range(lambda y: -2.0 * y * (1.0 - y * y), (-1 / math.sqrt(3), 1 / math.sqrt(3)), ylo, yhi)
    if act == "sigmoid":
        ylo, yhi = np.maximum(ylo, 0.0), np.minimum(yhi, 1.0)
        r = math.sqrt(3) / 6
        return _poly_range(lambda y: y * (1.0 - y) * (1.0 - 2.0 * y), (0.5 - r, 0.5 + r), ylo, yhi)
    raise ValueError(f"no curvature bounds for the activation {act!r}")  # pragma: no cover


def _mul(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sound elementwise product of intervals [al, ah] * [bl, bh]."""
    p1, p2, p3, p4 = al * bl, al * bh, ah * bl, ah * bh
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return _down(lo) - ACT_ABS, _up(hi) + ACT_ABS


# ------------------------------------------------------------------------ the structure


def forward(layers: Sequence[tuple[np.ndarray, np.ndarray, str]], s: Any, order: int) -> np.ndarray:
    """d^order F / ds^order (order 0, 1, 2) of the network ``layers`` at readings of any shape: a
    forward pass propagating the value and only the derivatives asked for."""
    if order > 2:
        raise NotImplementedError(f"MLP derivatives of order {order} > 2 are not implemented")
    s = np.asarray(s, float)
    h = s.reshape(-1, 1)
    dh = np.ones_like(h)
    d2h = np.zeros_like(h)
    for W, b, act in layers:
        a = ACTIVATIONS[act]
        z = h @ W.T + b
        h = a.f(z)
        if order >= 1:
            dz = dh @ W.T
            s1 = a.d1(z, h)
            if order == 2:
                d2h = a.d2(z, h) * dz * dz + s1 * (d2h @ W.T)
            dh = s1 * dz
    return (h, dh, d2h)[order].reshape(s.shape)


class _Structure:
    """A network's layer shapes and activations, and either its weights (``fixed``) or none
    (trainable): the parameter layout (per layer W row-major, then b), the CasADi functions
    F^(k)(s) or F^(k)(s, w), and the sympy nodes ``mlp_<digest>(s)`` or ``mlp_<digest>(s, w_0,
    ..., w_{n-1})`` (derivative nodes ``_d1``, ``_d2``)."""

    def __init__(self, shapes: tuple[tuple[int, int], ...], activations: tuple[str, ...],
                 fixed: np.ndarray | None = None):
        self.shapes, self.activations, self.fixed = shapes, activations, fixed
        self.n = sum(o * i + o for o, i in shapes)
        key = repr((shapes, activations)).encode() + (b"" if fixed is None else fixed.tobytes())
        self.digest = hashlib.sha256(key).hexdigest()[:16]
        self._nodes: dict[int, Any] = {}

    def unflatten(self, w: Any) -> list[tuple[np.ndarray, np.ndarray, str]]:
        w = np.asarray(w, float).ravel()
        out, k = [], 0
        for (o, i), act in zip(self.shapes, self.activations):
            W = w[k:k + o * i].reshape(o, i)
            k += o * i
            out.append((W, w[k:k + o], act))
            k += o
        return out

    @functools.cached_property
    def casadi_functions(self) -> list[Any]:
        """F, F', F'' as CasADi MX Functions ``(s, w) -> .`` with ``never_inline``: in an SX graph
        (the model's step) each is one call node, so the generated C holds the network once, as
        matrix-product loops (a 2 x 64 network: ~120 KiB of C, half a second of gcc) instead of
        ~17k scalar operations per reading (a minute of gcc); CasADi differentiates call nodes
        with respect to s and the weights, so the exact gradients work. (The SIMD kernels have no
        call instruction: such a step runs on the compiled CasADi path.)"""
        import casadi as ca

        s = ca.MX.sym("s")
        w = ca.MX.sym("w", self.n) if self.fixed is None else ca.DM(self.fixed)
        ins = [s] if self.fixed is not None else [s, w]
        h, k = s, 0
        for (o, i), act in zip(self.shapes, self.activations):
            W = ca.reshape(w[k:k + o * i], i, o).T          # row-major (out, in), as PyTorch stores it
            k += o * i
            h = ACTIVATIONS[act].casadi(ca.mtimes(W, h) + w[k:k + o])
            k += o
        opts = {"never_inline": True}
        out = [ca.Function(f"mlp_{self.digest}", ins, [h], opts)]
        for order in (1, 2):
            h = ca.jacobian(h, s)
            out.append(ca.Function(f"mlp_{self.digest}_d{order}", ins, [h], opts))
        return out

    def call(self, order: int, s: Any, w: Any = ()) -> Any:
        import casadi as ca

        if order > 2:
            raise NotImplementedError(f"MLP derivatives of order {order} > 2 are not implemented")
        if self.fixed is not None:
            return self.casadi_functions[order](s)
        return self.casadi_functions[order](s, w if isinstance(w, (ca.SX, ca.MX, ca.DM)) else ca.vertcat(*w))

    def node(self, order: int) -> Any:
        """The sympy function class of d^order F / ds^order: args (s, w_0, ..., w_{n-1})."""
        if order not in self._nodes:
            structure = self

            def fdiff(node: Any, argindex: int = 1) -> Any:
                if argindex == 1:
                    return structure.node(order + 1)(*node.args)
                return sp.Function.fdiff(node, argindex)   # d/dw: left unevaluated

            def imp(s: Any, *w: Any) -> Any:
                return forward(structure.unflatten(w if structure.fixed is None else structure.fixed), s, order)

            def casadi_(s: Any, *w: Any) -> Any:
                return structure.call(order, s, w)

            name = f"mlp_{self.digest}" + (f"_d{order}" if order else "")
            self._nodes[order] = type(name, (sp.Function,), {
                "nargs": 1 if self.fixed is not None else self.n + 1, "fdiff": fdiff, "_imp_": staticmethod(imp),
                "_casadi_": staticmethod(casadi_), "_eval_is_real": lambda node: True, "__module__": __name__})
        return self._nodes[order]


_STRUCTURES: dict[tuple, _Structure] = {}


def _structure_of(shapes: tuple[tuple[int, int], ...], activations: tuple[str, ...],
                  fixed: np.ndarray | None) -> _Structure:
    key = (shapes, activations, None if fixed is None else fixed.tobytes())
    if key not in _STRUCTURES:
        _STRUCTURES[key] = _Structure(shapes, activations, fixed)
    return _STRUCTURES[key]


# ------------------------------------------------------------------------ the connection


def _layer_array(i: int, name: str, value: Any) -> np.ndarray:
    """Layer ``i``'s ``name`` ('weights' or 'bias') as floats (complex, strings, booleans refused)."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"layer {i}: '{name}' must be a (nested) list of numbers, got {shown(value):.60}")
    try:
        return real_array(name, value)
    except ValueError as exc:
        raise ValueError(f"layer {i}: {str(exc).replace(f'`{name}`', repr(name))}") from None


def _layer_arrays(i: int, layer: Any) -> tuple[np.ndarray, np.ndarray, str]:
    if not isinstance(layer, Mapping):
        raise ValueError(f"layer {i} must be an object with 'weights', 'bias', 'activation', got "
                         f"{type(layer).__name__}")
    missing = {"weights", "bias", "activation"} - set(layer)
    if missing:
        hint = (f" (one of {sorted(ACTIVATIONS)}; \"identity\" for none: a layer without one is refused, not "
                "guessed)" if "activation" in missing else "")
        raise ValueError(f"layer {i} is missing field(s) {sorted(missing)}{hint}")
    unknown = set(layer) - {"weights", "bias", "activation"}
    if unknown:
        raise ValueError(f"layer {i} has unknown field(s) {sorted(unknown)}")
    W = np.array(_layer_array(i, "weights", layer["weights"]))
    b = np.array(_layer_array(i, "bias", layer["bias"]))
    act = layer["activation"]
    if not isinstance(act, str) or act not in ACTIVATIONS:
        raise ValueError(f"layer {i}: unknown activation {shown(act)}; known: {sorted(ACTIVATIONS)}")
    if W.ndim != 2 or W.size == 0:
        raise ValueError(f"layer {i}: 'weights' must be a 2-D array (out, in), got shape {W.shape}")
    if b.shape != (W.shape[0],):
        raise ValueError(f"layer {i}: 'bias' must have shape ({W.shape[0]},) to match 'weights' {W.shape} "
                         f"(out, in), got {b.shape}")
    for name, a in (("weights", W), ("bias", b)):
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"layer {i}: '{name}' must be finite; entry {tuple(int(j) for j in bad[0])} is "
                             f"{a[tuple(bad[0])]}")
    W.setflags(write=False)
    b.setflags(write=False)
    return W, b, act


@register_connection
class MLP(Connection):
    """A fully connected network s -> F(s) (see the module docstring): JSON ``"type": "mlp"``.

    Parameters
    ----------
    layers : sequence of dict
        ``{"weights": (out, in) nested list, "bias": (out,) list, "activation": name}`` per layer,
        input first; the first layer's in and the last layer's out must be 1. Every layer names
        its ``activation`` (``"identity"`` for none): a layer without one is refused, not guessed.

    Examples
    --------
    >>> F = MLP([{"weights": [[-2.0]], "bias": [1.0], "activation": "identity"}])
    >>> float(F(0.25)), float(F.derivative(0.25))
    (0.5, -2.0)
    """

    kind = "mlp"
    enclosure_method = ("interval bound propagation of (F, F') through the layers (midpoint-radius, rounding "
                        "covered) intersected with the mean-value form for F")

    def __init__(self, layers: Sequence[Mapping[str, Any]], trainable: bool = False):
        if not isinstance(trainable, bool):
            raise ValueError(f"`trainable` must be True or False, got {shown(trainable)}")
        self._trainable = trainable
        if isinstance(layers, (str, bytes, Mapping)) or not isinstance(layers, Sequence) or not layers:
            raise ValueError("`layers` must be a non-empty list of layer objects "
                             "{'weights': (out, in), 'bias': (out,), 'activation': name}")
        parsed = [_layer_arrays(i, layer) for i, layer in enumerate(layers)]
        if parsed[0][0].shape[1] != 1:
            raise ValueError(f"layer 0: 'weights' must have in = 1 column (the one reading s), got shape "
                             f"{parsed[0][0].shape}")
        for i in range(1, len(parsed)):
            if parsed[i][0].shape[1] != parsed[i - 1][0].shape[0]:
                raise ValueError(f"layer {i}: 'weights' has in = {parsed[i][0].shape[1]} columns but layer {i - 1} "
                                 f"has out = {parsed[i - 1][0].shape[0]}")
        if parsed[-1][0].shape[0] != 1:
            raise ValueError(f"layer {len(parsed) - 1} (the last): 'weights' must have out = 1 row (the one "
                             f"wheel speed F), got shape {parsed[-1][0].shape}")
        n = sum(W.size + b.size for W, b, _ in parsed)
        if n > MAX_PARAMS:
            raise ValueError(f"the network has {n} parameters; at most {MAX_PARAMS} are accepted")
        self._layers = tuple(parsed)
        self._abs = tuple(np.abs(W) for W, _, _ in parsed)

    # ------------------------------------------------------------------ values
    @functools.cached_property
    def _structure(self) -> _Structure:
        return _structure_of(tuple(W.shape for W, _, _ in self._layers), tuple(a for _, _, a in self._layers),
                             None if self._trainable else self.weights)

    @functools.cached_property
    def weights(self) -> np.ndarray:
        """All weights, per layer W (row-major, (out, in)) then b, input layer first."""
        p = np.concatenate([np.concatenate([W.ravel(), b]) for W, b, _ in self._layers])
        p.setflags(write=False)
        return p

    @property
    def trainable(self) -> bool:
        """True: the weights are the connection's parameters (:attr:`params` = :attr:`weights`).
        False (the default, for verifying a finished network): no parameters; the weights are
        constants of the compiled model, which simulates about twice as fast for a 2 x 64 net
        (no weight vector is passed into the network's call on every reading)."""
        return self._trainable

    @property
    def params(self) -> np.ndarray:
        return self.weights if self._trainable else np.empty(0)

    def with_params(self, params: Sequence[float] | np.ndarray) -> MLP:
        """The same network shape and activations with other weights (layout of :attr:`weights`);
        only for a ``trainable`` network."""
        if not self._trainable:
            raise NotImplementedError("this MLP has no free parameters; build it with trainable=True to learn "
                                      "its weights")
        p = real_array("params", params)
        if p.shape != (self.n_params,):
            raise ValueError(f"`params` must have {self.n_params} entries (the layout of MLP.weights), got "
                             f"shape {p.shape}")
        return MLP([{"weights": W, "bias": b, "activation": a} for W, b, a in self._structure.unflatten(p)],
                   trainable=True)

    @property
    def layers(self) -> tuple[tuple[np.ndarray, np.ndarray, str], ...]:
        """((W, b, activation), ...), input layer first."""
        return self._layers

    @property
    def shape(self) -> tuple[int, ...]:
        """Widths (1, hidden..., 1)."""
        return (1, *(W.shape[0] for W, _, _ in self._layers))

    @property
    def n_weights(self) -> int:
        """Number of weights and biases (= ``n_params`` when ``trainable``)."""
        return int(sum(W.size + b.size for W, b, _ in self._layers))

    def template(self, p: Sequence[sp.Symbol]) -> sp.Expr:
        return self._structure.node(0)(S_SYM, *p)

    @property
    def structure_key(self) -> tuple:
        return (self.kind, self._structure.digest)

    def _forward(self, s: Any, order: int) -> np.ndarray:
        return forward(self._layers, s, order)

    @functools.cached_property
    def _np(self) -> tuple[Callable, Callable, Callable]:
        return (functools.partial(self._forward, order=0), functools.partial(self._forward, order=1),
                functools.partial(self._forward, order=2))

    def casadi(self, s: Any, p: Any = None) -> Any:
        """F as a CasADi expression of ``s`` (one call of the network's CasADi function); with
        ``p`` (n_params CasADi entries) the weights are symbolic, otherwise the values are used."""
        import casadi as ca

        out = self._structure.call(0, s, ca.DM(self.params) if p is None or not self._trainable else p)
        return out if isinstance(s, (ca.SX, ca.MX)) else float(out)

    # ------------------------------------------------------------------ the proofs
    def _propagate(self, a: float, b: float) -> tuple[float, float, float, float]:
        """Sound enclosures (F_lo, F_hi, F'_lo, F'_hi) over s in [a, b] (interval bound propagation)."""
        with np.errstate(all="ignore"):   # an overflow gives infinite bounds: enclose reports no bound
            return self._propagate_quietly(a, b)

    def _propagate_quietly(self, a: float, b: float) -> tuple[float, float, float, float]:
        lo, hi = np.array([a], float), np.array([b], float)
        dlo, dhi = np.ones(1), np.ones(1)
        for (W, bias, act), absW in zip(self._layers, self._abs):
            zl, zh = _affine(W, absW, bias, lo, hi)
            dzl, dzh = _affine(W, absW, None, dlo, dhi)
            A = ACTIVATIONS[act]
            if act == "identity":
                lo, hi, dlo, dhi = zl, zh, dzl, dzh
                continue
            with np.errstate(over="ignore", under="ignore"):
                lo, hi = _widen(*A.value_bounds(zl, zh))
                sl, sh = _widen(*A.slope_bounds(zl, zh))
            if act == "relu":               # exact 0/1 slopes need no widening (and 0 must stay 0)
                sl, sh = A.slope_bounds(zl, zh)
            dlo, dhi = _mul(sl, sh, dzl, dzh)
        return float(lo[0]), float(hi[0]), float(dlo[0]), float(dhi[0])

    def enclose_batch(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
        """Sound enclosures of F, F', F'' over many intervals [a_i, b_i] at once (the basin
        prover's pieces): (F_lo, F_hi, F'_lo, F'_hi, F''_lo, F''_hi), each shaped like ``a``.

        The propagation of :meth:`enclose` on columns, with the second derivative carried along:
        z'' = W h'', h'' = sigma''(z) z'^2 + sigma'(z) z''; sigma'' bounded over the value interval
        y = sigma(z) (tanh'' = -2 y (1 - y^2), sigmoid'' = y (1 - y)(1 - 2 y): their extrema at the ends
        or at the roots of the derivative; softplus'' = sigmoid'), widened by :data:`ACT2_ABS`; a
        ReLU's sigma'' is a Dirac mass at 0, so it is [-inf, inf] where the pre-activation interval
        contains 0 (the prover then treats that piece's F'' as unknown). Non-finite bounds
        (overflow) are unknown, never a claim."""
        with np.errstate(all="ignore"):
            return self._enclose_batch(np.asarray(a, float), np.asarray(b, float))

    def _enclose_batch(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
        shape = a.shape
        lo, hi = a.reshape(1, -1), b.reshape(1, -1)
        dlo, dhi = np.ones_like(lo), np.ones_like(lo)
        d2lo, d2hi = np.zeros_like(lo), np.zeros_like(lo)
        for (W, bias, act), absW in zip(self._layers, self._abs):
            zl, zh = _affine_cols(W, absW, bias, lo, hi)
            dzl, dzh = _affine_cols(W, absW, None, dlo, dhi)
            d2zl, d2zh = _affine_cols(W, absW, None, d2lo, d2hi)
            if act == "identity":
                lo, hi, dlo, dhi, d2lo, d2hi = zl, zh, dzl, dzh, d2zl, d2zh
                continue
            A = ACTIVATIONS[act]
            lo, hi = _widen(*A.value_bounds(zl, zh))
            if act == "relu":
                sl, sh = A.slope_bounds(zl, zh)
                kink = (zl <= 0) & (zh >= 0)
                ql, qh = np.where(kink, -np.inf, 0.0), np.where(kink, np.inf, 0.0)
            else:
                sl, sh = _widen(*A.slope_bounds(zl, zh))
                ql, qh = _curvature_bounds(act, zl, zh)
            p1 = _mul(*_mul(dzl, dzh, dzl, dzh), ql, qh)
            p2 = _mul(sl, sh, d2zl, d2zh)
            d2lo, d2hi = _down(p1[0] + p2[0]), _up(p1[1] + p2[1])
            dlo, dhi = _mul(sl, sh, dzl, dzh)
        out = []
        for v in (lo, hi, dlo, dhi, d2lo, d2hi):
            v = v.reshape(shape)
            out.append(v)
        for i in (0, 2, 4):   # NaN (inf * 0) or an overflow: unknown
            bad = np.isnan(out[i]) | np.isnan(out[i + 1])
            out[i] = np.where(bad, np.nan, out[i])
            out[i + 1] = np.where(bad, np.nan, out[i + 1])
        return tuple(out)

    def enclose(self, a: float, b: float, derivative: int) -> tuple[float, float, float | None, float | None]:
        """Sound bounds of F (``derivative=0``) or F' (1) over [a, b] (see the module docstring).

        >>> F = MLP([{"weights": [[-2.0]], "bias": [1.0], "activation": "identity"}])
        >>> lo, hi, _, _ = F.enclose(0.0, 0.5, 0)
        >>> lo <= 0.0 and hi >= 1.0 and hi - lo < 1.0 + 1e-12
        True
        """
        fl, fh, dl, dh = self._propagate(a, b)
        if not all(math.isfinite(v) for v in (fl, fh, dl, dh)):
            # the propagation overflowed (weights near the largest double): no bound, which the
            # prover reports as "could not be proved", never as a counterexample
            return -math.inf, math.inf, None, None
        if derivative == 1:
            return dl, dh, None, None
        if a < b:   # mean-value form: F(m) + F'([a, b]) ([a, b] - m)
            m = 0.5 * (a + b)
            ml, mh, _, _ = self._propagate(m, m)
            ra, rb = _down(np.array([a - m])), _up(np.array([b - m]))
            pl, ph = _mul(np.array([dl]), np.array([dh]), ra, rb)
            fl, fh = max(fl, float(_down(ml + pl)[0])), min(fh, float(_up(mh + ph)[0]))
        return fl, fh, None, None

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        d: dict[str, Any] = {"type": "mlp", "layers": [{"weights": W.tolist(), "bias": b.tolist(),
                                                         "activation": act} for W, b, act in self._layers]}
        if self._trainable:
            d["trainable"] = True
        return d

    @classmethod
    def from_dict(cls, data: dict) -> MLP:
        _check_fields(data, "mlp", {"layers"}, {"trainable"})
        if not isinstance(data["layers"], list):
            raise ValueError("mlp connection field 'layers' must be a list of layer objects")
        trainable = data.get("trainable", False)
        if not isinstance(trainable, bool):
            raise ValueError(f"mlp connection field 'trainable' must be true or false, got {shown(trainable)}")
        return cls(data["layers"], trainable=trainable)

    def __reduce__(self) -> tuple:   # pickle the weights only (the sympy node classes are per process)
        return (type(self), ([{"weights": W, "bias": b, "activation": act} for W, b, act in self._layers],
                             self._trainable))

    def state_dict(self) -> dict[str, np.ndarray]:
        """The weights as a ``torch.nn.Sequential`` state_dict of plain arrays (Linear layers at
        even indices 0, 2, 4, ..., activations in between) plus ``activations``: what
        :meth:`from_state_dict` reads; ``np.savez(path, **F.state_dict())`` writes the file."""
        out: dict[str, np.ndarray] = {}
        for i, (W, b, _) in enumerate(self._layers):
            out[f"{2 * i}.weight"], out[f"{2 * i}.bias"] = np.array(W), np.array(b)
        out["activations"] = np.array([act for _, _, act in self._layers])
        return out

    @classmethod
    def from_state_dict(cls, state: Mapping[str, Any] | str | Path,
                        activations: Sequence[str] | None = None) -> MLP:
        """From a PyTorch ``state_dict`` of an ``nn.Sequential`` of Linear layers (a mapping of
        arrays or tensors, or the path of an ``.npz`` of them); see the module docstring for the
        key names and the default activations. ``activations`` overrides the stored ones."""
        if isinstance(state, (str, Path)):
            with np.load(state, allow_pickle=False) as z:
                state = {k: z[k] for k in z.files}
        arrays = {str(k): np.asarray(v.detach().cpu().numpy() if hasattr(v, "detach") else v)
                  for k, v in state.items()}
        stored = arrays.pop("activations", None)
        pattern = re.compile(r"^(.*?)(\d+)\.(weight|bias)$")
        found: dict[str, dict[int, dict[str, np.ndarray]]] = {}
        for k, v in arrays.items():
            m = pattern.match(k)
            if m is None:
                raise ValueError(f"state_dict key {shown(k)} is not '<prefix><index>.weight' or '.bias' (the names "
                                 "torch.nn.Sequential gives its Linear layers), nor 'activations'")
            found.setdefault(m.group(1), {}).setdefault(int(m.group(2)), {})[m.group(3)] = v
        if len(found) != 1:
            raise ValueError("a state_dict must hold one network's Linear layers ('0.weight', '0.bias', "
                             f"'2.weight', ...); found prefixes {sorted(found) or 'none'}")
        (layers_by_index,) = found.values()
        idx = sorted(layers_by_index)
        for i in idx:
            if set(layers_by_index[i]) != {"weight", "bias"}:
                raise ValueError(f"state_dict layer {i} needs both '{i}.weight' and '{i}.bias'")
        if activations is None and stored is not None:
            if stored.ndim != 1 or stored.dtype.kind not in "US":
                raise ValueError(f"state_dict 'activations' must be a 1-D array of strings, got {stored.dtype} "
                                 f"of shape {stored.shape}")
            activations = [str(a) for a in stored.tolist()]
        if activations is None:
            activations = [DEFAULT_HIDDEN_ACTIVATION] * (len(idx) - 1) + ["identity"]
        if len(activations) != len(idx):
            raise ValueError(f"state_dict has {len(idx)} Linear layers but {len(activations)} activations")
        return cls([{"weights": layers_by_index[i]["weight"], "bias": layers_by_index[i]["bias"],
                     "activation": a} for i, a in zip(idx, activations)])

    def save_npz(self, path: str | Path) -> Path:
        """Write :meth:`state_dict` as ``.npz`` (what :func:`bvtheory.load_connection` reads)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(p, "wb") as fh:
            np.savez(fh, **self.state_dict())  # type: ignore[arg-type]
        return p


# ------------------------------------------------------------------------ .npz files


def _is_zip(head: bytes) -> bool:
    return head.startswith(b"PK\x03\x04")


def _read_npz(path: Path) -> Connection:
    """An ``.npz``: a table (arrays ``s`` and ``F``) or a state_dict (``0.weight``, ...)."""
    from .tabulated import Tabulated

    try:
        z = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise ValueError(f"not a NumPy .npz archive ({exc})") from None
    with z:
        files = list(z.files)
        if {"s", "F"} <= set(files):
            extra = set(files) - {"s", "F", "kind"}
            if extra:
                raise ValueError(f"an .npz table holds arrays 's' and 'F' (and optionally 'kind'); also found "
                                 f"{sorted(extra)}")
            kind = str(z["kind"]) if "kind" in files else "pchip"
            return Tabulated(z["s"], z["F"], kind)
        if any(f.endswith(".weight") for f in files):
            return MLP.from_state_dict({f: z[f] for f in files})
    raise ValueError(f"an .npz connection holds either arrays 's' and 'F' (a table) or a PyTorch state_dict "
                     f"('0.weight', '0.bias', ...); found {sorted(files)}")


register_reader(".npz with arrays 's' and 'F' (a table) or a PyTorch state_dict ('0.weight', ...)",
                _is_zip, _read_npz)
