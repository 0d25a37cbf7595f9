"""Every example in the docstrings of bvtheory and learn runs and prints what it says."""

import doctest
import importlib
import pkgutil

import pytest

import bvtheory
import learn


def _modules():
    for pkg in (bvtheory, learn):
        yield pkg.__name__
        for info in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + "."):
            yield info.name


@pytest.mark.parametrize("name", sorted(_modules()))
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
