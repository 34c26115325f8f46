"""The real command, ``python recipes/esr_o2o.py ...``, run as a subprocess on generated data."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import h5py
import numpy as np
import pytest
from recipe_config import settings
from recipe_run import run_recipe

from torchrl_esr.data import DatasetError, write_dataset
from torchrl_esr.data.collect import TD3Settings, random_transitions
from torchrl_esr.errors import ConfigError
from torchrl_esr.report import read_scalars
from torchrl_esr.runs.checkpoint import latest_checkpoint, read_progress
from torchrl_esr.runs.pretrained import read_pretrained
from torchrl_esr.train.builders import offline_dataset
from torchrl_esr.train.task_checks import check_run

REPO = Path(__file__).resolve().parents[2]
TINY = ["scale=tiny", "pretrain.steps=40", "progress=false", "threads=1"]  # tiny: 1 update per 10 frames online


def test_dmc_pair_writes_summary_checkpoints_plot_and_metrics(minari_root, tmp_path):
    run_dir = tmp_path / "run"
    run_recipe(
        "env=reacher",
        f"dataset.root={minari_root}",
        f"run_dir={run_dir}",
        "finetune.frames=2000",
        "finetune.eval_every=1000",
        *TINY,
    )

    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["env"] == "reacher" and summary["algo"] == "esr" and summary["seed"] == 0
    assert summary["offline"]["task"] == "top_left" and summary["online"]["task"] == "bottom_left"
    assert summary["offline"]["gradient_steps"] == 40 and summary["online"]["frames"] == 2000
    assert [step for step, _ in summary["offline"]["evals"]] == [20, 40]
    assert [frames for frames, _ in summary["online"]["evals"]] == [1000, 2000]
    assert 0 <= summary["online"]["score"]["return"] <= 1000  # reacher rewards are in [0, 1] per step
    assert summary["machine"]["threads"] == 1 and summary["machine"]["cpu_capability"] in {"DEFAULT", "AVX2", "AVX512"}
    assert summary["offline"]["steps_per_second"] > 0 and summary["online"]["frames_per_second"] > 0
    assert summary["dataset"]["transitions"] == 2000

    scalars = read_scalars(run_dir / "logs")
    np.testing.assert_array_equal(scalars["offline/eval_return"][:, 0], [20, 40])
    np.testing.assert_array_equal(scalars["online/eval_return"][:, 0], [1000, 2000])
    assert {"offline/loss_sr", "offline/loss_qvalue", "online/loss_qvalue"} <= set(scalars)
    assert (scalars["online/loss_sr"][:, 1] == 0).all()  # psi is frozen online: ESRLoss reports a zero
    np.testing.assert_allclose(scalars["online/eval_return"][-1, 1], summary["online"]["score"]["return"], rtol=1e-6)

    progress = read_progress(latest_checkpoint(run_dir))
    assert progress["phase"] == "done" and progress["online_frames"] == 2000
    identity = read_pretrained(run_dir / "pretrained.pt").identity
    assert identity["env"]["family"] == "reacher" and identity["env"]["offline_task"] == "top_left"
    assert (run_dir / "learning_curve.png").stat().st_size > 10_000
    assert (run_dir / "config.yaml").exists()


def test_pretrained_skips_the_offline_phase(minari_root, tmp_path):
    first = tmp_path / "first"
    run_recipe(
        "env=reacher",
        f"dataset.root={minari_root}",
        f"run_dir={first}",
        "finetune.frames=1000",
        "finetune.eval_every=1000",
        *TINY,
    )
    second = tmp_path / "second"
    run_recipe(
        "env=reacher",
        f"dataset.root={minari_root}",
        f"run_dir={second}",
        f"pretrained={first / 'pretrained.pt'}",
        "finetune.frames=1000",
        "finetune.eval_every=1000",
        *TINY,
    )
    summary = json.loads((second / "summary.json").read_text())
    assert summary["offline"]["gradient_steps"] == 0 and summary["offline"]["evals"] == []
    assert summary["online"]["frames"] == 1000
    # the same pre-trained agent and seed give the same fine-tuning
    first_summary = json.loads((first / "summary.json").read_text())
    assert summary["online"]["evals"] == first_summary["online"]["evals"]

    # any pair with the same offline task fine-tunes it: top_left -> top_right
    other_target = tmp_path / "other_target"
    run_recipe(
        "env=reacher_tl_tr", f"dataset.root={minari_root}", f"run_dir={other_target}",
        f"pretrained={first / 'pretrained.pt'}", "finetune.frames=1000", "finetune.eval_every=1000", *TINY,
    )  # fmt: skip
    other_summary = json.loads((other_target / "summary.json").read_text())
    assert other_summary["offline"]["gradient_steps"] == 0 and other_summary["online"]["task"] == "top_right"

    # A pretrained.pt that is missing or of other settings is refused before the run folder is written.
    refused = tmp_path / "refused"
    for given, message in [
        (tmp_path / "none.pt", "does not exist"),
        (first / "pretrained.pt", "pre-trained with other settings: algo.num_members: 2 -> 3"),
    ]:
        result = run_recipe(
            "env=reacher", f"dataset.root={minari_root}", f"run_dir={refused}", f"pretrained={given}",
            "network.num_members=3", *TINY, check=False,
        )  # fmt: skip
        assert result.returncode != 0 and message in result.stderr, result.stderr[-2000:]
        assert not refused.exists()


def _recipe_process(*overrides):
    env = {**os.environ, "MUJOCO_GL": "disable", "RL_WARNINGS": "False"}
    command = [sys.executable, "recipes/esr_o2o.py", *overrides]
    return subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_a_shared_pretraining_is_made_once_and_fine_tunes_like_a_run_alone(minari_root, tmp_path):
    # the consumer: another pair with the same M_i, and every option at once (relabelled data, alpha reset,
    # the optimistic actor's schedule)
    shared = tmp_path / "shared"
    common = [f"dataset.root={minari_root}", "finetune.frames=1000", "finetune.eval_every=1000", *TINY]
    producer = _recipe_process(
        *common, "env=reacher", "algo=esr", f"run_dir={tmp_path / 'esr'}", f"shared_pretraining={shared}"
    )
    deadline = time.monotonic() + 120
    while not list(shared.glob(".*.lock")) and producer.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # until the producer has claimed the share
    consumer = _recipe_process(  # another M_j from the same M_i (top_left -> top_right)
        *common, "env=reacher_tl_tr", "algo=esr_relabeled_explore", f"run_dir={tmp_path / 'shared_run'}",
        f"shared_pretraining={shared}",
    )  # fmt: skip
    for process in (producer, consumer):
        output = process.communicate(timeout=300)[0]
        assert process.returncode == 0, output[-4000:]
    run_recipe(*common, "env=reacher_tl_tr", "algo=esr_relabeled_explore", f"run_dir={tmp_path / 'alone'}")

    summaries = {
        name: json.loads((tmp_path / name / "summary.json").read_text()) for name in ("esr", "shared_run", "alone")
    }
    assert summaries["shared_run"]["offline"]["pretrained_by"] == str(tmp_path / "esr")
    assert summaries["esr"]["offline"]["pretrained_by"] is None
    assert len(list(shared.glob("[!.]*"))) == 1  # one published pre-training
    # the run that fine-tuned from the shared pre-training ends as it would have alone
    assert summaries["shared_run"]["offline"]["evals"] == summaries["alone"]["offline"]["evals"]
    assert summaries["shared_run"]["offline"]["gradient_steps"] == 40
    assert summaries["shared_run"]["online"]["evals"] == summaries["alone"]["online"]["evals"]
    assert (tmp_path / "shared_run" / "pretrained.pt").exists()


def test_kill_and_resume_equals_an_uninterrupted_run(minari_root, tmp_path):
    common = [
        "env=reacher",
        f"dataset.root={minari_root}",
        "finetune.frames=2000",
        "finetune.eval_every=1000",
        *TINY,
        "pretrain.steps=300",
        "pretrain.checkpoint_every=100",
        "pretrain.eval_every=150",
    ]
    straight = tmp_path / "straight"
    run_recipe(*common, f"run_dir={straight}")

    killed = tmp_path / "killed"
    phases = []
    for condition in (lambda p: p["offline_step"] >= 100, lambda p: p["online_frames"] >= 1000):
        resume = ["resume=true"] if phases else []
        process = subprocess.Popen(
            [sys.executable, "recipes/esr_o2o.py", *common, f"run_dir={killed}", *resume],
            cwd=REPO,
            env={**os.environ, "MUJOCO_GL": "disable"},
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.time() + 240
        while time.time() < deadline:
            last = latest_checkpoint(killed)
            if last is not None and condition(read_progress(last)):
                break
            assert process.poll() is None, "the run ended before it could be killed"
            time.sleep(0.05)
        process.send_signal(signal.SIGKILL)
        process.wait()
        phases.append(read_progress(latest_checkpoint(killed))["phase"])
    # as documented: the folder and resume=true alone; the run goes on with its own settings
    refused = run_recipe(f"run_dir={killed}", "resume=true", "eval.episodes=3", check=False)
    assert refused.returncode == 2 and "eval.episodes: 1 -> 3" in refused.stderr, refused.stderr[-2000:]
    assert "Traceback" not in refused.stderr
    run_recipe(f"run_dir={killed}", "resume=true", "progress=false")

    assert phases[0] == "offline" and phases[1] in ("online", "done")  # one kill in each phase
    a = json.loads((straight / "summary.json").read_text())
    b = json.loads((killed / "summary.json").read_text())
    assert a["offline"]["evals"] == b["offline"]["evals"]
    assert a["online"]["evals"] == b["online"]["evals"]
    scalars_a, scalars_b = read_scalars(straight / "logs"), read_scalars(killed / "logs")
    for name in ("offline/loss_qvalue", "offline/loss_sr", "online/loss_qvalue", "online/loss_actor"):
        np.testing.assert_array_equal(scalars_a[name], scalars_b[name], err_msg=name)


def test_metaworld_pair_on_generated_data(tmp_path):
    pytest.importorskip("metaworld")
    root = tmp_path / "minari"
    write_dataset(
        "esr-demo/metaworld-drawer-close/scripted-v0", random_transitions("metaworld", "drawer-close", 1), root=root
    )
    run_dir = tmp_path / "run"
    run_recipe(
        "env=metaworld_drawer",
        f"dataset.root={root}",
        f"run_dir={run_dir}",  # the level is scripted by itself
        "finetune.frames=500",
        "finetune.eval_every=500",
        *TINY,
    )
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["online"]["task"] == "drawer-open" and summary["online"]["frames"] == 500
    final = summary["online"]["score"]
    assert set(final) >= {"return", "success", "score"} and final["success"] in (0.0, 1.0)


def write_d4rl_antmaze(path: Path, steps: int = 700):
    data = random_transitions("antmaze", "umaze", 1)
    with h5py.File(path, "w") as f:
        f["observations"] = data["observation"].numpy()
        f["actions"] = data["action"].numpy()
        f["rewards"] = data["next", "reward"].squeeze(-1).numpy()
        f["terminals"] = np.zeros(len(data), dtype=bool)
        timeouts = np.zeros(len(data), dtype=bool)
        timeouts[-1] = True
        f["timeouts"] = timeouts


def test_antmaze_pair_on_a_generated_d4rl_file(tmp_path):
    pytest.importorskip("gymnasium_robotics")
    hdf5 = tmp_path / "antmaze-umaze-v2.hdf5"
    write_d4rl_antmaze(hdf5)
    run_dir = tmp_path / "run"
    run_recipe(
        "env=antmaze_umaze",
        "dataset=d4rl",
        f"dataset.source={hdf5}",
        f"run_dir={run_dir}",
        "finetune.frames=700",
        "finetune.eval_every=700",
        *TINY,
        "finetune.frames_per_batch=350",
    )
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["finetune_data"] == "auto"  # resolved to symmetric: same task online
    assert summary["online"]["task"] == "umaze" and summary["online"]["frames"] == 700
    assert summary["online"]["score"]["score"] in (0.0, 100.0)
    config = (run_dir / "config.yaml").read_text()
    assert "backup_entropy: false" in config and "reward_shift: -1.0" in config


# ------------------------------------------------------------------ bad configs
def test_sac_from_scratch_runs_without_a_dataset(tmp_path):
    run_dir = tmp_path / "run"
    run_recipe(
        "env=reacher", "algo=sac", "dataset=none", f"dataset.root={tmp_path / 'no_datasets'}",
        f"run_dir={run_dir}", "finetune.frames=1000", "finetune.eval_every=1000", "algo.random_frames=500", *TINY,
    )  # fmt: skip
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["dataset"] == {"id": "none", "source": "none", "transitions": 0}
    assert summary["online"]["frames"] == 1000 and summary["offline"]["gradient_steps"] == 0
    assert not (tmp_path / "no_datasets").exists()  # nothing was read or collected


def test_unknown_env_is_a_clear_command_line_error(tmp_path):
    result = run_recipe("env=quadrupedd", f"run_dir={tmp_path / 'x'}", check=False)
    assert result.returncode == 2
    assert result.stderr.startswith("ConfigError: env=quadrupedd is not an option of env. Fix: choose one of ")
    assert "quadruped_roll_walk" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize(
    "override, message",
    [
        ("network.num_members=0", "num_members must be >= 1"),
        ("algo.gamma=1.5", "gamma must be in \\(0, 1\\]"),
        ("algo.gamma=0", "gamma must be in \\(0, 1\\]"),
        ("finetune.data=relabeled", None),
    ],
)
def test_invalid_settings_stop_at_start_up(override, message):
    run = settings(override)
    if message is None:  # relabelling is fine for the DMC reacher pair
        assert check_run(run).name == "reacher"
        return
    with pytest.raises(ConfigError, match=message):
        check_run(run)


def test_relabeling_needs_physics():
    with pytest.raises(ConfigError, match="relabeled needs DMC physics"):
        check_run(settings("env=metaworld_drawer", "finetune.data=relabeled"))


def test_a_bad_setting_prints_its_message_alone_and_a_failed_start_leaves_no_folders(tmp_path):
    result = run_recipe("eval.episodes=0", f"run_dir={tmp_path / 'runs' / 'reacher' / 'esr' / 'seed0'}", check=False)
    assert result.returncode == 2
    assert result.stderr == "ConfigError: eval.episodes must be >= 1, got 0. Fix: set eval.episodes to a value >= 1.\n"
    # a start that fails on a missing dataset: the message (with the command that makes it), no folder behind
    run_dir = tmp_path / "runs" / "reacher" / "esr" / "seed0"
    result = run_recipe(
        "scale=small", f"dataset.root={tmp_path / 'datasets'}", f"run_dir={run_dir}", "threads=1", check=False
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.startswith("DatasetError: The offline dataset esr-small/reacher-top_left/medium-replay-v0")
    assert "python recipes/collect_dataset.py env=reacher level=medium-replay frames=20000" in result.stderr
    assert not (tmp_path / "runs").exists() and not (tmp_path / "datasets").exists()


def test_the_recipe_checks_its_settings_before_loading_torch():
    script = (
        "import runpy, sys; runpy.run_path('recipes/esr_o2o.py', run_name='recipe');"
        "from torchrl_esr.config import check_config, run_settings; from torchrl_esr.train.run import open_run;"
        "import torchrl_esr.config.checks, torchrl_esr.config.schema, torchrl_esr.data.names;"
        "import torchrl_esr.train.task_checks;"  # the checks that need the task pair and the method: no torch either
        "heavy = [m for m in ('torch', 'torchrl', 'dm_control', 'matplotlib', 'gymnasium') if m in sys.modules];"
        "assert not heavy, heavy"
    )
    result = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-2000:]


def test_missing_dataset_names_the_command_that_makes_it(tmp_path):
    run = settings(f"dataset.root={tmp_path}", "dataset.collect_if_missing=false")
    with pytest.raises(DatasetError, match="python recipes/collect_dataset.py env=reacher"):
        offline_dataset(run.dataset, check_run(run))
    assert not any(tmp_path.iterdir())  # nothing was written


def test_a_dataset_of_another_env_is_rejected_naming_both_sizes(tmp_path):
    pytest.importorskip("metaworld")
    write_dataset("esr/other/data-v0", random_transitions("metaworld", "drawer-close", 1), root=tmp_path)
    run = settings(f"dataset.root={tmp_path}", "dataset.source=esr/other/data-v0")
    with pytest.raises(DatasetError, match="39.*6|6.*39"):
        offline_dataset(run.dataset, check_run(run))


def test_a_project_dataset_of_other_collection_settings_is_refused(tmp_path):
    run = settings(f"dataset.root={tmp_path}")
    collect = run.dataset
    metadata = {
        "algorithm": "td3",
        "seed": 0,
        "frames": collect.collect_frames,
        "td3": asdict(TD3Settings(**collect.collect["td3"])),
    }
    write_dataset(
        "esr-demo/reacher-top_left/medium-replay-v0",
        random_transitions("reacher", "top_left", 1),
        root=tmp_path,
        metadata=metadata,
    )
    assert offline_dataset(run.dataset, check_run(run)).data.shape[0] == 1000

    more_frames = settings(f"dataset.root={tmp_path}", f"dataset.collect_frames={collect.collect_frames + 1000}")
    with pytest.raises(
        DatasetError, match=r"frames: dataset 6000, config 7000.*set dataset.collect_frames.*dataset.namespace="
    ):
        offline_dataset(more_frames.dataset, check_run(more_frames))
    wider = settings(f"dataset.root={tmp_path}", "dataset.collect.td3.hidden=512")
    with pytest.raises(DatasetError, match=r"td3.hidden: dataset 128, config 512"):
        offline_dataset(wider.dataset, check_run(wider))


def test_a_new_run_never_overwrites_an_old_one(minari_root, tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text("seed: 1\n")
    result = run_recipe("env=reacher", f"dataset.root={minari_root}", f"run_dir={run_dir}", *TINY, check=False)
    assert result.returncode != 0 and "already holds a run" in result.stderr
    assert (run_dir / "config.yaml").read_text() == "seed: 1\n"
    result = run_recipe("env=reacher", f"run_dir={tmp_path / 'empty'}", "resume=true", *TINY, check=False)
    assert result.returncode != 0 and "holds no run" in result.stderr


ALGO_CONFIGS = sorted(p.stem for p in (REPO / "recipes" / "config" / "algo").glob("*.yaml"))


@pytest.mark.parametrize("algo", ALGO_CONFIGS)
def test_every_algo_config_builds_its_agent(algo):
    from torchrl_esr.train.builders import make_agent
    from torchrl_esr.train.esr_agent import SequentialUpdates

    run = settings(
        f"algo={algo}",
        "network.num_members=2",
        "network.sf_cells=[8]",
        "network.head_cells=[8]",
        "network.actor_cells=[8]",
    )
    agent = make_agent(run.algo, run.network, check_run(run))
    assert agent.policy is not None
    assert agent.pretrains is run.algo.pretrains  # what the start-up checks read, before any agent is built
    assert agent.pretrains is (algo not in ("sac", "rlpd"))
    if algo.startswith("esr"):
        heads = {"esr_vanilla": 2}.get(algo, {"esr_n2": 2, "esr_n4": 4, "esr_n6": 6, "esr_n8": 8}.get(algo, 2))
        assert agent.loss.qvalue_network.num_members == heads
        expected_psi = 1 if algo in ("esr_vanilla", "esr_shared_sr") else heads
        assert agent.loss.sf_network.num_members == expected_psi
        assert agent.loss.variant.target == ("min" if algo in ("esr_vanilla", "esr_author") else "independent")
        assert agent.loss.variant.head_inputs == ("all" if algo == "esr_author" else "own")
        assert isinstance(agent, SequentialUpdates) == (algo == "esr_author")
