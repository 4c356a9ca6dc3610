"""The Tracker interface (params, metrics, artifacts) and the no-op tracker (`tracking=none`)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from nnltl.config.settings import Configured
from nnltl.stage import Stage
from nnltl.track.settings import NoOpSettings


class Tracker(Stage, ABC):
    """Receives what a run produced, in this order: start (or resume), log_params, then any of log_metrics,
    set_tags, log_artifact and log_dict, then finish. A tracker never raises into the run: a failing store is
    one warning, and the tracker turns itself off."""

    name = "abstract"
    run_id: str | None = None  # the open run's id, when the tracker has one (a sweep's parent run)
    service_env: tuple[str, ...] = ()  # prefixes of the environment variables it reads (in a tracking service's key)
    worker: bool = (
        False  # track in another process beside the run where the command can (nnltl.run.app.tracker_in_worker)
    )
    service_idle_s: float = 0.0  # > 0: that process is a tracking service shared by later runs, ending this long idle
    service_dir: str | Path | None = (
        None  # the tracking service's folder (None: the default, nnltl.track.service.default_dir)
    )

    def store_identity(self) -> tuple[str, Any] | None:
        """(store name, what identifies its current content) for a store that a long-lived process keeps open,
        such as a database file: a tracking service serves a run only while that identity is the one it opened."""
        return None

    @abstractmethod
    def start(self, run_name: str, tags: Mapping[str, str]) -> None:
        """Open a run."""

    def resume(self, run_id: str) -> None:
        """Go on with the open run `run_id`, which another process opened (a tracking service that ended before
        the run did): the calls that follow complete and close it. Nothing to resume by default (a tracker
        whose runs live only in its own process)."""

    @abstractmethod
    def log_params(self, params: Mapping[str, Any]) -> None:
        """Record the flattened configuration."""

    @abstractmethod
    def log_metrics(self, metrics: Mapping[str, float]) -> None:
        """Record numeric results."""

    @abstractmethod
    def set_tags(self, tags: Mapping[str, str]) -> None:
        """Record labels of the run's outcome (its verdict), for a runs table to show and filter."""

    @abstractmethod
    def log_artifact(self, path: Path, folder: str | None = None) -> None:
        """Record a file the run wrote (under `folder` of the run's artifacts, if given)."""

    @abstractmethod
    def log_dict(self, data: Mapping[str, Any], name: str) -> None:
        """Record a JSON-serialisable mapping as the artifact file `name`."""

    @abstractmethod
    def finish(self, status: str) -> None:
        """Close the run with status 'FINISHED', 'FAILED' or 'KILLED' (an interrupted sweep)."""


class NoOpTracker(Configured, Tracker):
    """Tracks nothing; selected by `tracking=none` and used by tests."""

    name = "none"
    Settings = NoOpSettings

    def start(self, run_name: str, tags: Mapping[str, str]) -> None:
        pass

    def log_params(self, params: Mapping[str, Any]) -> None:
        pass

    def log_metrics(self, metrics: Mapping[str, float]) -> None:
        pass

    def set_tags(self, tags: Mapping[str, str]) -> None:
        pass

    def log_artifact(self, path: Path, folder: str | None = None) -> None:
        pass

    def log_dict(self, data: Mapping[str, Any], name: str) -> None:
        pass

    def finish(self, status: str) -> None:
        pass
