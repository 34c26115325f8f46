"""Small datasets written in the real formats, for the data tests."""

import json

import h5py
import numpy as np

from torchrl_esr.data import make_transitions


def make_episodes(lengths=(4, 3), obs_dim=3, act_dim=2, phys_dim=5, seed=0, terminal_last=(True, False)):
    """TED transitions of consecutive episodes, continuous within each (s'_t == s_{t+1})."""
    rng = np.random.default_rng(seed)
    parts = {k: [] for k in ("obs", "next_obs", "phys", "next_phys", "episode", "term", "trunc")}
    for ep, (length, terminal) in enumerate(zip(lengths, terminal_last)):
        states = rng.normal(size=(length + 1, obs_dim)).astype(np.float32)
        physics = rng.normal(size=(length + 1, phys_dim))
        parts["obs"].append(states[:-1])
        parts["next_obs"].append(states[1:])
        parts["phys"].append(physics[:-1])
        parts["next_phys"].append(physics[1:])
        parts["episode"].append(np.full(length, ep))
        flag = np.zeros(length, dtype=bool)
        flag[-1] = True
        parts["term"].append(flag & terminal)
        parts["trunc"].append(flag & (not terminal))
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    n = len(cat["obs"])
    return make_transitions(
        observation=cat["obs"],
        action=rng.uniform(-1, 1, size=(n, act_dim)),
        reward=rng.normal(size=n),
        next_observation=cat["next_obs"],
        terminated=cat["term"],
        truncated=cat["trunc"],
        episode=cat["episode"],
        physics=cat["phys"],
        next_physics=cat["next_phys"],
    )


def write_utds_episode(folder, idx, length, *, obs_dim=3, act_dim=2, phys_dim=4, terminal=False, seed=0):
    """One ExORL-style episode file; returns its arrays (``length + 1`` rows each)."""
    rng = np.random.default_rng(seed + idx)
    discount = np.ones((length + 1, 1), dtype=np.float32)
    if terminal:
        discount[-1] = 0.0
    arrays = {
        "observation": rng.normal(size=(length + 1, obs_dim)).astype(np.float32),
        "action": rng.uniform(-1, 1, size=(length + 1, act_dim)).astype(np.float32),
        "reward": rng.uniform(size=(length + 1, 1)).astype(np.float32),
        "discount": discount,
        "physics": rng.normal(size=(length + 1, phys_dim)),
    }
    arrays["action"][0] = 0.0  # the dummy first step
    arrays["reward"][0] = 0.0
    folder.mkdir(parents=True, exist_ok=True)
    np.savez(folder / f"episode_{idx:06d}_{length}.npz", **arrays)
    return arrays


def write_d4rl(path, *, n=10, timeouts_at=(4,), terminals_at=(2,), obs_dim=3, act_dim=2, next_obs=False, seed=0):
    """A D4RL-style hdf5 file; returns its arrays."""
    rng = np.random.default_rng(seed)
    arrays = {
        "observations": rng.normal(size=(n, obs_dim)).astype(np.float32),
        "actions": rng.uniform(-1.2, 1.2, size=(n, act_dim)).astype(np.float32),
        "rewards": rng.uniform(size=n).astype(np.float32),
        "terminals": np.isin(np.arange(n), terminals_at),
        "timeouts": np.isin(np.arange(n), timeouts_at),
    }
    if next_obs:
        arrays["next_observations"] = rng.normal(size=(n, obs_dim)).astype(np.float32)
    with h5py.File(path, "w") as file:
        for key, value in arrays.items():
            file.create_dataset(key, data=value)
    return arrays


def drop_checksums(dataset_dir):
    """Remove the checksums this project records, making the dataset look like another writer's."""
    meta_file = dataset_dir / "data" / "metadata.json"
    meta = json.loads(meta_file.read_text())
    del meta["esr"]["checksums"]
    meta_file.write_text(json.dumps(meta))
