# Cal-QL (Nakamoto et al., 2023): CQL whose push-down term is max(Q(s, a_pi), V_mu(s)), V_mu the
# dataset's discounted Monte-Carlo return-to-go; online samples get V_mu = 0 (docs/method.md section 5).
defaults:
  - cql
  - _self_
name: calql
min_q_weight: 5.0        # CORL's Cal-QL cql_alpha (docs/method.md)
num_random: 10           # CORL's Cal-QL (docs/method.md)
finetune_data: symmetric # 50/50 offline/online batches (docs/method.md; Cal-QL paper's mixing ratio 0.5)
