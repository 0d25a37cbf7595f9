"""The stimulus: a smooth non-negative scalar field S(x, y) with its source (paper, section 2).

A :class:`Stimulus` holds one sympy expression in the real symbols ``x`` and ``y``. Every
numeric form (NumPy value, gradient and Hessian; CasADi) is generated from that expression,
so there is one definition of each field.

Built-ins (section 3.1 and 3.2 of the paper, with its values g0 = 4, eta = 0.25):

* :func:`inverse_square`: S = g0 / (1 + eta r^2), light from a source at height 1/sqrt(eta);
* :func:`inverse_distance`: S = g0 / sqrt(1 + eta r^2), sound from a source at that height.

Stimuli add: ``S1 + S2`` is the superposition, whose source is the location of its largest
maximum (found numerically from each component's source).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp

from ._validate import real_array, shown
from .expressions import exact_str, numpy_modules, parse, to_casadi

X, Y = sp.Symbol("x", real=True), sp.Symbol("y", real=True)

#: Paper, section 3.1 and 3.2: g0 = 4 and eta = 0.25 for both stimuli.
PAPER_G0 = 4.0
PAPER_ETA = 0.25

#: Relative spread of S over angles about the source below which a stimulus counts as radial.
RADIAL_RTOL = 1e-10
#: Grid points per side of :meth:`Stimulus.check_region` (a 201 x 201 grid: 0.05 spacing on the
#: paper's 10 x 10 square, finer than the vehicle's sensor separation).
REGION_GRID = 201
#: The source must be the maximum: no point may have S larger than S(source) by more than this
#: (relative; the same tolerance as "s0 is the peak", bvtheory._attractor.PEAK_RTOL).
SOURCE_RTOL = 1e-9
#: The source passes at once if |grad S| <= SOURCE_GRAD_ATOL * max(1, S(source)) and the Hessian
#: has no eigenvalue above that (a stationary maximum, possibly flat along a ridge); otherwise S is
#: probed on rings of these radii around it (16 angles each) and maximised from the best probe.
SOURCE_GRAD_ATOL = 1e-12
SOURCE_PROBE_RADII = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 0.3, 1.0, 3.0, 10.0)


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be a real number, got {shown(value)}") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"`{name}` must be a finite number > 0, got {shown(value)}")
    return v


def _point(name: str, value: Any) -> tuple[float, float]:
    if isinstance(value, (str, bytes)):
        raise TypeError(f"`{name}` must be a pair (x, y), got {shown(value)}")
    try:
        p = tuple(float(v) for v in real_array(name, value).ravel())
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be a pair of numbers (x, y), got {shown(value)}") from None
    if len(p) != 2 or not all(math.isfinite(v) for v in p):
        raise ValueError(f"`{name}` must be a finite pair (x, y), got {shown(value)}")
    return p  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class Stimulus:
    """A stimulus field S(x, y) >= 0 with its source (the maximum).

    Parameters
    ----------
    expr : sympy.Expr
        Expression in the real symbols ``x`` and ``y`` (:data:`X`, :data:`Y`).
    source : (float, float)
        Where S is largest. Checked: S must be finite and >= 0 there.
    spec : dict
        JSON-safe description that rebuilds this stimulus (see :meth:`to_dict`).

    Use :func:`inverse_square`, :func:`inverse_distance` or :meth:`from_expr` rather than
    the constructor.

    Examples
    --------
    >>> S = inverse_square()
    >>> float(S(0.0, 0.0)), float(S(2.0, 0.0))
    (4.0, 2.0)
    """

    expr: sp.Expr
    source: tuple[float, float] = (0.0, 0.0)
    spec: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        extra = {str(s) for s in self.expr.free_symbols} - {"x", "y"}
        if extra:
            raise ValueError(f"`expr` may only use the symbols x and y, got {sorted(extra)}")
        object.__setattr__(self, "source", _point("source", self.source))
        with np.errstate(all="ignore"):
            s0 = self.value(*self.source)
        if not np.isfinite(s0):
            raise ValueError(f"`expr` is not finite at the source {self.source}: S = {s0}")
        if s0 < 0:
            raise ValueError(f"`expr` is negative at the source {self.source}: S = {s0}")
        if self.spec.get("type") not in STIMULI:  # the built-ins peak at their centre by construction
            self._check_source()

    def _check_source(self) -> None:
        """Refuse a ``source`` that is not where S is largest nearby (module constants SOURCE_*)."""
        peak = self.peak
        scale = max(1.0, abs(peak))
        cx, cy = self.source
        with np.errstate(all="ignore"):
            g = self.gradient(cx, cy)
            h = self.hessian(cx, cy)
        if np.all(np.isfinite(g)) and np.all(np.isfinite(h)) and np.linalg.norm(g) <= SOURCE_GRAD_ATOL * scale \
                and np.max(np.linalg.eigvalsh(h)) <= SOURCE_GRAD_ATOL * scale:
            return
        ang = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
        rr, aa = np.meshgrid(np.asarray(SOURCE_PROBE_RADII), ang)
        px, py = (cx + rr * np.cos(aa)).ravel(), (cy + rr * np.sin(aa)).ravel()
        if np.all(np.isfinite(g)) and np.linalg.norm(g) > 0:  # uphill, where the rings may be too coarse
            u = g / np.linalg.norm(g)
            t = np.asarray(SOURCE_PROBE_RADII)
            px, py = np.concatenate([px, cx + t * u[0]]), np.concatenate([py, cy + t * u[1]])
        with np.errstate(all="ignore"):
            v = np.where(np.isfinite(vals := self.value(px, py)), vals, -np.inf)
        i = int(np.argmax(v))
        if not v[i] > peak + SOURCE_RTOL * scale:
            return
        where, top = self._climb((float(px[i]), float(py[i])))
        raise ValueError(_not_the_source(self.source, peak, where, top, "found by climbing from the source"))

    def _climb(self, start: tuple[float, float]) -> tuple[tuple[float, float], float]:
        """A local maximum of S from ``start`` (trust region with the exact Hessian, else Nelder-Mead)."""
        from scipy.optimize import minimize

        def f(p: np.ndarray) -> float:
            with np.errstate(all="ignore"):
                val = float(self.value(p[0], p[1]))
            return -val if math.isfinite(val) else math.inf

        best = (start, -f(np.array(start)))
        for method in ("trust-exact", "Nelder-Mead"):
            try:
                with np.errstate(all="ignore"):
                    kw: dict[str, Any] = ({"jac": lambda p: -self.gradient(p[0], p[1]),
                                           "hess": lambda p: -self.hessian(p[0], p[1]), "options": {"gtol": 1e-12}}
                                          if method == "trust-exact" else
                                          {"options": {"xatol": 1e-12, "fatol": 1e-15, "maxiter": 4000}})
                    res = minimize(f, np.array(start, float), method=method, **kw)
            except (ValueError, np.linalg.LinAlgError, ArithmeticError):
                continue
            if np.all(np.isfinite(res.x)) and -res.fun > best[1]:
                best = ((float(res.x[0]), float(res.x[1])), float(-res.fun))
            if res.success and np.all(np.isfinite(res.x)):
                break
        return best

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_expr(cls, expr: str | sp.Expr, source: Sequence[float] = (0.0, 0.0)) -> Stimulus:
        """A stimulus from text or a sympy expression in ``x`` and ``y``.

        The text is parsed without ``eval`` (:func:`bvtheory.expressions.parse`).

        Examples
        --------
        >>> S = Stimulus.from_expr("3*exp(-(x**2 + 2*y**2)/4)")
        >>> float(S.peak)
        3.0
        """
        e = parse(expr, ("x", "y"), argname="expr")
        src = _point("source", source)
        return cls(e, src, {"type": "expr", "expr": exact_str(e), "source": list(src)})

    @classmethod
    def from_dict(cls, data: dict) -> Stimulus:
        """Rebuild a stimulus from :meth:`to_dict` output."""
        if not isinstance(data, dict) or "type" not in data:
            raise ValueError("stimulus data must be a dict with a 'type' field")
        kind = data["type"]
        if kind == "sum":
            terms = [cls.from_dict(t) for t in data.get("terms", [])]
            if len(terms) < 2:
                raise ValueError("a 'sum' stimulus needs at least two 'terms'")
            return functools.reduce(lambda a, b: a + b, terms)
        if kind == "expr":
            text = data.get("expr")
            if not isinstance(text, str):
                raise ValueError("stimulus field 'expr' must be a string")
            return cls.from_expr(text, data.get("source", (0.0, 0.0)))
        if kind in STIMULI:
            kwargs = {k: v for k, v in data.items() if k != "type"}
            return STIMULI[kind](**kwargs)
        raise ValueError(f"unknown stimulus type {shown(kind)}; known: {sorted([*STIMULI, 'expr', 'sum'])}")

    def to_dict(self) -> dict:
        """A JSON-safe dict that :meth:`from_dict` turns back into this stimulus."""
        return dict(self.spec)

    def __add__(self, other: Stimulus) -> Stimulus:
        if not isinstance(other, Stimulus):
            return NotImplemented
        expr = self.expr + other.expr
        terms = [*(self._terms()), *(other._terms())]
        candidates = [t.source for t in terms]
        best = max((_maximise(expr, c) for c in candidates), key=lambda p: p[1])
        return Stimulus(expr, best[0], {"type": "sum", "terms": [t.to_dict() for t in terms]})

    def _terms(self) -> list[Stimulus]:
        if self.spec.get("type") == "sum":
            return [Stimulus.from_dict(t) for t in self.spec["terms"]]
        return [self]

    @property
    def sources(self) -> list[tuple[float, float]]:
        """The component sources: one for a single stimulus, one per term for a sum."""
        return [t.source for t in self._terms()]

    # ----------------------------------------------------------------- numerics
    @functools.cached_property
    def _np(self) -> tuple[Callable, Callable, Callable]:
        grad = [sp.diff(self.expr, v) for v in (X, Y)]
        hess = [[sp.diff(g, v) for v in (X, Y)] for g in grad]
        mods = numpy_modules(self.expr)
        f = sp.lambdify((X, Y), self.expr, mods, cse=True)
        g = sp.lambdify((X, Y), grad, mods, cse=True)
        h = sp.lambdify((X, Y), hess, mods, cse=True)
        return f, g, h

    def value(self, x: Any, y: Any) -> np.ndarray:
        """S at points (x, y); arrays broadcast. Returns an array of the broadcast shape."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return np.broadcast_to(self._np[0](x, y), x.shape).astype(float)

    __call__ = value

    def gradient(self, x: Any, y: Any) -> np.ndarray:
        """grad S at points (x, y): shape (..., 2)."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        g = self._np[1](x, y)
        return np.stack([np.broadcast_to(c, x.shape) for c in g], axis=-1).astype(float)

    def hessian(self, x: Any, y: Any) -> np.ndarray:
        """Hessian of S at points (x, y): shape (..., 2, 2)."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        h = self._np[2](x, y)
        rows = [np.stack([np.broadcast_to(c, x.shape) for c in r], axis=-1) for r in h]
        return np.stack(rows, axis=-2).astype(float)

    def casadi(self, x: Any, y: Any) -> Any:
        """S as a CasADi expression of CasADi (or float) ``x`` and ``y``."""
        return to_casadi(self.expr, {X: x, Y: y})

    @functools.cached_property
    def casadi_function(self) -> Any:
        """CasADi Function ``S(xy[2]) -> S``."""
        import casadi as ca

        p = ca.SX.sym("xy", 2)
        return ca.Function("S", [p], [self.casadi(p[0], p[1])], ["xy"], ["S"])

    @property
    def peak(self) -> float:
        """S(source), the largest value of the stimulus."""
        return float(self.value(*self.source))

    def check_region(self, half_width: float, n: int = REGION_GRID) -> None:
        """Raise ValueError if S is negative or not finite anywhere on an ``n`` x ``n`` grid of the
        square [xs - h, xs + h] x [ys - h, ys + h] around the source, or larger there than at the
        source (which must be the maximum); the message names the point.

        A vehicle that samples such a field would read a nonsense stimulus (a negative or
        undefined light); analysis and learning call this before they start.

        Examples
        --------
        >>> Stimulus.from_expr("1 - x**2/4").check_region(5.0)
        Traceback (most recent call last):
        ...
        ValueError: stimulus is negative at (-5, -5): S = -5.25 (checked on [-5, 5] x [-5, 5])
        """
        h = float(half_width)
        if not math.isfinite(h) or h <= 0:
            raise ValueError(f"`half_width` must be a finite number > 0, got {shown(half_width)}")
        # the stimulus is immutable: a square that passed once passes again (check, basins and
        # the proof each ask about the same square; the grid is evaluated once)
        checked = self.__dict__.setdefault("_regions_checked", set())
        if (h, int(n)) in checked:
            return
        self._check_region(h, int(n))
        checked.add((h, int(n)))

    def _check_region(self, h: float, n: int) -> None:
        cx, cy = self.source
        gx, gy = np.meshgrid(np.linspace(cx - h, cx + h, n), np.linspace(cy - h, cy + h, n))
        with np.errstate(all="ignore"):
            v = self.value(gx, gy)
        where = f"(checked on [{cx - h:g}, {cx + h:g}] x [{cy - h:g}, {cy + h:g}])"
        for bad, what in ((~np.isfinite(v), "not finite"), (v < 0, "negative")):
            if bad.any():
                i = np.unravel_index(np.argmax(bad), v.shape)
                raise ValueError(f"stimulus is {what} at ({gx[i]:g}, {gy[i]:g}): S = {v[i]:g} {where}")
        peak = self.peak
        i = np.unravel_index(np.argmax(v), v.shape)
        if v[i] > peak + SOURCE_RTOL * max(1.0, abs(peak)):
            spot, top = self._climb((float(gx[i]), float(gy[i])))
            raise ValueError(_not_the_source(self.source, peak, spot, top, where[1:-1]))

    # ----------------------------------------------------------------- geometry
    @functools.cached_property
    def radial_profile(self) -> sp.Expr | None:
        """S as a sympy function of the distance ``r`` from the source, or None if S is not
        radially symmetric about its source.

        Symmetry is tested numerically (spread over 16 angles at 6 radii below
        :data:`RADIAL_RTOL`), then the profile is S(source + (r, 0)).
        """
        cx, cy = self.source
        radii = np.array([0.1, 0.5, 1.0, 2.0, 4.0, 8.0])
        angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        rr, aa = np.meshgrid(radii, angles)
        vals = self.value(cx + rr * np.cos(aa), cy + rr * np.sin(aa))
        scale = np.maximum(np.abs(vals).max(axis=0), 1e-300)
        if not np.all(np.isfinite(vals)) or np.any(np.ptp(vals, axis=0) > RADIAL_RTOL * scale):
            return None
        r = sp.Symbol("r", nonnegative=True)
        # no simplify: it costs ~0.3 s and the substituted form is already in r alone
        return self.expr.subs({X: cx + r, Y: cy}, simultaneous=True)

    @property
    def is_radial(self) -> bool:
        """True if S depends only on the distance from its source."""
        return self.radial_profile is not None


def _not_the_source(source: tuple[float, float], peak: float, where: tuple[float, float], top: float,
                    checked: str) -> str:
    if not math.isfinite(top) or top > 1e100 * max(1.0, abs(peak)):
        # no source can help: the expression is at fault, not the source
        return (f"`expr` has no maximum: S grows without bound (S = {peak:.6g} at the source ({source[0]:g}, "
                f"{source[1]:g}), S = {top:.3g} at ({where[0]:.3g}, {where[1]:.3g})); a stimulus needs a maximum (its "
                "source): give an expression that has one")
    # coordinates that are zero up to rounding read as 0
    tiny = 1e-9 * max(1.0, abs(where[0]), abs(where[1]))
    x, y = (0.0 if abs(c) < tiny else c for c in where)
    return (f"`source` ({source[0]:g}, {source[1]:g}) is not the maximum of the stimulus: S = {peak:.6g} there, but "
            f"S = {top:.6g} at ({x:.6g}, {y:.6g}) ({checked}); the analysis judges the vehicle against its "
            f"source, so pass source=({x:.6g}, {y:.6g}) (command line: --source {x:.6g} {y:.6g})")


def _maximise(expr: sp.Expr, start: tuple[float, float]) -> tuple[tuple[float, float], float]:
    """Local maximum of ``expr`` from ``start`` (Newton-type, with the exact Hessian)."""
    from scipy.optimize import minimize

    mods = numpy_modules(expr)
    f = sp.lambdify((X, Y), -expr, mods)
    g = sp.lambdify((X, Y), [-sp.diff(expr, v) for v in (X, Y)], mods)
    h = sp.lambdify((X, Y), [[-sp.diff(expr, a, b) for b in (X, Y)] for a in (X, Y)], mods)
    res = minimize(lambda p: float(f(*p)), np.array(start, float),
                   jac=lambda p: np.array(g(*p), float), hess=lambda p: np.array(h(*p), float),
                   method="trust-exact", options={"gtol": 1e-12})
    p = res.x
    for _ in range(3):  # Newton polish: trust-exact stops at |grad| ~ 1e-9
        step = np.linalg.solve(np.array(h(*p), float), np.array(g(*p), float))
        if not np.all(np.isfinite(step)):
            break
        p = p - step
    return (float(p[0]), float(p[1])), float(-f(*p))


def inverse_square(g0: float = PAPER_G0, eta: float = PAPER_ETA,
                   centre: Sequence[float] = (0.0, 0.0)) -> Stimulus:
    """Inverse-square stimulus S = g0 / (1 + eta |x - c|^2) (paper, section 3.1).

    Light of intensity I0 at height h0 above the point c gives g0 = I0/h0^2, eta = 1/h0^2.

    Examples
    --------
    >>> S = inverse_square(g0=4.0, eta=0.25)
    >>> (S.gradient(2.0, 0.0) + 0.0).tolist()   # + 0.0 turns -0.0 into 0.0
    [-1.0, 0.0]
    """
    g0, eta = _positive("g0", g0), _positive("eta", eta)
    cx, cy = _point("centre", centre)
    expr = sp.Float(g0) / (1 + sp.Float(eta) * ((X - cx) ** 2 + (Y - cy) ** 2))
    return Stimulus(expr, (cx, cy), {"type": "inverse-square", "g0": g0, "eta": eta,
                                     "centre": [cx, cy]})


def inverse_distance(g0: float = PAPER_G0, eta: float = PAPER_ETA,
                     centre: Sequence[float] = (0.0, 0.0)) -> Stimulus:
    """Inverse-distance stimulus S = g0 / sqrt(1 + eta |x - c|^2) (paper, section 3.2).

    Examples
    --------
    >>> S = inverse_distance()
    >>> round(float(S(2.0, 0.0)), 12)
    2.828427124746
    """
    g0, eta = _positive("g0", g0), _positive("eta", eta)
    cx, cy = _point("centre", centre)
    expr = sp.Float(g0) / sp.sqrt(1 + sp.Float(eta) * ((X - cx) ** 2 + (Y - cy) ** 2))
    return Stimulus(expr, (cx, cy), {"type": "inverse-distance", "g0": g0, "eta": eta,
                                     "centre": [cx, cy]})


#: Built-in stimuli by the names the command line and the learner use.
STIMULI: dict[str, Callable[..., Stimulus]] = {
    "inverse-square": inverse_square,
    "inverse-distance": inverse_distance,
}


def get_stimulus(name_or_expr: str | Stimulus, **kwargs: Any) -> Stimulus:
    """A built-in stimulus by name (see :data:`STIMULI`), or one parsed from an expression."""
    if isinstance(name_or_expr, Stimulus):
        return name_or_expr
    if name_or_expr in STIMULI:
        return STIMULI[name_or_expr](**kwargs)
    if kwargs:
        raise ValueError(f"parameters {sorted(kwargs)} only apply to built-in stimuli {sorted(STIMULI)}")
    return Stimulus.from_expr(name_or_expr)
