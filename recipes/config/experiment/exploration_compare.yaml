# @package _global_
# The exploration comparison (docs/method.md section 2.9) on the five reacher corner pairs, small scale,
# with the screen's settings: ESR-O2O (the paper's method) against the authors' variant, RLPD and SAC
# from scratch x 5 seeds, and the option the screen adopted (esr_reinit) as algo=esr_plus, after esr,
# whose pre-training it fine-tunes.
# Seeds 3-7: none of them is one of the screen's (0-2), so the chosen setting is judged on runs that
# played no part in choosing it (on seeds 0-2 it would repeat the very runs that won the screen). Every
# other setting equals the screen's (tests/recipes/test_grids.py).
#   python recipes/esr_o2o.py -m experiment=exploration_compare [hydra/launcher=local|slurm]
# The cheaper rows through all seeds first, esr_author (3-6x an ESR run) last (docs/grids.md):
#   python recipes/esr_o2o.py -m experiment=exploration_compare hydra/launcher=local algo=esr,esr_plus,rlpd,sac
# Report: python recipes/report.py multirun/exploration_compare
defaults:
  - override /scale: small

experiment_name: exploration_compare
shared_pretraining: ${hydra:sweep.dir}/.pretrained  # esr pre-trains once for the options that fine-tune it
dataset:
  collect_if_missing: true
progress: false
finetune:
  eval_every: 1000       # a multiple of finetune.frames_per_batch (500 at small scale)
eval:
  episodes: 5
hydra:
  sweeper:
    params:  # seed by seed, and in each the esr runs (which pre-train for the others) first
      seed: range(3,8)
      algo: esr,esr_plus,esr_author,rlpd,sac
      env: reacher,reacher_tl_tr,reacher_bl_br,reacher_tr_tl,reacher_br_tr
