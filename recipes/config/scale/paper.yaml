# @package _global_
# The paper's budgets: 250k online steps at UTD 1 for every method; the offline budget is per
# algorithm (docs/settings.md, "Budgets"): ESR-O2O and the offline RL baselines 1M gradient steps
# (paper, App. A), the offline-to-online baselines AWAC, Off2On, PEX and PROTO 500k (paper, App. A),
# esr_author the authors' released code's 500k with an evaluation every 5k steps.
scale_name: paper
network:
  num_members: 10       # ensemble size of ensemble methods
  sf_cells: [256, 256]
  critic_cells: [256, 256]  # the baselines' Q and value networks
  head_cells: [256]
  actor_cells: [256, 256]
dataset:
  namespace: esr     # datasets of other budgets live under other namespaces
  collect_frames: 2000000
paper_budget:           # per algo.name; an algorithm not listed gets `default`
  pretrain_steps: {default: 1000000, awac: 500000, off2on: 500000, pex: 500000, proto: 500000, esr_author: 500000}
  eval_every: {default: 50000, esr_author: 5000}           # offline gradient steps between evaluations
  finetune_eval_every: {default: 10000, esr_author: 5000}  # online frames between evaluations
pretrain:
  steps: ${oc.select:paper_budget.pretrain_steps.${algo.name},${paper_budget.pretrain_steps.default}}
  batch_size: 256
  eval_every: ${oc.select:paper_budget.eval_every.${algo.name},${paper_budget.eval_every.default}}
  log_every: 1000
  checkpoint_every: 50000
finetune:
  data: auto
  frames: 250000
  frames_per_batch: 1000
  segment_episodes: 10
  utd_ratio: 1          # gradient updates per collected frame (update-to-data ratio)
  random_frames: 0
  batch_size: 256
  buffer_size: 1000000
  eval_every: ${oc.select:paper_budget.finetune_eval_every.${algo.name},${paper_budget.finetune_eval_every.default}}
eval:
  episodes: 10
