"""The product speaks of itself: no issue numbers, work sessions or commit hashes in its text.

README.md, docs/, bvtheory/, learn/, notebooks/ and benchmarks/ (every text file, result files
included) describe what the software does and measured, not the history of its making. This is
the search

    grep -rEin 'issue ?#?[0-9]+|(this|previous|last) session|commit [0-9a-f]{7}' \\
        README.md docs bvtheory learn notebooks benchmarks

run in Python, with one exception: a result file (a command's JSON, docs/results/) or a block
generated between ``<!-- measured:begin -->`` / ``<!-- tables:begin NAME -->`` markers may name
the commit that produced its numbers, since that is what it records.
No file or folder of the repository is named after an issue either.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SEARCHED = ["README.md", "docs", "bvtheory", "learn", "notebooks", "benchmarks"]
HISTORY = re.compile(r"issue ?#?[0-9]+|(this|previous|last) session|commit [0-9a-f]{7}", re.I)
#: Generated blocks (``python -m benchmarks.readme``, ``bvlearn tables --write``): they may name
#: the commit that produced their numbers.
GENERATED = re.compile(r"<!-- (measured|tables):begin[^>]*-->.*?<!-- \1:end[^>]*-->", re.S)
ISSUE_PATH = re.compile(r"issue[-_ ]?#?[0-9]", re.I)


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the repository's files cannot be listed")
    paths = [ROOT / p for p in out.decode().split("\0") if p]
    # a virtual environment made inside the checkout (CI: `python -m venv v`) is not the project's
    venvs = {p.parent for p in paths if p.name == "pyvenv.cfg"}
    return [p for p in paths if not any(v in p.parents for v in venvs)]


def _searched_files() -> list[Path]:
    files = []
    for path in _tracked():
        rel = path.relative_to(ROOT)
        if rel.parts and rel.parts[0] in SEARCHED and path.is_file():
            files.append(path)
    return files


def _is_result_file(rel: Path) -> bool:
    """A file a command wrote (a benchmark's or the grid's JSON, a rendered table of results)."""
    return rel.suffix == ".json" and rel.parts[0] in ("benchmarks", "docs") or rel.parts[:2] == ("docs", "results")


def _hits(text: str, result_file: bool = False) -> list[str]:
    """The lines of ``text`` that name an issue, a session or a commit (a commit allowed in a
    result file and in a generated block, where it says what produced the numbers)."""
    text = GENERATED.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    hits = []
    for number, line in enumerate(text.splitlines(), 1):
        for m in HISTORY.finditer(line):
            if result_file and m.group(0).lower().startswith("commit"):
                continue
            hits.append(f"{number}: {line.strip()[:160]}")
    return hits


def test_no_history_in_the_product():
    found = []
    for path in _searched_files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):   # figures, compiled objects: no text
            continue
        rel = path.relative_to(ROOT)
        found += [f"{rel}:{hit}" for hit in _hits(text, _is_result_file(rel))]
    assert not found, ("the product names issues, sessions or commits (say what the software does or "
                       "measured instead):\n" + "\n".join(found[:40]) + (f"\n... {len(found)} in all" if len(found) > 40
                                                                         else ""))


def test_no_path_is_named_after_an_issue():
    named = sorted({str(p.relative_to(ROOT)) for p in _tracked() if ISSUE_PATH.search(str(p.relative_to(ROOT)))})
    assert not named, f"files named after an issue (rename them for what they hold): {named}"


@pytest.mark.parametrize("text, result_file, hit", [
    ("the reimplementation of issue 15", False, True),
    ("see Issue #5", True, True),
    ("measured in the previous session", False, True),
    ("at commit 0a0c2d2 the grid", False, True),
    ("trials run on commit 0a0c2d2", True, False),
    ("<!-- tables:begin x -->\ntrials run on commit 0a0c2d2\n<!-- tables:end x -->\nafter", False, False),
    ("<!-- tables:begin x -->\nissue 15\n<!-- tables:end x -->", False, False),
    ("the sessions of the prover", False, False),
    ("an issue with the tables", False, False),
])
def test_the_search_finds_what_it_should(text, result_file, hit):
    assert bool(_hits(text, result_file)) is hit
