"""Monte-Carlo validation must catch an unsound backend (the check itself can fail)."""

from hydra import compose, initialize_config_dir

from nnltl.run.app import CONF_DIR, execute


def test_an_unsound_backend_is_caught_loudly(tmp_path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            config_name="config",
            overrides=[
                "+experiment=paper_example",
                "tracking=none",
                "reach=interval",
                "reach._target_=tests.compose.test_validation.ShrunkIntervalReach",
            ],
        )
    code, summary = execute(cfg, tmp_path)
    assert code == 3 and summary["verdict"] == "error"
    assert summary["validation"]["outside_reach_sets"] > 0


from nnltl_plugins.reach.interval import IntervalReach  # noqa: E402


class ShrunkIntervalReach(IntervalReach):
    """Deliberately unsound: every box shrunk by 30% around its centre."""

    def reach(self, system, controller, initial_set, t0=0):
        from nnltl.sets import Box

        for box in super().reach(system, controller, initial_set, t0):
            yield Box.from_center(box.center, 0.7 * box.radius)
