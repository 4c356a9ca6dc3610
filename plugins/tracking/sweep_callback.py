"""Hydra callback for sweeps (`python -m nnltl -m ...`): one parent run, a child run per job, a summary.

At the start of a multirun it opens the parent run with the sweep's tracker (none for
`tracking=none`), through the tracking service as the jobs do (nnltl.run.app.tracker_in_worker), and hands
its id to every job through the job config:
`hydra.job.env_set.NNLTL_PARENT_RUN_ID`, which Hydra sets in the job's environment wherever the
launcher runs it (this process, a subprocess, a cluster node); the tracker config reads it.
At the end it reads every job's result.json from the sweep dir, writes the summary table
(markdown + CSV) and the verdict map there, and logs them to the parent run. The summary is
written with or without tracking, and by a sweep stopped early (Ctrl-C, SIGTERM) for the jobs it ran.
A sweep that tracks through the tracking service has the service draw the verdict map (a figure session
opened at the start, so that the service imports matplotlib beside the jobs): this process never imports
matplotlib then. Without a service, and for a sweep stopped early, the map is drawn here.
"""

from __future__ import annotations

import atexit
import functools
import importlib
import logging
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from nnltl.config.stages import instantiate_stage
from nnltl.errors import NNLTLError
from nnltl.figures.worker import FigureWorker
from nnltl.run.app import tracker_in_worker
from nnltl.run.run_names import sweep_name, swept_name
from nnltl.track.service import figure_service
from nnltl.track.tracker import NoOpTracker, Tracker
from nnltl.track.worker import worker_for
from nnltl_plugins.tracking import sweep_summary

log = logging.getLogger("nnltl.sweep")
PARENT_ENV = "NNLTL_PARENT_RUN_ID"  # read by conf/tracking/mlflow.yaml: parent_run_id


class SweepCallback(Callback):
    """Parent run + summary of a Hydra multirun."""

    def __init__(self, summary: str = "summary", map_file: str = "verdict_map.png") -> None:
        self.summary = summary
        self.map_file = map_file
        self.tracker: Tracker = NoOpTracker()
        self.sweep_dir = Path(".")
        self.name = "sweep"  # the parent run's name (run_names.sweep_name)
        self.open = False
        self.map_worker: FigureWorker | None = None  # the verdict map's figure session with the tracking service

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self.sweep_dir = Path(config.hydra.sweep.dir)
        self.open = True
        atexit.register(self._close_if_interrupted)
        log.info("sweep: into %s; opening its parent run with the tracker", self.sweep_dir)
        try:
            self.tracker = instantiate_stage(config.tracking, "tracking")
        except NNLTLError as exc:
            log.warning("sweep: no parent run: %s", exc)
            return
        raw = self.tracker
        if tracker_in_worker(self.tracker):  # the tracking service opens it: this process never imports mlflow
            self.tracker = worker_for(self.tracker, fork=False)
        task = list(config.hydra.overrides.task)
        self.name = sweep_name(config)
        self.tracker.start(
            self.name,
            {
                "experiment": str(config.get("name", "")),
                "sweep": "parent",
                "sweep.dir": str(self.sweep_dir.resolve()),
                "sweep.overrides": " ".join(task),
            },
        )
        params = {"sweep.overrides": " ".join(task)}
        sweeper_params = config.hydra.sweeper.get("params")
        if sweeper_params:
            params.update({f"sweep.params.{k}": str(v) for k, v in OmegaConf.to_container(sweeper_params).items()})
        self.tracker.log_params(params)
        if getattr(self.tracker, "served", False):  # the service is up (the parent run's start started it if need be)
            self._open_map_session(raw)
        if self.tracker.run_id:
            with read_write(config.hydra), open_dict(config.hydra):
                config.hydra.overrides.hydra.append(f"++hydra.job.env_set.{PARENT_ENV}={self.tracker.run_id}")
        log.info(
            "sweep: %scomposing and launching the jobs",
            f"parent run {self.tracker.run_id} open; " if self.tracker.run_id else "",
        )

    def _open_map_session(self, tracker: Tracker) -> None:
        """A figure session with the tracker's running service for the verdict map (none: drawn here)."""
        service = figure_service(tracker)
        if service is None:
            return
        worker = FigureWorker(
            functools.partial(sweep_summary.draw_map, (self.sweep_dir / self.map_file).absolute()), fork=False
        )
        worker.prepare(functools.partial(importlib.import_module, "matplotlib.backends.backend_agg"), service)
        self.map_worker = worker if worker.served else None

    def _map(self, jobs: list[sweep_summary.Job], interrupted: bool) -> Path:
        """The verdict map, drawn by the service's figure session if there is one (a failure there is drawn again
        here, so that its error is the sweep's), else here."""
        path = self.sweep_dir / self.map_file
        worker, self.map_worker = self.map_worker, None
        if worker is not None and not interrupted:
            worker.start(jobs)
            if worker.finish()[0]:
                return path
        elif worker is not None:
            worker.stop()
        return sweep_summary.plot_map(jobs, path)

    def _close_if_interrupted(self) -> None:
        """At interpreter exit: a sweep that never reached its end (Ctrl-C, SIGTERM, an exception) summarises
        the jobs it ran and closes its parent run as KILLED, not RUNNING."""
        if not self.open:
            return
        self.open = False
        try:
            self._summarise(interrupted=True)
        except (Exception, KeyboardInterrupt) as exc:  # noqa: BLE001 - at exit: say so, and still close the parent run
            log.warning("sweep: interrupted, and its summary could not be written: %s: %s", type(exc).__name__, exc)
        self.tracker.finish("KILLED")

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        """The summary and the parent run's end. Hydra turns a callback's exception into a warning and exits 0:
        a summary that cannot be written is one line on stderr and the sweep's exit code (2 if it could not be
        written, 4 for a bug), never a silent loss."""
        self.open = False
        atexit.unregister(self._close_if_interrupted)
        try:
            status = self._summarise(interrupted=False)
        except Exception as exc:  # reported as the sweep's error, below
            self.tracker.finish("FAILED")
            print(
                f"error: the sweep summary was not written ({self.sweep_dir}): {type(exc).__name__}: {exc}",
                file=sys.stderr,
            )
            raise SystemExit(2 if isinstance(exc, OSError) else 4) from exc
        self.tracker.finish(status)

    def _summarise(self, interrupted: bool) -> str:
        """Write the summary of the jobs under the sweep dir, log it to the parent run; the parent run's status."""
        jobs = sweep_summary.collect(self.sweep_dir)
        if not jobs:
            log.warning("sweep: no job results under %s", self.sweep_dir)
            if self.map_worker is not None:
                self.map_worker.stop()
            return "KILLED" if interrupted else "FAILED"
        files = sweep_summary.write_tables(jobs, self.sweep_dir, self.summary)
        files.append(self._map(jobs, interrupted))
        counts = {v: sum(j.verdict == v for j in jobs) for v in sweep_summary.VERDICT_COLOURS}
        self.tracker.set_tags({"mlflow.runName": swept_name(self.name, counts["verified"], len(jobs))})
        self.tracker.log_metrics(
            {
                "jobs": len(jobs),
                **{f"jobs_{v}": n for v, n in counts.items()},
                "seconds_jobs_total": sum(j.timings.get("total", 0.0) for j in jobs),
            }
        )
        for path in files:
            self.tracker.log_artifact(path)
        log.info(
            "sweep: %s%d jobs (%s); summary %s",
            "interrupted after " if interrupted else "",
            len(jobs),
            ", ".join(f"{n} {v}" for v, n in counts.items() if n),
            ", ".join(str(p) for p in files),
        )
        return "KILLED" if interrupted else "FAILED" if counts["missing"] else "FINISHED"
