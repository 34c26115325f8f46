# @package _global_
# Screening the exploration options at the switch (docs/method.md section 2.9) on the five reacher
# corner pairs, small scale: ESR-O2O and its options x 3 seeds. SAC from scratch is the reward_gap grid's.
# Report: python recipes/report.py multirun/exploration_screen
#   python recipes/esr_o2o.py -m experiment=exploration_screen [hydra/launcher=local|slurm]
defaults:
  - override /scale: small

experiment_name: exploration_screen
shared_pretraining: ${hydra:sweep.dir}/.pretrained  # the six settings of a (pair, seed) pre-train alike: once
dataset:
  collect_if_missing: true
progress: false
finetune:
  eval_every: 1000       # a multiple of finetune.frames_per_batch (500 at small scale)
eval:
  episodes: 5
hydra:
  sweeper:
    params:  # the first key is the outer loop: seed by seed, and in each the esr runs (which pre-train for the others) first
      seed: range(3)
      algo: esr,esr_alpha_reset,esr_optimistic,esr_reinit,esr_relabeled,esr_relabeled_explore
      env: reacher,reacher_tl_tr,reacher_bl_br,reacher_tr_tl,reacher_br_tr
