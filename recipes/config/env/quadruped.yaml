# quadruped: walk (offline, M_i) -> roll (online, M_j); 1000-step episodes, reward gap: small.
name: quadruped
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
