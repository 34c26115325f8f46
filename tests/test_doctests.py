"""The ``>>>`` examples in torchrl_esr's docstrings run and print what they show."""

import doctest
import importlib
import pkgutil

import pytest

import torchrl_esr

MODULES = sorted(info.name for info in pkgutil.walk_packages(torchrl_esr.__path__, prefix="torchrl_esr."))
WITH_EXAMPLES = [name for name in MODULES if ">>>" in (importlib.util.find_spec(name).loader.get_source(name) or "")]


def test_the_examples_are_found():
    assert {"torchrl_esr.objectives.esr", "torchrl_esr.config.checks", "torchrl_esr.train.stop"} <= set(WITH_EXAMPLES)


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0, f"{result.failed} of {result.attempted} examples failed"
