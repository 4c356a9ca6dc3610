"""Figures a person would rather see than read: reach sets per attempted edge, and the DFA."""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Polygon, Rectangle
from matplotlib.text import Text
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from scipy.spatial import ConvexHull

from nnltl.compose.supervisor import SupervisedRun, Supervisor
from nnltl.compose.tube import EventStrategy
from nnltl.compose.verdict import Attempt
from nnltl.figures.regions import axes_3d, box_faces, draw_regions, name_regions, opaque, overlap_note, renderer
from nnltl.figures.style import ArtistStyle, PlotStyle
from nnltl.problem.automaton import PrunedDFA, state_label, state_text
from nnltl.problem.problem import Problem
from nnltl.problem.regions import Labeller
from nnltl.sets import ConvexSet

__all__ = ["PlotStyle", "plot_attempt", "plot_dfa", "plot_supervised", "plot_tube"]

DECIDING = "darkred"  # outline of the reach set that made a failed attempt fail
INITIAL = "deeppink"  # outline of the initial set (apart from the step colours and DECIDING)
WORKSPACE_STYLE: ArtistStyle = {"facecolor": "none", "edgecolor": "dimgrey", "linestyle": "--", "lw": 1.2}
ZORDER = {"sets": 2.0, "deciding": 2.5, "trajectories": 3.0, "initial": 3.5}  # regions are at 1 (nnltl.figures.regions)


PNG = {"compress_level": 1}  # zlib's fastest level: a third less encoding CPU than the default 6, files about as large
DIRECTIONS = 48  # tangent lines per projected set
_THETA = np.linspace(0, 2 * np.pi, DIRECTIONS, endpoint=False)
_UNIT = np.stack([np.cos(_THETA), np.sin(_THETA)], axis=1)
_CORNERS = np.linalg.inv(
    np.stack([_UNIT, np.roll(_UNIT, -1, axis=0)], axis=1)
)  # consecutive tangent lines meet at a vertex


def tangent_polygons(s: ConvexSet, views: Sequence[tuple[int, int]]) -> list[npt.NDArray[np.float64]]:
    """Vertices of the tangent polygon of s projected on each view (an outer approximation, exact for
    boxes), from one support-function call over the directions of all views."""
    full = np.zeros((len(views) * DIRECTIONS, s.dim))
    for k, dims in enumerate(views):
        full[k * DIRECTIONS : (k + 1) * DIRECTIONS, list(dims)] = _UNIT
    h = s.support(full).reshape(len(views), DIRECTIONS)
    rhs = np.stack([h, np.roll(h, -1, axis=1)], axis=2)  # (views, directions, 2)
    return list(np.einsum("dij,vdj->vdi", _CORNERS, rhs))


class Shadows:
    """The tangent polygons of sets on a figure's 2-D views, each piece's computed once for all the views."""

    def __init__(self, views: Sequence[tuple[int, ...]]):
        self.views = [v for v in views if len(v) == 2]
        self._done: dict[
            int, tuple[ConvexSet, dict[tuple[int, ...], npt.NDArray[np.float64]]]
        ] = {}  # id -> (piece, view -> polygon)

    def of(self, s: ConvexSet, view: tuple[int, ...]) -> list[npt.NDArray[np.float64]]:
        """The polygons of s's pieces on the view."""
        out = []
        for piece in pieces(s):
            if id(piece) not in self._done:  # the piece is kept with its polygons: its id is not reused meanwhile
                self._done[id(piece)] = (piece, dict(zip(self.views, tangent_polygons(piece, self.views), strict=True)))
            out.append(self._done[id(piece)][1][view])
        return out

    def hull(self, s: ConvexSet, view: tuple[int, ...]) -> npt.NDArray[np.float64]:
        """The convex hull of s's pieces' polygons on the view: one outline for a union of pieces."""
        points = np.concatenate(self.of(s, view))
        outline: npt.NDArray[np.float64] = points[ConvexHull(points).vertices]
        return outline


def pieces(s: ConvexSet) -> list[ConvexSet]:
    return list(getattr(s, "pieces", [s]))


def region_dims(labeller: Labeller) -> list[int]:
    """The state dimensions the regions are over, in order."""
    return sorted({d for r in labeller.regions for d in r.dims})


# A legend entry: an artist, or (artists, label) drawn side by side (a colour ramp).
LegendEntry = Artist | tuple[tuple[Artist, ...], str]

LEGEND_BESIDE = 5.0  # inches right of a single panel for its legend


def _panels(labeller: Labeller, style: PlotStyle) -> tuple[Figure, list[tuple[Axes, tuple[int, ...]]]]:
    """A figure with one panel per pair of region axes and, with three or more, a 3-D view of the first
    three; each panel style.panel_size, a single one with room for the legend beside it."""
    dims = region_dims(labeller)
    views: list[tuple[int, ...]] = list(itertools.combinations(dims, 2)) if len(dims) >= 2 else [(0, 1)]
    if len(dims) >= 3:
        views.append(tuple(dims[:3]))
    width, height = style.panel_size
    size = (width + LEGEND_BESIDE, height - 0.6) if len(views) == 1 else (width * len(views), height)
    fig = FigureCanvasAgg(Figure(figsize=size, dpi=style.dpi)).figure  # no pyplot: no global backend or figure registry
    axes = [
        fig.add_subplot(1, len(views), k + 1, **({"projection": "3d"} if len(v) == 3 else {}))
        for k, v in enumerate(views)
    ]
    return fig, list(zip(axes, views, strict=True))


def _draw_set(ax: Axes, s: ConvexSet, view: tuple[int, ...], shadows: Shadows, **style: Any) -> None:
    """s on the view: the tangent polygons of its pieces as one collection (2-D; one artist, so a union
    of many pieces draws fast), its bounding box (3-D). `fill=False` draws outlines only."""
    if len(view) == 2:
        if not style.pop("fill", True):
            style["facecolor"] = "none"
        ax.add_collection(PolyCollection(shadows.of(s, view), closed=True, **style))
    else:
        lo, hi = s.bounds(list(view))
        axes_3d(ax).add_collection3d(Poly3DCollection(box_faces(lo, hi), **style))


def _draw_trajectories(ax: Axes, traj: npt.NDArray[np.float64], view: tuple[int, ...], **style: Any) -> None:
    """Trajectories (T, k, n) on the view as one line collection (NaN rows, after a run's end, are not drawn)."""
    paths = [traj[:, p][~np.isnan(traj[:, p]).any(axis=1)][:, list(view)] for p in range(traj.shape[1])]
    paths = [path for path in paths if len(path)]
    if not paths:
        return
    if len(view) == 2:
        ax.add_collection(LineCollection(paths, **style))
    else:
        axes_3d(ax).add_collection3d(Line3DCollection(paths, **style))


def leaves_workspace(labeller: Labeller, sets: Iterable[ConvexSet], states: npt.NDArray[np.float64]) -> bool:
    """True when a drawn set or state (T, k, n; NaN rows, after a run's end, skipped) is not inside the workspace."""
    if labeller.workspace is None:
        return False
    points = states.reshape(-1, states.shape[-1])
    points = points[~np.isnan(points).any(axis=1)]
    return not labeller.in_workspace(points).all() or not all(labeller.inside_workspace(s) for s in sets)


def _finish(
    ax: Axes, view: tuple[int, ...], labeller: Labeller, title_3d: str, workspace: bool, style: PlotStyle = PlotStyle()
) -> bool:
    """Axis names; a 2-D panel is fitted to what it shows (with `workspace`, the whole workspace on
    the axes it bounds, else none of it), equal-scaled and gridded, titled with the regions that
    overlap only in its projection; the 3-D view is fitted to its boxes. True when the workspace
    boundary was drawn. Axes are named by `style`."""
    ax.set_xlabel(style.axis_name(view[0]))
    ax.set_ylabel(style.axis_name(view[1]))
    if len(view) == 3:  # a close-up of the boxes: no workspace on its axes
        axes_3d(ax).set_zlabel(style.axis_name(view[2]))
        ax.set_title(title_3d, fontsize=9)
        return False
    ws = labeller.workspace
    bounded = workspace and ws is not None and set(view) <= set(ws.dims)
    if bounded and ws is not None:
        (x0, y0), (x1, y1) = ws.lo[[ws.dims.index(d) for d in view]], ws.hi[[ws.dims.index(d) for d in view]]
        ax.update_datalim([(x0, y0), (x1, y1)])
        ax.add_artist(Rectangle((float(x0), float(y0)), float(x1 - x0), float(y1 - y0), **WORKSPACE_STYLE))
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.set_title(overlap_note(labeller, view, style), fontsize=7.5, y=1.0)  # y given: not placed by measuring the ticks
    return bounded


def mentions(formula: str, name: str) -> bool:
    """True when the LTLf formula names the atom `name`."""
    return re.search(rf"(?<![\w]){re.escape(name)}(?![\w])", formula) is not None


REGION_ROLES: dict[
    str, tuple[str, ArtistStyle]
] = {  # an edge figure's regions: legend text and style (nnltl.figures.regions.draw_regions)
    "goal": ("region to reach", {"edgecolor": "tab:blue", "facecolor": "tab:blue", "alpha": 0.25}),
    "avoid": ("region to avoid", {"edgecolor": "black", "facecolor": "black", "alpha": 0.35}),
    "allowed": ("region this edge allows", {"edgecolor": "grey", "facecolor": "none", "linestyle": ":"}),
    "unused": (
        "region not in the formula",
        {"edgecolor": "grey", "facecolor": "lightgrey", "alpha": 0.5, "linestyle": "--"},
    ),
}


def region_roles(attempt: Attempt, problem: Problem, pruned: PrunedDFA) -> dict[str, str]:
    """Each region's role on the attempt's edge: goal (in a symbol of the edge), avoid (in a symbol
    that leaves the source state elsewhere), unused (the formula does not name it), else allowed."""
    labeller = problem.labeller
    goal = pruned.guard(attempt.src, attempt.dst)
    stay = pruned.guard(attempt.src, attempt.src)
    goal_regions = {a for s in goal for a in s}
    forbidden = {a for s in labeller.feasible if s not in goal and s not in stay for a in s}
    return {
        r.name: "goal"
        if r.name in goal_regions
        else "avoid"
        if r.name in forbidden
        else "allowed"
        if mentions(problem.formula, r.name)
        else "unused"
        for r in labeller.regions
    }


def step_scale(steps: int, colour_map: str = PlotStyle.colour_map) -> ScalarMappable:
    """Colour of step t = 1 .. steps (in the colour map plots.colour_map)."""
    return ScalarMappable(Normalize(1, steps) if steps > 1 else Normalize(0.5, 1.5), colour_map)


def plot_attempt(
    path: Path,
    attempt: Attempt,
    problem: Problem,
    pruned: PrunedDFA,
    rng: np.random.Generator,
    trajectories: int = 30,
    style: PlotStyle = PlotStyle(),
) -> None:
    """The attempt's reach sets R_t, coloured by step t, over the regions (filled by their role on the
    edge), projected on every pair of region axes (and a 3-D view of their boxes), under sampled
    trajectories of its controller and the initial set; the set that decided a failure outlined."""
    if attempt.initial_set is None:
        raise ValueError("an attempt read back from result.json has no initial set to draw")
    initial_set = attempt.initial_set
    labeller = problem.labeller
    roles = region_roles(attempt, problem, pruned)
    fig, views = _panels(labeller, style)
    shadows = Shadows([view for _, view in views])
    x0 = initial_set.sample(trajectories, rng)
    steps = len(attempt.sets) or attempt.step  # an attempt refuted by simulation has no reach set: up to its step
    traj = problem.system.simulate(problem.controllers[attempt.controller], x0, steps, attempt.t0)
    kept = attempt.sets.items()  # every R_t unless the attempt outgrew verify.keep_sets
    scale = step_scale(len(attempt.sets), style.colour_map)
    failed = attempt.outcome.value != "verified" and bool(kept)  # outline the set that decided the failure
    cex = attempt.counterexample if attempt.counterexample and attempt.counterexample.found else None
    broken = (
        np.array([[cex.state]]) if cex else np.zeros((0, 1, problem.system.n_states))
    )  # the counterexample's state where it broke the rule
    outside = leaves_workspace(labeller, [s for _, s in kept], traj) or leaves_workspace(
        labeller, [], broken
    )  # then every panel shows the whole workspace
    bounded = False
    for ax, view in views:
        draw_regions(ax, labeller, view, lambda name: REGION_ROLES[roles[name]][1])
        if kept:
            _draw_steps(ax, kept, view, scale, shadows)
        if failed and len(view) == 2:
            ax.add_patch(
                Polygon(
                    shadows.hull(attempt.sets.last, view),
                    facecolor="none",
                    edgecolor=DECIDING,
                    lw=1.6,
                    zorder=ZORDER["deciding"],
                )
            )
        elif failed:
            _draw_set(ax, attempt.sets.last, view, shadows, facecolor=(0, 0, 0, 0), edgecolor=DECIDING, lw=1.5)
        _draw_trajectories(ax, traj, view, color="black", lw=0.4, alpha=0.45, zorder=ZORDER["trajectories"])
        if cex:
            _panel(ax, view).scatter(
                *broken[0, 0, list(view)], marker="X", s=60, color=DECIDING, zorder=ZORDER["initial"]
            )
        if len(view) == 2:
            ax.add_patch(
                Polygon(
                    shadows.hull(initial_set, view),
                    facecolor="none",
                    edgecolor=INITIAL,
                    lw=1.4,
                    zorder=ZORDER["initial"],
                )
            )
        bounded |= _finish(ax, view, labeller, "3-D view (bounding boxes of the reach sets)", outside, style)
    present = {role: sorted(n for n, r in roles.items() if r == role) for role in REGION_ROLES}
    handles: list[LegendEntry] = [
        Patch(label=f"{text} ({', '.join(present[role])})", **_legend_style(look))
        for role, (text, look) in REGION_ROLES.items()
        if present[role]
    ]
    n0 = len(pieces(initial_set))
    handles += [
        Patch(
            facecolor="none",
            edgecolor=INITIAL,
            lw=1.4,
            label="initial set" + (f": hull of its {n0} pieces" if n0 > 1 else ""),
        ),
        Line2D(
            [],
            [],
            color="black",
            lw=0.8,
            alpha=0.45,
            label=f"{trajectories} sampled trajectories of {attempt.controller}",
        ),
        *([Patch(label="workspace boundary", **WORKSPACE_STYLE)] if bounded else []),
        *(
            [
                Line2D(
                    [],
                    [],
                    ls="",
                    marker="X",
                    markersize=8,
                    color=DECIDING,
                    label=f"a simulated state that breaks the edge rule (step {cex.step}: {cex.kind})",
                )
            ]
            if cex
            else []
        ),
    ]
    if kept:
        ramp = tuple(Patch(facecolor=_rgba(scale, t), alpha=0.5) for t in np.linspace(1, max(len(attempt.sets), 1), 4))
        handles.append(
            (
                ramp,
                f"reach set R_t (colour: its step t, see the bar){'' if attempt.sets.complete else ', every kept step'}",
            )
        )
    if failed:
        n = len(pieces(attempt.sets.last))
        handles.append(
            Patch(
                facecolor="none",
                edgecolor=DECIDING,
                lw=1.6,
                label=f"R_{len(attempt.sets)}, the set that fails "
                f"({attempt.outcome.value}){f': hull of its {n} pieces' if n > 1 else ''}",
            )
        )
    _legend_and_save(
        fig,
        path,
        handles,
        views,
        labeller,
        f"edge {pruned.describe_edge(attempt.src, attempt.dst)} with {attempt.controller}: "
        f"{attempt.outcome.value} at step {attempt.step}",
        scale if kept else None,
    )


def _draw_steps(
    ax: Axes, kept: list[tuple[int, ConvexSet]], view: tuple[int, ...], scale: ScalarMappable, shadows: Shadows
) -> None:
    """Every kept R_t as one collection (one artist draws fastest), in step order, in the colour of
    its step t: the tangent polygons of its pieces (2-D), its bounding box (3-D)."""
    shapes: list[npt.NDArray[np.float64]] = []
    steps: list[int] = []
    for t, s in kept:
        polygons = shadows.of(s, view) if len(view) == 2 else box_faces(*s.bounds(list(view)))
        shapes += polygons
        steps += [t] * len(polygons)
    rgb = scale.to_rgba(np.array(steps, dtype=float))[:, :3]  # one colour-map call for every polygon

    def alpha(a: float) -> npt.NDArray[np.float64]:
        rgba: npt.NDArray[np.float64] = np.column_stack([rgb, np.full(len(rgb), a)])
        return rgba

    if len(view) == 2:
        ax.add_collection(
            PolyCollection(
                shapes, closed=True, facecolors=alpha(0.35), edgecolors=alpha(1.0), lw=0.8, zorder=ZORDER["sets"]
            )
        )
    else:
        axes_3d(ax).add_collection3d(Poly3DCollection(shapes, facecolors=alpha(0.15), edgecolors=alpha(0.5), lw=0.5))


def _panel(ax: Axes, view: tuple[int, ...]) -> Any:
    """Where points of the view are plotted: the Axes3D of a 3-D view (its plot and scatter take z too), else ax."""
    return axes_3d(ax) if len(view) == 3 else ax


def _rgba(scale: ScalarMappable, t: float) -> tuple[float, float, float, float]:
    """The colour of step t on the scale."""
    r, g, b, a = scale.to_rgba(np.array([t]))[0]
    return float(r), float(g), float(b), float(a)


def _legend_style(style: ArtistStyle) -> ArtistStyle:
    """A region style as a legend patch shows it (opaque, as drawn)."""
    out = {k: v for k, v in style.items() if k != "alpha"}
    if out["facecolor"] != "none":
        out["facecolor"] = opaque(out["facecolor"], style.get("alpha", 1.0))
    return out


def state_colours(states: Sequence[str]) -> dict[str, str]:
    """One colour per DFA state (tab10, in state order)."""
    return {q: f"C{k % 10}" for k, q in enumerate(states)}


def _light_region(name: str) -> ArtistStyle:
    return {"edgecolor": "black", "facecolor": "lightgrey", "alpha": 0.2}


def plot_tube(
    path: Path,
    strategy: EventStrategy,
    problem: Problem,
    pruned: PrunedDFA,
    rng: np.random.Generator,
    trajectories: int = 30,
    style: PlotStyle = PlotStyle(),
) -> None:
    """A verified event-triggered strategy's tube over the regions, one colour per DFA state, projected on
    every pair of region axes (and a 3-D view of the pieces' bounding boxes), with sampled runs of the
    supervisor (grey)."""
    if strategy.tube is None:
        raise ValueError("a strategy read back from result.json has no tube to draw")
    tube = strategy.tube
    labeller, states = problem.labeller, pruned.dfa.states
    supervisor = Supervisor(
        pruned.dfa, labeller, problem.controllers, strategy.mode, problem.system, strategy.horizon_cap
    )
    runs = supervisor.simulate(problem.initial_set.sample(trajectories, rng))
    colours = state_colours(states)
    arrival: dict[str, int] = {}  # per tagged state: the first step of its pieces
    for t, layer in enumerate(tube.layers):
        for piece in layer:
            arrival.setdefault(piece.state, t)

    def legend_label(q: str) -> str:
        named = state_text(q, pruned.state_names)
        if q in strategy.mode:
            return f"DFA state {named}: {strategy.mode[q]}, steps {strategy.steps[q][0]}-{strategy.steps[q][1]}"
        return f"DFA state {named}: done (good prefix), from step {arrival[q]}"

    fig, views = _panels(labeller, style)
    shadows = Shadows([view for _, view in views])
    outside = leaves_workspace(labeller, [p.set for layer in tube.layers for p in layer], runs.states)
    bounded = False
    for ax, view in views:
        if len(view) == 3:
            axes_3d(ax).computed_zorder = False  # drawn in the order added: later DFA states over earlier ones
        draw_regions(ax, labeller, view, _light_region)
        for q in states:
            sets = [piece.set for layer in tube.layers for piece in layer if piece.state == q]
            if len(view) == 2 and sets:  # one collection per state: thousands of patches would take minutes
                polygons = [polygon for s in sets for polygon in shadows.of(s, view)]
                ax.add_collection(
                    PolyCollection(
                        polygons, facecolor=colours[q], edgecolor=colours[q], alpha=0.25, lw=0.5, zorder=ZORDER["sets"]
                    )
                )
            for s in sets if len(view) == 3 else []:
                _draw_set(ax, s, view, shadows, facecolor=colours[q], edgecolor=colours[q], alpha=0.15, lw=0.3)
        _draw_trajectories(ax, runs.states, view, color="dimgrey", lw=0.4, alpha=0.8, zorder=ZORDER["trajectories"])
        if len(view) == 2:
            _draw_set(
                ax, problem.initial_set, view, shadows, fill=False, edgecolor="black", lw=1.2, zorder=ZORDER["initial"]
            )
        bounded |= _finish(ax, view, labeller, "3-D view (bounding boxes of the pieces)", outside, style)
    handles: list[LegendEntry] = [
        Patch(facecolor=colours[q], edgecolor=colours[q], alpha=0.5, label=legend_label(q))
        for q in states
        if q in arrival
    ]
    handles += [
        Patch(**_legend_style(_light_region("")), label="region"),
        Patch(facecolor="none", edgecolor="black", label="initial set"),
        *([Patch(label="workspace boundary", **WORKSPACE_STYLE)] if bounded else []),
        Line2D([], [], color="dimgrey", lw=0.8, label=f"{len(runs.status)} runs of the supervisor"),
    ]
    _legend_and_save(
        fig,
        path,
        handles,
        views,
        labeller,
        f"event-triggered tube of {problem.formula}\nevery piece done by step {strategy.horizon}",
    )


def plot_supervised(
    path: Path, supervisor: Supervisor, run: SupervisedRun, title: str, style: PlotStyle = PlotStyle()
) -> None:
    """Runs of `supervisor` over its regions, each step x_t -> x_{t+1} coloured by the DFA state q_t
    whose controller made it, a dot where the DFA state changes; 2-D projections and a 3-D view."""
    labeller, states = supervisor.labeller, supervisor.dfa.states
    colours = state_colours(states)
    seen = {q for q in run.dfa_states.ravel() if q is not None}
    fig, views = _panels(labeller, style)
    outside = leaves_workspace(labeller, [], run.states)
    bounded = False
    for ax, view in views:
        draw_regions(ax, labeller, view, _light_region)
        for k in range(run.states.shape[1]):
            x, q = run.states[: run.end_step[k] + 1, k], run.dfa_states[: run.end_step[k] + 1, k]
            for t in range(len(x) - 1):
                _panel(ax, view).plot(*(x[t : t + 2, d] for d in view), color=colours[q[t]], lw=1.2)
            changes = [t for t in range(1, len(x)) if q[t] != q[t - 1]]
            _panel(ax, view).scatter(*(x[changes, d] for d in view), c=[colours[q[t]] for t in changes], s=18, zorder=3)
            _panel(ax, view).scatter(*(x[:1, d] for d in view), color="black", marker="o", s=14, zorder=3)
        bounded |= _finish(ax, view, labeller, "3-D view", outside, style)
    handles: list[LegendEntry] = [
        Line2D(
            [],
            [],
            color=colours[q],
            lw=1.2,
            marker="o",
            markersize=4,
            label=f"DFA state {q}: " + supervisor.mode.get(q, "done"),
        )
        for q in states
        if q in seen
    ]
    handles += [
        Line2D([], [], color="black", marker="o", ls="none", markersize=4, label="x_0"),
        Patch(**_legend_style(_light_region("")), label="region"),
        *([Patch(label="workspace boundary", **WORKSPACE_STYLE)] if bounded else []),
    ]
    _legend_and_save(fig, path, handles, views, labeller, title)


COLOUR_BAR_WIDTH = 0.9  # inches at the right of a figure for the step colour bar, its ticks and label
# The fixed layout (inches), computed once instead of by tight_layout (which draws every panel's ticks
# to measure them): room for tick labels of up to five characters and the axis names.
MARGIN_LEFT, PANEL_GAP, MARGIN_RIGHT, MARGIN_BOTTOM = 0.75, 0.85, 0.25, 0.6
TITLE_LINE, NOTE_LINE, LEGEND_ROW = (
    0.2,
    0.14,
    0.2,
)  # a suptitle line (10 pt), a panel-title line (7.5-9 pt), a legend row (8 pt)


def _place_panels(
    fig: Figure, views: list[tuple[Axes, tuple[int, ...]]], title: str, right: float, bottom: float
) -> None:
    """The panels in a row at fixed margins: the suptitle and the panels' titles above them, `right`
    inches at the right (a legend, the colour bar), `bottom` inches below the axis names (a legend)."""
    width, height = fig.get_size_inches()
    notes = max(len(ax.get_title().splitlines()) for ax, _ in views)
    top = 0.15 + TITLE_LINE * len(title.splitlines()) + NOTE_LINE * notes + 0.1
    n = len(views)
    panel = (width - MARGIN_LEFT - right - PANEL_GAP * (n - 1)) / n
    fig.subplots_adjust(
        left=MARGIN_LEFT / width,
        right=1 - right / width,
        bottom=(bottom + MARGIN_BOTTOM) / height,
        top=1 - top / height,
        wspace=PANEL_GAP / panel,
    )


def _legend_and_save(
    fig: Figure,
    path: Path,
    handles: list[LegendEntry],
    views: list[tuple[Axes, tuple[int, ...]]],
    labeller: Labeller,
    title: str,
    steps: ScalarMappable | None = None,
) -> None:
    """The title, the legend (beside a single panel, below several), the step colour bar (with
    `steps`), the region names (placed once the layout is final) and the PNG, rendered once. A handle
    is an artist or (artists, label): a tuple drawn side by side, as a colour ramp."""
    fig.suptitle(title, fontsize=10)
    artists = [h[0] if isinstance(h, tuple) else h for h in handles]
    labels = [h[1] if isinstance(h, tuple) else str(h.get_label()) for h in handles]
    tuples: ArtistStyle = {"handler_map": {tuple: HandlerTuple(ndivide=None, pad=0)}}
    width = fig.get_figwidth()
    bar = COLOUR_BAR_WIDTH if steps is not None else 0.0
    if len(views) == 1:  # a single panel is too narrow for a legend below it
        right = (width - LEGEND_BESIDE) / width
        fig.legend(
            artists,
            labels,
            loc="center left",
            bbox_to_anchor=(right + bar / width, 0.5),
            fontsize=8,
            frameon=False,  # type: ignore[call-overload]  # HandlerTuple takes tuples of artists; FigureBase.legend's stub only Artists
            **tuples,
        )
        _place_panels(fig, views, title, LEGEND_BESIDE + 0.2, 0.0)
    else:
        fig.legend(
            artists,
            labels,
            loc="lower center",
            ncol=3,
            fontsize=8,
            frameon=False,  # type: ignore[call-overload]  # as above
            **tuples,
        )
        beside_3d = 0.45 if len(views[-1][1]) == 3 else 0.0  # a 3-D view's z-axis name stands out of its box
        _place_panels(fig, views, title, bar + MARGIN_RIGHT + beside_3d, LEGEND_ROW * -(-len(handles) // 3) + 0.1)
        right = 1 - bar / width
    flat = [ax for ax, view in views if len(view) == 2]
    for ax, view in views:
        if len(view) == 2:
            name_regions(fig, ax, labeller, view)
    if steps is not None:
        y0 = min(ax.get_position().y0 for ax in flat)
        y1 = max(ax.get_position().y1 for ax in flat)
        inch = 1 / fig.get_figwidth()
        bar_axes = fig.add_axes((right + 0.1 * inch, y0, 0.12 * inch, y1 - y0))
        colour_bar = fig.colorbar(steps, cax=bar_axes)
        colour_bar.set_label("step t of R_t", fontsize=8)
        colour_bar.ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        colour_bar.ax.tick_params(labelsize=7)
    fig.savefig(path, dpi=fig.dpi, pil_kwargs=PNG)


SINK_COLOUR = "#f4d6d6"  # fill of a rejecting sink's circle
SYMBOLS_PER_LINE = 3  # an edge label wraps after this many symbols: never cut


def edge_label(symbols: Iterable[frozenset[str]]) -> str:
    """The symbols that enable an edge, SYMBOLS_PER_LINE to a line; the empty symbol (no region) written as "none"."""
    names = sorted("{" + ",".join(sorted(s)) + "}" if s else "none" for s in symbols)
    return " |\n".join(" | ".join(names[k : k + SYMBOLS_PER_LINE]) for k in range(0, len(names), SYMBOLS_PER_LINE))


def plot_dfa(
    path: Path,
    pruned: PrunedDFA,
    root: str,
    strategy_edges: set[tuple[str, str]],
    mode: Mapping[str, str] | None = None,
    style: PlotStyle = PlotStyle(),
) -> None:
    """States in layers by distance from the search root; pruned edges dashed red; the strategy bold;
    an event-triggered mode map's controller written under each state that has one. Edge labels are
    wrapped, not cut, moved along their edges off each other, and the view is widened to show them."""
    dfa = pruned.dfa
    depth = longest_path_layers(pruned, root)
    layers: dict[int, list[str]] = {}
    for q in dfa.states:
        layers.setdefault(depth[q], []).append(q)
    pos = {q: (d * 2.8, -(k - (len(qs) - 1) / 2) * 2.2) for d, qs in layers.items() for k, q in enumerate(qs)}
    fig = FigureCanvasAgg(
        Figure(figsize=(2.8 * (len(layers) + 1), 1.9 * (max(len(v) for v in layers.values()) + 1.5)), dpi=style.dpi)
    ).figure
    ax = fig.subplots()
    every_edge = set(pruned.edges) | set(pruned.pruned_edges)
    looped = {s for s, d in every_edge if s == d}
    labels = []
    for (s, d), edge in pruned.edges.items():
        line = {"color": "tab:green", "lw": 2.4} if (s, d) in strategy_edges else {"color": "black", "lw": 1.0}
        labels.append(
            _arrow(
                ax,
                pos[s],
                pos[d],
                s == d,
                edge_label(edge.symbols),
                line,
                _bend(pos, looped, s, d, (d, s) in every_edge),
            )
        )
    for s, d in pruned.pruned_edges:
        labels.append(
            _arrow(
                ax,
                pos[s],
                pos[d],
                s == d,
                "pruned",
                {"color": "tab:red", "lw": 1.0, "linestyle": "--"},
                _bend(pos, looped, s, d, (d, s) in every_edge),
            )
        )
    for q, (x, y) in pos.items():
        sink = pruned.is_rejecting_sink(q)
        ax.add_patch(
            Circle((x, y), NODE_RADIUS, facecolor=SINK_COLOUR if sink else "white", edgecolor="black", lw=1.2, zorder=3)
        )
        if q in dfa.accepting:
            ax.add_patch(Circle((x, y), 0.27, facecolor="none", edgecolor="black", lw=1.0, zorder=4))
        ax.text(x, y, q, ha="center", va="center", zorder=5, fontsize=10)
        if mode and q in mode:
            ax.text(
                x,
                y - NODE_RADIUS - 0.08,
                mode[q],
                ha="center",
                va="top",
                zorder=5,
                fontsize=9,
                color=MODE_COLOUR,
                weight="bold",
            )
    ax.annotate(
        "",
        xy=(pos[root][0] - 0.36, pos[root][1]),
        xytext=(pos[root][0] - 1.1, pos[root][1]),
        arrowprops={"arrowstyle": "->"},
    )
    ax.text(pos[root][0] - 1.1, pos[root][1] + 0.12, "X0", fontsize=8)
    strategy = (
        [Patch(facecolor=MODE_COLOUR, label="name under a state: its controller (mode map)")]
        if mode
        else [Line2D([], [], color="tab:green", lw=2.4, label="strategy")]
        if strategy_edges
        else []
    )
    ring: ArtistStyle = {"ls": "none", "marker": "o", "markeredgecolor": "black"}
    accepting = (
        Line2D([], [], markersize=12, markerfacecolor="white", **ring),
        Line2D([], [], markersize=8, markerfacecolor="none", **ring),
    )
    handles = [
        Line2D([], [], color="black", label='feasible edge, labelled by its symbols ("none": in no region)'),
        *strategy,
        *(
            [Line2D([], [], color="tab:red", ls="--", label="pruned (infeasible symbols)")]
            if pruned.pruned_edges
            else []
        ),
        *(
            [Line2D([], [], markersize=12, markerfacecolor=SINK_COLOUR, label="rejecting sink", **ring)]
            if any(pruned.is_rejecting_sink(q) for q in dfa.states)
            else []
        ),
    ]
    ax.legend(
        [*handles, accepting],
        [*(str(h.get_label()) for h in handles), "accepting (double ring)"],
        handler_map={tuple: HandlerTuple(ndivide=1)},
        loc="upper center",
        bbox_to_anchor=(0.5, -0.02),
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    width, height = fig.get_size_inches()  # a fixed layout: the title above, the legend's rows below
    title = dfa_title(pruned, width)
    bottom = (LEGEND_ROW * -(-(len(handles) + 1) // 3) + 0.25) / height
    ax.set_position((0.02, bottom, 0.96, 1 - (0.3 + TITLE_LINE * len(title.splitlines())) / height - bottom))
    ax.set_aspect("equal")
    ax.axis("off")
    xs, ys = zip(*pos.values(), strict=True)
    ax.set_xlim(min(xs) - 1.4, max(xs) + 1.0)
    ax.set_ylim(min(ys) - 1.2, max(ys) + 1.2)
    ax.set_title(title, fontsize=10, y=1.0)  # y given: not placed by measuring the (hidden) axes
    _separate_labels(fig, ax, labels)
    _fit_texts(fig, ax)
    fig.savefig(path, dpi=fig.dpi, pil_kwargs=PNG)


def dfa_title(pruned: PrunedDFA, width: float) -> str:
    """The DFA figure's title: what it shows, then every state with its meaning, as many to a line as fit `width`
    inches (about 12 characters an inch at 10 pt)."""
    lines, line = ["DFA (MONA states; search starts at the arrow)"], ""
    for q in pruned.dfa.states:
        item = state_label(q, pruned.state_names)
        if line and len(line) + len(item) + 2 > 12 * width:
            lines.append(line + ",")
            line = ""
        line = f"{line}, {item}" if line else item
    return "\n".join([*lines, line])


def _separate_labels(
    fig: Figure, ax: Axes, labels: list[tuple[Text, Callable[[float], npt.NDArray[np.float64]] | None]]
) -> None:
    """Move each edge label that meets an earlier one (or a state) along its edge to the first spot
    (LABEL_SPOTS) where it meets none; self-loop labels stay above their states."""
    measure = renderer(fig)
    ax.apply_aspect()
    states = [p.get_window_extent(measure) for p in ax.patches if isinstance(p, Circle)]
    placed = [text.get_window_extent(measure) for text, along in labels if along is None]
    for text, along in labels:
        if along is None:
            continue
        for t in LABEL_SPOTS:
            text.set_position(tuple(along(t)))
            extent = text.get_window_extent(measure)
            if not any(extent.overlaps(b) for b in placed + states):
                break
        else:
            text.set_position(tuple(along(LABEL_AT)))
            extent = text.get_window_extent(measure)
        placed.append(extent)


def _fit_texts(fig: Figure, ax: Axes) -> None:
    """Widen the view so that every text in it shows whole (tall wrapped labels above the self-loops)."""
    measure = renderer(fig)
    for _ in range(2):  # the scale changes with the limits: once more to settle
        ax.apply_aspect()
        inverse = ax.transData.inverted()
        corners = np.concatenate([inverse.transform(t.get_window_extent(measure).corners()) for t in ax.texts])
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        ax.set_xlim(min(x0, corners[:, 0].min() - 0.1), max(x1, corners[:, 0].max() + 0.1))
        ax.set_ylim(min(y0, corners[:, 1].min() - 0.1), max(y1, corners[:, 1].max() + 0.1))


def longest_path_layers(pruned: PrunedDFA, root: str) -> dict[str, int]:
    """Layer of each state: its longest distance from root over feasible edges (self-loops and cycles ignored)."""
    dfa = pruned.dfa
    depth = {root: 0}
    for _ in range(len(dfa.states)):
        for s, d in pruned.edges:
            if (
                s != d
                and s in depth
                and depth[s] + 1 < len(dfa.states)
                and depth.get(d, -1) < depth[s] + 1
                and d != root
            ):
                depth[d] = depth[s] + 1
    last = max(depth.values()) + 1
    for q in dfa.states:
        depth.setdefault(q, last)
    return depth


NODE_RADIUS = 0.34  # DFA state circles, in data units
MODE_COLOUR = "tab:blue"  # a state's controller under an event-triggered mode map
LABEL_AT = 0.4  # an edge's label sits this far along it from its source, so crossing edges' labels do not meet
LABEL_SPOTS = (0.4, 0.3, 0.5, 0.25, 0.6, 0.2, 0.7)  # where else along its edge a label may go when it meets another


def _bend(pos: Mapping[str, tuple[float, float]], looped: set[str], s: str, d: str, separate: bool) -> float:
    """arc3 rad of edge s -> d: curved when it must be told from its reverse (`separate`) or would run
    through another state's circle; the side is the one whose arc keeps farthest from the other states
    and from the self-loops (with their labels) drawn above the states in `looped`."""
    if s == d:
        return 0.0
    a, b = np.asarray(pos[s], dtype=float), np.asarray(pos[d], dtype=float)
    obstacles = [np.asarray(p, dtype=float) for q, p in pos.items() if q not in (s, d)]
    obstacles += [
        np.asarray(pos[q], dtype=float) + off
        for q in looped
        for off in ((0, 0.6), (-0.4, 0.85), (0, 0.85), (0.4, 0.85))
    ]
    seg = b - a

    def clearance(rad: float) -> float:
        control = (a + b) / 2 + rad * np.array([seg[1], -seg[0]])
        curve = [(1 - t) ** 2 * a + 2 * (1 - t) * t * control + t**2 * b for t in np.linspace(0.15, 0.85, 15)]
        return min((float(np.linalg.norm(p - o)) for p in curve for o in obstacles), default=math.inf)

    if not separate and clearance(0.0) > NODE_RADIUS:
        return 0.0
    return max((0.25, 0.45) if separate else (0.25, -0.25, 0.45, -0.45), key=clearance)


def _arrow(
    ax: Axes, a: tuple[float, float], b: tuple[float, float], loop: bool, text: str, style: ArtistStyle, rad: float
) -> tuple[Text, Callable[[float], npt.NDArray[np.float64]] | None]:
    """Edge a -> b (a self-loop above a when `loop`) with its label; returns the label and, for an
    edge between two states, the point at fraction t along it (to move the label)."""
    box = {"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.85}
    if loop:
        x, y = a
        ax.add_patch(
            FancyArrowPatch(
                (x - 0.15, y + 0.32),
                (x + 0.15, y + 0.32),
                connectionstyle="arc3,rad=-2.2",
                arrowstyle="->",
                mutation_scale=10,
                **style,
            )
        )
        return ax.text(x, y + 0.78, text, ha="center", va="bottom", fontsize=7, color=style["color"], bbox=box), None
    pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    u = (pb - pa) / np.linalg.norm(pb - pa)
    start, end = pa + NODE_RADIUS * u, pb - (NODE_RADIUS + 0.02) * u  # from circle to circle, so the head shows
    ax.add_patch(
        FancyArrowPatch(
            tuple(start),
            tuple(end),
            connectionstyle=f"arc3,rad={rad}",
            arrowstyle="-|>",
            mutation_scale=12,
            shrinkA=0,
            shrinkB=0,
            zorder=2,
            **style,
        )
    )
    d = end - start  # matplotlib's arc3 control point, then the quadratic Bezier
    control = (start + end) / 2 + rad * np.array([d[1], -d[0]])

    def along(t: float) -> npt.NDArray[np.float64]:
        point: npt.NDArray[np.float64] = (1 - t) ** 2 * start + 2 * (1 - t) * t * control + t**2 * end
        return point

    x, y = along(LABEL_AT)
    return ax.text(
        float(x), float(y), text, ha="center", va="center", fontsize=7, color=style["color"], bbox=box, zorder=2.5
    ), along
