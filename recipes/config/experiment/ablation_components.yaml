# @package _global_
# The paper's component ablations on the DMC pairs (medium-replay): one psi with n heads,
# vanilla SR (two heads, min target), linear heads Q = psi^T w, against ESR-O2O; 3 seeds.
#   python recipes/esr_o2o.py -m experiment=ablation_components [hydra/launcher=local|slurm]
defaults:
  - override /scale: paper

experiment_name: ablation_components
hydra:
  sweeper:
    params:
      env: quadruped,walker_walk_flip,walker_run_jump,jaco_tl_bl,jaco_tr_br,jaco_br_bl
      algo: esr,esr_shared_sr,esr_vanilla,esr_linear
      seed: range(3)
