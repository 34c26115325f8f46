# quadruped: roll (offline, M_i) -> walk (online, M_j); 1000-step episodes, reward gap: small.
# The paper's Sec. 4 data-coverage study: run it once per level,
# dataset.level=medium | medium-replay | expert | replay.
name: quadruped_roll_walk
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
