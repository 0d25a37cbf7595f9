"""Package layout: every module of ``bvtheory`` is reached under its own name, no public function
shadows a module (the implementation modules of attractor, equilibria and basins are private;
there is no module-class hook), every public name is listed by ``dir`` and typed for mypy, and the
version is the installed one."""

import ast
import importlib
import importlib.metadata
import pkgutil
import subprocess
import sys
import types
from pathlib import Path

import pytest

import bvtheory as bv

ROOT = Path(__file__).resolve().parents[1]

FUNCTIONS = ("attractor", "basins", "equilibria")


def _submodules() -> list[str]:
    return sorted(info.name for info in pkgutil.walk_packages(bv.__path__, bv.__name__ + "."))


def test_every_submodule_imports_under_its_own_name():
    names = _submodules()
    assert "bvtheory._basins" in names and "bvtheory.basins" not in names
    assert {"bvtheory.proofs", "bvtheory.proofs._radial", "bvtheory.certificates._verify"} <= set(names)
    for name in names:
        module = importlib.import_module(name)
        assert isinstance(module, types.ModuleType) and module.__name__ == name


def test_public_functions_stay_functions_after_every_import():
    for name in _submodules():
        importlib.import_module(name)
    for name in FUNCTIONS:
        assert isinstance(getattr(bv, name), types.FunctionType), name
    assert type(bv) is types.ModuleType  # no module-class hook


def test_no_submodule_is_named_like_a_public_name():
    short = {name.rsplit(".", 1)[1] for name in _submodules()}
    assert not short & set(bv.__all__), short & set(bv.__all__)


def test_documented_basin_constants_are_reachable():
    basins_module = importlib.import_module("bvtheory._basins")
    assert basins_module.DEFAULT_T_FINAL == 30.0 and basins_module.MAX_T_FINAL == 300.0
    assert basins_module.LEFT_FACTOR == 2.0


def test_every_public_name_is_listed_by_dir_and_resolves():
    listed = dir(bv)
    assert listed == sorted(listed)
    for name in bv.__all__:
        assert name in listed, name
        assert getattr(bv, name) is not None, name
    assert len(set(bv.__all__)) == len(bv.__all__)
    assert {"check", "prove_basin", "basins", "attractor", "verify_certificate"} <= set(listed)


def test_dir_lists_the_lazy_names_before_they_are_loaded():
    code = ("import bvtheory, sys; names = dir(bvtheory); "
            "print('check' in names, 'prove_basin' in names, 'bvtheory.checks' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["True", "True", "False"]


def _type_checking_imports() -> set[str]:
    tree = ast.parse((ROOT / "bvtheory" / "__init__.py").read_text())
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for imp in node.body:
                if isinstance(imp, ast.ImportFrom):
                    names |= {a.asname or a.name for a in imp.names if a.asname == a.name}
    return names


def test_every_lazy_name_is_imported_for_the_type_checker():
    """Each lazy name has ``from .module import name as name`` under TYPE_CHECKING, so mypy and
    IDEs see its real type (``bv.check`` a function of a Vehicle, not Any)."""
    assert _type_checking_imports() == set(bv._LAZY)


@pytest.mark.slow
def test_mypy_types_the_lazy_names(tmp_path):
    """mypy resolves the lazy names to their definitions (reveal_type), not to Any."""
    src = tmp_path / "use.py"
    src.write_text("import bvtheory as bv\n"
                   "reveal_type(bv.check)\nreveal_type(bv.prove_basin)\nreveal_type(bv.basins)\n"
                   "reveal_type(bv.attractor)\n")
    out = subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary", "--follow-imports=silent",
                          "--cache-dir", str(tmp_path / "cache"), str(src)], capture_output=True, text=True, cwd=ROOT)
    revealed = [line for line in out.stdout.splitlines() if "Revealed type" in line]
    assert len(revealed) == 4, out.stdout + out.stderr
    for line, result in zip(revealed, ("bvtheory.checks.CheckReport", "bvtheory.proofs._result.BasinProof",
                                       "bvtheory._basins.Basins", "bvtheory._attractor.Attractor")):
        assert '"def (vehicle: bvtheory.vehicle.Vehicle' in line and line.endswith(f'-> {result}"'), line


def test_version_is_the_installed_metadata():
    assert bv.__version__ == importlib.metadata.version("bvtheory")


def test_version_from_a_source_tree_reads_pyproject(monkeypatch):
    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", missing)
    toml = (ROOT / "pyproject.toml").read_text()
    want = next(line.split('"')[1] for line in toml.splitlines() if line.startswith("version"))
    assert bv._version() == want
