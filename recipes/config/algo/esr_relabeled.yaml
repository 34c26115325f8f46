# ESR-O2O fine-tuned on the offline data relabelled with M_j's reward, 50/50 with online data
# (docs/method.md sections 2.5 and 2.9; DMC families only). finetune.data=auto picks it.
defaults:
  - esr
  - _self_
name: esr_relabeled
finetune_data: relabeled
