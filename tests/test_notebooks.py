"""The notebooks: their builder (percent-format source -> .ipynb) and their execution.

Every notebook source in ``notebooks/src`` is executed from a clean kernel (slow: the three take
one to two minutes together on 2 cores), and a fast test checks that the committed notebooks are
up to date with their sources (``python -m notebooks.build --check``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # `pytest` run without `python -m` does not put the root on the path
    sys.path.insert(0, str(ROOT))

from notebooks import build  # noqa: E402

SOURCES = build.sources()


# ------------------------------------------------------------------------ the percent format


def test_builder_docstring_examples():
    import doctest

    result = doctest.testmod(build)
    assert result.attempted > 0 and result.failed == 0


def test_parse_percent_known_cells():
    text = ("# header comment, dropped\n\n# %% [markdown]\n# # Title\n#\n# text $x$\n\n"
            "# %%\nimport math\n\n\nx = math.pi  # a comment stays\n\n# %% titled code cell\ny = 2\n# %%\n\n")
    cells = build.parse_percent(text)
    assert [c.kind for c in cells] == ["markdown", "code", "code"]
    assert cells[0].source == "# Title\n\ntext $x$"
    assert cells[1].source == "import math\n\n\nx = math.pi  # a comment stays"
    assert cells[2].source == "y = 2"


@pytest.mark.parametrize("text, match", [
    ("x = 1\n# %%\ny = 2\n", "before the first"),
    ("# %% [markdown]\nnot a comment\n", "only comment lines"),
    ("# just a comment\n", "no cells"),
])
def test_parse_percent_rejects(text, match):
    with pytest.raises(ValueError, match=match):
        build.parse_percent(text)


def test_notebook_carries_source_hash_and_stable_ids():
    text = "# %%\nx = 1\n"
    nb = build.to_notebook(text, "99-x.py")
    meta = nb.metadata[build.META_KEY]
    assert meta["source_sha256"] == build.source_hash(text) != build.source_hash(text + "y = 2\n")
    assert meta["source"] == "src/99-x.py"
    assert [c["id"] for c in nb.cells] == ["cell-000"]
    assert nb.cells[0].source == "x = 1"


def test_sources_exist_and_every_source_has_a_notebook_name():
    names = [p.stem for p in SOURCES]
    assert names[:1] == ["01-model"], names
    assert all(build.notebook_path(p).parent == build.NB_DIR for p in SOURCES)
    with pytest.raises(ValueError, match="no notebook source"):
        build.sources(["no-such-notebook"])


# ------------------------------------------------------------------------ committed outputs


def test_committed_notebooks_are_up_to_date():
    """The one documented command, in check mode: fails when a source changed after its build."""
    res = subprocess.run([sys.executable, "-m", "notebooks.build", "--check"], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_check_detects_a_stale_notebook(tmp_path, monkeypatch):
    src = tmp_path / "src" / "01-x.py"
    src.parent.mkdir()
    src.write_text("# %%\nx = 1\n")
    monkeypatch.setattr(build, "NB_DIR", tmp_path)
    monkeypatch.setattr(build, "SRC_DIR", src.parent)
    assert [p.endswith("01-x.ipynb is missing") for p in build.problems(src)] == [True]
    import nbformat

    nb = build.to_notebook(src.read_text(), src.name)
    nb.cells[0]["execution_count"] = 1
    nbformat.write(nb, str(tmp_path / "01-x.ipynb"))
    assert build.problems(src) == []
    src.write_text("# %%\nx = 2\n")
    assert any("stale" in p for p in build.problems(src))


# ------------------------------------------------------------------------ execution


#: Notebook 02 keeps every k-th point of its stability map per axis (the map itself is tested in
#: tests/test_stability_map.py; here the notebook only has to run).
MAP_STRIDE = "BVTHEORY_MAP_STRIDE"


@pytest.mark.slow
@pytest.mark.parametrize("src", SOURCES, ids=[p.stem for p in SOURCES])
def test_notebook_executes_from_a_clean_kernel(src):
    """Convert the source and execute every cell in a fresh kernel; any error fails the test."""
    nb = build.to_notebook(src.read_text(encoding="utf-8"), src.name)
    env = build.kernel_env()
    for name in build.INPUT_ENV:  # the fast path: 03 runs its own tiny grid
        env.pop(name, None)
    env[MAP_STRIDE] = "5"  # 02's proved stability map on 3 x 3 of its 11 x 11 points
    build.execute(nb, env=env)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.execution_count is not None for c in code)
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]
    images = [o for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert images, "a notebook without a single figure"


def test_shrink_images_keeps_the_picture_and_never_grows():
    import base64
    import io

    import matplotlib.pyplot as plt
    import nbformat
    from PIL import Image

    fig, ax = plt.subplots(figsize=(3, 2), dpi=80)
    ax.plot([0, 1, 2], [0, 1, 0], label="line")
    ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    raw = buf.getvalue()
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("x")
    cell.outputs = [nbformat.v4.new_output("display_data", data={"image/png": base64.b64encode(raw).decode()})]
    nb.cells.append(cell)
    saved = build.shrink_images(nb)
    new = base64.b64decode(nb.cells[0].outputs[0]["data"]["image/png"])
    assert saved == len(raw) - len(new) >= 0
    assert Image.open(io.BytesIO(new)).size == Image.open(io.BytesIO(raw)).size


@pytest.mark.slow
def test_stability_notebook_shows_sliders_with_a_widget_front_end(tmp_path):
    """The other branch of the explorer cell: with BVTHEORY_WIDGETS=1 (and BVTHEORY_STATIC unset)
    it builds ipywidgets sliders (interact) instead of the static figures. Run as a plain Python
    script: through nbclient this branch hung once in a while (an interact Output widget whose
    last message never came), which would block CI; the widgets are the same."""
    import subprocess
    import sys

    env = build.kernel_env()
    env.pop(build.STATIC_ENV, None)
    env.update({"BVTHEORY_WIDGETS": "1", "MPLBACKEND": "Agg", MAP_STRIDE: "5"})
    script = build.SRC_DIR / "02-stability.py"
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env,
                       cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "FloatSlider" in r.stdout and "static figures instead" not in r.stdout, r.stdout[-2000:]

