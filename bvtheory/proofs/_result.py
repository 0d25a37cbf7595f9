"""The result of a basin proof, :class:`BasinProof`: fractions, cells, labels and the certificate
it saves (the format: docs/proofs.md; the checker: :mod:`bvtheory.certificates`)."""

from __future__ import annotations

import hashlib
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._repr import compact_repr
from ..files import atomic_write_bytes, atomic_write_json, certificate_paths
from ..integrate import PAPER_DT
from ..sampling import DEFAULT_HALF_WIDTH, HEADING_SPREAD
from ..vehicle import Vehicle
from ._radial_target import KStepTarget, Target, certified_target
from ._reduced_map import to_reduced

#: Default base grid (r cells, alpha cells) of the adaptive prover (bvtheory.proofs._radial):
#: coarse, since refinement goes as deep as needed where it is needed.
DEFAULT_RESOLUTION = (16, 16)
#: End time of the trajectories :meth:`BasinProof.plot` draws (600 paper steps).
PLOT_T_FINAL = 30.0


@dataclass(frozen=True, eq=False)
class BasinProof:
    """Result of :func:`bvtheory.prove_basin`: proved reach / leave / unresolved cells and fractions.

    Attributes
    ----------
    reach, leave, unresolved : float
        Start-set fractions (the uniform density of :func:`bvtheory.basins`) of the cells proved
        reach, proved leave and neither; they sum to 1. In the pose form (``coordinates ==
        "pose"``) a cell's measure has no closed form: ``reach`` and ``leave`` are sums of proved
        LOWER bounds of the cells' measures (``measure``; upper bounds in ``measure_hi``) and
        ``unresolved`` = 1 - reach - leave, so reach and leave are proved lower bounds there.
    lo, hi : ndarray (n, 2) or (n, 3)
        The cells: (r, alpha), or (x, y, theta) in the pose form.
    label : ndarray of int8 (n,)
        0 unresolved, 1 reach, 2 leave.
    k, image_lo, image_hi, stays, rank : the certificate arrays (see docs/proofs.md).
    target : Target or None
        The proved neighbourhood N of the rest point (None: nothing to reach).
    hypotheses : tuple of str
        What the proof assumes (model, time step, region, rounding).
    reason : str
        Why there is no target, if there is none; else "".
    wall_time : float
        Seconds.
    """

    vehicle: Vehicle = field(repr=False)
    reach: float
    leave: float
    unresolved: float
    lo: np.ndarray = field(repr=False)
    hi: np.ndarray = field(repr=False)
    label: np.ndarray = field(repr=False)
    k: np.ndarray = field(repr=False)
    image_lo: np.ndarray = field(repr=False)
    image_hi: np.ndarray = field(repr=False)
    stays: np.ndarray = field(repr=False)
    rank: np.ndarray = field(repr=False)
    measure: np.ndarray = field(repr=False)
    target: Target | KStepTarget | None = field(repr=False)
    grid: Any = field(repr=False)
    r_max: float = 10.0
    half_width: float = DEFAULT_HALF_WIDTH
    heading_spread: float = HEADING_SPREAD
    dt: float = PAPER_DT
    resolution: tuple = DEFAULT_RESOLUTION
    k_max: int = 40
    model: str = "two-sensor"
    coordinates: str = "r-alpha"
    hypotheses: tuple = field(default=(), repr=False)
    reason: str = ""
    wall_time: float = 0.0
    stats: dict = field(default_factory=dict, repr=False)
    measure_hi: np.ndarray | None = field(default=None, repr=False)
    engine: Any = field(default=None, repr=False)
    escape: Any = field(default=None, repr=False)

    __repr__ = compact_repr

    @property
    def n_cells(self) -> int:
        return int(self.label.size)

    @property
    def fractions(self) -> dict[str, float]:
        return {"reach": self.reach, "leave": self.leave, "unresolved": self.unresolved}

    def __str__(self) -> str:
        t = "no target" if self.target is None else f"N: rho = {self.target.rho:.3g}, q = {self.target.q:.4f}"
        return (f"BasinProof({self.coordinates}, {self.n_cells} cells, {t}): reach {self.reach:.4f}, "
                f"leave {self.leave:.4f}, unresolved {self.unresolved:.4f} ({self.wall_time:.2f} s)")

    def classify(self, poses: Any) -> np.ndarray:
        """Labels "reach", "leave" or "unresolved" of poses (m, 3) (or one pose (3,)), by the
        cell that holds each; a pose outside the analysed domain is "unresolved"."""
        p = np.asarray(poses, float)
        if p.ndim not in (1, 2) or p.shape[-1] != 3:
            raise ValueError(f"`poses` must have shape (m, 3) or (3,), got {p.shape}")
        if self.coordinates == "pose":
            leaf = self.grid.locate(np.atleast_2d(p))
        else:
            leaf = self.grid.locate(to_reduced(np.atleast_2d(p), self.vehicle.stimulus.source))
        names = np.array(["unresolved", "reach", "leave"])
        out = np.where(leaf >= 0, names[self.label[np.maximum(leaf, 0)]], "unresolved")
        return out if p.ndim == 2 else out[0]

    def to_dict(self) -> dict:
        """JSON-safe summary (no cell arrays; see :meth:`save` for the certificate)."""
        return {"format": "bvtheory-basin-proof", "vehicle": self.vehicle.to_dict(), "model": self.model,
                "dt": self.dt, "coordinates": self.coordinates, "resolution": list(self.resolution),
                "k_max": self.k_max, "r_max": self.r_max, "n_cells": self.n_cells,
                "start_set": {"half_width": self.half_width, "heading_spread": self.heading_spread},
                "fractions": self.fractions,
                "target": None if self.target is None else self.target.to_dict(),
                "reason": self.reason, "hypotheses": list(self.hypotheses), "wall_time": self.wall_time,
                "stats": self.stats}

    def save(self, path: str | Path, version: int | None = None) -> Path:
        """Write the certificate: ``path`` (JSON) and ``path`` with suffix ``.npz`` (arrays;
        ``c.json`` -> ``c.npz``), both atomically, the arrays first (a crash in between leaves the
        old JSON, whose digest refuses the new arrays). ``path`` is checked first
        (:func:`bvtheory.files.certificate_paths`: no device, folder, missing folder, ``.npz``).

        ``version`` 2 (the default for an (r, alpha) proof where :mod:`bvtheory.certificates`
        provides the format) stores every step of every reach and leave cell's edge as a padded
        claim, the leaves' (level, index) and the target's cover (docs/proofs.md, "Certificate");
        1 the format of one final image per cell (cells, final images, labels, ranks)."""
        from ._writer import default_version, save_v2

        if version is not None and (isinstance(version, bool) or version not in (1, 2)):
            raise ValueError(f"`version` must be 1 or 2, got {version!r}")
        p, npz = certificate_paths(path)
        version = default_version(self) if version is None else version
        if version == 2:
            return save_v2(self, p)
        if isinstance(self.target, KStepTarget):
            raise ValueError("a k-step target is stated by version-2 certificates only; save with version=2")
        if self.escape is not None:
            raise ValueError("an escape region (which some leave cells rest on) is stated by version-2 certificates "
                             "only; save with version=2")
        buf = io.BytesIO()
        np.savez_compressed(buf, lo=self.lo, hi=self.hi, k=self.k.astype(np.int32),
                            image_lo=self.image_lo, image_hi=self.image_hi, stays=self.stays.astype(bool),
                            label=self.label.astype(np.int8), rank=self.rank.astype(np.int32))
        raw = buf.getvalue()
        atomic_write_bytes(npz, raw)
        digest = hashlib.sha256(raw).hexdigest()
        dim = self.lo.shape[1]
        if dim == 2:
            domain = {"lo": [0.0, -math.pi], "hi": [self.r_max, math.pi]}
            target = None if self.target is None else certified_target(self.target)
        else:
            xs, ys = self.vehicle.stimulus.source
            domain = {"lo": [xs - self.r_max, ys - self.r_max, -math.pi],
                      "hi": [xs + self.r_max, ys + self.r_max, math.pi]}
            target = None if self.target is None else self.target.to_dict()
        data: dict[str, Any] = {"format": "bvtheory-basin-certificate", "version": 1,
                                "vehicle": self.vehicle.to_dict(),
                "model": self.model, "dt": self.dt, "coordinates": self.coordinates,
                "periodic": [False, True] if dim == 2 else [False, False, True],
                "domain": domain, "target": target,
                "start_set": {"half_width": self.half_width, "heading_spread": self.heading_spread},
                "fractions": self.fractions, "hypotheses": list(self.hypotheses),
                "resolution": list(self.resolution), "k_max": self.k_max, "reason": self.reason,
                "arrays": npz.name, "arrays_sha256": digest}
        if dim == 3:
            data["start_set"] = {**data["start_set"], "measure_split": int(self.stats["measure_split"])}
        atomic_write_json(p, data)
        return p

    def plot(self, axes: Any = None, *, trajectories: int = 8, seed: int = 0) -> Any:
        """The proved map in (r, alpha) and in the plane; see :func:`bvtheory.plot.plot_basin_proof`
        (the pose form: one plane axes, :func:`bvtheory.plot.plot_pose_basin_proof`)."""
        from ..integrate import simulate
        from ..plot import plot_basin_proof, plot_pose_basin_proof
        from ..sampling import sample_start_poses

        paths = None
        if trajectories:
            p0 = sample_start_poses(seed, int(trajectories), half_width=self.half_width,
                                    source=self.vehicle.stimulus.source, spread=self.heading_spread)
            paths = simulate(self.vehicle, p0, PLOT_T_FINAL, dt=self.dt).poses
        if self.coordinates == "pose":
            from .._attractor import attractor

            curves = attractor(self.vehicle, "two-sensor").curves
            return plot_pose_basin_proof(self, ax=axes, paths=paths, curves=curves)
        return plot_basin_proof(self, axes=axes, paths=paths, seed=seed)

def load_certificate_arrays(path: str | Path) -> tuple[dict, dict[str, np.ndarray]]:
    """(JSON dict, arrays) of a saved certificate (no verification: that is the checker's job)."""
    p = Path(path)
    data = json.loads(p.read_text())
    with np.load(p.with_name(data["arrays"])) as z:
        arrays = {k: z[k] for k in z.files}
    return data, arrays
