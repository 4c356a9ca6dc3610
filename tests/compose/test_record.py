"""The typed run record: result.json keys, the failed-run form, and the metrics a tracker logs."""

import json
import re

import pytest

from nnltl.compose.composition import ModeAttempt
from nnltl.compose.record import READABLE_VERSIONS, RECORD_VERSION, DFAInfo, RecordError, RunRecord, Verdict
from nnltl.compose.verdict import Attempt, Outcome, Refinement, TimeStrategy
from nnltl.sets import Box
from tests.helpers import event_run


def record() -> RunRecord:
    x0 = Box([0, 0], [1, 1])
    step = Attempt(
        "1", "2", "xi1", Outcome.VERIFIED, 4, "", 0.1, 0.05, x0, 0, [x0] * 4, refinement=Refinement(1, {"budget": 64})
    )
    dfa = DFAInfo(["1", "2"], "1", "1", ["2"], [], [["1", "2", [["l1"]]]], [], [[], ["l1"]])
    return RunRecord(
        Verdict.VERIFIED,
        name="demo",
        seed=0,
        formula="F l1",
        edge_rule="settle",
        strategy=TimeStrategy([step]),
        root="1",
        attempts=[step],
        dfa=dfa,
        search={"reach_calls": 2},
        timings={"search": 0.5, "total": 1.0},
        composition="time",
    )


def test_result_json_keeps_the_documented_keys():
    out = record().to_dict()
    assert list(out)[:4] == ["verdict", "formula", "edge_rule", "composition"]
    assert out["verdict"] == "verified" and out["composition"] == "time" and out["total_horizon"] == 4
    assert out["strategy"] == [
        {
            "controller": "xi1",
            "horizon": 4,
            "from": "1",
            "to": "2",
            "t0": 0,
            "refinement": {"level": 1, "settings": {"budget": 64}},
        }
    ]
    assert out["dfa_path"] == ["1", "2"] and out["attempts"][0]["refinement"]["level"] == 1
    for key in ("validation", "dfa", "search", "warnings", "timings", "versions", "name", "seed", "plots"):
        assert key in out


def test_dfa_states_are_named_in_result_json_beside_every_state_a_step_or_attempt_names():
    r = record()
    r.dfa.state_names = {"1": "start", "2": "accepting for good"}
    out = r.to_dict()
    assert out["dfa"]["state_names"] == {"1": "start", "2": "accepting for good"} and out["dfa"]["states"] == ["1", "2"]
    for entry in (out["strategy"][0], out["attempts"][0]):
        assert (entry["from"], entry["from_name"], entry["to"], entry["to_name"]) == (
            "1",
            "start",
            "2",
            "accepting for good",
        )
    r.attempts = [
        ModeAttempt("1", "xi1", 0, Outcome.VERIFIED, 4, "", 0.1)
    ]  # an event-triggered attempt names one state
    assert r.to_dict()["attempts"][0]["state_name"] == "start"


def test_metrics_are_numbers_with_the_verdict_as_one_or_zero():
    m = record().metrics()
    assert m == {
        "verdict": 1.0,
        "seconds_search": 0.5,
        "seconds_total": 1.0,
        "reach_calls": 2.0,
        "dfa_states": 2.0,
        "dfa_edges": 1.0,
        "dfa_pruned_edges": 0.0,
    }


def test_a_failed_run_records_only_its_error():
    r = RunRecord.failed("demo", "spec.formula is missing")
    assert r.to_dict() == {
        "verdict": "error",
        "error": "spec.formula is missing",
        "name": "demo",
        "record_version": RECORD_VERSION,
    }
    assert r.metrics() == {"verdict": 0.0}


@pytest.mark.parametrize("verdict", ["verified", "not_verified"])
def test_an_event_run_records_its_composition_verified_or_not(tmp_path, verdict):
    code, summary = event_run(tmp_path, verdict)
    written = json.loads((tmp_path / "result.json").read_text())
    assert code == 0 and written == json.loads(json.dumps(summary))
    assert written["composition"] == "event" and all("state" in a for a in written["attempts"])
    assert isinstance(written["strategy"], dict) == (verdict == "verified")


def round_trip(data: dict) -> dict:
    """result.json's contents read back typed and written again."""
    return RunRecord.from_dict(json.loads(json.dumps(data))).to_dict()


@pytest.mark.parametrize("verdict", ["verified", "not_verified"])
def test_an_event_record_reads_back_as_it_was_written(tmp_path, verdict):
    _, _summary = event_run(tmp_path, verdict)
    written = json.loads((tmp_path / "result.json").read_text())
    assert round_trip(written) == written
    record = RunRecord.read(tmp_path / "result.json")
    assert record.verdict.value == verdict and all(isinstance(a, ModeAttempt) for a in record.attempts)
    assert (record.strategy is not None) == (verdict == "verified")


def test_time_records_verified_or_not_read_back_as_they_were_written(tmp_path):
    """A verified run, one whose failed edges carry counterexamples and refinements, and a bad-input error."""
    from nnltl.run.app import execute
    from tests.helpers import cfg_for

    for k, overrides in enumerate(
        [
            ("+experiment=paper_example",),
            ("+experiment=case3",),
            ("+experiment=paper_example", "composition=time", "spec.initial_set.center=[2.4,2.4]"),  # time cannot start
        ]
    ):
        run = tmp_path / str(k)
        run.mkdir()
        execute(cfg_for(*overrides, "tracking=none", "plots.enabled=false", "validation.samples=200"), run)
        written = json.loads((run / "result.json").read_text())
        assert round_trip(written) == written
    assert [json.loads((tmp_path / str(k) / "result.json").read_text())["verdict"] for k in range(3)] == [
        "verified",
        "not_verified",
        "error",
    ]
    failed = RunRecord.read(tmp_path / "1" / "result.json")
    assert any(a.counterexample is not None and a.counterexample.found for a in failed.attempts)


def test_a_typed_record_and_an_interrupted_one_read_back_as_they_were_written():
    assert round_trip(record().to_dict()) == record().to_dict()
    interrupted = RunRecord.failed("demo", "interrupted")
    interrupted.reason, interrupted.attempts, interrupted.timings = "interrupted", record().attempts, {"search": 0.25}
    assert round_trip(interrupted.to_dict()) == interrupted.to_dict()


@pytest.mark.parametrize("version", [None, 1, RECORD_VERSION + 1, str(RECORD_VERSION)])
def test_a_record_of_another_version_is_refused_in_one_line(tmp_path, version):
    data = record().to_dict()
    if version is None:
        del data["record_version"]  # written before records had versions
    else:
        data["record_version"] = version
    (tmp_path / "result.json").write_text(json.dumps(data))
    with pytest.raises(RecordError) as exc:
        RunRecord.read(tmp_path / "result.json")
    message = str(exc.value)
    assert "\n" not in message and str(tmp_path / "result.json") in message and "record version" in message
    assert f"reads version(s) {', '.join(map(str, READABLE_VERSIONS))}" in message


def test_a_malformed_record_is_refused_in_one_line(tmp_path):
    data = record().to_dict()
    del data["attempts"][0]["outcome"]
    with pytest.raises(RecordError, match=re.escape("x/result.json cannot be read: it has no key 'outcome'")):
        RunRecord.from_dict(data, "x/result.json")
