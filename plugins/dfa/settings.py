"""The DFA builders' settings (conf/dfa/), declared once; light (imported before a config is composed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from nnltl.config.settings import StageSettings, register, setting
from nnltl.errors import ConfigError


@dataclass(frozen=True)
class DFASettings(StageSettings):
    """Base of the DFA builders' settings (config group `dfa`)."""

    group: ClassVar[str] = "dfa"


@dataclass(frozen=True)
class MonaSettings(DFASettings):
    """dfa=mona."""

    mona_binary: str = setting("mona", help="the MONA program: a name on PATH, or an absolute path")
    timeout_s: float = setting(60.0, help="seconds MONA may take on one formula before the run stops with an error")

    def check(self) -> None:
        if not self.timeout_s > 0:
            raise ConfigError(f"dfa.timeout_s must be a number of seconds > 0, got {self.timeout_s!r}")


@dataclass(frozen=True)
class ProgressionSettings(DFASettings):
    """dfa=progression."""

    max_states: int = setting(200_000, help="stop with an error beyond this many progression states")

    def check(self) -> None:
        if self.max_states < 1:
            raise ConfigError(f"dfa.max_states must be a positive integer, got {self.max_states!r}")


register("mona", MonaSettings, "nnltl_plugins.dfa.mona.MonaDFABuilder")
register("progression", ProgressionSettings, "nnltl_plugins.dfa.progression.ProgressionDFABuilder")
