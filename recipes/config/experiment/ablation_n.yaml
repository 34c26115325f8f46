# @package _global_
# The paper's ensemble-size ablation: n = 2..10 on the DMC pairs (medium-replay), 3 seeds.
#   python recipes/esr_o2o.py -m experiment=ablation_n [hydra/launcher=local|slurm]
defaults:
  - override /scale: paper

experiment_name: ablation_n
hydra:
  sweeper:
    params:
      env: quadruped,walker_walk_flip,walker_run_jump,jaco_tl_bl,jaco_tr_br,jaco_br_bl
      algo: esr_n2,esr_n4,esr_n6,esr_n8,esr
      seed: range(3)
