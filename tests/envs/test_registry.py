"""The task-pair registry and make_env's argument checks."""

import pytest

from torchrl_esr.envs import FAMILIES, TASK_PAIRS, env_dims, episode_length, get_task_pair, make_env

EXPECTED_PAIRS = {
    # name: (family, offline, online, episode length, gap)
    "quadruped": ("quadruped", "walk", "roll", 1000, "small"),
    "quadruped_roll_walk": ("quadruped", "roll", "walk", 1000, "small"),
    "quadruped_roll_fast_run": ("quadruped", "roll_fast", "run", 1000, "small"),
    "walker_run_jump": ("walker", "run", "jump", 1000, "small"),
    "walker_walk_flip": ("walker", "walk", "flip", 1000, "small"),
    "jaco_tl_bl": ("jaco", "reach_top_left", "reach_bottom_left", 250, "big"),
    "jaco_tr_br": ("jaco", "reach_top_right", "reach_bottom_right", 250, "big"),
    "jaco_br_bl": ("jaco", "reach_bottom_right", "reach_bottom_left", 250, "big"),
    "metaworld_drawer": ("metaworld", "drawer-close", "drawer-open", 500, "big"),
    "metaworld_window": ("metaworld", "window-open", "window-close", 500, "big"),
    "antmaze_umaze": ("antmaze", "umaze", "umaze", 700, "none"),
    "antmaze_umaze_diverse": ("antmaze", "umaze-diverse", "umaze-diverse", 700, "none"),
    "antmaze_medium_play": ("antmaze", "medium-play", "medium-play", 1000, "none"),
    "antmaze_medium_diverse": ("antmaze", "medium-diverse", "medium-diverse", 1000, "none"),
    "antmaze_large_play": ("antmaze", "large-play", "large-play", 1000, "none"),
    "antmaze_large_diverse": ("antmaze", "large-diverse", "large-diverse", 1000, "none"),
    "reacher": ("reacher", "top_left", "bottom_left", 1000, "big"),
    "reacher_tl_tr": ("reacher", "top_left", "top_right", 1000, "big"),
    "reacher_bl_br": ("reacher", "bottom_left", "bottom_right", 1000, "big"),
    "reacher_tr_tl": ("reacher", "top_right", "top_left", 1000, "big"),
    "reacher_br_tr": ("reacher", "bottom_right", "top_right", 1000, "big"),
}


def test_task_pairs_are_the_spec_table():
    assert set(TASK_PAIRS) == set(EXPECTED_PAIRS)
    for name, (family, offline, online, length, gap) in EXPECTED_PAIRS.items():
        pair = get_task_pair(name)
        assert (pair.name, pair.family, pair.offline_task, pair.online_task) == (name, family, offline, online)
        assert pair.episode_length == length == episode_length(family, online)
        assert pair.gap == gap
        assert pair.reward_changes == (gap != "none")
        assert {offline, online} <= set(FAMILIES[family])


def test_task_pair_is_frozen():
    with pytest.raises(AttributeError):
        get_task_pair("reacher").online_task = "top_right"


def test_families_and_tasks():
    assert FAMILIES["walker"] == ("walk", "run", "flip", "jump")
    assert FAMILIES["quadruped"] == ("walk", "run", "roll", "roll_fast", "jump")
    assert FAMILIES["reacher"] == ("top_left", "top_right", "bottom_left", "bottom_right")
    assert FAMILIES["jaco"] == tuple(f"reach_{c}" for c in FAMILIES["reacher"])
    assert env_dims("reacher") == (6, 2)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: get_task_pair("walker_jump"), "valid names: .*walker_run_jump"),
        (lambda: make_env("cheetah", "run"), "valid families: .*walker"),
        (lambda: make_env("walker", "stand"), "valid tasks: .*'flip'"),
        (lambda: make_env("antmaze", "umaze", with_physics=True), "DMC family"),
        (lambda: env_dims("humanoid"), "valid families"),
    ],
)
def test_bad_names_list_the_valid_ones(call, message):
    with pytest.raises(ValueError, match=message):
        call()
