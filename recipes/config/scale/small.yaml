# @package _global_
# CPU-feasible: about an hour on a 2-core CPU for the reacher pair.
scale_name: small
network:
  num_members: 6       # ensemble size of ensemble methods
  sf_cells: [128, 128]
  head_cells: [128]
  actor_cells: [128, 128]
dataset:
  collect_frames: 30000
  collect:
    td3: {hidden: 256, batch_size: 256, init_random_frames: 4000, frames_per_batch: 1000, lr: 3.0e-4}
pretrain:
  steps: 20000
  batch_size: 256
  eval_every: 5000
  log_every: 200
  checkpoint_every: 5000
finetune:
  data: auto
  frames: 20000
  frames_per_batch: 500
  segment_episodes: 5
  updates_per_frame: 1
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 5000
eval:
  episodes: 5
