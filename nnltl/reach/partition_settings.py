"""The partition settings of X0, shared by every reach backend's settings (flat keys: reach.partition, reach.budget,
...). Light on purpose (no numpy or solver import): the backends' settings modules import it to register their
schemas before a config is composed; nnltl.reach.partitioner cuts X0 by them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

from nnltl.config.settings import StageSettings, setting
from nnltl.errors import ConfigError

PARTITIONS = ("none", "uniform", "adaptive")
PARTITION_HELP = (
    "`none` (X0 whole), `uniform` (a grid within the budget), `adaptive` (bisect the pieces whose sets "
    "stick out furthest beyond simulated states)"
)


@dataclass(frozen=True, kw_only=True)
class PartitionSettings(StageSettings):
    """The partitioning of X0 (config group `reach`); X0 whole by default, a backend's settings may choose otherwise.
    Keyword-only: a backend's own settings keep their positions."""

    group: ClassVar[str] = "reach"

    partition: str = setting("none", help=PARTITION_HELP)
    budget: int = setting(16, help="most pieces of X0")
    cells: list[int] | None = setting(
        None,
        help="`uniform`: X0's grid given as cells per state dimension instead of "
        "chosen within the budget, e.g. `[10,10,10,2,2,2]`: per dimension, X0's longest "
        "generator in it (of those whose largest component lies there) is cut into that "
        "many slabs, so at most their product in pieces; counts need not be powers of 2. "
        "An edge that starts from an earlier edge's set (a union of pieces) is still cut "
        "within `budget`; no refinement retries",
    )
    split_dims: list[int] | None = setting(
        None,
        help="state dimensions along which X0 may be cut (`null`: any; only "
        "directions the network is sensitive to are cut)",
    )
    tolerance: float = setting(
        0.05,
        help="`adaptive`: stop when no piece sticks out beyond the simulated states by more "
        "than this fraction of their width",
    )
    refine_dims: list[int] | None = setting(
        None, help="`adaptive`: the dimensions on which that excess is measured (`null`: all)"
    )
    guide_samples: int = setting(500, help="`adaptive`: number of simulated initial states that guide the cuts")
    seed: int = setting(0, link="${seed}", help="`adaptive`: seed of those samples (the run's seed)")
    refine_factor: int = setting(
        4,
        help="a failed edge that simulation shows is only loose is retried with this many "
        "times the budget (Refinement, in the `lp` section) ...",
    )
    refine_max_budget: int = setting(256, help="... up to this many pieces (then the failure stands)")
    repartition_looseness: float = setting(
        1.75,
        help="such a retry continues the failed attempt from its own reach set R_k, cut again within the tighter "
        "budget, instead of starting over from X0: k is the first step at which R_k is this many times wider than "
        "the simulated states (geometric mean over the dims); the attempt starts over from X0 when no step before "
        "the failure is that loose (0: always start over); an event-triggered refinement likewise continues a loose "
        "run of the tube from its first layer this loose (docs/event.md)",
    )

    def check(self) -> None:
        if self.partition not in PARTITIONS:
            raise ConfigError(f"reach.partition must be one of {', '.join(PARTITIONS)}, got {self.partition!r}")
        if min(self.budget, self.guide_samples) < 1:
            raise ConfigError("reach.budget and reach.guide_samples must be positive integers")
        if not self.tolerance >= 0:
            raise ConfigError(f"reach.tolerance must be a non-negative number, got {self.tolerance}")
        if self.refine_factor < 2 or self.refine_max_budget < 1:
            raise ConfigError(
                "reach.refine_factor must be an integer >= 2 and reach.refine_max_budget a positive integer"
            )
        if not self.repartition_looseness >= 0:
            raise ConfigError(
                f"reach.repartition_looseness must be a non-negative number, got {self.repartition_looseness}"
            )
        if self.cells is not None and self.partition != "uniform":
            raise ConfigError(f"reach.cells needs reach.partition uniform, got {self.partition}")
        if self.cells is not None and min(self.cells, default=0) < 1:
            raise ConfigError(f"reach.cells must be positive integers (cells per state dim), got {self.cells}")

    def refined(self) -> PartitionSettings | None:
        """The same settings with refine_factor times the budget, up to refine_max_budget (None past it, unpartitioned
        or a fixed grid)."""
        if self.partition == "none" or self.cells is not None or self.budget >= self.refine_max_budget:
            return None
        return dataclasses.replace(self, budget=min(self.budget * self.refine_factor, self.refine_max_budget))
