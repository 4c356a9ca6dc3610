"""Figures a person would rather see than read: reach sets per attempted edge, and the DFA."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Rectangle
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from nnltl.automaton import PrunedDFA
from nnltl.regions import Labeller, Relation
from nnltl.sets import ConvexSet
from nnltl.problem import Problem
from nnltl.runtime import SupervisedRun, Supervisor
from nnltl.tube import EventStrategy
from nnltl.verdict import Attempt

COLOURS = {"outside": "tab:orange", "goal": "tab:green", "forbidden": "tab:red"}
DECIDING = "darkred"  # outline of the reach set that made a failed attempt fail
WORKSPACE_STYLE = {"facecolor": "none", "edgecolor": "dimgrey", "linestyle": "--", "lw": 1.2}
AXIS_NAMES = {0: "p_x", 1: "p_y", 2: "p_z", 3: "v_x", 4: "v_y", 5: "v_z"}


def projection_polygon(s: ConvexSet, dims: tuple[int, int], directions: int = 48) -> np.ndarray:
    """Vertices of the tangent polygon of s projected on dims (an outer approximation, exact for boxes)."""
    theta = np.linspace(0, 2 * np.pi, directions, endpoint=False)
    d2 = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    full = np.zeros((directions, s.dim))
    full[:, list(dims)] = d2
    h = s.support(full)
    M = np.stack([d2, np.roll(d2, -1, axis=0)], axis=1)  # consecutive tangent lines meet at a vertex
    rhs = np.stack([h, np.roll(h, -1)], axis=1)[..., None]
    return np.linalg.solve(M, rhs)[..., 0]


def pieces(s: ConvexSet) -> list[ConvexSet]:
    return list(getattr(s, "pieces", [s]))


def classify(labeller: Labeller, s: ConvexSet, goal_symbols, forbidden: Sequence[str]) -> str:
    symbols = labeller.possible_symbols(s)
    if symbols and symbols <= goal_symbols and labeller.inside_workspace(s):
        return "goal"
    if any(labeller.relation(s, labeller.region(r)) is Relation.INSIDE for r in forbidden):
        return "forbidden"
    return "outside"


def _box_faces(lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    c = np.array(list(itertools.product(*zip(lo, hi))))
    idx = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [c[i] for i in idx]


def region_dims(labeller: Labeller) -> list[int]:
    """The state dimensions the regions are over, in order."""
    return sorted({d for r in labeller.regions for d in r.dims})


def _panels(labeller: Labeller) -> tuple[Figure, list[tuple[Axes, tuple[int, ...]]]]:
    """A figure with one panel per pair of region axes and, with three or more, a 3-D view of the first three."""
    dims = region_dims(labeller)
    views: list[tuple[int, ...]] = list(itertools.combinations(dims, 2)) if len(dims) >= 2 else [(0, 1)]
    if len(dims) >= 3:
        views.append(tuple(dims[:3]))
    fig = FigureCanvasAgg(Figure(figsize=(4.6 * len(views), 4.6))).figure  # no pyplot: no global backend or figure registry
    axes = [fig.add_subplot(1, len(views), k + 1, **({"projection": "3d"} if len(v) == 3 else {})) for k, v in enumerate(views)]
    return fig, list(zip(axes, views))


def _draw_regions(ax: Axes, labeller: Labeller, view: tuple[int, ...], style: Callable[[str], dict]) -> None:
    """Every region over the view's axes, as a rectangle (2-D) or a box (3-D), named at its centre."""
    for r in labeller.regions:
        if not set(view) <= set(r.dims):
            continue
        lo = r.lo[[r.dims.index(d) for d in view]]
        hi = r.hi[[r.dims.index(d) for d in view]]
        st = style(r.name)
        if len(view) == 2:
            ax.add_patch(Rectangle(lo, *(hi - lo), **st))
            ax.annotate(r.name, (lo + hi) / 2, ha="center", va="center", fontsize=9, weight="bold")
        else:
            ax.add_collection3d(Poly3DCollection(_box_faces(lo, hi), facecolor=st["facecolor"] if st["facecolor"] != "none" else (0, 0, 0, 0),
                                                 edgecolor=st["edgecolor"], alpha=st["alpha"]))
            ax.text(*((lo + hi) / 2), r.name, fontsize=8, weight="bold")


def _draw_set(ax: Axes, s: ConvexSet, view: tuple[int, ...], **style) -> None:
    """s on the view: the tangent polygons of its pieces as one collection (2-D; one artist, so a union
    of many pieces draws fast), its bounding box (3-D). `fill=False` draws outlines only."""
    if len(view) == 2:
        if not style.pop("fill", True):
            style["facecolor"] = "none"
        ax.add_collection(PolyCollection([projection_polygon(piece, view) for piece in pieces(s)], closed=True, **style))
    else:
        lo, hi = s.bounds(list(view))
        ax.add_collection3d(Poly3DCollection(_box_faces(lo, hi), **style))


def _draw_trajectories(ax: Axes, traj: np.ndarray, view: tuple[int, ...], **style) -> None:
    """Trajectories (T, k, n) on the view (NaN rows, after a run's end, are not drawn)."""
    if len(view) == 2:
        ax.plot(traj[:, :, view[0]], traj[:, :, view[1]], **style)
    else:
        for p in range(traj.shape[1]):
            ax.plot(*(traj[:, p, d] for d in view), **style)


def _finish(ax: Axes, view: tuple[int, ...], title_3d: str) -> None:
    """Axis names; a 2-D panel is fitted to what it shows, equal-scaled and gridded."""
    ax.set_xlabel(AXIS_NAMES.get(view[0], f"x{view[0]}"))
    ax.set_ylabel(AXIS_NAMES.get(view[1], f"x{view[1]}"))
    if len(view) == 3:
        ax.set_zlabel(AXIS_NAMES.get(view[2], f"x{view[2]}"))
        ax.set_title(title_3d, fontsize=9)
        return
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)


def _workspace_rectangle(labeller: Labeller, view: tuple[int, ...]) -> Rectangle | None:
    """The workspace boundary on a 2-D view, if the workspace bounds both its axes."""
    ws = labeller.workspace
    if ws is None or len(view) != 2 or not set(view) <= set(ws.dims):
        return None
    idx = [ws.dims.index(d) for d in view]
    return Rectangle(ws.lo[idx], *(ws.hi[idx] - ws.lo[idx]), **WORKSPACE_STYLE)


def plot_attempt(path: Path, attempt: Attempt, problem: Problem, pruned: PrunedDFA, rng: np.random.Generator,
                 trajectories: int = 30) -> None:
    """The attempt's reach sets over the regions, projected on every pair of region axes (and a 3-D
    view of their boxes), with sampled trajectories of its controller."""
    labeller = problem.labeller
    goal = pruned.guard(attempt.src, attempt.dst)
    stay = pruned.guard(attempt.src, attempt.src)
    goal_regions = sorted({a for s in goal for a in s})
    forbidden = sorted({a for s in labeller.feasible if s not in goal and s not in stay for a in s})
    fig, views = _panels(labeller)
    x0 = attempt.initial_set.sample(trajectories, rng)
    traj = problem.system.simulate(problem.controllers[attempt.controller], x0, len(attempt.sets), attempt.t0)
    kept = [s for _, s in attempt.sets.items()]  # every R_t unless the attempt outgrew verify.keep_sets
    kinds = [classify(labeller, s, goal, forbidden) for s in kept]
    failed = attempt.outcome.value != "verified" and bool(attempt.sets)  # outline the set that decided the failure

    def region_style(name: str) -> dict:
        if name in goal_regions:
            return {"edgecolor": "tab:blue", "facecolor": "tab:blue", "alpha": 0.25}
        if name in forbidden:
            return {"edgecolor": "black", "facecolor": "black", "alpha": 0.35}
        return {"edgecolor": "grey", "facecolor": "none", "alpha": 0.6, "linestyle": ":"}

    for ax, view in views:
        _draw_regions(ax, labeller, view, region_style)
        if len(view) == 2:
            _draw_set(ax, attempt.initial_set, view, fill=False, edgecolor="tab:purple", lw=1.2)
        for s, kind in zip(kept, kinds):
            style = {"alpha": 0.35, "lw": 0.8} if len(view) == 2 else {"alpha": 0.15}
            _draw_set(ax, s, view, facecolor=COLOURS[kind], edgecolor=COLOURS[kind], **style)
        if failed:
            style = {"fill": False, "lw": 1.2} if len(view) == 2 else {"facecolor": (0, 0, 0, 0), "lw": 1.5}
            _draw_set(ax, attempt.sets.last, view, edgecolor=DECIDING, **style)
        _draw_trajectories(ax, traj, view, color="tab:gray", lw=0.5, alpha=0.6)
        _finish(ax, view, "3-D view (bounding boxes of the reach sets)")
        ws = _workspace_rectangle(labeller, view)
        if ws is not None:
            ax.add_artist(ws)  # an artist: drawn where it meets the view, which it does not widen
    others = [r.name for r in labeller.regions if r.name not in goal_regions and r.name not in forbidden]
    handles = [
        Patch(facecolor="tab:blue", alpha=0.25, label="region to reach"),
        Patch(facecolor="black", alpha=0.35, label="region to avoid"),
        *([Patch(label=f"region this edge allows ({', '.join(others)})", **region_style(others[0]))] if others else []),
        Patch(facecolor="none", edgecolor="tab:purple", label="initial set"),
        *([Patch(label="workspace boundary", **WORKSPACE_STYLE)] if labeller.workspace is not None else []),
        Patch(facecolor=COLOURS["outside"], alpha=0.35, label="reach set, outside the goal"),
        Patch(facecolor=COLOURS["goal"], alpha=0.35, label="reach set, inside the goal"),
        Patch(facecolor=COLOURS["forbidden"], alpha=0.35, label="reach set, inside a region to avoid"),
    ]
    if failed:
        handles.append(Patch(facecolor="none", edgecolor=DECIDING, lw=1.8,
                             label=f"R_{len(attempt.sets)}: the set that fails ({attempt.outcome.value})"))
    _legend_and_save(fig, path, handles, len(views),
                     f"edge {attempt.src} -> {attempt.dst} with {attempt.controller}: {attempt.outcome.value} at step {attempt.step}")


def state_colours(states: Sequence[str]) -> dict[str, str]:
    """One colour per DFA state (tab10, in state order)."""
    return {q: f"C{k % 10}" for k, q in enumerate(states)}


def _light_region(name: str) -> dict:
    return {"edgecolor": "black", "facecolor": "lightgrey", "alpha": 0.2}


def plot_tube(path: Path, strategy: EventStrategy, problem: Problem, pruned: PrunedDFA, rng: np.random.Generator,
              trajectories: int = 30) -> None:
    """A verified event-triggered strategy's tube over the regions, one colour per DFA state, projected on
    every pair of region axes (and a 3-D view of the pieces' bounding boxes), with sampled runs of the
    supervisor (grey)."""
    labeller, states = problem.labeller, pruned.dfa.states
    supervisor = Supervisor(pruned.dfa, labeller, problem.controllers, strategy.mode, problem.system, strategy.horizon_cap)
    runs = supervisor.simulate(problem.initial_set.sample(trajectories, rng))
    colours = state_colours(states)
    arrival: dict[str, int] = {}  # per tagged state: the first step of its pieces
    for t, layer in enumerate(strategy.tube.layers):
        for piece in layer:
            arrival.setdefault(piece.state, t)

    def state_label(q: str) -> str:
        if q in strategy.mode:
            return f"DFA state {q}: {strategy.mode[q]}, steps {strategy.steps[q][0]}-{strategy.steps[q][1]}"
        return f"DFA state {q}: done (good prefix), from step {arrival[q]}"

    fig, views = _panels(labeller)
    for ax, view in views:
        if len(view) == 3:
            ax.computed_zorder = False  # drawn in the order added: later DFA states over earlier ones
        _draw_regions(ax, labeller, view, _light_region)
        for q in states:
            sets = [piece.set for layer in strategy.tube.layers for piece in layer if piece.state == q]
            if len(view) == 2 and sets:  # one collection per state: thousands of patches would take minutes
                polygons = [projection_polygon(z, view) for s in sets for z in pieces(s)]
                ax.add_collection(PolyCollection(polygons, facecolor=colours[q], edgecolor=colours[q], alpha=0.25, lw=0.5))
            for s in sets if len(view) == 3 else []:
                _draw_set(ax, s, view, facecolor=colours[q], edgecolor=colours[q], alpha=0.15, lw=0.3)
        if len(view) == 2:
            _draw_set(ax, problem.initial_set, view, fill=False, edgecolor="black", lw=1.2)
        _draw_trajectories(ax, runs.states, view, color="dimgrey", lw=0.4, alpha=0.8)
        _finish(ax, view, "3-D view (bounding boxes of the pieces)")
        ws = _workspace_rectangle(labeller, view)
        if ws is not None:
            ax.add_artist(ws)  # an artist: drawn where it meets the view, which it does not widen
    handles = [Patch(facecolor=colours[q], edgecolor=colours[q], alpha=0.5, label=state_label(q)) for q in states if q in arrival]
    handles += [Patch(**_light_region(""), label="region"),
                Patch(facecolor="none", edgecolor="black", label="initial set"),
                *([Patch(label="workspace boundary", **WORKSPACE_STYLE)] if labeller.workspace is not None else []),
                Line2D([], [], color="dimgrey", lw=0.8, label=f"{len(runs.status)} runs of the supervisor")]
    _legend_and_save(fig, path, handles, len(views), f"event-triggered tube of {problem.formula}\nevery piece done by step {strategy.horizon}")


def plot_supervised(path: Path, supervisor: Supervisor, run: SupervisedRun, title: str) -> None:
    """Runs of `supervisor` over its regions, each step x_t -> x_{t+1} coloured by the DFA state q_t
    whose controller made it, a dot where the DFA state changes; 2-D projections and a 3-D view."""
    labeller, states = supervisor.labeller, supervisor.dfa.states
    colours = state_colours(states)
    seen = {q for q in run.dfa_states.ravel() if q is not None}
    fig, views = _panels(labeller)
    for ax, view in views:
        _draw_regions(ax, labeller, view, _light_region)
        for k in range(run.states.shape[1]):
            x, q = run.states[: run.end_step[k] + 1, k], run.dfa_states[: run.end_step[k] + 1, k]
            for t in range(len(x) - 1):
                ax.plot(*(x[t: t + 2, d] for d in view), color=colours[q[t]], lw=1.2)
            changes = [t for t in range(1, len(x)) if q[t] != q[t - 1]]
            ax.scatter(*(x[changes, d] for d in view), c=[colours[q[t]] for t in changes], s=18, zorder=3)
            ax.scatter(*(x[:1, d] for d in view), color="black", marker="o", s=14, zorder=3)
        _finish(ax, view, "3-D view")
        ws = _workspace_rectangle(labeller, view)
        if ws is not None:
            ax.add_artist(ws)  # an artist: drawn where it meets the view, which it does not widen
    handles = [Line2D([], [], color=colours[q], lw=1.2, marker="o", markersize=4,
                      label=f"DFA state {q}: " + (supervisor.mode[q] if q in supervisor.mode else "done"))
               for q in states if q in seen]
    handles += [Line2D([], [], color="black", marker="o", ls="none", markersize=4, label="x_0"),
                Patch(**_light_region(""), label="region"),
                *([Patch(label="workspace boundary", **WORKSPACE_STYLE)] if labeller.workspace is not None else [])]
    _legend_and_save(fig, path, handles, len(views), title)


def _legend_and_save(fig: Figure, path: Path, handles: list, panels: int, title: str) -> None:
    """The title, the legend (beside a single panel, below several) and the PNG."""
    fig.suptitle(title, fontsize=10)
    if panels == 1:  # a single panel is too narrow for a legend below it
        fig.set_size_inches(8.4, 4.6)
        fig.legend(handles=handles, loc="center right", fontsize=8, frameon=False)
        fig.tight_layout(rect=(0, 0, 0.6, 0.92))
    else:
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
        fig.tight_layout(rect=(0, 0.045 * -(-len(handles) // 3) + 0.02, 1, 0.92))
    fig.savefig(path, dpi=110)


def plot_dfa(path: Path, pruned: PrunedDFA, root: str, strategy_edges: set[tuple[str, str]],
             mode: Mapping[str, str] | None = None) -> None:
    """States in layers by distance from the search root; pruned edges dashed red; the strategy bold;
    an event-triggered mode map's controller written under each state that has one."""
    dfa = pruned.dfa
    depth = longest_path_layers(pruned, root)
    layers: dict[int, list[str]] = {}
    for q in dfa.states:
        layers.setdefault(depth[q], []).append(q)
    pos = {q: (d * 2.8, -(k - (len(qs) - 1) / 2) * 2.2) for d, qs in layers.items() for k, q in enumerate(qs)}
    fig = FigureCanvasAgg(Figure(figsize=(2.8 * (len(layers) + 1), 1.9 * (max(len(v) for v in layers.values()) + 1.5)))).figure
    ax = fig.subplots()

    def label(symbols) -> str:
        """The symbols that enable an edge; the empty symbol (no region) written as "none"."""
        text = " | ".join(sorted("{" + ",".join(sorted(s)) + "}" if s else "none" for s in symbols))
        return text if len(text) < 28 else text[:25] + "..."

    every_edge = set(pruned.edges) | set(pruned.pruned_edges)
    looped = {s for s, d in every_edge if s == d}
    for (s, d), edge in pruned.edges.items():
        style = {"color": "tab:green", "lw": 2.4} if (s, d) in strategy_edges else {"color": "black", "lw": 1.0}
        _arrow(ax, pos[s], pos[d], s == d, label(edge.symbols), style, _bend(pos, looped, s, d, (d, s) in every_edge))
    for s, d in pruned.pruned_edges:
        _arrow(ax, pos[s], pos[d], s == d, "pruned", {"color": "tab:red", "lw": 1.0, "linestyle": "--"}, _bend(pos, looped, s, d, (d, s) in every_edge))
    for q, (x, y) in pos.items():
        sink = pruned.is_rejecting_sink(q)
        ax.add_patch(Circle((x, y), 0.34, facecolor="#f4d6d6" if sink else "white", edgecolor="black", lw=1.2, zorder=3))
        if q in dfa.accepting:
            ax.add_patch(Circle((x, y), 0.27, facecolor="none", edgecolor="black", lw=1.0, zorder=4))
        ax.text(x, y, q, ha="center", va="center", zorder=5, fontsize=10)
        if mode and q in mode:
            ax.text(x, y - NODE_RADIUS - 0.08, mode[q], ha="center", va="top", zorder=5, fontsize=9, color=MODE_COLOUR, weight="bold")
    ax.annotate("", xy=(pos[root][0] - 0.36, pos[root][1]), xytext=(pos[root][0] - 1.1, pos[root][1]), arrowprops={"arrowstyle": "->"})
    ax.text(pos[root][0] - 1.1, pos[root][1] + 0.12, "X0", fontsize=8)
    strategy = ([Patch(facecolor=MODE_COLOUR, label="name under a state: its controller (mode map)")] if mode
                else [Line2D([], [], color="tab:green", lw=2.4, label="strategy")] if strategy_edges else [])
    handles = [Line2D([], [], color="black", label='feasible edge, labelled by its symbols ("none": in no region)'), *strategy,
               Line2D([], [], color="tab:red", ls="--", label="pruned (infeasible symbols)"),
               Patch(facecolor="#f4d6d6", edgecolor="black", label="rejecting sink"),
               Patch(facecolor="white", edgecolor="black", label="double ring: accepting")]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=8, frameon=False)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.autoscale_view()
    xs, ys = zip(*pos.values())
    ax.set_xlim(min(xs) - 1.4, max(xs) + 1.0)
    ax.set_ylim(min(ys) - 1.2, max(ys) + 1.2)
    ax.set_title("DFA (MONA states; search starts at the arrow)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def longest_path_layers(pruned: PrunedDFA, root: str) -> dict[str, int]:
    """Layer of each state: its longest distance from root over feasible edges (self-loops and cycles ignored)."""
    dfa = pruned.dfa
    depth = {root: 0}
    for _ in range(len(dfa.states)):
        for s, d in pruned.edges:
            if s != d and s in depth and depth[s] + 1 < len(dfa.states) and depth.get(d, -1) < depth[s] + 1 and d != root:
                depth[d] = depth[s] + 1
    last = max(depth.values()) + 1
    for q in dfa.states:
        depth.setdefault(q, last)
    return depth


NODE_RADIUS = 0.34  # DFA state circles, in data units
MODE_COLOUR = "tab:blue"  # a state's controller under an event-triggered mode map
LABEL_AT = 0.4  # an edge's label sits this far along it from its source, so crossing edges' labels do not meet


def _bend(pos: Mapping[str, tuple[float, float]], looped: set[str], s: str, d: str, separate: bool) -> float:
    """arc3 rad of edge s -> d: curved when it must be told from its reverse (`separate`) or would run
    through another state's circle; the side is the one whose arc keeps farthest from the other states
    and from the self-loops (with their labels) drawn above the states in `looped`."""
    if s == d:
        return 0.0
    a, b = np.asarray(pos[s], dtype=float), np.asarray(pos[d], dtype=float)
    obstacles = [np.asarray(p, dtype=float) for q, p in pos.items() if q not in (s, d)]
    obstacles += [np.asarray(pos[q], dtype=float) + off for q in looped for off in ((0, 0.6), (-0.4, 0.85), (0, 0.85), (0.4, 0.85))]
    seg = b - a

    def clearance(rad: float) -> float:
        control = (a + b) / 2 + rad * np.array([seg[1], -seg[0]])
        curve = [(1 - t) ** 2 * a + 2 * (1 - t) * t * control + t ** 2 * b for t in np.linspace(0.15, 0.85, 15)]
        return min((np.linalg.norm(p - o) for p in curve for o in obstacles), default=np.inf)

    if not separate and clearance(0.0) > NODE_RADIUS:
        return 0.0
    return max((0.25, 0.45) if separate else (0.25, -0.25, 0.45, -0.45), key=clearance)


def _arrow(ax, a, b, loop: bool, text: str, style: dict, rad: float) -> None:
    box = {"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.85}
    if loop:
        x, y = a
        ax.add_patch(FancyArrowPatch((x - 0.15, y + 0.32), (x + 0.15, y + 0.32), connectionstyle="arc3,rad=-2.2",
                                     arrowstyle="->", mutation_scale=10, **style))
        ax.text(x, y + 0.85, text, ha="center", fontsize=7, color=style["color"], bbox=box)
        return
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    u = (b - a) / np.linalg.norm(b - a)
    start, end = a + NODE_RADIUS * u, b - (NODE_RADIUS + 0.02) * u  # from circle to circle, so the head shows
    ax.add_patch(FancyArrowPatch(tuple(start), tuple(end), connectionstyle=f"arc3,rad={rad}", arrowstyle="-|>",
                                 mutation_scale=12, shrinkA=0, shrinkB=0, zorder=2, **style))
    d = end - start  # matplotlib's arc3 control point, then the quadratic Bezier at LABEL_AT
    control = (start + end) / 2 + rad * np.array([d[1], -d[0]])
    t = LABEL_AT
    at = (1 - t) ** 2 * start + 2 * (1 - t) * t * control + t ** 2 * end
    ax.text(*at, text, ha="center", va="center", fontsize=7, color=style["color"], bbox=box, zorder=2.5)
