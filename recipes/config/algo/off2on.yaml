# Off2On (Lee et al., 2021): N CQL-pre-trained (actor, Q1, Q2) members, SAC fine-tuning without the
# CQL term, moment-matched ensemble policy, balanced replay by density ratio (docs/method.md section 5).
# Departure: the N members are pre-trained jointly (one run, same batches), not in N runs.
defaults:
  - cql
  - /algo_off2on_schema@_here_  # after cql: it extends cql's schema
  - _self_
name: off2on
num_members: 5           # N; Off2On / docs/method.md
temperature: 5.0         # T of the priorities w^(1/T); Off2On / docs/method.md
alpha_init: 1.0          # SAC temperature, tuned online
