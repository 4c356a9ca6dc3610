"""The benchmark app: configs compose, records are complete, the lp backend meets its tightness targets."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.errors import ConfigError
from nnltl.reach.backend import ReachFailure
from nnltl.reach.bench import FAILED_EXIT, BenchFailure, cli, markdown_row, run
from nnltl_plugins.reach.interval import IntervalReach
from nnltl_plugins.reach.sdp import SDPReach

ALL_BENCHMARKS = sorted(p.stem for p in (CONF_DIR / "benchmark").glob("*.yaml"))
SCALING = [
    b for b in ALL_BENCHMARKS if b.startswith(("size_", "horizon_"))
]  # the scaling benchmarks: slow, tested below
BENCHMARKS = [b for b in ALL_BENCHMARKS if b not in SCALING]
BACKENDS = ["interval", "lp"]  # the fast backends; slower ones are run by the bench command itself


def bench_cfg(*overrides: str):
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
        return compose(config_name="bench", overrides=["runs=1", "samples=400", *overrides])


@pytest.mark.parametrize("benchmark", BENCHMARKS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_every_benchmark_runs_with_every_backend(benchmark, backend):
    record = run(bench_cfg(f"benchmark={benchmark}", f"reach={backend}"))
    steps = bench_cfg(f"benchmark={benchmark}").benchmark.steps
    assert record["backend"] == backend and record["sound"] is True
    assert len(record["error"]) == steps and len(record["width_ratio"]) == steps
    assert len(record["step_seconds"]) == steps and record["step_seconds"] == sorted(record["step_seconds"])
    assert min(record["sampled_width_ratio"]) >= 1.0  # a sound set is at least as wide as the sampled states
    assert record["benchmark"] in markdown_row(record)


@pytest.mark.slow  # > 10 s: the full suite (make test) runs it
def test_lp_defaults_meet_the_tightness_targets():
    di = run(bench_cfg("benchmark=double_integrator", "reach=lp"))
    assert di["error"][-1] <= 0.1
    for quadrotor in ("quadrotor_30", "quadrotor_30_xi2"):  # saturated linear feedback; MPC-trained xi2
        quad = run(bench_cfg(f"benchmark={quadrotor}", "reach=lp"))
        assert max(quad["width_ratio"]) <= 1.5, quadrotor


def test_backend_settings_are_overridable():
    record = run(bench_cfg("benchmark=double_integrator", "reach=lp", "reach.partition=none", "reach.max_generators=3"))
    assert record["settings"]["partition"] == "none" and record["settings"]["max_generators"] == 3
    assert record["sound"]


def test_missing_controller_file_is_a_config_error():
    with pytest.raises(ConfigError, match="file not found"):
        run(bench_cfg("benchmark=double_integrator", "benchmark.controller=experiments/nope.onnx"))


def test_command_writes_bench_json(tmp_path: Path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl.reach.bench",
            "benchmark=double_integrator",
            "reach=lp",
            "runs=3",
            "samples=300",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    )
    record = json.loads((tmp_path / "bench.json").read_text())
    assert set(record) >= {"backend", "settings", "seconds", "error", "sound", "width_ratio", "steps", "peak_mib"}
    assert "| double_integrator | lp |" in out.stdout
    assert f"wrote {tmp_path / 'bench.json'}" in out.stdout


def test_bench_json_carries_the_per_step_boxes():
    record = run(bench_cfg("benchmark=quadrotor_30", "reach=lp", "benchmark.steps=4"))
    assert [s["t"] for s in record["steps"]] == [1, 2, 3, 4]
    for step, ratio in zip(record["steps"], record["sampled_width_ratio"], strict=True):
        reach, sampled = step["reach"], step["sampled"]
        assert len(reach["lo"]) == len(sampled["hi"]) == 6  # every state dim
        assert all(
            rl <= sl <= sh <= rh
            for rl, sl, sh, rh in zip(reach["lo"], sampled["lo"], sampled["hi"], reach["hi"], strict=True)
        )
        w = [(reach["hi"][d] - reach["lo"][d]) / (sampled["hi"][d] - sampled["lo"][d]) for d in (0, 1, 2)]
        assert max(w) == pytest.approx(ratio)
    assert record["reference"] is None and record["reference_excess"] is None


def test_reference_file_sets_the_width_ratio(tmp_path: Path):
    """A bench.json is a reference file (its sampled boxes are read); a reference sets width_ratio and error."""
    first = run(bench_cfg("benchmark=quadrotor_30", "reach=lp", "benchmark.steps=3"))
    ref = tmp_path / "ref.json"
    ref.write_text(json.dumps(first))
    again = run(bench_cfg("benchmark=quadrotor_30", "reach=lp", "benchmark.steps=3", f"benchmark.reference={ref}"))
    assert again["width_ratio"] == pytest.approx(first["sampled_width_ratio"])  # same samples, same seed
    assert again["reference_excess"] <= 0  # sampled states lie inside the sound sets
    assert "reference" in again["steps"][0]
    wide = {
        "steps": [
            {"lo": [x - 1 for x in s["sampled"]["lo"]], "hi": [x + 1 for x in s["sampled"]["hi"]]}
            for s in first["steps"]
        ]
    }
    ref.write_text(json.dumps(wide))
    loose = run(bench_cfg("benchmark=quadrotor_30", "reach=lp", "benchmark.steps=3", f"benchmark.reference={ref}"))
    assert max(loose["width_ratio"]) < 1 and loose["reference_excess"] > 0  # the reference is no inner estimate


@pytest.mark.parametrize("bad", [{"steps": [{"lo": [0.0], "hi": [1.0]}] * 3}, {"steps": []}, {"nope": 1}])
def test_malformed_reference_is_a_config_error(tmp_path: Path, bad):
    ref = tmp_path / "ref.json"
    ref.write_text(json.dumps(bad))
    with pytest.raises(ConfigError, match=re.escape("benchmark.reference")):
        run(bench_cfg("benchmark=quadrotor_30", "reach=lp", "benchmark.steps=3", f"benchmark.reference={ref}"))


@pytest.mark.slow
@pytest.mark.parametrize("benchmark", SCALING)
def test_scaling_benchmarks_are_sound(benchmark):
    record = run(bench_cfg(f"benchmark={benchmark}", "reach=lp", "benchmark.steps=30", "memory=false"))
    assert record["sound"] is True and len(record["steps"]) == 30


def test_a_long_run_shows_its_progress_on_stderr(capsys):
    run(bench_cfg("benchmark=double_integrator", "reach=lp", "progress_every=0"))
    err = capsys.readouterr().err
    steps = bench_cfg("benchmark=double_integrator").benchmark.steps
    assert f"bench: run 1/1, step 1/{steps}," in err and f"step {steps}/{steps}," in err
    assert "checking 400 simulated trajectories" in err
    run(bench_cfg("benchmark=double_integrator", "reach=lp", "progress_every=1000"))
    assert "bench:" not in capsys.readouterr().err  # a short run stays quiet


@pytest.mark.parametrize("bad", ["-1", "abc"])
def test_bad_progress_every_is_a_config_error(bad):
    with pytest.raises(ConfigError, match="progress_every"):
        run(bench_cfg("benchmark=double_integrator", f"progress_every={bad}"))


PROBE_BLAS = """
import json, sys, threadpoolctl
import nnltl.problem.plant
from nnltl.reach.bench import run
from tests.reach.test_bench import bench_cfg

during, real = [], nnltl.problem.plant.LinearSystem.simulate
def spy(*args, **kwargs):  # the bench's own simulation, after its reach passes: numpy's and scipy's BLAS loaded
    during.append([p["num_threads"] for p in threadpoolctl.threadpool_info()  # numpy's and scipy's (scs ships a
                   if p["user_api"] == "blas" and ("numpy" in p["filepath"] or "scipy" in p["filepath"])])  # 1-thread one)
    return real(*args, **kwargs)
nnltl.problem.plant.LinearSystem.simulate = spy
record = run(bench_cfg("benchmark=double_integrator", "reach=lp", "memory=false", *sys.argv[1:]))
after = [p["num_threads"] for p in threadpoolctl.threadpool_info() if "numpy" in p["filepath"]]
print(json.dumps([during, after, record.get("blas_threads")]))
"""


def test_the_bench_runs_with_the_blas_threads_of_a_run_and_puts_them_back():
    """The bench applies blas_threads as python -m nnltl does (it ran with one thread per core, 4-6x slower on
    the 4x256 weight-decay benchmark of a loaded 2-core machine); the caller's limit is back after it."""

    def probe(*overrides: str) -> list:
        proc = subprocess.run(
            [sys.executable, "-c", PROBE_BLAS, *overrides],
            capture_output=True,
            text=True,
            cwd=PROJECT_ROOT,
            env={**os.environ, "OPENBLAS_NUM_THREADS": "2"},
            check=True,
        )
        return json.loads(proc.stdout.strip().splitlines()[-1])

    (during,), after, setting = probe()
    assert during and set(during) == {1} and setting == 1  # every BLAS loaded by then: the default of runs
    assert after == [2]
    (during,), _, setting = probe("blas_threads=null")
    assert set(during) == {2} and setting is None  # the environment's, untouched
    with pytest.raises(ConfigError, match="blas_threads must be an integer >= 1 or null, got 0"):
        run(bench_cfg("benchmark=double_integrator", "blas_threads=0"))


SOLVER_GAVE_UP = "SDP solver LOWRANK failed: LinAlgError: Cholesky factorisation failed (LAPACK info 3)"


def fail_at_step_2(monkeypatch, backend_class, from_call=1):
    """backend_class.reach from its `from_call`-th call on: R_1 as before, then a ReachFailure at step 2."""
    original, calls = backend_class.reach, []

    def reach(self, system, controller, initial_set, t0=0):
        calls.append(1)
        sets = original(self, system, controller, initial_set, t0)
        if len(calls) < from_call:
            yield from sets
            return
        yield next(sets)
        raise ReachFailure(SOLVER_GAVE_UP)

    monkeypatch.setattr(backend_class, "reach", reach)


def run_cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """python -m nnltl.reach.bench in this process: (exit code, stdout, stderr)."""
    monkeypatch.setenv("HYDRA_FULL_ERROR", "0")  # hydra_command sets it to 1 for Hydra; restored afterwards
    monkeypatch.setattr(sys, "argv", ["bench", *args])
    with pytest.raises(SystemExit) as exit_info:
        cli()
    out = capsys.readouterr()
    return exit_info.value.code, out.out, out.err


def test_a_failed_reach_computation_is_one_line_a_record_and_its_own_exit_code(monkeypatch, capsys, tmp_path):
    """reach=sdp whose solver gives up at step 2. Before: the ReachFailure left the command (a traceback, exit 1,
    no bench.json)."""
    fail_at_step_2(monkeypatch, SDPReach)
    code, out, err = run_cli(
        monkeypatch,
        capsys,
        "benchmark=double_integrator",
        "reach=sdp",
        "reach.workers=1",
        "runs=2",
        "samples=50",
        f"hydra.run.dir={tmp_path}",
    )
    assert code == FAILED_EXIT != 2
    assert err.strip().splitlines() == [f"bench: reach failed in run 1 of 2 at step 2: {SOLVER_GAVE_UP}"]
    record = json.loads((tmp_path / "bench.json").read_text())
    assert record["failed"] == {"pass": "run 1 of 2", "step": 2, "reason": SOLVER_GAVE_UP}
    assert [s["t"] for s in record["steps"]] == [1] and len(record["width_ratio"]) == len(record["step_seconds"]) == 1
    assert record["seconds"] is None and record["peak_mib"] is None and record["sound"] is True
    assert "| double_integrator | sdp | - | failed at step 2 |" in out


def test_run_raises_the_failure_with_the_record_up_to_it(monkeypatch):
    fail_at_step_2(monkeypatch, IntervalReach, from_call=3)  # the two timed runs complete, the memory pass fails
    with pytest.raises(BenchFailure, match=r"^reach failed in the memory pass at step 2: ") as failure:
        run(bench_cfg("benchmark=double_integrator", "reach=interval", "runs=2"))
    record = failure.value.record
    assert record["failed"]["pass"] == "the memory pass" and record["peak_mib"] is None
    assert record["seconds"] > 0 and len(record["error"]) == bench_cfg("benchmark=double_integrator").benchmark.steps
    assert markdown_row(record).startswith(f"| double_integrator | interval | {record['seconds']:.4f} | ")


def test_a_sweep_runs_every_job_and_exits_with_the_failure(monkeypatch, capsys, tmp_path):
    fail_at_step_2(monkeypatch, IntervalReach)
    code, _out, err = run_cli(
        monkeypatch,
        capsys,
        "-m",
        "benchmark=double_integrator",
        "reach=interval,lp",
        "runs=1",
        "samples=50",
        "memory=false",
        f"hydra.sweep.dir={tmp_path}",
    )
    assert code == FAILED_EXIT and err.count("bench: reach failed in run 1 of 1 at step 2") == 1
    first, second = (json.loads((tmp_path / str(k) / "bench.json").read_text()) for k in (0, 1))
    assert first["backend"] == "interval" and first["failed"]["step"] == 2
    assert second["backend"] == "lp" and "failed" not in second and second["sound"]
