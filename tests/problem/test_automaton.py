"""What a DFA state means, derived from the pruned DFA: the names the summary, result.json and the figures give states."""

from nnltl.problem.automaton import DFA, Guard, PrunedDFA, edge_text, state_label, state_text, symbol_name, symbols_name

EMPTY, L1, L2 = frozenset(), frozenset({"l1"}), frozenset({"l2"})


def pruned() -> PrunedDFA:
    """F l2 & (!l2 U l1), then l1 again undoes acceptance until l2: 1 start, 2 after l1, 3 the rejecting sink (l2 before
    l1), 4 accepting but left on l1, 5 its non-accepting twin (back to 4 on l2)."""
    dfa = DFA(
        ("l1", "l2"),
        ("1", "2", "3", "4", "5"),
        "1",
        frozenset({"4"}),
        {
            "1": [(Guard("00"), "1"), (Guard("10"), "2"), (Guard("X1"), "3")],
            "2": [(Guard("X0"), "2"), (Guard("X1"), "4")],
            "3": [(Guard("XX"), "3")],
            "4": [(Guard("0X"), "4"), (Guard("1X"), "5")],
            "5": [(Guard("X0"), "5"), (Guard("X1"), "4")],
        },
    )
    return PrunedDFA(dfa, [EMPTY, L1, L2])


def test_states_are_named_start_after_their_regions_rejecting_sink_and_accepting():
    p = pruned()
    assert p.state_names == {"1": "start", "2": "after l1", "3": "rejecting sink", "4": "accepting", "5": "after l1"}
    assert p.describe_edge("1", "2") == "1 start -> 2 after l1"


def test_an_accepting_state_no_feasible_word_leaves_is_accepting_for_good():
    dfa = DFA(
        ("l1",),
        ("1", "2"),
        "1",
        frozenset({"2"}),
        {"1": [(Guard("0"), "1"), (Guard("1"), "2")], "2": [(Guard("X"), "2")]},
    )
    assert PrunedDFA(dfa, [EMPTY, L1]).state_names == {"1": "start", "2": "accepting for good"}


def test_a_state_entered_on_most_symbols_is_named_by_the_few_it_is_not():
    """X(...) states: entered on every symbol, or on every one but an obstacle's."""
    dfa = DFA(
        ("l1", "l3"),
        ("1", "2", "3", "4"),
        "1",
        frozenset({"4"}),
        {
            "1": [(Guard("X0"), "2"), (Guard("X1"), "3")],
            "2": [(Guard("XX"), "4")],
            "3": [(Guard("XX"), "3")],
            "4": [(Guard("XX"), "4")],
        },
    )
    p = PrunedDFA(dfa, [EMPTY, L1, frozenset({"l3"})])
    assert p.describe_state("2") == "after anything but l3" and p.describe_state("3") == "rejecting sink"
    dfa.transitions["1"] = [(Guard("XX"), "2")]
    assert PrunedDFA(dfa, [EMPTY, L1, frozenset({"l3"})]).describe_state("2") == "after any symbol"


def test_symbols_read_as_regions_and_the_empty_symbol_as_no_region():
    assert symbol_name(EMPTY) == "no region" and symbol_name(frozenset({"l2", "l1"})) == "l1&l2"
    assert symbols_name([L1, frozenset({"l1", "l3"})]) == "l1"  # the region all of them are in
    assert symbols_name([L1, frozenset({"l3"}), EMPTY]) == "l1 or l3 or no region"
    assert symbols_name([L1, L2, frozenset({"l3"}), EMPTY]) == "one of 4 symbols"


def test_a_state_is_written_with_its_number_and_its_meaning_or_bare_without_one():
    names = {"3": "rejecting sink", "1": "start"}
    assert state_text("3", names) == "3 (rejecting sink)" and state_label("3", names) == "3 rejecting sink"
    assert edge_text("1", "3", names) == "1 start -> 3 rejecting sink" and edge_text("1", "9", {}) == "1 -> 9"
    assert state_text("9", names) == "9"
