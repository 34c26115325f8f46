# A D4RL hdf5 file (antmaze-*-v2): dataset.source=/path/to/antmaze-umaze-v2.hdf5
defaults:
  - project
  - _self_
kind: d4rl
source: ???
