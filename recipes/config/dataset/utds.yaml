# A UTDS / ExORL episode folder: dataset.source=/path/to/<task>-td3-<level>/data
defaults:
  - project
  - _self_
kind: utds
source: ???
