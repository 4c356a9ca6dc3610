"""A tracked run's name, closing tags and params: what differs between runs first, the verdict and why in front."""

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig

from nnltl.compose.composition import ModeAttempt
from nnltl.compose.record import RunRecord, Verdict
from nnltl.compose.verdict import Attempt, Counterexample, Outcome
from nnltl.config.paths import CONF_DIR
from nnltl.run.run_names import closing_params, closing_tags, outcome, run_name, sweep_name, swept_name

FORMULA = "F l2 & (!l2 U l1)"


@pytest.fixture
def hydra_run():
    """compose(overrides) as a Hydra run sees it: HydraConfig set (its choices, its task overrides)."""

    def make(*overrides: str):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name="config", overrides=list(overrides), return_hydra_config=True)
        HydraConfig.instance().set_config(cfg)
        return cfg

    yield make
    HydraConfig.instance().cfg = None


def test_single_runs_of_different_compositions_differ_in_their_first_words(hydra_run):
    time_name = run_name(hydra_run("+experiment=paper_example"))
    event_name = run_name(hydra_run("+experiment=paper_example", "composition=event", "plots.enabled=false"))
    assert time_name == f"{FORMULA} · auto · lp · paper_example"  # the default composition
    time_name = run_name(hydra_run("+experiment=paper_example", "composition=time"))
    assert time_name == f"time · {FORMULA} · lp · paper_example"
    assert event_name == f"event · {FORMULA} · lp · paper_example"  # how a run runs (plots) is left out


def test_a_jobs_overrides_come_first_by_their_last_key_part(hydra_run):
    name = run_name(
        hydra_run(
            "+experiment=paper_example",
            "spec.initial_set.center=[0.4,0.2]",
            "horizon_cap=2",
            "reach=interval",
            "tracking=none",
        )
    )
    assert name == f"center=[0.4,0.2] · horizon_cap=2 · interval · {FORMULA} · auto · paper_example"
    swept = run_name(hydra_run("+experiment=paper_example", "spec.formula='F l1'"))
    assert swept == "formula=F l1 · auto · lp · paper_example"  # the formula once, where the override puts it


def test_a_sweeps_parent_is_named_by_its_sweep_and_at_its_end_by_its_verified_jobs(hydra_run):
    cfg = hydra_run("+experiment=case1", "+sweep=case1_grid", "horizon_cap=30")
    assert sweep_name(cfg) == "sweep case1_grid · horizon_cap=30 · case1"
    assert swept_name(sweep_name(cfg), 12, 16) == "sweep case1_grid: 12/16 verified · horizon_cap=30 · case1"


def test_a_long_name_is_cut_to_what_mlflows_database_stores(hydra_run):
    formula = " & ".join(f"F l{k}" for k in range(60))
    name = run_name(hydra_run("+experiment=paper_example", f"spec.formula='{formula}'"))
    assert len(name) == 250 and name.startswith("formula=F l0 & F l1") and name.endswith("\u2026")
    assert len(closing_tags(name, RunRecord(Verdict.VERIFIED, formula=formula))["mlflow.runName"]) == 250


def failed(explanation: str | None, src: str = "1", dst: str = "2") -> RunRecord:
    cex = (
        Counterexample(
            True, 100, goal_not_reached=100, explanation=explanation, kind="goal_not_reached", x0=[0.1, 0.0], step=2
        )
        if explanation
        else None
    )
    return RunRecord(
        Verdict.NOT_VERIFIED,
        formula=FORMULA,
        attempts=[Attempt(src, dst, "xi1", Outcome.GOAL_NOT_REACHED, 2, "d", 0.0, 0.0, None, 0, counterexample=cex)],
    )


def test_the_verdict_and_why_lead_the_name_and_are_params():
    name = f"horizon_cap=2 · {FORMULA} · time · lp · paper_example"
    verified = RunRecord(Verdict.VERIFIED, formula=FORMULA)
    real = failed("real_failure")
    for record, lead, why in (
        (verified, "✓", "verified"),
        (real, "✗ real failure", "real failure"),
        (RunRecord.failed(None, "bad"), "! error", "error"),
    ):
        tags = closing_tags(name, record)
        assert tags["mlflow.runName"] == f"{lead} · {name}" and tags["verdict"] == record.verdict.value
        assert tags["mlflow.note.content"].startswith(f"**{lead}** ({record.verdict.value})\n\n```\nverdict: ")
        assert closing_params(record) == {"verdict": record.verdict.value, "why": why}
    verified.composition = "event"  # an auto run the event composition decided
    assert closing_params(verified) == {"verdict": "verified", "why": "verified", "decided_by": "event"}


def test_an_event_triggered_failure_has_a_why_too():
    """Its attempts name a DFA state, not an edge: undecided (an event search simulates no counterexample)."""
    event = RunRecord(
        Verdict.NOT_VERIFIED, attempts=[ModeAttempt("1", "xi1", 0, Outcome.GOAL_NOT_REACHED, 2, "d", 0.0)]
    )
    assert outcome(event) == "undecided"
    assert outcome(failed("real_failure", "2", "2")) == "undecided"  # a self-loop is no reason
