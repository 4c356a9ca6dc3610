"""Every entry point answers a mistake with one line `error: ...` on stderr and exit 2 (the bench, training and
export commands; `python -m nnltl` itself: tests/test_cli_errors.py)."""

import sys

import pytest

from nnltl.deploy import export
from nnltl.errors import hydra_command, run_command
from nnltl.reach import bench
from nnltl.training import train

BENCH_FAST = ["memory=false", "samples=10", "runs=1"]


def run_entry(monkeypatch, capsys, main, *args: str) -> tuple[int, str]:
    """A Hydra entry point through hydra_command, as `python -m` runs it: (exit code, stderr)."""
    monkeypatch.setenv("HYDRA_FULL_ERROR", "0")  # hydra_command sets it to 1 for Hydra; restored afterwards
    monkeypatch.setattr(sys, "argv", ["entry", *args])
    with pytest.raises(SystemExit) as exit_info:
        hydra_command(main)
    return exit_info.value.code, capsys.readouterr().err


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


@pytest.mark.parametrize(
    "args, line",
    [
        (
            ["nosuch=1"],
            "error: unknown key nosuch; the config has benchmark, reach, runs, samples, seed, memory, progress_every",
        ),
        (["benchmark=nosuch"], "error: no benchmark named 'nosuch'; choose one of: double_integrator, "),
        (["runs=abc"], "error: runs must be an integer >= 1, got 'abc'"),
        (["memory=maybe"], "error: memory must be true or false, got 'maybe'"),
        (["benchmark.dims=[0.5]"], "error: benchmark.dims must be a list of integers, got [0.5]"),
        (["benchmark.controller=no/such.onnx"], "error: controller double_integrator: file not found: "),
        (
            ["reach.budget=abc"],
            "error: cannot apply the override 'reach.budget=abc': Value 'abc' of type 'str' could not be "
            "converted to Integer",
        ),
        (
            ["reach.budget=1e9"],
            "error: cannot apply the override 'reach.budget=1e9': Value '1000000000.0' of type 'float' could "
            "not be converted to Integer",
        ),
        (["reach.budget=1000000000"], "error: reach.budget=1000000000 needs about "),
        (["reach.nosuch=1"], "error: unknown key reach.nosuch; reach has partition, budget, cells, "),
        (["samples=1e12"], "error: samples=1000000000000 needs about "),
        (["runs=${oops}"], "error: Interpolation key 'oops' not found (at runs)"),
    ],
)
def test_bench_mistakes_are_one_line_and_exit_2(monkeypatch, capsys, tmp_path, args, line):
    code, err = run_entry(monkeypatch, capsys, bench.main, f"hydra.run.dir={tmp_path}", *BENCH_FAST, *args)
    assert code == 2 and one_line(err).startswith(line)


@pytest.mark.parametrize(
    "args, line",
    [
        (["nosuch=1"], "error: unknown key nosuch; the config has seed, progress, out_dir, overwrite, regions_file, "),
        (["train_controller=nosuch"], "error: no train_controller named 'nosuch'; choose one of: seq1, "),
        (["fit.epochs=abc"], "error: fit.epochs must be an integer >= 1, got 'abc'"),
        (["progress=maybe"], "error: progress must be true or false, got 'maybe'"),
        (["mpc.q=abc"], "error: mpc.q must be a list of finite numbers, got 'abc'"),
        (["system.dt=nan"], "error: system.dt must be a finite number > 0, got nan"),
        (["dataset.n_points=1e12"], "error: dataset.n_points=1000000000000 needs about "),
        (["regions_file=no/such.yaml"], "error: regions file not found: "),
    ],
)
def test_train_mistakes_are_one_line_and_exit_2(monkeypatch, capsys, tmp_path, args, line):
    code, err = run_entry(
        monkeypatch, capsys, train.main, f"hydra.run.dir={tmp_path / 'run'}", f"out_dir={tmp_path}", *args
    )
    assert code == 2 and one_line(err).startswith(line)


@pytest.mark.parametrize(
    "argv, line",
    [
        (
            [],
            "error: the following arguments are required: run_dir, out (usage: python -m nnltl.deploy.export [-h] run_dir out)",
        ),
        (["a", "b", "c"], "error: unrecognized arguments: c (usage: python -m nnltl.deploy.export [-h] run_dir out)"),
        (
            ["--bogus", "a", "b"],
            "error: unrecognized arguments: --bogus (usage: python -m nnltl.deploy.export [-h] run_dir out)",
        ),
    ],
)
def test_export_usage_mistakes_are_one_line_and_exit_2(capsys, argv, line):
    with pytest.raises(SystemExit) as exit_info:
        run_command(lambda: export.main(argv))
    assert exit_info.value.code == 2 and one_line(capsys.readouterr().err) == line
