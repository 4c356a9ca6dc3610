"""Stage settings declared once: every stage YAML names its registered schema and sets no value, each schema is its
stage's Settings, Hydra checks overrides against it, and registering the schemas imports no heavy library."""

import dataclasses
import subprocess
import sys

import pytest
import yaml
from hydra.utils import get_object
from omegaconf import OmegaConf

from nnltl.config.paths import CONF_DIR, PROJECT_ROOT
from nnltl.config.settings import REGISTERED, StageSettings, markdown_table, setting
from tests.helpers import cfg_for

STAGE_GROUPS = ("reach", "search", "composition", "dfa", "tracking")
STAGE_YAMLS = sorted(p for group in STAGE_GROUPS for p in (CONF_DIR / group).glob("*.yaml"))


@pytest.mark.parametrize("path", STAGE_YAMLS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_a_stage_yaml_names_its_schema_and_sets_no_value(path):
    group, name = path.parent.name, path.stem
    content = yaml.safe_load(path.read_text())
    assert list(content) == ["defaults"], (
        f"{group}/{name}.yaml sets {sorted(set(content) - {'defaults'})}: declare them in the dataclass"
    )
    first, *nested, last = content["defaults"]
    assert (first, last) == (f"/schema/{group}/{name}@_here_", "_self_")
    for entry in nested:  # a stage made of others (composition=auto) takes their YAMLs as nodes of its own
        other = entry.rpartition("@")[2]
        assert entry == f"/{group}/{other}@{other}" and (group, other) in REGISTERED, entry
    settings, target = REGISTERED[(group, name)]
    assert get_object(target).Settings is settings and settings.group == group


@pytest.mark.parametrize("key", sorted(k for k, (_, t) in REGISTERED.items() if t.startswith("nnltl")), ids="/".join)
def test_every_field_has_a_help_text_and_a_type_hydra_checks(key):
    settings, target = REGISTERED[key]
    assert dataclasses.is_dataclass(settings) and settings.__dataclass_params__.frozen
    for f in dataclasses.fields(settings):
        assert f.metadata.get("help"), f"{key}: {f.name} has no help text"
    group, name = key
    node = cfg_for(
        "+experiment=paper_example",
        f"{group}={name}",
        f"tracking.uri=sqlite:///{PROJECT_ROOT}/x.db" if key == ("tracking", "mlflow") else "seed=0",
    )[group]
    values = OmegaConf.to_container(node, resolve=True)
    assert values.pop("_target_") == target
    values.pop("_recursive_", None)  # an instantiation directive (settings.recursive), not a setting
    assert settings(**values).as_dict() == values  # what a run gets passes the checks, every field in the config


def test_a_yaml_value_is_found():
    """What the test above rejects: a YAML that repeats a default."""
    content = yaml.safe_load("defaults:\n  - /schema/reach/lp@_here_\n  - _self_\nbudget: 16\n")
    assert list(content) != ["defaults"]


def test_registering_the_schemas_imports_no_solver_torch_or_mlflow():
    code = (
        "import sys; from nnltl.config.settings import register_schemas; register_schemas(); "
        "print(' '.join(m for m in ('cvxpy', 'clarabel', 'torch', 'mlflow', 'scipy', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=PROJECT_ROOT, check=True
    ).stdout
    assert out.strip() == ""


def test_a_table_is_made_from_the_fields():
    @dataclasses.dataclass(frozen=True)
    class Demo(StageSettings):
        depth: int = setting(3, help="how deep")
        names: list[str] | None = setting(None, help="which ones")

    assert markdown_table(Demo) == (
        "| key | default | what it does |\n|---|---|---|\n"
        "| `depth` | `3` | how deep |\n| `names` | `null` | which ones |"
    )
