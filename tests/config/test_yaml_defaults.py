"""The yaml files under recipes/config hold only values that differ from the schema's defaults (a
setting's default lives on its field, torchrl_esr/config/schema.py): a line repeating one is refused."""

import dataclasses
from pathlib import Path

import pytest
import yaml
from omegaconf import MISSING

from torchrl_esr.config.schema import ALGO_SCHEMAS, RunConfig, _sections

CONFIG_DIR = Path(__file__).resolve().parents[2] / "recipes" / "config"


def _defaults(schema: type) -> dict:
    out = {}
    for field in dataclasses.fields(schema):
        if field.default is not dataclasses.MISSING and field.default != MISSING:
            out[field.name] = field.default
        elif field.default_factory is not dataclasses.MISSING and not dataclasses.is_dataclass(field.default_factory):
            out[field.name] = field.default_factory()
    return out


ALGO_DEFAULTS = {name: value for schema in ALGO_SCHEMAS.values() for name, value in _defaults(schema).items()}
GLOBAL_DEFAULTS = _defaults(RunConfig)
for _section, _schema in _sections(RunConfig).items():
    GLOBAL_DEFAULTS.update({f"{_section}.{name}": value for name, value in _defaults(_schema).items()})


def _flat(mapping: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in mapping.items():
        if key in ("defaults", "hydra"):
            continue
        out[prefix + key] = value
        if isinstance(value, dict) and value:
            out.update(_flat(value, f"{prefix}{key}."))
    return out


def _algo_values(stem: str) -> dict:
    """The values algo/<stem>.yaml gives, its parent configs' beneath its own."""
    config = yaml.safe_load((CONFIG_DIR / "algo" / f"{stem}.yaml").read_text()) or {}
    parents = [d for d in config.get("defaults", []) if isinstance(d, str) and not d.startswith("/") and d != "_self_"]
    inherited = {key: value for parent in parents for key, value in _algo_values(parent).items()}
    return {**inherited, **_flat(config)}


def _repeated(own: dict, inherited: dict, defaults: dict) -> list[str]:
    return [key for key, value in own.items() if key in defaults and value == defaults[key] and key not in inherited]


@pytest.mark.parametrize("path", sorted((CONFIG_DIR / "algo").glob("*.yaml")), ids=lambda p: p.stem)
def test_an_algo_config_sets_no_default_that_its_parents_do_not_change(path):
    config = yaml.safe_load(path.read_text()) or {}
    parents = [d for d in config.get("defaults", []) if isinstance(d, str) and not d.startswith("/") and d != "_self_"]
    inherited = {key: value for parent in parents for key, value in _algo_values(parent).items()}
    changed = {key for key, value in inherited.items() if ALGO_DEFAULTS.get(key, MISSING) != value}
    assert _repeated(_flat(config), changed, ALGO_DEFAULTS) == []


GLOBAL_FILES = [CONFIG_DIR / "esr_o2o.yaml", *sorted((CONFIG_DIR / "scale").glob("*.yaml"))]
GLOBAL_FILES += sorted((CONFIG_DIR / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("path", GLOBAL_FILES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_the_run_scale_and_experiment_configs_set_no_default(path):
    assert _repeated(_flat(yaml.safe_load(path.read_text())), {}, GLOBAL_DEFAULTS) == []


@pytest.mark.parametrize("path", sorted((CONFIG_DIR / "dataset").glob("*.yaml")), ids=lambda p: p.stem)
def test_a_dataset_config_sets_no_default(path):
    defaults = {
        key.removeprefix("dataset."): value for key, value in GLOBAL_DEFAULTS.items() if key.startswith("dataset.")
    }
    assert _repeated(_flat(yaml.safe_load(path.read_text())), {}, defaults) == []


def test_a_repeated_default_is_found():
    assert _repeated({"threads": None, "seed": 0}, {}, GLOBAL_DEFAULTS) == ["threads"]
    assert _repeated({"reinit_actor": False}, {"reinit_actor"}, ALGO_DEFAULTS) == []  # esr_pex_copy: its parent's true
