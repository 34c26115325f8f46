# ESR-O2O (docs/method.md section 2). Network widths live in the scale group.
defaults:
  - /algo_esr_schema@_here_
  - _self_
name: esr
agent: esr               # the learner (ablations keep it and change settings)
num_members: ${network.num_members}  # n: psi members and Q heads (the scale sets it; ablations fix it)
ensemble: full           # full | shared_sr (one psi, n heads) | vanilla (one psi, two heads) | all_pairs (every head reads every psi)
head: mlp                # mlp | linear (Q = psi^T w)
head_layers: null        # null: network.head_cells as given | k: k hidden layers as wide as network.head_cells[0]
sf_layer_norm: true      # LayerNorm after every hidden Linear of psi
feature: observation     # observation | next_observation | observation_action
target: independent      # independent (member k bootstraps from its own target) | min
next_features_for_q: target  # psi(s', a') of the Q target from: target (psi_bar) | online (psi)
term_reduction: sum      # sum | mean over members, heads and vector entries of a sample's loss
backup_entropy: ${env.backup_entropy}
sr_grad_from_q: false
bc_coef: ${env.bc_coef}
alpha_init: 1.0
fixed_alpha: false
target_entropy: auto_half  # auto_half = -|A|/2 (the paper, after RLPD) | auto = -|A| (TorchRL) | a number
sequential_updates: false  # true: step psi, then Q, then actor and alpha, each on the updated networks
carry_optimizer_state: false  # true: keep the Adam moments at the switch to fine-tuning
# Exploration at the switch and online (docs/method.md section 2.9): all off in the paper's method.
reset_alpha: false       # true: alpha back to alpha_init when fine-tuning starts
reinit_actor: false      # true: a fresh actor at the switch (psi kept)
reinit_qvalue: false     # true: fresh Q heads (and targets) at the switch (psi kept)
optimism_beta: 0.0       # > 0: online, the actor maximises mean_k Q_k + beta_t std_k Q_k
optimism_updates: null   # beta_t anneals linearly to 0 over this many online updates (null: stays beta)
finetune_sr: false       # true: psi keeps training online instead of being frozen (docs/method.md section 2.10)
lr: 3.0e-4
tau: 0.005
gamma: 0.99
