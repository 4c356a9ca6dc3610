"""Event-triggered verification: a tube of DFA-tagged reach sets under a mode map q -> controller.

The tube at step t is a list of pieces (q, R): every true trajectory whose DFA state after reading
x_t is q has x_t in one of q's pieces. Step 0 is X0 split from the DFA's initial state. Each step,
every piece (q, R) not in a good-prefix state is advanced one step under mode[q] with
`next(iter(backend.reach(system, controller, R, t)))`; the new set R' must lie in the workspace; it
is split over the symbols it may produce (nnltl.problem.regions.Labeller.possible_symbols), each successor
q' = delta(q, symbol) getting a sound over-approximation of the part of R' whose label leads to q':

- ZonotopeUnion (lp's output for a partitioned set) and Zonotope: per zonotope piece. A piece
  surely inside or surely disjoint from every region has one symbol and goes, exactly, to that
  symbol's successor; a piece that straddles a region boundary goes whole to every successor its
  possible symbols lead to (sound, and it keeps the piece's generators, so all correlation).
- Box (interval's output, lp with output=box): per possible symbol, the box intersected with the
  boxes of the regions that symbol requires (exact box arithmetic; an empty intersection means no
  point has that symbol); a successor gets the bounding box of its symbols' boxes.
- Polytope, Ellipsoid (lp with output=polytope, sdp): the whole set to every possible successor.

A successor that is a rejecting sink, a set outside the workspace, or pieces left at step
`horizon_cap` are failures (step, piece state, controller, symbol on record); so are the pieces of a DFA state
that lie in an invariant box reading no symbol that moves the DFA on (nnltl.reach.fixed_point: they can never
finish, docs/semantics.md), found every `verify.fixed_point.every` steps. Pieces in a
good-prefix state (accepting, and every feasible word from it stays accepting) are done. When a
layer has more than `max_pieces` pieces, the pieces of each DFA state are merged: zonotope pieces
by concatenation into one ZonotopeUnion (exact), any other set type by its bounding box (sound,
lossy); a union of more than `max_union_pieces` zonotopes is then box-reduced (groups of nearby
pieces replaced by their bounding boxes). The mode map is verified when no piece is left.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from nnltl.compose.verdict import Outcome
from nnltl.problem.automaton import PrunedDFA, good_prefix_states, state_text
from nnltl.problem.problem import Problem
from nnltl.problem.regions import Labeller, Relation, Symbol
from nnltl.reach.backend import ReachBackend, ReachFailure
from nnltl.reach.cache import uncached
from nnltl.reach.fixed_point import FixedPointCheck, FixedPointSettings, InvariantBox
from nnltl.sets import Box, ConvexSet, Zonotope, ZonotopeUnion
from nnltl.sets.cut import cut_zonotope

# Outward pad of a merged or box-reduced set (relative and absolute): covers the round-off of the
# bounds it is computed from (a few ulps of the numbers summed).
MERGE_PAD = 1e-12


@dataclass(frozen=True)
class Piece:
    """One tagged set of the tube: trajectories in DFA state `state` are inside `set`."""

    state: str
    set: ConvexSet


@dataclass(frozen=True)
class Branch:
    """The part of a set sent to one successor, and the symbols that lead there."""

    set: ConvexSet
    symbols: frozenset[Symbol]


# ---- splitting -----------------------------------------------------------------------------------
def split(labeller: Labeller, pruned: PrunedDFA, state: str, R: ConvexSet) -> dict[str, Branch]:
    """Successor DFA state -> the part of R (a sound over-approximation) whose label leads there from `state`.

    R must lie inside the workspace (every label it may read is then feasible)."""
    if isinstance(R, (ZonotopeUnion, Zonotope)):
        return _split_zonotopes(labeller, pruned, state, R)
    if isinstance(R, Box):
        return _split_box(labeller, pruned, state, R)
    out: dict[str, set[Symbol]] = {}
    for sym in labeller.possible_symbols(R):
        out.setdefault(pruned.step(state, sym), set()).add(sym)
    return {q: Branch(R, frozenset(syms)) for q, syms in out.items()}


def _split_zonotopes(
    labeller: Labeller, pruned: PrunedDFA, state: str, R: ZonotopeUnion | Zonotope
) -> dict[str, Branch]:
    union = R if isinstance(R, ZonotopeUnion) else ZonotopeUnion(R.center[None], R.generators[None])
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    symbols: dict[str, set[Symbol]] = {}
    whole: dict[str, list[int]] = {}  # per successor, the pieces it gets uncut
    lo_all, hi_all = union.piece_bounds()
    for k, relations in enumerate(piece_relations(labeller, union)):
        c, G = union.centers[k], union.generator_batch[k]
        straddles = any(r is Relation.UNKNOWN for r in relations.values())
        for sym in labeller.possible_symbols(union.pieces[k], relations):
            cut = _cut_to_cell(labeller, relations, sym, c, G, lo_all[k], hi_all[k]) if straddles else (c, G)
            if cut is None:
                continue  # no point of the piece carries this symbol
            q = pruned.step(state, sym)
            symbols.setdefault(q, set()).add(sym)
            if cut[0] is c:
                if whole.get(q) and whole[q][-1] == k:
                    continue  # this piece already goes there whole
                whole.setdefault(q, []).append(k)
            parts.setdefault(q, []).append(cut)
    out = {}
    for q, pieces in parts.items():
        if whole.get(q) == list(range(len(union))) and len(pieces) == len(union):
            out[q] = Branch(R, frozenset(symbols[q]))  # the whole set, uncut: keep its identity (reach memo)
            continue
        width = max(G.shape[1] for _, G in pieces)
        gens = np.stack([np.pad(G, ((0, 0), (0, width - G.shape[1]))) for _, G in pieces])
        out[q] = Branch(ZonotopeUnion(np.stack([c for c, _ in pieces]), gens), frozenset(symbols[q]))
    return out


def _cut_to_cell(
    labeller: Labeller,
    relations: Mapping[str, Relation],
    sym: Symbol,
    c: np.ndarray,
    G: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """A zonotope piece cut to the points that may carry `sym` (nnltl.sets.cut): inside each region of sym
    it may leave (that region's facets), and outside each region it straddles but sym excludes, where only
    one facet of that region crosses the piece (the complement of a box is convex only there)."""
    n = len(c)
    normals, offsets = [], []
    for region in labeller.regions:
        if relations[region.name] is not Relation.UNKNOWN:
            continue
        facets = []  # (normal, offset) of the halfspaces whose intersection is the region
        for i, d in enumerate(region.dims):
            e = np.zeros(n)
            e[d] = 1.0
            facets.append((e, float(region.hi[i]), bool(hi[d] > region.hi[i])))  # is the piece partly beyond it?
            facets.append((-e, -float(region.lo[i]), bool(lo[d] < region.lo[i])))
        if region.name in sym:
            normals += [a for a, _, _ in facets]
            offsets += [b for _, b, _ in facets]
        else:
            crossed = [(a, b) for a, b, cuts in facets if cuts]
            if len(crossed) == 1:  # outside the region = beyond its one crossed facet
                a, b = crossed[0]
                normals.append(-a)
                offsets.append(-b)
    if not normals:
        return c, G
    return cut_zonotope(c, G, np.array(normals), np.array(offsets))


def piece_relations(labeller: Labeller, union: ZonotopeUnion) -> list[dict[str, Relation]]:
    """Per zonotope piece, its relation to every region: bounds decide first, then a point of the piece found in
    the region (a witness: not disjoint), and the exact disjointness test the rest."""
    rows: list[dict[str, Relation]] = [{} for _ in range(len(union))]
    for region in labeller.regions:
        dims = list(region.dims)
        lo, hi = union.piece_bounds(dims)
        inside = np.all((lo >= region.lo) & (hi <= region.hi), axis=1)
        apart = np.any((hi < region.lo) | (lo > region.hi), axis=1)
        for k in range(len(union)):
            if inside[k]:
                rows[k][region.name] = Relation.INSIDE
            elif apart[k]:
                rows[k][region.name] = Relation.DISJOINT
            elif meets_box(union.centers[k, dims], union.generator_batch[k][dims], region.lo, region.hi):
                rows[k][region.name] = Relation.UNKNOWN
            elif union.pieces[k].is_disjoint_from_box(region.lo, region.hi, region.dims):
                rows[k][region.name] = Relation.DISJOINT
            else:
                rows[k][region.name] = Relation.UNKNOWN
    return rows


def meets_box(c: np.ndarray, G: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """True when a point of the zonotope {c + G xi} is found in the box [lo, hi]: on the segment from c to the
    vertex furthest towards the box point nearest c, or towards the box centre (False proves nothing).

    A witness only ever leads to the answer "may meet", which is always sound; it spares the exact test's
    facet enumeration in the common case of a piece that does straddle the region."""
    for target in (np.clip(c, lo, hi), (lo + hi) / 2):
        v = G @ np.sign(G.T @ (target - c))  # the segment c + s v, s in [0, 1], lies in the zonotope
        moving = v != 0
        if np.any(~moving & ((c < lo) | (c > hi))):
            continue  # a coordinate that stays outside the box along the whole segment
        a, b = (lo - c)[moving] / v[moving], (hi - c)[moving] / v[moving]
        if max(0.0, np.minimum(a, b).max(initial=0.0)) <= min(1.0, np.maximum(a, b).min(initial=1.0)):
            return True
    return False


def _split_box(labeller: Labeller, pruned: PrunedDFA, state: str, R: Box) -> dict[str, Branch]:
    boxes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    symbols: dict[str, set[Symbol]] = {}
    for sym in labeller.possible_symbols(R):
        lo, hi = R.lo.copy(), R.hi.copy()
        for name in sym:
            region = labeller.region(name)
            dims = list(region.dims)
            lo[dims] = np.maximum(lo[dims], region.lo)
            hi[dims] = np.minimum(hi[dims], region.hi)
        if np.any(lo > hi):
            continue  # no point of R lies in every region of sym
        q = pruned.step(state, sym)
        if q in boxes:
            lo, hi = np.minimum(boxes[q][0], lo), np.maximum(boxes[q][1], hi)
        boxes[q] = (lo, hi)
        symbols.setdefault(q, set()).add(sym)
    return {
        q: Branch(R if np.array_equal(lo, R.lo) and np.array_equal(hi, R.hi) else Box(lo, hi), frozenset(symbols[q]))
        for q, (lo, hi) in boxes.items()
    }


# ---- merging -------------------------------------------------------------------------------------
def merge_sets(sets: Sequence[ConvexSet], max_union_pieces: int) -> ConvexSet:
    """One set containing all of `sets`: zonotopes concatenated into a union (exact; box-reduced beyond
    `max_union_pieces` zonotopes), any other set type merged into its bounding box."""
    if len(sets) == 1:
        return sets[0]
    zonotopes = [s for s in sets if isinstance(s, (Zonotope, ZonotopeUnion))]
    if len(zonotopes) == len(sets):
        centers, gens = [], []
        for s in zonotopes:
            u = s if isinstance(s, ZonotopeUnion) else ZonotopeUnion(s.center[None], s.generators[None])
            centers.append(u.centers)
            gens.append(u.generator_batch)
        union = ZonotopeUnion(np.concatenate(centers), _pad_generators(gens))
        return box_reduce(union, max_union_pieces) if len(union) > max_union_pieces else union
    lo = np.min([s.bounds()[0] for s in sets], axis=0)
    hi = np.max([s.bounds()[1] for s in sets], axis=0)
    return Box(lo, hi).inflate(MERGE_PAD, MERGE_PAD)


def _pad_generators(batches: Sequence[np.ndarray]) -> np.ndarray:
    q = max(G.shape[2] for G in batches)
    return np.concatenate([np.pad(G, ((0, 0), (0, 0), (0, q - G.shape[2]))) for G in batches])


def box_reduce(union: ZonotopeUnion, limit: int) -> ZonotopeUnion:
    """At most `limit` pieces: the pieces are grouped by a k-d split of their centres (the largest group cut at
    its median along its widest axis) and each group of several is replaced by its padded bounding box."""
    groups = [np.arange(len(union))]
    while len(groups) < limit:
        k = max(range(len(groups)), key=lambda i: len(groups[i]))
        g = groups[k]
        if len(g) < 2:
            break
        axis = int(np.argmax(np.ptp(union.centers[g], axis=0)))
        order = g[np.argsort(union.centers[g, axis], kind="stable")]
        groups[k : k + 1] = [order[: len(g) // 2], order[len(g) // 2 :]]
    lo, hi = union.piece_bounds()
    pieces = []
    for g in groups:
        if len(g) == 1:
            pieces.append((union.centers[g[0]], union.generator_batch[g[0]]))
        else:
            box = Box(lo[g].min(axis=0), hi[g].max(axis=0)).inflate(MERGE_PAD, MERGE_PAD)
            pieces.append((box.center, np.diag(box.radius)))
    return ZonotopeUnion(np.stack([c for c, _ in pieces]), _pad_generators([G[None] for _, G in pieces]))


# ---- results -------------------------------------------------------------------------------------
@dataclass
class TubeFailure:
    """Why a mode map is not verified: the step, the piece's DFA state, its controller and the symbol."""

    outcome: Outcome
    step: int
    state: str
    controller: str | None
    symbol: Symbol | None
    detail: str
    undecided: bool = False  # the reach-call cap stopped the computation: neither verified nor refuted
    invariant: InvariantBox | None = None  # the proof that the state's pieces can never finish (an early stop)

    def to_dict(self) -> dict[str, Any]:
        return {
            "outcome": self.outcome.value,
            "step": self.step,
            "state": self.state,
            "controller": self.controller,
            "symbol": None if self.symbol is None else sorted(self.symbol),
            "detail": self.detail,
            **({"undecided": True} if self.undecided else {}),
            **({"invariant": self.invariant.to_dict()} if self.invariant is not None else {}),
        }

    @property
    def informativeness(self) -> tuple[int, int]:
        """How much the failure says about the mode map, then how far its tube got (its step); more is larger.

        A concrete violation (a rejecting sink, the workspace left, no feasible symbol) says most; then pieces proved
        never to finish (an invariant box); then a backend failure; then pieces merely left at the horizon cap."""
        if self.outcome is Outcome.ENTERS_FORBIDDEN:
            kind = 3
        elif self.invariant is not None:
            kind = 2
        else:
            kind = 1 if self.outcome is Outcome.SOLVER_FAILED else 0
        return kind, self.step


def most_informative(failures: Sequence[TubeFailure]) -> TubeFailure:
    """The failure with the largest `informativeness`; among equals the first."""
    return max(failures, key=lambda f: f.informativeness)


@dataclass
class Tube:
    """layers[t]: the pieces at step t after splitting (those reaching a good prefix included)."""

    layers: list[list[Piece]]

    def sets_at(self, step: int, state: str) -> list[ConvexSet]:
        return [p.set for p in self.layers[step] if p.state == state] if step < len(self.layers) else []

    @cached_property
    def boxes(self) -> list[dict[str, dict[str, list[float]]]]:
        """(Computed once.) Per step, per DFA state: {lo, hi}, the bounding box of its pieces (exact bounds) grown outward by
        TUBE_BOX_PAD (round-off), a cheap outer bound of the tube that a deployed supervisor checks."""
        out = []
        for layer in self.layers:
            per: dict[str, tuple[np.ndarray, np.ndarray]] = {}
            for p in layer:
                lo, hi = p.set.bounds()
                old = per.get(p.state)
                per[p.state] = (lo, hi) if old is None else (np.minimum(old[0], lo), np.maximum(old[1], hi))
            out.append(
                {
                    q: {
                        "lo": (lo - TUBE_BOX_PAD * (1 + np.abs(lo))).tolist(),
                        "hi": (hi + TUBE_BOX_PAD * (1 + np.abs(hi))).tolist(),
                    }
                    for q, (lo, hi) in sorted(per.items())
                }
            )
        return out


TUBE_BOX_PAD = 1e-9  # relative and absolute outward growth of Tube.boxes: far above round-off, far below any set's size


@dataclass
class EventStrategy:
    """A verified mode map: mode[q] runs while the DFA is in q, at steps first..last of `steps[q]`."""

    mode: dict[str, str]
    steps: dict[str, tuple[int, int]]
    horizon: int  # every trajectory reaches a good prefix by this step
    horizon_cap: int
    tube: Tube | None = field(repr=False)  # None in a strategy read back from result.json (its boxes are kept)
    kind: str = "event"
    recorded_boxes: list[dict[str, dict[str, list[float]]]] | None = field(default=None, repr=False)

    @property
    def boxes(self) -> list[dict[str, dict[str, list[float]]]]:
        """The tube's boxes per step and DFA state (Tube.boxes), as verified or as recorded."""
        return self.tube.boxes if self.tube is not None else list(self.recorded_boxes or [])

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "mode": dict(self.mode),
            "steps": {q: {"first": a, "last": b} for q, (a, b) in self.steps.items()},
            "horizon": self.horizon,
            "horizon_cap": self.horizon_cap,
            "tube": self.boxes,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EventStrategy:
        """A strategy of result.json: the mode map, its steps and the tube's boxes (not its sets)."""
        return cls(
            {str(q): str(c) for q, c in data["mode"].items()},
            {str(q): (int(s["first"]), int(s["last"])) for q, s in data["steps"].items()},
            int(data["horizon"]),
            int(data["horizon_cap"]),
            None,
            recorded_boxes=list(data["tube"]),
        )

    def summary(self, names: dict[str, str]) -> str:
        """Its line of the printed summary."""
        mode = ", ".join(f"{state_text(q, names)}: {c}" for q, c in self.mode.items())
        return f"strategy (event-triggered mode map): {mode}; every run done by step {self.total_horizon}"

    def brief(self) -> str:
        """In a few words: "mode 1: xi1, 2: xi2"."""
        return "mode " + ", ".join(f"{q}: {c}" for q, c in self.mode.items())

    @property
    def total_horizon(self) -> int:
        return self.horizon

    @property
    def path(self) -> list[str]:
        """No fixed DFA path: the mode follows whatever states the trajectories visit."""
        return []


@dataclass(frozen=True)
class Snapshot:
    """The tube at step `step`: the live pieces (merged, about to be advanced) and what led there."""

    step: int
    live: tuple[Piece, ...]
    layers: tuple[tuple[Piece, ...], ...]
    steps: tuple[tuple[str, int, int], ...]


@dataclass(frozen=True)
class NeedsMode:
    """The tube reached `state`, which the mode map does not cover; resume from `snapshot` with it added."""

    state: str
    snapshot: Snapshot


@dataclass(frozen=True)
class FailedRun:
    """A run of the tube that failed: its mode map, its layers up to the failure (layers[t]: step t's pieces after
    splitting) and the failure (nnltl.compose.tube_repartition continues such a run from a re-cut layer)."""

    mode: dict[str, str]
    layers: tuple[tuple[Piece, ...], ...]
    failure: TubeFailure


class _ReachCapHit(Exception):
    pass


# ---- the verifier --------------------------------------------------------------------------------
class TubeVerifier:
    """Computes the tube of a (partial) mode map; one-step reach results are shared across calls.

    `run(mode)` returns an EventStrategy (verified), a TubeFailure, or NeedsMode when the tube reaches
    a state the map lacks (the search then extends the map and resumes from the snapshot).
    """

    def __init__(
        self,
        problem: Problem,
        pruned: PrunedDFA,
        backend: ReachBackend,
        horizon_cap: int,
        max_pieces: int = 8,
        max_union_pieces: int = 256,
        max_reach_calls: int | None = None,
        fixed_point: FixedPointSettings = FixedPointSettings(),
    ):
        self.problem, self.pruned, self.backend = problem, pruned, backend
        self.fixed_point = fixed_point
        self.horizon_cap, self.max_pieces, self.max_union_pieces = (
            int(horizon_cap),
            int(max_pieces),
            int(max_union_pieces),
        )
        self.max_reach_calls = None if max_reach_calls is None else int(max_reach_calls)
        self.good = good_prefix_states(pruned)
        self._memo: dict[tuple[str, int, int], tuple[ConvexSet, ConvexSet]] = {}
        self.reach_calls = 0
        self.memo_hits = 0
        self.reach_seconds = 0.0
        self.cap_hit = False
        self.fixed_point_checks = 0  # one-step images of candidate invariant boxes the backend computed
        self.failed: list[FailedRun] = []  # every decided failure of run(), in the order of the runs
        self._layers: list[tuple[Piece, ...]] = []

    def run(self, mode: Mapping[str, str], snapshot: Snapshot | None = None) -> EventStrategy | TubeFailure | NeedsMode:
        """The tube under `mode` from X0 (or from `snapshot`), until verified, failed or an unmapped state; a failure
        that is not undecided is also kept in `failed`."""
        self._layers = []
        result = self._run(mode, snapshot)
        if isinstance(result, TubeFailure) and not result.undecided:
            self.failed.append(FailedRun(dict(mode), tuple(self._layers), result))
        return result

    def resume_at(self, layers: Sequence[Sequence[Piece]], step: int) -> Snapshot:
        """The snapshot at `step` of a tube with these layers (a FailedRun's): its live pieces merged as run() merges
        them, the layers up to `step`, and the steps each state's mode ran before it."""
        steps: dict[str, tuple[int, int]] = {}
        for t in range(step):
            for q in dict.fromkeys(p.state for p in layers[t] if p.state not in self.good):
                steps[q] = (steps[q][0] if q in steps else t, t)
        live = self._merge([p for p in layers[step] if p.state not in self.good])
        return Snapshot(
            step,
            tuple(live),
            tuple(tuple(layer) for layer in layers[: step + 1]),
            tuple((q, *s) for q, s in steps.items()),
        )

    def _run(self, mode: Mapping[str, str], snapshot: Snapshot | None) -> EventStrategy | TubeFailure | NeedsMode:
        if snapshot is None:
            first = self._receive(0, [(self.pruned.dfa.initial, None, self.problem.initial_set)])
            if isinstance(first, TubeFailure):
                return first
            snapshot = Snapshot(
                0, tuple(self._merge([p for p in first if p.state not in self.good])), (tuple(first),), ()
            )
        t, live, layers = snapshot.step, list(snapshot.live), list(snapshot.layers)
        self._layers = layers  # grows with the run: FailedRun's layers
        steps = {q: (a, b) for q, a, b in snapshot.steps}
        watches: dict[str, FixedPointCheck] = {}
        while live:
            if t >= self.horizon_cap:
                left = sorted({p.state for p in live}, key=self.pruned.dfa.states.index)
                named = ", ".join(map(self._named, left))
                return TubeFailure(
                    Outcome.GOAL_NOT_REACHED,
                    t,
                    left[0],
                    mode.get(left[0]),
                    None,
                    f"step {t} (the horizon cap): pieces are left in DFA state(s) {named}, not a good prefix",
                )
            missing = [q for q in self.pruned.dfa.states if q not in mode and any(p.state == q for p in live)]
            if missing:
                return NeedsMode(
                    missing[0], Snapshot(t, tuple(live), tuple(layers), tuple((q, a, b) for q, (a, b) in steps.items()))
                )
            stuck = self._never_done(mode, live, t, watches)
            if stuck is not None:
                return stuck
            for q in {p.state for p in live}:
                steps[q] = (steps[q][0] if q in steps else t, t)
            advanced = []
            for piece in live:
                controller = mode[piece.state]
                try:
                    advanced.append((piece.state, controller, self.one_step(controller, piece.set, t)))
                except ReachFailure as exc:
                    return TubeFailure(
                        Outcome.SOLVER_FAILED,
                        t + 1,
                        piece.state,
                        controller,
                        None,
                        f"step {t + 1}: backend {self.backend.name} failed on a piece in DFA state "
                        f"{self._named(piece.state)} under {controller}: {exc}",
                    )
                except _ReachCapHit:
                    return TubeFailure(
                        Outcome.GOAL_NOT_REACHED,
                        t + 1,
                        piece.state,
                        controller,
                        None,
                        f"undecided at step {t + 1}: the search's cap of {self.max_reach_calls} reach "
                        "calls was reached",
                        undecided=True,
                    )
            layer = self._receive(t + 1, advanced)
            if isinstance(layer, TubeFailure):
                return layer
            layers.append(tuple(layer))
            live = self._merge([p for p in layer if p.state not in self.good])
            t += 1
        return EventStrategy(
            dict(mode),
            {q: steps[q] for q in self.pruned.dfa.states if q in steps},
            t,
            self.horizon_cap,
            Tube([list(layer) for layer in layers]),
        )

    def one_step(self, controller: str, R: ConvexSet, t: int) -> ConvexSet:
        """R_1 of `controller` from R at absolute time t (memoised per controller, set object and time)."""
        key = (controller, id(R), t)
        hit = self._memo.get(key)
        if hit is not None:
            self.memo_hits += 1
            return hit[1]
        if self.max_reach_calls is not None and self.reach_calls >= self.max_reach_calls:
            self.cap_hit = True
            raise _ReachCapHit
        self.reach_calls += 1
        tick = time.perf_counter()
        iterator = self.backend.reach(self.problem.system, self.problem.controllers[controller], R, t)
        try:
            nxt = next(iter(iterator))
        except StopIteration:
            raise ReachFailure("the backend yielded no set") from None
        finally:
            close = getattr(iterator, "close", None)
            if close:
                close()
            self.reach_seconds += time.perf_counter() - tick
        self._memo[key] = (R, nxt)  # R is kept so that its id stays unique
        return nxt

    def _receive(self, t: int, items: Iterable[tuple[str, str | None, ConvexSet]]) -> list[Piece] | TubeFailure:
        """Split each new set (its source state and controller) over its successors; check workspace and sinks."""
        lab, out = self.problem.labeller, []
        for q, controller, R in items:
            who = (
                f"X0 (read from the initial state {q})"
                if controller is None
                else f"the set of a piece in DFA state {self._named(q)} under {controller}"
            )
            if not lab.inside_workspace(R):
                return TubeFailure(
                    Outcome.ENTERS_FORBIDDEN, t, q, controller, None, f"step {t}: {who} leaves the workspace"
                )
            branches = split(lab, self.pruned, q, R)
            if not branches:
                return TubeFailure(
                    Outcome.ENTERS_FORBIDDEN, t, q, controller, None, f"step {t}: {who} has no feasible symbol"
                )
            for dst, branch in branches.items():
                if self.pruned.is_rejecting_sink(dst):
                    sym = min(branch.symbols, key=lambda s: sorted(s))
                    return TubeFailure(
                        Outcome.ENTERS_FORBIDDEN,
                        t,
                        q,
                        controller,
                        sym,
                        f"step {t}: {who} may read {_show(sym)}, which moves the DFA to {self._named(dst)}",
                    )
                out.append(Piece(dst, branch.set))
        return out

    def _never_done(
        self, mode: Mapping[str, str], live: Sequence[Piece], t: int, watches: dict[str, FixedPointCheck]
    ) -> TubeFailure | None:
        """The failure of a live DFA state q whose pieces at step t lie in an invariant box of mode[q]'s closed loop
        that reads no symbol moving the DFA out of q (nnltl.reach.fixed_point; soundness: docs/semantics.md)."""
        if t == 0 or self.fixed_point.every == 0:
            return None
        for q in sorted({p.state for p in live}, key=self.pruned.dfa.states.index):
            watch = watches.get(q)
            if watch is None:
                moving = frozenset(s for s in self.pruned.feasible if self.pruned.dfa.step(q, s) != q)
                watch = watches[q] = FixedPointCheck(
                    self.fixed_point,
                    uncached(self.backend),
                    self.problem.system,
                    self.problem.controllers[mode[q]],
                    self.problem.labeller,
                    moving,
                    0,
                )
            if not watch.active:
                continue  # a time-varying system, or a backend that takes no box: no proof possible
            bounds = [p.set.bounds() for p in live if p.state == q]
            hull = Box(np.min([lo for lo, _ in bounds], axis=0), np.max([hi for _, hi in bounds], axis=0))
            checks, tick = watch.checks, time.perf_counter()
            proof = watch.offer(t, hull)
            self.fixed_point_checks += watch.checks - checks
            self.reach_seconds += time.perf_counter() - tick
            if proof is not None:
                return TubeFailure(
                    Outcome.GOAL_NOT_REACHED,
                    t,
                    q,
                    mode[q],
                    None,
                    f"step {t}: the pieces in DFA state {self._named(q)} lie in the box {proof.box!r}, which the "
                    f"closed loop under {mode[q]} maps into itself and which reads no symbol that moves the DFA out "
                    f"of {self._named(q)}: they can never reach a good prefix (stopped early; horizon cap "
                    f"{self.horizon_cap})",
                    invariant=proof,
                )
        return None

    def _named(self, q: str) -> str:
        return state_text(q, self.pruned.state_names)

    def _merge(self, pieces: list[Piece]) -> list[Piece]:
        """Above max_pieces, one merged piece per DFA state (first-appearance order)."""
        if len(pieces) <= self.max_pieces:
            return pieces
        by_state: dict[str, list[ConvexSet]] = {}
        for p in pieces:
            by_state.setdefault(p.state, []).append(p.set)
        return [Piece(q, merge_sets(sets, self.max_union_pieces)) for q, sets in by_state.items()]


def _show(sym: Symbol) -> str:
    return "{" + ",".join(sorted(sym)) + "}"
