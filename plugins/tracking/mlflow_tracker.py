"""MLflow tracker (`tracking=mlflow`): one MLflow run per nnltl run, nested under a sweep's parent run.

mlflow is imported lazily (it costs over a second), and through MlflowClient only: no fluent
"active run" state, so jobs that share a process (Hydra's basic launcher) cannot interfere.
A tracking failure (unreachable server, unwritable store) never stops a run: it is reported in
one line and the tracker turns itself off; result.json is written as usual.
"""

from __future__ import annotations

import importlib
import json
import logging
import subprocess
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from nnltl.config.environment import scoped_environment
from nnltl.config.paths import PROJECT_ROOT
from nnltl.config.settings import Configured
from nnltl.track.tracker import Tracker
from nnltl_plugins.tracking.settings import MLflowSettings

log = logging.getLogger("nnltl.track.tracker")
BATCH = 100  # MLflow's limit of params (and tags) per log_batch request
# A new experiment's kind, as MLflow's UI sets it when one picks "Machine learning" as the experiment's type (its
# runs pages, not its GenAI pages; MLflow 3.18's UI chooses those by its sidebar switch or the URL: docs/dashboard.md)
# and a shared view of its runs table with the verdict, why and formula columns: the runs page's URL with
# `viewStateShareKey=nnltl` opens it (MLflow's UI takes a table's columns from no other setting)
VIEW = {
    "selectedColumns": ["params.`verdict`", "params.`why`", "params.`spec.formula`", "metrics.`seconds_total`"],
    "columnOrder": [
        "0",
        "attributes.`Run Name`",
        "params.`verdict`",
        "params.`why`",
        "params.`spec.formula`",
        "metrics.`seconds_total`",
        "runDateAndNestInfo",
        "duration",
    ],
    "columnWidths": {"attributes.`Run Name`": 420, "params.`spec.formula`": 220},
    "orderByKey": "attributes.start_time",
    "orderByAsc": False,
}
EXPERIMENT_TAGS = {
    "mlflow.experimentKind": "custom_model_development",
    "mlflow.sharedViewState.nnltl": json.dumps(VIEW),
}


class MLflowTracker(Configured, Tracker):
    """Params, metrics, tags and artifacts of one run in an MLflow tracking store."""

    name = "mlflow"
    requires = ("mlflow",)
    # environment variables mlflow reads (credentials, its settings, artifact stores, proxies): a tracking
    # service serves only runs that set them alike (nnltl.track.service)
    service_env = (
        "MLFLOW_",
        "DATABRICKS_",
        "AWS_",
        "AZURE_",
        "GOOGLE_",
        "HTTP_PROXY",
        "HTTPS_PROXY",
        "NO_PROXY",
        "REQUESTS_CA_BUNDLE",
        "SSL_CERT_",
        "CURL_CA_BUNDLE",
    )

    Settings = MLflowSettings

    def __init__(self, *args: Any, **values: Any) -> None:
        super().__init__(*args, **values)
        self.artifact_location = self.config.artifact_location or _default_artifacts(self.config.uri)

    @property
    def worker(self) -> bool:
        """tracking.worker: track in another process where the app can (nnltl.run.app.tracker_in_worker)."""
        return self.config.worker

    @property
    def service_idle_s(self) -> float:
        """tracking.service_idle_s: > 0, that process is a tracking service, kept this long idle (nnltl.track.worker)."""
        return self.config.service_idle_s

    @property
    def service_dir(self) -> str | None:
        """tracking.service_dir (nnltl.track.worker)."""
        return self.config.service_dir
        self.run_id: str | None = None
        self._client = None

    @staticmethod
    def preload() -> None:
        """Import mlflow (over a second) before the run's clock starts (nnltl.config.stages.preload_stages)."""
        importlib.import_module("mlflow")

    def store_identity(self) -> tuple[str, Any] | None:
        """An SQLite store's URI and its database file's (device, inode), None while the file does not exist: a
        tracking service has mlflow's connections open on the file it found, so it must not serve a run once the
        file was deleted or replaced (nnltl.track.service)."""
        if not self.config.uri.startswith("sqlite:///"):
            return None
        try:
            info = Path(self.config.uri.removeprefix("sqlite:///")).stat()
        except FileNotFoundError:
            return self.config.uri, None
        return self.config.uri, (info.st_dev, info.st_ino)

    def start(self, run_name: str, tags: Mapping[str, str]) -> None:
        try:
            from mlflow import MlflowClient

            if self.config.uri.startswith("sqlite:///"):
                Path(self.config.uri.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
            client = MlflowClient(tracking_uri=self.config.uri)
            all_tags = {**tags, **_git_tags()}
            if self.config.parent_run_id:
                all_tags["mlflow.parentRunId"] = self.config.parent_run_id
            with self._http_settings():
                found = client.get_experiment_by_name(self.config.experiment)
                experiment_id = (
                    found.experiment_id
                    if found
                    else client.create_experiment(
                        self.config.experiment, artifact_location=self.artifact_location, tags=EXPERIMENT_TAGS
                    )
                )
                self.run_id = client.create_run(experiment_id, tags=all_tags, run_name=run_name).info.run_id
            self._client = client
        except Exception as exc:  # noqa: BLE001 - any tracking failure must leave the run alone
            self._off("open a run", exc)

    def resume(self, run_id: str) -> None:
        try:
            from mlflow import MlflowClient

            client = MlflowClient(tracking_uri=self.config.uri)
            with self._http_settings():
                self.run_id = client.get_run(run_id).info.run_id
            self._client = client
        except Exception as exc:  # noqa: BLE001 - any tracking failure must leave the run alone
            self._off("resume the run", exc)

    def log_params(self, params: Mapping[str, Any]) -> None:
        def send(client) -> None:
            from mlflow.entities import Param

            items = [Param(str(k), json.dumps(v) if isinstance(v, (list, dict)) else str(v)) for k, v in params.items()]
            for i in range(0, len(items), BATCH):
                client.log_batch(self.run_id, params=items[i : i + BATCH])

        self._call("log params", send)

    def log_metrics(self, metrics: Mapping[str, float]) -> None:
        def send(client) -> None:
            from mlflow.entities import Metric

            stamp = int(time.time() * 1000)
            client.log_batch(self.run_id, metrics=[Metric(str(k), float(v), stamp, 0) for k, v in metrics.items()])

        self._call("log metrics", send)

    def set_tags(self, tags: Mapping[str, str]) -> None:
        def send(client) -> None:
            from mlflow.entities import RunTag

            client.log_batch(self.run_id, tags=[RunTag(str(k), str(v)) for k, v in tags.items()])

        self._call("set tags", send)

    def log_artifact(self, path: Path, folder: str | None = None) -> None:
        self._call(f"log {Path(path).name}", lambda client: client.log_artifact(self.run_id, str(path), folder or None))

    def log_dict(self, data: Mapping[str, Any], name: str) -> None:
        self._call(f"log {name}", lambda client: client.log_dict(self.run_id, dict(data), name))

    def finish(self, status: str) -> None:
        self._call("close the run", lambda client: client.set_terminated(self.run_id, status))

    def _call(self, action: str, send: Callable[[Any], None]) -> None:
        """send(client) while tracking is on; a failure turns it off."""
        if self._client is None:
            return
        try:
            with self._http_settings():
                send(self._client)
        except Exception as exc:  # noqa: BLE001 - any tracking failure must leave the run alone
            self._off(action, exc)

    @contextmanager
    def _http_settings(self) -> Iterator[None]:
        """This tracker's HTTP timeout and retries, for one call to the tracking store.

        MLflow reads them from the environment at every request and has no per-client setting, so
        they are set for the duration of the call and the previous values are put back after it.
        """
        with scoped_environment(
            {
                "MLFLOW_HTTP_REQUEST_TIMEOUT": str(self.config.http_timeout),
                "MLFLOW_HTTP_REQUEST_MAX_RETRIES": str(self.config.http_retries),
            }
        ):
            yield

    def _off(self, action: str, exc: Exception) -> None:
        """Report a tracking failure in one line and stop tracking this run."""
        lines = str(exc).strip().splitlines()
        log.warning(
            "MLflow tracking off: cannot %s at %s: %s: %s",
            action,
            self.config.uri,
            type(exc).__name__,
            lines[0][:300] if lines else "",
        )
        self._client = None


def _default_artifacts(uri: str) -> str | None:
    """Artifacts of an SQLite store go beside its database file; a server chooses its own."""
    if uri.startswith("sqlite:///"):
        return (Path(uri.removeprefix("sqlite:///")).resolve().parent / "mlartifacts").as_uri()
    return None


def _git_tags() -> dict[str, str]:
    """The project's git commit (and whether the checkout had uncommitted changes), read at every run's start:
    a process that outlives a commit (the tracking service, a long sweep) must not tag later runs with the old one."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(PROJECT_ROOT), *args], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": "unknown"}
    return {"git_commit": commit, "git_dirty": str(dirty).lower(), "mlflow.source.git.commit": commit}
