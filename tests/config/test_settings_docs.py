"""The docs' settings tables are the stages' settings dataclasses: names, defaults and help texts."""

from pathlib import Path

import pytest

from nnltl.config.settings import REGISTERED, TABLE, fill_tables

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
