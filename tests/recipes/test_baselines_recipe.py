"""``python recipes/esr_o2o.py algo=X`` for every baseline, as a subprocess on one generated dataset.

Each run is a separate Python start (imports alone take seconds), so only three
representative methods run by default (SAC: no pre-training; IQL: one loss in both
phases; PEX: a policy swap at the switch); the rest are ``slow``.
"""

import json

import numpy as np
import pytest
from recipe_run import run_recipe

from torchrl_esr.data import write_dataset
from torchrl_esr.data.collect import random_transitions
from torchrl_esr.report import read_scalars

DATASET = "esr-demo/reacher-top_left/medium-replay-v0"
TINY = ["env=reacher", "scale=tiny", "progress=false", "threads=1"]  # seconds per run
FAST = ("sac", "iql", "pex")
ALGOS = ("sac", "iql", "pex", "cql", "td3bc", "awac", "calql", "proto", "rlpd", "off2on")
EXTRA = {"sac": ["algo.random_frames=250"], "rlpd": ["algo.num_members=3"], "off2on": ["algo.num_members=2"]}
PRETRAINS = {algo: algo not in ("sac", "rlpd") for algo in ALGOS}
# a loss that every method logs in each phase it trains
OFFLINE_LOSS = {
    "iql": "loss_value",
    "pex": "loss_value",
    "proto": "loss_value",
    "cql": "loss_cql",
    "calql": "loss_cql",
    "td3bc": "loss_actor",
    "awac": "loss_actor",
    "off2on": "loss_cql",
}
ONLINE_LOSS = {
    "proto": "tau_on",
    "off2on": "loss_density_ratio",
    "calql": "calql_bound_rate",
    "sac": "loss_alpha",
    "rlpd": "loss_alpha",
}


@pytest.fixture(scope="module")
def minari_root(tmp_path_factory):
    """One uniform-random reacher episode (1000 transitions, with physics) as a Minari dataset."""
    root = tmp_path_factory.mktemp("minari")
    transitions = random_transitions("reacher", "top_left", episodes=1)
    write_dataset(DATASET, transitions, root=root)
    return root


@pytest.mark.parametrize("algo", [a if a in FAST else pytest.param(a, marks=pytest.mark.slow) for a in ALGOS])
def test_baseline_runs_through_the_recipe(algo, minari_root, tmp_path):
    run_dir = tmp_path / algo
    run_recipe(f"algo={algo}", f"dataset.root={minari_root}", f"run_dir={run_dir}", *TINY, *EXTRA.get(algo, []))

    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["algo"] == algo and summary["env"] == "reacher"
    assert summary["online"]["frames"] == 1000
    assert [frames for frames, _ in summary["online"]["evals"]] == [1000]
    assert 0 <= summary["online"]["score"]["return"] <= 1000  # reacher rewards are in [0, 1] per step
    scalars = read_scalars(run_dir / "logs")
    if PRETRAINS[algo]:
        assert summary["offline"]["gradient_steps"] == 20
        assert [step for step, _ in summary["offline"]["evals"]] == [20]
        np.testing.assert_array_equal(scalars[f"offline/{OFFLINE_LOSS[algo]}"][:, 0], [10, 20])
        assert np.isfinite(scalars[f"offline/{OFFLINE_LOSS[algo]}"][:, 1]).all()
        assert (run_dir / "pretrained.pt").exists()
    else:
        assert summary["offline"]["gradient_steps"] == 0 and summary["offline"]["evals"] == []
        assert not (run_dir / "pretrained.pt").exists()
        assert not any(name.startswith("offline/") for name in scalars)
    online_key = f"online/{ONLINE_LOSS.get(algo, 'loss_qvalue')}"
    assert np.isfinite(scalars[online_key][:, 1]).all() and len(scalars[online_key]) >= 1
    np.testing.assert_allclose(scalars["online/eval_return"][-1, 1], summary["online"]["score"]["return"], rtol=1e-6)
    assert (run_dir / "learning_curve.png").stat().st_size > 10_000
