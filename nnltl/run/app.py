"""Hydra entry point: `python -m nnltl +experiment=NAME [overrides]`.

Exit codes: 0 for a verdict (verified or not_verified), 2 for bad input (one-line error, no
traceback unless `debug=true`), 3 when Monte-Carlo validation contradicts a verified verdict,
4 for an internal error (a bug: traceback in the log and in result.json), 130 for a run stopped by
Ctrl-C or SIGTERM. In a multirun no job exits: a failed job is a FAILED run with verdict `error`, and
the sweep goes on; Ctrl-C or SIGTERM stops the whole sweep (SweepStopped), exit 130.

Bad input includes what Hydra rejects before a run exists (an unknown experiment, option or key,
an override its grammar cannot parse: no run directory, so no result.json), a run directory that
cannot be written (checked before the work), and a result.json that cannot be written at the end
(the verdict is printed, then the error; result.json is written whole or not at all). Figures that
fail are a warning: the run keeps its verdict and exit code. docs/bad_input.md lists the answers.
"""

from __future__ import annotations

import functools
import importlib
import logging
import multiprocessing
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from types import FrameType
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from nnltl.checks import flag
from nnltl.compose.composition import random_stream
from nnltl.compose.record import RunRecord, Verdict
from nnltl.config.environment import blas_threads
from nnltl.config.paths import CONF_DIR
from nnltl.config.settings import register_schemas
from nnltl.config.stages import instantiate_stage, preload_stages, shadowed_configs
from nnltl.errors import NNLTLError, config_error_line, hydra_command, unwritable
from nnltl.figures.style import style_from_config
from nnltl.figures.worker import FigureWorker
from nnltl.run.orchestrator import RunInterrupted, RunResult, WarningRecorder, check_numbers, run, run_record
from nnltl.run.results import STAGE_GROUPS, format_summary, write_result
from nnltl.run.run_names import closing_params, closing_tags, run_name
from nnltl.track.service import figure_service
from nnltl.track.tracker import Tracker
from nnltl.track.worker import worker_for

log = logging.getLogger("nnltl")
INTERRUPTED = 130  # the exit code of a run stopped by Ctrl-C or SIGTERM (128 + SIGINT, as shells report it)


def execute(cfg: DictConfig, run_dir: Path) -> tuple[int, dict[str, Any]]:
    """Run, write result.json into run_dir, report to the tracker; return (exit code, summary).

    The tracker runs in another process when it can (tracker_in_worker): the tracking service, or a forked
    child that imports its library and opens its run while this process imports the stages and runs. The
    figures are drawn in another process beside validation (plots.worker): the tracking service when the
    tracker runs there, else a forked child; matplotlib is imported there, never here."""
    start = time.perf_counter()
    tracker: Tracker | None = None
    blas = ExitStack()
    worker = cfg.plots.get("worker", True)
    figures: FigureWorker | None = None
    try:
        flag("plots.worker", worker)
        check_numbers(cfg)  # before plots.enabled and the other settings are read here (run checks them again)
        # resolved here: a broken interpolation in what the figures read is bad input
        figures = FigureWorker(functools.partial(draw_figures, figure_config(cfg), run_dir.absolute()), worker is True)
        style_from_config(cfg.plots)  # a bad style setting is bad input now, not a figure failure later
        blas.enter_context(blas_threads(cfg.get("blas_threads")))  # before the figure process forks: it inherits it
        tracker = instantiate_stage(cfg.tracking, "tracking")
        in_worker = tracker_in_worker(tracker)
        if cfg.plots.enabled:  # the figure process (or service) imports matplotlib while this one searches
            figures.prepare(
                functools.partial(importlib.import_module, "nnltl.figures.plots"),
                figure_service(tracker) if in_worker and worker is True else None,
            )
        if in_worker:  # before the imports below, so that a forked tracker's own (mlflow) overlap them; a sweep's
            # jobs share their process: no tracker process forked per job
            tracker = worker_for(tracker, fork=not _multirun())
            tracking_seconds = _open_run(cfg, tracker)
        startup = preload_stages(cfg, tuple(g for g in STAGE_GROUPS if g != "tracking" or not in_worker))
        # the one-time imports are timings.startup, not part of timings.total (which has the fork)
        start = time.perf_counter() - (tracking_seconds if in_worker else 0.0)
        if not in_worker:
            tracking_seconds = _open_run(cfg, tracker)
        result = run(cfg, figures.start if cfg.plots.enabled else None)
        result.timings["tracking"] = tracking_seconds
        summary_plots: list[str] = []
        if cfg.plots.enabled:
            tick = time.perf_counter()
            with WarningRecorder() as recorder:  # figures that failed: a warning in result.json, the verdict kept
                summary_plots, result.timings["plots"] = figures.finish()
            result.warnings += recorder.messages
            result.timings["plots_wait"] = time.perf_counter() - tick
        result.timings["total"] = time.perf_counter() - start
        result.timings["startup"] = startup
        record = run_record(result, cfg.get("name"), int(cfg.seed), summary_plots)
        code = 3 if record.verdict is Verdict.ERROR else 0
    except (RunInterrupted, KeyboardInterrupt) as exc:  # Ctrl-C or SIGTERM: keep what was done, say so
        record = RunRecord.failed(cfg.get("name"), "interrupted")
        record.reason = "interrupted"
        if isinstance(exc, RunInterrupted):
            record.attempts, record.timings, record.warnings = exc.attempts, exc.timings, exc.warnings
        record.timings["total"] = time.perf_counter() - start
        code = INTERRUPTED
    except (NNLTLError, OmegaConfBaseException) as exc:  # an OmegaConf error here: e.g. a broken ${...} interpolation
        if cfg.get("debug", False):
            raise
        record = RunRecord.failed(cfg.get("name"), str(exc) if isinstance(exc, NNLTLError) else config_error_line(exc))
        code = 2
    except Exception as exc:  # a bug: recorded as a failed run (a sweep goes on), then reported
        if cfg.get("debug", False):
            raise
        log.exception("internal error")
        record = RunRecord.failed(
            cfg.get("name"), f"internal error: {type(exc).__name__}: {exc}", traceback.format_exc()
        )
        code = 4
    finally:
        if figures is not None:
            figures.stop()
        blas.close()
    summary = record.to_dict()
    path: Path | None = run_dir / "result.json"
    try:
        write_result(run_dir, summary)
    except OSError as exc:  # main checked the run dir before the work: it went away or filled up since
        summary["write_error"] = f"cannot write {path}: {exc.strerror or exc}"
        code, path = code or 2, None
    if tracker is not None:
        tracker.set_tags(closing_tags(run_name(cfg), record))  # the verdict: a tag, first in the run's name
        tracker.log_params(closing_params(record))  # ... and a param (verdict, why), a runs-table column
        tracker.log_metrics(record.metrics())
        if path is not None:
            tracker.log_artifact(path)
        if record.dfa is not None:
            tracker.log_dict(record.dfa.to_dict(), "dfa.json")
        for plot in record.plots:
            tracker.log_artifact(run_dir / plot, str(Path(plot).parent))
        tracker.finish("FINISHED" if code == 0 else "KILLED" if code == INTERRUPTED else "FAILED")
    return code, summary


def tracker_in_worker(tracker: Tracker) -> bool:
    """True when the tracker is to run in another process (nnltl.track.worker): it asks for it (`worker`:
    tracking.worker), the platform forks, no module the tracker needs is imported yet (a fork would share its
    open store), and this is a single run or a sweep's job with a tracking service to serve it
    (`service_idle_s` > 0): a sweep's jobs share their process, which then never imports the tracker's
    library; without a service they track in it (nnltl.track.worker, fork=False)."""
    return (
        tracker.worker is True
        and "fork" in multiprocessing.get_all_start_methods()
        and (not _multirun() or tracker.service_idle_s > 0)
        and not any(m in sys.modules for m in tracker.requires)
    )


def _multirun() -> bool:
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def _open_run(cfg: DictConfig, tracker: Tracker) -> float:
    """Open the tracked run and log the flattened config; the seconds it took this process."""
    tick = time.perf_counter()
    tracker.start(run_name(cfg), _tags(cfg))
    tracker.log_params(_flat(OmegaConf.to_container(cfg, resolve=True)))
    return time.perf_counter() - tick


def figure_config(cfg: DictConfig) -> DictConfig:
    """What drawing a run's figures reads of its config (plots, seed, blas_threads), resolved: a figure service
    gets it pickled, without the run's Hydra context."""
    return OmegaConf.create(
        {
            "plots": OmegaConf.to_container(cfg.plots, resolve=True),
            "seed": int(cfg.seed),
            "blas_threads": cfg.get("blas_threads"),
        }
    )


def draw_figures(cfg: DictConfig, run_dir: Path, result: RunResult) -> list[str]:
    """write_plots with the run's BLAS threads (a figure service's process is not the run's)."""
    with blas_threads(cfg.get("blas_threads")):
        return write_plots(cfg, result, run_dir)


def write_plots(cfg: DictConfig, result: RunResult, run_dir: Path) -> list[str]:
    """The figures the run's composition draws (its attempts, its strategy, the DFA), up to plots.max_edges
    attempts; paths relative to run_dir."""
    out_dir = run_dir / "plots"
    out_dir.mkdir(exist_ok=True)
    return result.composition.figures(
        result.problem,
        result.automaton,
        result.outcome,
        out_dir,
        random_stream(int(cfg.seed), "plots"),
        style_from_config(cfg.plots),
        int(cfg.plots.max_edges),
        int(cfg.plots.trajectories),
    )


def _tags(cfg: DictConfig) -> dict[str, str]:
    """Run tags: the experiment name and the `_target_` of each backend stage."""
    tags = {"experiment": str(cfg.get("name", ""))}
    for stage in ("dfa", "reach", "search"):
        node = cfg.get(stage)
        tags[f"backend.{stage}"] = str(node.get("_target_", "")) if isinstance(node, DictConfig) else ""
    return tags


def _flat(tree: object, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    if isinstance(tree, dict):
        for k, v in tree.items():
            out.update(_flat(v, f"{prefix}{k}."))
    else:
        out[prefix[:-1]] = tree
    return out


def report(code: int, summary: dict[str, Any], run_dir: Path) -> None:
    """Print a run's outcome: its error line, or its summary; then where result.json is, or why it is not."""
    failed = code in (2, 4, INTERRUPTED) and summary["verdict"] == "error"
    for warning in summary.get("warnings", []):
        print(f"warning: {warning}", file=sys.stderr)
    if failed:
        print(f"error: {summary['error']}", file=sys.stderr)
    else:
        print(format_summary(RunRecord.from_dict(summary)))
    if "write_error" in summary:
        sys.stdout.flush()
        print(f"error: {summary['write_error']}", file=sys.stderr)
    elif not failed:
        print(f"result: {run_dir / 'result.json'}")


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    if not multirun or HydraConfig.get().job.num == 0:  # a sweep says it once
        for line in shadowed_configs():
            print(f"warning: {line}", file=sys.stderr)
    reason = unwritable(run_dir)
    if reason is not None:  # before the work: no result.json can be written
        error = f"cannot write the run directory {run_dir} ({reason}): set hydra.run.dir to a writable directory"
        code, summary = 2, {"verdict": "error", "error": error, "name": cfg.get("name")}
    else:
        try:
            with stop_on_sigterm():
                code, summary = execute(cfg, run_dir)
        except Exception as exc:  # debug=true (it asks for the traceback), or a tracker failing after result.json
            if multirun:
                raise
            traceback.print_exc()
            sys.exit(2 if isinstance(exc, (NNLTLError, OmegaConfBaseException)) else 4)
    report(code, summary, run_dir)
    if code == INTERRUPTED and multirun:  # the signal stops the sweep, not only this job
        raise SweepStopped
    if code and not multirun:
        sys.stdout.flush()
        sys.exit(code)


class SweepStopped(KeyboardInterrupt):
    """Raised by a sweep's job stopped by Ctrl-C or SIGTERM (its result.json written, its error printed): the
    launcher starts no further job, the sweep's callback summarises the jobs run, and the command exits 130."""


class RunLogFile(logging.FileHandler):
    """The run's log file (hydra.job_logging): a file that cannot be written (a full disk) is one warning on
    stderr, and the log goes on on the console only, instead of a traceback per logged line."""

    failed = False

    def emit(self, record: logging.LogRecord) -> None:
        if not self.failed:
            super().emit(record)

    def handleError(self, record: logging.LogRecord) -> None:
        exc = sys.exc_info()[1]
        if not isinstance(exc, OSError):
            super().handleError(record)
            return
        self.failed = True
        print(
            f"warning: cannot write the log file {self.baseFilename} ({exc.strerror or exc}): "
            "the run logs to the console only",
            file=sys.stderr,
        )


@contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """SIGTERM (a cluster scheduler's stop) ends the run as Ctrl-C does: as an interrupted run, not a kill."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def cli() -> None:
    """`python -m nnltl`: main through hydra_command, so that what Hydra rejects (an unknown option or
    key, an override it cannot parse) is one line and exit 2 too (HYDRA_FULL_ERROR=1 set by the user: Hydra's
    own report)."""
    if any(arg in ("--help", "-h") for arg in sys.argv[1:]):
        from nnltl.run.help import help_text

        print(help_text(CONF_DIR))
        return
    if not any(arg.startswith(("+experiment=", "experiment=")) or arg.startswith("--") for arg in sys.argv[1:]):
        print(
            "nnltl: no +experiment=NAME given, running the paper example (python -m nnltl --help lists the experiments)",
            file=sys.stderr,
        )
    register_schemas()
    try:
        with stop_on_sigterm():  # between a sweep's jobs too
            hydra_command(main)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM outside a run (a stopped sweep job has printed its line)
        if not isinstance(exc, SweepStopped):
            print("error: interrupted", file=sys.stderr)
        sys.exit(INTERRUPTED)
    except (
        OSError,
        ValueError,
    ) as exc:  # Hydra could not make or write the run directory (the run answers its own errors)
        cause = exc if isinstance(exc, OSError) else exc.__cause__  # ValueError: logging could not open the log file
        if not isinstance(cause, OSError):
            raise
        print(
            f"error: cannot write {cause.filename} ({cause.strerror}): set hydra.run.dir (with -m: hydra.sweep.dir) "
            "to a writable directory",
            file=sys.stderr,
        )
        sys.exit(2)
