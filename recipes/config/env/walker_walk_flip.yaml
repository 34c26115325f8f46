# walker: walk (offline, M_i) -> flip (online, M_j); 1000-step episodes, reward gap: small.
name: walker_walk_flip
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
