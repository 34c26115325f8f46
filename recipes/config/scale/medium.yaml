# @package _global_
# One of the paper's own pairs at CPU scale: the small scale's networks, 30k offline steps, 50k
# online steps, evaluations every 5k steps with 5 episodes. Sized (from the small scale's update
# rate, not yet measured at this scale) for about 20 minutes per ESR run on one core here.
scale_name: medium
threads: null           # intra-op threads; null = the launcher's CPUs per task (SLURM_CPUS_PER_TASK), else PyTorch's default
network:
  num_members: 6
  sf_cells: [128, 128]
  critic_cells: [128, 128]
  head_cells: [128]
  actor_cells: [128, 128]
dataset:
  namespace: esr-medium
  collect_frames: 100000   # TD3 frames on M_i (UTDS used 2M)
  collect:
    td3: {hidden: 256, batch_size: 256, init_random_frames: 10000, frames_per_batch: 1000, lr: 3.0e-4}
pretrain:
  steps: 30000
  batch_size: 256
  eval_every: 5000
  log_every: 500
  checkpoint_every: 5000
finetune:
  data: auto
  frames: 50000
  frames_per_batch: 500    # divides a segment of every pair (Jaco episodes are 250 steps)
  segment_episodes: 2
  utd_ratio: 1
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 5000
eval:
  episodes: 5
