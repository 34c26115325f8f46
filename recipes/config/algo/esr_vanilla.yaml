# Ablation "w/o ensemble SR & Q" = vanilla SR: one psi, two heads, min target, LayerNorm kept.
defaults:
  - esr
  - _self_
name: esr_vanilla
ensemble: vanilla
target: min
