"""The time-triggered composition's settings (conf/composition/time.yaml), declared once. It has none of its own:
the `search` stage and the run-level `verify.*` keys configure it. Light: imported before a config is composed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from nnltl.config.settings import StageSettings, register


@dataclass(frozen=True)
class CompositionSettings(StageSettings):
    """Base of the compositions' settings (config group `composition`)."""

    group: ClassVar[str] = "composition"


@dataclass(frozen=True)
class TimeSettings(CompositionSettings):
    """composition=time."""


register("time", TimeSettings, "nnltl.compose.composition.TimeTriggered")
