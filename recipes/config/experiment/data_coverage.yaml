# @package _global_
# The paper's data-coverage study (Sec. 4): quadruped roll -> walk over the four data levels,
# vanilla SR against ESR-O2O, 5 seeds.
#   python recipes/esr_o2o.py -m experiment=data_coverage [hydra/launcher=local|slurm]
defaults:
  - override /scale: paper

experiment_name: data_coverage
hydra:
  sweeper:
    params:
      env: quadruped_roll_walk
      dataset.level: medium,medium-replay,expert,replay
      algo: esr_vanilla,esr
      seed: range(5)
