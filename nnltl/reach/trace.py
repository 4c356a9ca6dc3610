"""The reach sets of one attempt, R_1 .. R_n, kept within a memory bound that does not grow with n.

Up to `limit` sets every R_t is kept. Beyond it the trace keeps every `stride`-th step (the stride
doubles each time the kept sets would exceed the limit) and always the latest set, which is the
next edge's initial set. Validation checks the sampled states against the kept steps, figures draw
them; the decision itself is made on every R_t as it streams past.
"""

from __future__ import annotations

from bisect import bisect_left
from collections.abc import Iterable

from nnltl.sets import ConvexSet


class SetTrace:
    """R_1 .. R_n of one attempt; `limit` None keeps every set."""

    def __init__(self, sets: Iterable[ConvexSet] = (), limit: int | None = None):
        if limit is not None and limit < 1:
            raise ValueError(f"a set trace keeps at least one set, got limit {limit}")
        self.limit = limit
        self.stride = 1
        self.steps: list[int] = []
        self.sets: list[ConvexSet] = []
        self._n = 0
        for R in sets:
            self.append(R)

    @classmethod
    def of(cls, sets: SetTrace | Iterable[ConvexSet]) -> SetTrace:
        """`sets` if it is a SetTrace, else a SetTrace keeping every one of them."""
        return sets if isinstance(sets, SetTrace) else cls(sets)

    def append(self, R: ConvexSet) -> None:
        """Record R_{n+1}."""
        if self.steps and self.steps[-1] % self.stride:  # the previous latest set was kept only as the latest
            self.steps.pop()
            self.sets.pop()
        self._n += 1
        self.steps.append(self._n)
        self.sets.append(R)
        if self.limit is not None and len(self.steps) > self.limit:
            self.stride *= 2
            kept = [(t, s) for t, s in zip(self.steps, self.sets, strict=True) if t % self.stride == 0 or t == self._n]
            self.steps, self.sets = [t for t, _ in kept], [s for _, s in kept]

    def __len__(self) -> int:
        """n: the number of steps recorded (not the number of sets kept)."""
        return self._n

    @property
    def complete(self) -> bool:
        """True when every R_1 .. R_n is kept."""
        return len(self.steps) == self._n

    @property
    def last(self) -> ConvexSet:
        if not self._n:
            raise IndexError("the trace is empty")
        return self.sets[-1]

    def items(self) -> list[tuple[int, ConvexSet]]:
        """The kept (t, R_t), in step order."""
        return list(zip(self.steps, self.sets, strict=True))

    def at(self, t: int) -> ConvexSet | None:
        """R_t when it is kept, else None."""
        lo = bisect_left(self.steps, t)
        return self.sets[lo] if lo < len(self.steps) and self.steps[lo] == t else None

    def prefix(self, k: int) -> SetTrace:
        """R_1 .. R_k as a trace of its own (R_k must be kept: it ends the prefix)."""
        if self.at(k) is None:
            raise ValueError(f"R_{k} is not kept in this trace")
        out = SetTrace(limit=self.limit)
        out.stride = self.stride
        kept = [(t, s) for t, s in zip(self.steps, self.sets, strict=True) if t <= k]
        out.steps, out.sets, out._n = [t for t, _ in kept], [s for _, s in kept], k
        return out

    def __repr__(self) -> str:
        return f"SetTrace(steps={self._n}, kept={len(self.steps)}, stride={self.stride})"
