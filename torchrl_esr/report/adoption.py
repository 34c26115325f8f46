"""A candidate adopted only if it holds on every family of task pairs: issue 46's rule, fixed before its runs.

The rule (``docs/method.md`` section 2.11, written into ``recipes/config/experiment/expansion_screen_*.yaml``
before any run of the screen): a candidate is adopted as the project's improved variant only if, on each
family's report,

- its IQM of the final online score is at least the better of the incumbents' (``esr``, ``esr_plus``),
- its IQM of the area under the online curve is at least the better of the incumbents' too, and
- P(candidate > ``sac``) of the area, pooled over the family's pairs, is at least 0.75.

Of several that qualify, the one with the highest mean over the families of its area IQM wins. A verdict
on reports with unfinished points of these methods is marked provisional.

    python recipes/adopt_variant.py reacher=multirun/expansion_screen_reacher/report/report.json \\
        walker=multirun/expansion_screen_walker/report/report.json
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from torchrl_esr.report.statistics import ALL_SHARED

__all__ = ["Adoption", "FamilyReading", "adopt_across_families"]


@dataclass(frozen=True)
class FamilyReading:
    """One method's numbers on one family's report; ``None`` where the report has none yet."""

    method: str
    final_iqm: float | None
    area_iqm: float | None
    p_area_vs_baseline: float | None  # P(method > baseline) of the area, pooled over the family's pairs
    finished: int
    points: int


@dataclass(frozen=True)
class Adoption:
    """The rule applied to every family: each candidate's readings, the incumbents' and the verdict."""

    candidates: tuple[str, ...]
    incumbents: tuple[str, ...]
    baseline: str
    threshold: float
    readings: Mapping[str, Mapping[str, FamilyReading]]  # family -> method -> reading

    @property
    def families(self) -> list[str]:
        return list(self.readings)

    @property
    def complete(self) -> bool:
        """Every grid point of every candidate and incumbent has finished on every family."""
        return all(r.finished == r.points for family in self.readings.values() for r in family.values())

    def bar(self, family: str, measure: str) -> float | None:
        """The better of the incumbents' IQMs of ``measure`` (``"final_iqm"`` or ``"area_iqm"``) on ``family``."""
        values = [getattr(self.readings[family][m], measure) for m in self.incumbents]
        return None if any(v is None for v in values) else max(values)

    def failures(self, candidate: str) -> list[str]:
        """Why ``candidate`` does not qualify (empty: it does), one reason per unmet condition and family."""
        reasons = []
        for family in self.families:
            reading = self.readings[family][candidate]
            for measure, label in (("final_iqm", "final IQM"), ("area_iqm", "area IQM")):
                value, bar = getattr(reading, measure), self.bar(family, measure)
                if value is None or bar is None:
                    reasons.append(f"{family}: no {label} yet")
                elif value < bar:
                    reasons.append(f"{family}: {label} {value:.1f} < {bar:.1f}")
            p = reading.p_area_vs_baseline
            if p is None:
                reasons.append(f"{family}: no P(> {self.baseline}) yet")
            elif p < self.threshold:
                reasons.append(f"{family}: P(> {self.baseline}), area, {p:.2f} < {self.threshold}")
        return reasons

    def mean_area(self, candidate: str) -> float | None:
        areas = [self.readings[family][candidate].area_iqm for family in self.families]
        return None if any(a is None for a in areas) else sum(areas) / len(areas)

    @property
    def qualified(self) -> list[str]:
        """The candidates that meet every condition on every family, the highest mean area IQM first."""
        passing = [c for c in self.candidates if not self.failures(c)]
        return sorted(passing, key=lambda c: -self.mean_area(c))

    @property
    def adopted(self) -> str | None:
        """The rule's choice on reports whose every point has finished, else ``None``."""
        return self.qualified[0] if self.complete and self.qualified else None

    def verdict(self) -> str:
        qualified = self.qualified
        if qualified:
            text = f"**{qualified[0]}** meets every condition on every family"
            if len(qualified) > 1:
                text += f" and has the highest mean area IQM of those that do ({', '.join(qualified)})"
            text += ": adopted." if self.complete else ": it would be adopted."
        else:
            text = "no candidate meets every condition on every family: " + (
                "none is adopted, and the current settings stay." if self.complete else "none would be adopted."
            )
        if self.complete:
            return text[0].upper() + text[1:]
        unfinished = sum(r.points - r.finished for family in self.readings.values() for r in family.values())
        return f"Provisional, {unfinished} grid points of these methods have not finished; on the runs so far, {text}"

    def markdown(self) -> str:
        lines = [
            "## Adoption across the families",
            "",
            f"Rule (docs/method.md section 2.11): on each family, the candidate's final IQM and area IQM are each at "
            f"least the better of {' and '.join(f'`{m}`' for m in self.incumbents)}'s, and P(candidate > "
            f"`{self.baseline}`) of the area, pooled over the family's pairs, is at least {self.threshold}; "
            "of several, the highest mean area IQM over the families wins.",
            "",
            "| method | family | final IQM | area IQM | P(> " + self.baseline + "), area | runs finished |",
            "|---|---|---|---|---|---|",
        ]
        for method in (*self.incumbents, *self.candidates):
            for family in self.families:
                r = self.readings[family][method]
                lines.append(
                    f"| {method} | {family} | {_fmt(r.final_iqm, 1)} | {_fmt(r.area_iqm, 1)} | "
                    f"{_fmt(r.p_area_vs_baseline, 2)} | {r.finished} / {r.points} |"
                )
        lines += ["", "| candidate | unmet conditions |", "|---|---|"]
        for candidate in self.candidates:
            lines.append(f"| {candidate} | {'; '.join(self.failures(candidate)) or 'none'} |")
        lines += ["", self.verdict(), ""]
        return "\n".join(lines)


def _fmt(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _pooled_online(section: Mapping, method: str) -> float | None:
    """A method's online IQM over every (pair, seed) run of a report's section (``final``, ``area_under_curve``):
    its ``overall`` aggregate, or its only pair's in a one-pair report."""
    entry = section["algos"].get(method)
    if not entry:
        return None
    envs = section["envs"]
    pooled = entry["envs"].get(envs[0]) if len(envs) == 1 else entry.get("overall")
    online = (pooled or {}).get("online")
    return None if online is None else float(online["iqm"])


def _probability(report: Mapping, x: str, y: str) -> float | None:
    envs = report["area_under_curve"]["envs"]
    cell = envs[0] if len(envs) == 1 else ALL_SHARED  # a one-pair report pools nothing
    for item in report["probability_of_improvement_area"]:
        if item["x"] == x and item["y"] == y and item["cell"] == cell:
            return float(item["probability"])
    return None


def _reading(report: Mapping, method: str, baseline: str) -> FamilyReading:
    mine = [p for p in report["points"] if p["method"] == method]
    if not mine:
        known = sorted({p["method"] for p in report["points"]})
        raise ValueError(
            f"{method!r} has no grid point in the report of {report.get('sweep', 'this family')} "
            f"(methods: {', '.join(known)}); add its runs (or --reuse them) and report again."
        )
    return FamilyReading(
        method=method,
        final_iqm=_pooled_online(report["final"], method),
        area_iqm=_pooled_online(report["area_under_curve"], method),
        p_area_vs_baseline=_probability(report, method, baseline),
        finished=sum(p["status"] == "finished" for p in mine),
        points=len(mine),
    )


def adopt_across_families(
    reports: Mapping[str, Mapping],
    candidates: Sequence[str],
    *,
    incumbents: Sequence[str] = ("esr", "esr_plus"),
    baseline: str = "sac",
    threshold: float = 0.75,
) -> Adoption:
    """Apply the rule to ``reports`` (family name -> the dict of its ``report.json``).

    Raises:
        ValueError: a candidate, incumbent or the baseline has no grid point in some family's report.
    """
    for report in reports.values():
        _reading(report, baseline, baseline)  # the baseline needs runs on every family too
    methods = (*incumbents, *candidates)
    readings = {family: {m: _reading(report, m, baseline) for m in methods} for family, report in reports.items()}
    return Adoption(tuple(candidates), tuple(incumbents), baseline, threshold, readings)
