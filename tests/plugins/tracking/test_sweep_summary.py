"""The sweep summary reads every job's result.json: both compositions, verified or not, and files it cannot read;
summary.md is a table narrow enough for a markdown preview, each job's details below it."""

import csv
import json
import logging
import shutil
from pathlib import Path

import pytest

from nnltl.compose.composition import ModeAttempt
from nnltl.compose.record import DFAInfo, RunRecord, Verdict
from nnltl.compose.tube import EventStrategy
from nnltl.compose.verdict import Attempt, Outcome, TimeStrategy
from nnltl_plugins.tracking.sweep_summary import Job, collect, markdown, plot_map, rows, write_tables
from tests.helpers import event_run


@pytest.fixture(scope="module")
def event_sweep(tmp_path_factory) -> Path:
    """A sweep dir of two event-triggered jobs of the paper example: 0 not verified (horizon cap 2), 1 verified."""
    root = tmp_path_factory.mktemp("sweep")
    for k, (verdict, cap) in enumerate([("not_verified", 2), ("verified", 20)]):
        job = root / str(k)
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "overrides.yaml").write_text(f"- composition=event\n- composition.horizon_cap={cap}\n")
        event_run(job, verdict)
    return root


def test_event_jobs_verified_or_not_are_rows_of_the_summary_and_cells_of_the_map(event_sweep, tmp_path):
    sweep = shutil.copytree(event_sweep, tmp_path / "sweep")
    jobs = collect(sweep)
    assert [j.outcome for j in jobs] == ["undecided", "verified"]  # an event search simulates no counterexample
    header, body = rows(jobs)
    table = [dict(zip(header, row, strict=True)) for row in body]
    assert [r["composition.horizon_cap"] for r in table] == ["2", "20"]
    assert (
        table[1]["strategy"] == "mode 1: xi1, 2: xi2"
        and "xi2 in state 2 (after l1): verified at 5" in table[1]["attempts"]
    )
    assert table[0]["strategy"] == "" and "xi1 in state 1 (start): goal_not_reached at 2" in table[0]["attempts"]
    md, path = write_tables(jobs, sweep, "summary")
    with path.open() as f:
        assert [r["verdict"] for r in csv.DictReader(f)] == ["not_verified", "verified"]
    assert "2 jobs, 1 verified, 1 not_verified" in md.read_text()
    assert plot_map(jobs, sweep / "verdict_map.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("text", ["", '{"verd', "[1, 2]", '{"verdict": "maybe"}'])
def test_a_result_json_that_cannot_be_read_is_a_missing_job_with_a_warning(event_sweep, tmp_path, caplog, text):
    sweep = shutil.copytree(event_sweep, tmp_path / "sweep")
    (sweep / "0" / "result.json").write_text(text)  # e.g. left empty by a disk that filled up
    with caplog.at_level(logging.WARNING, logger="nnltl.sweep"):
        jobs = collect(sweep)
    assert [j.verdict for j in jobs] == ["missing", "verified"]
    assert "result.json cannot be read" in jobs[0].error
    (message,) = [r.getMessage() for r in caplog.records if r.name == "nnltl.sweep"]
    assert "0/result.json cannot be read" in message and "counts as missing" in message
    header, body = rows(jobs)
    assert dict(zip(header, body[0], strict=True))["verdict"] == "missing"
    assert json.loads((sweep / "1" / "result.json").read_text())["verdict"] == "verified"


def test_the_attempts_column_names_each_jobs_dfa_states():
    """Jobs of a formula sweep number their DFAs apart: each attempt names what its states mean in its job."""
    named = decided(None, [EDGE], names={"1": "start", "2": "accepting for good"})
    jobs = [Job("0", {}, named, None), Job("1", {}, RunRecord(Verdict.NOT_VERIFIED, attempts=[EDGE]), None)]
    header, body = rows(jobs)
    column = header.index("attempts")
    assert [row[column] for row in body] == [
        "xi1 1 start -> 2 accepting for good: verified at 3",
        "xi1 1 -> 2: verified at 3",
    ]


def decided(strategy, attempts, names=None, **kwargs) -> RunRecord:
    """A verified run's record over the two-state DFA of F l1."""
    return RunRecord(
        Verdict.VERIFIED,
        formula="F l1",
        strategy=strategy,
        root="1",
        attempts=attempts,
        dfa=DFAInfo(["1", "2"], "1", "1", ["2"], [], [], [], [], state_names=names or {}),
        **kwargs,
    )


EDGE = Attempt("1", "2", "xi1", Outcome.VERIFIED, 3, "", 0.0, 0.0, None, 0)
TIME = decided(
    TimeStrategy([EDGE]), [EDGE], search={"reach_calls": 1}, timings={"total": 0.5, "reach": 0.25}, composition="time"
).to_dict()
EVENT = decided(
    EventStrategy({"1": "xi1", "2": "xi2"}, {}, 5, 5, None),
    [ModeAttempt("1", "xi1", 0, Outcome.VERIFIED, 5, "", 0.0)],
    timings={"total": 0.75},
    composition="event",
).to_dict()


def write_sweep(root: Path) -> Path:
    for k, (composition, result) in enumerate((("time", TIME), ("event", EVENT))):
        job = root / str(k)
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "overrides.yaml").write_text(
            f"- spec.initial_set.center=[0,{k}]\n- composition={composition}\n"
        )
        (job / "result.json").write_text(json.dumps(result))
    return root


def test_the_markdown_table_has_few_columns_and_the_details_follow_it(tmp_path):
    md = markdown(collect(write_sweep(tmp_path)))
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert table == [
        "| job | center | composition | verdict | why | strategy | total s |",
        "| 0 | [0,0] | time | verified | verified | xi1 x3 | 0.50 |",
        "| 1 | [0,1] | event | verified | verified | mode 1: xi1, 2: xi2 | 0.75 |",
    ]
    assert (
        "## Job 0: center=[0,0], composition=time\n\n- xi1 1 -> 2: verified at step 3\n- reach calls: 1\n"
        "- seconds: total 0.500, reach 0.250\n" in md
    )
    assert "## Job 1: center=[0,1], composition=event\n\n- xi1 in state 1: verified at step 5\n" in md


def test_the_csv_keeps_every_column(tmp_path):
    jobs = collect(write_sweep(tmp_path))
    header, body = rows(jobs)
    assert header[:3] == ["job", "spec.initial_set.center", "composition"] and "reach_s" in header
    assert body[1][header.index("strategy")] == "mode 1: xi1, 2: xi2"
    assert [p.name for p in write_tables(jobs, tmp_path, "summary")] == ["summary.md", "summary.csv"]
