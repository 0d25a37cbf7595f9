"""How many threads bvtheory computes in: the CPUs this process may use, or ``BVTHEORY_THREADS``.

One number for every parallel part of the package: the compiled CasADi chunks and CasADi's
threaded ``map`` (:mod:`bvtheory.compiled`, :mod:`bvtheory.rollout`), the SIMD kernels
(:mod:`bvtheory.simd`) and the basin prover's batches (:mod:`bvtheory.proofs`). Results never depend
on it (a batch gives the same bits with any number of threads); only the time does.

* :func:`available_cpus`: the CPUs the process may run on, its affinity mask where the system has
  one (``os.sched_getaffinity``: a container or ``taskset`` limits it), else ``os.cpu_count()``.
* :func:`thread_count`: ``BVTHEORY_THREADS`` if set (a whole number >= 1), else
  :func:`available_cpus`. Read at each use, so a change of the variable takes effect on the next
  roll-out or proof.

``learn``'s grid caps its worker processes at :func:`available_cpus` too.

>>> import os
>>> thread_count() == (int(os.environ["BVTHEORY_THREADS"]) if os.environ.get("BVTHEORY_THREADS") else available_cpus())
True
"""

from __future__ import annotations

import os

#: The environment variable that sets the thread count (unset or empty: the available CPUs).
ENV_THREADS = "BVTHEORY_THREADS"


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the system has one, else the count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - no affinity mask (macOS, Windows)
        return max(1, os.cpu_count() or 1)


def thread_count() -> int:
    """Threads of a roll-out or a proof: ``BVTHEORY_THREADS``, else :func:`available_cpus`.

    Raises
    ------
    ValueError
        ``BVTHEORY_THREADS`` is set to something other than a whole number >= 1.
    """
    raw = os.environ.get(ENV_THREADS, "").strip()
    if not raw:
        return available_cpus()
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"the environment variable {ENV_THREADS} must be a whole number >= 1 (threads per "
                         f"roll-out and proof), got {raw!r}; unset it to use the {available_cpus()} CPU(s) this "
                         "process may use")
    return n
