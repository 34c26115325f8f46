# RLPD (Ball et al., 2023): SAC from scratch with num_members LayerNorm critics, target = min of
# `subsample` sampled target critics, actor on the mean of all, symmetric sampling (docs/method.md section 5).
# No offline pre-training; critics are network.sf_cells wide.
defaults:
  - /algo_rlpd_schema@_here_
  - _self_
name: rlpd
num_members: 10          # RLPD / docs/method.md
subsample: 2             # RLPD / docs/method.md
alpha_init: 1.0          # RLPD
target_entropy: auto_half # -|A|/2; RLPD
finetune_data: symmetric # 50/50 offline/online batches; RLPD
random_frames: 0         # offline data fill every batch from the first step (project choice)
lr: 3.0e-4               # RLPD
tau: 0.005               # RLPD
gamma: 0.99
