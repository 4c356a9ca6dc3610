"""Stage settings declared once: one frozen dataclass per stage (names, types, defaults, help texts, value checks),
registered as the Hydra schema (`schema/<group>/<name>`) that the stage's YAML in conf/<group>/ extends.

A stage's `settings()` (recorded in result.json; a reach backend's keys the reach cache) are exactly its dataclass's
fields. Packages declare their settings modules under the entry-point group `nnltl.settings`; `register_schemas()`
imports them (light modules: no solver, torch or mlflow import) before Hydra composes a config.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
import types
import typing
from collections.abc import Callable
from typing import Any, ClassVar

from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict

from nnltl.errors import ConfigError

ENTRY_POINT_GROUP = "nnltl.settings"
SCHEMA_GROUP = "schema"

# (group, name) -> (settings class, the stage class's import path); filled by register()
REGISTERED: dict[tuple[str, str], tuple[type[StageSettings], str]] = {}


def setting(
    default: Any = dataclasses.MISSING, *, help: str, factory: Callable[[], Any] | None = None, link: str | None = None
) -> Any:
    """A settings field: its default (or a factory for a list or dict default), its help text (the docs tables show
    it) and optionally its `link`, the interpolation a run's config gives it instead of the default (`${seed}`: the
    run's seed; the default is then what a stage built in Python gets)."""
    metadata = {"help": help, **({"link": link} if link is not None else {})}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@dataclasses.dataclass(frozen=True)
class StageSettings:
    """Base of a stage's settings: a frozen dataclass of the config group `group`. Built from Python, each value is
    checked against its field's type (int, float, bool, str, optionally None or a list of them: what Hydra's schema
    checks in a config); config containers are stored as plain lists and dicts; then `check()` runs."""

    group: ClassVar[str] = "stage"
    recursive: ClassVar[bool] = True  # False: Hydra leaves the stage's nested nodes to the stage (`_recursive_: false`)

    def __post_init__(self) -> None:
        cls: type = type(self)  # (as type[StageSettings], mypy takes the class for an unhashable instance)
        hints = _hints(cls)
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (DictConfig, ListConfig)):
                value = OmegaConf.to_container(value, resolve=True)
            object.__setattr__(self, f.name, self._typed(f.name, value, hints[f.name]))
        self.check()

    def _typed(self, name: str, value: Any, hint: Any) -> Any:
        """value as the field's type: an int for float (an int given), else value itself; a ConfigError when the
        value is not of the type."""
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None and type(None) in typing.get_args(hint):
            return None
        if len(args) == 1 and typing.get_origin(hint) in (typing.Union, types.UnionType):
            hint, args = args[0], list(typing.get_args(args[0]))
        if typing.get_origin(hint) is list and len(args) == 1 and args[0] in _WORDS:
            if not isinstance(value, list):
                raise ConfigError(f"{self.group}.{name} must be a list of {_WORDS[args[0]][1]}, got {value!r}")
            return [self._typed(f"{name}.{i}", v, args[0]) for i, v in enumerate(value)]
        if hint not in _WORDS:
            return value
        if hint is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if not isinstance(value, hint) or (hint is int and isinstance(value, bool)):
            raise ConfigError(f"{self.group}.{name} must be {_WORDS[hint][0]}, got {value!r}")
        return value

    def check(self) -> None:
        """Raise nnltl.errors.ConfigError (one line, naming the key) for a value the stage cannot use."""

    def as_dict(self) -> dict[str, Any]:
        """The settings by field name (the stage's `settings()`)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


_WORDS: dict[type, tuple[str, str]] = {
    int: ("an integer", "integers"),
    float: ("a number", "numbers"),
    bool: ("true or false", "true or false values"),
    str: ("a string", "strings"),
}


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


class Configured:
    """A stage configured by a StageSettings: its constructor takes the settings' fields as keywords."""

    Settings: ClassVar[type[StageSettings]] = StageSettings

    def __init__(self, *args: Any, **values: Any) -> None:
        self.config = self.Settings(*args, **values)

    def settings(self) -> dict[str, Any]:
        """The settings that determine the stage's results: exactly its Settings' fields."""
        return self.config.as_dict()


def register(name: str, settings: type[StageSettings], target: str) -> None:
    """Store `settings` as the Hydra schema `schema/<group>/<name>` (the settings' group) of the stage class `target`
    (its `_target_`).
    The YAML conf/<group>/<name>.yaml lists it first in its defaults; Hydra then type-checks every override of the
    group's keys and rejects unknown ones. The schema node is writable (the dataclass is frozen, its config must
    take the YAML's values and the overrides)."""
    from hydra.core.config_store import ConfigStore

    node = OmegaConf.structured(settings)
    OmegaConf.set_readonly(node, False)
    with open_dict(node):
        for f in dataclasses.fields(settings):
            if "link" in f.metadata:
                node[f.name] = f.metadata["link"]
        node["_target_"] = target
        if not settings.recursive:
            node["_recursive_"] = False
    ConfigStore.instance().store(group=f"{SCHEMA_GROUP}/{settings.group}", name=name, node=node, provider="nnltl")
    REGISTERED[(settings.group, name)] = (settings, target)


_loaded = False


def register_schemas() -> None:
    """Import every settings module declared under the `nnltl.settings` entry points (once per process)."""
    global _loaded
    if _loaded:
        return
    from importlib.metadata import entry_points

    for point in entry_points(group=ENTRY_POINT_GROUP):
        point.load()
    _loaded = True


def markdown_table(settings: type[StageSettings]) -> str:
    """The docs table of a stage's settings: key, default and help text of every field, in declaration order."""
    rows = ["| key | default | what it does |", "|---|---|---|"]
    for f in dataclasses.fields(settings):
        rows.append(f"| `{f.name}` | {_default_text(f)} | {f.metadata.get('help', '')} |")
    if not dataclasses.fields(settings):
        rows.append("| (none) | | no settings of its own |")
    return "\n".join(rows)


def _default_text(f: dataclasses.Field[Any]) -> str:
    """The field's default in a docs table: `value` (code), or (required)."""
    value = _default_value(f)
    return "(required)" if value is None else f"`{value}`"


def _default_value(f: dataclasses.Field[Any]) -> str | None:
    """What a run's config gives the field: its link, else its default, as a user writes it (null, true, [1, 2]);
    None when it has none."""
    if "link" in f.metadata:
        return str(f.metadata["link"])
    if f.default_factory is not dataclasses.MISSING:
        return json.dumps(f.default_factory())
    if f.default is dataclasses.MISSING:
        return None
    return json.dumps(f.default) if isinstance(f.default, (bool, type(None))) else str(f.default)


TABLE = re.compile(r"(<!-- settings: (\w+)/(\w+) -->\n)((?:\|.*\n)*)(<!-- end settings -->)")
KEY_LIST = re.compile(r"(# settings: (\w+)/(\w+)\b.*\n)((?:#   .*\n)*)(# end settings)")


def yaml_key_list(settings: type[StageSettings]) -> str:
    """The comment lines of a stage YAML listing its settings: `#   key: default` per field, in declaration order."""
    return "\n".join(f"#   {f.name}: {_default_value(f) or '(required)'}" for f in dataclasses.fields(settings))


def fill_key_lists(text: str) -> str:
    """text (a stage YAML) with the comment lines between each `# settings: GROUP/NAME ...` and `# end settings`
    made from that stage's registered settings (register_schemas first)."""

    def keys(match: re.Match[str]) -> str:
        settings, _ = REGISTERED[(match.group(2), match.group(3))]
        return match.group(1) + yaml_key_list(settings) + "\n" + match.group(5)

    return KEY_LIST.sub(keys, text)


def fill_tables(text: str) -> str:
    """text (a docs page) with the table between each `<!-- settings: GROUP/NAME -->` and `<!-- end settings -->`
    made from that stage's registered settings (register_schemas first)."""

    def table(match: re.Match[str]) -> str:
        settings, _ = REGISTERED[(match.group(2), match.group(3))]
        return match.group(1) + markdown_table(settings) + "\n" + match.group(5)

    return TABLE.sub(table, text)
