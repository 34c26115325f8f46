# ESR-O2O (ESR_SPEC section 2). Network widths live in the scale group.
name: esr
agent: esr               # the learner (ablations keep it and change settings)
num_members: ${network.num_members}  # n: psi members and Q heads (the scale sets it; ablations fix it)
ensemble: full           # full | shared_sr (one psi, n heads) | vanilla (one psi, two heads)
head: mlp                # mlp | linear (Q = psi^T w)
feature: observation     # observation | next_observation | observation_action
target: independent      # independent (member k bootstraps from its own target) | min
backup_entropy: ${env.backup_entropy}
sr_grad_from_q: false
bc_coef: ${env.bc_coef}
alpha_init: 1.0
fixed_alpha: false
target_entropy: auto     # auto = -|A|/2
lr: 3.0e-4
tau: 0.005
gamma: 0.99
