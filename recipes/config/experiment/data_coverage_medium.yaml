# @package _global_
# The paper's data-coverage study (Sec. 4) at CPU scale (issue 35): quadruped roll -> walk over the four
# data levels of one TD3 run of roll (100k frames, `medium` scale's collection: 10k/80k/10k/100k transitions
# for medium/medium-replay/expert/replay), vanilla SR against ESR-O2O x 3 seeds. 40k offline steps (the
# claim grid's temperature had settled by 30-40k steps on walker), 25k online steps at 0.5 updates per step,
# evaluations every 5k with 5 episodes: about 30 minutes a run on one core of this machine.
# The datasets, collected by the first job that needs them or beforehand:
#   python recipes/collect_dataset.py env=quadruped_roll_walk level=all frames=100000 namespace=esr-medium \
#       dmc.td3.hidden=256 dmc.td3.batch_size=256 dmc.td3.init_random_frames=10000 dmc.td3.lr=3e-4
#   python recipes/esr_o2o.py -m experiment=data_coverage_medium hydra/launcher=local
# Report: python recipes/report.py multirun/data_coverage_medium --settling
defaults:
  - override /scale: medium

experiment_name: data_coverage_medium
dataset:
  collect_if_missing: true
pretrain:
  steps: 40000
  eval_every: 5000
  checkpoint_every: 5000
finetune:
  frames: 25000
  eval_every: 5000
progress: false
hydra:
  sweeper:
    params:  # seed by seed: each seed's eight runs end before the next seed starts
      seed: range(3)
      dataset.level: medium,medium-replay,expert,replay
      algo: esr_vanilla,esr
      env: quadruped_roll_walk
