"""Named regions (axis-aligned boxes over chosen state dimensions), the workspace, and labelling."""

from __future__ import annotations

import itertools
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import numpy.typing as npt

from nnltl.checks import integers
from nnltl.errors import SpecError
from nnltl.sets import ConvexSet

Symbol = frozenset[str]  # a symbol of 2^AP: the set of atom names that hold
NAME = re.compile(r"^[a-z][a-z0-9_]*$")  # an atom of ltlf2dfa's grammar (SYMBOL_NAME)
KEYWORDS = ("true", "false", "last")  # the grammar reads these as constants, also at the start of a longer name


@dataclass(frozen=True)
class Region:
    """Closed box lo <= x[dims] <= hi; its atom has the same name."""

    name: str
    lo: npt.NDArray[np.float64]
    hi: npt.NDArray[np.float64]
    dims: tuple[int, ...]

    @property
    def center(self) -> npt.NDArray[np.float64]:
        center: npt.NDArray[np.float64] = (self.lo + self.hi) / 2
        return center

    def contains_points(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        p = np.atleast_2d(points)[:, list(self.dims)]
        inside: npt.NDArray[np.bool_] = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        return inside

    def margin(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Signed distance (inf-norm) of each point to the boundary: > 0 strictly inside, < 0 outside."""
        p = np.atleast_2d(points)[:, list(self.dims)]
        margin: npt.NDArray[np.float64] = np.minimum(p - self.lo, self.hi - p).min(axis=1)
        return margin


class Relation(Enum):
    INSIDE = "inside"
    DISJOINT = "disjoint"
    UNKNOWN = "unknown"


def _check_name(name: Any) -> None:
    """A region name is its atom's name: a SpecError unless the formula can use it as an atom."""
    if not isinstance(name, str):
        raise SpecError(
            f"region name {name!r} is a {type(name).__name__}, not a name: YAML reads an unquoted true, false, "
            "yes, no, on, off or number as a value; name regions like l1, l2"
        )
    if not NAME.match(name):
        raise SpecError(
            f"region name {name!r} must be lowercase letters, digits and _ starting with a letter (it is also the atom's name)"
        )
    keyword = next((k for k in KEYWORDS if name.startswith(k)), None)
    if keyword is not None:
        raise SpecError(
            f"region name {name!r} cannot be an atom: the formula grammar reads {keyword!r} in it as the keyword "
            "(no name may start with true, false or last); rename the region"
        )


def make_region(name: str, spec: Mapping[str, Any], default_dims: Sequence[int], n_states: int) -> Region:
    _check_name(name)
    try:
        lo = np.asarray(list(spec["lo"]), dtype=float)
        hi = np.asarray(list(spec["hi"]), dtype=float)
    except (KeyError, TypeError, ValueError):
        raise SpecError(f"region {name} needs numeric lists lo and hi, got {dict(spec)}") from None
    dims = tuple(integers(f"region {name}: dims", spec.get("dims", default_dims), "state indices (integers)"))
    if len(dims) == 0 or lo.shape != (len(dims),) or hi.shape != (len(dims),):
        raise SpecError(
            f"region {name}: lo and hi must have one entry per dimension in dims={list(dims)}, got {lo.tolist()} and {hi.tolist()}"
        )
    if any(d < 0 or d >= n_states for d in dims) or len(set(dims)) != len(dims):
        raise SpecError(f"region {name}: dims {list(dims)} must be distinct state indices in 0..{n_states - 1}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise SpecError(f"region {name}: bounds must be finite")
    if np.any(lo > hi):
        raise SpecError(f"region {name} is empty: lo {lo.tolist()} exceeds hi {hi.tolist()}")
    return Region(name, lo, hi, dims)


class Labeller:
    """The labelling function L(x) = {l_i : x in l_i}, lifted to sets soundly.

    A set's possible symbols are the feasible symbols consistent with, per region, "set inside
    region" (atom certainly holds), "set disjoint from region" (atom certainly false) or unknown.
    `feasible`: the symbols of the workspace's points; `label_alphabet`: the symbols of all points
    (the same without a workspace), the alphabet the DFA must be defined on.
    """

    def __init__(self, regions: Sequence[Region], workspace: Region | None = None):
        names = [r.name for r in regions]
        if len(set(names)) != len(names):
            raise SpecError(f"region names must be unique, got {names}")
        self.regions = list(regions)
        self.workspace = workspace
        self.names = tuple(names)
        self._by_name = {r.name: r for r in regions}
        self.feasible, self.label_alphabet = self._alphabets()

    def region(self, name: str) -> Region:
        return self._by_name[name]

    # ---- points -----------------------------------------------------------------------------
    def label_matrix(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Boolean (k, N): point k lies in region i."""
        pts = np.atleast_2d(points)
        if not self.regions:
            return np.zeros((len(pts), 0), dtype=bool)
        return np.stack([r.contains_points(pts) for r in self.regions], axis=1)

    def labels(self, points: npt.NDArray[np.float64]) -> list[Symbol]:
        return [
            frozenset(n for n, hit in zip(self.names, row, strict=True) if hit) for row in self.label_matrix(points)
        ]

    def in_workspace(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        if self.workspace is None:
            return np.ones(len(np.atleast_2d(points)), dtype=bool)
        return self.workspace.contains_points(points)

    # ---- sets -------------------------------------------------------------------------------
    def relation(self, s: ConvexSet, region: Region) -> Relation:
        if s.is_inside_box(region.lo, region.hi, region.dims):
            return Relation.INSIDE
        if s.is_disjoint_from_box(region.lo, region.hi, region.dims):
            return Relation.DISJOINT
        return Relation.UNKNOWN

    def relations(self, s: ConvexSet) -> dict[str, Relation]:
        return {r.name: self.relation(s, r) for r in self.regions}

    def inside_workspace(self, s: ConvexSet) -> bool:
        return self.workspace is None or s.is_inside_box(self.workspace.lo, self.workspace.hi, self.workspace.dims)

    def possible_symbols(self, s: ConvexSet, relations: Mapping[str, Relation] | None = None) -> set[Symbol]:
        """A superset of {L(x) : x in s}, within the feasible alphabet."""
        rel = relations if relations is not None else self.relations(s)
        must = {n for n, r in rel.items() if r is Relation.INSIDE}
        cannot = {n for n, r in rel.items() if r is Relation.DISJOINT}
        return {sym for sym in self.feasible if must <= sym and not (sym & cannot)}

    def symbol_of_set(self, s: ConvexSet) -> Symbol:
        """The one symbol of every point of s; an error when s is not inside one label cell."""
        rel = self.relations(s)
        unknown = [n for n, r in rel.items() if r is Relation.UNKNOWN]
        if unknown:
            raise SpecError(
                f"the initial set is not inside one label cell: it straddles the boundary of {', '.join(unknown)}; "
                "shrink or move it so that each region either contains it or is disjoint from it"
            )
        if not self.inside_workspace(s):
            raise SpecError("the initial set is not inside the workspace")
        return frozenset(n for n, r in rel.items() if r is Relation.INSIDE)

    # ---- alphabet ---------------------------------------------------------------------------
    def _alphabets(self) -> tuple[set[Symbol], set[Symbol]]:
        """The feasible alphabet (symbols of workspace points) and the symbols of all points, exactly.

        The label is constant on each cell of the arrangement cut by all region (and workspace)
        bounds; one representative per cell (each breakpoint, each gap midpoint and a point beyond
        either end) gives every symbol, touching and overlapping regions included. Points outside
        the workspace matter to the DFA too: simulated trajectories may leave it.
        """
        if not self.regions:
            return {frozenset()}, {frozenset()}
        dims = sorted(
            {d for r in self.regions for d in r.dims} | (set(self.workspace.dims) if self.workspace else set())
        )
        axes = []
        for d in dims:
            cuts = set()
            for r in self.regions + ([self.workspace] if self.workspace else []):
                if d in r.dims:
                    k = r.dims.index(d)
                    cuts |= {float(r.lo[k]), float(r.hi[k])}
            b = np.array(sorted(cuts))
            reps = [b[0] - 1.0, *b, *((b[:-1] + b[1:]) / 2), b[-1] + 1.0]
            axes.append(np.array(reps))
        n = max(dims) + 1
        feasible: set[Symbol] = set()
        anywhere: set[Symbol] = set()
        # Cartesian product in chunks (keeps memory bounded for many regions).
        grids = itertools.product(*axes)
        while True:
            chunk = list(itertools.islice(grids, 200_000))
            if not chunk:
                break
            pts = np.zeros((len(chunk), n))
            pts[:, dims] = np.asarray(chunk)
            inside = self.in_workspace(pts)
            for row in np.unique(np.column_stack([self.label_matrix(pts), inside]), axis=0):
                symbol = frozenset(nm for nm, hit in zip(self.names, row[:-1], strict=True) if hit)
                anywhere.add(symbol)
                if row[-1]:
                    feasible.add(symbol)
        return feasible, anywhere


def spec_labeller(spec: Mapping[str, Any], n_states: int) -> Labeller:
    """The labeller of a spec (plain containers): its `regions`, `workspace` and `region_dims` (default: every state),
    as a run reads them and its export rebuilds them."""
    dims = integers("spec.region_dims", spec.get("region_dims", list(range(n_states))), "state indices (integers)")
    return make_labeller(spec.get("regions") or {}, spec.get("workspace") or None, dims, n_states)


def make_labeller(
    regions_cfg: Mapping[str, Mapping[str, Any]],
    workspace_cfg: Mapping[str, Any] | None,
    default_dims: Sequence[int],
    n_states: int,
) -> Labeller:
    if not regions_cfg:
        raise SpecError("spec.regions is empty: name at least one region")
    regions = [make_region(name, spec, default_dims, n_states) for name, spec in regions_cfg.items()]
    workspace = make_region("workspace", workspace_cfg, default_dims, n_states) if workspace_cfg else None
    return Labeller(regions, workspace)
