"""README.md is a front page whose numbers are generated, and the docs' links and examples work.

* README.md has at most 200 lines; its measured block (and docs/performance.md's) is what
  ``python -m benchmarks.readme`` renders from ``benchmarks/*.json``, and its tables blocks are what ``bvlearn tables
  docs/results/paper-grid --write README.md`` renders from the committed summaries (skipped while
  README.md holds no tables marker);
* every relative link (and image) of README.md, benchmarks/README.md and docs/*.md points to a
  file that exists, and a link's ``#anchor`` to a heading of that file;
* every ``bvtheory`` and ``bvlearn`` subcommand is in README.md's table and in docs/cli.md;
* the Python examples of README.md, docs/check.md, docs/connections.md and docs/learning.md
  compile and name only public names of ``bvtheory`` that exist; the slow test runs each one in a
  fresh interpreter in an empty folder (an example importing a module that is not installed is
  skipped, naming it).
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = [README, ROOT / "benchmarks" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: Pages whose ```python blocks are examples a user copies: each must run as it stands.
EXAMPLE_PAGES = [README, *(ROOT / "docs" / name for name in ("check.md", "connections.md", "learning.md"))]
TABLES_DIR = "docs/results/paper-grid"

#: A Markdown link or image; a target with brackets or parentheses is mathematics ([a]([b] - c)).
_LINK = re.compile(r"!?\[[^\]]*\]\(([^()\[\]\s]+)(?:\s+\"[^\"]*\")?\)")
_FENCE = re.compile(r"^```[^\n]*\n.*?^```", re.S | re.M)
_CODE = re.compile(r"`[^`\n]*`")


def _python_blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), re.S | re.M)


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = _FENCE.sub("", page.read_text())
    return {_slug(m) for m in re.findall(r"^#{1,6}\s+(.*)$", text, re.M)}


def _links(page: Path) -> list[str]:
    text = _CODE.sub("", _FENCE.sub("", page.read_text()))   # code is not a link
    return _LINK.findall(text)


def test_readme_is_a_front_page():
    n = len(README.read_text().splitlines())
    assert n <= 200, f"README.md has {n} lines, at most 200: move detail to a page of docs/"


@pytest.mark.parametrize("page, renderer", [("README.md", "render"), ("docs/performance.md", "render_performance"),
                                            ("docs/controllers.md", "render_policy_cost"),
                                            ("docs/proofs.md", "render_proof_cost")])
def test_measured_block_is_generated(page, renderer):
    import benchmarks.readme as generated

    text = (ROOT / page).read_text()
    begin, end = generated.BEGIN, generated.END
    assert begin in text and end in text, f"{page} has no {begin} ... {end} block"
    block = text[text.index(begin):text.index(end) + len(end)]
    assert block == getattr(generated, renderer)(), f"{page}'s measured block is stale: run python -m benchmarks.readme"


def test_readme_tables_blocks_are_generated():
    text = README.read_text()
    if "<!-- tables:begin" not in text:
        pytest.skip("README.md holds no `<!-- tables:begin NAME -->` block")
    report = pytest.importorskip("learn.report")
    if not hasattr(report, "rewrite_blocks"):
        pytest.skip("learn.report renders no tables blocks")
    cwd = os.getcwd()
    os.chdir(ROOT)   # the blocks name the folder as the command line does: relative to the checkout
    try:
        rendered = report.rewrite_blocks(text, TABLES_DIR)
    finally:
        os.chdir(cwd)
    assert rendered == text, f"README.md's tables are stale: run bvlearn tables {TABLES_DIR} --write README.md"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    broken = []
    for target in _links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):   # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target} (no file {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest})")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target} (no heading #{anchor} in {dest.name})")
    assert not broken, f"{page.relative_to(ROOT)}: broken links: {broken}"


def test_link_checker_sees_a_broken_link(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# Title\n\nsee [x](missing.md) and [y](#title), `[not](a-link.md)`, [A]([f(c)] - c)\n")
    assert _links(page) == ["missing.md", "#title"]
    assert _anchors(page) == {"title"}
    assert _slug("The paper's experiment: judged `two` ways") == "the-papers-experiment-judged-two-ways"


def _subcommands(module: str) -> list[str]:
    mod = importlib.import_module(module)
    return sorted(mod.COMMANDS)


@pytest.mark.parametrize("prog, module", [("bvtheory", "bvtheory.cli"), ("bvlearn", "learn.cli")])
def test_every_command_is_documented(prog, module):
    readme, cli = README.read_text(), (ROOT / "docs" / "cli.md").read_text()
    for name in _subcommands(module):
        assert f"`{prog} {name}" in cli, f"docs/cli.md does not document `{prog} {name}`"
        assert f"{prog} {name}" in readme or f"`{name}`" in readme, f"README.md's table lacks `{prog} {name}`"


def _examples() -> list[tuple[str, str]]:
    return [(f"{page.relative_to(ROOT)}[{i}]", code) for page in EXAMPLE_PAGES
            for i, code in enumerate(_python_blocks(page))]


@pytest.mark.parametrize("name, code", _examples(), ids=[n for n, _ in _examples()])
def test_example_names_exist(name, code):
    """Each example compiles, and every ``bv.NAME`` it uses is a public name of bvtheory."""
    import bvtheory

    tree = ast.parse(code, filename=name)
    used = {node.attr for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "bv"}
    missing = sorted(n for n in used if not hasattr(bvtheory, n))
    assert not missing, f"{name} uses bv.{missing}, which bvtheory does not have"


def _missing_modules(code: str) -> list[str]:
    tree = ast.parse(code)
    names = [a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names]
    names += [node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module]
    return sorted({n for n in names if importlib.util.find_spec(n.split(".")[0]) is None})


@pytest.mark.slow
@pytest.mark.parametrize("name, code", _examples(), ids=[n for n, _ in _examples()])
def test_example_runs(name, code, tmp_path):
    """Each example runs as it stands, in a fresh interpreter, in an empty folder."""
    missing = _missing_modules(code)
    if missing:
        pytest.skip(f"{name} needs {missing} (an extra), not installed")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, f"{name} failed:\n{done.stderr[-2000:]}"
