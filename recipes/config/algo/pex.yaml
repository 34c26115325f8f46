# PEX (Zhang et al., 2023): offline IQL; online, a frozen pi_0 plus a new pi_1 (IQL losses from the
# offline critics), acting by a softmax over [Q(s, a_0), Q(s, a_1)] (docs/method.md section 5).
defaults:
  - iql
  - /algo_pex_schema@_here_  # after iql: it extends iql's schema
  - _self_
name: pex
per_hparams:             # PEX's official code (the paper ran it with its defaults, App. A)
  locomotion: {expectile: 0.7, temperature: 10.0}  # main_offline.py defaults (--tau 0.7, --beta 10)
  antmaze: {expectile: 0.9, temperature: 10.0}     # its README's AntMaze command (--tau 0.9 --beta 10)
inv_temperature: 10.0    # softmax inverse temperature of the policy choice; PEX / docs/method.md
finetune_data: symmetric # 50/50 offline/online batches; docs/method.md
