"""The DFA over 2^AP, its restriction to the feasible alphabet, guard sets and the unfolded tree D'."""

from __future__ import annotations

import inspect
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cached_property

from nnltl.regions import Symbol


@dataclass(frozen=True)
class Guard:
    """A cube over the atoms: '1' atom holds, '0' atom false, 'X' either (MONA's ternary guard)."""

    pattern: str

    def matches(self, atoms: tuple[str, ...], symbol: Symbol) -> bool:
        return all(p == "X" or (p == "1") == (a in symbol) for a, p in zip(atoms, self.pattern))


@dataclass
class DFA:
    """Deterministic automaton: states are strings, transitions are guarded by cubes over `atoms`.

    The initial state reads the first symbol L(x_0). Every (state, symbol) pair of the alphabet the
    DFA was built for (2^atoms, or a builder's `alphabet`) has exactly one successor; `step` raises
    where the automaton is incomplete or nondeterministic.
    """

    atoms: tuple[str, ...]
    states: tuple[str, ...]
    initial: str
    accepting: frozenset[str]
    transitions: dict[str, list[tuple[Guard, str]]] = field(default_factory=dict)

    def step(self, state: str, symbol: Symbol) -> str:
        targets = {dst for guard, dst in self.transitions.get(state, []) if guard.matches(self.atoms, symbol)}
        if len(targets) != 1:
            raise ValueError(f"DFA state {state} has {len(targets)} successors on symbol {sorted(symbol)}")
        return targets.pop()

    def run(self, word: Iterable[Symbol]) -> str:
        state = self.initial
        for symbol in word:
            state = self.step(state, symbol)
        return state

    def accepts(self, word: Iterable[Symbol]) -> bool:
        return self.run(word) in self.accepting


@dataclass(frozen=True)
class Edge:
    """q -> q' (q' may equal q) with the feasible symbols that enable it."""

    src: str
    dst: str
    symbols: frozenset[Symbol]


class PrunedDFA:
    """The DFA restricted to the feasible alphabet: guard sets X_{q->q'} as symbol sets.

    An edge of the full DFA whose guard admits no feasible symbol is pruned (kept in
    `pruned_edges` for reports and plots). Rejecting sinks are the states from which no
    accepting state can be reached on feasible symbols.
    """

    def __init__(self, dfa: DFA, feasible: Iterable[Symbol]):
        self.dfa = dfa
        self.feasible = frozenset(feasible)
        buckets: dict[tuple[str, str], set[Symbol]] = {}
        for q in dfa.states:
            for sym in self.feasible:
                buckets.setdefault((q, dfa.step(q, sym)), set()).add(sym)
        self.edges = {key: Edge(*key, frozenset(syms)) for key, syms in buckets.items()}
        self.pruned_edges = sorted(
            {(q, dst) for q in dfa.states for _, dst in dfa.transitions.get(q, []) if (q, dst) not in self.edges}
        )

    def guard(self, src: str, dst: str) -> frozenset[Symbol]:
        """Feasible symbols of X_{src->dst} (empty when there is no such edge)."""
        edge = self.edges.get((src, dst))
        return edge.symbols if edge else frozenset()

    def successors(self, q: str) -> list[str]:
        """R_q minus q: states reachable in one hop on a feasible symbol, in a fixed order."""
        return sorted({dst for (src, dst) in self.edges if src == q and dst != q}, key=self.dfa.states.index)

    def has_self_loop(self, q: str) -> bool:
        return (q, q) in self.edges

    @cached_property
    def live_states(self) -> frozenset[str]:
        """States from which an accepting state is reachable on feasible symbols."""
        live = set(self.dfa.accepting)
        changed = True
        while changed:
            changed = False
            for src, dst in self.edges:
                if dst in live and src not in live:
                    live.add(src)
                    changed = True
        return frozenset(live)

    def is_rejecting_sink(self, q: str) -> bool:
        return q not in self.live_states

    def is_accepting(self, q: str) -> bool:
        return q in self.dfa.accepting

    def target_states(self, q: str) -> list[str]:
        """Successors worth verifying: neither q itself nor a rejecting sink."""
        return [d for d in self.successors(q) if not self.is_rejecting_sink(d)]


@dataclass(frozen=True)
class TaskAutomaton:
    """A task's DFA, its edges restricted to the feasible symbols, and the state the composition starts in."""

    dfa: DFA
    pruned: PrunedDFA
    root: str


@dataclass(frozen=True)
class TreeNode:
    """A node of D': the DFA path from the root (self-loops excluded); its state is the last entry."""

    path: tuple[str, ...]

    @property
    def state(self) -> str:
        return self.path[-1]

    @property
    def depth(self) -> int:
        return len(self.path) - 1


class UnfoldedTree:
    """D': every node reachable by several paths is replicated, one replica per path.

    Built lazily. Where the DFA has cycles the tree is infinite; `max_depth` bounds it.
    """

    def __init__(self, pruned: PrunedDFA, root: str, max_depth: int):
        self.pruned = pruned
        self.root = TreeNode((root,))
        self.max_depth = max_depth

    def children(self, node: TreeNode) -> list[TreeNode]:
        if node.depth >= self.max_depth or self.pruned.is_accepting(node.state):
            return []
        return [TreeNode(node.path + (q,)) for q in self.pruned.target_states(node.state)]

    def nodes(self, limit: int = 100_000) -> Iterator[TreeNode]:
        """Breadth-first enumeration (at most `limit` nodes)."""
        frontier, count = [self.root], 0
        while frontier and count < limit:
            nxt = []
            for node in frontier:
                yield node
                count += 1
                nxt.extend(self.children(node))
            frontier = nxt


class DFABuilder:
    """Stage interface: translate an LTLf formula over `atoms` (the region names) into a DFA.

    `alphabet`, when given, is every symbol the labelling can produce (Labeller.label_alphabet).
    A builder may use it to build only what those symbols reach: its DFA must then be total and
    deterministic on every symbol of `alphabet`, and may be undefined (`step` raises) on others.
    Raises nnltl.errors.SpecError for a malformed formula or an atom that names no region, and
    ToolMissingError when an external tool it needs is absent.
    """

    name = "abstract"

    def build(self, formula: str, atoms: Iterable[str], alphabet: Iterable[Symbol] | None = None) -> DFA:  # pragma: no cover - interface
        raise NotImplementedError


def build_dfa(builder: DFABuilder, formula: str, atoms: Iterable[str], alphabet: Iterable[Symbol]) -> DFA:
    """builder.build with the alphabet, for builders written before `alphabet` existed too (they build over 2^AP)."""
    if "alphabet" in inspect.signature(builder.build).parameters:
        return builder.build(formula, atoms, alphabet=alphabet)
    return builder.build(formula, atoms)
