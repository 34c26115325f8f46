env:
  name: reacher_br_tr
  backup_entropy: true
  bc_coef: 0.0
  reward_shift: 0.0
  hparams: locomotion
algo:
  name: esr_author
  agent: esr
  finetune_data: online
  random_frames: null
  lr: 0.0003
  tau: 0.005
  gamma: 0.99
  num_members: 6
  ensemble: all_pairs
  head: mlp
  head_layers: 2
  sf_layer_norm: false
  feature: observation
  target: min
  next_features_for_q: online
  term_reduction: mean
  backup_entropy: true
  sr_grad_from_q: false
  bc_coef: 1.0
  alpha_init: 1.0
  fixed_alpha: false
  target_entropy: auto_half
  sequential_updates: true
  carry_optimizer_state: true
  reset_alpha: false
  reinit_actor: false
  reinit_qvalue: false
  optimism_beta: 0.0
  optimism_updates: null
dataset:
  kind: project
  namespace: esr-small
  level: medium-replay
  source: null
  root: null
  collect_if_missing: true
  collect_frames: 20000
  collect_seed: 0
  drop_invalid: false
  collect:
    td3:
      hidden: 256
      batch_size: 256
      init_random_frames: 4000
      frames_per_batch: 1000
      lr: 0.0003
network:
  num_members: 6
  sf_cells:
  - 128
  - 128
  head_cells:
  - 128
  actor_cells:
  - 128
  - 128
  critic_cells:
  - 128
  - 128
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
  utd_ratio: 1.0
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: 1000
eval:
  episodes: 5
logger:
  extra: null
  project: torchrl_esr
  group: null
  kwargs: {}
scale_name: small
paper_budget: null
seed: 7
device: cpu
threads: 1
compile: false
progress: false
run_dir: /work/grid/multirun/exploration_compare/algo=esr_author,env=reacher_br_tr,seed=7
resume: null
pretrained: null
pretrained_normalization: dataset
shared_pretraining: multirun/exploration_compare/.pretrained
experiment_name: exploration_compare
