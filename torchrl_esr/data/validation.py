"""Checks a loaded dataset must pass before training: non-empty, sizes, finite values."""

from __future__ import annotations

import warnings

import torch
from tensordict import TensorDict

from torchrl_esr.data.errors import COLLECT_COMMAND, DatasetError

__all__ = ["validate_transitions"]


def _check_size(data: TensorDict, key: str, expected: int | None, source: str) -> None:
    """Raise when the last dimension of ``data[key]`` is not ``expected``."""
    if expected is None:
        return
    got = data[key].shape[-1]
    if got != expected:
        raise DatasetError(
            f"dataset {source} has {key} size {got} but the target environment's {key} "
            f"size is {expected}. Fix: load the dataset collected on this environment "
            f"(or collect one with {COLLECT_COMMAND})."
        )


def _nonfinite_rows(data: TensorDict) -> tuple[torch.Tensor, dict[str, int]]:
    """Rows holding a NaN/Inf in any floating key, and the count of bad values per key."""
    bad = torch.zeros(data.batch_size[0], dtype=torch.bool)  # [N]
    counts = {}
    for key, value in data.items(include_nested=True, leaves_only=True):
        if not value.is_floating_point():
            continue
        nonfinite = ~torch.isfinite(value)  # [N, ...]
        if nonfinite.any():
            name = "/".join(key) if isinstance(key, tuple) else key
            counts[name] = int(nonfinite.sum())
            bad |= nonfinite.reshape(len(value), -1).any(dim=1)
    return bad, counts


def validate_transitions(
    data: TensorDict,
    *,
    source: str,
    expected_obs_dim: int | None = None,
    expected_action_dim: int | None = None,
    drop_invalid: bool = False,
) -> TensorDict:
    """Check TED transitions and return them (without bad rows when ``drop_invalid``).

    Args:
        data: TED transitions, batch ``[N]``.
        source: how the dataset was named by the user, for the messages.
        expected_obs_dim, expected_action_dim: the target environment's sizes.
        drop_invalid: drop the transitions holding NaN/Inf (with a warning) instead of
            raising.

    Raises:
        DatasetError: empty data, wrong sizes, or NaN/Inf values (unless dropped).
    """
    if data.batch_size[0] == 0:
        raise DatasetError(f"dataset {source} holds no transitions. Fix: re-create it ({COLLECT_COMMAND}).")
    _check_size(data, "observation", expected_obs_dim, source)
    _check_size(data, "action", expected_action_dim, source)
    bad, counts = _nonfinite_rows(data)
    if not counts:
        return data
    first = int(torch.nonzero(bad)[0])
    episode = int(data["episode"][first]) if "episode" in data.keys() else None
    summary = (
        f"dataset {source} holds non-finite values (NaN/Inf) in {int(bad.sum())} of "
        f"{len(bad)} transitions ({counts} values per key); the first is at row {first}"
        + (f" (episode {episode})" if episode is not None else "")
    )
    if not drop_invalid:
        raise DatasetError(f"{summary}. Fix: pass drop_invalid=True to drop those transitions.")
    if bad.all():
        raise DatasetError(f"{summary}: every transition is invalid. Fix: re-create the dataset.")
    warnings.warn(f"{summary}; dropping those transitions.", stacklevel=3)
    return data[~bad]
