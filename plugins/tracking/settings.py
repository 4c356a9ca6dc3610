"""The MLflow tracker's settings (conf/tracking/mlflow.yaml), declared once; light (no mlflow import: imported before
a config is composed)."""

from __future__ import annotations

from dataclasses import dataclass

from nnltl.config.settings import register, setting
from nnltl.errors import ConfigError
from nnltl.track.settings import TrackingSettings


@dataclass(frozen=True)
class MLflowSettings(TrackingSettings):
    """tracking=mlflow."""

    uri: str | None = setting(
        None,
        link="sqlite:///${paths.mlflow_db}",
        help="the store: the embedded SQLite file "
        "(default `<working dir>/outputs/mlflow.db`, see `paths`), or a server, e.g. "
        "`http://host:5000`",
    )
    experiment: str = setting("nnltl", link="${name}", help="the MLflow experiment the runs go to (the run's `name`)")
    artifact_location: str | None = setting(
        None, help="`null`: beside the SQLite file (`<db dir>/mlartifacts`); with a server, the server's default"
    )
    parent_run_id: str | None = setting(
        None,
        link="${oc.env:NNLTL_PARENT_RUN_ID,null}",
        help="set for every sweep job by the sweep callback (nests the run)",
    )
    http_timeout: int = setting(10, help="seconds per request to a tracking server")
    http_retries: int = setting(
        0, help="retries of a failed request (a dead server is reported at once, not after minutes)"
    )
    worker: bool = setting(
        True,
        help="single runs: track in another process beside the run (mlflow's import, the "
        "store, the run opened off its critical path)",
    )
    service_idle_s: float = setting(
        900.0,
        link="${oc.decode:${oc.env:NNLTL_TRACKING_SERVICE_IDLE_S,900}}",
        help="`worker`: that process is a tracking service shared by later runs (mlflow "
        "imported and the store opened once), ending after this many idle seconds (default "
        "900, or the environment's `NNLTL_TRACKING_SERVICE_IDLE_S`); 0: a forked tracker per run",
    )
    service_dir: str | None = setting(
        None,
        help="the service's socket, lock and log (mode 0700); `null`: "
        "`$XDG_RUNTIME_DIR/nnltl`, else `<tmp>/nnltl-<uid>`",
    )

    def check(self) -> None:
        if not self.service_idle_s >= 0:
            raise ConfigError(f"tracking.service_idle_s must be a number of seconds >= 0, got {self.service_idle_s!r}")
        if not self.uri:
            raise ConfigError(
                "tracking.uri is not set: give a store (sqlite:///DIR/mlflow.db; by default "
                "sqlite:///${paths.mlflow_db}) or a server (http://host:5000)"
            )


register("mlflow", MLflowSettings, "nnltl_plugins.tracking.mlflow_tracker.MLflowTracker")
