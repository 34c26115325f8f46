# @package _global_
# The CPU-scale reward-gap benchmark: reacher top_left -> bottom_left, small scale,
# six methods x 5 seeds (about 80 minutes on 2 cores). Report: python recipes/report.py multirun/reward_gap
#   python recipes/esr_o2o.py -m experiment=reward_gap [hydra/launcher=local|slurm]
defaults:
  - override /scale: small

experiment_name: reward_gap
dataset:
  collect_if_missing: true
progress: false
hydra:
  sweeper:
    params:
      env: reacher
      algo: esr,esr_vanilla,iql,rlpd,pex,sac
      seed: range(5)
