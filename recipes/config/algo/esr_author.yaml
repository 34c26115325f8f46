# The authors' released JAX code (docs/method.md section 2b), where it departs from the paper's text:
# every Q head reads every psi member (Q is [heads, members, B]), the Q target is the minimum
# over target heads of the ONLINE psi's next successor features, the actor maximises the mean
# over members of the minimum over heads, psi has no LayerNorm, the Q head has two hidden layers
# (each as wide as network.head_cells[0]: 256 at paper scale), losses are means, BC weight 1
# offline (ESRAgent switches BC off online), updates run psi -> Q -> actor -> alpha, the
# optimiser state carries over to fine-tuning, which trains on a fresh online-only buffer.
defaults:
  - esr
  - _self_
name: esr_author
ensemble: all_pairs
head_layers: 2
sf_layer_norm: false
target: min
next_features_for_q: online
term_reduction: mean
bc_coef: 1.0
sequential_updates: true
carry_optimizer_state: true
finetune_data: online
