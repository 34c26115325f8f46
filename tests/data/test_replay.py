"""The datasets as TorchRL replay buffers (``torchrl.data.datasets`` shape): each layout, sampling,
normalisation, relabelling, trajectories, and refusals."""

import numpy as np
import pytest
import torch
from data_fakes import make_episodes, write_d4rl, write_utds_episode
from torchrl.data import SamplerWithoutReplacement
from torchrl.data.datasets import BaseDatasetExperienceReplay

from torchrl_esr.data import (
    D4RLFileExperienceReplay,
    DatasetError,
    LocalMinariExperienceReplay,
    OfflineExperienceReplay,
    UTDSExperienceReplay,
    load_dataset,
    write_dataset,
)
from torchrl_esr.data.ted import TRANSITION_KEYS

COMMITTED = "esr-small/reacher-top_left/medium-replay-v0"  # in benchmarks/datasets/


@pytest.fixture
def layouts(tmp_path):
    """One small dataset of each layout: ``{class: source}``, with the Minari root."""
    utds = tmp_path / "utds" / "data"
    for idx, length in enumerate((5, 4)):
        write_utds_episode(utds, idx, length)
    d4rl = tmp_path / "antmaze-umaze-v2.hdf5"
    write_d4rl(d4rl, n=10)
    root = tmp_path / "minari"
    write_dataset("mine/toy/expert-v0", make_episodes(lengths=(4, 3)), root=root)
    return {
        UTDSExperienceReplay: utds,
        D4RLFileExperienceReplay: d4rl,
        LocalMinariExperienceReplay: "mine/toy/expert-v0",
    }, root


def test_each_layout_is_a_torchrl_dataset_buffer_of_ted_batches(layouts):
    sources, root = layouts
    for cls, source in sources.items():
        data = cls(source, batch_size=8, root=root)
        assert isinstance(data, BaseDatasetExperienceReplay)
        expected = load_dataset(source, root=root)
        assert len(data) == len(expected) and data.data_path.exists()
        batch = data.sample()
        assert batch.batch_size == torch.Size([8])
        assert set(TRANSITION_KEYS) <= set(batch.keys(include_nested=True)) and "index" in batch.keys()
        torch.testing.assert_close(batch["observation"], expected.data["observation"][batch["index"]])
        assert data.sample(3).batch_size == torch.Size([3])
        with pytest.raises(RuntimeError):  # TorchRL's ImmutableDatasetWriter
            data.extend(batch.exclude("index"))
        assert len(OfflineExperienceReplay(source, batch_size=8, root=root)) == len(expected)  # reads every layout


def test_a_class_refuses_another_layout_naming_the_class_that_reads_it(layouts):
    sources, root = layouts
    with pytest.raises(DatasetError, match="is a d4rl dataset, not a utds one.*D4RLFileExperienceReplay"):
        UTDSExperienceReplay(sources[D4RLFileExperienceReplay], batch_size=4)
    with pytest.raises(DatasetError, match="is a minari dataset.*LocalMinariExperienceReplay"):
        D4RLFileExperienceReplay("mine/toy/expert-v0", batch_size=4, root=root)
    with pytest.raises(DatasetError, match="no dataset 'mine/none-v0'"):
        LocalMinariExperienceReplay("mine/none-v0", batch_size=4, root=root)
    with pytest.raises(DatasetError, match="sizes|dimension|obs"):
        LocalMinariExperienceReplay("mine/toy/expert-v0", batch_size=4, root=root, expected_obs_dim=7)


def test_normalize_stores_standardised_observations_and_the_env_transform_matches():
    raw = LocalMinariExperienceReplay(COMMITTED, batch_size=16, root="benchmarks/datasets")
    data = LocalMinariExperienceReplay(COMMITTED, batch_size=16, root="benchmarks/datasets", normalize=True)
    stored, original = data.storage[:], raw.storage[:]
    for key in ("observation", ("next", "observation")):
        torch.testing.assert_close(stored[key], (original[key] - data.obs_mean) / data.obs_std)
    torch.testing.assert_close(stored["observation"].mean(0), torch.zeros(6), atol=1e-4, rtol=0)
    torch.testing.assert_close(stored["next", "reward"], original["next", "reward"])  # rewards untouched
    norm = data.observation_norm()  # what an env gets: the same arithmetic on its observations
    torch.testing.assert_close(norm._apply_transform(original["observation"][:5]), stored["observation"][:5])


def test_relabel_recomputes_every_reward_for_the_new_task():
    from torchrl_esr.envs import relabel_rewards

    data = LocalMinariExperienceReplay(
        COMMITTED, batch_size=16, root="benchmarks/datasets", relabel=("reacher", "bottom_left")
    )
    stored = data.storage[:]
    expected = relabel_rewards("reacher", "bottom_left", stored["next", "physics"].numpy(), stored["action"].numpy())
    np.testing.assert_allclose(stored["next", "reward"].squeeze(-1).numpy(), expected, rtol=1e-6)
    assert data.metadata["relabeled_for"] == ["reacher", "bottom_left"]


def test_split_trajs_gives_padded_episodes_with_a_mask(layouts):
    sources, root = layouts
    data = LocalMinariExperienceReplay(sources[LocalMinariExperienceReplay], batch_size=2, root=root, split_trajs=True)
    stored = data.storage[:]
    assert stored.batch_size == torch.Size([2, 4])  # two episodes, the longer has 4 steps
    assert stored["mask"].sum(-1).tolist() == [4, 3]


def test_sampling_without_replacement_is_one_pass_over_the_data(layouts):
    sources, _ = layouts
    data = UTDSExperienceReplay(sources[UTDSExperienceReplay], batch_size=3, sampler=SamplerWithoutReplacement())
    seen = torch.cat([batch["index"] for batch in data])
    assert sorted(seen.tolist()) == list(range(len(data)))


def test_the_data_are_read_in_place_and_never_deleted(layouts):
    sources, _ = layouts
    data = D4RLFileExperienceReplay(sources[D4RLFileExperienceReplay], batch_size=2)
    with pytest.raises(DatasetError, match="read in place"):
        data.delete()
    assert sources[D4RLFileExperienceReplay].exists()
