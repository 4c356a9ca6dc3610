"""The base of the compositions' settings (config group `composition`); each composition declares its own
(plugins/composition/settings.py). Light: imported before a config is composed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from nnltl.config.settings import StageSettings


@dataclass(frozen=True)
class CompositionSettings(StageSettings):
    """Base of the compositions' settings (config group `composition`)."""

    group: ClassVar[str] = "composition"
