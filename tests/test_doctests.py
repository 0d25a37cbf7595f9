"""Every example in the docstrings of bvtheory and learn runs and prints what it says."""

import doctest
import importlib
import pkgutil

import pytest

import bvtheory
import learn


def _modules():
    """Every module of both packages, the subpackages' (bvtheory.proofs, bvtheory.certificates) too."""
    for pkg in (bvtheory, learn):
        yield pkg.__name__
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            yield info.name


def test_the_walk_reaches_the_subpackages():
    names = set(_modules())
    assert {"bvtheory.proofs", "bvtheory.proofs._radial", "bvtheory.certificates._arb"} <= names


#: Modules whose examples take more than about ten seconds (run with --run-slow).
SLOW = {"bvtheory.proofs._pose_target", "bvtheory.proofs._radial"}  # _radial: the same proof as _prove_basin's


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
                                  for n in sorted(_modules())])
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
