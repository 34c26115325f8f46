# ESR-O2O (docs/method.md section 2). Network widths live in the scale group.
defaults:
  - /algo_esr_schema@_here_
  - _self_
name: esr
agent: esr               # the learner (ablations keep it and change settings)
num_members: ${network.num_members}  # n: psi members and Q heads (the scale sets it; ablations fix it)
ensemble: full           # full | shared_sr (one psi, n heads) | vanilla (one psi, two heads) | all_pairs (every head reads every psi)
head: mlp                # mlp | linear (Q = psi^T w); head_layers (the schema's null): network.head_cells as given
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
# Exploration at the switch and online (docs/method.md sections 2.9, 2.10: reset_alpha, reinit_actor,
# reinit_qvalue, optimism_beta, optimism_updates, finetune_sr): all off in the paper's method, the
# schema's defaults (torchrl_esr/config/schema.py, ESRConfig); the variants set them.
lr: 3.0e-4
tau: 0.005
gamma: 0.99
