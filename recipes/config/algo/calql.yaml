# Cal-QL (Nakamoto et al., 2023): CQL whose push-down term is max(Q(s, a_pi), V_mu(s)), V_mu the
# dataset's discounted Monte-Carlo return-to-go; online samples get V_mu = 0 (ESR_SPEC section 5).
defaults:
  - cql
  - _self_
name: calql
min_q_weight: 5.0        # CORL's Cal-QL cql_alpha (ESR_SPEC)
num_random: 10           # CORL's Cal-QL (ESR_SPEC)
finetune_data: symmetric # 50/50 offline/online batches (ESR_SPEC; Cal-QL paper's mixing ratio 0.5)
