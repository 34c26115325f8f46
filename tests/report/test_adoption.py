import importlib.util
import json
from pathlib import Path

import pytest

from torchrl_esr.report.adoption import adopt_across_families
from torchrl_esr.report.statistics import ALL_SHARED

SCRIPT = Path(__file__).resolve().parents[2] / "recipes" / "adopt_variant.py"
_spec = importlib.util.spec_from_file_location("adopt_variant", SCRIPT)
adopt_variant = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(adopt_variant)
main = adopt_variant.main

PAIRS = ["reacher · medium-replay", "reacher_tl_tr · medium-replay"]


def report(final, area, p_area_vs_sac, *, envs=PAIRS, unfinished=()):
    """A report.json of 2 points per method: ``final``/``area``: method -> IQM pooled over ``envs``."""
    methods = sorted({*final, "sac"})
    points = [
        {"method": m, "status": "missing" if (m, seed) in unfinished else "finished"}
        for m in methods
        for seed in (0, 1)
    ]

    def section(values):
        def pooled(value):
            return {"online": {"iqm": value, "iqm_ci": [value - 1, value + 1]}}

        if len(envs) == 1:  # a one-pair report keeps only the pair's cell
            return {
                "envs": envs,
                "algos": {m: {"envs": {envs[0]: pooled(v)}, "overall": None} for m, v in values.items()},
            }
        return {"envs": envs, "algos": {m: {"envs": {}, "overall": pooled(v)} for m, v in values.items()}}

    cell = envs[0] if len(envs) == 1 else ALL_SHARED
    return {
        "points": points,
        "final": section(final),
        "area_under_curve": section(area),
        "probability_of_improvement_area": [
            {"x": m, "y": "sac", "cell": cell, "probability": p} for m, p in p_area_vs_sac.items()
        ]
        + [{"x": m, "y": "sac", "cell": envs[0], "probability": 0.0} for m in p_area_vs_sac if len(envs) > 1],
    }


INCUMBENTS_REACHER = {"esr": (700.0, 300.0), "esr_plus": (900.0, 650.0)}  # (final, area): esr_plus is the bar
INCUMBENTS_WALKER = {"esr": (540.0, 450.0), "esr_plus": (390.0, 310.0)}  # esr is the bar


def family(incumbents, candidates, p, **kwargs):
    rows = {**incumbents, **candidates}
    return report({m: f for m, (f, _) in rows.items()}, {m: a for m, (_, a) in rows.items()}, p, **kwargs)


def test_a_candidate_at_or_above_the_better_incumbent_on_every_measure_and_family_is_adopted():
    reacher = family(INCUMBENTS_REACHER, {"a": (900.0, 660.0), "b": (950.0, 700.0)}, {"a": 0.8, "b": 0.75})
    walker = family(INCUMBENTS_WALKER, {"a": (560.0, 470.0), "b": (540.0, 460.0)}, {"a": 0.9, "b": 0.8}, envs=PAIRS[:1])
    adoption = adopt_across_families({"reacher": reacher, "walker": walker}, ["a", "b"])
    # equal to the bar qualifies (a's reacher final 900 = esr_plus's; b's walker final 540 = esr's); the
    # threshold is inclusive (b: 0.75); of the two, b has the higher mean area IQM (580 > 565)
    assert adoption.bar("reacher", "final_iqm") == 900.0 and adoption.bar("walker", "area_iqm") == 450.0
    assert adoption.failures("a") == [] and adoption.failures("b") == []
    assert adoption.qualified == ["b", "a"] and adoption.adopted == "b"
    assert adoption.verdict().startswith("**b** meets every condition") and adoption.verdict().endswith("adopted.")


def test_one_family_below_the_bar_or_a_weak_win_over_sac_rejects_the_candidate_naming_why():
    reacher = family(INCUMBENTS_REACHER, {"a": (950.0, 640.0), "b": (950.0, 700.0)}, {"a": 0.9, "b": 0.7})
    walker = family(INCUMBENTS_WALKER, {"a": (600.0, 500.0), "b": (600.0, 500.0)}, {"a": 0.9, "b": 0.9}, envs=PAIRS[:1])
    adoption = adopt_across_families({"reacher": reacher, "walker": walker}, ["a", "b"])
    assert adoption.failures("a") == ["reacher: area IQM 640.0 < 650.0"]
    assert adoption.failures("b") == ["reacher: P(> sac), area, 0.70 < 0.75"]
    assert adoption.adopted is None and adoption.qualified == []
    assert "none is adopted, and the current settings stay" in adoption.verdict()
    assert "| a | reacher: area IQM 640.0 < 650.0 |" in adoption.markdown()


def test_unfinished_points_make_the_verdict_provisional():
    reacher = family(INCUMBENTS_REACHER, {"a": (950.0, 700.0)}, {"a": 0.9}, unfinished={("a", 1)})
    walker = family(INCUMBENTS_WALKER, {"a": (600.0, 500.0)}, {"a": 0.9}, envs=PAIRS[:1])
    adoption = adopt_across_families({"reacher": reacher, "walker": walker}, ["a"])
    assert adoption.qualified == ["a"] and adoption.adopted is None
    assert adoption.verdict().startswith("Provisional, 1 grid points") and "would be adopted" in adoption.verdict()


def test_a_method_missing_from_a_family_is_refused_by_name(tmp_path, capsys):
    reacher = family(INCUMBENTS_REACHER, {"a": (950.0, 700.0)}, {"a": 0.9})
    walker = family(INCUMBENTS_WALKER, {}, {}, envs=PAIRS[:1])
    with pytest.raises(ValueError, match="'a' has no grid point"):
        adopt_across_families({"reacher": reacher, "walker": walker}, ["a"])
    (tmp_path / "r.json").write_text(json.dumps(reacher))
    (tmp_path / "w.json").write_text(json.dumps(walker))
    assert main([f"reacher={tmp_path / 'r.json'}", f"walker={tmp_path / 'w.json'}", "--candidates", "a"]) == 2
    assert "'a' has no grid point" in capsys.readouterr().err


def test_the_command_writes_the_record(tmp_path):
    reacher = family(INCUMBENTS_REACHER, {"a": (950.0, 700.0)}, {"a": 0.9})
    walker = family(INCUMBENTS_WALKER, {"a": (600.0, 500.0)}, {"a": 0.9}, envs=PAIRS[:1])
    (tmp_path / "r.json").write_text(json.dumps(reacher))
    (tmp_path / "w.json").write_text(json.dumps(walker))
    out = tmp_path / "record" / "adoption.md"
    args = [f"reacher={tmp_path / 'r.json'}", f"walker={tmp_path / 'w.json'}", "--candidates", "a", "--out", str(out)]
    assert main(args) == 0
    assert "**a** meets every condition on every family: adopted." in out.read_text()
