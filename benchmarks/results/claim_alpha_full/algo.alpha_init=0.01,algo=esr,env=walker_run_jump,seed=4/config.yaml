env:
  name: walker_run_jump
  backup_entropy: true
  bc_coef: 0.0
  reward_shift: 0.0
  hparams: locomotion
algo:
  name: esr
  agent: esr
  finetune_data: null
  random_frames: null
  lr: 0.0003
  tau: 0.005
  gamma: 0.99
  num_members: 6
  ensemble: full
  head: mlp
  head_layers: null
  sf_layer_norm: true
  feature: observation
  target: independent
  next_features_for_q: target
  term_reduction: sum
  backup_entropy: true
  sr_grad_from_q: false
  bc_coef: 0.0
  alpha_init: 0.01
  fixed_alpha: false
  target_entropy: auto_half
  sequential_updates: false
  carry_optimizer_state: false
  reset_alpha: false
  reinit_actor: false
  reinit_qvalue: false
  optimism_beta: 0.0
  optimism_updates: null
dataset:
  kind: project
  namespace: esr-medium
  level: medium-replay
  source: null
  root: null
  collect_if_missing: true
  collect_frames: 100000
  collect_seed: 0
  drop_invalid: false
  collect:
    td3:
      hidden: 256
      batch_size: 256
      init_random_frames: 10000
      frames_per_batch: 1000
      lr: 0.0003
network:
  num_members: 6
  sf_cells:
  - 64
  - 64
  head_cells:
  - 64
  actor_cells:
  - 64
  - 64
  critic_cells:
  - 64
  - 64
pretrain:
  steps: 10000
  batch_size: 256
  eval_every: 5000
  log_every: 500
  checkpoint_every: 5000
finetune:
  data: auto
  frames: 50000
  frames_per_batch: 500
  segment_episodes: 2
  utd_ratio: 0.5
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 5000
eval:
  episodes: 5
logger:
  extra: null
  project: torchrl_esr
  group: null
  kwargs: {}
scale_name: medium
paper_budget: null
seed: 4
device: cpu
threads: 1
compile: false
progress: false
run_dir: /work/grid/multirun/claim_alpha_full/algo.alpha_init=0.01,algo=esr,env=walker_run_jump,seed=4
resume: null
pretrained: null
pretrained_normalization: dataset
shared_pretraining: /work/grid/multirun/claim_alpha/.pretrained
experiment_name: claim_alpha_full
