# @package _global_
# CPU-feasible: a few minutes per run on a 2-core CPU for the reacher pair, sized so that
# the reward-gap grid (experiment=reward_gap: 6 methods x 5 seeds) fits in about two hours. Fine-tuning
# budgets this short favour methods that transfer from pre-training; SAC from scratch
# needs about 15-20k steps to learn a reacher target.
scale_name: small
network:
  num_members: 6         # ensemble size of ensemble methods (paper: stable from n >= 6)
  sf_cells: [128, 128]
  critic_cells: [128, 128]  # the baselines' Q and value networks
  head_cells: [128]
  actor_cells: [128, 128]
dataset:
  namespace: esr-small     # datasets of other budgets live under other namespaces
  collect_frames: 20000
  collect:
    td3: {hidden: 256, batch_size: 256, init_random_frames: 4000, frames_per_batch: 1000, lr: 3.0e-4}
pretrain:
  steps: 4000
  batch_size: 256
  eval_every: 2000
  log_every: 200
  checkpoint_every: 2000
finetune:
  data: auto
  frames: 8000
  frames_per_batch: 500
  segment_episodes: 2
  utd_ratio: 1          # gradient updates per collected frame (update-to-data ratio)
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 2000
eval:
  episodes: 3
