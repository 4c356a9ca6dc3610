"""Helpers shared by test modules (imported as `tests.helpers`; fixtures live in conftest.py).

Random and affine ReLU controllers, random linear systems, the composed run config, the
event-triggered gate example, and a reach backend with a bug (a `_target_` for subprocess runs).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Mapping
from itertools import pairwise
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.config.settings import register_schemas
from nnltl.problem.activations import activation
from nnltl.problem.automaton import DFA, PrunedDFA, build_dfa
from nnltl.problem.layers import Dense
from nnltl.problem.network import NNController, relu_mlp
from nnltl.problem.plant import LinearSystem, single_integrator
from nnltl.problem.problem import Problem
from nnltl.problem.regions import make_labeller
from nnltl.sets import Box, ConvexSet, Ellipsoid, Polytope, Zonotope
from nnltl_plugins.dfa.progression import ProgressionDFABuilder
from nnltl_plugins.reach.interval import IntervalReach


def random_controller(
    rng: np.random.Generator, n: int, m: int, hidden=(8, 8), name: str = "xi1", scale: float = 1.0
) -> NNController:
    torch.manual_seed(int(rng.integers(1 << 31)))
    module = relu_mlp([n, *hidden, m])
    with torch.no_grad():
        for p in module.parameters():
            p.mul_(scale)
    return NNController(name, module)


def random_layers(rng: np.random.Generator, widths: list[int], name: str = "relu", **params: float) -> list[Dense]:
    """Typed layers of a random network with these widths (input first, linear output) and that hidden activation."""
    hidden, output = activation(name, **params), activation("identity")
    return [
        Dense(rng.normal(size=(o, i)), rng.normal(size=o), hidden if k < len(widths) - 2 else output)
        for k, (i, o) in enumerate(pairwise(widths))
    ]


# every registered activation written out with torch's functions, independently of the registry
_TORCH_ACTS = {
    "identity": lambda p: p,
    "relu": torch.relu,
    "leaky_relu": lambda p, alpha: torch.nn.functional.leaky_relu(p, alpha),
    "tanh": torch.tanh,
    "sigmoid": torch.sigmoid,
    "hardtanh": lambda p, lo, hi: torch.nn.functional.hardtanh(p, lo, hi),
}


def _act(layer: Dense, p: np.ndarray) -> np.ndarray:
    """The layer's activation, evaluated by torch (not the registry)."""
    return _TORCH_ACTS[layer.activation.name](torch.from_numpy(np.asarray(p, float)), **layer.activation.params).numpy()


def pre_activations(layers: list[Dense], x: np.ndarray) -> list[np.ndarray]:
    """Every layer's pre-activation (W a + b) on the rows of x, first layer first."""
    out, a = [], x
    for layer in layers:
        out.append(a @ layer.W.T + layer.b)
        a = _act(layer, out[-1])
    return out


def forward(layers: list[Dense], x: np.ndarray) -> np.ndarray:
    """The network's output on the rows of x."""
    for layer in layers:
        x = _act(layer, x @ layer.W.T + layer.b)
    return x


def assert_clipped_bounds_enclose(
    layers, bnd, inputs, u_lo: np.ndarray, u_hi: np.ndarray, rng: np.random.Generator
) -> None:
    """Every clipped output of the network on x = c_p + G_p xi + M_p z (3000 samples per piece, 800 of them at
    box corners, z in conv(V_p)) lies between the affine bounds `bnd` of that piece."""
    c, G, M, V = inputs
    xi = rng.uniform(-1, 1, size=(3000, G.shape[2]))
    xi[:800] = np.sign(xi[:800])
    weights = rng.dirichlet(np.ones(V.shape[1]), size=3000)
    for p in range(len(c)):
        z = weights @ V[p]
        u = np.clip(forward(layers, c[p] + xi @ G[p].T + z @ M[p].T), u_lo, u_hi)
        lower = xi @ bnd.lower_A[p].T + z @ bnd.lower_Z[p].T + bnd.lower_b[p]
        upper = xi @ bnd.upper_A[p].T + z @ bnd.upper_Z[p].T + bnd.upper_b[p]
        assert np.all(u >= lower - 1e-9) and np.all(u <= upper + 1e-9)


def random_system(rng: np.random.Generator, n: int, m: int) -> LinearSystem:
    A = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    B = 0.5 * rng.standard_normal((n, m))
    c = 0.1 * rng.standard_normal(n)
    u_max = rng.uniform(0.5, 2.0, size=m)
    return LinearSystem.create(A, B, -u_max, u_max, c)


INITIAL_SET_TYPES = (Box, Zonotope, Ellipsoid, Polytope)  # the set types an initial set can have


def initial_set(kind: type, rng: np.random.Generator, n: int) -> ConvexSet:
    """A random set of type `kind` (one of INITIAL_SET_TYPES) in R^n, about unit size around a random centre."""
    center = rng.normal(size=n)
    if kind is Box:
        return Box.from_center(center, rng.uniform(0.05, 0.5, size=n))
    if kind is Zonotope:
        return Zonotope(center, 0.3 * rng.normal(size=(n, n + 2)))
    if kind is Ellipsoid:
        M = 0.4 * rng.normal(size=(n, n))
        return Ellipsoid(center, M @ M.T + 1e-3 * np.eye(n))
    H = rng.normal(size=(n + 3, n))
    box = np.vstack([np.eye(n), -np.eye(n)])
    return Polytope(
        np.vstack([H, box]), np.r_[H @ center + rng.uniform(0.05, 0.4, size=n + 3), center + 0.5, 0.5 - center]
    )


def affine_controller(
    K: np.ndarray,
    c: np.ndarray,
    name: str = "xi1",
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    hidden: int = 0,
) -> NNController:
    """u = K (c - x) as an exact ReLU network (relu(z) - relu(-z)), plus `hidden` random ReLU neurons
    whose outputs are added with weight `noise` (a goal-directed but nonlinear controller)."""
    K, c = np.atleast_2d(np.asarray(K, float)), np.asarray(c, float)
    m, n = K.shape
    extra_in = rng.standard_normal((hidden, n)) if hidden else np.zeros((0, n))
    extra_b = rng.standard_normal(hidden) if hidden else np.zeros(0)
    extra_out = noise * rng.standard_normal((m, hidden)) if hidden else np.zeros((m, 0))
    W1 = np.vstack([-K, K, extra_in])
    b1 = np.concatenate([K @ c, -(K @ c), extra_b])
    W2 = np.hstack([np.eye(m), -np.eye(m), extra_out])
    module = torch.nn.Sequential(torch.nn.Linear(n, len(b1)), torch.nn.ReLU(), torch.nn.Linear(len(b1), m))
    with torch.no_grad():
        module[0].weight.copy_(torch.tensor(W1))
        module[0].bias.copy_(torch.tensor(b1))
        module[2].weight.copy_(torch.tensor(W2))
        module[2].bias.zero_()
    return NNController(name, module)


# Reach-SDP as published (the sdp backend's constructor defaults before its settings were declared once, which now
# match conf/reach/sdp's): CLARABEL with its own options, box facets, every ReLU pair and input pair, one process.
# The tests of the method's sets were written against these.
PUBLISHED_SDP = {
    "solver": "CLARABEL",
    "solver_options": {},
    "solver_retries": [],
    "output": "box",
    "coupling": "all",
    "input_pairs": "all",
    "workers": 1,
}


def published_sdp(**settings):
    """An SDPReach with PUBLISHED_SDP's settings, updated by `settings`."""
    from nnltl_plugins.reach.sdp import SDPReach

    return SDPReach(**{**PUBLISHED_SDP, **settings})


def cfg_for(*overrides: str) -> DictConfig:
    """conf/config.yaml composed with these command-line overrides, as `python -m nnltl` would (the stages' settings
    schemas registered first, also in a subprocess that is not pytest's)."""
    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def paper_example_cfg(*overrides: str) -> DictConfig:
    """The paper example with a 200-sample validation, plus these overrides (the tracking tests' run)."""
    return cfg_for("+experiment=paper_example", "validation.samples=200", *overrides)


GATE_REGIONS = {
    "gate": {"lo": [3.0, -1.0], "hi": [3.55, 5.0]},  # a wall-wide strip, thinner than X0 is wide
    "l1": {"lo": [0.0, 3.5], "hi": [1.0, 4.5]},
    "l2": {"lo": [5.0, 3.0], "hi": [6.0, 4.0]},
}
GATE_FORMULA = "F(gate & F l2)"


def gate_problem(controller_of: Mapping[str, str] | None = None) -> tuple[Problem, DFA, PrunedDFA]:
    """Planar point, steps of at most 0.2 per axis; xi1 only climbs to l1's height (it keeps the set's width), xi2
    flies to l2 straight through the gate. The gate is thinner than the set is wide, so no set is ever inside it."""
    lab = make_labeller(GATE_REGIONS, {"lo": [-1, -1], "hi": [7, 5]}, [0, 1], 2)
    system = single_integrator(2, 0.5, 0.4)
    ctrls = {
        "xi1": affine_controller(np.diag([0.0, 1.0]), [0.5, 4.0], name="xi1"),
        "xi2": affine_controller(np.eye(2), [5.5, 3.5], name="xi2"),
    }
    problem = Problem(system, ctrls, lab, Box([0.0, 1.5], [0.6, 2.5]), GATE_FORMULA, dict(controller_of or {}))
    dfa = build_dfa(ProgressionDFABuilder(), GATE_FORMULA, lab.names, lab.label_alphabet)
    return problem, dfa, PrunedDFA(dfa, lab.feasible)


class CrashingReach(IntervalReach):
    """A backend with a bug: its reach raises (`reach._target_=tests.helpers.CrashingReach`)."""

    def reach(self, system, controller, initial_set, t0=0):
        raise ZeroDivisionError("a bug in a backend")
        yield  # a generator, like every backend


# The paper example's event-triggered runs: a verified one, and one whose horizon cap is too short to verify.
EVENT_RUNS = {"verified": (), "not_verified": ("composition.horizon_cap=2",)}


def event_run(run_dir, verdict: str) -> tuple[int, dict]:
    """execute() of the paper example's event-triggered run with that verdict in run_dir: (exit code, result.json)."""
    from nnltl.run.app import execute

    cfg = paper_example_cfg("composition=event", "tracking=none", "plots.enabled=false", *EVENT_RUNS[verdict])
    run_dir.mkdir(parents=True, exist_ok=True)
    code, summary = execute(cfg, run_dir)
    assert summary["verdict"] == verdict and "write_error" not in summary, summary
    return code, summary


def run_with_controller(path: Path, run_dir: Path) -> subprocess.CompletedProcess[str]:
    """`python -m nnltl +experiment=paper_example` with the controller file `path` as xi1, in a subprocess (its exit
    code and stderr as a user sees them)."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=paper_example",
            "tracking=none",
            "plots.enabled=false",
            f"controllers.xi1={path}",
            f"hydra.run.dir={run_dir}",
        ],
        cwd=PROJECT_ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
