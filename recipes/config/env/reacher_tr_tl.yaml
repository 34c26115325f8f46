# reacher_tr_tl: top_right (offline, M_i) -> top_left (online, M_j); 1000-step episodes, reward gap: big.
name: reacher_tr_tl
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
