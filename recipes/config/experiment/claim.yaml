# @package _global_
# The paper's claim on one of its own pairs at CPU scale (medium): walker run -> jump, chosen by the
# claim pilot's rule before any ESR run (SAC from scratch made the most progress there:
# benchmarks/results/claim_pilot/), on a medium-replay dataset of M_i from 100k TD3 frames.
# ESR-O2O (the paper's method) and the authors' variant against IQL, PEX, RLPD and SAC from scratch
# x 5 seeds, with the exploration option the exploration screen adopted (esr_reinit) as algo=esr_plus,
# after esr, whose pre-training it fine-tunes.
# The dataset: collected by the first job that needs it, or beforehand (the grid reads the same id):
#   python recipes/collect_dataset.py env=walker_run_jump level=medium-replay frames=100000 \
#       namespace=esr-medium dmc.td3.hidden=256 dmc.td3.batch_size=256 dmc.td3.init_random_frames=10000 \
#       dmc.td3.lr=3e-4
#   python recipes/esr_o2o.py -m experiment=claim [hydra/launcher=local|slurm]
# The cheaper rows through all seeds first, esr_author (about 3x an ESR run) last (docs/grids.md):
#   python recipes/esr_o2o.py -m experiment=claim hydra/launcher=local algo=esr,esr_plus,iql,pex,rlpd,sac
# Report: python recipes/report.py multirun/claim
defaults:
  - override /scale: medium

experiment_name: claim
shared_pretraining: ${hydra:sweep.dir}/.pretrained
dataset:
  level: medium-replay
  collect_if_missing: true
progress: false
hydra:
  sweeper:
    params:  # seed by seed, and in each esr first (it pre-trains for the options that fine-tune it)
      seed: range(5)
      algo: esr,esr_plus,esr_author,iql,pex,rlpd,sac
      env: walker_run_jump
