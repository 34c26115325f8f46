"""The recipe's config, typed: one dataclass per section, a docstring under every field.

The yaml files under ``recipes/config/`` stay the override surface; these classes are the
schema they are merged onto (registered in Hydra's ConfigStore when this module is
imported), so a misspelt key or a value of the wrong type stops the run at start-up with
Hydra's message naming the key. A setting with a fixed set of choices is an :class:`~enum.Enum`
of :mod:`~torchrl_esr.config.choices`, so a value outside them stops the run with Hydra's message
naming the key and the valid values. Each field is defined once, here: its type, its default (most are
``MISSING``: their values live in the yaml files), its one-line doc (the docstring under it,
:func:`setting_docs`) and its roles (:func:`~torchrl_esr.config.roles.setting`: which phase reads it,
whether it is part of a pre-training's identity, whether a resumed run may change it, whether it was
added after runs were stored). The lists that sort settings are derived from those roles
(:func:`resumable_settings`, :func:`added_settings`, :func:`online_algo_settings`,
:func:`refit_algo_settings`, :func:`not_pretraining_settings`).

The recipe hands the package these classes, not dicts (:func:`run_settings`); the plain form of a
config (:func:`plain_config`, what ``config.yaml`` stores) holds each choice as its name.

The ``algo`` group follows Hydra's config-group schema pattern: :class:`AlgoConfig` holds
what every method has, one subclass per method family adds its own settings, and each is
stored as ``algo_<name>_schema`` (:data:`ALGO_SCHEMAS`) and named in the defaults of
``recipes/config/algo/<name>.yaml`` (``/algo_<name>_schema@_here_``): first, or after the parent
config whose schema it extends (values and sources in ``docs/settings.md``). The schemas sit at
the top of the ConfigStore, not in the ``algo`` group, so ``--help`` lists only the methods as
``algo`` options.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, ClassVar, get_type_hints

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from torchrl_esr.config.choices import (
    DatasetKind,
    Ensemble,
    ExtraLogger,
    Feature,
    FinetuneData,
    FinetuneMode,
    Head,
    NextFeatures,
    PretrainedNormalization,
    Target,
    TermReduction,
)
from torchrl_esr.config.docs import field_docs
from torchrl_esr.config.roles import Part, Phase, roles, setting

__all__ = [
    "ALGO_SCHEMAS",
    "AlgoConfig",
    "RunConfig",
    "added_settings",
    "algo_schema",
    "not_pretraining_settings",
    "online_algo_settings",
    "plain_config",
    "refit_algo_settings",
    "register_configs",
    "resumable_settings",
    "run_settings",
    "setting_docs",
]


@dataclass
class EnvConfig:
    """A task pair (``recipes/config/env/<pair>.yaml``)."""

    name: str = MISSING
    """the pair's key in ``torchrl_esr.envs.TASK_PAIRS``"""
    backup_entropy: bool = MISSING
    """whether the TD targets carry the entropy term (off on AntMaze, as in RLPD)"""
    bc_coef: float = MISSING
    """behaviour-cloning weight of ESR's offline actor loss (AntMaze: 2.5)"""
    reward_shift: float = MISSING
    """added to every training reward (AntMaze learners use r - 1); evaluation reports the env's reward"""
    hparams: str = MISSING
    """which published settings the baselines use: ``locomotion`` or ``antmaze``"""


@dataclass
class AlgoConfig:
    """An algorithm (``recipes/config/algo/<name>.yaml``): what every method has or may set."""

    pretrains: ClassVar[bool] = True
    """whether the method learns offline on M_i before fine-tuning (``False``: from scratch on M_j); not a
    setting but the method's nature, read by the start-up checks and by its learner's ``pretrains``"""
    name: str = setting(phase=Phase.run)
    """the method's name in run folders, loggers and ``paper_budget``"""
    agent: str | None = setting(None, added=True)
    """the learner's key in ``torchrl_esr.train.registry.AGENTS``; ``null``: ``name``"""
    finetune_data: FinetuneMode | None = setting(None, phase=Phase.online, added=True)
    """what ``finetune.data=auto`` samples: ``online``, ``relabeled`` or ``symmetric``; ``null``: the pair's default"""
    random_frames: int | None = setting(None, phase=Phase.online, added=True)
    """uniformly random actions for the first online env steps; ``null``: ``finetune.random_frames``"""
    warmup_frames: int | None = setting(None, phase=Phase.online, added=True)
    """online frames collected by the pre-trained policy before the first update (WSRL's warm-up);
    ``null``: ``finetune.warmup_frames``"""
    warmup_per_scale: dict[str, int] | None = setting(None, phase=Phase.online, added=True)
    """``warmup_frames`` per ``scale_name``, for a method whose warm-up length follows the budget"""
    lr: float = setting(refit=True)
    """Adam learning rate of all networks"""
    tau: float = MISSING
    """Polyak rate of the target networks"""
    gamma: float = MISSING
    """discount factor"""


@dataclass
class ESRConfig(AlgoConfig):
    """ESR-O2O and its variants (``algo/esr*.yaml``; docs/method.md section 2).

    A field with a ``part`` reaches that part of the learner under its own name (``ESRAgent.from_settings``,
    :func:`~torchrl_esr.config.roles.handed_to`).
    """

    num_members: int = setting(part=Part.networks)
    """ensemble size n: psi members and Q heads (``network.num_members`` unless an ablation fixes it)"""
    ensemble: Ensemble = setting(part=Part.networks)
    """``full`` (n psi, a head on each), ``shared_sr`` (one psi, n heads), ``vanilla`` (one psi, two heads)
    or ``all_pairs`` (every head reads every psi)"""
    head: Head = setting(part=Part.networks)
    """Q head on psi: ``mlp`` or ``linear`` (Q = psi^T w)"""
    head_layers: int | None = None
    """hidden layers of each Q head, each as wide as ``network.head_cells[0]``; ``null``: ``network.head_cells``"""
    sf_layer_norm: bool = setting(part=Part.networks)
    """LayerNorm after every hidden Linear of psi"""
    feature: Feature = setting(part=Part.networks)
    """the basic feature phi: ``observation``, ``next_observation`` or ``observation_action``"""
    target: Target = setting(part=Part.variant)
    """``independent`` (member k bootstraps from its own target) or ``min`` (from the minimum over target heads)"""
    next_features_for_q: NextFeatures = setting(part=Part.variant)
    """psi(s', a') of the Q target from ``target`` (psi_bar) or ``online`` (psi)"""
    term_reduction: TermReduction = setting(part=Part.variant)
    """``sum`` or ``mean`` over members, heads and vector entries of a sample's loss"""
    backup_entropy: bool = setting(part=Part.loss)
    """whether the TD targets carry the entropy term"""
    sr_grad_from_q: bool = setting(part=Part.loss)
    """whether the Q loss also trains psi (``false``: it sees psi detached)"""
    bc_coef: float = setting(part=Part.loss)
    """behaviour-cloning weight of the offline actor loss (off online)"""
    alpha_init: float = setting(part=Part.loss)
    """initial entropy temperature alpha"""
    fixed_alpha: bool = setting(part=Part.loss)
    """keep alpha at ``alpha_init`` instead of tuning it"""
    target_entropy: Any = MISSING
    """``auto_half`` (-|A|/2), ``auto`` (-|A|) or a number"""
    sequential_updates: bool = MISSING
    """step psi, then Q, then actor and alpha, each on the updated networks; ``false``: one step on the losses' sum"""
    carry_optimizer_state: bool = setting(part=Part.switch)
    """keep the Adam moments at the switch to fine-tuning"""
    reset_alpha: bool = setting(False, phase=Phase.online, added=True, part=Part.switch)
    """set alpha back to ``alpha_init`` when fine-tuning starts"""
    reinit_actor: bool = setting(False, phase=Phase.online, added=True, part=Part.switch)
    """a fresh actor at the switch (psi kept)"""
    reinit_qvalue: bool = setting(False, phase=Phase.online, added=True, part=Part.switch)
    """fresh Q heads (and their targets) at the switch (psi kept)"""
    optimism_beta: float = setting(0.0, phase=Phase.online, added=True)
    """beta_0 > 0: online, the actor maximises mean_k Q_k + beta_t std_k Q_k (0: min_k Q_k)"""
    optimism_updates: int | None = setting(None, phase=Phase.online, added=True)
    """online updates over which beta_t anneals linearly to 0; ``null``: beta_t stays ``optimism_beta``"""
    finetune_sr: bool = setting(False, phase=Phase.online, added=True, part=Part.switch)
    """keep training psi online instead of freezing it at the switch (the paper freezes it)"""
    policy_expansion: bool | None = setting(None, phase=Phase.online, added=True)
    """at the switch the actor is frozen as pi_0 beside a new pi_1, acting by a softmax over the Q heads'
    values of their actions (PEX's policy set, docs/method.md section 2.11); ``null``: off"""
    expansion_inv_temperature: float | None = setting(None, phase=Phase.online, added=True)
    """softmax inverse temperature of the policy-expansion choice (PEX's ``inv_temperature``, 10)"""


@dataclass
class SACConfig(AlgoConfig):
    """SAC from scratch on M_j (``algo/sac.yaml``)."""

    pretrains = False  # AlgoConfig.pretrains: SAC and RLPD (its subclass) have no offline phase
    alpha_init: float = MISSING
    """initial entropy temperature alpha (tuned)"""
    target_entropy: Any = MISSING
    """``auto_half`` (-|A|/2), ``auto`` (-|A|) or a number"""


@dataclass
class RLPDConfig(SACConfig):
    """RLPD: SAC with an ensemble of LayerNorm critics (``algo/rlpd.yaml``)."""

    num_members: int = MISSING
    """critics in the ensemble"""
    subsample: int = MISSING
    """target critics sampled per update, whose minimum is the TD target"""


@dataclass
class IQLHparams:
    """IQL's published settings for one ``env.hparams`` family."""

    expectile: float = MISSING
    """expectile of the value loss"""
    temperature: float = MISSING
    """inverse temperature beta of the AWR actor"""


@dataclass
class IQLConfig(AlgoConfig):
    """IQL (``algo/iql.yaml``), also the pre-training of PEX and PROTO."""

    expectile: float = MISSING
    """expectile of the value loss (from ``per_hparams``)"""
    temperature: float = MISSING
    """inverse temperature beta of the AWR actor (from ``per_hparams``)"""
    per_hparams: dict[str, IQLHparams] = MISSING
    """expectile and temperature per ``env.hparams`` (``locomotion``, ``antmaze``)"""


@dataclass
class PEXConfig(IQLConfig):
    """PEX: offline IQL, online a frozen pi_0 and a new pi_1 (``algo/pex.yaml``)."""

    inv_temperature: float = MISSING
    """softmax inverse temperature of the choice between pi_0's and pi_1's action"""


@dataclass
class PROTOConfig(IQLConfig):
    """PROTO: IQL pre-training, SAC fine-tuning with an annealed trust region (``algo/proto.yaml``)."""

    tau_on_start: float = MISSING
    """trust-region weight tau_on at the switch"""
    tau_on_end: float = MISSING
    """the floor tau_on decays to"""
    tau_on_steps: int = MISSING
    """online updates over which tau_on decays linearly to the floor"""
    alpha_init: float = MISSING
    """initial SAC temperature alpha of the online phase (tuned)"""
    target_entropy: Any = MISSING
    """``auto_half`` (-|A|/2), ``auto`` (-|A|) or a number"""


@dataclass
class CQLConfig(AlgoConfig):
    """CQL and Cal-QL (``algo/cql.yaml``, ``algo/calql.yaml``), also Off2On's pre-training."""

    min_q_weight: float = MISSING
    """conservative weight alpha"""
    num_random: int = MISSING
    """sampled actions per state in the log-sum-exp"""
    cql_temperature: float = MISSING
    """log-sum-exp temperature"""
    backup_entropy: bool = MISSING
    """whether the TD backup carries the entropy term (``false``: a deterministic backup)"""
    target_entropy: Any = MISSING
    """``auto_half`` (-|A|/2), ``auto`` (-|A|) or a number"""


@dataclass
class Off2OnConfig(CQLConfig):
    """Off2On: an ensemble of CQL-pre-trained members, SAC fine-tuning, balanced replay (``algo/off2on.yaml``)."""

    num_members: int = MISSING
    """N: (actor, Q1, Q2) members"""
    temperature: float = MISSING
    """T of the balanced-replay priorities w^(1/T)"""
    alpha_init: float = MISSING
    """initial SAC temperature alpha of the online phase (tuned)"""


@dataclass
class WSRLConfig(CQLConfig):
    """WSRL: Cal-QL pre-training on a LayerNorm critic ensemble, a warm-up, then online-only SAC at a high
    critic UTD (``algo/wsrl.yaml``; docs/method.md section 5)."""

    num_members: int = MISSING
    """critics in the ensemble"""
    subsample: int = MISSING
    """target critics sampled per update, whose minimum is the TD target"""
    critic_updates: int = MISSING
    """critic updates per actor update online (WSRL's UTD of the critic relative to the actor's)"""
    alpha_init: float = MISSING
    """initial entropy temperature alpha (tuned)"""


@dataclass
class TD3BCConfig(AlgoConfig):
    """TD3+BC (``algo/td3bc.yaml``)."""

    alpha: float = MISSING
    """behaviour-cloning weight: lambda = alpha / mean|Q|"""
    policy_noise: float = MISSING
    """std of the target policy smoothing noise"""
    noise_clip: float = MISSING
    """clip of that noise"""
    policy_delay: int = MISSING
    """critic updates per actor and target update"""
    exploration_std: float = MISSING
    """std of the Gaussian action noise online"""


@dataclass
class AWACHparams:
    """AWAC's published setting for one ``env.hparams`` family."""

    awac_lambda: float = MISSING
    """temperature lambda of exp(A / lambda)"""


@dataclass
class AWACConfig(AlgoConfig):
    """AWAC (``algo/awac.yaml``)."""

    awac_lambda: float = MISSING
    """temperature lambda of exp(A / lambda) (from ``per_hparams``)"""
    per_hparams: dict[str, AWACHparams] = MISSING
    """lambda per ``env.hparams`` (``locomotion``, ``antmaze``)"""
    max_weight: float = MISSING
    """clamp of exp(A / lambda)"""


# algo/<name>.yaml -> its schema, stored as ``algo_<name>_schema``.
ALGO_SCHEMAS: dict[str, type[AlgoConfig]] = {
    "esr": ESRConfig,
    "sac": SACConfig,
    "rlpd": RLPDConfig,
    "iql": IQLConfig,
    "pex": PEXConfig,
    "proto": PROTOConfig,
    "cql": CQLConfig,
    "off2on": Off2OnConfig,
    "td3bc": TD3BCConfig,
    "awac": AWACConfig,
    "wsrl": WSRLConfig,
}


@dataclass
class NetworkConfig:
    """Network sizes (set by the scale)."""

    num_members: int = MISSING
    """ensemble size n of the ensemble methods (psi members and Q heads)"""
    sf_cells: list[int] = MISSING
    """hidden widths of each successor-feature member psi_k"""
    head_cells: list[int] = MISSING
    """hidden widths of each Q head on psi"""
    actor_cells: list[int] = MISSING
    """hidden widths of the actor"""
    critic_cells: list[int] = MISSING
    """hidden widths of the baselines' Q and value networks"""


@dataclass
class DatasetConfig:
    """The offline dataset of M_i (``recipes/config/dataset/``)."""

    kind: DatasetKind = MISSING
    """``project`` (collected by this project), ``utds``, ``d4rl``, ``minari``, or ``none`` (no offline data:
    a method learning from scratch)"""
    namespace: str = MISSING
    """Minari namespace of project datasets (one per scale, so budgets never mix)"""
    level: str = MISSING
    """data level: ``medium``, ``medium-replay``, ``expert``, ``replay`` (DMC) or ``scripted`` (Meta-World)"""
    source: str | None = None
    """a Minari id, a UTDS folder or a D4RL ``.hdf5`` file; ``null``: the project dataset's id"""
    root: str | None = None
    """Minari datasets folder; ``null``: ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``"""
    collect_if_missing: bool = MISSING
    """collect a missing project dataset (one job of a grid collects, the others wait)"""
    collect_frames: int = MISSING
    """TD3 frames of a collection run"""
    collect_seed: int = MISSING
    """seed of the collection run, independent of the run seed"""
    drop_invalid: bool = MISSING
    """drop NaN/Inf transitions with a warning instead of stopping"""
    collect: dict[str, Any] = field(default_factory=dict)
    """extra arguments of ``torchrl_esr.data.collect.collect_levels`` (``td3``: TD3 settings)"""


@dataclass
class PretrainConfig:
    """Offline pre-training on M_i."""

    steps: int = MISSING
    """gradient steps"""
    batch_size: int = MISSING
    """transitions per gradient step"""
    eval_every: int = MISSING
    """gradient steps between evaluations on M_i"""
    log_every: int = MISSING
    """gradient steps between loss logs"""
    checkpoint_every: int = MISSING
    """gradient steps between checkpoints"""


@dataclass
class FinetuneConfig:
    """Online fine-tuning on M_j."""

    data: FinetuneData = MISSING
    """what fine-tuning samples: ``auto``, ``online``, ``relabeled`` or ``symmetric`` (50/50 offline/online)"""
    frames: int = MISSING
    """online budget in env steps"""
    frames_per_batch: int = MISSING
    """env steps collected between update rounds"""
    segment_episodes: int = MISSING
    """episodes per collector segment, at least; rounded up to whole collector batches where the episode
    length asks for it (AntMaze umaze's 700 steps, Jaco's 250); checkpoints fall at segment ends"""
    utd_ratio: float = MISSING
    """gradient updates per collected env step (update-to-data ratio)"""
    random_frames: int = MISSING
    """uniformly random actions for the first env steps (an algorithm's ``random_frames`` wins)"""
    warmup_frames: int | None = setting(0, phase=Phase.online, added=True)
    """online frames collected by the pre-trained policy before the first update (WSRL's warm-up;
    an algorithm's ``warmup_frames`` wins); ``null`` or 0: none"""
    batch_size: int = MISSING
    """transitions per gradient step, also the online transitions needed before the first update"""
    buffer_size: int = MISSING
    """capacity of the online replay buffer"""
    eval_every: int = MISSING
    """env steps between evaluations on M_j"""
    eval_at_switch: bool = setting(False, phase=Phase.online, added=True)
    """also evaluate on M_j at frame 0, right after the switch: the pre-trained agent's zero-shot score"""


@dataclass
class EvalConfig:
    """Evaluation episodes (deterministic policy, fresh seeded env)."""

    episodes: int = MISSING
    """episodes per evaluation"""


@dataclass
class LoggerConfig:
    """Loggers besides the CSV metrics every run writes."""

    extra: ExtraLogger | None = None
    """also log to ``tensorboard`` or ``wandb``"""
    project: str = MISSING
    """W&B project"""
    group: str | None = None
    """W&B group; ``null``: the env pair"""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """passed to that logger"""


@dataclass
class RunConfig:
    """``python recipes/esr_o2o.py``: one offline -> online run, or a grid of them with ``-m``."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """the task pair"""
    algo: AlgoConfig = MISSING
    """the method's settings (``recipes/config/algo/<name>.yaml``, a subclass of :class:`AlgoConfig`)"""
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    """the offline data of M_i"""
    network: NetworkConfig = field(default_factory=NetworkConfig)
    """network sizes"""
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    """offline phase"""
    finetune: FinetuneConfig = setting(default_factory=FinetuneConfig, phase=Phase.online)
    """online phase"""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """evaluations"""
    logger: LoggerConfig = setting(default_factory=LoggerConfig, phase=Phase.run, resumable=True)
    """extra loggers"""
    scale_name: str = MISSING
    """the budget preset: ``demo``, ``small`` or ``paper``"""
    paper_budget: dict[str, Any] | None = None
    """paper scale only: offline budgets per algorithm (``scale/paper.yaml``)"""
    seed: int = MISSING
    """the run seed (networks, sampling, collection of online data)"""
    seeds: list[int] | None = setting(None, phase=Phase.run, resumable=True)
    """train these seeds in one process (``seeds=[0,1,2]``): one ordinary run per seed, in ``<run folder>/seed=<s>``,
    their ESR updates fused into one call (``docs/speed.md``); ``null``: the one run of ``seed``"""
    device: str = setting(MISSING, resumable=True)
    """where the learner trains: ``cpu``, ``cuda`` (``cuda:N``) or ``auto`` (CUDA if there, else CPU); the
    envs stay on the CPU; a run resumes on another device"""
    threads: int | None = setting(None, phase=Phase.run, resumable=True)
    """intra-op threads; ``null``: the launcher's CPUs per task, else PyTorch's default"""
    compile: bool = MISSING
    """``torch.compile`` the gradient step"""
    progress: bool = setting(phase=Phase.run, resumable=True)
    """tqdm progress bars"""
    run_dir: str = setting(phase=Phase.run, resumable=True)
    """the run folder of a single run (a grid uses its sweep folder)"""
    resume: Any = setting(None, phase=Phase.run, resumable=True)
    """``false``, ``true`` or ``auto``; ``null``: ``auto`` in a grid, ``false`` otherwise"""
    pretrained: str | None = None
    """a ``pretrained.pt`` to fine-tune from instead of pre-training"""
    pretrained_normalization: PretrainedNormalization = MISSING
    """``dataset``: the pre-training must come from this dataset; ``saved``: use its saved statistics"""
    shared_pretraining: str | None = setting(None, phase=Phase.run, resumable=True)
    """a folder where runs that pre-train alike (differing only from the switch on) share one
    pre-training (:mod:`torchrl_esr.runs.shared_pretraining`); ``null``: each run pre-trains"""
    experiment_name: str = setting(phase=Phase.run, resumable=True)
    """a grid's folder under ``multirun/``"""
    algo_schema: str | None = setting(None, phase=Phase.run, resumable=True)
    """the key in :data:`ALGO_SCHEMAS` of ``algo``'s schema, stored by :func:`plain_config`; ``null``: a run stored
    before it was, whose schema is found from its keys"""


def plain_config(cfg: DictConfig) -> dict:
    """A composed config as plain values (``config.yaml``'s form): interpolations resolved, each choice its name,
    and ``algo_schema`` naming the ``algo`` section's schema, so a resumed run's is read, not guessed."""
    config = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    algo_type = OmegaConf.get_type(cfg, "algo")
    named = [name for name, schema in ALGO_SCHEMAS.items() if schema is algo_type]
    return {**config, "algo_schema": named[0]} if named else config


def algo_schema(algo: Mapping, name: str | None = None) -> type[AlgoConfig]:
    """The schema of a plain ``algo`` section: :data:`ALGO_SCHEMAS`'s ``name`` (``algo_schema`` of a stored
    config); without one (a run stored before configs named it), of the schemas whose fields hold all its
    keys, the one with the fewest (a config saved before an optional key existed lacks it).

    Examples:
        >>> algo_schema({"name": "sac", "lr": 3e-4, "tau": 0.005, "gamma": 0.99, "alpha_init": 1.0,
        ...              "target_entropy": "auto_half"}).__name__
        'SACConfig'
        >>> algo_schema({"name": "esr_n4"}, "esr").__name__
        'ESRConfig'
    """
    if name is not None:
        return ALGO_SCHEMAS[name]
    fitting = [schema for schema in ALGO_SCHEMAS.values() if set(algo) <= {f.name for f in fields(schema)}]
    if not fitting:
        raise ValueError(f"no algo schema has all the keys {sorted(algo)}")
    return min(fitting, key=lambda schema: len(fields(schema)))


def run_settings(config: Mapping) -> RunConfig:
    """The typed settings of a plain config (as :func:`plain_config` makes it and a resumed run reads it):
    a :class:`RunConfig` whose ``algo`` is an instance of the method's :class:`AlgoConfig` subclass. A
    setting added since the config was stored takes its default (the value that behaves as its absence did)."""
    typed = OmegaConf.structured(RunConfig)
    typed.algo = OmegaConf.structured(algo_schema(config["algo"], config.get("algo_schema")))
    return OmegaConf.to_object(OmegaConf.merge(typed, config))


def _sections(schema: type) -> dict[str, type]:
    """The fields of ``schema`` that are sections (dataclasses), by name; ``algo``'s is :class:`AlgoConfig`."""
    hints = get_type_hints(schema)
    return {f.name: hints[f.name] for f in fields(schema) if is_dataclass(hints[f.name])}


def _algo_fields() -> list:
    """Every field of every algo schema (a name shared by two schemas must have the same roles, tested)."""
    return [f for schema in ALGO_SCHEMAS.values() for f in fields(schema)]


def resumable_settings() -> frozenset[str]:
    """The top-level settings a resumed run may change: a moved folder resumes, and a finished run copied
    into another grid's folder counts there when only the grid's name differs."""
    return frozenset(f.name for f in fields(RunConfig) if roles(f).resumable)


def added_settings() -> dict[str, Any]:
    """``section.key`` -> default of every setting added after runs were stored: a run whose stored config
    lacks one compares equal to a config holding that value (:func:`~torchrl_esr.runs.run_dir.config_differences`)."""
    sections = {**_sections(RunConfig), "algo": None}
    added = {}
    for section, schema in sections.items():
        for f in _algo_fields() if schema is None else fields(schema):
            if roles(f).added:
                added[f"{section}.{f.name}"] = f.default
    return added


def online_algo_settings() -> frozenset[str]:
    """The algo settings that are no part of a pre-training's identity (they act from the switch on, or
    only label the run)."""
    return frozenset(f.name for f in _algo_fields() if not roles(f).pretraining)


def refit_algo_settings() -> frozenset[str]:
    """The algo settings of a pre-training that a fine-tuning from its ``pretrained.pt`` may change."""
    return frozenset(f.name for f in _algo_fields() if roles(f).refit)


def not_pretraining_settings() -> frozenset[str]:
    """The top-level settings that do not shape pre-training (the online phase, bookkeeping)."""
    return frozenset(f.name for f in fields(RunConfig) if not roles(f).pretraining)


def setting_docs(schema: type = RunConfig, *, algo: type[AlgoConfig] = AlgoConfig) -> dict[str, str]:
    """``key`` -> the one-line doc of every setting of ``schema`` (the docstring under its field, its lines
    joined), sections' settings as ``section.key`` (``algo``'s from the ``algo`` schema): what ``--help`` shows.

    Examples:
        >>> setting_docs(ESRConfig)["finetune_sr"]
        'keep training psi online instead of freezing it at the switch (the paper freezes it)'
        >>> setting_docs()["finetune.utd_ratio"]
        'gradient updates per collected env step (update-to-data ratio)'
    """
    docs = field_docs(schema)  # the one reader of the docstrings under the fields (config/docs.py)
    out = {}
    for f in fields(schema):
        section = algo if f.name == "algo" else _sections(schema).get(f.name)
        out[f.name] = docs.get(f.name, "")
        if section is not None:
            out.update({f"{f.name}.{key}": doc for key, doc in setting_docs(section).items()})
    return out


def register_configs() -> None:
    """Store the schemas in Hydra's ConfigStore: ``esr_o2o_schema`` (the recipe's first default)
    and ``algo_<name>_schema`` of :data:`ALGO_SCHEMAS` (a default of ``algo/<name>.yaml``).

    Done when :mod:`torchrl_esr.config` is imported, so composing the recipe's config with
    Hydra's compose API works as soon as the package is.
    """
    store = ConfigStore.instance()
    store.store(name="esr_o2o_schema", node=RunConfig)
    for name, schema in ALGO_SCHEMAS.items():
        store.store(name=f"algo_{name}_schema", node=schema)


register_configs()
