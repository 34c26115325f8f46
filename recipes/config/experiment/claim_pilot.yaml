# @package _global_
# Choosing a paper pair for the claim at CPU scale by cost, not by ESR's result: SAC from scratch,
# one seed, 50k online steps on each candidate's online task (medium scale); the pair where SAC
# makes the clearest progress is the one to run ESR and the baselines on. Without a dataset its
# observations are not normalised (the grid's SAC, like every method there, uses M_i's statistics).
# The rule, fixed before the pilot's results: a pair's progress is the mean of SAC's last two
# evaluations minus its first, as a fraction of the task's largest episode return (1000 for walker
# and quadruped, 250 for Jaco's 250 steps); the pair with the largest progress is chosen, and within
# 0.05 of it a big-gap pair (Jaco) is preferred.
# Report: python recipes/report.py multirun/claim_pilot
#   python recipes/esr_o2o.py -m experiment=claim_pilot [hydra/launcher=local|slurm]
defaults:
  - override /scale: medium
  - override /dataset: none  # SAC from scratch needs no dataset: the three pairs not chosen never collect one

experiment_name: claim_pilot
progress: false
hydra:
  sweeper:
    params:
      env: walker_walk_flip,walker_run_jump,quadruped,jaco_tl_bl
      algo: sac
      seed: 0
