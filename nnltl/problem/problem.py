"""The verification problem as one value: system, controllers, labelling, X0, task."""

from __future__ import annotations

from dataclasses import dataclass

from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.problem.regions import Labeller
from nnltl.sets import ConvexSet


@dataclass
class Problem:
    """Everything the search, the verifier and the simulations need, built from the config."""

    system: LinearSystem
    controllers: dict[str, NNController]
    labeller: Labeller
    initial_set: ConvexSet
    formula: str
    controller_of: dict[str, str]
