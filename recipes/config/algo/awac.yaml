# AWAC (Nair et al., 2020): advantage-weighted actor, SAC-style twin-Q TD critic (docs/method.md section 5).
defaults:
  - /algo_awac_schema@_here_
  - _self_
name: awac
awac_lambda: ${.per_hparams.${env.hparams}.awac_lambda}  # temperature lambda of exp(A / lambda)
per_hparams:
  locomotion: {awac_lambda: 0.3333}  # CORL's MuJoCo configs (1/3, i.e. IQL's beta 3)
  antmaze: {awac_lambda: 0.1}        # CORL's AntMaze configs (docs/method.md section 5)
max_weight: 100.0        # clamp of exp(A / lambda); CORL exp_adv_max
lr: 3.0e-4               # CORL
tau: 0.005               # CORL
gamma: 0.99
