"""``python recipes/evaluate_run.py RUN_DIR``: a finished tiny run's final agent evaluated again."""

import json
import runpy
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml
from recipe_run import REPO, run_recipe
from test_esr_recipe import TINY
from test_readme import commands

from torchrl_esr.errors import ConfigError
from torchrl_esr.train.reevaluate import REEVALUATION_SEED_OFFSET, evaluate_run

EPISODES = 3  # the run's own evaluations: batched, each episode from its own start
# the run's evaluations are seeded seed + 10_000 + step offline, seed + 20_000 + frames online (make_task_envs)
OFFLINE_EVAL_SEED, ONLINE_EVAL_SEED = 10_000, 20_000


@pytest.fixture(scope="module")
def finished_run(minari_root, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("evaluate_run") / "run"
    run_recipe("env=reacher", f"dataset.root={minari_root}", f"run_dir={run_dir}", f"eval.episodes={EPISODES}", *TINY)
    return run_dir, json.loads((run_dir / "summary.json").read_text())


def evaluate_cli(*args):
    return subprocess.run(
        [sys.executable, "recipes/evaluate_run.py", *map(str, args)], cwd=REPO, capture_output=True, text=True
    )


@pytest.mark.parametrize("phase", ["online", "offline"])
def test_the_runs_own_episodes_give_its_logged_final_evaluation(finished_run, phase):
    """The rebuilt agent, envs and normalisation are the run's: its last evaluation's episodes give its return."""
    run_dir, summary = finished_run
    last_step, logged = summary[phase]["evals"][-1]
    offset = ONLINE_EVAL_SEED if phase == "online" else OFFLINE_EVAL_SEED
    result = evaluate_run(run_dir, episodes=EPISODES, phase=phase, eval_seed=summary["seed"] + offset + last_step)
    assert result["task"] == summary[phase]["task"] and result["episodes"] == EPISODES
    assert len(set(result["returns"])) == EPISODES  # distinct episodes: the comparison below says something
    np.testing.assert_allclose(result["return"], logged["return"], rtol=1e-6)
    np.testing.assert_allclose(result["return_std"], logged["return_std"], rtol=1e-5)
    assert result["logged_return"] == logged["return"] and result["logged_episodes"] == EPISODES
    assert result["step"] == summary["offline"]["gradient_steps"]
    assert result["frames"] == (summary["online"]["frames"] if phase == "online" else 0)


def test_the_command_writes_each_episodes_return_and_never_overwrites(finished_run, tmp_path):
    run_dir, summary = finished_run
    out = tmp_path / "evaluation.json"
    done = evaluate_cli(run_dir, "--episodes", 4, "--out", out)
    assert done.returncode == 0, done.stderr[-4000:]
    result = json.loads(out.read_text())
    assert result["phase"] == "online" and result["episodes"] == 4 and len(result["returns"]) == 4
    assert result["eval_seed"] == summary["seed"] + REEVALUATION_SEED_OFFSET
    assert result["return"] == pytest.approx(np.mean(result["returns"]))
    assert result["return_std"] == pytest.approx(np.std(result["returns"]))
    assert result["frames"] == summary["online"]["frames"] and result["agent"].startswith(str(run_dir / "checkpoints"))
    assert f"return {result['return']:.2f}" in done.stdout and str(out) in done.stdout

    written = out.read_text()
    again = evaluate_cli(run_dir, "--out", out)
    assert again.returncode == 2 and f"{out} exists already" in again.stderr and "--out" in again.stderr
    assert "Traceback" not in again.stderr and out.read_text() == written


def test_each_phase_is_written_into_the_run_folder_under_its_own_name(finished_run, tmp_path):
    run_dir, _ = finished_run
    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    done = evaluate_cli(copy, "--phase", "offline", "--episodes", 1)
    assert done.returncode == 0, done.stderr[-4000:]
    assert json.loads((copy / "pretrained_evaluation.json").read_text())["phase"] == "offline"
    assert not (copy / "final_evaluation.json").exists()  # where the final agent's goes: report.py reads both


def test_a_folder_of_runs_evaluates_each_finished_run_not_evaluated_yet_and_names_those_it_cannot(
    finished_run, tmp_path
):
    run_dir, _ = finished_run
    sweep = tmp_path / "sweep"
    for name in ("seed=0", "seed=1", "seed=2"):
        shutil.copytree(run_dir, sweep / name, ignore=shutil.ignore_patterns("final_evaluation.json"))
    (sweep / "seed=1" / "final_evaluation.json").write_text('{"kept": true}')  # evaluated already
    shutil.rmtree(sweep / "seed=2" / "checkpoints")  # finished, but its final agent is gone
    shutil.copytree(
        run_dir, sweep / "running", ignore=shutil.ignore_patterns("summary.json", "final_*")
    )  # not finished

    done = evaluate_cli(sweep, "--episodes", 1)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"{sweep}: 3 finished runs, 1 evaluated already, 2 to evaluate" in done.stdout
    assert json.loads((sweep / "seed=0" / "final_evaluation.json").read_text())["episodes"] == 1
    assert (sweep / "seed=1" / "final_evaluation.json").read_text() == '{"kept": true}'
    assert f"skipped {sweep / 'seed=2'}: {sweep / 'seed=2'} holds no checkpoint" in done.stderr
    assert "1 of 2 runs could not be evaluated (named above): seed=2" in done.stderr
    assert not (sweep / "seed=2" / "final_evaluation.json").exists()
    assert not (sweep / "running" / "final_evaluation.json").exists()

    refused = evaluate_cli(sweep, "--out", tmp_path / "one.json")
    assert refused.returncode == 2 and "--out names one file" in refused.stderr


def test_a_folder_without_summary_is_refused(finished_run, tmp_path):
    run_dir, _ = finished_run
    unfinished = tmp_path / "unfinished"
    shutil.copytree(run_dir, unfinished, ignore=shutil.ignore_patterns("summary.json", "final_evaluation.json"))
    refused = evaluate_cli(unfinished)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert f"{unfinished} holds no finished run (no summary.json" in refused.stderr and "resume=true" in refused.stderr
    assert not (unfinished / "final_evaluation.json").exists()


def test_a_checkpoint_before_the_runs_end_is_refused(finished_run, tmp_path):
    run_dir, summary = finished_run
    longer = tmp_path / "longer"
    shutil.copytree(run_dir, longer)
    config = yaml.safe_load((longer / "config.yaml").read_text())
    config["finetune"]["frames"] *= 2  # as if the run went on after its last checkpoint
    (longer / "config.yaml").write_text(yaml.safe_dump(config))
    held = f"phase 'done' at {summary['offline']['gradient_steps']} gradient steps and {summary['online']['frames']}"
    with pytest.raises(ConfigError, match=f"is not the run's end: it holds {held} online frames"):
        evaluate_run(longer, episodes=1)


def test_documented_commands_parse():
    documented = commands("recipes/evaluate_run.py")
    parse_args = runpy.run_path(str(REPO / "recipes" / "evaluate_run.py"), run_name="evaluate_run")["parse_args"]
    assert len(documented) >= 2  # docs/grids.md's
    for doc, args in documented:
        parsed = parse_args(args)
        assert str(parsed.run_dir) == args[0] and parsed.episodes == int(args[args.index("--episodes") + 1]), doc
