"""The thread count: the CPUs the process may use, or BVTHEORY_THREADS, honoured by the roll-outs
and the prover, with bad values refused in one line; results never depend on it."""

import concurrent.futures
import os

import numpy as np
import pytest
from helpers import in_process

import bvtheory as bv
from bvtheory import compiled
from bvtheory.threads import ENV_THREADS, available_cpus, thread_count


def test_default_is_the_cpus_this_process_may_use(monkeypatch):
    monkeypatch.delenv(ENV_THREADS, raising=False)
    assert thread_count() == available_cpus()
    if hasattr(os, "sched_getaffinity"):
        assert available_cpus() == len(os.sched_getaffinity(0))
    monkeypatch.setenv(ENV_THREADS, "  ")
    assert thread_count() == available_cpus()


@pytest.mark.parametrize("value, want", [("1", 1), ("3", 3), (" 16 ", 16)])
def test_the_variable_sets_the_count(monkeypatch, value, want):
    monkeypatch.setenv(ENV_THREADS, value)
    assert thread_count() == want


@pytest.mark.parametrize("value", ["0", "-2", "two", "2.5", "1e3"])
def test_bad_values_are_refused_naming_the_variable(monkeypatch, value):
    monkeypatch.setenv(ENV_THREADS, value)
    with pytest.raises(ValueError, match=rf"{ENV_THREADS} must be a whole number >= 1.*got '{value}'.*unset it"):
        thread_count()


def _pool_tasks(monkeypatch) -> list[int]:
    """Count the tasks submitted to the roll-out thread pool."""
    pool = compiled.thread_pool()
    calls: list[int] = []
    real = pool.submit

    def submit(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(pool, "submit", submit)
    return calls


def test_roll_outs_use_the_count_and_give_the_same_bits(monkeypatch):
    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    poses = bv.sample_start_poses(0, 64)
    calls = _pool_tasks(monkeypatch)
    monkeypatch.setenv(ENV_THREADS, "1")
    one = bv.simulate(veh, poses, t_final=1.0).poses
    assert calls == []                        # one thread: no pool task
    monkeypatch.setenv(ENV_THREADS, "3")
    three = bv.simulate(veh, poses, t_final=1.0).poses
    assert len(calls) == 3                    # the poses in three contiguous parts
    assert np.array_equal(one, three)


def test_the_prover_uses_the_count_and_gives_the_same_images(monkeypatch):
    from bvtheory.proofs import map_params, reduced_map
    from bvtheory.proofs._images import BATCH, push
    from bvtheory.proofs._interval_map import IntervalMap

    veh = bv.Vehicle(bv.inverse_square(), bv.linear(s0=3.0))
    imap = IntervalMap(reduced_map(veh), map_params(veh, 0.05))
    n = 2 * BATCH + 5
    lo = np.column_stack([np.linspace(0.5, 5.0, n), np.linspace(-3.0, 3.0, n)])
    hi = lo + 1e-3
    pools: list[int] = []
    real = concurrent.futures.ThreadPoolExecutor

    class Counting(real):  # type: ignore[misc, valid-type]
        def __init__(self, max_workers=None, *a, **k):
            pools.append(max_workers)
            super().__init__(max_workers, *a, **k)

    monkeypatch.setattr(concurrent.futures, "ThreadPoolExecutor", Counting)
    out = {}
    for value in ("1", "3"):
        monkeypatch.setenv(ENV_THREADS, value)
        out[value] = push(imap, lo, hi, k_max=2, r_max=10.0, target=None, max_growth=3.0)
    assert pools == [3]                       # one thread: no pool; three: a pool of three
    for name in ("k", "lo", "hi", "stays", "finite"):
        assert np.array_equal(getattr(out["1"], name), getattr(out["3"], name)), name


def test_a_bad_value_is_one_line_from_the_command_line(monkeypatch):
    from bvtheory.cli import main

    monkeypatch.setenv(ENV_THREADS, "many")
    r = in_process(main, "simulate", "--t-final", "1", "--json")
    assert r.returncode == 2
    assert f"{ENV_THREADS} must be a whole number" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
