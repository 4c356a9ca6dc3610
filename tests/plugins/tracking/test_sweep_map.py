"""The verdict map: each cell coloured and marked by why its job ended as it did, regions under the cells."""

import json
from pathlib import Path

import pytest
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from nnltl.compose.record import DFAInfo, RunRecord, Verdict
from nnltl.compose.verdict import Attempt, Counterexample, Outcome
from nnltl_plugins.tracking.sweep_summary import OUTCOME_MARKS, collect, plot_map

REGIONS = "regions:\n    l1: {lo: [0.2, 2.5, 0.5], hi: [1.2, 3.5, 1.5], dims: [0, 1, 2]}\n    l3: {lo: [1.8, 0.2, 0.0], hi: [2.0, 0.4, 1.8]}\n  region_dims: [0, 1, 2]\n"


def failed(explanation: str) -> dict:
    cex = Counterexample(explanation == "real_failure", 10, explanation=explanation)
    return RunRecord(
        Verdict.NOT_VERIFIED,
        formula="F l1",
        root="1",
        dfa=DFAInfo(["1", "2"], "1", "1", ["2"], [], [], [], []),
        attempts=[Attempt("1", "2", "xi1", Outcome.ENTERS_FORBIDDEN, 3, "", 0.0, 0.0, None, 0, counterexample=cex)],
    ).to_dict()


RESULTS = [
    RunRecord(Verdict.VERIFIED).to_dict(),
    failed("real_failure"),
    failed("loose_sets"),
    failed("no_common_switching_time"),
]


def write_sweep(
    root: Path, centres: list[tuple[float, float]], results: list[dict], formulas: list[str] | None = None
) -> Path:
    for k, ((px, py), result) in enumerate(zip(centres, results, strict=True)):
        job = root / str(k)
        (job / ".hydra").mkdir(parents=True)
        formula = formulas[k] if formulas else "F l1"
        (job / ".hydra" / "config.yaml").write_text(
            f"spec:\n  formula: {formula}\n  initial_set: {{center: [{px}, {py}, 2.9]}}\n  " + REGIONS
        )
        overrides = [f"x0_center.px={px}", f"x0_center.py={py}"] + ([f"spec.formula='{formula}'"] if formulas else [])
        (job / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
        (job / "result.json").write_text(json.dumps({**result, "timings": {"total": 1.0 + k}}))
    return root


@pytest.fixture
def saved(monkeypatch) -> list[Figure]:
    figures: list[Figure] = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *args, **kwargs: figures.append(fig))
    return figures


def test_each_cell_carries_its_reason_as_a_mark_and_the_legend_explains_the_marks(tmp_path, saved):
    jobs = collect(write_sweep(tmp_path, [(0.5, 0.5), (0.5, 1.5), (1.5, 0.5), (1.5, 1.5)], RESULTS))
    assert [j.outcome for j in jobs] == ["verified", "real failure", "conservatism", "no common H"]
    plot_map(jobs, tmp_path / "map.png")
    ax = saved[-1].axes[0]
    marks = {tuple(t.get_position()): t.get_text() for t in ax.texts if t.get_gid() == "outcome mark"}
    assert marks == {
        (0.5, 0.5): OUTCOME_MARKS["verified"],
        (0.5, 1.5): OUTCOME_MARKS["real failure"],
        (1.5, 0.5): OUTCOME_MARKS["conservatism"],
        (1.5, 1.5): OUTCOME_MARKS["no common H"],
    }
    assert len(set(OUTCOME_MARKS.values())) == len(OUTCOME_MARKS)  # a mark tells its reason apart
    legend = [t.get_text() for t in saved[-1].legends[0].get_texts()]
    assert {f"{OUTCOME_MARKS[v]} {v}" for v in ("verified", "real failure", "conservatism", "no common H")} <= set(
        legend
    )


def test_the_regions_lie_under_the_cells_named_outside_thin_ones(tmp_path, saved):
    plot_map(collect(write_sweep(tmp_path, [(0.5, 0.5), (1.5, 1.5)], RESULTS[:2])), tmp_path / "map.png")
    ax = saved[-1].axes[0]
    boxes = {(round(p.get_x(), 6), round(p.get_y(), 6)): p for p in ax.patches if isinstance(p, Rectangle)}
    assert set(boxes) == {(0.2, 2.5), (1.8, 0.2)}  # l1 and l3 (dims from region_dims) on p_x, p_y
    cells = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert cells and all(b.get_zorder() < c.get_zorder() for b in boxes.values() for c in cells)
    (l3,) = [t for t in ax.texts if t.get_text() == "l3"]
    assert l3.xy == (2.0, 0.4)  # at the pillar's corner, drawn beside it (offset), not over it
    assert "region (projected)" in [t.get_text() for t in saved[-1].legends[0].get_texts()]


def test_without_a_swept_centre_the_bars_carry_the_reasons(tmp_path, saved):
    jobs = collect(write_sweep(tmp_path, [(0.5, 0.5)] * 2, RESULTS[1:3], formulas=["F l1", "F l2"]))
    plot_map(jobs, tmp_path / "map.png")
    marks = [t.get_text() for t in saved[-1].axes[0].texts if t.get_gid() == "outcome mark"]
    assert marks == [f" {OUTCOME_MARKS['real failure']} real failure", f" {OUTCOME_MARKS['conservatism']} conservatism"]


def test_the_map_names_its_axes_by_the_jobs_plots_axis_names(tmp_path, saved):
    root = write_sweep(tmp_path, [(0.5, 0.5), (1.5, 0.5), (0.5, 1.5)], RESULTS[:3])
    for job in ("0", "1", "2"):
        config = root / job / ".hydra" / "config.yaml"
        config.write_text(config.read_text() + "plots:\n  axis_names: [east, north, up]\n")
    plot_map(collect(root), tmp_path / "map.png")
    ax = saved[-1].axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("X0 centre: east", "X0 centre: north")
