# ESR-O2O with the exploration option the screen adopted (docs/method.md section 2.9): esr_reinit,
# the actor and the Q heads re-initialised at the switch, psi kept and frozen. Chosen by the
# pre-registered rule on the 90 runs of experiment=exploration_screen: highest area IQM over the
# 15 (pair, seed) runs (647.1 [523.1, 717.3] against esr's 256.0), P(esr_reinit > esr) 0.78 for
# the area and 0.62 for the final score (benchmarks/results/exploration_screen/report/selection.md).
# The paper's method stays algo=esr.
defaults:
  - esr_reinit
  - _self_
name: esr_plus
