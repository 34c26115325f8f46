# antmaze: medium-play (offline, M_i) -> medium-play (online, M_j); 1000-step episodes, reward gap: none.
name: antmaze_medium_play
backup_entropy: false     # RLPD turns the entropy backup off on AntMaze
bc_coef: 2.5             # the paper adds behaviour cloning on AntMaze
reward_shift: -1.0       # learners use r - 1 (RLPD, IQL); evaluation reports the env's reward
hparams: antmaze         # baselines use their published AntMaze settings (algo/*.yaml per_hparams)
