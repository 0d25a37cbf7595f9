"""``bv.verify_certificate``: the one entry point of the checker, for every format version."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ._format_v2 import CertificateError, read_json
from ._report import CertificateCheck

#: The exit status of ``bvtheory verify-certificate`` per verdict (2: not a readable certificate).
EXIT_STATUS = {"valid": 0, "invalid": 1, "sampled": 3}


def verify_certificate(path: str | Path, *, sample: int | None = None, seed: int = 0, all_cells: bool | None = None,
                       progress: Callable[[int, int], None] | None = None, backend: str = "auto") -> CertificateCheck:
    """Re-verify a basin certificate independently of the prover (docs/certificates.md).

    Parameters
    ----------
    path : str or Path
        The certificate's JSON file (``BasinProof.save``); its NPZ is the file its ``arrays``
        field names, beside it. Format version 2 or 1.
    sample : int, optional
        Re-evaluate the step claims of only this many random labelled cells (a spot check: the
        verdict is then "sampled", never "valid"). Default: every labelled cell.
    seed : int
        Seed of the sample (>= 0).
    all_cells : bool, optional
        True: every labelled cell, whatever ``sample`` says (the default anyway).
    progress : callable, optional
        ``progress(done, total)`` once the cells' claims are checked.
    backend : {"auto", "compiled", "python"}
        The arithmetic: the compiled one where a C compiler and FLINT are available (auto), or
        python-flint.

    Returns
    -------
    CertificateCheck
        ``.verdict`` ("valid", "invalid", "sampled"), ``.passed`` (valid), the failures naming the
        check, the cell and the step, what was re-derived and what taken as given (``.notes``).

    Raises
    ------
    ValueError
        The file is not a readable certificate, or an argument is out of range (one line naming
        the file, the field or the argument).

    Examples
    --------
    >>> import bvtheory as bv
    >>> veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    >>> path = bv.prove_basin(veh).save("c.json")              # doctest: +SKIP
    >>> bv.verify_certificate(path).verdict                    # doctest: +SKIP
    'valid'
    """
    if sample is not None and (isinstance(sample, bool) or not isinstance(sample, int) or sample < 0):
        raise ValueError(f"`sample` must be an integer >= 0 (or None: every cell), got {sample!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"`seed` must be an integer >= 0, got {seed!r}")
    if backend not in ("auto", "compiled", "python"):
        raise ValueError(f"`backend` must be 'auto', 'compiled' or 'python', got {backend!r}")
    full = bool(all_cells) or sample is None
    p = Path(path)
    meta = read_json(p)
    version = meta.get("version")
    if version == 2:
        from ._checker_v2 import verify_v2

        res = verify_v2(p, all_cells=full, sample=sample, seed=seed, backend=backend)
    elif version == 1:
        from ._checker_v1 import verify_v1

        res = verify_v1(p, all_cells=full, sample=sample, seed=seed, backend=backend, meta=meta)
    else:
        raise CertificateError(f"{str(p)!r}: certificate `version` {version!r} is not supported (this checker reads "
                               "versions 1 and 2)")
    if progress is not None:
        n = sum(res.checked.values())
        progress(n, n)
    return res


__all__ = ["EXIT_STATUS", "verify_certificate"]
