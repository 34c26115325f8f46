# PEX (Zhang et al., 2023): offline IQL; online, a frozen pi_0 plus a new pi_1 (IQL losses from the
# offline critics), acting by a softmax over [Q(s, a_0), Q(s, a_1)] (ESR_SPEC section 5).
defaults:
  - iql
  - _self_
name: pex
expectile: 0.9           # PEX's settings are IQL's AntMaze ones (PEXLoss defaults)
temperature: 10.0
inv_temperature: 10.0    # softmax inverse temperature of the policy choice; PEX / ESR_SPEC
finetune_data: symmetric # 50/50 offline/online batches; ESR_SPEC
