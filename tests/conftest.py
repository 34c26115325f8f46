"""Test-wide settings: one thread (the CI machine has two cores) and quiet TorchRL warnings; a test
that leaves torch.compile's settings changed fails itself, not a later test in its worker."""

import os
import warnings

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("RL_WARNINGS", "False")

import pytest
import torch
import torch._dynamo.config
import torch._inductor.config

torch.set_num_threads(1)

_COMPILER_CONFIGS = (torch._dynamo.config, torch._inductor.config)
_DELETED = "<deleted: reads raise AttributeError>"


def pytest_collection_modifyitems(config, items):
    """Tests marked ``cuda`` are skipped where torch sees no CUDA device."""
    if torch.cuda.is_available():
        return
    skip = pytest.mark.skip(reason="needs a CUDA GPU (torch.cuda.is_available() is False)")
    for item in items:
        if item.get_closest_marker("cuda") is not None:
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


def _compiler_settings() -> dict[str, object]:
    # getattr, not get_config_copy's values: a setting deleted (as pytest 9's monkeypatch undoes a
    # setattr on a config module) still has its value in the copy but raises on every read.
    with warnings.catch_warnings():  # reading a deprecated setting warns; the tests do not use them
        warnings.simplefilter("ignore", FutureWarning)
        return {
            f"{config.__name__}.{name}": getattr(config, name, _DELETED)
            for config in _COMPILER_CONFIGS
            for name in config.get_config_copy()
        }


@pytest.fixture(autouse=True)
def _compiler_settings_unchanged():
    before = _compiler_settings()
    yield
    changed = {name: value for name, value in _compiler_settings().items() if before.get(name) != value}
    assert not changed, (
        f"this test left torch.compile's settings changed for the tests after it: {changed}; "
        "set them with the config's own patch (`with torch._inductor.config.patch(name=value):`)"
    )
