# walker: run (offline, M_i) -> jump (online, M_j); 1000-step episodes, reward gap: small.
name: walker_run_jump
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
