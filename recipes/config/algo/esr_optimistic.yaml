# ESR-O2O with an optimistic actor online (docs/method.md section 2.9): from the switch on the actor
# maximises mean_k Q_k + beta_t std_k Q_k over the heads, beta_t annealed linearly from
# optimism_beta to 0 over optimism_updates online updates (the whole online budget at UTD 1).
defaults:
  - esr
  - _self_
name: esr_optimistic
optimism_beta: 1.0
optimism_updates: ${finetune.frames}
