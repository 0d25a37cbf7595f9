"""Issue 16, "Crashes, hangs and resources" and "Friction": each test stands for a class of inputs.

Resource requests that cannot fit are refused before they are attempted, with the size they would
need; integrator failures are one line; file names and expressions on the command line are told
apart by their text alone; errors name the option; results are readable by others; workers do not
outlive their parent.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from io import StringIO
from pathlib import Path

import numpy as np
import psutil
import pytest
from test_grid import TINY, TINY_ARGS, bvlearn

import bvtheory as bv
from bvtheory import files
from bvtheory.cli import connection_source, main, progress_line
from bvtheory.integrate import IntegrationError, ResourceLimitError

ROOT = Path(__file__).resolve().parent.parent
VEH = bv.Vehicle(bv.inverse_square(), bv.linear(3.5))


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code: int, err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# --------------------------------------------------------------------------- resources


def test_huge_horizon_is_refused_before_allocating(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = one_line_error(*cli(capsys, "simulate", "--t-final", "1e12")[::2])
    assert "--t-final" in line and "PiB" in line and "BVTHEORY_MAX_BYTES" in line
    assert not (tmp_path / "bvtheory-out").exists(), "nothing may be written"
    with pytest.raises(ResourceLimitError, match="trajectory array"):
        bv.simulate(VEH, [1.0, 0.0, 0.0], 1e12)
    with pytest.raises(ResourceLimitError, match="trajectory array"):   # noise increments too
        bv.simulate(VEH, [1.0, 0.0, 0.0], 1e12, noise=bv.SensorNoise(0.1), seed=0)


def test_limits_are_named_constants_overridable_by_the_environment(monkeypatch):
    monkeypatch.setenv("BVTHEORY_MAX_BYTES", "1000")      # 1 pose x 21 steps x 24 bytes = 504: fits
    bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0)
    with pytest.raises(ResourceLimitError, match="BVTHEORY_MAX_BYTES"):   # 8 poses x 21 x 24 = 4032
        bv.simulate(VEH, [[1.0, 0.0, 0.0]] * 8, 1.0)
    monkeypatch.setenv("BVTHEORY_MAX_BYTES", "lots")
    with pytest.raises(ValueError, match="BVTHEORY_MAX_BYTES"):
        bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0)
    monkeypatch.delenv("BVTHEORY_MAX_BYTES")
    monkeypatch.setenv("BVTHEORY_MAX_WORK", "100")         # 1 pose x 20 steps x 1 = 20: fits
    bv.simulate(VEH, [1.0, 0.0, 0.0], 1.0)
    with pytest.raises(ResourceLimitError, match="BVTHEORY_MAX_WORK"):
        bv.simulate(VEH, [1.0, 0.0, 0.0], 10.0)


def test_a_connection_with_too_many_kernels_is_refused_at_once(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    n = 20_000                                              # the file had a million
    path = tmp_path / "big.json"
    bv.RBF(np.linspace(1.0, -1.0, n)).save(path)
    for command in ("simulate", "check", "attractor"):
        line = one_line_error(*cli(capsys, command, "--connection", str(path))[::2])
        assert f"{n} kernels" in line and "BVTHEORY_MAX_KERNELS" in line
    with pytest.raises(ResourceLimitError, match="kernels"):
        bv.simulate(bv.Vehicle(bv.inverse_square(), bv.load_connection(path)), [1.0, 0.0, 0.0], 1.0)


def test_cvodes_overflow_is_one_line_without_casadi_output(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(capsys, "simulate", "--method", "cvodes", "--connection", "exp(1000*s)", "--no-plot")
    line = one_line_error(code, err)
    assert "cvodes" in line and "Inf" in line and "CasADi" not in err and "Input 0" not in err + out
    veh = bv.Vehicle(bv.inverse_square(), bv.Connection.from_expr("exp(1000*s)"))
    with pytest.raises(IntegrationError, match="cvodes integrator failed"):
        bv.simulate(veh, [[4.0, 0.0, 0.5]] * 2, 1.0, method="cvodes")
    assert "CasADi" not in capsys.readouterr().err


def test_warnings_are_one_line(capsys, monkeypatch):
    import warnings

    import bvtheory.integrate as integrate

    real = integrate.simulate

    def warns(*a, **k):
        warnings.warn("cvodes: something CasADi printed\nand a second line", RuntimeWarning, stacklevel=2)
        return real(*a, **k)

    monkeypatch.setattr(integrate, "simulate", warns)
    code, _, err = cli(capsys, "simulate", "--no-plot", "--t-final", "1")
    assert code == 0 and err.strip() == "bvtheory: warning: cvodes: something CasADi printed", err


def test_unexpected_exceptions_are_one_line_too(capsys, monkeypatch):
    import bvtheory.integrate as integrate

    def boom(*a, **k):
        raise RuntimeError("something internal\nsecond line")

    monkeypatch.setattr(integrate, "simulate", boom)
    line = one_line_error(*cli(capsys, "simulate", "--no-plot")[::2])
    assert "internal error" in line and "BVTHEORY_TRACEBACK" in line


# --------------------------------------------------------------------------- file or expression


def test_file_or_expression_is_decided_by_the_text_alone(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bv.linear(2.0).save(tmp_path / "s")                   # a file named like the expression
    code, out, _ = cli(capsys, "simulate", "--connection", "s", "--no-plot", "--t-final", "1", "--json")
    assert code == 0 and json.loads(out)["vehicle"]["connection"]["type"] == "expr"
    code, out, _ = cli(capsys, "simulate", "--connection", "@s", "--no-plot", "--t-final", "1", "--json")
    assert code == 0 and json.loads(out)["vehicle"]["connection"] == bv.linear(2.0).to_dict()
    assert connection_source("F.JSON") == ("file", "F.JSON") and connection_source("1/s") == ("expr", "1/s")


def test_an_expression_longer_than_a_file_name_is_an_expression(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    expr = "3.5 - s" + " + 0*s" * 60                     # 367 characters: more than NAME_MAX (255)
    code, out, err = cli(capsys, "simulate", "--connection", expr, "--no-plot", "--t-final", "1", "--json")
    assert code == 0, err
    assert json.loads(out)["final_distance"] == pytest.approx(
        bv.simulate(VEH, json.loads(out)["start_poses"], 1.0).distance_to()[:, -1].tolist(), abs=1e-12)


def test_a_mistyped_file_name_says_how_files_are_written(capsys):
    line = one_line_error(*cli(capsys, "simulate", "--connection", "F.jsn", "--no-plot")[::2])
    assert "--connection F.jsn" in line and ".json" in line and "@FILE" in line


# --------------------------------------------------------------------------- errors name the option


@pytest.mark.parametrize(("option", "value"), [("--connection", "x - 1"), ("--stimulus", "x + q"),
                                                ("--connection", "s.__class__"), ("--stimulus", "1/x")])
def test_errors_name_the_option_not_the_argument(capsys, option, value):
    line = one_line_error(*cli(capsys, "simulate", option, value, "--no-plot")[::2])
    assert option in line and "`expr`" not in line


def test_a_mistyped_builtin_gets_the_list_and_the_closest(capsys):
    line = one_line_error(*cli(capsys, "attractor", "--stimulus", "inverse-cube")[::2])
    assert "did you mean 'inverse-square'" in line and "inverse-distance" in line


def test_api_names_become_option_names(capsys):
    line = one_line_error(*cli(capsys, "simulate", "--t-final", "1.01", "--no-plot")[::2])
    assert "`--t-final`" in line and "`--dt`" in line and "t_final" not in line


# --------------------------------------------------------------------------- progress, pipes, LaTeX


def test_progress_line_shows_the_work_and_clears_itself():
    stream = StringIO()
    with progress_line("integrating 8 poses", enabled=True, stream=stream, delay=0.0, interval=60.0):
        for _ in range(3000):                             # wait for the first update (no timing threshold)
            if "integrating" in stream.getvalue():
                break
            time.sleep(0.01)
    text = stream.getvalue()
    assert "integrating 8 poses ... " in text and text.endswith("\r\x1b[K")
    quiet = StringIO()
    with progress_line("x", stream=quiet, delay=0.0):     # not a terminal: nothing
        time.sleep(0.05)
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("argv", [["derive", "--json"], ["derive"], ["simulate", "--no-plot", "--json"]])
def test_a_closed_pipe_is_not_an_error(argv):
    r, w = os.pipe()
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from bvtheory.cli import main; "
                             "sys.exit(main(sys.argv[1:]))", *argv],
                            stdout=w, stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
    os.close(w)
    os.close(r)                                           # the reader is gone before anything is written
    _, err = proc.communicate(timeout=300)
    assert err.decode().strip() == "" and proc.returncode == 141


def test_derive_latex_is_latex_throughout(capsys):
    code, out, _ = cli(capsys, "derive", "--latex")
    assert code == 0
    assert r"\paragraph{Neglected terms}" in out and "Neglected terms:" not in out
    assert r"\delta^{2}" in out or r"\delta^2" in out
    for line in out.splitlines():                         # every line is a LaTeX command or inside math
        assert line.startswith("\\") or "&" in line or line.startswith(("v ", r"\omega")), line


# --------------------------------------------------------------------------- figures


def _labels(ax):
    return ax.get_legend_handles_labels()[1]


def test_simulate_figure_names_everything_it_draws():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bvtheory.cli import default_start_poses
    from bvtheory.plot import simulate_figure

    traj = bv.simulate(VEH, default_start_poses(VEH.stimulus), 10.0)
    ax = simulate_figure(traj, "inverse-square", "3.5 - s", rest_set=bv.attractor(VEH))
    labels = _labels(ax)
    assert "start positions" in labels and any(lab.startswith("rest set") for lab in labels)
    assert "inverse-square" in ax.get_title() and "3.5 - s" in ax.get_title()
    rest = next(ln for ln in ax.lines if str(ln.get_label()).startswith("rest set"))
    # Drawn where both sensors read 3.5: they sit delta/2 = 0.1 to either side of the midpoint, at
    # distance r0 = sqrt((4/3.5 - 1)/0.25) from the source, so the midpoint is at sqrt(r0^2 - 0.1^2).
    r = np.hypot(*rest.get_xydata().T)
    assert np.allclose(r, np.sqrt((4 / 3.5 - 1) / 0.25 - 0.1**2), atol=1e-6)
    paths = [ln for ln in ax.lines if str(ln.get_label()).startswith("from (")]
    assert len(paths) == 8 and len({ln.get_color() for ln in paths}) == 8   # one entry per colour
    plt.close(ax.figure)


def test_one_legend_entry_means_one_colour_and_legends_leave_the_data_alone():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bvtheory.cli_analysis import _attractor_panel

    fig, (ax, ax_b) = plt.subplots(1, 2)
    _attractor_panel(VEH, bv.attractor(VEH), "two-sensor", 5.0, ax)
    traj_lines = [ln for ln in ax.lines if len(ln.get_xdata()) > 2 and ln.get_linestyle() == "-"
                  and not str(ln.get_label()).startswith("rest set")]
    assert len({ln.get_color() for ln in traj_lines}) == 1
    bv.basins(VEH, n=40, seed=0).plot(ax=ax_b)
    fig.canvas.draw()
    for a in (ax, ax_b):
        leg, box = a.get_legend().get_window_extent(), a.get_window_extent()
        assert leg.y1 <= box.y0 + 1, "the legend overlaps the data area"
    plt.close(fig)


# --------------------------------------------------------------------------- files


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_result_files_get_the_umask_mode(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        p = files.atomic_write_json(tmp_path / "summary.json", {"a": 1})
        (tmp_path / "plain.json").write_text("{}")
    finally:
        os.umask(old)
    assert p.stat().st_mode & 0o777 == mode == (tmp_path / "plain.json").stat().st_mode & 0o777
    assert [q.name for q in tmp_path.iterdir() if q.name.startswith(".")] == []   # no temporary left


# --------------------------------------------------------------------------- README, table, notebooks


def test_table_says_no_s0_as_the_readme_does():
    from learn.grid import table

    cell = {"stimulus": "inverse-distance", "reward": 1, "successes": 0, "trials": 10, "median_s0": None,
            "paper_successes": 9}
    text = table({"cells": [cell]})
    assert "0/10 (no s0)" in text and "(s0 -)" not in text
    assert "(no s0)" in (ROOT / "README.md").read_text()


def test_train_summary_line_reads_as_a_sentence():
    from learn import trial

    src = Path(trial.__file__).read_text()
    assert "s0 = {s0} of S(0)" not in src and "no s0 (F does not cross zero" in src


def test_readme_names_what_basins_returns():
    text = (ROOT / "README.md").read_text()
    line = next(ln for ln in text.splitlines() if "bv.basins(veh" in ln)
    assert ".intervals" in line
    assert "547 tests" not in text


def test_the_notebooks_extra_opens_the_notebooks_live():
    line = next(ln for ln in (ROOT / "pyproject.toml").read_text().splitlines() if ln.startswith("notebooks = ["))
    names = {d.split(">")[0].split("=")[0].split("[")[0].strip() for d in json.loads(line.split("=", 1)[1])}
    assert names & {"jupyterlab", "notebook"} and "ipywidgets" in names
    assert "jupyter lab notebooks/" in (ROOT / "README.md").read_text()


# --------------------------------------------------------------------------- workers


def test_workers_are_capped_by_the_work_and_the_cpus(tmp_path):
    from bvtheory.threads import available_cpus
    from learn.grid import reproduce, worker_count

    assert worker_count(1000, 1) == 1 and worker_count(1000, 50) == min(50, available_cpus())
    res = reproduce(tmp_path, TINY, ["inverse-square"], [1], 1, n_jobs=1000, progress=False, figures=False)
    assert res.summary["timing"]["n_jobs"] == 1 and res.summary["timing"]["n_jobs_requested"] == 1000


def test_sensitivity_shows_one_bar_with_the_variant_and_the_overall_count(tmp_path, capsys):
    from learn.sensitivity import run_sensitivity

    run_sensitivity(tmp_path, TINY, stimuli=["inverse-square"], rewards=[1], trials=1, n_jobs=1,
                    variants={"n_rollouts": (3,)})
    err = capsys.readouterr().err
    assert "variant 2/2 n_rollouts=3" in err and "2/2" in err and "trials 0/1" not in err


@pytest.mark.slow
def test_workers_exit_when_reproduce_is_killed(tmp_path):
    """kill -9 of the parent only (not its process group): its loky workers must go too."""
    args = ["--trials", "6", "--stimulus", "inverse-square", "--reward", "1", "--no-figures", *TINY_ARGS]
    args[args.index("--iterations") + 1] = "400"             # trials long enough to be killed mid-way
    proc = subprocess.Popen([*bvlearn(), "reproduce", "--out", str(tmp_path / "o"), "--jobs", "2", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    parent = psutil.Process(proc.pid)
    workers: list[psutil.Process] = []
    try:
        for _ in range(1200):                                # until both workers run (start-up takes seconds)
            workers = [c for c in parent.children(recursive=True) if "python" in c.name().lower()]
            if len(workers) >= 2 or proc.poll() is not None:
                break
            time.sleep(0.1)
        assert len(workers) >= 2, "the workers did not start"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        gone, alive = psutil.wait_procs(workers, timeout=60)  # a liveness bound, not a speed claim
        assert not alive, f"workers outlived their parent: {[p.pid for p in alive]}"
    finally:
        for p in workers:
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass
