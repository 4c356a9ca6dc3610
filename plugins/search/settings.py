"""The search strategies' settings (conf/search/), declared once; light (imported before a config is composed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from nnltl.checks import integer
from nnltl.config.settings import StageSettings, register, setting
from nnltl.errors import ConfigError

MAX_DEPTH = "bound on the depth of D' where the DFA has cycles"


@dataclass(frozen=True)
class SearchSettings(StageSettings):
    """Base of the search strategies' settings (config group `search`)."""

    group: ClassVar[str] = "search"


@dataclass(frozen=True)
class DFSSettings(SearchSettings):
    """search=dfs."""

    seed: int = setting(
        0, link="${seed}", help="the random choice of the next DFA state is seeded and reproducible (the run's seed)"
    )
    max_depth: int = setting(20, help=MAX_DEPTH)

    def check(self) -> None:
        integer("search.seed", self.seed)
        integer("search.max_depth", self.max_depth, least=1)


@dataclass(frozen=True)
class BFSSettings(SearchSettings):
    """search=bfs."""

    max_depth: int = setting(20, help=MAX_DEPTH)

    def check(self) -> None:
        integer("search.max_depth", self.max_depth, least=1)


@dataclass(frozen=True)
class ExhaustiveSettings(SearchSettings):
    """search=exhaustive."""

    objective: str = setting(
        "first", help="`first`: return the first strategy found (depth-first); `shortest`: the least total horizon"
    )
    max_dwell: int = setting(20, help="longest stay in one DFA state before leaving it (steps)")
    dwell_stride: int = setting(1, help="dwell lengths tried: stride, 2*stride, ... up to `max_dwell`")
    max_total_horizon: int = setting(200, help="no strategy longer than this (steps)")
    max_reach_calls: int = setting(500, help="stop after this many reach computations")
    max_depth: int = setting(20, help="most DFA edges in a strategy (bounds cycles)")

    def check(self) -> None:
        if self.objective not in ("first", "shortest"):
            raise ConfigError(f"search.objective must be 'first' or 'shortest', got {self.objective!r}")
        integer("search.max_dwell", self.max_dwell)
        integer("search.dwell_stride", self.dwell_stride, least=1)
        integer("search.max_total_horizon", self.max_total_horizon)
        integer("search.max_reach_calls", self.max_reach_calls)
        integer("search.max_depth", self.max_depth)


register("dfs", DFSSettings, "nnltl_plugins.search.dfs.ReachDFS")
register("bfs", BFSSettings, "nnltl_plugins.search.bfs.BreadthFirst")
register("exhaustive", ExhaustiveSettings, "nnltl_plugins.search.exhaustive.Exhaustive")
