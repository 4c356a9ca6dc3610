"""Figures of a run: one per attempted edge (named by its edge, controller and outcome) and the DFA."""

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nnltl.run.app import CONF_DIR, execute


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.mark.filterwarnings(
    "error::UserWarning"
)  # e.g. matplotlib's "Ignoring fixed x limits" (the workspace drawn as a patch)
@pytest.mark.parametrize("experiment,panels", [("paper_example", 1), ("case3", 4)])  # 2-D regions; 3 projections + 3-D
def test_every_attempt_and_the_dfa_get_a_figure(tmp_path, experiment, panels):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                f"+experiment={experiment}",
                "tracking=none",
                "plots.trajectories=3",
                "validation.samples=200",
                "counterexample.samples=50",
            ],
        )
    code, summary = execute(cfg, tmp_path)
    assert code == 0
    figures = sorted(summary["plots"])
    expected = [
        f"plots/edge{k:02d}_{a['from']}-{a['to']}_{a['controller']}_{a['outcome']}.png"
        for k, a in enumerate(summary["attempts"])
    ]
    assert figures == sorted([*expected, "plots/dfa.png"])
    for name in expected:
        width, height = png_size(tmp_path / name)
        assert width > panels * 400 and height > 400  # one panel per projection pair, plus the 3-D view
    assert png_size(tmp_path / "plots" / "dfa.png")[0] > 200


def test_a_dfa_edge_that_would_cross_a_state_is_bent_around_it():
    import numpy as np

    from nnltl.figures.plots import NODE_RADIUS, _bend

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
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=waypoint",
                "composition=event",
                "tracking=none",
                "plots.trajectories=3",
                "validation.samples=200",
            ],
        )
    code, summary = execute(cfg, tmp_path)
    assert code == 0 and summary["verdict"] == "verified"
    assert summary["plots"] == ["plots/tube.png", "plots/dfa.png"]  # an event run has no edge attempts to draw
    width, height = png_size(tmp_path / "plots" / "tube.png")
    assert width > 800 and height > 400  # one panel with the legend beside it


def test_the_dfa_figure_writes_the_mode_map_under_its_states(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from nnltl.figures.plots import plot_dfa
    from nnltl.problem.automaton import DFA, Guard, PrunedDFA

    dfa = DFA(
        ("w", "l2"),
        ("1", "2", "3"),
        "1",
        frozenset({"3"}),
        {
            "1": [(Guard("0X"), "1"), (Guard("1X"), "2")],
            "2": [(Guard("X0"), "2"), (Guard("X1"), "3")],
            "3": [(Guard("XX"), "3")],
        },
    )
    pruned = PrunedDFA(dfa, [frozenset(), frozenset({"w"}), frozenset({"l2"})])
    saved: list[Figure] = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *args, **kwargs: saved.append(fig))

    def texts_under(q: str) -> list[str]:  # the texts just below state q's label
        fig = saved[-1]
        ((x, y),) = [t.get_position() for t in fig.axes[0].texts if t.get_text() == q]
        return [
            t.get_text()
            for t in fig.axes[0].texts
            if abs(t.get_position()[0] - x) < 1e-9 and y - 1 < t.get_position()[1] < y
        ]

    plot_dfa(tmp_path / "dfa.png", pruned, "1", set(), {"1": "xi1", "2": "xi2"})
    assert texts_under("1") == ["xi1"] and texts_under("2") == ["xi2"] and texts_under("3") == []
    plot_dfa(tmp_path / "dfa.png", pruned, "1", set())  # a time-triggered run's DFA: no mode map
    assert texts_under("1") == texts_under("2") == []


def _captured(monkeypatch) -> list:
    from matplotlib.figure import Figure

    saved: list[Figure] = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *args, **kwargs: saved.append(fig))
    return saved


@pytest.fixture(scope="module")
def case3_run():
    """Case III's run (one failed edge, enters_forbidden; pillars l3, l4 not in its formula)."""
    from nnltl.run.orchestrator import run

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=case3",
                "composition=time",  # the time composition's edge figures
                "tracking=none",
                "validation.samples=0",
                "counterexample.samples=20",
                "counterexample.first=0",
            ],
        )
    return run(cfg)


@pytest.mark.filterwarnings("error::UserWarning")
def test_an_edge_refuted_by_simulation_is_drawn_with_its_trajectories_and_the_breaking_state(tmp_path, monkeypatch):
    """No reach set to draw: the sampled trajectories up to the refuting step, and the state that broke the rule."""
    import numpy as np
    from matplotlib.collections import LineCollection, PathCollection, PolyCollection
    from matplotlib.colors import to_rgb

    from nnltl.figures.plots import DECIDING, plot_attempt
    from nnltl.run.orchestrator import run

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=case3",
                "tracking=none",
                "validation.samples=0",
                "counterexample.samples=20",
                "counterexample.first=20",
            ],
        )
    result = run(cfg)
    (attempt,) = result.attempts
    assert attempt.counterexample.before_reach and len(attempt.sets) == 0
    saved = _captured(monkeypatch)
    plot_attempt(tmp_path / "edge.png", attempt, result.problem, result.automaton.pruned, np.random.default_rng(0), 5)
    fig = saved[-1]
    for ax in fig.axes[:3]:  # the 2-D projections
        assert not [c for c in ax.collections if isinstance(c, PolyCollection)]  # no reach set
        (trajectories,) = [c for c in ax.collections if isinstance(c, LineCollection)]
        assert len(trajectories.get_segments()) == 5
        assert all(len(segment) == attempt.step + 1 for segment in trajectories.get_segments())
        (marker,) = [c for c in ax.collections if isinstance(c, PathCollection)]
        assert tuple(marker.get_facecolor()[0][:3]) == to_rgb(DECIDING)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(
        label.startswith(f"a simulated state that breaks the edge rule (step {attempt.step}") for label in labels
    )


@pytest.mark.filterwarnings("error::UserWarning")
def test_an_edge_figure_colours_the_sets_by_step_under_the_trajectories_and_x0(case3_run, tmp_path, monkeypatch):
    import numpy as np
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.patches import Polygon

    from nnltl.figures.plots import DECIDING, INITIAL, plot_attempt

    saved = _captured(monkeypatch)
    (attempt,) = case3_run.attempts
    plot_attempt(
        tmp_path / "edge.png", attempt, case3_run.problem, case3_run.automaton.pruned, np.random.default_rng(0), 5
    )
    fig = saved[-1]
    (bar,) = [ax for ax in fig.axes if ax.get_ylabel() == "step t of R_t"]
    lo, hi = bar.get_ylim()
    ticks = [t for t in bar.get_yticks() if lo <= t <= hi]
    assert (lo, hi) == (1, len(attempt.sets)) and len(ticks) >= 2 and all(float(t).is_integer() for t in ticks)
    for ax in fig.axes[:3]:  # the 2-D projections
        sets = [c.get_zorder() for c in ax.collections if isinstance(c, PolyCollection)]
        (trajectories,) = [c for c in ax.collections if isinstance(c, LineCollection)]  # every trajectory: one artist
        lines = [trajectories.get_zorder()]
        assert len(trajectories.get_segments()) == 5
        outlines = {p.get_edgecolor()[:3]: p.get_zorder() for p in ax.patches if isinstance(p, Polygon)}
        from matplotlib.colors import to_rgb

        assert sets and lines and max(sets) < min(lines) < outlines[to_rgb(INITIAL)]
        assert to_rgb(DECIDING) in outlines  # the failing set outlined
        (steps,) = [c for c in ax.collections if isinstance(c, PolyCollection)]  # every R_t: one artist
        colours = {tuple(np.round(rgba[:3], 3)) for rgba in steps.get_facecolor()}
        assert len(colours) == len(attempt.sets.items())  # one colour per step


@pytest.mark.filterwarnings("error::UserWarning")
def test_an_edge_figure_legend_fits_and_lists_only_what_is_drawn(case3_run, tmp_path, monkeypatch):
    import numpy as np
    from matplotlib.colors import to_rgb

    from nnltl.figures.plots import WORKSPACE_STYLE, plot_attempt

    saved = _captured(monkeypatch)
    plot_attempt(
        tmp_path / "edge.png",
        case3_run.attempts[0],
        case3_run.problem,
        case3_run.automaton.pruned,
        np.random.default_rng(0),
        5,
    )
    fig = saved[-1]
    (legend,) = fig.legends
    box, frame = legend.get_window_extent(fig.canvas.get_renderer()), fig.bbox
    assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
    texts = [t.get_text() for t in legend.get_texts()]
    assert "region not in the formula (l3, l4)" in texts and "region this edge allows" not in " ".join(texts)
    assert "workspace boundary" not in texts  # every set and trajectory stays inside it: not drawn
    assert not [
        p for ax in fig.axes[:3] for p in ax.patches if p.get_edgecolor()[:3] == to_rgb(WORKSPACE_STYLE["edgecolor"])
    ]  # none drawn


def _labeller(*boxes):
    import numpy as np

    from nnltl.problem.regions import Labeller, Region

    return Labeller(
        [Region(name, np.array(lo, float), np.array(hi, float), tuple(range(len(lo)))) for name, lo, hi in boxes]
    )


def test_a_thin_region_is_named_outside_it_with_a_leader_line_and_a_large_one_inside():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from nnltl.figures.regions import draw_regions, name_regions

    labeller = _labeller(("big", [0, 0], [4, 4]), ("pillar", [5, 0], [5.08, 4]))
    fig = FigureCanvasAgg(Figure(figsize=(4, 4))).figure
    ax = fig.subplots()
    draw_regions(ax, labeller, (0, 1), lambda name: {"facecolor": "grey", "edgecolor": "black", "alpha": 0.4})
    ax.set_xlim(-1, 7)
    ax.set_ylim(-1, 5)
    name_regions(fig, ax, labeller, (0, 1))
    (big,) = [t for t in ax.texts if t.get_text() == "big"]
    (pillar,) = [t for t in ax.texts if t.get_text() == "pillar"]
    assert tuple(big.get_position()) == (2.0, 2.0) and not hasattr(big, "arrow_patch")
    x, y = pillar.xyann
    assert not (5 <= x <= 5.08 and 0 <= y <= 4) and pillar.arrow_patch is not None  # outside, with a leader line
    assert 5 - 1e-9 <= pillar.xy[0] <= 5.08 + 1e-9 and -1e-9 <= pillar.xy[1] <= 4 + 1e-9  # the line ends on the pillar
    assert -1 < x < 7 and -1 < y < 5  # in the panel


def test_regions_that_overlap_only_in_a_projection_are_drawn_front_over_back_and_noted():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from nnltl.figures.regions import draw_regions, overlap_note, projection_overlaps

    labeller = _labeller(("low", [0, 0, 0], [2, 2, 1]), ("high", [1, 1, 2], [3, 3, 3]), ("aside", [5, 5, 0], [6, 6, 3]))
    ((front, back, d),) = projection_overlaps(labeller, (0, 1))  # the top-down view: they overlap there only
    assert (front.name, back.name, d) == ("high", "low", 2)
    assert overlap_note(labeller, (0, 1)) == "high in front of low: apart in p_z, they do not meet"
    assert projection_overlaps(labeller, (0, 2)) == []  # side by side in p_x-p_z: nothing to say
    ax = FigureCanvasAgg(Figure()).figure.subplots()
    draw_regions(ax, labeller, (0, 1), lambda name: {"facecolor": "tab:blue", "edgecolor": "black", "alpha": 0.3})
    order = {tuple(p.get_xy()): p for p in ax.patches}
    assert order[(1.0, 1.0)].get_zorder() > order[(0.0, 0.0)].get_zorder()
    assert order[(1.0, 1.0)].get_facecolor()[3] == 1.0  # opaque: the front one hides the back one, no blend


def test_dfa_labels_are_wrapped_never_cut_and_the_legend_draws_what_the_figure_does(tmp_path, monkeypatch):
    from nnltl.figures.plots import edge_label, plot_dfa
    from nnltl.problem.automaton import DFA, Guard, PrunedDFA

    atoms = ("a", "b", "c", "d", "e")
    symbols = [frozenset()] + [frozenset({x}) for x in atoms]
    text = edge_label(symbols)
    assert text == "none | {a} | {b} |\n{c} | {d} | {e}"
    dfa = DFA(
        atoms,
        ("1", "2"),
        "1",
        frozenset({"2"}),
        {"1": [(Guard("XXXX0"), "1"), (Guard("XXXX1"), "2")], "2": [(Guard("XXXXX"), "2")]},
    )
    saved = _captured(monkeypatch)
    plot_dfa(tmp_path / "dfa.png", PrunedDFA(dfa, symbols), "1", set())
    fig = saved[-1]
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    (loop,) = [t for t in ax.texts if "{e}" in t.get_text() and "none" in t.get_text()]
    assert "..." not in loop.get_text()
    for t in ax.texts:  # every text inside the panel's view: nothing cut at its edge
        box, view = t.get_window_extent(renderer), ax.bbox
        assert view.x0 <= box.x0 and box.x1 <= view.x1 and view.y0 <= box.y0 and box.y1 <= view.y1, t.get_text()
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "accepting (double ring)" in legend
    assert "rejecting sink" not in legend and "strategy" not in legend and "pruned (infeasible symbols)" not in legend


@pytest.mark.filterwarnings("error::UserWarning")
def test_the_workspace_is_drawn_whole_when_something_leaves_it_else_not_at_all(tmp_path):
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import to_rgb
    from matplotlib.figure import Figure

    from nnltl.figures.plots import WORKSPACE_STYLE, _finish, leaves_workspace
    from nnltl.problem.regions import Labeller, Region

    workspace = Region("workspace", np.array([-1.0, -1.0]), np.array([5.0, 5.0]), (0, 1))
    labeller = Labeller([Region("l1", np.array([0.0, 0.0]), np.array([1.0, 1.0]), (0, 1))], workspace)
    inside, outside = np.array([[[0.5, 0.5]], [[2.0, 2.0]]]), np.array([[[0.5, 0.5]], [[6.0, 2.0]], [[np.nan, np.nan]]])
    assert not leaves_workspace(labeller, [], inside) and leaves_workspace(labeller, [], outside)
    for states in (inside, outside):
        fig = FigureCanvasAgg(Figure()).figure
        ax = fig.subplots()
        ax.plot(states[:, 0, 0], states[:, 0, 1])
        drawn = _finish(ax, (0, 1), labeller, "", leaves_workspace(labeller, [], states))
        fig.savefig(tmp_path / "ws.png")  # no "Ignoring fixed limits" warning
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        boundary = [p for p in ax.patches if p.get_edgecolor()[:3] == to_rgb(WORKSPACE_STYLE["edgecolor"])]
        assert drawn == (states is outside) and len(boundary) == int(drawn)
        if drawn:
            assert x0 <= -1 and x1 >= 6 and y0 <= -1 and y1 >= 5  # the whole workspace and what left it
        else:
            assert x0 > -1 and y0 > -1  # fitted to what is drawn: no part of the workspace


def test_an_edge_figure_and_the_dfa_are_rendered_once_in_the_configured_style(case3_run, tmp_path, monkeypatch):
    """One draw per figure (a fixed layout: no tight_layout, no layout engine's extra draw at savefig);
    the step colours from plots.colour_map, the axes named by plots.axis_names, the PNG at plots.dpi."""
    import numpy as np
    from matplotlib import colormaps
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from nnltl.figures.plots import plot_attempt, plot_dfa
    from nnltl.figures.style import PlotStyle

    draws: list[Figure] = []
    draw = Figure.draw
    monkeypatch.setattr(Figure, "draw", lambda fig, renderer: (draws.append(fig), draw(fig, renderer))[1])
    monkeypatch.setattr(
        Figure, "tight_layout", lambda fig, *a, **k: pytest.fail("tight_layout draws the figure to measure it")
    )
    style = PlotStyle(colour_map="plasma", dpi=60, axis_names=("east", "north", "up"))
    (attempt,) = case3_run.attempts
    plot_attempt(
        tmp_path / "edge.png",
        attempt,
        case3_run.problem,
        case3_run.automaton.pruned,
        np.random.default_rng(0),
        3,
        style,
    )
    assert len(draws) == 1
    fig = draws[0]
    assert [ax.get_xlabel() for ax in fig.axes[:3]] == ["east", "east", "north"] and fig.axes[3].get_zlabel() == "up"
    (steps,) = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    last = np.round(steps.get_facecolor()[-1][:3], 3)
    assert tuple(last) == tuple(np.round(colormaps["plasma"](1.0)[:3], 3))  # R_H: the top of the colour map
    assert png_size(tmp_path / "edge.png") == tuple(round(v * 60) for v in fig.get_size_inches())
    plot_dfa(tmp_path / "dfa.png", case3_run.automaton.pruned, case3_run.automaton.root, set(), None, style)
    assert len(draws) == 2


def test_figure_titles_name_the_dfa_states(case3_run, tmp_path, monkeypatch):
    """The edge figure's title names its states' meanings; the DFA figure's title lists every state's, wrapped to its width."""
    import numpy as np

    from nnltl.figures.plots import dfa_title, plot_attempt, plot_dfa
    from nnltl.problem.automaton import DFA, Guard, PrunedDFA

    saved = _captured(monkeypatch)
    (attempt,) = case3_run.attempts  # F l2 & (!l2 U l1): start -> after l1, failed into the rejecting sink
    pruned = case3_run.automaton.pruned
    plot_attempt(tmp_path / "edge.png", attempt, case3_run.problem, pruned, np.random.default_rng(0), 3)
    assert saved[-1]._suptitle.get_text() == (
        f"edge {attempt.src} start -> {attempt.dst} after l1 with {attempt.controller}: "
        f"enters_forbidden at step {attempt.step}"
    )
    plot_dfa(tmp_path / "dfa.png", pruned, case3_run.automaton.root, set())
    title = saved[-1].axes[0].get_title().splitlines()
    sink = pruned.dfa.step(pruned.dfa.initial, frozenset({"l2"}))
    assert title[0] == "DFA (MONA states; search starts at the arrow)"
    assert (
        f"{pruned.dfa.initial} start" in title[1]
        and f"{sink} rejecting sink" in title[1]
        and "accepting for good" in title[1]
    )
    atoms = tuple(f"l{k}" for k in range(12))  # one layer of 12 states after the start: a narrow figure, several lines
    dfa = DFA(
        atoms,
        ("s", *atoms),
        "s",
        frozenset(atoms),
        {
            "s": [(Guard("".join("1" if j == k else "X" for j in range(12))), a) for k, a in enumerate(atoms)],
            **{a: [(Guard("X" * 12), a)] for a in atoms},
        },
    )
    wide = PrunedDFA(dfa, [frozenset({a}) for a in atoms])
    lines = dfa_title(wide, 5.0).splitlines()[1:]
    assert len(lines) > 1 and all(len(line) <= 60 for line in lines)
    assert " ".join(lines) == "s start, " + ", ".join(f"{a} accepting for good" for a in atoms)
