"""summary.md: a table narrow enough for a markdown preview, each job's details below it; event-triggered jobs too."""

import json
from pathlib import Path

from nnltl_plugins.tracking.sweep_summary import collect, markdown, rows, write_tables

TIME = {"verdict": "verified", "strategy": [{"controller": "xi1", "horizon": 3, "from": "1", "to": "2"}],
        "attempts": [{"from": "1", "to": "2", "controller": "xi1", "outcome": "verified", "step": 3}],
        "search": {"reach_calls": 1}, "timings": {"total": 0.5, "reach": 0.25}}
EVENT = {"verdict": "verified", "strategy": {"mode": {"1": "xi1", "2": "xi2"}, "pieces": 4},
         "attempts": [{"state": "1", "controller": "xi1", "from_step": 0, "outcome": "verified", "step": 5}],
         "timings": {"total": 0.75}}


def write_sweep(root: Path) -> Path:
    for k, (composition, result) in enumerate((("time", TIME), ("event", EVENT))):
        job = root / str(k)
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "overrides.yaml").write_text(f"- spec.initial_set.center=[0,{k}]\n- composition={composition}\n")
        (job / "result.json").write_text(json.dumps(result))
    return root


def test_the_markdown_table_has_few_columns_and_the_details_follow_it(tmp_path):
    md = markdown(collect(write_sweep(tmp_path)))
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert table == ["| job | center | composition | verdict | why | strategy | total s |",
                     "| 0 | [0,0] | time | verified | verified | xi1 x3 | 0.50 |",
                     "| 1 | [0,1] | event | verified | verified | 1: xi1, 2: xi2 | 0.75 |"]
    assert "## Job 0: center=[0,0], composition=time\n\n- xi1 1->2: verified at step 3\n- reach calls: 1\n" \
           "- seconds: total 0.500, reach 0.250\n" in md
    assert "## Job 1: center=[0,1], composition=event\n\n- xi1 in 1: verified at step 5\n" in md


def test_the_csv_keeps_every_column_and_reads_event_jobs(tmp_path):
    jobs = collect(write_sweep(tmp_path))
    header, body = rows(jobs)
    assert header[:3] == ["job", "spec.initial_set.center", "composition"] and "reach_s" in header
    assert body[1][header.index("strategy")] == "1: xi1, 2: xi2" and body[1][header.index("attempts")] == "xi1 in 1: verified at 5"
    assert [p.name for p in write_tables(jobs, tmp_path, "summary")] == ["summary.md", "summary.csv"]
