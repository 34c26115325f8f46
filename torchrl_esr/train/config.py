"""Start-up checks of a run's config: every setting that cannot work stops the run before
anything is written, with a message naming the setting and the fix.

The checks of numbers and names come first and need no torch (a bad setting is reported
within a second or two of the command); those that need the task pair load the envs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

from torchrl_esr.data.names import FINETUNE_MODES, NO_DATASET
from torchrl_esr.errors import ConfigError

if TYPE_CHECKING:
    from torchrl_esr.envs import TaskPair

__all__ = ["POSITIVE_SETTINGS", "check_config", "check_learner", "resolve_finetune_data"]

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

# Method settings (any algo, and their per_hparams sets), by name: (valid, the rule in words).
ALGO_RANGES = {
    "alpha_init": (lambda v: v > 0, "> 0"),
    "bc_coef": (lambda v: v >= 0, ">= 0"),
    "min_q_weight": (lambda v: v >= 0, ">= 0"),
    "optimism_beta": (lambda v: v >= 0, ">= 0"),
    "expectile": (lambda v: 0 < v < 1, "in (0, 1)"),
    "temperature": (lambda v: v > 0, "> 0"),
    "inv_temperature": (lambda v: v >= 0, ">= 0"),  # PEX: 0 chooses between the policies uniformly
    "cql_temperature": (lambda v: v > 0, "> 0"),
    "awac_lambda": (lambda v: v > 0, "> 0"),
    "max_weight": (lambda v: v > 0, "> 0"),
    "alpha": (lambda v: v >= 0, ">= 0"),  # TD3+BC's: 0 is behaviour cloning alone
    "policy_noise": (lambda v: v >= 0, ">= 0"),
    "noise_clip": (lambda v: v >= 0, ">= 0"),
    "exploration_std": (lambda v: v >= 0, ">= 0"),
    "tau_on_start": (lambda v: v >= 0, ">= 0"),  # PROTO's trust-region weight, not a Polyak rate
    "tau_on_end": (lambda v: v >= 0, ">= 0"),
    "tau_on_steps": (lambda v: v >= 0, ">= 0"),
    "policy_delay": (lambda v: v >= 1, ">= 1"),
    "num_random": (lambda v: v >= 1, ">= 1"),
    "subsample": (lambda v: v >= 1, ">= 1"),
    "optimism_updates": (lambda v: v >= 1, ">= 1 or null"),
}
FINETUNE_DATA = ("auto", *FINETUNE_MODES)
TARGET_ENTROPY_WORDS = ("auto", "auto_half")


def _get(cfg: Mapping, dotted: str):
    value = cfg
    for key in dotted.split("."):
        if not isinstance(value, Mapping) or key not in value:
            return None
        value = value[key]
    return value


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


def _check_algo_ranges(settings: Mapping, prefix: str) -> None:
    for key, value in settings.items():
        if isinstance(value, Mapping):  # per_hparams: every named set must be valid, not only the one in use
            _check_algo_ranges(value, f"{prefix}{key}.")
        elif key in ALGO_RANGES and value is not None:  # null: unset where a setting is optional
            valid, rule = ALGO_RANGES[key]
            _require(_is_number(value) and valid(value), f"{prefix}{key}", value, rule)


def check_config(cfg: Mapping) -> TaskPair:
    """Stop at start-up on settings that cannot work; returns the task pair.

    Examples:
        >>> from torchrl_esr.errors import ConfigError
        >>> try:
        ...     check_config({"env": {"name": "reacher"}, "eval": {"episodes": 0}})
        ... except ConfigError as error:
        ...     print(error)
        eval.episodes must be >= 1, got 0. Fix: set eval.episodes to a value >= 1.
    """
    non_finite = _non_finite(cfg)
    if non_finite:
        raise ConfigError(f"{', '.join(non_finite)}: NaN or infinite. Fix: give a finite number.")
    for setting, low in POSITIVE_SETTINGS:
        value = _get(cfg, setting)
        if value is not None:
            _require(_is_number(value) and value >= low, setting, value, f">= {low}")
    for setting in NON_NEGATIVE_SETTINGS:
        value = _get(cfg, setting)
        if value is not None:
            _require(_is_number(value) and value >= 0, setting, value, ">= 0")
    threads = cfg.get("threads")
    _require(threads is None or (_is_number(threads) and threads >= 1), "threads", threads, ">= 1 or null")
    utd = _get(cfg, "finetune.utd_ratio")
    if utd is not None:
        _require(_is_number(utd) and utd > 0, "finetune.utd_ratio", utd, "> 0")

    algo = cfg.get("algo", {})
    if "num_members" in algo:
        _require(algo["num_members"] >= 1, "algo.num_members", algo["num_members"], ">= 1", "network.num_members=<n>")
    if "gamma" in algo:
        _require(0 < algo["gamma"] <= 1, "algo.gamma", algo["gamma"], "in (0, 1]")
    if "tau" in algo:
        _require(0 < algo["tau"] <= 1, "algo.tau", algo["tau"], "in (0, 1]")
    for key, value in algo.items():
        if key == "lr" or key.endswith("_lr"):
            _require(_is_number(value) and value > 0, f"algo.{key}", value, "> 0")
    _check_algo_ranges(algo, "algo.")
    if "target_entropy" in algo:
        entropy = algo["target_entropy"]
        _require(
            entropy in TARGET_ENTROPY_WORDS or _is_number(entropy),
            "algo.target_entropy",
            entropy,
            "auto (-|A|), auto_half (-|A|/2) or a number",
            "set algo.target_entropy=auto_half (the paper's) or a number such as -3",
        )
    if algo.get("finetune_data") is not None:
        _require(
            algo["finetune_data"] in FINETUNE_MODES,
            "algo.finetune_data",
            algo["finetune_data"],
            f"null or one of {', '.join(FINETUNE_MODES)}",
            "set algo.finetune_data=null (the run's finetune.data decides) or one of those",
        )
    for name, widths in (cfg.get("network") or {}).items():
        if name.endswith("_cells"):
            _require(
                all(_is_number(width) and width >= 1 for width in widths),
                f"network.{name}",
                widths,
                "a list of layer widths, each >= 1",
                f"give widths of 1 or more, e.g. network.{name}=[256,256] ([] for no hidden layer)",
            )

    finetune = cfg.get("finetune", {})
    if {"eval_every", "frames_per_batch"} <= set(finetune) and finetune["eval_every"] % finetune["frames_per_batch"]:
        raise ConfigError("finetune.eval_every must be a multiple of finetune.frames_per_batch.")
    if "data" in finetune:
        _require(
            finetune["data"] in FINETUNE_DATA,
            "finetune.data",
            finetune["data"],
            f"one of {', '.join(FINETUNE_DATA)}",
            "set finetune.data=auto (the method's own choice) or online, relabeled or symmetric",
        )

    # What needs the task pair (and so the envs' modules)
    from torchrl_esr.data.collect import project_level
    from torchrl_esr.envs.registry import DMC_FAMILIES, get_task_pair

    pair = get_task_pair(cfg["env"]["name"])
    dataset = cfg.get("dataset") or {}
    if dataset.get("kind") == "project" and not dataset.get("source") and "level" in dataset:
        project_level(pair.family, dataset["level"])  # a typo is refused before any collection
    if "data" in finetune:
        data_mode = resolve_finetune_data(finetune["data"], pair, algo["finetune_data"])
        if data_mode == "relabeled" and pair.family not in DMC_FAMILIES:
            raise ConfigError(
                f"finetune.data=relabeled needs DMC physics states; {pair.family} has none. Use online or symmetric."
            )
    return pair


def check_learner(cfg: Mapping, *, pretrains: bool) -> None:
    """What the learner needs: a learner that pre-trains needs pre-training steps or a
    ``pretrained=`` agent, and offline data (as does one that mixes them into fine-tuning)."""
    algo = cfg["algo"]["name"]
    if pretrains and cfg["pretrain"]["steps"] == 0 and not cfg.get("pretrained"):
        raise ConfigError(
            f"pretrain.steps=0 skips pre-training, but algo={algo} learns offline first. "
            "Fix: set pretrain.steps > 0, or pass pretrained=<path to a pretrained.pt> to fine-tune a "
            "pre-trained agent."
        )
    if cfg["dataset"]["kind"] == NO_DATASET:
        from torchrl_esr.envs import get_task_pair

        pair = get_task_pair(cfg["env"]["name"])
        finetune_data = resolve_finetune_data(cfg["finetune"]["data"], pair, cfg["algo"]["finetune_data"])
        if pretrains or finetune_data != "online":
            use = "pre-trains on M_i's data" if pretrains else f"fine-tunes on finetune.data={finetune_data}"
            raise ConfigError(
                f"dataset=none gives no offline data, but algo={algo} {use}. Fix: choose a dataset "
                "(dataset=project, the default, or dataset=minari|d4rl|utds dataset.source=...); "
                "dataset=none is for methods that learn from scratch (algo=sac)."
            )


def resolve_finetune_data(mode: str, pair: TaskPair, algo_default: str | None = None) -> str:
    """``auto``: the algorithm's own choice (``algo.finetune_data``) if it has one, else
    ``online`` when the reward changes and ``symmetric`` when it does not (AntMaze)."""
    if mode != "auto":
        return mode
    if algo_default:
        return algo_default
    return "online" if pair.reward_changes else "symmetric"
