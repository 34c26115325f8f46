"""One pre-training for the runs of a grid that would all pre-train alike.

Runs that differ only in what happens from the switch on (the exploration options of
docs/method.md section 2.9, the ``finetune`` settings, the online task M_j of pairs that share
their offline task M_i) pre-train identically: same data, seed, networks and offline
settings. With ``shared_pretraining=FOLDER`` the first such run to start pre-trains and
publishes its pre-trained agent and offline evaluations under ``FOLDER/<key>/``; the others
wait for it (a file lock, released by the OS if its holder dies) and fine-tune from that agent
exactly as ``pretrained=PATH`` does, so each run ends as it would have alone
(``tests/recipes/test_esr_recipe.py``, a run of another M_j with other online options).

The key hashes the whole resolved config except the settings listed here as acting only
from the switch on, with the pair's name replaced by its offline side (family, M_i, episode
length), so an unlisted setting can only keep runs apart, never wrongly join them. A producer
stopped before it publishes leaves nothing behind; the next run pre-trains itself, and the
producer publishes when it is resumed and finishes, if nobody has yet.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from filelock import FileLock, Timeout

from torchrl_esr.envs import get_task_pair

__all__ = [
    "FINETUNING_ONLY_ALGO_SETTINGS",
    "PublishedPretraining",
    "SharedPretraining",
    "pretraining_algo_settings",
    "pretraining_env_settings",
    "pretraining_key",
]

logger = logging.getLogger(__name__)

FINETUNING_ONLY_ALGO_SETTINGS = frozenset(
    {
        "name",  # a label; the learner is algo.agent (or the name, when agent is null), kept in the key
        "finetune_data",
        "random_frames",
        "reset_alpha",
        "reinit_actor",
        "reinit_qvalue",
        "optimism_beta",
        "optimism_updates",
        "finetune_sr",
    }
)
"""Algo settings that act only from the switch to fine-tuning on."""

_NOT_PRETRAINING = frozenset(
    {"finetune", "resume", "progress", "logger", "run_dir", "experiment", "experiment_name", "shared_pretraining"}
)  # top-level settings that do not shape pre-training (the online phase, bookkeeping)

_PUBLISHED = "offline.json"
_PRETRAINED = "pretrained.pt"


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


def pretraining_key(config: Mapping, threads: int | None) -> str:
    """A hash of every setting that shapes pre-training (``threads``: the run's intra-op threads)."""
    kept = {k: v for k, v in config.items() if k not in _NOT_PRETRAINING}
    kept["algo"] = pretraining_algo_settings(config["algo"])
    kept["env"] = pretraining_env_settings(config["env"])
    kept["threads"] = threads
    text = json.dumps(kept, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class PublishedPretraining:
    """What a producer published: its pre-trained agent and the offline part of its progress."""

    pretrained_file: Path
    offline_step: int
    offline_seconds: float
    offline_evals: list
    source: str
    """the producer's run folder"""


@dataclass(frozen=True)
class SharedPretraining:
    """The pre-training of ``folder`` (``<shared_pretraining>/<key>``), shared by the runs with that key."""

    folder: Path

    @classmethod
    def for_run(cls, config: Mapping, threads: int | None) -> SharedPretraining | None:
        """The run's share, or ``None`` where it shares nothing (no folder set, or ``pretrained=PATH``)."""
        root = config.get("shared_pretraining")
        if not root or config.get("pretrained"):
            return None
        return cls(Path(root) / pretraining_key(config, threads))

    @contextlib.contextmanager
    def claimed(self) -> Iterator[None]:
        """Hold the share for the block, waiting while another run pre-trains it."""
        self.folder.parent.mkdir(parents=True, exist_ok=True)
        lock = FileLock(self.folder.with_name(f".{self.folder.name}.lock"))
        try:
            lock.acquire(timeout=0)
        except Timeout:
            logger.warning("Another run is pre-training %s (shared pre-training); waiting for it.", self.folder)
            lock.acquire()
        try:
            yield
        finally:
            lock.release()

    def find(self) -> PublishedPretraining | None:
        """The published pre-training, or ``None`` if none is."""
        published = self.folder / _PUBLISHED
        if not published.exists():
            return None
        offline = json.loads(published.read_text())
        return PublishedPretraining(self.folder / _PRETRAINED, **offline)

    def publish(
        self, pretrained_file: Path, *, offline_step: int, offline_seconds: float, offline_evals: list, source: Path
    ) -> None:
        """Publish a finished pre-training (a no-op if one is published already); the folder appears complete."""
        if self.find() is not None:
            return
        staging = self.folder.with_name(f".{self.folder.name}.tmp-{os.getpid()}")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        shutil.copy2(pretrained_file, staging / _PRETRAINED)
        offline = {
            "offline_step": offline_step,
            "offline_seconds": offline_seconds,
            "offline_evals": offline_evals,
            "source": str(source),
        }
        (staging / _PUBLISHED).write_text(json.dumps(offline, indent=1))
        try:
            os.rename(staging, self.folder)
        except OSError:  # published meanwhile by a run that did not wait (it was resumed)
            shutil.rmtree(staging, ignore_errors=True)
