"""SetTrace: every set up to the limit, then a doubling stride and always the latest set."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nnltl.reach.trace import SetTrace
from nnltl.sets import Box


def boxes(n: int) -> list[Box]:
    return [Box([t], [t + 1.0]) for t in range(1, n + 1)]


def test_up_to_the_limit_every_set_is_kept():
    sets = boxes(5)
    trace = SetTrace(sets, limit=5)
    assert len(trace) == 5 and trace.complete and trace.items() == list(zip(range(1, 6), sets, strict=True))
    assert trace.at(3) is sets[2] and trace.last is sets[-1]


@settings(deadline=None, max_examples=100)  # building up to 2000 boxes: no per-example deadline on a loaded machine
@given(st.integers(1, 2000), st.integers(1, 64))
def test_a_long_trace_keeps_at_most_the_limit_on_a_stride_grid_and_the_latest(n, limit):
    sets = boxes(n)
    trace = SetTrace(sets, limit=limit)
    steps = [t for t, _ in trace.items()]
    assert len(trace) == n and len(steps) <= limit
    assert steps[-1] == n and trace.last is sets[-1]
    assert all(t % trace.stride == 0 for t in steps[:-1]) and steps == sorted(set(steps))
    assert all(trace.at(t) is sets[t - 1] for t in steps)
    assert trace.stride == 1 or len(steps) >= limit // 2  # thinned only as far as the limit needs


def test_prefix_ends_at_a_kept_step():
    sets = boxes(40)
    trace = SetTrace(sets, limit=8)  # stride 8: steps 8, 16, 24, 32 and 40
    cut = trace.prefix(16)
    assert len(cut) == 16 and cut.last is sets[15] and [t for t, _ in cut.items()] == [8, 16]
    with pytest.raises(ValueError):
        trace.prefix(17)


def test_without_a_limit_nothing_is_dropped():
    trace = SetTrace(boxes(1000))
    assert trace.complete and len(trace.items()) == 1000
