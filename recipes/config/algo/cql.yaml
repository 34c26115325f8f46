# CQL (Kumar et al., 2020) with TorchRL's CQLLoss; the same loss offline and online.
# Critics are network.sf_cells wide, the actor network.actor_cells.
defaults:
  - /algo_cql_schema@_here_
  - _self_
name: cql
min_q_weight: 5.0        # conservative weight alpha; CORL's AntMaze cql_alpha (docs/method.md: Cal-QL's CORL value)
num_random: 10           # sampled actions per state in the log-sum-exp; CORL
cql_temperature: 1.0     # log-sum-exp temperature; CORL
backup_entropy: false    # CORL's CQL: no entropy term in the TD backup (deterministic backup)
target_entropy: auto     # -|A|; CORL
lr: 3.0e-4               # CORL uses 1e-4 for the actor; one rate here (LossAgent has one Adam)
tau: 0.005               # CORL
gamma: 0.99
