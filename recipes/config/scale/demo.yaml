# @package _global_
# Quick demo: minutes on a 2-core CPU. Small networks and budgets; numbers are not the paper's.
scale_name: demo
threads: 1               # networks this small gain nothing from more threads; one gives the same numbers on every machine
network:
  num_members: 4       # ensemble size of ensemble methods
  sf_cells: [64, 64]
  critic_cells: [64, 64]  # the baselines' Q and value networks
  head_cells: [64]
  actor_cells: [64, 64]
dataset:
  namespace: esr-demo     # datasets of other budgets live under other namespaces
  collect_if_missing: true
  collect_frames: 6000
  collect:
    rollout_episodes: 2
    td3: {hidden: 128, batch_size: 128, init_random_frames: 1000, frames_per_batch: 500, lr: 3.0e-4}
pretrain:
  steps: 3000
  batch_size: 128
  eval_every: 1500
  log_every: 100
  checkpoint_every: 1000
finetune:
  data: auto             # auto | online | relabeled | symmetric
  frames: 14000          # reacher's ESR starts reaching bottom_left after ~8k frames (6k showed no transfer)
  frames_per_batch: 250
  segment_episodes: 2    # checkpoints at the end of every segment of whole episodes (rounded up to whole batches: AntMaze umaze 5)
  utd_ratio: 1          # gradient updates per collected frame (update-to-data ratio)
  random_frames: 0
  batch_size: 128
  buffer_size: 100000
  eval_every: 3500
eval:
  episodes: 5            # a half-learned policy reaches from some start states only: 2 episodes read 0 or 1000
