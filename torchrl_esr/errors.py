"""The error types of torchrl_esr; every message names the problem and the fix."""

from __future__ import annotations

__all__ = ["ConfigError", "DatasetError"]


class ConfigError(ValueError):
    """An invalid run configuration, with the setting to change."""


class DatasetError(ValueError):
    """A dataset is missing, malformed or does not fit the target environment.

    Every message names the problem and how to fix it; nothing on disk is changed
    when it is raised.
    """
