r"""Policies given by a feed-forward network of both readings: ONNX, MLP JSON, Stable-Baselines3.

:class:`NetworkPolicy` holds a *program*: a straight-line list of operations on per-sample
vectors (the batch axis removed), the input the readings (S_L, S_R), the output (v_L, v_R):

========== ======================================================================
operation   meaning (x, y earlier vectors; W, b, c constants)
========== ======================================================================
affine     W x + b (Gemm, MatMul + Add; a PyTorch ``nn.Linear``)
add, sub,  x + y, x - y, x * y (elementwise, equal widths)
mul
addc, mulc x + c, x * c (a constant vector, or one number broadcast)
act        relu, tanh, sigmoid, softplus (log(1 + e^x)), identity, elementwise
clip       min(max(x, lo), hi)
concat     (x, y, ...) stacked
slice      x[start:stop] (Split)
========== ======================================================================

**In the model** each output is one sympy function node of the two readings,
``net_<digest>_<i>(s_l, s_r)`` (i = 0 for v_L, 1 for v_R; the digest names the program and its
weights), with derivative nodes ``net_<digest>_<i>_d<a><b>`` for d^(a+b) / ds_l^a ds_r^b
(sympy differentiates a node into the next one; orders up to 2 are evaluated). The generated
model stays small whatever the network's size. NumPy evaluates the nodes by forward passes
that propagate the value, the gradient and the Hessian through the program; CasADi by the
program written as matrix products in one MX function (``never_inline``: one call node in the
step, the network held once in the generated C); the weights are constants (``n_params`` = 0).

**Enclosures** (:meth:`NetworkPolicy.enclose`): interval bound propagation in forward mode of
the value and the two partial derivatives, affine operations in midpoint-radius form with
Higham's gamma_{n+2} for the rounding of every dot product, activations by their monotone value
bounds and the bounds of their slope over the value interval (as :meth:`bvtheory.MLP.enclose`;
relu and clip by every one-sided derivative at their kinks), widened by
:data:`bvtheory.mlp.ACT_REL` relative for the rounding of the library functions, every sum and
product moved one ulp outward. The value is additionally bounded by the mean-value form
v(m) + J(box) (box - m) and the narrower bound kept.

**ONNX** (:func:`read_onnx`, the ``onnx`` package: ``pip install bvtheory[onnx]``): the graph of
the first output (or the one named) is parsed into a program: Gemm, MatMul, Add, Sub, Mul, Relu,
Tanh, Sigmoid, Softplus, Clip, Identity, Flatten/Reshape/Squeeze/Unsqueeze/Expand on the batch
axis, Concat and Split on the feature axis, Cast to a floating type (the program runs in double
precision), Shape and ConstantOfShape (which Stable-Baselines3's export uses to broadcast the
mean action), Constant; float32 and float64 initialisers (float32 values are exact in double).
Nodes on constants only are folded (also Exp, Log, Neg, Div, Pow, Sqrt there: PPO's log_std
feeds the mean action's shape). Anything else is refused with its operator and node name.

**MLP JSON** with two inputs and two outputs (the ``"mlp"`` format of :class:`bvtheory.MLP`, the
first layer's weights of shape (out, 2), the last of shape (2, in)) becomes a NetworkPolicy.

Examples
--------
>>> P = NetworkPolicy.from_layers([{"weights": [[0.0, -1.0], [-1.0, 0.0]], "bias": [3.0, 3.0],
...                                  "activation": "identity"}])
>>> P([2.0, 2.5]).tolist()        # wiring 3b with c = 3: v_L = 3 - S_R, v_R = 3 - S_L
[0.5, 1.0]
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from ._validate import shown
from .mlp import ACT_ABS, ACTIVATIONS, MAX_PARAMS, _down, _layer_arrays, _mul, _up, _widen
from .policy import (
    DICT_CONVERTERS,
    READINGS,
    Policy,
    PolicyEnclosure,
    _boxes,
    _readings,
    register_policy,
    register_policy_reader,
)

_U = 2.0**-53
#: The direction (1, 1) of the readings (the outputs at equal readings), and both readings with it.
_DIAGONAL = np.ones((2, 1))
_PAIR_DIAGONAL = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
#: The centre (c, c) of the mean-value forms of a pair's outputs at equal readings
#: (:meth:`Program.enclose_pair` with ``diagonal``; c the centre of s_l) without a pass of its own:
#: u(c) and u'(c) from the pair's centre pass at m and the containing box's gradient and Hessian
#: (:func:`_diagonal_centre`), in each box where that u'(c) is at most this many times as wide as
#: the form's other term, u''(box) (s - c) (2 h max|u''|, h the half-width of s_l), plus 2^-40 (1 +
#: |u'(c)|); elsewhere the order-1 pass in the direction (1, 1) at (c, c). None: that pass always.
CENTRE_RATIO: float | None = 2.0
#: Operations of a program and their fields (after the operation name).
OPS = {"affine": ("x", "W", "b"), "add": ("x", "y"), "sub": ("x", "y"), "mul": ("x", "y"),
       "addc": ("x", "c"), "mulc": ("x", "c"), "act": ("x", "f"), "clip": ("x", "lo", "hi"),
       "concat": ("xs",), "slice": ("x", "start", "stop")}


def _const(name: str, value: Any, width: int | None = None) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim > 1 or (width is not None and a.size not in (1, width)):
        raise ValueError(f"{name} must be a number or a vector of {width} numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    a = np.broadcast_to(a.ravel() if a.ndim else a, (width,)).copy() if width is not None else a
    a.setflags(write=False)
    return a


class Program:
    """A validated straight-line program (see the module docstring): ``ops[k]`` computes vector
    k + 1 (vector 0 is the input (S_L, S_R)); the last vector, of width 2, is (v_L, v_R)."""

    def __init__(self, ops: Sequence[tuple]):
        widths = [2]
        clean: list[tuple] = []
        n_weights = 0
        for k, op in enumerate(ops):
            name = op[0]
            if name not in OPS or len(op) != len(OPS[name]) + 1:
                raise ValueError(f"program operation {k}: unknown or malformed {shown(name)}; known: {sorted(OPS)}")
            refs = list(op[1]) if name == "concat" else [op[1]] + ([op[2]] if name in ("add", "sub", "mul") else [])
            for r in refs:
                if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or not 0 <= r < len(widths):
                    raise ValueError(f"program operation {k} ({name}) refers to vector {shown(r)}, not an earlier one")
            x = int(op[1]) if name != "concat" else 0
            if name == "affine":
                W = _const(f"operation {k} (affine) W", op[2]) if np.ndim(op[2]) != 2 else np.array(op[2], float)
                if W.ndim != 2 or W.shape[1] != widths[x] or not np.all(np.isfinite(W)):
                    raise ValueError(f"program operation {k} (affine): W must be finite of shape (out, {widths[x]}), "
                                     f"got shape {W.shape}")
                W.setflags(write=False)
                b = None if op[3] is None else _const(f"operation {k} (affine) b", op[3], W.shape[0])
                clean.append(("affine", x, W, b))
                n_weights += W.size + (0 if b is None else b.size)
                widths.append(W.shape[0])
            elif name in ("add", "sub", "mul"):
                y = int(op[2])
                if widths[x] != widths[y]:
                    raise ValueError(f"program operation {k} ({name}): widths {widths[x]} and {widths[y]} differ")
                clean.append((name, x, y))
                widths.append(widths[x])
            elif name in ("addc", "mulc"):
                clean.append((name, x, _const(f"operation {k} ({name}) c", op[2], widths[x])))
                widths.append(widths[x])
            elif name == "act":
                if op[2] not in ACTIVATIONS:
                    raise ValueError(f"program operation {k}: unknown activation {shown(op[2])}; known: "
                                     f"{sorted(ACTIVATIONS)}")
                clean.append(("act", x, op[2]))
                widths.append(widths[x])
            elif name == "clip":
                lo, hi = (_const(f"operation {k} (clip) {f}", v, widths[x]) for f, v in (("lo", op[2]), ("hi", op[3])))
                if np.any(lo > hi):
                    raise ValueError(f"program operation {k} (clip): lo must be <= hi")
                clean.append(("clip", x, lo, hi))
                widths.append(widths[x])
            elif name == "concat":
                xs = tuple(int(r) for r in op[1])
                if not xs:
                    raise ValueError(f"program operation {k} (concat) has no inputs")
                clean.append(("concat", xs))
                widths.append(sum(widths[r] for r in xs))
            else:
                start, stop = int(op[2]), int(op[3])
                if not 0 <= start < stop <= widths[x]:
                    raise ValueError(f"program operation {k} (slice): [{start}, {stop}) is not inside width "
                                     f"{widths[x]}")
                clean.append(("slice", x, start, stop))
                widths.append(stop - start)
        if widths[-1] != 2:
            raise ValueError(f"the network's output must be the 2 wheel speeds (v_L, v_R), got width {widths[-1]}")
        if n_weights > MAX_PARAMS:
            raise ValueError(f"the network has {n_weights} weights; at most {MAX_PARAMS} are accepted")
        self.ops, self.widths, self.n_weights = tuple(clean), tuple(widths), n_weights
        self.abs = {k: np.abs(op[2]) for k, op in enumerate(self.ops) if op[0] == "affine"}

    def to_list(self) -> list:
        def plain(v: Any) -> Any:
            return v.tolist() if isinstance(v, np.ndarray) else (list(v) if isinstance(v, tuple) else v)
        return [[plain(v) for v in op] for op in self.ops]

    @functools.cached_property
    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_list()).encode()).hexdigest()[:16]

    # ------------------------------------------------------------------ numeric forward passes
    def forward_cached(self, r: np.ndarray, order: int) -> tuple[np.ndarray, Any, Any]:
        """:meth:`forward`, remembering the last readings: the nodes of both wheels (and of their
        derivatives) at the same readings, as a generated expression evaluates them, share one pass."""
        last = self.__dict__.get("_last")
        if last is not None and last[0] >= order and last[1].shape == r.shape and np.array_equal(last[1], r):
            return last[2]
        out = self.forward(r, order)
        self.__dict__["_last"] = (order, r.copy(), out)
        return out

    def forward(self, r: np.ndarray, order: int = 0) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Value (B, 2), gradient (B, 2, 2) and Hessian (B, 2, 2, 2) (index: output, reading[,
        reading]) at readings (B, 2); the derivatives only up to ``order``."""
        if order > 2:
            raise NotImplementedError(f"network derivatives of order {order} > 2 are not implemented")
        B = r.shape[0]
        vals: list[np.ndarray] = [r]
        grads: list[Any] = [np.broadcast_to(np.eye(2), (B, 2, 2))] if order >= 1 else [None]
        hess: list[Any] = [np.zeros((B, 2, 2, 2))] if order >= 2 else [None]
        for op in self.ops:
            name = op[0]
            g = h = None
            if name == "affine":
                _, x, W, b = op
                v = vals[x] @ W.T + (0.0 if b is None else b)
                if order >= 1:
                    g = np.matmul(W, grads[x])
                if order >= 2:
                    h = np.matmul(W, hess[x].reshape(B, W.shape[1], 4)).reshape(B, W.shape[0], 2, 2)
            elif name in ("add", "sub"):
                sign = 1.0 if name == "add" else -1.0
                v = vals[op[1]] + sign * vals[op[2]]
                if order >= 1:
                    g = grads[op[1]] + sign * grads[op[2]]
                if order >= 2:
                    h = hess[op[1]] + sign * hess[op[2]]
            elif name == "mul":
                a, c = op[1], op[2]
                v = vals[a] * vals[c]
                if order >= 1:
                    g = vals[a][..., None] * grads[c] + vals[c][..., None] * grads[a]
                if order >= 2:
                    h = (vals[a][..., None, None] * hess[c] + vals[c][..., None, None] * hess[a]
                         + grads[a][..., :, None] * grads[c][..., None, :]
                         + grads[c][..., :, None] * grads[a][..., None, :])
            elif name == "addc":
                v = vals[op[1]] + op[2]
                g, h = grads[op[1]], hess[op[1]]
            elif name == "mulc":
                v = vals[op[1]] * op[2]
                if order >= 1:
                    g = grads[op[1]] * op[2][:, None]
                if order >= 2:
                    h = hess[op[1]] * op[2][:, None, None]
            elif name in ("act", "clip"):
                z = vals[op[1]]
                if name == "act":
                    A = ACTIVATIONS[op[2]]
                    v = A.f(z)
                    s1 = A.d1(z, v) if order >= 1 else z
                    s2 = A.d2(z, v) if order >= 2 else z         # (unused below order 2)
                else:
                    v = np.minimum(np.maximum(z, op[2]), op[3])
                    s1 = ((z > op[2]) & (z < op[3])).astype(float)
                    s2 = np.zeros_like(z) if order >= 2 else z
                if order >= 1:
                    g = s1[..., None] * grads[op[1]]
                if order >= 2:
                    dz = grads[op[1]]
                    h = s2[..., None, None] * dz[..., :, None] * dz[..., None, :] + s1[..., None, None] * hess[op[1]]
            elif name == "concat":
                v = np.concatenate([vals[x] for x in op[1]], axis=-1)
                if order >= 1:
                    g = np.concatenate([grads[x] for x in op[1]], axis=1)
                if order >= 2:
                    h = np.concatenate([hess[x] for x in op[1]], axis=1)
            else:
                _, x, a, c = op
                v = vals[x][:, a:c]
                gx, hx = grads[x], hess[x]
                g = None if gx is None else gx[:, a:c]
                h = None if hx is None else hx[:, a:c]
            vals.append(v)
            grads.append(g)
            hess.append(h)
        return vals[-1], grads[-1], hess[-1]

    # ------------------------------------------------------------------ CasADi
    @functools.cached_property
    def casadi_functions(self) -> tuple[Any, Any, Any]:
        """(value, Jacobian, Hessians) as CasADi MX Functions of (s_l, s_r), ``never_inline``:
        value -> (2,), Jacobian -> (2, 2), Hessians -> (2, 4) (row i: d2 v_i / d(s_l, s_r)^2
        row-major)."""
        import casadi as ca

        sl, sr = ca.MX.sym("s_l"), ca.MX.sym("s_r")
        vals: list[Any] = [ca.vertcat(sl, sr)]
        for op in self.ops:
            name = op[0]
            if name == "affine":
                z = ca.mtimes(ca.DM(op[2]), vals[op[1]])
                v = z if op[3] is None else z + ca.DM(op[3])
            elif name == "add":
                v = vals[op[1]] + vals[op[2]]
            elif name == "sub":
                v = vals[op[1]] - vals[op[2]]
            elif name == "mul":
                v = vals[op[1]] * vals[op[2]]
            elif name == "addc":
                v = vals[op[1]] + ca.DM(op[2])
            elif name == "mulc":
                v = vals[op[1]] * ca.DM(op[2])
            elif name == "act":
                v = ACTIVATIONS[op[2]].casadi(vals[op[1]])
            elif name == "clip":
                v = ca.fmin(ca.fmax(vals[op[1]], ca.DM(op[2])), ca.DM(op[3]))
            elif name == "concat":
                v = ca.vertcat(*(vals[x] for x in op[1]))
            else:
                v = vals[op[1]][op[2]:op[3]]
            vals.append(v)
        out = vals[-1]
        s = ca.vertcat(sl, sr)
        jac = ca.jacobian(out, s)
        hes = ca.vertcat(*(ca.reshape(ca.jacobian(jac[i, :], s), 1, 4) for i in range(2)))
        opts = {"never_inline": True}
        name = f"net_{self.digest}"
        return (ca.Function(name, [sl, sr], [out], opts), ca.Function(f"{name}_jac", [sl, sr], [jac], opts),
                ca.Function(f"{name}_hess", [sl, sr], [hes], opts))

    # ------------------------------------------------------------------ sympy nodes
    def node(self, i: int, a: int = 0, b: int = 0) -> Any:
        """The sympy function class of d^(a+b) v_i / ds_l^a ds_r^b (args (s_l, s_r))."""
        key = (i, a, b)
        if key not in _NODES.setdefault(self.digest, {}):
            program = self

            def fdiff(node: Any, argindex: int = 1) -> Any:
                return program.node(i, a + (argindex == 1), b + (argindex == 2))(*node.args)

            def imp(s_l: Any, s_r: Any) -> Any:
                sl, sr = np.broadcast_arrays(np.asarray(s_l, float), np.asarray(s_r, float))
                r = np.stack([sl.ravel(), sr.ravel()], axis=-1)
                v, g, h = program.forward_cached(r, a + b)
                if a + b == 0:
                    out = v[:, i]
                elif a + b == 1:
                    assert g is not None
                    out = g[:, i, 0 if a else 1]
                else:
                    assert h is not None
                    j, k = {(2, 0): (0, 0), (1, 1): (0, 1), (0, 2): (1, 1)}[(a, b)]
                    out = h[:, i, j, k]
                return out.reshape(sl.shape)

            def casadi_(s_l: Any, s_r: Any) -> Any:
                f, j, hs = program.casadi_functions
                if a + b == 0:
                    return f(s_l, s_r)[i]
                if a + b == 1:
                    return j(s_l, s_r)[i, 0 if a else 1]
                if a + b == 2:
                    return hs(s_l, s_r)[i, {(2, 0): 0, (1, 1): 1, (0, 2): 3}[(a, b)]]
                raise NotImplementedError(f"network derivatives of order {a + b} > 2 are not implemented")

            name = f"net_{self.digest}_{i}" + (f"_d{a}{b}" if a + b else "")
            _NODES[self.digest][key] = type(name, (sp.Function,), {
                "nargs": 2, "fdiff": fdiff, "_imp_": staticmethod(imp), "_casadi_": staticmethod(casadi_),
                "_eval_is_real": lambda node: True, "__module__": __name__,
                "policy_node": (program, i, a, b)})
        return _NODES[self.digest][key]

    def diagonal_node(self, i: int, k: int = 0) -> Any:
        """The sympy function class of d^k/ds^k v_i(s, s) (one argument s): output i at equal
        readings, whose derivative is the next one (u' = d_l v + d_r v, u'' = d_ll v + 2 d_lr v +
        d_rr v), enclosed as one forward-mode column each (:meth:`enclose_diagonal`)."""
        key = ("diagonal", i, k)
        if key not in _NODES.setdefault(self.digest, {}):
            program = self

            def fdiff(node: Any, argindex: int = 1) -> Any:
                if k >= 2:
                    raise NotImplementedError("network derivatives of order > 2 are not implemented")
                return program.diagonal_node(i, k + 1)(*node.args)

            def imp(s: Any) -> Any:
                x = np.asarray(s, float)
                r = np.stack([x.ravel(), x.ravel()], axis=-1)
                v, g, h = program.forward_cached(r, k)
                out = v[:, i] if k == 0 else g[:, i].sum(axis=-1) if k == 1 else h[:, i].sum(axis=(-2, -1))
                return out.reshape(x.shape)

            name = f"net_{self.digest}_{i}_diag" + (f"_d{k}" if k else "")
            _NODES[self.digest][key] = type(name, (sp.Function,), {
                "nargs": 1, "fdiff": fdiff, "_imp_": staticmethod(imp),
                "_eval_is_real": lambda node: True, "__module__": __name__,
                "policy_diagonal": (program, i, k)})
        return _NODES[self.digest][key]

    # ------------------------------------------------------------------ intervals
    def enclose(self, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lo, hi) (B, 2) of the outputs and (jlo, jhi) (B, 2, 2) of their Jacobian over boxes
        (B, 2, 2) of readings, by interval bound propagation (rounding covered)."""
        with np.errstate(all="ignore"):
            lo, hi, jl, jh = self._propagate(boxes[..., 0], boxes[..., 1])
            mid = 0.5 * (boxes[..., 0] + boxes[..., 1])
            ml, mh, _, _ = self._propagate(mid, mid)
            # mean-value form: v(m) + J(box) (box - m), both readings
            dl, dh = _down(boxes[..., 0] - mid), _up(boxes[..., 1] - mid)
            pl, ph = _mul(jl, jh, dl[:, None, :], dh[:, None, :])
            fl, fh = _down(ml + _down(pl.sum(axis=-1))), _up(mh + _up(ph.sum(axis=-1)))
            # a sum of 2 terms: one more ulp each way covers its rounding
            fl, fh = _down(fl), _up(fh)
            lo = np.maximum(lo, np.where(np.isnan(fl), -np.inf, fl))
            hi = np.minimum(hi, np.where(np.isnan(fh), np.inf, fh))
        bad = ~(np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1) & np.isfinite(jl).all(axis=(1, 2))
                & np.isfinite(jh).all(axis=(1, 2)))
        lo[bad], hi[bad], jl[bad], jh[bad] = -np.inf, np.inf, -np.inf, np.inf
        return lo, hi, jl, jh

    def _propagate(self, a: np.ndarray, b: np.ndarray,
                   dirs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Interval forward mode of value (B, w) and derivative (B, w, d) in the directions
        ``dirs`` (2 x d) of the readings: the identity (the gradient) by default."""
        B = a.shape[0]
        E = np.eye(2) if dirs is None else np.asarray(dirs, float)
        vl: list[np.ndarray] = [a.astype(float)]
        vh: list[np.ndarray] = [b.astype(float)]
        gl: list[np.ndarray] = [np.broadcast_to(E, (B, *E.shape)).copy()]
        gh: list[np.ndarray] = [gl[0].copy()]
        def push(lo: np.ndarray, hi: np.ndarray, dlo: np.ndarray, dhi: np.ndarray) -> None:
            vl.append(lo)
            vh.append(hi)
            gl.append(dlo)
            gh.append(dhi)

        for k, op in enumerate(self.ops):
            name = op[0]
            if name == "affine":
                _, x, W, bias = op
                zl, zh = _affine(W, self.abs[k], bias, vl[x], vh[x])
                # derivative columns: (B, in, 2) -> (B, 2, in) through W without bias
                dl, dh = _affine(W, self.abs[k], None, gl[x].transpose(0, 2, 1), gh[x].transpose(0, 2, 1))
                push(zl, zh, dl.transpose(0, 2, 1), dh.transpose(0, 2, 1))
            elif name in ("add", "sub"):
                x, y = op[1], op[2]
                if name == "add":
                    push(_down(vl[x] + vl[y]), _up(vh[x] + vh[y]), _down(gl[x] + gl[y]), _up(gh[x] + gh[y]))
                else:
                    push(_down(vl[x] - vh[y]), _up(vh[x] - vl[y]), _down(gl[x] - gh[y]), _up(gh[x] - gl[y]))
            elif name == "mul":
                x, y = op[1], op[2]
                pl, ph = _mul(vl[x], vh[x], vl[y], vh[y])
                al, ah = _mul(vl[x][..., None], vh[x][..., None], gl[y], gh[y])
                bl, bh = _mul(vl[y][..., None], vh[y][..., None], gl[x], gh[x])
                push(pl, ph, _down(al + bl), _up(ah + bh))
            elif name == "addc":
                push(_down(vl[op[1]] + op[2]), _up(vh[op[1]] + op[2]), gl[op[1]], gh[op[1]])
            elif name == "mulc":
                c = op[2]
                pl, ph = _mul(vl[op[1]], vh[op[1]], c, c)
                ql, qh = _mul(gl[op[1]], gh[op[1]], c[:, None], c[:, None])
                push(pl, ph, ql, qh)
            elif name in ("act", "clip"):
                zl, zh = vl[op[1]], vh[op[1]]
                if name == "act" and op[2] == "identity":
                    push(zl, zh, gl[op[1]], gh[op[1]])
                    continue
                if name == "act":
                    A = ACTIVATIONS[op[2]]
                    with np.errstate(over="ignore", under="ignore"):
                        lo, hi = _widen(*A.value_bounds(zl, zh))
                        sl, sh = _widen(*A.slope_bounds(zl, zh))
                    if op[2] == "relu":       # exact 0/1 slopes need no widening (and 0 must stay 0)
                        sl, sh = A.slope_bounds(zl, zh)
                else:
                    c_lo, c_hi = op[2], op[3]
                    lo, hi = np.minimum(np.maximum(zl, c_lo), c_hi), np.minimum(np.maximum(zh, c_lo), c_hi)
                    sl = ((zl > c_lo) & (zh < c_hi)).astype(float)          # {1} strictly inside
                    sh = (~((zh < c_lo) | (zl > c_hi))).astype(float)       # {0} strictly outside
                dl, dh = _mul(sl[..., None], sh[..., None], gl[op[1]], gh[op[1]])
                push(lo, hi, dl, dh)
            elif name == "concat":
                xs = op[1]
                push(*(np.concatenate([a[x] for x in xs], axis=1) for a in (vl, vh, gl, gh)))
            else:
                _, x, s, e = op
                push(vl[x][:, s:e], vh[x][:, s:e], gl[x][:, s:e], gh[x][:, s:e])
        return vl[-1].copy(), vh[-1].copy(), gl[-1].copy(), gh[-1].copy()


    def enclose_derivatives(self, lo: np.ndarray, hi: np.ndarray, order: int = 2) -> tuple[np.ndarray, ...]:
        """Sound bounds over boxes of readings [lo, hi] (B, 2) of the outputs (B, 2), their
        gradient (B, 2, 2) (output, reading) and their Hessian (B, 2, 2, 2) (output, reading,
        reading), for the basin prover: interval bound propagation of value, gradient and Hessian
        in forward mode (rounding covered as in :meth:`enclose`; a ReLU's or a Clip's second
        derivative is unbounded where its argument may meet the kink), the value and the gradient
        also by the mean-value form about the box's centre (m = the midpoint, v(m) + J(box) (box -
        m), J(m) + H(box) (box - m)), the narrower kept. NaN marks an unknown bound. ``order`` 1:
        no Hessian (NaN), and the gradient, hence the value's mean-value form, is not tightened by it."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        k = min(max(int(order), 1), 2)
        with np.errstate(all="ignore"):
            mid = 0.5 * (lo + hi)
            return _mean_value_forms(self._propagate2(lo, hi, k), self._propagate2(mid, mid, k - 1), lo, hi, mid, k)

    def enclose_pair(self, lo: np.ndarray, hi: np.ndarray, slo: np.ndarray, shi: np.ndarray,
                     diagonal: bool = False) -> tuple[tuple[np.ndarray, ...] | None, ...]:
        """Sound bounds over boxes of readings [lo, hi] (B, 2) and over boxes [slo, shi] that contain
        them (the caller's guarantee; the Jacobian program meets (s_l, s_r) and (s_l, hull(s_r,
        s_l))), each in the layout of :meth:`enclose_derivatives`, from one forward pass of order 2
        over the containing box and one of order 1 at the centre m of [lo, hi] (the containing
        box's centre where m is not in it): the containing box's value and gradient met with the
        mean-value forms about m (a point of it, off its centre), and the smaller box's bounds
        those, met with the mean-value forms about m with the containing box's gradient and
        Hessian (whose widths enter multiplied by box - m only).

        With ``diagonal`` also the bounds of :meth:`enclose_diagonal` over the intervals s in
        [lo[:, 0], hi[:, 0]] (a third tuple): the diagonal segment {(s, s)} lies in the containing
        box (its second reading's interval holds s_l: the caller's guarantee, checked; NaN where it
        does not), so the same pass carries the direction (1, 1) as one more derivative column (u'
        and u'' propagated as columns, not sums of separately enclosed partials), its bounds over
        the containing box met with the mean-value forms about (c, c), c the interval's centre,
        whose u(c) and u'(c) come from the centre pass at m and the containing box's gradient and
        Hessian (:func:`_diagonal_centre`), or, in the boxes where that u'(c) is wide against the
        form's other term (:data:`CENTRE_RATIO`), from one more order-1 pass in that direction at
        the point; and (a fourth tuple, in the layout of :meth:`enclose_diagonal`, u'' NaN; None
        with :data:`CENTRE_RATIO` None) those bounds of u(c) and u'(c)."""
        lo, hi, slo, shi = (np.asarray(a, float) for a in (lo, hi, slo, shi))
        with np.errstate(all="ignore"):
            m = 0.5 * (lo + hi)
            inside = np.all((slo <= m) & (m <= shi), axis=1)
            m = np.where(inside[:, None], m, 0.5 * (slo + shi))
            big = self._propagate2(slo, shi, 2, _PAIR_DIAGONAL if diagonal else None)
            if diagonal:
                vl, vh, gl, gh, hl, hh = big
                big = (vl, vh, gl[..., :2], gh[..., :2], hl[..., :2, :2], hh[..., :2, :2])
            centre = self._propagate2(m, m, 1)
            sup = _mean_value_forms(big, centre, slo, shi, m)
            small = _mean_value_forms(sup, centre, lo, hi, m)
            if not diagonal:
                return small, sup
            # u over the segment: the containing box's value (met with its form about m); u', u''
            # its diagonal columns
            held = (slo[:, 1] <= lo[:, 0]) & (hi[:, 0] <= shi[:, 1]) & (slo[:, 0] == lo[:, 0]) & (shi[:, 0] == hi[:, 0])
            c = 0.5 * (lo[:, 0] + hi[:, 0])
            point = None
            if CENTRE_RATIO is not None:
                point = tuple(np.where(held[:, None], p, np.nan) for p in _diagonal_centre(centre, sup, c, m))
                h = 0.5 * (hi[:, 0] - lo[:, 0])[:, None]
                ok = np.ones(len(lo), bool)
                for k, (a, b) in enumerate(((gl[..., 2], gh[..., 2]), (hl[..., 2, 2], hh[..., 2, 2]))):
                    mag = np.maximum(np.abs(a), np.abs(b))   # (u: u'(box) (s - c); u': u''(box) (s - c))
                    w = point[2 * k + 1] - point[2 * k]
                    ok &= np.all(w <= CENTRE_RATIO * 2.0 * h * mag + 2.0**-40 * (1.0 + np.abs(point[2 * k])), axis=1)
                if not ok.all():
                    c2 = np.stack([c, c], 1)
                    own = self._propagate2(c2, c2, 1, _DIAGONAL)
                    need = ~ok[:, None]
                    point = tuple(np.where(need, o[..., 0] if o.ndim == 3 else o, p)
                                  for o, p in zip(own[:4], point))
            diag = self._diagonal_forms((sup[0], sup[1], gl[..., 2], gh[..., 2], hl[..., 2, 2], hh[..., 2, 2]),
                                        lo[:, 0], hi[:, 0], 2, point)
            nan = np.full_like(diag[0], np.nan)
            at_c = None if point is None else tuple(np.where(held[:, None], p, np.nan) for p in point) + (nan, nan)
        return small, sup, tuple(np.where(held[:, None], d, np.nan) for d in diag), at_c

    def enclose_diagonal(self, lo: np.ndarray, hi: np.ndarray, order: int = 2) -> tuple[np.ndarray, ...]:
        """Sound bounds over intervals [lo, hi] (B,) of s of u_i(s) = v_i(s, s), the outputs at equal
        readings, and of u_i' and u_i'' ((B, 2) each, NaN: unknown): the forward mode of
        :meth:`enclose_derivatives` in the one direction (1, 1) of the readings (u' = d_l v + d_r v,
        u'' = d_ll v + 2 d_lr v + d_rr v, each propagated as one column: no sum of separately
        enclosed partials), the value and u' also by the mean-value form about the interval's
        centre. ``order`` 1: no u'' (NaN), and u' is not tightened by it."""
        lo, hi = np.asarray(lo, float).ravel(), np.asarray(hi, float).ravel()
        k = min(max(int(order), 1), 2)
        with np.errstate(all="ignore"):
            vl, vh, gl, gh, hl, hh = self._propagate2(np.stack([lo, lo], 1), np.stack([hi, hi], 1), k, _DIAGONAL)
            return self._diagonal_forms((vl, vh, gl[..., 0], gh[..., 0], hl[..., 0, 0], hh[..., 0, 0]), lo, hi, k)

    def _diagonal_forms(self, enc: Sequence[np.ndarray], lo: np.ndarray, hi: np.ndarray,
                        k: int, point: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, ...]:
        """The bounds ``enc`` of u, u', u'' (B, 2) each (over a set that holds the segment {(s, s): s
        in [lo, hi]}) met with the mean-value forms about the centre c of [lo, hi] (an order k - 1
        pass in the direction (1, 1) at (c, c)): u(c) + u' (s - c) and, at ``k`` 2, u'(c) + u'' (s -
        c); NaN where a bound is not finite."""
        vl, vh, gl, gh, hl, hh = enc
        mid = 0.5 * (lo + hi)
        m2 = np.stack([mid, mid], 1)
        if point is None:
            ml, mh, mgl, mgh, _, _ = self._propagate2(m2, m2, k - 1, _DIAGONAL)
        else:
            ml, mh, mgl, mgh = point[0], point[1], point[2][..., None], point[3][..., None]
        dl, dh = _down(lo - mid)[:, None], _up(hi - mid)[:, None]
        pl, ph = _mul(gl, gh, dl, dh)
        vl, vh = np.fmax(vl, _down(_down(ml + pl))), np.fmin(vh, _up(_up(mh + ph)))
        if k == 2:
            ql, qh = _mul(hl, hh, dl, dh)
            gl, gh = np.fmax(gl, _down(_down(mgl[..., 0] + ql))), np.fmin(gh, _up(_up(mgh[..., 0] + qh)))
        out = []
        for a, b in ((vl, vh), (gl, gh), (hl, hh)):
            bad = ~(np.isfinite(a) & np.isfinite(b))
            out += [np.where(bad, np.nan, a), np.where(bad, np.nan, b)]
        return tuple(out)

    def _propagate2(self, a: np.ndarray, b: np.ndarray, order: int = 2,  # noqa: C901
                    dirs: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Interval forward mode of value (B, w), gradient (B, w, d) and Hessian (B, w, d, d) in the
        directions ``dirs`` (2 x d) of the readings (default the identity: d = 2; the readings are
        affine in the directions' coordinates, so their Hessian is 0), the derivatives up to
        ``order`` (the others NaN)."""
        from .mlp import _curvature_bounds

        B = a.shape[0]
        E = np.eye(2) if dirs is None else np.asarray(dirs, float)
        d = E.shape[1]
        if order < 2:     # the pass of :meth:`enclose` (value and gradient), no Hessian
            vl_, vh_, gl_, gh_ = self._propagate(a, b, E)
            nan = np.full((B, 2, d, d), np.nan)
            if order < 1:
                g = np.full((B, 2, d), np.nan)
                return vl_, vh_, g, g.copy(), nan, nan.copy()
            return vl_, vh_, gl_, gh_, nan, nan.copy()
        vl: list[np.ndarray] = [a.astype(float)]
        vh: list[np.ndarray] = [b.astype(float)]
        gl: list[np.ndarray] = [np.broadcast_to(E, (B, 2, d)).copy()]
        gh: list[np.ndarray] = [gl[0].copy()]
        hl: list[np.ndarray] = [np.zeros((B, 2, d, d))]
        hh: list[np.ndarray] = [np.zeros((B, 2, d, d))]

        def push(*v: np.ndarray) -> None:
            for lst, x in zip((vl, vh, gl, gh, hl, hh), v):
                lst.append(x)

        def outer(x: int) -> tuple[np.ndarray, np.ndarray]:       # g_a g_b of vector x, (B, w, 2, 2)
            return _fmul(gl[x][..., :, None], gh[x][..., :, None], gl[x][..., None, :], gh[x][..., None, :])

        def lin(k: int, x: int, arr_l: np.ndarray, arr_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            W = self.ops[k][2]
            shp = arr_l.shape                                          # (B, in, ...)
            cols = int(np.prod(shp[2:]))
            fl = arr_l.reshape(B, shp[1], cols).transpose(0, 2, 1)
            fh = arr_h.reshape(B, shp[1], cols).transpose(0, 2, 1)
            zl, zh = _affine(W, self.abs[k], None, fl, fh)
            return (zl.transpose(0, 2, 1).reshape(B, W.shape[0], *shp[2:]),
                    zh.transpose(0, 2, 1).reshape(B, W.shape[0], *shp[2:]))

        for k, op in enumerate(self.ops):
            name = op[0]
            if name == "affine":
                _, x, W, bias = op
                zl, zh = _affine(W, self.abs[k], bias, vl[x], vh[x])
                push(zl, zh, *lin(k, x, gl[x], gh[x]), *lin(k, x, hl[x], hh[x]))
            elif name in ("add", "sub"):
                x, y = op[1], op[2]
                if name == "add":
                    push(*(f(p[x] + q[y]) for p, q, f in ((vl, vl, _down), (vh, vh, _up), (gl, gl, _down),
                                                          (gh, gh, _up), (hl, hl, _down), (hh, hh, _up))))
                else:
                    push(*(f(p[x] - q[y]) for p, q, f in ((vl, vh, _down), (vh, vl, _up), (gl, gh, _down),
                                                          (gh, gl, _up), (hl, hh, _down), (hh, hl, _up))))
            elif name == "mul":
                x, y = op[1], op[2]
                pl, ph = _fmul(vl[x], vh[x], vl[y], vh[y])
                al, ah = _fmul(vl[x][..., None], vh[x][..., None], gl[y], gh[y])
                bl, bh = _fmul(vl[y][..., None], vh[y][..., None], gl[x], gh[x])
                t1 = _fmul(vl[x][..., None, None], vh[x][..., None, None], hl[y], hh[y])
                t2 = _fmul(vl[y][..., None, None], vh[y][..., None, None], hl[x], hh[x])
                t3 = _fmul(gl[x][..., :, None], gh[x][..., :, None], gl[y][..., None, :], gh[y][..., None, :])
                t4 = _fmul(gl[y][..., :, None], gh[y][..., :, None], gl[x][..., None, :], gh[x][..., None, :])
                sl_ = _fdown(_fdown(_fdown(t1[0] + t2[0]) + t3[0]) + t4[0])
                sh_ = _fup(_fup(_fup(t1[1] + t2[1]) + t3[1]) + t4[1])
                push(pl, ph, _fdown(al + bl), _fup(ah + bh), sl_, sh_)
            elif name == "addc":
                push(_fdown(vl[op[1]] + op[2]), _fup(vh[op[1]] + op[2]), gl[op[1]], gh[op[1]], hl[op[1]], hh[op[1]])
            elif name == "mulc":
                c = op[2]
                push(*_fmul(vl[op[1]], vh[op[1]], c, c), *_fmul(gl[op[1]], gh[op[1]], c[:, None], c[:, None]),
                     *_fmul(hl[op[1]], hh[op[1]], c[:, None, None], c[:, None, None]))
            elif name in ("act", "clip"):
                x = op[1]
                zl, zh = vl[x], vh[x]
                if name == "act" and op[2] == "identity":
                    push(zl, zh, gl[x], gh[x], hl[x], hh[x])
                    continue
                if name == "act":
                    A = ACTIVATIONS[op[2]]
                    with np.errstate(over="ignore", under="ignore"):
                        lo, hi = _widen(*A.value_bounds(zl, zh))
                        sl, sh = _widen(*A.slope_bounds(zl, zh))
                    if op[2] == "relu":
                        sl, sh = A.slope_bounds(zl, zh)
                        kink = (zl <= 0) & (zh >= 0)
                        cl, ch = np.where(kink, -np.inf, 0.0), np.where(kink, np.inf, 0.0)
                    else:
                        cl, ch = _curvature_bounds(op[2], zl, zh)
                else:
                    c_lo, c_hi = op[2], op[3]
                    lo, hi = np.minimum(np.maximum(zl, c_lo), c_hi), np.minimum(np.maximum(zh, c_lo), c_hi)
                    sl = ((zl > c_lo) & (zh < c_hi)).astype(float)
                    sh = (~((zh < c_lo) | (zl > c_hi))).astype(float)
                    kink = ((zl <= c_lo) & (zh >= c_lo)) | ((zl <= c_hi) & (zh >= c_hi))
                    cl, ch = np.where(kink, -np.inf, 0.0), np.where(kink, np.inf, 0.0)
                dl, dh = _fmul(sl[..., None], sh[..., None], gl[x], gh[x])
                ol, oh = outer(x)
                p1 = _fmul(cl[..., None, None], ch[..., None, None], ol, oh)
                p2 = _fmul(sl[..., None, None], sh[..., None, None], hl[x], hh[x])
                push(lo, hi, dl, dh, _fdown(p1[0] + p2[0]), _fup(p1[1] + p2[1]))
            elif name == "concat":
                xs = op[1]
                push(*(np.concatenate([arr[x] for x in xs], axis=1) for arr in (vl, vh, gl, gh, hl, hh)))
            else:
                _, x, s, e = op
                push(*(arr[x][:, s:e] for arr in (vl, vh, gl, gh, hl, hh)))
        return tuple(arr[-1].copy() for arr in (vl, vh, gl, gh, hl, hh))


def _mean_value_forms(enc: Sequence[np.ndarray], centre: Sequence[np.ndarray], lo: np.ndarray, hi: np.ndarray,
                      m: np.ndarray, order: int = 2) -> tuple[np.ndarray, ...]:
    """The bounds ``enc`` (value, gradient, Hessian lo/hi, as :meth:`Program._propagate2` returns
    them) over boxes [lo, hi] met with the mean-value forms about points m of the boxes: v(m) +
    J (box - m) and, at ``order`` 2, J(m) + H (box - m), the centre's value and gradient bounds from
    ``centre``; NaN where a bound is not finite."""
    vl, vh, gl, gh, hl, hh = enc
    ml, mh, mgl, mgh = centre[:4]
    dl, dh = _down(lo - m), _up(hi - m)
    pl, ph = _mul(gl, gh, dl[:, None, :], dh[:, None, :])
    fl, fh = _down(_down(ml + _down(pl.sum(axis=-1)))), _up(_up(mh + _up(ph.sum(axis=-1))))
    vl, vh = np.fmax(vl, fl), np.fmin(vh, fh)
    if order == 2:
        ql, qh = _mul(hl, hh, dl[:, None, None, :], dh[:, None, None, :])
        jl, jh = _down(_down(mgl + _down(ql.sum(axis=-1)))), _up(_up(mgh + _up(qh.sum(axis=-1))))
        gl, gh = np.fmax(gl, jl), np.fmin(gh, jh)
    out = []
    for a, b in ((vl, vh), (gl, gh), (hl, hh)):
        bad = ~(np.isfinite(a) & np.isfinite(b))
        out += [np.where(bad, np.nan, a), np.where(bad, np.nan, b)]
    return tuple(out)


def _iv_sqr(al: np.ndarray, ah: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[al, ah]^2, one ulp outwards (0 where the interval holds 0)."""
    l2, h2 = al * al, ah * ah
    pos, neg = al >= 0, ah <= 0
    lo = np.maximum(_down(np.where(pos, l2, h2)), 0.0)
    return np.where(pos | neg, lo, 0.0), _up(np.maximum(l2, h2))


def _diagonal_centre(centre: Sequence[np.ndarray], sup: Sequence[np.ndarray], c: np.ndarray,
                     m: np.ndarray) -> tuple[np.ndarray, ...]:
    """u(c) = v(c, c) and u'(c) (lo, hi (B, 2) each) from the value and gradient ``centre`` at points
    m (B, 2) and the bounds ``sup`` of the gradient G and the Hessian H over boxes that hold m and
    (c, c) (so the segment between them): with d = (c, c) - m, u(c) in v(m) + g(m) . d + d^T H d / 2
    and in v(m) + G . d, u'(c) in g(m) . (1, 1) + (H d) . (1, 1); NaN where a bound is not finite."""
    def diff(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = a - b
        return np.where(a == b, 0.0, _down(t))[:, None], np.where(a == b, 0.0, _up(t))[:, None]

    def add(a: tuple, b: tuple) -> tuple[np.ndarray, np.ndarray]:
        return _down(a[0] + b[0]), _up(a[1] + b[1])

    def mul(a: tuple, b: tuple) -> tuple[np.ndarray, np.ndarray]:
        return _mul(a[0], a[1], b[0], b[1])

    d0, d1 = diff(c, m[:, 0]), diff(c, m[:, 1])
    e0, e1, x = _iv_sqr(*d0), _iv_sqr(*d1), mul(d0, d1)
    v = (centre[0], centre[1])
    g0, g1 = (centre[2][..., 0], centre[3][..., 0]), (centre[2][..., 1], centre[3][..., 1])
    G0, G1 = (sup[2][..., 0], sup[3][..., 0]), (sup[2][..., 1], sup[3][..., 1])
    H00, H01, H11 = ((sup[4][..., a, b], sup[5][..., a, b]) for a, b in ((0, 0), (0, 1), (1, 1)))
    first = add(add(v, mul(G0, d0)), mul(G1, d1))
    q = add(mul(H00, e0), mul(H11, e1))
    q = add((_down(0.5 * q[0]), _up(0.5 * q[1])), mul(H01, x))
    second = add(v, add(add(q, mul(g0, d0)), mul(g1, d1)))
    vl, vh = np.fmax(first[0], second[0]), np.fmin(first[1], second[1])
    gl, gh = add(add(g0, g1), add(mul(add(H00, H01), d0), mul(add(H01, H11), d1)))
    out = []
    for a, b in ((vl, vh), (gl, gh)):
        bad = ~(np.isfinite(a) & np.isfinite(b))
        out += [np.where(bad, np.nan, a), np.where(bad, np.nan, b)]
    return tuple(out)


def smooth(prog: Program) -> bool:
    """Whether a network program's Hessian is bounded on every box (no relu, no clip)."""
    return all(op[0] != "clip" and (op[0] != "act" or op[2] != "relu") for op in prog.ops)

_NODES: dict[str, dict[tuple, Any]] = {}


def _affine(W: np.ndarray, absW: np.ndarray, b: np.ndarray | None, lo: np.ndarray,
            hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sound enclosure of W x + b for x in [lo, hi] (..., in) (midpoint-radius, rounding covered:
    the form of :func:`bvtheory.mlp._affine` on a batch)."""
    c = 0.5 * (lo + hi)
    r = _fup(np.maximum(hi - c, c - lo))
    n = W.shape[1] + 2
    gamma = n * _U / (1.0 - n * _U)
    zc = _dot(c, W)
    ac, rr = _dot(np.stack([np.abs(c), r]), absW)
    if b is not None:
        zc, ac = zc + b, ac + np.abs(b)
    zr = (rr + gamma * ac) * (1.0 + 2.0 * gamma) + ACT_ABS * n
    return _fdown(zc - zr), _fup(zc + zr)


#: Relative and absolute outward step of :func:`_fdown` / :func:`_fup`: 2^-51 |x| is at least two
#: ulps of x, so the rounded x -+ (2^-51 |x| + 2^-1000) lies beyond x by more than an ulp (the
#: half-ulp error of the operation that produced x and the half ulp of this one); the absolute
#: part covers zeros and subnormals.
_F_REL, _F_ABS = 2.0**-51, 2.0**-1000


def _fdown(x: np.ndarray) -> np.ndarray:
    """A lower bound of the exact result of the round-to-nearest operation that gave x (as
    ``np.nextafter(x, -inf)``, a few ulps further, several times faster)."""
    return x - (np.abs(x) * _F_REL + _F_ABS)


def _fup(x: np.ndarray) -> np.ndarray:
    return x + (np.abs(x) * _F_REL + _F_ABS)


def _fmul(al: np.ndarray, ah: np.ndarray, bl: np.ndarray, bh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sound elementwise product of intervals [al, ah] * [bl, bh] (:func:`bvtheory.mlp._mul`
    with :func:`_fdown` / :func:`_fup`)."""
    p1, p2, p3, p4 = al * bl, al * bh, ah * bl, ah * bh
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return _fdown(lo), _fup(hi)


def _dot(x: np.ndarray, W: np.ndarray) -> np.ndarray:
    """x @ W.T as one vector-matrix product per row (a stacked matmul), so that a box's enclosure
    does not depend on the batch it is evaluated in: a plain ``x @ W.T`` lets BLAS block the rows,
    and its sums then depend on the batch (any order's rounding is covered by gamma_n; the
    reproducibility is what a certificate's re-push checks)."""
    return np.matmul(x[..., None, :], W.T)[..., 0, :]


# ------------------------------------------------------------------------ the policy


@register_policy
class NetworkPolicy(Policy):
    """A feed-forward network (S_L, S_R) -> (v_L, v_R) (see the module docstring): JSON
    ``{"type": "network", "program": [...]}``, built by :meth:`from_layers`, :func:`read_onnx`
    or an MLP JSON with two inputs and two outputs.

    Parameters
    ----------
    program : sequence of operations
        ``[name, ...fields]`` per operation (:data:`OPS`), vector 0 the readings.
    source : str, optional
        Where the network came from (a file name, "mlp"), kept in the JSON for the reader.
    """

    kind = "network"

    def __init__(self, program: Sequence[Sequence[Any]] | Program, source: str = ""):
        if isinstance(program, Program):
            self._program = program
        else:
            if isinstance(program, (str, bytes, Mapping)) or not isinstance(program, Sequence) or not program:
                raise ValueError("`program` must be a non-empty list of operations [name, ...]")
            self._program = Program([tuple(op) for op in program])
        if not isinstance(source, str):
            raise ValueError(f"`source` must be a string, got {shown(source)}")
        self._source = source

    @classmethod
    def from_layers(cls, layers: Sequence[Mapping[str, Any]], source: str = "mlp") -> NetworkPolicy:
        """From MLP layers (``{"weights": (out, in), "bias": (out,), "activation": name}``, as
        :class:`bvtheory.MLP`; PyTorch's ``nn.Linear`` layout), the first with in = 2 (S_L, S_R),
        the last with out = 2 (v_L, v_R)."""
        if isinstance(layers, (str, bytes, Mapping)) or not isinstance(layers, Sequence) or not layers:
            raise ValueError("`layers` must be a non-empty list of layer objects")
        parsed = [_layer_arrays(i, layer) for i, layer in enumerate(layers)]
        if parsed[0][0].shape[1] != 2:
            raise ValueError(f"layer 0: 'weights' must have in = 2 columns (the readings S_L, S_R) for a policy, got "
                             f"shape {parsed[0][0].shape}")
        ops: list[tuple] = []
        for W, b, act in parsed:
            ops.append(("affine", len(ops), W, b))
            if act != "identity":
                ops.append(("act", len(ops), act))
        return cls(ops, source)

    @property
    def program(self) -> Program:
        return self._program

    @property
    def params(self) -> np.ndarray:
        return np.empty(0)

    @property
    def n_weights(self) -> int:
        return self._program.n_weights

    def template(self, p: Sequence[sp.Symbol]) -> tuple[sp.Expr, sp.Expr]:
        return self._program.node(0)(*READINGS), self._program.node(1)(*READINGS)

    @property
    def structure_key(self) -> tuple:
        return (self.kind, self._program.digest)

    def __call__(self, readings: Any) -> np.ndarray:
        r = _readings(readings)
        v, _, _ = self._program.forward(r.reshape(-1, 2), 0)
        return v.reshape(r.shape)

    def jacobian(self, readings: Any) -> np.ndarray:
        r = _readings(readings)
        _, g, _ = self._program.forward(r.reshape(-1, 2), 1)
        assert g is not None
        return g.reshape(*r.shape[:-1], 2, 2)

    def hessian(self, readings: Any) -> np.ndarray:
        """d^2 v_i / ds_j ds_k at readings (..., 2); returns (..., 2, 2, 2)."""
        r = _readings(readings)
        _, _, h = self._program.forward(r.reshape(-1, 2), 2)
        assert h is not None
        return h.reshape(*r.shape[:-1], 2, 2, 2)

    def casadi(self, s_l: Any, s_r: Any, p: Any = None) -> tuple[Any, Any]:
        out = self._program.casadi_functions[0](s_l, s_r)
        return out[0], out[1]

    def enclose(self, box: Any) -> PolicyEnclosure:
        """Sound enclosures of (v_L, v_R) and of d(v_L, v_R)/d(S_L, S_R) over boxes of readings
        (interval bound propagation and the mean-value form; see the module docstring). A box
        whose propagation overflows gets infinite bounds (no claim), never a wrong one.

        >>> P = NetworkPolicy.from_layers([{"weights": [[0.0, -1.0], [-1.0, 0.0]], "bias": [3.0, 3.0],
        ...                                  "activation": "tanh"}])
        >>> e = P.enclose([[1.0, 1.5], [2.0, 2.5]])
        >>> bool(e.lo[0, 0] <= np.tanh(0.5) <= e.hi[0, 0])   # v_L = tanh(3 - S_R), S_R in [2, 2.5]
        True
        >>> bool(-1e-290 < e.jac_lo[0, 0, 0] <= 0.0 <= e.jac_hi[0, 0, 0] < 1e-290)   # dv_L/dS_L = 0, +- underflow
        True
        """
        b = _boxes(box)
        return PolicyEnclosure(*self._program.enclose(b))

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"type": "network", "program": self._program.to_list()}
        if self._source:
            d["source"] = self._source
        return d

    @classmethod
    def from_dict(cls, data: dict) -> NetworkPolicy:
        from .connection import _check_fields

        _check_fields(data, "network", {"program"}, {"source"})
        if not isinstance(data["program"], list):
            raise ValueError("network field 'program' must be a list of operations")
        return cls(data["program"], data.get("source", ""))

    def __reduce__(self) -> tuple:
        return (type(self), (self._program.to_list(), self._source))


def _mlp_is_policy(data: dict) -> bool:
    layers = data.get("layers")
    try:
        return (isinstance(layers, list) and bool(layers) and np.shape(layers[0]["weights"])[1:] == (2,)
                and np.shape(layers[-1]["weights"])[0] == 2)
    except (TypeError, KeyError, IndexError, ValueError):
        return False


def _mlp_policy(data: dict) -> NetworkPolicy:
    from .connection import _check_fields

    _check_fields(data, "mlp", {"layers"}, {"trainable"})
    if data.get("trainable", False):
        raise ValueError("an mlp with two inputs and two outputs is a policy with fixed weights; 'trainable' is not "
                         "supported for it")
    return NetworkPolicy.from_layers(data["layers"])


DICT_CONVERTERS.append(("mlp", _mlp_is_policy, _mlp_policy))


# ------------------------------------------------------------------------ ONNX

#: ONNX operators read on the network's path (the readings to the chosen output).
ONNX_OPERATORS = ("Gemm", "MatMul", "Add", "Sub", "Mul", "Relu", "Tanh", "Sigmoid", "Softplus", "Clip", "Identity",
                  "Flatten", "Reshape", "Squeeze", "Unsqueeze", "Expand", "Concat", "Split", "Cast", "Shape",
                  "ConstantOfShape", "Constant")
#: Operators also evaluated where every input is a constant (folded before the network runs).
ONNX_FOLDED = ("Exp", "Log", "Neg", "Div", "Pow", "Sqrt")
_FLOAT_TYPES = {1, 10, 11, 16}      # FLOAT, FLOAT16, DOUBLE, BFLOAT16


class _Shape:
    """The value of Shape(x) for a batch tensor x: (batch, width)."""

    def __init__(self, width: int):
        self.width = width


def _is_onnx(head: bytes) -> bool:
    """An ONNX ModelProto starts with field 1, ir_version, a small varint (bytes 0x08, < 0x80):
    a cheap first check (no text, NumPy or zip file starts so); the parser decides."""
    return len(head) > 2 and head[:1] == b"\x08" and head[1] < 0x80


def read_onnx(path: str | Path, output: str | None = None) -> NetworkPolicy:
    """An ONNX model of (S_L, S_R) -> (v_L, v_R) as a :class:`NetworkPolicy` (module docstring).

    Parameters
    ----------
    path : str or Path
    output : str, optional
        The graph output to read (default: the first; Stable-Baselines3's export puts the
        actions first, then the values and log-probabilities, which are not read).

    Raises
    ------
    ValueError
        For a file that is not ONNX, a graph whose input or output is not of width 2, or an
        operator outside :data:`ONNX_OPERATORS` (named with its node).
    """
    try:
        import onnx
        from onnx import numpy_helper
    except ImportError:
        raise ValueError("reading ONNX needs the onnx package: pip install 'bvtheory[onnx]'") from None
    try:
        model = onnx.load(str(path))
    except Exception as exc:  # noqa: BLE001 - protobuf raises its own DecodeError
        raise ValueError(f"not an ONNX model ({type(exc).__name__})") from None
    g = model.graph
    consts: dict[str, np.ndarray | _Shape] = {t.name: numpy_helper.to_array(t) for t in g.initializer}
    for t in g.initializer:
        if t.data_type not in _FLOAT_TYPES | {6, 7}:     # + INT32, INT64 (shapes, axes)
            raise ValueError(f"initialiser {t.name!r} has ONNX data type {t.data_type}; float32 and float64 are read")
    inputs = [i for i in g.input if i.name not in consts]
    if len(inputs) != 1:
        raise ValueError(f"the ONNX graph must have one input (the readings S_L, S_R), got {[i.name for i in inputs]}")
    dims = inputs[0].type.tensor_type.shape.dim
    width = dims[-1].dim_value if len(dims) and dims[-1].HasField("dim_value") else None
    if len(dims) > 2 or (width is not None and width != 2):
        shape = [d.dim_value if d.HasField("dim_value") else (d.dim_param or "?") for d in dims]
        raise ValueError(f"the ONNX input {inputs[0].name!r} has shape {shape}; a policy reads (batch, 2): the "
                         "readings (S_L, S_R)")
    outs = [o.name for o in g.output]
    if not outs:
        raise ValueError("the ONNX graph has no output")
    target = outs[0] if output is None else output
    if target not in outs:
        raise ValueError(f"`output` {shown(target)} is not an output of the graph; outputs: {outs}")
    producer = {name: node for node in g.node for name in node.output}
    needed: set[str] = set()
    stack = [target]
    while stack:
        name = stack.pop()
        if name in needed or name not in producer:
            continue
        needed.add(name)
        stack.extend(i for i in producer[name].input if i)
    ops: list[tuple] = []
    vec: dict[str, int] = {inputs[0].name: 0}
    widths = [2]

    def emit(op: tuple, width: int) -> int:
        ops.append(op)
        widths.append(width)
        return len(widths) - 1

    for node in g.node:
        if not any(o in needed for o in node.output):
            continue
        where = f"operator {node.op_type} (node {node.name or node.output[0]!r})"
        attrs = {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}
        ins = list(node.input)
        if all(i in consts or not i for i in ins) and node.op_type not in ("Shape", "ConstantOfShape") \
                and not any(isinstance(consts.get(i), _Shape) for i in ins):
            consts[node.output[0]] = _fold(node.op_type, [consts[i] if i else None for i in ins], attrs, where)
            continue
        if node.op_type not in ONNX_OPERATORS:
            raise ValueError(f"{where} is not supported; supported on the network's path: {', '.join(ONNX_OPERATORS)}")
        out = node.output[0]
        _read_node(node.op_type, ins, node.output, attrs, where, consts, vec, widths, emit)
        if out not in vec and out not in consts:
            raise ValueError(f"{where}: could not be read")
    if target in consts:
        raise ValueError(f"the output {target!r} does not depend on the graph's input")
    if widths[vec[target]] != 2:
        raise ValueError(f"the output {target!r} has width {widths[vec[target]]}; a policy sets 2 wheel speeds "
                         "(v_L, v_R)")
    k = vec[target]
    if k == 0:
        ops.append(("act", 0, "identity"))
    elif k != len(widths) - 1:
        ops.append(("act", k, "identity"))
    return NetworkPolicy(ops, source=Path(path).name)


def _fold(op: str, args: list, attrs: dict, where: str) -> np.ndarray:
    """A node on constants only, evaluated in double (or kept integer for shapes)."""
    from onnx import numpy_helper

    def f(i: int) -> np.ndarray:
        return np.asarray(args[i])
    if op == "Constant":
        if "value" in attrs:
            return numpy_helper.to_array(attrs["value"])
        for key in ("value_float", "value_floats", "value_int", "value_ints"):
            if key in attrs:
                return np.asarray(attrs[key])
        raise ValueError(f"{where}: only tensor or number values are read")
    unary: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        "Exp": np.exp, "Log": np.log, "Neg": np.negative, "Sqrt": np.sqrt, "Identity": lambda a: a,
             "Relu": lambda a: np.maximum(a, 0), "Tanh": np.tanh}
    binary: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
        "Add": np.add, "Sub": np.subtract, "Mul": np.multiply, "Div": np.divide, "Pow": np.power}
    if op in unary:
        return unary[op](f(0).astype(float))
    if op in binary:
        a, b = f(0), f(1)
        if op == "Div" and a.dtype.kind in "iu" and b.dtype.kind in "iu":
            return a // b
        return binary[op](a, b)
    if op == "Cast":
        return f(0).astype(float) if attrs.get("to") in _FLOAT_TYPES else f(0).astype(np.int64)
    if op in ("Reshape", "Squeeze", "Unsqueeze", "Flatten"):
        return f(0)
    if op == "Concat":
        return np.concatenate([np.atleast_1d(np.asarray(a)) for a in args], axis=int(attrs.get("axis", 0)))
    raise ValueError(f"{where} on constants is not supported; folded: {', '.join(ONNX_FOLDED)} and the operators "
                     f"{', '.join(ONNX_OPERATORS)}")


def _per_sample(c: Any, width: int, where: str) -> np.ndarray:
    """A constant broadcast against a batch tensor (batch, width): its per-sample vector."""
    a = np.asarray(c, dtype=float)
    if a.ndim >= 2 and a.shape[0] == 1:
        a = a.reshape(a.shape[1:])
    if a.ndim > 1 or a.size not in (1, width):
        raise ValueError(f"{where}: a constant of shape {np.shape(c)} does not broadcast per sample against width "
                         f"{width}")
    return np.broadcast_to(a.ravel() if a.ndim else a, (width,)).astype(float)


def _read_node(op: str, ins: list[str], outs: Sequence[str], attrs: dict, where: str, consts: dict, vec: dict,
               widths: list[int], emit: Any) -> None:
    out = outs[0]

    def var(name: str) -> int:
        if name not in vec:
            raise ValueError(f"{where}: input {name!r} is expected to be the network's (batch) tensor")
        return vec[name]

    if op == "Shape":
        vec_in = var(ins[0])
        consts[out] = _Shape(widths[vec_in])
        return
    if op == "ConstantOfShape":
        shape = consts.get(ins[0])
        value = float(np.asarray(onnx_value(attrs.get("value"))).ravel()[0]) if "value" in attrs else 0.0
        if isinstance(shape, _Shape):
            consts[out] = np.full((1, shape.width), value)
        else:
            consts[out] = np.full(np.asarray(shape, dtype=np.int64), value)
        return
    if op == "Constant":
        consts[out] = _fold(op, [], attrs, where)
        return
    if op == "Gemm":
        if attrs.get("transA", 0):
            raise ValueError(f"{where}: transA = 1 (the batch as columns) is not read")
        x = var(ins[0])
        if ins[1] not in consts:
            raise ValueError(f"{where}: the second input must be a weight matrix (an initialiser)")
        B = np.asarray(consts[ins[1]], float)
        W = (B if attrs.get("transB", 0) else B.T) * float(attrs.get("alpha", 1.0))
        if W.ndim != 2 or W.shape[1] != widths[x]:
            raise ValueError(f"{where}: weights of shape {B.shape} do not fit an input of width {widths[x]}")
        b = None
        if len(ins) > 2 and ins[2]:
            b = _per_sample(np.asarray(consts[ins[2]], float) * float(attrs.get("beta", 1.0)), W.shape[0], where)
        vec[out] = emit(("affine", x, W, b), W.shape[0])
        return
    if op == "MatMul":
        x = var(ins[0])
        if ins[1] not in consts:
            raise ValueError(f"{where}: the second input must be a weight matrix (an initialiser)")
        B = np.asarray(consts[ins[1]], float)
        if B.ndim != 2 or B.shape[0] != widths[x]:
            raise ValueError(f"{where}: weights of shape {B.shape} do not fit an input of width {widths[x]}")
        vec[out] = emit(("affine", x, B.T, None), B.shape[1])
        return
    if op in ("Add", "Sub", "Mul"):
        a_var, b_var = ins[0] in vec, ins[1] in vec
        if a_var and b_var:
            x, y = vec[ins[0]], vec[ins[1]]
            if widths[x] != widths[y]:
                raise ValueError(f"{where}: widths {widths[x]} and {widths[y]} differ")
            vec[out] = emit((op.lower(), x, y), widths[x])
            return
        x = vec[ins[0]] if a_var else var(ins[1])
        c = _per_sample(consts[ins[1] if a_var else ins[0]], widths[x], where)
        if op == "Add":
            vec[out] = emit(("addc", x, c), widths[x])
        elif op == "Mul":
            vec[out] = emit(("mulc", x, c), widths[x])
        elif a_var:                                            # x - c
            vec[out] = emit(("addc", x, -c), widths[x])
        else:                                                  # c - x
            k = emit(("mulc", x, np.full(widths[x], -1.0)), widths[x])
            vec[out] = emit(("addc", k, c), widths[x])
        return
    if op in ("Relu", "Tanh", "Sigmoid", "Softplus"):
        x = var(ins[0])
        vec[out] = emit(("act", x, op.lower()), widths[x])
        return
    if op == "Clip":
        x = var(ins[0])
        lo = consts[ins[1]] if len(ins) > 1 and ins[1] else attrs.get("min", -np.inf)
        hi = consts[ins[2]] if len(ins) > 2 and ins[2] else attrs.get("max", np.inf)
        lo_v, hi_v = (np.broadcast_to(np.asarray(v, float).ravel()[0], (widths[x],)) for v in (lo, hi))
        vec[out] = emit(("clip", x, np.maximum(lo_v, -1e308), np.minimum(hi_v, 1e308)), widths[x])
        return
    if op in ("Identity", "Cast", "Flatten", "Reshape", "Squeeze", "Unsqueeze", "Expand"):
        x = var(ins[0])
        if op == "Cast" and attrs.get("to") not in _FLOAT_TYPES:
            raise ValueError(f"{where}: a cast to ONNX type {attrs.get('to')} (not floating point) is not read")
        if op == "Flatten" and int(attrs.get("axis", 1)) != 1:
            raise ValueError(f"{where}: axis {attrs.get('axis')} (only axis 1, keeping the batch axis, is read)")
        if op == "Reshape":
            shape = np.asarray(consts.get(ins[1]), dtype=np.int64) if ins[1] in consts else None
            if shape is None or shape.ndim != 1 or shape.size != 2 or shape[1] not in (widths[x], -1):
                raise ValueError(f"{where}: only a reshape to (batch, {widths[x]}) is read, got "
                                 f"{None if shape is None else shape.tolist()}")
        if op == "Expand":
            shape = consts.get(ins[1])
            if not (isinstance(shape, _Shape) and shape.width == widths[x]):
                ok = shape is not None and not isinstance(shape, _Shape) and np.asarray(shape).size <= 2 \
                    and int(np.asarray(shape).ravel()[-1]) in (1, widths[x])
                if not ok:
                    raise ValueError(f"{where}: only an expansion that keeps the width {widths[x]} is read")
        if op in ("Squeeze", "Unsqueeze"):
            axes = attrs.get("axes")
            if axes is None and len(ins) > 1 and ins[1]:
                axes = np.asarray(consts[ins[1]]).ravel().tolist()
            if op == "Squeeze" and axes is not None and any(int(a) in (1, -1) for a in axes) and widths[x] != 1:
                raise ValueError(f"{where}: squeezing the feature axis of width {widths[x]} is not read")
        vec[out] = x
        return
    if op == "Concat":
        if int(attrs.get("axis", 1)) not in (1, -1):
            raise ValueError(f"{where}: only concatenation on the feature axis (1 or -1) is read")
        parts = []
        for name in ins:
            if name in vec:
                parts.append(vec[name])
            else:
                raise ValueError(f"{where}: concatenating a constant {name!r} is not read")
        vec[out] = emit(("concat", tuple(parts)), sum(widths[p] for p in parts))
        return
    if op == "Split":
        x = var(ins[0])
        if int(attrs.get("axis", 0)) not in (1, -1):
            raise ValueError(f"{where}: only a split on the feature axis (1 or -1) is read")
        sizes = attrs.get("split")
        if sizes is None and len(ins) > 1 and ins[1]:
            sizes = np.asarray(consts[ins[1]]).ravel().tolist()
        if sizes is None:
            n = int(attrs.get("num_outputs", len(outs)))
            step = -(-widths[x] // n)
            sizes = [min(step, widths[x] - i * step) for i in range(n)]
        start = 0
        for name, size in zip(outs, sizes):
            vec[name] = emit(("slice", x, start, start + int(size)), int(size))
            start += int(size)
        return
    raise ValueError(f"{where} is not supported")


def onnx_value(t: Any) -> Any:
    from onnx import numpy_helper

    return numpy_helper.to_array(t) if t is not None else 0.0


def _read_onnx_file(path: Path) -> Policy:
    return read_onnx(path)


register_policy_reader("an ONNX model of (S_L, S_R) -> (v_L, v_R)", _is_onnx, _read_onnx_file)


# ------------------------------------------------------------------------ Stable-Baselines3 model files

#: Stable-Baselines3 algorithms whose ``policy(obs, deterministic=True)`` returns the action first
#: (actor-critic policies): the export recipe below applies to them.
SB3_ALGORITHMS = ("PPO", "A2C")


def _is_sb3_zip(head: bytes) -> bool:
    """``model.save(...)`` writes a zip whose first member is ``data`` (an .npz's are ``*.npy``)."""
    return head.startswith(b"PK\x03\x04") and head[30:34] == b"data"


def read_sb3(path: str | Path) -> NetworkPolicy:
    """A Stable-Baselines3 model file (``model.save(path)``, PPO or A2C) as a :class:`NetworkPolicy`:
    ``ALGO.load(path).policy``'s deterministic action, exported by SB3's documented ONNX recipe
    (``torch.onnx.export`` of a module returning ``policy(obs, deterministic=True)``) and read
    by :func:`read_onnx`: the same path as a user's own export. Needs stable-baselines3, torch
    and onnx (``pip install 'bvtheory[rl,onnx]'``)."""
    import zipfile

    try:
        import stable_baselines3 as sb3
        import torch  # noqa: F401  (from_sb3 exports with it)
    except ImportError:
        raise ValueError("reading a Stable-Baselines3 model file needs stable-baselines3 and torch: "
                         "pip install 'bvtheory[rl,onnx]'") from None
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data").decode("utf-8"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        raise ValueError("not a Stable-Baselines3 model file (a zip with a 'data' member)") from None
    if not isinstance(data, dict) or "policy_class" not in data:
        raise ValueError("not a Stable-Baselines3 model file (its 'data' member names no policy_class)")
    errors: list[str] = []
    for name in SB3_ALGORITHMS:        # the file does not name its algorithm: each loader checks its own
        try:
            model = getattr(sb3, name).load(str(path), device="cpu")
            break
        except Exception as exc:  # noqa: BLE001 - SB3 raises many kinds; the message lists them
            errors.append(f"{name}: {type(exc).__name__}")
    else:
        raise ValueError(f"a Stable-Baselines3 model file of {', '.join(SB3_ALGORITHMS)} was expected; loading failed "
                         f"({'; '.join(errors)})")
    return NetworkPolicy(from_sb3(model).program, source=Path(path).name)


def from_sb3(model: Any) -> NetworkPolicy:
    """A Stable-Baselines3 model in memory (PPO or A2C, observing (S_L, S_R) and setting (v_L, v_R)):
    its deterministic action exported by SB3's documented ONNX recipe and read by :func:`read_onnx`."""
    import tempfile

    import torch as th

    if tuple(model.observation_space.shape) != (2,) or tuple(model.action_space.shape) != (2,):
        raise ValueError(f"the model observes shape {model.observation_space.shape} and acts with shape "
                         f"{model.action_space.shape}; a policy of bvtheory observes (S_L, S_R) and sets (v_L, v_R)")

    class OnnxableSB3Policy(th.nn.Module):      # SB3's documented export ("Exporting models")
        def __init__(self, policy: Any):
            super().__init__()
            self.policy = policy

        def forward(self, observation: Any) -> Any:
            return self.policy(observation, deterministic=True)

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "policy.onnx"
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            th.onnx.export(OnnxableSB3Policy(model.policy), (th.randn(1, 2),), str(out), opset_version=17,
                           input_names=["input"], dynamo=False)
        P = read_onnx(out)
    return NetworkPolicy(P.program, source="stable-baselines3")


def _read_sb3_file(path: Path) -> Policy:
    return read_sb3(path)


register_policy_reader("a Stable-Baselines3 model file (model.save's .zip, PPO or A2C)", _is_sb3_zip, _read_sb3_file)
