r"""Local stability of vehicle 3a near its rest set: the case the linear test misses (paper, section 2).

**Stopping on a curve** (s0 < S(source)). The rest set {S = s0} is a curve of equilibria; its
normal eigenvalues (:mod:`bvtheory._equilibria`, at every sampled pose) decide: all negative facing
the source -> "converges" (to the set), positive everywhere -> "escapes". A rest set can attract
on some arcs and be a saddle on others (two-sensor, a narrow waist or a level set barely longer than
delta): "converges", on the attracting arcs, with ``quantities["attracting_fraction"]`` < 1 and
``quantities["parts"]`` naming the arcs, and the reason saying where the vehicle does not stay.

**Stopping at the source** (F(S0) = 0, S0 = S(source)). The Jacobian there is nilpotent (all
eigenvalues 0), so we derive the local behaviour directly. Put the source at the origin, the
Hessian's eigenbasis as axes, S ~ S0 - (a_along x^2 + a_across y^2)/2 with 0 < a_along <= a_across
(x is the flatter axis), and F(s) ~ -k (s - S0) with k = -F'(S0) > 0, so G = F o S ~
(k/2)(a_along x^2 + a_across y^2) and grad G = k (a_along x, a_across y). Approach the source
along the x axis from x > 0 with theta = pi + phi, y = eta x, phi and eta small. Eq. 1 gives,
to first order in (eta, phi),

.. math::

    \dot x = -G, \qquad \dot y = -G\,\phi, \qquad
    \dot\phi = -\tfrac{\delta}{d}\,\nabla G\cdot e_p = \tfrac{\delta}{d}\, k\,(a_{across} y - a_{along} x \phi),

with G ~ (k/2) a_along x^2. Then eta' = (G/x)(eta - phi). Rescale time by
d tau = (k/2) a_along x dt; then dx/d tau = -x, so tau = ln(x0/x) is the log-distance travelled,
and with q = 2 delta/d and rho = a_across/a_along,

.. math::

    \frac{d}{d\tau}\begin{pmatrix}\eta\\ \phi\end{pmatrix} =
    \begin{pmatrix} 1 & -1 \\ q\rho & -q \end{pmatrix}\begin{pmatrix}\eta\\ \phi\end{pmatrix},

(in the log-distance ln x = -tau the matrix is [[-1, 1], [-q rho, q]]). Its characteristic
polynomial is lambda^2 + (q - 1) lambda + q (rho - 1): trace 1 - q, determinant q (rho - 1).
Hence, as the vehicle nears the source (tau -> infinity):

* along the flatter axis (rho >= 1) the offsets decay iff **q > 1, i.e. delta/d > 1/2**: the
  vehicle *converges*;
* along the steeper axis rho < 1, the determinant is negative: a saddle, so the vehicle turns away
  from the steep axis and approaches along the flatter one;
* the eigenvalues are complex, and the vehicle *oscillates* about its approach axis (the lateral
  offset y changes sign about Im(lambda)/pi times per unit of log-distance), iff
  **(q - 1)^2 < 4 q (rho - 1)**; for q = 2 this is rho > 9/8, e.g. c > 1.125 for
  S = 4/(1 + 0.25 (x^2 + c y^2));
* for **delta/d < 1/2** the trace is positive and the heading error grows as the vehicle nears the
  source: it turns away before arriving and *escapes* (with F > 0 everywhere else it drives off);
* at delta/d = 1/2 exactly, for F'(S0) = 0, or for a degenerate Hessian the leading-order terms
  vanish: *undetermined*.

A radial stimulus (rho = 1) has the eigenvalues 0 (a neighbouring ray through the source) and
1 - q: the heading error psi = phi - eta obeys d psi/d tau = -(q - 1) psi, so psi is proportional to
r^(q - 1) -- a power law the tests check against simulations, on both sides of q = 1.

Time rescaling shows why simulations need care: near the source x ~ 2/(k a_along t), so the
log-distance grows only like ln t. The stimulus itself saturates in double precision once
eta r^2 < 1e-16 (r ~ 2e-8 for eta = 0.25), which bounds the tau any simulation can reach (~17).

**Proved local stability** (:func:`prove_local_stability`, ``local_stability(..., proved=True)``).
For a radial stimulus the rest circle's poses are equivalent by rotation, so the flow reduces
exactly to (r, alpha) (distance from the source, heading error): on the ray through the pose
(x_s + r, y_s, alpha + pi), r' = x' and alpha' = theta' - y'/r, built from the model's symbolic
right-hand side. The rest circle is the equilibrium (r0, 0) of this plane field, and the 3-D
Jacobian at any rest pose is block triangular in (r, phi, alpha) with eigenvalues
{0 (along the circle)} and the two of the reduced Jacobian: the normal eigenvalues. In python-flint
arb ball arithmetic, a Krawczyk test on a small box Z around (r0, 0) proves that Z holds exactly
one equilibrium, and the interval Jacobian over Z gives trace T < 0 and determinant D > 0, i.e.
both normal eigenvalues have negative real parts (for a 2 x 2 matrix this is equivalent), with
enclosures T/2 +- sqrt(T^2/4 - D). Non-radial stimuli (rest sets whose points are not
equivalent) and s0 = S(source) (nilpotent Jacobian) are not proved by this route.

**The two-sensor model** has no rest pose at all when s0 = S(source) (the sensors cannot both read
the maximum); its behaviour near the source is not derived here: "undetermined", with the
continuous-model verdict (the delta -> 0 limit) given among the quantities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._attractor import PEAK_RTOL, Attractor, _check_vehicle_model, rest_set
from ._crossings import zero_crossing, zero_crossings
from ._equilibria import _from_rest_set
from ._repr import compact_repr
from ._validate import shown
from .files import jsonable
from .model import model_of
from .vehicle import Vehicle

VERDICTS = ("converges", "oscillates", "escapes", "undetermined")
#: |q - 1| below this is "delta/d = 1/2 exactly" (undetermined); and |F'(S0)| below FLAT_TOL * max(1, |F|
#: scale) counts as zero. Both are far below any physical tolerance on a vehicle's geometry.
THRESHOLD_TOL = 1e-9
FLAT_TOL = 1e-9

CONDITIONS_SOURCE = {
    "converges": "q = 2 delta/d > 1 (delta/d > 1/2), approaching along the flatter Hessian axis",
    "oscillates": "q > 1 and (q - 1)^2 < 4 q (rho - 1), rho = a_across/a_along >= 1",
    "escapes": "q < 1 (delta/d < 1/2)",
    "undetermined": "q = 1 exactly, F'(S0) = 0, or a degenerate Hessian at the source",
}
CONDITIONS_CURVE = {
    "converges": "every normal eigenvalue of the rest set, facing the source, has Re < 0 (continuous model: "
                 "F'(s0) |grad S| < 0 and (delta/d) F'(s0) |grad S| < 0, i.e. F'(s0) < 0), at every sampled pose "
                 "or on some arcs of it (then quantities['attracting_fraction'] < 1 and quantities['parts'] say "
                 "which)",
    "escapes": "at no sampled pose are all normal eigenvalues Re < 0, and some has Re > 0 (F'(s0) > 0)",
    "undetermined": "a normal eigenvalue with Re = 0 (F'(s0) = 0)",
}


@dataclass(frozen=True, eq=False)
class LocalStability:
    """The local verdict for one vehicle and model.

    Attributes
    ----------
    verdict : str
        ``"converges"``, ``"oscillates"`` (converges while oscillating about the approach axis),
        ``"escapes"`` or ``"undetermined"``.
    reason : str
    quantities : dict
        Everything used: s0, S(source), F'(s0), delta/d, q, Hessian eigenvalues and axes, rho,
        trace, determinant, discriminant, eigenvalues in log-distance, normal eigenvalues, ...
    conditions : dict
        The inequalities behind each verdict, as text.
    model : str
    proof : dict or None
        With ``proved=True``: :func:`prove_local_stability`'s result (``"proved"``, enclosures of the
        rest radius and of the normal eigenvalues, the reason).
    """

    verdict: str
    reason: str
    quantities: dict = field(default_factory=dict)
    conditions: dict = field(default_factory=dict)
    model: str = "continuous"
    proof: dict | None = None

    __repr__ = compact_repr

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"`verdict` must be one of {list(VERDICTS)}, got {shown(self.verdict)}")

    @property
    def converges(self) -> bool:
        """True for "converges" and "oscillates"."""
        return self.verdict in ("converges", "oscillates")

    def to_dict(self) -> dict:
        """JSON-safe (complex numbers as [re, im], NaN as None)."""
        out = {"verdict": self.verdict, "reason": self.reason, "model": self.model,
               "quantities": jsonable(self.quantities), "conditions": dict(self.conditions)}
        if self.proof is not None:
            out["proof"] = jsonable(self.proof)
        return out


def source_analysis(vehicle: Vehicle) -> dict:
    """The quantities of the near-source analysis of the continuous model (module docstring).

    Returns
    -------
    dict
        ``"F'(S0)"``, ``"delta/d"``, ``q``, ``hessian_eigenvalues`` (2,), ``a_along``, ``a_across``,
        ``rho``, ``approach_axis`` (2,) unit vector (either sign), ``trace``, ``determinant``,
        ``discriminant``, ``eigenvalues`` (2,) complex, of d(eta, phi)/d tau, and ``verdict``.

    Examples
    --------
    >>> import bvtheory as bv
    >>> S = bv.Stimulus.from_expr("4/(1 + 0.25*(x**2 + 2*y**2))")
    >>> qa = source_analysis(bv.Vehicle(S, bv.linear(s0=4.0), delta=0.2, d=0.2))
    >>> qa["q"], qa["rho"], qa["discriminant"], qa["verdict"]
    (2.0, 2.0, -7.0, 'oscillates')
    """
    S, F = vehicle.stimulus, vehicle.F
    S0 = S.peak
    dF = float(F.derivative(S0))
    w, V = np.linalg.eigh(S.hessian(*S.source))
    a = -w  # curvatures, positive at a strict maximum
    order = np.argsort(a)
    a_along, a_across = float(a[order[0]]), float(a[order[1]])
    axis = V[:, order[0]]
    q = 2.0 * vehicle.delta / vehicle.d
    out: dict[str, Any] = {
        "S0": S0, "F(S0)": float(F(S0)), "F'(S0)": dF, "delta/d": vehicle.delta / vehicle.d, "q": q,
        "hessian_eigenvalues": w.tolist(), "a_along": a_along, "a_across": a_across,
        "approach_axis": axis.tolist(),
    }
    scale = max(1.0, float(np.max(np.abs(F(np.linspace(0.0, S0, 65))))))
    if a_along <= FLAT_TOL * max(1.0, a_across):
        out["verdict"] = "undetermined"
        out["why"] = f"the Hessian at the source is degenerate (curvatures {a_along:.3g}, {a_across:.3g})"
        return out
    rho = a_across / a_along
    tr, det = 1.0 - q, q * (rho - 1.0)
    disc = (q - 1.0) ** 2 - 4.0 * q * (rho - 1.0)
    ev = np.roots([1.0, q - 1.0, q * (rho - 1.0)]).astype(complex)
    out.update({"rho": rho, "trace": tr, "determinant": det, "discriminant": disc, "eigenvalues": ev.tolist(),
                "oscillations_per_log_distance": float(np.max(np.abs(ev.imag))) / math.pi})
    if abs(dF) <= FLAT_TOL * scale:
        out["verdict"], out["why"] = "undetermined", f"F'(S0) = {dF:.3g} = 0: G is not quadratic at the source"
    elif dF > 0:
        out["verdict"], out["why"] = "escapes", f"F'(S0) = {dF:.3g} > 0: F < 0 just below S0, the vehicle backs away"
    elif abs(q - 1.0) <= THRESHOLD_TOL:
        out["verdict"], out["why"] = "undetermined", "delta/d = 1/2 exactly: the trace 1 - q vanishes"
    elif q < 1.0:
        out["verdict"] = "escapes"
        out["why"] = (f"delta/d = {q / 2:.4g} < 1/2: trace 1 - q = {tr:.4g} > 0, the heading error grows like "
                      f"r^(q - 1) = r^{q - 1:.3g} as the vehicle nears the source; it turns away and leaves")
    elif disc < 0:
        out["verdict"] = "oscillates"
        out["why"] = (f"delta/d = {q / 2:.4g} > 1/2 and (q - 1)^2 = {(q - 1) ** 2:.4g} < 4 q (rho - 1) = "
                      f"{4 * q * (rho - 1):.4g}: converges along the flatter axis, the lateral offset changing "
                      f"sign {out['oscillations_per_log_distance']:.3g} times per unit of ln(distance)")
    else:
        out["verdict"] = "converges"
        out["why"] = (f"delta/d = {q / 2:.4g} > 1/2: trace 1 - q = {tr:.4g} < 0"
                      + (f", rho = {rho:.4g}: approaches along the flatter axis without oscillating"
                         if rho > 1 else ", radial stimulus: the heading error decays like r^(q - 1)"))
    return out


def local_stability(vehicle: Vehicle, model: str = "continuous", *, proved: bool = False,
                    attractor: Attractor | None = None) -> LocalStability:
    """Does the vehicle settle on its rest set? (Module docstring for the derivation.)

    Parameters
    ----------
    vehicle : Vehicle
    model : {"continuous", "two-sensor"}
    proved : bool
        Also prove it (:func:`prove_local_stability`): the result's ``proof`` field.
    attractor : Attractor, optional
        ``bvtheory.attractor(vehicle, model)`` if the caller has it already (:func:`bvtheory.check`
        does): its s0 and rest set are used instead of being computed again.

    Returns
    -------
    LocalStability
        ``verdict`` in {"converges", "oscillates", "escapes", "undetermined"} with its ``reason``,
        the ``quantities`` used and the ``conditions``.

    Examples
    --------
    >>> import bvtheory as bv
    >>> S, F = bv.inverse_square(), bv.linear(s0=4.0)
    >>> local_stability(bv.Vehicle(S, F, delta=0.2, d=0.2)).verdict      # delta/d = 1 > 1/2
    'converges'
    >>> local_stability(bv.Vehicle(S, F, delta=0.08, d=0.2)).verdict     # delta/d = 0.4 < 1/2
    'escapes'
    >>> local_stability(bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))).verdict
    'converges'
    """
    if attractor is not None and (not isinstance(attractor, Attractor) or attractor.model != model):
        raise ValueError(f"`attractor` must be the {shown(model)} Attractor of this vehicle, got {shown(attractor)}")
    res = _local_stability(vehicle, model, attractor)
    if not proved:
        return res
    try:
        pr = prove_local_stability(vehicle, model, attractor=attractor)
    except ValueError as exc:
        pr = {"proved": False, "reason": str(exc)}
    return LocalStability(res.verdict, res.reason, res.quantities, res.conditions, res.model, pr)


def _local_stability(vehicle: Vehicle, model: str, att: Attractor | None = None) -> LocalStability:
    _check_vehicle_model(vehicle, model)
    S = vehicle.stimulus
    S0 = S.peak
    s0 = zero_crossing(vehicle.F, 0.0, S0) if att is None else att.s0
    base: dict[str, Any] = {"s0": s0, "S0": S0, "delta/d": vehicle.delta / vehicle.d}
    if s0 is None:
        reason = ("F has no + to - zero crossing on [0, S(source)]: there is no rest set facing the source to "
                  "converge to; the vehicle keeps moving (passing or circling the source, or leaving)")
        ups = [c.s for c in zero_crossings(vehicle.F, 0.0, S0) if c.direction == "up"]
        eqs = [e for s in ups for e in _from_rest_set(rest_set(vehicle, model, s), model_of(vehicle, model), vehicle)]
        if eqs:
            kinds = {f"{e.facing}: {e.kind}" for e in eqs}
            reason += (f". F increases through s = {', '.join(f'{s:.6g}' for s in ups)} (vehicle 3b): its rest set "
                       f"is {', '.join(sorted(kinds))}; facing away it can attract, but only a vehicle driving "
                       "backwards (F < 0 outside it, against the paper's condition (i)) reaches it")
        base["up_crossings"] = ups
        return LocalStability("escapes", reason, base,
                              {"escapes": "no s0 in [0, S(source)] with F changing sign from + to -"}, model)
    if abs(s0 - S0) <= PEAK_RTOL * max(abs(S0), 1e-300):
        qa = source_analysis(vehicle)
        if model == "two-sensor":
            return LocalStability(
                "undetermined", "s0 = S(source): the two-sensor model has no rest pose (the sensors cannot both "
                f"read the maximum); its near-source dynamics are not derived. The continuous model (its "
                f"delta -> 0 limit) {qa['verdict']}: {qa['why']}", {**base, "continuous": qa},
                CONDITIONS_SOURCE, model)
        return LocalStability(qa["verdict"], "F(S(source)) = 0, the Jacobian at the source is nilpotent; near-source "
                              f"analysis: {qa['why']}", {**base, **qa}, CONDITIONS_SOURCE, model)
    rs = rest_set(vehicle, model, s0) if att is None else att
    eqs = [e for e in _from_rest_set(rs, model_of(vehicle, model), vehicle) if e.facing == "source"]
    q = {**base, "F'(s0)": float(vehicle.F.derivative(s0)), "radius": rs.radius,
         "normal_eigenvalues": [e.normal_eigenvalues.tolist() for e in eqs],
         "normal_real_range": [e.normal_real_range.tolist() for e in eqs], "components": len(eqs)}
    if not eqs:
        return LocalStability("escapes", f"F crosses zero at s0 = {s0:.6g} but {rs.reason}", q,
                              CONDITIONS_CURVE, model)
    kinds = {e.kind for e in eqs}
    n_sampled = sum(max(1, len(e.point_kinds)) for e in eqs)
    n_attr = sum(len(e.point_kinds) * e.attracting_fraction if e.point_kinds else float(e.kind == "attracting")
                 for e in eqs)
    q["attracting_fraction"] = n_attr / n_sampled
    q["parts"] = [{"component": e.component, "kind": e.kind, "kind_counts": e.kind_counts,
                   "arcs": [list(a) for a in e.arcs]} for e in eqs]
    if kinds == {"attracting"}:
        verdict, why = "converges", "every component of the rest set is attracting facing the source"
    elif kinds & {"attracting", "mixed"} and n_attr > 0:
        verdict = "converges"
        why = (f"the rest set attracts on part of it only ({n_attr:.0f} of {n_sampled} sampled poses facing the "
               "source): the vehicle settles on the attracting arcs; on the others (saddle, repelling or "
               "non-hyperbolic, listed below) it does not stay")
    elif kinds & {"repelling", "saddle", "mixed"}:
        verdict, why = "escapes", "no part of the rest set attracts facing the source (repelling or saddle)"
    else:
        verdict, why = "undetermined", "a normal eigenvalue is zero: the linear test is silent"
    return LocalStability(verdict, f"the vehicle stops on S = {s0:.6g} ({rs.kind}, {len(eqs)} component(s)): {why}; "
                          + "; ".join(e.reason for e in eqs), q, CONDITIONS_CURVE, model)


# ------------------------------------------------------------------------ the proof

#: Half-widths (relative to max(1, r0)) of the boxes around (r0, 0) tried by the Krawczyk test.
KRAWCZYK_WIDTHS = (1e-7, 1e-5, 1e-9, 1e-3)


def _reduced_field(vehicle: Vehicle, model: str) -> Any:
    """The flow in (r, alpha) on the ray (x_s + r, y_s, alpha + pi), compiled to arb: f(r, a) ->
    [r', alpha', dr'/dr, dr'/da, dalpha'/dr, dalpha'/da]."""
    import sympy as sp

    from .certificates import compile_arb
    from .model import STATE

    m = model_of(vehicle, model)
    r, a = sp.Symbol("r", positive=True), sp.Symbol("alpha", real=True)
    xs, ys = (sp.Float(float(c)) for c in vehicle.stimulus.source)
    x, y, th = STATE
    rhs = [e.xreplace({x: xs + r, y: ys, th: a + sp.pi}) for e in m.rhs]
    g = [rhs[0], rhs[2] - rhs[1] / r]   # r' = x'; alpha' = theta' - phi', phi' = y'/r on the ray
    jac = [sp.diff(e, v) for e in g for v in (r, a)]
    f = compile_arb([*g, *jac], (r, a, *m.params))
    return f


def prove_local_stability(vehicle: Vehicle, model: str = "continuous", *,
                          attractor: Attractor | None = None) -> dict:
    """Prove that the rest circle facing the source is locally attracting (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        Radial stimulus; F with a + to - zero s0 < S(source).
    model : {"continuous", "two-sensor"}
    attractor : Attractor, optional
        ``bvtheory.attractor(vehicle, model)`` if already computed (not computed again).

    Returns
    -------
    dict
        ``proved`` (bool), ``radius`` [lo, hi] (the one rest radius in the Krawczyk box),
        ``normal_eigenvalues`` [[re_lo, re_hi, im_lo, im_hi], ...] (two enclosures), ``trace`` and
        ``determinant`` [lo, hi], ``method``, ``hypotheses``, ``reason``.

    Raises
    ------
    ValueError
        Non-radial stimulus, no zero crossing, or s0 = S(source) (not provable by linearisation).

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=2.0), delta=0.2, d=0.1)
    >>> pr = prove_local_stability(veh)          # -|grad G| = -1 and -(delta/d)|grad G| = -2
    >>> pr["proved"], [round(v[0], 4) for v in pr["normal_eigenvalues"]]
    (True, [-2.0, -1.0])
    """
    from flint import arb, ctx

    from .certificates import PRECISION

    _check_vehicle_model(vehicle, model)
    S = vehicle.stimulus
    if not S.is_radial:
        raise ValueError("the proof of local stability needs a radial stimulus (the rest circle's points are then "
                         "equivalent); for other stimuli it is not implemented")
    s0 = zero_crossing(vehicle.F, 0.0, S.peak) if attractor is None else attractor.s0
    if s0 is None:
        raise ValueError("F has no + to - zero crossing on [0, S(source)]: no rest set facing the source")
    if abs(s0 - S.peak) <= PEAK_RTOL * max(abs(S.peak), 1e-300):
        raise ValueError("s0 = S(source): the Jacobian at the source is nilpotent; linearisation proves nothing "
                         "(see local_stability's near-source analysis)")
    from ._attractor import attractor as find_attractor

    att = find_attractor(vehicle, model) if attractor is None else attractor
    if att.radius is None:
        raise ValueError(f"no rest circle in the {model} model: {att.reason}")
    r0 = float(att.radius)
    f = _reduced_field(vehicle, model)
    hyps = [f"{model} model (a flow; eq. 1 or eqs. 2-3), radial stimulus (checked numerically by "
            "Stimulus.is_radial), rest circle facing the source", "python-flint arb ball arithmetic "
            f"({PRECISION}-bit midpoints; FLINT's proved error bounds for exp, sin, cos, sqrt, atan2, erf)"]
    with ctx.workprec(PRECISION):
        params = [arb(float(p)) for p in vehicle.params]
        for w in KRAWCZYK_WIDTHS:
            h = w * max(1.0, r0)
            Z = (arb(r0, h), arb(0.0, h))
            v = f(arb(r0), arb(0.0), *params)
            JZ = f(*Z, *params)[2:]
            if not all(x.is_finite() for x in (*v, *JZ)):
                continue
            Jm = np.array([[float(x.mid()) for x in v[2:4]], [float(x.mid()) for x in v[4:6]]])
            try:
                Y = np.linalg.inv(Jm)
            except np.linalg.LinAlgError:
                continue
            Ya = [[arb(float(Y[i, j])) for j in range(2)] for i in range(2)]
            J = [[JZ[0], JZ[1]], [JZ[2], JZ[3]]]
            d = (Z[0] - r0, Z[1])
            K = []
            for i in range(2):
                k = (arb(r0), arb(0.0))[i] - (Ya[i][0] * v[0] + Ya[i][1] * v[1])
                for j in range(2):
                    mij = (1 if i == j else 0) - (Ya[i][0] * J[0][j] + Ya[i][1] * J[1][j])
                    k += mij * d[j]
                K.append(k)
            inside = all(K[i].lower() > Z[i].lower() and K[i].upper() < Z[i].upper() for i in range(2))
            if not inside:
                continue
            T = J[0][0] + J[1][1]
            D = J[0][0] * J[1][1] - J[0][1] * J[1][0]
            disc = T * T / 4 - D
            half = T / 2
            if disc > 0:
                root = disc.sqrt()
                eig = [[half - root, half - root, arb(0), arb(0)], [half + root, half + root, arb(0), arb(0)]]
            elif disc < 0:
                root = (-disc).sqrt()
                eig = [[half, half, -root, -root], [half, half, root, root]]
            else:
                root = disc.nonnegative_part().sqrt()
                eig = [[half - root, half + root, -root, root], [half - root, half + root, -root, root]]
            enc = [[float(e[0].lower()), float(e[1].upper()), float(e[2].lower()), float(e[3].upper())] for e in eig]
            ok = bool(T < 0) and bool(D > 0)
            rad = [float(K[0].lower()), float(K[0].upper())]
            reason = (f"Krawczyk: exactly one rest radius in [{rad[0]:.12g}, {rad[1]:.12g}] (box half-width {h:.1g}); "
                      f"over it trace in [{float(T.lower()):.6g}, {float(T.upper()):.6g}], determinant in "
                      f"[{float(D.lower()):.6g}, {float(D.upper()):.6g}]: "
                      + ("both normal eigenvalues have Re < 0 (proved): the rest circle attracts"
                         if ok else "Re < 0 is not proved"))
            return {"proved": ok, "radius": rad, "normal_eigenvalues": enc,
                    "trace": [float(T.lower()), float(T.upper())], "determinant": [float(D.lower()), float(D.upper())],
                    "method": "reduced (r, alpha) field, Krawczyk test and interval Jacobian in arb",
                    "model": model, "hypotheses": hyps, "reason": reason}
    return {"proved": False, "model": model, "hypotheses": hyps, "method": "Krawczyk test in arb",
            "reason": f"the Krawczyk test failed on every box around r0 = {r0:.12g} (widths {KRAWCZYK_WIDTHS})"}
