"""run_dataset: a ``pretrained=PATH`` run normalises by the dataset's statistics, or with
``pretrained_normalization=saved`` by those its pre-training saved (read as the setting's enum)."""

import dataclasses

import pytest
import torch
from recipe_config import settings
from tensordict import TensorDict

from torchrl_esr.data import OfflineDataset
from torchrl_esr.runs.pretrained import save_pretrained
from torchrl_esr.train.run import run_dataset

SAVED_MEAN, SAVED_STD = torch.tensor([0.5, -1.0]), torch.tensor([2.0, 0.25])


@pytest.mark.parametrize(("normalization", "saved"), [("saved", True), ("dataset", False)])
def test_saved_normalization_takes_the_pre_trainings_statistics(tmp_path, normalization, saved):
    path = tmp_path / "pretrained.pt"
    save_pretrained(
        path, {"actor": torch.nn.Linear(2, 2)}, identity={}, dataset_id="d", obs_mean=SAVED_MEAN, obs_std=SAVED_STD
    )
    dataset = OfflineDataset(TensorDict({}, [0]), torch.zeros(2), torch.ones(2), "d", "here")
    run = settings(f"pretrained={path}", f"pretrained_normalization={normalization}")
    used = run_dataset(dataset, run)
    assert torch.equal(used.obs_mean, SAVED_MEAN if saved else dataset.obs_mean)
    assert torch.equal(used.obs_std, SAVED_STD if saved else dataset.obs_std)
    assert run_dataset(dataset, dataclasses.replace(run, pretrained=None)) is dataset  # no pre-training: its own
