"""`python -m nnltl` answers what Hydra rejects, and output it cannot write, with one line and exit 2."""

import json
import os
import shlex
import subprocess
import sys

import pytest

from nnltl.config.paths import PROJECT_ROOT
from nnltl.run.app import CONF_DIR, cli, execute, report
from tests.helpers import cfg_for

EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))
FAST = ["tracking=none", "plots.enabled=false", "reach=interval", "validation.samples=200", "counterexample.samples=0"]


def run_cli(monkeypatch, capsys, *args: str) -> tuple[int, str]:
    """cli() in this process on the given command line: (exit code, stderr)."""
    monkeypatch.setenv("HYDRA_FULL_ERROR", "0")  # cli sets it to 1 for Hydra; restored afterwards
    monkeypatch.setattr(sys, "argv", ["nnltl", *args])
    with pytest.raises(SystemExit) as exit_info:
        cli()
    return exit_info.value.code, capsys.readouterr().err


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["+experiment=caseI"], f"error: no experiment named 'caseI'; choose one of: {', '.join(EXPERIMENTS)}"),
        (
            ["experiment=case1"],
            "error: experiment is not in the defaults list: choose it with a +, as in +experiment=case1",
        ),
        (
            ["+experiment=paper_example", "reach=nonexistent"],
            "error: no reach named 'nonexistent'; choose one of: interval, lp, sdp",
        ),
        (
            ["+experiment=paper_example", "spec.formla=F l1"],
            "error: unknown key spec.formla; spec has formula, region_dims, regions, workspace, initial_set, controller_of",
        ),
        (
            ["+experiment=paper_example", "spec.formula=F l1 & G !l2"],
            "error: cannot parse the override 'spec.formula=F l1 & G !l2' ('&' is not allowed unquoted)",
        ),
        (
            ["+experiment=paper_example", "spec.initial_set={type: box, lo: [0,0], hi: [1,1]}"],
            "error: spec.initial_set={type: box, lo: [0,0], hi: [1,1]} merges into the current spec.initial_set, which has no key 'lo'",
        ),
        (
            ["+experiment=paper_example", "horizon_cap"],
            "error: cannot parse the override 'horizon_cap' (missing EQUAL at '<EOF>')",
        ),
        (
            ["+experiment=paper_example", "spec.initial_set.center.x=1"],
            "error: cannot apply the override 'spec.initial_set.center.x=1': invalid literal for int() with base 10: 'x' "
            "(spec.initial_set.center is a list: index it by position, e.g. spec.initial_set.center.0=..., or give the whole list)",
        ),
    ],
)
def test_what_hydra_rejects_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path, args, message):
    code, err = run_cli(monkeypatch, capsys, *args, f"hydra.run.dir={tmp_path / 'run'}")
    assert code == 2 and one_line(err).startswith(message)
    assert not (tmp_path / "run").exists()  # Hydra stopped before the run dir: there is no result.json


def suggestion(line: str) -> list[str]:
    """The command-line words an error line suggests (after its last ' with ' or ' as in ')."""
    tail = line.rpartition(" with ")[2] if " with '~" in line else line.rpartition(" as in ")[2]
    return shlex.split(tail)


def test_the_suggested_overrides_work(monkeypatch, capsys, tmp_path):
    box = "spec.initial_set={type: box, lo: [-0.1,-0.1], hi: [0.1,0.1]}"
    words = suggestion(one_line(run_cli(monkeypatch, capsys, "+experiment=paper_example", box)[1]))
    assert words == ["~spec.initial_set", "+" + box]
    code, summary = execute(cfg_for("+experiment=paper_example", *FAST, *words), tmp_path)
    assert code == 0 and summary["verdict"] == "verified"
    assert json.loads((tmp_path / "result.json").read_text())["verdict"] == "verified"
    assert dict(cfg_for("+experiment=paper_example", *words).spec.initial_set) == {
        "type": "box",
        "lo": [-0.1, -0.1],
        "hi": [0.1, 0.1],
    }

    words = suggestion(
        one_line(run_cli(monkeypatch, capsys, "+experiment=paper_example", "spec.formula=F l1 & G !l2")[1])
    )
    assert cfg_for("+experiment=paper_example", *words).spec.formula == "F l1 & G !l2"
    words = suggestion(one_line(run_cli(monkeypatch, capsys, "experiment=case1")[1]))
    assert cfg_for(*words).name == "case1"


def test_a_run_dir_that_cannot_be_created_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path):
    (tmp_path / "a_file").write_text("")
    code, err = run_cli(
        monkeypatch,
        capsys,
        "+experiment=paper_example",
        f"hydra.run.dir={tmp_path / 'a_file' / 'run'}",
        "hydra/hydra_logging=none",
        "hydra/job_logging=none",
    )  # in this process: leave pytest's logging alone
    assert code == 2
    assert one_line(err) == (
        f"error: cannot write {tmp_path / 'a_file' / 'run'} (Not a directory): "
        "set hydra.run.dir (with -m: hydra.sweep.dir) to a writable directory"
    )


def test_a_run_dir_hydra_writes_nothing_into_is_checked_before_the_work(tmp_path):
    """No .hydra/ files and no log file: Hydra creates nothing in /proc, the app's own check answers."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=paper_example",
            *FAST,
            "hydra.run.dir=/proc",
            "hydra.output_subdir=null",
            "hydra/job_logging=none",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
        env={**os.environ, "HYDRA_FULL_ERROR": "0"},
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert one_line(proc.stderr).startswith("error: cannot write the run directory /proc (")
    assert proc.stdout == ""  # the work never started


def test_a_result_that_cannot_be_written_prints_the_verdict_then_the_path(tmp_path, capsys):
    (tmp_path / "a_file").write_text("")
    run_dir = tmp_path / "a_file" / "run"  # stands for a run dir that went away during the run
    code, summary = execute(cfg_for("+experiment=paper_example", *FAST), run_dir)
    assert code == 2 and summary["verdict"] == "verified"
    report(code, summary, run_dir)
    out, err = capsys.readouterr()
    assert out.startswith("verdict: VERIFIED") and "strategy: xi1 x3" in out and "result:" not in out
    assert one_line(err) == f"error: cannot write {run_dir / 'result.json'}: Not a directory"


def test_a_broken_interpolation_is_bad_input_with_a_result(tmp_path):
    code, summary = execute(cfg_for("+experiment=paper_example", *FAST, "seed=${oops}"), tmp_path)
    assert code == 2 and summary["error"].startswith("Interpolation key 'oops' not found")
    assert json.loads((tmp_path / "result.json").read_text())["verdict"] == "error"
