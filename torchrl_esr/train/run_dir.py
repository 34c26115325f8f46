"""A run's folder: its config, checkpoints, pre-trained agent, summary and plot.

Nothing in an existing run is overwritten by a new run: starting a run in a folder that
holds one is an error unless ``resume=true``, and resuming checks that the config is the
one the run started with.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
import yaml

from torchrl_esr.errors import ConfigError

# Settings that may differ between a run and its resumption.
RESUMABLE_CHANGES = frozenset({"resume", "progress", "threads", "logger"})


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def config_differences(old: dict, new: dict, *, ignore: frozenset[str] = frozenset(), prefix: str = "") -> list[str]:
    """``"key: old -> new"`` for every nested setting that differs (top-level keys in ``ignore`` skipped)."""
    out = []
    for key in sorted(set(old) | set(new)):
        if not prefix and key in ignore:
            continue
        a, b = old.get(key, "<missing>"), new.get(key, "<missing>")
        if isinstance(a, dict) and isinstance(b, dict):
            out += config_differences(a, b, prefix=f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} -> {b!r}")
    return out


class RunDirectory:
    """The files of one run under ``path``.

    Args:
        path: the run folder (Hydra's ``run_dir``).
        config: the resolved config as plain containers.
        resume: continue the run already in ``path``.
    """

    def __init__(self, path: str | Path, config: dict, *, resume: bool):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        saved = self.config_file
        if resume:
            if not saved.exists():
                raise ConfigError(
                    f"resume=true but {self.path} holds no run (no config.yaml). Point run_dir at the folder of "
                    "the run to continue, or drop resume=true to start a new run."
                )
            old = yaml.safe_load(saved.read_text())
            changed = config_differences(old, config, ignore=RESUMABLE_CHANGES)
            if changed:
                raise ConfigError(
                    f"The run in {self.path} was started with another config; resuming would mix two experiments. "
                    "Differences: " + "; ".join(changed) + ". Resume with the original settings or start a new run_dir."
                )
        elif saved.exists():
            raise ConfigError(
                f"{self.path} already holds a run. Pass resume=true to continue it, or choose another run_dir "
                "(the default makes a new timestamped folder per run)."
            )
        else:
            _atomic_write(saved, yaml.safe_dump(config, sort_keys=False))

    @property
    def config_file(self) -> Path:
        return self.path / "config.yaml"

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoints"

    @property
    def pretrained_file(self) -> Path:
        return self.path / "pretrained.pt"

    @property
    def summary_file(self) -> Path:
        return self.path / "summary.json"

    @property
    def plot_file(self) -> Path:
        return self.path / "learning_curve.png"

    @property
    def log_dir(self) -> Path:
        return self.path / "logs"

    def write_summary(self, summary: dict) -> None:
        _atomic_write(self.summary_file, json.dumps(summary, indent=2))


def save_pretrained(path: Path, modules: dict[str, torch.nn.Module], *, identity: dict, obs_mean, obs_std) -> None:
    """The pre-trained agent with what it was trained on, written atomically."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save(
        {
            "modules": {name: module.state_dict() for name, module in modules.items()},
            "identity": identity,
            "obs_mean": obs_mean,
            "obs_std": obs_std,
        },
        tmp,
    )
    os.replace(tmp, path)


def load_pretrained(path: str | Path, modules: dict[str, torch.nn.Module], *, identity: dict) -> dict:
    """Load a :func:`save_pretrained` file into ``modules``; returns the file's contents.

    ``identity`` (env pair, algorithm and network settings) must equal the one saved.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            f"pretrained={path} does not exist. Point it at the pretrained.pt of a finished offline phase."
        )
    saved = torch.load(path, map_location="cpu", weights_only=False)
    changed = config_differences(saved["identity"], identity)
    if changed:
        raise ConfigError(
            f"{path} was pre-trained with other settings: "
            + "; ".join(changed)
            + ". Use the same env, algo and network settings, or pre-train again."
        )
    for name, module in modules.items():
        module.load_state_dict(saved["modules"][name])
    return saved
