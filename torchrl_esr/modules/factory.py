"""Build the ESR-O2O networks from an environment's or a dataset's specs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import get_args

import torch
from torch import nn
from torchrl.data import Bounded, Composite, TensorSpec
from torchrl.modules import ProbabilisticActor

from torchrl_esr.choices import EnsembleKind, FeatureKind, HeadKind
from torchrl_esr.modules.activations import FloatMaskReLU
from torchrl_esr.modules.actor import make_actor
from torchrl_esr.modules.features import BasicFeature
from torchrl_esr.modules.successor import QHeadEnsemble, SuccessorFeatureEnsemble

ENSEMBLE_KINDS: tuple[str, ...] = get_args(EnsembleKind)


@dataclass
class ESRNetworks:
    """Everything ESRLoss needs: the actor (``None`` if built critic-only), psi ensemble, Q heads, basic feature."""

    actor: ProbabilisticActor | None
    successor_features: SuccessorFeatureEnsemble
    qvalue: QHeadEnsemble
    feature: BasicFeature
    ensemble: EnsembleKind

    @property
    def head_inputs(self) -> str:
        """``ESRVariant(head_inputs=...)`` for this structure: ``"all"`` for ``all_pairs``, else ``"own"``."""
        return "all" if self.ensemble == "all_pairs" else "own"


def specs_from_dims(
    observation_dim: int, action_dim: int, *, device: torch.device | str = "cpu"
) -> tuple[Composite, Bounded]:
    """Observation and action specs on ``device`` for data without an env (actions in [-1, 1])."""
    observation_spec = Composite(observation=Bounded(-torch.inf, torch.inf, (observation_dim,), device=device))
    return observation_spec, Bounded(-1.0, 1.0, (action_dim,), device=device)


def make_esr_networks(
    observation_spec: TensorSpec,
    action_spec: TensorSpec,
    *,
    num_members: int = 10,
    ensemble: EnsembleKind = "full",
    head: HeadKind = "mlp",
    feature: FeatureKind = "observation",
    sf_cells: Sequence[int] = (256, 256),
    head_cells: Sequence[int] = (256,),
    actor_cells: Sequence[int] = (256, 256),
    sf_layer_norm: bool = True,
    observation_key: str = "observation",
    activation: type[nn.Module] = FloatMaskReLU,
    device: torch.device | str | None = None,
    with_actor: bool = True,
) -> ESRNetworks:
    """Build the actor and ensembles with sizes read from the specs.

    ``with_actor=False`` builds the critic side alone (psi and the Q heads) for a user who keeps their
    own actor, e.g. a TorchRL SAC script's: ``ESRLoss(my_actor, nets.successor_features, nets.qvalue)``.

    Args:
        observation_spec: a ``Composite`` holding ``observation_key`` (e.g. ``env.observation_spec``)
            or the observation's own spec.
        action_spec: the action's bounded spec (e.g. ``env.action_spec``).
        num_members: ``n``, the number of Q heads (and of psi members for ``"full"`` and ``"all_pairs"``).
        ensemble: ``"full"`` (n psi, n heads: ESR-O2O), ``"shared_sr"`` (one psi shared by n heads:
            "w/o ensemble SR"), ``"vanilla"`` (one psi, two heads; pair it with
            ``ESRVariant(target="min")``), ``"all_pairs"`` (n psi, n heads, every head reading every
            psi member: the authors' released code; pair it with ``ESRVariant(head_inputs="all")``,
            which :attr:`ESRNetworks.head_inputs` gives). ``num_members`` is ignored for ``"vanilla"``.
        head: ``"mlp"`` or ``"linear"`` (Q = psi^T w).
        feature: basic feature phi, see :class:`BasicFeature`.
        sf_cells, head_cells, actor_cells: hidden widths of psi, of the Q heads and of the actor.
        sf_layer_norm: LayerNorm after every hidden Linear of psi (the paper: yes; the released
            code: no).
        observation_key: the observation entry the networks read.
        activation: the hidden activation class of every network (e.g. ``nn.Tanh``; default
            :class:`FloatMaskReLU`, a ReLU whose compiled backward is faster).
        device: where the networks (and the actor's action bounds) live; ``None``: torch's default device.
            They are initialised on the CPU (whatever the default device) and moved, so a seed gives the
            same weights on any device.
        with_actor: build the actor (``False``: ``ESRNetworks.actor`` is ``None``).
    """
    if ensemble not in ENSEMBLE_KINDS:
        raise ValueError(f"Unknown ensemble kind {ensemble!r}; choose one of {ENSEMBLE_KINDS}.")
    if num_members < 1:
        raise ValueError(f"num_members must be >= 1, got {num_members}.")
    if isinstance(observation_spec, Composite):
        if observation_key not in observation_spec.keys():
            raise KeyError(
                f"The observation spec has no {observation_key!r} entry (it has {list(observation_spec.keys())}); "
                "flatten the observation into one vector (e.g. torchrl's CatTensors) or pass observation_key."
            )
        observation_spec = observation_spec[observation_key]
    if isinstance(action_spec, Composite):
        action_spec = action_spec["action"]
    observation_dim, action_dim = observation_spec.shape[-1], action_spec.shape[-1]
    num_heads = 2 if ensemble == "vanilla" else num_members
    num_psi = num_heads if ensemble in ("full", "all_pairs") else 1
    basic_feature = BasicFeature(feature)
    feature_dim = basic_feature.dim(observation_dim, action_dim)
    device = torch.get_default_device() if device is None else torch.device(device)
    action_spec = action_spec.to(device)  # the actor's action bounds
    actor = None
    with torch.device("cpu"):  # initialised on the CPU, then moved
        if with_actor:  # built first: a seed gives the same weights with and without the options above
            actor = make_actor(
                observation_dim, action_spec, actor_cells, observation_key=observation_key, activation=activation
            ).to(device)
        successor_features = SuccessorFeatureEnsemble(
            num_psi,
            observation_dim,
            action_dim,
            feature_dim,
            sf_cells,
            in_keys=(observation_key, "action"),
            layer_norm=sf_layer_norm,
            activation=activation,
        )
        qvalue = QHeadEnsemble(num_heads, feature_dim, head, head_cells, activation=activation)
    return ESRNetworks(
        actor=actor,
        successor_features=successor_features.to(device),
        qvalue=qvalue.to(device),
        feature=basic_feature,
        ensemble=ensemble,
    )
