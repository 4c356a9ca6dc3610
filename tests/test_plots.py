"""Figures of a run: one per attempted edge (named by its edge, controller and outcome) and the DFA."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nnltl.app import CONF_DIR, execute


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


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
