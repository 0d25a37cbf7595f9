"""Test settings: a headless matplotlib, and the one switch of the slow tests.

``python -m pytest`` runs every test but those marked ``@pytest.mark.slow`` (each takes several
seconds or more and repeats what a fast test already covers, at a larger size or for longer);
``python -m pytest --run-slow`` runs those too, and ``python -m pytest --run-slow -m slow`` only
them. CI (``.ci/run``) runs both sets.
"""

import os
import sys
from pathlib import Path
from typing import Any

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parents[1]

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--run-slow", action="store_true", default=False,
                     help="also run the tests marked slow (long known-answer and soundness runs; CI runs them)")


#: How many slow tests this run left out (for the closing line).
SLOW_LEFT_OUT = pytest.StashKey[int]()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Without --run-slow the slow tests are deselected (counted in the summary, not listed)."""
    if config.getoption("--run-slow"):
        return
    slow = [item for item in items if "slow" in item.keywords]
    if slow:
        items[:] = [item for item in items if "slow" not in item.keywords]
        config.hook.pytest_deselected(items=slow)
    config.stash[SLOW_LEFT_OUT] = len(slow)
    if hasattr(config, "workeroutput"):   # a pytest-xdist worker: the count goes to the controller
        config.workeroutput["slow_left_out"] = len(slow)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: Any, error: Any) -> None:
    """pytest-xdist's controller collects nothing itself: it takes the count from its workers
    (each collects the whole session)."""
    n = getattr(node, "workeroutput", {}).get("slow_left_out", 0)
    config = node.config
    config.stash[SLOW_LEFT_OUT] = max(config.stash.get(SLOW_LEFT_OUT, 0), n)


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    n = config.stash.get(SLOW_LEFT_OUT, 0)
    if n:
        terminalreporter.write_line(f"{n} slow test(s) not run: `python -m pytest --run-slow` runs them too")


def pytest_collection_finish(session: pytest.Session) -> None:
    """Every bvtheory and learn module the tests imported is this tree's: an editable install of
    another checkout resolves a module missing here (a renamed one) from there, silently."""
    outside = sorted(name for name, mod in list(sys.modules.items())
                     if name.split(".")[0] in ("bvtheory", "learn") and getattr(mod, "__file__", None)
                     and not Path(mod.__file__).resolve().is_relative_to(ROOT))
    if outside:
        raise pytest.UsageError(f"modules imported from outside {ROOT}: {outside}; run with PYTHONPATH={ROOT} "
                                "and import them under their names in this tree")
