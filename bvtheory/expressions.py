"""Safe parsing of user expressions, and translation of sympy expressions to CasADi.

Stimuli and connections may be given as text (from the API, the command line or a JSON
file written by someone else). ``sympy.sympify`` and ``parse_expr`` call ``eval`` and so
run whatever Python the text contains. This module never does: the text is parsed by
:mod:`ast`, every node is checked against a whitelist *before* anything is evaluated, and the
sympy expression is then built node by node from sympy constructors.

Accepted: numbers, the allowed symbols, ``+ - * / **``, unary minus and plus, and calls of
the elementary functions in :data:`FUNCTIONS` with positional arguments. Everything else
(attribute access, subscripts, lambdas, comprehensions, keyword arguments, strings, names
outside the whitelist) is refused with a ``ValueError`` that names what was refused.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Iterable
from typing import Any

import sympy as sp
from sympy.printing.str import StrPrinter

#: Longest accepted expression text (characters). Long enough for a 50-kernel RBF written out.
MAX_LENGTH = 20_000
#: Most AST nodes accepted in one expression.
MAX_NODES = 5_000
#: Largest magnitude of a constant exponent (x**e with |e| larger is refused: it is either a
#: typo or an attempt to make sympy expand a huge power).
MAX_EXPONENT = 64
#: Largest magnitude of a numeric constant, literal or folded.
MAX_CONSTANT = 1e100
#: Most digits in an integer literal.
MAX_DIGITS = 40

#: The elementary functions an expression may call, name -> (sympy function, arity).
FUNCTIONS: dict[str, tuple[Callable[..., sp.Expr], int]] = {
    "exp": (sp.exp, 1),
    "log": (sp.log, 1),
    "sqrt": (sp.sqrt, 1),
    "sin": (sp.sin, 1),
    "cos": (sp.cos, 1),
    "tan": (sp.tan, 1),
    "asin": (sp.asin, 1),
    "acos": (sp.acos, 1),
    "atan": (sp.atan, 1),
    "atan2": (sp.atan2, 2),
    "sinh": (sp.sinh, 1),
    "cosh": (sp.cosh, 1),
    "tanh": (sp.tanh, 1),
    "Abs": (sp.Abs, 1),
    "abs": (sp.Abs, 1),
    "erf": (sp.erf, 1),
}
#: Named constants.
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "E": sp.E}

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}


def parse(text: Any, symbols: Iterable[str], *, argname: str = "expr") -> sp.Expr:
    """Parse ``text`` into a sympy expression in the given ``symbols``, without ``eval``.

    Parameters
    ----------
    text : str or sympy.Expr
        The expression. A sympy expression is accepted as it is, after checking its free
        symbols and functions.
    symbols : iterable of str
        Names of the allowed free symbols, for example ``("x", "y")``.
    argname : str
        The argument name used in error messages.

    Returns
    -------
    sympy.Expr
        With real symbols ``sympy.Symbol(name, real=True)``.

    Examples
    --------
    >>> parse("4/(1 + 0.25*(x**2 + y**2))", ("x", "y"))
    4/(0.25*x**2 + 0.25*y**2 + 1)
    """
    names = tuple(symbols)
    table = {n: sp.Symbol(n, real=True) for n in names}
    if isinstance(text, sp.Basic):
        return _check_sympy(text, table, argname)
    if not isinstance(text, str):
        raise TypeError(f"`{argname}` must be a string or a sympy expression, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ValueError(f"`{argname}` is {len(text)} characters long; at most {MAX_LENGTH} are accepted")
    if not text.strip():
        raise ValueError(f"`{argname}` is empty")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"`{argname}` does not parse as an expression: {exc.msg} in {text!r}") from None
    n_nodes = sum(1 for _ in ast.walk(tree))
    if n_nodes > MAX_NODES:
        raise ValueError(f"`{argname}` has {n_nodes} syntax nodes; at most {MAX_NODES} are accepted")
    _Validator(table, argname).visit(tree)
    return _Builder(table, argname).visit(tree.body)


def _check_sympy(expr: sp.Basic, table: dict[str, sp.Symbol], argname: str) -> sp.Expr:
    if not isinstance(expr, sp.Expr):
        raise ValueError(f"`{argname}` must be a scalar sympy expression, got {type(expr).__name__}")
    extra = {str(s) for s in expr.free_symbols} - set(table)
    if extra:
        raise ValueError(
            f"`{argname}` uses symbols {sorted(extra)}; only {sorted(table)} are allowed"
        )
    undefined = expr.atoms(sp.core.function.AppliedUndef)
    if undefined:
        raise ValueError(f"`{argname}` contains undefined functions {sorted(map(str, undefined))}")
    # Re-express on our real symbols so that equal text gives equal expressions.
    return expr.xreplace({s: table[str(s)] for s in expr.free_symbols})  # type: ignore[return-value]


class _Validator(ast.NodeVisitor):
    """Refuse every node that is not plain arithmetic on allowed names."""

    def __init__(self, table: dict[str, sp.Symbol], argname: str):
        self.table, self.argname = table, argname

    def refuse(self, what: str) -> None:
        raise ValueError(f"`{self.argname}`: {what} is not allowed in an expression")

    def generic_visit(self, node: ast.AST) -> None:
        allowed = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.Name, ast.Call,
                   ast.Load, ast.USub, ast.UAdd, *_BINOPS)
        if not isinstance(node, allowed):
            self.refuse(f"{type(node).__name__} ({ast.unparse(node)[:40]!r})"
                        if isinstance(node, ast.expr) else type(node).__name__)
        super().generic_visit(node)

    def visit_Constant(self, node: ast.Constant) -> None:
        v: Any = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.refuse(f"the constant {v!r}")
        if isinstance(v, int) and len(str(abs(v))) > MAX_DIGITS:
            raise ValueError(f"`{self.argname}`: an integer of {len(str(abs(v)))} digits is not allowed in an "
                             f"expression (at most {MAX_DIGITS} digits)")
        if not math.isfinite(v) or abs(v) > MAX_CONSTANT:
            raise ValueError(f"`{self.argname}`: the constant {v!r} is not allowed in an expression (constants "
                             f"must be finite and at most {MAX_CONSTANT:g} in magnitude)")

    def visit_Name(self, node: ast.Name) -> None:
        if node.id not in self.table and node.id not in CONSTANTS:
            allowed = sorted(self.table) + sorted(CONSTANTS)
            self.refuse(f"the name {node.id!r} (allowed names: {', '.join(allowed)})")

    def visit_Call(self, node: ast.Call) -> None:
        if not isinstance(node.func, ast.Name):
            self.refuse(f"calling {ast.unparse(node.func)[:40]!r}")
        name = node.func.id  # type: ignore[attr-defined]
        if name not in FUNCTIONS:
            self.refuse(f"the function {name!r} (allowed: {', '.join(sorted(FUNCTIONS))})")
        if node.keywords:
            self.refuse("a keyword argument")
        if any(isinstance(a, ast.Starred) for a in node.args):
            self.refuse("a starred argument")
        arity = FUNCTIONS[name][1]
        if len(node.args) != arity:
            raise ValueError(f"`{self.argname}`: {name} takes {arity} argument(s), got {len(node.args)}")
        for a in node.args:
            self.visit(a)

    def visit_BinOp(self, node: ast.BinOp) -> None:
        if type(node.op) not in _BINOPS:
            self.refuse(f"the operator {type(node.op).__name__}")
        self.visit(node.left)
        self.visit(node.right)

    def visit_UnaryOp(self, node: ast.UnaryOp) -> None:
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            self.refuse(f"the operator {type(node.op).__name__}")
        self.visit(node.operand)


def _const_value(node: ast.AST) -> float | None:
    """The float value of a node built only of numbers, or None if it has a symbol."""
    if isinstance(node, ast.Constant):
        return float(node.value)  # type: ignore[arg-type]  # validated: int or float
    if isinstance(node, ast.UnaryOp):
        v = _const_value(node.operand)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.BinOp):
        a, b = _const_value(node.left), _const_value(node.right)
        if a is None or b is None:
            return None
        try:
            if isinstance(node.op, ast.Pow):
                if abs(b) > MAX_EXPONENT and abs(a) not in (0.0, 1.0):
                    return math.inf
                return float(a**b) if not (a < 0 and b != int(b)) else math.nan
            return {ast.Add: a + b, ast.Sub: a - b, ast.Mult: a * b,
                    ast.Div: a / b if b != 0 else math.inf}[type(node.op)]
        except (OverflowError, ZeroDivisionError):
            return math.inf
    return None


class _Builder:
    """Build the sympy expression from an already validated tree."""

    def __init__(self, table: dict[str, sp.Symbol], argname: str):
        self.table, self.argname = table, argname

    def visit(self, node: ast.AST) -> sp.Expr:
        c = _const_value(node)
        if c is not None and (not math.isfinite(c) or abs(c) > MAX_CONSTANT):
            raise ValueError(
                f"`{self.argname}`: the constant {ast.unparse(node)[:40]!r} is not a finite number "
                f"below {MAX_CONSTANT:g} in magnitude")
        if isinstance(node, ast.Constant):
            v = node.value
            return sp.Integer(v) if isinstance(v, int) else sp.Float(v)
        if isinstance(node, ast.Name):
            return self.table[node.id] if node.id in self.table else CONSTANTS[node.id]
        if isinstance(node, ast.UnaryOp):
            arg = self.visit(node.operand)
            return -arg if isinstance(node.op, ast.USub) else arg
        if isinstance(node, ast.Call):
            func = FUNCTIONS[node.func.id][0]  # type: ignore[attr-defined]
            return func(*(self.visit(a) for a in node.args))
        if isinstance(node, ast.BinOp):
            left, right = self.visit(node.left), self.visit(node.right)
            if isinstance(node.op, ast.Pow):
                e = _const_value(node.right)
                if e is not None and abs(e) > MAX_EXPONENT:
                    raise ValueError(
                        f"`{self.argname}`: the exponent {ast.unparse(node.right)[:40]!r} exceeds "
                        f"{MAX_EXPONENT} in magnitude")
                return left**right
            return {ast.Add: lambda: left + right, ast.Sub: lambda: left - right,
                    ast.Mult: lambda: left * right, ast.Div: lambda: left / right}[type(node.op)]()
        raise AssertionError(f"unvalidated node {type(node).__name__}")  # pragma: no cover


class _ExactPrinter(StrPrinter):
    """Prints floats with ``repr`` (17 significant digits) so text round trips are exact."""

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))


def numpy_modules(*exprs: Any) -> list[str]:
    """Modules for ``sympy.lambdify`` of ``exprs`` on arrays: ``["scipy", "numpy"]`` when one of
    them holds erf (NumPy has none; sympy's fallback, math.erf, takes scalars only), else
    ``["numpy"]`` (lambdify's SciPy printer costs a few tenths of a second to import).

    >>> import sympy as sp
    >>> numpy_modules(sp.erf(sp.Symbol("s"))), numpy_modules(sp.exp(sp.Symbol("s")))
    (['scipy', 'numpy'], ['numpy'])
    """
    return ["scipy", "numpy"] if any(sp.sympify(e).has(sp.erf) for e in exprs) else ["numpy"]


def exact_str(expr: sp.Expr) -> str:
    """Text for ``expr`` that :func:`parse` turns back into the same floats, bit for bit."""
    return _ExactPrinter().doprint(expr)


# --------------------------------------------------------------------------- CasADi backend


def _casadi_funcs() -> dict[type, Callable[..., Any]]:
    import casadi as ca

    return {
        sp.exp: ca.exp, sp.log: ca.log, sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan,
        sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan, sp.atan2: ca.atan2,
        sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh, sp.Abs: ca.fabs, sp.erf: ca.erf,
    }


def to_casadi(expr: sp.Expr, mapping: dict[sp.Symbol, Any]) -> Any:
    """Translate a sympy expression into a CasADi expression.

    Parameters
    ----------
    expr : sympy.Expr
        An expression in the keys of ``mapping``.
    mapping : dict
        sympy Symbol -> CasADi SX/MX (or float) to substitute for it.

    Shared sub-expressions are translated once (memoised on the sympy node), so the CasADi
    graph has the same sharing as the sympy tree.
    """
    import casadi as ca

    funcs = _casadi_funcs()
    memo: dict[sp.Basic, Any] = {}

    def tr(e: sp.Basic) -> Any:
        if e in memo:
            return memo[e]
        if e.is_Symbol:
            if e not in mapping:
                raise ValueError(f"symbol {e} has no CasADi value")
            out = mapping[e]
        elif e.is_Number or e in (sp.pi, sp.E):
            out = float(e)
        elif e.is_Add:
            args = [tr(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out + a
        elif e.is_Mul:
            args = [tr(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = out * a
        elif e.is_Pow:
            base, ex = e.args
            b = tr(base)
            if ex == sp.Rational(1, 2):
                out = ca.sqrt(b)
            elif ex == -sp.Rational(1, 2):
                out = 1 / ca.sqrt(b)
            elif ex.is_Integer and int(ex) == 2:
                out = b * b
            elif ex.is_Integer and int(ex) == -1:
                out = 1 / b
            elif ex.is_Integer:
                out = ca.constpow(b, float(ex))
            else:
                out = b ** tr(ex)
        elif type(e) in funcs:
            out = funcs[type(e)](*(tr(a) for a in e.args))
        elif hasattr(type(e), "_casadi_"):  # a function node that builds its own CasADi form (bvtheory.MLP)
            out = type(e)._casadi_(*(tr(a) for a in e.args))
        elif isinstance(e, sp.Piecewise):
            out = tr(e.args[-1][0])
            for val, cond in reversed(e.args[:-1]):
                out = ca.if_else(tr_cond(cond), tr(val), out)
        else:
            raise ValueError(f"cannot translate {type(e).__name__} to CasADi")
        memo[e] = out
        return out

    def tr_cond(c: sp.Basic) -> Any:
        ops = {sp.StrictLessThan: lambda a, b: a < b, sp.LessThan: lambda a, b: a <= b,
               sp.StrictGreaterThan: lambda a, b: a > b, sp.GreaterThan: lambda a, b: a >= b}
        if type(c) in ops:
            return ops[type(c)](tr(c.args[0]), tr(c.args[1]))
        if isinstance(c, (sp.Or, sp.And)):  # sympy merges Piecewise pieces with equal values into an Or
            join = ca.logic_or if isinstance(c, sp.Or) else ca.logic_and
            out = tr_cond(c.args[0])
            for a in c.args[1:]:
                out = join(out, tr_cond(a))
            return out
        if c is sp.true:
            return 1.0
        raise ValueError(f"cannot translate condition {c} to CasADi")

    return tr(expr)
