"""The package's import structure: no module imports another in a circle, ``learn/`` uses only
public names of ``bvtheory``, and the certificate checker imports nothing of the prover.

Every module of ``bvtheory/`` and ``learn/`` is parsed with :mod:`ast`; every import counts,
at module level and inside functions (a function-level import only hides a circle until the
function runs). ``from pkg import name`` is an edge to the submodule ``pkg.name`` when there is
one, else to ``pkg`` itself. The test fails on any circle and on any private cross-package import
not in :data:`KNOWN_PRIVATE` (a list that only shrinks; empty now).
"""

from __future__ import annotations

import ast
import functools
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bvtheory", "learn")

#: Private names of bvtheory that learn/ still imports, (learn module, imported name); none left
#: (the atomic writers are public in bvtheory.files).
KNOWN_PRIVATE: set[tuple[str, str]] = set()


@functools.cache
def modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the packages."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    """The absolute name of a (possibly relative) import in ``module``."""
    if level == 0:
        return target or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join([*base, target] if target else base)


def imports(name: str, path: Path, known: dict[str, Path]) -> list[tuple[str, str]]:
    """(imported module, imported dotted name) for every import statement of the module."""
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append((alias.name, alias.name))
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(name, is_package, node.level, node.module)
            for alias in node.names:
                sub = f"{mod}.{alias.name}"
                found.append((sub if sub in known else mod, sub))
    return found


@functools.cache
def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: {m for m, _ in imports(name, path, known) if m in known and m != name}
            for name, path in known.items()}


def cycles(g: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components with more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(frozenset(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def private_imports() -> set[tuple[str, str]]:
    """(learn module, dotted name) for every import by learn/ of a private bvtheory module or name."""
    known = modules()
    bad = set()
    for name, path in known.items():
        if not name.startswith("learn"):
            continue
        for _, dotted in imports(name, path, known):
            parts = dotted.split(".")
            if parts[0] == "bvtheory" and any(p.startswith("_") for p in parts[1:]):
                private = parts[:next(i for i, p in enumerate(parts) if i and p.startswith("_")) + 1]
                bad.add((name, ".".join(private)))
    return bad


def test_the_parser_sees_function_level_imports_and_relative_ones():
    """Known answers from this repository: learn.trial imports bvtheory.checks inside a function,
    bvtheory.integrate imports .rollout relatively."""
    g = graph()
    assert "bvtheory.checks" in g["learn.trial"]
    assert "bvtheory.rollout" in g["bvtheory.integrate"]
    assert {"bvtheory.compiled", "bvtheory.simd", "bvtheory.steps"} <= g["bvtheory.rollout"]


def test_cycle_finder_finds_a_cycle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(g) == [frozenset({"a", "b", "c"})]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    found = [sorted(c) for c in cycles(graph())]
    assert not found, f"import cycles: {found}"


@pytest.mark.parametrize("layer", ["bvtheory.steps", "bvtheory.rollout", "bvtheory.simd", "bvtheory.compiled",
                                   "bvtheory.integrate", "bvtheory.noise", "learn.hill_climb", "learn.learners",
                                   "learn.search", "learn.noisy", "learn.returns", "learn.problem"])
def test_roll_out_layer_and_learners_are_in_no_cycle(layer):
    assert not any(layer in c for c in cycles(graph()))


def test_layers_import_downwards():
    """Nothing below the roll-out layer imports it or anything above it; the backends know no
    steps, no vehicles and no policy."""
    g = graph()
    for low in ("bvtheory.steps", "bvtheory.fast", "bvtheory.model", "bvtheory.vehicle", "bvtheory._validate",
                "bvtheory._cache"):
        assert not g[low] & {"bvtheory.rollout", "bvtheory.integrate", "bvtheory.noise"}, low
    for backend in ("bvtheory.simd", "bvtheory.compiled"):
        assert not g[backend] & {"bvtheory.steps", "bvtheory.rollout", "bvtheory.vehicle", "bvtheory.model"}, backend
    assert not any(m.startswith("learn") for deps in (g[k] for k in g if k.startswith("bvtheory")) for m in deps)


#: What the certificate checker (bvtheory/certificates/) may import of the rest of bvtheory, directly
#: or through another module: the vehicle and the symbolic model it composes its own maps from, and
#: what those import (expressions, stimulus, connection, policy, vehicle, model; _validate, files, _repr
#: for numbers, JSON and repr); the project's compile-and-cache machinery for its C programs
#: (compiled, and the thread count it reads), and the resource limits (the kernel limit a
#: certificate's vehicle must respect). Never the prover (bvtheory/proofs/: its interval engines,
#: its maps, its targets), never the analysis, roll-out or integration layers.
CHECKER_MAY_IMPORT = {"bvtheory.expressions", "bvtheory.stimulus", "bvtheory.connection", "bvtheory.policy",
                      "bvtheory.vehicle",
                      "bvtheory.model", "bvtheory._validate", "bvtheory.files", "bvtheory._repr",
                      "bvtheory.compiled", "bvtheory.threads", "bvtheory._resources"}


def reachable(g: dict[str, set[str]], start: set[str]) -> set[str]:
    """Every module imported by ``start``, directly or through other modules."""
    seen: set[str] = set()
    todo = list(start)
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(g[m])
    return seen


def test_reachable_follows_imports_through_modules():
    g = {"a": {"b"}, "b": {"c"}, "c": set(), "d": {"a"}}
    assert reachable(g, {"a"}) == {"a", "b", "c"}


def test_the_checker_imports_nothing_of_the_prover():
    """No module of bvtheory/certificates/ imports bvtheory/proofs/ (or anything outside the
    model, vehicle, stimulus and connection layers), directly or transitively."""
    g = graph()
    checker = {m for m in g if m.startswith("bvtheory.certificates")}
    assert {"bvtheory.certificates._checker_v2", "bvtheory.certificates._checker_v1",
            "bvtheory.certificates._compiled"} <= checker
    outside = reachable(g, checker) - checker
    assert not {m for m in outside if m.startswith("bvtheory.proofs")}, sorted(outside)
    assert outside <= CHECKER_MAY_IMPORT, f"the checker reaches {sorted(outside - CHECKER_MAY_IMPORT)}"
    assert "bvtheory.proofs._numpy_intervals" in reachable(g, {"bvtheory.proofs"})  # the test sees the prover


@pytest.mark.slow
def test_verifying_a_certificate_loads_no_prover_module():
    """At run time too: a fresh process that verifies the saved certificates of tests/data has not
    imported bvtheory.proofs (bvtheory's public names are loaded lazily)."""
    data = ROOT / "tests" / "data" / "certificates"
    code = ("import sys, bvtheory as bv\n"
            f"for name in ('radial.json', 'pose.json'):\n"
            f"    assert bv.verify_certificate({str(data)!r} + '/' + name).passed\n"
            "print(sorted(m for m in sys.modules if m.startswith('bvtheory.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout
    loaded = ast.literal_eval(out.strip().splitlines()[-1])
    assert "bvtheory.certificates._checker_v1" in loaded
    assert not [m for m in loaded if m.startswith("bvtheory.proofs")], loaded


def test_learn_uses_only_public_names_of_bvtheory():
    new = sorted(private_imports() - KNOWN_PRIVATE)
    assert not new, f"learn/ imports private names of bvtheory: {new}"
