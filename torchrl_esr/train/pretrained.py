"""The pre-trained agent of a run, ``pretrained.pt``: what offline pre-training hands to fine-tuning.

The file is one :func:`torch.save` dict of tensors and plain values, read back with
``weights_only=True``, so loading a crafted file cannot run code:

- ``format``: :data:`FORMAT`;
- ``modules``: name -> ``state_dict`` of the agent's modules;
- ``identity``: the settings that shape the networks (the env pair's offline side, algorithm, network);
- ``dataset_id``, ``obs_mean``, ``obs_std``: the dataset it was pre-trained on and the
  observation statistics that normalised that dataset and the envs;
- ``sha256``: a checksum of all the entries above, checked on every read, so that a
  truncated or overwritten file is refused naming the file.

Reusing a pre-training checks both what it is and what it was trained on: the
``identity`` must equal the run's, and the run's dataset must be the same (same id,
same statistics), unless the run asks for the saved statistics
(``use_saved_normalization=True``) and normalises its own data and envs with them.
All refusals are :class:`~torchrl_esr.errors.ConfigError` naming the file and the fix.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from torchrl_esr.errors import ConfigError
from torchrl_esr.train.run_dir import config_differences

__all__ = ["FORMAT", "Pretrained", "check_pretrained", "load_pretrained", "read_pretrained", "save_pretrained"]

FORMAT = "torchrl_esr.pretrained/2"
# Statistics of one dataset computed twice (another device, another reduction order) agree to this.
_RTOL, _ATOL = 1e-5, 1e-6
_FIX = "Point pretrained= at the pretrained.pt that a finished offline phase wrote, or pre-train again."


@dataclass(frozen=True)
class Pretrained:
    """The contents of a ``pretrained.pt``.

    Attributes:
        modules: name -> ``state_dict`` of each saved module.
        identity: the env pair, algorithm and network settings it was trained with.
        dataset_id: the dataset it was pre-trained on.
        obs_mean, obs_std: ``[obs_dim]`` statistics that normalised that dataset and the envs.
    """

    modules: dict[str, dict[str, torch.Tensor]]
    identity: dict
    dataset_id: str
    obs_mean: torch.Tensor
    obs_std: torch.Tensor


def save_pretrained(
    path: str | Path,
    modules: Mapping[str, torch.nn.Module],
    *,
    identity: dict,
    dataset_id: str,
    obs_mean: torch.Tensor,
    obs_std: torch.Tensor,
) -> None:
    """Write the pre-trained ``modules`` and what they were trained on to ``path``, atomically.

    Args:
        path: the file to write (a run's ``pretrained.pt``).
        modules: name -> module; their ``state_dict`` is saved.
        identity: JSON-able settings that must match when the file is reused.
        dataset_id: the pre-training dataset.
        obs_mean, obs_std: the observation statistics that normalised it.
    """
    path = Path(path)
    payload = {
        "format": FORMAT,
        "modules": {name: module.state_dict() for name, module in modules.items()},
        "identity": identity,
        "dataset_id": dataset_id,
        "obs_mean": torch.as_tensor(obs_mean).detach().cpu().clone(),
        "obs_std": torch.as_tensor(obs_std).detach().cpu().clone(),
    }
    payload["sha256"] = _digest(payload)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        torch.save(payload, tmp)
        with tmp.open("rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_pretrained(path: str | Path) -> Pretrained:
    """The verified contents of the ``pretrained.pt`` at ``path``, without loading them anywhere.

    Lets a run read the saved normalisation statistics before it builds its data and envs.

    Raises:
        ConfigError: the file is missing, damaged (truncated, or its checksum differs),
            holds anything but tensors and plain values, or was not written by
            :func:`save_pretrained`.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"pretrained={path} does not exist. {_FIX}")
    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        raise ConfigError(
            f"{path} holds objects other than tensors and plain values; it is refused, since loading it could run "
            f"code. {_FIX}"
        ) from error
    except (RuntimeError, OSError, EOFError, ValueError) as error:
        raise ConfigError(f"{path} is damaged (truncated or not a torch file: {error}). {_FIX}") from error
    if not isinstance(saved, dict) or saved.get("format") != FORMAT:
        found = saved.get("format") if isinstance(saved, dict) else type(saved).__name__
        raise ConfigError(
            f"{path} has format {found!r}, not {FORMAT!r}: an older torchrl_esr or another program wrote it. {_FIX}"
        )
    checksum = saved.pop("sha256", None)
    try:
        intact = checksum == _digest(saved)
    except TypeError:
        intact = False
    if not intact:
        raise ConfigError(f"{path} is damaged: its contents differ from those saved (sha256 mismatch). {_FIX}")
    return Pretrained(
        modules=saved["modules"],
        identity=saved["identity"],
        dataset_id=saved["dataset_id"],
        obs_mean=saved["obs_mean"],
        obs_std=saved["obs_std"],
    )


def check_pretrained(
    path: str | Path,
    module_names: Iterable[str],
    *,
    identity: dict,
    dataset_id: str,
    obs_mean: torch.Tensor,
    obs_std: torch.Tensor,
    use_saved_normalization: bool = False,
) -> Pretrained:
    """The ``pretrained.pt`` at ``path``, once checked to fit this run; loads nothing.

    Args:
        path: a file written by :func:`save_pretrained`.
        module_names: the names of the modules the run will load from it.
        identity: this run's settings; they must equal the saved ones.
        dataset_id, obs_mean, obs_std: this run's dataset and the statistics its data and
            envs are normalised with; they must be those of the pre-training.
        use_saved_normalization: accept another dataset: the caller normalises it and the
            envs with the returned (saved) statistics, as the networks were trained.

    Returns:
        The file's contents; ``obs_mean`` and ``obs_std`` are the saved statistics.

    Raises:
        ConfigError: see :func:`read_pretrained`; or the settings differ; or the dataset
            differs (its id, or its statistics) and ``use_saved_normalization`` is false; or a
            module is missing.
    """
    saved = read_pretrained(path)
    changed = config_differences(_named_in(saved.identity, identity), identity)
    if changed:
        raise ConfigError(
            f"{path} was pre-trained with other settings: "
            + "; ".join(changed)
            + ". Use the same env, algo and network settings, or pre-train again."
        )
    if not use_saved_normalization:
        _check_dataset(path, saved, dataset_id, torch.as_tensor(obs_mean).cpu(), torch.as_tensor(obs_std).cpu())
    missing = sorted(set(module_names) - set(saved.modules))
    if missing:
        raise ConfigError(f"{path} holds no module {missing} (it holds {sorted(saved.modules)}). {_FIX}")
    return saved


def load_pretrained(
    path: str | Path,
    modules: Mapping[str, torch.nn.Module],
    *,
    identity: dict,
    dataset_id: str,
    obs_mean: torch.Tensor,
    obs_std: torch.Tensor,
    use_saved_normalization: bool = False,
) -> Pretrained:
    """Load the ``pretrained.pt`` at ``path`` into ``modules`` (name -> freshly built module,
    loaded in place) after :func:`check_pretrained`; returns the file's contents.

    Raises:
        ConfigError: as :func:`check_pretrained`.
    """
    saved = check_pretrained(
        path,
        modules,
        identity=identity,
        dataset_id=dataset_id,
        obs_mean=obs_mean,
        obs_std=obs_std,
        use_saved_normalization=use_saved_normalization,
    )
    for name, module in modules.items():
        module.load_state_dict(saved.modules[name])
    return saved


def _named_in(saved: dict, identity: dict) -> dict:
    """``saved`` restricted to the keys ``identity`` names (a file may record settings that no longer count)."""
    return {
        k: _named_in(v, identity[k]) if isinstance(v, dict) and isinstance(identity[k], dict) else v
        for k, v in saved.items()
        if k in identity
    }


def _check_dataset(
    path: Path, saved: Pretrained, dataset_id: str, obs_mean: torch.Tensor, obs_std: torch.Tensor
) -> None:
    fix = (
        f"Fix: fine-tune with dataset {saved.dataset_id!r} (the pre-training's), pre-train again on "
        f"{dataset_id!r}, or normalise this run's data and envs with the saved statistics "
        "(pretrained_normalization=saved)."
    )
    if dataset_id != saved.dataset_id:
        raise ConfigError(
            f"{path} was pre-trained on dataset {saved.dataset_id!r}, but this run uses dataset {dataset_id!r}: "
            f"its networks expect observations normalised by {saved.dataset_id!r}'s statistics. {fix}"
        )
    same = all(
        new.shape == old.shape and torch.allclose(new.float(), old.float(), rtol=_RTOL, atol=_ATOL)
        for new, old in ((obs_mean, saved.obs_mean), (obs_std, saved.obs_std))
    )
    if not same:
        raise ConfigError(
            f"{path} was pre-trained on dataset {dataset_id!r}, but that dataset's observation statistics have "
            f"changed since (obs_mean/obs_std differ: it was re-collected or re-imported). {fix}"
        )


def _digest(payload: Mapping[str, Any]) -> str:
    """sha256 of ``payload``'s keys, plain values, and tensors' dtypes, shapes and bytes, in a fixed order."""
    digest = hashlib.sha256()

    def feed(value: Any) -> None:
        if isinstance(value, torch.Tensor):
            tensor = value.detach().cpu().contiguous()
            digest.update(f"tensor {tensor.dtype} {list(tensor.shape)}:".encode())
            digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
        elif isinstance(value, Mapping):
            digest.update(b"{")
            for key in sorted(value, key=str):
                feed(key)
                feed(value[key])
            digest.update(b"}")
        elif isinstance(value, (list, tuple)):
            digest.update(b"[")
            for item in value:
                feed(item)
            digest.update(b"]")
        else:
            digest.update(json.dumps(value).encode())

    feed(payload)
    return digest.hexdigest()
