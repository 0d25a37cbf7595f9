"""Package layout (issue 13): every module of ``bvtheory`` is reached under its own name, and no
public function shadows a module (the implementation modules of attractor, equilibria and basins
are private; there is no module-class hook)."""

import importlib
import pkgutil
import types

import bvtheory as bv

FUNCTIONS = ("attractor", "basins", "equilibria")


def _submodules() -> list[str]:
    return sorted(info.name for info in pkgutil.iter_modules(bv.__path__, bv.__name__ + "."))


def test_every_submodule_imports_under_its_own_name():
    names = _submodules()
    assert "bvtheory._basins" in names and "bvtheory.basins" not in names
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
