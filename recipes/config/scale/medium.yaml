# @package _global_
# One of the paper's own pairs at CPU scale: 64-wide networks (n = 6), 10k offline steps, 50k online
# steps at 0.5 updates per step (the paper: UTD 1), evaluations every 5k steps with 5 episodes.
# Measured here (one core): an ESR update takes 31 ms, 24 ms with psi frozen
# (benchmarks/results/update_throughput_hidden64.md), and a SAC run from
# scratch 22.8 min (experiment=claim_pilot; about 60% gradient updates, the rest env steps of
# collection and of the evaluations' 50k steps); an ESR run took 28 min (experiment=claim, walker run ->
# jump, 1 thread beside another job), about 45 at UTD 1.
# The paper's networks are 1024 wide.
scale_name: medium
network:
  num_members: 6
  sf_cells: [64, 64]
  critic_cells: [64, 64]
  head_cells: [64]
  actor_cells: [64, 64]
dataset:
  namespace: esr-medium
  collect_frames: 100000   # TD3 frames on M_i (UTDS used 2M)
  collect:
    td3: {hidden: 256, batch_size: 256, init_random_frames: 10000, frames_per_batch: 1000, lr: 3.0e-4}
pretrain:
  steps: 10000
  batch_size: 256
  eval_every: 5000
  log_every: 500
  checkpoint_every: 5000
finetune:
  data: auto
  frames: 50000
  frames_per_batch: 500    # divides a segment of every pair but AntMaze umaze (700-step episodes: segments of 5)
  segment_episodes: 2
  utd_ratio: 0.5          # the paper: 1; halved for CPU time, alike for every method
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 5000
eval:
  episodes: 5
