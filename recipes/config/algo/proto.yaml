# PROTO (Li et al., 2023): IQL-style pre-training; online SAC with + tau_on (log pi - log pi_bar),
# pi_bar a slow EMA of the actor (Polyak rate tau), tau_on annealed linearly to a floor (docs/method.md section 5).
defaults:
  - iql
  - /algo_proto_schema@_here_  # after iql: it extends iql's schema
  - _self_
name: proto
tau_on_start: 1.0        # trust-region weight at the switch (project choice; docs/method.md fixes no number)
tau_on_end: 0.01         # the floor (project choice)
tau_on_steps: 100000     # online updates over which tau_on decays (project choice, ~ the paper-scale budget / 2.5)
alpha_init: 1.0          # SAC temperature, tuned online
target_entropy: auto     # -|A|, SAC
finetune_data: symmetric # 50/50 offline/online batches; docs/method.md
