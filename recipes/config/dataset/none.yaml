# No offline data, for a method that learns from scratch on M_j (algo=sac): nothing is read or
# collected and observations are not normalised (mean 0, std 1). A run that pre-trains or mixes
# offline data into fine-tuning is refused at start-up. E.g. a pilot of which online tasks SAC learns
# within a budget, before any dataset is collected (experiment=claim_pilot).
defaults:
  - project   # the other settings are unused
  - _self_
kind: none
