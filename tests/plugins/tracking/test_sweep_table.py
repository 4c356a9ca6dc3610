"""The sweep's summary table: one row per job."""

from nnltl_plugins.tracking.sweep_summary import Job, rows


def test_the_attempts_column_names_each_jobs_dfa_states():
    """Jobs of a formula sweep number their DFAs apart: each attempt names what its states mean in its job."""
    attempt = {"from": "1", "to": "2", "controller": "xi1", "outcome": "verified", "step": 3}
    named = {"verdict": "verified", "attempts": [attempt], "dfa": {"state_names": {"1": "start", "2": "accepting for good"}}}
    jobs = [Job("0", {}, named, None), Job("1", {}, {"verdict": "not_verified", "attempts": [attempt]}, None)]
    header, body = rows(jobs)
    column = header.index("attempts")
    assert [row[column] for row in body] == ["xi1 1 start -> 2 accepting for good: verified at 3", "xi1 1 -> 2: verified at 3"]
