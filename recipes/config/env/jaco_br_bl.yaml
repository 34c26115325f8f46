# jaco: reach_bottom_right (offline, M_i) -> reach_bottom_left (online, M_j); 250-step episodes, reward gap: big.
name: jaco_br_bl
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
