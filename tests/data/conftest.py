"""Fixtures of the data tests (the writers live in ``data_fakes``)."""

import pytest
from data_fakes import make_episodes


@pytest.fixture
def episodes():
    """Two episodes (4 steps ending terminated, 3 steps ending truncated) with physics."""
    return make_episodes()


@pytest.fixture
def minari_root(tmp_path, monkeypatch):
    """An empty Minari datasets folder, also set as $MINARI_DATASETS_PATH."""
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root
