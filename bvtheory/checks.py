r"""The verdict on one vehicle: does its connection F do what vehicle 3a needs (paper, section 2)?

The paper asks of F: (i) the vehicle never moves backwards, F >= 0; (ii) it stops at the
source, F(S(0)) = 0; (iii) the connection is inhibitory, F' < 0. Section 3.1 calls a learned F
successful when it is positive, has negative slope and "becomes zero close to the stimulus
maximum". :func:`check` turns that into a fixed criterion over the readings the vehicle meets
when it starts in the training square [-h, h]^2 around the source (h = ``region_half_width``):

* s_lo = min of S over the square (the weakest reading: a grid of :data:`SQUARE_GRID`^2 points
  polished by L-BFGS-B; for the built-in radial stimuli this is the corner value, exactly);
  S_top = S(source); s0 = :func:`bvtheory.zero_crossing` (F, 0, S_top), the first
  sign change of F from + to -: the s0 of the rest set :func:`bvtheory.attractor`, searched once
  on the one interval [0, S(source)] and used by every condition, the basins and the stability
  verdict. If s0 < s_lo (the rest set lies outside the square's readings), (i) and (iii) are
  judged as without s0, on [s_lo, S_top], and (ii) fails.
* **(i) positivity**: F > 0 on [s_lo, s*), where s* is the true zero near s0. Sound
  formulation: with a = s0 - w, b = s0 + w (w = :data:`BRACKET`), prove F > 0 on [s_lo, a],
  F' < 0 on [a, b] and F(b) < 0. Then F has exactly one zero s* in (a, b) and F > 0 on
  [s_lo, s*): on [a, s*) because F is strictly decreasing there and F(s*) = 0. (No s0: prove
  F > 0 on [s_lo, S_top].)
* **(ii) zero crossing close to the source**: s0 exists and s0 >= :data:`S0_FRACTION` x S_top:
  the vehicle stops within the region where the stimulus is at least 3/4 of its peak. The
  paper's learned networks for rewards 1-3 cross at s0 ~ 3 to 3.5 of S(0) = 4 (section 3.1),
  which passes; the 0.75 was fixed before looking at any result here.
* **(iii) monotonicity**: F' < 0 on [s_lo, s0] (no s0: on [s_lo, S_top]), proved. (s0 is a
  float within 1e-14 of the true zero s*; when (i) holds, its bracket proof covers s0 +- w too.)
  If F'(s0) = 0 at an exact zero s0 ((4 - s)^2), F' < 0 on [s_lo, s0) is proved instead and passes:
  F is then strictly decreasing on [s_lo, s0], all the paper's F' < 0 is needed for on the readings
  below s0; the reason says F'(s0) = 0 (the rest set is non-hyperbolic there).
* **zeros of higher order**: where F' vanishes at the zero ((4 - s)^2, (3 - s)^3) the bracket
  proof of (i) cannot hold; if s0 is an exact zero (sympy proves F(c) = 0 at a rational c within
  1e-9 of s0, with F's floats taken at their exact values) of order m, F > 0 on [s_lo, c) is proved
  by Taylor's theorem, F(s) = F^(m)(xi) (s - c)^m / m!, with F^(m) of one sign next to c
  (:func:`bvtheory.intervals.prove_sign_to_zero`).
* **basin**: at least :data:`BASIN_THRESHOLD` of the start set (positions uniform in the square,
  headings within 90 degrees of the source direction) reaches the rest set. ``basin="auto"`` (the
  default) decides it by the proof :func:`bvtheory.prove_basin` (two-sensor model): a radial
  stimulus on the (r, alpha) map by ONE call of the adaptive prover that asks the question itself,
  ``decide=BASIN_THRESHOLD``, within ``basin_max_cells`` cells (:data:`PROOF_MAX_CELLS`): it starts
  on the coarse base grid ``basin_resolution``, refines only where the answer can still change and
  stops as soon as it is settled: passed when the proved ``reach`` >= 0.9, failed when
  ``1 - leave`` < 0.9 (docs/proofs.md). A radial vehicle without a rest circle (two-sensor: s0
  above S(delta/2), where no chord of length delta fits on the level circle) has nothing to reach:
  the condition fails by the rest-set analysis alone (``decided_by`` "rest set", the reason says
  there is no rest set; the proof, which could only prove "leave", is not run). Any other stimulus is proved
  in the coarse pose form (:data:`POSE_PROOF_RESOLUTION`), which rarely settles the condition at an
  affordable resolution (docs/proofs.md, "The pose form"). Only when [reach, 1 - leave] still
  straddles 0.9 after the budget (``proof["stop"]`` says why the prover stopped), or the proof does
  not apply (the continuous model), do the sampled start poses decide, and the reason says so. The
  ``basin_samples`` poses (the paper's sampler, ``seed``, :func:`bvtheory.basins`) are drawn in
  "auto" in any case and reported beside the proof (``basin_fraction``). ``basin="proof"`` never
  samples: a straddling proof leaves the condition undecided (not passed). ``basin="sample"`` is the
  sampled condition alone. ``basin_samples=0`` skips the basin condition in every mode. The entry
  says ``"decided_by": "proof" | "rest set" | "sample"`` and carries the proved ``reach``, ``leave``,
  ``unresolved`` and, in ``proof``, the prover's cells, stop reason and seconds. Where (i)-(iii)
  already fail, "auto" does not run the proof (the verdict is decided) and samples.

Proofs are interval-arithmetic proofs (:func:`bvtheory.intervals.prove_sign`); a failed one
comes with a counterexample point where the claim is false, or says it is undecided. The
attractor and the local stability verdict are reported for information; they do not enter
``passed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._basins import check_basin_sizes as check_basin_sizes  # public here: learn/ checks its configuration
from ._crossings import value_words
from ._repr import compact_repr
from ._resources import ResourceLimitError
from ._validate import shown
from .files import jsonable
from .intervals import Proof, prove_sign, prove_sign_to_zero
from .model import MODELS
from .sampling import DEFAULT_HALF_WIDTH
from .vehicle import Vehicle

#: (ii): s0 must be at least this fraction of S(source) (fixed before looking at results).
S0_FRACTION = 0.75
#: basin: at least this fraction of the sampled start poses must reach the attractor.
BASIN_THRESHOLD = 0.9
#: Default number of start poses for the basin condition.
DEFAULT_BASIN_SAMPLES = 200
#: Half-width w of the bracket [s0 - w, s0 + w] that (i) proves contains the one true zero of F.
#: 1e-7 stimulus units is far below anything a vehicle can resolve and far above the 1e-14 to
#: which zero_crossing locates s0, so F(s0 + w) is clearly negative for any F' not ~ 0 at s0.
BRACKET = 1e-7
#: Grid points per side of the square on which the smallest reading s_lo is searched.
SQUARE_GRID = 201
#: How the basin condition is decided (see the module docstring).
BASIN_MODES = ("auto", "proof", "sample")
#: Base grid of the basin proof inside check (cells in r and alpha; the adaptive prover refines
#: unresolved cells where the answer can still change, docs/proofs.md).
PROOF_RESOLUTION = 16
#: Cell budget of the proof inside check (``prove_basin``'s ``max_cells``): cells pushed in all,
#: the base grid's included. Three times the prover's own default: where a separatrix band is
#: resolved level by level, each round needs about twice the cells of the one before, and a
#: round cut short by the budget settles nothing (the slow-circling repairs of the paper's grid
#: settle at 49,404-107,108 cells, 3-8 s on 2 cores). A proof that settles sooner stops sooner.
PROOF_MAX_CELLS = 120_000
#: The pose form inside check (a non-radial stimulus): 16^3 base cells over (x, y, theta), the
#: unresolved ones refined 2 x 2 x 2 once (about 9,000 cells, 4-5 s of CPU, plus about 10 s for the
#: rest-curve target; docs/proofs.md, "The pose form"). It proves little at this resolution (leave a
#: few %, reach almost nothing), so it decides the condition rarely and the sample decides the rest,
#: saying so.
POSE_PROOF_RESOLUTION = 16
POSE_PROOF_REFINE = (2,)

CONDITIONS = ("positivity", "zero_crossing", "monotonicity", "rest_set", "basin")
_LABELS = {"positivity": "(i)   positivity", "zero_crossing": "(ii)  zero crossing",
           "monotonicity": "(iii) monotonicity", "rest_set": "attracting rest", "basin": "basin"}


@dataclass(frozen=True, eq=False)
class CheckReport:
    """Result of :func:`check`.

    Attributes
    ----------
    passed : bool
        (i), (ii), (iii) and, if sampled, the basin condition hold.
    conditions : dict
        name -> {"passed", "claim", "interval", "margin", "certificate" or "counterexample",
        "reason"} for "positivity", "zero_crossing", "monotonicity", "basin".
    s0, s_lo, s_top : float or None
        Zero crossing, weakest reading in the square, S(source).
    distance_to_peak : float or None
        S_top - s0.
    attractor : dict or None
        :meth:`bvtheory.Attractor.to_dict` (informational), or {"error": ...}.
    stability : dict or None
        :meth:`bvtheory.LocalStability.to_dict` (informational, computed on first access), or
        {"error": ...}.
    basin_fraction : float or None
        Fraction of sampled start poses that reach the attractor (None if not sampled).
    basin_proof : BasinProof or None
        The proof behind the basin condition, if one was run (``basin="auto"`` or ``"proof"``).
    reasons : list of str
        One sentence per failed condition, or one "all conditions hold" line.
    """

    passed: bool
    conditions: dict
    s0: float | None
    s_lo: float | None
    s_top: float
    distance_to_peak: float | None
    attractor: dict | None
    basin_fraction: float | None
    reasons: list
    model: str = "two-sensor"
    settings: dict = field(default_factory=dict)
    vehicle: Vehicle | None = field(default=None, repr=False)
    basins: Any = field(default=None, repr=False)
    basin_proof: Any = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)
    #: The :class:`bvtheory.Attractor` behind ``attractor`` (computed once by :func:`check` and
    #: handed to the basins, the stability verdict and the plot), or None if it could not be found.
    rest_set: Any = field(default=None, repr=False)

    __repr__ = compact_repr

    @property
    def stability(self) -> dict | None:
        """:meth:`bvtheory.LocalStability.to_dict` for this vehicle and model, or {"error": ...}.

        Informational, so computed on first access and kept: its first call for a connection
        structure builds the sympy Jacobian of the model (seconds for a 10-kernel RBF), which a
        caller that only wants ``passed`` need not wait for.
        """
        if "stability" not in self._cache:
            if self.vehicle is None:
                return None
            try:
                from .stability import local_stability

                self._cache["stability"] = local_stability(self.vehicle, self.model,
                                                           attractor=self.rest_set).to_dict()
            except Exception as exc:  # noqa: BLE001 - informational: report, never raise
                self._cache["stability"] = {"error": f"{type(exc).__name__}: {exc}"}
        return self._cache["stability"]

    def to_dict(self) -> dict:
        """JSON-safe (``json.dumps(report.to_dict(), allow_nan=False)`` works)."""
        return jsonable({"passed": self.passed, "model": self.model, "s0": self.s0, "s_lo": self.s_lo,
                       "s_top": self.s_top, "distance_to_peak": self.distance_to_peak,
                       "basin_fraction": self.basin_fraction,
                       "basin_decided_by": self.conditions.get("basin", {}).get("decided_by"),
                       "conditions": self.conditions,
                       "reasons": list(self.reasons), "attractor": self.attractor,
                       "stability": self.stability, "settings": self.settings,
                       "vehicle": self.vehicle.to_dict() if self.vehicle is not None else None})

    def __str__(self) -> str:
        st = self.settings
        lines = [f"bv.check: {'PASSED' if self.passed else 'FAILED'}  ({self.model} model, square half-width "
                 f"{st.get('region_half_width', float('nan')):g} around the source)"]
        if self.s_lo is not None:
            lines.append(f"  readings in the square: s_lo = {self.s_lo:.6g} ... S(source) = {self.s_top:.6g}; "
                         + (f"s0 = {self.s0:.6g} (S(source) - s0 = {self.distance_to_peak:.3g})"
                            if self.s0 is not None else "no zero crossing s0"))
        for name in CONDITIONS:
            c = self.conditions.get(name)
            if c is None:
                continue
            mark = "skip" if c.get("skipped") else "open" if c.get("undecided") else ("PASS" if c["passed"] else "FAIL")
            lines.append(f"  {_LABELS[name]:<20} {mark}  {c['reason']}")
        if self.attractor is not None:
            a = self.attractor
            lines.append(f"  attractor: {a.get('kind', '?')}"
                         + (f", radius {a['radius']:.6g}" if a.get("radius") is not None else "")
                         + (f" - {a['reason']}" if a.get("reason") else f" - {a.get('error', '')}"))
        if self.stability is not None:
            s = self.stability
            lines.append(f"  local stability ({s.get('model', 'continuous')}): {s.get('verdict', 'error')} - "
                         f"{s.get('reason', s.get('error', ''))}")
        lines.append("reasons:")
        lines.extend(f"  - {r}" for r in self.reasons)
        return "\n".join(lines)

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """The basin map if the basins were sampled, else the attractor; returns the axes."""
        if self.basins is not None:
            return self.basins.plot(ax=ax, **kwargs)
        if self.rest_set is not None:
            return self.rest_set.plot(ax=ax, **kwargs)
        from ._attractor import attractor

        if self.vehicle is None:
            raise ValueError("this report has no vehicle to draw")
        return attractor(self.vehicle, self.model).plot(ax=ax, **kwargs)


# ------------------------------------------------------------------------ the pieces


def weakest_reading(stimulus: Any, half_width: float) -> float:
    """min of S over the square [xs - h, xs + h] x [ys - h, ys + h] around the source.

    A :data:`SQUARE_GRID`^2 grid (corners included), then L-BFGS-B inside the square from the
    three lowest grid points.

    Examples
    --------
    >>> import bvtheory as bv
    >>> round(weakest_reading(bv.inverse_square(), 5.0), 12)   # the corner: 4 / (1 + 0.25 * 50)
    0.296296296296
    """
    from scipy.optimize import minimize

    cx, cy = stimulus.source
    g = np.linspace(-half_width, half_width, SQUARE_GRID)
    xx, yy = np.meshgrid(cx + g, cy + g)
    with np.errstate(all="ignore"):
        vals = stimulus.value(xx, yy)
    if not np.all(np.isfinite(vals)):
        raise ValueError("the stimulus is not finite everywhere in the square")
    best = float(vals.min())
    bounds = [(cx - half_width, cx + half_width), (cy - half_width, cy + half_width)]
    for i in np.argsort(vals, axis=None)[:3]:
        x0 = np.array([xx.flat[i], yy.flat[i]])
        res = minimize(lambda p: float(stimulus.value(p[0], p[1])), x0,
                       jac=lambda p: stimulus.gradient(p[0], p[1]), method="L-BFGS-B", bounds=bounds)
        if np.isfinite(res.fun):
            best = min(best, float(res.fun))
    return best


def _proof_entry(proof: Proof, passed: bool | None = None, reason: str | None = None) -> dict:
    entry = {"passed": proof.proved if passed is None else passed, "claim": proof.claim,
             "interval": [proof.lo, proof.hi], "margin": proof.margin, "reason": reason or proof.reason}
    if proof.proved:
        entry["certificate"] = {k: v for k, v in proof.certificate.items() if k != "boxes"}
    else:
        entry["counterexample"] = proof.counterexample
        entry["counterexample_value"] = proof.counterexample_value
        entry["undecided"] = [list(b) for b in proof.undecided]
    return entry


def _failed(reason: str, interval: list | None = None) -> dict:
    return {"passed": False, "claim": None, "interval": interval, "margin": None, "reason": reason}


def _positivity(F: Any, s_lo: float, s_top: float, s0: float | None) -> dict:
    if s0 is None:
        p = prove_sign(F, s_lo, s_top, sign=+1)
        if p.proved:
            return _proof_entry(p, reason=f"F > 0 on [s_lo, S(source)] = [{s_lo:.6g}, {s_top:.6g}] (proved, "
                                          f"min F >= {p.margin:.3g}): the vehicle always moves forward")
        return _proof_entry(p, reason=_counter_sentence("F > 0", p, s_lo, s_top))
    a, b = s0 - BRACKET, s0 + BRACKET
    parts = []
    if a > s_lo:
        low = prove_sign(F, s_lo, a, sign=+1)
        if not low.proved:
            return _proof_entry(low, reason=_counter_sentence("F > 0", low, s_lo, a))
        parts.append(low)
    slope = prove_sign(F, max(a, s_lo), b, sign=-1, derivative=1)
    after = prove_sign(F, b, b, sign=-1)
    if not (slope.proved and after.proved):
        # a zero of higher order ((4 - s)^2, (3 - s)^3): F' vanishes at it, so prove F > 0 up to the
        # exact zero by Taylor's theorem instead (intervals.prove_sign_to_zero)
        exact = prove_sign_to_zero(F, s_lo, s0, sign=+1) if s0 > s_lo else None
        if exact is not None and exact.proved:
            z = exact.certificate
            return _proof_entry(exact, reason=f"F > 0 on [s_lo, s0) = [{s_lo:.6g}, {z['zero']}) (proved; s0 = "
                                              f"{z['zero']} is an exact zero of order {z['order']} of F, and "
                                              f"F^({z['order']}) has one sign on [{z['taylor_interval'][0]:.6g}, s0]): "
                                              "the vehicle moves forward until it reaches s0")
        bad = slope if not slope.proved else after
        entry = _proof_entry(bad, passed=False,
                             reason=(f"F > 0 could not be proved up to the zero: near s0 = {s0:.10g}, "
                                     f"{bad.claim} is not provable ("
                                     + ("its enclosure has no finite bound" if "no finite bound" in bad.reason else
                                        "a flat or touching zero?") + "); "
                                     + (f"F > 0 is proved on [{s_lo:.6g}, s0 - {BRACKET:g}] only" if parts else "")))
        entry["interval"] = [s_lo, s0]
        return entry
    margin = parts[0].margin if parts else None
    n_boxes = sum(len(p.boxes) for p in (*parts, slope, after))
    return {"passed": True, "claim": f"F(s) > 0 for s in [{s_lo:.10g}, s*), s* the only zero of F in "
                                     f"[{a:.10g}, {b:.10g}]",
            "interval": [s_lo, s0], "margin": margin,
            "certificate": {"method": "F > 0 on [s_lo, s0 - w], F' < 0 on [s0 - w, s0 + w], F(s0 + w) < 0; "
                                      "mpmath.iv interval proofs", "bracket": [a, b], "n_boxes": n_boxes,
                            "min_F_below_bracket": margin, "max_slope_in_bracket": slope.margin,
                            "F_after_bracket": after.margin},
            "reason": f"F > 0 on [s_lo, s0) = [{s_lo:.6g}, {s0:.6g}) (proved; the zero is the only one in "
                      f"s0 +- {BRACKET:g}, where F' <= {slope.margin:.3g}): the vehicle moves forward until it "
                      "reaches s0"}


#: What the vehicle does where a counterexample puts F (or F') -- by the sign it has there, so a
#: reason never says "moves backwards" where F = 0 (:func:`bvtheory._crossings.value_words`).
_CONSEQUENCES = {
    "F < 0": "there the vehicle moves backwards",
    "F = 0": "there the vehicle stands still (it does not move forward)",
    "F <= 0": "there the vehicle stands still or moves backwards",
    "F is not a real number": "there the vehicle has no wheel speed (F is undefined)",
    "F' > 0": "there the vehicle turns away from the stimulus (inhibition reversed)",
    "F' = 0": "there F is flat: the vehicle does not turn towards the stimulus",
    "F' >= 0": "there F is flat or rising: the vehicle does not turn towards the stimulus",
    "F' is not a real number": "there F' is undefined",
}


def _counter_sentence(what: str, p: Proof, lo: float, hi: float) -> str:
    """The reason of a failed or open proof of ``what`` ("F > 0", "F' < 0") on [lo, hi]: the
    counterexample with F's actual sign there and its consequence, or why it could not be proved."""
    if p.counterexample is not None:
        v = p.counterexample_value or (float("nan"), float("nan"))
        name = "F'" if p.derivative else "F"
        words = value_words(name, *v)
        at = f"{name}({p.counterexample:.10g})"
        value = (f"{at} is not a real number" if words.endswith("not a real number") else
                 f"{at} = 0 (interval evaluation)" if words.endswith("= 0") else
                 f"{at} is in [{v[0]:.3g}, {v[1]:.3g}] (interval evaluation: {words})")
        consequence = _CONSEQUENCES.get(words, "there the claim fails")
        return f"{what} fails on [{lo:.6g}, {hi:.6g}]: {value}, so {consequence}"
    return f"{what} could not be proved on [{lo:.6g}, {hi:.6g}]: {p.reason.removeprefix('could not be proved: ')}"


def _zero_crossing_condition(F: Any, s_lo: float, s_top: float, s0: float | None) -> dict:
    need = S0_FRACTION * s_top
    interval = [need, s_top]
    if s0 is None:
        from ._crossings import zero_crossings

        ups = [c.s for c in zero_crossings(F, s_lo, s_top) if c.direction == "up"]
        f_top = float(F(s_top))
        if ups:
            why = (f"F changes sign only from - to + on [s_lo, S(source)] (at s = {ups[0]:.6g}): it increases "
                   "through zero, the vehicle never stops in front of the source (vehicle 3b-like)")
        elif f_top > 0:
            why = (f"F never reaches zero on [s_lo, S(source)] = [{s_lo:.6g}, {s_top:.6g}] (F(S(source)) = "
                   f"{f_top:.3g} > 0): the vehicle never stops, it runs through the source")
        else:
            why = (f"F is never positive on [s_lo, S(source)] (F(S(source)) = {f_top:.3g}): the vehicle never "
                   "moves forward towards the source")
        return {"passed": False, "claim": f"s0 >= {S0_FRACTION:g} * S(source) = {need:.6g}", "interval": interval,
                "margin": None, "reason": why}
    ok = s0 >= need
    return {"passed": bool(ok), "claim": f"s0 >= {S0_FRACTION:g} * S(source) = {need:.6g}", "interval": interval,
            "margin": s0 - need,
            "reason": (f"s0 = {s0:.6g} >= {S0_FRACTION:g} * S(source) = {need:.6g}: the vehicle stops where the "
                       f"stimulus is at least {S0_FRACTION:.0%} of its peak" if ok else
                       f"s0 = {s0:.6g} < {S0_FRACTION:g} * S(source) = {need:.6g}: the vehicle stops too far from "
                       f"the source, where the stimulus is only {s0 / s_top:.0%} of its peak")}


def _monotonicity(F: Any, s_lo: float, s_top: float, s0: float | None) -> dict:
    hi = s_top if s0 is None else s0
    if hi <= s_lo:
        hi = s_lo
    p = prove_sign(F, s_lo, hi, sign=-1, derivative=1)
    if not p.proved and s0 is not None and hi > s_lo:
        # F'(s0) = 0 (a zero of higher order of F): F' < 0 on [s_lo, s0) still makes F strictly
        # decreasing on [s_lo, s0], which is what (iii) asks of the readings below s0; it passes,
        # and says that the rest set is then non-hyperbolic
        exact = prove_sign_to_zero(F, s_lo, hi, sign=-1, derivative=1)
        if exact is not None and exact.proved:
            z = exact.certificate
            return _proof_entry(exact, reason=f"F' < 0 on [s_lo, s0) = [{s_lo:.6g}, {z['zero']}) and F'(s0) = 0 "
                                              f"(proved; s0 a zero of order {z['order']} of F'): F is strictly "
                                              "decreasing on [s_lo, s0]; F'(s0) = 0 makes the rest set "
                                              "non-hyperbolic (see local stability)")
    if p.proved:
        return _proof_entry(p, reason=f"F' < 0 on [{s_lo:.6g}, {'S(source)' if s0 is None else 's0'}] = "
                                      f"[{s_lo:.6g}, {hi:.6g}] (proved, max F' <= {p.margin:.3g})")
    return _proof_entry(p, reason=_counter_sentence("F' < 0", p, s_lo, hi))


def _basin_condition(vehicle: Vehicle, n: int, region: float, t_final: float | None, seed: Any,
                     model: str, att: Any = None) -> tuple[dict, Any]:
    from ._basins import basins

    b = basins(vehicle, n=n, region=region, t_final=t_final, seed=seed, model=model, attractor=att)
    frac = b.fractions["attractor"]
    lo, hi = b.intervals["attractor"]
    ok = frac >= BASIN_THRESHOLD
    others = ", ".join(f"{c} {b.fractions[c]:.0%}" for c in ("left", "moving", "elsewhere", "nonfinite")
                       if b.counts[c])
    h = b.horizon
    reason = (f"{frac:.1%} of {b.n} start poses from the square (seed {seed}) reach the attractor "
              f"(95%: {lo:.1%} - {hi:.1%}) by t = {b.t_final:g}"
              + (f" (run until settled; {h['still_moving']} still moving)" if h["auto"] else "")
              + f"; needed {BASIN_THRESHOLD:.0%}"
              + (f"; the others: {others}" if others else ""))
    if b.attractor.kind == "none":
        reason += f"; there is no rest set in the {model} model ({b.attractor.reason})"
    return ({"passed": bool(ok), "claim": f"fraction reaching the attractor >= {BASIN_THRESHOLD:g}",
             "interval": [lo, hi], "margin": frac - BASIN_THRESHOLD, "reason": reason,
             "counts": b.counts, "fractions": b.fractions, "t_final": b.t_final, "horizon": h, "n": b.n}, b)


#: Proofs already run in this process: (vehicle JSON, region, resolution) -> BasinProof (the
#: proof is deterministic; a learner or a test that checks one vehicle twice pays once).
_PROOFS: dict[tuple, Any] = {}
#: At most this many proofs are kept.
PROOF_CACHE = 16


def _prove(vehicle: Vehicle, region: float, resolution: Any, att: Any = None,
           max_cells: int = PROOF_MAX_CELLS) -> Any:
    """:func:`bvtheory.prove_basin` with check's settings (one seam: tests replace it)."""
    import json

    from .proofs import prove_basin

    key = (json.dumps(vehicle.to_dict(), sort_keys=True), region, repr(resolution), int(max_cells))
    if key not in _PROOFS:
        if len(_PROOFS) >= PROOF_CACHE:
            _PROOFS.pop(next(iter(_PROOFS)))
        if vehicle.stimulus.is_radial:
            _PROOFS[key] = prove_basin(vehicle, half_width=region, resolution=resolution, decide=BASIN_THRESHOLD,
                                       max_cells=int(max_cells), attractor=att)
        else:  # the pose form, coarse (a 3-tuple ``resolution`` is taken as the pose grid)
            three = isinstance(resolution, (tuple, list)) and len(resolution) == 3
            res = resolution if three else POSE_PROOF_RESOLUTION
            _PROOFS[key] = prove_basin(vehicle, half_width=region, resolution=res, refine=POSE_PROOF_REFINE,
                                       coordinates="pose", attractor=att)
    return _PROOFS[key]


def _pct(x: float) -> str:
    return f"{100 * x:.2f}%"


def _basin_by_proof(vehicle: Vehicle, region: float, model: str, resolution: Any,
                    att: Any = None, max_cells: int = PROOF_MAX_CELLS) -> tuple[dict | None, Any, str]:
    """(entry, proof, "") where the proof ran, else (None, None, why it does not apply).

    One call of the prover (:func:`_prove`): on a radial stimulus the adaptive prover with
    ``decide=BASIN_THRESHOLD`` within ``max_cells`` cells. Without a target (no rest circle) only
    "leave" can be proved."""
    if model != "two-sensor":
        return None, None, (f"the proof covers the two-sensor Euler map only; the {model} model is a flow whose "
                            "basin is sampled (docs/proofs-continuous.md)")
    try:
        pr = _prove(vehicle, region, resolution, att, max_cells)
    except Exception as exc:  # noqa: BLE001 - a proof that cannot run falls back or is undecided
        first = str(exc).splitlines()[0] if str(exc) else ""
        return None, None, f"the proof could not be run ({type(exc).__name__}: {first})"
    reach, leave, unres = float(pr.reach), float(pr.leave), float(pr.unresolved)
    hi = 1.0 - leave
    stats = getattr(pr, "stats", None) or {}
    stop = str(stats.get("stop", ""))
    no_circle = getattr(pr, "target", True) is None
    summary = {"reach": reach, "leave": leave, "unresolved": unres, "interval": [reach, hi],
               "cells": int(getattr(pr, "n_cells", len(getattr(pr, "label", [])))), "resolution": resolution,
               "max_cells": int(max_cells), "stop": stop, "rest_circle": not no_circle,
               "seconds": float(getattr(pr, "wall_time", float("nan")))}
    where = (f"proved (two-sensor Euler map, dt = {getattr(pr, 'dt', 0.05):g}, base grid {resolution}, "
             f"{summary['cells']} cells): "
             f"{_pct(reach)} of the start set reaches the rest circle, {_pct(leave)} leaves, {_pct(unres)} unresolved")
    if no_circle:
        where += (f"; there is no two-sensor rest circle to reach ({getattr(pr, 'reason', '')}), so only leaving "
                  "can be proved")
    if reach >= BASIN_THRESHOLD:
        passed: bool | None = True
        reason = f"{where}: reach >= {BASIN_THRESHOLD:.0%}"
    elif hi < BASIN_THRESHOLD:
        passed = False
        reason = f"{where}: at most {_pct(hi)} can reach it (1 - leave < {BASIN_THRESHOLD:.0%})"
    else:
        passed = None
        reason = (f"{where}: [reach, 1 - leave] = [{_pct(reach)}, {_pct(hi)}] straddles {BASIN_THRESHOLD:.0%}"
                  + (f" (the prover stopped: {stop})" if stop else ""))
    entry = {"passed": passed, "claim": f"fraction of the start set reaching the rest set >= {BASIN_THRESHOLD:g}",
             "interval": [reach, hi], "margin": None if passed is None else
             (reach - BASIN_THRESHOLD if passed else hi - BASIN_THRESHOLD),
             "reason": reason, "reach": reach, "leave": leave, "unresolved": unres, "proof": summary}
    return entry, pr, ""


def _no_rest_circle(vehicle: Vehicle, att: Any) -> bool:
    """Whether the rest-set analysis shows, in closed form, that there is no rest set: a radial
    stimulus whose rest set (:func:`bvtheory.attractor`) is empty (s0 above S(delta/2) in the
    two-sensor model: no chord of length delta on the level circle; F without a + to - zero)."""
    return att is not None and getattr(att, "kind", None) == "none" and vehicle.stimulus.is_radial


def _basin(vehicle: Vehicle, mode: str, n: int, region: float, t_final: float | None, seed: Any, model: str,
           resolution: Any, failed: list[str], att: Any = None,
           max_cells: int = PROOF_MAX_CELLS) -> tuple[dict, Any, Any]:
    """The basin condition in ``mode`` (module docstring): (entry, sampled Basins or None, proof or None).

    ``failed``: the conditions (i)-(iii) that already fail; "auto" then does not run the proof (the
    verdict is decided) and samples."""
    if mode == "auto" and failed:
        entry, bas = _basin_condition(vehicle, n, region, t_final, seed, model, att)
        which = f"{', '.join(failed)}, which fail{'s' if len(failed) == 1 else ''}"
        return {**entry, "decided_by": "sample", "reach": None, "leave": None, "unresolved": None,
                "reason": f"sampled (the proof was not run: the verdict is already decided by {which}): "
                          f"{entry['reason']}"}, bas, None
    if mode == "sample":
        entry, bas = _basin_condition(vehicle, n, region, t_final, seed, model, att)
        return {**entry, "decided_by": "sample", "reach": None, "leave": None, "unresolved": None}, bas, None
    empty = {"reach": None, "leave": None, "unresolved": None}
    if _no_rest_circle(vehicle, att):
        entry = {"passed": False, "claim": f"fraction of the start set reaching the rest set >= {BASIN_THRESHOLD:g}",
                 "interval": [0.0, 0.0], "margin": -BASIN_THRESHOLD, **empty, "decided_by": "rest set",
                 "reason": f"there is no rest set to reach in the {model} model ({att.reason}), so no start pose "
                           "reaches one: the basin fails without a proof over the start set"}
        if mode == "proof":
            return entry, None, None
        sampled, bas = _basin_condition(vehicle, n, region, t_final, seed, model, att)
        side = {k: sampled[k] for k in ("counts", "fractions", "t_final", "n")}
        return {**entry, **side, "sampled_interval": sampled["interval"],
                "sampled_fraction": sampled["fractions"]["attractor"],
                "reason": f"{entry['reason']} (sampled: {sampled['reason']})"}, bas, None
    proved, pr, why_not = _basin_by_proof(vehicle, region, model, resolution, att, max_cells)
    if mode == "proof":
        if proved is None:
            return {"passed": False, "undecided": True, "claim": None, "interval": None, "margin": None,
                    "decided_by": "proof", **empty, "reason": f"undecided: {why_not} (basin='proof' never samples)"}, \
                None, None
        if proved["passed"] is None:
            proved = {**proved, "passed": False, "undecided": True,
                      "reason": f"undecided: {proved['reason']} (basin='proof' never samples)"}
        return {**proved, "decided_by": "proof"}, None, pr
    # auto: the sample is drawn in any case (cheap, reported beside the proof); it decides only where the
    # proof does not
    sampled, bas = _basin_condition(vehicle, n, region, t_final, seed, model, att)
    side = {k: sampled[k] for k in ("counts", "fractions", "t_final", "n")}
    seen = (f"sampled: {sampled['reason']}")
    if proved is not None and proved["passed"] is not None:
        return {**proved, **side, "decided_by": "proof", "sampled_interval": sampled["interval"],
                "sampled_fraction": sampled["fractions"]["attractor"],
                "reason": f"{proved['reason']} ({seen})"}, bas, pr
    why = why_not if proved is None else f"the proof leaves it open: {proved['reason']}"
    extra = empty if proved is None else {k: proved[k] for k in ("reach", "leave", "unresolved", "proof")}
    return {**sampled, **extra, "decided_by": "sample", "reason": f"{why}; decided by sampling: {sampled['reason']}"}, \
        bas, pr


def _uncovered(F: Any, s_lo: float, s_top: float) -> str | None:
    """Why F (a table, say) cannot be judged on [s_lo, S(source)]: the readings outside its
    domain, which it refuses to extrapolate to; None if it covers them."""
    dom = F.domain
    if dom is None or (dom[0] <= s_lo and s_top <= dom[1]):
        return None
    gaps = ([f"[{s_lo:.6g}, {dom[0]:.6g})"] if s_lo < dom[0] else []) + \
        ([f"({dom[1]:.6g}, {s_top:.6g}]"] if s_top > dom[1] else [])
    return (f"F is defined on [{dom[0]:.6g}, {dom[1]:.6g}] only and does not extrapolate, but the vehicle meets "
            f"readings [s_lo, S(source)] = [{s_lo:.6g}, {s_top:.6g}]: {' and '.join(gaps)} not covered "
            "(extend the table to cover them)")


def _guard(fn: Any, *args: Any, what: str) -> dict:
    """Run one condition; an analysis failure becomes a failed condition with the reason."""
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001 - check() must answer, not raise, on a valid vehicle
        first = str(exc).splitlines()[0] if str(exc) else ""
        return _failed(f"{what} could not be analysed: {type(exc).__name__}: {first}")


def _check_arguments(vehicle: Vehicle, region_half_width: Any, basin_samples: Any, t_final: Any, seed: Any,
                     model: Any, basin: Any, basin_resolution: Any, basin_max_cells: Any) -> None:
    """:func:`check`'s arguments, refused in one line each before any work (the sampled basin's
    size too, with the memory and work it would need)."""
    _check_values(region_half_width, basin_samples, t_final, seed, model, basin, basin_max_cells)
    from .integrate import check_sizes

    # the proofs and roll-outs of F are generated code: the kernel limit of bv.simulate applies
    check_sizes("check", "", kernels=int(vehicle.connection.n_params), fix="")
    if basin_samples > 0 and basin != "sample" and model == "two-sensor":
        proof_resolution(basin_resolution, "r-alpha" if vehicle.stimulus.is_radial else "pose",
                         name="basin_resolution", max_cells=int(basin_max_cells))
    if basin_samples > 0 and basin != "proof":
        check_basin_sizes(int(basin_samples), t_final, kernels=int(vehicle.connection.n_params), what="check",
                          count="`basin_samples`")


def _check_values(region_half_width: Any, basin_samples: Any, t_final: Any, seed: Any, model: Any, basin: Any,
                  basin_max_cells: Any) -> None:
    """The checks of :func:`_check_arguments` that need no vehicle."""
    if isinstance(region_half_width, bool) or not isinstance(region_half_width, (int, float, np.floating,
                                                                                 np.integer)):
        raise TypeError(f"`region_half_width` must be a number, got {shown(region_half_width)}")
    if not math.isfinite(region_half_width) or region_half_width <= 0:
        raise ValueError(f"`region_half_width` must be a finite number > 0, got {shown(region_half_width)}")
    if isinstance(basin_samples, bool) or not isinstance(basin_samples, (int, np.integer)):
        raise TypeError(f"`basin_samples` must be an integer, got {shown(basin_samples)}")
    if basin_samples < 0:
        raise ValueError(f"`basin_samples` must be >= 0, got {shown(basin_samples)}")
    if model not in MODELS:
        raise ValueError(f"`model` must be one of {sorted(MODELS)}, got {shown(model)}")
    if basin not in BASIN_MODES:
        raise ValueError(f"`basin` must be one of {list(BASIN_MODES)}, got {shown(basin)}")
    if t_final is not None:
        if isinstance(t_final, bool) or not isinstance(t_final, (int, float, np.floating, np.integer)):
            raise TypeError(f"`t_final` must be a number, got {shown(t_final)}")
        if not math.isfinite(t_final) or t_final <= 0:
            raise ValueError(f"`t_final` must be a finite number > 0, got {shown(t_final)}")
    if not (seed is None or isinstance(seed, np.random.Generator)
            or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0)):
        raise TypeError(f"`seed` must be an integer >= 0, a numpy.random.Generator or None, got {shown(seed)}")
    if isinstance(basin_max_cells, bool) or not isinstance(basin_max_cells, (int, np.integer)):
        raise TypeError(f"`basin_max_cells` must be an integer, got {shown(basin_max_cells)}")
    if basin_max_cells < 1:
        raise ValueError(f"`basin_max_cells` must be >= 1 (cells the basin proof may push), got "
                         f"{shown(basin_max_cells)}")


#: The settings a :class:`CheckReport` records that are :func:`check`'s arguments (a trial file's
#: stored check is reproduced with them), and the fixed criteria it records beside them.
SETTING_ARGUMENTS = ("region_half_width", "basin_samples", "t_final", "seed", "model", "basin", "basin_resolution",
                     "basin_max_cells")
#: Settings older reports recorded that no longer set anything, accepted in a stored report and
#: dropped: ``basin_max_resolution`` was the finest base grid of a ladder of uniform proofs, which the
#: one adaptive proof within ``basin_max_cells`` replaced.
LEGACY_SETTINGS = ("basin_max_resolution",)
FIXED_CRITERIA = {"s0_fraction": S0_FRACTION, "basin_threshold": BASIN_THRESHOLD, "bracket": BRACKET}


def stored_settings(settings: Any, where: str = "the stored check") -> dict:
    """:func:`check`'s keyword arguments from a stored report's ``settings`` (a trial file's
    ``check.settings``), every field validated, so that a file can neither break the check nor
    switch a condition off silently.

    Refused, naming the field (``where`` says whose settings they are): a field :func:`check`
    does not record; a value :func:`check` would refuse; a fixed criterion (``s0_fraction``,
    ``basin_threshold``, ``bracket``) other than the one :func:`check` judges with (the stored verdict
    cannot be reproduced); ``basin_samples = 0``, which would skip the basin condition (skipping it is
    the caller's explicit choice, never a file's); a seed that was a numpy Generator (a file keeps
    only its ``repr``).

    Examples
    --------
    >>> stored_settings({"region_half_width": 5.0, "basin_samples": 64, "seed": 7, "s0_fraction": 0.75})
    {'region_half_width': 5.0, 'basin_samples': 64, 'seed': 7}
    >>> try:
    ...     stored_settings({"basin_samples": 0})
    ... except ValueError as exc:
    ...     print(str(exc)[:70])
    the stored check: setting 'basin_samples' is 0, which switches the bas
    """
    import re

    if not isinstance(settings, dict):
        raise ValueError(f"{where}: 'settings' must be an object of bv.check's settings, got {shown(settings):.60}")
    unknown = sorted(set(settings) - set(SETTING_ARGUMENTS) - set(FIXED_CRITERIA) - set(LEGACY_SETTINGS))
    if unknown:
        raise ValueError(f"{where}: unknown setting(s) {unknown}; bv.check records "
                         f"{', '.join([*SETTING_ARGUMENTS, *FIXED_CRITERIA])}")
    for k, v in FIXED_CRITERIA.items():
        if k in settings and settings[k] != v:
            raise ValueError(f"{where}: setting '{k}' is {shown(settings[k])}, but bv.check judges with {k} = {v:g} "
                             "(a fixed criterion), so the stored verdict cannot be reproduced; restore the value or "
                             "remove the field")
    out = {k: settings[k] for k in SETTING_ARGUMENTS if k in settings}
    if isinstance(out.get("seed"), str) and out["seed"].startswith("Generator("):
        raise ValueError(f"{where}: setting 'seed' is {shown(out['seed']):.60}: the check drew its start poses from a "
                         "numpy Generator, which a file cannot hold; give an integer seed")
    if not (out.get("seed") is None or (isinstance(out["seed"], int) and not isinstance(out["seed"], bool)
                                        and out["seed"] >= 0)):
        raise ValueError(f"{where}: setting 'seed' must be an integer >= 0 or null, got {shown(out['seed']):.60}")
    try:
        _check_values(out.get("region_half_width", DEFAULT_HALF_WIDTH), out.get("basin_samples", DEFAULT_BASIN_SAMPLES),
                      out.get("t_final"), out.get("seed", 0), out.get("model", "two-sensor"), out.get("basin", "auto"),
                      out.get("basin_max_cells", PROOF_MAX_CELLS))
    except (TypeError, ValueError) as exc:
        quoted = re.sub(r"`(\w+)`", r"'\1'", str(exc))
        raise ValueError(f"{where}: setting {quoted}") from None
    if out.get("basin_samples") == 0:
        raise ValueError(f"{where}: setting 'basin_samples' is 0, which switches the basin condition off; a stored "
                         "setting may not skip a condition: give the number of start poses explicitly (command "
                         "line: --basin-samples N, or --basin-samples 0 to skip the basin knowingly)")
    if "basin_resolution" in out:
        r = out["basin_resolution"]
        ok = (isinstance(r, int) and not isinstance(r, bool)) or (
            isinstance(r, list) and len(r) in (2, 3) and all(isinstance(v, int) and not isinstance(v, bool) for v in r))
        if not ok:
            raise ValueError(f"{where}: setting 'basin_resolution' must be an integer or a list of 2 or 3 integers, "
                             f"got {shown(r):.60}")
        out["basin_resolution"] = tuple(r) if isinstance(r, list) else r
    return out


def proof_resolution(resolution: Any, coordinates: str, name: str = "resolution",
                     max_cells: int | None = None) -> tuple[int, ...]:
    """A base grid of :func:`bvtheory.prove_basin`, checked by the prover's own rule before any
    work (the one rule; ``name`` is the argument named in the message). ``coordinates`` "pose":
    an int or a triple; else an int or a pair (n_r, n_alpha). A pose-form int in :func:`check` is
    not a pose grid (it uses :data:`POSE_PROOF_RESOLUTION`) and is accepted as it is."""
    from .proofs._arguments import validate_pose_resolution
    from .proofs._radial import DEFAULT_MAX_CELLS, check_radial_resolution

    try:
        if coordinates == "pose":
            if name == "basin_resolution" and not (isinstance(resolution, (tuple, list)) and len(resolution) == 3):
                return validate_pose_resolution(POSE_PROOF_RESOLUTION)
            return validate_pose_resolution(resolution)
        return check_radial_resolution(resolution, DEFAULT_MAX_CELLS if max_cells is None else max_cells)
    except (TypeError, ValueError) as exc:
        msg = str(exc).replace("`resolution`", f"`{name}`")
        if name == "basin_resolution":
            msg = msg.replace("`max_cells`", "`basin_max_cells`")
        if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
            msg += f" (an int n is the grid {'n x n x n' if coordinates == 'pose' else 'n x n'})"
        raise type(exc)(msg) from None


def check(vehicle: Vehicle, *, region_half_width: float = DEFAULT_HALF_WIDTH,
          basin_samples: int = DEFAULT_BASIN_SAMPLES, t_final: float | None = None,
          seed: int | np.random.Generator | None = 0, model: str = "two-sensor", basin: str = "auto",
          basin_resolution: Any = PROOF_RESOLUTION,
          basin_max_cells: int = PROOF_MAX_CELLS) -> CheckReport:
    """Check a vehicle's connection against the paper's conditions (see the module docstring).

    Parameters
    ----------
    vehicle : Vehicle
    region_half_width : float
        Half-width h of the training square around the source, > 0 (the paper's square).
    basin_samples : int
        Start poses for the basin condition, >= 0; 0 skips it.
    t_final : float, optional
        End time of the basin roll-outs; default None: until the poses settle (chunks of
        30 (``bvtheory._basins.DEFAULT_T_FINAL``), at most 300 (``bvtheory._basins.MAX_T_FINAL``)).
    seed : int or numpy.random.Generator
        Seed of the basin's start poses.
    model : {"two-sensor", "continuous"}
        Model of the attractor and the basin roll-outs.
    basin : {"auto", "proof", "sample"}
        How the basin condition is decided (module docstring): by the proof where it settles it,
        else by the sample ("auto"); by the proof alone ("proof"); by the sample alone ("sample").
    basin_resolution : int or (int, int)
        Base grid of the proof (:func:`bvtheory.prove_basin`'s ``resolution``).
    basin_max_cells : int
        Cell budget of the basin proof (``prove_basin``'s ``max_cells``: cells pushed in all, the
        base grid's included), default :data:`PROOF_MAX_CELLS`.

    Returns
    -------
    CheckReport
        ``.passed``, ``.reasons``, ``.conditions``, ``.to_dict()``; ``str(report)`` reads.

    Examples
    --------
    >>> import bvtheory as bv
    >>> rep = check(bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.5)), basin_samples=0)
    >>> rep.passed, rep.s0
    (True, 3.5)
    >>> check(bv.Vehicle(bv.inverse_square(), bv.linear(s0=2.0)), basin_samples=0).reasons[0][:9]
    's0 = 2 < '
    """
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"`vehicle` must be a Vehicle, got {type(vehicle).__name__}")
    _check_arguments(vehicle, region_half_width, basin_samples, t_final, seed, model, basin, basin_resolution,
                     basin_max_cells)
    region = float(region_half_width)
    if not vehicle.has_connection:
        return _check_policy(vehicle, region, int(basin_samples), t_final, seed, model, basin, basin_resolution,
                             int(basin_max_cells))
    F, S = vehicle.F, vehicle.stimulus
    # a field negative or undefined where the vehicle is trained is not a stimulus: refuse it
    # with the point, rather than "prove" F on readings that make no sense
    S.check_region(region)
    s_top = S.peak
    settings = {"region_half_width": region, "basin_samples": int(basin_samples), "t_final": t_final,
                "seed": seed if isinstance(seed, (int, type(None))) else repr(seed), "model": model,
                "s0_fraction": S0_FRACTION, "basin_threshold": BASIN_THRESHOLD, "bracket": BRACKET,
                "basin": basin, "basin_resolution": basin_resolution,
                "basin_max_cells": int(basin_max_cells)}
    conditions: dict[str, dict] = {}
    # the rest set, once: its s0 is the check's s0, and the basins, the stability verdict and the
    # plot are handed it
    from ._attractor import attractor

    rest_set: Any = None
    att: dict | None
    try:
        rest_set = attractor(vehicle, model)
        att = rest_set.to_dict()
    except Exception as exc:  # noqa: BLE001
        att = {"error": f"{type(exc).__name__}: {exc}"}
    s_lo: float | None = None
    s0: float | None = None
    try:
        s_lo = weakest_reading(S, region)
        if not s_lo < s_top:
            raise ValueError(f"the stimulus is constant over the square (s_lo = {s_lo:g} = S(source))")
        from ._crossings import zero_crossing

        # one s0 for everything: the first + to - sign change of F on [0, S(source)], the rest set's
        s0 = rest_set.s0 if rest_set is not None else zero_crossing(F, 0.0, s_top)
    except Exception as exc:  # noqa: BLE001
        msg = f"the readings in the square could not be analysed: {type(exc).__name__}: {exc}"
        for name in ("positivity", "zero_crossing", "monotonicity"):
            conditions[name] = _failed(msg)
    uncovered = None if s_lo is None else _uncovered(F, s_lo, s_top)
    if uncovered is not None:
        for name in ("positivity", "zero_crossing", "monotonicity"):
            conditions[name] = _failed(uncovered, [s_lo, s_top])
    if s_lo is not None and not conditions:
        # (i) and (iii) are about the square's readings [s_lo, S(source)]: a zero below s_lo is none of theirs
        inside = None if s0 is not None and s0 < s_lo else s0
        conditions["positivity"] = _guard(_positivity, F, s_lo, s_top, inside, what="(i) positivity")
        conditions["zero_crossing"] = _guard(_zero_crossing_condition, F, s_lo, s_top, s0, what="(ii) zero crossing")
        conditions["monotonicity"] = _guard(_monotonicity, F, s_lo, s_top, inside, what="(iii) monotonicity")
    bas = None
    proof = None
    basin_fraction = None
    if basin_samples > 0:
        try:
            failed = [k for k in ("positivity", "zero_crossing", "monotonicity") if not conditions[k]["passed"]]
            conditions["basin"], bas, proof = _basin(vehicle, basin, int(basin_samples), region, t_final, seed, model,
                                                     basin_resolution, failed, rest_set, int(basin_max_cells))
            basin_fraction = None if bas is None else bas.fractions["attractor"]
        except (ResourceLimitError, MemoryError):
            raise   # a request too big is refused, never a FAILED verdict (checked up front; this is the net)
        except Exception as exc:  # noqa: BLE001
            conditions["basin"] = _failed(f"the basin could not be sampled: {type(exc).__name__}: {exc}")
    else:
        conditions["basin"] = {"passed": None, "skipped": True, "claim": None, "interval": None, "margin": None,
                               "reason": "not sampled (basin_samples=0); `passed` uses (i)-(iii) only"}
    judged = [c for c in conditions.values() if not c.get("skipped")]
    passed = bool(judged) and all(c["passed"] for c in judged)
    reasons = [c["reason"] for c in judged if not c["passed"]]
    if passed:
        by = conditions["basin"].get("decided_by")
        how = (" (proved)" if by == "proof" else
               f" (sampled: {conditions['basin']['reason'].split('; decided by sampling')[0]})"
               if basin != "sample" else " (sampled)")
        reasons = ["all conditions hold: (i) F > 0 below s0, (ii) s0 close to the peak, (iii) F' < 0, "
                   + ("and the basin" + how if basin_samples > 0 else "(basin not sampled: basin_samples=0)")]
    return CheckReport(passed, conditions, s0, s_lo, s_top, None if s0 is None else s_top - s0, att,
                       basin_fraction, reasons, model, settings, vehicle, bas, proof, rest_set=rest_set)


#: basin="auto" proves a network policy's basin up to this many weights and samples a larger one:
#: its proof costs far more than a connection's (measured, benchmarks/policy_proof.json: a
#: 2-64-64-2 policy's proof on a 16 x 16 grid refined twice, 1.7 s on the compiled engine, 12 times
#: the same proof of F = 3 - s; check may refine up to 64 x 64); basin="proof" proves any.
AUTO_PROOF_MAX_WEIGHTS = 1000

#: Why (i)-(iii) do not apply to a policy, in words (the report's reason of each).
POLICY_NOT_APPLICABLE = ("does not apply: (i)-(iii) are conditions on one connection F(s) that drives both wheels "
                         "(vehicle 3a); this vehicle's policy sets (v_L, v_R) from both readings (S_L, S_R), so what "
                         "is checked instead is an attracting rest pose and the basin")


def _check_policy(vehicle: Vehicle, region: float, basin_samples: int, t_final: float | None, seed: Any, model: str,
                  basin: str, basin_resolution: Any = PROOF_RESOLUTION,
                  basin_max_cells: int = PROOF_MAX_CELLS) -> CheckReport:
    """:func:`check` for a vehicle driven by a :class:`~bvtheory.Policy`: (i)-(iii) do not apply
    (reported so, skipped); an attracting rest pose of the reduced Euler map must exist (its
    eigenvalues in the reason); the basin as for a connection (``basin``: "auto" proves it, on
    the (r, alpha) map of a radial stimulus with a trapping box around the attracting fixed point,
    and samples only where the proof does not decide it: a non-radial stimulus, whose policy proof
    is not available, or an open interval [reach, 1 - leave]; "proof"; "sample")."""
    from ._attractor import attractor

    S = vehicle.stimulus
    S.check_region(region)
    s_top = S.peak
    settings = {"region_half_width": region, "basin_samples": basin_samples, "t_final": t_final,
                "seed": seed if isinstance(seed, (int, type(None))) else repr(seed), "model": model,
                "basin_threshold": BASIN_THRESHOLD, "basin": basin}
    skipped = {"passed": None, "skipped": True, "not_applicable": True, "claim": None, "interval": None, "margin": None,
               "reason": POLICY_NOT_APPLICABLE}
    conditions: dict[str, dict] = {k: dict(skipped) for k in ("positivity", "zero_crossing", "monotonicity")}
    rest_set: Any = None
    try:
        rest_set = attractor(vehicle, model)
        att: dict | None = rest_set.to_dict()
        fps = list(getattr(rest_set, "fixed_points", ()))
        stable = [f for f in fps if f.form == "euler" and f.rest and f.kind == "attracting"]
        listed = "; ".join(
            f"{'rest pose' if f.rest else 'circle'} r = {f.r:.6g}, alpha = {f.alpha:.4g}: {f.kind}, multipliers "
            + ", ".join(f"{abs(z):.6g}" for z in f.eigenvalues) for f in fps if f.form == "euler")
        if not fps and rest_set.kind != "none":
            conditions["rest_set"] = {"passed": True, "claim": "a rest pose exists", "interval": None, "margin": None,
                                      "reason": rest_set.reason}
        else:
            conditions["rest_set"] = {
                "passed": bool(stable), "claim": "an attracting rest pose of the reduced Euler map exists",
                "interval": None, "margin": None,
                "reason": (("attracting rest pose(s) at r = " + ", ".join(f"{f.r:.6g}" for f in stable) + "; ")
                           if stable else "no attracting rest pose; ") + (f"fixed points: {listed}" if listed else
                                                                         rest_set.reason)}
    except Exception as exc:  # noqa: BLE001 - check() must answer, not raise
        att = {"error": f"{type(exc).__name__}: {exc}"}
        conditions["rest_set"] = _failed(f"the rest poses could not be found: {type(exc).__name__}: {exc}")
    bas = None
    proof = None
    basin_fraction = None
    if basin_samples > 0:
        failed = [] if conditions["rest_set"]["passed"] else ["rest_set"]
        weights = int(getattr(vehicle.connection, "n_weights", 0))
        costly = basin == "auto" and weights > AUTO_PROOF_MAX_WEIGHTS
        try:
            conditions["basin"], bas, proof = _basin(vehicle, "sample" if costly else basin, basin_samples, region,
                                                     t_final, seed, model, basin_resolution, failed, rest_set,
                                                     basin_max_cells)
            basin_fraction = None if bas is None else bas.fractions["attractor"]
            if costly:
                conditions["basin"]["reason"] = (
                    f"sampled: the proof of a network of {weights} weights (> {AUTO_PROOF_MAX_WEIGHTS}) costs tens "
                    "of times a connection's, so basin='auto' samples it (basin='proof' proves "
                    f"it): {conditions['basin']['reason']}")
        except (ResourceLimitError, MemoryError):
            raise
        except Exception as exc:  # noqa: BLE001
            conditions["basin"] = _failed(f"the basin could not be sampled: {type(exc).__name__}: {exc}")
    else:
        conditions["basin"] = {"passed": None, "skipped": True, "claim": None, "interval": None, "margin": None,
                               "reason": "not sampled (basin_samples=0); `passed` uses the rest poses only"}
    judged = [c for c in conditions.values() if not c.get("skipped")]
    passed = bool(judged) and all(c["passed"] for c in judged)
    reasons = [c["reason"] for c in judged if not c["passed"]]
    if passed:
        by = conditions["basin"].get("decided_by", "sample")
        reasons = ["all conditions that apply to a policy hold: an attracting rest pose"
                   + (f" and the basin ({'proved' if by == 'proof' else 'sampled'})" if basin_samples > 0
                      else " (basin not sampled: basin_samples=0)")
                   + "; (i)-(iii) on F do not apply"]
    report = CheckReport(passed, conditions, None, None, s_top, None, att, basin_fraction, reasons, model, settings,
                         vehicle, bas, proof, rest_set=rest_set)
    report._cache["stability"] = {"model": "two-sensor", "verdict": "see attractor",
                                  "reason": "a policy's local stability is the eigenvalues of the reduced map at its "
                                  "fixed points (the attracting rest condition and the attractor's fixed_points)"}
    return report
