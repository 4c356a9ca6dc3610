"""Scripts answer bad input with one line and exit 2; bugs are not swallowed."""

import pytest

from nnltl.errors import ConfigError, run_command


def test_bad_input_is_one_line_and_exit_2(capsys):
    def main():
        raise ConfigError("reach.budget must be >= 1\n(more detail)")

    with pytest.raises(SystemExit) as exit_info:
        run_command(main)
    assert exit_info.value.code == 2
    assert capsys.readouterr().err == "error: reach.budget must be >= 1\n"


def test_a_bug_is_not_reported_as_bad_input():
    def main():
        raise ZeroDivisionError("a bug")

    with pytest.raises(ZeroDivisionError):
        run_command(main)


def test_a_config_error_from_composing_is_one_line_saying_what_to_type(capsys):
    from hydra import compose, initialize_config_dir

    from nnltl.run.app import CONF_DIR

    def main():
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            compose(config_name="config", overrides=["reach=nonexistent"])

    with pytest.raises(SystemExit) as exit_info:
        run_command(main)
    assert exit_info.value.code == 2
    assert capsys.readouterr().err == "error: no reach named 'nonexistent'; choose one of: interval, lp, sdp\n"
