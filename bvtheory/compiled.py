"""Compiled CasADi functions: C code generation, the machine's C compiler, a cache on disk.

The CasADi backend of the roll-out layer (:mod:`bvtheory.rollout` builds its chunks with
:func:`compile_batched`) and the compiler, disk cache and thread pool the SIMD backend
(:mod:`bvtheory.simd`) shares; it knows nothing of vehicles, steps or the backend policy.

Every hot-path CasADi Function goes through :func:`compile`. It generates C for the function
(``casadi.CodeGenerator``), compiles it to a shared object and loads it with
``casadi.external``. The shared object is cached on disk under a key that hashes the generated
C source, the CasADi version, the compiler and its flags, so a second process (or a second
call) loads it instead of recompiling. Concurrent processes are safe: compilation holds an
exclusive lock on a per-key lock file and the finished object is moved into place with an
atomic ``os.replace``.

Environment:

* ``BVTHEORY_JIT=0`` turns compilation off (every function is returned unchanged);
* ``BVTHEORY_CACHE`` overrides the cache directory (default ``~/.cache/bvtheory``);
* ``CC`` names the compiler (default: ``gcc``, else ``cc``).

With no compiler (or if compilation fails) :func:`compile` warns once and returns the
uncompiled function, which computes the same numbers in CasADi's virtual machine.

:func:`compile_batched` adds a C loop to the generated code and returns a
:class:`BatchedFunction` that applies the function to n independent blocks of its inputs
(chunks of start poses) in :func:`bvtheory.threads.thread_count` threads, reading and writing
NumPy arrays in place through ``ctypes`` (which releases the GIL): no CasADi matrix is converted
element by element, which for a roll-out of many poses costs more than the roll-out itself.

The compiled function has no derivatives (``casadi.external`` loads only the function itself):
build derivatives symbolically first and compile the derivative function (as
:mod:`learn.returns` does for the exact gradient).

Examples
--------
>>> import casadi as ca
>>> x = ca.SX.sym("x")
>>> f = compile(ca.Function("sq_plus_one", [x], [x * x + 1]))
>>> float(f(3.0))
10.0
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .threads import available_cpus, thread_count

#: Compiler flags. -O3: optimise; -fno-math-errno: sqrt and friends need not set errno, so gcc
#: inlines them and merges sin/cos of one angle into sincos (no change in any result);
#: -ffp-contract=off: never fuse a*b+c into an FMA, so the compiled code rounds exactly like
#: CasADi's virtual machine and a batch equals its columns evaluated one by one. No -ffast-math:
#: it would change results and break the NaN/inf checks of the integrators.
CFLAGS = ("-O3", "-fno-math-errno", "-ffp-contract=off", "-fPIC", "-shared")
#: Libraries to link.
LDLIBS = ("-lm",)
#: Environment variables.
ENV_JIT, ENV_CACHE, ENV_CC = "BVTHEORY_JIT", "BVTHEORY_CACHE", "CC"
#: Seconds a compilation may take before it is abandoned (and the function used uncompiled).
COMPILE_TIMEOUT = 600.0


@dataclass
class CompileStats:
    """Counters of this process: ``compiles`` (C compiler runs), ``disk_hits`` (shared objects
    loaded from the cache), ``memory_hits`` (functions already loaded in this process),
    ``fallbacks`` (functions returned uncompiled)."""

    compiles: int = 0
    disk_hits: int = 0
    memory_hits: int = 0
    fallbacks: int = 0

    def to_dict(self) -> dict:
        return dict(vars(self))


#: The counters (tests read them).
STATS = CompileStats()
_LOADED: dict[str, Any] = {}
_LOCK = threading.Lock()
_WARNED: set[str] = set()


def jit_enabled() -> bool:
    """False when ``BVTHEORY_JIT`` is set to 0/false/no/off."""
    return os.environ.get(ENV_JIT, "1").strip().lower() not in ("0", "false", "no", "off")


def cache_dir() -> Path:
    """The directory of compiled shared objects: ``$BVTHEORY_CACHE`` or ``~/.cache/bvtheory``."""
    env = os.environ.get(ENV_CACHE)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "bvtheory"


def find_compiler() -> str | None:
    """Path of the C compiler: ``$CC``, else ``gcc``, else ``cc``; None if there is none."""
    for name in (os.environ.get(ENV_CC), "gcc", "cc"):
        if name:
            path = shutil.which(name)
            if path:
                return path
    return None


def _warn(key: str, message: str) -> None:
    if key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(message, RuntimeWarning, stacklevel=3)


@contextlib.contextmanager
def _file_lock(path: Path) -> Iterator[None]:
    """Exclusive inter-process lock on ``path`` (fcntl; a no-op where fcntl is missing)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def generate_source(f: Any) -> str:
    """The C source CasADi generates for Function ``f`` (no header, no main)."""
    import casadi as ca

    cg = ca.CodeGenerator(f"bv_{f.name()}", {"with_header": False})
    cg.add(f)
    return cg.dump()


@functools.lru_cache(maxsize=1)
def host_cpu() -> str:
    """Identity of this machine's CPU for the cache key of ``-march=native`` builds: the model
    name and the feature flags of /proc/cpuinfo (or ``platform.processor()`` where there is no
    such file). A cache directory shared between machines then never hands an AVX-512 kernel to
    a CPU without AVX-512."""
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return platform.processor() or platform.machine()
    keep = [ln.split(":", 1)[1].strip() for ln in text.splitlines()
            if ln.split(":", 1)[0].strip() in ("model name", "flags", "Features", "CPU part")]
    return " | ".join(dict.fromkeys(keep)) or platform.machine()


def source_key(source: str, compiler: str, flags: Sequence[str] = CFLAGS + LDLIBS) -> str:
    """Cache key: hash of the source, CasADi version, compiler, flags and platform, and the host
    CPU (:func:`host_cpu`) when the flags hold ``-march=native``."""
    import casadi as ca

    h = hashlib.sha256()
    cpu = host_cpu() if "-march=native" in flags else ""
    for part in (source, str(getattr(ca, "__version__", "?")), compiler, " ".join(flags), platform.machine(),
                 sys.platform, cpu):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


def _build(source: str, compiler: str, target: Path, flags: Sequence[str] = CFLAGS,
           libs: Sequence[str] = LDLIBS) -> None:
    """Compile ``source`` into ``target`` atomically (temporary files in the same directory)."""
    fd, c_path = tempfile.mkstemp(suffix=".c", dir=target.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(source)
    so_tmp = target.with_name(f"{target.stem}.{os.getpid()}.{threading.get_ident()}.tmp.so")
    try:
        subprocess.run([compiler, *flags, c_path, "-o", str(so_tmp), *libs], check=True,
                       capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        os.replace(so_tmp, target)
    finally:
        for p in (Path(c_path), so_tmp):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()


#: The C loop appended to the generated code by :func:`compile_batched`: block k of input i
#: starts at base_in[i] + k * stride_in[i] (stride 0: shared), likewise for the outputs.
DRIVER = """
CASADI_SYMBOL_EXPORT int bv_batch_{name}(const casadi_real** base_in, const casadi_int* stride_in,
    casadi_real** base_out, const casadi_int* stride_out, casadi_int start, casadi_int stop,
    casadi_int* iw, casadi_real* w, const casadi_real** arg, casadi_real** res) {{
  casadi_int k, i;
  for (k = start; k < stop; ++k) {{
    for (i = 0; i < {n_in}; ++i) arg[i] = base_in[i] + k * stride_in[i];
    for (i = 0; i < {n_out}; ++i) res[i] = base_out[i] + k * stride_out[i];
    if ({name}(arg, res, iw, w, 0)) return 1;
  }}
  return 0;
}}
"""


def _shared_object(f: Any, extra: str = "") -> Path | None:
    """Path of the compiled shared object of ``f`` (plus ``extra`` C source), compiling it if the
    cache does not hold it; None (after a warning) when JIT is off, there is no compiler or
    compilation fails."""
    if not jit_enabled():
        return None
    return shared_object_of_source(f.name(), generate_source(f) + extra)


def shared_object_of_source(name: str, source: str, flags: Sequence[str] = CFLAGS,
                            libs: Sequence[str] = LDLIBS, fallback: str = "using it uncompiled") -> Path | None:
    """Compile C ``source`` with ``flags`` into the disk cache (keyed by source, flags, compiler,
    CasADi version, platform), under the lock; the path, or None with a warning when there is no
    compiler or compilation fails."""
    compiler = find_compiler()
    if compiler is None:
        STATS.fallbacks += 1
        _warn("no-compiler", "no C compiler found (set $CC or install gcc): CasADi functions run "
                             "uncompiled, several times slower; set BVTHEORY_JIT=0 to silence this")
        return None
    key = f"{name}_{source_key(source, compiler, tuple(flags) + tuple(libs))}"
    directory = cache_dir()
    target = directory / f"{key}.so"
    with _LOCK:
        if key in _LOADED:                    # the file it was loaded from, even if $BVTHEORY_CACHE moved since
            STATS.memory_hits += 1
            return _LOADED[key]
        try:
            directory.mkdir(parents=True, exist_ok=True)
            if target.exists():
                STATS.disk_hits += 1
            else:
                with _file_lock(directory / f"{key}.lock"):
                    if target.exists():          # another process finished it meanwhile
                        STATS.disk_hits += 1
                    else:
                        _build(source, compiler, target, flags, libs)
                        STATS.compiles += 1
        except (OSError, subprocess.SubprocessError) as exc:
            STATS.fallbacks += 1
            detail = getattr(exc, "stderr", None) or str(exc)
            _warn(f"fail-{key}", f"compiling {name!r} failed ({detail.strip()[:300]}); {fallback}")
            return None
        _LOADED[key] = target
        return target


def compile(f: Any) -> Any:  # noqa: A001 - the verb is the point
    """Return a function equivalent to CasADi Function ``f``, compiled where possible.

    Parameters
    ----------
    f : casadi.Function

    Returns
    -------
    casadi.Function
        ``casadi.external`` of the compiled shared object (same name, inputs and outputs as
        ``f``), or ``f`` itself when ``BVTHEORY_JIT=0``, when no compiler is found, or when
        compilation fails (the last two with a warning).
    """
    import casadi as ca

    if not isinstance(f, ca.Function):
        raise TypeError(f"`f` must be a casadi.Function, got {type(f).__name__}")
    path = _shared_object(f)
    if path is None:
        return f
    key = ("external", str(path))
    if key not in _EXTERNALS:
        try:
            _EXTERNALS[key] = ca.external(f.name(), str(path))
        except RuntimeError as exc:
            STATS.fallbacks += 1
            _warn(f"load-{path}", f"loading {path} failed ({exc}); using {f.name()!r} uncompiled")
            return f
    return _EXTERNALS[key]


_EXTERNALS: dict[tuple, Any] = {}
_POOL: list[Any] = []


def thread_pool() -> Any:
    """The worker threads of every backend; a new pool after os.fork (a forked child has none of
    the parent's threads, and submitting to the inherited pool would wait forever)."""
    if not _POOL or _POOL[0][0] != os.getpid():
        from concurrent.futures import ThreadPoolExecutor

        _POOL[:] = [(os.getpid(), ThreadPoolExecutor(max_workers=max(thread_count(), available_cpus()),
                                                     thread_name_prefix="bvtheory-batch"))]
    return _POOL[0][1]


class BatchedFunction:
    """A CasADi Function applied to n independent blocks of its inputs by compiled C, in threads.

    Built by :func:`compile_batched`. Input i is either *shared* (the same ``nnz_in(i)`` numbers
    for every block) or *batched* (n blocks of ``nnz_in(i)`` numbers, block after block, each
    block in CasADi's column-major order); every output is batched. Inputs and outputs must be
    dense.

    Attributes
    ----------
    f : casadi.Function
        The function of one block.
    compiled : bool
        False when it runs in CasADi's virtual machine (no compiler, ``BVTHEORY_JIT=0``).
    """

    def __init__(self, f: Any, path: Path | None, lazy: bool = False):
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise ValueError(f"input {i} of {f.name()!r} must be dense")
        for j in range(f.n_out()):
            if not f.sparsity_out(j).is_dense():
                raise ValueError(f"output {j} of {f.name()!r} must be dense")
        self.f = f
        self.nnz_in = [f.nnz_in(i) for i in range(f.n_in())]
        self.nnz_out = [f.nnz_out(j) for j in range(f.n_out())]
        self._lib: Any = None
        self._pending = lazy                  # compile on the first call that asks for it
        if path is not None:
            self._load(path)
        self._mapped: dict[tuple[int, int], Any] = {}

    def _load(self, path: Path) -> None:
        import ctypes

        lib = ctypes.CDLL(str(path))
        fn = getattr(lib, f"bv_batch_{self.f.name()}")
        fn.restype = ctypes.c_int
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f"{self.f.name()}_work")(*(ctypes.byref(x) for x in sizes))
        self._sizes = [int(x.value) for x in sizes]            # sz_arg, sz_res, sz_iw, sz_w
        self._lib, self._fn = lib, fn

    def _compile_now(self) -> None:
        self._pending = False
        path = _shared_object(self.f, DRIVER.format(name=self.f.name(), n_in=self.f.n_in(), n_out=self.f.n_out()))
        if path is not None:
            try:
                self._load(path)
            except OSError as exc:
                STATS.fallbacks += 1
                _warn(f"load-{path}", f"loading {path} failed ({exc}); using {self.f.name()!r} uncompiled")

    @property
    def compiled(self) -> bool:
        return self._lib is not None

    def __call__(self, n: int, *inputs: np.ndarray, shared: Sequence[bool],
                 n_threads: int | None = None, jit: bool = True) -> list[np.ndarray]:
        """Evaluate n blocks.

        Parameters
        ----------
        n : int
            Number of blocks.
        *inputs : ndarray
            One per input of ``f``: ``nnz_in(i)`` numbers (shared) or ``n * nnz_in(i)`` (batched),
            in C order.
        shared : sequence of bool
            Which inputs are shared.
        n_threads : int, optional
            Threads (default :func:`bvtheory.threads.thread_count`); the blocks are split into
            contiguous ranges.
        jit : bool
            For a lazy function (``compile_batched(f, lazy=True)``): False evaluates in CasADi's
            virtual machine without compiling (for small work, where compiling costs more than it
            saves); the first call with True compiles. The two agree bit for bit (same IEEE
            operations, same libm; tested).

        Returns
        -------
        list of ndarray
            Output j with shape (n, nnz_out(j)): row k is block k's output, column-major.
        """
        if len(inputs) != len(self.nnz_in) or len(shared) != len(inputs):
            raise ValueError(f"`inputs` and `shared` must have {len(self.nnz_in)} entries")
        arrays = []
        for i, (a, sh) in enumerate(zip(inputs, shared)):
            a = np.ascontiguousarray(a, dtype=float).ravel()
            want = self.nnz_in[i] * (1 if sh else n)
            if a.size != want:
                raise ValueError(f"input {i} must have {want} numbers, got {a.size}")
            arrays.append(a)
        outs = [np.empty((n, k)) for k in self.nnz_out]
        threads = thread_count() if n_threads is None else int(n_threads)
        if threads < 1:
            raise ValueError(f"`n_threads` must be >= 1, got {n_threads!r}")
        if jit and self._pending:
            self._compile_now()
        if self._lib is None:
            self._call_vm(n, arrays, shared, outs)
        else:
            self._call_c(n, arrays, shared, outs, threads)
        return outs

    def _call_c(self, n: int, arrays: list[np.ndarray], shared: Sequence[bool], outs: list[np.ndarray],
                threads: int) -> None:
        import ctypes

        dp = ctypes.POINTER(ctypes.c_double)
        n_in, n_out = len(arrays), len(outs)
        base_in = (dp * n_in)(*(a.ctypes.data_as(dp) for a in arrays))
        stride_in = (ctypes.c_longlong * n_in)(*(0 if sh else k for sh, k in zip(shared, self.nnz_in)))
        base_out = (dp * n_out)(*(o.ctypes.data_as(dp) for o in outs))
        stride_out = (ctypes.c_longlong * n_out)(*self.nnz_out)
        sz_arg, sz_res, sz_iw, sz_w = self._sizes

        def run(start: int, stop: int) -> int:
            iw = np.zeros(max(sz_iw, 1), dtype=np.int64)
            w = np.zeros(max(sz_w, 1))
            arg = (dp * max(sz_arg, 1))()
            res = (dp * max(sz_res, 1))()
            return int(self._fn(base_in, stride_in, base_out, stride_out, ctypes.c_longlong(start),
                                ctypes.c_longlong(stop), iw.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong)),
                                w.ctypes.data_as(dp), arg, res))

        parts = max(1, min(threads, n))
        cuts = [round(n * i / parts) for i in range(parts + 1)]
        if parts == 1:
            codes = [run(0, n)]
        else:
            futures = [thread_pool().submit(run, cuts[i], cuts[i + 1]) for i in range(parts)]
            codes = [fu.result() for fu in futures]
        if any(codes):
            raise RuntimeError(f"evaluating {self.f.name()!r} failed")

    def _call_vm(self, n: int, arrays: list[np.ndarray], shared: Sequence[bool], outs: list[np.ndarray]) -> None:
        threads = thread_count()
        if (n, threads) not in self._mapped:
            self._mapped[n, threads] = self.f if n == 1 else self.f.map(n, "thread", threads)
        args = []
        for i, (a, sh) in enumerate(zip(arrays, shared)):
            r, c = self.f.size_in(i)
            blocks = 1 if sh else n
            args.append(a.reshape(blocks * c, r).T)                 # (r, blocks c), column-major = a
        res = self._mapped[n, threads](*args)
        res = res if isinstance(res, (list, tuple)) else [res]
        for j, o in enumerate(outs):
            o[:] = np.asarray(res[j]).ravel(order="F").reshape(n, self.nnz_out[j])


def compile_batched(f: Any, lazy: bool = False) -> BatchedFunction:
    """:class:`BatchedFunction` of CasADi Function ``f``: its generated C plus a loop over blocks,
    compiled and cached like :func:`compile` (falls back to CasADi's virtual machine the same way).
    With ``lazy`` the compilation waits for the first call with ``jit=True``.

    Examples
    --------
    >>> import casadi as ca, numpy as np
    >>> x, a = ca.SX.sym("x", 2), ca.SX.sym("a")
    >>> g = compile_batched(ca.Function("scale_xy", [x, a], [a * x]))
    >>> g(3, np.arange(6.0), np.array([10.0]), shared=(False, True))[0].tolist()
    [[0.0, 10.0], [20.0, 30.0], [40.0, 50.0]]
    """
    import casadi as ca

    if not isinstance(f, ca.Function):
        raise TypeError(f"`f` must be a casadi.Function, got {type(f).__name__}")
    out = BatchedFunction(f, None, lazy=True)
    if not lazy:
        out._compile_now()
    return out
