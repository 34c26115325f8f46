# ESR-O2O with the temperature re-raised at the switch (docs/method.md section 2.9): alpha goes
# back to alpha_init when fine-tuning starts, so the pre-trained actor explores M_j again.
defaults:
  - esr
  - _self_
name: esr_alpha_reset
reset_alpha: true
