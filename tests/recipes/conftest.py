"""What the recipe tests share: the demo pair's offline dataset, made small."""

import pytest

from torchrl_esr.data import write_dataset
from torchrl_esr.data.collect import random_transitions


@pytest.fixture(scope="module")
def minari_root(tmp_path_factory):
    """Two uniform-random reacher episodes as the demo's Minari dataset of M_i, in a folder of the module's."""
    root = tmp_path_factory.mktemp("minari")
    write_dataset("esr-demo/reacher-top_left/medium-replay-v0", random_transitions("reacher", "top_left", 2), root=root)
    return root
