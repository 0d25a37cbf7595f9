"""``bv.verify_certificate``: the one entry point of the checker, dispatching on the certificate's
coordinates to :func:`~bvtheory.certificates.check_radial_certificate` ("r-alpha") or
:func:`~bvtheory.certificates.check_pose_certificate` ("pose")."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ._format import read_certificate
from ._pose_checker import check_pose_certificate
from ._radial_checker import check_radial_certificate
from ._report import DEFAULT_SAMPLE, CertificateCheck


def verify_certificate(path: str | Path, *, all_cells: bool = False, sample: int = DEFAULT_SAMPLE, seed: int = 0,
                       progress: Callable[[int, int], None] | None = None) -> CertificateCheck:
    """Re-verify a basin certificate independently of the prover: ``bv.verify_certificate``.

    Parameters
    ----------
    path : str or Path
        The certificate's JSON file (``BasinProof.save``; its NPZ is the file its ``arrays`` field
        names, beside it).
    all_cells : bool
        Re-evaluate the enclosure of every cell; otherwise of a random sample.
    sample : int
        Cells in the random sample (>= 0): reach/leave cells first, unresolved ones where there are
        fewer. (r, alpha) leave cells of rank 0 whose claimed image is not outside the domain (they
        leave at an inner step, not recorded) are always re-evaluated.
    seed : int
        Seed of the sample.
    progress : callable, optional
        ``progress(done, total)`` after each re-evaluated cell.

    Returns
    -------
    CertificateCheck
        ``.passed``, the cells checked per label, the first failures with reasons naming the cell.

    Raises
    ------
    ValueError
        The file is not a readable certificate (:func:`bvtheory.certificates.read_certificate`).

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> path = bv.prove_basin(veh).save("c.json")              # doctest: +SKIP
    >>> bv.verify_certificate(path, all_cells=True).passed     # doctest: +SKIP
    True
    """
    if isinstance(sample, bool) or not isinstance(sample, (int, np.integer)) or sample < 0:
        raise ValueError(f"`sample` must be an integer >= 0, got {sample!r}")
    check = check_pose_certificate if read_certificate(path).meta["coordinates"] == "pose" else check_radial_certificate
    return check(path, all_cells=all_cells, sample=sample, seed=seed, progress=progress)
