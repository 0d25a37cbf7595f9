"""A learned result is a function of its seed, not of the CPU.

The tests that would have caught a grid that learns differently on an AVX2 and an AVX-512
machine: trials learned in a subprocess that plays another machine -- the roll-out kernels built
for SSE4.2 (``BVTHEORY_SIMD_ARCH=x86-64-v2``, 2 doubles per vector instead of 4), NumPy's own
SIMD loops restricted to its baseline (``NPY_DISABLE_CPU_FEATURES``), OpenBLAS on its Nehalem
kernels and glibc's libm without its AVX2/FMA variants (``GLIBC_TUNABLES``) -- give the same
weights and the same return at every iteration, bit for bit, as here; and trials learned now
give the digests committed in ``docs/results/paper-grid`` (the summaries that README's tables
are rendered from).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bvtheory import compiled, simd
from learn.config import LearnConfig, preset
from learn.digests import sha256_of
from learn.trial import learn_trial

ROOT = Path(__file__).resolve().parents[1]
#: The committed grid summaries.
COMMITTED = ROOT / "docs" / "results" / "paper-grid"
#: The four trials the issue names (stimulus, reward, trial).
NAMED = [("inverse-square", 2, 1), ("inverse-square", 4, 0), ("inverse-distance", 3, 1), ("inverse-distance", 4, 2)]
#: "Another machine": every knob that selects CPU-specific code in the learning path.
ELSEWHERE = {"BVTHEORY_SIMD_ARCH": "x86-64-v2", "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4",
             "OPENBLAS_CORETYPE": "Nehalem", "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"}

needs_simd = pytest.mark.skipif(compiled.find_compiler() is None or not simd.simd_available(),
                                reason="no C compiler, or not x86-64 Linux (the CasADi path is not portable)")

_SCRIPT = """
import json, sys
from learn.config import LearnConfig
from learn.trial import learn_trial
cfg = LearnConfig.from_dict(json.loads(sys.argv[1]))
out = []
for s, r, k in json.loads(sys.argv[2]):
    _, _, res = learn_trial(s, r, k, cfg)
    out.append({"weights": [float(w).hex() for w in res.weights], "returns": [float(x).hex() for x in res.returns]})
print(json.dumps(out))
"""


def _learned(cfg: LearnConfig, trials) -> list[dict]:
    out = []
    for s, r, k in trials:
        _, _, res = learn_trial(s, r, k, cfg)
        out.append({"weights": [float(w).hex() for w in res.weights], "returns": [float(x).hex() for x in res.returns]})
    return out


def _learned_elsewhere(cfg: LearnConfig, trials, cache: Path) -> list[dict]:
    env = {**os.environ, **ELSEWHERE, compiled.ENV_CACHE: str(cache), "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(cfg.to_dict()), json.dumps(trials)],
                       capture_output=True, text=True, env=env, cwd=ROOT, timeout=1800)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)


@needs_simd
def test_the_other_machine_is_another_machine(tmp_path):
    """The knobs do change what they should: NumPy's exp loop and libm's exp give other bits
    there (so a result that still agrees does not depend on them), and the kernels are built
    with -march=x86-64-v2."""
    code = ("import numpy as np, hashlib; from bvtheory import simd; "
            "x = np.linspace(-20, 20, 100001); print(hashlib.sha256(np.exp(x).tobytes()).hexdigest(), "
            "simd.arch_flags())")
    env = {**os.environ, **ELSEWHERE, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    import hashlib

    here = hashlib.sha256(np.exp(np.linspace(-20, 20, 100001)).tobytes()).hexdigest()
    assert r.stdout.split()[0] != here
    assert "-march=x86-64-v2" in r.stdout


@needs_simd
@pytest.mark.parametrize("quick", [True, pytest.param(False, marks=pytest.mark.slow)])
def test_trials_learn_the_same_bits_on_another_machine(quick, tmp_path):
    """A few trials of both presets (the fast loop: 8 iterations of two; slow: the four named
    trials of the default grid in full, and two of the unit-gradient preset): weights and every
    iteration's return, bit for bit."""
    runs = [(LearnConfig(iterations=8), NAMED[:2])] if quick else [
        (LearnConfig(), NAMED), (preset("unit-gradient"), [("inverse-square", 1, 5), ("inverse-distance", 3, 0)])]
    for cfg, trials in runs:
        assert _learned_elsewhere(cfg, trials, tmp_path / "cache") == _learned(cfg, trials)


def _committed_digest(name: str, stimulus: str, reward: int, trial: int) -> dict:
    summary = json.loads((COMMITTED / f"{name}-summary.json").read_text())
    cell = next(c for c in summary["cells"] if c["stimulus"] == stimulus and c["reward"] == reward)
    if "digests" not in cell:
        pytest.skip(f"the committed {name} summary holds no trial digests; regenerate it with the command in "
                    "docs/learning.md")
    return cell["digests"][cell["trial_indices"].index(trial)]


@needs_simd
@pytest.mark.parametrize("name, stimulus, reward, trial", [
    ("default", *NAMED[0]),
    *(pytest.param("default", *t, marks=pytest.mark.slow) for t in NAMED[1:]),
    pytest.param("unit-gradient", "inverse-distance", 3, 0, marks=pytest.mark.slow)])
def test_a_trial_learned_now_equals_its_committed_digest(name, stimulus, reward, trial):
    """The learned weights and returns of a committed trial, bit for bit (the verdicts are
    compared by ``bvlearn reproduce --verify``, tests/test_verify.py)."""
    want = _committed_digest(name, stimulus, reward, trial)
    _, _, res = learn_trial(stimulus, reward, trial, preset(name))
    assert float(res.returns[-1]) == want["final_return"]
    assert res.weights.tolist() == want["weights"]
    assert sha256_of(res.weights) == want["weights_sha256"]
    assert sha256_of(res.returns) == want["returns_sha256"]


@needs_simd
def test_start_poses_do_not_depend_on_numpy_or_libm(tmp_path):
    """The sampler's heading (our atan2, not np.arctan2) gives the same bits where NumPy and
    glibc take other code paths."""
    code = ("import numpy as np, bvtheory as bv; "
            "print(bv.sample_start_poses(np.random.default_rng(5), 10000).tobytes().hex())")
    env = {**os.environ, **ELSEWHERE, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    import bvtheory as bv

    assert r.stdout.strip() == bv.sample_start_poses(np.random.default_rng(5), 10000).tobytes().hex()
