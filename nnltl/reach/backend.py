"""The reachability-backend interface. Concrete backends live in nnltl_plugins.reach."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Generator, Iterator

import numpy as np

from nnltl.config.settings import Configured
from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.sets import ConvexSet
from nnltl.stage import Stage


class ReachFailure(Exception):
    """A backend could not produce a sound set (solver failure, numerical trouble); carries the reason."""


def require_finite(what: str, *arrays: np.ndarray) -> None:
    """ReachFailure unless every entry is finite: a NaN passes no comparison (it would be taken for an
    inactive ReLU, a closed-form extreme or a missing limit), so it must be refused before any."""
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ReachFailure(f"{what} are not finite (NaN or Inf)")


# What numerical code raises when it fails on its data: a factorisation or eigensolver (numpy's and scipy's
# LinAlgError), an overflow or a division by zero; a backend turns them into ReachFailure (numerical_failures).
NUMERICAL_ERRORS: tuple[type[Exception], ...] = (np.linalg.LinAlgError, ArithmeticError)


def numerical_failures(sets: Generator[ConvexSet, None, None]) -> Iterator[ConvexSet]:
    """The sets of a backend's reach iterator; a numerical exception while one is computed is a ReachFailure naming
    the step and the exception, never a crash. Closing this closes `sets` (its workers, its solver state)."""
    step = 1
    try:
        while True:
            try:
                current = next(sets)
            except StopIteration:
                return
            except NUMERICAL_ERRORS as exc:
                raise ReachFailure(f"numerical failure at step {step}: {type(exc).__name__}: {exc}") from exc
            yield current
            step += 1
    finally:
        sets.close()


class ReachBackend(Stage, Configured, ABC):
    """Computes sound over-approximations R_1, R_2, ... of the closed loop's reachable sets.

    `reach` is lazy: the verifier pulls sets one step at a time and stops at its first decision.
    Each R_t must contain every state reachable in t steps from `initial_set` (float round-off
    included). A backend raises ReachFailure rather than return a set it cannot vouch for.
    Its settings are its `Settings` dataclass (nnltl.config.settings): the constructor takes their fields,
    `self.config` holds them, and `settings()` (recorded in results, the reach cache's key) is exactly them.
    """

    name: str = "abstract"
    input_types: tuple[type, ...] = (ConvexSet,)

    @abstractmethod
    def reach(
        self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int = 0
    ) -> Iterator[ConvexSet]:
        """Yield R_1, R_2, ... for the closed loop started at absolute time t0."""

    def refined(self) -> ReachBackend | None:
        """A tighter configured copy of this backend (e.g. more pieces of the initial set), or None when
        it has nothing tighter. The verifier retries an attempt with it when simulation shows the failure
        is the sets' looseness."""
        return None

    def activation_limit(self) -> tuple[tuple[str, ...], str] | None:
        """None when this backend, as configured, bounds every registered activation; else the activations it
        takes and why only those."""
        return None

    def check_controller(self, controller: NNController) -> None:
        """ConfigError, one line naming the activation, the controller and the backend, when the controller has an
        activation this backend (as configured) cannot bound."""
        limit = self.activation_limit()
        other = [] if limit is None else [a for a in controller.activations() if a not in limit[0]]
        if limit is not None and other:
            raise ConfigError(
                f"reach backend {self.name} cannot bound activation {', '.join(other)} of controller "
                f"{controller.name}: {limit[1]} (it takes {', '.join(limit[0])})"
            )

    def check_input(self, initial_set: ConvexSet) -> None:
        if not isinstance(initial_set, self.input_types):
            names = ", ".join(t.__name__ for t in self.input_types)
            raise ConfigError(f"reach backend {self.name} takes {names} initial sets, not {type(initial_set).__name__}")
