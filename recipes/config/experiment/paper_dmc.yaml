# @package _global_
# The paper's DMC and Jaco table: 6 pairs x 4 data levels x ESR-O2O and the baselines x 5 seeds,
# at the paper's budgets. Needs the UTDS-style datasets of every (pair, level).
#   python recipes/esr_o2o.py -m experiment=paper_dmc [hydra/launcher=local|slurm]
defaults:
  - override /scale: paper

experiment_name: paper_dmc
hydra:
  sweeper:
    params:
      env: quadruped,walker_walk_flip,walker_run_jump,jaco_tl_bl,jaco_tr_br,jaco_br_bl
      dataset.level: medium,medium-replay,expert,replay
      algo: esr,iql,cql,td3bc,awac,calql,pex,proto,off2on,rlpd,sac
      seed: range(5)
