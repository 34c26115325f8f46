# Ablation: ensemble size n = 4 (paper Sec. 6.4).
defaults:
  - esr
  - _self_
name: esr_n4
num_members: 4
