"""Shared fixtures: the benchmark scripts, imported as modules (benchmarks/ is not a package)."""

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def load_benchmark():
    """``load_benchmark("reward_gap")`` imports ``benchmarks/reward_gap.py``; unloaded after the module."""
    loaded = []

    def load(name: str):
        if str(BENCHMARKS) not in sys.path:  # the scripts import their siblings, as when run from benchmarks/
            sys.path.insert(0, str(BENCHMARKS))
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses resolve string annotations through sys.modules
        spec.loader.exec_module(module)
        loaded.append(name)
        return module

    yield load
    for name in loaded:
        del sys.modules[name]
