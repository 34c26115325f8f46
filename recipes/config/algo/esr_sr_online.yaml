# ESR-O2O with psi trained online instead of frozen at the switch (docs/method.md section 2.10): the
# paper fixes psi (Algorithm 2) and names training it on the new experience as future work (Sec. 7).
# A diagnostic of what the frozen psi costs; it shares the pre-training of algo=esr.
defaults:
  - esr
  - _self_
name: esr_sr_online
finetune_sr: true
