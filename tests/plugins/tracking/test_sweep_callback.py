"""The sweep callback: the summary of event-triggered jobs, and a summary that cannot be written is the sweep's error."""

import functools
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.figures.worker import FigureWorker
from nnltl.track.tracker import NoOpTracker
from nnltl_plugins.tracking.sweep_callback import SweepCallback
from nnltl_plugins.tracking.sweep_summary import draw_map
from tests.figures.test_worker import ThreadService
from tests.helpers import event_run


class Closed(NoOpTracker):
    """Keeps the status the parent run was closed with."""

    status = None

    def finish(self, status: str) -> None:
        self.status = status


def callback_of(sweep_dir: Path) -> tuple[SweepCallback, object]:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=["+experiment=paper_example", "tracking=none", f"hydra.sweep.dir={sweep_dir}"],
            return_hydra_config=True,
        )
    callback = SweepCallback()
    callback.on_multirun_start(cfg)
    callback.tracker = Closed()
    return callback, cfg


@pytest.fixture(scope="module")
def event_jobs(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("jobs")
    for k, verdict in enumerate(["not_verified", "verified"]):
        event_run(root / str(k), verdict)
    return root


def test_the_summary_of_event_jobs_is_written_and_the_parent_run_finished(event_jobs, tmp_path):
    sweep = shutil.copytree(event_jobs, tmp_path / "sweep")
    callback, cfg = callback_of(sweep)
    callback.on_multirun_end(cfg)
    assert callback.tracker.status == "FINISHED"
    assert "2 jobs, 1 verified, 1 not_verified" in (sweep / "summary.md").read_text()
    assert (sweep / "verdict_map.png").read_bytes()[:4] == b"\x89PNG"


def test_the_verdict_map_is_drawn_by_the_figure_session_and_one_it_could_not_draw_is_drawn_here(
    event_jobs, tmp_path, caplog
):
    sweep = shutil.copytree(event_jobs, tmp_path / "sweep")
    callback, cfg = callback_of(sweep)
    service = ThreadService()
    callback.map_worker = FigureWorker(functools.partial(draw_map, sweep / "verdict_map.png"), fork=False)
    callback.map_worker.prepare(lambda: None, service)
    callback.on_multirun_end(cfg)
    service.threads[0].join(600)  # a bound against a hang: the session ends once it has sent the map
    assert len(service.requests) == 1 and not service.threads[0].is_alive()
    assert (sweep / "verdict_map.png").read_bytes()[:4] == b"\x89PNG" and callback.map_worker is None

    def broken(jobs):
        raise ValueError("no axes")

    again = shutil.copytree(event_jobs, tmp_path / "again")
    callback, cfg = callback_of(again)
    callback.map_worker = FigureWorker(broken, fork=False)
    callback.map_worker.prepare(lambda: None, ThreadService())
    with caplog.at_level(logging.WARNING, logger="nnltl.figures.worker"):
        callback.on_multirun_end(cfg)
    assert "figures not drawn: ValueError: no axes" in caplog.text and callback.tracker.status == "FINISHED"
    assert (again / "verdict_map.png").read_bytes()[:4] == b"\x89PNG"  # drawn again here


def test_a_summary_that_cannot_be_written_is_one_error_line_and_a_failed_exit(event_jobs, tmp_path, capsys):
    sweep = shutil.copytree(event_jobs, tmp_path / "sweep")
    (sweep / "summary.md").mkdir()  # in the table's place
    callback, cfg = callback_of(sweep)
    with pytest.raises(SystemExit) as stop:
        callback.on_multirun_end(cfg)
    assert stop.value.code == 2 and callback.tracker.status == "FAILED"
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"error: the sweep summary was not written ({sweep}): IsADirectoryError")


def test_an_event_sweep_ends_with_its_summary_and_exit_0(tmp_path):
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "-m",
            "+experiment=paper_example",
            "composition=event",
            "composition.horizon_cap=2,20",
            "seed=0",
            "tracking=none",
            "plots.enabled=false",
            "validation.samples=200",
            f"hydra.sweep.dir={sweep}",
        ],
        capture_output=True,
        text=True,
        cwd=PROJECT_ROOT,
        env={**os.environ, "HYDRA_FULL_ERROR": "1"},
    )
    assert proc.returncode == 0, proc.stderr
    assert "Callback SweepCallback" not in proc.stderr, proc.stderr
    assert "2 jobs, 1 verified, 1 not_verified" in (sweep / "summary.md").read_text()
    assert (sweep / "verdict_map.png").exists()
