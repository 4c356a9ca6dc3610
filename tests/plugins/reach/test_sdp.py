"""The Reach-SDP backend: lifted coordinates, QC validity, certificate soundness, sets against simulation."""

import json
import re
from itertools import islice

import numpy as np
import pytest
import torch

from nnltl.config.paths import PROJECT_ROOT
from nnltl.errors import ConfigError
from nnltl.problem.network import NNController, relu_mlp
from nnltl.problem.plant import LinearSystem
from nnltl.reach.backend import ReachFailure
from nnltl.sets import Box, Ellipsoid, Polytope
from nnltl_plugins.reach.sdp import SDPReach
from nnltl_plugins.reach.sdp_network import LiftedNetwork, chord, scaling_matrix
from nnltl_plugins.reach.sdp_problem import InputData, StepSDP
from nnltl_plugins.reach.sdp_qc import QCBuilder, add_network_qcs, add_polytope_input_qcs, network_sources
from tests.helpers import published_sdp, random_controller, random_system


def true_z(net: LiftedNetwork, controller: NNController, x: np.ndarray) -> np.ndarray:
    """z = [x; every ReLU output; 1] of the full lifted network, computed layer by layer."""
    cols = [x]
    a = x
    relu_layers = net.layers if not net.layers[-1].linear else net.layers[:-1]
    for W, b in ((layer.W, layer.b) for layer in relu_layers):
        a = np.maximum(a @ W.T + b, 0.0)
        cols.append(a)
    u = controller(x)
    cols.append(np.maximum(u[:, net.clip_input] - net.clip_offset, 0.0))
    cols.append(np.ones((len(x), 1)))
    return np.hstack(cols)


def reduced_z(red: LiftedNetwork, full: LiftedNetwork, controller: NNController, x: np.ndarray) -> np.ndarray:
    """z' = [x; y of free neurons, relu(-p) of flipped neurons; 1] of the reduced network at true points."""
    z = true_z(full, controller, x)
    y, p = z[:, full.n : -1], z @ full.pre.T
    coords = np.where(red.flipped, y - p, y)[:, red.coordinates]
    return np.hstack([x, coords, np.ones((len(x), 1))])


def random_input_set(rng, n, kind):
    center = rng.normal(size=n)
    if kind == "box":
        return Box.from_center(center, rng.uniform(0.05, 0.4, size=n))
    if kind == "ellipsoid":
        M = 0.3 * rng.normal(size=(n, n))
        return Ellipsoid(center, M @ M.T + 1e-3 * np.eye(n))
    H = rng.normal(size=(n + 2, n))
    box = np.vstack([np.eye(n), -np.eye(n)])
    return Polytope(
        np.vstack([H, box]), np.r_[H @ center + rng.uniform(0.05, 0.3, size=n + 2), center + 0.4, 0.4 - center]
    )


def paper_example_controller(name: str) -> NNController:
    return NNController.load(name, PROJECT_ROOT / f"experiments/paper_example/{name}.onnx")


# ---- lifted coordinates and QCs ------------------------------------------------------------------


@pytest.mark.parametrize("limits", ["finite", "lower_only", "upper_only", "none"])
def test_lifted_rows_reproduce_the_clipped_network(rng, limits):
    controller = random_controller(rng, 3, 2, hidden=(6, 5))
    lo, hi = np.array([-0.3, -1.0]), np.array([0.4, 0.2])
    lo = lo if limits in ("finite", "lower_only") else np.full(2, -np.inf)
    hi = hi if limits in ("finite", "upper_only") else np.full(2, np.inf)
    net = LiftedNetwork.build(controller, lo, hi)
    x = rng.normal(size=(400, 3))
    z = true_z(net, controller, x)
    assert np.allclose(z @ net.post.T, np.maximum(z @ net.pre.T, 0.0))
    assert np.allclose(z @ net.control.T, np.clip(controller(x), lo, hi))


def test_reduced_network_is_exact_on_the_box(rng):
    controller = random_controller(rng, 2, 1, hidden=(8, 8))
    net = LiftedNetwork.build(controller, np.array([-0.5]), np.array([0.5]))
    box = Box([0.2, -0.1], [0.5, 0.2])
    p_lo, p_hi = net.neuron_bounds(box.lo, box.hi, "interval")
    red = net.reduce(p_lo, p_hi)
    assert 0 < red.free.sum() < net.n_neurons  # some neurons are fixed on this small box
    x = box.sample(500, rng)
    z = true_z(net, controller, x)
    z_red = reduced_z(red, net, controller, x)
    assert np.allclose(z_red @ red.pre.T, z @ net.pre.T)
    assert np.allclose(z_red @ red.control.T, z @ net.control.T)


@pytest.mark.parametrize("bounds", ["interval", "lp"])
def test_pre_activation_bounds_contain_sampled_pre_activations(rng, bounds):
    controller = random_controller(rng, 3, 2, hidden=(10, 10))
    net = LiftedNetwork.build(controller, np.array([-1.0, -0.5]), np.array([1.0, 0.5]))
    box = Box([-1, 0, 2], [1, 0.5, 3])
    p_lo, p_hi = net.neuron_bounds(box.lo, box.hi, bounds)
    p = true_z(net, controller, box.sample(3000, rng)) @ net.pre.T
    assert np.all(p >= p_lo) and np.all(p <= p_hi)


@pytest.mark.parametrize("network", ["random", "lopsided"])
def test_every_quadratic_constraint_holds_at_true_points(rng, network):
    """Each multiplier's form z^T G_i z is >= 0 (== 0 for free multipliers) at every true z, for free and flipped
    neurons; "lopsided": the paper example's xi2 on a box where one clip ReLU has bounds [-1e-8, 0.2]."""
    if network == "random":
        controller, u_lo, u_hi = random_controller(rng, 2, 1, hidden=(8, 8)), np.array([-0.4]), np.array([0.4])
        box = Box([-0.5, -0.5], [0.5, 0.5])
    else:
        controller, u_lo, u_hi = paper_example_controller("xi2"), -np.ones(2), np.ones(2)
        box = Box([3.8, 1.8], [4.0, 2.0 + 1e-8])
    full = LiftedNetwork.build(controller, u_lo, u_hi)
    p_lo, p_hi = full.neuron_bounds(box.lo, box.hi, "interval")
    net = full.reduce(p_lo, p_hi)
    assert net.flipped.any() and (net.free.any() or network == "lopsided")
    H = np.vstack([np.eye(2), -np.eye(2)])
    qcb = QCBuilder(net.dim)
    add_network_qcs(qcb, net, "all")
    add_polytope_input_qcs(qcb, H)
    qc = qcb.build()
    sigma, tau = chord(p_lo, p_hi)
    h = np.r_[box.hi, -box.lo]
    w = qc.channel_values({**network_sources(net, p_lo, p_hi, sigma, tau), "h": h, "hh": np.outer(h, h).ravel()})
    x = np.vstack([box.sample(300, rng), box.lo, box.hi])
    z = reduced_z(net, full, controller, x)
    D = net.dim
    for i in range(qc.size):
        G = qc.K0[:, i].toarray().reshape(D, D)
        for name, K in qc.K.items():
            G = G + w[name][i] * K[:, i].toarray().reshape(D, D)
        values = np.einsum("ki,ij,kj->k", z, G, z)
        scale = 1e-9 * (1 + np.abs(G).sum())
        if qc.nonneg[i]:
            assert values.min() >= -scale, f"multiplier {i}: form negative at a true point"
        else:
            assert np.abs(values).max() <= scale, f"multiplier {i}: equality form non-zero at a true point"


def test_certificate_is_sound_for_any_sign_feasible_multipliers(rng):
    """b + lam_max R^2 bounds c.x+ even for arbitrary multipliers (the a-posteriori check, not the solver)."""
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(5,))
    net = LiftedNetwork.build(controller, system.u_lo, system.u_hi)
    box = Box([0.0, 0.0], [0.3, 0.2])
    p_lo, p_hi = net.neuron_bounds(box.lo, box.hi, "interval")
    red = net.reduce(p_lo, p_hi)
    H = np.vstack([np.eye(2), -np.eye(2)])
    problem = StepSDP(red, H, "box", "all", "CLARABEL", {})
    problem.set_step(InputData(box.lo, box.hi, offsets=np.r_[box.hi, -box.lo]), p_lo, p_hi, *chord(p_lo, p_hi))
    A, B, c = system.matrices(0)
    T = B @ red.control
    T[:, :2] += A
    T[:, -1] += c
    succ = system.simulate(controller, box.sample(2000, rng), 1)[1]
    for trial in range(5):
        d = rng.normal(size=2)
        problem.L.value = problem.facet_term(T, d)
        v = rng.uniform(0, 1, size=problem.qc.size) * (trial > 0)
        problem.v.value = v
        problem.b.value = float(rng.normal())
        assert np.max(succ @ d) <= problem.certified_facet()


def test_scaled_coordinates_give_the_same_rows_and_input_set(rng):
    """z = S z': every row r.z equals (r S).z', and the scaled input data describe the same set."""
    controller = random_controller(rng, 6, 3, hidden=(8, 8))
    net = LiftedNetwork.build(controller, -np.ones(3), np.ones(3))
    box = Box.from_center(rng.normal(size=6) * 3, rng.uniform(0.1, 0.6, size=6))
    p_lo, p_hi = net.neuron_bounds(box.lo, box.hi, "interval")
    red = net.reduce(p_lo, p_hi)
    y_hi = red.coordinate_bounds(p_lo, p_hi)
    S = scaling_matrix(box.lo, box.hi, y_hi)
    scaled = red.transform(S)
    x = box.sample(300, rng)
    z = reduced_z(red, net, controller, x)
    z_s = np.linalg.solve(S, z.T).T
    for rows in ("pre", "post", "control"):
        assert np.allclose(z_s @ getattr(scaled, rows).T, z @ getattr(red, rows).T)
    assert np.all(np.abs(z_s[:, :6]) <= 1 + 1e-12) and np.all((z_s[:, 6:-1] >= -1e-12) & (z_s[:, 6:-1] <= 1 + 1e-12))
    H = rng.normal(size=(8, 6))
    facets, data = InputData(box.lo, box.hi, offsets=H @ box.center + 0.1).scaled(H, S, y_hi)
    inside, inside_s = x @ H.T <= H @ box.center + 0.1, z_s[:, :6] @ facets.T <= data.offsets + 1e-12
    assert np.array_equal(inside, inside_s)
    ell = Ellipsoid(box.center, np.diag((box.hi - box.lo) ** 2 / 4))
    A = np.diag(2 / (box.hi - box.lo))
    _, data = InputData(box.lo, box.hi, ell_A=A, ell_b=-A @ ell.center).scaled(None, S, y_hi)
    assert np.allclose(
        np.linalg.norm(x @ A.T - A @ ell.center, axis=1), np.linalg.norm(z_s[:, :6] @ data.ell_A.T + data.ell_b, axis=1)
    )


@pytest.mark.parametrize("kind", ["box", "ellipsoid"])
def test_scaled_and_unscaled_sdps_give_sound_and_equal_sets_in_6d(kind):
    """A 6-D random network: both formulations contain every simulated state, and agree (congruent LMIs)."""
    rng = np.random.default_rng(7 if kind == "box" else 8)
    system = random_system(rng, 6, 3)
    controller = random_controller(rng, 6, 3, hidden=(6, 6))
    x0set = random_input_set(rng, 6, kind)
    steps = 2
    traj = system.simulate(controller, x0set.sample(1500, rng), steps)
    options = {"CLARABEL": {"static_regularization_constant": 1e-7}}
    runs = {
        s: list(islice(published_sdp(scaling=s, solver_options=options).reach(system, controller, x0set), steps))
        for s in ("bounds", "none")
    }
    for sets in runs.values():
        for k, s in enumerate(sets):
            assert s.contains_points(traj[k + 1]).all()
    for a, b in zip(*runs.values(), strict=True):
        width = np.max(a.hi - a.lo)
        assert np.allclose(a.lo, b.lo, atol=1e-4 * width) and np.allclose(a.hi, b.hi, atol=1e-4 * width)


# ---- the backend against simulation --------------------------------------------------------------

CASES = [
    ("box", {"output": "box"}),
    ("ellipsoid", {"output": "box", "bounds": "lp"}),
    ("polytope", {"output": "polytope"}),
    ("box", {"output": "polytope", "directions": "box", "coupling": "layer"}),
    ("ellipsoid", {"output": "ellipsoid"}),
    ("polytope", {"output": "ellipsoid", "coupling": "none", "bounds": "lp"}),
    ("box", {"output": "box", "solver": "CVXOPT"}),
    ("ellipsoid", {"output": "parallelotope", "coupling": "none", "solver": "CVXOPT"}),
]


@pytest.mark.parametrize("case", range(len(CASES)))
@pytest.mark.parametrize("seed", range(3))
def test_every_simulated_state_is_inside_every_set(case, seed):
    kind, settings = CASES[case]
    rng = np.random.default_rng(100 * case + seed)
    n, m = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    system = random_system(rng, n, m)
    controller = random_controller(rng, n, m, hidden=(int(rng.integers(3, 6)),) * int(rng.integers(1, 3)))
    x0set = random_input_set(rng, n, kind)
    steps = 3
    traj = system.simulate(controller, x0set.sample(1500, rng), steps)
    sets = list(islice(published_sdp(**settings).reach(system, controller, x0set), steps))
    for k, s in enumerate(sets):
        inside = s.contains_points(traj[k + 1])
        assert inside.all(), f"step {k + 1}: {np.sum(~inside)} simulated states outside {s}"


def test_time_varying_system_uses_absolute_time(rng):
    A = np.stack([np.eye(2) * (1 + 0.1 * k) for k in range(10)])
    system = LinearSystem.create(A, np.ones((2, 1)), [-1], [1])
    controller = random_controller(rng, 2, 1, hidden=(4,))
    x0set = Box([0, 0], [0.2, 0.2])
    traj = system.simulate(controller, x0set.sample(500, rng), 3, t0=4)
    for t, s in enumerate(islice(published_sdp().reach(system, controller, x0set, t0=4), 3), start=1):
        assert s.contains_points(traj[t]).all()


def test_saturated_controller_gives_the_exact_translation():
    module = relu_mlp([2, 1, 2])
    with torch.no_grad():
        module[0].weight.zero_()
        module[0].bias.fill_(1.0)
        module[2].weight.fill_(5.0)
        module[2].bias.zero_()  # u = 5, clipped to 1
    system = LinearSystem.create(np.eye(2), 0.5 * np.eye(2), [-1, -1], [1, 1])
    R1 = next(published_sdp().reach(system, NNController("xi1", module), Box([0, 0], [1, 1])))
    assert np.allclose(R1.lo, [0.5, 0.5], atol=1e-6) and np.allclose(R1.hi, [1.5, 1.5], atol=1e-6)
    assert np.all(R1.lo <= 0.5) and np.all(R1.hi >= 1.5)


def test_double_integrator_is_as_tight_as_published_reach_sdp():
    """The benchmark's box-output sets score at most Reach-SDP's 154 (reference box) at t = 5."""
    system = LinearSystem.create([[1, 1], [0, 1]], [[0.5], [1]], [-1], [1])
    controller = NNController.load("di", PROJECT_ROOT / "experiments/benchmarks/double_integrator/controller.onnx")
    sets = list(islice(published_sdp().reach(system, controller, Box([2.5, -0.25], [3.0, 0.25])), 5))
    ref = json.loads((PROJECT_ROOT / "experiments/benchmarks/double_integrator/sampled_ranges.json").read_text())[
        "steps"
    ][4]
    area = np.prod(np.subtract(ref["hi"], ref["lo"]))
    assert (np.prod(sets[-1].hi - sets[-1].lo) - area) / area <= 154


# ---- solver handling and configuration ------------------------------------------------------------


@pytest.mark.parametrize("solver, options", [("CLARABEL", {"max_iter": 2}), ("SCS", {"max_iters": 5})])
def test_a_solve_that_is_not_optimal_raises_reach_failure(rng, solver, options):
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(6,))
    with pytest.raises(ReachFailure, match="status"):
        next(published_sdp(solver=solver, solver_options=options).reach(system, controller, Box([0, 0], [0.5, 0.5])))


def test_retries_run_until_optimal_and_fail_when_none_is(rng):
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(6,))
    box = Box([0, 0], [0.5, 0.5])
    with pytest.raises(ReachFailure, match="2 retries"):
        next(
            published_sdp(solver_options={"max_iter": 2}, solver_retries=[{"max_iter": 3}, {"max_iter": 4}]).reach(
                system, controller, box
            )
        )
    backend = published_sdp(
        solver_options={"CLARABEL": {"max_iter": 2}}, solver_retries={"CLARABEL": [{"max_iter": 3}, {"max_iter": 200}]}
    )
    R1 = next(backend.reach(system, controller, box))
    assert R1.contains_points(system.simulate(controller, box.sample(500, rng), 1)[1]).all()


def test_scs_gives_sound_sets(rng):
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(4,))
    x0set = Box([0, 0], [0.3, 0.3])
    traj = system.simulate(controller, x0set.sample(1000, rng), 2)
    for t, s in enumerate(islice(published_sdp(solver="SCS").reach(system, controller, x0set), 2), start=1):
        assert s.contains_points(traj[t]).all()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"solver": "MOSEK"},
        {"output": "zonotope"},
        {"bounds": "crown"},
        {"coupling": "some"},
        {"directions": "hexagon"},
        {"scaling": "diag"},
    ],
)
def test_bad_settings_are_config_errors(kwargs):
    with pytest.raises(ConfigError):
        published_sdp(**kwargs)


def test_the_config_instantiates_the_backend():
    from hydra.utils import instantiate

    from tests.helpers import cfg_for

    node = cfg_for("+experiment=paper_example", "reach=sdp").reach
    backend = instantiate(node)
    assert isinstance(backend, SDPReach) and backend.settings()["solver"] == "LOWRANK"
    assert backend.solver_retries == [{"step_fraction": 0.7}]  # retries keyed by solver
    clarabel = instantiate(node, solver="CLARABEL")
    assert "static_regularization_constant" in clarabel.solver_options  # options keyed by solver
    scs = instantiate(node, solver="SCS")
    assert scs.solver_options == {}


# ---- conditioning ----------------------------------------------------------------------------------


def test_an_almost_always_active_relu_is_flipped():
    """The paper example: xi1 for 3 steps from X0, then xi2 from that R_3 (about [2.8, 3]^2). At xi2's step 2 one
    clip ReLU has bounds [-1.2e-8, 0.2]. As a coordinate of its own, Clarabel ended OPTIMAL_INACCURATE with every
    retry; as y = p + e with the coordinate e in [0, 1.2e-8], the step solves and R_2 is the exact successor box."""
    from nnltl.problem.plant import single_integrator

    system, controller = single_integrator(2, 1.0, 1.0), paper_example_controller("xi2")
    backend = SDPReach(output="box")  # the shipped settings (conf/reach/sdp), the box step of that record
    x0set = list(
        islice(backend.reach(system, paper_example_controller("xi1"), Ellipsoid([0, 0], 0.04 * np.eye(2))), 3)
    )[-1]
    sets = list(islice(backend.reach(system, controller, x0set, t0=3), 2))
    traj = system.simulate(controller, x0set.sample(2000, np.random.default_rng(0)), 2, t0=3)
    for k, s in enumerate(sets):
        assert s.contains_points(traj[k + 1]).all()
    assert np.allclose(sets[1].lo, [4.8, 1.0], atol=1e-6) and np.allclose(sets[1].hi, [5.0, 1.0], atol=1e-6)
    net = LiftedNetwork.build(controller, system.u_lo, system.u_hi)
    p_lo, p_hi = net.neuron_bounds(sets[0].lo, sets[0].hi, "lp")
    red = net.reduce(p_lo, p_hi)
    assert not red.free.any() and np.flatnonzero(red.flipped).size == 1
    (j,) = np.flatnonzero(red.flipped)
    assert -1e-6 < p_lo[j] < 0 and p_hi[j] > 0.1


@pytest.mark.parametrize("output, scaling", [("box", "none"), ("polytope", "bounds"), ("ellipsoid", "bounds")])
def test_flipped_neurons_give_sound_sets_with_every_output(output, scaling):
    """A clip ReLU with bounds [-1e-8, 0.2] (flipped) under every output kind and both scalings: the SDPs end
    OPTIMAL and the set contains every simulated successor."""
    from nnltl.problem.plant import single_integrator

    system, controller = single_integrator(2, 1.0, 1.0), paper_example_controller("xi2")
    x0set = Box([3.8, 1.8], [4.0, 2.0 + 1e-8])
    net = LiftedNetwork.build(controller, system.u_lo, system.u_hi)
    assert net.reduce(*net.neuron_bounds(x0set.lo, x0set.hi, "lp")).flipped.any()
    R1 = next(
        published_sdp(output=output, scaling=scaling, solver_options={"static_regularization_constant": 1e-7}).reach(
            system, controller, x0set
        )
    )
    x = np.vstack([x0set.sample(2000, np.random.default_rng(1)), x0set.lo, x0set.hi, [4.0, 2.0 + 1e-8]])
    assert R1.contains_points(system.simulate(controller, x, 1)[1]).all()


@pytest.mark.parametrize("solver", ["CLARABEL", "CVXOPT", "LOWRANK"])
def test_the_paper_example_is_verified_with_sdp(tmp_path, solver):
    from hydra import compose, initialize_config_dir

    from nnltl.run.app import CONF_DIR, execute

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=paper_example",
                "reach=sdp",
                f"reach.solver={solver}",
                "tracking=none",
                "plots.enabled=false",
            ],
        )
    code, summary = execute(cfg, tmp_path)
    assert code == 0 and summary["verdict"] == "verified", summary
    assert [(s["controller"], s["horizon"]) for s in summary["strategy"]] == [("xi1", 3), ("xi2", 2)]
    assert summary["validation"]["outside_reach_sets"] == 0


# ---- facet SDPs in forked workers ------------------------------------------------------------------


@pytest.mark.parametrize(
    "kind, settings",
    [("ellipsoid", {"output": "parallelotope", "solver": "LOWRANK", "coupling": "none"}), ("box", {"output": "box"})],
)
def test_workers_give_the_serial_sets(kind, settings):
    rng = np.random.default_rng(21)
    system = random_system(rng, 3, 2)
    controller = random_controller(rng, 3, 2, hidden=(5, 5))
    x0set = random_input_set(rng, 3, kind)
    runs = {w: list(islice(published_sdp(workers=w, **settings).reach(system, controller, x0set), 2)) for w in (1, 2)}
    for serial, forked in zip(runs[1], runs[2], strict=True):
        np.testing.assert_allclose(serial.bounds(), forked.bounds(), rtol=0, atol=0)


def test_a_failed_solve_in_a_worker_fails_the_step(rng):
    system = random_system(rng, 2, 1)
    controller = random_controller(rng, 2, 1, hidden=(6,))
    with pytest.raises(ReachFailure, match="LOWRANK returned status max_iterations"):
        next(
            published_sdp(solver="LOWRANK", solver_options={"max_iters": 2}, workers=2).reach(
                system, controller, Box([0, 0], [0.5, 0.5])
            )
        )


@pytest.mark.parametrize("workers", [0, -1, 1.5, "many", True])
def test_bad_workers_are_config_errors(workers):
    with pytest.raises(ConfigError, match=re.escape("reach.workers")):
        published_sdp(workers=workers)


def failing_lmi_solve(self, F0, c, **options):
    """LMI.solve as it ended on trained quadrotor controllers: a LinAlgError out of a Cholesky of an iterate."""
    raise np.linalg.LinAlgError("Cholesky factorisation failed (LAPACK info 3)")


def test_a_cholesky_failure_in_the_lowrank_solver_is_a_reach_failure_after_the_retries(rng, monkeypatch):
    """Before: the LinAlgError left the backend (nnltl.reach.bench reach=sdp: a traceback, exit 1)."""
    from nnltl_plugins.reach import sdp_ipm

    monkeypatch.setattr(sdp_ipm.LMI, "solve", failing_lmi_solve)
    system, controller = random_system(rng, 2, 1), random_controller(rng, 2, 1, hidden=(6,))
    backend = published_sdp(solver="LOWRANK", workers=1, solver_retries=[{"max_iters": 300}])
    with pytest.raises(
        ReachFailure,
        match=r"^SDP solver LOWRANK failed: LinAlgError: Cholesky factorisation failed \(LAPACK info 3\) "
        r"\(and 1 retries: failed: LinAlgError: Cholesky",
    ):
        next(backend.reach(system, controller, Box([0, 0], [0.5, 0.5])))


def test_a_numerical_error_elsewhere_in_a_step_is_a_reach_failure_naming_the_step(rng, monkeypatch):
    """An eigendecomposition that does not converge outside the solve (here: the certificate's): a ReachFailure, not a crash."""

    def no_convergence(M):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    system, controller = random_system(rng, 2, 1), random_controller(rng, 2, 1, hidden=(6,))
    sets = published_sdp(workers=1).reach(system, controller, Box([0, 0], [0.5, 0.5]))
    next(sets)
    monkeypatch.setattr(np.linalg, "eigvalsh", no_convergence)
    with pytest.raises(ReachFailure, match="SDP certificate: the eigenvalues of its matrix did not converge"):
        next(sets)


def test_a_run_whose_sdp_solver_fails_reports_solver_failed_with_the_reason(tmp_path, monkeypatch):
    from nnltl.run.app import execute
    from nnltl_plugins.reach import sdp_ipm
    from tests.helpers import cfg_for

    monkeypatch.setattr(sdp_ipm.LMI, "solve", failing_lmi_solve)
    code, summary = execute(
        cfg_for(
            "+experiment=paper_example",
            "reach=sdp",
            "reach.workers=1",
            "tracking=none",
            "plots.enabled=false",
            "counterexample.first=0",
        ),
        tmp_path,
    )
    assert code == 0 and summary["verdict"] == "not_verified"
    first = summary["attempts"][0]
    assert (
        first["outcome"] == "solver_failed"
        and "LOWRANK failed: LinAlgError: Cholesky factorisation failed" in first["detail"]
    )
