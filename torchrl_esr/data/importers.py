"""Importers for the two published dataset layouts: UTDS/ExORL episode folders and D4RL hdf5.

Both return TED transitions (:mod:`torchrl_esr.data.ted`).
"""

from __future__ import annotations

import os
import re
import zipfile
from pathlib import Path

import numpy as np
from tensordict import TensorDict

from torchrl_esr.data.errors import ACCEPTED_LAYOUTS, COLLECT_COMMAND, DatasetError
from torchrl_esr.data.minari_io import open_hdf5
from torchrl_esr.data.ted import make_transitions

__all__ = ["D4RL_ACTION_CLIP", "find_utds_episodes", "import_d4rl_hdf5", "import_utds"]

_EPISODE_FILE = re.compile(r"episode_(\d+)_(\d+)\.npz$")
_UTDS_KEYS = ("observation", "action", "reward", "discount")
D4RL_ACTION_CLIP = 1.0 - 1e-5  # as in IQL/CORL: keeps atanh(action) finite


def find_utds_episodes(folder: str | os.PathLike) -> list[tuple[int, int, Path]]:
    """``(index, length, file)`` of the episode files of a UTDS folder, sorted by index.

    The files are looked for in ``folder`` and, when it has none, in ``folder/data``
    (the ``<task>-td3-<level>/data/`` layout).
    """
    folder = Path(folder)
    for candidate in (folder, folder / "data"):
        found = []
        for path in candidate.glob("episode_*.npz"):
            match = _EPISODE_FILE.search(path.name)
            if match:
                found.append((int(match.group(1)), int(match.group(2)), path))
        if found:
            return sorted(found)
    return []


def _has_physics(path: Path) -> bool:
    """Whether a UTDS episode file stores the ``physics`` state."""
    try:
        with np.load(path) as npz:
            return "physics" in npz.files
    except (zipfile.BadZipFile, EOFError, OSError, ValueError):
        return False  # _load_npz reports the corrupt file


def _load_npz(path: Path, length: int, with_physics: bool) -> dict[str, np.ndarray]:
    """Arrays of one UTDS episode file, checked against the length in its name."""
    keys = _UTDS_KEYS + (("physics",) if with_physics else ())
    try:
        with np.load(path) as npz:
            missing = [k for k in keys if k not in npz.files]
            if missing:
                raise DatasetError(
                    f"{path} lacks the keys {missing} (it has {npz.files}); a UTDS episode "
                    f"holds {list(keys)}. Fix: re-export it, or pass with_physics=False "
                    "if only 'physics' is missing."
                )
            arrays = {k: npz[k] for k in keys}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as err:
        raise DatasetError(
            f"cannot read {path}: the npz file is corrupt or truncated ({err}). Fix: copy it again or delete it."
        ) from err
    rows = {k: len(v) for k, v in arrays.items()}
    if any(r != length + 1 for r in rows.values()):
        raise DatasetError(
            f"{path} is truncated: its name says {length} steps ({length + 1} rows with the "
            f"dummy first row) but it holds {rows}. Fix: copy the file again or delete it."
        )
    if length == 0:
        raise DatasetError(f"{path} holds an empty episode (0 steps). Fix: delete it.")
    return arrays


def import_utds(folder: str | os.PathLike, *, with_physics: bool | None = None) -> TensorDict:
    """Import a UTDS/ExORL episode folder as TED transitions.

    Each ``episode_<idx:06d>_<len>.npz`` holds ``len + 1`` rows of ``observation``,
    ``action``, ``reward``, ``discount`` and ``physics``; row 0 is a dummy first step
    (the reset observation with a zero action and reward). Transition ``t = 1..len``
    is ``(observation[t-1], action[t], reward[t], observation[t])`` with
    ``terminated = discount[t] == 0``; the last transition of an episode that did not
    terminate is marked ``truncated`` (the time limit). ``physics[t-1]`` and
    ``physics[t]`` become ``physics`` and ``("next", "physics")``; ``episode`` is
    ``idx``. ``with_physics=None`` keeps ``physics`` when the first file has it.

    Raises:
        DatasetError: no episode files, or a corrupt, truncated or incomplete file.
    """
    episodes = find_utds_episodes(folder)
    if not episodes:
        raise DatasetError(
            f"no UTDS episode files (episode_<idx:06d>_<len>.npz) in {folder} or "
            f"{Path(folder) / 'data'}. Accepted layouts:\n{ACCEPTED_LAYOUTS}\n"
            f"Fix: point at the folder of one dataset, or collect one with {COLLECT_COMMAND}."
        )
    if with_physics is None:
        with_physics = _has_physics(episodes[0][2])
    parts = {k: [] for k in ("obs", "next_obs", "action", "reward", "terminated", "truncated", "episode")}
    parts.update(physics=[], next_physics=[])
    for idx, length, path in episodes:
        ep = _load_npz(path, length, with_physics)
        terminated = ep["discount"][1:].reshape(-1) == 0  # [len]
        truncated = np.zeros(length, dtype=bool)
        truncated[-1] = not terminated[-1]
        parts["obs"].append(ep["observation"][:-1])
        parts["next_obs"].append(ep["observation"][1:])
        parts["action"].append(ep["action"][1:])
        parts["reward"].append(ep["reward"][1:].reshape(-1))
        parts["terminated"].append(terminated)
        parts["truncated"].append(truncated)
        parts["episode"].append(np.full(length, idx))
        if with_physics:
            parts["physics"].append(ep["physics"][:-1])
            parts["next_physics"].append(ep["physics"][1:])
    cat = {k: np.concatenate(v) if v else None for k, v in parts.items()}
    return make_transitions(
        observation=cat["obs"],
        action=cat["action"],
        reward=cat["reward"],
        next_observation=cat["next_obs"],
        terminated=cat["terminated"],
        truncated=cat["truncated"],
        episode=cat["episode"],
        physics=cat["physics"],
        next_physics=cat["next_physics"],
    )


def import_d4rl_hdf5(path: str | os.PathLike) -> TensorDict:
    """Import a D4RL hdf5 file (e.g. ``antmaze-umaze-v2.hdf5``) as TED transitions.

    Rows ``observations``, ``actions``, ``rewards``, ``terminals``, ``timeouts`` are one
    flat stream of episodes. Actions are clipped to ``+-(1 - 1e-5)``. The next
    observation of row ``i`` is ``next_observations[i]`` when the file has that key;
    otherwise it is ``observations[i + 1]``, which belongs to the next episode after a
    timeout, so, as D4RL's ``qlearning_dataset`` does, rows with ``timeouts[i]`` (and the
    very last row) are dropped and the row before each dropped one is marked
    ``truncated``. ``terminals`` become ``terminated`` (AntMaze sets it on reaching the
    goal). ``episode`` counts the timeouts before a row.

    Raises:
        DatasetError: missing, empty, truncated or corrupt file, or missing keys.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(
            f"D4RL file {path} does not exist. Accepted layouts:\n{ACCEPTED_LAYOUTS}\n"
            "Fix: copy the .hdf5 file there (no download is possible here)."
        )
    keys = ("observations", "actions", "rewards", "terminals", "timeouts")
    with open_hdf5(path) as file:
        try:
            present = set(file.keys())
            arr = {k: file[k][()] for k in keys if k in present}
            next_obs = file["next_observations"][()] if "next_observations" in present else None
        except (KeyError, OSError, RuntimeError, TypeError, ValueError) as err:
            raise DatasetError(
                f"cannot read {path}: its arrays are truncated or corrupt ({type(err).__name__}: {err}). "
                "Fix: copy it again."
            ) from err
    missing = [k for k in keys if k not in present]
    if missing:
        raise DatasetError(
            f"{path} lacks the D4RL keys {missing} (it has {sorted(present)}). "
            "Fix: use a D4RL dataset file (observations, actions, rewards, terminals, timeouts)."
        )
    n = len(arr["observations"])
    lengths = {k: len(v) for k, v in arr.items()}
    if n == 0 or any(v != n for v in lengths.values()):
        raise DatasetError(
            f"{path} is empty or truncated: array lengths {lengths} must be equal and non-zero. "
            "Fix: copy the file again."
        )
    timeouts = arr["timeouts"].astype(bool).reshape(-1)
    episode = np.concatenate([[0], np.cumsum(timeouts)[:-1]])  # [n]
    if next_obs is not None:
        keep = np.ones(n, dtype=bool)
        truncated = timeouts
    else:
        next_obs = np.concatenate([arr["observations"][1:], arr["observations"][-1:]])
        keep = ~timeouts
        keep[-1] = False
        truncated = keep & np.concatenate([~keep[1:], [True]])  # last kept row of a run
    if not keep.any():
        raise DatasetError(f"{path} holds no complete transition. Fix: use a longer file.")
    return make_transitions(
        observation=arr["observations"][keep],
        action=np.clip(arr["actions"][keep], -D4RL_ACTION_CLIP, D4RL_ACTION_CLIP),
        reward=arr["rewards"].reshape(-1)[keep],
        next_observation=next_obs[keep],
        terminated=arr["terminals"].astype(bool).reshape(-1)[keep],
        truncated=truncated[keep],
        episode=episode[keep],
    )
