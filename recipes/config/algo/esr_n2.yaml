# Ablation: ensemble size n = 2 (paper Sec. 6.4).
defaults:
  - esr
  - _self_
name: esr_n2
num_members: 2
