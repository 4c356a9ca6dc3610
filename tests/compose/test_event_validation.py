"""nnltl.compose.event_validation: a run with validation.samples=0 simulates nothing and reports so (it crashed)."""

from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR
from nnltl.run.orchestrator import run


def test_zero_validation_samples_report_zero_runs():
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=waypoint",
                "composition=event",
                "tracking=none",
                "plots.enabled=false",
                "validation.samples=0",
            ],
        )
    result = run(cfg)
    assert result.verified and result.validation.samples == 0 and result.validation.to_dict()["done"] == 0
