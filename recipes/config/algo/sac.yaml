# SAC from scratch on M_j (docs/method.md section 5): no pre-training, online transitions only.
# The no-pre-training reference; twin critics network.sf_cells wide, actor network.actor_cells.
defaults:
  - /algo_sac_schema@_here_
  - _self_
name: sac
alpha_init: 1.0          # SAC v2
target_entropy: auto     # -|A|; SAC v2
finetune_data: online    # M_j only, whatever the pair
random_frames: 5000      # uniform random frames first (RLPD / common SAC practice); with scale=demo's
                         # 6000 online frames pass e.g. algo.random_frames=1000
lr: 3.0e-4               # SAC v2
tau: 0.005               # SAC v2
gamma: 0.99
