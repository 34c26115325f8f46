# antmaze: umaze (offline, M_i) -> umaze (online, M_j); 700-step episodes, reward gap: none.
name: antmaze_umaze
backup_entropy: false     # RLPD turns the entropy backup off on AntMaze
bc_coef: 2.5             # the paper adds behaviour cloning on AntMaze
reward_shift: -1.0       # learners use r - 1 (RLPD, IQL); evaluation reports the env's reward
hparams: antmaze         # baselines use their published AntMaze settings (algo/*.yaml per_hparams)
