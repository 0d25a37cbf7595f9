"""The result of a certificate check, :class:`CertificateCheck`, and the failures it collects."""

from __future__ import annotations

from dataclasses import dataclass, field

from .._repr import compact_repr
from ._format import LABELS

#: Cells whose enclosure is re-evaluated by default (a random sample; ``all_cells=True`` for all).
DEFAULT_SAMPLE = 200
#: Failures kept in the result (the count of all of them is kept too).
MAX_FAILURES = 20


@dataclass(frozen=True, eq=False)
class CertificateCheck:
    """Result of :func:`bvtheory.verify_certificate`.

    Attributes
    ----------
    passed : bool
        Every check below held.
    path : str
    checked : dict
        label -> number of cells whose enclosure was re-evaluated.
    cells : dict
        label -> number of cells in the certificate.
    failures : list of dict
        The first :data:`MAX_FAILURES` failures: {"check", "cell" (index or None), "reason"}.
    n_failures : int
        All failures found.
    checks : dict
        check name -> True/False: "arrays_sha256", "structure", "tiling", "enclosures", "reach",
        "leave", "target", "fractions".
    target : dict
        The recomputed q bound, the offset bound and rho.
    fractions : dict
        The recomputed start-set fractions (label -> [lo, hi]) and the claimed ones.
    seconds : float
    all_cells : bool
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

    __repr__ = compact_repr

    def to_dict(self) -> dict:
        return {"passed": self.passed, "path": self.path, "checked": dict(self.checked), "cells": dict(self.cells),
                "all_cells": self.all_cells, "checks": dict(self.checks), "failures": list(self.failures),
                "n_failures": self.n_failures, "target": dict(self.target), "fractions": dict(self.fractions),
                "seconds": self.seconds}

    def __str__(self) -> str:
        lines = [f"certificate {self.path}: {'VALID' if self.passed else 'INVALID'}"]
        lines.append("  enclosures re-evaluated: " + ", ".join(
            f"{lab} {self.checked.get(lab, 0)}/{self.cells.get(lab, 0)}" for lab in LABELS.values())
            + (" (all cells)" if self.all_cells else " (random sample)"))
        lines.append("  " + ", ".join(f"{k} {'ok' if v else 'FAILED'}" for k, v in self.checks.items()))
        if self.target and "q" not in self.target and "kind" in self.target:  # a pose target
            lines.append(f"  target: {self.target['kind']}"
                         + (f", {self.target['pieces']} pieces" if "pieces" in self.target else ""))
        elif self.target and "q" in self.target:
            t = self.target
            nan = float("nan")
            lines.append(f"  target: q <= {t.get('q_bound', nan):.6g} (claimed {t.get('q', nan):.6g}),"
                         f" offset {t.get('offset_bound', nan):.3g} <= (1 - q) rho = "
                         f"{t.get('offset_allowed', nan):.3g}")
        if self.fractions.get("recomputed"):
            fr = self.fractions["recomputed"]
            lines.append("  fractions: " + ", ".join(f"{k} {v[0]:.6f}" for k, v in fr.items()))
        for f in self.failures:
            lines.append(f"  - [{f['check']}] {f['reason']}")
        if self.n_failures > len(self.failures):
            lines.append(f"  ... and {self.n_failures - len(self.failures)} more failure(s)")
        lines.append(f"({self.seconds:.2f} s)")
        return "\n".join(lines)


class Failures:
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
