"""Collect the offline datasets of one task pair: ``python recipes/collect_dataset.py env=<pair> level=<level>``.

DMC pairs train TD3 on the offline task and write the four UTDS levels; Meta-World pairs
roll out the scripted policy. Levels that already exist are kept (``overwrite=true``
replaces them). Config: ``recipes/config/collect/collect.yaml`` (its own folder: the ``env`` group of
``recipes/config/`` would otherwise capture ``env=<pair>``).
"""

import hydra
from omegaconf import DictConfig, OmegaConf

from torchrl_esr.data.collect import LEVELS, SCRIPTED_LEVEL, TD3Settings, collect_levels, dataset_id
from torchrl_esr.data.minari_io import minari_dataset_dir
from torchrl_esr.envs import get_task_pair


@hydra.main(config_path="config/collect", config_name="collect", version_base="1.3")
def main(cfg: DictConfig) -> None:
    pair = get_task_pair(cfg.env)
    family, task = pair.family, pair.offline_task
    levels = (SCRIPTED_LEVEL,) if family == "metaworld" else LEVELS
    wanted = levels if cfg.level == "all" else (cfg.level,)
    if not set(wanted) <= set(levels):
        raise ValueError(f"level {cfg.level!r} does not exist for {family}; choose from {levels} or 'all'.")
    ids = {level: dataset_id(family, task, level, cfg.version, cfg.namespace) for level in wanted}
    existing = {level: minari_dataset_dir(i, cfg.root) for level, i in ids.items()}
    if not cfg.overwrite and all(p.exists() for p in existing.values()):
        for level, path in existing.items():
            print(f"{ids[level]} exists at {path} (pass overwrite=true to collect it again)")
        return
    kwargs = OmegaConf.to_container(cfg.metaworld if family == "metaworld" else cfg.dmc)
    if family != "metaworld":
        kwargs["settings"] = TD3Settings(**kwargs.pop("td3"))
    paths = collect_levels(
        family,
        task,
        cfg.frames,
        cfg.seed,
        cfg.root,
        version=cfg.version,
        namespace=cfg.namespace,
        overwrite=cfg.overwrite,
        progress=cfg.progress,
        **kwargs,
    )
    for level in wanted:
        print(f"{level}: {paths[level]}")


if __name__ == "__main__":
    main()
