"""Straight-line programs ("tapes") for ball arithmetic, compiled from sympy expressions.

A :class:`Tape` is the one representation of an expression list that both ball backends run:
:mod:`bvtheory.certificates._compiled` prints it as C calling FLINT's arb functions, and
:mod:`bvtheory.certificates._balls` interprets it with python-flint. Registers are
``("in", i)`` (the state inputs), ``("par", i)`` (the parameters, set once per vehicle),
``("cst", i)`` (constants: integers, rationals, floats as the exact binary numbers they are,
pi, e) and ``("tmp", i)`` (one per instruction). Common subexpressions are computed once
(``sympy.cse``); ``sin`` and ``cos`` of one argument become one ``sincos`` instruction.

Operations (``Op.op``): add sub neg mul div sqr pow (integer exponent ``imm``) sqrt exp log sin
cos sincos (``imm``: the register of the cosine) tan asin acos atan sinh cosh tanh erf abs atan2
powr (x**y = exp(y log x)) hull (the union of two balls) tab (F^(imm) of the connection, by its
table) pol (a network policy's output or derivative, ``imm`` = 100 i + 10 a + b) pdiag (W(s, s) of
a network policy, ``imm`` its order) hyp (hypot) ang (the lifted atan2 of
:class:`bvtheory.certificates._interval_forms.Ang`).
``mul`` and ``div`` are interval operations (endpoint products) where both operands are wide,
and the trigonometric functions use their end values (see the backends).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from ._interval_forms import Ang, Hull, Hyp, Pol, PolDiag, Tab

Ref = tuple[str, int]

_UNARY = {sp.exp: "exp", sp.log: "log", sp.tan: "tan", sp.asin: "asin", sp.acos: "acos", sp.atan: "atan",
          sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh", sp.erf: "erf", sp.Abs: "abs"}


@dataclass(frozen=True)
class Op:
    op: str
    out: Ref
    args: tuple[Ref, ...]
    imm: Any = None


@dataclass
class Tape:
    """A straight-line ball program: ``outputs`` from the state inputs and the parameters."""

    n_in: int
    n_par: int
    consts: list[tuple[str, Any]] = field(default_factory=list)
    ops: list[Op] = field(default_factory=list)
    outputs: list[Ref] = field(default_factory=list)
    #: temporary registers (one per instruction, two for ``sincos``)
    n_tmp: int = 0

    def uses(self, name: str) -> bool:
        return any(op.op == name for op in self.ops)


class _Builder:
    def __init__(self, inputs: Sequence[sp.Symbol], params: Sequence[sp.Symbol]) -> None:
        self.tape = Tape(len(inputs), len(params))
        self.names: dict[sp.Expr, Ref] = {s: ("in", i) for i, s in enumerate(inputs)}
        self.names.update({s: ("par", i) for i, s in enumerate(params)})
        self.const_refs: dict[tuple, Ref] = {}
        self.n_tmp = 0
        self.trig: dict[Ref, tuple[Ref, Ref]] = {}

    # ------------------------------------------------------------------ registers
    def const(self, kind: str, value: Any) -> Ref:
        key = (kind, value)
        if key not in self.const_refs:
            self.const_refs[key] = ("cst", len(self.tape.consts))
            self.tape.consts.append((kind, value))
        return self.const_refs[key]

    def emit(self, op: str, *args: Ref, imm: Any = None) -> Ref:
        out = ("tmp", self.n_tmp)
        self.n_tmp += 1
        self.tape.ops.append(Op(op, out, tuple(args), imm))
        return out

    # ------------------------------------------------------------------ numbers
    def number(self, e: sp.Expr) -> Ref:
        if e.is_Integer:
            return self.const("int", int(e))
        if e.is_Rational:
            return self.const("rat", (int(e.p), int(e.q)))
        if e.is_Float:
            # a 53-bit Float is the exact binary number it holds; a wider one is enclosed by a ball
            return self.const("float" if e._prec <= 53 else "float~", float(e))
        if e is sp.pi:
            return self.const("pi", 0)
        if e is sp.E:
            return self.const("e", 0)
        raise ValueError(f"cannot evaluate the number {e} in ball arithmetic")

    # ------------------------------------------------------------------ expressions
    def __call__(self, e: sp.Expr) -> Ref:
        if e in self.names:
            return self.names[e]
        ref = self._expr(e)
        self.names[e] = ref
        return ref

    def _expr(self, e: sp.Expr) -> Ref:
        if e.is_Number or e in (sp.pi, sp.E):
            return self.number(e)
        if e.is_Add:
            terms = list(e.args)
            pos = [t for t in terms if not _negated(t)]
            neg = [_negated(t) for t in terms if _negated(t)]
            acc: Ref | None = self(pos[0]) if pos else None
            for t in pos[1:]:
                assert acc is not None
                acc = self.emit("add", acc, self(t))
            for t in neg:
                assert t is not None
                acc = self.emit("sub", acc, self(t)) if acc is not None else self.emit("neg", self(t))
            assert acc is not None
            return acc
        if e.is_Mul:
            num, den = [], []
            for a in e.args:
                if a.is_Pow and a.exp.is_Integer and a.exp < 0:
                    den.append(a.base if a.exp == -1 else a.base ** (-a.exp))
                else:
                    num.append(a)
            sign = 1
            if num and num[0] is sp.S.NegativeOne:
                sign, num = -1, num[1:]
            # numbers first (exact scalings), then the wide factors
            num.sort(key=lambda a: 0 if a.is_Number else 1)
            acc = self(num[0]) if num else self.const("int", 1)
            for a in num[1:]:
                acc = self.emit("mul", acc, self(a))
            if den:
                d = self(den[0])
                for a in den[1:]:
                    d = self.emit("mul", d, self(a))
                acc = self.emit("div", acc, d)
            return self.emit("neg", acc) if sign < 0 else acc
        if e.is_Pow:
            b, x = e.base, e.exp
            if x.is_Integer:
                n = int(x)
                if n == 0:
                    return self.const("int", 1)
                if n == 1:
                    return self(b)
                p = self.emit("sqr", self(b)) if abs(n) == 2 else self.emit("pow", self(b), imm=abs(n))
                return p if n > 0 else self.emit("div", self.const("int", 1), p)
            if x.is_Rational and x.q == 2:
                root = self.emit("sqrt", self(b))
                n = int(x.p)
                p = root if abs(n) == 1 else (self.emit("sqr", root) if abs(n) == 2
                                              else self.emit("pow", root, imm=abs(n)))
                return p if n > 0 else self.emit("div", self.const("int", 1), p)
            return self.emit("powr", self(b), self(x))
        if isinstance(e, (sp.sin, sp.cos)):
            arg = self(e.args[0])
            pair = self.trig.get(arg)
            if pair is None:
                out = self.emit("sincos", arg)
                cos = ("tmp", self.n_tmp)
                self.n_tmp += 1
                self.tape.ops[-1] = Op("sincos", out, (arg,), cos)
                pair = (out, cos)
                self.trig[arg] = pair
            return pair[0] if isinstance(e, sp.sin) else pair[1]
        if isinstance(e, Tab):
            return self.emit("tab", self(e.args[0]), imm=type(e).order)
        if isinstance(e, Pol):    # imm 100 i + 10 a + b: d^(a+b) v_i / ds_l^a ds_r^b
            return self.emit("pol", self(e.args[0]), self(e.args[1]), imm=100 * e.out + 10 * e.da + e.db)
        if isinstance(e, PolDiag):
            return self.emit("pdiag", self(e.args[0]), imm=int(e.order))
        if isinstance(e, Hull):
            return self.emit("hull", self(e.args[0]), self(e.args[1]))
        if isinstance(e, Hyp):
            return self.emit("hyp", self(e.args[0]), self(e.args[1]))
        if isinstance(e, Ang):
            return self.emit("ang", self(e.args[0]), self(e.args[1]))
        if isinstance(e, sp.atan2):
            return self.emit("atan2", self(e.args[0]), self(e.args[1]))
        for cls, name in _UNARY.items():
            if isinstance(e, cls):
                return self.emit(name, self(e.args[0]))
        raise ValueError(f"the checker cannot evaluate {type(e).__name__} in ball arithmetic")


def _negated(t: sp.Expr) -> sp.Expr | None:
    """t = -u with a negative numeric coefficient: u; else None."""
    if t.is_Mul and t.args[0].is_Number and t.args[0] < 0:
        c = -t.args[0]
        rest = sp.Mul(*t.args[1:])
        return rest if c == 1 else sp.Mul(c, rest, evaluate=False)
    if t.is_Number and t < 0:
        return -t
    return None


def compile_tape(exprs: Sequence[sp.Expr], inputs: Sequence[sp.Symbol], params: Sequence[sp.Symbol]) -> Tape:
    """The :class:`Tape` of ``exprs`` in the state ``inputs`` and the ``params``.

    Examples
    --------
    >>> x, p = sp.symbols("x p")
    >>> t = compile_tape([p * x ** 2 + sp.sin(x), sp.cos(x)], [x], [p])
    >>> [op.op for op in t.ops]
    ['sqr', 'mul', 'sincos', 'add']
    """
    b = _Builder(inputs, params)
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("_t"))
    for sym, sub in subs:
        b.names[sym] = b(sub)
    b.tape.outputs = [b(e) for e in reduced]
    b.tape.n_tmp = b.n_tmp
    return b.tape


def tape_to_json(t: Tape) -> dict:
    """A JSON-safe dict of a tape (floats as hex strings: exact)."""
    def imm(v: Any) -> Any:
        return list(v) if isinstance(v, tuple) else v

    def const(kind: str, v: Any) -> list:
        if kind in ("float", "float~"):
            return [kind, float(v).hex()]
        if kind == "rat":
            return [kind, [str(v[0]), str(v[1])]]
        if kind == "int":
            return [kind, str(v)]
        return [kind, v]

    return {"n_in": t.n_in, "n_par": t.n_par, "n_tmp": t.n_tmp,
            "consts": [const(k, v) for k, v in t.consts],
            "ops": [[op.op, list(op.out), [list(a) for a in op.args], imm(op.imm)] for op in t.ops],
            "outputs": [list(r) for r in t.outputs]}


def tape_from_json(d: dict) -> Tape:
    def ref(r: Any) -> Ref:
        return (str(r[0]), int(r[1]))

    def const(c: list) -> tuple[str, Any]:
        kind, v = c
        if kind in ("float", "float~"):
            return kind, float.fromhex(v)
        if kind == "rat":
            return kind, (int(v[0]), int(v[1]))
        if kind == "int":
            return kind, int(v)
        return kind, v

    ops = []
    for name, out, args, imm in d["ops"]:
        ops.append(Op(str(name), ref(out), tuple(ref(a) for a in args),
                      ref(imm) if isinstance(imm, list) else imm))
    return Tape(int(d["n_in"]), int(d["n_par"]), [const(c) for c in d["consts"]], ops,
                [ref(r) for r in d["outputs"]], int(d["n_tmp"]))
