# ESR-O2O with relabelled offline data (esr_relabeled), the temperature reset (esr_alpha_reset)
# and the optimistic actor (esr_optimistic) together (docs/method.md section 2.9).
defaults:
  - esr
  - _self_
name: esr_relabeled_explore
finetune_data: relabeled
reset_alpha: true
optimism_beta: 1.0
optimism_updates: ${finetune.frames}
