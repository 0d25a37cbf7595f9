"""The reproduction tables, rendered from committed grid summaries: ``bvlearn tables DIR``.

The README's and docs/learning.md's tables of the paper's experiment are this module's output,
not typed: :func:`render` reads ``DIR/<preset>-summary.json`` for every preset of
:data:`learn.config.PRESETS` found there (``docs/results/paper-grid``, written by
``python -m learn.verdicts``) and prints, in Markdown,

1. the successes under ``bv.check`` per cell with the median zero crossing s0, beside the
   paper's counts (:func:`learn.grid.table`), for each preset;
2. both verdicts for every preset and cell (:func:`learn.grid.verdict_table`) and how often each
   condition fails (:func:`failure_table`);
3. where the summaries came from: the command, the commit that wrote them and the commits their
   trials ran on (the summaries' ``"provenance"``), and how many trials each holds.

A Markdown file can hold rendered blocks between marker comments, ``<!-- tables:begin NAME -->``
and ``<!-- tables:end NAME -->`` (NAME one of :data:`BLOCKS`: ``successes``, the default
preset's successes per cell; ``verdicts``, both verdicts of every preset; ``all``, everything
:func:`render` prints). ``bvlearn tables DIR --write FILE`` rewrites every such block of FILE
from the summaries (:func:`rewrite_blocks`), each ending with where its numbers came from, and
leaves the rest of the file as it is; ``--check FILE`` only says whether FILE's blocks are
current (exit status 1 if not).

Usage::

    bvlearn tables docs/results/paper-grid          # or: python -m learn.report docs/results/paper-grid
    bvlearn tables docs/results/paper-grid --write README.md
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .config import PRESETS
from .grid import table, verdict_table

#: Order of the conditions in the failure-count table.
_PAPER = ("positive_where_met", "zero_crossing", "arrival")
_CHECK = ("positivity", "zero_crossing", "monotonicity", "basin")


def failure_table(summaries: dict[str, dict]) -> str:
    """How often each condition fails, per preset and cell, under each verdict."""
    head = ("| preset | stimulus | reward | paper's criterion fails: (P1) F > 0 where met / (P2) s0 / "
            "(P3) arrival | bv.check fails: (i) / (ii) / (iii) / basin | paper yes, check no | "
            "(iii) failed: median share of start poses meeting F' > 0 | repair: median max abs(F - F_repaired) |")
    lines = [head, "|---|---|---|---|---|---|---|---|"]
    for label, s in summaries.items():
        for c in s["cells"]:
            pf = " / ".join(str(c["paper_failed"].get(k, 0)) for k in _PAPER)
            cf = " / ".join(str(c["check_failed"].get(k, 0)) for k in _CHECK)
            meet = "-" if c["rising_poses_meeting"] is None else f"{c['rising_poses_meeting']:.2f}"
            dist = "-" if c["repair_median_max_distance"] is None else f"{c['repair_median_max_distance']:.2f}"
            lines.append(f"| {label} | {c['stimulus']} | {c['reward']} | {pf} | {cf} | {c['paper_yes_check_no']} | "
                         f"{meet} | {dist} |")
    return "\n".join(lines)


def load_summaries(where: str | Path, presets: Sequence[str] | None = None) -> dict[str, dict]:
    """preset -> summary, from ``where/<preset>-summary.json`` (every preset found, in
    :data:`PRESETS` order, or the named ones).

    Raises
    ------
    ValueError
        One line, when ``where`` holds none of them or a named one is missing.
    """
    folder = Path(where)
    names = list(presets) if presets else list(PRESETS)
    out = {}
    for name in names:
        path = folder / f"{name}-summary.json"
        if not path.exists():
            if presets:
                raise ValueError(f"`DIR`: no {path.name} in {str(folder)!r}")
            continue
        try:
            out[name] = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"`DIR`: cannot read {str(path)!r} as JSON ({exc})") from None
    if not out:
        raise ValueError(f"`DIR`: {str(folder)!r} holds no <preset>-summary.json (presets: {', '.join(PRESETS)}); "
                         "write them with `python -m learn.verdicts` (docs/learning.md)")
    return out


def provenance_lines(summaries: dict[str, dict]) -> list[str]:
    """One line per summary: its trials, the command, the commit that wrote it and its trials' commits."""
    lines = []
    for name, s in summaries.items():
        p = s.get("provenance") or {}
        n = sum(c["trials"] for c in s["cells"])
        if not p:
            lines.append(f"* {name}: {n} trials; its provenance (command, commits) is not recorded.")
            continue
        code = ", ".join(f"`{c}`" for c in p.get("trials_code", [])) or "not recorded"
        cmd = f"`{p['command']}`" if p.get("command") else "not recorded"
        lines.append(f"* {name}: {n} trials; trials run on commit {code}; summary written by {cmd} on commit "
                     f"`{p.get('summary_code', 'unknown')}`.")
    return lines


def render(where: str | Path, presets: Sequence[str] | None = None) -> str:
    """The Markdown of every table (module docstring)."""
    summaries = load_summaries(where, presets)
    parts = []
    for name, s in summaries.items():
        total = sum(c["successes"] for c in s["cells"])
        n = sum(c["trials"] for c in s["cells"])
        parts += [f"Successes under `bv.check` ({name} preset; median zero crossing s0 of the learned F over the "
                  f"trials whose F crosses zero; the paper's counts below each row), {total}/{n} in all:", "",
                  table(s), ""]
    parts += ["Both verdicts, every preset and cell:", "", verdict_table(summaries), "",
              "How often each condition fails:", "", failure_table(summaries), "",
              f"From the summaries in `{Path(where).as_posix()}`:", "", *provenance_lines(summaries)]
    return "\n".join(parts) + "\n"


def _successes_block(summaries: dict[str, dict]) -> list[str]:
    name = "default" if "default" in summaries else next(iter(summaries))
    s = summaries[name]
    total, n = sum(c["successes"] for c in s["cells"]), sum(c["trials"] for c in s["cells"])
    return [table(s), "", f"{total}/{n} under `bv.check` ({name} preset; in brackets the median zero crossing s0 of "
            "the learned F over the trials whose F crosses zero)."]


def _verdicts_block(summaries: dict[str, dict]) -> list[str]:
    return [verdict_table(summaries), "", "How often each condition fails:", "", failure_table(summaries)]


#: The blocks a Markdown file may hold (:func:`rewrite_blocks`): name -> its tables.
BLOCKS: dict[str, Callable[[dict[str, dict]], list[str]]] = {
    "successes": _successes_block,
    "verdicts": _verdicts_block,
}

_BLOCK = re.compile(r"(<!-- tables:begin (?P<name>[a-z-]+) -->\n)(?P<body>.*?)(<!-- tables:end (?P=name) -->)", re.S)


def render_block(name: str, where: str | Path, presets: Sequence[str] | None = None) -> str:
    """The Markdown between the markers of block ``name`` (:data:`BLOCKS`, or "all"): its tables,
    then the command that renders them and where the summaries came from."""
    if name != "all" and name not in BLOCKS:
        raise ValueError(f"a tables block is named one of {[*BLOCKS, 'all']}, got {name!r}; rename the "
                         f"`<!-- tables:begin {name} -->` marker")
    summaries = load_summaries(where, presets)
    body = render(where, presets).rstrip("\n").split("\n") if name == "all" else [
        *BLOCKS[name](summaries), "",
        f"Rendered by `bvlearn tables {Path(where).as_posix()} --write FILE` from the committed summaries:", "",
        *provenance_lines(summaries)]
    return "\n".join(body) + "\n"


def rewrite_blocks(text: str, where: str | Path, presets: Sequence[str] | None = None) -> str:
    """``text`` with every ``<!-- tables:begin NAME -->`` ... ``<!-- tables:end NAME -->`` block
    rendered anew from the summaries in ``where``; the rest of ``text`` unchanged.

    >>> rewrite_blocks("no markers here", "docs/results/paper-grid")
    'no markers here'
    """
    return _BLOCK.sub(lambda m: m.group(1) + render_block(m.group("name"), where, presets) + m.group(4), text)


def block_names(text: str) -> list[str]:
    """The names of the tables blocks in ``text``, in order."""
    return [m.group("name") for m in _BLOCK.finditer(text)]


def write_blocks(path: str | Path, where: str | Path, presets: Sequence[str] | None = None,
                 check: bool = False) -> bool:
    """Rewrite the tables blocks of the file ``path`` (:func:`rewrite_blocks`); True if it changed
    (with ``check``, True if it would change, and nothing is written).

    Raises
    ------
    ValueError
        One line, when the file cannot be read or holds no block.
    """
    from bvtheory.files import atomic_write_text

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ValueError(f"`--write`/`--check`: cannot read {str(p)!r} ({exc.strerror})") from None
    if not block_names(text):
        raise ValueError(f"`--write`/`--check`: {str(p)!r} holds no `<!-- tables:begin NAME -->` ... "
                         f"`<!-- tables:end NAME -->` block (NAME: {', '.join([*BLOCKS, 'all'])})")
    new = rewrite_blocks(text, where, presets)
    if new != text and not check:
        atomic_write_text(p, new)
    return new != text


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m learn.report", description=__doc__.splitlines()[0])
    p.add_argument("dir", help="folder of <preset>-summary.json files (e.g. docs/results/paper-grid)")
    p.add_argument("--preset", action="append", choices=sorted(PRESETS),
                   help="a preset (repeatable; default all found)")
    args = p.parse_args(argv)
    try:
        sys.stdout.write(render(args.dir, args.preset))
    except ValueError as exc:
        print(f"python -m learn.report: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
