# Ablation "w/o ensemble SR": one psi shared by n Q heads.
defaults:
  - esr
  - _self_
name: esr_shared_sr
ensemble: shared_sr
