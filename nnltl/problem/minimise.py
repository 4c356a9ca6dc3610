"""Minimal DFAs over a given alphabet (Moore's partition refinement) and language equivalence.

A DFA here may be specified only on an alphabet (the feasible symbols): `minimal_dfa` builds one
from an explicit transition table over such an alphabet, `minimise` restricts and minimises any
DFA to it, and `distinguishing_word` compares two DFAs over it by a breadth-first search of their
product. Minimal DFAs come out in one canonical form (states "1", "2", ... in breadth-first order
from the initial state, symbols in the order of `symbol_order`), so two minimal DFAs of the same
language over the same alphabet are equal.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence

from nnltl.problem.automaton import DFA, Guard
from nnltl.problem.regions import Symbol


def cube(symbol: Symbol, atoms: Sequence[str]) -> str:
    """The full cube (minterm) of `symbol` over `atoms`: '1' where the atom holds, else '0'."""
    return "".join("1" if a in symbol else "0" for a in atoms)


def symbol_order(alphabet: Iterable[Symbol], atoms: Sequence[str]) -> list[Symbol]:
    """The alphabet projected onto `atoms`, without repeats, sorted by cube over `atoms` ('0' before '1').

    With `atoms` in ltlf2dfa's variable order (first appearance in the formula), a breadth-first
    numbering in this order is MONA's own numbering of its minimal DFA.
    """
    keep = frozenset(atoms)
    projected = {frozenset(s) & keep for s in alphabet}
    return sorted(projected, key=lambda s: cube(s, atoms))


def _reachable(initial: int, succ: Sequence[Sequence[int]]) -> list[int]:
    seen, order, queue = {initial}, [initial], deque([initial])
    while queue:
        for t in succ[queue.popleft()]:
            if t not in seen:
                seen.add(t)
                order.append(t)
                queue.append(t)
    return order


def _moore(states: Sequence[int], succ: Sequence[Sequence[int]], accepting: Sequence[bool]) -> dict[int, int]:
    """Class of each state under Myhill-Nerode equivalence (Moore's refinement, to a fixpoint)."""
    cls = {s: int(bool(accepting[s])) for s in states}
    count = len(set(cls.values()))
    while True:
        signature = {s: (cls[s], tuple(cls[t] for t in succ[s])) for s in states}
        ids: dict[tuple[int, tuple[int, ...]], int] = {}
        new = {s: ids.setdefault(signature[s], len(ids)) for s in states}
        if len(ids) == count:
            return new
        cls, count = new, len(ids)


def minimal_dfa(
    atoms: Sequence[str],
    symbols: Sequence[Symbol],
    initial: int,
    succ: Sequence[Sequence[int]],
    accepting: Sequence[bool],
) -> DFA:
    """The minimal DFA of a table: `succ[s][k]` is the successor of state s on `symbols[k]`.

    Only the states reachable from `initial` are kept. Each state's guards are the minterm cubes
    of the symbols (a single all-'X' guard when every symbol leads to the same state), so `step`
    is total and deterministic on `symbols` and, with minterms, undefined on any other symbol.
    """
    atoms = tuple(atoms)
    live = _reachable(initial, succ)
    cls = _moore(live, succ, accepting)
    rep: dict[int, int] = {}
    for s in live:
        rep.setdefault(cls[s], s)
    # canonical names: breadth-first from the initial class, symbols in the given order
    name: dict[int, str] = {cls[initial]: "1"}
    queue = deque([cls[initial]])
    while queue:
        c = queue.popleft()
        for t in succ[rep[c]]:
            if cls[t] not in name:
                name[cls[t]] = str(len(name) + 1)
                queue.append(cls[t])
    transitions: dict[str, list[tuple[Guard, str]]] = {}
    for c, q in name.items():
        targets = [name[cls[t]] for t in succ[rep[c]]]
        if len(set(targets)) == 1:
            transitions[q] = [(Guard("X" * len(atoms)), targets[0])]
        else:
            transitions[q] = [(Guard(cube(sym, atoms)), dst) for sym, dst in zip(symbols, targets, strict=True)]
    states = tuple(sorted(name.values(), key=int))
    accepted = frozenset(name[c] for c in name if accepting[rep[c]])
    return DFA(atoms, states, "1", accepted, transitions)


def minimise(dfa: DFA, alphabet: Iterable[Symbol], order: Sequence[str] | None = None) -> DFA:
    """`dfa` restricted to `alphabet` (projected onto its atoms) and minimised, in canonical form.

    `order` (a permutation of the atoms) orders the symbols for the state numbering.
    """
    symbols = symbol_order(alphabet, dfa.atoms if order is None else order)
    index = {q: k for k, q in enumerate(dfa.states)}
    succ = [[index[dfa.step(q, sym)] for sym in symbols] for q in dfa.states]
    accepting = [q in dfa.accepting for q in dfa.states]
    return minimal_dfa(dfa.atoms, symbols, index[dfa.initial], succ, accepting)


def distinguishing_word(a: DFA, b: DFA, alphabet: Iterable[Symbol]) -> list[Symbol] | None:
    """A shortest word over `alphabet` that one DFA accepts and the other rejects; None when equivalent.

    Breadth-first search over the pairs of states reachable in the product; the empty word is
    compared too (the pair of initial states).
    """
    symbols = sorted({frozenset(s) for s in alphabet}, key=lambda s: (len(s), sorted(s)))
    start = (a.initial, b.initial)
    parent: dict[tuple[str, str], tuple[tuple[str, str], Symbol] | None] = {start: None}
    queue = deque([start])
    while queue:
        pair = queue.popleft()
        if (pair[0] in a.accepting) != (pair[1] in b.accepting):
            word: list[Symbol] = []
            step = parent[pair]
            while step is not None:
                pair, sym = step
                word.append(sym)
                step = parent[pair]
            return word[::-1]
        for sym in symbols:
            nxt = (a.step(pair[0], sym), b.step(pair[1], sym))
            if nxt not in parent:
                parent[nxt] = (pair, sym)
                queue.append(nxt)
    return None
