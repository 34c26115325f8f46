"""The training recipe's config as a run sees it, for tests: composed by Hydra from ``recipes/config``,
in its plain form (``config.yaml``'s, what the run folder and shared pre-training read) and typed
(:func:`torchrl_esr.config.run_settings`, what the rest of the package reads)."""

from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from torchrl_esr.config import RunConfig, plain_config, run_settings

CONFIG_DIR = Path(__file__).resolve().parents[1] / "recipes" / "config"


def composed_cfg(*overrides: str) -> DictConfig:
    """``python recipes/esr_o2o.py <overrides>``'s config; an override may hold several, space-separated."""
    overrides = [part for override in overrides for part in override.split()]
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name="esr_o2o", overrides=overrides)


def composed(*overrides: str) -> dict:
    """The plain config (``config.yaml``'s form) of ``overrides``."""
    return plain_config(composed_cfg(*overrides))


def settings(*overrides: str) -> RunConfig:
    """The typed settings of ``overrides``."""
    return run_settings(composed(*overrides))
