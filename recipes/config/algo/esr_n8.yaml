# Ablation: ensemble size n = 8 (paper Sec. 6.4).
defaults:
  - esr
  - _self_
name: esr_n8
num_members: 8
