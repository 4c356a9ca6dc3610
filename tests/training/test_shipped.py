"""The committed UAV controllers and geometry: files agree, and the documented closed-loop behaviour holds."""

from __future__ import annotations

import hashlib
import itertools
import json

import numpy as np
import onnx
import pytest
from onnx.reference import ReferenceEvaluator

from nnltl.config.paths import PROJECT_ROOT
from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.training.closed_loop import rollout, sample_ellipsoid, summarise
from nnltl.training.geometry import load_regions

UAV = PROJECT_ROOT / "experiments" / "uav"
NAMES = {"xi1": (16000, "l1"), "xi2": (16000, "l2"), "xi1_poor": (100, "l1")}
X0 = {"I": [3.5, 3.5, 2.9], "II": [0.4, 0.4, 0.3], "III": [3.4, 3.4, 3.1]}
REGIONS, WORKSPACE = load_regions(PROJECT_ROOT / "conf" / "spec" / "uav_geometry.yaml")


def x0_samples(case: str, k: int = 300) -> np.ndarray:
    return sample_ellipsoid(np.random.default_rng(7), X0[case] + [0, 0, 0], [0.5] * 3 + [0.05] * 3, k)


@pytest.mark.parametrize("name", NAMES)
def test_onnx_matches_torch_weights_and_record(name):
    onnx_path = UAV / "controllers" / f"{name}.onnx"
    torch_ctrl = NNController.load(name, UAV / "controllers" / f"{name}.pt")
    x = np.random.default_rng(0).uniform([-0.5, -0.5, -0.5, -1, -1, -1], [4.5, 4.5, 4.0, 1, 1, 1], (500, 6))
    reference = ReferenceEvaluator(onnx.load(str(onnx_path))).run(None, {"x": x.astype(np.float32)})[0]
    np.testing.assert_allclose(reference, torch_ctrl(x), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(NNController.load(name, onnx_path)(x), torch_ctrl(x), rtol=1e-4, atol=1e-4)
    record = json.loads((UAV / "controllers" / f"{name}.json").read_text())
    assert record["onnx_sha256"] == hashlib.sha256(onnx_path.read_bytes()).hexdigest()
    assert (record["dataset"]["points"], record["goal_region"]) == NAMES[name]
    assert record["config"]["fit"]["hidden"] == [30, 30]


def test_regions_are_pairwise_disjoint_and_miss_every_initial_set():
    boxes = list(REGIONS.values())
    for a, b in itertools.combinations(boxes, 2):
        assert np.any((a.hi < b.lo) | (b.hi < a.lo)), f"{a.name} and {b.name} overlap"
    for case, centre in X0.items():
        for box in boxes:  # the X0 ball (radius 0.5 in position) vs the box: closest point
            closest = np.clip(centre, box.lo, box.hi)
            assert np.linalg.norm(closest - centre) > 0.5, f"X0 of case {case} meets {box.name}"
        assert (
            WORKSPACE.contains_points(np.array(centre) + 0.5).all()
            and WORKSPACE.contains_points(np.array(centre) - 0.5).all()
        )


def _summary(name: str, x0: np.ndarray, steps: int = 80) -> dict:
    goal = REGIONS[NAMES[name][1]]
    traj = rollout(quadrotor(), NNController.load(name, UAV / "controllers" / f"{name}.onnx"), x0, steps)
    return summarise(traj, goal, {n: r for n, r in REGIONS.items() if n != goal.name})


def test_xi2_settles_in_l2_from_cases_one_and_two_without_contacts():
    for case in ("I", "II"):
        s = _summary("xi2", x0_samples(case))
        assert s["steps_until_all_inside"] is not None and s["all_stay_inside_after"], case
        assert all(c["trajectories_touching_before_entry"] == 0 for c in s["contacts"].values()), case
        assert s["final_goal_margin_min"] > 0.45 and s["final_speed_max"] < 0.01, case


def test_xi1_from_case_three_passes_through_l2():
    s = _summary("xi1", x0_samples("III"))
    assert s["steps_until_all_inside"] is not None
    assert s["contacts"]["l2"]["trajectories_touching_before_entry"] > 0


def test_poor_xi1_does_not_bring_case_two_into_l1():
    assert _summary("xi1_poor", x0_samples("II"), steps=150)["steps_until_all_inside"] is None
