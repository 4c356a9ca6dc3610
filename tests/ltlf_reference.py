"""An independent LTLf evaluator over finite words (test oracle for the DFA builders), and a DFA's acceptance of a word."""

from __future__ import annotations

import itertools
from functools import cache

from hypothesis import strategies as st
from ltlf2dfa import ltlf

ATOMS = ("a", "b", "c")
REGIONS = (*ATOMS, "d")  # d names a region the formulas never use
FULL = [frozenset(c) for r in range(len(REGIONS) + 1) for c in itertools.combinations(REGIONS, r)]
DISJOINT = [frozenset()] + [frozenset({a}) for a in REGIONS]

leaves = st.sampled_from(ATOMS * 3 + ("true", "false", "last"))  # atoms 3 times as likely as constants


def _extend(children):
    unary = st.tuples(st.sampled_from(["!", "X", "WX", "F", "G"]), children).map(lambda t: f"{t[0]}({t[1]})")
    binary = st.tuples(children, st.sampled_from(["&", "|", "->", "<->", "U", "R"]), children).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})"
    )
    chain = st.tuples(st.sampled_from(["->", "<->", "U", "R", "&"]), st.lists(children, min_size=3, max_size=3)).map(
        lambda t: "(" + f" {t[0]} ".join(t[1]) + ")"
    )  # n-ary chains, read as ltlf2dfa reads them
    return st.one_of(unary, binary, chain)


formulas = st.recursive(leaves, _extend, max_leaves=16)
alphabets = st.one_of(st.just(FULL), st.just(DISJOINT), st.sets(st.sampled_from(FULL), min_size=1).map(sorted))


def accepts(dfa, word) -> bool:
    """Whether `dfa` (nnltl.problem.automaton.DFA) ends in an accepting state after reading `word`."""
    state = dfa.initial
    for symbol in word:
        state = dfa.step(state, symbol)
    return state in dfa.accepting


def holds(f, word: tuple[frozenset, ...], i: int = 0) -> bool:
    n = len(word)

    @cache
    def ev(node_id: int, i: int) -> bool:
        node = nodes[node_id]
        kids = getattr(node, "formulas", None)
        if isinstance(node, ltlf.LTLfTrue):  # before LTLfAtomic: true and false are subclasses of it
            return True
        if isinstance(node, ltlf.LTLfFalse):
            return False
        if isinstance(node, ltlf.LTLfAtomic):
            return node.s in word[i]
        if isinstance(node, ltlf.LTLfLast):
            return i == n - 1
        if isinstance(node, ltlf.LTLfNot):
            return not ev(idx(node.f), i)
        if isinstance(node, ltlf.LTLfAnd):
            return all(ev(idx(k), i) for k in kids)
        if isinstance(node, ltlf.LTLfOr):
            return any(ev(idx(k), i) for k in kids)
        if isinstance(node, ltlf.LTLfImplies):  # ltlf2dfa reads a -> b -> c as (a -> b) -> c
            return left_fold(kids, i, lambda a, b: (not a) or b)
        if isinstance(node, ltlf.LTLfEquivalence):
            vals = [ev(idx(k), i) for k in kids]
            return all(v == vals[0] for v in vals)
        if isinstance(node, ltlf.LTLfNext):
            return i + 1 < n and ev(idx(node.f), i + 1)
        if isinstance(node, ltlf.LTLfWeakNext):
            return i + 1 >= n or ev(idx(node.f), i + 1)
        if isinstance(node, ltlf.LTLfEventually):
            return any(ev(idx(node.f), j) for j in range(i, n))
        if isinstance(node, ltlf.LTLfAlways):
            return all(ev(idx(node.f), j) for j in range(i, n))
        if isinstance(node, (ltlf.LTLfUntil, ltlf.LTLfRelease)):
            return until_chain(node, kids, i)
        raise NotImplementedError(type(node).__name__)

    def until_chain(node, kids, i):
        # right-associative: f1 U (f2 U (... fk))
        def u(k: int, i: int) -> bool:
            if k == len(kids) - 1:
                return ev(idx(kids[k]), i)
            left = lambda j: ev(idx(kids[k]), j)  # noqa: E731
            if isinstance(node, ltlf.LTLfUntil):
                return any(u(k + 1, j) and all(left(m) for m in range(i, j)) for j in range(i, n))
            # f R g = !(!f U !g)
            return not any((not u(k + 1, j)) and all(not left(m) for m in range(i, j)) for j in range(i, n))

        return u(0, i)

    def left_fold(kids, i, op):
        val = ev(idx(kids[0]), i)
        for k in kids[1:]:
            val = op(val, ev(idx(k), i))
        return val

    nodes: list = []
    ids: dict[int, int] = {}

    def idx(node) -> int:
        key = id(node)
        if key not in ids:
            ids[key] = len(nodes)
            nodes.append(node)
        return ids[key]

    return ev(idx(f), i)
