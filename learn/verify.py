"""Re-run trials of a committed grid and compare them with its digests (``bvlearn reproduce --verify``).

A committed summary (``docs/results/paper-grid/<preset>-summary.json``, written by
``python -m learn.verdicts``) holds, per trial, the digest of what it learned
(:mod:`learn.digests`). :func:`verify` runs the selected trials again with the summary's own
configuration (a fresh temporary folder unless ``out_dir`` is given, which is then resumed) and
compares every new digest with the committed one: the learned weights and the return at every
iteration bit for bit, the verdicts as facts. Any difference is printed with its size (return
difference, weight max-abs difference, the verdicts that changed), and the command's exit status
is 1.

Examples
--------
>>> from learn.config import LearnConfig
>>> committed_summary_path("docs/results/paper-grid", "unit-gradient").name
'unit-gradient-summary.json'
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import LearnConfig
from .digests import compare, trial_digest
from .grid import load_trial, reproduce, trial_path


def committed_summary_path(where: str | Path, preset: str | None = None) -> Path:
    """``where`` itself if it is a file, else ``where/<preset>-summary.json`` (preset "default")."""
    p = Path(where)
    return p if p.is_file() else p / f"{preset or 'default'}-summary.json"


def load_committed(where: str | Path, preset: str | None = None) -> dict:
    """The committed summary at ``where`` (:func:`committed_summary_path`), checked to hold digests.

    Raises
    ------
    ValueError
        With a one-line message when the file is missing, is not JSON, or has no digests.
    """
    path = committed_summary_path(where, preset)
    try:
        summary = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"`--verify`: no committed summary at {str(path)!r}; give a summary file or a folder "
                         f"holding <preset>-summary.json (e.g. docs/results/paper-grid)") from None
    except (OSError, ValueError) as exc:
        raise ValueError(f"`--verify`: cannot read {str(path)!r} as JSON ({exc})") from None
    if not isinstance(summary, dict) or not all("digests" in c for c in summary.get("cells", [None])):
        raise ValueError(f"`--verify`: {str(path)!r} is not a grid summary with trial digests; regenerate it with "
                         "`python -m learn.verdicts` (docs/learning.md)")
    return summary


@dataclass(frozen=True)
class TrialCheck:
    """One re-run trial against its committed digest: ``difference`` is None when they agree."""

    stimulus: str
    reward: int
    trial: int
    difference: dict | None
    missing: bool = False

    @property
    def same(self) -> bool:
        return self.difference is None and not self.missing

    def line(self) -> str:
        head = f"{self.stimulus} reward {self.reward} trial {self.trial}"
        if self.missing:
            return f"{head}: not in the committed summary"
        if self.difference is None:
            return f"{head}: same"
        d = self.difference
        parts = []
        (a, b), diff = d["final_return"], d["final_return_diff"]
        if diff:
            parts.append(f"final return {a!r} -> {b!r} (difference {diff:+.3g})")
        elif not d["returns_equal"]:
            parts.append("an earlier return differs" + (" (the final one is the same)" if diff == 0.0 else ""))
        dw = d["weights_max_abs_diff"]
        parts.append(f"weights max |difference| {dw:.3g}" if dw else "weights the same")
        for k, (old, new) in d["verdicts"].items():
            parts.append(f"{k} {old} -> {new}")
        return f"{head}: DIFFERS: " + "; ".join(parts)


@dataclass(frozen=True)
class VerifyResult:
    """The comparison of every re-run trial (:func:`verify`)."""

    summary_path: Path
    checks: tuple[TrialCheck, ...]
    out_dir: Path | None
    wall_seconds: float = 0.0
    run: dict = field(default_factory=dict)
    learning_only: bool = False

    @property
    def ok(self) -> bool:
        return all(c.same for c in self.checks)

    def report(self) -> str:
        n_same = sum(c.same for c in self.checks)
        lines = [c.line() for c in self.checks if not c.same]
        what = " (learned weights and returns; verdicts not compared)" if self.learning_only else ""
        lines.append(f"{n_same} of {len(self.checks)} trials equal the committed digests of {self.summary_path}{what}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"summary": str(self.summary_path), "ok": self.ok, "wall_seconds": self.wall_seconds,
                "learning_only": self.learning_only,
                "trials": [{"stimulus": c.stimulus, "reward": c.reward, "trial": c.trial, "same": c.same,
                            "missing": c.missing, "difference": c.difference} for c in self.checks]}


def learned_digest(stimulus: str, reward: int, trial: int, cfg: LearnConfig) -> dict:
    """The learning part of a trial's digest (weights, returns; no verdicts), from
    :func:`learn.trial.learn_trial` alone: seconds instead of the minutes the check, the paper's
    criterion and the repair take."""
    from .trial import learn_trial

    _, F0, res = learn_trial(stimulus, reward, trial, cfg)
    F = res.connection if res.connection is not None else F0.with_params(res.weights.tolist())
    return trial_digest({"connection": F.to_dict(), "returns": res.returns.tolist(), "verdicts": {}})


def _learned_digests(todo: list[tuple[str, int, int]], cfg: LearnConfig, n_jobs: int) -> list[dict]:
    if n_jobs == 1 or len(todo) == 1:
        return [learned_digest(s, r, k, cfg) for s, r, k in todo]
    from joblib import Parallel, delayed

    from .grid import worker_count

    return list(Parallel(n_jobs=worker_count(n_jobs, len(todo)))(delayed(learned_digest)(s, r, k, cfg)
                                                                  for s, r, k in todo))


def verify(where: str | Path, preset: str | None = None, stimuli: Sequence[str] | None = None,
           rewards: Sequence[int] | None = None, trials: int | Sequence[int] | None = None,
           out_dir: str | Path | None = None, n_jobs: int = 2, progress: bool | Any = True,
           learning_only: bool = False) -> VerifyResult:
    """Re-run trials of the committed summary at ``where`` and compare their digests.

    Parameters
    ----------
    where : path
        A summary file, or a folder holding ``<preset>-summary.json``.
    preset : str, optional
        Which summary of the folder (default "default").
    stimuli, rewards : sequences, optional
        The cells to re-run (default: every cell of the summary).
    trials : int or list of int, optional
        K (trials 0..K-1 of each cell) or trial indices (default: every trial of the summary).
    out_dir : path, optional
        Where the trials are written (resumed if it holds some); default a temporary folder.
    n_jobs, progress
        As :func:`learn.grid.reproduce`.
    learning_only : bool
        Re-run only the learning (:func:`learned_digest`) and compare the weights and returns,
        not the verdicts: the check, the paper's criterion and the repair are most of a trial's
        time. Nothing is written (``out_dir`` is not used).
    """
    import time

    path = committed_summary_path(where, preset)
    committed = load_committed(where, preset)
    cfg = LearnConfig.from_dict(committed["config"])
    cells = committed["cells"]
    stims = list(dict.fromkeys(stimuli or [c["stimulus"] for c in cells]))
    rews = list(dict.fromkeys(rewards or [c["reward"] for c in cells]))
    if trials is None:
        idx = sorted({k for c in cells for k in c["trial_indices"]})
    else:
        idx = list(range(trials)) if isinstance(trials, int) else sorted(set(trials))
    t0 = time.perf_counter()
    if learning_only:
        by_cell = {(c["stimulus"], c["reward"]): c for c in cells}
        todo, checks = [], []
        for s in stims:
            for r in rews:
                cell = by_cell.get((s, r))
                for k in idx:
                    if cell is None or k not in cell["trial_indices"]:
                        checks.append(TrialCheck(s, r, k, None, missing=True))
                    else:
                        todo.append((s, r, k))
        for (s, r, k), got in zip(todo, _learned_digests(todo, cfg, n_jobs)):
            cell = by_cell[(s, r)]
            committed_digest = cell["digests"][cell["trial_indices"].index(k)]
            checks.append(TrialCheck(s, r, k, compare({**committed_digest, "verdicts": got["verdicts"]}, got)))
        return VerifyResult(path, tuple(checks), None, time.perf_counter() - t0, {"learning_only": True},
                            learning_only=True)
    with tempfile.TemporaryDirectory(prefix="bvlearn-verify-") as tmp:
        out = Path(out_dir) if out_dir is not None else Path(tmp)
        res = reproduce(out, cfg, stims, rews, idx, n_jobs=n_jobs, progress=progress, figures=False,
                        command="bvlearn reproduce --verify")
        by_cell = {(c["stimulus"], c["reward"]): c for c in cells}
        checks = []
        for s in stims:
            for r in rews:
                cell = by_cell.get((s, r))
                for k in idx:
                    new = load_trial(trial_path(out, s, r, k), cfg, s, r, k)
                    if cell is None or k not in cell["trial_indices"] or new is None:
                        checks.append(TrialCheck(s, r, k, None, missing=True))
                        continue
                    old = cell["digests"][cell["trial_indices"].index(k)]
                    checks.append(TrialCheck(s, r, k, compare(old, trial_digest(new))))
    return VerifyResult(path, tuple(checks), Path(out_dir) if out_dir is not None else None,
                        time.perf_counter() - t0, {"trials_run": res.trials_run, "trials_reused": res.trials_reused})
