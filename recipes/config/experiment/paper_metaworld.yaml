# @package _global_
# The paper's Meta-World table: 2 pairs (scripted data) x ESR-O2O and the baselines x 5 seeds.
#   python recipes/esr_o2o.py -m experiment=paper_metaworld [hydra/launcher=local|slurm]
defaults:
  - override /scale: paper

experiment_name: paper_metaworld
hydra:
  sweeper:
    params:
      env: metaworld_drawer,metaworld_window
      algo: esr,iql,cql,td3bc,awac,calql,pex,proto,off2on,rlpd,sac
      seed: range(5)
