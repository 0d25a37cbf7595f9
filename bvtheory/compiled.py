"""Compiled CasADi functions: C code generation, the machine's C compiler, a cache on disk.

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
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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


def source_key(source: str, compiler: str) -> str:
    """Cache key: hash of the source, CasADi version, compiler, flags and platform."""
    import casadi as ca

    h = hashlib.sha256()
    for part in (source, str(getattr(ca, "__version__", "?")), compiler, " ".join(CFLAGS + LDLIBS), platform.machine(),
                 sys.platform):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


def _build(source: str, compiler: str, target: Path) -> None:
    """Compile ``source`` into ``target`` atomically (temporary files in the same directory)."""
    fd, c_path = tempfile.mkstemp(suffix=".c", dir=target.parent)
    with os.fdopen(fd, "w") as fh:
        fh.write(source)
    so_tmp = target.with_name(f"{target.stem}.{os.getpid()}.{threading.get_ident()}.tmp.so")
    try:
        subprocess.run([compiler, *CFLAGS, c_path, "-o", str(so_tmp), *LDLIBS], check=True,
                       capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
        os.replace(so_tmp, target)
    finally:
        for p in (Path(c_path), so_tmp):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()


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
    if not jit_enabled():
        return f
    compiler = find_compiler()
    if compiler is None:
        STATS.fallbacks += 1
        _warn("no-compiler", "no C compiler found (set $CC or install gcc): CasADi functions run "
                             "uncompiled, several times slower; set BVTHEORY_JIT=0 to silence this")
        return f
    source = generate_source(f)
    key = f"{f.name()}_{source_key(source, compiler)}"
    with _LOCK:
        if key in _LOADED:
            STATS.memory_hits += 1
            return _LOADED[key]
        directory = cache_dir()
        target = directory / f"{key}.so"
        try:
            directory.mkdir(parents=True, exist_ok=True)
            if target.exists():
                STATS.disk_hits += 1
            else:
                with _file_lock(directory / f"{key}.lock"):
                    if target.exists():          # another process finished it meanwhile
                        STATS.disk_hits += 1
                    else:
                        _build(source, compiler, target)
                        STATS.compiles += 1
            out = ca.external(f.name(), str(target))
        except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
            STATS.fallbacks += 1
            detail = getattr(exc, "stderr", None) or str(exc)
            _warn(f"fail-{key}", f"compiling CasADi function {f.name()!r} failed ({detail.strip()[:300]}); "
                                 "using it uncompiled")
            return f
        _LOADED[key] = out
        return out
