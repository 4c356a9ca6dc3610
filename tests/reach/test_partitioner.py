"""The partitioning layer: pieces that cover X0, every backend sound over them, and a broken partitioner caught."""

from __future__ import annotations

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.plant import LinearSystem
from nnltl.reach.partition_settings import PartitionSettings
from nnltl.reach.partitioner import Partitioner, Pieces, base_pieces
from nnltl.sets import Box, Ellipsoid, Zonotope
from nnltl_plugins.reach.interval import IntervalReach
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.reach.sdp import SDPReach
from nnltl_plugins.reach.settings import IntervalSettings, LPSettings, SDPSettings
from tests.helpers import random_controller, random_system


def escapes(backend, system, controller, x0_set, steps: int, rng: np.random.Generator) -> int:
    """How many sampled states at steps 1..steps lie outside the backend's set of that step."""
    traj = system.simulate(controller, x0_set.sample(2000, rng), steps)
    out = 0
    for t, R in zip(range(1, steps + 1), backend.reach(system, controller, x0_set), strict=False):
        out += int((~R.contains_points(traj[t])).sum())
    return out


def make(name: str, **partition):
    if name == "interval":
        return IntervalReach(**partition)
    if name == "lp":
        return LPReach(**partition)
    return SDPReach(solver="CLARABEL", output="box", workers=1, **partition)


@pytest.mark.parametrize("name", ["interval", "lp", "sdp"])
@pytest.mark.parametrize("partition", ["uniform", "adaptive"])
@pytest.mark.parametrize("seed", range(3))
def test_partitioned_backends_contain_every_sampled_state(name, partition, seed):
    rng = np.random.default_rng(seed)
    n = 2 if name == "sdp" else int(rng.integers(2, 4))
    system = random_system(rng, n, 1)
    controller = random_controller(rng, n, 1, hidden=(6,) if name == "sdp" else (8, 8))
    center = rng.standard_normal(n)
    if seed == 1 and name != "sdp":
        L = rng.standard_normal((n, n)) * 0.3
        x0_set = Ellipsoid(center, L @ L.T + 0.01 * np.eye(n))
    else:
        x0_set = Box.from_center(center, rng.uniform(0.1, 0.5, size=n))
    backend = make(name, partition=partition, budget=4, guide_samples=50)
    assert escapes(backend, system, controller, x0_set, 3, rng) == 0


def test_sdp_pieces_of_a_polytope_contain_every_sampled_state(rng):
    from nnltl.sets import Polytope

    system, controller = random_system(rng, 2, 1), random_controller(rng, 2, 1, hidden=(6,))
    x0_set = Polytope(np.array([[1.0, 0], [0, 1], [-1, 0], [0, -1], [1, 1]]), np.array([0.5, 0.5, 0.5, 0.5, 0.6]))
    backend = SDPReach(solver="CLARABEL", output="polytope", directions="octagon", partition="uniform", budget=4)
    assert escapes(backend, system, controller, x0_set, 2, rng) == 0


class DropsAPiece(Partitioner):
    def cut(self, base: Pieces, first, mask, radius=None) -> Pieces:
        c, G = super().cut(base, first, mask, radius)
        return c[1:], G[1:]


class ShrinksAPiece(Partitioner):
    def cut(self, base: Pieces, first, mask, radius=None) -> Pieces:
        c, G = super().cut(base, first, mask, radius)
        G = G.copy()
        G[0] *= 0.5
        return c, G


@pytest.mark.parametrize("broken", [DropsAPiece, ShrinksAPiece])
@pytest.mark.parametrize("name", ["interval", "sdp"])
def test_a_broken_partitioner_is_caught(rng, broken, name):
    """A near-identity loop (sets barely wider than the pieces' images): a hole in the pieces is a hole in the sets."""
    system = LinearSystem.create(np.eye(2), 0.01 * np.ones((2, 1)), np.array([-1.0]), np.array([1.0]))
    controller = random_controller(rng, 2, 1, hidden=(6,), scale=0.1)
    x0_set = Box([0.0, 0.0], [1.0, 1.0])
    sound = make(name, partition="uniform", budget=4, split_dims=[0, 1])
    assert escapes(sound, system, controller, x0_set, 2, rng) == 0
    bad = make(name, partition="uniform", budget=4, split_dims=[0, 1])
    bad.partitioner = broken(bad.partitioner.settings)
    assert escapes(bad, system, controller, x0_set, 2, rng) > 0


def test_uniform_pieces_cover_x0_and_lie_in_it(rng):
    controller = random_controller(rng, 3, 1)
    x0_set = Box([0, 0, 0], [1, 2, 3])
    base = base_pieces(x0_set)
    p = Partitioner(PartitionSettings(partition="uniform", budget=8))
    layer = controller.layers()[0]
    c, G = p.cut(base, (layer.W, layer.b), p.mask(base[1][0]))
    pieces = [Zonotope(ci, Gi) for ci, Gi in zip(c, G, strict=True)]
    assert 1 < len(pieces) <= 8
    pts = x0_set.sample(3000, rng)
    assert np.all(np.sum([z.contains_points(pts) for z in pieces], axis=0) >= 1)
    assert all(np.all(x0_set.contains_points(z.sample(100, rng))) for z in pieces)


def test_settings_are_checked_and_refined():
    with pytest.raises(ConfigError, match=r"reach\.partition must be one of"):
        PartitionSettings(partition="grid")
    with pytest.raises(ConfigError, match=r"reach\.refine_factor must be an integer >= 2"):
        IntervalReach(refine_factor=1)
    with pytest.raises(ConfigError, match=r"reach\.cells needs reach\.partition uniform"):
        SDPReach(cells=[2, 2])
    assert IntervalReach().refined() is None and not IntervalReach().partitioner.active
    tighter = IntervalReach(partition="uniform", budget=16, refine_max_budget=32).refined()
    assert tighter.partitioner.settings is tighter.config and tighter.config.budget == 32 and tighter.refined() is None


def test_every_backends_settings_have_the_partition_fields_of_lps():
    """The partition fields of every backend's settings: lp's names, types, defaults (but `partition`) and help
    texts; lp partitions X0 by default, interval and sdp keep it whole; every seed is the run's."""
    import dataclasses

    def fields(settings: type) -> dict[str, tuple]:
        return {f.name: (f.type, f.default, dict(f.metadata)) for f in dataclasses.fields(settings)}

    shared = fields(PartitionSettings)
    lp = fields(LPSettings)
    assert {k: lp[k] for k in shared if k != "partition"} == {k: v for k, v in shared.items() if k != "partition"}
    assert lp["partition"][1] == "uniform" and shared["partition"][1] == "none"
    assert lp["partition"][2] == shared["partition"][2] and shared["seed"][2]["link"] == "${seed}"
    for settings in (IntervalSettings, SDPSettings):
        assert {k: fields(settings)[k] for k in shared} == shared


@pytest.mark.parametrize("name", ["interval", "lp", "sdp"])
def test_the_runs_seed_reaches_every_backends_partitioner(name):
    from nnltl.config.stages import instantiate_stage
    from tests.helpers import cfg_for

    backend = instantiate_stage(cfg_for("+experiment=paper_example", f"reach={name}", "seed=7")["reach"], "reach")
    assert backend.config.seed == 7 and backend.partitioner.settings.seed == 7
    assert backend.config.partition == ("uniform" if name == "lp" else "none")
