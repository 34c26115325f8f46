# A local Minari dataset by id, e.g. dataset.source=D4RL/antmaze/umaze-v1
defaults:
  - project
  - _self_
kind: minari
source: ???
