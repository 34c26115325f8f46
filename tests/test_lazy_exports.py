"""The packages' lazy exports: every public name loads from the module named for it, and an export that
shares its name with a submodule (``train.evaluate``) stays the export once the submodule is imported."""

import importlib

import pytest

PACKAGES = [
    "torchrl_esr",
    "torchrl_esr.config",
    "torchrl_esr.data",
    "torchrl_esr.envs",
    "torchrl_esr.modules",
    "torchrl_esr.objectives",
    "torchrl_esr.report",
    "torchrl_esr.train",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_public_name_loads(name):
    package = importlib.import_module(name)
    for export in package.__all__:
        value = getattr(package, export)
        assert getattr(importlib.import_module(package._lazy_exports[export]), export) is value
    assert set(package.__all__) <= set(dir(package))
    with pytest.raises(AttributeError, match="has no attribute 'not_a_name'"):
        package.not_a_name  # noqa: B018


def test_an_export_named_like_its_submodule_stays_the_export():
    import torchrl_esr.report.aggregate  # binds the submodules to the packages' attributes
    import torchrl_esr.train.evaluate  # noqa: F401
    from torchrl_esr.report import aggregate
    from torchrl_esr.train import evaluate

    assert callable(evaluate) and evaluate.__module__ == "torchrl_esr.train.evaluate"
    assert callable(aggregate) and aggregate.__module__ == "torchrl_esr.report.aggregate"
