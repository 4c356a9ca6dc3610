"""Every experiment config composes; the paper example runs in-process; bad input exits non-zero."""

import json
import os
import subprocess
import sys

import pytest

from nnltl.config.paths import PROJECT_ROOT
from nnltl.run.app import CONF_DIR, execute
from tests.helpers import cfg_for

EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes(name):
    cfg = cfg_for(f"+experiment={name}")
    for group in ("system", "dfa", "reach", "search", "tracking"):
        assert "_target_" in cfg[group], f"{name}: {group} has no _target_"
    assert cfg.spec.formula and cfg.spec.regions and cfg.spec.initial_set and cfg.controllers


def test_paper_example_is_verified_with_the_two_controller_strategy(tmp_path):
    code, summary = execute(cfg_for("+experiment=paper_example", "tracking=none"), tmp_path)
    assert code == 0 and summary["verdict"] == "verified"
    assert [(s["controller"], s["horizon"]) for s in summary["strategy"]] == [("xi1", 3), ("xi2", 2)]
    v = summary["validation"]
    assert v["samples"] >= 10_000 and v["rejected_words"] == 0 and v["outside_reach_sets"] == 0
    written = json.loads((tmp_path / "result.json").read_text())
    assert written["verdict"] == "verified" and written["dfa"]["pruned_edges"]
    assert {a["outcome"] for a in written["attempts"]} == {"verified"}


@pytest.mark.parametrize("worker", ["true", "false"])
def test_figures_drawn_beside_validation_or_after_it_are_the_same(tmp_path, worker):
    code, summary = execute(
        cfg_for(
            "+experiment=paper_example",
            "tracking=none",
            f"plots.worker={worker}",
            "plots.trajectories=3",
            "validation.samples=500",
        ),
        tmp_path,
    )
    assert code == 0 and summary["verdict"] == "verified"
    assert summary["plots"] == [
        "plots/edge00_1-2_xi1_verified.png",
        "plots/edge01_2-4_xi2_verified.png",
        "plots/dfa.png",
    ]
    assert all((tmp_path / p).stat().st_size > 10_000 for p in summary["plots"])
    t = summary["timings"]
    assert t["plots"] > 0 and 0 <= t["plots_wait"] <= t["total"]


PROBE_BLAS = """
import json, os, sys, threadpoolctl
from pathlib import Path
import nnltl.run.app as app
from tests.helpers import cfg_for

def blas():
    return [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]

during, real = [], app.run
def spy(*args):
    result = real(*args)
    import scipy.linalg  # scipy's own BLAS, loaded during the run if the run did not load it
    during.append(blas())  # numpy's and scipy's BLAS, both loaded by now
    return result
app.run = spy
code, _ = app.execute(cfg_for("+experiment=paper_example", "tracking=none", "validation.samples=100", *sys.argv[2:]),
                      Path(sys.argv[1]))
numpy_blas = [p["num_threads"] for p in threadpoolctl.threadpool_info() if "numpy" in p["filepath"]]
print(json.dumps([code, during, numpy_blas, os.environ.get("OPENBLAS_NUM_THREADS")]))
"""


def test_a_run_sets_its_blas_threads_and_puts_them_back_and_a_bad_count_is_a_one_line_error(tmp_path):
    def probe(*overrides: str) -> list:
        proc = subprocess.run(
            [sys.executable, "-c", PROBE_BLAS, str(tmp_path), *overrides],
            capture_output=True,
            text=True,
            cwd=PROJECT_ROOT,
            env={**os.environ, "OPENBLAS_NUM_THREADS": "2"},
            check=True,
        )
        return json.loads(proc.stdout.strip().splitlines()[-1])

    code, (during,), numpy_after, variable = probe("plots.enabled=false")
    assert code == 0 and len(during) == 2 and set(during) == {1}  # numpy's BLAS and scipy's, loaded during the run
    assert numpy_after == [2] and variable == "2"  # the caller's limit and environment, put back
    code, (during,), _, _ = probe("plots.enabled=false", "blas_threads=null")
    assert code == 0 and set(during) == {2}  # the environment's, untouched
    code, summary = execute(cfg_for("+experiment=paper_example", "tracking=none", "blas_threads=0"), tmp_path)
    assert code == 2 and summary["error"] == "blas_threads must be an integer >= 1 or null, got 0"


def test_a_plots_worker_that_is_not_a_boolean_is_a_one_line_error(tmp_path):
    code, summary = execute(cfg_for("+experiment=paper_example", "tracking=none", "plots.worker=maybe"), tmp_path)
    assert code == 2 and summary["verdict"] == "error"
    assert summary["error"] == "plots.worker must be true or false, got 'maybe'"


@pytest.mark.parametrize(
    "override,message",
    [
        (
            "plots.colour_map=rainbowz",
            "plots.colour_map must be a matplotlib colour map name (e.g. viridis, plasma, cividis), got 'rainbowz'",
        ),
        ("plots.dpi=0", "plots.dpi must be an integer >= 20 and <= 600, got 0"),
        ("plots.panel_size=[4]", "plots.panel_size must be [width, height] in inches, each >= 1 and <= 40, got [4]"),
        (
            "plots.axis_names=p_x",
            "plots.axis_names must be a list of names of the state dimensions (e.g. [p_x, p_y]), got 'p_x'",
        ),
    ],
)
def test_a_bad_figure_style_is_a_one_line_error_before_the_run(tmp_path, override, message):
    code, summary = execute(cfg_for("+experiment=paper_example", "tracking=none", override), tmp_path)
    assert code == 2 and summary["error"] == message and not summary.get("attempts")


def test_stable_command_line_keys(tmp_path):
    cfg = cfg_for(
        "+experiment=paper_example",
        "tracking=none",
        "spec.formula=F l1",
        "seed=3",
        "spec.initial_set.center=[0.1,0.1]",
        "search=dfs",
        "reach=interval",
        "dfa=mona",
    )
    code, summary = execute(cfg, tmp_path)
    assert code == 0 and summary["verdict"] == "verified" and summary["seed"] == 3
    assert [s["controller"] for s in summary["strategy"]] == ["xi1"]


def test_unreachable_goal_is_not_verified_with_a_reason(tmp_path):
    cfg = cfg_for("+experiment=paper_example", "tracking=none", "horizon_cap=2")
    code, summary = execute(cfg, tmp_path)
    assert code == 0 and summary["verdict"] == "not_verified" and summary["strategy"] == []
    assert summary["attempts"][0]["outcome"] == "goal_not_reached"


@pytest.mark.parametrize(
    "override, message",
    [
        ("spec.formula='F l2 & (!l2 U '", "formula syntax error at column"),
        ("spec.formula='F l9'", "name no region"),
        ("spec.regions.l1.hi=[0,0]", "is empty"),
        ("spec.initial_set.shape=[[1,2],[2,1]]", "not positive semidefinite"),
        ("dfa.mona_binary=no-such-mona", "apt-get install"),
        ("system.n=3", "maps 2 -> 2, but the system has 3 states"),
        ("horizon_cap=abc", "horizon_cap must be an integer >= 1 and <= 10000, got 'abc'"),
        ("horizon_cap=1e9", "horizon_cap must be an integer >= 1 and <= 10000, got 1000000000.0"),
        ("horizon_cap=0", "horizon_cap must be an integer >= 1 and <= 10000, got 0"),
        ("progress_s=-1", "progress_s must be a finite number >= 0"),
        ("validation.samples=2.5", "validation.samples must be an integer >= 0"),
        ("verify.keep_sets=0", "verify.keep_sets must be an integer >= 1"),
        (
            "++spec.initial_set={type: box, lo: [0,0], hi: [0.1,0.1]}",
            "a box given by lo/hi has no key(s) center, shape",
        ),
        ("+spec.initial_set.lo=[0,0]", "an ellipsoid given by center/shape has no key(s) lo"),
        ("verify.fixed_point.every=-2", "verify.fixed_point.every must be an integer >= 0"),
        ("verify.fixed_point.floor=0", "verify.fixed_point needs every >= 0, margin >= 0 and floor > 0"),
        ("system.u_max=nan", "system.u_max must be a finite number >= 0, got nan"),
        ("system.dt=inf", "system.dt must be a finite number > 0, got inf"),
        ("+spec.regions.l1.dims=[0.5,1]", "region l1: dims must be a list of state indices (integers), got [0.5, 1]"),
        ("+spec.regions.l1.dims=[x,y]", "region l1: dims must be a list of state indices (integers), got ['x', 'y']"),
        ("spec.region_dims=[0.5,1]", "spec.region_dims must be a list of state indices (integers), got [0.5, 1]"),
        ("cache.enabled=maybe", "cache.enabled must be true or false, got 'maybe'"),
        ("plots.enabled=maybe", "plots.enabled must be true or false, got 'maybe'"),
        ("plots.max_edges=-1", "plots.max_edges must be an integer >= 0, got -1"),
        ("plots.trajectories=-1", "plots.trajectories must be an integer >= 0, got -1"),
        ("search.max_depth=-1", "search.max_depth must be an integer >= 1, got -1"),
        (
            "validation.samples=1e11",
            "validation.samples=100000000000 needs about 17.64 TiB of memory (194 bytes per sampled state)",
        ),
        ("counterexample.first=1e10", "counterexample.first=10000000000 needs about 1.764 TiB of memory"),
        ("counterexample.samples=1e10", "counterexample.samples=10000000000 needs about 1.764 TiB of memory"),
    ],
)
def test_bad_input_is_a_one_line_error(tmp_path, override, message):
    code, summary = execute(cfg_for("+experiment=paper_example", "tracking=none", override), tmp_path)
    assert code == 2 and summary["verdict"] == "error" and message in summary["error"]
    assert "\n" not in summary["error"]
    assert json.loads((tmp_path / "result.json").read_text())["verdict"] == "error"


def test_x0_straddling_label_cells_is_bad_input_for_the_time_composition(tmp_path):
    # (composition=auto goes on to the event composition: tests/plugins/composition/test_auto.py)
    overrides = ("+experiment=paper_example", "tracking=none", "composition=time", "spec.initial_set.center=[2.4,2.4]")
    code, summary = execute(cfg_for(*overrides), tmp_path)
    assert code == 2 and summary["verdict"] == "error" and "not inside one label cell" in summary["error"]
    assert "\n" not in summary["error"]


def test_command_line_exit_code_and_message(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=paper_example",
            "spec.formula=F l9",
            "tracking=none",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
        env={**os.environ, "HYDRA_FULL_ERROR": "0"},
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == "error: formula atom(s) l9 name no region (regions: l1, l2)"
    assert "Traceback" not in proc.stderr


def test_an_internal_error_is_exit_code_4_with_the_traceback_in_result_json(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=paper_example",
            "reach=interval",
            "cache.enabled=false",
            "reach._target_=tests.helpers.CrashingReach",
            "tracking=none",
            "plots.enabled=false",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
    )
    assert proc.returncode == 4
    assert proc.stderr.strip().splitlines()[-1] == "error: internal error: ZeroDivisionError: a bug in a backend"
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["verdict"] == "error" and "ZeroDivisionError" in result["traceback"]


def test_a_figure_process_killed_while_drawing_costs_the_figures_not_the_verdict(tmp_path, monkeypatch):
    import signal

    import nnltl.run.app as app

    monkeypatch.setattr(
        app, "write_plots", lambda cfg, result, run_dir: os.kill(os.getpid(), signal.SIGKILL)
    )  # in the child
    code, _summary = execute(cfg_for("+experiment=paper_example", "tracking=none", "validation.samples=500"), tmp_path)
    written = json.loads((tmp_path / "result.json").read_text())
    assert code == 0 and written["verdict"] == "verified" and written["plots"] == []
    assert "figures not drawn: the figure process died (exit code -9)" in written["warnings"]


# `python -m nnltl` with the run's files limited to LIMIT bytes once Hydra has set the run up (a disk that fills
# during the run): writes beyond it fail with EFBIG, as on a full disk they fail with ENOSPC.
FULL_DISK_RUN = """
import resource, signal, sys
import nnltl.run.app as app
real = app.execute
def execute(cfg, run_dir):
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    return real(cfg, run_dir)
app.execute = execute
sys.argv = ["nnltl", *sys.argv[1:]]
app.cli()
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/dev/full and RLIMIT_FSIZE")
def test_a_disk_that_fills_during_the_run_leaves_no_partial_result_json_and_no_log_tracebacks(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "result.json").write_text('{"verdict": "verified"}')  # an earlier run's, in the same folder
    (run / "app.log").symlink_to("/dev/full")  # the log file: every write fails with ENOSPC
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            FULL_DISK_RUN.format(limit=1000),
            "+experiment=paper_example",
            "tracking=none",
            "plots.enabled=false",
            "validation.samples=200",
            f"hydra.run.dir={run}",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "Logging error" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1] == f"error: cannot write {run / 'result.json'}: File too large"
    assert [line for line in lines if "log file" in line] == [
        f"warning: cannot write the log file {run / 'app.log'} (No space left on device): the run logs to the console only"
    ]
    assert "verdict: VERIFIED" in proc.stdout  # the verdict is printed, then why result.json is not there
    assert sorted(p.name for p in run.iterdir()) == [".hydra", "app.log"]  # no partial, temporary or stale result.json


def test_a_run_folder_whose_log_file_cannot_be_written_is_one_line_and_exit_2(tmp_path):
    run = tmp_path / "run"
    (run / "app.log").mkdir(parents=True)  # in the log file's place: Hydra cannot open it
    proc = subprocess.run(
        [sys.executable, "-m", "nnltl", "+experiment=paper_example", "tracking=none", f"hydra.run.dir={run}"],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"error: cannot write {run / 'app.log'} (Is a directory): set hydra.run.dir (with -m: hydra.sweep.dir) to a writable directory"
    ]
