# A grid on this machine: a pool of n_jobs worker processes (joblib), one grid point each.
#   python recipes/esr_o2o.py -m experiment=reward_gap hydra/launcher=local [hydra.launcher.n_jobs=2]
# Each job takes cpu_count / n_jobs intra-op threads (threads=null). submitit's local executor
# (hydra/launcher=submitit_local) starts every point of a grid at once, so it is not the default here.
defaults:
  - joblib

n_jobs: 2                # grid points running at once
