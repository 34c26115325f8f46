# TD3+BC (Fujimoto & Gu, 2021) with TorchRL's TD3BCLoss; the same loss offline and online.
# Deterministic tanh actor network.actor_cells wide, twin critics network.sf_cells.
defaults:
  - /algo_td3bc_schema@_here_
  - _self_
name: td3bc
alpha: 2.5               # lambda = alpha / mean|Q|; TD3+BC paper
policy_noise: 0.2        # target policy smoothing noise; TD3+BC paper
noise_clip: 0.5          # TD3+BC paper
policy_delay: 2          # actor and targets every 2 critic updates; TD3+BC paper
exploration_std: 0.1     # online Gaussian action noise; TD3's exploration noise (CORL's TD3+BC fine-tuning)
lr: 3.0e-4               # TD3+BC paper
tau: 0.005               # TD3+BC paper
gamma: 0.99
