"""Build the notebooks from their percent-format sources, or check that they are up to date.

Each notebook's reviewable source is a Python script ``notebooks/src/NN-name.py`` whose cells
start with ``# %%`` (code) or ``# %% [markdown]`` (markdown; every line a comment ``# text``).
Building converts it to ``notebooks/NN-name.ipynb``, executes it from a clean ``python3`` kernel
with the notebooks folder as working directory (outputs stored in place, figures as inline PNG
re-encoded with a 256-colour palette, :data:`CELL_TIMEOUT` seconds per cell) and stores the
SHA-256 of the source in the notebook's metadata, under ``metadata["bvtheory_build"]``.

Usage (from the repository root)::

    python -m notebooks.build            # rebuild and execute every notebook (about a minute)
    python -m notebooks.build 02         # only notebooks whose name starts with "02"
    python -m notebooks.build --check    # exit 1 if a committed notebook is stale or unexecuted

Inputs other than the source are environment variables (:data:`INPUT_ENV`), recorded in the
metadata when set: ``BVTHEORY_RESULTS=runs/paper python -m notebooks.build 03`` draws notebook 03
from a full ``bvlearn reproduce --out runs/paper`` instead of its built-in tiny grid.

The kernel runs with ``BVTHEORY_STATIC=1`` (:data:`STATIC_ENV`): there is no widget front end in
a headless execution, so the notebooks draw static figures instead of ipywidgets sliders.

Examples
--------
>>> cells = parse_percent("# %% [markdown]\\n# # Title\\n\\n# %%\\nx = 1\\n")
>>> [(c.kind, c.source) for c in cells]
[('markdown', '# Title'), ('code', 'x = 1')]
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import io
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Folder of the built notebooks and of their sources.
NB_DIR = Path(__file__).resolve().parent
SRC_DIR = NB_DIR / "src"
#: Bump when the conversion changes: it is part of the stored hash, so every notebook goes stale.
FORMAT_VERSION = 1
#: Seconds one cell may run before the build fails (the slowest cell, a small learning grid in
#: 03, takes well under a minute on a 2-core machine; this leaves room for a loaded machine).
CELL_TIMEOUT = 600
#: Seconds to wait for the kernel to start.
STARTUP_TIMEOUT = 120
#: The kernel every notebook runs in.
KERNEL_NAME = "python3"
#: Environment variable telling the notebooks that no widget front end is present.
STATIC_ENV = "BVTHEORY_STATIC"
#: matplotlib backend of the kernel: inline PNG figures (CI exports MPLBACKEND=Agg, which would
#: silently drop every figure).
INLINE_BACKEND = "module://matplotlib_inline.backend_inline"
#: Environment variables that notebooks read as inputs (03: a ``bvlearn reproduce`` folder); when
#: set at build time they are recorded in the notebook's metadata.
INPUT_ENV = ("BVTHEORY_RESULTS",)
#: Metadata key of the build information.
META_KEY = "bvtheory_build"
#: Figures are stored as palette PNGs of this many colours (Pillow's median cut): line plots lose
#: nothing visible and take about a third of the bytes, which keeps the repository small.
PNG_COLOURS = 256

_CELL_MARK = "# %%"
_MARKDOWN_MARK = "[markdown]"


@dataclass(frozen=True)
class Cell:
    """One cell of a percent-format script: ``kind`` is ``"code"`` or ``"markdown"``."""

    kind: str
    source: str

    def __post_init__(self) -> None:
        if self.kind not in ("code", "markdown"):
            raise ValueError(f"`kind` must be 'code' or 'markdown', got {self.kind!r}")


def _strip_blank(lines: list[str]) -> list[str]:
    while lines and not lines[0].strip():
        lines = lines[1:]
    while lines and not lines[-1].strip():
        lines = lines[:-1]
    return lines


def _markdown_line(line: str, where: str) -> str:
    if line.strip() == "" or line.strip() == "#":
        return ""
    if line.startswith("# "):
        return line[2:]
    raise ValueError(f"{where}: a markdown cell may hold only comment lines '# text', got {line!r}")


def parse_percent(text: str, name: str = "<source>") -> list[Cell]:
    """Split a percent-format script into cells.

    Parameters
    ----------
    text : str
        The script. Lines before the first ``# %%`` must be comments or blank (dropped).
    name : str
        Used in error messages.

    Returns
    -------
    list of Cell
        In order; empty cells are dropped.
    """
    cells: list[Cell] = []
    kind: str | None = None
    body: list[str] = []

    def flush() -> None:
        lines = _strip_blank(body)
        if kind is not None and lines:
            cells.append(Cell(kind, "\n".join(lines)))

    for i, line in enumerate(text.splitlines(), start=1):
        if line.startswith(_CELL_MARK):
            flush()
            rest = line[len(_CELL_MARK):].strip()
            kind = "markdown" if rest.startswith(_MARKDOWN_MARK) else "code"
            body = []
        elif kind is None:
            if line.strip() and not line.startswith("#"):
                raise ValueError(f"{name}:{i}: code before the first '# %%' cell marker")
        elif kind == "markdown":
            body.append(_markdown_line(line, f"{name}:{i}"))
        else:
            body.append(line)
    flush()
    if not cells:
        raise ValueError(f"{name}: no cells (cells start with a line '# %%' or '# %% [markdown]')")
    return cells


def source_hash(text: str) -> str:
    """SHA-256 of the format version and the source text, as hex."""
    return hashlib.sha256(f"{FORMAT_VERSION}\n{text}".encode()).hexdigest()


def notebook_path(src: Path) -> Path:
    """``notebooks/src/NN-name.py`` -> ``notebooks/NN-name.ipynb``."""
    return NB_DIR / (src.stem + ".ipynb")


def to_notebook(text: str, name: str) -> Any:
    """An unexecuted nbformat v4 notebook from a percent-format script (metadata carries the hash)."""
    import nbformat

    nb = nbformat.v4.new_notebook()
    for c in parse_percent(text, name):
        make = nbformat.v4.new_code_cell if c.kind == "code" else nbformat.v4.new_markdown_cell
        nb.cells.append(make(c.source))
    for i, cell in enumerate(nb.cells):  # stable ids: no diff noise between builds
        cell["id"] = f"cell-{i:03d}"
    nb.metadata["kernelspec"] = {"name": KERNEL_NAME, "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.metadata[META_KEY] = {"source": f"src/{name}", "source_sha256": source_hash(text),
                             "format": FORMAT_VERSION, "command": "python -m notebooks.build"}
    return nb


def kernel_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The kernel's environment: ours, with inline figures and :data:`STATIC_ENV` set."""
    env = dict(os.environ)
    env["MPLBACKEND"] = INLINE_BACKEND
    env[STATIC_ENV] = "1"
    env.update(extra or {})
    return env


def execute(nb: Any, cwd: Path = NB_DIR, *, timeout: float = CELL_TIMEOUT,
            env: dict[str, str] | None = None) -> Any:
    """Execute ``nb`` in place from a clean kernel; raises nbclient's CellExecutionError on error.

    Parameters
    ----------
    nb : nbformat.NotebookNode
    cwd : Path
        Working directory of the kernel.
    timeout : float
        Seconds per cell, > 0.
    env : dict, optional
        The kernel's full environment; default :func:`kernel_env`.
    """
    from nbclient import NotebookClient

    if timeout <= 0:
        raise ValueError(f"`timeout` must be > 0, got {timeout}")
    # store_widget_state=True: with False, nbclient 0.10 raises KeyError when an ipywidgets Output
    # widget (interact) receives output; headless builds display no widget, so nothing is stored.
    client = NotebookClient(nb, timeout=timeout, startup_timeout=STARTUP_TIMEOUT, kernel_name=KERNEL_NAME,
                            resources={"metadata": {"path": str(cwd)}}, record_timing=False,
                            store_widget_state=True, coalesce_streams=True)
    client.execute(env=kernel_env() if env is None else env)
    return nb


def shrink_images(nb: Any) -> int:
    """Re-encode every PNG output of ``nb`` in place as a :data:`PNG_COLOURS`-colour palette PNG
    (only where that is smaller); returns the bytes saved. Without Pillow, does nothing."""
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow comes with matplotlib
        return 0
    saved = 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "image/png" not in data:
                continue
            raw = base64.b64decode(data["image/png"])
            img = Image.open(io.BytesIO(raw)).convert("RGB").quantize(colors=PNG_COLOURS,
                                                                       method=Image.Quantize.MEDIANCUT)
            buf = io.BytesIO()
            img.save(buf, format="PNG", optimize=True)
            if buf.tell() < len(raw):
                data["image/png"] = base64.b64encode(buf.getvalue()).decode("ascii")
                saved += len(raw) - buf.tell()
    return saved


def sources(names: Sequence[str] = ()) -> list[Path]:
    """The source scripts, sorted; with ``names``, those whose stem starts with one of them."""
    found = sorted(SRC_DIR.glob("[0-9][0-9]-*.py"))
    if names:
        found = [p for p in found if any(p.stem.startswith(n) for n in names)]
        if not found:
            raise ValueError(f"no notebook source in {SRC_DIR} matches {list(names)}")
    return found


def build(src: Path, *, timeout: float = CELL_TIMEOUT) -> Path:
    """Convert, execute and write one notebook; returns the path written."""
    import nbformat

    text = src.read_text(encoding="utf-8")
    nb = execute(to_notebook(text, src.name), timeout=timeout)
    shrink_images(nb)
    given = {k: os.environ[k] for k in INPUT_ENV if os.environ.get(k)}
    if given:  # provenance: the outputs depend on these inputs, not only on the source
        nb.metadata[META_KEY]["inputs"] = given
    out = notebook_path(src)
    nbformat.validate(nb)
    tmp = out.with_suffix(".ipynb.tmp")
    nbformat.write(nb, str(tmp))
    tmp.replace(out)
    return out


def problems(src: Path) -> list[str]:
    """Why the committed notebook of ``src`` is not up to date (empty when it is)."""
    import nbformat

    out = notebook_path(src)
    rel = out.relative_to(NB_DIR.parent)
    if not out.exists():
        return [f"{rel} is missing"]
    nb = nbformat.read(str(out), as_version=4)
    meta = nb.metadata.get(META_KEY, {})
    found: list[str] = []
    if meta.get("source_sha256") != source_hash(src.read_text(encoding="utf-8")):
        found.append(f"{rel} is stale: {src.relative_to(NB_DIR.parent)} changed since it was built")
    code = [c for c in nb.cells if c.cell_type == "code"]
    if any(c.get("execution_count") is None for c in code):
        found.append(f"{rel} has unexecuted code cells")
    if any(o.get("output_type") == "error" for c in code for o in c.get("outputs", [])):
        found.append(f"{rel} has error outputs")
    return found


def orphans() -> list[Path]:
    """Notebooks in :data:`NB_DIR` without a source script."""
    have = {p.stem for p in sources()}
    return sorted(p for p in NB_DIR.glob("*.ipynb") if p.stem not in have)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m notebooks.build",
        description="Convert notebooks/src/*.py to notebooks/*.ipynb and execute them from a clean kernel.",
        epilog="example: python -m notebooks.build 01   (rebuild notebooks/01-model.ipynb)")
    parser.add_argument("names", nargs="*", help="name prefixes, e.g. 01 (default: all)")
    parser.add_argument("--check", action="store_true",
                        help="do not execute; exit 1 if a committed notebook is missing, stale or unexecuted")
    parser.add_argument("--timeout", type=float, default=CELL_TIMEOUT, help="seconds per cell (default %(default)s)")
    args = parser.parse_args(argv)
    try:
        srcs = sources(args.names)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.check:
        found = [msg for s in srcs for msg in problems(s)]
        if not args.names:
            found += [f"{p.relative_to(NB_DIR.parent)} has no source in notebooks/src" for p in orphans()]
        for msg in found:
            print(f"error: {msg}; run `python -m notebooks.build`", file=sys.stderr)
        if not found:
            print(f"{len(srcs)} notebook(s) up to date")
        return 1 if found else 0
    from nbclient.exceptions import CellExecutionError

    for s in srcs:
        print(f"executing {s.relative_to(NB_DIR.parent)} ...", flush=True)
        t0 = time.perf_counter()
        try:
            out = build(s, timeout=args.timeout)
        except CellExecutionError as e:
            last = str(e).strip().splitlines()[-1] if str(e).strip() else type(e).__name__
            print(f"error: {s.name} failed: {last}", file=sys.stderr)
            return 1
        print(f"wrote {out.relative_to(NB_DIR.parent)} ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
