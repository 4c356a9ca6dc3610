"""The compositions' settings (conf/composition/time.yaml, event.yaml), declared once; light (imported before a config
is composed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from nnltl.compose.settings import CompositionSettings
from nnltl.config.settings import register, setting
from nnltl.errors import ConfigError

RULES = ("settle", "strict")  # nnltl.compose.edge_rule.EdgeRule's values (checked against it by the tests)


@dataclass(frozen=True)
class TimeSettings(CompositionSettings):
    """composition=time: the `search` stage (built by the composition, so only when it runs) and the edge rule."""

    recursive: ClassVar[bool] = False  # the search node is built by the composition, with its own one-line errors

    search: Any = setting(
        None, link="${search}", help="the search strategy over the unfolded DFA: search=dfs, bfs or exhaustive"
    )
    rule: str = setting(
        "settle", link="${verify.rule}", help="the edge rule (the run's `verify.rule`): settle or strict"
    )

    def check(self) -> None:
        if self.search is None:
            raise ConfigError("composition=time needs a search stage: choose one with search=NAME")
        if self.rule not in RULES:
            raise ConfigError(f"verify.rule must be one of {', '.join(RULES)}, got {self.rule!r}")


@dataclass(frozen=True)
class EventSettings(CompositionSettings):
    """composition=event."""

    horizon_cap: int = setting(
        link="${horizon_cap}",
        help="every trajectory must reach a good prefix of the task "
        "within this many steps in all (the run's `horizon_cap`)",
    )
    max_pieces: int = setting(8, help="above this many tube pieces in a step, the pieces of each DFA state are merged")
    max_union_pieces: int = setting(
        256, help="a merged zonotope union with more pieces is box-reduced (groups -> bounding boxes)"
    )
    max_reach_calls: int = setting(2000, help="stop the search after this many one-step reach computations (undecided)")
    refinements: int = setting(
        2,
        help="a search that fails is run again with the backend's tighter copy (`refined()`, "
        "e.g. lp with `refine_factor` times the pieces), at most this many times; 2 is the time composition's "
        "depth, which refines an edge until the backend has nothing tighter (lp's defaults: 16 -> 64 -> 256 pieces)",
    )

    def check(self) -> None:
        for key in ("horizon_cap", "max_pieces", "max_union_pieces", "max_reach_calls"):
            if getattr(self, key) < 1:
                raise ConfigError(f"composition.{key} must be a positive integer, got {getattr(self, key)!r}")
        if self.refinements < 0:
            raise ConfigError(f"composition.refinements must be a non-negative integer, got {self.refinements!r}")


register("time", TimeSettings, "nnltl_plugins.composition.time.TimeTriggered")
register("event", EventSettings, "nnltl_plugins.composition.event.EventTriggered")
