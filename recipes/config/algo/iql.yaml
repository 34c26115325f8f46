# IQL (Kostrikov et al., 2022) with TorchRL's IQLLoss; the same losses offline and online (docs/method.md section 5).
# Critics (twin Q, V) are network.sf_cells wide, the actor network.actor_cells.
# Expectile and temperature follow the env's published setting set (env.hparams; docs/settings.md).
defaults:
  - /algo_iql_schema@_here_
  - _self_
name: iql
expectile: ${.per_hparams.${env.hparams}.expectile}
temperature: ${.per_hparams.${env.hparams}.temperature}  # inverse temperature beta of the AWR actor
per_hparams:
  locomotion: {expectile: 0.7, temperature: 3.0}   # IQL paper / jrlzoo (the paper's IQL on DMC), MuJoCo
  antmaze: {expectile: 0.9, temperature: 10.0}     # IQL paper / CORL / jrlzoo, AntMaze
lr: 3.0e-4               # IQL paper / CORL
tau: 0.005               # IQL paper / CORL
gamma: 0.99
