"""The verdict of the certificate checker (:func:`bvtheory.verify_certificate`)."""

from __future__ import annotations

from dataclasses import dataclass, field

#: Failures kept in a result (the count of all of them is kept too).
MAX_FAILURES = 20

#: What the version-2 checker re-derives, and what it takes from the certificate as the statement
#: being proved (a changed input is a different statement: the checker verifies the claims for it).
REDERIVED = ("every step claim of every labelled cell (or of the sample), in the checker's own arithmetic",
             "the tiling of the domain by the leaves, from their (level, index)",
             "the graph: every leaf each final image meets (angles modulo 2 pi) and the outside",
             "the labels' rank conditions and `stays`",
             "the target's contraction bound q and offset, on the certificate's cover (refined where needed)",
             "the start-set fractions", "the hypotheses", "the digests")
TRUSTED = ("the vehicle, dt, the domain and its base grid, k_max, the start set (half_width, heading_spread) and "
           "r_max: they define the statement proved",
           "`pads`, `reason`, the target's `T`, `offset`, `eigenvalues` and `q_proved`: informative only, not used "
           "(the "
           "checker recomputes the offset bound and the inverse of `T_inv` itself)")


class Failures:
    """Collects the failed checks."""

    def __init__(self) -> None:
        self.items: list[dict] = []
        self.n = 0
        self.checks: dict[str, bool] = {}

    def ok(self, check: str) -> None:
        self.checks.setdefault(check, True)

    def fail(self, check: str, reason: str, cell: int | None = None) -> None:
        self.checks[check] = False
        self.n += 1
        if len(self.items) < MAX_FAILURES:
            self.items.append({"check": check, "cell": cell, "reason": reason})


@dataclass(frozen=True, eq=False)
class CertificateCheck:
    """Result of :func:`bvtheory.verify_certificate`.

    Attributes
    ----------
    verdict : {"valid", "invalid", "sampled"}
        "valid": every claim was re-derived and holds. "invalid": some claim does not hold (the
        failures say which). "sampled": no failure was found, but only a sample of the cells' step
        claims was re-evaluated (``sample``): the graph, the target, the tiling and the fractions
        were checked in full, so the certificate is a proof if and only if the unchecked cells'
        step claims hold, which this run did not show.
    passed : bool
        ``verdict == "valid"``.
    path : str
    version : int
        The certificate's format version.
    checked, cells : dict
        label -> cells whose step (or image) claims were re-evaluated, and cells in the certificate.
    failures : list of dict
        The first failures: {"check", "cell" (index or None), "reason"}.
    n_failures : int
    checks : dict
        check name -> True / False.
    target, fractions : dict
        The recomputed target bounds and start-set fractions.
    seconds, cpu_seconds : float
    all_cells : bool
        Every labelled cell's claims were re-evaluated.
    backend : str
        "compiled" (C on IEEE intervals and FLINT's arb) or "python" (python-flint), and why.
    notes : list of str
        What the verdict rests on (what was re-derived, what was taken as given, what a sample means).
    """

    passed: bool
    path: str
    checked: dict
    cells: dict
    failures: list
    n_failures: int
    checks: dict
    target: dict = field(default_factory=dict)
    fractions: dict = field(default_factory=dict)
    seconds: float = 0.0
    all_cells: bool = False
    verdict: str = ""
    version: int = 1
    backend: str = ""
    cpu_seconds: float = 0.0
    notes: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.verdict:
            object.__setattr__(self, "verdict", "valid" if self.passed else "invalid")

    def __repr__(self) -> str:
        return (f"CertificateCheck({self.verdict.upper()}, {self.path!r}, {self.n_failures} failure(s), "
                f"{self.seconds:.2f} s)")

    def to_dict(self) -> dict:
        return {"verdict": self.verdict, "passed": self.passed, "path": self.path, "version": self.version,
                "checked": dict(self.checked), "cells": dict(self.cells), "all_cells": self.all_cells,
                "checks": dict(self.checks), "failures": list(self.failures), "n_failures": self.n_failures,
                "target": dict(self.target), "fractions": dict(self.fractions), "seconds": self.seconds,
                "cpu_seconds": self.cpu_seconds, "backend": self.backend, "notes": list(self.notes),
                "stats": dict(self.stats)}

    def __str__(self) -> str:
        head = {"valid": "VALID", "invalid": "INVALID",
                "sampled": "NO FAILURE IN A SAMPLE (not a full check)"}.get(self.verdict, self.verdict.upper())
        lines = [f"certificate {self.path}: {head}"]
        lines.append("  claims re-evaluated: " + ", ".join(
            f"{lab} {self.checked.get(lab, 0)}/{self.cells.get(lab, 0)}" for lab in ("reach", "leave", "unresolved")
            if self.cells.get(lab, 0) or self.checked.get(lab, 0))
            + (" (every labelled cell)" if self.all_cells else " (a random sample)"))
        lines.append("  " + ", ".join(f"{k} {'ok' if v else 'FAILED'}" for k, v in self.checks.items()))
        t = self.target
        if t and "q_bound" in t:
            nan = float("nan")
            lines.append(f"  target: q <= {t.get('q_bound', nan):.6g} (claimed {t.get('q', nan):.6g}), offset "
                         f"{t.get('offset_bound', nan):.3g} <= (1 - q) rho = {t.get('offset_allowed', nan):.3g}")
        elif t and "kind" in t:
            lines.append(f"  target: {t['kind']}" + (f", {t['pieces']} pieces" if "pieces" in t else ""))
        if self.fractions.get("recomputed"):
            fr = self.fractions["recomputed"]
            lines.append("  fractions: " + ", ".join(f"{k} {v[0]:.6f}" for k, v in fr.items()))
        for f in self.failures:
            lines.append(f"  - [{f['check']}] {f['reason']}")
        if self.n_failures > len(self.failures):
            lines.append(f"  ... and {self.n_failures - len(self.failures)} more failure(s)")
        for n in self.notes:
            lines.append(f"  note: {n}")
        tail = f"({self.seconds:.2f} s"
        if self.cpu_seconds:
            tail += f", {self.cpu_seconds:.2f} s CPU"
        if self.backend:
            tail += f"; {self.backend}"
        lines.append(tail + ")")
        return "\n".join(lines)


def sample_note(checked: int, total: int) -> str:
    return (f"only {checked} of the {total} labelled cells' step claims were re-evaluated (a random sample): the "
            "certificate proves its fractions only if the other cells' claims hold too, which this run did not check; "
            "a failure in the sample would have shown the certificate false, its absence shows nothing about the rest "
            "(run with every cell, the default, for a proof)")


