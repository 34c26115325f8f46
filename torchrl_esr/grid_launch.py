"""What a grid (a Hydra multirun of a recipe) does beyond Hydra: its points' folder names, and
SLURM jobs that end without a result.

Both are :class:`GridLaunch`'s, a Hydra callback that ``recipes/config/esr_o2o.yaml`` installs
(``hydra.callbacks.grid_launch``). When a multirun starts, in the process that launches it:

- **Folder names.** Hydra would name a point's folder by every override of its job joined
  (``hydra.job.override_dirname``), fixed ones included, which past 255 bytes fails with
  ``OSError: [Errno 36] File name too long``. Instead the folder is named by the keys the sweep
  varies (:func:`varied_keys`: those with more than one value in the experiment's
  ``hydra.sweeper.params`` or on the command line, in the sweep's order), e.g.
  ``algo=esr,seed=0``: :class:`GridLaunch` sets ``hydra.sweep.subdir`` to
  ``${grid_point_dir:'algo','seed'}`` for every job of the launch (an override appended to
  ``hydra.overrides.hydra``, which Hydra composes into each job's config and ``multirun.yaml``
  records), and the ``grid_point_dir`` resolver, evaluated in the job, names the folder
  (:func:`point_dirname`). A name still too long keeps the whole ``key=value`` items that fit and
  ends with a hash of the full name. Every override, fixed ones too, stays in the run's
  ``overrides.yaml``. A folder that an earlier grid made under Hydra's name (the archived grids of
  ``benchmarks/results/``) is used where it exists, so those grids resume by the same command.
- **Lost SLURM jobs** (``hydra/launcher=slurm``): submitit learns a job's state from ``sacct``
  and waits while it does not know it; a job killed without writing a result (a node lost, its
  step killed) on a cluster without accounting was waited for forever. :class:`LostJobWatcher`
  replaces submitit's SLURM watcher: without ``sacct`` it reads ``squeue``, where a job no longer
  listed has ended, and a job that ended without a result is reported once no other job of the
  grid is still queued or running, so the launcher fails that point after the others ended.

The module does not import torch: the launching process and each job import it cheaply.
"""

from __future__ import annotations

import logging
import os
import re
import subprocess
import time
from collections.abc import Sequence
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, read_write
from submitit.slurm.slurm import SlurmInfoWatcher, SlurmJob

from torchrl_esr.files import sha256

__all__ = [
    "HASH_PREFIX",
    "NAME_MAX",
    "RESOLVER",
    "GridLaunch",
    "LostJobWatcher",
    "install_lost_job_watcher",
    "point_dirname",
    "subdir_override",
    "swept_keys",
    "varied_keys",
]

logger = logging.getLogger(__name__)

RESOLVER = "grid_point_dir"
NAME_MAX = 255  # bytes in one path component on Linux file systems (ext4, xfs, tmpfs, NFS)
HASH_PREFIX = "sha256-"
SLURM_LAUNCHER = "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
LOST = "LOST"  # the state of a job that squeue no longer lists and sacct cannot name


def _parse(lines: Sequence[str]) -> list:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create().parse_overrides(list(lines))


def _excluded(config: DictConfig) -> set[str]:
    return set(OmegaConf.select(config, "hydra.job.config.override_dirname.exclude_keys") or ())


def varied_keys(config: DictConfig) -> list[str]:
    """The override keys that a multirun's config sweeps over more than one value, in the sweep's order.

    The sweep is Hydra's basic sweeper's: ``hydra.sweeper.params`` first, then the command line
    (``hydra.overrides.task``), a key keeping its first position. A key counts as varied when
    either gives it more than one value, so narrowing an experiment's axis to one value on the
    command line keeps the folders the whole grid has. The keys of
    ``hydra.job.config.override_dirname.exclude_keys`` are left out.
    """
    params = OmegaConf.select(config, "hydra.sweeper.params") or {}
    lines = [f"{key}={value}" for key, value in params.items()]
    lines += list(OmegaConf.select(config, "hydra.overrides.task") or ())
    counts: dict[str, int] = {}
    excluded = _excluded(config)
    for override in _parse(lines):
        if override.key_or_group in excluded or override.is_delete():
            continue
        key = override.get_key_element()
        values = len(list(override.sweep_string_iterator())) if override.is_sweep_override() else 1
        counts[key] = max(counts.get(key, 0), values)
    return [key for key, count in counts.items() if count > 1]


def point_dirname(
    overrides: Sequence[str],
    keys: Sequence[str],
    *,
    exclude_keys: Sequence[str] = (),
    item_sep: str = ",",
    kv_sep: str = "=",
) -> str:
    """The folder name of a grid point whose job has ``overrides``: its ``key=value`` of each of ``keys``.

    With no ``keys`` (a multirun that varies nothing), every override outside ``exclude_keys``
    names it. A name over :data:`NAME_MAX` bytes keeps the leading items that fit and ends with
    ``sha256-`` and 16 hex digits of the full name (stable across processes and requeues).

    Examples:
        >>> point_dirname(["env=reacher", "algo=esr", "seed=0", "eval.episodes=1"], ["algo", "seed"])
        'algo=esr,seed=0'
        >>> name = point_dirname([f"a={'x' * 200}", f"b={'y' * 200}"], ["a", "b"])
        >>> name.startswith("a=xxx") and name.split(",")[-1].startswith("sha256-") and len(name) <= 255
        True
    """
    parsed = {override.get_key_element(): override for override in _parse(overrides)}
    if keys:
        chosen = [parsed[key] for key in keys if key in parsed]
    else:
        chosen = [override for override in parsed.values() if override.key_or_group not in exclude_keys]
    items = [override.input_line.replace("=", kv_sep) for override in chosen]
    name = item_sep.join(items) or "no_overrides"
    if len(name.encode()) <= NAME_MAX:
        return name
    digest = HASH_PREFIX + sha256(name.encode())[:16]
    kept: list[str] = []
    for item in items:
        if len(item_sep.join([*kept, item, digest]).encode()) > NAME_MAX:
            break
        kept.append(item)
    return item_sep.join([*kept, digest])


def _grid_point_dir(*keys: str, _root_: DictConfig) -> str:
    """The ``grid_point_dir`` resolver: this job's folder under ``hydra.sweep.dir``.

    Hydra's own name (``hydra.job.override_dirname``) is kept where a folder of that name exists
    and none of the new one does: a grid started before this naming resumes in its folders.
    """
    hydra = _root_.hydra
    settings = hydra.job.config.override_dirname
    name = point_dirname(
        list(hydra.overrides.task),
        keys,
        exclude_keys=list(settings.exclude_keys),
        item_sep=settings.item_sep,
        kv_sep=settings.kv_sep,
    )
    sweep, legacy = str(hydra.sweep.dir), str(hydra.job.override_dirname)
    # os.path.isdir: False for a name too long, where pathlib would raise
    old_folder_only = not os.path.isdir(os.path.join(sweep, name)) and os.path.isdir(os.path.join(sweep, legacy))
    return legacy if legacy and legacy != name and old_folder_only else name


if not OmegaConf.has_resolver(RESOLVER):
    OmegaConf.register_new_resolver(RESOLVER, _grid_point_dir)


def subdir_override(keys: Sequence[str]) -> str:
    """The Hydra override that names each job's folder by ``keys`` (:func:`point_dirname`, in the job)."""
    quoted = ",".join(f"'{key}'" for key in keys)
    return f"hydra.sweep.subdir=${{{RESOLVER}:{quoted}}}"


def swept_keys(hydra: DictConfig) -> list[str] | None:
    """In a grid's job (``hydra``: its Hydra config), the keys its grid sweeps, as :class:`GridLaunch` wrote
    them into the folder-name override; ``None`` where ``hydra.sweep.subdir`` was set by hand."""
    for line in OmegaConf.to_container(hydra.overrides.hydra):
        match = re.fullmatch(rf"hydra\.sweep\.subdir=\$\{{{RESOLVER}:(.*)\}}", line)
        if match:
            return re.findall(r"'([^']*)'", match.group(1))
    return None


class GridLaunch(Callback):
    """The Hydra callback of the recipes' grids: folder names and, on SLURM, the lost-job watcher.

    Unpickling it (a joblib worker, a SLURM job) imports this module, which registers the
    ``grid_point_dir`` resolver where the job's folder is resolved.
    """

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        hydra_overrides = config.hydra.overrides.hydra
        lines = OmegaConf.to_container(hydra_overrides)  # as typed: an interpolation in one stays unresolved
        if not any(line.split("=", 1)[0] == "hydra.sweep.subdir" for line in lines):  # not set by hand
            with read_write(hydra_overrides):
                hydra_overrides.append(subdir_override(varied_keys(config)))
        if OmegaConf.select(config, "hydra.launcher._target_") == SLURM_LAUNCHER:
            install_lost_job_watcher()


class LostJobWatcher(SlurmInfoWatcher):
    """submitit's SLURM job watcher, with ``squeue`` where ``sacct`` fails and no wait without end.

    - ``sacct`` failing (a cluster without accounting), the states come from ``squeue``: a job it
      no longer lists has ended, in state ``LOST`` (its result file, if it wrote one, is what
      submitit reads first);
    - a job that ended without completing (``FAILED``, ``NODE_FAIL``, ``CANCELLED``, ``LOST``, ...)
      is done once no other job it watches is still queued or running: the launcher, which waits
      for the jobs in order and stops at the first without a result, then fails that point having
      let the others end.
    """

    INCOMPLETE = ("READY", "PENDING", "RUNNING", "UNKNOWN", "REQUEUED", "COMPLETING", "PREEMPTED")

    def update(self) -> None:
        command = self._make_command()
        if command is None:
            return
        self._num_calls += 1
        try:
            self._output = subprocess.check_output(command, stderr=subprocess.PIPE)
            self._info_dict.update(self.read_info(self._output))
        except (OSError, subprocess.CalledProcessError) as error:
            detail = (getattr(error, "stderr", None) or b"").decode().strip()
            logger.warning("sacct failed (%s %s); job states from squeue", error, detail)
            self._info_dict.update(self._queue_states())
        self._last_status_check = time.time()
        for job_id in self._registered - self._finished:
            if self.is_done(job_id, mode="cache"):
                self._finished.add(job_id)

    def _queue_states(self) -> dict[str, dict[str, str]]:
        """``{job_id: {"State": ...}}`` of the unfinished jobs from ``squeue``; LOST for those it no longer lists."""
        waiting = self._registered - self._finished
        ids = ",".join(sorted({job_id.split("_")[0] for job_id in waiting}))
        command = ["squeue", "--noheader", "--array", "--format=%i|%T", f"--jobs={ids}"]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0 and "Invalid job id" not in result.stderr:  # (a single id that is gone)
            logger.warning("squeue failed (%s); job states unknown", result.stderr.strip())
            return {}
        listed = dict(line.split("|", 1) for line in result.stdout.split() if "|" in line)
        return {job_id: {"State": listed.get(job_id, LOST)} for job_id in waiting}

    def is_done(self, job_id: str, mode: str = "standard") -> bool:
        state = self.get_state(job_id, mode=mode).upper()
        if state in self.INCOMPLETE:
            return False
        if state.startswith("COMPLETED"):
            return True
        others = self._registered - self._finished - {job_id}
        others -= {job.split("_")[0] for job in self._registered if "_" in job}  # an array's own id: no state
        return not any(self.get_state(other, mode="cache").upper() in self.INCOMPLETE for other in others)


def install_lost_job_watcher() -> None:
    """Make submitit's SLURM jobs (a class attribute, shared by all) use :class:`LostJobWatcher`, in this process."""
    if not isinstance(SlurmJob.watcher, LostJobWatcher):
        SlurmJob.watcher = LostJobWatcher(delay_s=SlurmJob.watcher._delay_s)
