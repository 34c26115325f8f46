"""The hints that ``torchrl_esr.data``'s error messages share (the error type is :class:`DatasetError`)."""

from __future__ import annotations

from torchrl_esr.errors import DatasetError

__all__ = ["ACCEPTED_LAYOUTS", "COLLECT_COMMAND", "DatasetError"]

COLLECT_COMMAND = "python recipes/collect_dataset.py env=<pair> level=<level>"

ACCEPTED_LAYOUTS = (
    "  - a Minari dataset id such as 'esr/reacher-top_left/expert-v0', looked up under the "
    "given root or $MINARI_DATASETS_PATH (<root>/<id>/data/main_data.hdf5);\n"
    "  - a Minari dataset folder (the one holding data/main_data.hdf5);\n"
    "  - a UTDS/ExORL episode folder holding episode_<idx:06d>_<len>.npz files "
    "(directly or in its data/ subfolder);\n"
    "  - a D4RL .hdf5 file with observations, actions, rewards, terminals, timeouts."
)
