"""The DFA over 2^AP, its restriction to the feasible alphabet, guard sets and the unfolded tree D'."""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property

from nnltl.problem.regions import Symbol
from nnltl.stage import Stage


@dataclass(frozen=True)
class Guard:
    """A cube over the atoms: '1' atom holds, '0' atom false, 'X' either (MONA's ternary guard)."""

    pattern: str

    def matches(self, atoms: tuple[str, ...], symbol: Symbol) -> bool:
        return all(p == "X" or (p == "1") == (a in symbol) for a, p in zip(atoms, self.pattern, strict=True))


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
        self._steps: dict[tuple[str, Symbol], str] = {}
        for q in dfa.states:
            for sym in self.feasible:
                dst = self._steps[q, sym] = dfa.step(q, sym)
                buckets.setdefault((q, dst), set()).add(sym)
        self.edges = {key: Edge(*key, frozenset(syms)) for key, syms in buckets.items()}
        self.pruned_edges = sorted(
            {(q, dst) for q in dfa.states for _, dst in dfa.transitions.get(q, []) if (q, dst) not in self.edges}
        )

    def step(self, state: str, symbol: Symbol) -> str:
        """dfa.step(state, symbol), looked up for a feasible symbol (every one was stepped once, above)."""
        dst = self._steps.get((state, symbol))
        return dst if dst is not None else self.dfa.step(state, symbol)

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

    def describe_state(self, q: str) -> str:
        """What state q means: "rejecting sink", "accepting for good" (every feasible word keeps it accepting),
        "accepting", "start" (the DFA's initial state), else what the feasible edges into it read ("after l2",
        "after l1 or l3", "after anything but l3": the shorter of the symbols read and the feasible ones not read;
        "after any symbol" when it reads every one)."""
        if self.is_rejecting_sink(q):
            return "rejecting sink"
        if q in good_prefix_states(self):
            return "accepting for good"
        if self.is_accepting(q):
            return "accepting"
        if q == self.dfa.initial:
            return "start"
        into = {sym for (src, dst), edge in self.edges.items() if dst == q and src != q for sym in edge.symbols}
        if not into:
            return "unreachable"
        others = self.feasible - into
        if not others:
            return "after any symbol"
        if len(others) < len(into) and not frozenset.intersection(*into):
            return "after anything but " + symbols_name(others)
        return "after " + symbols_name(into)

    @cached_property
    def state_names(self) -> dict[str, str]:
        """Every state -> describe_state (result.json's dfa.state_names)."""
        return {q: self.describe_state(q) for q in self.dfa.states}

    def describe_edge(self, src: str, dst: str) -> str:
        """The edge src -> dst with its states' meanings, e.g. "1 start -> 3 after l2"."""
        return edge_text(src, dst, self.state_names)


def good_prefix_states(pruned: PrunedDFA) -> frozenset[str]:
    """Accepting states from which every feasible word stays accepting (the greatest such set)."""
    good = set(pruned.dfa.accepting)
    changed = True
    while changed:
        bad = {src for (src, dst) in pruned.edges if src in good and dst not in good}
        changed = bool(bad)
        good -= bad
    return frozenset(good)


SYMBOLS_NAMED = 3  # symbols_name lists at most this many alternatives


def symbol_name(symbol: Symbol) -> str:
    """A symbol as the regions it is in: "l1", "l1&l2"; the empty symbol is "no region"."""
    return "&".join(sorted(symbol)) or "no region"


def symbols_name(symbols: Iterable[Symbol]) -> str:
    """A set of symbols in words: the regions all of them are in ("l1"), else the alternatives ("l1 or l3"), else
    their number ("one of 5 symbols")."""
    symbols = list(symbols)
    common = frozenset.intersection(*map(frozenset, symbols)) if symbols else frozenset()
    if common:
        return symbol_name(common)
    if len(symbols) > SYMBOLS_NAMED:
        return f"one of {len(symbols)} symbols"
    return " or ".join(sorted(map(symbol_name, symbols)))


def state_text(q: str, names: Mapping[str, str]) -> str:
    """State q for a sentence: "3 (rejecting sink)"; the bare number when `names` has none for it."""
    return f"{q} ({names[q]})" if q in names else q


def state_label(q: str, names: Mapping[str, str]) -> str:
    """State q in a list or a title: "3 rejecting sink"; the bare number when `names` has none for it."""
    return f"{q} {names[q]}" if q in names else q


def edge_text(src: str, dst: str, names: Mapping[str, str]) -> str:
    """Edge src -> dst in a list or a title: "1 start -> 3 after l2"."""
    return f"{state_label(src, names)} -> {state_label(dst, names)}"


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
        return [TreeNode((*node.path, q)) for q in self.pruned.target_states(node.state)]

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


class DFABuilder(Stage, ABC):
    """Stage interface: translate an LTLf formula over `atoms` (the region names) into a DFA.

    `alphabet`, when given, is every symbol the labelling can produce (Labeller.label_alphabet).
    A builder may use it to build only what those symbols reach: its DFA must then be total and
    deterministic on every symbol of `alphabet`, and may be undefined (`step` raises) on others.
    Raises nnltl.errors.SpecError for a malformed formula or an atom that names no region, and
    ToolMissingError when an external tool it needs is absent.
    """

    name = "abstract"

    @abstractmethod
    def build(self, formula: str, atoms: Iterable[str], alphabet: Iterable[Symbol] | None = None) -> DFA:
        """The DFA of `formula` over `atoms`, total on `alphabet` (None: every subset of the atoms)."""


def build_dfa(builder: DFABuilder, formula: str, atoms: Iterable[str], alphabet: Iterable[Symbol]) -> DFA:
    """builder.build with the alphabet, for builders written before `alphabet` existed too (they build over 2^AP)."""
    if "alphabet" in inspect.signature(builder.build).parameters:
        return builder.build(formula, atoms, alphabet=alphabet)
    return builder.build(formula, atoms)
