"""The start-up checks types cannot express: every setting that cannot work stops the run before
anything is written, with a message naming the setting and the fix.

Types and choices are Hydra's to check (:mod:`~torchrl_esr.config.schema`); what is left are
ranges, relations between settings, and names that are not identifiers (a data level such as
``medium-replay``, a ``target_entropy`` that is a word or a number). None needs torch or the envs,
so a bad setting is reported within a second or two of the command; the checks that need the task
pair (its data levels, its physics, what the learner needs) are :mod:`torchrl_esr.train.task_checks`.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import NamedTuple

from torchrl_esr.config.schema import AlgoConfig, FinetuneConfig, NetworkConfig, RunConfig
from torchrl_esr.errors import ConfigError

__all__ = [
    "ALGO_RANGES",
    "POSITIVE_SETTINGS",
    "check_algo",
    "check_config",
    "check_counts",
    "check_device",
    "check_finetune",
    "check_finite",
    "check_network",
    "check_pretrained_file",
    "check_ranges",
    "check_warmup",
    "warmup_frames",
]

# (setting, lowest valid value): counts, sizes and intervals that must be positive.
POSITIVE_SETTINGS = (
    ("pretrain.batch_size", 1),
    ("pretrain.eval_every", 1),
    ("pretrain.log_every", 1),
    ("pretrain.checkpoint_every", 1),
    ("finetune.frames_per_batch", 1),
    ("finetune.segment_episodes", 1),
    ("finetune.batch_size", 1),
    ("finetune.buffer_size", 1),
    ("finetune.eval_every", 1),
    ("eval.episodes", 1),
    ("dataset.collect_frames", 1),
)
NON_NEGATIVE_SETTINGS = ("pretrain.steps", "finetune.frames", "finetune.random_frames", "seed")


class Rule(NamedTuple):
    """A method setting's valid values: the test, the rule in words, and the fix where it is not the setting."""

    valid: Callable[[float], bool]
    words: str
    fix: str | None = None


# Method settings (any algo, and their per_hparams sets), by name.
ALGO_RANGES = {
    "num_members": Rule(lambda v: v >= 1, ">= 1", "network.num_members=<n>"),
    "lr": Rule(lambda v: v > 0, "> 0"),
    "tau": Rule(lambda v: 0 < v <= 1, "in (0, 1]"),
    "gamma": Rule(lambda v: 0 < v <= 1, "in (0, 1]"),
    "alpha_init": Rule(lambda v: v > 0, "> 0"),
    "bc_coef": Rule(lambda v: v >= 0, ">= 0"),
    "min_q_weight": Rule(lambda v: v >= 0, ">= 0"),
    "optimism_beta": Rule(lambda v: v >= 0, ">= 0"),
    "expectile": Rule(lambda v: 0 < v < 1, "in (0, 1)"),
    "temperature": Rule(lambda v: v > 0, "> 0"),
    "inv_temperature": Rule(lambda v: v >= 0, ">= 0"),  # PEX: 0 chooses between the policies uniformly
    "cql_temperature": Rule(lambda v: v > 0, "> 0"),
    "awac_lambda": Rule(lambda v: v > 0, "> 0"),
    "max_weight": Rule(lambda v: v > 0, "> 0"),
    "alpha": Rule(lambda v: v >= 0, ">= 0"),  # TD3+BC's: 0 is behaviour cloning alone
    "policy_noise": Rule(lambda v: v >= 0, ">= 0"),
    "noise_clip": Rule(lambda v: v >= 0, ">= 0"),
    "exploration_std": Rule(lambda v: v >= 0, ">= 0"),
    "tau_on_start": Rule(lambda v: v >= 0, ">= 0"),  # PROTO's trust-region weight, not a Polyak rate
    "tau_on_end": Rule(lambda v: v >= 0, ">= 0"),
    "tau_on_steps": Rule(lambda v: v >= 0, ">= 0"),
    "policy_delay": Rule(lambda v: v >= 1, ">= 1"),
    "num_random": Rule(lambda v: v >= 1, ">= 1"),
    "subsample": Rule(lambda v: v >= 1, ">= 1"),
    "optimism_updates": Rule(lambda v: v >= 1, ">= 1 or null"),
    "expansion_inv_temperature": Rule(lambda v: v >= 0, ">= 0"),
    "warmup_frames": Rule(lambda v: v >= 0, ">= 0 or null"),
    "critic_updates": Rule(lambda v: v >= 1, ">= 1"),
}
TARGET_ENTROPY_WORDS = ("auto", "auto_half")


def _require(ok: bool, setting: str, value, rule: str, fix: str | None = None) -> None:
    if not ok:
        raise ConfigError(f"{setting} must be {rule}, got {value!r}. Fix: {fix or f'set {setting} to a value {rule}'}.")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _non_finite(value, path: str = "") -> list[str]:
    """The dotted keys under ``value`` that hold NaN or an infinity."""
    if isinstance(value, Mapping):
        return [bad for key, item in value.items() for bad in _non_finite(item, f"{path}{key}.")]
    if isinstance(value, (list, tuple)):
        return [bad for i, item in enumerate(value) for bad in _non_finite(item, f"{path}{i}.")]
    return [path.rstrip(".")] if isinstance(value, float) and not math.isfinite(value) else []


def check_finite(settings: RunConfig) -> None:
    """No setting holds NaN or an infinity."""
    non_finite = _non_finite(dataclasses.asdict(settings))
    if non_finite:
        raise ConfigError(f"{', '.join(non_finite)}: NaN or infinite. Fix: give a finite number.")


def check_counts(settings: RunConfig) -> None:
    """Counts, sizes and intervals are positive (or, where 0 means none, not negative); threads >= 1."""
    for setting, low in POSITIVE_SETTINGS:
        value = operator.attrgetter(setting)(settings)
        _require(value >= low, setting, value, f">= {low}")
    for setting in NON_NEGATIVE_SETTINGS:
        value = operator.attrgetter(setting)(settings)
        _require(value >= 0, setting, value, ">= 0")
    _require(settings.threads is None or settings.threads >= 1, "threads", settings.threads, ">= 1 or null")


DEVICE_PATTERN = re.compile(r"cpu|auto|cuda(:\d+)?")  # the devices the recipe trains on


def check_device(settings: RunConfig) -> None:
    """``device`` names one the recipe trains on: ``cpu``, ``cuda``, ``cuda:N`` or ``auto`` (whether CUDA is
    there is asked once torch loads: :func:`torchrl_esr.train.device.resolve_device`).

    Examples:
        >>> try:
        ...     check_device(RunConfig(device="tpu"))
        ... except ConfigError as error:
        ...     print(error)
        device=tpu: the recipe trains on the CPU or on CUDA. Fix: device=cpu, device=cuda (or cuda:N) or device=auto.
    """
    if not DEVICE_PATTERN.fullmatch(str(settings.device)):
        raise ConfigError(
            f"device={settings.device}: the recipe trains on the CPU or on CUDA. "
            "Fix: device=cpu, device=cuda (or cuda:N) or device=auto."
        )


def check_ranges(values: Mapping, prefix: str) -> None:
    """Each of ``values`` named in :data:`ALGO_RANGES` within its range, ``per_hparams`` sets included.

    Examples:
        >>> try:
        ...     check_ranges({"expectile": 0.7, "per_hparams": {"antmaze": {"expectile": 1.5}}}, "algo.")
        ... except ConfigError as error:
        ...     print(error)
        algo.per_hparams.antmaze.expectile must be in (0, 1), got 1.5. Fix: set algo.per_hparams.antmaze.expectile to a value in (0, 1).
    """  # noqa: E501
    for key, value in values.items():
        if isinstance(value, Mapping):  # per_hparams: every named set must be valid, not only the one in use
            check_ranges(value, f"{prefix}{key}.")
        elif key in ALGO_RANGES and value is not None:  # null: unset where a setting is optional
            rule = ALGO_RANGES[key]
            _require(_is_number(value) and rule.valid(value), f"{prefix}{key}", value, rule.words, rule.fix)


def check_algo(algo: AlgoConfig) -> None:
    """The method's settings in range, and its ``target_entropy`` a word or a number."""
    values = dataclasses.asdict(algo)
    check_ranges(values, "algo.")
    if "target_entropy" in values:
        entropy = values["target_entropy"]
        _require(
            entropy in TARGET_ENTROPY_WORDS or _is_number(entropy),
            "algo.target_entropy",
            entropy,
            "auto (-|A|), auto_half (-|A|/2) or a number",
            "set algo.target_entropy=auto_half (the paper's) or a number such as -3",
        )


def check_network(network: NetworkConfig) -> None:
    """Every layer width is 1 or more."""
    for spec in dataclasses.fields(network):
        widths = getattr(network, spec.name)
        if spec.name.endswith("_cells"):
            _require(
                all(width >= 1 for width in widths),
                f"network.{spec.name}",
                widths,
                "a list of layer widths, each >= 1",
                f"give widths of 1 or more, e.g. network.{spec.name}=[256,256] ([] for no hidden layer)",
            )


def warmup_frames(settings: RunConfig) -> int:
    """The run's warm-up length: ``algo.warmup_frames``, else ``finetune.warmup_frames`` (``null``: 0)."""
    algo, finetune = settings.algo.warmup_frames, settings.finetune.warmup_frames
    return (finetune or 0) if algo is None else algo


def check_finetune(finetune: FinetuneConfig) -> None:
    """Online evaluations fall on collector batches' ends, and updates happen (``utd_ratio`` > 0)."""
    _require(finetune.utd_ratio > 0, "finetune.utd_ratio", finetune.utd_ratio, "> 0")
    if finetune.eval_every % finetune.frames_per_batch:
        raise ConfigError("finetune.eval_every must be a multiple of finetune.frames_per_batch.")


def check_warmup(settings: RunConfig) -> None:
    """A warm-up is whole collector batches, shorter than the online budget, of a policy that was pre-trained."""
    frames, finetune = warmup_frames(settings), settings.finetune
    _require(frames >= 0, "finetune.warmup_frames", frames, ">= 0")
    if frames and (frames % finetune.frames_per_batch or frames >= finetune.frames):
        raise ConfigError(
            f"The warm-up ({frames} frames, algo.warmup_frames or finetune.warmup_frames) must be a multiple of "
            f"finetune.frames_per_batch ({finetune.frames_per_batch}) and below finetune.frames ({finetune.frames}). "
            "Fix: a shorter warm-up, or 0 for none."
        )
    if (
        frames
        and getattr(settings.algo, "reinit_actor", False)
        and not getattr(settings.algo, "policy_expansion", None)
    ):
        raise ConfigError(
            "A warm-up collects with the pre-trained actor, which algo.reinit_actor=true replaces at the switch. "
            "Fix: algo.warmup_frames=0, or keep the actor (or freeze it as pi_0 with algo.policy_expansion=true)."
        )


def check_config(settings: RunConfig) -> None:
    """Stop at start-up on settings that cannot work, as far as the settings alone say (what needs the
    task pair: :mod:`torchrl_esr.train.task_checks`)."""
    check_finite(settings)
    check_counts(settings)
    check_device(settings)
    check_algo(settings.algo)
    check_network(settings.network)
    check_finetune(settings.finetune)
    check_warmup(settings)


def check_seeds(seeds: list[int]) -> None:
    """``seeds=[...]`` lists distinct seeds, one run folder each (``<run folder>/seed=<s>``)."""
    repeated = sorted({seed for seed in seeds if seeds.count(seed) > 1})
    if repeated:
        raise ConfigError(
            f"seeds={list(seeds)} lists seed {repeated[0]} more than once; each seed is one run (one folder). "
            "Fix: list each seed once."
        )


def check_pretrained_file(path: str) -> None:
    """``pretrained=`` names a folder that exists (the recipe asks it of a run that is not resuming, which
    needs its own checkpoints only); whether it fits the run is checked once the learner is built."""
    if not Path(path).is_dir():
        what = "is a file, not a pretrained.pt folder" if Path(path).is_file() else "does not exist"
        raise ConfigError(
            f"pretrained={path} {what}. Fix: point pretrained= at the pretrained.pt folder that a finished "
            "offline phase wrote (<run folder>/pretrained.pt), or drop it to pre-train."
        )
