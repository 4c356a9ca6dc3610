"""Figures of a run: one per attempted edge (named by its edge, controller and outcome) and the DFA."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nnltl.app import CONF_DIR, execute


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.mark.filterwarnings("error::UserWarning")  # e.g. matplotlib's "Ignoring fixed x limits" (the workspace drawn as a patch)
@pytest.mark.parametrize("experiment,panels", [("paper_example", 1), ("case3", 4)])  # 2-D regions; 3 projections + 3-D
def test_every_attempt_and_the_dfa_get_a_figure(tmp_path, experiment, panels):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"+experiment={experiment}", "tracking=none", "plots.trajectories=3",
                                                       "validation.samples=200", "counterexample.samples=50"])
    code, summary = execute(cfg, tmp_path)
    assert code == 0
    figures = sorted(summary["plots"])
    expected = [f"plots/edge{k:02d}_{a['from']}-{a['to']}_{a['controller']}_{a['outcome']}.png" for k, a in enumerate(summary["attempts"])]
    assert figures == sorted(expected + ["plots/dfa.png"])
    for name in expected:
        width, height = png_size(tmp_path / name)
        assert width > panels * 400 and height > 400  # one panel per projection pair, plus the 3-D view
    assert png_size(tmp_path / "plots" / "dfa.png")[0] > 200


def test_a_dfa_edge_that_would_cross_a_state_is_bent_around_it():
    import numpy as np

    from nnltl.plots import NODE_RADIUS, _bend

    pos = {"a": (0.0, 0.0), "b": (2.8, 0.1), "c": (5.6, 0.0)}  # a -> c runs straight through b
    rad = _bend(pos, set(), "a", "c", separate=False)
    assert rad != 0.0
    a, c = np.array(pos["a"]), np.array(pos["c"])
    control = (a + c) / 2 + rad * np.array([c[1] - a[1], a[0] - c[0]])
    peak = 0.25 * a + 0.5 * control + 0.25 * c
    assert np.linalg.norm(peak - np.array(pos["b"])) > NODE_RADIUS
    assert _bend(pos, set(), "a", "b", separate=False) == 0.0  # nothing in the way: straight
    assert _bend(pos, set(), "a", "b", separate=True) > 0  # told apart from b -> a


@pytest.mark.filterwarnings("error::UserWarning")  # matplotlib's layout and aspect complaints fail the test
def test_an_event_run_gets_the_tube_figure_and_the_dfa(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["+experiment=waypoint", "composition=event", "tracking=none",
                                                       "plots.trajectories=3", "validation.samples=200"])
    code, summary = execute(cfg, tmp_path)
    assert code == 0 and summary["verdict"] == "verified"
    assert summary["plots"] == ["plots/tube.png", "plots/dfa.png"]  # an event run has no edge attempts to draw
    width, height = png_size(tmp_path / "plots" / "tube.png")
    assert width > 800 and height > 400  # one panel with the legend beside it


def test_the_dfa_figure_writes_the_mode_map_under_its_states(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from nnltl.automaton import DFA, Guard, PrunedDFA
    from nnltl.plots import plot_dfa

    dfa = DFA(("w", "l2"), ("1", "2", "3"), "1", frozenset({"3"}),
              {"1": [(Guard("0X"), "1"), (Guard("1X"), "2")], "2": [(Guard("X0"), "2"), (Guard("X1"), "3")], "3": [(Guard("XX"), "3")]})
    pruned = PrunedDFA(dfa, [frozenset(), frozenset({"w"}), frozenset({"l2"})])
    saved: list[Figure] = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *args, **kwargs: saved.append(fig))

    def texts_under(q: str) -> list[str]:  # the texts just below state q's label
        fig = saved[-1]
        (x, y), = [t.get_position() for t in fig.axes[0].texts if t.get_text() == q]
        return [t.get_text() for t in fig.axes[0].texts if abs(t.get_position()[0] - x) < 1e-9 and y - 1 < t.get_position()[1] < y]

    plot_dfa(tmp_path / "dfa.png", pruned, "1", set(), {"1": "xi1", "2": "xi2"})
    assert texts_under("1") == ["xi1"] and texts_under("2") == ["xi2"] and texts_under("3") == []
    plot_dfa(tmp_path / "dfa.png", pruned, "1", set())  # a time-triggered run's DFA: no mode map
    assert texts_under("1") == texts_under("2") == []
