"""Each setting is defined once, on its schema field: the lists that sort settings are derived from the
fields' roles, and every field's one-line doc is read from the schema."""

from dataclasses import fields

from torchrl_esr.config import schema
from torchrl_esr.config.roles import Phase, roles
from torchrl_esr.config.schema import ALGO_SCHEMAS, ESRConfig, RunConfig


def test_the_derived_lists_are_those_once_kept_by_hand():
    # the lists as runs/run_dir.py and train/pretraining_identity.py kept them (main at a39dea4)
    # device and seeds joined them with issue 44: a run resumes on another device, a pack's runs resume alone
    assert schema.resumable_settings() == {
        "resume", "progress", "threads", "logger", "run_dir", "shared_pretraining", "experiment_name", "algo_schema",
        "device", "seeds",
    }  # fmt: skip
    assert {
        "algo.reset_alpha": False,
        "algo.reinit_actor": False,
        "algo.reinit_qvalue": False,
        "algo.optimism_beta": 0.0,
        "algo.optimism_updates": None,
        "algo.agent": None,
        "algo.finetune_data": None,
        "algo.random_frames": None,
        "algo.finetune_sr": False,
        "algo.warmup_frames": None,
        "algo.warmup_per_scale": None,
        "algo.policy_expansion": None,
        "algo.expansion_inv_temperature": None,
        "finetune.warmup_frames": 0,
    }.items() <= schema.added_settings().items()  # fmt: skip  (settings added since join them)
    assert schema.online_algo_settings() == {
        "name", "finetune_data", "random_frames", "reset_alpha", "reinit_actor", "reinit_qvalue", "optimism_beta",
        "optimism_updates", "finetune_sr", "warmup_frames", "warmup_per_scale", "policy_expansion",
        "expansion_inv_temperature",
    }  # fmt: skip
    assert schema.refit_algo_settings() == {"lr"}
    # "experiment" was listed too; it is a defaults group, never a key of a config
    assert schema.not_pretraining_settings() == {
        "finetune", "resume", "progress", "logger", "run_dir", "experiment_name", "shared_pretraining", "threads",
        "algo_schema", "seeds",
    }  # fmt: skip


def test_a_name_shared_by_algo_schemas_has_the_same_roles_in_each():
    seen = {}
    for algo in ALGO_SCHEMAS.values():
        for field in fields(algo):
            assert seen.setdefault(field.name, roles(field)) == roles(field), f"{algo.__name__}.{field.name}"


def test_an_online_setting_is_no_part_of_a_pre_trainings_identity_and_an_added_one_has_a_default():
    for owner in (RunConfig, *ALGO_SCHEMAS.values()):
        for field in fields(owner):
            role = roles(field)
            if role.phase in (Phase.online, Phase.run):
                assert not role.pretraining, f"{owner.__name__}.{field.name}"
            if role.added:
                assert field.default not in ("???",), f"{owner.__name__}.{field.name}"


def test_every_setting_has_its_one_line_doc():
    for algo in ALGO_SCHEMAS.values():
        docs = schema.setting_docs(algo=algo)
        assert {key for key, doc in docs.items() if not doc} == set(), algo.__name__
        assert all("\n" not in doc for doc in docs.values())
    assert schema.setting_docs(algo=ESRConfig)["algo.finetune_sr"].startswith("keep training psi online")
    assert (
        schema.setting_docs()["finetune.utd_ratio"] == "gradient updates per collected env step (update-to-data ratio)"
    )
