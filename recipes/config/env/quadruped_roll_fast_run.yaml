# quadruped: roll_fast (offline, M_i) -> run (online, M_j); 1000-step episodes, reward gap: small.
# The pair of the authors' released run script, which trains on `replay` data: dataset.level=replay.
name: quadruped_roll_fast_run
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
