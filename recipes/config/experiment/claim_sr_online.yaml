# @package _global_
# A diagnostic beside the claim grid (docs/method.md section 2.10): algo=esr_sr_online, ESR-O2O with psi
# trained online, on the claim's pair, data and scale, so its runs compare with the claim's esr runs
# seed for seed. It fine-tunes the claim grid's esr pre-trainings where that grid has published them
# (same sweep root: multirun/claim/.pretrained), and pre-trains them alike where it has not.
#   python recipes/esr_o2o.py -m experiment=claim_sr_online hydra/launcher=local
# Report beside the claim's esr: python recipes/report.py multirun/claim_sr_online
defaults:
  - claim
  - _self_

experiment_name: claim_sr_online
shared_pretraining: ${hydra:sweep.dir}/../claim/.pretrained
hydra:
  sweeper:
    params:
      seed: range(5)
      algo: esr_sr_online
      env: walker_run_jump
