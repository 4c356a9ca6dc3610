import numpy as np
import pytest

from nnltl.errors import SpecError
from nnltl.problem.regions import Relation, make_labeller
from nnltl.sets import Box, Ellipsoid

REGIONS = {"l1": {"lo": [0, 0], "hi": [1, 1]}, "l2": {"lo": [2, 0], "hi": [3, 1]}}


def labeller(regions=REGIONS, workspace=None):
    return make_labeller(regions, workspace, [0, 1], 3)


def test_labels_of_points():
    lab = labeller()
    pts = np.array([[0.5, 0.5, 9], [2.5, 1.0, 0], [5, 5, 0]])
    assert lab.labels(pts) == [frozenset({"l1"}), frozenset({"l2"}), frozenset()]


def test_feasible_alphabet_disjoint_regions():
    assert labeller().feasible == {frozenset(), frozenset({"l1"}), frozenset({"l2"})}


def test_feasible_alphabet_overlapping_and_touching_regions():
    over = labeller(
        {"l1": {"lo": [0, 0], "hi": [2, 2]}, "l2": {"lo": [1, 1], "hi": [3, 3]}, "l3": {"lo": [2, 2], "hi": [4, 4]}}
    )
    assert frozenset({"l1", "l2"}) in over.feasible and frozenset({"l2", "l3"}) in over.feasible
    assert frozenset({"l1", "l2", "l3"}) in over.feasible  # the single point (2, 2) is in all three
    nested = labeller({"l1": {"lo": [0, 0], "hi": [4, 4]}, "l2": {"lo": [1, 1], "hi": [2, 2]}})
    assert frozenset({"l2"}) not in nested.feasible  # l2 lies inside l1: {l2} alone is impossible
    assert nested.feasible == {frozenset(), frozenset({"l1"}), frozenset({"l1", "l2"})}


def test_feasible_alphabet_matches_dense_sampling(rng):
    for _ in range(20):
        regions = {}
        for k in range(3):
            lo = rng.integers(0, 5, size=2).astype(float)
            regions[f"l{k + 1}"] = {"lo": lo.tolist(), "hi": (lo + rng.integers(1, 4, size=2)).tolist()}
        lab = labeller(regions, {"lo": [0, 0], "hi": [6, 6]})
        grid = np.stack(np.meshgrid(np.linspace(0, 6, 121), np.linspace(0, 6, 121)), -1).reshape(-1, 2)
        pts = np.hstack([grid, np.zeros((len(grid), 1))])
        assert set(lab.labels(pts)) == lab.feasible  # the grid hits every cell of integer boxes


def test_workspace_restricts_the_alphabet():
    lab = labeller(workspace={"lo": [0, 0], "hi": [1, 1]})
    assert lab.feasible == {frozenset({"l1"})}


def test_possible_symbols_of_sets_are_sound():
    lab = labeller()
    assert lab.relation(Box([0.2, 0.2, 0], [0.8, 0.8, 0]), lab.region("l1")) is Relation.INSIDE
    straddle = Box([0.5, 0.5, 0], [2.5, 0.6, 0])
    assert lab.possible_symbols(straddle) == {frozenset(), frozenset({"l1"}), frozenset({"l2"})}
    assert lab.possible_symbols(Box([1.2, 0, 0], [1.8, 1, 0])) == {frozenset()}


def test_initial_set_must_lie_in_one_label_cell():
    lab = labeller()
    assert lab.symbol_of_set(Ellipsoid([0.5, 0.5, 0], [0.01, 0.01, 0.01])) == frozenset({"l1"})
    with pytest.raises(SpecError, match="straddles the boundary of l1"):
        lab.symbol_of_set(Ellipsoid([1.0, 0.5, 0], [0.01, 0.01, 0.01]))


@pytest.mark.parametrize(
    "regions, message",
    [
        ({"l1": {"lo": [1, 1], "hi": [0, 2]}}, "empty"),
        ({"l1": {"lo": [0, 0, 0], "hi": [1, 1, 1]}}, "one entry per dimension"),
        ({"L1": {"lo": [0, 0], "hi": [1, 1]}}, "lowercase"),
        ({"l1": {"lo": [0, 0], "hi": [1, 1], "dims": [0, 7]}}, "state indices"),
        ({"l1": {"hi": [1, 1]}}, "numeric lists lo and hi"),
        ({}, "empty"),
    ],
)
def test_bad_regions_are_rejected(regions, message):
    with pytest.raises(SpecError, match=message):
        labeller(regions)


def test_label_alphabet_also_has_the_symbols_of_points_outside_the_workspace():
    # l1 and l2 overlap only outside the workspace: {l1, l2} is not feasible, but a simulated
    # trajectory that leaves the workspace can read it, so the DFA must be defined on it
    regions = {"l1": {"lo": [0, 0], "hi": [3, 1]}, "l2": {"lo": [2, 0], "hi": [4, 1]}}
    lab = labeller(regions, {"lo": [-1, -1], "hi": [1.5, 5]})
    both = frozenset({"l1", "l2"})
    assert both not in lab.feasible and both in lab.label_alphabet
    assert lab.feasible == {frozenset(), frozenset({"l1"})}
    assert lab.label_alphabet == {frozenset(), frozenset({"l1"}), frozenset({"l2"}), both}
    assert labeller().label_alphabet == labeller().feasible  # no workspace: the same


NAMES = [
    "l1",
    "goal_2",
    "truth",
    "x",
    "u",
    "not",
    "l1_last",
    "true",
    "false",
    "last",
    "lastx",
    "last_goal",
    "truex",
    "falsey",
    "Last",
    "L1",
    "l-1",
    "1a",
    "_a",
    "a b",
    "",
]


@pytest.mark.parametrize("name", NAMES)
def test_a_region_name_is_accepted_exactly_when_the_formula_can_use_it_as_an_atom(name):
    from nnltl_plugins.dfa.formula import parse_formula

    try:
        usable = parse_formula(f"F {name}").find_labels() == [name]
    except SpecError:  # not even a formula
        usable = False
    regions = {name: {"lo": [0, 0], "hi": [1, 1]}}
    if usable:
        assert labeller(regions).names == (name,)
    else:
        with pytest.raises(SpecError, match="region name") as info:
            labeller(regions)
        assert "\n" not in str(info.value)


@pytest.mark.parametrize("key", [True, False, 1])
def test_a_yaml_value_as_region_key_is_rejected_with_the_reason(key):
    with pytest.raises(SpecError, match=f"region name {key!r} is a {type(key).__name__}, not a name: YAML reads"):
        labeller({key: {"lo": [0, 0], "hi": [1, 1]}})
