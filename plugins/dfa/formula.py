"""The LTLf front end shared by every DFA builder: ltlf2dfa's parser and the checks on a parsed formula.

Every builder reads the same language the same way: ltlf2dfa's grammar, at most MAX_NESTING levels
of nesting, atoms that must name regions, a warning for formulas that are not syntactically
co-safe, and ltlf2dfa's readings of chained operators (`a -> b -> c` is `(a -> b) -> c`;
`a <-> b <-> c` means all three are equal; `U` and `R` chain to the right).
"""

from __future__ import annotations

import importlib
import logging
import sys
import threading
import types
from collections.abc import Iterable

from nnltl.errors import SpecError

log = logging.getLogger(__name__)
_local = threading.local()
_building = threading.Lock()  # lark compiles a grammar with ast.literal_eval, which CPython 3.11 cannot run in two
# threads at once ("AST constructor recursion depth mismatch")


# Nesting levels a formula may have: ltlf2dfa's tree transformer, its MONA encoding and the progression
# builder recurse about twice per level, so about 400 levels exhaust Python's default recursion limit.
MAX_NESTING = 200
_CHAINS = frozenset({"ltlf_until", "ltlf_release", "ltlf_implication", "ltlf_equivalence"})  # nested pairwise
_LEVELS = frozenset(
    {"ltlf_always", "ltlf_eventually", "ltlf_next", "ltlf_weak_next", "ltlf_not", "ltlf_wrapped", "ltlf_and", "ltlf_or"}
)  # one level each (&, | chains stay flat)


def ltlf_module() -> types.ModuleType:
    """ltlf2dfa's LTLf classes (`ltlf2dfa.ltlf`), imported without sympy.

    Loading `ltlf2dfa.ltlf` imports ltlf2dfa's own MONA driver `to_dfa`, whose module imports sympy: a
    second of import that nnltl never uses (its builders run MONA themselves). So before the first
    import, `ltlf2dfa.ltlf2dfa` is registered as a stand-in whose `to_dfa` and every other attribute load
    the real module on first use.
    """
    name = "ltlf2dfa.ltlf2dfa"
    if name not in sys.modules and "ltlf2dfa.ltlf" not in sys.modules:
        stand_in = types.ModuleType(name, "ltlf2dfa's MONA driver, imported on first use")

        def real() -> types.ModuleType:
            if sys.modules.get(name) is stand_in:
                del sys.modules[name]
            return importlib.import_module(name)

        def attribute_of_real(attribute: str):
            if attribute.startswith("__"):  # the import system's probes (__path__, ...): not a use
                raise AttributeError(attribute)
            return getattr(real(), attribute)

        stand_in.to_dfa = lambda *args, **kwargs: real().to_dfa(*args, **kwargs)
        stand_in.__getattr__ = attribute_of_real
        sys.modules[name] = stand_in
    return importlib.import_module("ltlf2dfa.ltlf")


def _parser():
    """ltlf2dfa's LALR parser and its tree transformer, built once per thread (building the grammar takes ~0.2 s).

    They are ltlf2dfa's LTLfParser taken apart: its parse is iterative, its transformer recursive.
    """
    if not hasattr(_local, "parser"):
        from lark import Lark

        ltlf_module()
        from ltlf2dfa.parser import LTLF_GRAMMAR_FILE, PARSERS_DIRECTORY
        from ltlf2dfa.parser.ltlf import LTLfTransformer

        with _building:
            _local.parser = (
                Lark(LTLF_GRAMMAR_FILE.read_text(), parser="lalr", import_paths=[PARSERS_DIRECTORY]),
                LTLfTransformer(),
            )
    return _local.parser


def preload() -> None:
    """Build the parser now (a DFA builder's preload(): the one-time cost lands in timings.startup)."""
    _parser()


def nesting_depth(tree) -> int:
    """Nesting levels of a lark parse tree, without recursion: one per unary operator, parenthesis and
    &/| chain, and k - 1 for a chain of k operands of U, R, -> or <-> (the builders nest those pairwise)."""
    from lark import Tree

    deepest, stack = 0, [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if node.data in _CHAINS:
            depth += len(node.children) // 2
        elif node.data in _LEVELS:
            depth += 1
        deepest = max(deepest, depth)
        stack.extend((child, depth) for child in node.children if isinstance(child, Tree))
    return deepest


def parse_formula(formula: str):
    """Parse with ltlf2dfa's grammar; syntax errors and formulas nested deeper than MAX_NESTING become
    one-line SpecErrors."""
    from lark.exceptions import LarkError, UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

    if not formula or not formula.strip():
        raise SpecError("spec.formula is empty")
    parser, transformer = _parser()
    try:
        tree = parser.parse(formula)  # iterative: the depth is checked before the recursive transformer runs
        depth = nesting_depth(tree)
        if depth > MAX_NESTING:
            raise SpecError(
                f"formula too deeply nested ({depth} levels, limit {MAX_NESTING}): each unary operator, "
                "parenthesis and &/| chain is a level, and so is each operator of a U, R, -> or <-> chain"
            )
        return transformer.transform(tree)
    except UnexpectedInput as exc:
        column = getattr(exc, "column", None)
        token = getattr(exc, "token", None)
        if isinstance(exc, UnexpectedEOF) or (
            isinstance(exc, UnexpectedToken) and getattr(token, "type", "") == "$END"
        ):
            what = "unexpected end of formula"
            column = len(formula) + 1
        elif isinstance(exc, UnexpectedCharacters):
            what = (
                f"unexpected character {formula[exc.pos_in_stream]!r}"
                if exc.pos_in_stream < len(formula)
                else "unexpected character"
            )
        else:
            what = f"unexpected token {str(token)!r}"
        raise SpecError(f"formula syntax error at column {column}: {what} in {formula!r}") from None
    except LarkError as exc:
        raise SpecError(f"formula syntax error in {formula!r}: {str(exc).splitlines()[0]}") from None


def non_cosafe_operators(node, negated: bool = False) -> list[str]:
    """Operators that make the formula not syntactically co-safe (G, R, weak next, or negated F/U/X)."""
    ltlf = ltlf_module()

    name = type(node).__name__
    if isinstance(node, ltlf.LTLfNot):
        return non_cosafe_operators(node.f, not negated)
    found: list[str] = []
    bad_positive = (ltlf.LTLfAlways, ltlf.LTLfRelease, ltlf.LTLfWeakNext)
    bad_negative = (ltlf.LTLfEventually, ltlf.LTLfUntil, ltlf.LTLfNext)
    if isinstance(node, bad_negative if negated else bad_positive):
        found.append(("!" if negated else "") + name.replace("LTLf", ""))
    children = getattr(node, "formulas", None) or ([node.f] if hasattr(node, "f") else [])
    flip = isinstance(node, (ltlf.LTLfImplies, ltlf.LTLfEquivalence))
    for child in children:
        if flip:  # a -> b and a <-> b put operands under both polarities
            found += non_cosafe_operators(child, not negated) + non_cosafe_operators(child, negated)
        else:
            found += non_cosafe_operators(child, negated)
    return found


def checked_formula(formula: str, atoms: Iterable[str]):
    """Parse `formula` and check it against the region names: (parsed formula, its atoms sorted).

    An atom that names no region is a SpecError; a formula that is not syntactically co-safe is
    read as LTLf over the finite word, with a warning.
    """
    known = list(atoms)
    parsed = parse_formula(formula)
    used = tuple(sorted(set(parsed.find_labels())))
    unknown = [a for a in used if a not in known]
    if unknown:
        raise SpecError(f"formula atom(s) {', '.join(unknown)} name no region (regions: {', '.join(known)})")
    bad = non_cosafe_operators(parsed)
    if bad:
        log.warning(
            "formula %r is not syntactically co-safe (%s): it is read as LTLf over the finite word of the run, "
            "so it holds as soon as the strategy's word satisfies it (e.g. G !l2 holds on the empty strategy, "
            "with no controller run at all)",
            formula,
            ", ".join(dict.fromkeys(bad)),
        )
    return parsed, used
