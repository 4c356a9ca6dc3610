"""The trackers' settings base and the no-op tracker's (conf/tracking/none.yaml: none), declared once; light
(imported before a config is composed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from nnltl.config.settings import StageSettings, register


@dataclass(frozen=True)
class TrackingSettings(StageSettings):
    """Base of the trackers' settings (config group `tracking`)."""

    group: ClassVar[str] = "tracking"


@dataclass(frozen=True)
class NoOpSettings(TrackingSettings):
    """tracking=none."""


register("none", NoOpSettings, "nnltl.track.tracker.NoOpTracker")
