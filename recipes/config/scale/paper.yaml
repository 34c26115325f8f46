# @package _global_
# The paper's budgets (ESR_SPEC section 2): 1M offline gradient steps, 250k online steps, UTD 1.
scale_name: paper
network:
  num_members: 10       # ensemble size of ensemble methods
  sf_cells: [256, 256]
  head_cells: [256]
  actor_cells: [256, 256]
dataset:
  namespace: esr     # datasets of other budgets live under other namespaces
  collect_frames: 2000000
pretrain:
  steps: 1000000
  batch_size: 256
  eval_every: 50000
  log_every: 1000
  checkpoint_every: 50000
finetune:
  data: auto
  frames: 250000
  frames_per_batch: 1000
  segment_episodes: 10
  updates_per_frame: 1
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 10000
eval:
  episodes: 10
