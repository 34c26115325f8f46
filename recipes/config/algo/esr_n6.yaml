# Ablation: ensemble size n = 6 (paper Sec. 6.4).
defaults:
  - esr
  - _self_
name: esr_n6
num_members: 6
