"""composition=auto: the order it tries compositions in, the shared reach cache, the caps, the skip on a real
failure that rules out every mode map, and its record."""

from dataclasses import replace
from typing import ClassVar

import numpy as np
import pytest

from nnltl.compose.record import RunRecord
from nnltl.errors import ConfigError
from nnltl.reach.cache import CachedReach
from nnltl.run.orchestrator import run, run_record
from nnltl.sets import Box
from nnltl_plugins.composition import auto
from nnltl_plugins.reach.lp import LPReach
from tests.helpers import paper_example_cfg

QUIET = ("tracking=none", "plots.enabled=false")
# A vertical strip l2 between X0 (about the origin) and l1: both controllers fly to positive x and cross it before
# they reach l1, so every trajectory under either reads l2 first and the DFA of `F l2 & (!l2 U l1)` moves from its
# start state straight into the rejecting sink.
STRIP = "spec.regions.l2={lo: [0.3, -1.0], hi: [1.5, 7.0]}"


SPEND = ("horizon_cap=2", "counterexample.first=0")  # too short for either; time computes reach sets (no refutation)


class CountingReach(LPReach):
    """lp counting its reach() calls (the backend calls a cache saves), in `calls` of the class."""

    calls: ClassVar[list[tuple[str, int]]] = []

    def reach(self, system, controller, initial_set, t0=0):
        CountingReach.calls.append((controller.name, t0))
        return super().reach(system, controller, initial_set, t0)


def auto_run(*overrides: str):
    result = run(paper_example_cfg(*QUIET, *overrides))
    return result, run_record(result).to_dict()


def test_auto_is_the_default_and_stops_at_the_first_verified_composition():
    result, data = auto_run()
    assert result.composition.kind == "auto" and result.verified
    assert [c["kind"] for c in data["compositions"]] == ["time"]  # verified: event is never started
    assert data["composition"] == "time" and data["compositions"][0]["deciding"]
    assert isinstance(data["strategy"], list) and data["validation"]["rejected_words"] == 0  # time's validation


def test_the_order_is_configurable_and_each_composition_keeps_its_settings():
    _, data = auto_run("composition.order=[event,time]", "composition.event.refinements=0")
    assert [c["kind"] for c in data["compositions"]] == ["event"] and data["composition"] == "event"
    assert data["strategy"]["kind"] == "event" and data["validation"]["outside_tube"] == 0  # event's validation
    assert data["search"]["refinements"] == 0


def test_a_composition_that_cannot_start_is_recorded_and_the_next_one_runs():
    # X0 straddles l1's border: the time composition has no first symbol, the event composition starts in the
    # DFA's initial state
    _, data = auto_run("spec.initial_set.center=[2.4,2.4]")
    time_entry, event_entry = data["compositions"]
    assert time_entry["verdict"] == "not_started" and "cannot start" in time_entry["reason"]
    assert event_entry["kind"] == "event" and event_entry["deciding"] and data["composition"] == "event"
    assert data["dfa"]["search_root"] == data["dfa"]["initial"]


def test_the_shared_cache_saves_backend_calls():
    # horizon 2 is too short for either: time tries each controller from X0 at step 0, and so does event
    counts = {}
    for share in ("true", "false"):
        CountingReach.calls.clear()
        _, data = auto_run(
            "horizon_cap=2",
            "counterexample.first=0",  # time computes its reach sets, refuting nothing by simulation first
            f"composition.share_reach={share}",
            "reach._target_=tests.plugins.composition.test_auto.CountingReach",
        )
        assert [c["verdict"] for c in data["compositions"]] == ["not_verified", "not_verified"]
        counts[share] = len(CountingReach.calls)
        if share == "true":
            assert data["compositions"][1]["cache"]["hits"] >= 1  # event served from what time computed
    assert counts["true"] < counts["false"], counts


def test_the_overall_budget_caps_the_next_composition_and_skips_it_once_spent():
    _, first = auto_run(*SPEND)
    time_calls = first["compositions"][0]["reach_calls"]
    assert time_calls > 0
    _, data = auto_run(*SPEND, f"composition.max_reach_calls={time_calls + 2}")
    event_entry = data["compositions"][1]
    assert event_entry["reach_calls"] <= 2 and data["search"]["caps_hit"] == ["max_reach_calls"]
    assert data["search"]["reach_calls_all"] <= time_calls + 2
    _, data = auto_run(*SPEND, f"composition.max_reach_calls={time_calls}")
    assert data["compositions"][1]["verdict"] == "skipped" and "budget" in data["compositions"][1]["reason"]


def test_the_overall_horizon_cap_lowers_a_sub_composition_s_own():
    _, data = auto_run("composition.order=[event]", "composition.horizon_cap=3", "composition.event.horizon_cap=20")
    assert data["search"]["horizon_cap"] == 3 and data["compositions"][0]["verdict"] == "not_verified"
    _, data = auto_run("composition.order=[event]", "composition.event.horizon_cap=20")
    assert data["search"]["horizon_cap"] == 20 and data["compositions"][0]["verdict"] == "verified"


def test_event_is_skipped_when_time_s_real_failures_rule_out_every_mode_map():
    result, data = auto_run(STRIP)
    time_entry, event_entry = data["compositions"]
    assert time_entry["verdict"] == "not_verified" and "real failure" in time_entry["reason"]
    assert event_entry["verdict"] == "skipped" and "every mode map fails" in event_entry["reason"]
    assert "xi1 from x0" in event_entry["reason"] and "xi2 from x0" in event_entry["reason"]
    assert data["composition"] == "time" and time_entry["deciding"] and not result.verified
    # and it is right to: the event composition alone fails too
    _, alone = auto_run(STRIP, "composition.order=[event]")
    assert alone["verdict"] == "not_verified"


def test_every_controller_needs_a_trajectory_into_the_sink():
    result, _ = auto_run(STRIP, "composition.order=[time]")
    problem, automaton = result.problem, result.automaton
    none = np.zeros((0, 2))
    # time tried xi1 only from the start state (l1's controller): its counterexample covers xi1, not xi2
    assert auto.ruled_out_in_root(problem, automaton, result.attempts, none, 20) is None
    samples = problem.initial_set.sample(50, np.random.default_rng(0))
    assert auto.ruled_out_in_root(problem, automaton, result.attempts, samples, 20) is not None
    assert auto.ruled_out_in_root(problem, automaton, [], samples, 20) is not None  # samples alone do
    assert auto.ruled_out_in_root(problem, automaton, [], samples, 0) is None  # not within 0 steps


def test_a_trajectory_counts_only_from_x0_and_straight_from_the_start_state_into_the_sink():
    result, _ = auto_run(STRIP, "composition.order=[time]")
    problem, automaton = result.problem, result.automaton
    a = next(a for a in result.attempts if a.counterexample is not None and a.counterexample.found)
    x0 = np.asarray([a.counterexample.x0])
    hit = auto.sink_trajectory(problem, automaton, a.controller, x0, a.counterexample.step)
    assert hit is not None and hit[1] == a.counterexample.step
    outside = x0 - [0.5, 0.0]  # left of X0, in no region: its trajectory too crosses the strip, but it is no x0
    wider = replace(problem, initial_set=Box([-1.0, -1.0], [0.2, 0.2]))  # an X0 that holds it
    assert auto.sink_trajectory(wider, automaton, a.controller, outside, 50) is not None
    assert auto.sink_trajectory(problem, automaton, a.controller, outside, 50) is None
    assert auto.sink_trajectory(problem, automaton, a.controller, x0, a.counterexample.step - 1) is None
    # without the strip, xi1 reaches l1 first: the DFA leaves the start state for a state that is not a sink
    result, _ = auto_run("composition.order=[time]")
    samples = result.problem.initial_set.sample(50, np.random.default_rng(0))
    assert auto.sink_trajectory(result.problem, result.automaton, "xi1", samples, 20) is None


def test_the_record_of_an_auto_run_reads_back():
    _, data = auto_run(STRIP)
    back = RunRecord.from_dict(data)
    assert back.compositions == data["compositions"] and back.composition == "time"
    assert back.to_dict()["compositions"] == data["compositions"]
    assert back.metrics()["reach_calls"] == sum(c.get("reach_calls", 0) for c in data["compositions"])
    v2 = {k: v for k, v in data.items() if k != "compositions"} | {"record_version": 2}
    old = RunRecord.from_dict(v2)
    assert [c["kind"] for c in old.compositions] == ["time"] and old.compositions[0]["deciding"]


def test_the_summary_says_which_composition_decided():
    from nnltl.run.results import format_summary

    _, data = auto_run(STRIP)
    text = format_summary(RunRecord.from_dict(data))
    assert "time composition)" in text.splitlines()[0]
    assert "composition time: not verified" in text and "[decides]" in text
    assert "composition event: skipped" in text


@pytest.mark.parametrize(
    "bad, message",
    [
        ("composition.order=[]", "at least one"),
        ("composition.order=[time,time]", "twice"),
        ("composition.order=[space]", "unknown composition"),
        ("composition.max_reach_calls=0", "positive"),
    ],
)
def test_bad_settings_are_one_line_config_errors(bad, message):
    from nnltl.config.stages import instantiate_stage

    with pytest.raises(ConfigError, match=message):
        instantiate_stage(paper_example_cfg(bad).composition, "composition")


def test_share_reach_false_gives_each_composition_a_cache_of_its_own():
    cache = CachedReach(LPReach())
    own = auto.fresh_cache(cache)
    assert own.memory is not cache.memory and own.inner is cache.inner and own.stats is cache.stats
