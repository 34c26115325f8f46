"""Lazy package exports: ``import torchrl_esr.train`` costs nothing until a name is used.

A command's ``--help``, ``--cfg job`` or a config error should not wait for torch,
torchrl, the simulators and matplotlib (seconds each). Each package ``__init__`` lists its
public names with the module that defines them and calls :func:`lazy_package`; a name is
imported on first access and then kept on the package like an eager import.
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Mapping

__all__ = ["lazy_package"]


class _LazyPackage(types.ModuleType):
    """A package module whose exports (``_lazy_exports``: name -> defining module) load on first access."""

    _lazy_exports: Mapping[str, str]

    def __getattr__(self, name: str):
        exports = self.__dict__.get("_lazy_exports", {})
        if name not in exports:
            raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(exports[name]), name)
        super().__setattr__(name, value)
        return value

    def __setattr__(self, name: str, value) -> None:
        # Importing a submodule binds it to its parent's attribute. Where an export has the
        # submodule's name (``train.evaluate``, the function in ``train/evaluate.py``), the
        # export keeps the name, as it did when the package imported it eagerly.
        if isinstance(value, types.ModuleType) and self.__dict__.get("_lazy_exports", {}).get(name) == value.__name__:
            value = getattr(value, name)
        super().__setattr__(name, value)

    def __dir__(self) -> list[str]:
        return sorted(set(self.__dict__) | set(self.__dict__.get("_lazy_exports", {})))


def lazy_package(name: str, exports: Mapping[str, str]) -> None:
    """Make package ``name`` (call with ``__name__``) load ``exports`` (public name -> module) on first access."""
    package = sys.modules[name]
    package._lazy_exports = dict(exports)
    package.__class__ = _LazyPackage
