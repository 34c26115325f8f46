"""The typed ``algo`` group: every algo config composes onto its method's schema, a misspelt key or a
wrong type stops the composition naming the key, and every schema field is documented."""

import ast
from enum import Enum
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from torchrl_esr.config import choices, plain_config, run_settings, schema
from torchrl_esr.config.checks import warmup_frames
from torchrl_esr.config.choices import ExtraLogger
from torchrl_esr.config.schema import (
    AWACConfig,
    CQLConfig,
    ESRConfig,
    IQLConfig,
    Off2OnConfig,
    PEXConfig,
    PROTOConfig,
    RLPDConfig,
    SACConfig,
    TD3BCConfig,
    WSRLConfig,
    added_settings,
)
from torchrl_esr.runs.run_dir import config_differences
from torchrl_esr.train import online_random_frames

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / "recipes" / "config"
ALGO_CONFIGS = sorted(path.stem for path in (CONFIG_DIR / "algo").glob("*.yaml"))
SCHEMAS = {
    "sac": SACConfig,
    "rlpd": RLPDConfig,
    "iql": IQLConfig,
    "pex": PEXConfig,
    "proto": PROTOConfig,
    "cql": CQLConfig,
    "calql": CQLConfig,
    "off2on": Off2OnConfig,
    "td3bc": TD3BCConfig,
    "awac": AWACConfig,
    "wsrl": WSRLConfig,
}


def composed(*overrides):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name="esr_o2o", overrides=list(overrides))


@pytest.mark.parametrize("name", ALGO_CONFIGS)
def test_every_algo_config_composes_onto_its_schema(name):
    cfg = composed(f"algo={name}")
    assert OmegaConf.get_type(cfg.algo) is (ESRConfig if name.startswith("esr") else SCHEMAS[name])
    assert OmegaConf.to_container(cfg.algo, resolve=True, throw_on_missing=True)["name"] == name


def test_per_hparams_interpolations_follow_the_env_family():
    assert composed("algo=iql", "env=antmaze_umaze").algo.expectile == 0.9
    assert composed("algo=pex", "env=antmaze_umaze").algo.temperature == 10.0
    assert composed("algo=awac").algo.awac_lambda == 0.3333


def test_a_misspelt_key_stops_the_composition(tmp_path):
    with pytest.raises(ConfigCompositionException, match="algo.expectle"):
        composed("algo=iql", "algo.expectle=0.8")
    (tmp_path / "algo").mkdir()
    (tmp_path / "algo" / "iql_typo.yaml").write_text("defaults:\n  - iql\n  - _self_\nexpectle: 0.8\n")
    with pytest.raises(ConfigCompositionException, match="Key 'expectle' not in 'IQLConfig'"):
        composed("algo=iql_typo", f"hydra.searchpath=[file://{tmp_path}]")


def test_a_wrong_type_stops_the_composition():
    with pytest.raises(ConfigCompositionException, match="algo.num_members=abc") as error:
        composed("algo=esr", "algo.num_members=abc")
    assert "could not be converted to Integer" in str(error.value.__cause__)


def test_a_run_saved_before_the_optional_algo_keys_existed_resumes():
    config = plain_config(composed("algo=iql"))
    added = ("agent", "finetune_data", "random_frames")  # null for IQL, absent from configs saved before
    saved = {**config, "algo": {k: v for k, v in config["algo"].items() if k not in added}}
    assert config_differences(saved, config, absent=added_settings()) == []
    assert "algo.agent: '<missing>' -> None" in config_differences(saved, config)  # without the schema's roles


@pytest.mark.parametrize("algo, random_frames", [("esr", 100), ("sac", 5000), ("rlpd", 0)])
def test_an_algorithms_random_frames_win_over_the_finetune_default(algo, random_frames):
    settings = run_settings(plain_config(composed(f"algo={algo}", "finetune.random_frames=100")))
    assert online_random_frames(settings) == random_frames


def _schema_classes() -> list[ast.ClassDef]:
    tree = ast.parse(Path(schema.__file__).read_text())
    return [node for node in tree.body if isinstance(node, ast.ClassDef)]


def test_every_schema_class_and_field_has_a_docstring_and_no_value():
    classes = _schema_classes()
    assert {"AlgoConfig", "ESRConfig", "IQLHparams", "RunConfig"} <= {c.name for c in classes}
    for cls in classes:
        assert ast.get_docstring(cls), cls.name
        body = cls.body
        for i, node in enumerate(body):
            if not isinstance(node, ast.AnnAssign):
                continue
            field = f"{cls.name}.{node.target.id}"
            after = body[i + 1] if i + 1 < len(body) else None
            assert isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant), f"{field} has no docstring"
            assert isinstance(after.value.value, str) and after.value.value.strip(), field
            if ast.unparse(node.annotation).startswith("ClassVar["):  # the method's nature, not a setting
                continue
            value = ast.unparse(node.value)
            assert value in ("MISSING", "None") or value.startswith(("field(default_factory=", "setting(")), field


@pytest.mark.parametrize("name", ALGO_CONFIGS)
def test_the_plain_config_is_yaml_and_turns_back_into_the_composed_settings(name):
    cfg = composed(f"algo={name}", "logger.extra=wandb")
    config = plain_config(cfg)
    assert yaml.safe_load(yaml.safe_dump(config)) == config  # what config.yaml stores: choices by name
    assert config.pop("algo_schema") == next(
        k for k, s in schema.ALGO_SCHEMAS.items() if s is OmegaConf.get_type(cfg.algo)
    )
    assert run_settings(config) == OmegaConf.to_object(cfg)  # the algo's own schema, the enums restored
    assert isinstance(run_settings(config).logger.extra, ExtraLogger)


def test_every_choice_is_documented_and_named_by_its_yaml_value():
    enums = [
        cls for cls in vars(choices).values() if isinstance(cls, type) and issubclass(cls, Enum) and cls is not Enum
    ]
    assert {cls.__name__ for cls in enums} >= {"Ensemble", "FinetuneData", "DatasetKind"}
    for cls in enums:
        assert (vars(cls).get("__doc__") or "").strip(), cls.__name__  # its own docstring, not Enum's
        for member in cls:
            assert member.name == member.value, member  # OmegaConf reads a yaml value as a member's name


@pytest.mark.parametrize(
    "overrides, warmup",
    [
        (["algo=esr"], 0),  # every scale: no warm-up
        (["algo=esr", "finetune.warmup_frames=500"], 500),
        (["algo=esr_pex_warmup", "finetune.warmup_frames=500"], 1000),  # the algorithm's wins: demo's 1000
        (["algo=wsrl", "scale=small"], 1000),
        (["algo=wsrl", "scale=medium"], 5000),  # WSRL's 5000
        (["algo=esr_pex_warmup", "scale=tiny"], 250),
    ],
)
def test_a_warm_up_is_off_by_default_and_the_algorithms_length_follows_the_scale(overrides, warmup):
    settings = run_settings(plain_config(composed(*overrides)))
    assert warmup_frames(settings) == warmup
