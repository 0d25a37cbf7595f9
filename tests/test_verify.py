"""Committed digests: ``bvlearn reproduce --verify DIR`` and ``bvlearn tables DIR``.

Known answers first: a grid compared with its own summary agrees trial for trial (exit 0); a
summary with one weight, one return and one verdict changed is reported trial by trial with the
sizes of the differences (exit 1); the tables are rendered from the summaries, not typed. Then,
slow: two trials of the committed default grid re-run in full (learning, bv.check, the paper's
criterion, the repair) give the committed digests.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from learn.config import LearnConfig
from learn.digests import compare, trial_digest
from learn.grid import reproduce
from learn.report import block_names, render, rewrite_blocks
from learn.verify import verify

ROOT = Path(__file__).resolve().parents[1]
TINY = LearnConfig(t_final=1.0, n_rollouts=2, iterations=3, basin_samples=0)


def bvlearn(*args, timeout=900):
    return subprocess.run([sys.executable, "-c", "import sys; from learn.cli import main; sys.exit(main())", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=timeout)


@pytest.fixture(scope="module")
def committed(tmp_path_factory):
    """A tiny grid (inverse-square, rewards 1 and 3, 2 trials) and its summary as a committed one;
    its trial files stay in ``<docs>/../run``, so a verification with ``--out`` there resumes them
    instead of learning again (what a re-run learns is pinned by tests/test_determinism.py and
    tests/test_portable.py; here the comparison is tested)."""
    tmp = tmp_path_factory.mktemp("grid")
    res = reproduce(tmp / "run", TINY, ["inverse-square"], [1, 3], 2, n_jobs=1, progress=False, figures=False,
                    command="bvlearn reproduce --out run")
    docs = tmp / "docs"
    docs.mkdir()
    (docs / "default-summary.json").write_text(json.dumps(res.summary))
    return docs


def _run_dir(committed):
    return committed.parent / "run"


def test_digests_hold_the_learned_weights_and_verdicts(committed):
    s = json.loads((committed / "default-summary.json").read_text())
    d = s["cells"][0]["digests"][0]
    assert len(d["weights"]) == TINY.n_kernels and len(d["weights_sha256"]) == 64
    assert set(d["verdicts"]) == {"check", "paper_criterion", "repaired", "check_failed", "paper_failed",
                                  "basin_decided_by"}
    assert d["final_return"] == s["cells"][0]["final_return"][0]
    assert compare(d, d) is None
    assert s["provenance"]["command"] == "bvlearn reproduce --out run" and s["provenance"]["trials_code"]


def test_a_grid_verifies_against_its_own_summary(committed):
    res = verify(committed, n_jobs=1, progress=False, out_dir=_run_dir(committed))
    assert res.ok and len(res.checks) == 4 and res.run["trials_run"] == 0
    assert "4 of 4 trials equal the committed digests" in res.report()


def test_differences_are_reported_with_their_size(committed, tmp_path):
    s = json.loads((committed / "default-summary.json").read_text())
    d = s["cells"][0]["digests"][1]                                  # reward 1 trial 1: one weight
    d["weights"][2] += 0.25
    d["weights_sha256"] = "0" * 64
    d = s["cells"][1]["digests"][0]                                  # reward 3 trial 0: return and verdict
    d["final_return"] += 1.5
    d["returns_sha256"] = "1" * 64
    d["verdicts"]["repaired"] = not d["verdicts"]["repaired"]
    (tmp_path / "default-summary.json").write_text(json.dumps(s))
    r = bvlearn("reproduce", "--verify", str(tmp_path), "--jobs", "1", "--out", str(_run_dir(committed)))
    assert r.returncode == 1, r.stderr
    lines = r.stdout.splitlines()
    assert any(ln.startswith("inverse-square reward 1 trial 1: DIFFERS") and "weights max |difference| 0.25" in ln
               for ln in lines), r.stdout
    assert any(ln.startswith("inverse-square reward 3 trial 0: DIFFERS") and "(difference -1.5)" in ln
               and "repaired" in ln for ln in lines), r.stdout
    assert "2 of 4 trials equal the committed digests" in r.stdout
    # a subset: only the unchanged trial 0 of reward 1
    r = bvlearn("reproduce", "--verify", str(tmp_path), "--jobs", "1", "--reward", "1", "--trials", "1",
                "--out", str(_run_dir(committed)))
    assert r.returncode == 0 and "1 of 1 trials equal" in r.stdout, r.stdout + r.stderr


def test_verify_refuses_what_it_cannot_do(committed, tmp_path):
    r = bvlearn("reproduce", "--verify", str(tmp_path))
    assert r.returncode == 2 and "no committed summary" in r.stderr and "Traceback" not in r.stderr
    r = bvlearn("reproduce", "--verify", str(committed), "--iterations", "5")
    assert r.returncode == 2 and "committed summary's own settings" in r.stderr
    r = bvlearn("reproduce")
    assert r.returncode == 2 and "`--out` is required" in r.stderr
    (tmp_path / "default-summary.json").write_text(json.dumps({"cells": [{"stimulus": "inverse-square"}]}))
    r = bvlearn("reproduce", "--verify", str(tmp_path))
    assert r.returncode == 2 and "with trial digests" in r.stderr


def test_tables_are_rendered_from_the_summaries(committed):
    text = render(committed)
    assert "| inverse-square (this project) |" in text and "| default | inverse-square | 3 |" in text
    assert "summary written by `bvlearn reproduce --out run`" in text
    r = bvlearn("tables", str(committed))
    assert r.returncode == 0 and r.stdout == text
    r = bvlearn("tables", str(committed.parent / "nowhere"))
    assert r.returncode == 2 and "holds no <preset>-summary.json" in r.stderr


def test_tables_blocks_of_a_file_are_rewritten_from_the_summaries(committed, tmp_path):
    """`bvlearn tables DIR --write FILE` replaces what lies between each pair of markers by the
    rendered block, leaves the rest of FILE alone, and `--check FILE` tells a stale block."""
    doc = tmp_path / "doc.md"
    doc.write_text("# Title\n\n<!-- tables:begin successes -->\n| typed | 1/10 |\n<!-- tables:end successes -->\n"
                   "\nprose\n<!-- tables:begin verdicts -->\n<!-- tables:end verdicts -->\ntail\n")
    r = bvlearn("tables", str(committed), "--check", str(doc))
    assert r.returncode == 1 and "NOT" in r.stdout, r.stdout + r.stderr
    r = bvlearn("tables", str(committed), "--write", str(doc))
    assert r.returncode == 0, r.stderr
    text = doc.read_text()
    assert text.startswith("# Title\n\n<!-- tables:begin successes -->\n| stimulus |") and "| typed |" not in text
    assert "\nprose\n" in text and text.endswith("<!-- tables:end verdicts -->\ntail\n")
    assert "| default | inverse-square | 3 |" in text and "summary written by `bvlearn reproduce --out run`" in text
    assert block_names(text) == ["successes", "verdicts"] and rewrite_blocks(text, committed) == text
    assert bvlearn("tables", str(committed), "--check", str(doc)).returncode == 0
    (tmp_path / "plain.md").write_text("no blocks\n")
    r = bvlearn("tables", str(committed), "--check", str(tmp_path / "plain.md"))
    assert r.returncode == 2 and "holds no `<!-- tables:begin NAME -->`" in r.stderr
    (tmp_path / "bad.md").write_text("<!-- tables:begin nothing -->\n<!-- tables:end nothing -->\n")
    r = bvlearn("tables", str(committed), "--write", str(tmp_path / "bad.md"))
    assert r.returncode == 2 and "named one of" in r.stderr


@pytest.mark.parametrize("doc", ["README.md", "docs/learning.md"])
def test_tables_blocks_of_the_docs_are_current(doc, monkeypatch):
    """README's and docs/learning.md's reproduction tables are what `bvlearn tables
    docs/results/paper-grid --write FILE` renders from the committed summaries (skipped where a
    file holds no marker block); after regenerating the summaries, that command updates them."""
    text = (ROOT / doc).read_text()
    if not block_names(text):
        pytest.skip(f"{doc} holds no tables block")
    monkeypatch.chdir(ROOT)                                    # the block names the folder as given
    assert rewrite_blocks(text, "docs/results/paper-grid") == text, (
        f"{doc}'s tables are stale: run `bvlearn tables docs/results/paper-grid --write {doc}`")


def test_committed_tables_are_what_the_command_prints(monkeypatch):
    """docs/results/paper-grid/verdicts.md holds `bvlearn tables docs/results/paper-grid`'s output."""
    monkeypatch.chdir(ROOT)                                    # the output names the folder as given
    assert render("docs/results/paper-grid") in (ROOT / "docs" / "results" / "paper-grid" / "verdicts.md").read_text()


@pytest.mark.slow
def test_committed_grid_verifies_on_a_few_trials():
    """CI: two trials of the committed default grid in full, against their digests."""
    r = bvlearn("reproduce", "--verify", str(ROOT / "docs" / "results" / "paper-grid"), "--trials", "1",
                "--stimulus", "inverse-square", "--reward", "2", "--reward", "3", timeout=1800)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 of 2 trials equal the committed digests" in r.stdout


def test_trial_digest_of_other_families():
    mono = {"connection": {"type": "monotone", "u": [0.1, 0.2], "v": 0.5, "s_star_range": [3.0, 4.0]},
            "returns": [], "verdicts": {}}
    assert trial_digest(mono)["weights"] == [0.1, 0.2, 0.5] and trial_digest(mono)["final_return"] is None
    mlp = {"connection": {"type": "mlp", "layers": [{"weights": [[1.0], [2.0]], "bias": [0.5, 0.0]}]}, "returns": [1.0]}
    assert trial_digest(mlp)["weights"] == [1.0, 2.0, 0.5, 0.0]


def test_learning_only_compares_weights_and_returns(committed, tmp_path):
    s = json.loads((committed / "default-summary.json").read_text())
    s["cells"][1]["digests"][1]["verdicts"]["check"] = "changed"       # not compared
    (tmp_path / "default-summary.json").write_text(json.dumps(s))
    res = verify(tmp_path, n_jobs=1, progress=False, learning_only=True)
    assert res.ok and "4 of 4 trials equal" in res.report() and "verdicts not compared" in res.report()
    s["cells"][0]["digests"][0]["weights_sha256"] = "2" * 64
    s["cells"][0]["digests"][0]["weights"][0] += 1e-9
    (tmp_path / "default-summary.json").write_text(json.dumps(s))
    r = bvlearn("reproduce", "--verify", str(tmp_path), "--learning-only", "--jobs", "1", "--reward", "1",
                "--trials", "1")
    assert r.returncode == 1 and "inverse-square reward 1 trial 0: DIFFERS" in r.stdout, r.stdout + r.stderr
    assert "weights max |difference| 1e-09" in r.stdout and "0 of 1 trials equal" in r.stdout


def _tables(text: str) -> list[str]:
    blocks, cur = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cur.append(line)
        elif cur:
            blocks.append("\n".join(cur))
            cur = []
    return blocks


@pytest.mark.parametrize("doc", ["docs/learning.md", "README.md"])
def test_documented_reproduction_tables_are_rendered_not_typed(doc):
    """Every table of the paper's experiment in the docs (the successes per cell, both verdicts,
    the failure counts) is, verbatim, part of `bvlearn tables docs/results/paper-grid`."""
    rendered = render(ROOT / "docs" / "results" / "paper-grid")
    heads = {b.splitlines()[0] for b in _tables(rendered)}
    documented = [b for b in _tables((ROOT / doc).read_text()) if b.splitlines()[0] in heads]
    assert documented, f"{doc} shows none of the rendered tables"
    for block in documented:
        assert block in rendered, f"{doc}: a table differs from `bvlearn tables`:\n{block[:300]}"


def test_verdicts_command_checks_its_outputs_before_any_trial(tmp_path):
    """`python -m learn.verdicts`: its folders are checked like every output option
    (cli_common.add_output) and a --write file must hold a tables block, before a trial runs."""
    def verdicts(*args):
        return subprocess.run([sys.executable, "-m", "learn.verdicts", *args], capture_output=True, text=True,
                              cwd=ROOT, timeout=300)

    (tmp_path / "file").write_text("")
    r = verdicts("--results", str(tmp_path / "file"), "--docs", str(tmp_path / "docs"))
    assert r.returncode == 2 and "`results`" in r.stderr and "not a folder" in r.stderr, r.stderr
    r = verdicts("--results", str(tmp_path / "runs"), "--docs", str(tmp_path / "docs"), "--write",
                 str(tmp_path / "file"))
    assert r.returncode == 2 and "holds no `<!-- tables:begin NAME -->` block" in r.stderr, r.stderr
    r = verdicts("--results", str(tmp_path / "runs"), "--docs", str(tmp_path / "docs"), "--write",
                 str(tmp_path / "missing.md"))
    assert r.returncode == 2 and "no file" in r.stderr, r.stderr
    assert not (tmp_path / "runs").exists() and not (tmp_path / "docs").exists()
