"""A pre-registered choice among variants of a sweep, applied to its report (``report.json``).

The rule (``docs/method.md`` section 2.9, fixed before the exploration screen had finished): among
the variants compared with a reference method, the one with the highest IQM of the area under the
online curve, pooled over every (pair, seed) run, is chosen; it is adopted if its probability of
improvement over the reference, pooled over the pairs, is above a threshold (0.5) for the area and
for the final score. A verdict on a grid with unfinished points is marked provisional.

    python recipes/report.py benchmarks/results/exploration_screen --select-against esr
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from torchrl_esr.report.statistics import ALL_SHARED

__all__ = ["Candidate", "Selection", "select_variant"]


@dataclass(frozen=True)
class Candidate:
    """One variant's numbers against the reference; ``None`` where the report has none."""

    method: str
    area_iqm: float | None
    area_ci: tuple[float, float] | None
    finished: int
    points: int
    p_area: float | None  # P(variant > reference) of the area, pooled over the pairs
    p_final: float | None  # the same of the final online score


@dataclass(frozen=True)
class Selection:
    """The rule applied: the candidates best first, the chosen one and whether it is adopted."""

    reference: str
    threshold: float
    candidates: tuple[Candidate, ...]
    reference_finished: int
    reference_points: int

    @property
    def complete(self) -> bool:
        """Every grid point of the reference and of every candidate has finished."""
        return self.reference_finished == self.reference_points and all(c.finished == c.points for c in self.candidates)

    @property
    def best(self) -> Candidate | None:
        """The candidate with the highest area IQM (``None`` when none has one on every pair)."""
        ranked = [c for c in self.candidates if c.area_iqm is not None]
        return ranked[0] if ranked else None

    @property
    def passes(self) -> bool:
        """The best candidate clears the threshold for the area and the final score, on the runs so far."""
        best = self.best
        return (
            best is not None
            and best.p_area is not None
            and best.p_final is not None
            and best.p_area > self.threshold
            and best.p_final > self.threshold
        )

    @property
    def adopted(self) -> bool:
        """The rule's verdict: it passes on a grid whose every point has finished."""
        return self.complete and self.passes

    def verdict(self) -> str:
        best, ref = self.best, self.reference
        if best is None:
            text = "no candidate has an area on every pair yet; nothing can be chosen."
        elif self.passes:
            text = (
                f"**{best.method}** has the highest area IQM and P({best.method} > {ref}) is above "
                f"{self.threshold} for the area ({best.p_area:.2f}) and the final score ({best.p_final:.2f})"
            )
            text += ": adopted." if self.complete else ": it would be adopted."
        else:
            text = (
                f"**{best.method}** has the highest area IQM, but P({best.method} > {ref}) is "
                f"{_fmt(best.p_area)} for the area and {_fmt(best.p_final)} for the final score, not both above "
                f"{self.threshold}: no variant " + ("is adopted." if self.complete else "would be adopted.")
            )
        if self.complete:
            return text[0].upper() + text[1:]
        unfinished = self.reference_points - self.reference_finished
        unfinished += sum(c.points - c.finished for c in self.candidates)
        return f"Provisional, {unfinished} grid points of these methods have not finished; on the runs so far, " + text

    def markdown(self) -> str:
        ref = self.reference
        lines = [
            f"## Selection against `{ref}`",
            "",
            "Rule (docs/method.md section 2.9): the variant with the highest IQM of the area under the online "
            "curve over all its (pair, seed) runs; adopted if P(variant > "
            f"{ref}), pooled over the pairs, is above {self.threshold} for the area and for the final score.",
            "",
            f"| variant | area IQM [95% CI] | runs finished | P(variant > {ref}), area | P(variant > {ref}), final |",
            "|---|---|---|---|---|",
        ]
        for c in self.candidates:
            area = "-" if c.area_iqm is None else f"{c.area_iqm:.1f} [{c.area_ci[0]:.1f}, {c.area_ci[1]:.1f}]"
            lines.append(f"| {c.method} | {area} | {c.finished} / {c.points} | {_fmt(c.p_area)} | {_fmt(c.p_final)} |")
        lines += ["", f"`{ref}` itself: {self.reference_finished} / {self.reference_points} runs finished.", ""]
        lines += [self.verdict(), ""]
        return "\n".join(lines)


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _pooled(improvements: Sequence[Mapping], x: str, y: str, cell: str) -> float | None:
    for item in improvements:
        if item["x"] == x and item["y"] == y and item["cell"] == cell:
            return float(item["probability"])
    return None


def _area(entry: Mapping | None, single_env: str | None) -> Mapping | None:
    """A method's area aggregate over every (pair, seed) run: its only cell in a one-pair sweep."""
    if not entry:
        return None
    pooled = entry["envs"].get(single_env) if single_env is not None else entry.get("overall")
    return (pooled or {}).get("online")


def select_variant(
    report: Mapping, reference: str = "esr", *, candidates: Sequence[str] | None = None, threshold: float = 0.5
) -> Selection:
    """Apply the rule to ``report`` (the dict of ``report.json``) for ``candidates`` (default: every
    other method of the sweep).

    Raises:
        ValueError: ``reference`` (or a named candidate) is not a method of the sweep.
    """
    points = report["points"]
    methods = sorted({p["method"] for p in points})
    if reference not in methods:
        raise ValueError(f"{reference!r} is not a method of this sweep (methods: {', '.join(methods)}).")
    names = [m for m in methods if m != reference] if candidates is None else list(candidates)
    unknown = [m for m in names if m not in methods]
    if unknown:
        raise ValueError(f"{', '.join(unknown)}: not methods of this sweep (methods: {', '.join(methods)}).")

    def counts(method: str) -> tuple[int, int]:
        mine = [p for p in points if p["method"] == method]
        return sum(p["status"] == "finished" for p in mine), len(mine)

    area = report.get("area_under_curve") or {"envs": [], "algos": {}}
    single_env = area["envs"][0] if len(area["envs"]) == 1 else None  # the report pools only over several
    cell = single_env or ALL_SHARED
    rows = []
    for method in names:
        online = _area(area["algos"].get(method), single_env)
        rows.append(
            Candidate(
                method=method,
                area_iqm=None if online is None else float(online["iqm"]),
                area_ci=None if online is None else (float(online["iqm_ci"][0]), float(online["iqm_ci"][1])),
                finished=counts(method)[0],
                points=counts(method)[1],
                p_area=_pooled(report["probability_of_improvement_area"], method, reference, cell),
                p_final=_pooled(report["probability_of_improvement"], method, reference, cell),
            )
        )
    rows.sort(key=lambda c: (c.area_iqm is None, -(c.area_iqm or 0.0), c.method))
    return Selection(reference, threshold, tuple(rows), *counts(reference))
