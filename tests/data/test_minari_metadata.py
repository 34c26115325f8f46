"""Project datasets carry what Minari users expect: env specs, requirements, how they were made, namespaces."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from torchrl_esr.data.collect import random_transitions, write_levels

DATASET_ID = "esr/reacher-top_left/expert-v0"


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """One reacher episode written by the project's writer as level ``expert`` of M_i = top_left."""
    root = tmp_path_factory.mktemp("minari")
    torch.manual_seed(0)  # the random actions
    data = random_transitions("reacher", "top_left", 1, seed=0)
    paths = write_levels(
        "reacher",
        "top_left",
        {"expert": (data, {"algorithm": "random", "seed": 7, "episodes": 1})},
        seed=7,
        root=root,
        version=0,
        namespace="esr",
        overwrite=False,
    )
    return root, paths["expert"], data


@pytest.fixture
def minari_dataset(written, monkeypatch):
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(written[0]))
    return minari.load_dataset(DATASET_ID)


def test_recovered_envs_are_the_offline_and_the_online_task(written, minari_dataset):
    _, _, data = written
    env = minari_dataset.recover_environment()
    eval_env = minari_dataset.recover_environment(eval_env=True)
    assert env.spec.id == "torchrl_esr/reacher-top_left-v0" and env.spec.kwargs["seed"] == 7
    assert eval_env.spec.id == "torchrl_esr/reacher-bottom_left-v0"
    assert env.spec.max_episode_steps == 1000 and env.observation_space.shape == (6,)
    # From the stored physics states, M_i gives back the stored rewards and M_j other ones.
    rewards = {}
    for name, recovered in (("offline", env), ("online", eval_env)):
        recovered.reset(seed=0)
        physics = recovered.unwrapped._env.physics
        out = []
        for t in range(0, 1000, 50):
            with physics.reset_context():
                physics.set_state(data["physics"][t].numpy())
            out.append(recovered.step(data["action"][t].numpy())[1])
        rewards[name] = np.array(out)
    stored = data["next", "reward"][0:1000:50, 0].numpy()
    np.testing.assert_allclose(rewards["offline"], stored, rtol=1e-5, atol=1e-7)
    assert not np.allclose(rewards["online"], stored, rtol=1e-3, atol=0)  # the rewards are tiny: compare ratios


def test_requirements_and_collection_facts_are_in_minari_metadata(minari_dataset):
    meta = minari_dataset.storage.metadata
    assert any(r.startswith("dm-control==") for r in meta["requirements"])
    assert any(r.startswith("torchrl_esr==") for r in meta["requirements"])
    assert meta["algorithm_name"] == "random"
    assert meta["esr"]["seed"] == 7 and meta["esr"]["episodes"] == 1
    assert set(meta["esr"]["checksums"]) == {"data/main_data.hdf5"}


def test_the_description_says_minari_download_does_not_apply(minari_dataset):
    description = minari_dataset.storage.metadata["description"]
    assert "A local dataset, not on Minari's servers: `minari download` cannot fetch it" in description
    assert "python recipes/collect_dataset.py" in description


def test_namespaces_are_described(written, monkeypatch):
    from minari.namespace import get_namespace_metadata

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(written[0]))
    assert "torchrl_esr" in get_namespace_metadata("esr")["description"]
    task_ns = get_namespace_metadata("esr/reacher-top_left")["description"]
    assert "M_i of task pair reacher" in task_ns and "bottom_left" in task_ns and "seed 7" in task_ns


def test_minari_show_prints_envs_requirements_and_settings(written):
    cli = Path(sys.executable).with_name("minari")
    env = {**os.environ, "MINARI_DATASETS_PATH": str(written[0]), "COLUMNS": "400"}
    out = subprocess.run([str(cli), "show", DATASET_ID], env=env, capture_output=True, text=True, check=True).stdout
    for expected in (
        "Environment Specs",
        "torchrl_esr/reacher-top_left-v0",
        "Evaluation Environment Specs",
        "torchrl_esr/reacher-bottom_left-v0",
        "Requirements",
        "dm-control==",
        "seed=7",
        "random",
    ):
        assert expected in out, expected
