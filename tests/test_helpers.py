"""tests/helpers.py: the shared runner and environment context do what the tests rely on."""

import os

from helpers import console, env, in_process


def test_env_sets_unsets_and_restores(monkeypatch):
    monkeypatch.setenv("BV_TEST_A", "before")
    monkeypatch.delenv("BV_TEST_B", raising=False)
    with env(BV_TEST_A=None, BV_TEST_B="x"):
        assert "BV_TEST_A" not in os.environ and os.environ["BV_TEST_B"] == "x"
    assert os.environ["BV_TEST_A"] == "before" and "BV_TEST_B" not in os.environ


def test_env_restores_after_an_exception(monkeypatch):
    monkeypatch.delenv("BV_TEST_C", raising=False)
    try:
        with env(BV_TEST_C="1"):
            raise RuntimeError
    except RuntimeError:
        pass
    assert "BV_TEST_C" not in os.environ


def test_in_process_captures_output_and_exit_codes():
    def main(argv):
        print("out", argv)
        if argv == ["bad"]:
            raise SystemExit(2)
        return 0

    assert in_process(main, "a").stdout == "out ['a']\n"
    assert in_process(main, "bad").returncode == 2


def test_in_process_runs_the_bvtheory_cli():
    from bvtheory.cli import main

    r = in_process(main, "--help")
    assert r.returncode == 0 and "simulate" in r.stdout


def test_console_runs_a_script():
    r = console("bvtheory", "--help")
    assert r.returncode == 0 and "simulate" in r.stdout
