"""What makes a pre-training fit a run: the settings a ``pretrained.pt`` is checked against, and
the key that joins the runs of a grid that pre-train alike.

Runs that differ only in what happens from the switch on (the exploration options of
docs/method.md section 2.9, the ``finetune`` settings, the online task M_j of pairs that share
their offline task M_i) pre-train identically: same data, seed, networks and offline settings.
:func:`pretraining_key` hashes the whole resolved config except the settings whose schema fields say
they are no part of a pre-training's identity (:mod:`torchrl_esr.config.roles`), with the pair's name
replaced by its offline side (family, M_i, episode length), so a setting left with the default roles can
only keep runs apart, never wrongly join them;
:func:`shared_pretraining` is a run's share of ``shared_pretraining=FOLDER``
(:mod:`torchrl_esr.runs.shared_pretraining`). :func:`pretrained_identity` is what a
``pretrained.pt`` records and a fine-tuning from it must match (:mod:`torchrl_esr.runs.pretrained`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

from torchrl_esr.config.schema import not_pretraining_settings, online_algo_settings, refit_algo_settings
from torchrl_esr.envs import get_task_pair
from torchrl_esr.files import sha256
from torchrl_esr.runs.shared_pretraining import SharedPretraining

__all__ = [
    "FINETUNING_ONLY_ALGO_SETTINGS",
    "pretrained_identity",
    "pretraining_algo_settings",
    "pretraining_env_settings",
    "pretraining_key",
    "shared_pretraining",
]

FINETUNING_ONLY_ALGO_SETTINGS = online_algo_settings()
"""Algo settings that act only from the switch to fine-tuning on, or label the run (``name``: the learner
is ``algo.agent``, or the name when agent is null, kept in the key); their schema fields say so."""

IDENTITY_IGNORES = refit_algo_settings()  # beyond the online-only settings, what a fine-tuning may change

_NOT_PRETRAINING = not_pretraining_settings()  # top-level settings that do not shape pre-training


def pretraining_algo_settings(algo: Mapping) -> dict:
    """``algo`` without its online-only settings, with the learner named (``agent``, else ``name``)."""
    kept = {k: v for k, v in algo.items() if k not in FINETUNING_ONLY_ALGO_SETTINGS}
    kept["agent"] = algo.get("agent") or algo["name"]
    return kept


def pretraining_env_settings(env: Mapping) -> dict:
    """``env`` (a pair's settings) with the pair's name replaced by what pre-training sees of the pair:
    the env family, the offline task M_i and the episode length. Pairs that share M_i (reacher
    top-left -> bottom-left and top-left -> top-right) pre-train alike; M_j acts from the switch on."""
    pair = get_task_pair(env["name"])
    kept = {k: v for k, v in env.items() if k != "name"}
    kept.update(family=pair.family, offline_task=pair.offline_task, episode_length=pair.episode_length)
    return kept


def pretrained_identity(config: Mapping) -> dict:
    """The settings a ``pretrained.pt`` records, which a run fine-tuning from it must share: the
    offline side of the pair (any pair with the same M_i may fine-tune it), the algorithm's
    pre-training settings but :data:`IDENTITY_IGNORES`, and the network."""
    algo = {k: v for k, v in pretraining_algo_settings(config["algo"]).items() if k not in IDENTITY_IGNORES}
    return {"env": pretraining_env_settings(config["env"]), "algo": algo, "network": config["network"]}


def pretraining_key(config: Mapping, threads: int | None, device: str | None = None) -> str:
    """A hash of every setting that shapes pre-training (``threads``: the run's intra-op threads; ``device``:
    the one ``device=auto`` resolved to, so runs that trained on different devices do not share)."""
    kept = {k: v for k, v in config.items() if k not in _NOT_PRETRAINING}
    kept["algo"] = pretraining_algo_settings(config["algo"])
    kept["env"] = pretraining_env_settings(config["env"])
    kept["threads"] = threads
    if device is not None:
        kept["device"] = device
    return sha256(json.dumps(kept, sort_keys=True, default=str).encode())[:16]


def shared_pretraining(config: Mapping, threads: int | None, device: str | None = None) -> SharedPretraining | None:
    """The run's share, or ``None`` where it shares nothing (no folder set, or ``pretrained=PATH``)."""
    root = config.get("shared_pretraining")
    if not root or config.get("pretrained"):
        return None
    return SharedPretraining(Path(root) / pretraining_key(config, threads, device))
