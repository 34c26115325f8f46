# @package _global_
# Smoke-test scale: seconds per run. Checks that a pair, method or dataset goes through the
# whole pipeline, not that anything is learnt; uses the demo's datasets (namespace esr-demo).
#   python recipes/esr_o2o.py scale=tiny env=walker_walk_flip algo=iql
defaults:
  - demo
  - _self_
scale_name: tiny
network:
  num_members: 2
  sf_cells: [16]
  critic_cells: [16]
  head_cells: [16]
  actor_cells: [16]
pretrain:
  steps: 20
  batch_size: 32
  eval_every: 20
  log_every: 10
  checkpoint_every: 20
finetune:
  frames: 1000
  frames_per_batch: 250
  segment_episodes: 1
  utd_ratio: 0.1
  batch_size: 32
  eval_every: 1000
eval:
  episodes: 1
