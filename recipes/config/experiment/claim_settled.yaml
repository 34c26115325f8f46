# @package _global_
# The paper's claim at a budget where pre-training has settled (issue 35): the claim grid (walker run ->
# jump, `medium` scale, the same dataset, online exactly as there: 50k steps at 0.5 updates per step,
# evaluations every 5k with 5 episodes) with 10x its offline budget, 100k steps (the paper: 1M), and the
# paper's temperature (alpha_init 1). esr_plus fine-tunes esr's pre-training. rlpd and sac do not
# pre-train: the claim grid's runs of them are these runs, and the report reads them from there.
#   python recipes/esr_o2o.py -m experiment=claim_settled hydra/launcher=local
# Report: python recipes/report.py multirun/claim_settled
defaults:
  - claim
  - _self_

experiment_name: claim_settled
pretrain:
  steps: 100000
  eval_every: 5000          # 20 offline evaluations: the last 20% of steps holds four, to judge settling
  checkpoint_every: 5000
hydra:
  sweeper:
    params:
      seed: range(5)
      algo: esr,esr_plus,pex,iql
      env: walker_run_jump
