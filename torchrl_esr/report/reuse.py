"""Runs of another sweep counted as this sweep's: ``recipes/report.py SWEEP --reuse OTHER:rlpd,sac``.

A grid that varies only the offline phase (``claim_settled``: the claim at 10x its offline budget)
need not run again the methods that do not pre-train (RLPD, SAC from scratch): their runs do not
depend on the offline budget, so the finished runs of the grid that has them (``claim``) stand
for them. A grid that adds methods at the same settings (``expansion_screen_walker``: candidates
beside ``claim_settled``'s methods) need not run again the methods it compares with, pre-training
ones included, where their offline phase is this sweep's too. That is sound only where those runs
saw what this sweep's runs see, so each reused run is compared with this sweep's own runs of its
pair and level (with all of them where none is of its pair and level), setting by setting, on the
stored ``config.yaml`` of both: :data:`ONLINE_SECTIONS` (the env pair, the dataset, the fine-tuning,
evaluation and network settings, and the scale), and for a run that pre-trained
:data:`PRETRAINING_SECTIONS` too. A difference, a reused method that also belongs to this sweep's
own grid, or one without a finished run there is refused with a :class:`ReuseError` naming the fix.

The other sweep is read as any sweep (:func:`~torchrl_esr.report.grid.scan_sweep`, its folders or
its pack); nothing is copied between the two.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from torchrl_esr.config.schema import added_settings
from torchrl_esr.report.grid import RunRecord, Sweep
from torchrl_esr.runs.run_dir import config_differences

__all__ = ["ONLINE_SECTIONS", "PRETRAINING_SECTIONS", "Reuse", "ReuseError", "parse_reuse", "reuse_runs"]

ONLINE_SECTIONS = ("env", "dataset", "finetune", "eval", "network", "scale_name")
PRETRAINING_SECTIONS = ("pretrain",)  # compared too for a reused run that pre-trained
SOUNDNESS = "they do not pre-train, so their runs do not depend on this sweep's offline budget"
SOUNDNESS_PRETRAINED = "their offline and online phases have this sweep's settings"


class ReuseError(ValueError):
    """A reuse that would count runs unlike this sweep's, with the setting, both values and the fix."""


@dataclass(frozen=True)
class Reuse:
    """Methods whose finished runs are taken from another sweep; ``runs`` counts them once taken."""

    sweep: Path
    methods: tuple[str, ...]
    runs: int = 0
    pretrained: bool = False  # some reused run pre-trained: its offline phase was compared too

    @property
    def why(self) -> str:
        return SOUNDNESS_PRETRAINED if self.pretrained else SOUNDNESS

    def sentence(self) -> str:
        """The line of ``report.md`` that says where those runs come from and why that is sound."""
        sections = ONLINE_SECTIONS + (PRETRAINING_SECTIONS if self.pretrained else ())
        return (
            f"Runs of {', '.join(self.methods)} ({self.runs} finished) come from `{self.sweep}` (`--reuse`): "
            f"{self.why}; their {', '.join(sections)} settings equal this sweep's runs' (checked)."
        )

    def as_dict(self) -> dict:
        return {"sweep": str(self.sweep), "methods": list(self.methods), "runs": self.runs, "why": self.why}


def parse_reuse(text: str) -> Reuse:
    """``SWEEP:METHOD[,METHOD...]`` as a :class:`Reuse`."""
    sweep, _, methods = text.rpartition(":")
    names = tuple(name for name in methods.split(",") if name)
    if not sweep or not names:
        raise ReuseError(f"--reuse {text}: give SWEEP:METHOD[,METHOD...], e.g. benchmarks/results/claim:rlpd,sac")
    return Reuse(Path(sweep), names)


def _offline_steps(record: RunRecord) -> int:
    return int(((record.summary or {}).get("offline") or {}).get("gradient_steps") or 0)


def _compared(config: Mapping, sections: Sequence[str]) -> dict:
    """``config``'s ``sections``, a setting added since it was stored holding the value that behaves as its
    absence did (:func:`~torchrl_esr.config.schema.added_settings`): either side may be the older run."""
    compared = {section: config.get(section) for section in sections}
    for key, neutral in added_settings().items():
        section, _, name = key.partition(".")
        values = compared.get(section)
        if isinstance(values, Mapping) and name not in values:
            compared[section] = {**values, name: neutral}
    return compared


def _differences(reused: RunRecord, own: Sequence[RunRecord]) -> str | None:
    """Every compared setting (:data:`ONLINE_SECTIONS`, and :data:`PRETRAINING_SECTIONS` for a run that
    pre-trained) in which ``reused`` differs from the first of ``own`` it differs from (the comparison a
    resumed run makes, :func:`~torchrl_esr.runs.run_dir.config_differences`)."""
    sections = ONLINE_SECTIONS + (PRETRAINING_SECTIONS if _offline_steps(reused) else ())
    theirs = _compared(reused.config, sections)
    for record in own:
        differ = config_differences(_compared(record.config, sections), theirs)
        if differ:
            return f"{', '.join(f'`{d}`' for d in differ)} (this sweep's run `{record.path}` -> `{reused.path}`)"
    return None


def _own_methods(sweep: Sweep) -> set[str]:
    return {record.point.method for record in sweep.records + sweep.unexpected + sweep.duplicates}


def _taken(reuse: Reuse, other: Sweep) -> list[RunRecord]:
    """The finished runs of ``reuse.methods`` in ``other``, refused when a method has none."""
    finished = [r for r in other.records + other.unexpected if r.status == "finished"]
    for method in reuse.methods:
        if not any(record.point.method == method for record in finished):
            found = sorted({record.point.method for record in finished}) or ["none"]
            raise ReuseError(
                f"--reuse {reuse.sweep}:{method}: {method} has no finished run in {reuse.sweep} "
                f"(its methods with finished runs: {', '.join(found)}); name one of those, or run {method} first."
            )
    return [record for record in finished if record.point.method in reuse.methods]


def _check(reused: RunRecord, sweep: Sweep, reuse: Reuse) -> None:
    """Refuse a reused run whose online phase (and, had it pre-trained, its offline phase) differs from this
    sweep's own runs'."""
    what = f"--reuse {reuse.sweep}:{reused.point.method}"
    begun = [r for r in sweep.records if r.config]
    if not begun:
        raise ReuseError(
            f"{what}: no run of this sweep ({sweep.path}) has a config.yaml to compare `{reused.path}` with; "
            "reuse runs once one of this sweep's runs has begun."
        )
    same_cell = [r for r in begun if r.point.cell == reused.point.cell]
    difference = _differences(reused, same_cell or begun)
    if difference is not None:
        raise ReuseError(
            f"{what}: {difference}; the {'offline or online' if _offline_steps(reused) else 'online'} phase "
            "differs, so those runs would not be this sweep's. Reuse a "
            f"sweep run with this sweep's settings, or run {reused.point.method} in this sweep."
        )


def reuse_runs(sweep: Sweep, reuse: Reuse, other: Sweep) -> tuple[Sweep, Reuse]:
    """``sweep`` with the finished runs of ``reuse.methods`` from ``other`` among its records, checked.

    Returns the merged sweep and ``reuse`` with its count of runs taken.

    Raises:
        ReuseError: when a method is also this sweep's own, has no finished run in ``other``, or a run
            of it differs from this sweep's runs in a compared setting.
    """
    shared = sorted(set(reuse.methods) & _own_methods(sweep))
    if shared:
        raise ReuseError(
            f"--reuse {reuse.sweep}:{','.join(reuse.methods)}: {', '.join(shared)} already in {sweep.path}'s own "
            "grid; reuse only methods this sweep does not run (drop them from --reuse)."
        )
    taken = _taken(reuse, other)
    for record in taken:
        _check(record, sweep, reuse)
    merged = replace(sweep, records=sorted(sweep.records + taken, key=lambda record: record.point))
    return merged, replace(reuse, runs=len(taken), pretrained=any(_offline_steps(record) for record in taken))
