# IQL (Kostrikov et al., 2022) with TorchRL's IQLLoss; the same losses offline and online (ESR_SPEC section 5).
# Critics (twin Q, V) are network.sf_cells wide, the actor network.actor_cells.
name: iql
expectile: 0.7           # IQL paper / CORL, MuJoCo locomotion (AntMaze: 0.9)
temperature: 3.0         # inverse temperature beta of the AWR actor; IQL paper / CORL locomotion (AntMaze: 10)
lr: 3.0e-4               # IQL paper / CORL
tau: 0.005               # IQL paper / CORL
gamma: 0.99
