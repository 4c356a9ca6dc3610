"""The printed summary: readable, each distinct failure once."""

from nnltl.results import format_summary


def attempt(t0: int, detail: str = "R_3 may read {l3}, which moves the DFA out of 1: touches l3") -> dict:
    return {"from": "1", "to": "2", "controller": "xi1", "outcome": "enters_forbidden", "step": 3, "detail": detail, "t0": t0}


def test_repeated_failures_are_printed_once_with_their_count_and_start_steps():
    text = format_summary({"verdict": "not_verified", "formula": "F l1", "attempts": [attempt(t) for t in range(25)]})
    lines = [line for line in text.splitlines() if "enters_forbidden" in line]
    assert len(lines) == 1 and "[25 times, from steps 0, 1, 2, 3, 4, 5, 6, 7, ...]" in lines[0]


def test_different_failures_stay_apart():
    text = format_summary({"verdict": "not_verified", "formula": "F l1", "attempts": [attempt(0), attempt(2, "R_3 leaves the workspace")]})
    assert len([line for line in text.splitlines() if "enters_forbidden" in line]) == 2 and "times" not in text
