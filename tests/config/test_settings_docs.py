"""The docs' settings tables and the stage YAMLs' key lists are the stages' settings dataclasses."""

import dataclasses
from pathlib import Path

import pytest

from nnltl.config.settings import KEY_LIST, REGISTERED, TABLE, fill_key_lists, fill_tables

DOCS = sorted((Path(__file__).resolve().parents[2] / "docs").glob("*.md"))


@pytest.mark.parametrize("page", DOCS, ids=lambda p: p.name)
def test_every_settings_table_matches_its_dataclass(page):
    text = page.read_text()
    assert fill_tables(text) == text, (
        f"{page.name}: a settings table differs from its dataclass; run python scripts/settings_tables.py"
    )


def test_every_registered_stage_has_a_table():
    tables = {(m.group(2), m.group(3)) for page in DOCS for m in TABLE.finditer(page.read_text())}
    assert {key for key, (_, target) in REGISTERED.items() if target.startswith("nnltl")} <= tables


def test_a_table_that_disagrees_with_its_dataclass_is_found():
    page = next(p for p in DOCS if p.name == "reach_backends.md").read_text()
    assert fill_tables(page.replace("| `budget` | `16` |", "| `budget` | `32` |")) == page
    assert fill_tables(page.replace("most pieces of X0", "most pieces")) == page


CONF = Path(__file__).resolve().parents[2] / "conf"


@pytest.mark.parametrize("path", sorted(CONF.glob("**/*.yaml")), ids=lambda p: str(p.relative_to(CONF)))
def test_every_key_list_of_a_stage_yaml_matches_its_dataclass(path):
    text = path.read_text()
    assert fill_key_lists(text) == text, f"{path.name}: its key list differs; run python scripts/settings_tables.py"


@pytest.mark.parametrize("name", ["event", "time"])
def test_a_composition_yaml_lists_its_keys(name):
    text = (CONF / "composition" / f"{name}.yaml").read_text()
    settings, _ = REGISTERED[("composition", name)]
    listed = [line.split(":")[0].strip("# ") for line in KEY_LIST.search(text).group(4).splitlines()]
    assert listed == [f.name for f in dataclasses.fields(settings)]


def test_a_key_list_that_disagrees_with_its_dataclass_is_found():
    text = (CONF / "composition" / "event.yaml").read_text()
    assert "#   refinements: 2\n" in text
    assert fill_key_lists(text.replace("#   refinements: 2\n", "#   refinements: 1\n")) == text
    assert fill_key_lists(text.replace("#   max_pieces: 8\n", "")) == text
