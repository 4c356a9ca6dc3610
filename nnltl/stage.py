"""What every stage class declares to the command (the base of the reach, search, composition, DFA and tracking
stages): the distributions and external programs it depends on, and the imports to do before a run's clock starts."""

from __future__ import annotations

from typing import Any


class Stage:
    """The class-level declarations of a stage; read from the class a config group's `_target_` names, so
    nothing is instantiated for them (nnltl.run.results.versions, nnltl.config.stages.preload_stages)."""

    requires: tuple[
        str, ...
    ] = ()  # the distributions it needs beyond the core, by pip name (their versions are recorded)

    @classmethod
    def tool_versions(cls) -> dict[str, str]:
        """The versions of the external programs it runs (not Python distributions), by name; none by default."""
        return {}

    @staticmethod
    def preload() -> None:
        """Import now what the stage would import on first use, so the time lands in the run's startup; nothing by default."""


def stage_class(target: Any) -> type[Stage] | None:
    """`target` (what a `_target_` names) when it is a Stage class; None for anything else (a system factory)."""
    return target if isinstance(target, type) and issubclass(target, Stage) else None
