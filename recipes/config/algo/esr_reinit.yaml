# ESR-O2O with the actor and the Q heads re-initialised at the switch, psi kept and frozen
# (docs/method.md section 2.9): only the reward-free part of pre-training carries over to M_j.
defaults:
  - esr
  - _self_
name: esr_reinit
reinit_actor: true
reinit_qvalue: true
