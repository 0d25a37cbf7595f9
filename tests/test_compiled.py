"""bvtheory.compiled: compiled == uncompiled, the disk cache (in process, across processes,
concurrently), the switches and the fallbacks."""

import os
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pytest

from bvtheory import compiled

#: Agreement of compiled C and CasADi's virtual machine: the same IEEE operations and the same
#: libm, so equal to rounding (1e-12 leaves room for a different libm code path).
EQUAL_TOL = 1e-12


def _function(tag: str) -> ca.Function:
    """A small function with transcendental operations, a branch and a fold; ``tag`` makes its
    source (hence its cache key) unique to the test."""
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    step = ca.Function("step", [x, p], [x + 0.05 * ca.vertcat(ca.sin(x[1]) * p[0], ca.exp(-x[0] ** 2) * p[1],
                                                              ca.if_else(x[2] > 0, ca.sqrt(x[2] + 1), x[0] / 3))])
    roll = step.mapaccum("roll", 50)
    z0 = ca.MX.sym("z0", 3)
    q = ca.MX.sym("q", 2)
    return ca.Function(f"roll_{tag}", [z0, q], [roll(z0, ca.repmat(q, 1, 50))], ["z0", "q"], ["z"])


@pytest.fixture()
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path))
    monkeypatch.setenv(compiled.ENV_JIT, "1")
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setattr(compiled, "_WARNED", set())
    monkeypatch.setattr(compiled, "STATS", compiled.CompileStats())
    return tmp_path


@pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")
def test_compiled_equals_uncompiled(fresh_cache):
    f = _function("eq")
    g = compiled.compile(f)
    assert g.is_a("External") and compiled.STATS.compiles == 1
    rng = np.random.default_rng(0)
    for _ in range(5):
        z0, q = rng.normal(size=3), rng.normal(size=2)
        a, b = np.asarray(f(z0, q)), np.asarray(g(z0, q))
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(b, a, rtol=EQUAL_TOL, atol=EQUAL_TOL)


@pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")
def test_second_call_and_second_process_hit_the_cache(fresh_cache):
    compiled.compile(_function("cache"))
    assert compiled.STATS.compiles == 1
    compiled.compile(_function("cache"))                     # same source: in-memory hit
    assert compiled.STATS.compiles == 1 and compiled.STATS.memory_hits == 1
    compiled._LOADED.clear()
    compiled.compile(_function("cache"))                     # as a new process would: disk hit
    assert compiled.STATS.compiles == 1 and compiled.STATS.disk_hits == 1
    assert len(list(fresh_cache.glob("roll_cache_*.so"))) == 1
    # a real second process with the same cache directory does not compile
    code = textwrap.dedent("""
        import sys
        sys.path.insert(0, sys.argv[1])
        from tests.test_compiled import _function
        from bvtheory import compiled
        g = compiled.compile(_function("cache"))
        print(compiled.STATS.compiles, compiled.STATS.disk_hits, g.is_a("External"))
    """)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", code, root], capture_output=True, text=True, check=True,
                         env={**os.environ, compiled.ENV_CACHE: str(fresh_cache)})
    assert out.stdout.split() == ["0", "1", "True"]


@pytest.mark.skipif(compiled.find_compiler() is None, reason="no C compiler")
def test_concurrent_processes_compile_once(fresh_cache):
    """Two processes asking for the same new function at once: the lock lets one compile."""
    code = textwrap.dedent("""
        import sys
        sys.path.insert(0, sys.argv[1])
        from tests.test_compiled import _function
        from bvtheory import compiled
        compiled.compile(_function("race"))
        print(compiled.STATS.compiles)
    """)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, compiled.ENV_CACHE: str(fresh_cache)}
    procs = [subprocess.Popen([sys.executable, "-c", code, root], stdout=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    counts = [int(p.communicate()[0].strip()) for p in procs]
    assert sum(counts) == 1, counts
    assert len(list(fresh_cache.glob("roll_race_*.so"))) == 1
    assert not list(fresh_cache.glob("*.tmp.so"))


def test_jit_off_returns_the_function_itself(fresh_cache, monkeypatch):
    monkeypatch.setenv(compiled.ENV_JIT, "0")
    f = _function("off")
    assert compiled.compile(f) is f
    assert compiled.STATS.compiles == 0 and not list(fresh_cache.iterdir())


def test_no_compiler_falls_back_with_a_warning(fresh_cache, monkeypatch):
    monkeypatch.setattr(compiled, "find_compiler", lambda: None)
    f = _function("nocc")
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        assert compiled.compile(f) is f
    assert compiled.STATS.fallbacks == 1


def test_failing_compiler_falls_back_with_a_warning(fresh_cache, monkeypatch):
    monkeypatch.setattr(compiled, "find_compiler", lambda: "/bin/false")
    f = _function("fail")
    with pytest.warns(RuntimeWarning, match="failed"):
        assert compiled.compile(f) is f
    assert not list(fresh_cache.glob("*.so"))


def test_cache_dir_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(compiled.ENV_CACHE, str(tmp_path / "x"))
    assert compiled.cache_dir() == tmp_path / "x"
    monkeypatch.delenv(compiled.ENV_CACHE)
    assert compiled.cache_dir().parts[-2:] == (".cache", "bvtheory")


def test_key_depends_on_source_and_flags():
    a = compiled.source_key("int f;", "/usr/bin/gcc")
    assert a == compiled.source_key("int f;", "/usr/bin/gcc")
    assert a != compiled.source_key("int g;", "/usr/bin/gcc")
    assert a != compiled.source_key("int f;", "/usr/bin/clang")


def test_rejects_non_functions():
    with pytest.raises(TypeError, match="`f`"):
        compiled.compile(lambda x: x)


@pytest.mark.skipif(compiled.find_compiler() is None or not hasattr(os, "fork"), reason="needs a compiler and fork")
def test_batched_threads_work_after_fork(fresh_cache):
    """A forked child (multiprocessing's default on Linux) gets a fresh thread pool."""
    import multiprocessing as mp

    x, a = ca.SX.sym("x", 2), ca.SX.sym("a")
    g = compiled.compile_batched(ca.Function("fork_scale", [x, a], [a * ca.sin(x)]))
    want = g(8, np.arange(16.0), np.array([2.0]), shared=(False, True))[0]   # the parent's pool exists now
    ctx = mp.get_context("fork")
    queue = ctx.Queue()

    def child():
        queue.put(g(8, np.arange(16.0), np.array([2.0]), shared=(False, True))[0])

    proc = ctx.Process(target=child)
    proc.start()
    got = queue.get(timeout=60)
    proc.join(timeout=60)
    np.testing.assert_array_equal(got, want)
