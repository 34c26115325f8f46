# Ablation: classic successor features, Q = psi^T w.
defaults:
  - esr
  - _self_
name: esr_linear
head: linear
