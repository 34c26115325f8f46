# metaworld: drawer-close (offline, M_i) -> drawer-open (online, M_j); 500-step episodes, reward gap: big.
name: metaworld_drawer
backup_entropy: true
bc_coef: 0.0
reward_shift: 0.0
hparams: locomotion      # baselines use their published MuJoCo-locomotion settings (algo/*.yaml per_hparams)
