"""A run's folder: its config, lock, checkpoints, pre-trained agent, summary and plot.

Nothing in an existing run is overwritten by a new one. :meth:`RunDirectory.open` claims
the folder with a lock (a second process in the same folder is refused) and decides
between a new run and a resumed one from ``resume``:

- ``false``: the folder must hold no run;
- ``true``: it must hold one;
- ``auto`` (the default in grids): resume the run there, start one where there is none.

A resumed run continues with its own settings, decided here on the stored files alone: its
``config.yaml``, its ``overrides.yaml`` (the command line it was started with) and the
:class:`ResumeRules` the settings' schema gives (which top-level settings may change, the value of
each setting added since). ``run_dir=runs/x resume=true`` alone continues a run started with any
overrides; a command-line override it was not started with that would change a setting is refused,
naming the setting and the override. A grid's point, resumed by the grid's own command, must compare
equal to its ``config.yaml`` (:func:`config_differences`): a run is never continued under settings it
was not started with.

``config.yaml`` is written by :meth:`RunDirectory.begin`, once the run's data, envs and
learner have been built (it, ``overrides.yaml`` and ``summary.json`` are each written in one
flushed step, :func:`~torchrl_esr.files.atomic_write`); a start that fails before it leaves
no run behind (nor the parent folders it created, such as ``runs/<env>/<algo>/``), so the same
command can be given again.
A run that fails after it appends the traceback to the folder's ``error.txt`` (kept across
attempts; the sweep report shows its last line). In a grid every failure and refusal is also
logged as it happens: Hydra's multirun holds a job's exception back until the whole grid has
ended.
"""

from __future__ import annotations

import json
import logging
import os
import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from torchrl_esr.errors import ConfigError
from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.files import RunLock
from torchrl_esr.files import atomic_write

logger = logging.getLogger(__name__)

_ABSENT = "<missing>"
_BUSY = (
    "Another process (pid {pid}) is running in {folder}; two runs never share a folder. "
    "Wait for it to finish (or stop it), or choose another run_dir."
)


@dataclass(frozen=True)
class ResumeRules:
    """What the settings' schema says about comparing a stored run with a new command (runs/ names no
    setting: the recipe's layer derives these from the schema's roles)."""

    may_change: frozenset[str] = frozenset()
    """top-level settings a resumed run may change (a moved folder, threads, the console)"""
    absent: Mapping[str, Any] = field(default_factory=dict)
    """``section.key`` -> the value a setting added since behaves as in a stored config that lacks it"""


def _differences(old: Mapping, new: Mapping, rules: ResumeRules, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """``(key, old, new)`` of every nested setting that differs, a setting of ``rules.absent`` that ``old``
    lacks while ``new`` holds its value excepted; top-level keys of ``rules.may_change`` skipped."""
    out = []
    for key in sorted(set(old) | set(new)):
        if not prefix and key in rules.may_change:
            continue
        a, b = old.get(key, _ABSENT), new.get(key, _ABSENT)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += _differences(a, b, rules, prefix=f"{prefix}{key}.")
        elif a != b and not (a == _ABSENT and rules.absent.get(f"{prefix}{key}", _ABSENT) == b):
            out.append((f"{prefix}{key}", a, b))
    return out


def config_differences(
    old: Mapping, new: Mapping, *, ignore: frozenset[str] = frozenset(), absent: Mapping[str, Any] | None = None
) -> list[str]:
    """``"key: old -> new"`` for every nested setting that differs.

    Top-level keys in ``ignore`` are skipped, and so is a setting of ``absent`` (``section.key`` -> value)
    that ``old`` lacks while ``new`` holds that value. A section of another ``name`` whose keys differ
    (another method's settings) is one line, named by its ``name``, not one line per key.
    """
    return [_line(*d) for d in _collapsed(_differences(old, new, ResumeRules(ignore, absent or {})), old, new)]


def _collapsed(differences: list[tuple[str, Any, Any]], old: Mapping, new: Mapping) -> list[tuple[str, Any, Any]]:
    """``differences`` with each top-level section of another ``name`` whose keys differ (another method's
    settings) as one ``(section, old name, new name)``."""

    def name(config: Mapping, section: str) -> Any:
        return (config.get(section) or {}).get("name", "...") if isinstance(config.get(section), Mapping) else "..."

    other = {
        key.split(".")[0]
        for key, a, b in differences
        if "." in key and _ABSENT in (a, b) and name(old, key.split(".")[0]) != name(new, key.split(".")[0])
    }
    out = [d for d in differences if d[0].split(".")[0] not in other]
    out += [(section, name(old, section), name(new, section)) for section in other]
    return sorted(out)


def _line(key: str, a: Any, b: Any) -> str:
    return f"{key}: {a!r} -> {b!r}"


def matching_overrides(old: Mapping, new: Mapping, rules: ResumeRules) -> list[str]:
    """The command-line overrides that give ``new`` the settings of ``old`` where they differ (a section of
    another method: the group's option, named by ``old``'s ``name``)."""
    return [
        f"{key}={_override_value(a)}" if a != _ABSENT else f"~{key}"
        for key, a, _ in _collapsed(_differences(old, new, rules), old, new)
    ]


def _override_value(value: Any) -> str:
    """``value`` as a Hydra override writes it."""
    if isinstance(value, str):
        return value
    return json.dumps(value)


def resume_mode(resume: bool | str | None, *, in_grid: bool) -> str:
    """``resume`` as ``"false"``, ``"true"`` or ``"auto"``; ``None`` is ``auto`` in a grid, else ``false``."""
    if resume is None:
        return "auto" if in_grid else "false"
    mode = str(resume).lower()
    if mode not in ("false", "true", "auto"):
        raise ConfigError(f"resume must be true, false or auto, got {resume!r}.")
    return mode


def _override_key(override: str) -> str:
    """The setting an override addresses: ``+algo.lr=1`` -> ``algo.lr``, ``algo=esr`` -> ``algo``."""
    return override.split("=", 1)[0].lstrip("+~").split("@")[0].replace("/", ".")


def _addresses(override: str, key: str, stored: Mapping) -> bool:
    """Whether ``override`` sets ``key``: a setting or section it names, or anything where it names a
    group that is no section (``scale=``, ``experiment=``: they set settings across sections)."""
    target = _override_key(override)
    if target.split(".")[0] not in stored:
        return True
    return key == target or key.startswith(f"{target}.")


def resumed_config(
    stored: dict,
    asked: dict,
    *,
    given: list[str] | None,
    started_with: list[str] | None,
    rules: ResumeRules,
    path: Path | str = "the run folder",
) -> dict:
    """The config a run stored as ``stored`` (its ``config.yaml``) goes on with, asked for as ``asked``
    (the command line's config) by the overrides ``given``; raises :class:`ConfigError` where that would
    continue it under settings it was not started with.

    With ``given`` and ``started_with`` (its ``overrides.yaml``) known, the run goes on with ``stored``,
    the top-level settings of ``rules.may_change`` that ``given`` sets (and ``run_dir``, the folder found)
    taken from ``asked``; an override of ``given`` that ``started_with`` lacks must change nothing.
    Without them (a grid's point, resumed by the grid's own command), ``asked`` must equal ``stored``.
    """
    if given is None or started_with is None:
        changed = _collapsed(_differences(stored, asked, rules), stored, asked)
        if changed:
            fix = " ".join(matching_overrides(stored, asked, rules))
            raise ConfigError(
                f"The run in {path} was started with another config; resuming would mix two experiments. "
                f"Differences: {'; '.join(_line(*d) for d in changed)}. Resume with the original settings "
                f"({fix}), or start a new run_dir (in a grid: another hydra.sweep.dir)."
            )
        return asked
    may_change = {o for o in given if _override_key(o).split(".")[0] in rules.may_change}
    new = [o for o in given if o not in may_change and o not in started_with]
    differences = _differences(stored, asked, rules)
    changed = [d for d in differences if any(_addresses(o, d[0], stored) for o in new)]
    if changed:
        culprits = [o for o in new if any(_addresses(o, d[0], stored) for d in changed)]
        raise ConfigError(
            f"The run in {path} was started with {' '.join(started_with) or 'no overrides'} (its overrides.yaml), "
            f"and resuming continues it with those settings; this command line changes them "
            f"({'; '.join(_line(*d) for d in _collapsed(changed, stored, asked))}) with {' '.join(culprits)}. "
            f"Fix: drop {' '.join(culprits)} to continue the run as it was started, or give another run_dir to "
            "start a new run with them."
        )
    taken = {_override_key(o).split(".")[0] for o in may_change} | {"run_dir"}
    return {**stored, **{key: asked[key] for key in taken if key in asked}}


class RunDirectory(RunLayout):
    """The files of one run under ``path``; open it with :meth:`open`.

    Use it as a context manager: the lock is released on exit, and a start that failed
    before :meth:`begin` removes what it put in the folder.
    """

    def __init__(
        self,
        path: str | Path,
        config: dict,
        *,
        resuming: bool,
        lock: RunLock,
        overrides: list[str] | None = None,
        in_grid: bool = False,
        created: tuple[Path, ...] = (),
    ):
        super().__init__(path)
        self.in_grid = in_grid  # a job of a Hydra multirun, whose exceptions Hydra holds back until the grid ends
        self.config = config
        self.resuming = resuming
        self._lock: RunLock | None = lock
        self._begun = resuming
        self.overrides = overrides  # the command-line overrides (written by begin)
        self._created = created  # the folders open() made, deepest first: removed again if the run never begins

    @classmethod
    def open(
        cls,
        path: str | Path,
        config: dict,
        *,
        resume: bool | str | None,
        in_grid: bool = False,
        overrides: list[str] | None = None,
        rules: ResumeRules = ResumeRules(),
    ) -> RunDirectory:
        """Claim ``path`` for a run of ``config``; raises :class:`ConfigError` when that cannot be done safely.

        ``overrides`` is the command line, written to ``overrides.yaml`` by :meth:`begin`. A run found in ``path``
        is resumed: in a single run (``overrides``
        given, not ``in_grid``) with its own settings (:func:`resumed_config`), in a grid or without
        ``overrides`` with ``config``, which must compare equal to it; the returned run's :attr:`config`
        is the config to go on with.
        """
        path = Path(path)
        mode = resume_mode(resume, in_grid=in_grid)
        created = tuple(p for p in (path, *path.parents) if not p.exists())
        path.mkdir(parents=True, exist_ok=True)
        lock = RunLock(RunLayout(path).lock_file, refusal=_BUSY.replace("{folder}", str(path)))
        try:
            saved = RunLayout(path).config_file
            if saved.exists():
                if mode == "false":
                    raise ConfigError(
                        f"{path} already holds a run. Pass resume=true to continue it, or choose another run_dir "
                        "(the default makes a new timestamped folder per run)."
                    )
                started_with = RunLayout(path).overrides_file
                config = resumed_config(
                    yaml.safe_load(saved.read_text()),
                    config,
                    given=None if in_grid else overrides,
                    started_with=yaml.safe_load(started_with.read_text()) or [] if started_with.exists() else None,
                    rules=rules,
                    path=path,
                )
            elif mode == "true":
                raise ConfigError(
                    f"resume=true but {path} holds no run (no config.yaml). Point run_dir at the folder of "
                    "the run to continue, or drop resume=true to start a new run."
                )
        except BaseException as error:
            lock.release(remove=not saved.exists())
            _remove_if_empty(created or (path,))
            if in_grid:
                logger.error("The run in %s was refused: %s", path, error)
            raise
        return cls(
            path, config, resuming=saved.exists(), lock=lock, overrides=overrides,
            in_grid=in_grid, created=created or (path,),
        )  # fmt: skip

    def begin(self) -> None:
        """Record a new run: ``config.yaml`` (resolved) and ``overrides.yaml`` (its command line)."""
        if not self._begun:
            atomic_write(self.config_file, yaml.safe_dump(self.config, sort_keys=False))
            if self.overrides is not None:
                atomic_write(self.overrides_file, yaml.safe_dump(list(self.overrides)))
            self._begun = True

    @property
    def begun(self) -> bool:
        """The run is recorded (:meth:`begin`, or a resumed run): a stop now leaves it to resume."""
        return self._begun

    @property
    def finished(self) -> bool:
        """The run has written its summary (the same command again trains nothing)."""
        return self.resuming and self.summary_file.exists()

    def close(self) -> None:
        """Release the lock; a start that never began leaves nothing behind."""
        if self._lock is not None:
            self._lock.release(remove=not self._begun)
            self._lock = None
            if not self._begun:
                _remove_if_empty(self._created)

    def record_failure(self, error: BaseException) -> None:
        """Append ``error``'s traceback to ``error.txt`` once the run has begun; in a grid, log it now too."""
        what = f"{type(error).__name__}: {error}"
        if not self._begun:
            if self.in_grid:
                logger.error("The run in %s could not start: %s", self.path, what)
            return
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        with open(self.error_file, "a") as file:
            file.write(f"--- {stamp}, pid {os.getpid()}\n" + "".join(traceback.format_exception(error)))
        if self.in_grid:
            logger.error("The run in %s failed: %s (traceback in %s)", self.path, what, self.error_file)

    def __enter__(self) -> RunDirectory:
        return self

    def __exit__(self, exc_type, error, tb) -> None:
        if isinstance(error, Exception):  # not a stop (SystemExit) or an interrupt
            self.record_failure(error)
        self.close()

    def write_summary(self, summary: dict) -> None:
        atomic_write(self.summary_file, json.dumps(summary, indent=2))


def _remove_if_empty(folders: tuple[Path, ...]) -> None:
    """Remove ``folders`` (deepest first) while they are empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:  # it holds something that is not ours (or is gone)
            return
