"""The documentation's code works as written: README.md's Python blocks run from the repository's root
(a real TorchRL env, the committed dataset), the README's cheap commands run as written (the activation
line included), and every recipe command in the README's and docs/'s bash blocks composes to a valid
config (``recipes/esr_o2o.py``, ``recipes/collect_dataset.py``) or parses (``recipes/report.py``). The
README stays an entry point: under 10,000 characters, with no results row outside the tables that
``recipes/write_docs_tables.py`` writes from the reports (``tests/report/test_docs_tables.py``)."""

import dataclasses
import os
import re
import runpy
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from torchrl_esr.config import run_settings
from torchrl_esr.data.project import collect_command
from torchrl_esr.envs import get_task_pair
from torchrl_esr.train.task_checks import check_run

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def blocks(path: Path, language: str) -> list[str]:
    return [body for lang, body in _BLOCK.findall(path.read_text()) if lang == language]


PYTHON_BLOCKS = blocks(REPO / "README.md", "python")


def commands(script: str) -> list[tuple[str, list[str]]]:
    """``(doc: command, its arguments)`` of every ``python <script>`` line in the docs' bash blocks."""
    found = []
    for path in DOCS:
        for body in blocks(path, "bash"):
            for line in body.splitlines():
                words = shlex.split(re.sub(r"<[^>]*>", "x", line), comments=True)
                words = [w for w in words if not re.fullmatch(r"[A-Z_]+=.*", w) and w != "&"]  # env, background
                if words[:2] == ["python", script]:
                    found.append((f"{path.name}: {line.split('#')[0].strip()}", words[2:]))
    return found


def test_the_readme_has_python_blocks_and_the_docs_have_commands():
    assert PYTHON_BLOCKS and len(commands("recipes/esr_o2o.py")) >= 10
    assert commands("recipes/collect_dataset.py") and commands("recipes/report.py")


@pytest.mark.parametrize("block", PYTHON_BLOCKS, ids=[f"block{i}" for i in range(len(PYTHON_BLOCKS))])
def test_readme_python_blocks_run_as_written(block):
    env = {**os.environ, "MUJOCO_GL": "disable", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, "-c", block], cwd=REPO, env=env, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-4000:]
    assert "Warning" not in result.stderr, result.stderr[-4000:]  # nothing for a reader to wonder about


def _composed(config_dir: Path, name: str, overrides: list[str]) -> dict:
    with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
        cfg = compose(config_name=name, overrides=overrides, return_hydra_config=True)
        HydraConfig.instance().set_config(cfg)  # for ${hydra:...} in the grids' configs
        return {
            key: OmegaConf.to_container(cfg[key], resolve=True, enum_to_str=True)
            if OmegaConf.is_config(cfg[key])
            else cfg[key]
            for key in cfg
            if key != "hydra"
        }


def _single_point(args: list[str]) -> list[str]:
    """A grid command's overrides for its first point (``-m`` and launcher settings dropped)."""
    points = []
    for arg in args:
        if arg == "-m" or arg.startswith("hydra"):
            continue
        key, _, value = arg.partition("=")
        points.append(f"{key}={value.split(',')[0]}" if "," in value and "[" not in value else arg)
    return points


@pytest.mark.parametrize("doc, args", commands("recipes/esr_o2o.py"), ids=lambda x: x if isinstance(x, str) else "")
def test_documented_training_commands_compose_to_a_valid_config(doc, args):
    config = _composed(REPO / "recipes" / "config", "esr_o2o", _single_point(args))
    check_run(run_settings(config))


@pytest.mark.parametrize(
    "doc, args", commands("recipes/collect_dataset.py"), ids=lambda x: x if isinstance(x, str) else ""
)
def test_documented_collection_commands_compose(doc, args):
    config = _composed(REPO / "recipes" / "collect_config", "collect", args)
    for key, value in (arg.split("=", 1) for arg in args):  # every documented setting took effect
        node = config
        for part in key.split("."):
            node = node[part]
        assert str(node) == value or node == float(value), (doc, key, node, value)
    assert get_task_pair(config["env"]).name == config["env"]


@pytest.mark.parametrize("doc, args", commands("recipes/report.py"), ids=lambda x: x if isinstance(x, str) else "")
def test_documented_report_commands_parse(doc, args):
    parsed = runpy.run_path(str(REPO / "recipes" / "report.py"), run_name="report")["parse_args"](args)
    assert parsed.sweep_dir == Path(args[0])  # the documented folder, and every documented flag, are read
    for flag in (a for a in args[1:] if a.startswith("--")):
        assert getattr(parsed, flag[2:].replace("-", "_")) not in (None, False), (doc, flag)


def test_the_readmes_collect_command_is_the_one_a_run_prints():
    shown = next(" ".join(["python", "recipes/collect_dataset.py", *args]) for doc, args in commands(
        "recipes/collect_dataset.py"
    ) if doc.startswith("recipe.md") and "env=quadruped" in args)  # fmt: skip
    config = _composed(REPO / "recipes" / "config", "esr_o2o", ["env=quadruped", "scale=small"])
    assert shown == collect_command(get_task_pair("quadruped"), **dataclasses.asdict(run_settings(config).dataset))


README = REPO / "README.md"
README_LIMIT = 10_000
_MARKED = re.compile(r"<!-- results:[\w.-]+ -->\n.*?<!-- /results -->", re.DOTALL)


def test_the_readme_is_an_entry_point_under_ten_thousand_characters():
    assert len(README.read_text()) < README_LIMIT, f"README.md: {len(README.read_text())} characters"


def test_the_readme_has_no_hand_copied_result_rows():
    """Every table row of the README lies between generated markers (written from report.json)."""
    outside = _MARKED.sub("", README.read_text())
    rows = [line for line in outside.splitlines() if line.lstrip().startswith("|")]
    assert not rows, rows
    assert _MARKED.search(README.read_text())  # the results at a glance are there, generated


def _readme_commands() -> list[str]:
    return [line.split("  #")[0].strip() for body in blocks(README, "bash") for line in body.splitlines() if line]


# How each command of the README's bash blocks is checked here: run as written, run with ``--cfg job`` (the
# config it would train with, printed in a second instead of training), or not run, with the reason.
RUN, CFG = "run as written", "run with --cfg job"
README_COMMANDS = {
    "make demo": "not run: it installs and trains for about 10 min (the recipe tests run its pipeline at tiny scale)",
    "make test": "not run: it is the test suite",
    ". .venv/bin/activate && python recipes/esr_o2o.py --help": RUN,
    "python recipes/esr_o2o.py env=walker_run_jump scale=small dataset.collect_if_missing=true": CFG,
    "python recipes/esr_o2o.py algo=esr_plus": CFG,
    "python recipes/esr_o2o.py pretrained=runs/x/pretrained.pt": CFG,
    "python recipes/esr_o2o.py -m env=reacher algo=esr,sac seed=0,1,2": "not run: a grid of 6 trainings "
    "(its first point composes: test_documented_training_commands_compose_to_a_valid_config)",
    "python recipes/report.py multirun/adhoc": "not run: it needs that grid's runs "
    "(its arguments parse: test_documented_report_commands_parse)",
}


def test_every_readme_command_says_how_it_is_checked():
    assert _readme_commands() == list(README_COMMANDS)


def _setting(config: dict, key: str):
    """A dotted key's value in a printed config; a config group's chosen option for a group's name."""
    if key not in config and f"{key}_name" in config:  # scale=small: the scale's name
        return config[f"{key}_name"]
    node = config
    for part in key.split("."):
        node = node[part]
    return node["name"] if isinstance(node, dict) else node  # env=walker_run_jump: the group's option


def _shell(command: str) -> subprocess.CompletedProcess:
    """``command`` in bash at the repository's root, ``python`` the tests' own (the environment the README's
    activation line enters)."""
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    env = {**os.environ, "MUJOCO_GL": "disable", "OMP_NUM_THREADS": "1", "PATH": path}
    return subprocess.run(
        ["bash", "-c", command], cwd=REPO, env=env, capture_output=True, text=True, timeout=300
    )  # fmt: skip


@pytest.mark.parametrize("command", [c for c, how in README_COMMANDS.items() if how in (RUN, CFG)])
def test_readme_commands_run(command):
    how = README_COMMANDS[command]
    if command.startswith(". .venv/bin/activate") and not (REPO / ".venv" / "bin" / "activate").is_file():
        pytest.skip("no .venv in this checkout: `make demo` or `make test` makes it")
    result = _shell(command + (" --cfg job" if how == CFG else ""))
    assert result.returncode == 0, result.stderr[-4000:]
    if how == CFG:
        config = yaml.safe_load(result.stdout)
        for override in shlex.split(command)[2:]:  # each took effect
            key, _, value = override.partition("=")
            assert str(_setting(config, key)).lower() == value.lower(), (command, key)
    else:
        assert "esr_o2o" in result.stdout and "algo" in result.stdout, result.stdout[-2000:]
