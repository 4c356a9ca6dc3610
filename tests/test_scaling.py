"""The mission-length scaling configs: the sequence tasks compose over disjoint regions, and one runs verified."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT

KS = range(1, 9)


def _cfg(k: int):
    with initialize_config_dir(version_base="1.3", config_dir=str(CONF_DIR)):
        return compose(config_name="config", overrides=[f"+experiment=scaling_seq{k}"])


@pytest.mark.parametrize("k", KS)
def test_sequence_task_k_visits_l1_to_lk_in_order(k):
    cfg = _cfg(k)
    formula = cfg.spec.formula
    assert [f"l{i}" in formula for i in range(1, 9)] == [i <= k for i in range(1, 9)]
    assert formula.index("l1") < formula.index(f"l{k}") or k == 1
    assert set(cfg.controllers) == {f"xi{i}" for i in KS}
    assert all((PROJECT_ROOT / path).is_file() for path in cfg.controllers.values())


def test_regions_are_disjoint_and_clear_of_x0():
    regions = _cfg(8).spec.regions
    boxes = [(list(r.lo), list(r.hi)) for r in regions.values()]
    for i, (lo, hi) in enumerate(boxes):
        for lo2, hi2 in boxes[i + 1 :]:
            assert any(
                h < l2 or h2 < lo_ for lo_, h, l2, h2 in zip(lo, hi, lo2, hi2, strict=True)
            )  # separated along some axis
    x0 = _cfg(1).spec.initial_set
    for _, hi in boxes:  # X0's position ball (radius 0.5) is above every region's top
        assert x0.center[2] - 0.5 > hi[2]


@pytest.mark.slow
def test_sequence_task_2_is_verified(tmp_path: Path):
    subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=scaling_seq2",
            "tracking=none",
            "validation.samples=2000",
            f"hydra.run.dir={tmp_path}",
        ],
        cwd=PROJECT_ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["verdict"] == "verified"
    assert [s["controller"] for s in result["strategy"]] == ["xi1", "xi2"]
